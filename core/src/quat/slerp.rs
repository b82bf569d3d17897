//! The two weights of slerp, `slerp(p, q, u) = a·p + b·q`, from `c = p·q`:
//! with `cos θ = c`, `a = sin((1−u)θ)/sin θ` and `b = sin uθ / sin θ`.
//!
//! Both are smooth functions of `c` on the shorter arc: an error in `θ`
//! moves them only at second order near `θ = 0`, where they tend to
//! `(1 − u, u)`. That is why `acos(c)`, ill-conditioned near 1, still gives
//! accurate weights, why polynomials in `1 − c` can stand in for all the
//! trigonometry, and why no lerp fallback threshold is needed.

use crate::Float;

/// The weights `(a, b)` of `slerp(p, q, u) = a·p + b·q` for unit
/// quaternions with `p·q = c`: `a = sin((1−u)θ)/sin θ`,
/// `b = sin(uθ)/sin θ`, `cos θ = c`.
///
/// Accurate for every `θ`, including `θ → 0` (the weights tend to
/// `(1 − u, u)`), and exact at `u = 0` and `u = 1`. A type of `f32`'s
/// precision evaluates polynomials on the shorter arc (`c ≥ 0`,
/// `0 < u < 1`), within 2.4e-7 of the exact weights, with no division or
/// libm call; `f64`, and `f32` elsewhere, take `θ = acos c` from libm.
#[inline]
pub(crate) fn weights<F: Float>(c: F, u: F) -> (F, F) {
    if F::MANTISSA_DIGITS == f32::MANTISSA_DIGITS {
        // Exact both ways for a type of f32's precision (the conversions
        // fold away).
        let (a, b) = f32_weights(c.to_f64() as f32, u.to_f64() as f32);
        (F::from_f64(f64::from(a)), F::from_f64(f64::from(b)))
    } else {
        by_libm(c, u)
    }
}

/// Any `c` in `[−1, 1]` and any `u`, through libm: `θ = acos c`.
///
/// `sin θ = √((1 − c)(1 + c))` is `sin(acos c)` for this very `c` (`1 − c`
/// is exact for `c ≥ ½`), so the ratio `sin uθ / sin θ` stays consistent
/// however few digits of `θ` the rounding of `c` left. At `sin θ = 0` the
/// limit is taken: `(1 − u, u)` for equal keys, `p` itself for opposite ones
/// (no arc is preferred). `u = 0` and `u = 1` give `(1, 0)` and `(0, 1)`
/// exactly, so a slerp starts and ends on its keys to the last bit.
#[inline]
pub(crate) fn by_libm<F: Float>(c: F, u: F) -> (F, F) {
    if u == F::ZERO {
        return (F::ONE, F::ZERO);
    }
    if u == F::ONE {
        return (F::ZERO, F::ONE);
    }
    let c = c.clamp(-F::ONE, F::ONE);
    let sin_theta = ((F::ONE - c) * (F::ONE + c)).sqrt();
    if sin_theta <= F::ZERO {
        return if c > F::ZERO {
            (F::ONE - u, u)
        } else {
            (F::ONE, F::ZERO)
        };
    }
    let (sin_u, cos_u) = (u * c.acos()).sin_cos();
    let b = sin_u / sin_theta;
    (cos_u - c * b, b)
}

/// Minimax coefficients, in powers of `z = 1 − c ∈ [0, 1]`, of
/// `K(z) = θ / sin θ` (degree 9) and `T(z) = θ²` (degree 8), and in powers
/// of `y = (tθ)² ∈ [0, π²/4]` of `S(y) = sin √y / √y` (degree 4). Remez fits
/// in 40-digit arithmetic with the value at 0 pinned (so `θ = 0` gives
/// `(1 − u, u)` times `K(0) = 1`); rounded to `f32` they are within 3.0e-8,
/// 6.9e-8 and 2.3e-8 of the functions (the tests check this).
const K: [f32; 10] = [
    1.0,
    0.333_334_1,
    0.133_292_44,
    0.057_787_46,
    0.020_806_635,
    0.029_051_263,
    -0.033_116_49,
    0.051_664_304,
    -0.033_493_463,
    0.011_470_096,
];
const T: [f32; 9] = [
    0.0,
    1.999_998_6,
    0.333_393_78,
    0.088_139_966,
    0.032_706_8,
    -0.001_765_756_3,
    0.022_767_704,
    -0.014_499_275,
    0.006_659_288,
];
const S: [f32; 5] = [
    1.0,
    -0.166_666_61,
    0.008_333_088,
    -0.000_198_111_13,
    2.608_932_6e-6,
];

/// `f32` on the shorter arc (`c ≥ 0`) for `0 < u < 1`: polynomials only, no
/// division, square root or libm call. Everything else goes [`by_libm`].
///
/// `sin tθ / sin θ = t·K(z)·S(t²·T(z))` for `t = 1 − u` and `t = u`: `θ`
/// itself is never formed. Both weights are computed the same way rather
/// than `a` from `b` as in [`by_libm`]: `cos uθ − c·b` cancels as `u → 1`,
/// which cost a factor 1.6 in the worst rotation error. The polynomials are evaluated by Estrin's scheme (independent
/// pairs, then powers of the variable), which shortens the dependency chain
/// of Horner's rule from one step per degree to about one per doubling.
#[inline]
pub(crate) fn f32_weights(c: f32, u: f32) -> (f32, f32) {
    if !(c >= 0.0 && u > 0.0 && u < 1.0) {
        return by_libm(c, u);
    }
    let z = Float::max(1.0 - c, 0.0);
    let z2 = z * z;
    let z4 = z2 * z2;
    // The constant terms are added last, to a small correction, so that a
    // value near 1 is rounded once rather than once per term.
    let k = (K[1] + K[2] * z)
        + z2 * (K[3] + K[4] * z)
        + z4 * ((K[5] + K[6] * z) + z2 * (K[7] + K[8] * z) + z4 * K[9]);
    let k = K[0] + z * k;
    let theta2 = z
        * ((T[1] + T[2] * z)
            + z2 * (T[3] + T[4] * z)
            + z4 * ((T[5] + T[6] * z) + z2 * (T[7] + T[8] * z)));
    let weight = |t: f32| {
        let y = t * t * theta2;
        let y2 = y * y;
        t * k * (S[0] + y * ((S[1] + S[2] * y) + y2 * (S[3] + S[4] * y)))
    };
    (weight(1.0 - u), weight(u))
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    /// `(sin((1−u)θ)/sin θ, sin uθ/sin θ)` with `θ = acos c`, by std's `f64`
    /// functions (glibc, not libm).
    fn sines(c: f64, u: f64) -> (f64, f64) {
        let theta = c.acos();
        if theta == 0.0 {
            return (1.0 - u, u);
        }
        (
            ((1.0 - u) * theta).sin() / theta.sin(),
            (u * theta).sin() / theta.sin(),
        )
    }

    fn horner(coefficients: &[f32], x: f64) -> f64 {
        coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, &k| acc * x + f64::from(k))
    }

    /// `z = 1 − c` from 0 to 1, evenly and down to 1e-9 logarithmically.
    fn zs() -> impl Iterator<Item = f64> {
        (0..=2000)
            .map(|i| f64::from(i) / 2000.0)
            .chain((0..=80).map(|i| 10f64.powf(-1.0 - f64::from(i) / 10.0)))
    }

    #[test]
    fn fits_are_within_their_stated_errors() {
        let (mut k, mut t, mut s) = (0.0f64, 0.0f64, 0.0f64);
        for z in zs() {
            let theta = (1.0 - z).acos();
            let exact = if z == 0.0 { 1.0 } else { theta / theta.sin() };
            k = k.max((horner(&K, z) - exact).abs());
            t = t.max((horner(&T, z) - theta * theta).abs());
        }
        for i in 1..=4000 {
            let y = f64::from(i) / 4000.0 * PI * PI / 4.0;
            s = s.max((horner(&S, y) - y.sqrt().sin() / y.sqrt()).abs());
        }
        assert!(
            k <= 3.0e-8 && t <= 6.9e-8 && s <= 2.3e-8,
            "{k:e} {t:e} {s:e}"
        );
    }

    #[test]
    fn f32_weights_are_within_4_ulp_of_the_sines() {
        let mut worst = 0.0f64;
        for z in zs() {
            let c = (1.0 - z) as f32;
            for j in 0..=200 {
                let u = j as f32 / 200.0;
                let (a, b) = f32_weights(c, u);
                let (ea, eb) = sines(f64::from(c), f64::from(u));
                worst = worst.max((f64::from(a) - ea).abs().max((f64::from(b) - eb).abs()));
            }
        }
        // 4 ulp of 1: the polynomials' error plus the rounding of `1 − u`,
        // `K`, and the products.
        assert!(worst <= 2.4e-7, "{worst:e}");
    }

    #[test]
    fn f64_weights_match_the_sines() {
        for z in zs() {
            for j in 0..=50 {
                let (c, u) = (1.0 - z, f64::from(j) / 50.0);
                let ((a, b), (ea, eb)) = (by_libm(c, u), sines(c, u));
                assert!((a - ea).abs() < 1e-14 && (b - eb).abs() < 1e-14, "{c} {u}");
            }
        }
    }

    #[test]
    fn endpoints_are_exact_and_the_rest_falls_back_to_libm() {
        for c in [0.0f32, 0.3, 0.999, 1.0, -0.4, -1.0] {
            assert_eq!(f32_weights(c, 0.0), (1.0, 0.0));
            assert_eq!(f32_weights(c, 1.0), (0.0, 1.0));
        }
        // The longer arc and extrapolation, outside the polynomials' range.
        for (c, u) in [(-0.5f32, 0.3f32), (-0.999, 0.5), (0.5, 1.5), (0.5, -0.25)] {
            let (a, b) = f32_weights(c, u);
            let (ea, eb) = sines(f64::from(c), f64::from(u));
            // Relative: near c = −1 the weights grow as 1/sin θ.
            let tol = 1e-6 * ea.abs().max(eb.abs()).max(1.0);
            assert!((f64::from(a) - ea).abs() < tol && (f64::from(b) - eb).abs() < tol);
        }
        // Equal keys: lerp, the limit. Opposite keys: no arc, the start.
        assert_eq!(by_libm(1.0f64, 0.25), (0.75, 0.25));
        assert_eq!(by_libm(-1.0f64, 0.25), (1.0, 0.0));
        assert_eq!(f32_weights(1.0, 0.25), (0.75, 0.25));
        // Not a number in, no panic out.
        let (a, b) = f32_weights(f32::NAN, 0.5);
        assert!(a.is_finite() && b.is_finite());
    }
}
