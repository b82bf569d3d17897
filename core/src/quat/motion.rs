//! `OrientationMotion`: an orientation spline traversed at an angular
//! speed that follows an ease, through an arc-length table on the sphere.

use super::*;

/// Orientation along an [`OrientationSpline`] over a duration, with the
/// rotation angle following an ease: equal steps of the ease are equal
/// angles turned ([`crate::Linear`] gives constant angular speed).
///
/// A table of `T` entries of the turned angle against `u` (built by
/// supersampling at the given accuracy) plays the part the arc-length table
/// plays for positions.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct OrientationMotion<F, E, const N: usize, const T: usize = 64> {
    pub(crate) spline: OrientationSpline<F, N>,
    pub(crate) table: ArcLengthTable<F, T>,
    pub(crate) ease: E,
    pub(crate) duration: F,
}

impl<F: Float, E: Ease<F>, const N: usize, const T: usize> OrientationMotion<F, E, N, T> {
    /// Motion along `spline` over `duration` seconds with the angle turned
    /// following `ease`.
    ///
    /// # Errors
    /// [`Error::NonPositiveDuration`], [`Error::ZeroDistance`] if the spline
    /// does not turn at all.
    pub fn new(spline: OrientationSpline<F, N>, ease: E, duration: F) -> Result<Self, Error> {
        let duration = positive_duration(duration)?;
        let acc = F::from_f64(if F::EPSILON.to_f64() > 1e-10 {
            1e-5
        } else {
            1e-9
        });
        let table = ArcLengthTable::new(&OnSphere(&spline), Method::Supersample(acc))?;
        Ok(OrientationMotion {
            spline,
            table,
            ease,
            duration,
        })
    }

    /// The total angle turned along the spline, in radians.
    pub fn total_angle(&self) -> F {
        F::TWO * self.table.total()
    }
}

impl<F: Float, E: Ease<F>, const N: usize, const T: usize> Profile<F>
    for OrientationMotion<F, E, N, T>
{
    type Output = Quat<F>;

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> Quat<F> {
        let s = self
            .ease
            .eval(t.clamp(F::ZERO, self.duration) / self.duration);
        self.spline.eval(self.table.u_at(s.pos))
    }
}
