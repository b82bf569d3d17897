//! Space curves `p = P(u)`: cubic segments by basis matrix, piecewise
//! splines over a fixed capacity of keys, and the Lagrange polynomial.
//!
//! Parent, "Curve Formulations": a cubic segment is `P(u) = [u³ u² u 1]·M·B`
//! for a basis matrix `M` and geometry `B`, with
//! `P'(u) = [3u² 2u 1 0]·M·B` and `P''(u) = [6u 2 0 0]·M·B` ("Frenet Frame
//! tangent & curvature vector"). Points are `[F; D]` for any dimension `D`.
//!
//! ```
//! use servoease::{Curve, Spline};
//! // Catmull-Rom through four points in the plane.
//! let c = Spline::<f64, 2, 8>::catmull_rom(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])?;
//! assert_eq!(c.point(0.0), [0.0, 0.0]);
//! assert_eq!(c.point(1.0), [3.0, 1.0]);
//! let third = c.point(1.0 / 3.0);
//! assert!((third[0] - 1.0).abs() < 1e-12 && (third[1] - 1.0).abs() < 1e-12);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::error::Error;
use crate::vector::{add, all_finite, axpy, scale, sub};
use heapless::Vec;

mod any;
mod lagrange;
mod segment;
mod spline;
pub use any::AnyCurve;
pub use lagrange::*;
pub use segment::*;
pub use spline::*;

/// Position, first and second derivative with respect to the parameter.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint<F, const D: usize> {
    /// `P(u)`
    pub pos: [F; D],
    /// `P'(u)`
    pub d1: [F; D],
    /// `P''(u)`
    pub d2: [F; D],
}

/// A parametric curve on `u` in `[0, 1]` (clamped; NaN taken as 0).
pub trait Curve<F: Float, const D: usize> {
    /// Position and derivatives at `u`.
    fn eval(&self, u: F) -> CurvePoint<F, D>;

    /// `P(u)`.
    fn point(&self, u: F) -> [F; D] {
        self.eval(u).pos
    }

    /// `P'(u)`.
    fn deriv(&self, u: F) -> [F; D] {
        self.eval(u).d1
    }

    /// How many smooth pieces of equal width in `u` the curve is made of:
    /// derivatives may jump where they meet, at `u = k / pieces()`. Numeric
    /// integration splits there.
    fn pieces(&self) -> usize {
        1
    }

    /// Piece `i` (of [`Curve::pieces`]) as a cubic segment in its own
    /// parameter `t ∈ [0, 1]`, `u = (i + t)/pieces()`, where every piece is
    /// a polynomial of degree at most 3; `None` (the default) otherwise.
    /// Arc length then works on the polynomial directly, with an error
    /// model fitted to cubics ([`crate::arclen::adaptive_gauss`]).
    fn cubic_piece(&self, i: usize) -> Option<CubicSegment<F, D>> {
        let _ = i;
        None
    }
}

impl<F: Float, const D: usize, C: Curve<F, D> + ?Sized> Curve<F, D> for &C {
    fn eval(&self, u: F) -> CurvePoint<F, D> {
        (**self).eval(u)
    }
    fn point(&self, u: F) -> [F; D] {
        (**self).point(u)
    }
    fn deriv(&self, u: F) -> [F; D] {
        (**self).deriv(u)
    }
    fn pieces(&self) -> usize {
        (**self).pieces()
    }
    fn cubic_piece(&self, i: usize) -> Option<CubicSegment<F, D>> {
        (**self).cubic_piece(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::diff;
    use proptest::prelude::*;

    fn close<const D: usize>(a: [f64; D], b: [f64; D], tol: f64) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
    }

    #[test]
    fn bezier_matches_bernstein() {
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 2.0, 0.5],
            [3.0, -1.0, 2.0],
            [4.0, 0.0, 1.0],
        ];
        let seg = CubicSegment::bezier(p).unwrap();
        for i in 0..=20 {
            let u = i as f64 / 20.0;
            let v = 1.0 - u;
            let w = [v * v * v, 3.0 * u * v * v, 3.0 * u * u * v, u * u * u];
            let mut want = [0.0; 3];
            for k in 0..4 {
                for d in 0..3 {
                    want[d] += w[k] * p[k][d];
                }
            }
            assert!(close(seg.point(u), want, 1e-14));
        }
    }

    #[test]
    fn hermite_meets_its_points_and_tangents() {
        let seg = CubicSegment::hermite([1.0, 2.0], [4.0, -1.0], [3.0, 0.0], [0.0, -2.0]).unwrap();
        assert_eq!(seg.point(0.0), [1.0, 2.0]);
        assert!(close(seg.point(1.0), [4.0, -1.0], 1e-15));
        assert!(close(seg.deriv(0.0), [3.0, 0.0], 1e-15));
        assert!(close(seg.deriv(1.0), [0.0, -2.0], 1e-15));
    }

    #[test]
    fn derivatives_match_numeric_ones_for_every_kind() {
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 2.0, 0.5],
            [3.0, -1.0, 2.0],
            [4.0, 0.0, 1.0],
            [6.0, 1.0, -1.0],
            [7.0, 3.0, 0.0],
            [8.0, 2.0, 2.0],
        ];
        let tcb = [Tcb {
            tension: 0.3,
            continuity: -0.2,
            bias: 0.5,
        }; 7];
        let curves: [(&str, &dyn Curve<f64, 3>); 5] = [
            (
                "catmull-rom",
                &Spline::<f64, 3, 8>::catmull_rom(&pts).unwrap(),
            ),
            ("b-spline", &Spline::<f64, 3, 8>::b_spline(&pts).unwrap()),
            ("bezier", &Spline::<f64, 3, 8>::bezier(&pts).unwrap()),
            ("tcb", &Spline::<f64, 3, 8>::tcb(&pts, &tcb).unwrap()),
            ("lagrange", &Lagrange::<f64, 3, 8>::new(&pts).unwrap()),
        ];
        for (name, c) in curves {
            let n = c.pieces() as f64;
            for i in 1..200 {
                let u = i as f64 / 200.0;
                if ((u * n).round() - u * n).abs() < 1e-3 {
                    continue; // piece boundary
                }
                let e = c.eval(u);
                for d in 0..3 {
                    let num = diff(|x| c.point(x)[d], u, 1e-6);
                    assert!(
                        (num - e.d1[d]).abs() < 1e-5 * (1.0 + e.d1[d].abs()),
                        "{name} P' at {u}"
                    );
                    let num2 = diff(|x| c.deriv(x)[d], u, 1e-6);
                    assert!(
                        (num2 - e.d2[d]).abs() < 1e-4 * (1.0 + e.d2[d].abs()),
                        "{name} P'' at {u}"
                    );
                }
                assert_eq!(e.d1, c.deriv(u));
                assert_eq!(e.pos, c.point(u));
            }
        }
    }

    #[test]
    fn interpolating_splines_pass_through_keys_with_continuous_tangents() {
        let pts = [[0.0, 0.0], [1.0, 2.0], [3.0, -1.0], [4.0, 0.0], [6.0, 1.0]];
        let cr = Spline::<f64, 2, 8>::catmull_rom(&pts).unwrap();
        let tcb0 = Spline::<f64, 2, 8>::tcb(&pts, &[Tcb::default(); 5]).unwrap();
        let lag = Lagrange::<f64, 2, 8>::new(&pts).unwrap();
        for (i, p) in pts.iter().enumerate() {
            let u = i as f64 / 4.0;
            assert!(close(cr.point(u), *p, 1e-14));
            assert!(close(tcb0.point(u), *p, 1e-14));
            assert!(close(lag.point(u), *p, 1e-12));
        }
        // TCB with zero parameters is Catmull-Rom.
        for i in 0..=100 {
            let u = i as f64 / 100.0;
            assert!(close(tcb0.point(u), cr.point(u), 1e-14));
        }
        // C1 at interior keys, and the phantom-point end tangent is along the end chord.
        for i in 1..4 {
            let u = i as f64 / 4.0;
            assert!(close(cr.deriv(u - 1e-12), cr.deriv(u + 1e-12), 1e-6));
        }
        let t0 = cr.deriv(0.0);
        // Phantom p(-1) = 2p0 - p1: tangent (p1 - p(-1))/2 = p1 - p0, times 4 segments.
        assert!(close(t0, [4.0, 8.0], 1e-14));
        // Uniform B-spline: C2, and passes through (p0 + 4p1 + p2)/6.
        let bs = Spline::<f64, 2, 8>::b_spline(&pts).unwrap();
        let want = [(0.0 + 4.0 * 1.0 + 3.0) / 6.0, (0.0 + 8.0 - 1.0) / 6.0];
        assert!(close(bs.point(0.0), want, 1e-14));
        for i in 1..2 {
            let u = i as f64 / 2.0;
            assert!(close(bs.eval(u - 1e-12).d2, bs.eval(u + 1e-12).d2, 1e-6));
        }
        // TCB tension 1 gives zero tangents at the keys.
        let tight = Spline::<f64, 2, 8>::tcb(
            &pts,
            &[Tcb {
                tension: 1.0,
                ..Tcb::default()
            }; 5],
        )
        .unwrap();
        assert!(close(tight.deriv(0.25 + 1e-12), [0.0, 0.0], 1e-9));
    }

    #[test]
    fn construction_validates() {
        type S = Spline<f64, 2, 4>;
        assert_eq!(S::polyline(&[[0.0, 0.0]]), Err(Error::TooFewKeys));
        assert_eq!(S::catmull_rom(&[[0.0, 0.0]; 5]), Err(Error::TooManyKeys));
        assert_eq!(
            S::catmull_rom(&[[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]),
            Err(Error::DuplicateKeys)
        );
        assert_eq!(
            S::polyline(&[[0.0, f64::NAN], [1.0, 0.0]]),
            Err(Error::NotFinite)
        );
        assert_eq!(
            S::b_spline(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
            Err(Error::TooFewKeys)
        );
        assert_eq!(S::b_spline(&[[1.0, 1.0]; 4]), Err(Error::DuplicateKeys));
        assert_eq!(
            Spline::<f64, 2, 8>::bezier(&[[0.0, 0.0]; 5]),
            Err(Error::LengthMismatch)
        );
        assert_eq!(S::bezier(&[[1.0, 1.0]; 4]), Err(Error::DuplicateKeys));
        // Repeated Bezier control points are fine (zero end tangent).
        assert!(S::bezier(&[[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]).is_ok());
        assert_eq!(
            S::hermite(&[[0.0, 0.0], [1.0, 0.0]], &[[1.0, 0.0]; 3]),
            Err(Error::LengthMismatch)
        );
        assert_eq!(
            S::tcb(&[[0.0, 0.0], [1.0, 0.0]], &[Tcb::default(); 1]),
            Err(Error::LengthMismatch)
        );
        assert_eq!(
            Lagrange::<f64, 2, 2>::new(&[[0.0, 0.0]; 3]),
            Err(Error::TooManyKeys)
        );
    }

    proptest! {
        #[test]
        fn catmull_rom_interpolates_random_keys(pts in proptest::collection::vec((-100.0..100.0f64, -100.0..100.0f64), 2..12)) {
            let pts: std::vec::Vec<[f64; 2]> = pts.into_iter().map(|(x, y)| [x, y]).collect();
            prop_assume!(pts.windows(2).all(|w| w[0] != w[1]));
            let c = Spline::<f64, 2, 12>::catmull_rom(&pts).unwrap();
            let n = (pts.len() - 1) as f64;
            for (i, p) in pts.iter().enumerate() {
                prop_assert!(close(c.point(i as f64 / n), *p, 1e-9));
            }
            // Evaluation anywhere is finite and never panics.
            for u in [-1.0, f64::NAN, 2.0, 0.5] {
                prop_assert!(c.eval(u).pos.iter().all(|x| x.is_finite()));
            }
        }
    }
}
