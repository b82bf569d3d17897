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

impl<F: Float> phases::Phase<F> for JerkPhase<F> {
    type Ctx = ();
    fn start(&self) -> F {
        self.t0
    }
    fn length(&self) -> F {
        self.dur
    }
    fn sample(&self, tau: F, (): ()) -> Sample<F> {
        self.eval(tau)
    }
}

impl<F: Float> JerkPhase<F> {
    pub(crate) fn eval(&self, tau: F) -> Sample<F> {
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

pub(crate) mod solve;

use solve::*;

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

impl<F: Float> phases::Phased<F> for SCurve<F> {
    type Piece = JerkPhase<F>;
    fn pieces(&self) -> &[JerkPhase<F>] {
        &self.phases
    }
    fn ctx(&self) {}
    fn total(&self) -> F {
        self.duration
    }
    fn rest(&self) -> F {
        self.end
    }
}

impl<F: Float> Profile<F> for SCurve<F> {
    type Output = Sample<F>;

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> Sample<F> {
        phases::eval(self, t)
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
mod tests;
