//! `ArcLengthTable`: `U(s)` from a table of arc length, for constant
//! speed along a curve.

use super::*;

/// A table of `N` pairs `(u, s)`, `u` at equal steps over `[0, 1]` and `s`
/// the arc length from `u = 0` normalized by the total (which is kept), so
/// that `u = U(s)` can be looked up without integrating: binary search and
/// interpolation, optionally refined by Newton's method on the curve.
///
/// Parent, "Reparameterizing by Arc Length - supersample": "build table of
/// (parametric value, arc length) pairs … normalize total distance to 1.0".
///
/// Between entries `U(s)` is a cubic Hermite in `s` whose end slopes are
/// the exact `du/ds = L/|P'(u)|` at the entries (taken just inside the
/// interval, so a kink of a polyline does not leak across), limited to
/// three times the interval's secant slope (Fritsch–Carlson, so that it is
/// monotone even next to a cusp) and clamped to the bracketing entries;
/// where `|P'|` vanishes at an entry it falls back to linear interpolation. That costs a few multiplications over linear
/// interpolation and cuts the speed error by orders of magnitude (see
/// BENCHMARKS.md).
///
/// Memory: `3·N` floats plus the total.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct ArcLengthTable<F, const N: usize> {
    /// `s` at `u = i/(N−1)`, normalized.
    pub(crate) s: [F; N],
    /// `du/ds` at the start and end of the interval from entry `i`.
    pub(crate) du_ds: [[F; 2]; N],
    pub(crate) total: F,
    pub(crate) evaluations: u32,
}

impl<F: Float, const N: usize> ArcLengthTable<F, N> {
    /// Measures `curve` between consecutive entries by `method`.
    ///
    /// # Errors
    /// [`Error::ZeroDistance`] if the curve has no length, and the method's
    /// errors.
    pub fn new<const D: usize, C: Curve<F, D> + ?Sized>(
        curve: &C,
        method: Method<F>,
    ) -> Result<Self, Error> {
        const { assert!(N >= 2, "an arc-length table needs at least 2 entries") };
        let mut s = [F::ZERO; N];
        let last = F::from_usize(N - 1);
        let mut acc = F::ZERO;
        let mut evaluations = 0u32;
        let mut prev_u = F::ZERO;
        for (i, slot) in s.iter_mut().enumerate().skip(1) {
            let u = if i == N - 1 {
                F::ONE
            } else {
                F::from_usize(i) / last
            };
            let est = measure(curve, prev_u, u, method)?;
            acc += est.length;
            evaluations = evaluations.saturating_add(est.evaluations);
            *slot = acc;
            prev_u = u;
        }
        let total = finite(acc)?;
        if total <= F::ZERO {
            return Err(Error::ZeroDistance);
        }
        let inv = F::ONE / total;
        s.iter_mut().for_each(|x| *x *= inv);
        if let Some(x) = s.last_mut() {
            *x = F::ONE;
        }
        // du/ds = L/|P'| just inside each end of each interval.
        let mut du_ds = [[F::ZERO; 2]; N];
        let inset = F::from_f64(1e-9) / last;
        let slope = |u: F| {
            let speed = norm(curve.deriv(u));
            if speed > F::ZERO && speed.is_finite() {
                total / speed
            } else {
                F::ZERO
            }
        };
        for (i, m) in du_ds.iter_mut().enumerate().take(N - 1) {
            let ua = F::from_usize(i) / last;
            let ub = F::from_usize(i + 1) / last;
            // Fritsch–Carlson: slopes of at most three times the secant's
            // keep the cubic monotone inside its interval. Near a cusp
            // L/|P'| grows without bound, and the cubic would overshoot,
            // turn back and stall the motion.
            let ds = match (s.get(i), s.get(i + 1)) {
                (Some(&a), Some(&b)) => b - a,
                _ => F::ZERO,
            };
            let cap = if ds > F::ZERO {
                F::from_f64(3.0) / (last * ds)
            } else {
                F::ZERO
            };
            *m = [slope(ua + inset).min(cap), slope(ub - inset).min(cap)];
        }
        evaluations = evaluations.saturating_add(2 * u32::try_from(N - 1).unwrap_or(0));
        Ok(ArcLengthTable {
            s,
            du_ds,
            total,
            evaluations,
        })
    }

    /// Total arc length of the curve.
    pub fn total(&self) -> F {
        self.total
    }

    /// Curve evaluations spent building the table.
    pub fn evaluations(&self) -> u32 {
        self.evaluations
    }

    /// The `(u, s)` pairs.
    pub fn entries(&self) -> impl Iterator<Item = (F, F)> + '_ {
        let last = F::from_usize(N - 1);
        self.s
            .iter()
            .enumerate()
            .map(move |(i, &s)| (F::from_usize(i) / last, s))
    }

    /// Normalized arc length `s` at `u`, interpolated linearly in the table.
    pub fn s_at(&self, u: F) -> F {
        let last = F::from_usize(N - 1);
        let x = u.clamp(F::ZERO, F::ONE) * last;
        let i = (x.floor().to_f64() as usize).min(N - 2);
        let f = x - F::from_usize(i);
        match (self.s.get(i), self.s.get(i + 1)) {
            (Some(&a), Some(&b)) => a + (b - a) * f,
            _ => F::ONE,
        }
    }

    /// `u = U(s)` for normalized `s` (clamped to `[0, 1]`): binary search,
    /// then Hermite interpolation between the two entries.
    pub fn u_at(&self, s: F) -> F {
        let (u, _, _) = self.bracket(s);
        u
    }

    /// `U(s)` by plain linear interpolation between entries, for comparison.
    pub fn u_at_linear(&self, s: F) -> F {
        let s = s.clamp(F::ZERO, F::ONE);
        let (i, a, b, ua, ub) = self.find(s);
        let _ = i;
        let f = if b > a { (s - a) / (b - a) } else { F::ZERO };
        ua + (ub - ua) * f
    }

    /// `U(s)` with `U(s)` from the table refined by up to `iterations`
    /// Newton steps on the curve: `u ← u − (S(u) − s)/(|P'(u)|/L)`, where
    /// `S(u)` is the table entry below plus an 8-point Gauss integral from
    /// it (split at the curve's piece boundaries), kept within the
    /// bracketing entries.
    pub fn u_at_refined<const D: usize, C: Curve<F, D> + ?Sized>(
        &self,
        curve: &C,
        s: F,
        iterations: u32,
    ) -> F {
        let s = s.clamp(F::ZERO, F::ONE);
        let (mut u, (ua, sa), ub) = self.bracket(s);
        let inv_total = F::ONE / self.total;
        for _ in 0..iterations {
            // Split at piece boundaries: |P'| has a kink there.
            let part = by_piece(curve, ua, u, |a, b| Estimate {
                length: gauss_rule(GaussOrder::G8, a, b, |x| norm(curve.deriv(x))),
                evaluations: 0,
            });
            let here = sa + part.length * inv_total;
            let speed = norm(curve.deriv(u)) * inv_total;
            if speed <= F::ZERO {
                break;
            }
            let next = (u - (here - s) / speed).clamp(ua, ub);
            let done = (next - u).abs() <= F::EPSILON * F::from_f64(4.0);
            u = next;
            if done {
                break;
            }
        }
        u
    }

    /// `(i, s_i, s_i+1, u_i, u_i+1)` for the interval holding `s`.
    #[inline]
    pub(crate) fn find(&self, s: F) -> (usize, F, F, F, F) {
        let last = F::from_usize(N - 1);
        // First entry with s_i >= s, so the bracket is (i-1, i).
        let i = self.s.partition_point(|&x| x < s).clamp(1, N - 1) - 1;
        let a = self.s.get(i).copied().unwrap_or(F::ZERO);
        let b = self.s.get(i + 1).copied().unwrap_or(F::ONE);
        let ua = F::from_usize(i) / last;
        let ub = F::from_usize(i + 1) / last;
        (i, a, b, ua, ub)
    }

    /// `(u, (u_i, s_i), u_i+1)`: the interpolated `u` and its bracket.
    #[inline]
    pub(crate) fn bracket(&self, s: F) -> (F, (F, F), F) {
        let s = s.clamp(F::ZERO, F::ONE);
        let (i, a, b, ua, ub) = self.find(s);
        let h = b - a;
        if h <= F::ZERO {
            return (ua, (ua, a), ub);
        }
        let x = (s - a) / h;
        let [ma, mb] = self.du_ds.get(i).copied().unwrap_or([F::ZERO; 2]);
        let du = ub - ua;
        let u = if ma > F::ZERO && mb > F::ZERO {
            // Hermite basis on x in [0, 1] with tangents scaled by h.
            let (x2, x3) = (x * x, x * x * x);
            let three = F::from_f64(3.0);
            let h01 = three * x2 - F::TWO * x3;
            let h10 = x3 - F::TWO * x2 + x;
            let h11 = x3 - x2;
            ua + du * h01 + h * (ma * h10 + mb * h11)
        } else {
            ua + du * x
        };
        (u.clamp(ua, ub), (ua, a), ub)
    }
}
