//! Motion from a live source: an online tracker that moves every axis, tick
//! by tick, the fastest way the limits allow from where it is to the
//! latest target.
//!
//! A [`Tracker`] holds each axis's state (position, velocity,
//! acceleration) and limits ([`AxisLimits`]). A new [`Target`] (positions,
//! and optionally velocities) can be set at any tick; the next
//! [`Tracker::step`] replans from the state at that tick, so the motion
//! never jumps in position, velocity or acceleration, whatever the target
//! stream does. Each motion is the time-optimal one under the velocity,
//! acceleration and jerk limits: the trajectory ruckig's online generator
//! (Berscheid and Kröger, RSS 2021; the Community version, 0.19) computes
//! for the same input, synchronized as [`Sync`] says. See `leg.rs` for the
//! family of profiles and why it is ruckig's, and `second.rs` for the
//! motion of a given duration ruckig picks for an axis without a jerk
//! limit.
//!
//! The crate's tests hold the tracker to tables made with ruckig 0.19.4
//! (`scripts/tracker-reference.py`): 4100 state-to-state moves (one axis
//! and three, each synchronization, with and without a jerk limit) equal
//! in duration and positions to 1e-9, beyond the up to 1e-8 by which
//! ruckig's own profile may miss its target; 600 more from states whose
//! velocity would pass its limit (below); and online runs at 250 Hz with
//! a new target every 33 ms equal tick by tick.
//!
//! A state whose acceleration, ramped to zero as fast as the jerk limit
//! allows, would carry the velocity past its limit (one
//! [`Tracker::set_state`] accepts: velocity and acceleration are each
//! within their limits) cannot keep within the velocity limit: as ruckig
//! does, the axis first brakes (jerk against the acceleration until the
//! velocity is back at its limit, holding the acceleration at its limit
//! if it gets there first) and moves on from there, unless that brake
//! would leave the position bounds. One difference is by
//! design: with [`Sync::Time`], ruckig takes every duration between two of
//! an axis's time-optimal candidates as blocked, and waits for the longer
//! one; where a motion of a shorter duration exists (a lower cruise), the
//! tracker takes it, and the axes arrive sooner (one of the ten online
//! runs meets such a replan; the test checks that motion against the
//! limits).
//!
//! Unlike ruckig's Community version, the tracker keeps every setpoint
//! inside each axis's `[min, max]`:
//! - a target outside is clamped to the bound (counted in
//!   [`Tracker::clamped`]), a target velocity to `max_velocity`;
//! - a target velocity that would carry the axis past a bound when it
//!   stops after the via point, or that the axis could not have reached
//!   from rest inside the bounds behind it, is lowered to the fastest
//!   that can (counted too);
//! - where the time-optimal motion would overshoot a bound (moving fast
//!   towards it), the tracker takes the fastest of the other motions that
//!   stays inside, or else stops as fast as it may and then moves.
//!
//! A target with a nonzero velocity is a via point: if no newer target has
//! come when the axis reaches it, the axis stops as fast as the limits
//! allow: where the time-optimal speed change from `(p, v, 0)` to rest
//! ends. With a jerk limit that is `p + v·(|v|/a + a/j)/2` when the stop
//! reaches the acceleration limit (`|v|·j ≥ a²`), `p + v·sqrt(|v|/j)` when
//! not; without one, `p + v·|v|/(2a)`.
//!
//! ```
//! use servoease::track::{AxisLimits, Sync, Target, Tracker};
//! use servoease::{Limits, Profile, SCurve};
//! // Two axes, 100 Hz: pan ±90° at 180°/s, 720°/s², 5000°/s³; tilt the same.
//! let lim = AxisLimits::new(-90.0_f64, 90.0, 180.0, 720.0, Some(5000.0))?;
//! let mut tr = Tracker::new([lim; 2], 100.0, Sync::Time, [0.0, 0.0])?;
//! tr.set_target(&Target::at([45.0, -10.0]))?;
//! let mut ticks = 0;
//! while !tr.is_settled() {
//!     let s = tr.step();
//!     assert!(s.iter().all(|a| a.vel.abs() <= 180.0 + 1e-9));
//!     ticks += 1;
//! }
//! assert_eq!(tr.state()[0].pos, 45.0);
//! assert_eq!(tr.state()[1].pos, -10.0);
//! // Both axes arrive together, when the pan axis's fastest move (the
//! // S-curve from rest to rest) does.
//! let pan = SCurve::rest_to_rest(0.0_f64, 45.0, Limits::new(180.0, 720.0)?, 5000.0)?;
//! assert_eq!(ticks, (pan.duration() * 100.0).ceil() as i32);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::error::{finite, positive_limit};
use crate::{Error, Float, Sample};

mod leg;
mod motion;
mod poly;
mod second;
#[cfg(test)]
mod tests;

use leg::{Bounds, Choice, Leg};
use motion::Motion;

/// The limits of one tracked axis.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLimits<F> {
    min: F,
    max: F,
    bounds: Bounds<F>,
}

impl<F: Float> AxisLimits<F> {
    /// Position bounds `[min, max]`, `max_velocity` (units/s),
    /// `max_acceleration` (units/s², both ways) and, if given,
    /// `max_jerk` (units/s³; `None`: the acceleration may jump, as in a
    /// trapezoid).
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::NonPositiveLimit`] for a limit that
    /// is zero or negative; [`Error::ParametersOutOfOrder`] if `min >
    /// max`.
    pub fn new(
        min: F,
        max: F,
        max_velocity: F,
        max_acceleration: F,
        max_jerk: Option<F>,
    ) -> Result<Self, Error> {
        let (min, max) = (finite(min)?, finite(max)?);
        if min > max {
            return Err(Error::ParametersOutOfOrder);
        }
        let jerk = match max_jerk {
            Some(j) => Some(positive_limit(j)?),
            None => None,
        };
        Ok(AxisLimits {
            min,
            max,
            bounds: Bounds {
                vel: positive_limit(max_velocity)?,
                acc: positive_limit(max_acceleration)?,
                jerk,
            },
        })
    }

    /// The lower position bound.
    pub fn min(&self) -> F {
        self.min
    }
    /// The upper position bound.
    pub fn max(&self) -> F {
        self.max
    }
    /// The velocity limit.
    pub fn max_velocity(&self) -> F {
        self.bounds.vel
    }
    /// The acceleration limit.
    pub fn max_acceleration(&self) -> F {
        self.bounds.acc
    }
    /// The jerk limit, if any.
    pub fn max_jerk(&self) -> Option<F> {
        self.bounds.jerk
    }
}

/// How the axes of a tracker arrive at a target.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sync {
    /// Every axis arrives at the same time, that of the slowest (ruckig's
    /// `Synchronization::Time`).
    #[default]
    Time,
    /// As `Time`, and where the axes' distances, velocities and
    /// accelerations are all in proportion, along a straight line in joint
    /// space (ruckig's `Synchronization::Phase`); otherwise as `Time`.
    Phase,
    /// Each axis on its own, as fast as it can (ruckig's
    /// `Synchronization::None`).
    None,
}

/// A target for every axis: positions, and the velocity to pass them with
/// (zero: arrive at rest).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target<F, const N: usize> {
    /// Positions, in axis units.
    pub position: [F; N],
    /// Velocities at the positions, in units/s.
    pub velocity: [F; N],
}

impl<F: Float, const N: usize> Target<F, N> {
    /// Arrive at `position`, at rest.
    pub fn at(position: [F; N]) -> Self {
        Target {
            position,
            velocity: [F::ZERO; N],
        }
    }

    /// Pass `position` at `velocity`.
    pub fn passing(position: [F; N], velocity: [F; N]) -> Self {
        Target { position, velocity }
    }
}

/// An online trajectory generator for `N` axes, stepped at a fixed rate.
///
/// See the [module docs](self) for what it computes; the numbers are
/// checked against ruckig's in the crate's tests (3000 state-to-state
/// moves and online runs, tick by tick).
#[derive(Debug, Clone)]
pub struct Tracker<F, const N: usize> {
    limits: [AxisLimits<F>; N],
    sync: Sync,
    dt: F,
    state: [Sample<F>; N],
    motions: [Motion<F>; N],
    time: F,
    target: Target<F, N>,
    pending: bool,
    /// [`Tracker::halt`]: each replan stops from the state it starts in.
    halting: bool,
    clamped: u32,
}

impl<F: Float, const N: usize> Tracker<F, N> {
    /// A tracker stepped at `rate_hz`, at rest at `start`.
    ///
    /// # Errors
    /// [`Error::NonPositiveLimit`] / [`Error::NotFinite`] for a bad rate or
    /// start; [`Error::OutOfRange`] for a start outside an axis's bounds.
    pub fn new(
        limits: [AxisLimits<F>; N],
        rate_hz: F,
        sync: Sync,
        start: [F; N],
    ) -> Result<Self, Error> {
        let rate = positive_limit(rate_hz)?;
        for (l, &p) in limits.iter().zip(&start) {
            if finite(p)? < l.min || p > l.max {
                return Err(Error::OutOfRange);
            }
        }
        Ok(Tracker {
            limits,
            sync,
            dt: F::ONE / rate,
            state: start.map(Sample::at_rest),
            motions: start.map(Motion::rest),
            time: F::ZERO,
            target: Target::at(start),
            pending: false,
            halting: false,
            clamped: 0,
        })
    }

    /// The state every axis is in after the last step.
    pub fn state(&self) -> &[Sample<F>; N] {
        &self.state
    }

    /// The target the axes are moving to (after clamping).
    pub fn target(&self) -> &Target<F, N> {
        &self.target
    }

    /// The axes' limits.
    pub fn limits(&self) -> &[AxisLimits<F>; N] {
        &self.limits
    }

    /// The tick period in seconds.
    pub fn period(&self) -> F {
        self.dt
    }

    /// How many target positions or velocities were clamped so far: one
    /// per axis of a target outside the bounds or the velocity limit, or
    /// with a velocity that would have carried the axis past a bound.
    pub fn clamped(&self) -> u32 {
        self.clamped
    }

    /// Sets a new target: the next [`Tracker::step`] replans towards it
    /// from the state it is in then.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a NaN or infinite position or velocity;
    /// nothing changes then.
    pub fn set_target(&mut self, target: &Target<F, N>) -> Result<(), Error> {
        for (&p, &v) in target.position.iter().zip(&target.velocity) {
            finite(p)?;
            finite(v)?;
        }
        let mut t = *target;
        let axes = t.position.iter_mut().zip(t.velocity.iter_mut());
        for ((p, v), l) in axes.zip(&self.limits) {
            let p2 = p.clamp(l.min, l.max);
            let mut v2 = v.clamp(-l.bounds.vel, l.bounds.vel);
            if p2 != *p {
                // At a bound, only a velocity away from it stays inside.
                v2 = F::ZERO;
            }
            v2 = room_to_stop(&l.bounds, p2, v2, l.min, l.max);
            if p2 != *p || v2 != *v {
                self.clamped = self.clamped.saturating_add(1);
            }
            (*p, *v) = (p2, v2);
        }
        self.target = t;
        self.pending = true;
        self.halting = false;
        Ok(())
    }

    /// Brings every axis to rest as soon as its limits allow: a feed hold,
    /// or a stop on a fault. The target becomes, for each axis, the point
    /// where its fastest stop from the present state ends (jerk to the
    /// acceleration limit against the motion, hold, jerk back to zero; at
    /// its bound if that stop would pass it), at rest; the next
    /// [`Tracker::step`] replans towards it as for any target, in the
    /// tracker's [`Sync`]. An axis at rest stays where it is. Set a target
    /// again to go on.
    ///
    /// ```
    /// use servoease::track::{AxisLimits, Sync, Target, Tracker};
    /// let lim = AxisLimits::new(-100.0_f64, 100.0, 50.0, 200.0, None).unwrap();
    /// let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    /// tr.set_target(&Target::at([90.0])).unwrap();
    /// for _ in 0..50 {
    ///     tr.step();
    /// }
    /// let (p, v) = (tr.state()[0].pos, tr.state()[0].vel);
    /// tr.halt();
    /// // Braking at 200 units/s² stops v²/(2a) further on.
    /// assert!((tr.target().position[0] - (p + v * v / 400.0)).abs() < 1e-9);
    /// while !tr.is_settled() {
    ///     assert!(tr.step()[0].vel >= 0.0, "never turns back");
    /// }
    /// ```
    pub fn halt(&mut self) {
        self.halting = true;
        self.pending = true;
        self.stop_here();
    }

    /// Where each axis's fastest stop from its state ends, as the target.
    fn stop_here(&mut self) {
        let axes = self
            .target
            .position
            .iter_mut()
            .zip(self.target.velocity.iter_mut());
        for (((p, v), l), s) in axes.zip(&self.limits).zip(&self.state) {
            *p = l.bounds.stops_at(s.pos, s.vel, s.acc).clamp(l.min, l.max);
            *v = F::ZERO;
        }
    }

    /// Puts every axis in `state` (where a read-back found it, or a
    /// state carried over from another planner): the next
    /// [`Tracker::step`] replans from there towards the target.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a NaN or infinite value,
    /// [`Error::OutOfRange`] for a position outside an axis's bounds, a
    /// velocity above its limit or an acceleration above its limit;
    /// nothing changes then.
    ///
    /// ```
    /// use servoease::Sample;
    /// use servoease::track::{AxisLimits, Sync, Target, Tracker};
    /// let lim = AxisLimits::new(-90.0_f64, 90.0, 180.0, 720.0, Some(5000.0)).unwrap();
    /// let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    /// // Found moving at 40°/s at 10°: it brakes and comes back to 0.
    /// tr.set_state([Sample::new(10.0, 40.0, 0.0)]).unwrap();
    /// tr.set_target(&Target::at([0.0])).unwrap();
    /// assert!(tr.step()[0].pos > 10.0);
    /// ```
    pub fn set_state(&mut self, state: [Sample<F>; N]) -> Result<(), Error> {
        for (s, l) in state.iter().zip(&self.limits) {
            let (p, v, a) = (finite(s.pos)?, finite(s.vel)?, finite(s.acc)?);
            if p < l.min || p > l.max || v.abs() > l.bounds.vel || a.abs() > l.bounds.acc {
                return Err(Error::OutOfRange);
            }
        }
        self.state = state;
        self.motions = state.map(|s| Motion::rest(s.pos));
        self.time = F::ZERO;
        self.pending = true;
        Ok(())
    }

    /// Seconds from the last [`Tracker::step`] until each axis is at its
    /// target (at the target velocity, for a via point; 0 once there), as
    /// planned at the last replan: after [`Tracker::set_target`] the next
    /// step plans anew.
    ///
    /// ```
    /// use servoease::track::{AxisLimits, Sync, Target, Tracker};
    /// // 1 unit at 1/s, 2/s², 5/s³: d/v + v/a + a/j = 1.9 s.
    /// let lim = AxisLimits::new(-10.0_f64, 10.0, 1.0, 2.0, Some(5.0)).unwrap();
    /// let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    /// tr.set_target(&Target::at([1.0])).unwrap();
    /// tr.step();
    /// assert!((tr.time_to_target()[0] - (1.9 - 0.01)).abs() < 1e-12);
    /// ```
    pub fn time_to_target(&self) -> [F; N] {
        self.motions
            .each_ref()
            .map(|m| (m.arrive - self.time).max(F::ZERO))
    }

    /// `true` once every axis rests at the target (nothing left to do).
    pub fn is_settled(&self) -> bool {
        !self.pending && self.motions.iter().all(|m| self.time >= m.total())
    }

    /// Advances one tick (replanning first if a target was set since the
    /// last step) and returns the new state.
    pub fn step(&mut self) -> &[Sample<F>; N] {
        if self.pending {
            self.pending = false;
            self.replan();
            self.time = F::ZERO;
        }
        self.time += self.dt;
        let axes = self.state.iter_mut().zip(self.motions.iter_mut());
        for ((s, m), l) in axes.zip(&self.limits) {
            *s = m.eval(self.time);
            // A motion may touch a bound to within rounding: never past it.
            s.pos = s.pos.clamp(l.min, l.max);
        }
        &self.state
    }

    /// Each axis's leg from its state to its target.
    fn legs(&self) -> [Leg<F>; N] {
        let mut legs = self.state.map(|s| Leg {
            p0: s.pos,
            v0: s.vel,
            a0: s.acc,
            pf: s.pos,
            vf: F::ZERO,
            b: Bounds {
                vel: F::ONE,
                acc: F::ONE,
                jerk: None,
            },
        });
        let targets = self.target.position.iter().zip(&self.target.velocity);
        for ((leg, (&p, &v)), l) in legs.iter_mut().zip(targets).zip(&self.limits) {
            (leg.pf, leg.vf, leg.b) = (p, v, l.bounds);
        }
        legs
    }

    /// The fastest motion of `leg` that stays inside `l`'s bounds, of the
    /// candidates `fastest` (in order) or else any: a choice of the family
    /// to build, or (`None`) one built into `out`. `Err` if no motion does
    /// (the axis keeps the motion it is on, which does, and tries again
    /// next tick); `out` is as it was then.
    fn fastest_inside(
        leg: &Leg<F>,
        fastest: &[Choice<F>],
        l: &AxisLimits<F>,
        out: &mut Motion<F>,
    ) -> Result<Option<Choice<F>>, ()> {
        for c in fastest {
            if surely_inside(leg, c, l) {
                return Ok(Some(*c));
            }
            let m = Motion::of(leg, c);
            if inside(&m, l) {
                *out = m;
                return Ok(None);
            }
        }
        let m = Self::scan_inside(leg, l).unwrap_or_else(|| Motion::stop_then_go(leg));
        if inside(&m, l) {
            *out = m;
            Ok(None)
        } else {
            Err(())
        }
    }

    /// The fastest motion of the family, over every peak velocity, that
    /// stays inside (when the fastest ones do not): peak velocities
    /// sampled across `[-vel, vel]`, and between a sample inside and one
    /// outside, the boundary found by bisection.
    fn scan_inside(leg: &Leg<F>, l: &AxisLimits<F>) -> Option<Motion<F>> {
        const SAMPLES: u32 = 64;
        let at = |vp: F| -> Option<(F, Motion<F>)> {
            let c = leg.through(vp)?;
            let m = Motion::of(leg, &c);
            inside(&m, l).then_some((c.duration, m))
        };
        let mut best: Option<(F, Motion<F>)> = None;
        let mut take = |found: Option<(F, Motion<F>)>| {
            if let Some((d, m)) = found
                && best.as_ref().is_none_or(|(b, _)| d < *b)
            {
                best = Some((d, m));
            }
        };
        let vmax = leg.b.vel;
        let mut prev: Option<(F, bool)> = None;
        for k in 0..=SAMPLES {
            let vp = -vmax + F::TWO * vmax * F::from_u32(k) / F::from_u32(SAMPLES);
            let here = at(vp);
            let ok = here.is_some();
            take(here);
            if let Some((pv, pok)) = prev
                && pok != ok
            {
                let (mut good, mut bad) = if pok { (pv, vp) } else { (vp, pv) };
                for _ in 0..40 {
                    let mid = F::HALF * (good + bad);
                    if at(mid).is_some() {
                        good = mid;
                    } else {
                        bad = mid;
                    }
                }
                take(at(good));
            }
            prev = Some((vp, ok));
        }
        best.map(|(_, m)| m)
    }

    fn replan(&mut self) {
        if self.halting {
            // Again from here: an axis that could not stop in its bounds
            // at the last try has moved on since.
            self.stop_here();
        }
        let mut legs = self.legs();
        // Ruckig's brake first where the state's velocity would pass its
        // limit (set_state can put an axis there), if it stays inside the
        // bounds: the leg starts where it ends.
        let mut brakes: [Option<Brake<F>>; N] = [None; N];
        for ((leg, br), l) in legs.iter_mut().zip(brakes.iter_mut()).zip(&self.limits) {
            if let Some(pieces) = leg.b.brake(leg.v0, leg.a0) {
                let start = (leg.p0, leg.v0, leg.a0);
                let (m, end) = Motion::of_pieces(&leg.b, start, &pieces);
                let (lo, hi) = m.extent();
                if lo >= l.min && hi <= l.max {
                    (leg.p0, leg.v0, leg.a0) = end;
                    *br = Some(Brake {
                        start,
                        pieces,
                        t: m.arrive,
                    });
                }
            }
        }
        // Found once: the fastest motions and the durations each axis can
        // take (synchronization) both start from them.
        let mut found = [(); N].map(|()| leg::Found::default());
        for (f, l) in found.iter_mut().zip(&legs) {
            l.find(f);
        }
        let mut cands = [(); N].map(|()| heapless::Vec::<Choice<F>, 24>::new());
        for ((c, leg), f) in cands.iter_mut().zip(&legs).zip(&found) {
            leg.fastest_of(f, c);
        }
        // Each axis's motion: a choice of the family, built only once it
        // is sure to be the one it takes (time sync replaces most), or
        // (`None`) the one built in `self.motions`.
        let mut picks: [Option<Choice<F>>; N] = [None; N];
        // An axis with no motion inside its bounds to the target keeps
        // the one it is on (inside, by induction) and tries again.
        let mut kept = [false; N];
        let time = self.time;
        let axes = picks
            .iter_mut()
            .zip(kept.iter_mut())
            .zip(self.motions.iter_mut());
        for (((pick, keep), m), ((leg, c), l)) in
            axes.zip(legs.iter().zip(&cands).zip(&self.limits))
        {
            match Self::fastest_inside(leg, c, l, m) {
                Ok(p) => *pick = p,
                Err(()) => {
                    m.shift(time);
                    *keep = true;
                }
            }
        }
        for (br, &k) in brakes.iter_mut().zip(&kept) {
            if k {
                *br = None;
            }
        }
        if kept.iter().any(|&k| k) {
            self.pending = true;
        }
        // (Phase synchronization scales one motion onto the others: not
        // with a brake first.)
        let braking = brakes.iter().any(Option::is_some);
        if self.sync == Sync::Phase && !kept.iter().any(|&k| k) && !braking {
            self.build(&legs, &mut picks);
            if let Some(m) = self.phase(&legs, &self.motions) {
                self.motions = m;
                return;
            }
        }
        if self.sync != Sync::None {
            let before = brakes.map(|b| b.map_or(F::ZERO, |b| b.t));
            self.synchronize(&legs, &found, &cands, &kept, &before, &mut picks);
        }
        self.build(&legs, &mut picks);
        for ((m, br), l) in self.motions.iter_mut().zip(&brakes).zip(&self.limits) {
            if let Some(b) = br {
                // Built again here, where it is taken (rarely): the
                // brakes array of every replan stays small.
                m.after(&Motion::of_pieces(&l.bounds, b.start, &b.pieces).0);
            }
        }
    }

    /// Builds, in place, each axis's picked choice.
    fn build(&mut self, legs: &[Leg<F>; N], picks: &mut [Option<Choice<F>>; N]) {
        for ((m, leg), p) in self.motions.iter_mut().zip(legs).zip(picks.iter_mut()) {
            if let Some(c) = p.take() {
                m.set_of(leg, &c);
            }
        }
    }

    /// Time synchronization of the fastest motions (`picks`, or where
    /// `None`, `self.motions`): the axes not `kept` arrive when the
    /// slowest does, or as soon after as every one of them can.
    fn synchronize(
        &mut self,
        legs: &[Leg<F>; N],
        found: &[leg::Found<F>; N],
        cands: &[heapless::Vec<Choice<F>, 24>; N],
        kept: &[bool; N],
        before: &[F; N],
        picks: &mut [Option<Choice<F>>; N],
    ) {
        // The axes that take part: moving to their target (not kept).
        let mut active = *kept;
        for (a, l) in active.iter_mut().zip(legs) {
            let still = l.p0 == l.pf && l.v0 == F::ZERO && l.a0 == F::ZERO && l.vf == F::ZERO;
            *a = !(*a || still);
        }
        // The earliest time every axis can arrive at: the slowest axis's
        // fastest, moved past any duration an axis cannot take.
        let mut cuts = [(); N].map(|()| heapless::Vec::<leg::Cut<F>, 24>::new());
        let mut spans = [(); N].map(|()| heapless::Vec::<leg::Span<F>, 16>::new());
        let axes = cuts.iter_mut().zip(spans.iter_mut()).zip(legs);
        for (((c, sp), l), (f, k)) in axes.zip(found.iter().zip(cands)) {
            l.cuts(&f.roots, k, c);
            l.spans_of(c, f.g_ends, sp);
        }
        let arrive =
            |p: &Option<Choice<F>>, m: &Motion<F>| p.as_ref().map_or(m.arrive, |c| c.duration);
        // When each axis arrives, after its brake (`before`).
        let mut t = F::ZERO;
        for (((p, m), &a), &b) in picks.iter().zip(&self.motions).zip(&active).zip(before) {
            if a {
                t = t.max(b + arrive(p, m));
            }
        }
        for _ in 0..=N {
            let mut moved = false;
            for ((sp, &a), &b) in spans.iter().zip(&active).zip(before) {
                if !a {
                    continue;
                }
                let tl = t - b;
                let ok = sp
                    .iter()
                    .any(|s| tl >= s.lo && s.hi.is_none_or(|h| tl <= h));
                let next = sp.iter().map(|s| s.lo).filter(|&lo| lo > tl).reduce(F::min);
                if !ok && let Some(next) = next {
                    t = next + b;
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        let solved = found.iter().zip(&cuts).zip(&spans);
        let axes = picks.iter_mut().zip(self.motions.iter_mut()).zip(legs);
        let axes = axes
            .zip(solved)
            .zip(&self.limits)
            .zip(active.iter().zip(before));
        for (((((p, m), leg), ((f, c), sp)), l), (&a, &b)) in axes {
            // The leg's own duration, after the brake.
            let t = t - b;
            if !a || arrive(p, m) == t {
                continue;
            }
            // A second-order axis takes ruckig's pick of the many motions
            // of that duration; a jerk-limited one has one family.
            let ruckig = leg
                .b
                .jerk
                .is_none()
                .then(|| second::timed(leg, t))
                .flatten()
                .map(|ph| Motion::of_phases(leg, &ph))
                .filter(|m| inside(m, l));
            if let Some(synced) = ruckig {
                (*p, *m) = (None, synced);
            } else if let Some(c) = leg.with_duration(t, &f.points, c, sp) {
                if surely_inside(leg, &c, l) {
                    *p = Some(c);
                } else {
                    let synced = Motion::of(leg, &c);
                    if inside(&synced, l) {
                        (*p, *m) = (None, synced);
                    }
                }
            }
        }
    }

    /// Phase synchronization: if every axis's distance, velocity,
    /// acceleration and target velocity are one vector's multiples (to
    /// within a machine epsilon, absolute: ruckig's test), the slowest
    /// axis's motion scaled onto the others, if it keeps within their
    /// limits and bounds.
    fn phase(&self, legs: &[Leg<F>; N], fastest: &[Motion<F>; N]) -> Option<[Motion<F>; N]> {
        let vec = |l: &Leg<F>| [l.pf - l.p0, l.v0, l.a0, l.vf];
        let eps = F::EPSILON;
        // The lead: the axis that arrives last on its own (the first of
        // equals).
        let mut lead: Option<(&Leg<F>, &Motion<F>, &AxisLimits<F>)> = None;
        for ((leg, m), l) in legs.iter().zip(fastest).zip(&self.limits) {
            if lead.is_none_or(|(_, lm, _)| m.arrive > lm.arrive) {
                lead = Some((leg, m, l));
            }
        }
        let (lead_leg, lead_motion, lead_limits) = lead?;
        // The vector to scale by: the first axis's first component that
        // is not zero, in the order distance, velocity, acceleration,
        // target velocity.
        let (c, base) = (0..4).find_map(|c| {
            legs.iter()
                .map(vec)
                .find(|w| w.get(c).is_some_and(|x| x.abs() > eps))
                .map(|w| (c, w))
        })?;
        let pick = |w: [F; 4]| w.get(c).copied().unwrap_or(F::ZERO);
        let scale = pick(base);
        let ratio = base.map(|x| x / scale);
        let w_lead = pick(vec(lead_leg));
        if w_lead == F::ZERO {
            return None;
        }
        let mut out = legs.each_ref().map(|l| Motion::rest(l.p0));
        for ((m, leg), l) in out.iter_mut().zip(legs).zip(&self.limits) {
            let w = vec(leg);
            let wc = pick(w);
            if w.iter()
                .zip(&ratio)
                .any(|(&x, &r)| (x - r * wc).abs() > eps)
            {
                return None;
            }
            let f = wc / w_lead;
            let scaled = lead_motion.scaled(lead_leg.p0, leg.p0, f);
            let (b, lb) = (&l.bounds, &lead_limits.bounds);
            let eps = F::from_f64(1e-12).max(F::from_f64(4.0) * F::EPSILON);
            let fits = |x: F, lim: F| x <= lim * (F::ONE + eps);
            let fit = fits(f.abs() * lb.vel, b.vel)
                && fits(f.abs() * lb.acc, b.acc)
                && match (b.jerk, lb.jerk) {
                    (Some(j), Some(lj)) => fits(f.abs() * lj, j),
                    (None, None) => true,
                    _ => false,
                };
            if !fit || !inside(&scaled, l) {
                return None;
            }
            *m = scaled;
        }
        Some(out)
    }
}

/// Ruckig's brake before an axis's leg: from `start`, `pieces`
/// `(duration, jerk)` lasting `t` in all.
#[derive(Debug, Clone, Copy)]
struct Brake<F> {
    start: (F, F, F),
    pieces: [(F, F); 2],
    t: F,
}

/// Whether the motion of `leg` through `c` keeps inside `l`'s bounds for
/// certain, without building it: no speed along it exceeds the faster of
/// the velocity limit and the state's (its velocity, and where its
/// acceleration ramped to zero leaves it), so it moves no further than
/// that times its duration and that of a stop from the target velocity
/// (`|vf|/a + a/j` at most).
fn surely_inside<F: Float>(leg: &Leg<F>, c: &Choice<F>, l: &AxisLimits<F>) -> bool {
    let b = &leg.b;
    let v = b.vel.max(leg.v0.abs()).max(b.v_stop(leg.v0, leg.a0).abs());
    let stop = leg.vf.abs() / b.acc + b.jerk.map_or(F::ZERO, |j| b.acc / j);
    let reach = v * (c.duration + stop);
    leg.p0 - reach >= l.min && leg.p0 + reach <= l.max
}

/// Whether `m` keeps inside `l`'s bounds (to rounding).
fn inside<F: Float>(m: &Motion<F>, l: &AxisLimits<F>) -> bool {
    let (lo, hi) = m.extent();
    // Rounding: 1e-9 of the bounds' size, or (f32) a few of its steps;
    // `step` clamps what this lets through.
    let rel = F::from_f64(1e-9).max(F::from_f64(64.0) * F::EPSILON);
    let tol = rel * (F::ONE + l.max.abs().max(l.min.abs()));
    lo >= l.min - tol && hi <= l.max + tol
}

/// The target velocity `v` at `p`, lowered (if need be) so that the
/// fastest stop after passing `p` ends inside `[min, max]`, and so that
/// the axis can have got up to that speed from rest inside them: an axis
/// that must turn to pass `p` at `v` (coming from the far side) turns
/// `stop(v)` behind it, the same distance as a stop.
fn room_to_stop<F: Float>(b: &Bounds<F>, p: F, v: F, min: F, max: F) -> F {
    if v == F::ZERO {
        return v;
    }
    let room = (max - p).min(p - min);
    let stop = |v: F| b.stops_at(F::ZERO, v, F::ZERO).abs();
    if stop(v) <= room {
        return v;
    }
    if room <= F::ZERO {
        return F::ZERO;
    }
    // The stopping distance grows with the speed: bisect for the bound.
    let (mut lo, mut hi) = (F::ZERO, v.abs());
    for _ in 0..(F::MANTISSA_DIGITS + 8) {
        let mid = F::HALF * (lo + hi);
        if stop(mid) <= room {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo * v.signum0()
}
