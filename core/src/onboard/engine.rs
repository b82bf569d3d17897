//! The executor's numeric paths ([`Engine`]): how a segment and a
//! calibration are built from the link's words and evaluated, in f32
//! ([`F32Engine`]) or, with the `fixed` feature, in fixed point
//! ([`FixedEngine`]).

use crate::ease::{ConstAccel, Cubic, Ease, Linear, PiecewiseSine, Sine, SineAccel};
use crate::profile::{Move, SCurveEase};
use crate::proto::link::{FaultCode, Numeric, OutputConfig, Shape, Target, Track, Word};
use crate::servo::Calibration;
use crate::track::{AxisLimits, Sync, Tracker};
use crate::{Float, Sample};
use heapless::Deque;

/// A numeric path of the executor: how a segment's outputs and a
/// calibration are built from the link's words and evaluated.
///
/// A segment is queued as its words; the outputs of the segment under way
/// are built once ([`Engine::plan`]), so that a queue of many segments
/// costs their words, not their evaluators.
pub trait Engine {
    /// What the position words mean.
    const NUMERIC: Numeric;
    /// One output's motion over a segment, ready to evaluate.
    type Plan: Clone + core::fmt::Debug;
    /// A segment's clock: its ticks in the engine's time.
    type Clock: Copy + core::fmt::Debug;
    /// A time within a segment.
    type Time: Copy;
    /// One output's calibration.
    type Cal: Clone + core::fmt::Debug;

    /// The calibration of `c`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] if the MCU's type cannot hold it.
    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode>;

    /// The clock of a segment of `duration` ticks at `tick_hz`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a duration the type cannot time.
    fn clock(duration: u32, tick_hz: u32) -> Result<Self::Clock, FaultCode>;

    /// Whether output `t` can move so over a segment of clock `c` (when
    /// it is queued: its plan is built when it comes to the front).
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a shape, range or speed the type
    /// cannot execute.
    fn check(t: &Target, c: &Self::Clock) -> Result<(), FaultCode> {
        Self::fits(&Self::plan(t, c)?, t, c)
    }

    /// Whether output `t` can move along `p`'s shape (an output's of the
    /// same segment, or its own) within the type's range and speeds.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] if it cannot.
    fn fits(p: &Self::Plan, t: &Target, c: &Self::Clock) -> Result<(), FaultCode> {
        let _ = (p, t, c);
        Ok(())
    }

    /// Output `t`'s motion over a segment of clock `c`, checked before.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a shape the type cannot execute.
    fn plan(t: &Target, c: &Self::Clock) -> Result<Self::Plan, FaultCode>;

    /// Output `t`'s motion along the same shape as `like` (an output of
    /// the same segment): its ends alone are new, the shape's constants
    /// copied, not worked out again.
    ///
    /// # Errors
    /// As [`Engine::plan`].
    fn reuse(like: &Self::Plan, t: &Target, c: &Self::Clock) -> Result<Self::Plan, FaultCode> {
        let _ = like;
        Self::plan(t, c)
    }

    /// The time `elapsed + frac/65536` ticks into the segment (clamped to
    /// it), for a motion clock that runs below full pace
    /// ([`Message::Pace`](crate::proto::link::Message::Pace)).
    fn time(c: &Self::Clock, elapsed: u32, frac: u16) -> Self::Time;

    /// How far along its shape plan `p` is at `t`: what outputs of one
    /// shape share, so that it is evaluated once a tick for all of them
    /// (a Hermite piece's is its position itself: it shares with none).
    type Progress: Copy + Default;

    /// Plan `p`'s progress at `t`.
    fn progress(p: &Self::Plan, t: Self::Time) -> Self::Progress;

    /// The position word of plan `p` at progress `s`.
    fn place(p: &Self::Plan, s: Self::Progress) -> Word;

    /// The position word of plan `p` at `t`.
    fn position(p: &Self::Plan, t: Self::Time) -> Word {
        Self::place(p, Self::progress(p, t))
    }

    /// The pulse for a position word, µs.
    fn pulse(cal: &Self::Cal, pos: Word) -> u32;

    /// A positive word (a limit) in 1/65536ths, at most 32767 whole;
    /// `None` for zero, a negative number or, in `f32`, not a number.
    fn q16(w: Word) -> Option<u64>;

    /// A position word in 1/65536ths, signed (the executor's speed
    /// bounds and distances: integers, the same on the MCU and the host).
    fn q16_position(w: Word) -> i64;

    /// Whether the MCU runs the online tracker on this path
    /// ([`Message::Track`](crate::proto::link::Message::Track)).
    const TRACKS: bool;

    /// One output's limits for the tracker, from its `Configure`.
    type Limits: Copy + core::fmt::Debug;

    /// The limits of `c` (none without a `max_velocity` and a
    /// `max_acceleration`, or where the path has no tracker).
    fn limits(c: &OutputConfig) -> Option<Self::Limits>;

    /// The tracker of `O` outputs ([`Untracked`] where the path has
    /// none).
    type Tracker<const O: usize>: OnboardTracker<Self::Limits, O>;
}

/// The MCU's tracker behind [`Message::Track`](crate::proto::link::Message::Track):
/// its targets waiting for their tick, and the motion.
pub trait OnboardTracker<L, const O: usize>: Clone + core::fmt::Debug + Sized {
    /// A tracker at `tick_hz` for the outputs configured as `outputs`
    /// says (`None`: not configured; `Some(None)`: no limits), at rest
    /// where they are (`at`, a position word each).
    ///
    /// # Errors
    /// The output that cannot be tracked (255: none in particular, the
    /// path has no tracker).
    fn start(outputs: &[Option<Option<L>>; O], tick_hz: u32, at: &[Word; O]) -> Result<Self, u8>;

    /// Takes target `t` at wall tick `wall`: to wait for its tick, or at
    /// once if that has passed (`Ok(true)`).
    ///
    /// # Errors
    /// [`FaultCode::BadTarget`] and the output it names that is not
    /// tracked; [`FaultCode::QueueFull`] and the capacity where as many
    /// wait already (the host sends each no sooner than its lead).
    fn take(&mut self, t: &Track, wall: u32) -> Result<bool, (FaultCode, u32)>;

    /// The targets whose tick `wall` is, taken.
    fn due(&mut self, wall: u32);

    /// The last target taken (its id; [`Status::IDLE`](crate::proto::link::Status::IDLE): none yet).
    fn applied(&self) -> u16;

    /// Targets waiting for their tick.
    fn waiting(&self) -> usize;

    /// Every target dropped, the motion brought to rest as fast as it may.
    fn halt(&mut self);

    /// One tick: every output's position word.
    fn step(&mut self) -> [Word; O];

    /// Whether every output is at rest at its target, none waiting.
    fn settled(&self) -> bool;
}

/// The tracker of a path that has none: no value of it exists.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub enum Untracked {}

/// The `f32` path's tracker: the core's, with the outputs it tracks and
/// the targets waiting for their tick.
#[derive(Debug, Clone)]
pub struct F32Tracker<const O: usize> {
    tr: Tracker<f32, O>,
    /// The outputs configured (the others stay at rest at 0 and take no
    /// part).
    live: [bool; O],
    waiting: Deque<Track, 8>,
    applied: u16,
}

impl<const O: usize> F32Tracker<O> {
    /// Sets `t`'s targets (checked when taken).
    fn set(&mut self, t: &Track) -> Result<(), u8> {
        self.applied = t.id;
        if t.targets.is_empty() {
            self.tr.halt();
            return Ok(());
        }
        let mut target = *self.tr.target();
        for x in &t.targets {
            let o = usize::from(x.output);
            match (target.position.get_mut(o), target.velocity.get_mut(o)) {
                (Some(p), Some(v)) => {
                    *p = x.position.to_f32();
                    *v = x.velocity.to_f32();
                }
                _ => return Err(x.output),
            }
        }
        self.tr.set_target(&target).map_err(|_| 255)
    }
}

impl<const O: usize> OnboardTracker<AxisLimits<f32>, O> for F32Tracker<O> {
    fn start(
        outputs: &[Option<Option<AxisLimits<f32>>>; O],
        tick_hz: u32,
        at: &[Word; O],
    ) -> Result<Self, u8> {
        let idle = AxisLimits::new(0.0, 0.0, 1.0, 1.0, None).map_err(|_| 255u8)?;
        let mut limits = [idle; O];
        let mut start = [0.0f32; O];
        let mut live = [false; O];
        let each = limits.iter_mut().zip(&mut start).zip(&mut live).enumerate();
        for (o, ((l, s), live)) in each {
            match outputs.get(o) {
                Some(Some(Some(x))) => {
                    *l = *x;
                    let p = at.get(o).map_or(0.0, |w| w.to_f32());
                    // Where it is, within its bounds (NaN: its low end).
                    *s = if p.is_nan() {
                        x.min()
                    } else {
                        p.clamp(x.min(), x.max())
                    };
                    *live = true;
                }
                Some(Some(None)) => return Err(o as u8),
                _ => {}
            }
        }
        let tr = Tracker::new(limits, tick_hz as f32, Sync::Time, start).map_err(|_| 255u8)?;
        Ok(F32Tracker {
            tr,
            live,
            waiting: Deque::new(),
            applied: crate::proto::link::Status::IDLE,
        })
    }

    fn take(&mut self, t: &Track, wall: u32) -> Result<bool, (FaultCode, u32)> {
        for x in &t.targets {
            if !self
                .live
                .get(usize::from(x.output))
                .copied()
                .unwrap_or(false)
            {
                return Err((FaultCode::BadTarget, u32::from(x.output)));
            }
        }
        if t.at < wall {
            self.set(t)
                .map_err(|o| (FaultCode::BadTarget, u32::from(o)))?;
            return Ok(true);
        }
        // Where it came among the others is the MCU's alone to know: a
        // full queue refuses (the host's run of it could decide
        // otherwise, taking it later).
        let cap = self.waiting.capacity() as u32;
        self.waiting
            .push_back(t.clone())
            .map_err(|_| (FaultCode::QueueFull, cap))?;
        Ok(false)
    }

    fn due(&mut self, wall: u32) {
        while let Some(t) = self.waiting.front() {
            if t.at > wall {
                break;
            }
            if let Some(t) = self.waiting.pop_front() {
                // Checked when taken.
                let _ = self.set(&t);
            }
        }
    }

    fn applied(&self) -> u16 {
        self.applied
    }

    fn waiting(&self) -> usize {
        self.waiting.len()
    }

    fn halt(&mut self) {
        self.waiting.clear();
        self.tr.halt();
    }

    fn step(&mut self) -> [Word; O] {
        self.tr.step().map(|s| Word::of_f32(s.pos))
    }

    fn settled(&self) -> bool {
        self.waiting.is_empty() && self.tr.is_settled()
    }
}

impl<L, const O: usize> OnboardTracker<L, O> for Untracked {
    fn start(_: &[Option<Option<L>>; O], _: u32, _: &[Word; O]) -> Result<Self, u8> {
        Err(255)
    }
    fn take(&mut self, _: &Track, _: u32) -> Result<bool, (FaultCode, u32)> {
        match *self {}
    }
    fn due(&mut self, _: u32) {
        match *self {}
    }
    fn applied(&self) -> u16 {
        match *self {}
    }
    fn waiting(&self) -> usize {
        match *self {}
    }
    fn halt(&mut self) {
        match *self {}
    }
    fn step(&mut self) -> [Word; O] {
        match *self {}
    }
    fn settled(&self) -> bool {
        match *self {}
    }
}

/// The closed-form eases a segment's shape names, in float.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkEase<F> {
    /// [`Linear`], also a dwell (`from = to`).
    Linear,
    /// [`Sine`].
    Sine,
    /// [`Cubic`].
    Cubic,
    /// [`PiecewiseSine`].
    PiecewiseSine(PiecewiseSine<F>),
    /// [`ConstAccel`].
    ConstAccel(ConstAccel<F>),
    /// [`SineAccel`].
    SineAccel(SineAccel<F>),
    /// [`SCurveEase`].
    SCurve(SCurveEase<F>),
}

impl<F: Float> Ease<F> for LinkEase<F> {
    fn eval(&self, t: F) -> Sample<F> {
        match self {
            LinkEase::Linear => Linear.eval(t),
            LinkEase::Sine => Sine.eval(t),
            LinkEase::Cubic => Cubic.eval(t),
            LinkEase::PiecewiseSine(e) => e.eval(t),
            LinkEase::ConstAccel(e) => e.eval(t),
            LinkEase::SineAccel(e) => e.eval(t),
            LinkEase::SCurve(e) => e.eval(t),
        }
    }
}

/// A target's ends in the engine's type (`word` reads a link word); a
/// dwell starts where it ends.
fn ends<T: Copy>(t: &Target, word: impl Fn(Word) -> T) -> (T, T) {
    let to = word(t.to);
    let from = if t.shape == Shape::Dwell {
        to
    } else {
        word(t.from)
    };
    (from, to)
}

/// A fixed-point target's start and travel (raw Q16; a dwell's start is
/// its end), the travel within `i32`.
#[cfg(feature = "fixed")]
fn travel(t: &Target) -> Result<(i32, i32), FaultCode> {
    let (from, to) = ends(t, Word::raw);
    i32::try_from(i64::from(to) - i64::from(from))
        .ok()
        .filter(|&d| d != i32::MIN)
        .map(|d| (from, d))
        .ok_or(FaultCode::BadSegment)
}

/// The `f32` path (a Cortex-M4F): position words are `f32` bits, time is
/// `elapsed as f32 / tick_hz as f32` seconds.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Engine;

/// An `f32` segment's clock.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Clock {
    hz: f32,
    duration: u32,
}

/// One output's `f32` motion over a segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub enum F32Plan {
    /// Along a closed-form ease.
    Eased(Move<f32, LinkEase<f32>, 1>),
    /// A cubic Hermite piece, `p(u) = a + b·u + c·u² + d·u³` over
    /// `u = t/T`.
    Hermite {
        /// The coefficients `a`, `b`, `c`, `d`.
        coeffs: [f32; 4],
        /// `1/T`, per second.
        per_s: f32,
    },
}

/// The coefficients of the cubic from `p0` at `m0` to `p1` at `m1`
/// (velocities times the duration), over `u` in `[0, 1]`.
fn hermite<T>(p0: T, p1: T, m0: T, m1: T) -> [T; 4]
where
    T: Copy + core::ops::Add<Output = T> + core::ops::Sub<Output = T> + core::ops::Mul<Output = T>,
    T: From<i8>,
{
    let d = p1 - p0;
    let (two, three) = (T::from(2), T::from(3));
    [p0, m0, three * d - two * m0 - m1, m0 + m1 - two * d]
}

impl Engine for F32Engine {
    const NUMERIC: Numeric = Numeric::F32;
    type Plan = F32Plan;
    type Clock = F32Clock;
    type Time = f32;
    type Cal = Calibration<f32>;

    fn calibration(c: &OutputConfig) -> Result<Calibration<f32>, FaultCode> {
        Calibration::new(
            c.user_min.to_f32(),
            c.user_max.to_f32(),
            i32::from(c.out_min),
            i32::from(c.out_max),
        )
        .map(|cal| cal.with_offset(i32::from(c.offset)))
        .map_err(|_| FaultCode::BadSegment)
    }

    fn clock(duration: u32, tick_hz: u32) -> Result<F32Clock, FaultCode> {
        if duration == 0 || tick_hz == 0 {
            return Err(FaultCode::BadSegment);
        }
        Ok(F32Clock {
            hz: tick_hz as f32,
            duration,
        })
    }

    fn plan(t: &Target, c: &F32Clock) -> Result<F32Plan, FaultCode> {
        let bad = |_| FaultCode::BadSegment;
        let f = Word::to_f32;
        let seconds = c.duration as f32 / c.hz;
        let ease = match t.shape {
            Shape::Dwell | Shape::Linear => LinkEase::Linear,
            Shape::Sine => LinkEase::Sine,
            Shape::Cubic => LinkEase::Cubic,
            Shape::PiecewiseSine { k1, k2 } => {
                LinkEase::PiecewiseSine(PiecewiseSine::new(f(k1), f(k2)).map_err(bad)?)
            }
            Shape::ConstAccel { t1, t2 } => {
                LinkEase::ConstAccel(ConstAccel::new(f(t1), f(t2)).map_err(bad)?)
            }
            Shape::SineAccel { t1, t2 } => {
                LinkEase::SineAccel(SineAccel::new(f(t1), f(t2)).map_err(bad)?)
            }
            Shape::SCurve { ramp, hold } => {
                LinkEase::SCurve(SCurveEase::new(f(ramp), f(hold)).map_err(bad)?)
            }
            Shape::Hermite { start, end } => {
                let (p0, p1, m0, m1) = (f(t.from), f(t.to), f(start), f(end));
                let coeffs = hermite(p0, p1, m0, m1);
                if !coeffs.iter().all(|x| x.is_finite()) {
                    return Err(FaultCode::BadSegment);
                }
                return Ok(F32Plan::Hermite {
                    coeffs,
                    per_s: 1.0 / seconds,
                });
            }
        };
        let (from, to) = ends(t, f);
        let mv = Move::new([from], [to], seconds, ease).map_err(bad)?;
        Ok(F32Plan::Eased(mv))
    }

    fn reuse(like: &F32Plan, t: &Target, c: &F32Clock) -> Result<F32Plan, FaultCode> {
        match like {
            F32Plan::Eased(mv) => {
                let (from, to) = ends(t, Word::to_f32);
                Move::new([from], [to], mv.duration, mv.ease)
                    .map(F32Plan::Eased)
                    .map_err(|_| FaultCode::BadSegment)
            }
            F32Plan::Hermite { .. } => Self::plan(t, c),
        }
    }

    fn time(c: &F32Clock, elapsed: u32, frac: u16) -> f32 {
        let ticks = if elapsed >= c.duration {
            c.duration as f32
        } else {
            // (A zero fraction adds exactly nothing.)
            elapsed as f32 + f32::from(frac) / 65536.0
        };
        ticks / c.hz
    }

    type Progress = f32;

    fn progress(p: &F32Plan, t: f32) -> f32 {
        match p {
            // As `Move::eval`: the ease at the clamped time's fraction.
            F32Plan::Eased(mv) => mv.ease.eval(t.clamp(0.0, mv.duration) / mv.duration).pos,
            F32Plan::Hermite {
                coeffs: [a, b, c, d],
                per_s,
            } => {
                let u = (t * per_s).clamp(0.0, 1.0);
                a + u * (b + u * (c + u * d))
            }
        }
    }

    fn place(p: &F32Plan, s: f32) -> Word {
        match p {
            F32Plan::Eased(mv) => {
                let (p0, p1) = (mv.start[0], mv.end[0]);
                // Exactly the end at the ease's end, as `Move::eval`.
                Word::of_f32(if s == 1.0 { p1 } else { p0 + (p1 - p0) * s })
            }
            F32Plan::Hermite { .. } => Word::of_f32(s),
        }
    }

    fn pulse(cal: &Calibration<f32>, pos: Word) -> u32 {
        u32::try_from(cal.map(pos.to_f32()).value).unwrap_or(0)
    }

    fn q16(w: Word) -> Option<u64> {
        let x = w.to_f32();
        // NaN casts to 0; ∞ is clamped like any large limit.
        let q = (x.clamp(0.0, 32767.0) * 65536.0) as u64;
        (q > 0).then_some(q)
    }

    fn q16_position(w: Word) -> i64 {
        // NaN casts to 0, and a huge value saturates.
        (w.to_f32() * 65536.0) as i64
    }

    const TRACKS: bool = true;
    type Limits = AxisLimits<f32>;

    fn limits(c: &OutputConfig) -> Option<AxisLimits<f32>> {
        let f = Word::to_f32;
        let (v, a, j) = (f(c.max_velocity), f(c.max_acceleration), f(c.max_jerk));
        if !(v > 0.0 && a > 0.0) {
            return None;
        }
        let jerk = (j > 0.0).then_some(j);
        AxisLimits::new(f(c.user_min), f(c.user_max), v, a, jerk).ok()
    }

    type Tracker<const O: usize> = F32Tracker<O>;
}

/// The `f32` path without the online tracker: [`F32Engine`]'s segments,
/// bit for bit, without the tracker it holds for
/// [`Message::Track`](crate::proto::link::Message::Track) (3 132 bytes
/// for six outputs): for an MCU short of RAM that only runs planned
/// motion. It refuses targets, as the fixed-point path does.
///
/// ```
/// use servoease::onboard::{Executor, F32Engine, F32Untracked};
/// let small = core::mem::size_of::<Executor<F32Untracked, 4, 6>>();
/// let full = core::mem::size_of::<Executor<F32Engine, 4, 6>>();
/// assert!(small + 2000 < full);
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Untracked;

impl Engine for F32Untracked {
    const NUMERIC: Numeric = Numeric::F32;
    type Plan = F32Plan;
    type Clock = F32Clock;
    type Time = f32;
    type Cal = Calibration<f32>;
    type Progress = f32;

    fn calibration(c: &OutputConfig) -> Result<Calibration<f32>, FaultCode> {
        <F32Engine as Engine>::calibration(c)
    }
    fn clock(duration: u32, tick_hz: u32) -> Result<F32Clock, FaultCode> {
        <F32Engine as Engine>::clock(duration, tick_hz)
    }
    fn plan(t: &Target, c: &F32Clock) -> Result<F32Plan, FaultCode> {
        <F32Engine as Engine>::plan(t, c)
    }
    fn reuse(like: &F32Plan, t: &Target, c: &F32Clock) -> Result<F32Plan, FaultCode> {
        <F32Engine as Engine>::reuse(like, t, c)
    }
    fn time(c: &F32Clock, elapsed: u32, frac: u16) -> f32 {
        <F32Engine as Engine>::time(c, elapsed, frac)
    }
    fn progress(p: &F32Plan, t: f32) -> f32 {
        <F32Engine as Engine>::progress(p, t)
    }
    fn place(p: &F32Plan, s: f32) -> Word {
        <F32Engine as Engine>::place(p, s)
    }
    fn pulse(cal: &Calibration<f32>, pos: Word) -> u32 {
        <F32Engine as Engine>::pulse(cal, pos)
    }
    fn q16(w: Word) -> Option<u64> {
        <F32Engine as Engine>::q16(w)
    }
    fn q16_position(w: Word) -> i64 {
        <F32Engine as Engine>::q16_position(w)
    }

    const TRACKS: bool = false;
    type Limits = ();

    fn limits(_: &OutputConfig) -> Option<()> {
        None
    }

    type Tracker<const O: usize> = Untracked;
}

/// The fixed-point path (a Cortex-M0, feature `fixed`): position words
/// are `I16F16` bits, time is `elapsed / tick_hz` seconds in `I16F16`.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FixedEngine;

/// A fixed-point segment's clock.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FixedClock {
    /// Q16 of the segment per tick.
    per_duration: crate::fixed::Scale,
    duration: u32,
    /// Its length in Q16 seconds.
    #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
    seconds: crate::fixed::I16F16,
}

/// One output's fixed-point motion over a segment.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub enum FixedPlan {
    /// Along a closed-form ease: `from + travel·s(u)` (raw Q16).
    Eased {
        /// The ease.
        ease: crate::fixed::FixedEase,
        /// Where it starts and how far it goes.
        from: i32,
        /// How far it goes.
        travel: i32,
    },
    /// A cubic Hermite piece, `p(u) = a + b·u + c·u² + d·u³` (raw Q16)
    /// over the fraction `u` of the segment (Q16).
    Hermite {
        /// The coefficients `a`, `b`, `c`, `d`.
        coeffs: [i64; 4],
    },
}

#[cfg(feature = "fixed")]
impl Engine for FixedEngine {
    const NUMERIC: Numeric = Numeric::I16F16;
    type Plan = FixedPlan;
    type Clock = FixedClock;
    /// The fraction of the segment, Q16 (from the ticks themselves, not
    /// from Q16 seconds, which a tick at most rates is no whole number
    /// of).
    type Time = i32;
    type Cal = crate::fixed::FixedCalibration;

    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode> {
        use crate::fixed::FixedCalibration;
        let q = Word::to_fixed;
        FixedCalibration::new(
            q(c.user_min),
            q(c.user_max),
            i32::from(c.out_min),
            i32::from(c.out_max),
            i32::from(c.offset),
        )
        .map_err(|_| FaultCode::BadSegment)
    }

    fn clock(duration: u32, tick_hz: u32) -> Result<FixedClock, FaultCode> {
        use crate::fixed::{I16F16, Scale};
        let per_tick =
            Scale::ratio(1 << 16, i64::from(tick_hz)).map_err(|_| FaultCode::BadSegment)?;
        // Seconds in Q16, below 2¹⁴ s for the rounding's range.
        if duration == 0 || u64::from(duration) >= u64::from(tick_hz) << 14 {
            return Err(FaultCode::BadSegment);
        }
        Ok(FixedClock {
            per_duration: Scale::ratio(1 << 16, i64::from(duration))
                .map_err(|_| FaultCode::BadSegment)?,
            duration,
            seconds: I16F16::from_bits(per_tick.apply_round(duration as i32)),
        })
    }

    fn fits(p: &FixedPlan, t: &Target, c: &FixedClock) -> Result<(), FaultCode> {
        match p {
            // Its peak speed and acceleration within the type.
            FixedPlan::Eased { ease, .. } => {
                let (_, travel) = travel(t)?;
                let ok = ease.fits(i64::from(travel), i64::from(c.seconds.to_bits()));
                if ok {
                    Ok(())
                } else {
                    Err(FaultCode::BadSegment)
                }
            }
            FixedPlan::Hermite { .. } => Ok(()),
        }
    }

    fn reuse(like: &FixedPlan, t: &Target, c: &FixedClock) -> Result<FixedPlan, FaultCode> {
        match like {
            FixedPlan::Eased { ease, .. } => {
                let (from, travel) = travel(t)?;
                Ok(FixedPlan::Eased {
                    ease: *ease,
                    from,
                    travel,
                })
            }
            FixedPlan::Hermite { .. } => Self::plan(t, c),
        }
    }

    fn plan(t: &Target, _c: &FixedClock) -> Result<FixedPlan, FaultCode> {
        if let Shape::Hermite { start, end } = t.shape {
            let w = |x: Word| i64::from(x.raw());
            let coeffs = hermite(w(t.from), w(t.to), w(start), w(end));
            return Ok(FixedPlan::Hermite { coeffs });
        }
        let ease =
            crate::fixed::FixedEase::from_shape(&t.shape).map_err(|_| FaultCode::BadSegment)?;
        let (from, travel) = travel(t)?;
        Ok(FixedPlan::Eased { ease, from, travel })
    }

    fn time(c: &FixedClock, elapsed: u32, frac: u16) -> i32 {
        if elapsed >= c.duration {
            return 1 << 16;
        }
        // Q16 of the whole ticks, plus of the fraction: the scale of a
        // tick applied to frac/65536 of one, rounded (none at full pace).
        let whole = c.per_duration.apply_round(elapsed as i32);
        let part = match frac {
            0 => 0,
            f => (c.per_duration.apply_round(i32::from(f)) + (1 << 15)) >> 16,
        };
        (whole + part).clamp(0, 1 << 16)
    }

    type Progress = i32;

    fn progress(p: &FixedPlan, u: i32) -> i32 {
        match p {
            // The ease's position, Q30: exactly 0 and 1 at the ends.
            FixedPlan::Eased { ease, .. } => ease.eval_raw(u).0,
            FixedPlan::Hermite {
                coeffs: [a, b, c, d],
            } => {
                let u = i64::from(u);
                let acc = c + ((d * u) >> 16);
                let acc = b + ((acc * u) >> 16);
                let p = a + ((acc * u) >> 16);
                p.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
            }
        }
    }

    fn place(p: &FixedPlan, s: i32) -> Word {
        let raw = match p {
            FixedPlan::Eased { from, travel, .. } => {
                from.wrapping_add(crate::fixed::mul_shr(*travel, s, 30))
            }
            FixedPlan::Hermite { .. } => s,
        };
        Word::from_bits(raw as u32)
    }

    fn pulse(cal: &Self::Cal, pos: Word) -> u32 {
        u32::try_from(cal.value(pos.to_fixed())).unwrap_or(0)
    }

    fn q16(w: Word) -> Option<u64> {
        let bits = w.raw();
        (bits > 0).then_some(bits as u64)
    }

    fn q16_position(w: Word) -> i64 {
        i64::from(w.raw())
    }

    /// No tracker in fixed point: the core's is `f32` (on a Cortex-M0 a
    /// soft-float six-axis replan, and some 10 KiB of stack for it).
    const TRACKS: bool = false;
    type Limits = ();

    fn limits(_: &OutputConfig) -> Option<()> {
        None
    }

    type Tracker<const O: usize> = Untracked;
}
