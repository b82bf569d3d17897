//! One axis, one leg: the time-optimal motion from a state `(p0, v0, a0)`
//! to a target `(pf, vf)` at zero acceleration, and the motion of a given
//! duration (for synchronization).
//!
//! Every such motion is a speed change from `(v0, a0)` to a peak velocity
//! `vp` at zero acceleration, a cruise at `vp` for `tc ≥ 0`, and a speed
//! change from `vp` to `vf`. Each speed change is the time-optimal one
//! ([`speed_change`]: jerk at the limit towards the peak acceleration,
//! hold at the acceleration limit if it gets there, jerk back to zero),
//! so one number, `vp`, describes the whole family, cruise or none. This
//! is the family of ruckig's profiles (Berscheid and Kröger, *Jerk-limited
//! Real-time Trajectory Generation with Arbitrary Target States*, RSS
//! 2021): their UDDU and UDUD shapes are the two orders of `v_stop`, `vp`
//! and `vf`, and their seven phases are our two speed changes of three and
//! the cruise. Without a jerk limit a speed change is one phase of
//! constant acceleration (ruckig's second-order profiles).
//!
//! - The fastest motion has no cruise (`tc = 0`, the distance `D(vp)` of
//!   the two speed changes equals the distance to go: a root in `vp`), or
//!   cruises at a velocity limit. [`Leg::fastest`] lists them all, fastest
//!   first, since a position bound may rule out the first.
//! - Between two breakpoints (where a speed change turns round or starts
//!   to reach the acceleration limit) `D(vp) − d` is a polynomial of
//!   degree four at most in the right variable (a peak acceleration, or
//!   `vp`), or one plus another times a square root; its roots are found
//!   in closed form there ([`Leg::find`], [`super::poly`]), as ruckig
//!   solves each of its profiles' polynomials, not by sampling the leg.
//!   The duration `T(vp)` is a polynomial in the same variable (plus
//!   `2·√Y/j`), so a root's motion needs no evaluation of the leg either.
//!   The motions that dip first ([`Leg::dips`]) are the same forms in the
//!   acceleration at the dip's corner.
//! - Given a duration `T`, the motion that takes exactly `T` has the
//!   cruise `tc = T − T(vp)` and `D(vp) + vp·tc` equal to the distance to
//!   go: a root in `vp` of `τ(vp) = T`, where `τ(vp) = T(vp) + (d −
//!   D(vp)) / vp` over the `vp` whose cruise is not negative. Those `vp`
//!   form intervals ([`Leg::spans_of`]); the durations an interval reaches
//!   run from the smaller of its ends' `τ` to the larger (to infinity for
//!   the interval that ends at `vp = 0`, the slowest motions). A duration
//!   none reaches is blocked (ruckig's blocked intervals). The root is
//!   that of `vp·(T(vp) − T) − (D(vp) − d)`, again a polynomial or `P +
//!   Q·√Y` on each piece ([`Leg::timed`]).

use super::poly::{Poly, between, refine};
use crate::Float;
use crate::profile::scurve::solve::{Pieces, root, speed_change};
use heapless::Vec;

/// The limits one leg is planned under (validated by the tracker).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bounds<F> {
    pub(crate) vel: F,
    pub(crate) acc: F,
    /// `None`: no jerk limit, speed changes at constant acceleration.
    pub(crate) jerk: Option<F>,
}

impl<F: Float> Bounds<F> {
    /// The velocity at which the acceleration `a0`, ramped to zero as fast
    /// as the jerk limit allows, leaves an axis moving at `v0`.
    pub(crate) fn v_stop(&self, v0: F, a0: F) -> F {
        match self.jerk {
            Some(j) => v0 + a0 * a0.abs() / (F::TWO * j),
            None => v0,
        }
    }

    /// The time-optimal speed change from `(v0, a0)` to `v1` at zero
    /// acceleration: `(duration, jerk)` pieces, or with no jerk limit one
    /// piece `(duration, acceleration)`.
    pub(crate) fn pulse(&self, v0: F, a0: F, v1: F) -> Pieces<F> {
        match self.jerk {
            Some(j) => speed_change(v0, a0, v1, self.acc, j),
            None => {
                let dv = v1 - v0;
                [
                    (dv.abs() / self.acc, dv.signum0() * self.acc),
                    (F::ZERO, F::ZERO),
                    (F::ZERO, F::ZERO),
                ]
            }
        }
    }

    /// Ruckig's brake before a motion from `(v0, a0)` whose acceleration,
    /// ramped to zero as fast as the jerk limit allows, would leave the
    /// velocity beyond its limit (`v_stop` past `±vel`): jerk against the
    /// acceleration until the velocity is back at the limit, holding the
    /// acceleration at its limit if it gets there first (ruckig's
    /// `BrakeProfile::velocity_brake`, the same times to its `eps`). Its
    /// two pieces `(duration, jerk)`, or `None` where none is needed (or
    /// without a jerk limit: the velocity is within its limit, which is
    /// all ruckig's second-order brake looks at).
    pub(crate) fn brake(&self, v0: F, a0: F) -> Option<[(F, F); 2]> {
        let j = self.jerk?;
        let (vmax, amax) = (self.vel, self.acc);
        // Ruckig's v_at_a_zero with a jerk of either sign.
        let at_zero = |j: F| v0 + a0 * a0 / (F::TWO * j);
        if (v0 > vmax && at_zero(-j) > -vmax) || (a0 > F::ZERO && at_zero(j) > vmax) {
            Some(velocity_brake(v0, a0, (vmax, -vmax), -amax, j))
        } else if (v0 < -vmax && at_zero(j) < vmax) || (a0 < F::ZERO && at_zero(-j) < -vmax) {
            Some(velocity_brake(v0, a0, (-vmax, vmax), amax, -j))
        } else {
            None
        }
    }

    /// Where the fastest stop from `(p, v, a)` ends.
    pub(crate) fn stops_at(&self, p: F, v: F, a: F) -> F {
        self.advance((p, v, a), &self.pulse(v, a, F::ZERO)).0
    }

    /// Where `pieces` take `(p, v, a)`, and in how long.
    pub(crate) fn advance(&self, mut state: (F, F, F), pieces: &Pieces<F>) -> (F, F, F, F) {
        let mut t = F::ZERO;
        for &piece in pieces {
            state = self.step(state, piece);
            t += piece.0;
        }
        (state.0, state.1, state.2, t)
    }

    /// Where one piece `(duration, jerk or acceleration)` takes `(p, v, a)`
    /// (without a jerk limit, `a` stays as it is).
    pub(crate) fn step(&self, (p, v, a): (F, F, F), (d, x): (F, F)) -> (F, F, F) {
        if self.jerk.is_some() {
            let sixth = F::ONE / F::from_f64(6.0);
            (
                p + d * (v + d * (F::HALF * a + d * x * sixth)),
                v + d * (a + F::HALF * d * x),
                a + d * x,
            )
        } else {
            (p + d * (v + F::HALF * d * x), v + d * x, a)
        }
    }
}

/// One leg of one axis: from `(p0, v0, a0)` to `(pf, vf)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Leg<F> {
    pub(crate) p0: F,
    pub(crate) v0: F,
    pub(crate) a0: F,
    pub(crate) pf: F,
    pub(crate) vf: F,
    pub(crate) b: Bounds<F>,
}

/// A motion of the family: an optional dip, peak velocity, cruise, and
/// its duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Choice<F> {
    /// How long the acceleration first ramps towards zero at the jerk
    /// limit (without reaching it) before the speed changes: see
    /// [`Leg::dips`]. Zero for most motions.
    pub(crate) dip: F,
    pub(crate) vp: F,
    pub(crate) tc: F,
    pub(crate) duration: F,
}

/// An interval of peak velocities whose cruise is not negative, and the
/// durations it reaches (`hi` is `None` when it runs to `vp = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Span<F> {
    pub(crate) from: F,
    pub(crate) to: F,
    pub(crate) lo: F,
    pub(crate) hi: Option<F>,
}

/// A leg's breakpoints ([`Piece`]s lie between them), the roots of its
/// distance with the durations of their motions, and at `+vel` and
/// `-vel` the motions cruising there (where not negative) and `D − d`:
/// found once a replan.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Found<F> {
    pub(crate) points: Vec<F, POINTS>,
    pub(crate) roots: Vec<F, 16>,
    pub(crate) times: Vec<F, 16>,
    pub(crate) ends: [Option<Choice<F>>; 2],
    pub(crate) g_ends: [F; 2],
}

/// A peak velocity where a span of durations may end, and the motion
/// through it if its cruise is not negative ([`Leg::cuts`]); its
/// duration is `τ(vp)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cut<F> {
    pub(crate) vp: F,
    pub(crate) motion: Option<Choice<F>>,
}

/// Breakpoints of `D(vp)`: the velocity limits, `v_stop`, `vf` and four
/// where a speed change starts to reach the acceleration limit.
const POINTS: usize = 8;

/// `D(vp) − d` between two breakpoints in a variable `z` over `range`,
/// with `vp` a polynomial in `z`: `z` is the first speed change's peak
/// acceleration where it does not reach the limit, else the second's,
/// else `vp` itself.
struct Piece<F> {
    g: Form<F>,
    vp: Poly<F, 3>,
    /// `T(vp)`, the two speed changes' duration: this polynomial in `z`,
    /// plus (a [`Form::Root`]) `2·√Y/j`.
    t: Poly<F, 3>,
    range: (F, F),
}

impl<F: Float> Piece<F> {
    /// `T` at `z` (`u` the inverse of the jerk limit).
    fn duration(&self, z: F, u: F) -> F {
        let t = self.t.eval(z);
        match &self.g {
            Form::Poly(_) => t,
            Form::Root(_, _, y) => t + F::TWO * u * y.eval(z).max(F::ZERO).sqrt(),
        }
    }

    /// The `z` at which the piece's peak velocity is `vp` (at one end of
    /// its range: `vp` is `z` itself, or `c0 + c2·z²` with `z ≥ 0`).
    fn z_of(&self, vp: F) -> Option<F> {
        let [c0, c1, c2] = self.vp.coefficients();
        if c1 != F::ZERO {
            Some((vp - c0) / c1)
        } else if c2 != F::ZERO {
            Some(((vp - c0) / c2).max(F::ZERO).sqrt())
        } else {
            None
        }
    }
}

impl<F: Float> Form<F> {
    /// `D − d` at `z`.
    fn eval(&self, z: F) -> F {
        match self {
            Form::Poly(g) => g.eval(z),
            Form::Root(p, q, y) => root_value((p, q, y), z),
        }
    }
}

/// `D(vp) − d` as a polynomial in `z`, or (neither speed change at the
/// limit) as `P + Q·√Y`, the second change's peak acceleration being `√Y`
/// (`Q` and `Y` even in `z`).
enum Form<F> {
    Poly(Poly<F, 5>),
    Root(Poly<F, 4>, Poly<F, 3>, Poly<F, 3>),
}

impl<F: Float> Leg<F> {
    fn dist(&self) -> F {
        self.pf - self.p0
    }

    /// `(D(vp), T(vp))`: distance and duration of the two speed changes
    /// through `vp` without a cruise.
    pub(crate) fn shape(&self, vp: F) -> (F, F) {
        let b = &self.b;
        let up = b.pulse(self.v0, self.a0, vp);
        let (p1, _, _, t1) = b.advance((F::ZERO, self.v0, self.a0), &up);
        // The second speed change starts and ends at zero acceleration: its
        // acceleration is symmetric in time, so it covers the mean of its
        // two velocities times its duration (no need to integrate it).
        let down = b.pulse(vp, F::ZERO, self.vf);
        let t2 = down.iter().fold(F::ZERO, |t, &(d, _)| t + d);
        (p1 + F::HALF * (vp + self.vf) * t2, t1 + t2)
    }

    #[cfg(test)]
    fn g(&self, vp: F) -> F {
        self.shape(vp).0 - self.dist()
    }

    /// What rounding leaves of the distance to go where the speed changes
    /// cover `d` (at a root, either way): no cruise is within it.
    fn hair(&self, d: F) -> F {
        F::from_f64(64.0) * F::EPSILON * (self.p0.abs() + self.pf.abs() + d.abs() + F::ONE)
    }

    /// The duration of the motion through `vp` with the cruise that makes
    /// up the distance (`None` if that cruise would be negative).
    fn tau(&self, vp: F) -> Option<F> {
        self.through(vp).map(|c| c.duration)
    }

    /// The motion through `vp` with the cruise that makes up the distance,
    /// if that cruise is not negative.
    pub(crate) fn through(&self, vp: F) -> Option<Choice<F>> {
        let (d, t) = self.shape(vp);
        let rest = self.dist() - d;
        // At a root, rounding leaves a hair of distance either way: no
        // cruise then.
        let tc = if rest.abs() <= self.hair(d) {
            F::ZERO
        } else if vp == F::ZERO {
            return None;
        } else {
            rest / vp
        };
        (tc >= F::ZERO).then_some(Choice {
            dip: F::ZERO,
            vp,
            tc,
            duration: t + tc,
        })
    }

    /// Where the pieces of `D(vp)` change form, within `[-vel, vel]`, in
    /// order. (Not 0: the distance does not change form there, only the
    /// durations' spans do, and [`Leg::cuts`] has it.)
    pub(crate) fn breakpoints(&self) -> Vec<F, POINTS> {
        let b = &self.b;
        let vmax = b.vel;
        let mut out: Vec<F, POINTS> = Vec::new();
        let vs = b.v_stop(self.v0, self.a0);
        let mut keep = |x: F| {
            if x.is_finite() && x >= -vmax && x <= vmax {
                let _ = out.push(x);
            }
        };
        for x in [-vmax, vmax, vs, self.vf] {
            keep(x);
        }
        if let Some(j) = b.jerk {
            let a2 = b.acc * b.acc;
            let half_a0 = F::HALF * self.a0 * self.a0;
            let (k0, kf) = ((a2 - half_a0) / j, a2 / j);
            for x in [self.v0 + k0, self.v0 - k0, self.vf + kf, self.vf - kf] {
                keep(x);
            }
        }
        sort_unique(&mut out);
        out
    }

    /// [`Piece`] for the peak velocities between breakpoints `lo` and `hi`
    /// (each speed change keeps one form there: its direction, and whether
    /// it reaches the acceleration limit, are those at the middle).
    fn piece(&self, lo: F, hi: F) -> Piece<F> {
        let (v0, a0, vf, d) = (self.v0, self.a0, self.vf, self.dist());
        let am = self.b.acc;
        // Divided by once each, multiplied by after.
        let ia = F::ONE / am;
        let mid = F::HALF * (lo + hi);
        let sign = |c: bool| if c { F::ONE } else { -F::ONE };
        let s2 = sign(vf >= mid);
        // A quadratic in vp itself, its duration linear.
        let in_vp = |[g0, g1, g2]: [F; 3], [t0, t1]: [F; 2]| Piece {
            g: Form::Poly(Poly::from([g0, g1, g2, F::ZERO, F::ZERO])),
            vp: Poly::from([F::ZERO, F::ONE, F::ZERO]),
            t: Poly::from([t0, t1, F::ZERO]),
            range: (lo, hi),
        };
        let Some(j) = self.b.jerk else {
            // Constant acceleration each way: (v1² − v0²)/(2·±am), for
            // |v1 − v0|/am.
            let s1 = sign(mid >= v0);
            let (k1, k2) = (s1 * (F::HALF * ia), s2 * (F::HALF * ia));
            return in_vp(
                [k2 * vf * vf - k1 * v0 * v0 - d, F::ZERO, k1 - k2],
                [(s2 * vf - s1 * v0) * ia, (s1 - s2) * ia],
            );
        };
        let u = F::ONE / j;
        let s1 = sign(mid >= self.b.v_stop(v0, a0));
        // The first speed change mirrored into a speeding up.
        let (m0, n0) = (s1 * v0, s1 * a0);
        let (a2, n2) = (am * am, F::HALF * n0 * n0);
        let sat1 = j * (s1 * mid - m0) + n2 > a2;
        let sat2 = j * (vf - mid).abs() > a2;
        // The second change held at the limit covers ½·(s2·(vf² − vp²)/am
        // + (vp + vf)·am/j): its part without vp, for vp's own `c`.
        let held = |c: F| F::HALF * (s2 * (vf * vf - c * c) * ia + (c + vf) * am * u);
        if !sat1 {
            // z: the first change's peak acceleration x (jerk up to it,
            // then down to zero); vp = c0 + c2·x².
            let (c0, c2) = (s1 * (m0 - n2 * u), s1 * u);
            let range = peaks(|v| j * (s1 * v - m0) + n2, (lo, hi));
            let k = s1 * (u * u);
            // Its distance: s1/j²·(x³ + (2·j·m0 − n0²)·x + n0³/3 − j·m0·n0).
            let (p0, p1) = (
                k * (n0 * n0 * n0 / F::from_f64(3.0) - j * m0 * n0) - d,
                k * (F::TWO * j * m0 - n0 * n0),
            );
            let p = [p0, p1, F::ZERO, k];
            let vp = Poly::from([c0, F::ZERO, c2]);
            // Up to x and back: (2x − n0)/j.
            let t_up = [-n0 * u, F::TWO * u];
            if sat2 {
                let g = [
                    p0 + held(c0),
                    p1,
                    F::HALF * (-F::TWO * s2 * c0 * c2 * ia + c2 * am * u),
                    k,
                    -s2 * c2 * c2 * (F::HALF * ia),
                ];
                let [u0, u1] = t_up;
                return Piece {
                    g: Form::Poly(Poly::from(g)),
                    vp,
                    t: Poly::from([u0 + s2 * (vf - c0) * ia + am * u, u1, -s2 * c2 * ia]),
                    range,
                };
            }
            // The second change's peak is √Y: (vp + vf)·√Y/j more.
            let q = Poly::from([(c0 + vf) * u, F::ZERO, c2 * u]);
            let y = Poly::from([j * s2 * (vf - c0), F::ZERO, -j * s2 * c2]);
            return Piece {
                g: Form::Root(Poly::from(p), q, y),
                vp,
                t: Poly::from([t_up[0], t_up[1], F::ZERO]),
                range,
            };
        }
        // The first change held at the limit: its distance s1·(α + β·vp +
        // γ·vp²), its hold t2 = τ0 + τ1·vp long.
        let (t1, t3) = ((am - n0) * u, am * u);
        let sixth = F::ONE / F::from_f64(6.0);
        let v1 = m0 + (a2 - n0 * n0) * (F::HALF * u);
        let ends =
            m0 * t1 + F::HALF * n0 * t1 * t1 + j * t1 * t1 * t1 * sixth + F::HALF * am * t3 * t3
                - j * t3 * t3 * t3 * sixth;
        let (tau0, tau1) = (
            (-m0 - (F::TWO * a2 - n0 * n0) * (F::HALF * u)) * ia,
            s1 * ia,
        );
        let w = v1 + am * t3;
        let alpha = ends + v1 * t3 + w * tau0 + F::HALF * am * tau0 * tau0;
        let beta = w * tau1 + am * tau0 * tau1;
        let gamma = F::HALF * am * tau1 * tau1;
        // Its duration: both ramps and the hold.
        let t_first = (F::TWO * am - n0) * u + tau0;
        if sat2 {
            return in_vp(
                [
                    s1 * alpha + held(F::ZERO) - d,
                    s1 * beta + F::HALF * am * u,
                    s1 * gamma - F::HALF * s2 * ia,
                ],
                [t_first + s2 * vf * ia + am * u, tau1 - s2 * ia],
            );
        }
        // z: the second change's peak acceleration y; vp = vf − s2·y²/j,
        // its distance (vp + vf)·y/j.
        let (e0, e2) = (vf, -s2 * u);
        let range = peaks(|v| j * s2 * (vf - v), (lo, hi));
        let g = Poly::from([
            s1 * (alpha + beta * e0 + gamma * e0 * e0) - d,
            F::TWO * vf * u,
            s1 * (beta * e2 + F::TWO * gamma * e0 * e2),
            e2 * u,
            s1 * gamma * e2 * e2,
        ]);
        Piece {
            g: Form::Poly(g),
            vp: Poly::from([e0, F::ZERO, e2]),
            t: Poly::from([t_first + tau1 * e0, F::TWO * u, tau1 * e2]),
            range,
        }
    }

    /// [`Leg::found`]'s roots alone (the tests').
    #[cfg(test)]
    pub(crate) fn roots(&self) -> Vec<F, 16> {
        self.found().roots
    }

    /// The leg's [`Found`]: the roots of `D(vp) = d` in `[-vel, vel]`, in
    /// order, on each interval between breakpoints those of its [`Piece`]
    /// (no evaluation of the leg itself), with their durations, and the
    /// cruises at the velocity limits.
    pub(crate) fn found(&self) -> Found<F> {
        let mut f = Found::default();
        self.find(&mut f);
        f
    }

    /// [`Leg::found`], into `f`.
    pub(crate) fn find(&self, f: &mut Found<F>) {
        let points = self.breakpoints();
        let u = self.b.jerk.map_or(F::ZERO, |j| F::ONE / j);
        // Each root with its duration, from the piece's own forms.
        let mut out: Vec<(F, F), 16> = Vec::new();
        let mut ends = [None, None];
        let mut g_ends = [F::ZERO; 2];
        let last = points.len().saturating_sub(2);
        for (k, w) in points.windows(2).enumerate() {
            let &[lo, hi] = w else { continue };
            let piece = self.piece(lo, hi);
            let (a, b) = piece.range;
            let found = match &piece.g {
                Form::Poly(g) => g.roots_in(a, b),
                Form::Root(p, q, y) => root_form_roots(p, q, y, (a, b)),
            };
            for r in found {
                let vp = piece.vp.eval(r).max(lo).min(hi);
                let _ = out.push((vp, piece.duration(r, u)));
            }
            // A cruise at either velocity limit, where it is not negative.
            let at = ends.iter_mut().zip(g_ends.iter_mut());
            for ((end, g_end), (vp, at_end)) in at.zip([(hi, k == last), (lo, k == 0)]) {
                if at_end && let Some(z) = piece.z_of(vp) {
                    *g_end = piece.g.eval(z);
                    *end = self.cruise(vp, *g_end, piece.duration(z, u));
                }
            }
        }
        insertion_sort(&mut out, |x, y| x.0 < y.0);
        // A root at a breakpoint is found on both sides of it. (Not closer
        // than that: merging roots 1e-8 apart made one motion 1.2e-9
        // slower than ruckig's, `benches/ruckig-compare`'s `agree`.)
        let near = F::from_f64(1024.0) * F::EPSILON * (self.b.vel + self.v0.abs() + self.vf.abs());
        f.roots.clear();
        f.times.clear();
        for (r, t) in out {
            if f.roots.last().is_none_or(|&l| r - l > near) {
                let _ = f.roots.push(r);
                let _ = f.times.push(t);
            }
        }
        (f.points, f.ends, f.g_ends) = (points, ends, g_ends);
    }

    /// The motion cruising at `vp` where the speed changes through it
    /// cover `g` more than the distance in `t`: if its cruise is longer
    /// than rounding's hair.
    fn cruise(&self, vp: F, g: F, t: F) -> Option<Choice<F>> {
        if vp == F::ZERO || g.abs() <= self.hair(g + self.dist()) {
            return None;
        }
        let tc = -g / vp;
        (tc > F::ZERO).then_some(Choice {
            dip: F::ZERO,
            vp,
            tc,
            duration: t + tc,
        })
    }

    /// Every motion without a cruise (the roots of `D(vp) = d`), with those
    /// cruising at either velocity limit: fastest first.
    pub(crate) fn fastest(&self) -> Vec<Choice<F>, 24> {
        let mut out = Vec::new();
        self.fastest_of(&self.found(), &mut out);
        out
    }

    /// As [`Leg::fastest`], from what [`Leg::found`] found, into `out`.
    pub(crate) fn fastest_of(&self, found: &Found<F>, out: &mut Vec<Choice<F>, 24>) {
        out.clear();
        for (&vp, &t) in found.roots.iter().zip(&found.times) {
            let _ = out.push(Choice {
                dip: F::ZERO,
                vp,
                tc: F::ZERO,
                duration: t,
            });
        }
        for c in found.ends.iter().flatten() {
            let _ = out.push(*c);
        }
        for c in self.dips() {
            let _ = out.push(c);
        }
        insertion_sort(out, |a, b| a.duration < b.duration);
    }

    /// The jerk of a dip: against the present acceleration.
    pub(crate) fn dip_jerk(&self) -> F {
        match self.b.jerk {
            Some(j) => -self.a0.signum0() * j,
            None => F::ZERO,
        }
    }

    /// The leg from where a dip of `t1` leaves the axis.
    #[cfg(test)]
    pub(crate) fn dipped(&self, t1: F) -> Leg<F> {
        let (p, v, a, _) = self.b.advance(
            (self.p0, self.v0, self.a0),
            &[
                (t1, self.dip_jerk()),
                (F::ZERO, F::ZERO),
                (F::ZERO, F::ZERO),
            ],
        );
        Leg {
            p0: p,
            v0: v,
            a0: a,
            ..*self
        }
    }

    /// The motions outside the family above that ruckig's profiles hold
    /// (its UDUD shapes whose acceleration has a corner away from zero):
    /// the acceleration first ramps towards zero for `t1` (less than
    /// `|a0| / j`), then one speed change goes straight to the target
    /// velocity. They fill the distances between the direct speed change
    /// (`t1 = 0`) and the one that first brings the acceleration to zero,
    /// faster than the family's two speed changes through a peak between
    /// them.
    ///
    /// In closed form, mirrored so that `a0 > 0`: along the ramp the
    /// velocity at which the acceleration would reach zero, `v_stop`,
    /// stays the same, so only a speed change upwards (`vf > v_stop`) has
    /// a corner. With `x` the acceleration at the corner and `u = 1/j`,
    /// its peak is `√(K + x²)`, `K = j·(vf − v0) − a0²/2`, and the
    /// distance is `P + Q·√(K + x²)` with `P = u·v0·a0 + u²·a0³/3 −
    /// (2u·v0 + u²·a0²)·x + u²·x³`, `Q = u·(v0 + vf) + u²·a0²/2 − u²·x²`
    /// (the peak's cubes cancel), or where the peak is held at the limit
    /// `A`, a quartic in `x`. Their roots are found as [`Leg::find`]
    /// finds a piece's.
    pub(crate) fn dips(&self) -> Vec<Choice<F>, 4> {
        let mut out: Vec<Choice<F>, 4> = Vec::new();
        let Some(j) = self.b.jerk else {
            return out;
        };
        let sg = self.a0.signum0();
        if sg == F::ZERO {
            return out;
        }
        let (m0, n0, mf, d) = (sg * self.v0, sg * self.a0, sg * self.vf, sg * self.dist());
        let u = F::ONE / j;
        let k = j * (mf - m0) - F::HALF * n0 * n0;
        if k <= F::ZERO {
            // Towards or through zero: one speed change, no corner.
            return out;
        }
        let (am, uu) = (self.b.acc, u * u);
        // Below `split` the peak stays under the limit.
        let split = (am * am - k).max(F::ZERO).sqrt().min(n0);
        let third = F::ONE / F::from_f64(3.0);
        let (p0, p1) = (
            u * m0 * n0 + uu * n0 * n0 * n0 * third - d,
            -F::TWO * u * m0 - uu * n0 * n0,
        );
        let mut push = |x: F, t: F| {
            if x > F::ZERO && x < n0 {
                let t1 = (n0 - x) * u;
                let _ = out.push(Choice {
                    dip: t1,
                    vp: self.vf,
                    tc: F::ZERO,
                    duration: t1 + t,
                });
            }
        };
        if split > F::ZERO {
            let p = Poly::from([p0, p1, F::ZERO, uu]);
            let q = Poly::from([u * (m0 + mf) + F::HALF * uu * n0 * n0, F::ZERO, -uu]);
            let y = Poly::from([k, F::ZERO, F::ONE]);
            for x in root_form_roots(&p, &q, &y, (F::ZERO, split)) {
                push(x, (F::TWO * (k + x * x).sqrt() - x) * u);
            }
        }
        if split < n0 {
            // The peak held at `am` for (K + x² − am²)·u/am.
            let (c, mm, nn) = (
                u / (F::TWO * am),
                m0 + mf + F::HALF * n0 * n0 * u,
                m0 + F::HALF * n0 * n0 * u,
            );
            let held = k - am * am;
            let g = Poly::from([
                p0 + u * am * (nn + mf) + c * held * mm,
                p1,
                -uu * am + c * (mm - held * u),
                uu,
                -c * u,
            ]);
            for x in g.roots_in(split, n0) {
                push(x, (F::TWO * am - x) * u + (held + x * x) * u / am);
            }
        }
        out
    }

    /// [`Leg::dips`] the way they were found before: the distance after a
    /// dip sampled at eight ramp times, each change of sign refined by
    /// Brent's method on the leg itself. The tests' second answer.
    #[cfg(test)]
    pub(crate) fn sampled_dips(&self) -> Vec<Choice<F>, 4> {
        let mut out: Vec<Choice<F>, 4> = Vec::new();
        let Some(j) = self.b.jerk else {
            return out;
        };
        let t_max = self.a0.abs() / j;
        if t_max <= F::ZERO {
            return out;
        }
        let g = |t1: F| self.after_dip(t1);
        const K: u32 = 8;
        // From t1 = 0 (the family's direct speed change, not taken again).
        let mut prev: Option<(F, F)> = Some((F::ZERO, g(F::ZERO)));
        for k in 1..=K {
            let x = t_max * F::from_u32(k) / F::from_u32(K);
            let gx = g(x);
            let root_at = if gx == F::ZERO {
                Some(x)
            } else if let Some((px, pg)) = prev
                && (pg < F::ZERO) != (gx < F::ZERO)
                && pg != F::ZERO
            {
                Some(root((px, pg), (x, gx), F::ZERO, g))
            } else {
                None
            };
            if let Some(t1) = root_at
                && t1 > F::ZERO
                && t1 < t_max
            {
                let l = self.dipped(t1);
                let (_, t) = l.shape(l.vf);
                let _ = out.push(Choice {
                    dip: t1,
                    vp: self.vf,
                    tc: F::ZERO,
                    duration: t1 + t,
                });
            }
            prev = Some((x, gx));
        }
        out
    }

    /// The distance left to go after a dip of `t1` and the speed change
    /// straight to the target velocity.
    #[cfg(test)]
    pub(crate) fn after_dip(&self, t1: F) -> F {
        let l = self.dipped(t1);
        l.shape(l.vf).0 - l.dist()
    }

    /// [`Leg::roots`] the way it was found before: `g` sampled between
    /// its breakpoints (four pieces each), every change of sign refined by
    /// Brent's method on the leg's distance. The tests' second answer.
    #[cfg(test)]
    pub(crate) fn sampled_roots(&self) -> Vec<F, 16> {
        let mut grid: Vec<F, { 4 * POINTS }> = Vec::new();
        let points = self.breakpoints();
        for w in points.windows(2) {
            let &[a, b] = w else { continue };
            for k in 0..4 {
                let _ = grid.push(a + (b - a) * F::from_u32(k) / F::from_f64(4.0));
            }
        }
        if let Some(&last) = points.last() {
            let _ = grid.push(last);
        }
        let mut out: Vec<F, 16> = Vec::new();
        let mut prev: Option<(F, F)> = None;
        for x in grid {
            let gx = self.g(x);
            if gx == F::ZERO {
                if out.last() != Some(&x) {
                    let _ = out.push(x);
                }
            } else if let Some((px, pg)) = prev
                && pg != F::ZERO
                && (pg < F::ZERO) != (gx < F::ZERO)
            {
                let r = root((px, pg), (x, gx), F::ZERO, |v| self.g(v));
                let _ = out.push(r);
            }
            prev = Some((x, gx));
        }
        out
    }

    /// The peak velocities where the spans of durations may start or
    /// end, in order: the velocity limits, zero and the leg's `roots`,
    /// each with its duration `τ` (none at zero, or where the cruise
    /// would be negative), taken from `fastest` ([`Leg::fastest_of`] the
    /// roots: the roots' motions, and the cruises at a limit that are
    /// not negative) where it has them.
    pub(crate) fn cuts(&self, roots: &[F], fastest: &[Choice<F>], out: &mut Vec<Cut<F>, 24>) {
        let vmax = self.b.vel;
        out.clear();
        let mut at = |vp: F| {
            let known = fastest.iter().find(|c| c.vp == vp && c.dip == F::ZERO);
            let motion = match known {
                // Zero: the end of the slowest motions, endless.
                _ if vp == F::ZERO => None,
                Some(&c) => Some(c),
                // A limit that is no root, and whose cruise would be
                // negative.
                None if vp == vmax || vp == -vmax => None,
                None => self.through(vp),
            };
            let _ = out.push(Cut { vp, motion });
        };
        // The roots are in order, inside the limits.
        at(-vmax);
        let mut zero = false;
        for &r in roots {
            if !zero && r >= F::ZERO {
                if r > F::ZERO {
                    at(F::ZERO);
                }
                zero = true;
            }
            if r > -vmax && r < vmax {
                at(r);
            }
        }
        if !zero {
            at(F::ZERO);
        }
        at(vmax);
    }

    /// The intervals of `vp` whose cruise is not negative, and the
    /// durations each reaches, from the leg's [`Leg::cuts`], into `out`.
    /// Between two cuts `D − d` keeps one sign: next to a velocity limit,
    /// that at the limit (`g_ends`, at `+vel` and `-vel`) where it is
    /// clear of rounding; elsewhere, the middle's.
    pub(crate) fn spans_of(&self, cuts: &[Cut<F>], g_ends: [F; 2], out: &mut Vec<Span<F>, 16>) {
        out.clear();
        let vmax = self.b.vel;
        let hair = |g: F| self.hair(g + self.dist());
        let [g_hi, g_lo] = g_ends;
        for w in cuts.windows(2) {
            let &[l, r] = w else { continue };
            // The cruise (d − D)/vp is not negative.
            let valid = if l.vp == -vmax && g_lo.abs() > hair(g_lo) {
                g_lo > F::ZERO
            } else if r.vp == vmax && g_hi.abs() > hair(g_hi) {
                g_hi < F::ZERO
            } else {
                self.tau(F::HALF * (l.vp + r.vp)).is_some()
            };
            if !valid {
                continue;
            }
            let (lo, hi) = match (l.motion, r.motion) {
                (Some(a), Some(b)) => {
                    (a.duration.min(b.duration), Some(a.duration.max(b.duration)))
                }
                (Some(a), None) | (None, Some(a)) => (a.duration, None),
                (None, None) => continue,
            };
            // A root between two valid intervals joins them.
            if let Some(last) = out.last_mut()
                && last.to == l.vp
                && l.vp != F::ZERO
            {
                last.to = r.vp;
                last.lo = last.lo.min(lo);
                last.hi = match (last.hi, hi) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    _ => None,
                };
                continue;
            }
            let _ = out.push(Span {
                from: l.vp,
                to: r.vp,
                lo,
                hi,
            });
        }
    }

    /// The motion that takes exactly `duration`, if one does:
    /// [`Leg::timed`], or if that finds none, [`Leg::bracketed`] on the
    /// leg's spans of durations. (A fallback for f32, whose polynomials'
    /// coefficients round more than the leg's own distance does: an early
    /// version of `timed` missed 2 of 121 524 durations the bracket found
    /// in the tests; the present one, none in f64 or f32.)
    pub(crate) fn with_duration(
        &self,
        duration: F,
        points: &[F],
        cuts: &[Cut<F>],
        spans: &[Span<F>],
    ) -> Option<Choice<F>> {
        self.timed(duration, points, cuts, spans)
            .or_else(|| self.bracketed(duration, spans))
    }

    /// The motion that takes exactly `duration`, if one does, in closed
    /// form: on each span that reaches the duration (in order of peak
    /// velocity), one of its [`Leg::cuts`] whose duration it is, or a
    /// root of `h(vp) = vp·(T(vp) − duration) − (D(vp) − d)` (a cruise
    /// of `(d − D)/vp` makes up the rest) on a piece of the span where
    /// `h` changes sign. On a piece `h` is a polynomial in its variable,
    /// or `P + Q·√Y` again (`T` is linear in `√Y` there), so that the root
    /// is refined on it, not on the leg. (At a cut, the end of a span, the
    /// durations' curve may touch the duration rather than cross it, and
    /// a root come out a hair to the side where the cruise is negative.)
    pub(crate) fn timed(
        &self,
        duration: F,
        points: &[F],
        cuts: &[Cut<F>],
        spans: &[Span<F>],
    ) -> Option<Choice<F>> {
        // Only a motion of the duration asked for will do, to 1e-9 or
        // (f32) to what the float resolves after a root and a division by
        // `vp`.
        let close = F::from_f64(1e-9).max(F::from_f64(256.0) * F::EPSILON);
        let tol = close * duration.max(F::ONE);
        let near = |t: F| (t - duration).abs() <= tol;
        let fits = |vp: F| self.through(vp).filter(|c| near(c.duration));
        let reach =
            |s: &&Span<F>| duration >= s.lo - tol && s.hi.is_none_or(|h| duration <= h + tol);
        for s in spans.iter().filter(reach) {
            for c in cuts.iter().filter(|c| c.vp >= s.from && c.vp <= s.to) {
                if let Some(m) = c.motion
                    && near(m.duration)
                {
                    return Some(m);
                }
            }
            for w in points.windows(2) {
                let &[lo, hi] = w else { continue };
                let (lo, hi) = (lo.max(s.from), hi.min(s.to));
                if lo >= hi {
                    continue;
                }
                if let Some(vp) = self.crossing(duration, lo, hi) {
                    let vp = vp.max(lo).min(hi);
                    if let Some(m) = fits(vp).or_else(|| fits(self.polish(duration, vp, (lo, hi))))
                    {
                        return Some(m);
                    }
                }
            }
        }
        None
    }

    /// Where `h(vp) = vp·(T(vp) − duration) − (D(vp) − d)` changes sign
    /// between `lo` and `hi` (within one piece), refined on the piece's
    /// form of it.
    fn crossing(&self, duration: F, lo: F, hi: F) -> Option<F> {
        let piece = self.piece(lo, hi);
        let [t0, t1, t2] = piece.t.coefficients();
        let rest = Poly::from([t0 - duration, t1, t2]);
        let (a, b) = piece.range;
        let z = match &piece.g {
            Form::Poly(g) => {
                let h = piece.vp.times::<3, 5>(&rest).minus(g);
                let dh = h.derivative();
                sign_change(|z| (h.eval(z), dh.eval(z)), a, b)
            }
            Form::Root(p, q, y) => {
                let two_u = F::TWO / self.b.jerk.unwrap_or(F::ONE);
                let ph = piece.vp.times::<3, 4>(&rest).minus(p);
                let [c0, _, c2] = piece.vp.coefficients();
                let qh = Poly::from([two_u * c0, F::ZERO, two_u * c2]).minus(q);
                sign_change(root_form(&ph, &qh, y), a, b)
            }
        }?;
        Some(piece.vp.eval(z))
    }

    /// A root `vp` of `vp·(T(vp) − duration) − (D(vp) − d)` from a
    /// piece's polynomial, refined by secant steps on the leg itself
    /// (close roots of a quadratic, or the coefficients' rounding, leave
    /// it off: in f64 by up to 1e-13, which at a cruise of zero is the
    /// difference between a motion and none; in f32 near `vp = 0`, where
    /// the cruise `(d − D)/vp` is long, by a thousandth of the duration).
    /// The best of the points tried.
    fn polish(&self, duration: F, vp: F, (lo, hi): (F, F)) -> F {
        let h = |v: F| {
            let (d, t) = self.shape(v);
            v * (t - duration) - (d - self.dist())
        };
        let (mut x0, mut h0) = (vp, h(vp));
        let mut best = (x0, h0.abs());
        let step = F::EPSILON.sqrt() * (vp.abs() + F::EPSILON * self.b.vel);
        let mut x1 = if vp + step <= hi {
            vp + step
        } else {
            vp - step
        };
        for _ in 0..4 {
            if best.1 == F::ZERO {
                break;
            }
            let h1 = h(x1);
            if h1.abs() < best.1 {
                best = (x1, h1.abs());
            }
            if h1 == h0 || x1 == x0 {
                break;
            }
            let x2 = (x1 - h1 * (x1 - x0) / (h1 - h0)).max(lo).min(hi);
            (x0, h0, x1) = (x1, h1, x2);
        }
        best.0
    }

    /// The motion that takes exactly `duration`, the way it was found
    /// before [`Leg::timed`]: on each span that reaches the duration,
    /// Brent's method on `τ(vp) − duration` between its ends. Slower, but
    /// on the leg's own distance and duration. (The tests' second answer.)
    pub(crate) fn bracketed(&self, duration: F, spans: &[Span<F>]) -> Option<Choice<F>> {
        let tol = F::from_f64(1e-12) * duration.max(F::ONE);
        for s in spans {
            if duration < s.lo - tol || s.hi.is_some_and(|h| duration > h + tol) {
                continue;
            }
            let f = |vp: F| self.tau(vp).map_or(F::from_f64(1e30), |t| t - duration);
            // The end at vp = 0 is approached from inside.
            let end = |x: F, other: F| {
                if x == F::ZERO {
                    let mut y = other * F::from_f64(1e-3);
                    for _ in 0..40 {
                        if f(y) > F::ZERO {
                            break;
                        }
                        y *= F::from_f64(1e-3);
                    }
                    y
                } else {
                    x
                }
            };
            let a = end(s.from, s.to);
            let b = end(s.to, s.from);
            let (fa, fb) = (f(a), f(b));
            let vp = if fa.abs() <= tol {
                a
            } else if fb.abs() <= tol {
                b
            } else if (fa < F::ZERO) != (fb < F::ZERO) {
                root((a, fa), (b, fb), F::ZERO, f)
            } else {
                continue;
            };
            // A bracket end taken near vp = 0 may miss: only a motion of
            // the duration asked for will do, to 1e-9 or (f32) to what the
            // float resolves after a root search and a division by `vp`.
            let close = F::from_f64(1e-9).max(F::from_f64(256.0) * F::EPSILON);
            match self.through(vp) {
                Some(c) if (c.duration - duration).abs() <= close * duration.max(F::ONE) => {
                    return Some(c);
                }
                _ => continue,
            }
        }
        None
    }
}

/// Ruckig's `velocity_brake` from `(v0, a0)` towards `v_to` (the other
/// limit `v_other`), with jerk `-j` and the acceleration held at `a_min`
/// if it gets there: `[(t0, -j), (t1, 0)]`.
fn velocity_brake<F: Float>(v0: F, a0: F, (v_to, v_other): (F, F), a_min: F, j: F) -> [(F, F); 2] {
    // Ruckig's margin, so that the brake ends just inside the limits.
    let eps = F::from_f64(2.2e-14);
    let t_to_a_min = (a0 - a_min) / j;
    let root = |x: F| x.max(F::ZERO).sqrt() / j.abs();
    let t_to_v_max = a0 / j + root(a0 * a0 + F::TWO * j * (v0 - v_to));
    let t_to_v_min = a0 / j + root(a0 * a0 * F::HALF + j * (v0 - v_other));
    let t_min_to_v_max = t_to_v_max.min(t_to_v_min);
    if t_to_a_min < t_min_to_v_max {
        let t = t_to_a_min;
        let v_at_a_min = v0 + t * (a0 - j * t * F::HALF);
        let with_constant_max = -(v_at_a_min - v_to) / a_min;
        let with_constant_min = a_min / (F::TWO * j) - (v_at_a_min - v_other) / a_min;
        [
            ((t_to_a_min - eps).max(F::ZERO), -j),
            (
                with_constant_max.min(with_constant_min).max(F::ZERO),
                F::ZERO,
            ),
        ]
    } else {
        [
            ((t_min_to_v_max - eps).max(F::ZERO), -j),
            (F::ZERO, F::ZERO),
        ]
    }
}

/// Sorts `s` by `less`, stably: a few elements, and far less code than
/// `core`'s sort (which took 9 KiB of the Cortex-M4F's flash).
fn insertion_sort<T: Copy>(s: &mut [T], less: impl Fn(&T, &T) -> bool) {
    for i in 1..s.len() {
        let Some(&x) = s.get(i) else { break };
        let mut k = i;
        while let Some(&prev) = k.checked_sub(1).and_then(|p| s.get(p)) {
            if !less(&x, &prev) {
                break;
            }
            if let Some(slot) = s.get_mut(k) {
                *slot = prev;
            }
            k -= 1;
        }
        if let Some(slot) = s.get_mut(k) {
            *slot = x;
        }
    }
}

/// Sorts and drops repeats, in place (the values are not NaN).
fn sort_unique<F: Float, const N: usize>(v: &mut Vec<F, N>) {
    insertion_sort(v, |a, b| a < b);
    let s = v.as_mut_slice();
    let mut kept: usize = 0;
    for i in 0..s.len() {
        let (Some(&x), last) = (s.get(i), kept.checked_sub(1).and_then(|k| s.get(k))) else {
            continue;
        };
        if last != Some(&x) {
            if let Some(slot) = s.get_mut(kept) {
                *slot = x;
            }
            kept += 1;
        }
    }
    v.truncate(kept);
}

/// Whether `P + Q·√Y` keeps clear of zero over `range` for certain (then
/// its square need not be solved): `P`'s values there lie within its
/// reach of its middle's, and `Q` and `Y` (even in `x`, `x ≥ 0`) are
/// monotone, so `Q·√Y` lies between its products at the ends.
fn clear<F: Float>(p: &Poly<F, 4>, q: &Poly<F, 3>, y: &Poly<F, 3>, (lo, hi): (F, F)) -> bool {
    let (mid, reach) = p.around(lo, hi);
    let [(qa, ra), (qb, rb)] = [lo, hi].map(|x| (q.eval(x), y.eval(x).max(F::ZERO).sqrt()));
    let corners = [qa * ra, qa * rb, qb * ra, qb * rb];
    let (mut low, mut high) = (qa * ra, qa * ra);
    for c in corners {
        low = low.min(c);
        high = high.max(c);
    }
    let slack = F::from_f64(16.0) * F::EPSILON * (mid.abs() + reach + high.abs() + low.abs());
    mid - reach + low > slack || mid + reach + high < -slack
}

/// The range of a peak acceleration `√f(vp)` over `[lo, hi]` (`f` linear
/// in `vp`, so the peak is monotone there).
fn peaks<F: Float>(f: impl Fn(F) -> F, (lo, hi): (F, F)) -> (F, F) {
    let (a, b) = (f(lo).max(F::ZERO).sqrt(), f(hi).max(F::ZERO).sqrt());
    if a <= b { (a, b) } else { (b, a) }
}

/// `P² − Q²·Y` for a cubic `P` and the even `Q`, `Y` of a [`Form::Root`],
/// term by term.
fn squared<F: Float>(p: &Poly<F, 4>, q: &Poly<F, 3>, y: &Poly<F, 3>) -> Poly<F, 7> {
    let [p0, p1, p2, p3] = p.coefficients();
    let [q0, _, q2] = q.coefficients();
    let [y0, _, y2] = y.coefficients();
    let (qq0, qq2, qq4) = (q0 * q0, F::TWO * q0 * q2, q2 * q2);
    Poly::from([
        p0 * p0 - qq0 * y0,
        F::TWO * p0 * p1,
        p1 * p1 + F::TWO * p0 * p2 - (qq0 * y2 + qq2 * y0),
        F::TWO * (p0 * p3 + p1 * p2),
        p2 * p2 + F::TWO * p1 * p3 - (qq2 * y2 + qq4 * y0),
        F::TWO * p2 * p3,
        p3 * p3 - qq4 * y2,
    ])
}

/// The roots of `P + Q·√Y` (a [`Form::Root`]) in `range`: none if it
/// keeps [`clear`] of zero there, else from those of its square.
fn root_form_roots<F: Float>(
    p: &Poly<F, 4>,
    q: &Poly<F, 3>,
    y: &Poly<F, 3>,
    (a, b): (F, F),
) -> Vec<F, 8> {
    if clear(p, q, y, (a, b)) {
        return Vec::new();
    }
    // Its roots are among those of its square, P² − Q²·Y: between the
    // midpoints of those it keeps one sign.
    let square = squared(p, q, y);
    branch_roots((p, q, y), &square.roots_in(a, b), (a, b))
}

/// `P + Q·√Y` at `x`.
fn root_value<F: Float>((p, q, y): (&Poly<F, 4>, &Poly<F, 3>, &Poly<F, 3>), x: F) -> F {
    p.eval(x) + q.eval(x) * y.eval(x).max(F::ZERO).sqrt()
}

/// `P + Q·√Y`'s value and slope at `x`, one square root for both.
fn root_form<'a, F: Float>(
    p: &'a Poly<F, 4>,
    q: &'a Poly<F, 3>,
    y: &'a Poly<F, 3>,
) -> impl Fn(F) -> (F, F) + 'a {
    let (dp, dq, dy) = (p.derivative(), q.derivative(), y.derivative());
    move |x: F| {
        let (qx, r) = (q.eval(x), y.eval(x).max(F::ZERO).sqrt());
        let side = if r > F::ZERO {
            qx * dy.eval(x) / (F::TWO * r)
        } else {
            F::ZERO
        };
        (p.eval(x) + qx * r, dp.eval(x) + dq.eval(x) * r + side)
    }
}

/// The root of `f` (value and slope) between `a` and `b` if it changes
/// sign there (or is zero at one end).
fn sign_change<F: Float>(f: impl Fn(F) -> (F, F), a: F, b: F) -> Option<F> {
    let (fa, fb) = (f(a).0, f(b).0);
    if fa == F::ZERO {
        Some(a)
    } else if fb == F::ZERO {
        Some(b)
    } else if (fa < F::ZERO) != (fb < F::ZERO) {
        Some(refine(&f, (a, fa), (b, fb)))
    } else {
        None
    }
}

/// The roots of `P + Q·√Y` in `range`, from those of its square
/// (`squared`, in order): each lies at one of them, so between the
/// midpoints around each it changes sign or has none (the other sign's,
/// `P − Q·√Y`), and is refined on that bracket, however roughly the
/// square's root came out (its coefficients round more).
fn branch_roots<F: Float>(
    (p, q, y): (&Poly<F, 4>, &Poly<F, 3>, &Poly<F, 3>),
    squared: &[F],
    (lo, hi): (F, F),
) -> Vec<F, 8> {
    let h = |x: F| root_value((p, q, y), x);
    let both = root_form(p, q, y);
    let mids = squared.windows(2).filter_map(|w| match w {
        &[a, b] => Some(F::HALF * (a + b)),
        _ => None,
    });
    between(h, both, lo, mids.chain(core::iter::once(hi)))
}
