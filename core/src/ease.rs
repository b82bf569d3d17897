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

/// Position, velocity and acceleration at one instant.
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

/// Constant speed: `s = t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Linear;

impl<F: Float> Ease<F> for Linear {
    #[inline]
    fn eval(&self, t: F) -> Sample<F> {
        Sample::new(clamp_unit(t), F::ONE, F::ZERO)
    }
}

/// Sinusoidal ease-in/ease-out: `s = (sin(tπ − π/2) + 1) / 2`.
///
/// Parent, "Ease-in: Sinusoidal". Written as the equal `(1 − cos(πt)) / 2`,
/// whose derivatives are `v = (π/2)·sin(πt)` and `a = (π²/2)·cos(πt)`.
/// Velocity is zero at both ends, acceleration is not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sine;

impl<F: Float> Ease<F> for Sine {
    #[inline]
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let (sin, cos) = (F::PI * t).sin_cos();
        Sample::new(
            (F::ONE - cos) * F::HALF,
            F::FRAC_PI_2 * sin,
            F::HALF * F::PI * F::PI * cos,
        )
    }
}

/// Single cubic ease-in/ease-out: `s = −2t³ + 3t²`.
///
/// Parent, "Ease-in: Single Cubic"; `v = 6t − 6t²`, `a = 6 − 12t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cubic;

impl<F: Float> Ease<F> for Cubic {
    #[inline]
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let six = F::from_f64(6.0);
        Sample::new(
            t * t * (F::from_f64(3.0) - F::TWO * t),
            six * t * (F::ONE - t),
            six - F::from_f64(12.0) * t,
        )
    }
}

/// Piecewise sinusoidal ease: a quarter-sine ease-in up to `k1`, constant
/// velocity from `k1` to `k2`, a quarter-sine ease-out after `k2`.
///
/// Parent, "Ease-in: Piecewise Sinusoidal", normalized by
/// `f = k1·2/π + k2 − k1 + (1 − k2)·2/π`:
///
/// - `t ≤ k1`: `s = k1·(2/π)·(sin(tπ/(2k1) − π/2) + 1) / f`. The notes print
///   this piece without the `+ 1`, which would make `s(0) = −k1·(2/π)/f`; the
///   `+ 1` is what makes `s(0) = 0` and `s(k1)` meet the middle piece. Written
///   as `k1·(2/π)·(1 − cos(tπ/(2k1))) / f`, `v = sin(tπ/(2k1)) / f`.
/// - `k1 < t ≤ k2`: `s = (k1·2/π + t − k1) / f`, `v = 1/f`.
/// - `t > k2`: `s = (k1·2/π + k2 − k1 + (1 − k2)·(2/π)·sin(π(t − k2)/(2(1 − k2)))) / f`,
///   computed as `1 − (1 − k2)·(2/π)·(1 − cos(x)) / f` with
///   `x = π(1 − t)/(2(1 − k2))` so that `s(1) = 1` exactly; `v = sin(x)/f`.
///
/// `k1 = 0` means no ease-in (the motion starts at full speed), `k2 = 1` no
/// ease-out, `k1 = k2` no constant-speed middle. The acceleration jumps at
/// `t = 0` and `t = 1` (from 0 to `π/(2·k1·f)`); use [`Sine`] or
/// [`crate::TimeOptimal::sine`] for acceleration that starts from zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiecewiseSine<F> {
    k1: F,
    k2: F,
    inv_f: F,
}

impl<F: Float> PiecewiseSine<F> {
    /// An ease with ease-in until `k1` and ease-out from `k2`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::OutOfRange`] unless
    /// `0 ≤ k1, k2 ≤ 1`, [`Error::ParametersOutOfOrder`] if `k1 > k2`.
    pub fn new(k1: F, k2: F) -> Result<Self, Error> {
        let (k1, k2) = (unit(k1)?, unit(k2)?);
        if k1 > k2 {
            return Err(Error::ParametersOutOfOrder);
        }
        let two_over_pi = F::ONE / F::FRAC_PI_2;
        let f = k1 * two_over_pi + k2 - k1 + (F::ONE - k2) * two_over_pi;
        Ok(PiecewiseSine {
            k1,
            k2,
            inv_f: F::ONE / f,
        })
    }

    /// End of the ease-in.
    pub fn k1(&self) -> F {
        self.k1
    }

    /// Start of the ease-out.
    pub fn k2(&self) -> F {
        self.k2
    }

    /// The constant velocity of the middle piece, `1/f`, which is also the
    /// peak velocity.
    pub fn peak_velocity(&self) -> F {
        self.inv_f
    }
}

impl<F: Float> Ease<F> for PiecewiseSine<F> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        exact_end(t, self.piece(t))
    }
}

impl<F: Float> PiecewiseSine<F> {
    #[inline]
    fn piece(&self, t: F) -> Sample<F> {
        let (k1, k2, inv_f) = (self.k1, self.k2, self.inv_f);
        let two_over_pi = F::ONE / F::FRAC_PI_2;
        if t <= k1 && k1 > F::ZERO {
            let w = F::FRAC_PI_2 / k1;
            let (sin, cos) = (t * w).sin_cos();
            Sample::new(
                k1 * two_over_pi * (F::ONE - cos) * inv_f,
                sin * inv_f,
                w * cos * inv_f,
            )
        } else if t <= k2 {
            Sample::new((k1 * two_over_pi + t - k1) * inv_f, inv_f, F::ZERO)
        } else {
            // Here k2 < t <= 1, so 1 - k2 > 0.
            let rest = F::ONE - k2;
            let w = F::FRAC_PI_2 / rest;
            let (sin, cos) = ((F::ONE - t) * w).sin_cos();
            Sample::new(
                F::ONE - rest * two_over_pi * (F::ONE - cos) * inv_f,
                sin * inv_f,
                -w * cos * inv_f,
            )
        }
    }
}

/// Constant-acceleration ease: accelerate uniformly until `t1`, hold the
/// velocity `v0` until `t2`, decelerate uniformly to rest at `t = 1`.
///
/// Parent, "Ease-in: Constant Acceleration", with `v0 = 2 / (1 + t2 − t1)` so
/// that the area under the velocity trapezoid, `s(1)`, is 1:
///
/// - `t ≤ t1`: `s = v0·t²/(2·t1)`, `v = v0·t/t1`, `a = v0/t1`;
/// - `t1 < t ≤ t2`: `s = v0·t1/2 + v0·(t − t1)`, `v = v0`;
/// - `t > t2`: `s = v0·t1/2 + v0·(t2 − t1) + v0·(1 − (t − t2)/(2(1 − t2)))·(t − t2)`,
///   computed as the equal `1 − v0·(1 − t)²/(2(1 − t2))`; `v = v0·(1 − t)/(1 − t2)`.
///
/// `t1 = 0` starts at full speed, `t2 = 1` stops abruptly; `t1 = 0, t2 = 1` is
/// [`Linear`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstAccel<F> {
    t1: F,
    t2: F,
    v0: F,
}

impl<F: Float> ConstAccel<F> {
    /// An ease that accelerates until `t1` and decelerates from `t2`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::OutOfRange`] unless `0 ≤ t1, t2 ≤ 1`,
    /// [`Error::ParametersOutOfOrder`] if `t1 > t2`.
    pub fn new(t1: F, t2: F) -> Result<Self, Error> {
        let (t1, t2) = (unit(t1)?, unit(t2)?);
        if t1 > t2 {
            return Err(Error::ParametersOutOfOrder);
        }
        Ok(ConstAccel {
            t1,
            t2,
            v0: F::TWO / (F::ONE + t2 - t1),
        })
    }

    /// End of the acceleration phase.
    pub fn t1(&self) -> F {
        self.t1
    }

    /// Start of the deceleration phase.
    pub fn t2(&self) -> F {
        self.t2
    }

    /// The cruise (and peak) velocity `v0 = 2 / (1 + t2 − t1)`.
    pub fn peak_velocity(&self) -> F {
        self.v0
    }
}

impl<F: Float> Ease<F> for ConstAccel<F> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        exact_end(t, self.piece(t))
    }
}

impl<F: Float> ConstAccel<F> {
    #[inline]
    fn piece(&self, t: F) -> Sample<F> {
        let (t1, t2, v0) = (self.t1, self.t2, self.v0);
        if t <= t1 && t1 > F::ZERO {
            let a = v0 / t1;
            Sample::new(F::HALF * a * t * t, a * t, a)
        } else if t <= t2 {
            Sample::new(v0 * (F::HALF * t1 + t - t1), v0, F::ZERO)
        } else {
            let rest = F::ONE - t2;
            let d = v0 / rest;
            let r = F::ONE - t;
            Sample::new(F::ONE - F::HALF * d * r * r, d * r, -d)
        }
    }
}

/// Which interval of the strictly increasing times `ts` holds `t`.
///
/// `Before` if `t < ts[0]`, `After` if `t > ts[last]`, else `In(i)` with
/// `ts[i] ≤ t ≤ ts[i + 1]`.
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

fn check_times<F: Float>(keys: &[[F; 2]], min: usize, cap: usize) -> Result<(), Error> {
    if keys.len() < min {
        return Err(Error::TooFewKeys);
    }
    if keys.len() > cap {
        return Err(Error::TooManyKeys);
    }
    let mut prev: Option<F> = None;
    for &[t, v] in keys {
        finite(t)?;
        finite(v)?;
        if !(F::ZERO..=F::ONE).contains(&t) {
            return Err(Error::KeyOutOfRange);
        }
        if prev.is_some_and(|p| t <= p) {
            return Err(Error::KeysOutOfOrder);
        }
        prev = Some(t);
    }
    Ok(())
}

/// A distance-time curve through user keys `(t, s)`, interpolated by a
/// monotone cubic so that it never overshoots between keys.
///
/// The tangents follow Fritsch & Carlson, "Monotone Piecewise Cubic
/// Interpolation", SIAM J. Numer. Anal. 17 (1980): secants
/// `δk = (s(k+1) − sk)/(t(k+1) − tk)`, interior tangents the mean of the
/// neighbouring secants (zero where they differ in sign or either is zero),
/// end tangents the end secants, then each pair scaled by `3/√(α² + β²)`
/// where `α² + β² > 9`. Each interval is a cubic Hermite segment, so between
/// two keys `s` stays between their values: the notes' cases all work
/// (Parent, "Working with time-distance curves"): start and end abruptly
/// (nonzero end tangents), back up (a lower `s` after a higher one), stall
/// (two equal `s`), start partway (first `s > 0`), and wait before starting
/// (first key at `t > 0`).
///
/// Keys need not start at `t = 0` nor end at `t = 1`: before the first key
/// `s` holds the first key's value, after the last it holds the last's, at
/// rest. Keys must have `t` strictly increasing in `[0, 1]` and `s` in
/// `[0, 1]`. `N` is the capacity.
///
/// ```
/// use servoease::{Ease, Keyed};
/// // Wait until t = 0.2, back up a little at t = 0.6, arrive at t = 1.
/// let ease = Keyed::<f64, 8>::new(&[[0.0, 0.0], [0.2, 0.0], [0.5, 0.6], [0.6, 0.5], [1.0, 1.0]])?;
/// assert_eq!(ease.pos(0.1), 0.0);
/// assert_eq!(ease.pos(0.5), 0.6);
/// assert!(ease.pos(0.55) <= 0.6 && ease.pos(0.55) >= 0.5);
/// # Ok::<(), servoease::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Keyed<F, const N: usize> {
    /// Per key `[t, s, ds/dt, c2, c3]`: the interval from this key to the
    /// next is `s + m·τ + c2·τ² + c3·τ³` with `τ = t' − t` (zero for the
    /// last key), so evaluation needs no division.
    keys: Vec<[F; 5], N>,
}

impl<F: Float, const N: usize> Keyed<F, N> {
    /// A monotone cubic through `keys`, each `[t, s]`.
    ///
    /// # Errors
    /// [`Error::TooFewKeys`] (fewer than 2), [`Error::TooManyKeys`] (more than
    /// `N`), [`Error::NotFinite`], [`Error::KeyOutOfRange`] (`t` or `s`
    /// outside `[0, 1]`), [`Error::KeysOutOfOrder`] (`t` not strictly
    /// increasing).
    pub fn new(keys: &[[F; 2]]) -> Result<Self, Error> {
        const { assert!(N >= 2, "a keyed ease needs a capacity of at least 2 keys") };
        check_times(keys, 2, N)?;
        if keys.iter().any(|&[_, s]| !(F::ZERO..=F::ONE).contains(&s)) {
            return Err(Error::KeyOutOfRange);
        }
        let mut out: Vec<[F; 5], N> = Vec::new();
        // Secant of the interval starting at key i, if any.
        let secant = |i: usize| -> Option<F> {
            let [t0, s0] = *keys.get(i)?;
            let [t1, s1] = *keys.get(i + 1)?;
            Some((s1 - s0) / (t1 - t0))
        };
        for (i, &[t, s]) in keys.iter().enumerate() {
            let before = i.checked_sub(1).and_then(secant);
            let after = secant(i);
            let m = match (before, after) {
                (Some(a), Some(b)) if a * b > F::ZERO => (a + b) * F::HALF,
                (Some(_), Some(_)) => F::ZERO,
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => F::ZERO,
            };
            out.push([t, s, m, F::ZERO, F::ZERO])
                .map_err(|_| Error::TooManyKeys)?;
        }
        // Fritsch–Carlson step 5: keep (α, β) inside the circle of radius 3.
        for i in 0..out.len().saturating_sub(1) {
            let Some(delta) = secant(i) else { break };
            let (Some(&[_, _, m0, ..]), Some(&[_, _, m1, ..])) = (out.get(i), out.get(i + 1))
            else {
                break;
            };
            let (m0, m1) = if delta == F::ZERO {
                (F::ZERO, F::ZERO)
            } else {
                let (alpha, beta) = (m0 / delta, m1 / delta);
                let r2 = alpha * alpha + beta * beta;
                if r2 > F::from_f64(9.0) {
                    let tau = F::from_f64(3.0) / r2.sqrt();
                    (tau * alpha * delta, tau * beta * delta)
                } else {
                    (m0, m1)
                }
            };
            if let Some(k) = out.get_mut(i) {
                k[2] = m0;
            }
            if let Some(k) = out.get_mut(i + 1) {
                k[2] = m1;
            }
        }
        // Power-basis coefficients of each Hermite interval.
        for i in 0..out.len().saturating_sub(1) {
            let (Some(&[t0, s0, m0, ..]), Some(&[t1, s1, m1, ..])) = (out.get(i), out.get(i + 1))
            else {
                break;
            };
            let h = t1 - t0;
            let delta = (s1 - s0) / h;
            let c2 = (F::from_f64(3.0) * delta - F::TWO * m0 - m1) / h;
            let c3 = (m0 + m1 - F::TWO * delta) / (h * h);
            if let Some(k) = out.get_mut(i) {
                k[3] = c2;
                k[4] = c3;
            }
        }
        Ok(Keyed { keys: out })
    }

    /// The keys as `(t, s, ds/dt)`, tangents included.
    pub fn keys(&self) -> impl Iterator<Item = (F, F, F)> + '_ {
        self.keys.iter().map(|&[t, s, m, ..]| (t, s, m))
    }
}

impl<F: Float, const N: usize> Ease<F> for Keyed<F, N> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let keys = self.keys.as_slice();
        match locate(keys, |k| k[0], t) {
            Span::Before => Sample::at_rest(keys.first().map_or(F::ZERO, |k| k[1])),
            Span::After => Sample::at_rest(keys.last().map_or(F::ONE, |k| k[1])),
            Span::In(i) => {
                let Some(&[t0, c0, c1, c2, c3]) = keys.get(i) else {
                    return Sample::at_rest(F::ZERO);
                };
                let x = t - t0;
                let three = F::from_f64(3.0);
                let mut s = Sample::new(
                    c0 + x * (c1 + x * (c2 + x * c3)),
                    c1 + x * (F::TWO * c2 + three * x * c3),
                    F::TWO * c2 + F::from_f64(6.0) * x * c3,
                );
                // A key's own value exactly, not through rounding.
                if let Some(&[t1, s1, ..]) = keys.get(i + 1)
                    && t >= t1
                {
                    s.pos = s1;
                }
                s
            }
        }
    }
}

/// A velocity-time curve: user keys `(t, v)`, piecewise linear, integrated
/// exactly and scaled so that the distance covered, the signed area under
/// the curve, is 1.
///
/// Parent, "Arbitrary Speed Control": "enforce total distance covered
/// (signed area under the curve) equal to one". With `A = ∫₀¹ v dt`,
/// `S(t) = ∫₀ᵗ v dt / A`, velocity `v(t)/A` and acceleration the slope over
/// `A`. Negative velocity means backing up, so `s` may leave `[0, 1]` between
/// the ends when the keys back up past the start or run past the end.
///
/// The first key must be at `t = 0` and the last at `t = 1`, with `t`
/// strictly increasing; the area must be positive.
///
/// ```
/// use servoease::{Ease, VelocityCurve};
/// // A triangle of velocity: the constant-acceleration ease with t1 = t2 = 0.5.
/// let ease = VelocityCurve::<f64, 4>::new(&[[0.0, 0.0], [0.5, 1.0], [1.0, 0.0]])?;
/// assert_eq!(ease.eval(0.5).vel, 2.0);
/// assert!((ease.pos(0.5) - 0.5).abs() < 1e-15);
/// # Ok::<(), servoease::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityCurve<F, const N: usize> {
    /// `[t, v, ∫₀ᵗ v]` for each key, unscaled.
    keys: Vec<[F; 3], N>,
    inv_area: F,
}

impl<F: Float, const N: usize> VelocityCurve<F, N> {
    /// A piecewise-linear velocity curve through `keys`, each `[t, v]`.
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`], [`Error::NotFinite`],
    /// [`Error::KeyOutOfRange`] (a `t` outside `[0, 1]`, or the keys not
    /// starting at 0 and ending at 1), [`Error::KeysOutOfOrder`],
    /// [`Error::ZeroDistance`] (signed area zero or negative).
    pub fn new(keys: &[[F; 2]]) -> Result<Self, Error> {
        const {
            assert!(
                N >= 2,
                "a velocity curve needs a capacity of at least 2 keys"
            )
        };
        check_times(keys, 2, N)?;
        let spans = keys.first().is_some_and(|k| k[0] == F::ZERO)
            && keys.last().is_some_and(|k| k[0] == F::ONE);
        if !spans {
            return Err(Error::KeyOutOfRange);
        }
        let mut out: Vec<[F; 3], N> = Vec::new();
        let mut area = F::ZERO;
        let mut prev: Option<[F; 2]> = None;
        for &[t, v] in keys {
            if let Some([t0, v0]) = prev {
                // Trapezoid: exact for a linear segment.
                area += (t - t0) * (v0 + v) * F::HALF;
            }
            out.push([t, v, area]).map_err(|_| Error::TooManyKeys)?;
            prev = Some([t, v]);
        }
        if finite(area)? <= F::ZERO {
            return Err(Error::ZeroDistance);
        }
        Ok(VelocityCurve {
            keys: out,
            inv_area: F::ONE / area,
        })
    }

    /// The signed area under the keys before scaling: the factor by which
    /// velocities were divided.
    pub fn area(&self) -> F {
        F::ONE / self.inv_area
    }
}

impl<F: Float, const N: usize> Ease<F> for VelocityCurve<F, N> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let keys = self.keys.as_slice();
        let k = self.inv_area;
        let (i, last) = match locate(keys, |k| k[0], t) {
            Span::In(i) => (i, false),
            // Clamped t only reaches these at the ends; the last key gives
            // the exact end value.
            Span::After | Span::Before => (keys.len().saturating_sub(2), true),
        };
        let (Some(&[t0, v0, s0]), Some(&[t1, v1, s1])) = (keys.get(i), keys.get(i + 1)) else {
            return Sample::at_rest(F::ZERO);
        };
        let slope = (v1 - v0) / (t1 - t0);
        if last || t >= t1 {
            return Sample::new(s1 * k, v1 * k, slope * k);
        }
        let tau = t - t0;
        Sample::new(
            (s0 + v0 * tau + F::HALF * slope * tau * tau) * k,
            (v0 + slope * tau) * k,
            slope * k,
        )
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
        ease_suite_f32("linear", &Linear);
        ease_suite_f32("sine", &Sine);
        ease_suite_f32("cubic", &Cubic);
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
