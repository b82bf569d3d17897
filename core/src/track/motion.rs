//! The motion one axis of a tracker follows between replans: phases of
//! constant jerk back to back, evaluated tick by tick with a cursor.

use super::leg::{Bounds, Choice, Leg};
use crate::Float;
use crate::Sample;
use crate::profile::scurve::JerkPhase;
use heapless::Vec;

/// Phases of one axis's motion: a brake of two (from a state whose
/// velocity would pass its limit), a dip, two speed changes of three and
/// a cruise to the target, and a speed change of three to rest after a
/// via point; or a stop of three and a move of seven when a bound forces
/// it.
pub(crate) const PHASES: usize = 13;

/// One axis's motion: its phases, and the rest it ends at.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Motion<F> {
    phases: Vec<JerkPhase<F>, PHASES>,
    /// When the target is reached (the leg's duration).
    pub(crate) arrive: F,
    /// Where the axis rests after the last phase.
    rest: F,
    /// The phase the last evaluation fell in.
    cursor: usize,
}

impl<F: Float> Motion<F> {
    /// At rest at `pos`.
    pub(crate) fn rest(pos: F) -> Self {
        Motion {
            phases: Vec::new(),
            arrive: F::ZERO,
            rest: pos,
            cursor: 0,
        }
    }

    /// Counts its time from `t` on (an axis that keeps its motion
    /// through a replan).
    pub(crate) fn shift(&mut self, t: F) {
        for p in self.phases.iter_mut() {
            p.t0 -= t;
        }
        self.arrive = (self.arrive - t).max(F::ZERO);
        self.cursor = 0;
    }

    /// `pieces` (a brake, `(duration, jerk)`) from `state` under `b`, and
    /// the state they leave the axis in.
    pub(crate) fn of_pieces(
        b: &Bounds<F>,
        state: (F, F, F),
        pieces: &[(F, F)],
    ) -> (Self, (F, F, F)) {
        let mut m = Motion::rest(state.0);
        let (end, t) = m.push(b, (state, F::ZERO), pieces);
        (m.rest, m.arrive) = (end.0, t);
        (m, end)
    }

    /// The motion after `first` (a brake): its phases first, then this
    /// one's.
    pub(crate) fn after(&mut self, first: &Motion<F>) {
        for p in self.phases.iter_mut() {
            p.t0 += first.arrive;
        }
        self.arrive += first.arrive;
        self.cursor = 0;
        for (k, ph) in first.phases.iter().enumerate() {
            let _ = self.phases.insert(k, *ph);
        }
    }

    /// When the axis comes to rest.
    pub(crate) fn total(&self) -> F {
        self.phases.last().map_or(F::ZERO, |p| p.t0 + p.dur)
    }

    /// Appends `(duration, jerk or acceleration)` pieces from `state` at
    /// time `t`; returns the state and time after them.
    fn push(
        &mut self,
        b: &Bounds<F>,
        (mut state, mut t): ((F, F, F), F),
        pieces: &[(F, F)],
    ) -> ((F, F, F), F) {
        for &(d, x) in pieces {
            if d <= F::ZERO {
                continue;
            }
            let (jerk, a0) = if b.jerk.is_some() {
                (x, state.2)
            } else {
                (F::ZERO, x)
            };
            let _ = self.phases.push(JerkPhase {
                t0: t,
                dur: d,
                p0: state.0,
                v0: state.1,
                a0,
                jerk,
            });
            state = b.step(state, (d, x));
            t += d;
        }
        (state, t)
    }

    /// The motion of `leg` through the peak velocity and cruise of
    /// `choice`, and if the target velocity is not zero, the time-optimal
    /// stop after it.
    pub(crate) fn of(leg: &Leg<F>, choice: &Choice<F>) -> Self {
        let mut m = Motion::rest(leg.pf);
        m.set_of(leg, choice);
        m
    }

    /// Makes it [`Motion::of`] `leg` and `choice`, in place.
    pub(crate) fn set_of(&mut self, leg: &Leg<F>, choice: &Choice<F>) {
        let b = leg.b;
        let m = self;
        m.phases.clear();
        m.rest = leg.pf;
        m.cursor = 0;
        let mut start = ((leg.p0, leg.v0, leg.a0), F::ZERO);
        if choice.dip > F::ZERO {
            start = m.push(&b, start, &[(choice.dip, leg.dip_jerk())]);
        }
        let ((p, v, a), t) = start;
        let up = b.pulse(v, a, choice.vp);
        let ((p, _, _), t) = m.push(&b, ((p, v, a), t), &up);
        // Each speed change ends at its velocity with no acceleration.
        let (s, t) = m.push(&b, ((p, choice.vp, F::ZERO), t), &[(choice.tc, F::ZERO)]);
        let down = b.pulse(choice.vp, F::ZERO, leg.vf);
        let (_, t) = m.push(&b, ((s.0, choice.vp, F::ZERO), t), &down);
        m.arrive = t;
        m.stop_after(&b, (leg.pf, leg.vf), t);
    }

    /// The motion of `leg` (no jerk limit) through phases of constant
    /// acceleration, and the stop after a via point.
    pub(crate) fn of_phases(leg: &Leg<F>, phases: &[(F, F)]) -> Self {
        let b = leg.b;
        let mut m = Motion::rest(leg.pf);
        let (_, t) = m.push(&b, ((leg.p0, leg.v0, leg.a0), F::ZERO), phases);
        m.arrive = t;
        m.stop_after(&b, (leg.pf, leg.vf), t);
        m
    }

    /// A stop as fast as the limits allow, then the fastest move to rest
    /// at `leg`'s target from where it stopped (used when every faster
    /// motion would cross a position bound).
    pub(crate) fn stop_then_go(leg: &Leg<F>) -> Self {
        let b = leg.b;
        let mut m = Motion::rest(leg.pf);
        let stop = b.pulse(leg.v0, leg.a0, F::ZERO);
        let ((p, _, _), t) = m.push(&b, ((leg.p0, leg.v0, leg.a0), F::ZERO), &stop);
        let rest = Leg {
            p0: p,
            v0: F::ZERO,
            a0: F::ZERO,
            vf: F::ZERO,
            ..*leg
        };
        if let Some(c) = rest.fastest().first() {
            let after = Motion::of(&rest, c);
            for ph in &after.phases {
                let _ = m.phases.push(JerkPhase {
                    t0: ph.t0 + t,
                    ..*ph
                });
            }
            m.arrive = t + after.arrive;
        } else {
            m.arrive = t;
        }
        m.rest = leg.pf;
        m
    }

    /// After arriving at `(pf, vf)` at `t`: the fastest stop, if moving.
    fn stop_after(&mut self, b: &Bounds<F>, (pf, vf): (F, F), t: F) {
        let stop = b.pulse(vf, F::ZERO, F::ZERO);
        let ((p, _, _), _) = self.push(b, ((pf, vf, F::ZERO), t), &stop);
        self.rest = if vf == F::ZERO { pf } else { p };
    }

    /// This motion scaled by `k` about `(from, to)`: the motion of an axis
    /// from `to`, `k` times as far (phase synchronization).
    pub(crate) fn scaled(&self, from: F, to: F, k: F) -> Self {
        let mut m = Motion::rest(to + k * (self.rest - from));
        m.arrive = self.arrive;
        for ph in &self.phases {
            let _ = m.phases.push(JerkPhase {
                t0: ph.t0,
                dur: ph.dur,
                p0: to + k * (ph.p0 - from),
                v0: k * ph.v0,
                a0: k * ph.a0,
                jerk: k * ph.jerk,
            });
        }
        m
    }

    /// The sample at `t` seconds from the replan, found from the phase of
    /// the previous call onwards (ticks go forward).
    pub(crate) fn eval(&mut self, t: F) -> Sample<F> {
        if self.phases.get(self.cursor).is_none_or(|p| p.t0 > t) {
            self.cursor = 0;
        }
        while let Some(p) = self.phases.get(self.cursor) {
            if t < p.t0 + p.dur {
                return p.eval(t - p.t0);
            }
            self.cursor += 1;
        }
        Sample::at_rest(self.rest)
    }

    /// The lowest and highest position the motion passes through.
    pub(crate) fn extent(&self) -> (F, F) {
        let mut lo = self.rest;
        let mut hi = self.rest;
        let mut see = |x: F| {
            lo = lo.min(x);
            hi = hi.max(x);
        };
        for p in &self.phases {
            see(p.p0);
            see(p.eval(p.dur).pos);
            // v(τ) = v0 + a0·τ + j·τ²/2 = 0 inside the phase.
            let (a, b, c) = (F::HALF * p.jerk, p.a0, p.v0);
            let mut roots: [Option<F>; 2] = [None, None];
            if a == F::ZERO {
                if b != F::ZERO {
                    roots[0] = Some(-c / b);
                }
            } else {
                let disc = b * b - F::from_f64(4.0) * a * c;
                if disc >= F::ZERO {
                    let s = disc.sqrt();
                    roots = [Some((-b + s) / (F::TWO * a)), Some((-b - s) / (F::TWO * a))];
                }
            }
            for tau in roots.into_iter().flatten() {
                if tau > F::ZERO && tau < p.dur {
                    see(p.eval(tau).pos);
                }
            }
        }
        (lo, hi)
    }
}
