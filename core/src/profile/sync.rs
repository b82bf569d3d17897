//! Several axes arriving together along the slowest one's shape
//! (`ProfileEase`, `SyncMove`), and `AnyEase`, which can carry that shape.

use super::*;

/// The normalized shape of a [`TimeOptimal`] move, as an [`Ease`]: distance
/// and time scaled to 1. [`SyncMove`] moves every axis along it.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileEase<F> {
    pub(crate) profile: TimeOptimal<F>,
    pub(crate) inv_distance: F,
}

impl<F: Float> ProfileEase<F> {
    /// The shape of a rest-to-rest `profile`; `None` if it moves nowhere.
    pub fn new(profile: &TimeOptimal<F>) -> Option<Self> {
        let dist = profile.end - profile.start;
        if dist == F::ZERO || profile.duration <= F::ZERO || profile.v_start != F::ZERO {
            return None;
        }
        Some(ProfileEase {
            profile: profile.clone(),
            inv_distance: F::ONE / dist,
        })
    }

    /// The shape's closed form: its [`AccelShape`] and the fractions of
    /// the move at which the speed-up ends (`t1`) and the slow-down
    /// begins (`t2`), as [`crate::ConstAccel`] or [`crate::SineAccel`]
    /// take them.
    ///
    /// ```
    /// use servoease::{AccelShape, Limits, ProfileEase, TimeOptimal};
    /// let p = TimeOptimal::trapezoid(0.0f64, 90.0, Limits::new(180.0, 720.0)?)?;
    /// let (shape, t1, t2) = ProfileEase::new(&p).unwrap().switches();
    /// assert_eq!(shape, AccelShape::Constant);
    /// assert!((t1 - 0.25 / 0.75).abs() < 1e-12 && (t2 - 0.5 / 0.75).abs() < 1e-12);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    pub fn switches(&self) -> (AccelShape, F, F) {
        let p = &self.profile;
        let (t1, t2) = match (p.phases.first(), p.phases.last()) {
            (Some(a), Some(b)) => (a.dur / p.duration, b.t0 / p.duration),
            _ => (F::HALF, F::HALF),
        };
        (p.shape, t1, t2)
    }

    /// Peak normalized velocity, acceleration and deceleration over unit
    /// time and distance (`[|ds/dt|, d²s/dt² up, d²s/dt² down]`).
    pub fn peaks(&self) -> [F; 3] {
        let t = self.profile.duration;
        let k = self.inv_distance.abs();
        let (up, down) = self.profile.peak_accels();
        [
            self.profile.peak_velocity() * t * k,
            up * t * t * k,
            down * t * t * k,
        ]
    }
}

impl<F: Float> Ease<F> for ProfileEase<F> {
    fn eval(&self, t: F) -> Sample<F> {
        let t = t.clamp(F::ZERO, F::ONE);
        if t >= F::ONE {
            return Sample::at_rest(F::ONE);
        }
        let dur = self.profile.duration;
        let s = self.profile.eval(t * dur);
        let k = self.inv_distance;
        Sample::new(
            (s.pos - self.profile.start) * k,
            s.vel * dur * k,
            s.acc * dur * dur * k,
        )
    }
}

/// Any of the crate's ease functions, or a time-optimal move's shape, for
/// code that picks one at run time (a motion file, a timeline of different
/// moves). It lives beside [`ProfileEase`] so that `ease` needs nothing of
/// `profile`. `N` is the key capacity
/// of the keyed and velocity variants.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum AnyEase<F, const N: usize = 16> {
    /// [`Linear`]
    Linear,
    /// [`Sine`]
    Sine,
    /// [`PiecewiseSine`]
    PiecewiseSine(PiecewiseSine<F>),
    /// [`Cubic`]
    Cubic,
    /// [`ConstAccel`]
    ConstAccel(ConstAccel<F>),
    /// [`Keyed`]
    Keyed(Keyed<F, N>),
    /// [`VelocityCurve`]
    Velocity(VelocityCurve<F, N>),
    /// The normalized shape of a time-optimal move ([`ProfileEase`]).
    Profile(ProfileEase<F>),
}

impl<F: Float, const N: usize> Ease<F> for AnyEase<F, N> {
    fn eval(&self, t: F) -> Sample<F> {
        match self {
            AnyEase::Linear => Linear.eval(t),
            AnyEase::Sine => Sine.eval(t),
            AnyEase::PiecewiseSine(e) => e.eval(t),
            AnyEase::Cubic => Cubic.eval(t),
            AnyEase::ConstAccel(e) => e.eval(t),
            AnyEase::Keyed(e) => e.eval(t),
            AnyEase::Velocity(e) => e.eval(t),
            AnyEase::Profile(e) => e.eval(t),
        }
    }
}

impl<F, const N: usize> From<ProfileEase<F>> for AnyEase<F, N> {
    fn from(e: ProfileEase<F>) -> Self {
        AnyEase::Profile(e)
    }
}

/// Several axes moving together under their own limits, arriving at once,
/// on a straight line in joint space: every axis at the same fraction of
/// its travel (phase synchronization).
///
/// The fraction `s` follows a time-optimal profile from 0 to 1 under the
/// axes' combined limits: `s` may move no faster than `vᵢ/Dᵢ`, and speed up
/// or slow down no harder than `aᵢ/Dᵢ` and `dᵢ/Dᵢ`, for every axis `i`
/// moving a distance `Dᵢ`. So the duration is the shortest any straight
/// line takes, and each axis stays within its own limits. Axes that do not
/// move stay where they are.
pub type SyncMove<F, const A: usize> = Move<F, ProfileEase<F>, A>;

/// The limits of the fraction of travel `s` on a straight line in joint
/// space: the tightest of each moving axis's limits over its distance.
/// `None` if no axis moves.
fn line_limits<F: Float, const A: usize>(
    start: &[F; A],
    end: &[F; A],
    limits: &[Limits<F>; A],
) -> Result<Option<Limits<F>>, Error> {
    let mut out: Option<(F, F, F)> = None;
    for ((&p0, &p1), lim) in start.iter().zip(end).zip(limits) {
        let d = finite(finite(p1)? - finite(p0)?)?.abs();
        if d == F::ZERO {
            continue;
        }
        let (v, a, dec) = (lim.velocity / d, lim.acceleration / d, lim.deceleration / d);
        out = Some(match out {
            None => (v, a, dec),
            Some((v0, a0, d0)) => (v0.min(v), a0.min(a), d0.min(dec)),
        });
    }
    match out {
        None => Ok(None),
        Some((v, a, d)) => Ok(Some(Limits::new(v, a)?.with_deceleration(d)?)),
    }
}

impl<F: Float, const A: usize> Move<F, ProfileEase<F>, A> {
    /// Plans a phase-synchronized move of `A` axes from `start` to `end`,
    /// each under its own `limits`, with the given acceleration shape.
    ///
    /// ```
    /// use servoease::{AccelShape, Limits, Profile, SyncMove};
    /// let lim = Limits::new(100.0_f64, 400.0)?;
    /// // 60 and 30 units: the first axis's limits bind, the second follows.
    /// let mv = SyncMove::synchronized([0.0, 0.0], [60.0, 30.0], [lim; 2], AccelShape::Constant)?.unwrap();
    /// assert!((mv.duration() - (60.0 / 100.0 + 100.0 / 400.0)).abs() < 1e-12);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// Returns `Ok(None)` if no axis moves.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn synchronized(
        start: [F; A],
        end: [F; A],
        limits: [Limits<F>; A],
        shape: AccelShape,
    ) -> Result<Option<Self>, Error> {
        let Some(line) = line_limits(&start, &end, &limits)? else {
            return Ok(None);
        };
        let s = TimeOptimal::plan(F::ZERO, F::ZERO, F::ONE, line, shape)?;
        let Some(ease) = ProfileEase::new(&s) else {
            return Ok(None);
        };
        Move::new(start, end, s.duration, ease).map(Some)
    }
}

/// A phase-synchronized move with jerk limits: the [`SyncMove`] straight
/// line, its fraction of travel following a time-optimal S-curve
/// ([`SCurveEase`]) under the axes' combined limits, jerk included.
pub type JerkSyncMove<F, const A: usize> = Move<F, SCurveEase<F>, A>;

impl<F: Float, const A: usize> Move<F, SCurveEase<F>, A> {
    /// Plans a phase-synchronized jerk-limited move: every axis under its
    /// own `limits` and jerk limit `jerk` (units/s³; `None` for an axis
    /// without one), on a straight line in joint space in the shortest
    /// time.
    ///
    /// ```
    /// use servoease::{JerkSyncMove, Limits, Profile};
    /// let lim = Limits::new(1.0_f64, 2.0)?;
    /// let mv = JerkSyncMove::synchronized([0.0, 0.0], [1.0, -0.5], [lim; 2], [Some(5.0); 2])?.unwrap();
    /// // The first axis alone: d/v + v/a + a/j.
    /// assert!((mv.duration() - (1.0 + 0.5 + 0.4)).abs() < 1e-9);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// Returns `Ok(None)` if no axis moves.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`] (a jerk limit);
    /// [`Error::OutOfRange`] if no moving axis has a jerk limit.
    pub fn synchronized(
        start: [F; A],
        end: [F; A],
        limits: [Limits<F>; A],
        jerk: [Option<F>; A],
    ) -> Result<Option<Self>, Error> {
        let Some(line) = line_limits(&start, &end, &limits)? else {
            return Ok(None);
        };
        let mut j_line: Option<F> = None;
        for ((&p0, &p1), j) in start.iter().zip(&end).zip(&jerk) {
            let d = (p1 - p0).abs();
            if let (Some(j), true) = (j, d > F::ZERO) {
                let j = positive_limit(*j)? / d;
                j_line = Some(j_line.map_or(j, |m| m.min(j)));
            }
        }
        let j_line = j_line.ok_or(Error::OutOfRange)?;
        let s = SCurve::rest_to_rest(F::ZERO, F::ONE, line, j_line)?;
        let Some(ease) = s.ease() else {
            return Ok(None);
        };
        Move::new(start, end, s.duration(), ease).map(Some)
    }
}

/// The normalized shape one axis of a [`TimeSync`] follows.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SyncEase<F> {
    /// A trapezoid (or triangle) in the common time.
    ConstAccel(ConstAccel<F>),
    /// Half-sine acceleration in the common time.
    SineAccel(SineAccel<F>),
    /// A jerk-limited S-curve in the common time.
    SCurve(SCurveEase<F>),
}

impl<F: Float> Ease<F> for SyncEase<F> {
    fn eval(&self, t: F) -> Sample<F> {
        match self {
            SyncEase::ConstAccel(e) => e.eval(t),
            SyncEase::SineAccel(e) => e.eval(t),
            SyncEase::SCurve(e) => e.eval(t),
        }
    }
}

/// Several axes arriving together, each along its own time-optimal
/// profile in the common duration: the largest of the axes' own shortest
/// times ([`TimeOptimal::in_time`], [`SCurve::in_time`] for an axis with a
/// jerk limit). For rest-to-rest moves that duration is the shortest any
/// synchronized move can have (time synchronization). Unlike [`SyncMove`]
/// the axes do not keep to a straight line in joint space: each speeds up
/// and slows down at its own limits.
///
/// Each axis is stored as its normalized shape ([`SyncEase`], a few
/// numbers), so a plan of many moves stays small.
///
/// ```
/// use servoease::{AccelShape, Limits, Profile, SyncMove, TimeSync};
/// let fast = Limits::new(400.0_f64, 4000.0)?;
/// let slow = Limits::new(60.0, 120.0)?;
/// let lims = [fast, slow];
/// let ts = TimeSync::new([0.0, 0.0], [90.0, 30.0], lims, AccelShape::Constant)?;
/// let sm = SyncMove::synchronized([0.0, 0.0], [90.0, 30.0], lims, AccelShape::Constant)?.unwrap();
/// assert!(ts.duration() <= sm.duration());
/// assert_eq!(ts.eval(ts.duration()).map(|s| s.pos), [90.0, 30.0]);
/// # Ok::<(), servoease::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TimeSync<F, const A: usize> {
    start: [F; A],
    end: [F; A],
    eases: [SyncEase<F>; A],
    duration: F,
}

impl<F: Float, const A: usize> TimeSync<F, A> {
    /// Plans `A` axes from `start` to `end`, each under its own `limits`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn new(
        start: [F; A],
        end: [F; A],
        limits: [Limits<F>; A],
        shape: AccelShape,
    ) -> Result<Self, Error> {
        Self::with_jerk(start, end, limits, shape, [None; A])
    }

    /// As [`TimeSync::new`], with a jerk limit (units/s³) for the axes
    /// that have one: those move along S-curves ([`SCurve`]), the others
    /// along `shape`.
    ///
    /// ```
    /// use servoease::{AccelShape, Limits, Profile, SCurve, TimeSync};
    /// let lim = Limits::new(1.0_f64, 2.0)?;
    /// let ts = TimeSync::with_jerk([0.0; 2], [1.0, 0.3], [lim; 2], AccelShape::Constant, [Some(5.0), None])?;
    /// // The jerk-limited axis is the slower one here.
    /// let alone = SCurve::rest_to_rest(0.0, 1.0, lim, 5.0)?;
    /// assert!((ts.duration() - alone.duration()).abs() < 1e-12);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveLimit`] (a jerk limit).
    pub fn with_jerk(
        start: [F; A],
        end: [F; A],
        limits: [Limits<F>; A],
        shape: AccelShape,
        jerk: [Option<F>; A],
    ) -> Result<Self, Error> {
        let mut duration = F::ZERO;
        for (((&p0, &p1), &lim), j) in start.iter().zip(&end).zip(&limits).zip(&jerk) {
            let own = match j {
                Some(j) => SCurve::rest_to_rest(p0, p1, lim, *j)?.duration(),
                None => TimeOptimal::plan(p0, F::ZERO, p1, lim, shape)?.duration,
            };
            duration = duration.max(own);
        }
        let still = SyncEase::ConstAccel(ConstAccel::new(F::HALF, F::HALF)?);
        let mut eases = [still; A];
        if duration > F::ZERO {
            for (e, (((&p0, &p1), &lim), j)) in eases
                .iter_mut()
                .zip(start.iter().zip(&end).zip(&limits).zip(&jerk))
            {
                if p0 == p1 {
                    continue;
                }
                *e = match j {
                    Some(j) => SCurve::in_time(p0, p1, lim, *j, duration)?
                        .ease()
                        .map(SyncEase::SCurve)
                        .ok_or(Error::NotFinite)?,
                    None => {
                        let p = TimeOptimal::in_time(p0, p1, lim, duration, shape)?;
                        let (_, t1, t2) = ProfileEase::new(&p).ok_or(Error::NotFinite)?.switches();
                        match shape {
                            AccelShape::Constant => SyncEase::ConstAccel(ConstAccel::new(t1, t2)?),
                            AccelShape::Sine => SyncEase::SineAccel(SineAccel::new(t1, t2)?),
                        }
                    }
                };
            }
        }
        Ok(TimeSync {
            start,
            end,
            eases,
            duration,
        })
    }

    /// Each axis's normalized shape over the common duration.
    pub fn eases(&self) -> &[SyncEase<F>; A] {
        &self.eases
    }

    /// Start positions.
    pub fn start(&self) -> [F; A] {
        self.start
    }

    /// End positions.
    pub fn end(&self) -> [F; A] {
        self.end
    }
}

impl<F: Float, const A: usize> Profile<F> for TimeSync<F, A> {
    type Output = [Sample<F>; A];

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> [Sample<F>; A] {
        let t = clamp_time(t, self.duration);
        let mut out = [Sample::default(); A];
        let dur = self.duration;
        for (o, ((e, &p0), &p1)) in out
            .iter_mut()
            .zip(self.eases.iter().zip(&self.start).zip(&self.end))
        {
            *o = if t >= dur || dur <= F::ZERO {
                Sample::at_rest(p1)
            } else {
                let s = e.eval(t / dur);
                let d = p1 - p0;
                Sample::new(p0 + d * s.pos, d * s.vel / dur, d * s.acc / (dur * dur))
            };
        }
        out
    }
}
