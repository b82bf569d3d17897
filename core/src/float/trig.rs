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
//! loses nothing up to `|x| ≈ 6433`. Beyond that, in four parts of 6, 6,
//! 6 and 24 bits (exact for `|k| < 2¹⁸`, `|x| ≈ 411 774`). So no `f64` is
//! involved: libm's `sincosf` reduces in double, which on a Cortex-M4F
//! (single precision only) links eleven soft-double routines, about 7 KB
//! of flash, for angles no servo has. Past 411 774 rad (where an `f32`
//! angle resolves 0.03 rad at best) there is no angle left to speak of:
//! `sin 0` and `cos 0`; NaN and infinity give NaN. Exact at 0: `sin 0 = 0`, `cos 0 = 1`.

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
/// `π/2 = W1 + W2 + W3 + W4` with 6, 6, 6 and 24 significant bits
/// (rounded from 80 digits): `k·W1`, `k·W2`, `k·W3` exact for
/// `|k| < 2¹⁸`.
const W1: f32 = 1.5625;
const W2: f32 = 0.008_300_781;
const W3: f32 = -4.410_743_7e-6;
const W4: f32 = -4.371_139e-8;
/// Largest `|x|` the wide reduction handles exactly (`(2¹⁸ − ½)·π/2`).
const WIDE: f32 = 411_774.0;

/// `(sin x, cos x)`.
#[inline]
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    // Nearest multiple of π/2 (the cast truncates toward 0).
    let quarters = |x: f32| (x * FRAC_2_PI + if x < 0.0 { -0.5 } else { 0.5 }) as i32;
    let a = x.abs();
    // NaN fails every test.
    let (k, r) = if a <= REDUCED {
        let k = quarters(x);
        let kf = k as f32;
        (k, ((x - kf * C1) - kf * C2) - kf * C3)
    } else if a <= WIDE {
        let k = quarters(x);
        let kf = k as f32;
        (k, (((x - kf * W1) - kf * W2) - kf * W3) - kf * W4)
    } else if a.is_finite() {
        (0, 0.0)
    } else {
        return (f32::NAN, f32::NAN);
    };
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
    fn exact_at_zero_and_within_two_ulp_of_f64_beyond_the_quarter_turns() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(sin_cos(-0.0).1, 1.0);
        // Past 6433 rad, whole turns off first: f64's sine within 2 ulp,
        // or within the reduction's absolute error next to a zero, up to
        // 65 535 turns.
        let mut worst = (0.0f64, 0.0f32);
        let mut n = 0;
        for k in -100_000..=100_000 {
            let x = k as f32 * 4.117_71;
            if x.abs() <= REDUCED {
                continue;
            }
            let (s, c) = sin_cos(x);
            let xd = f64::from(x);
            for (got, want) in [(s, xd.sin()), (c, xd.cos())] {
                let abs_ok = (f64::from(got) - want).abs() <= 3e-8;
                let e = ulps(got, want);
                if !abs_ok && e > worst.0 {
                    worst = (e, x);
                }
            }
            n += 1;
        }
        assert!(n > 190_000, "{n}");
        assert!(worst.0 <= 2.0, "{} ulp at {}", worst.0, worst.1);
        // NaN for no angle; within [−1, 1] however far.
        for x in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        for x in [1e9f32, -3e12, f32::MAX, f32::MIN] {
            let (s, c) = sin_cos(x);
            assert!(s.abs() <= 1.0 && c.abs() <= 1.0, "{x}: {s} {c}");
        }
    }
}
