//! The one float trait the core is generic over.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

mod trig;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point number the core computes with: `f32` or `f64`.
///
/// Sealed: the math functions come from [`libm`], so the same code runs on a
/// microcontroller without an FPU library and on a host.
pub trait Float:
    sealed::Sealed
    + Copy
    + Debug
    + Default
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Send
    + Sync
    + 'static
{
    /// 0
    const ZERO: Self;
    /// 1
    const ONE: Self;
    /// 2
    const TWO: Self;
    /// 1/2
    const HALF: Self;
    /// π
    const PI: Self;
    /// π/2
    const FRAC_PI_2: Self;
    /// Machine epsilon.
    const EPSILON: Self;

    /// Converts from `f64`, rounding to nearest.
    fn from_f64(x: f64) -> Self;
    /// A count or index as a number: exact below 2²⁴ (`f32`) or 2⁵³
    /// (`f64`), rounded above; never fails.
    fn from_usize(n: usize) -> Self;
    /// Converts to `f64`, exactly.
    fn to_f64(self) -> f64;
    /// Converts from `u32`, rounding to nearest.
    fn from_u32(x: u32) -> Self;
    /// Converts from `i32`, rounding to nearest (exact in `f64`, and in
    /// `f32` up to 2²⁴).
    fn from_i32(x: i32) -> Self;
    /// Converts to `i32`, toward zero, saturating at the `i32` range (NaN
    /// gives 0), as Rust's `as` does.
    fn to_i32(self) -> i32;
    /// Square root (NaN for negative input).
    fn sqrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine together.
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// Arc cosine (NaN outside [-1, 1]).
    fn acos(self) -> Self;
    /// Four-quadrant arc tangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Arc tangent.
    fn atan(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Largest integer not greater than `self`.
    fn floor(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// Error function.
    fn erf(self) -> Self;
    /// Smallest integer not less than `self`.
    fn ceil(self) -> Self;
    /// Significant binary digits, as `f32::MANTISSA_DIGITS` (24) and
    /// `f64::MANTISSA_DIGITS` (53): lets an algorithm pick a kernel fitted
    /// to the type's precision.
    const MANTISSA_DIGITS: u32;
    /// `true` unless NaN or infinite.
    fn is_finite(self) -> bool;
    /// `true` for NaN.
    fn is_nan(self) -> bool;

    /// The smaller of two numbers; `other` when `self` is NaN.
    #[inline]
    fn min(self, other: Self) -> Self {
        if self < other || other.is_nan() {
            self
        } else {
            other
        }
    }

    /// The larger of two numbers; `other` when `self` is NaN.
    #[inline]
    fn max(self, other: Self) -> Self {
        if self > other || other.is_nan() {
            self
        } else {
            other
        }
    }

    /// `self` limited to `[lo, hi]`; NaN becomes `lo`. Requires `lo <= hi`.
    #[inline]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        if self > hi {
            hi
        } else if self >= lo {
            self
        } else {
            lo
        }
    }

    /// `x * x`.
    #[inline]
    fn sq(self) -> Self {
        self * self
    }

    /// `-1`, `0` or `1` by the sign of `self` (0 for NaN).
    #[inline]
    fn signum0(self) -> Self {
        if self > Self::ZERO {
            Self::ONE
        } else if self < Self::ZERO {
            -Self::ONE
        } else {
            Self::ZERO
        }
    }
}

macro_rules! impl_float {
    ($t:ty, $c:ident, $sqrt:path, $sin:path, $cos:path, $sincos:path, $acos:path, $atan2:path, $atan:path, $floor:path, $exp:path, $erf:path, $ceil:path) => {
        impl Float for $t {
            const MANTISSA_DIGITS: u32 = <$t>::MANTISSA_DIGITS;
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const TWO: Self = 2.0;
            const HALF: Self = 0.5;
            const PI: Self = core::$c::consts::PI;
            const FRAC_PI_2: Self = core::$c::consts::FRAC_PI_2;
            const EPSILON: Self = <$t>::EPSILON;

            #[inline]
            fn from_usize(n: usize) -> Self {
                // Through i64: one instruction on x86-64, where an unsigned
                // 64-bit conversion takes several (counts here are small).
                (n.min(i64::MAX as usize) as i64) as $t
            }
            #[inline]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn from_i32(x: i32) -> Self {
                x as $t
            }
            #[inline]
            fn to_i32(self) -> i32 {
                self as i32
            }
            #[inline]
            fn from_u32(x: u32) -> Self {
                x as $t
            }
            #[inline]
            fn sqrt(self) -> Self {
                $sqrt(self)
            }
            #[inline]
            fn sin(self) -> Self {
                $sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                $cos(self)
            }
            #[inline]
            fn sin_cos(self) -> (Self, Self) {
                $sincos(self)
            }
            #[inline]
            fn acos(self) -> Self {
                $acos(self)
            }
            #[inline]
            fn atan2(self, x: Self) -> Self {
                $atan2(self, x)
            }
            #[inline]
            fn atan(self) -> Self {
                $atan(self)
            }
            #[inline]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline]
            fn floor(self) -> Self {
                $floor(self)
            }
            #[inline]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline]
            fn erf(self) -> Self {
                $erf(self)
            }
            #[inline]
            fn ceil(self) -> Self {
                $ceil(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
        }
    };
}

impl_float!(
    f32,
    f32,
    libm::sqrtf,
    trig::sin,
    trig::cos,
    trig::sin_cos,
    libm::acosf,
    libm::atan2f,
    libm::atanf,
    libm::floorf,
    libm::expf,
    libm::erff,
    libm::ceilf
);
impl_float!(
    f64,
    f64,
    libm::sqrt,
    libm::sin,
    libm::cos,
    libm::sincos,
    libm::acos,
    libm::atan2,
    libm::atan,
    libm::floor,
    libm::exp,
    libm::erf,
    libm::ceil
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_maps_nan_to_lower_bound() {
        assert_eq!(Float::clamp(f32::NAN, 0.0, 1.0), 0.0);
        assert_eq!(Float::clamp(2.0f64, 0.0, 1.0), 1.0);
        assert_eq!(Float::clamp(-2.0f64, 0.0, 1.0), 0.0);
    }

    #[test]
    fn libm_functions_agree_with_std() {
        for i in 0..100 {
            let x = i as f64 * 0.07 - 3.0;
            assert!((Float::sin(x) - x.sin()).abs() < 1e-15);
            assert!((Float::cos(x as f32) - (x as f32).cos()).abs() < 1e-6);
            assert!((Float::atan2(x, 0.5) - x.atan2(0.5)).abs() < 1e-15);
        }
    }
}
