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

/// Several axes moving together under their own limits, arriving at once.
///
/// Every axis follows the normalized shape of the slowest axis's time-optimal
/// move ([`ProfileEase`]), so the motion is a straight line in joint space.
/// The duration is the slowest axis's minimum time, stretched only if
/// another axis would exceed one of its own limits along that shape (an axis
/// whose acceleration limit is tight relative to its velocity limit, say).
/// Axes that do not move stay where they are.
pub type SyncMove<F, const A: usize> = Move<F, ProfileEase<F>, A>;

impl<F: Float, const A: usize> Move<F, ProfileEase<F>, A> {
    /// Plans a synchronized move of `A` axes from `start` to `end`, each under
    /// its own `limits`, with the given acceleration shape.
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
        let mut slowest: Option<TimeOptimal<F>> = None;
        for ((&p0, &p1), &lim) in start.iter().zip(&end).zip(&limits) {
            let mv = TimeOptimal::plan(p0, F::ZERO, p1, lim, shape)?;
            if slowest.as_ref().is_none_or(|s| mv.duration > s.duration) {
                slowest = Some(mv);
            }
        }
        let Some(ease) = slowest.as_ref().and_then(ProfileEase::new) else {
            return Ok(None);
        };
        let [vn, an, dn] = ease.peaks();
        let mut duration = slowest.map_or(F::ZERO, |s| s.duration);
        for ((&p0, &p1), lim) in start.iter().zip(&end).zip(&limits) {
            let dist = (p1 - p0).abs();
            let need = (dist * vn / lim.velocity)
                .max((dist * an / lim.acceleration).sqrt())
                .max((dist * dn / lim.deceleration).sqrt());
            duration = duration.max(need);
        }
        Move::new(start, end, duration, ease).map(Some)
    }
}

/// Several axes arriving together, each along its own time-optimal
/// profile in the common duration: the largest of the axes' own shortest
/// times ([`TimeOptimal::in_time`]). For rest-to-rest moves that duration
/// is the shortest any synchronized move can have. Unlike [`SyncMove`]
/// the axes do not keep to a straight line in joint space: each speeds up
/// and slows down at its own limits.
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
    axes: [TimeOptimal<F>; A],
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
        let mut duration = F::ZERO;
        for ((&p0, &p1), &lim) in start.iter().zip(&end).zip(&limits) {
            duration = duration.max(TimeOptimal::plan(p0, F::ZERO, p1, lim, shape)?.duration);
        }
        let mut axes: [TimeOptimal<F>; A] = core::array::from_fn(|k| TimeOptimal {
            phases: Vec::new(),
            start: start.get(k).copied().unwrap_or(F::ZERO),
            end: start.get(k).copied().unwrap_or(F::ZERO),
            v_start: F::ZERO,
            duration: F::ZERO,
            shape,
        });
        if duration > F::ZERO {
            for (ax, ((&p0, &p1), &lim)) in axes.iter_mut().zip(start.iter().zip(&end).zip(&limits))
            {
                *ax = TimeOptimal::in_time(p0, p1, lim, duration, shape)?;
            }
        }
        Ok(TimeSync { axes, duration })
    }

    /// Each axis's profile.
    pub fn axes(&self) -> &[TimeOptimal<F>; A] {
        &self.axes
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
        for (o, ax) in out.iter_mut().zip(&self.axes) {
            *o = if t >= self.duration {
                Sample::at_rest(ax.end)
            } else {
                ax.eval(t)
            };
        }
        out
    }
}
