//! Velocity-time curves: piecewise-linear velocity keys, integrated and
//! scaled to cover unit distance.

use super::*;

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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityCurve<F, const N: usize> {
    /// `[t, v, ∫₀ᵗ v]` for each key, unscaled.
    pub(crate) keys: Vec<[F; 3], N>,
    pub(crate) inv_area: F,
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

    /// The keys as `(t, v)`, as given (unscaled): between two the
    /// velocity is linear and the position a quadratic.
    ///
    /// ```
    /// use servoease::VelocityCurve;
    /// let ease = VelocityCurve::<f64, 4>::new(&[[0.0, 0.0], [0.5, 1.0], [1.0, 0.0]])?;
    /// let times: Vec<f64> = ease.keys().map(|(t, _)| t).collect();
    /// assert_eq!(times, [0.0, 0.5, 1.0]);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    pub fn keys(&self) -> impl Iterator<Item = (F, F)> + '_ {
        self.keys.iter().map(|&[t, v, _]| (t, v))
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
