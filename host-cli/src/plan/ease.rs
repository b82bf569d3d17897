//! The peaks of a normalized ease, for durations under limits.

use servoease::{AnyEase, Ease};

/// Peak |velocity| and |acceleration| of a normalized ease: closed forms
/// for the parameter-free ones, else the largest of 4001 samples.
pub(crate) fn ease_peaks(e: &AnyEase<f64>) -> (f64, f64) {
    use std::f64::consts::PI;
    match e {
        // s = t.
        AnyEase::Linear => return (1.0, 0.0),
        // s = (1 − cos πt)/2: s' = π/2 sin πt, s'' = π²/2 cos πt.
        AnyEase::Sine => return (PI / 2.0, PI * PI / 2.0),
        // s = 3t² − 2t³: s' = 6t(1 − t) ≤ 3/2, |s''| = |6 − 12t| ≤ 6.
        AnyEase::Cubic => return (1.5, 6.0),
        _ => {}
    }
    (0..=4000).fold((0.0f64, 0.0f64), |(v, a), k| {
        let s = e.eval(k as f64 / 4000.0);
        (v.max(s.vel.abs()), a.max(s.acc.abs()))
    })
}
