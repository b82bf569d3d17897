//! Piecewise splines over fixed-capacity keys: polyline, Hermite, Bézier,
//! Catmull-Rom, uniform B-spline and Kochanek–Bartels (TCB).

use super::*;

/// Kochanek–Bartels parameters of one key: tension, continuity, bias, each
/// usually in `[-1, 1]`. All zero is Catmull-Rom.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Spline<F, const D: usize, const N: usize> {
    pub(crate) kind: SplineKind,
    pub(crate) segments: Vec<CubicSegment<F, D>, N>,
}

pub(crate) fn check_points<F: Float, const D: usize>(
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
    pub(crate) fn from_segments(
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
pub(crate) fn quads_with_phantoms<F: Float, const D: usize>(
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
