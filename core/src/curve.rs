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

/// Position, first and second derivative with respect to the parameter.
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

/// One cubic segment `P(u) = a·u³ + b·u² + c·u + d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubicSegment<F, const D: usize> {
    /// `[a, b, c, d]`, the rows of `M·B`.
    coeffs: [[F; D]; 4],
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

/// Kochanek–Bartels parameters of one key: tension, continuity, bias, each
/// usually in `[-1, 1]`. All zero is Catmull-Rom.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tcb<F> {
    /// Tension: 1 tightens (shorter tangents), −1 slackens.
    pub tension: F,
    /// Continuity: nonzero breaks tangent continuity at the key.
    pub continuity: F,
    /// Bias: positive leans toward the incoming chord, negative outgoing.
    pub bias: F,
}

/// Which construction a [`Spline`] was built with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SplineKind {
    /// Straight segments between the keys.
    Polyline,
    /// Hermite segments with given tangents.
    Hermite,
    /// Cubic Bezier segments sharing end points.
    Bezier,
    /// Catmull-Rom through the keys.
    CatmullRom,
    /// Uniform cubic B-spline approximating the control points.
    BSpline,
    /// Kochanek–Bartels (TCB) through the keys.
    Tcb,
}

/// A piecewise cubic over a fixed capacity of `N` keys, with one global
/// parameter `u` in `[0, 1]` over the whole spline: segment `i` of `n` covers
/// `u` in `[i/n, (i+1)/n]`, and derivatives are with respect to the global
/// `u` (the segment's own derivatives times `n`, `n²`).
///
/// # End segments
/// Catmull-Rom and Kochanek–Bartels need a point before the first key and
/// after the last; they use the phantom points `p(−1) = 2·p0 − p1` and
/// `p(n) = 2·p(n−1) − p(n−2)`, which continue the end chords straight, so the
/// end tangents point along the first and last chords.
///
/// # Duplicate keys
/// Interpolating splines (polyline, Catmull-Rom, TCB, Hermite) reject two
/// equal consecutive keys ([`Error::DuplicateKeys`]): the segment between
/// them would have zero length and an undefined direction, which breaks
/// arc-length reparameterization and frames. Bezier control points and
/// B-spline control points may repeat (that is how a Bezier gets a zero end
/// tangent, and how a B-spline is pulled through a point), but a segment
/// whose four points are all equal is rejected.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline<F, const D: usize, const N: usize> {
    kind: SplineKind,
    segments: Vec<CubicSegment<F, D>, N>,
}

fn check_points<F: Float, const D: usize>(
    points: &[[F; D]],
    min: usize,
    cap: usize,
    distinct: bool,
) -> Result<(), Error> {
    if points.len() < min {
        return Err(Error::TooFewKeys);
    }
    if points.len() > cap {
        return Err(Error::TooManyKeys);
    }
    if !points.iter().all(all_finite) {
        return Err(Error::NotFinite);
    }
    if distinct && points.windows(2).any(|w| w.first() == w.get(1)) {
        return Err(Error::DuplicateKeys);
    }
    Ok(())
}

impl<F: Float, const D: usize, const N: usize> Spline<F, D, N> {
    fn from_segments(
        kind: SplineKind,
        segs: impl Iterator<Item = Result<CubicSegment<F, D>, Error>>,
    ) -> Result<Self, Error> {
        const { assert!(N >= 2, "a spline needs a capacity of at least 2 keys") };
        let mut segments = Vec::new();
        for s in segs {
            segments.push(s?).map_err(|_| Error::TooManyKeys)?;
        }
        if segments.is_empty() {
            return Err(Error::TooFewKeys);
        }
        Ok(Spline { kind, segments })
    }

    /// Straight segments through `points` (at least 2).
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`], [`Error::NotFinite`],
    /// [`Error::DuplicateKeys`].
    pub fn polyline(points: &[[F; D]]) -> Result<Self, Error> {
        check_points(points, 2, N, true)?;
        let segs = points.windows(2).map(|w| match w {
            [a, b] => CubicSegment::line(*a, *b),
            _ => Err(Error::TooFewKeys),
        });
        Self::from_segments(SplineKind::Polyline, segs)
    }

    /// Hermite segments through `points` with a tangent at each.
    ///
    /// # Errors
    /// As [`Spline::polyline`], and [`Error::LengthMismatch`] if the counts of
    /// points and tangents differ.
    pub fn hermite(points: &[[F; D]], tangents: &[[F; D]]) -> Result<Self, Error> {
        check_points(points, 2, N, true)?;
        check_points(tangents, 2, N, false)?;
        if points.len() != tangents.len() {
            return Err(Error::LengthMismatch);
        }
        let segs = points
            .windows(2)
            .zip(tangents.windows(2))
            .map(|(p, t)| match (p, t) {
                ([p0, p1], [t0, t1]) => CubicSegment::hermite(*p0, *p1, *t0, *t1),
                _ => Err(Error::TooFewKeys),
            });
        Self::from_segments(SplineKind::Hermite, segs)
    }

    /// Cubic Bezier segments: `3k + 1` control points, consecutive segments
    /// sharing an end point. `N` bounds the number of control points.
    ///
    /// # Errors
    /// [`Error::TooFewKeys`] (fewer than 4), [`Error::LengthMismatch`] (not
    /// `3k + 1`), [`Error::TooManyKeys`], [`Error::NotFinite`],
    /// [`Error::DuplicateKeys`] (a segment of four equal points).
    pub fn bezier(points: &[[F; D]]) -> Result<Self, Error> {
        check_points(points, 4, N, false)?;
        if points.len() % 3 != 1 {
            return Err(Error::LengthMismatch);
        }
        let segs = points.windows(4).step_by(3).map(|w| match w {
            [a, b, c, d] if a == b && b == c && c == d => Err(Error::DuplicateKeys),
            [a, b, c, d] => CubicSegment::bezier([*a, *b, *c, *d]),
            _ => Err(Error::TooFewKeys),
        });
        Self::from_segments(SplineKind::Bezier, segs)
    }

    /// Catmull-Rom through `points` (at least 2), with phantom end points.
    ///
    /// # Errors
    /// As [`Spline::polyline`].
    pub fn catmull_rom(points: &[[F; D]]) -> Result<Self, Error> {
        check_points(points, 2, N, true)?;
        let segs = quads_with_phantoms(points).map(|g| CubicSegment::from_basis(&CATMULL_ROM, g));
        Self::from_segments(SplineKind::CatmullRom, segs)
    }

    /// Uniform cubic B-spline over `points` (at least 4 control points; the
    /// curve has `n − 3` segments and in general passes through none of
    /// them).
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`], [`Error::NotFinite`],
    /// [`Error::DuplicateKeys`] (four equal consecutive points).
    pub fn b_spline(points: &[[F; D]]) -> Result<Self, Error> {
        check_points(points, 4, N, false)?;
        let segs = points.windows(4).map(|w| match w {
            [a, b, c, d] if a == b && b == c && c == d => Err(Error::DuplicateKeys),
            [a, b, c, d] => CubicSegment::from_basis(&B_SPLINE, [*a, *b, *c, *d]),
            _ => Err(Error::TooFewKeys),
        });
        Self::from_segments(SplineKind::BSpline, segs)
    }

    /// Kochanek–Bartels through `points` with per-key tension, continuity
    /// and bias (`params` as long as `points`).
    ///
    /// Kochanek & Bartels, "Interpolating Splines with Local Tension,
    /// Continuity, and Bias Control", SIGGRAPH 1984, eqs. 8–9: with
    /// `dᵢ⁻ = pᵢ − pᵢ₋₁` and `dᵢ⁺ = pᵢ₊₁ − pᵢ`, the tangent leaving key `i` is
    /// `(1−t)(1+c)(1+b)/2·dᵢ⁻ + (1−t)(1−c)(1−b)/2·dᵢ⁺` and the one arriving at
    /// it `(1−t)(1−c)(1+b)/2·dᵢ⁻ + (1−t)(1+c)(1−b)/2·dᵢ⁺`; each segment is
    /// Hermite. Phantom end points as for Catmull-Rom.
    ///
    /// # Errors
    /// As [`Spline::polyline`]; [`Error::LengthMismatch`] if `params` is not as
    /// long as `points`, [`Error::NotFinite`] for a non-finite parameter.
    pub fn tcb(points: &[[F; D]], params: &[Tcb<F>]) -> Result<Self, Error> {
        check_points(points, 2, N, true)?;
        if params.len() != points.len() {
            return Err(Error::LengthMismatch);
        }
        if params
            .iter()
            .any(|p| !(p.tension.is_finite() && p.continuity.is_finite() && p.bias.is_finite()))
        {
            return Err(Error::NotFinite);
        }
        let tangents = |g: [[F; D]; 3], p: &Tcb<F>| -> ([F; D], [F; D]) {
            let [prev, cur, next] = g;
            let (din, dout) = (sub(cur, prev), sub(next, cur));
            let (one, h) = (F::ONE, F::HALF);
            let k = (one - p.tension) * h;
            let (c, b) = (p.continuity, p.bias);
            let leave = axpy(
                scale(din, k * (one + c) * (one + b)),
                dout,
                k * (one - c) * (one - b),
            );
            let arrive = axpy(
                scale(din, k * (one - c) * (one + b)),
                dout,
                k * (one + c) * (one - b),
            );
            (leave, arrive)
        };
        let segs = quads_with_phantoms(points)
            .zip(params.windows(2))
            .map(|(g, w)| match (g, w) {
                ([a, b, c, d], [pb, pc]) => {
                    let (leave_b, _) = tangents([a, b, c], pb);
                    let (_, arrive_c) = tangents([b, c, d], pc);
                    CubicSegment::hermite(b, c, leave_b, arrive_c)
                }
                _ => Err(Error::TooFewKeys),
            });
        Self::from_segments(SplineKind::Tcb, segs)
    }

    /// How the spline was built.
    pub fn kind(&self) -> SplineKind {
        self.kind
    }

    /// The segments, each on its own `u` in `[0, 1]`.
    pub fn segments(&self) -> &[CubicSegment<F, D>] {
        &self.segments
    }

    /// Which segment a global `u` falls in, and the local parameter there.
    pub fn locate(&self, u: F) -> (usize, F) {
        let n = self.segments.len();
        let nf = F::from_usize(n);
        let x = u.clamp(F::ZERO, F::ONE) * nf;
        let i = x.floor().to_f64();
        // i is in [0, n]; the end belongs to the last segment.
        let i = if i >= (n as f64) - 1.0 {
            n - 1
        } else {
            i as usize
        };
        (i, x - F::from_usize(i))
    }
}

/// `[p(i−1), p(i), p(i+1), p(i+2)]` for each segment `i`, with the phantom
/// points `2·p0 − p1` and `2·p(n−1) − p(n−2)` at the ends.
fn quads_with_phantoms<F: Float, const D: usize>(
    points: &[[F; D]],
) -> impl Iterator<Item = [[F; D]; 4]> + '_ {
    let n = points.len();
    let at = move |i: isize| -> [F; D] {
        let get = |k: usize| points.get(k).copied().unwrap_or([F::ZERO; D]);
        if i < 0 {
            sub(scale(get(0), F::TWO), get(1))
        } else if i as usize >= n {
            sub(scale(get(n - 1), F::TWO), get(n.saturating_sub(2)))
        } else {
            get(i as usize)
        }
    };
    (0..n.saturating_sub(1) as isize).map(move |i| [at(i - 1), at(i), at(i + 1), at(i + 2)])
}

impl<F: Float, const D: usize, const N: usize> Curve<F, D> for Spline<F, D, N> {
    fn eval(&self, u: F) -> CurvePoint<F, D> {
        let (i, local) = self.locate(u);
        let n = F::from_usize(self.segments.len());
        match self.segments.get(i) {
            Some(seg) => {
                let p = seg.eval(local);
                CurvePoint {
                    pos: p.pos,
                    d1: scale(p.d1, n),
                    d2: scale(p.d2, n * n),
                }
            }
            None => CurvePoint {
                pos: [F::ZERO; D],
                d1: [F::ZERO; D],
                d2: [F::ZERO; D],
            },
        }
    }

    fn deriv(&self, u: F) -> [F; D] {
        let (i, local) = self.locate(u);
        let n = F::from_usize(self.segments.len());
        self.segments
            .get(i)
            .map_or([F::ZERO; D], |s| scale(s.deriv(local), n))
    }

    fn point(&self, u: F) -> [F; D] {
        let (i, local) = self.locate(u);
        self.segments
            .get(i)
            .map_or([F::ZERO; D], |s| s.point(local))
    }

    fn pieces(&self) -> usize {
        self.segments.len()
    }

    fn cubic_piece(&self, i: usize) -> Option<CubicSegment<F, D>> {
        self.segments.get(i).copied()
    }
}

/// The Lagrange polynomial through `n` points at uniform parameters
/// `u_j = j / (n − 1)` (Parent, "Lagrange Polynomial":
/// `P(u) = Σ y_j Π_{k≠j} (u − u_k)/(u_j − u_k)`).
///
/// Stored in Newton's divided-difference form, which is the same polynomial
/// and is evaluated with its derivatives by Horner's rule. Global control:
/// moving one point changes the whole curve, and with many points it
/// oscillates near the ends (Runge's phenomenon).
#[derive(Debug, Clone, PartialEq)]
pub struct Lagrange<F, const D: usize, const N: usize> {
    /// `(u_j, Newton coefficient j)`.
    terms: Vec<(F, [F; D]), N>,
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
