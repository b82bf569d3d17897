//! Sine and cosine in fixed point: a quarter-turn kernel of two
//! polynomials in `x²`, with 16×16-bit multiplies only.
//!
//! `sin(πx/2) = x·P(x²)` (degree 7) and `cos(πx/2) = Q(x²)` (degree 8) on
//! `0 ≤ x ≤ 1`, least-squares fits at 400 Chebyshev nodes in 40-digit
//! arithmetic (mpmath), with errors of 1.4·10⁻⁶ and 5·10⁻⁸: below a tenth
//! of an `I16F16` LSB. The coefficients are Q30; `Q(0)` is exactly 1 and
//! `P(1)` rounds to 1, so `sin(π/2)`, `cos(0)` are exact in `I16F16`.
//! A table would need 2 × 257 words for the same accuracy after linear
//! interpolation (of 16 KiB of RAM on a micro:bit, or flash beside it)
//! and as many multiplies; CORDIC needs 16 iterations for 11–16 LSB.

use super::{I16F16, ONE16, ONE30, round_shr, wide_mul};

const SIN: [i32; 4] = [1686629097, -693564508, 85378247, -4702470];
const COS: [i32; 5] = [ONE30, -1324673870, 272357459, -22348179, 922845];

/// `floor(p·x / 2¹⁶)` for `0 ≤ x < 2¹⁶`: `ph·x` fits `i32` and `pl·x`
/// fits `u32`, two `muls` on a Cortex-M0.
#[inline(always)]
fn mul_u16(p: i32, x: u32) -> i32 {
    let (ph, pl) = (p >> 16, (p & 0xFFFF) as u32);
    ph.wrapping_mul(x as i32)
        .wrapping_add((pl.wrapping_mul(x) >> 16) as i32)
}

/// `(sin(πx/2), cos(πx/2))` in Q30 for `x` in Q16, `0 ≤ x ≤ 1` (larger
/// `x` is taken as 1).
#[inline]
pub(crate) fn quarter(x: u32) -> (i32, i32) {
    if x >= ONE16 as u32 {
        return (ONE30, 0);
    }
    // x² to nearest in Q16 for the higher terms; the last step multiplies
    // by x twice, so its large coefficient sees x² to 2⁻³⁰.
    let x2 = x.wrapping_mul(x).wrapping_add(1 << 15) >> 16;
    let mut s = SIN[3];
    s = SIN[2].wrapping_add(mul_u16(s, x2));
    s = SIN[1].wrapping_add(mul_u16(s, x2));
    s = SIN[0].wrapping_add(mul_u16(mul_u16(s, x), x));
    let mut c = COS[4];
    c = COS[3].wrapping_add(mul_u16(c, x2));
    c = COS[2].wrapping_add(mul_u16(c, x2));
    c = COS[1].wrapping_add(mul_u16(c, x2));
    c = COS[0].wrapping_add(mul_u16(mul_u16(c, x), x));
    (mul_u16(s, x), c)
}

/// 2/π in Q30.
const TWO_OVER_PI: i32 = 683565276;

/// Sine and cosine of `x` radians: within 1.4 LSB of `I16F16` (2·10⁻⁵)
/// for |x| ≤ 2π and 3 LSB for every `x` of the type (tested against
/// `f64` at every raw value in [−2π, 2π]). The angle is reduced in quarter
/// turns with 2/π to 30 bits, so the error grows with |x| by up to 1.6
/// LSB at |x| = 32768.
#[inline]
pub fn sin_cos(x: I16F16) -> (I16F16, I16F16) {
    // Quarter turns in Q16: its integer part is the quadrant.
    let q = ((wide_mul(x.to_bits(), TWO_OVER_PI) + (1 << 29)) >> 30) as i32;
    let (s, c) = quarter((q & 0xFFFF) as u32);
    let (s, c) = match (q >> 16) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    (
        I16F16::from_bits(round_shr(s, 14)),
        I16F16::from_bits(round_shr(c, 14)),
    )
}

/// Sine of `x` radians; see [`sin_cos`].
#[inline]
pub fn sin(x: I16F16) -> I16F16 {
    sin_cos(x).0
}

/// Cosine of `x` radians; see [`sin_cos`].
#[inline]
pub fn cos(x: I16F16) -> I16F16 {
    sin_cos(x).1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lsb(got: I16F16, want: f64) -> f64 {
        (f64::from(got.to_bits()) - want * 65536.0).abs()
    }

    #[test]
    fn within_three_lsb_of_f64_over_the_whole_range() {
        let mut worst_near = 0.0f64;
        let mut worst = 0.0f64;
        // Every raw value in [-2π, 2π], then a stride through the range.
        let near = (2.0 * core::f64::consts::PI * 65536.0) as i32;
        let all = (-near..=near).chain((i32::MIN..i32::MAX).step_by(4099));
        for raw in all {
            let x = I16F16::from_bits(raw);
            let xf = f64::from(raw) / 65536.0;
            let (s, c) = sin_cos(x);
            let e = lsb(s, libm::sin(xf)).max(lsb(c, libm::cos(xf)));
            if raw.unsigned_abs() <= near as u32 {
                worst_near = worst_near.max(e);
            }
            worst = worst.max(e);
        }
        assert!(worst_near <= 1.4, "{worst_near} LSB for |x| ≤ 2π");
        assert!(worst <= 3.0, "{worst} LSB");
    }

    #[test]
    fn exact_at_the_quarter_turns() {
        let one = I16F16::ONE;
        assert_eq!(sin_cos(I16F16::ZERO), (I16F16::ZERO, one));
        assert_eq!(quarter(0), (0, ONE30));
        assert_eq!(quarter(1 << 16), (ONE30, 0));
        assert_eq!(sin(I16F16::FRAC_PI_2), one);
        assert_eq!(cos(I16F16::PI), -one);
    }

    #[test]
    fn the_kernel_is_within_a_fifth_of_an_lsb() {
        for x in 0..=65536u32 {
            let (s, c) = quarter(x);
            let a = core::f64::consts::FRAC_PI_2 * f64::from(x) / 65536.0;
            assert!(
                (f64::from(s) / f64::from(ONE30) - libm::sin(a)).abs() < 3e-6,
                "{x}"
            );
            assert!(
                (f64::from(c) / f64::from(ONE30) - libm::cos(a)).abs() < 3e-6,
                "{x}"
            );
        }
    }
}
