//! The closed-form eases: linear, sine, cubic, piecewise sine with a
//! constant-speed middle (k1, k2), constant acceleration (t1, t2), and
//! half-sine acceleration (t1, t2).

use super::*;

/// Constant speed: `s = t`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiecewiseSine<F> {
    pub(crate) k1: F,
    pub(crate) k2: F,
    pub(crate) inv_f: F,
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
    pub(crate) fn piece(&self, t: F) -> Sample<F> {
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstAccel<F> {
    pub(crate) t1: F,
    pub(crate) t2: F,
    pub(crate) v0: F,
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
    pub(crate) fn piece(&self, t: F) -> Sample<F> {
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

/// Half-sine acceleration up to `t1`, constant speed, and the mirror image
/// from `t2`: the normalized shape of a rest-to-rest time-optimal move
/// with [`crate::AccelShape::Sine`], as a closed form.
///
/// With `V = 2/(1 + t2 − t1)` (each ramp covers `V·k/2` over its length
/// `k`, as with constant acceleration), on the ramp up `v = V·(1 −
/// cos(πt/t1))/2`, `s = (V/2)·(t − (t1/π)·sin(πt/t1))`, `a =
/// (π/2)·(V/t1)·sin(πt/t1)`: no step in acceleration anywhere.
///
/// ```
/// use servoease::{Ease, SineAccel};
/// let e = SineAccel::new(0.25_f64, 0.75)?;
/// assert_eq!(e.eval(0.0).acc, 0.0);
/// assert!((e.eval(0.5).vel - e.peak_velocity()).abs() < 1e-12);
/// assert_eq!(e.eval(1.0).pos, 1.0);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineAccel<F> {
    pub(crate) t1: F,
    pub(crate) t2: F,
    pub(crate) v0: F,
}

impl<F: Float> SineAccel<F> {
    /// An ease that speeds up until `t1` and slows down from `t2`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::OutOfRange`] unless `0 ≤ t1, t2 ≤ 1`,
    /// [`Error::ParametersOutOfOrder`] if `t1 > t2`.
    pub fn new(t1: F, t2: F) -> Result<Self, Error> {
        let c = ConstAccel::new(t1, t2)?;
        Ok(SineAccel {
            t1: c.t1,
            t2: c.t2,
            v0: c.v0,
        })
    }

    /// End of the speed-up.
    pub fn t1(&self) -> F {
        self.t1
    }

    /// Start of the slow-down.
    pub fn t2(&self) -> F {
        self.t2
    }

    /// The cruise (and peak) velocity `V = 2 / (1 + t2 − t1)`.
    pub fn peak_velocity(&self) -> F {
        self.v0
    }
}

impl<F: Float> Ease<F> for SineAccel<F> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let (t1, t2, v0) = (self.t1, self.t2, self.v0);
        // A ramp of length k at r into it: position, speed, acceleration.
        let ramp = |r: F, k: F| {
            let w = F::PI / k;
            let (sin, cos) = (w * r).sin_cos();
            (
                F::HALF * v0 * (r - sin / w),
                F::HALF * v0 * (F::ONE - cos),
                F::HALF * v0 * w * sin,
            )
        };
        let s = if t <= t1 && t1 > F::ZERO {
            let (p, v, a) = ramp(t, t1);
            Sample::new(p, v, a)
        } else if t <= t2 {
            Sample::new(v0 * (F::HALF * t1 + t - t1), v0, F::ZERO)
        } else {
            let (p, v, a) = ramp(F::ONE - t, F::ONE - t2);
            Sample::new(F::ONE - p, v, -a)
        };
        exact_end(t, s)
    }
}
