//! Limits, and time-optimal moves under them: trapezoid/triangle and
//! sinusoidal acceleration, from rest or retargeted in mid-move.

use super::*;

/// Velocity and acceleration limits of one axis.
///
/// `deceleration` defaults to `acceleration`. Acceleration here means the
/// rate at which speed grows, deceleration the rate at which it falls.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits<F> {
    pub(crate) velocity: F,
    pub(crate) acceleration: F,
    pub(crate) deceleration: F,
}

impl<F: Float> Limits<F> {
    /// Limits of `velocity` (units/s) and `acceleration` (units/s²).
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`].
    pub fn new(velocity: F, acceleration: F) -> Result<Self, Error> {
        let acceleration = positive_limit(acceleration)?;
        Ok(Limits {
            velocity: positive_limit(velocity)?,
            acceleration,
            deceleration: acceleration,
        })
    }

    /// The same limits with a different deceleration (units/s²).
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`].
    pub fn with_deceleration(self, deceleration: F) -> Result<Self, Error> {
        Ok(Limits {
            deceleration: positive_limit(deceleration)?,
            ..self
        })
    }

    /// Maximum speed.
    pub fn velocity(&self) -> F {
        self.velocity
    }

    /// Maximum rate of speeding up.
    pub fn acceleration(&self) -> F {
        self.acceleration
    }

    /// Maximum rate of slowing down.
    pub fn deceleration(&self) -> F {
        self.deceleration
    }
}

/// How acceleration varies within a speed change of a [`TimeOptimal`] move.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AccelShape {
    /// Constant acceleration at the limit: a velocity trapezoid.
    #[default]
    Constant,
    /// Acceleration rising and falling as a half sine, `a = amax·sin(πτ/T)`,
    /// peaking at the limit: velocity changes as `(1 − cos(πτ/T))/2`, with no
    /// jump in acceleration at the start or end of a speed change.
    Sine,
}

impl AccelShape {
    /// The mean acceleration of a speed change whose peak is `peak`: the
    /// peak itself for [`AccelShape::Constant`], `2/π` of it for
    /// [`AccelShape::Sine`] (the mean of a half sine).
    pub(crate) fn mean<F: Float>(self, peak: F) -> F {
        match self {
            AccelShape::Constant => peak,
            AccelShape::Sine => peak / F::FRAC_PI_2,
        }
    }
}

/// One speed change (or cruise) of a [`TimeOptimal`] move.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Phase<F> {
    pub(crate) t0: F,
    pub(crate) dur: F,
    pub(crate) p0: F,
    pub(crate) v0: F,
    pub(crate) v1: F,
}

impl<F: Float> phases::Phase<F> for Phase<F> {
    type Ctx = AccelShape;
    fn start(&self) -> F {
        self.t0
    }
    fn length(&self) -> F {
        self.dur
    }
    fn sample(&self, tau: F, shape: AccelShape) -> Sample<F> {
        self.eval(tau, shape)
    }
}

impl<F: Float> Phase<F> {
    pub(crate) fn end_pos(&self) -> F {
        self.p0 + (self.v0 + self.v1) * F::HALF * self.dur
    }

    pub(crate) fn eval(&self, tau: F, shape: AccelShape) -> Sample<F> {
        let (dv, t) = (self.v1 - self.v0, self.dur);
        match shape {
            AccelShape::Constant => {
                let a = dv / t;
                Sample::new(
                    self.p0 + self.v0 * tau + F::HALF * a * tau * tau,
                    self.v0 + a * tau,
                    a,
                )
            }
            AccelShape::Sine => {
                let w = F::PI / t;
                let (sin, cos) = (w * tau).sin_cos();
                Sample::new(
                    self.p0 + self.v0 * tau + F::HALF * dv * (tau - sin / w),
                    self.v0 + F::HALF * dv * (F::ONE - cos),
                    F::HALF * dv * w * sin,
                )
            }
        }
    }

    /// Peak |acceleration| within the phase.
    pub(crate) fn peak_acc(&self, shape: AccelShape) -> F {
        let a = (self.v1 - self.v0).abs() / self.dur;
        match shape {
            AccelShape::Constant => a,
            AccelShape::Sine => a * F::FRAC_PI_2,
        }
    }

    /// True if speed grows in this phase (limited by acceleration, not
    /// deceleration).
    pub(crate) fn speeds_up(&self) -> bool {
        self.v1.abs() > self.v0.abs() && self.v0 * self.v1 >= F::ZERO
    }
}

/// A time-optimal single-axis move under [`Limits`]: speed up at the limit,
/// cruise at the velocity limit if the distance allows, slow down at the
/// limit to rest at the target.
///
/// With constant acceleration `a`, deceleration `d` and velocity limit `v`,
/// from rest to rest over distance `D`, the closed forms are:
///
/// - trapezoid when `D ≥ v²/(2a) + v²/(2d)`: speeding up takes `v/a`,
///   slowing down `v/d`, cruising `D/v − v/(2a) − v/(2d)`; with `a = d` the
///   duration is `D/v + v/a`;
/// - triangle otherwise: peak speed `vp = √(2·D·a·d/(a + d))`, duration
///   `vp/a + vp/d`; with `a = d`, `2·√(D/a)`.
///
/// [`AccelShape::Sine`] uses the same forms with `a` and `d` replaced by their
/// half-sine means `2a/π` and `2d/π`.
///
/// [`TimeOptimal::retarget`] starts from a nonzero velocity (a move that is
/// under way) without a jump in velocity.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct TimeOptimal<F> {
    pub(crate) phases: Vec<Phase<F>, 4>,
    pub(crate) start: F,
    pub(crate) end: F,
    pub(crate) v_start: F,
    pub(crate) duration: F,
    pub(crate) shape: AccelShape,
}

impl<F: Float> TimeOptimal<F> {
    /// Rest-to-rest move from `start` to `end` with constant acceleration.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn trapezoid(start: F, end: F, limits: Limits<F>) -> Result<Self, Error> {
        Self::plan(start, F::ZERO, end, limits, AccelShape::Constant)
    }

    /// Rest-to-rest move with sinusoidal acceleration peaking at the limit.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn sine(start: F, end: F, limits: Limits<F>) -> Result<Self, Error> {
        Self::plan(start, F::ZERO, end, limits, AccelShape::Sine)
    }

    /// A move from `start` at velocity `velocity` to rest at `end`, with
    /// constant acceleration: the retargeting case.
    ///
    /// If the axis is already heading for `end` and can stop in time, it
    /// speeds up (or slows down to the velocity limit, if above it), cruises
    /// and slows down without ever passing through zero speed. If it is
    /// heading away, or too fast to stop before `end`, it first slows to a
    /// stop at the deceleration limit and then makes a rest-to-rest move
    /// back. Velocity is continuous throughout.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn retarget(start: F, velocity: F, end: F, limits: Limits<F>) -> Result<Self, Error> {
        Self::plan(start, velocity, end, limits, AccelShape::Constant)
    }

    /// The general planner behind the constructors.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn plan(
        start: F,
        velocity: F,
        end: F,
        limits: Limits<F>,
        shape: AccelShape,
    ) -> Result<Self, Error> {
        let (start, velocity, end) = (finite(start)?, finite(velocity)?, finite(end)?);
        let mut out = TimeOptimal {
            phases: Vec::new(),
            start,
            end,
            v_start: velocity,
            duration: F::ZERO,
            shape,
        };
        let a = shape.mean(limits.acceleration);
        let d = shape.mean(limits.deceleration);
        let vmax = limits.velocity;

        let mut p = start;
        let mut v = velocity;
        let dist = end - p;
        // Stop first if heading away or unable to stop before the target.
        let stop_dist = v * v / (F::TWO * d);
        let heading_away = v * dist < F::ZERO || (dist == F::ZERO && v != F::ZERO);
        if heading_away || stop_dist > dist.abs() {
            out.push(p, v, F::ZERO, v.abs() / d)?;
            p = out.last_end();
            v = F::ZERO;
        }
        let dist = end - p;
        if dist != F::ZERO {
            let dir = dist.signum0();
            let (dist, u0) = (dist.abs(), v.abs());
            // Peak speed of a triangle from u0 to rest over dist.
            let tri = ((F::TWO * a * d * dist + d * u0 * u0) / (a + d)).sqrt();
            let vp = if u0 > vmax {
                vmax
            } else {
                tri.min(vmax).max(u0)
            };
            let up = if vp >= u0 {
                (vp - u0) / a
            } else {
                (u0 - vp) / d
            };
            let down = vp / d;
            let ramp_dist = (u0 + vp) * F::HALF * up + vp * F::HALF * down;
            let cruise = ((dist - ramp_dist) / vp).max(F::ZERO);
            out.push(p, dir * u0, dir * vp, up)?;
            p = out.last_end();
            out.push(p, dir * vp, dir * vp, cruise)?;
            p = out.last_end();
            out.push(p, dir * vp, F::ZERO, down)?;
        }
        if !out.duration.is_finite() {
            return Err(Error::NotFinite);
        }
        Ok(out)
    }

    /// A rest-to-rest move from `start` to `end` that takes exactly
    /// `duration` seconds (to rounding), at least its own shortest time: it
    /// speeds up and slows down at the acceleration limits and cruises at
    /// the lowest speed that arrives in time. With `k = 1/(2a) + 1/(2d)`
    /// (the shape's mean accelerations) that speed is the smaller root of
    /// `k·v² − T·v + D = 0`, `v = 2D / (T + √(T² − 4kD))`. Several axes
    /// given the slowest one's time this way arrive together, each within
    /// its own limits ([`TimeSync`]).
    ///
    /// ```
    /// use servoease::{AccelShape, Limits, Profile, TimeOptimal};
    /// let lim = Limits::new(180.0_f64, 720.0)?;
    /// let mv = TimeOptimal::in_time(0.0, 30.0, lim, 1.0, AccelShape::Constant)?;
    /// assert!((mv.duration() - 1.0).abs() < 1e-12);
    /// assert_eq!(mv.eval(1.0).pos, 30.0);
    /// assert!(mv.peak_velocity() < 180.0);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveDuration`];
    /// [`Error::OutOfRange`] if `duration` is shorter than the move's
    /// shortest time under `limits`.
    pub fn in_time(
        start: F,
        end: F,
        limits: Limits<F>,
        duration: F,
        shape: AccelShape,
    ) -> Result<Self, Error> {
        let (start, end) = (finite(start)?, finite(end)?);
        let t = positive_duration(duration)?;
        let fastest = Self::plan(start, F::ZERO, end, limits, shape)?;
        // A hair of rounding below the shortest time is the shortest time.
        if t < fastest.duration * (F::ONE - F::EPSILON * F::from_f64(16.0)) {
            return Err(Error::OutOfRange);
        }
        let mut out = TimeOptimal {
            phases: Vec::new(),
            start,
            end,
            v_start: F::ZERO,
            duration: F::ZERO,
            shape,
        };
        let dist = end - start;
        if dist == F::ZERO {
            return Ok(out);
        }
        let (a, d) = (
            shape.mean(limits.acceleration),
            shape.mean(limits.deceleration),
        );
        let k = F::HALF / a + F::HALF / d;
        let big = dist.abs();
        let disc = (t * t - F::from_f64(4.0) * k * big).max(F::ZERO);
        let vp = (F::TWO * big / (t + disc.sqrt())).min(limits.velocity);
        let (up, down) = (vp / a, vp / d);
        let dir = dist.signum0();
        out.push(start, F::ZERO, dir * vp, up)?;
        let p = out.last_end();
        out.push(p, dir * vp, dir * vp, (t - up - down).max(F::ZERO))?;
        let p = out.last_end();
        out.push(p, dir * vp, F::ZERO, down)?;
        // Exactly `duration`: the phases sum to it within an ulp or two.
        out.duration = t;
        Ok(out)
    }

    pub(crate) fn push(&mut self, p0: F, v0: F, v1: F, dur: F) -> Result<(), Error> {
        if dur > F::ZERO {
            let phase = Phase {
                t0: self.duration,
                dur,
                p0,
                v0,
                v1,
            };
            self.phases.push(phase).map_err(|_| Error::TooManyKeys)?;
            self.duration += dur;
        }
        Ok(())
    }

    pub(crate) fn last_end(&self) -> F {
        self.phases.last().map_or(self.start, Phase::end_pos)
    }

    /// Start position.
    pub fn start(&self) -> F {
        self.start
    }

    /// Target position.
    pub fn end(&self) -> F {
        self.end
    }

    /// The speed-change shape.
    pub fn shape(&self) -> AccelShape {
        self.shape
    }

    /// Times at which the acceleration switches, from 0 to the duration:
    /// the boundaries of the speed-up, cruise and slow-down phases.
    pub fn switch_times(&self) -> impl Iterator<Item = F> + '_ {
        core::iter::once(F::ZERO).chain(self.phases.iter().map(|p| p.t0 + p.dur))
    }

    /// The highest speed reached.
    pub fn peak_velocity(&self) -> F {
        self.phases
            .iter()
            .fold(self.v_start.abs(), |m, p| m.max(p.v1.abs()))
    }

    /// The highest |acceleration| while speeding up and while slowing down.
    pub(crate) fn peak_accels(&self) -> (F, F) {
        self.phases
            .iter()
            .fold((F::ZERO, F::ZERO), |(up, down), p| {
                let a = p.peak_acc(self.shape);
                if p.speeds_up() {
                    (up.max(a), down)
                } else {
                    (up, down.max(a))
                }
            })
    }
}

impl<F: Float> phases::Phased<F> for TimeOptimal<F> {
    type Piece = Phase<F>;
    fn pieces(&self) -> &[Phase<F>] {
        &self.phases
    }
    fn ctx(&self) -> AccelShape {
        self.shape
    }
    fn total(&self) -> F {
        self.duration
    }
    fn rest(&self) -> F {
        self.end
    }
}

impl<F: Float> Profile<F> for TimeOptimal<F> {
    type Output = Sample<F>;

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> Sample<F> {
        phases::eval(self, t)
    }
}
