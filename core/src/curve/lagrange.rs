//! Lagrange interpolation through keys, one polynomial over all of them.

use super::*;

/// The Lagrange polynomial through `n` points at uniform parameters
/// `u_j = j / (n − 1)` (Parent, "Lagrange Polynomial":
/// `P(u) = Σ y_j Π_{k≠j} (u − u_k)/(u_j − u_k)`).
///
/// Stored in Newton's divided-difference form, which is the same polynomial
/// and is evaluated with its derivatives by Horner's rule. Global control:
/// moving one point changes the whole curve, and with many points it
/// oscillates near the ends (Runge's phenomenon).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Lagrange<F, const D: usize, const N: usize> {
    /// `(u_j, Newton coefficient j)`.
    pub(crate) terms: Vec<(F, [F; D]), N>,
}

impl<F: Float, const D: usize, const N: usize> Lagrange<F, D, N> {
    /// The polynomial through `points` (at least 2, at most `N`).
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`], [`Error::NotFinite`].
    pub fn new(points: &[[F; D]]) -> Result<Self, Error> {
        const {
            assert!(
                N >= 2,
                "a Lagrange polynomial needs a capacity of at least 2"
            )
        };
        check_points(points, 2, N, false)?;
        let last = F::from_usize(points.len() - 1);
        let mut terms: Vec<(F, [F; D]), N> = Vec::new();
        for (j, p) in points.iter().enumerate() {
            let u = F::from_usize(j) / last;
            terms.push((u, *p)).map_err(|_| Error::TooManyKeys)?;
        }
        // Divided differences in place, from the back: after pass k, term i
        // (i ≥ k) holds f[u_{i−k}, …, u_i].
        for k in 1..terms.len() {
            for i in (k..terms.len()).rev() {
                let (Some(&(ui, ci)), Some(&(_, cp)), Some(&(uk, _))) =
                    (terms.get(i), terms.get(i - 1), terms.get(i - k))
                else {
                    continue;
                };
                let c = scale(sub(ci, cp), F::ONE / (ui - uk));
                if let Some(t) = terms.get_mut(i) {
                    t.1 = c;
                }
            }
        }
        Ok(Lagrange { terms })
    }
}

impl<F: Float, const D: usize, const N: usize> Curve<F, D> for Lagrange<F, D, N> {
    fn eval(&self, u: F) -> CurvePoint<F, D> {
        let u = u.clamp(F::ZERO, F::ONE);
        let (mut p, mut d1, mut d2) = ([F::ZERO; D], [F::ZERO; D], [F::ZERO; D]);
        // Newton form: c0 + (u−u0)(c1 + (u−u1)(c2 + …)), differentiated.
        for &(uj, cj) in self.terms.iter().rev() {
            let x = u - uj;
            d2 = add(scale(d2, x), scale(d1, F::TWO));
            d1 = add(scale(d1, x), p);
            p = add(scale(p, x), cj);
        }
        CurvePoint { pos: p, d1, d2 }
    }
}
