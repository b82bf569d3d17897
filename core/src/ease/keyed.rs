//! Keyed distance-time curves: a monotone cubic through `(t, s)` keys.

use super::*;

pub(crate) fn check_times<F: Float>(keys: &[[F; 2]], min: usize, cap: usize) -> Result<(), Error> {
    if keys.len() < min {
        return Err(Error::TooFewKeys);
    }
    if keys.len() > cap {
        return Err(Error::TooManyKeys);
    }
    let mut prev: Option<F> = None;
    for &[t, v] in keys {
        finite(t)?;
        finite(v)?;
        if !(F::ZERO..=F::ONE).contains(&t) {
            return Err(Error::KeyOutOfRange);
        }
        if prev.is_some_and(|p| t <= p) {
            return Err(Error::KeysOutOfOrder);
        }
        prev = Some(t);
    }
    Ok(())
}

/// A distance-time curve through user keys `(t, s)`, interpolated by a
/// monotone cubic so that it never overshoots between keys.
///
/// The tangents follow Fritsch & Carlson, "Monotone Piecewise Cubic
/// Interpolation", SIAM J. Numer. Anal. 17 (1980): secants
/// `δk = (s(k+1) − sk)/(t(k+1) − tk)`, interior tangents the mean of the
/// neighbouring secants (zero where they differ in sign or either is zero),
/// end tangents the end secants, then each pair scaled by `3/√(α² + β²)`
/// where `α² + β² > 9`. Each interval is a cubic Hermite segment, so between
/// two keys `s` stays between their values: the notes' cases all work
/// (Parent, "Working with time-distance curves"): start and end abruptly
/// (nonzero end tangents), back up (a lower `s` after a higher one), stall
/// (two equal `s`), start partway (first `s > 0`), and wait before starting
/// (first key at `t > 0`).
///
/// Keys need not start at `t = 0` nor end at `t = 1`: before the first key
/// `s` holds the first key's value, after the last it holds the last's, at
/// rest. Keys must have `t` strictly increasing in `[0, 1]` and `s` in
/// `[0, 1]`. `N` is the capacity.
///
/// ```
/// use servoease::{Ease, Keyed};
/// // Wait until t = 0.2, back up a little at t = 0.6, arrive at t = 1.
/// let ease = Keyed::<f64, 8>::new(&[[0.0, 0.0], [0.2, 0.0], [0.5, 0.6], [0.6, 0.5], [1.0, 1.0]])?;
/// assert_eq!(ease.pos(0.1), 0.0);
/// assert_eq!(ease.pos(0.5), 0.6);
/// assert!(ease.pos(0.55) <= 0.6 && ease.pos(0.55) >= 0.5);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Keyed<F, const N: usize> {
    /// Per key `[t, s, ds/dt, c2, c3]`: the interval from this key to the
    /// next is `s + m·τ + c2·τ² + c3·τ³` with `τ = t' − t` (zero for the
    /// last key), so evaluation needs no division.
    pub(crate) keys: Vec<[F; 5], N>,
}

impl<F: Float, const N: usize> Keyed<F, N> {
    /// A monotone cubic through `keys`, each `[t, s]`.
    ///
    /// # Errors
    /// [`Error::TooFewKeys`] (fewer than 2), [`Error::TooManyKeys`] (more than
    /// `N`), [`Error::NotFinite`], [`Error::KeyOutOfRange`] (`t` or `s`
    /// outside `[0, 1]`), [`Error::KeysOutOfOrder`] (`t` not strictly
    /// increasing).
    pub fn new(keys: &[[F; 2]]) -> Result<Self, Error> {
        const { assert!(N >= 2, "a keyed ease needs a capacity of at least 2 keys") };
        check_times(keys, 2, N)?;
        if keys.iter().any(|&[_, s]| !(F::ZERO..=F::ONE).contains(&s)) {
            return Err(Error::KeyOutOfRange);
        }
        let mut out: Vec<[F; 5], N> = Vec::new();
        // Secant of the interval starting at key i, if any.
        let secant = |i: usize| -> Option<F> {
            let [t0, s0] = *keys.get(i)?;
            let [t1, s1] = *keys.get(i + 1)?;
            Some((s1 - s0) / (t1 - t0))
        };
        for (i, &[t, s]) in keys.iter().enumerate() {
            let before = i.checked_sub(1).and_then(secant);
            let after = secant(i);
            let m = match (before, after) {
                (Some(a), Some(b)) if a * b > F::ZERO => (a + b) * F::HALF,
                (Some(_), Some(_)) => F::ZERO,
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => F::ZERO,
            };
            out.push([t, s, m, F::ZERO, F::ZERO])
                .map_err(|_| Error::TooManyKeys)?;
        }
        // Fritsch–Carlson step 5: keep (α, β) inside the circle of radius 3.
        for i in 0..out.len().saturating_sub(1) {
            let Some(delta) = secant(i) else { break };
            let (Some(&[_, _, m0, ..]), Some(&[_, _, m1, ..])) = (out.get(i), out.get(i + 1))
            else {
                break;
            };
            let (m0, m1) = if delta == F::ZERO {
                (F::ZERO, F::ZERO)
            } else {
                let (alpha, beta) = (m0 / delta, m1 / delta);
                let r2 = alpha * alpha + beta * beta;
                if r2 > F::from_f64(9.0) {
                    let tau = F::from_f64(3.0) / r2.sqrt();
                    (tau * alpha * delta, tau * beta * delta)
                } else {
                    (m0, m1)
                }
            };
            if let Some(k) = out.get_mut(i) {
                k[2] = m0;
            }
            if let Some(k) = out.get_mut(i + 1) {
                k[2] = m1;
            }
        }
        // Power-basis coefficients of each Hermite interval.
        for i in 0..out.len().saturating_sub(1) {
            let (Some(&[t0, s0, m0, ..]), Some(&[t1, s1, m1, ..])) = (out.get(i), out.get(i + 1))
            else {
                break;
            };
            let h = t1 - t0;
            let delta = (s1 - s0) / h;
            let c2 = (F::from_f64(3.0) * delta - F::TWO * m0 - m1) / h;
            let c3 = (m0 + m1 - F::TWO * delta) / (h * h);
            if let Some(k) = out.get_mut(i) {
                k[3] = c2;
                k[4] = c3;
            }
        }
        Ok(Keyed { keys: out })
    }

    /// The keys as `(t, s, ds/dt)`, tangents included.
    pub fn keys(&self) -> impl Iterator<Item = (F, F, F)> + '_ {
        self.keys.iter().map(|&[t, s, m, ..]| (t, s, m))
    }
}

impl<F: Float, const N: usize> Ease<F> for Keyed<F, N> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_unit(t);
        let keys = self.keys.as_slice();
        match locate(keys, |k| k[0], t) {
            Span::Before => Sample::at_rest(keys.first().map_or(F::ZERO, |k| k[1])),
            Span::After => Sample::at_rest(keys.last().map_or(F::ONE, |k| k[1])),
            Span::In(i) => {
                let Some(&[t0, c0, c1, c2, c3]) = keys.get(i) else {
                    return Sample::at_rest(F::ZERO);
                };
                let x = t - t0;
                let three = F::from_f64(3.0);
                let mut s = Sample::new(
                    c0 + x * (c1 + x * (c2 + x * c3)),
                    c1 + x * (F::TWO * c2 + three * x * c3),
                    F::TWO * c2 + F::from_f64(6.0) * x * c3,
                );
                // A key's own value exactly, not through rounding.
                if let Some(&[t1, s1, ..]) = keys.get(i + 1)
                    && t >= t1
                {
                    s.pos = s1;
                }
                s
            }
        }
    }
}
