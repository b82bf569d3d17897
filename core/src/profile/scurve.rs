//! Jerk-limited (S-curve) time-optimal moves to rest: from rest or from any
//! velocity and acceleration the axis can be in (retargeting mid-move).

use super::*;

/// One phase of constant jerk of an [`SCurve`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JerkPhase<F> {
    pub(crate) t0: F,
    pub(crate) dur: F,
    pub(crate) p0: F,
    pub(crate) v0: F,
    pub(crate) a0: F,
    pub(crate) jerk: F,
}

impl<F: Float> JerkPhase<F> {
    fn eval(&self, tau: F) -> Sample<F> {
        let (a, j) = (self.a0, self.jerk);
        let half = F::HALF * tau;
        let third = F::ONE / F::from_f64(3.0);
        Sample::new(
            self.p0 + tau * (self.v0 + half * (a + j * tau * third)),
            self.v0 + tau * (a + half * j),
            a + j * tau,
        )
    }
}

/// Up to three constant-jerk pieces `(duration, jerk)`: a speed change, a
/// cruise and a speed change, each of at most three.
type Pieces<F> = [(F, F); 3];

/// The time-optimal change from velocity `v0` and acceleration `a0` to
/// velocity `v1` at zero acceleration, with `|a| ≤ amax` and `|jerk| ≤ j`:
/// jerk towards the peak acceleration, hold it if it reaches `amax`, jerk
/// back to zero. The direction is that of `v1` against the velocity at
/// which `a0` alone, jerked to zero, would leave the axis.
fn speed_change<F: Float>(v0: F, a0: F, v1: F, amax: F, j: F) -> Pieces<F> {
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
fn run<F: Float>(mut p: F, mut v: F, mut a: F, pieces: &Pieces<F>) -> (F, F) {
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
fn through<F: Float>(v0: F, a0: F, vp: F, amax: F, j: F) -> (F, F, Pieces<F>, Pieces<F>) {
    let up = speed_change(v0, a0, vp, amax, j);
    let down = speed_change(vp, F::ZERO, F::ZERO, amax, j);
    let (p1, t1) = run(F::ZERO, v0, a0, &up);
    let (p2, t2) = run(p1, vp, F::ZERO, &down);
    (p2, t1 + t2, up, down)
}

/// Five constant-jerk pieces `(duration, jerk)` of a profile without a
/// cruise.
type Ramps<F> = [(F, F); 5];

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
struct NoCruise<F> {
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
    fn new(v0: F, a0: F, amax: F, vmax: F, j: F, negative_peak: bool) -> Self {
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

    fn need(&self, u: F) -> F {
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
    fn inverse(&self, n: F) -> F {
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
    fn range(&self) -> Option<[F; 4]> {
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
    fn pieces(&self, u: F) -> (F, F, Ramps<F>) {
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
fn rest_to_rest_pieces<F: Float>(d: F, v: F, a: F, j: F) -> [(F, F); 7] {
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
fn root<F: Float>(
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

/// A time-optimal single-axis move under velocity, acceleration **and jerk**
/// limits, to rest at a target: the S-curve.
///
/// Acceleration ramps at the jerk limit instead of jumping, so the profile
/// has up to seven phases (jerk up, hold the acceleration limit, jerk down,
/// cruise at the velocity limit, and the mirror image to stop), and the
/// reduced forms when the move is too short to reach the acceleration or
/// velocity limit. It starts from rest ([`SCurve::rest_to_rest`]) or from
/// any velocity and acceleration the axis can be in
/// ([`SCurve::retarget`]), so a move under way can be sent somewhere else
/// without a jump in velocity or acceleration.
///
/// The acceleration bound is the smaller of the [`Limits`]' acceleration
/// and deceleration, in both directions. Durations and switching times
/// agree with the `ruckig` library's to within 1e-6 of the duration
/// (tested on 3000 random moves, half of them starting in motion).
///
/// ```
/// use servoease::{Limits, Profile, SCurve};
/// // 1 unit at up to 1/s, 2/s², 5/s³: 0.4 s of jerk reaches 2/s².
/// let lim = Limits::new(1.0_f64, 2.0)?;
/// let mv = SCurve::rest_to_rest(0.0, 1.0, lim, 5.0)?;
/// // Reaches 1/s: ramps of 0.4 s around a hold of 0.1 s, a cruise of
/// // 0.1 s, and the same to stop: d/v + v/a + a/j = 1.9 s.
/// assert!((mv.duration() - 1.9).abs() < 1e-12);
/// assert_eq!(mv.eval(mv.duration()).pos, 1.0);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct SCurve<F> {
    phases: Vec<JerkPhase<F>, 7>,
    start: F,
    end: F,
    duration: F,
}

impl<F: Float> SCurve<F> {
    /// A rest-to-rest move from `start` to `end` under `limits` and the
    /// jerk limit `jerk` (units/s³).
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`].
    pub fn rest_to_rest(start: F, end: F, limits: Limits<F>, jerk: F) -> Result<Self, Error> {
        Self::retarget(Sample::at_rest(start), end, limits, jerk)
    }

    /// A move from the state `from` (position, velocity, acceleration) to
    /// rest at `end`, in the shortest time the limits allow.
    ///
    /// ```
    /// use servoease::{Limits, Profile, SCurve, Sample};
    /// let lim = Limits::new(1.0_f64, 2.0)?;
    /// let first = SCurve::rest_to_rest(0.0, 1.0, lim, 5.0)?;
    /// // Half-way through, send it back to -0.5: no jump in velocity.
    /// let now = first.eval(0.6);
    /// let back = SCurve::retarget(now, -0.5, lim, 5.0)?;
    /// assert_eq!(back.eval(0.0), now);
    /// assert_eq!(back.eval(back.duration()).pos, -0.5);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`];
    /// [`Error::OutOfRange`] if the state is outside the limits: an
    /// acceleration above the bound, or a velocity that even the fastest
    /// ramp of the acceleration to zero would carry past the velocity limit.
    pub fn retarget(from: Sample<F>, end: F, limits: Limits<F>, jerk: F) -> Result<Self, Error> {
        let (p0, v0, a0) = (finite(from.pos)?, finite(from.vel)?, finite(from.acc)?);
        let end = finite(end)?;
        let j = positive_limit(jerk)?;
        let vmax = limits.velocity;
        let amax = limits.acceleration.min(limits.deceleration);
        // A state a previous profile left (rounding included) is in range.
        let slack = F::ONE + F::from_f64(1e-9);
        let v_stop = v0 + a0 * a0.abs() / (F::TWO * j);
        if a0.abs() > amax * slack || v0.abs() > vmax * slack || v_stop.abs() > vmax * slack {
            return Err(Error::OutOfRange);
        }
        let a0 = a0.clamp(-amax, amax);
        let mut out = SCurve {
            phases: Vec::new(),
            start: p0,
            end,
            duration: F::ZERO,
        };
        let dist = end - p0;
        if dist == F::ZERO && v0 == F::ZERO && a0 == F::ZERO {
            return Ok(out);
        }
        if v0 == F::ZERO && a0 == F::ZERO {
            // From rest: the closed form, symmetric.
            let mut state = (p0, v0, a0);
            let dir = dist.signum0();
            for (d, jk) in rest_to_rest_pieces(dist.abs(), vmax, amax, j) {
                state = out.push(state, d, dir * jk)?;
            }
            return out.finished(state);
        }
        // The best of: cruising at either velocity limit, and every profile
        // without a cruise that stops exactly at the target.
        let mut best: Option<(F, [(F, F); 7])> = None;
        let mut consider = |t: F, pieces: [(F, F); 7]| {
            if t.is_finite() && best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, pieces));
            }
        };
        for vc in [vmax, -vmax] {
            let (d, t, up, down) = through(v0, a0, vc, amax, j);
            let cruise = (dist - d) / vc;
            if cruise >= F::ZERO {
                let [u0, u1, u2] = up;
                let [d0, d1, d2] = down;
                consider(t + cruise, [u0, u1, u2, (cruise, F::ZERO), d0, d1, d2]);
            }
        }
        for s in [F::ONE, -F::ONE] {
            for negative_peak in [false, true] {
                let f = NoCruise::new(s * v0, s * a0, amax, vmax, j, negative_peak);
                let Some(points) = f.range() else {
                    continue;
                };
                let g = |u: F| f.pieces(u).0 - s * dist;
                let tol = F::EPSILON * F::from_f64(4.0) * dist.abs();
                let mut prev: Option<(F, F)> = None;
                for u in points {
                    if prev.is_some_and(|(lo, _)| u <= lo) {
                        continue;
                    }
                    let gu = g(u);
                    // Along the positive-peak profiles the distance grows
                    // with u: past the target at the first, none reaches it.
                    if prev.is_none() && !negative_peak && gu > tol {
                        break;
                    }
                    let hit = if gu == F::ZERO {
                        Some(u)
                    } else if let Some((lo, glo)) = prev
                        && glo != F::ZERO
                        && (glo < F::ZERO) != (gu < F::ZERO)
                    {
                        Some(root((lo, glo), (u, gu), tol, g))
                    } else {
                        None
                    };
                    if let Some(x) = hit {
                        let (_, t, pieces) = f.pieces(x);
                        let mut all = [(F::ZERO, F::ZERO); 7];
                        for (slot, &(d, jk)) in all.iter_mut().zip(&pieces) {
                            *slot = (d, s * jk);
                        }
                        consider(t, all);
                    }
                    prev = Some((u, gu));
                }
            }
        }
        let Some((_, pieces)) = best else {
            return Err(Error::NotFinite);
        };
        let mut state = (p0, v0, a0);
        for &(d, jk) in &pieces {
            state = out.push(state, d, jk)?;
        }
        out.finished(state)
    }

    /// A rest-to-rest move from `start` to `end` that takes exactly
    /// `duration` (at least its shortest time): the same ramps at the jerk
    /// and acceleration limits, cruising at the lowest speed that arrives
    /// in time. Several axes given the slowest one's time this way arrive
    /// together ([`TimeSync::with_jerk`]).
    ///
    /// ```
    /// use servoease::{Limits, Profile, SCurve};
    /// let lim = Limits::new(1.0_f64, 2.0)?;
    /// let mv = SCurve::in_time(0.0, 0.5, lim, 5.0, 2.0)?;
    /// assert!((mv.duration() - 2.0).abs() < 1e-12);
    /// assert!((mv.eval(2.0 - 1e-9).pos - 0.5).abs() < 1e-9);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`SCurve::rest_to_rest`], and [`Error::NonPositiveDuration`];
    /// [`Error::OutOfRange`] if `duration` is shorter than the shortest.
    pub fn in_time(
        start: F,
        end: F,
        limits: Limits<F>,
        jerk: F,
        duration: F,
    ) -> Result<Self, Error> {
        let t = positive_duration(duration)?;
        let fastest = Self::rest_to_rest(start, end, limits, jerk)?;
        if t < fastest.duration * (F::ONE - F::EPSILON * F::from_f64(64.0)) {
            return Err(Error::OutOfRange);
        }
        let dist = end - start;
        if dist == F::ZERO || t <= fastest.duration {
            return Ok(fastest);
        }
        let (dir, big) = (dist.signum0(), dist.abs());
        let amax = limits.acceleration.min(limits.deceleration);
        // A speed-up to v and the mirror-image slow-down take 2τ(v) and
        // cover v·τ(v); cruising at v fills the rest: T(v) = τ(v) + D/v,
        // which falls from infinity at v → 0 to the shortest time.
        let tau = |v: F| {
            run(
                F::ZERO,
                F::ZERO,
                F::ZERO,
                &speed_change(F::ZERO, F::ZERO, v, amax, jerk),
            )
            .1
        };
        let h = |v: F| tau(v) + big / v - t;
        let hi = fastest.peak_velocity();
        let lo = F::HALF * big / t;
        let (hlo, hhi) = (h(lo), h(hi));
        let v = if hhi >= F::ZERO {
            hi
        } else {
            root((lo, hlo), (hi, hhi), F::EPSILON * F::from_f64(4.0) * t, h)
        };
        let ramp = speed_change(F::ZERO, F::ZERO, v, amax, jerk);
        let cruise = (t - F::TWO * tau(v)).max(F::ZERO);
        let mut out = SCurve {
            phases: Vec::new(),
            start,
            end,
            duration: F::ZERO,
        };
        let mut state = (start, F::ZERO, F::ZERO);
        for &(d, jk) in ramp.iter().chain(&[(cruise, F::ZERO)]) {
            state = out.push(state, d, dir * jk)?;
        }
        for &(d, jk) in &ramp {
            state = out.push(state, d, -dir * jk)?;
        }
        out.duration = t;
        out.finished(state)
    }

    /// The profile, if its duration and the state its last phase ends in
    /// are finite. Limits near the ends of the type can overflow a phase's
    /// state even where every duration is finite; each phase starts where
    /// the one before ends, and an infinity or NaN carries through every
    /// phase after it (each lasts longer than zero), so the last state
    /// speaks for all.
    fn finished(self, (p, v, a): (F, F, F)) -> Result<Self, Error> {
        if self.duration.is_finite() && p.is_finite() && v.is_finite() && a.is_finite() {
            Ok(self)
        } else {
            Err(Error::NotFinite)
        }
    }

    fn push(&mut self, (p, v, a): (F, F, F), dur: F, jerk: F) -> Result<(F, F, F), Error> {
        if dur <= F::ZERO {
            return Ok((p, v, a));
        }
        let phase = JerkPhase {
            t0: self.duration,
            dur,
            p0: p,
            v0: v,
            a0: a,
            jerk,
        };
        self.phases.push(phase).map_err(|_| Error::TooManyKeys)?;
        self.duration += dur;
        let s = phase.eval(dur);
        Ok((s.pos, s.vel, s.acc))
    }

    /// Start position.
    pub fn start(&self) -> F {
        self.start
    }

    /// Target position.
    pub fn end(&self) -> F {
        self.end
    }

    /// Times at which the jerk changes, from 0 to the duration (phases of
    /// equal jerk side by side count as one).
    pub fn switch_times(&self) -> impl Iterator<Item = F> + '_ {
        core::iter::once(F::ZERO).chain(self.phases.iter().enumerate().filter_map(move |(k, p)| {
            let next = self.phases.get(k + 1).map(|n| n.jerk);
            (next != Some(p.jerk)).then_some(p.t0 + p.dur)
        }))
    }

    /// The highest speed reached.
    pub fn peak_velocity(&self) -> F {
        self.phases.iter().fold(F::ZERO, |m, p| {
            let mut m = m.max(p.v0.abs()).max(p.eval(p.dur).vel.abs());
            // A speed extreme inside the phase, where the acceleration
            // crosses zero.
            if p.jerk != F::ZERO {
                let tau = -p.a0 / p.jerk;
                if tau > F::ZERO && tau < p.dur {
                    m = m.max(p.eval(tau).vel.abs());
                }
            }
            m
        })
    }
}

impl<F: Float> SCurve<F> {
    /// The normalized shape of a rest-to-rest move ([`SCurve::rest_to_rest`]
    /// or [`SCurve::in_time`]), as an [`SCurveEase`]; `None` for a move
    /// that starts in motion or goes nowhere.
    pub fn ease(&self) -> Option<SCurveEase<F>> {
        let first = self.phases.first()?;
        if first.v0 != F::ZERO || first.a0 != F::ZERO || self.duration <= F::ZERO {
            return None;
        }
        let t = self.duration;
        let ramp = first.dur;
        let peak_acc = first.jerk.abs() * ramp;
        let hold = (self.peak_velocity() / peak_acc - ramp).max(F::ZERO);
        SCurveEase::new(ramp / t, hold / t).ok()
    }
}

impl<F: Float> Profile<F> for SCurve<F> {
    type Output = Sample<F>;

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> Sample<F> {
        let t = clamp_time(t, self.duration);
        if t >= self.duration {
            return Sample::at_rest(self.end);
        }
        let phase = self
            .phases
            .iter()
            .find(|p| t < p.t0 + p.dur)
            .or(self.phases.last());
        match phase {
            Some(p) => p.eval(t - p.t0),
            None => Sample::at_rest(self.end),
        }
    }
}

/// The normalized shape of a rest-to-rest S-curve, as an [`Ease`]: jerk
/// ramps of `ramp` (a fraction of the move's time) into and out of each
/// acceleration hold of `hold`, speeding up and, in mirror image, slowing
/// down, with a cruise between: `4·ramp + 2·hold ≤ 1`. The acceleration
/// is continuous, so the jerk is bounded (by `1/(ramp·(ramp + hold)·(1 −
/// 2·ramp − hold))` in normalized units).
///
/// ```
/// use servoease::{Ease, Limits, Profile, SCurve, SCurveEase};
/// let mv = SCurve::rest_to_rest(0.0_f64, 1.0, Limits::new(1.0, 2.0)?, 5.0)?;
/// let e = mv.ease().unwrap();
/// // Ramps of 0.4 s and holds of 0.1 s in 1.9 s.
/// assert!((e.ramp() - 0.4 / 1.9).abs() < 1e-12 && (e.hold() - 0.1 / 1.9).abs() < 1e-12);
/// assert!((e.eval(0.3).pos - mv.eval(0.3 * 1.9).pos).abs() < 1e-12);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SCurveEase<F> {
    ramp: F,
    hold: F,
    vel: F,
    acc: F,
    jerk: F,
}

impl<F: Float> SCurveEase<F> {
    /// The shape with jerk ramps of `ramp` and acceleration holds of
    /// `hold`, as fractions of the move's time.
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::OutOfRange`] unless `ramp > 0`,
    /// `hold ≥ 0` and `4·ramp + 2·hold ≤ 1`.
    pub fn new(ramp: F, hold: F) -> Result<Self, Error> {
        let (ramp, hold) = (finite(ramp)?, finite(hold)?);
        let used = F::from_f64(4.0) * ramp + F::TWO * hold;
        if ramp <= F::ZERO || hold < F::ZERO || used > F::ONE + F::from_f64(1e-9) {
            return Err(Error::OutOfRange);
        }
        // Cruise speed v: each half covers v·(2r + h)/2 speeding up and
        // v·(1/2 − 2r − h) cruising, ½ in all.
        let vel = F::ONE / (F::ONE - F::TWO * ramp - hold);
        let acc = vel / (ramp + hold);
        Ok(SCurveEase {
            ramp,
            hold,
            vel,
            acc,
            jerk: acc / ramp,
        })
    }

    /// Each jerk ramp, as a fraction of the move's time.
    pub fn ramp(&self) -> F {
        self.ramp
    }

    /// Each acceleration hold, as a fraction of the move's time.
    pub fn hold(&self) -> F {
        self.hold
    }

    /// Peak normalized velocity, acceleration and jerk (over unit time and
    /// distance).
    pub fn peaks(&self) -> [F; 3] {
        [self.vel, self.acc, self.jerk]
    }

    /// The first half, `t ≤ ½`.
    fn half(&self, t: F) -> Sample<F> {
        let (r, h, a, j) = (self.ramp, self.hold, self.acc, self.jerk);
        let sixth = F::ONE / F::from_f64(6.0);
        if t < r {
            return Sample::new(j * t * t * t * sixth, F::HALF * j * t * t, j * t);
        }
        let (v1, p1) = (F::HALF * a * r, a * r * r * sixth);
        let d = t - r;
        if d < h {
            return Sample::new(p1 + v1 * d + F::HALF * a * d * d, v1 + a * d, a);
        }
        let (v2, p2) = (v1 + a * h, p1 + v1 * h + F::HALF * a * h * h);
        let d = d - h;
        if d < r {
            return Sample::new(
                p2 + v2 * d + F::HALF * a * d * d - j * d * d * d * sixth,
                v2 + a * d - F::HALF * j * d * d,
                a - j * d,
            );
        }
        let p3 = p2 + v2 * r + F::HALF * a * r * r - j * r * r * r * sixth;
        Sample::new(p3 + self.vel * (d - r), self.vel, F::ZERO)
    }
}

impl<F: Float> Ease<F> for SCurveEase<F> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = t.clamp(F::ZERO, F::ONE);
        if t <= F::HALF {
            self.half(t)
        } else if t >= F::ONE {
            Sample::at_rest(F::ONE)
        } else {
            let m = self.half(F::ONE - t);
            Sample::new(F::ONE - m.pos, m.vel, -m.acc)
        }
    }
}

#[cfg(test)]
mod tests {

    use super::*;
    use std::vec::Vec as StdVec;
    use std::{format, string::String};

    /// One row of `core/testdata/scurve-ruckig.csv`.
    struct Reference {
        p0: f64,
        v0: f64,
        a0: f64,
        pf: f64,
        vmax: f64,
        amax: f64,
        jmax: f64,
        duration: f64,
        switches: StdVec<f64>,
    }

    fn references() -> StdVec<Reference> {
        include_str!("../../testdata/scurve-ruckig.csv")
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let f: StdVec<&str> = l.split(' ').collect();
                let n = |k: usize| f[k].parse::<f64>().unwrap();
                Reference {
                    p0: n(0),
                    v0: n(1),
                    a0: n(2),
                    pf: n(3),
                    vmax: n(4),
                    amax: n(5),
                    jmax: n(6),
                    duration: n(7),
                    switches: f
                        .get(8)
                        .filter(|s| !s.is_empty())
                        .map(|s| s.split(';').map(|x| x.parse().unwrap()).collect())
                        .unwrap_or_default(),
                }
            })
            .collect()
    }

    /// Switching times with phases shorter than `tiny` merged away, as the
    /// reference drops ruckig's.
    fn switches(mv: &SCurve<f64>, tiny: f64) -> StdVec<f64> {
        let mut out: StdVec<(f64, f64)> = StdVec::new(); // (end, jerk)
        for p in &mv.phases {
            if p.dur < tiny {
                continue;
            }
            match out.last_mut() {
                Some(last) if last.1 == p.jerk => last.0 = p.t0 + p.dur,
                _ => out.push((p.t0 + p.dur, p.jerk)),
            }
        }
        out.pop();
        out.into_iter().map(|(t, _)| t).collect()
    }

    /// Peak |v|, |a| and |jerk| over 4001 samples and every phase's ends,
    /// and the largest jump in position, velocity or acceleration between
    /// phases.
    fn check_limits(mv: &SCurve<f64>, lim: (f64, f64, f64)) -> Result<(), String> {
        let (vmax, amax, jmax) = lim;
        let tol = 1e-9;
        for p in &mv.phases {
            if p.jerk.abs() > jmax * (1.0 + tol) {
                return Err(format!("jerk {} over {jmax}", p.jerk));
            }
        }
        for k in 0..=4000 {
            let s = mv.eval(mv.duration() * f64::from(k) / 4000.0);
            if s.vel.abs() > vmax * (1.0 + tol) + 1e-12 || s.acc.abs() > amax * (1.0 + tol) + 1e-12
            {
                return Err(format!("at sample {k}: {s:?} over {vmax}, {amax}"));
            }
        }
        for w in mv.phases.windows(2) {
            let end = w[0].eval(w[0].dur);
            let next = w[1].eval(0.0);
            let scale = 1.0 + end.pos.abs();
            if (end.pos - next.pos).abs() > 1e-9 * scale
                || (end.vel - next.vel).abs() > 1e-9 * (1.0 + vmax)
                || (end.acc - next.acc).abs() > 1e-9 * (1.0 + amax)
            {
                return Err(format!("jump between phases: {end:?} -> {next:?}"));
            }
        }
        Ok(())
    }

    #[test]
    fn durations_and_switching_times_equal_ruckigs() {
        let refs = references();
        assert!(refs.len() >= 2900, "{} reference moves", refs.len());
        let mut worst = 0.0f64;
        let mut moving = 0;
        for (k, r) in refs.iter().enumerate() {
            let lim = Limits::new(r.vmax, r.amax).unwrap();
            let from = Sample::new(r.p0, r.v0, r.a0);
            let mv = SCurve::retarget(from, r.pf, lim, r.jmax)
                .unwrap_or_else(|e| panic!("row {k}: {e:?}"));
            moving += usize::from(r.v0 != 0.0);
            let rel = (mv.duration() - r.duration).abs() / r.duration;
            assert!(
                rel < 1e-6,
                "row {k}: duration {} vs ruckig {}",
                mv.duration(),
                r.duration
            );
            let ours = switches(&mv, 1e-12);
            assert_eq!(
                ours.len(),
                r.switches.len(),
                "row {k}: switches {ours:?} vs ruckig {:?}",
                r.switches
            );
            for (a, b) in ours.iter().zip(&r.switches) {
                let e = (a - b).abs() / r.duration;
                worst = worst.max(e).max(rel);
                assert!(
                    e < 1e-6,
                    "row {k}: switches {ours:?} vs ruckig {:?}",
                    r.switches
                );
            }
            let end = mv.phases.last().map(|p| p.eval(p.dur)).unwrap();
            assert!(
                (end.pos - r.pf).abs() < 1e-9 * (1.0 + r.pf.abs()),
                "row {k}: ends at {end:?}"
            );
            assert!(
                end.vel.abs() < 1e-9 && end.acc.abs() < 1e-9,
                "row {k}: ends at {end:?}"
            );
            if let Err(e) = check_limits(&mv, (r.vmax, r.amax, r.jmax)) {
                panic!("row {k}: {e}");
            }
        }
        assert!(moving > 1400, "{moving} moves start in motion");
        std::eprintln!("worst relative difference from ruckig: {worst:e}");
        assert!(worst < 1e-6, "worst relative difference {worst:e}");
    }

    #[test]
    fn f32_plans_agree_with_f64_ones_to_f32_precision() {
        // The same 3000 moves in single precision, against the f64 plan of
        // the same (rounded) inputs: durations within 1e-4 of the duration
        // (f32 carries 7 digits, and a short move far from 0 loses some of
        // them to its distance), the end exact.
        let mut worst = 0.0f64;
        let mut planned = 0;
        for (k, r) in references().iter().enumerate() {
            let f = |x: f64| x as f32;
            let (lim, from) = (
                Limits::new(f(r.vmax), f(r.amax)).unwrap(),
                Sample::new(f(r.p0), f(r.v0), f(r.a0)),
            );
            // Rounding to f32 can put a state on the limit a hair outside.
            let Ok(mv) = SCurve::retarget(from, f(r.pf), lim, f(r.jmax)) else {
                continue;
            };
            let up = |x: f32| f64::from(x);
            let lim64 = Limits::new(up(lim.velocity()), up(lim.acceleration())).unwrap();
            let from64 = Sample::new(up(from.pos), up(from.vel), up(from.acc));
            let want = SCurve::retarget(from64, up(f(r.pf)), lim64, up(f(r.jmax))).unwrap();
            let rel = (f64::from(mv.duration()) - want.duration()).abs() / want.duration();
            worst = worst.max(rel);
            assert!(
                rel < 1e-4,
                "row {k}: {} vs {}",
                mv.duration(),
                want.duration()
            );
            assert_eq!(mv.eval(mv.duration()), Sample::at_rest(f(r.pf)));
            planned += 1;
        }
        assert!(planned > 2900, "{planned}");
        std::eprintln!("f32 against f64: worst {worst:e} of the duration");
    }

    #[test]
    fn limits_that_overflow_a_phase_are_refused() {
        // Found by never_panics: every duration finite, but a phase's
        // position past the type. Refused, not sampled as infinity.
        let lim = Limits::new(4.033911801954926e247, 5.75479734778633e108).unwrap();
        let from = Sample::new(0.0, 3.550512817845284e149, 0.0);
        let r = SCurve::retarget(from, -2.3579061087499406e135, lim, 1.3546361343804475e-308);
        match r {
            Err(e) => assert_eq!(e, Error::NotFinite),
            Ok(mv) => {
                for k in 0..=16 {
                    let s = mv.eval(mv.duration() * f64::from(k) / 16.0);
                    assert!(s.pos.is_finite(), "{k}: {s:?}");
                }
            }
        }
    }

    proptest::proptest! {
        /// Whatever goes in, planning returns an error or a profile whose
        /// every sample is finite: it never panics.
        #[test]
        fn never_panics(
            p0 in proptest::num::f64::ANY,
            v0 in proptest::num::f64::ANY,
            a0 in proptest::num::f64::ANY,
            pf in proptest::num::f64::ANY,
            v in proptest::num::f64::ANY,
            a in proptest::num::f64::ANY,
            j in proptest::num::f64::ANY,
            t in proptest::num::f64::ANY,
        ) {
            if let Ok(lim) = Limits::new(v, a) {
                if let Ok(mv) = SCurve::retarget(Sample::new(p0, v0, a0), pf, lim, j) {
                    for k in 0..=16 {
                        let s = mv.eval(mv.duration() * f64::from(k) / 16.0);
                        proptest::prop_assert!(s.pos.is_finite() || !mv.duration().is_finite());
                    }
                    let _ = mv.ease();
                }
                let _ = SCurve::in_time(p0, pf, lim, j, t);
            }
        }

        /// Ordinary moves of any size: the end is exact and the limits hold.
        #[test]
        fn ordinary_moves_keep_their_limits(
            d in -1e4f64..1e4,
            v in 1e-2f64..1e3,
            a in 1e-2f64..1e4,
            j in 1e-1f64..1e6,
        ) {
            let lim = Limits::new(v, a).unwrap();
            let mv = SCurve::rest_to_rest(0.0, d, lim, j).unwrap();
            proptest::prop_assert_eq!(mv.eval(mv.duration()).pos, d);
            proptest::prop_assert!(check_limits(&mv, (v, a, j)).is_ok(), "{:?}", check_limits(&mv, (v, a, j)));
        }
    }

    #[test]
    fn rest_to_rest_closed_form() {
        // All three limits reached: 2·(a/j) ramps, hold (v − a²/j)/a,
        // cruise D/v − (v/a + a/j).
        let (v, a, j, d) = (1.0, 2.0, 5.0, 3.0);
        let mv = SCurve::rest_to_rest(0.0, d, Limits::new(v, a).unwrap(), j).unwrap();
        let expect = d / v + v / a + a / j;
        assert!((mv.duration() - expect).abs() < 1e-12, "{}", mv.duration());
        // Neither limit reached: T = 4·∛(D/(2j)).
        let mv = SCurve::rest_to_rest(0.0, 0.01, Limits::new(10.0, 10.0).unwrap(), 5.0).unwrap();
        let expect = 4.0 * (0.01f64 / 10.0).cbrt();
        assert!((mv.duration() - expect).abs() < 1e-12, "{}", mv.duration());
        assert_eq!(mv.switch_times().count(), 4);
    }

    #[test]
    fn in_time_takes_the_time_within_limits() {
        let mut s = 7u64;
        let mut r = move |lo: f64, hi: f64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        };
        for k in 0..2000 {
            let (v, a, j) = (r(0.2, 5.0), r(0.2, 10.0), r(0.5, 200.0));
            let d = r(-5.0, 5.0);
            let lim = Limits::new(v, a).unwrap();
            let fastest = SCurve::rest_to_rest(0.0, d, lim, j)
                .unwrap_or_else(|e| panic!("case {k} {v} {a} {j} {d}: {e:?}"));
            let t = fastest.duration() * r(1.0, 3.0);
            let mv = SCurve::in_time(0.0, d, lim, j, t).unwrap();
            assert!((mv.duration() - t).abs() < 1e-12 * t, "case {k}");
            let end = mv.phases.last().map(|p| p.eval(p.dur)).unwrap();
            assert!(
                (end.pos - d).abs() < 1e-9 * (1.0 + d.abs()),
                "case {k}: {end:?} vs {d}"
            );
            assert!(
                end.vel.abs() < 1e-9 && end.acc.abs() < 1e-9,
                "case {k}: {end:?}"
            );
            check_limits(&mv, (v, a, j)).unwrap_or_else(|e| panic!("case {k}: {e}"));
            assert!(matches!(
                SCurve::in_time(0.0, d, lim, j, fastest.duration() * 0.99),
                Err(Error::OutOfRange)
            ));
        }
    }

    #[test]
    fn the_ease_is_the_rest_to_rest_move_normalized() {
        let mut s = 11u64;
        let mut r = move |lo: f64, hi: f64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        };
        for k in 0..500 {
            let lim = Limits::new(r(0.2, 5.0), r(0.2, 10.0)).unwrap();
            let (j, d) = (r(0.5, 200.0), r(0.01, 5.0));
            let fastest = SCurve::rest_to_rest(0.0, d, lim, j).unwrap();
            let slower = SCurve::in_time(0.0, d, lim, j, fastest.duration() * r(1.0, 2.0)).unwrap();
            for mv in [fastest, slower] {
                let e = mv.ease().unwrap_or_else(|| panic!("case {k}"));
                let t = mv.duration();
                for i in 0..=200 {
                    let tau = f64::from(i) / 200.0;
                    let (a, b) = (e.eval(tau), mv.eval(tau * t));
                    assert!(
                        (a.pos * d - b.pos).abs() < 1e-9 * d,
                        "case {k} at {tau}: {a:?} {b:?}"
                    );
                    assert!(
                        (a.vel * d / t - b.vel).abs() < 1e-7 * (1.0 + b.vel.abs()),
                        "case {k} at {tau}"
                    );
                    assert!(
                        (a.acc * d / (t * t) - b.acc).abs() < 1e-6 * (1.0 + b.acc.abs()),
                        "case {k} at {tau}"
                    );
                }
            }
        }
        assert_eq!(SCurveEase::new(0.0, 0.1), Err(Error::OutOfRange));
        assert_eq!(SCurveEase::new(0.2, 0.2), Err(Error::OutOfRange));
    }

    #[test]
    fn refuses_states_outside_the_limits() {
        let lim = Limits::new(1.0, 2.0).unwrap();
        for s in [
            Sample::new(0.0, 0.0, 2.5),
            Sample::new(0.0, 1.5, 0.0),
            Sample::new(0.0, 0.9, 1.5),
        ] {
            assert_eq!(
                SCurve::retarget(s, 1.0, lim, 5.0),
                Err(Error::OutOfRange),
                "{s:?}"
            );
        }
        assert_eq!(
            SCurve::rest_to_rest(0.0, 1.0, lim, 0.0),
            Err(Error::NonPositiveLimit)
        );
        assert_eq!(
            SCurve::rest_to_rest(0.0, f64::NAN, lim, 1.0),
            Err(Error::NotFinite)
        );
    }
}
