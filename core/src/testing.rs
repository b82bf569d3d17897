//! Compiled only under #[cfg(test)] (declared so in lib.rs).
//!
//! The suite every ease and profile runs (in the manner of ramp-maker's
//! `util/testing.rs`): endpoints, continuity at piece boundaries, numeric
//! derivatives and integrals against the analytic ones, clamping.

use crate::{Ease, Float, Sample};

/// xorshift64*: the same numbers on every run, no dependency.
pub(crate) struct Rng(pub(crate) u64);

impl Rng {
    /// The next number in `[0, 1)`.
    pub(crate) fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The next number in `[a, b)`.
    pub(crate) fn within(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// Central-difference derivative of `f` at `t`.
pub(crate) fn diff(f: impl Fn(f64) -> f64, t: f64, h: f64) -> f64 {
    (f(t + h) - f(t - h)) / (2.0 * h)
}

/// Composite Simpson integral of `f` over `[a, b]` with `n` (even) panels.
pub(crate) fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut sum = f(a) + f(b);
    for i in 1..n {
        let w = if i % 2 == 1 { 4.0 } else { 2.0 };
        sum += w * f(a + i as f64 * h);
    }
    sum * h / 3.0
}

/// `true` if `t` is within `margin` of any of `breaks`.
fn near(t: f64, breaks: &[f64], margin: f64) -> bool {
    breaks.iter().any(|b| (t - b).abs() < margin)
}

/// Runs the shared suite on an f64 ease whose pieces meet at `breaks`, and
/// which goes from exactly 0 to exactly 1. `smooth_v` says whether the
/// velocity is continuous at the breaks (false for eases whose velocity
/// legitimately jumps, e.g. keyed abrupt starts).
pub(crate) fn ease_suite<E: Ease<f64>>(name: &str, e: &E, breaks: &[f64], smooth_v: bool) {
    // Endpoints, exactly.
    assert_eq!(e.eval(0.0).pos, 0.0, "{name}: S(0)");
    assert_eq!(e.eval(1.0).pos, 1.0, "{name}: S(1)");
    // Clamping.
    assert_eq!(e.eval(-0.5), e.eval(0.0), "{name}: t < 0");
    assert_eq!(e.eval(1.5), e.eval(1.0), "{name}: t > 1");
    assert_eq!(e.eval(f64::NAN), e.eval(0.0), "{name}: NaN");
    assert_eq!(e.eval(f64::NEG_INFINITY), e.eval(0.0), "{name}: -inf");
    assert_eq!(e.eval(f64::INFINITY), e.eval(1.0), "{name}: +inf");
    // Continuity of s and v across every boundary.
    for &b in breaks {
        let eps = 1e-9;
        let (lo, hi) = (e.eval(b - eps), e.eval(b + eps));
        assert!(
            (lo.pos - hi.pos).abs() < 1e-7,
            "{name}: s jumps at {b}: {lo:?} {hi:?}"
        );
        if smooth_v {
            assert!(
                (lo.vel - hi.vel).abs() < 1e-6,
                "{name}: v jumps at {b}: {lo:?} {hi:?}"
            );
        }
    }
    // Numeric derivatives match the analytic ones away from the boundaries.
    let h = 1e-6;
    let mut all_breaks = std::vec![0.0, 1.0];
    all_breaks.extend_from_slice(breaks);
    for i in 1..1000 {
        let t = i as f64 / 1000.0;
        if near(t, &all_breaks, 3.0 * h) {
            continue;
        }
        let s = e.eval(t);
        let dv = diff(|x| e.pos(x), t, h);
        let scale = 1.0 + s.vel.abs();
        assert!(
            (dv - s.vel).abs() < 1e-5 * scale,
            "{name}: ds/dt at {t}: {dv} vs {}",
            s.vel
        );
        let da = diff(|x| e.eval(x).vel, t, h);
        let scale = 1.0 + s.acc.abs();
        assert!(
            (da - s.acc).abs() < 1e-4 * scale,
            "{name}: dv/dt at {t}: {da} vs {}",
            s.acc
        );
    }
    // The integral of v from 0 matches s, piece by piece (Simpson is exact
    // only on smooth pieces).
    let mut knots = all_breaks.clone();
    knots.sort_by(f64::total_cmp);
    knots.dedup();
    let mut acc = e.eval(0.0).pos;
    for w in knots.windows(2) {
        acc += simpson(|x| e.eval(x).vel, w[0], w[1], 2000);
        let s = e.eval(w[1]).pos;
        assert!(
            (acc - s).abs() < 1e-9,
            "{name}: ∫v to {} = {acc}, s = {s}",
            w[1]
        );
    }
}

/// The same endpoint and clamping checks in f32.
pub(crate) fn ease_suite_f32<E: Ease<f32>>(name: &str, e: &E) {
    assert_eq!(e.eval(0.0).pos, 0.0, "{name}: S(0) f32");
    assert_eq!(e.eval(1.0).pos, 1.0, "{name}: S(1) f32");
    assert_eq!(e.eval(f32::NAN), e.eval(0.0), "{name}: NaN f32");
    assert_eq!(e.eval(7.0), e.eval(1.0), "{name}: t > 1 f32");
    for i in 0..=100 {
        let s: Sample<f32> = e.eval(i as f32 / 100.0);
        assert!(
            s.pos.is_finite() && s.vel.is_finite() && s.acc.is_finite(),
            "{name}"
        );
    }
}

/// Max over a fine grid of |f32 result − f64 result| for the position.
pub(crate) fn f32_vs_f64<E32: Ease<f32>, E64: Ease<f64>>(a: &E32, b: &E64) -> f64 {
    (0..=1000)
        .map(|i| {
            let t = i as f64 / 1000.0;
            (a.pos(t as f32).to_f64() - b.pos(t)).abs()
        })
        .fold(0.0, f64::max)
}
