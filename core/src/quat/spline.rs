//! Smooth orientation splines through keys: the quaternion Bézier
//! construction (`double`, `bisect`, a_n, b_n) with de Casteljau slerps.

use super::*;

/// A first-order continuous orientation curve through `N` keyframes at
/// most, by the notes' Bezier construction on the unit sphere.
///
/// Keys are first made consistent: each is replaced by whichever of `q`,
/// `−q` is closer to the one before. For segment `n` the control points are
/// `q_n, a_n, b_(n+1), q_(n+1)`, evaluated by de Casteljau with slerp, where
/// (Parent, "Bezier interpolation"):
///
/// - `a'_n = bisect(double(q_(n−1), q_n), q_(n+1))`, then
///   `a_n = slerp(q_n, a'_n, 1/3)`: the notes' figure places the control
///   point a third of the way; their printed formula stops at `a'_n`. (On a
///   flat space `a'_n = p_n + (p_(n+1) − p_(n−1))/2`, so the third makes
///   `a_n` the Catmull-Rom Bezier point, while `a'_n` itself would give
///   tangents three times too long.)
/// - `b_n = double(a_n, q_n)`: `a_n` reflected through `q_n`, so the curve
///   leaves `q_n` the way it arrived (C1).
/// - Ends: the phantom keys `q_(−1) = double(q_1, q_0)` and
///   `q_N = double(q_(N−2), q_(N−1))`, as the positional splines use
///   (`2·p0 − p1`), which makes the first and last segments start and end
///   heading toward their neighbouring key.
///
/// Note the notes' de Casteljau listing has a typo: `t23 = slerp(t2, t3)`,
/// not `slerp(t12, t23)`.
///
/// With two keys the curve is the slerp between them.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationSpline<F, const N: usize> {
    /// Per segment `[q_n, a_n, b_(n+1), q_(n+1)]`.
    pub(crate) segments: Vec<[Quat<F>; 4], N>,
}

impl<F: Float, const N: usize> OrientationSpline<F, N> {
    /// A spline through `keys` (at least 2, at most `N`; any nonzero length,
    /// normalized here).
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`], [`Error::NotFinite`],
    /// [`Error::ZeroDistance`] (a zero key), [`Error::DuplicateKeys`] (two
    /// consecutive keys of opposite rotation, where `bisect` is undefined).
    pub fn new(keys: &[Quat<F>]) -> Result<Self, Error> {
        const {
            assert!(
                N >= 2,
                "an orientation spline needs a capacity of at least 2"
            )
        };
        if keys.len() < 2 {
            return Err(Error::TooFewKeys);
        }
        if keys.len() > N {
            return Err(Error::TooManyKeys);
        }
        let mut q: Vec<Quat<F>, N> = Vec::new();
        for k in keys {
            let k = Quat::from_wxyz(k.to_array())?;
            let k = q.last().map_or(k, |p| k.closest_to(*p));
            q.push(k).map_err(|_| Error::TooManyKeys)?;
        }
        let n = q.len();
        let get = |i: usize| q.get(i).copied().unwrap_or_else(Quat::identity);
        let third = F::ONE / F::from_f64(3.0);
        // a_i for each key, from its neighbours (phantoms at the ends).
        let a_at = |i: usize| -> Result<Quat<F>, Error> {
            let prev = if i == 0 {
                Quat::double(get(1), get(0))
            } else {
                get(i - 1)
            };
            let next = if i + 1 == n {
                Quat::double(get(n - 2), get(n - 1))
            } else {
                get(i + 1)
            };
            let a = Quat::bisect(Quat::double(prev, get(i)), next).ok_or(Error::DuplicateKeys)?;
            Ok(get(i).slerp_raw(a, third))
        };
        let mut segments = Vec::new();
        for i in 0..n - 1 {
            let a = a_at(i)?;
            let b_next = Quat::double(a_at(i + 1)?, get(i + 1));
            segments
                .push([get(i), a, b_next, get(i + 1)])
                .map_err(|_| Error::TooManyKeys)?;
        }
        Ok(OrientationSpline { segments })
    }

    /// The orientation at global `u` in `[0, 1]` (clamped; segment `i` of
    /// `n` covers `[i/n, (i+1)/n]`).
    pub fn eval(&self, u: F) -> Quat<F> {
        let n = self.segments.len();
        let x = u.clamp(F::ZERO, F::ONE) * F::from_usize(n);
        let i = (x.floor().to_f64() as usize).min(n.saturating_sub(1));
        let t = x - F::from_usize(i);
        let Some(&[p0, p1, p2, p3]) = self.segments.get(i) else {
            return Quat::identity();
        };
        // de Casteljau with slerp.
        let (t1, t2, t3) = (
            p0.slerp_raw(p1, t),
            p1.slerp_raw(p2, t),
            p2.slerp_raw(p3, t),
        );
        let (t12, t23) = (t1.slerp_raw(t2, t), t2.slerp_raw(t3, t));
        t12.slerp_raw(t23, t)
    }

    /// Number of segments (keys − 1).
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }
}

/// An [`OrientationSpline`] seen as a curve on the unit sphere of R⁴, so an
/// [`ArcLengthTable`] over it is a table of rotation angle: the 4D arc
/// length is half the angle turned. `P'(u)` is by central differences.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub(crate) struct OnSphere<'a, F, const N: usize>(pub(crate) &'a OrientationSpline<F, N>);

impl<F: Float, const N: usize> Curve<F, 4> for OnSphere<'_, F, N> {
    fn eval(&self, u: F) -> CurvePoint<F, 4> {
        let h = F::EPSILON.sqrt().sqrt() * F::from_f64(0.1);
        let p = self.0.eval(u).to_array();
        let (lo, hi) = ((u - h).max(F::ZERO), (u + h).min(F::ONE));
        let (a, b) = (self.0.eval(lo).to_array(), self.0.eval(hi).to_array());
        let k = F::ONE / (hi - lo);
        let mut d1 = [F::ZERO; 4];
        for ((d, a), b) in d1.iter_mut().zip(a).zip(b) {
            *d = (b - a) * k;
        }
        CurvePoint {
            pos: p,
            d1,
            d2: [F::ZERO; 4],
        }
    }

    fn pieces(&self) -> usize {
        self.0.segment_count()
    }
}
