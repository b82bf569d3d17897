//! `U(s)` lookup in an arc-length table, in fixed point.

use super::{I16F16, ONE16, ONE30, Scale};
use crate::{ArcLengthTable, Error, Float};

/// A relative tangent of 1 (`du/ds` times the interval's `ds/du`), Q13.
const ONE13: i32 = 1 << 13;
/// The largest relative tangent: 3 (Fritsch–Carlson).
const MAX_TANGENT: i16 = 3 << 13;

/// An [`ArcLengthTable`] in fixed point, for constant speed along a curve
/// on a microcontroller without an FPU: `u = U(s)` by binary search and
/// the same monotone cubic Hermite between entries, in integer
/// instructions.
///
/// The table is built in float (it integrates the curve) and converted
/// with [`FixedArcTable::from_float`], or written into flash from its raw
/// parts ([`FixedArcTable::from_raw`], a `const fn`) by a build step that
/// ran the conversion on a host. Memory: `N` words of normalized arc
/// length (Q30) and `N` pairs of 16-bit tangents: 2 KiB for `N = 256`.
///
/// Accuracy against the float table's own `u_at`: within 1 LSB of
/// `I16F16` over every raw `s` (tested). Each tangent is kept relative to its interval's
/// secant in Q13 (at most 3, so 16 bits hold it), which moves `u` by
/// under 10⁻⁵ of an interval.
///
/// ```
/// use servoease::{ArcLengthTable, GaussOrder, Method, Spline};
/// use servoease::fixed::{FixedArcTable, I16F16};
/// let pts = [[0.0f64, 0.0], [1.0, 2.0], [3.0, 2.0], [4.0, 0.0]];
/// let curve = Spline::<f64, 2, 8>::catmull_rom(&pts)?;
/// let table = ArcLengthTable::<f64, 64>::new(&curve, Method::Gauss(GaussOrder::G8))?;
/// let fx = FixedArcTable::from_float(&table)?;
/// let s = I16F16::from_num(0.3);
/// let (got, want) = (fx.u_at(s).to_num::<f64>(), table.u_at(0.3));
/// assert!((got - want).abs() <= 3e-5);
/// assert_eq!(fx.u_at(I16F16::ONE), I16F16::ONE);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FixedArcTable<const N: usize> {
    /// Normalized arc length at `u = i/(N − 1)`, Q30: 0 first, 1 last.
    s: [i32; N],
    /// The Hermite's end slopes of each interval, relative to its secant,
    /// Q13; `0` at either end means linear interpolation.
    tangents: [[i16; 2]; N],
    /// `1/(2(N − 1))`.
    per_interval: Scale,
}

impl<const N: usize> FixedArcTable<N> {
    /// The table from its raw parts, as [`FixedArcTable::raw_parts`] gave
    /// them: for tables baked into flash by a build step (`static T:
    /// FixedArcTable<256> = match FixedArcTable::from_raw(S, T) { … }`).
    ///
    /// # Errors
    /// [`Error::TooFewKeys`] for fewer than 2 entries, [`Error::TooManyKeys`]
    /// for more than 2¹⁴; [`Error::KeyOutOfRange`] unless `s` runs from
    /// exactly 0 to exactly 2³⁰; [`Error::KeysOutOfOrder`] if it ever
    /// decreases; [`Error::OutOfRange`] for a tangent outside `0..=3·2¹³`.
    pub const fn from_raw(s: [i32; N], tangents: [[i16; 2]; N]) -> Result<Self, Error> {
        if N < 2 {
            return Err(Error::TooFewKeys);
        }
        if N > 1 << 14 {
            return Err(Error::TooManyKeys);
        }
        match s.as_slice() {
            [0, .., ONE30] => {}
            _ => return Err(Error::KeyOutOfRange),
        }
        let mut rest = s.as_slice();
        let mut prev = 0;
        while let [x, tail @ ..] = rest {
            if *x < prev {
                return Err(Error::KeysOutOfOrder);
            }
            prev = *x;
            rest = tail;
        }
        let mut rest = tangents.as_slice();
        while let [[a, b], tail @ ..] = rest {
            if *a < 0 || *a > MAX_TANGENT || *b < 0 || *b > MAX_TANGENT {
                return Err(Error::OutOfRange);
            }
            rest = tail;
        }
        // 1/(2(N − 1)) = 2^sh / (N − 1) / 2^(sh + 1), 30–31 significant
        // bits (halved: the lookup applies it to twice the Q16 value).
        let n = (N - 1) as i64;
        let sh = 30 + (64 - n.leading_zeros());
        let m = (1i64 << sh) / n;
        let (m, sh) = if m >= 1 << 31 {
            (m >> 1, sh - 1)
        } else {
            (m, sh)
        };
        Ok(FixedArcTable {
            s,
            tangents,
            per_interval: Scale::from_parts(m as i32, sh + 1),
        })
    }

    /// `(s, tangents)`: what [`FixedArcTable::from_raw`] takes.
    pub fn raw_parts(&self) -> (&[i32; N], &[[i16; 2]; N]) {
        (&self.s, &self.tangents)
    }

    /// The fixed-point form of a float table.
    ///
    /// # Errors
    /// As [`FixedArcTable::from_raw`].
    pub fn from_float<F: Float>(t: &ArcLengthTable<F, N>) -> Result<Self, Error> {
        let mut s = [0; N];
        for (r, &x) in s.iter_mut().zip(&t.s) {
            *r = to_q30(x)?;
        }
        let last = F::from_usize(N.saturating_sub(1));
        let mut tangents = [[0i16; 2]; N];
        for (i, (r, &[ma, mb])) in tangents.iter_mut().zip(&t.du_ds).enumerate() {
            let h = match (t.s.get(i), t.s.get(i + 1)) {
                (Some(&a), Some(&b)) => b - a,
                _ => F::ZERO,
            };
            // The slope times the secant's ds/du = h·(N − 1).
            let rel = |m: F| {
                let x = libm::round((m * h * last).to_f64() * f64::from(ONE13));
                x.clamp(0.0, f64::from(MAX_TANGENT)) as i16
            };
            if ma > F::ZERO && mb > F::ZERO {
                *r = [rel(ma).max(1), rel(mb).max(1)];
            }
        }
        FixedArcTable::from_raw(s, tangents)
    }

    /// `u = U(s)` for normalized arc length `s` (clamped to `[0, 1]`):
    /// binary search, then the Hermite between the two entries; exactly
    /// 0 and 1 at the ends.
    pub fn u_at(&self, s: I16F16) -> I16F16 {
        let s = s.to_bits().clamp(0, ONE16) << 14;
        // First entry at or above s, so the bracket is (i − 1, i).
        let i = self.s.partition_point(|&x| x < s).clamp(1, N - 1) - 1;
        let (a, b) = match (self.s.get(i), self.s.get(i + 1)) {
            (Some(&a), Some(&b)) => (a, b),
            _ => return I16F16::ONE,
        };
        let h = b - a;
        let f = if h <= 0 {
            0
        } else {
            let x = unit_ratio(s - a, h);
            let [ta, tb] = self.tangents.get(i).copied().unwrap_or([0; 2]);
            if ta > 0 && tb > 0 {
                hermite(x, i32::from(ta), i32::from(tb))
            } else {
                x << 12
            }
        };
        // u = (i + f)/(N − 1), f in Q28 to Q17 (i < 2¹⁴).
        let v = ((i as i32) << 17) + ((f + (1 << 10)) >> 11);
        I16F16::from_bits(self.per_interval.apply_round(v).clamp(0, ONE16))
    }
}

/// A normalized arc length in Q30.
///
/// # Errors
/// [`Error::KeyOutOfRange`] outside `[0, 1]` or for NaN.
fn to_q30<F: Float>(x: F) -> Result<i32, Error> {
    let r = libm::round(x.to_f64() * f64::from(ONE30));
    if (0.0..=f64::from(ONE30)).contains(&r) {
        Ok(r as i32)
    } else {
        Err(Error::KeyOutOfRange)
    }
}

/// `num/den` in Q16 for `0 ≤ num ≤ den`, `den > 0`, by a 32-bit division
/// of the two shifted to 15 significant bits of `den` (no 64-bit division
/// on a Cortex-M0).
#[inline]
fn unit_ratio(num: i32, den: i32) -> i32 {
    let k = (32 - den.leading_zeros()).saturating_sub(15);
    let (n, d) = ((num >> k) as u32, ((den >> k) as u32).max(1));
    ((n << 16) / d).min(ONE16 as u32) as i32
}

/// `h01(x) + ta·h10(x) + tb·h11(x)` in Q28, clamped to `[0, 1]`, for `x`
/// in Q16 and relative tangents in Q13: by Horner,
/// `x·(ta + x·((3 − 2ta − tb) + x·(ta + tb − 2)))`.
#[inline]
fn hermite(x: i32, ta: i32, tb: i32) -> i32 {
    let (ta, tb) = (ta << 15, tb << 15);
    let c3 = ta + tb - (2 << 28);
    let c2 = (3 << 28) - 2 * ta - tb;
    let mut p = c3;
    p = c2 + super::mul_shr(p, x, 16);
    p = ta + super::mul_shr(p, x, 16);
    super::mul_shr(p, x, 16).clamp(0, 1 << 28)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GaussOrder, Method, Spline};

    #[test]
    fn lookups_are_within_1_lsb_of_the_float_table() {
        let curves: [&[[f64; 2]]; 3] = [
            &[[0.0, 0.0], [1.0, 2.0], [3.0, 2.0], [4.0, 0.0]],
            &[
                [0.0, 0.0],
                [10.0, 0.0],
                [10.0, 10.0],
                [0.0, 10.0],
                [5.0, 3.0],
            ],
            // A cusp-like turn: slopes hit the Fritsch–Carlson cap.
            &[[0.0, 0.0], [5.0, 0.0], [5.1, 0.05], [0.0, 0.1]],
        ];
        for pts in curves {
            let curve = Spline::<f64, 2, 8>::catmull_rom(pts).unwrap();
            let table =
                ArcLengthTable::<f64, 256>::new(&curve, Method::Gauss(GaussOrder::G8)).unwrap();
            let fx = FixedArcTable::from_float(&table).unwrap();
            let mut worst = 0.0f64;
            for k in 0..=ONE16 {
                let s = I16F16::from_bits(k);
                let want = table.u_at(s.to_num());
                let got = fx.u_at(s).to_num::<f64>();
                worst = worst.max((got - want).abs() * 65536.0);
            }
            assert!(worst <= 1.0, "{pts:?}: {worst} LSB");
            assert_eq!(fx.u_at(I16F16::ZERO), I16F16::ZERO);
            assert_eq!(fx.u_at(I16F16::ONE), I16F16::ONE);
            assert_eq!(fx.u_at(I16F16::from_num(-2)), I16F16::ZERO);
            assert_eq!(fx.u_at(I16F16::from_num(5)), I16F16::ONE);
            let (s, t) = fx.raw_parts();
            assert_eq!(FixedArcTable::from_raw(*s, *t).as_ref(), Ok(&fx));
        }
    }

    #[test]
    fn raw_parts_are_checked() {
        let ok_s = [0, 1 << 29, ONE30];
        let t = [[ONE13 as i16; 2]; 3];
        assert!(FixedArcTable::from_raw(ok_s, t).is_ok());
        assert_eq!(
            FixedArcTable::from_raw([0, 1 << 29, ONE30 - 1], t),
            Err(Error::KeyOutOfRange)
        );
        assert_eq!(
            FixedArcTable::from_raw([0, ONE30, 1 << 29, ONE30], [[0; 2]; 4]),
            Err(Error::KeysOutOfOrder)
        );
        assert_eq!(
            FixedArcTable::from_raw(ok_s, [[0, MAX_TANGENT + 1]; 3]),
            Err(Error::OutOfRange)
        );
        assert_eq!(
            FixedArcTable::from_raw([0], [[0; 2]]),
            Err(Error::TooFewKeys)
        );
    }
}
