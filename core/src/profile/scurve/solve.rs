//! The S-curve's closed forms: the pieces of constant jerk of a speed
//! change, of a move without a cruise (one parameter through every
//! case), of a rest-to-rest move, and the bracketed root search that
//! picks the parameter.

use crate::Float;

/// Up to three constant-jerk pieces `(duration, jerk)`: a speed change, a
/// cruise and a speed change, each of at most three.
pub(crate) type Pieces<F> = [(F, F); 3];

/// The time-optimal change from velocity `v0` and acceleration `a0` to
/// velocity `v1` at zero acceleration, with `|a| ≤ amax` and `|jerk| ≤ j`:
/// jerk towards the peak acceleration, hold it if it reaches `amax`, jerk
/// back to zero. The direction is that of `v1` against the velocity at
/// which `a0` alone, jerked to zero, would leave the axis.
pub(crate) fn speed_change<F: Float>(v0: F, a0: F, v1: F, amax: F, j: F) -> Pieces<F> {
    let v_stop = v0 + a0 * a0.abs() / (F::TWO * j);
    // Mirror a slow-down into a speed-up.
    let s = if v1 >= v_stop { F::ONE } else { -F::ONE };
    let (v0, a0, v1) = (s * v0, s * a0, s * v1);
    let peak_sq = j * (v1 - v0) + F::HALF * a0 * a0;
    let peak = peak_sq.max(F::ZERO).sqrt();
    let (t1, t2, t3) = if peak > amax {
        let ramps = (F::TWO * amax * amax - a0 * a0) / (F::TWO * j);
        (
            (amax - a0) / j,
            ((v1 - v0 - ramps) / amax).max(F::ZERO),
            amax / j,
        )
    } else {
        (((peak - a0) / j).max(F::ZERO), F::ZERO, peak / j)
    };
    [(t1, s * j), (t2, F::ZERO), (t3, -s * j)]
}

/// Where `pieces` take an axis at `(p, v, a)`, and in how long.
pub(super) fn run<F: Float>(mut p: F, mut v: F, mut a: F, pieces: &Pieces<F>) -> (F, F) {
    let sixth = F::ONE / F::from_f64(6.0);
    let mut t = F::ZERO;
    for &(d, j) in pieces {
        p += d * (v + d * (F::HALF * a + d * j * sixth));
        v += d * (a + F::HALF * d * j);
        a += d * j;
        t += d;
    }
    (p, t)
}

/// The jerk-limited move that reaches peak velocity `vp` and stops, with no
/// cruise: its distance and duration.
pub(super) fn through<F: Float>(
    v0: F,
    a0: F,
    vp: F,
    amax: F,
    j: F,
) -> (F, F, Pieces<F>, Pieces<F>) {
    let up = speed_change(v0, a0, vp, amax, j);
    let down = speed_change(vp, F::ZERO, F::ZERO, amax, j);
    let (p1, t1) = run(F::ZERO, v0, a0, &up);
    let (p2, t2) = run(p1, vp, F::ZERO, &down);
    (p2, t1 + t2, up, down)
}

/// Five constant-jerk pieces `(duration, jerk)` of a profile without a
/// cruise.
pub(super) type Ramps<F> = [(F, F); 5];

/// The profiles without a cruise, in coordinates where the first ramp is a
/// jerk up: ramp the acceleration up to `e1` (holding at the limit if it
/// gets there), down to `e2 ≤ 0` (holding at `-amax` if it gets there),
/// and up to zero at rest. One parameter `u` runs through them: on
/// `[0, 1]`, `e2 = -u·amax`; on `[1, 2]`, `e2 = -amax` held for
/// `(u − 1)·hold_max`. The velocity at rest fixes `e1`, of either sign
/// (`negative_peak`); the distance picks `u`.
///
/// With `c = a0² − 2·j·v0`, the quantity `2·e1²` (plus what a hold at
/// `amax` adds) is `need(u) = 2·amax²·u² + c` on `[0, 1]` and
/// `2·amax² + c + 2·j·amax·hold_max·(u − 1)` on `[1, 2]`: increasing in
/// `u`, so each condition on `e1` is an interval of `u` in closed form.
#[derive(Clone, Copy)]
pub(super) struct NoCruise<F> {
    v0: F,
    a0: F,
    amax: F,
    vmax: F,
    j: F,
    hold_max: F,
    inv_j: F,
    negative_peak: bool,
}

impl<F: Float> NoCruise<F> {
    pub(super) fn new(v0: F, a0: F, amax: F, vmax: F, j: F, negative_peak: bool) -> Self {
        // The longest hold at -amax: the velocity when it starts, plus
        // what the ramp into it took (none if the acceleration never
        // turns positive), stays under the limit.
        let ramp_v = if negative_peak {
            amax * amax / (F::TWO * j)
        } else {
            amax * amax / j
        };
        NoCruise {
            v0,
            a0,
            amax,
            vmax,
            j,
            hold_max: ((vmax - ramp_v) / amax).max(F::ZERO),
            inv_j: F::ONE / j,
            negative_peak,
        }
    }

    pub(super) fn need(&self, u: F) -> F {
        let NoCruise {
            v0, a0, amax, j, ..
        } = *self;
        let c = a0 * a0 - F::TWO * j * v0;
        if u <= F::ONE {
            F::TWO * amax * amax * u * u + c
        } else {
            F::TWO * amax * amax + c + F::TWO * j * amax * self.hold_max * (u - F::ONE)
        }
    }

    /// The `u` at which `need` reaches `n` (infinity if it never does).
    pub(super) fn inverse(&self, n: F) -> F {
        let (amax, c) = (self.amax, self.need(F::ZERO));
        let top = F::TWO * amax * amax;
        if n <= c {
            F::ZERO
        } else if n - c <= top {
            ((n - c) / top).sqrt()
        } else if self.hold_max > F::ZERO {
            F::ONE + (n - c - top) / (F::TWO * self.j * amax * self.hold_max)
        } else {
            F::from_f64(f64::INFINITY)
        }
    }

    /// Where profiles of this kind exist within the limits, as `[first,
    /// kink, kink, last]` values of `u` (the kinks, where a hold begins,
    /// clamped into the range); `None` if nowhere.
    pub(super) fn range(&self) -> Option<[F; 4]> {
        let NoCruise {
            a0, amax, vmax, j, ..
        } = *self;
        let top = if self.hold_max > F::ZERO {
            F::TWO
        } else {
            F::ONE
        };
        let (lo, hi) = if self.negative_peak {
            // e1 = -√(need/2) ≥ max(a0, e2): both negative, and need ≤
            // 2·e2² on [0, 1] comes down to c ≤ 0.
            if a0 >= F::ZERO || self.need(F::ZERO) > F::ZERO {
                return None;
            }
            (
                self.inverse(F::ZERO),
                self.inverse(F::TWO * a0 * a0).min(top),
            )
        } else {
            // e1 = √(need/2) ≥ a0; the peak velocity, e2²/j on [0, 1],
            // stays under the limit (on [1, 2] hold_max sees to it).
            let peak = if self.hold_max > F::ZERO {
                top
            } else {
                ((j * vmax).sqrt() / amax).min(F::ONE)
            };
            let m = a0.max(F::ZERO);
            (self.inverse(F::TWO * m * m), peak)
        };
        if lo > hi || lo.is_nan() || hi.is_nan() {
            return None;
        }
        let kink = self.inverse(F::TWO * amax * amax).clamp(lo, hi);
        let one = F::ONE.clamp(lo, hi);
        Some([lo, kink.min(one), kink.max(one), hi])
    }

    /// Distance, duration and pieces at `u`. Rounding that would take
    /// `need` below zero or `e1` past its bound is clamped.
    pub(super) fn pieces(&self, u: F) -> (F, F, Ramps<F>) {
        let NoCruise {
            v0, a0, amax, j, ..
        } = *self;
        let (e2, h2) = if u <= F::ONE {
            (-u * amax, F::ZERO)
        } else {
            (-amax, (u - F::ONE) * self.hold_max)
        };
        let mut need = self.need(u);
        if need < F::ZERO {
            need = F::ZERO;
        }
        let lo = if a0 > e2 { a0 } else { e2 };
        let mut e1 = (F::HALF * need).sqrt();
        let mut h1 = F::ZERO;
        if self.negative_peak {
            e1 = -e1;
        } else if e1 > amax {
            h1 = (need - F::TWO * amax * amax) * self.inv_j / (F::TWO * amax);
            e1 = amax;
        }
        if e1 < lo {
            e1 = lo;
        }
        let (d1, d3, d5) = (
            (e1 - a0) * self.inv_j,
            (e1 - e2) * self.inv_j,
            -e2 * self.inv_j,
        );
        // Piecewise-linear acceleration a0 → e1, e1, e1 → e2, e2, e2 → 0:
        // each piece adds d·v + d²·(2·a_start + a_end)/6 to the position
        // and d·(a_start + a_end)/2 to the velocity.
        let sixth = F::ONE / F::from_f64(6.0);
        let mut v = v0;
        let mut p = d1 * (v + d1 * (F::TWO * a0 + e1) * sixth);
        v += d1 * (a0 + e1) * F::HALF;
        p += h1 * (v + h1 * e1 * F::HALF);
        v += h1 * e1;
        p += d3 * (v + d3 * (F::TWO * e1 + e2) * sixth);
        v += d3 * (e1 + e2) * F::HALF;
        p += h2 * (v + h2 * e2 * F::HALF);
        v += h2 * e2;
        p += d5 * (v + d5 * e2 * F::TWO * sixth);
        let pieces = [(d1, j), (h1, F::ZERO), (d3, -j), (h2, F::ZERO), (d5, j)];
        (p, d1 + h1 + d3 + h2 + d5, pieces)
    }
}

/// The time-optimal S-curve over distance `d > 0` from rest to rest, in
/// closed form: jerk ramps of `tj`, whole speed changes of `ta`, a cruise
/// of `tv`.
///
/// - Reaching the velocity limit (`tv = d/v − ta ≥ 0`): `tj = a/j`,
///   `ta = a/j + v/a` if `v·j ≥ a²` (the acceleration limit is reached),
///   else `tj = √(v/j)`, `ta = 2·tj`.
/// - Not reaching it: `tj = a/j`, `ta = tj/2 + √(tj²/4 + d/a)` if
///   `d ≥ 2·a³/j²`, else `tj = ∛(d/(2j))`, `ta = 2·tj`.
pub(super) fn rest_to_rest_pieces<F: Float>(d: F, v: F, a: F, j: F) -> [(F, F); 7] {
    let (mut tj, mut ta) = if v * j >= a * a {
        (a / j, a / j + v / a)
    } else {
        let tj = (v / j).sqrt();
        (tj, F::TWO * tj)
    };
    let mut tv = d / v - ta;
    if tv < F::ZERO {
        tv = F::ZERO;
        if d * j * j >= F::TWO * a * a * a {
            tj = a / j;
            let h = F::HALF * tj;
            ta = h + (h * h + d / a).sqrt();
        } else {
            // ∛(d/(2j)): f64's, then a Newton step in F.
            let c = d / (F::TWO * j);
            let mut x = F::from_f64(libm::cbrt(c.to_f64()));
            if x > F::ZERO {
                x -= (x * x * x - c) / (F::from_f64(3.0) * x * x);
            }
            tj = x;
            ta = F::TWO * tj;
        }
    }
    let hold = (ta - F::TWO * tj).max(F::ZERO);
    [
        (tj, j),
        (hold, F::ZERO),
        (tj, -j),
        (tv, F::ZERO),
        (tj, -j),
        (hold, F::ZERO),
        (tj, j),
    ]
}

/// A root of `g` between `a` and `b`, where `g` differs in sign: Brent's
/// method (inverse quadratic or secant steps where they make progress,
/// bisection where they do not), until `|g| ≤ tol` or the bracket is a few
/// ulps wide.
pub(crate) fn root<F: Float>(
    (mut a, mut fa): (F, F),
    (mut b, mut fb): (F, F),
    tol: F,
    g: impl Fn(F) -> F,
) -> F {
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..100 {
        if (fb > F::ZERO) == (fc > F::ZERO) {
            (c, fc) = (a, fa);
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            (a, fa) = (b, fb);
            (b, fb) = (c, fc);
            (c, fc) = (a, fa);
        }
        let step_tol = F::TWO * F::EPSILON * b.abs() + F::EPSILON * F::EPSILON;
        let half = F::HALF * (c - b);
        if half.abs() <= step_tol || fb.abs() <= tol {
            return b;
        }
        if e.abs() >= step_tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                (F::TWO * half * s, F::ONE - s)
            } else {
                let (q, r) = (fa / fc, fb / fc);
                (
                    s * (F::TWO * half * q * (q - r) - (b - a) * (r - F::ONE)),
                    (q - F::ONE) * (r - F::ONE) * (s - F::ONE),
                )
            };
            if p > F::ZERO {
                q = -q;
            } else {
                p = -p;
            }
            let limit = (F::from_f64(3.0) * half * q - (step_tol * q).abs()).min((e * q).abs());
            if F::TWO * p < limit {
                e = d;
                d = p / q;
            } else {
                d = half;
                e = d;
            }
        } else {
            d = half;
            e = d;
        }
        (a, fa) = (b, fb);
        b += if d.abs() > step_tol {
            d
        } else if half > F::ZERO {
            step_tol
        } else {
            -step_tol
        };
        fb = g(b);
    }
    b
}
