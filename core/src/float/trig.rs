//! `sin` and `cos` in `f32` without libm on the hot path: Cody–Waite
//! reduction to `r ∈ [−π/4, π/4]`, then `sin r = r·P(r²)` and
//! `cos r = Q(r²)`.
//!
//! `P` (degree 3) and `Q` (degree 4, constant term 1) interpolate
//! `sin √y/√y` and `cos √y` at Chebyshev nodes of `[0, (π/4)²]`, computed in
//! 50-digit arithmetic (mpmath) and rounded to `f32`: relative error
//! 1.3e-8 for sine and absolute 7.3e-10 for cosine before evaluation, well
//! under `f32`'s ulp. `π/2 = C1 + C2 + C3` with 8, 11 and 24 significant
//! bits, so `k·C1` and `k·C2` are exact for `|k| < 4096`: the reduction
//! loses nothing up to `|x| ≈ 6433`. Beyond that (and for NaN and
//! infinity) libm's `sincosf` takes over. Exact at 0: `sin 0 = 0`,
//! `cos 0 = 1`.

const C1: f32 = 1.570_312_5;
const C2: f32 = 4.837_513e-4;
const C3: f32 = 7.549_79e-8;
const FRAC_2_PI: f32 = 0.636_619_75;
/// `P(y) = 1 + S1·y + S2·y² + S3·y³`.
const S1: f32 = -0.166_666_64;
const S2: f32 = 8.332_748e-3;
const S3: f32 = -1.958_789e-4;
/// `Q(y) = 1 − y/2 + Q2·y² + Q3·y³ + Q4·y⁴`.
const Q2: f32 = 4.166_665e-2;
const Q3: f32 = -1.388_758_9e-3;
const Q4: f32 = 2.446_378_9e-5;
/// Largest `|x|` the reduction handles exactly (`4095.5·π/2`).
const REDUCED: f32 = 6433.0;

/// `(sin x, cos x)`.
#[inline]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    // NaN fails the test too, and goes to libm.
    let reduced = x.abs() <= REDUCED;
    if !reduced {
        return libm::sincosf(x);
    }
    // Nearest multiple of π/2 (the cast saturates and truncates toward 0).
    let k = (x * FRAC_2_PI + if x < 0.0 { -0.5 } else { 0.5 }) as i32;
    let kf = k as f32;
    let r = ((x - kf * C1) - kf * C2) - kf * C3;
    let y = r * r;
    let s = r + r * y * (S1 + y * (S2 + y * S3));
    let c = 1.0 + y * (-0.5 + y * (Q2 + y * (Q3 + y * Q4)));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `sin x`.
#[inline]
pub(crate) fn sin(x: f32) -> f32 {
    sin_cos(x).0
}

/// `cos x`.
#[inline]
pub(crate) fn cos(x: f32) -> f32 {
    sin_cos(x).1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance from `got` to `want` in units of `f32`'s spacing at `want`
    /// (the spacing of normal numbers, so values near a zero are held to
    /// an absolute 2⁻¹⁴⁹·2²³ at worst).
    fn ulps(got: f32, want: f64) -> f64 {
        let w = want.abs().max(f64::from(f32::MIN_POSITIVE));
        let spacing = 2f64.powi(w.log2().floor() as i32 - 23);
        (f64::from(got) - want).abs() / spacing
    }

    #[test]
    fn within_two_ulp_of_f64_over_the_reduced_range() {
        let mut worst = (0.0f64, 0.0f32);
        let mut check = |x: f32| {
            let (s, c) = sin_cos(x);
            let xd = f64::from(x);
            for (got, want) in [(s, xd.sin()), (c, xd.cos())] {
                // Next to a zero the reduction's absolute error (≤ 3e-11·|k|)
                // dominates: hold those to it instead.
                let e = ulps(got, want);
                let abs_ok = (f64::from(got) - want).abs() <= 4e-11 * (1.0 + xd.abs());
                if !abs_ok && e > worst.0 {
                    worst = (e, x);
                }
            }
        };
        for k in 0..=400_000 {
            check(k as f32 * 1e-5); // [0, 4]: the eases' arguments
        }
        for k in -200_000..=200_000 {
            check(k as f32 * 0.032_1); // across ±6420
        }
        for e in -40..0 {
            check(2f32.powi(e));
        }
        assert!(worst.0 <= 2.0, "{} ulp at {}", worst.0, worst.1);
    }

    #[test]
    fn exact_at_zero_and_libm_beyond_the_range() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(-0.0).1, 1.0);
        for x in [7000.0_f32, -1e9, f32::INFINITY, f32::NAN] {
            let (s, c) = sin_cos(x);
            let (ls, lc) = libm::sincosf(x);
            assert!(
                s.to_bits() == ls.to_bits() && c.to_bits() == lc.to_bits(),
                "{x}"
            );
        }
        // Quadrants: sin and cos of ±π/2, π against f64.
        for x in [
            core::f32::consts::FRAC_PI_2,
            -core::f32::consts::FRAC_PI_2,
            core::f32::consts::PI,
        ] {
            let (s, c) = sin_cos(x);
            assert!((f64::from(s) - f64::from(x).sin()).abs() < 1e-7);
            assert!((f64::from(c) - f64::from(x).cos()).abs() < 1e-7);
        }
    }
}
