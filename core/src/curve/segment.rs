//! Cubic segments by basis matrix: `P(u) = [u³ u² u 1]·M·G` (Parent,
//! "Interpolating Values"), with the Hermite, Bézier, Catmull-Rom and
//! uniform B-spline bases.

use super::*;

/// A 4×4 basis matrix, row by row, as printed in the notes.
pub type Basis = [[f64; 4]; 4];

/// Hermite: geometry `[p_i, p_i+1, p'_i, p'_i+1]` (Parent, "Hermite").
pub const HERMITE: Basis = [
    [2.0, -2.0, 1.0, 1.0],
    [-3.0, 3.0, -2.0, -1.0],
    [0.0, 0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0, 0.0],
];

/// Cubic Bezier: geometry the four control points. The notes print the
/// first row as `1 3 −3 1`; the Bernstein expansion of
/// `(1−u)³p0 + 3u(1−u)²p1 + 3u²(1−u)p2 + u³p3` gives `−1 3 −3 1`, which is
/// what this is (the test `bezier_matches_bernstein` checks it).
pub const BEZIER: Basis = [
    [-1.0, 3.0, -3.0, 1.0],
    [3.0, -6.0, 3.0, 0.0],
    [-3.0, 3.0, 0.0, 0.0],
    [1.0, 0.0, 0.0, 0.0],
];

/// Catmull-Rom / blended parabolas: geometry `[p_i−1, p_i, p_i+1, p_i+2]`
/// (Parent, "Blended Parabolas/Catmull-Rom").
pub const CATMULL_ROM: Basis = [
    [-0.5, 1.5, -1.5, 0.5],
    [1.0, -2.5, 2.0, -0.5],
    [-0.5, 0.0, 0.5, 0.0],
    [0.0, 1.0, 0.0, 0.0],
];

/// Uniform cubic B-spline: geometry four consecutive control points; the
/// curve approximates them (Foley et al., *Computer Graphics*, eq. 11.32).
pub const B_SPLINE: Basis = [
    [-1.0 / 6.0, 3.0 / 6.0, -3.0 / 6.0, 1.0 / 6.0],
    [3.0 / 6.0, -6.0 / 6.0, 3.0 / 6.0, 0.0],
    [-3.0 / 6.0, 0.0, 3.0 / 6.0, 0.0],
    [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0, 0.0],
];

/// One cubic segment `P(u) = a·u³ + b·u² + c·u + d`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubicSegment<F, const D: usize> {
    /// `[a, b, c, d]`, the rows of `M·B`.
    pub(crate) coeffs: [[F; D]; 4],
}

impl<F: Float, const D: usize> CubicSegment<F, D> {
    /// `M·B` for a basis matrix and geometry.
    ///
    /// # Errors
    /// [`Error::NotFinite`] if a geometry coordinate is not finite.
    pub fn from_basis(m: &Basis, geometry: [[F; D]; 4]) -> Result<Self, Error> {
        if !geometry.iter().all(all_finite) {
            return Err(Error::NotFinite);
        }
        let coeffs = m.map(|row| {
            row.iter()
                .zip(&geometry)
                .fold([F::ZERO; D], |acc, (&w, g)| axpy(acc, *g, F::from_f64(w)))
        });
        Ok(CubicSegment { coeffs })
    }

    /// Hermite segment from `p0` to `p1` with tangents `t0`, `t1`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn hermite(p0: [F; D], p1: [F; D], t0: [F; D], t1: [F; D]) -> Result<Self, Error> {
        Self::from_basis(&HERMITE, [p0, p1, t0, t1])
    }

    /// Cubic Bezier segment with control points `p`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn bezier(p: [[F; D]; 4]) -> Result<Self, Error> {
        Self::from_basis(&BEZIER, p)
    }

    /// Straight segment from `p0` to `p1`, at constant speed in `u`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn line(p0: [F; D], p1: [F; D]) -> Result<Self, Error> {
        let d = sub(p1, p0);
        Self::hermite(p0, p1, d, d)
    }

    /// The coefficients `[a, b, c, d]` of `a·u³ + b·u² + c·u + d`.
    pub fn coeffs(&self) -> &[[F; D]; 4] {
        &self.coeffs
    }
}

impl<F: Float, const D: usize> Curve<F, D> for CubicSegment<F, D> {
    #[inline]
    fn eval(&self, u: F) -> CurvePoint<F, D> {
        let u = u.clamp(F::ZERO, F::ONE);
        let [a, b, c, d] = self.coeffs;
        let three = F::from_f64(3.0);
        let six = F::from_f64(6.0);
        // Horner: ((a u + b) u + c) u + d
        let pos = axpy(c, axpy(b, a, u), u);
        let pos = axpy(d, pos, u);
        // [3u² 2u 1 0]·M·B and [6u 2 0 0]·M·B
        let d1 = axpy(axpy(c, b, F::TWO * u), a, three * u * u);
        let d2 = axpy(scale(b, F::TWO), a, six * u);
        CurvePoint { pos, d1, d2 }
    }

    #[inline]
    fn deriv(&self, u: F) -> [F; D] {
        let u = u.clamp(F::ZERO, F::ONE);
        let [a, b, c, _] = self.coeffs;
        axpy(axpy(c, b, F::TWO * u), a, F::from_f64(3.0) * u * u)
    }

    #[inline]
    fn point(&self, u: F) -> [F; D] {
        let u = u.clamp(F::ZERO, F::ONE);
        let [a, b, c, d] = self.coeffs;
        axpy(d, axpy(c, axpy(b, a, u), u), u)
    }

    fn cubic_piece(&self, i: usize) -> Option<CubicSegment<F, D>> {
        (i == 0).then_some(*self)
    }
}
