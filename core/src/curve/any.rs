//! `AnyCurve`: any of the crate's curves, for code that picks one at run
//! time (a motion file's path moves), as `AnyEase` is for eases.

use super::{CubicSegment, Curve, CurvePoint, Lagrange, Spline};
use crate::Float;

/// Any of the crate's curves in `D` dimensions over at most `N` keys.
///
/// ```
/// use servoease::{AnyCurve, Curve, Spline};
/// let c: AnyCurve<f64, 2, 8> =
///     AnyCurve::Spline(Spline::catmull_rom(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])?);
/// assert_eq!(c.point(1.0), [2.0, 0.0]);
/// assert_eq!(c.pieces(), 2);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum AnyCurve<F, const D: usize, const N: usize> {
    /// One cubic segment.
    Segment(CubicSegment<F, D>),
    /// A piecewise spline ([`Spline`]).
    Spline(Spline<F, D, N>),
    /// A Lagrange polynomial ([`Lagrange`]).
    Lagrange(Lagrange<F, D, N>),
}

impl<F: Float, const D: usize, const N: usize> Curve<F, D> for AnyCurve<F, D, N> {
    fn eval(&self, u: F) -> CurvePoint<F, D> {
        match self {
            AnyCurve::Segment(c) => c.eval(u),
            AnyCurve::Spline(c) => c.eval(u),
            AnyCurve::Lagrange(c) => c.eval(u),
        }
    }

    fn point(&self, u: F) -> [F; D] {
        match self {
            AnyCurve::Segment(c) => c.point(u),
            AnyCurve::Spline(c) => c.point(u),
            AnyCurve::Lagrange(c) => c.point(u),
        }
    }

    fn deriv(&self, u: F) -> [F; D] {
        match self {
            AnyCurve::Segment(c) => c.deriv(u),
            AnyCurve::Spline(c) => c.deriv(u),
            AnyCurve::Lagrange(c) => c.deriv(u),
        }
    }

    fn pieces(&self) -> usize {
        match self {
            AnyCurve::Segment(c) => c.pieces(),
            AnyCurve::Spline(c) => c.pieces(),
            AnyCurve::Lagrange(c) => c.pieces(),
        }
    }

    fn cubic_piece(&self, i: usize) -> Option<CubicSegment<F, D>> {
        match self {
            AnyCurve::Segment(c) => c.cubic_piece(i),
            AnyCurve::Spline(c) => c.cubic_piece(i),
            AnyCurve::Lagrange(c) => c.cubic_piece(i),
        }
    }
}
