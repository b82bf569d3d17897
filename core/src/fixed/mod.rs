//! Fixed point for microcontrollers without an FPU (feature `fixed`):
//! eases, multi-axis and synchronized moves, timelines, arc-length
//! lookup and servo calibration evaluated in [`I16F16`] with integer
//! instructions only.
//!
//! | float | fixed point |
//! |---|---|
//! | [`crate::Linear`], [`crate::Sine`], [`crate::Cubic`], [`crate::PiecewiseSine`], [`crate::ConstAccel`] | [`FixedEase`] |
//! | [`crate::ProfileEase`] (the shape of a rest-to-rest [`crate::TimeOptimal`]) | [`FixedEase::ConstAccel`], [`FixedEase::SineAccel`] |
//! | [`crate::Keyed`], [`crate::VelocityCurve`] | [`FixedKeyed`] |
//! | [`crate::AnyEase`] | [`FixedAnyEase`] |
//! | [`crate::Move`], [`crate::SyncMove`], [`crate::TimeOptimal`] from rest | [`FixedMove`] ([`FixedMove::from_sync`], [`FixedMove::from_profile`]) |
//! | [`crate::Timeline`] | [`FixedTimeline`] |
//! | [`crate::ArcLengthTable`] lookup | [`FixedArcTable`] |
//! | [`crate::Calibration`], [`crate::PwmServo::set`] | [`FixedCalibration`], [`crate::PwmServo::set_fixed`] |
//! | ticks as seconds (`k as f32 / hz`) | [`TickClock`] (exact to 2⁻¹⁶ s, for a wrapping counter) |
//!
//! The codecs of [`crate::proto`] take integers already: they encode on a
//! Cortex-M0 without a float instruction as they are.
//!
//! # Why `I16F16`
//!
//! A Cortex-M0 adds, subtracts and shifts 32-bit words in one instruction
//! each and multiplies two of them to the *low* 32 bits of the product
//! (ARMv6-M has no 32×32→64 multiply). [`I16F16`] fits that word: a
//! range of ±32768 covers degrees, millimetres and seconds, and its
//! resolution of 2⁻¹⁶ (1.5·10⁻⁵) is 1/10 000 of a travel of 0.15 units.
//! `I32F32` would double every add and need a 64×64 multiply for each
//! product (a library call on the M0), to buy range and resolution a servo
//! does not use. Inside, the normalized distance of an ease is kept in Q30
//! (2⁻³⁰) and constants as 31-bit mantissas with a shift ([`Scale`]), so
//! that products keep their precision.
//!
//! The one multiply here, `floor(a·b / 2ˢʰ)` of two `i32`, is built on the
//! M0 from four 16×16→32 multiplies (`muls`), and a constant's variable
//! shift from the product's two words; the `fixed` crate's `I16F16 *
//! I16F16` widens to `i64` and calls the compiler's 64×64 multiply
//! (BENCHMARKS.md counts the instructions of both).
//! Elsewhere (a Cortex-M4 has `smull`) it is one widening multiply. Both
//! give the exact floor, so the host and the microcontroller compute the
//! same bits. The core's build script picks the M0 kernels by the target's
//! name (`thumbv6m`, `thumbv8m.base`): stable Rust sets no Arm
//! `target_feature`.
//!
//! # Planning stays in float
//!
//! Constructors take [`I16F16`] parameters and compute their constants with
//! integer division: a microcontroller can build an evaluator from a
//! segment sent by a host without a float instruction. Time-optimal
//! planning (square roots and case analysis, once per move), the
//! Fritsch–Carlson tangents of a keyed ease (a square root per key) and
//! arc-length tables (integrals of the curve) stay in [`crate::Float`] on
//! the host; `from_float` conversions, all rounding by [`to_fixed`], make
//! the step explicit. `examples/firmware/build.rs` shows the whole split:
//! it plans on the host and writes the integers into a Cortex-M0
//! firmware, which builds its evaluators from them and prints the host's
//! bits.
//!
//! # Edges of the range
//!
//! Refused at construction, never saturated silently: a travel of 32768
//! units or more, a duration under 2⁻¹⁶ s, and a move whose peak velocity
//! or acceleration would reach 32768 units/s (units/s²)
//! ([`Error::OutOfRange`]). So the largest travel is 32767 units, the
//! longest duration (and timeline) 32767 s, and velocity and acceleration
//! stay below 32768 units/s and units/s². A keyed ease is refused where
//! its normalized position would leave (−2, 2) or its velocity or
//! acceleration bound reach 32768 (keys very close in time). Evaluation
//! clamps time to the move and never fails.
//!
//! # Accuracy (tested against the `f64` path)
//!
//! - Sine and cosine: within 1.4 LSB of `I16F16` (2·10⁻⁵) for |x| ≤ 2π, 3
//!   LSB beyond; see [`sin_cos`].
//! - Eases, keyed ones included: normalized position within 2·10⁻⁵,
//!   velocity within 5·10⁻⁴ of the ease's peak velocity, acceleration
//!   within 2·10⁻³ of its peak; exact `0` and `1` at the ends, and each
//!   key's own position. The shapes of time-optimal moves add what
//!   rounding their switching times to 2⁻¹⁶ of the move costs: velocity by
//!   up to the peak acceleration times 2⁻¹⁷ of the duration.
//! - Moves: positions within 10⁻⁴ of the travel, plus the peak speed
//!   times 2⁻¹⁷ s for the duration's rounding to `I16F16` (it matters
//!   only for moves shorter than about 0.15 s). Ends exact.
//! - Arc-length lookup: within 1 LSB of the float table's `u_at`.
//! - Calibration: the float calibration's value, but where the exact value
//!   is within 10⁻³ of a half.

mod clock;
mod ease;
mod keyed;
mod motion;
mod table;
mod timeline;
mod trig;

pub use clock::TickClock;
pub use ease::{FixedEase, Jerks, Pieces};
pub use fixed::types::I16F16;
pub use keyed::{FixedAnyEase, FixedKeyed};
pub use motion::{FixedCalibration, FixedMove};
pub use table::FixedArcTable;
pub use timeline::{FixedStep, FixedTimeline};
pub use trig::{cos, sin, sin_cos};

use crate::{Error, Sample};

/// An ease a [`FixedMove`] or [`FixedTimeline`] can follow:
/// [`FixedEase`], [`FixedKeyed`] or [`FixedAnyEase`] (sealed: the moves
/// rely on their range checks).
pub trait FixedShape: shape::Sealed {
    /// Position, velocity and acceleration at `u` (clamped to `[0, 1]`).
    fn eval(&self, u: I16F16) -> Sample<I16F16>;
}

pub(crate) mod shape {
    /// What the moves use: `(s` Q30, `v` Q16, `a` Q16`)` at `u` in Q16,
    /// exact at the ends, and bounds of the normalized peaks in Q16.
    pub trait Sealed {
        fn eval_raw(&self, u: i32) -> (i32, i32, i32);
        fn peaks(&self) -> (i64, i64);
    }
}

impl FixedShape for FixedEase {
    fn eval(&self, u: I16F16) -> Sample<I16F16> {
        FixedEase::eval(self, u)
    }
}

impl shape::Sealed for FixedEase {
    fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        FixedEase::eval_raw(self, u)
    }
    fn peaks(&self) -> (i64, i64) {
        FixedEase::peaks(self)
    }
}

impl<const N: usize> FixedShape for FixedKeyed<N> {
    fn eval(&self, u: I16F16) -> Sample<I16F16> {
        FixedKeyed::eval(self, u)
    }
}

impl<const N: usize> shape::Sealed for FixedKeyed<N> {
    fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        FixedKeyed::eval_raw(self, u)
    }
    fn peaks(&self) -> (i64, i64) {
        FixedKeyed::peaks(self)
    }
}

impl<const K: usize> FixedShape for FixedAnyEase<K> {
    fn eval(&self, u: I16F16) -> Sample<I16F16> {
        FixedAnyEase::eval(self, u)
    }
}

impl<const K: usize> shape::Sealed for FixedAnyEase<K> {
    fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        match self {
            FixedAnyEase::Ease(e) => e.eval_raw(u),
            FixedAnyEase::Keyed(k) => k.eval_raw(u),
        }
    }
    fn peaks(&self) -> (i64, i64) {
        match self {
            FixedAnyEase::Ease(e) => e.peaks(),
            FixedAnyEase::Keyed(k) => k.peaks(),
        }
    }
}

/// 1.0 in Q16 (the raw bits of `I16F16::ONE`).
pub(crate) const ONE16: i32 = 1 << 16;
/// 1.0 in Q30.
pub(crate) const ONE30: i32 = 1 << 30;

/// `a·b`, rounded toward −∞ and wrapping at the type's range: the
/// product the rest of this module is built on (four 16×16 multiplies on
/// a Cortex-M0; see the module docs).
///
/// ```
/// use servoease::fixed::{I16F16, mul};
/// assert_eq!(mul(I16F16::from_num(1.5), I16F16::from_num(-2.25)), I16F16::from_num(-3.375));
/// ```
#[inline]
pub fn mul(a: I16F16, b: I16F16) -> I16F16 {
    I16F16::from_bits(mul_shr(a.to_bits(), b.to_bits(), 16))
}

/// `floor(a·b / 2^sh)` for `sh < 64`, wrapping to `i32` (callers bound
/// their operands so that it fits).
///
/// For the constant shifts of the kernels; [`Scale::apply`], whose shift
/// varies, goes through [`shr_low`].
#[inline]
pub(crate) fn mul_shr(a: i32, b: i32, sh: u32) -> i32 {
    (wide_mul(a, b) >> sh.min(63)) as i32
}

/// The low 32 bits of `x >> sh` (arithmetic) for `sh < 64`.
#[inline(always)]
pub(crate) fn shr_low(x: i64, sh: u32) -> i32 {
    #[cfg(no_long_multiply)]
    {
        shr_low_words(x, sh)
    }
    #[cfg(not(no_long_multiply))]
    {
        (x >> sh.min(63)) as i32
    }
}

/// [`shr_low`] from the two words with 32-bit shifts: on ARMv6-M a
/// variable 64-bit shift is a call to `__aeabi_lasr`.
#[inline(always)]
#[cfg_attr(not(no_long_multiply), allow(dead_code))]
pub(crate) fn shr_low_words(x: i64, sh: u32) -> i32 {
    let sh = sh.min(63);
    let (hi, lo) = ((x >> 32) as i32, x as u32);
    if sh >= 32 {
        hi >> (sh - 32)
    } else if sh == 0 {
        lo as i32
    } else {
        ((lo >> sh) | ((hi as u32) << (32 - sh))) as i32
    }
}

/// `(x + 2^(sh−1)) >> sh` to 32 bits, `1 ≤ sh < 64`: to nearest, halves
/// up, for results below 2³⁰ in magnitude.
#[inline(always)]
pub(crate) fn round_shr_low(x: i64, sh: u32) -> i32 {
    #[cfg(no_long_multiply)]
    {
        round_shr_low_words(x, sh)
    }
    #[cfg(not(no_long_multiply))]
    {
        let sh = sh.clamp(1, 63);
        ((x + (1 << (sh - 1))) >> sh) as i32
    }
}

/// [`round_shr_low`] as `floor((floor(x / 2^(sh−1)) + 1) / 2)`: no 64-bit
/// add of a variable power of two.
#[inline(always)]
#[cfg_attr(not(no_long_multiply), allow(dead_code))]
pub(crate) fn round_shr_low_words(x: i64, sh: u32) -> i32 {
    let v = shr_low_words(x, sh.clamp(1, 63) - 1);
    (v >> 1) + (v & 1)
}

/// The exact 64-bit product. On ARMv6-M (no `smull`) from four 16×16
/// multiplies, each fitting 32 bits; elsewhere one widening multiply.
#[inline]
pub(crate) fn wide_mul(a: i32, b: i32) -> i64 {
    #[cfg(no_long_multiply)]
    {
        wide_mul_parts(a, b)
    }
    #[cfg(not(no_long_multiply))]
    {
        i64::from(a) * i64::from(b)
    }
}

/// `a·b` as `(ah·2¹⁶ + al)·(bh·2¹⁶ + bl)`: `ah·bh`, `ah·bl`, `al·bh` fit
/// `i32` and `al·bl` fits `u32`; the sum is exact in `i64` (adds and
/// shifts only).
#[inline]
#[cfg_attr(not(no_long_multiply), allow(dead_code))]
pub(crate) fn wide_mul_parts(a: i32, b: i32) -> i64 {
    let (ah, al) = (a >> 16, (a & 0xFFFF) as u32);
    let (bh, bl) = (b >> 16, (b & 0xFFFF) as u32);
    let hh = i64::from(ah.wrapping_mul(bh));
    let mid = i64::from(ah.wrapping_mul(bl as i32)) + i64::from((al as i32).wrapping_mul(bh));
    (hh << 32) + (mid << 16) + i64::from(al.wrapping_mul(bl))
}

/// `(x + 2^(sh−1)) >> sh`: to nearest, halves up.
#[inline]
pub(crate) fn round_shr(x: i32, sh: u32) -> i32 {
    (x >> sh) + ((x >> (sh - 1)) & 1)
}

/// A real constant `m / 2^sh` with a 31-bit mantissa: multiplies a raw
/// value with the constant's full precision whatever its magnitude.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Scale {
    pub(crate) m: i32,
    pub(crate) sh: u32,
}

impl Scale {
    /// `m / 2^sh` as it is (callers normalize).
    pub(crate) const fn from_parts(m: i32, sh: u32) -> Self {
        Scale { m, sh }
    }

    /// The constant `raw / 2^frac`, normalized.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] if it is 2³¹ or more.
    pub(crate) fn from_raw(mut raw: i64, mut frac: u32) -> Result<Self, Error> {
        if raw == 0 {
            return Ok(Scale { m: 0, sh: 0 });
        }
        while raw.unsigned_abs() >= 1 << 31 {
            if frac == 0 {
                return Err(Error::OutOfRange);
            }
            raw = (raw >> 1) + (raw & 1);
            frac -= 1;
        }
        // A constant below 2⁻³¹ keeps fewer bits rather than a shift past
        // the 64-bit product.
        while frac > 62 {
            raw >>= 1;
            frac -= 1;
        }
        while raw != 0 && raw.unsigned_abs() < 1 << 30 && frac < 62 {
            raw <<= 1;
            frac += 1;
        }
        Ok(Scale {
            m: raw as i32,
            sh: frac,
        })
    }

    /// `num / den` (`den > 0`), to 31 significant bits (one `i128`
    /// division, at construction only).
    pub(crate) fn ratio(num: i64, den: i64) -> Result<Self, Error> {
        Scale::ratio_shr(num, den, 0)
    }

    /// `num / (den · 2^k)` (`den > 0`), to 31 significant bits: the
    /// quotient `num / den` may exceed 2³¹ as long as the constant does
    /// not.
    pub(crate) fn ratio_shr(num: i64, den: i64, k: u32) -> Result<Self, Error> {
        if den <= 0 {
            return Err(Error::OutOfRange);
        }
        if num == 0 {
            return Ok(Scale { m: 0, sh: 0 });
        }
        // 2^(nb−1) ≤ |num| < 2^nb, likewise den: num·2^sh / den has 30
        // or 31 bits; num·2^sh < 2^93 and den·2^−sh < 2^127 fit i128.
        let nb = 64 - num.unsigned_abs().leading_zeros() as i32;
        let db = 64 - den.unsigned_abs().leading_zeros() as i32;
        let sh = 30 - nb + db;
        let (n, d) = if sh >= 0 {
            (
                u128::from(num.unsigned_abs()) << sh,
                u128::from(den.unsigned_abs()),
            )
        } else {
            (
                u128::from(num.unsigned_abs()),
                u128::from(den.unsigned_abs()) << -sh,
            )
        };
        // Within 64 bits (every constructor's ratio but the widest), one
        // 64-bit division: a tenth of the shifts and subtractions.
        let q = match (u64::try_from(n), u64::try_from(d)) {
            (Ok(n), Ok(d)) if d > 0 => match n / d {
                q if q >> 32 == 0 => q,
                _ => u64::MAX,
            },
            _ => long_div(n, d),
        };
        let q = if num < 0 { -(q as i128) } else { q as i128 };
        let q = i64::try_from(q).map_err(|_| Error::OutOfRange)?;
        let frac = u32::try_from(sh + k as i32).map_err(|_| Error::OutOfRange)?;
        Scale::from_raw(q, frac)
    }

    /// The constant divided by `2^k`.
    pub(crate) fn shr(self, k: u32) -> Self {
        Scale {
            m: self.m,
            sh: self.sh + k,
        }
    }

    /// `floor(x · constant)`, wrapping (callers bound the result).
    #[inline]
    pub(crate) fn apply(self, x: i32) -> i32 {
        shr_low(wide_mul(x, self.m), self.sh)
    }

    /// `x · constant` to nearest (halves up), for results below 2³⁰ in
    /// magnitude.
    #[inline]
    pub(crate) fn apply_round(self, x: i32) -> i32 {
        let p = wide_mul(x, self.m);
        match self.sh {
            0 => p as i32,
            sh => round_shr_low(p, sh),
        }
    }

    /// The constant's magnitude bound: `|constant| < 2^bits`.
    pub(crate) fn below(self, bits: i32) -> bool {
        // |m| < 2^31 so |c| < 2^(31 − sh).
        31 - self.sh as i32 <= bits
    }
}

/// `floor(n / d)` for `d > 0` and a quotient below 2³², by shifts and
/// subtractions: a 128-bit division would pull in 2 KiB of
/// compiler-builtins on a Cortex-M0, for a few constructor calls.
fn long_div(mut n: u128, d: u128) -> u64 {
    let mut q = 0u64;
    for bit in (0..32).rev() {
        let step = d << bit;
        if n >= step {
            n -= step;
            q |= 1 << bit;
        }
    }
    // A quotient of 2³² or more (never asked for) saturates.
    if n >= d { u64::MAX } else { q }
}

/// A float rounded to `I16F16` (to nearest, halves away from zero): the
/// explicit step from a float plan, the one every `from_float` here
/// takes, for a host that sends parameters to a microcontroller.
///
/// ```
/// use servoease::fixed::{I16F16, to_fixed};
/// assert_eq!(to_fixed(0.25f32), Ok(I16F16::from_bits(16384)));
/// assert!(to_fixed(40000.0f64).is_err());
/// ```
///
/// # Errors
/// [`Error::OutOfRange`] outside the type's range or for NaN.
pub fn to_fixed<F: crate::Float>(x: F) -> Result<I16F16, Error> {
    let r = libm::round(x.to_f64() * 65536.0);
    if r >= f64::from(i32::MIN) && r <= f64::from(i32::MAX) {
        Ok(I16F16::from_bits(r as i32))
    } else {
        Err(Error::OutOfRange)
    }
}

#[cfg(test)]
mod tests {
    /// The 64-bit division [`Scale::ratio_shr`] takes where it can
    /// against the shifts and subtractions it takes for the rest.
    #[test]
    fn the_64_bit_division_is_the_long_one() {
        let mut seed = 0xd1f_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            seed
        };
        let mut checked = 0;
        for k in 0..100_000u32 {
            let (n, d) = (next() >> (k % 40), (next() >> (k % 61 + 2)).max(1));
            let fast = match n / d {
                q if q >> 32 == 0 => q,
                _ => u64::MAX,
            };
            assert_eq!(fast, long_div(u128::from(n), u128::from(d)), "{n} / {d}");
            checked += 1;
        }
        assert_eq!(checked, 100_000);
    }

    use super::*;

    #[test]
    fn the_partial_product_multiply_is_the_exact_product() {
        let mut s = 0x1234_5678_9abc_def0_u64;
        let edges = [0, 1, -1, i32::MIN, i32::MAX, 0xFFFF, -0x10000, 0x8000];
        for i in 0..100_000u32 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let (a, b) = if i < 64 {
                (edges[(i % 8) as usize], edges[(i / 8) as usize])
            } else {
                ((s >> 32) as i32, s as i32)
            };
            assert_eq!(wide_mul_parts(a, b), i64::from(a) * i64::from(b), "{a} {b}");
        }
    }

    #[test]
    fn scale_multiplies_with_31_bits() {
        for (num, den) in [(1, 3), (355, 113), (1, 65536), (40000, 7), (-5, 11)] {
            let c = Scale::ratio(num, den).unwrap();
            for x in [1, 1000, 65536, 1 << 20, -77777] {
                let want = (x as f64) * num as f64 / den as f64;
                if want.abs() >= 2e9 {
                    continue;
                }
                let got = f64::from(c.apply(x));
                assert!(
                    (got - want).abs() <= 1.0 + want.abs() * 2e-9,
                    "{num}/{den}·{x}: {got} {want}"
                );
            }
        }
        assert_eq!(Scale::ratio(1, 0), Err(Error::OutOfRange));
        // A quotient beyond 2³¹ whose constant, shifted, is not.
        let c = Scale::ratio_shr(1 << 50, 3, 30).unwrap();
        assert!((c.apply_round(3 << 10) - (1 << 30)).abs() <= 1);
        assert_eq!(Scale::ratio_shr(1 << 50, 3, 10), Err(Error::OutOfRange));
        assert!(Scale::from_raw(1 << 40, 0).is_err());
    }

    #[test]
    fn the_word_shifts_are_the_64_bit_shifts() {
        let mut s = 0x0dd_ba11_u64;
        for i in 0..100_000u32 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = if i % 3 == 0 {
                (s as i64) >> (i % 40)
            } else {
                s as i64
            };
            let sh = (s >> 58) as u32;
            assert_eq!(shr_low_words(x, sh), (x >> sh) as i32, "{x} >> {sh}");
            let sh = sh.max(1);
            // Halves up, where the result fits below 2³⁰.
            let want = (i128::from(x) + (1i128 << (sh - 1))) >> sh;
            if want.unsigned_abs() < 1 << 30 {
                assert_eq!(i128::from(round_shr_low_words(x, sh)), want, "{x} >> {sh}");
                assert_eq!(i128::from(round_shr_low(x, sh)), want, "{x} >> {sh}");
            }
        }
    }

    #[test]
    fn round_shr_rounds_halves_up() {
        assert_eq!(round_shr(3 << 13, 14), 2);
        assert_eq!(round_shr((1 << 13) - 1, 14), 0);
        assert_eq!(round_shr(1 << 13, 14), 1);
        assert_eq!(round_shr(-(1 << 13), 14), 0);
        assert_eq!(round_shr(-(1 << 13) - 1, 14), -1);
    }
}
