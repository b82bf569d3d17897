//! Normalized distance-time functions `s = S(t)`, with `t` and `s` in `[0, 1]`.
//!
//! These are step 3 of the notes' `p = P(U(S(t)))` (Parent, *Computer
//! Animation*, "Speed Control" through "Constant Acceleration", and
//! "Arbitrary Speed Control"). Every ease gives position, velocity and
//! acceleration ([`Sample`]) in normalized units: multiply velocity by
//! `distance / duration` and acceleration by `distance / duration²` to get
//! physical units ([`crate::Move`] does that).
//!
//! ```
//! use servoease::{Ease, PiecewiseSine};
//!
//! // Sine ease-in to t = 0.2, constant speed, sine ease-out from t = 0.8.
//! let ease = PiecewiseSine::new(0.2_f32, 0.8)?;
//! assert_eq!(ease.eval(0.0).pos, 0.0);
//! assert_eq!(ease.eval(1.0).pos, 1.0);
//! // In the constant-speed middle the velocity is 1/f.
//! let f = 0.2 * 2.0 / core::f32::consts::PI + 0.6 + 0.2 * 2.0 / core::f32::consts::PI;
//! assert!((ease.eval(0.5).vel - 1.0 / f).abs() < 1e-6);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::error::{Error, finite, unit};
use heapless::Vec;

mod closed;
mod keyed;
mod velocity;
pub use closed::*;
pub use keyed::*;
pub use velocity::*;

/// Position, velocity and acceleration at one instant.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample<F> {
    /// Position (for an ease: normalized distance `s`).
    pub pos: F,
    /// First derivative of position with respect to time.
    pub vel: F,
    /// Second derivative of position with respect to time.
    pub acc: F,
}

impl<F: Float> Sample<F> {
    /// A sample at `pos` with the given velocity and acceleration.
    pub const fn new(pos: F, vel: F, acc: F) -> Self {
        Sample { pos, vel, acc }
    }

    /// At rest at `pos`.
    pub fn at_rest(pos: F) -> Self {
        Sample::new(pos, F::ZERO, F::ZERO)
    }
}

/// A normalized distance-time function `s = S(t)` on `t` in `[0, 1]`.
///
/// `t` outside `[0, 1]` is clamped (and NaN is taken as 0), so the sample
/// returned there is the one at the nearer end: evaluation never fails.
pub trait Ease<F: Float> {
    /// Normalized distance, velocity `ds/dt` and acceleration `d²s/dt²` at
    /// `t` (clamped to `[0, 1]`).
    fn eval(&self, t: F) -> Sample<F>;

    /// Normalized distance at `t`: `self.eval(t).pos`.
    #[inline]
    fn pos(&self, t: F) -> F {
        self.eval(t).pos
    }
}

impl<F: Float, E: Ease<F> + ?Sized> Ease<F> for &E {
    #[inline]
    fn eval(&self, t: F) -> Sample<F> {
        (**self).eval(t)
    }
}

#[inline]
fn clamp_unit<F: Float>(t: F) -> F {
    t.clamp(F::ZERO, F::ONE)
}

/// `s` with its position set to exactly 1 at `t = 1`.
///
/// The piecewise eases are built so that `s(1) = 1`, but when the last
/// piece is degenerate (`k2 = 1`, `t2 = 1`) the piece that reaches `t = 1`
/// gets there through rounding; the endpoint is promised exactly.
#[inline]
fn exact_end<F: Float>(t: F, mut s: Sample<F>) -> Sample<F> {
    if t >= F::ONE {
        s.pos = F::ONE;
    }
    s
}

/// Which interval of the strictly increasing times `ts` holds `t`.
///
/// `Before` if `t < ts[0]`, `After` if `t > ts[last]`, else `In(i)` with
/// `ts[i] ≤ t ≤ ts[i + 1]`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Span {
    Before,
    In(usize),
    After,
}

pub(crate) fn locate<F: Float, K>(keys: &[K], time: impl Fn(&K) -> F, t: F) -> Span {
    let n = keys.len();
    let i = keys.partition_point(|k| time(k) <= t);
    if i == 0 {
        Span::Before
    } else if i < n {
        Span::In(i - 1)
    } else {
        match keys.last() {
            Some(last) if time(last) >= t && n >= 2 => Span::In(n - 2),
            _ => Span::After,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{ease_suite, ease_suite_f32, f32_vs_f64};
    use core::f64::consts::PI;
    use proptest::prelude::*;

    #[test]
    fn shared_suite_closed_form_eases() {
        ease_suite("linear", &Linear, &[], true);
        ease_suite("sine", &Sine, &[], true);
        ease_suite("cubic", &Cubic, &[], true);
        for (k1, k2) in [
            (0.2, 0.8),
            (0.0, 0.7),
            (0.3, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.0, 0.0),
            (1.0, 1.0),
        ] {
            let e = PiecewiseSine::new(k1, k2).unwrap();
            ease_suite(
                &std::format!("piecewise-sine {k1} {k2}"),
                &e,
                &[k1, k2],
                true,
            );
            ease_suite_f32(
                "piecewise-sine",
                &PiecewiseSine::new(k1 as f32, k2 as f32).unwrap(),
            );
        }
        for (t1, t2) in [
            (0.2, 0.8),
            (0.0, 0.6),
            (0.4, 1.0),
            (0.5, 0.5),
            (0.0, 1.0),
            (0.1, 0.3),
        ] {
            let e = ConstAccel::new(t1, t2).unwrap();
            ease_suite(&std::format!("const-accel {t1} {t2}"), &e, &[t1, t2], true);
            ease_suite_f32(
                "const-accel",
                &ConstAccel::new(t1 as f32, t2 as f32).unwrap(),
            );
        }
        for (t1, t2) in [(0.2, 0.8), (0.0, 0.6), (0.4, 1.0), (0.5, 0.5), (0.1, 0.3)] {
            let e = SineAccel::new(t1, t2).unwrap();
            ease_suite(&std::format!("sine-accel {t1} {t2}"), &e, &[t1, t2], true);
            ease_suite_f32("sine-accel", &SineAccel::new(t1 as f32, t2 as f32).unwrap());
        }
        ease_suite_f32("linear", &Linear);
        ease_suite_f32("sine", &Sine);
        ease_suite_f32("cubic", &Cubic);
    }

    /// The closed form against the shape of a time-optimal move with
    /// half-sine acceleration, which the planner computes phase by phase.
    #[test]
    fn sine_accel_is_the_shape_of_a_sinusoidal_time_optimal_move() {
        use crate::{AccelShape, Limits, ProfileEase, TimeOptimal};
        for (d, v, a, dec) in [
            (90.0, 180.0, 720.0, 720.0),
            (10.0, 400.0, 300.0, 900.0),
            (300.0, 50.0, 2000.0, 500.0),
        ] {
            let lim = Limits::new(v, a).unwrap().with_deceleration(dec).unwrap();
            let p = TimeOptimal::plan(0.0, 0.0, d, lim, AccelShape::Sine).unwrap();
            let shape = ProfileEase::new(&p).unwrap();
            let (first, last) = (p.phases.first().unwrap(), p.phases.last().unwrap());
            let e = SineAccel::new(first.dur / p.duration, last.t0 / p.duration).unwrap();
            for k in 0..=1000 {
                let t = f64::from(k) / 1000.0;
                let (x, y) = (e.eval(t), shape.eval(t));
                assert!((x.pos - y.pos).abs() < 1e-12, "{d} at {t}: {x:?} {y:?}");
                assert!(
                    (x.vel - y.vel).abs() < 1e-9 * y.vel.abs().max(1.0),
                    "{d} at {t}"
                );
                assert!(
                    (x.acc - y.acc).abs() < 1e-8 * y.acc.abs().max(1.0),
                    "{d} at {t}"
                );
            }
        }
    }

    #[test]
    fn shared_suite_keyed_and_velocity() {
        let keys = [
            [0.0, 0.0],
            [0.3, 0.2],
            [0.5, 0.6],
            [0.6, 0.5],
            [0.8, 0.5],
            [1.0, 1.0],
        ];
        let e = Keyed::<f64, 8>::new(&keys).unwrap();
        let breaks: std::vec::Vec<f64> = keys.iter().map(|k| k[0]).collect();
        ease_suite("keyed", &e, &breaks, true);
        let k32: std::vec::Vec<[f32; 2]> =
            keys.iter().map(|k| [k[0] as f32, k[1] as f32]).collect();
        ease_suite_f32("keyed", &Keyed::<f32, 8>::new(&k32).unwrap());

        let vkeys = [[0.0, 0.0], [0.2, 1.5], [0.5, -0.5], [0.7, 2.0], [1.0, 0.0]];
        let v = VelocityCurve::<f64, 8>::new(&vkeys).unwrap();
        let breaks: std::vec::Vec<f64> = vkeys.iter().map(|k| k[0]).collect();
        ease_suite("velocity", &v, &breaks, true);
        let v32: std::vec::Vec<[f32; 2]> =
            vkeys.iter().map(|k| [k[0] as f32, k[1] as f32]).collect();
        ease_suite_f32("velocity", &VelocityCurve::<f32, 8>::new(&v32).unwrap());
    }

    #[test]
    fn sine_matches_the_notes_formula() {
        // Parent: ease(t) = (sin(tπ − π/2) + 1) / 2.
        for i in 0..=100 {
            let t = i as f64 / 100.0;
            let notes = ((t * PI - PI / 2.0).sin() + 1.0) / 2.0;
            assert!((Sine.pos(t) - notes).abs() < 1e-15);
        }
    }

    #[test]
    fn cubic_matches_the_notes_formula() {
        for i in 0..=100 {
            let t = i as f64 / 100.0;
            assert!((Cubic.pos(t) - (-2.0 * t * t * t + 3.0 * t * t)).abs() < 1e-15);
        }
    }

    #[test]
    fn piecewise_sine_middle_and_out_pieces_match_the_notes() {
        let (k1, k2) = (0.25, 0.7);
        let e = PiecewiseSine::new(k1, k2).unwrap();
        let f = k1 * 2.0 / PI + k2 - k1 + (1.0 - k2) * 2.0 / PI;
        for i in 0..=100 {
            let t = i as f64 / 100.0;
            // The notes' middle and ease-out pieces, as printed.
            let notes = if t <= k1 {
                // As printed this piece lacks "+ 1"; with it, it is:
                k1 * 2.0 / PI * ((t * PI / (2.0 * k1) - PI / 2.0).sin() + 1.0) / f
            } else if t <= k2 {
                (k1 / (PI / 2.0) + t - k1) / f
            } else {
                (k1 / (PI / 2.0) + k2 - k1
                    + (1.0 - k2) * 2.0 / PI * (PI * (t - k2) / (2.0 * (1.0 - k2))).sin())
                    / f
            };
            assert!((e.pos(t) - notes).abs() < 1e-14, "t = {t}");
        }
        // The ease-in piece as printed, without the + 1, misses s(0) = 0.
        let printed_at_0 = k1 * 2.0 / PI * (0.0 - PI / 2.0).sin() / f;
        assert!(printed_at_0 < -0.1);
        assert_eq!(e.peak_velocity(), 1.0 / f);
    }

    #[test]
    fn const_accel_pieces_match_the_notes_and_peak_is_closed_form() {
        for (t1, t2) in [(0.2, 0.8), (0.1, 0.5), (0.3, 0.3)] {
            let e = ConstAccel::new(t1, t2).unwrap();
            let v0 = 2.0 / (1.0 + t2 - t1);
            for i in 0..=200 {
                let t = i as f64 / 200.0;
                let notes = if t <= t1 {
                    v0 * t * t / (2.0 * t1)
                } else if t <= t2 {
                    v0 * t1 / 2.0 + v0 * (t - t1)
                } else {
                    v0 * t1 / 2.0
                        + v0 * (t2 - t1)
                        + v0 * (1.0 - (t - t2) / (2.0 * (1.0 - t2))) * (t - t2)
                };
                assert!((e.pos(t) - notes).abs() < 1e-14, "t = {t}");
            }
            let peak = (0..=1000)
                .map(|i| e.eval(i as f64 / 1000.0).vel)
                .fold(0.0, f64::max);
            assert!((peak - v0).abs() < 1e-12);
            assert_eq!(e.peak_velocity(), v0);
        }
    }

    #[test]
    fn f32_tracks_f64() {
        let e32 = PiecewiseSine::new(0.2f32, 0.8).unwrap();
        let e64 = PiecewiseSine::new(0.2f64, 0.8).unwrap();
        assert!(f32_vs_f64(&e32, &e64) < 1e-6);
        assert!(f32_vs_f64(&Sine, &Sine) < 1e-6);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        assert_eq!(
            PiecewiseSine::new(0.9, 0.8),
            Err(Error::ParametersOutOfOrder)
        );
        assert_eq!(PiecewiseSine::new(-0.1, 0.8), Err(Error::OutOfRange));
        assert_eq!(PiecewiseSine::new(0.1, 1.2), Err(Error::OutOfRange));
        assert_eq!(PiecewiseSine::new(f64::NAN, 0.8), Err(Error::NotFinite));
        assert_eq!(ConstAccel::new(0.6, 0.5), Err(Error::ParametersOutOfOrder));
        assert_eq!(ConstAccel::new(0.1, f64::INFINITY), Err(Error::NotFinite));
        type K = Keyed<f64, 3>;
        assert_eq!(K::new(&[[0.0, 0.0]]), Err(Error::TooFewKeys));
        assert_eq!(
            K::new(&[[0.0, 0.0], [0.2, 0.1], [0.5, 0.2], [1.0, 1.0]]),
            Err(Error::TooManyKeys)
        );
        assert_eq!(
            K::new(&[[0.0, 0.0], [0.5, 0.1], [0.5, 1.0]]),
            Err(Error::KeysOutOfOrder)
        );
        assert_eq!(
            K::new(&[[0.3, 0.0], [0.2, 1.0]]),
            Err(Error::KeysOutOfOrder)
        );
        assert_eq!(K::new(&[[0.0, 0.0], [1.1, 1.0]]), Err(Error::KeyOutOfRange));
        assert_eq!(K::new(&[[0.0, 0.0], [1.0, 1.5]]), Err(Error::KeyOutOfRange));
        assert_eq!(
            K::new(&[[0.0, f64::NAN], [1.0, 1.0]]),
            Err(Error::NotFinite)
        );
        type V = VelocityCurve<f64, 4>;
        assert_eq!(V::new(&[[0.0, 1.0], [0.5, 1.0]]), Err(Error::KeyOutOfRange));
        assert_eq!(V::new(&[[0.1, 1.0], [1.0, 1.0]]), Err(Error::KeyOutOfRange));
        assert_eq!(V::new(&[[0.0, 1.0], [1.0, -1.0]]), Err(Error::ZeroDistance));
        assert_eq!(
            V::new(&[[0.0, -1.0], [1.0, -1.0]]),
            Err(Error::ZeroDistance)
        );
        assert_eq!(
            V::new(&[[0.0, 1.0], [0.0, 1.0], [1.0, 1.0]]),
            Err(Error::KeysOutOfOrder)
        );
    }

    #[test]
    fn keyed_handles_the_notes_cases() {
        // Starts and ends abruptly: nonzero velocity at both ends.
        let e = Keyed::<f64, 4>::new(&[[0.0, 0.0], [1.0, 1.0]]).unwrap();
        assert_eq!(e.eval(0.0).vel, 1.0);
        assert_eq!(e.eval(1.0).vel, 1.0);
        // Stalls: equal s keys hold exactly still between them.
        let e = Keyed::<f64, 4>::new(&[[0.0, 0.0], [0.4, 0.5], [0.6, 0.5], [1.0, 1.0]]).unwrap();
        for i in 0..=20 {
            let t = 0.4 + 0.2 * i as f64 / 20.0;
            assert!((e.pos(t) - 0.5).abs() < 1e-15);
        }
        // Starts partway and reaches the end before t = 1.
        let e = Keyed::<f64, 4>::new(&[[0.0, 0.3], [0.7, 1.0]]).unwrap();
        assert_eq!(e.pos(0.0), 0.3);
        assert_eq!(e.pos(0.85), 1.0);
        assert_eq!(e.eval(0.85).vel, 0.0);
        // Waits before starting and does not reach the end.
        let e = Keyed::<f64, 4>::new(&[[0.3, 0.0], [1.0, 0.8]]).unwrap();
        assert_eq!(e.eval(0.1), Sample::at_rest(0.0));
        assert_eq!(e.pos(1.0), 0.8);
        // Backs up: the curve goes down between keys and never below the lower key.
        let e = Keyed::<f64, 4>::new(&[[0.0, 0.0], [0.5, 0.8], [0.7, 0.4], [1.0, 1.0]]).unwrap();
        assert!(e.eval(0.6).vel < 0.0);
        for i in 0..=100 {
            let t = 0.5 + 0.2 * i as f64 / 100.0;
            let s = e.pos(t);
            assert!((0.4..=0.8).contains(&s), "{t} {s}");
        }
    }

    #[test]
    fn velocity_curve_integrates_exactly() {
        // Constant velocity 3 → after scaling, linear.
        let e = VelocityCurve::<f64, 2>::new(&[[0.0, 3.0], [1.0, 3.0]]).unwrap();
        assert_eq!(e.area(), 3.0);
        for i in 0..=10 {
            let t = i as f64 / 10.0;
            assert!((e.pos(t) - t).abs() < 1e-15);
        }
        // Ramp v = t: area 1/2, s = t².
        let e = VelocityCurve::<f64, 2>::new(&[[0.0, 0.0], [1.0, 1.0]]).unwrap();
        for i in 0..=10 {
            let t = i as f64 / 10.0;
            assert!((e.pos(t) - t * t).abs() < 1e-15);
        }
        // Backing up: negative velocity moves s below 0 before returning.
        let e = VelocityCurve::<f64, 4>::new(&[[0.0, -1.0], [0.25, -1.0], [0.5, 3.0], [1.0, 3.0]])
            .unwrap();
        assert!(e.pos(0.25) < 0.0);
        assert_eq!(e.pos(1.0), 1.0);
    }

    proptest! {
        #[test]
        fn piecewise_sine_is_monotone_and_bounded(k1 in 0.0..=1.0f64, k2f in 0.0..=1.0f64) {
            let k2 = k1 + (1.0 - k1) * k2f;
            let e = PiecewiseSine::new(k1, k2).unwrap();
            let mut prev = 0.0;
            for i in 0..=400 {
                let s = e.eval(i as f64 / 400.0);
                prop_assert!(s.pos >= prev - 1e-15 && s.pos <= 1.0 + 1e-15);
                prop_assert!(s.vel >= -1e-12);
                prev = s.pos;
            }
            prop_assert_eq!(e.pos(1.0), 1.0);
        }

        #[test]
        fn const_accel_is_monotone_with_closed_form_peak(t1 in 0.0..=1.0f64, t2f in 0.0..=1.0f64) {
            let t2 = t1 + (1.0 - t1) * t2f;
            let e = ConstAccel::new(t1, t2).unwrap();
            let mut prev = 0.0;
            for i in 0..=400 {
                let s = e.eval(i as f64 / 400.0);
                prop_assert!(s.pos >= prev - 1e-15);
                prop_assert!(s.vel <= 2.0 / (1.0 + t2 - t1) + 1e-12);
                prev = s.pos;
            }
            prop_assert_eq!(e.pos(1.0), 1.0);
        }

        #[test]
        fn keyed_never_overshoots(ss in proptest::collection::vec(0.0..=1.0f64, 2..10)) {
            let n = ss.len();
            let keys: std::vec::Vec<[f64; 2]> =
                ss.iter().enumerate().map(|(i, &s)| [i as f64 / (n - 1) as f64, s]).collect();
            let e = Keyed::<f64, 10>::new(&keys).unwrap();
            for w in keys.windows(2) {
                let (lo, hi) = (w[0][1].min(w[1][1]), w[0][1].max(w[1][1]));
                for j in 0..=50 {
                    let t = w[0][0] + (w[1][0] - w[0][0]) * j as f64 / 50.0;
                    let s = e.pos(t);
                    prop_assert!(s >= lo - 1e-12 && s <= hi + 1e-12, "t={} s={} [{}, {}]", t, s, lo, hi);
                }
            }
            // Monotone data gives a monotone curve.
            let mut sorted = ss.clone();
            sorted.sort_by(f64::total_cmp);
            let keys: std::vec::Vec<[f64; 2]> =
                sorted.iter().enumerate().map(|(i, &s)| [i as f64 / (n - 1) as f64, s]).collect();
            let e = Keyed::<f64, 10>::new(&keys).unwrap();
            let mut prev = f64::NEG_INFINITY;
            for j in 0..=500 {
                let s = e.pos(j as f64 / 500.0);
                prop_assert!(s >= prev - 1e-12);
                prev = s;
            }
        }

        #[test]
        fn evaluation_never_panics_and_stays_finite(t in proptest::num::f64::ANY, k1 in 0.0..=1.0f64) {
            let e = PiecewiseSine::new(k1 * 0.5, 0.5 + k1 * 0.5).unwrap();
            let s = e.eval(t);
            prop_assert!(s.pos.is_finite() && s.vel.is_finite() && s.acc.is_finite());
            let c = ConstAccel::new(k1 * 0.5, 0.5 + k1 * 0.5).unwrap().eval(t);
            prop_assert!(c.pos.is_finite() && c.vel.is_finite());
        }
    }
}
