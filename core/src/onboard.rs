//! The motion executor a microcontroller runs behind the link
//! ([`crate::proto::link`]): a queue of segments timed on the MCU's own
//! clock, evaluated every servo tick, each output driven through a
//! [`PwmServo`]. The host runs the same executor to know every duty the
//! MCU will set, bit for bit.
//!
//! Time is the MCU's *motion clock*, in ticks: it advances one per
//! [`Executor::tick`] and stands still while the executor is held, so that
//! after [`Message::Resume`] every queued segment runs as it would have,
//! later by the length of the hold. Segments run one after another; a gap
//! between them holds every output where the last left it, as does a queue
//! that runs dry. A segment that arrives after its start time is reported
//! ([`FaultCode::LateSegment`]) and runs on its own schedule, not shifted:
//! its first part is skipped.
//!
//! Two numeric paths ([`Engine`]): [`F32Engine`] for a Cortex-M4F and,
//! with the `fixed` feature, [`FixedEngine`] for a Cortex-M0.
//!
//! ```
//! use servoease::onboard::{Executor, F32Engine};
//! use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Target};
//! # use embedded_hal::pwm::{ErrorType, SetDutyCycle};
//! # struct Pwm(u16);
//! # impl ErrorType for Pwm { type Error = core::convert::Infallible; }
//! # impl SetDutyCycle for Pwm {
//! #     fn max_duty_cycle(&self) -> u16 { 20_000 }
//! #     fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> { self.0 = d; Ok(()) }
//! # }
//! let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
//! let mut servos = [servoease::PwmServo::new(Pwm(0), 500, 2500)?];
//! let f = |x: f32| x.to_bits();
//! let mut replies = |_m: Message| {};
//! ex.handle(&Message::Configure(OutputConfig {
//!     output: 0, user_min: f(-90.0), user_max: f(90.0), out_min: 1000, out_max: 2000, offset: 0, home: f(0.0),
//! }), &mut replies);
//! let targets = [Target { output: 0, from: f(0.0), to: f(90.0) }].into_iter().collect();
//! ex.handle(&Message::Segment(Segment { id: 1, start: 10, duration: 500, shape: Shape::Sine, targets }), &mut replies);
//! for _ in 0..600 {
//!     ex.tick(&mut servos).unwrap();
//! }
//! // 90° is 2000 µs of a 20 000 µs period: duty 2000 of 20 000.
//! assert_eq!(servos[0].pwm().0, 2000);
//! # Ok::<(), servoease::Error>(())
//! ```

use embedded_hal::pwm::SetDutyCycle;
use heapless::{Deque, Vec};

use crate::ease::{ConstAccel, Cubic, Ease, Linear, PiecewiseSine, Sine, SineAccel};
use crate::profile::{Move, Profile};
use crate::proto::Decoder as _;
use crate::proto::link::{
    self, BlockDecoder, Fault, FaultCode, Identity, MAX_OUTPUTS, Message, Numeric, OnStop,
    OutputConfig, Pace, SEQ_MASK, Segment, Shape, Status, Target, VERSION, fold_tick,
};
use crate::servo::{Calibration, PwmServo};
use crate::{Float, Sample};

/// A numeric path of the executor: how a segment and a calibration are
/// built from the link's words and evaluated.
pub trait Engine {
    /// What the position words mean.
    const NUMERIC: Numeric;
    /// One segment, ready to evaluate.
    type Plan: Clone + core::fmt::Debug;
    /// One output's calibration.
    type Cal: Clone + core::fmt::Debug;

    /// The calibration of `c`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] if the MCU's type cannot hold it.
    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode>;

    /// The plan of `seg`'s targets (at most [`MAX_OUTPUTS`]) at `tick_hz`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a shape, range or duration the type
    /// cannot execute.
    fn plan(seg: &Segment, tick_hz: u32) -> Result<Self::Plan, FaultCode>;

    /// The position word of each of the plan's targets `elapsed` ticks in
    /// (clamped to the segment).
    fn positions(p: &Self::Plan, elapsed: u32) -> [u32; MAX_OUTPUTS] {
        Self::positions_at(p, elapsed, 0)
    }

    /// The same `elapsed + frac/65536` ticks in (clamped to the segment),
    /// for a motion clock that runs below full pace ([`Message::Pace`]).
    fn positions_at(p: &Self::Plan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS];

    /// The pulse for a position word, µs.
    fn pulse(cal: &Self::Cal, pos: u32) -> u32;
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
        }
    }
}

/// Each slot's start and end in the engine's type (`word` reads a link
/// word), the unused slots at `zero`; a dwell starts where it ends.
fn endpoints<T: Copy>(
    seg: &Segment,
    zero: T,
    word: impl Fn(u32) -> T,
) -> ([T; MAX_OUTPUTS], [T; MAX_OUTPUTS]) {
    let (mut from, mut to) = ([zero; MAX_OUTPUTS], [zero; MAX_OUTPUTS]);
    for ((a, b), t) in from.iter_mut().zip(to.iter_mut()).zip(&seg.targets) {
        *b = word(t.to);
        *a = if seg.shape == Shape::Dwell {
            *b
        } else {
            word(t.from)
        };
    }
    (from, to)
}

/// The `f32` path (a Cortex-M4F): position words are `f32` bits, time is
/// `elapsed as f32 / tick_hz as f32` seconds.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Engine;

/// An `f32` segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct F32Plan {
    mv: Move<f32, LinkEase<f32>, MAX_OUTPUTS>,
    hz: f32,
    duration: u32,
}

impl Engine for F32Engine {
    const NUMERIC: Numeric = Numeric::F32;
    type Plan = F32Plan;
    type Cal = Calibration<f32>;

    fn calibration(c: &OutputConfig) -> Result<Calibration<f32>, FaultCode> {
        Calibration::new(
            f32::from_bits(c.user_min),
            f32::from_bits(c.user_max),
            i32::from(c.out_min),
            i32::from(c.out_max),
        )
        .map(|cal| cal.with_offset(i32::from(c.offset)))
        .map_err(|_| FaultCode::BadSegment)
    }

    fn plan(seg: &Segment, tick_hz: u32) -> Result<F32Plan, FaultCode> {
        let bad = |_| FaultCode::BadSegment;
        let f = f32::from_bits;
        let ease = match seg.shape {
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
        };
        let (from, to) = endpoints(seg, 0.0, f);
        let hz = tick_hz as f32;
        let mv = Move::new(from, to, seg.duration as f32 / hz, ease).map_err(bad)?;
        Ok(F32Plan {
            mv,
            hz,
            duration: seg.duration,
        })
    }

    fn positions_at(p: &F32Plan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS] {
        let ticks = if elapsed >= p.duration {
            p.duration as f32
        } else {
            // (A zero fraction adds exactly nothing.)
            elapsed as f32 + f32::from(frac) / 65536.0
        };
        p.mv.eval(ticks / p.hz).map(|s| s.pos.to_bits())
    }

    fn pulse(cal: &Calibration<f32>, pos: u32) -> u32 {
        u32::try_from(cal.map(f32::from_bits(pos)).value).unwrap_or(0)
    }
}

/// The fixed-point path (a Cortex-M0, feature `fixed`): position words
/// are `I16F16` bits, time is `elapsed / tick_hz` seconds in `I16F16`.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FixedEngine;

/// A fixed-point segment.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct FixedPlan {
    mv: crate::fixed::FixedMove<MAX_OUTPUTS>,
    /// Q16 seconds per tick.
    per_tick: crate::fixed::Scale,
    duration: u32,
}

#[cfg(feature = "fixed")]
impl Engine for FixedEngine {
    const NUMERIC: Numeric = Numeric::I16F16;
    type Plan = FixedPlan;
    type Cal = crate::fixed::FixedCalibration;

    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode> {
        use crate::fixed::{FixedCalibration, I16F16};
        let q = |x: u32| I16F16::from_bits(x as i32);
        FixedCalibration::new(
            q(c.user_min),
            q(c.user_max),
            i32::from(c.out_min),
            i32::from(c.out_max),
            i32::from(c.offset),
        )
        .map_err(|_| FaultCode::BadSegment)
    }

    fn plan(seg: &Segment, tick_hz: u32) -> Result<FixedPlan, FaultCode> {
        use crate::fixed::{FixedEase, FixedMove, I16F16, Scale};
        let bad = |_| FaultCode::BadSegment;
        let q = |x: u32| I16F16::from_bits(x as i32);
        let ease = match seg.shape {
            Shape::Dwell | Shape::Linear => FixedEase::Linear,
            Shape::Sine => FixedEase::Sine,
            Shape::Cubic => FixedEase::Cubic,
            Shape::PiecewiseSine { k1, k2 } => {
                FixedEase::piecewise_sine(q(k1), q(k2)).map_err(bad)?
            }
            Shape::ConstAccel { t1, t2 } => FixedEase::const_accel(q(t1), q(t2)).map_err(bad)?,
            Shape::SineAccel { t1, t2 } => FixedEase::sine_accel(q(t1), q(t2)).map_err(bad)?,
        };
        let (from, to) = endpoints(seg, I16F16::ZERO, q);
        let per_tick = Scale::ratio(1 << 16, i64::from(tick_hz)).map_err(bad)?;
        // Seconds in Q16, below 2¹⁴ s for the rounding's range.
        if u64::from(seg.duration) >= u64::from(tick_hz) << 14 {
            return Err(FaultCode::BadSegment);
        }
        let duration = I16F16::from_bits(per_tick.apply_round(seg.duration as i32));
        let mv = FixedMove::new(from, to, duration, ease).map_err(bad)?;
        Ok(FixedPlan {
            mv,
            per_tick,
            duration: seg.duration,
        })
    }

    fn positions_at(p: &FixedPlan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS] {
        let frac = if elapsed >= p.duration { 0 } else { frac };
        // Q16 seconds of the whole ticks, plus of the fraction: the scale
        // of a tick applied to frac/65536 of one, rounded (0 for none).
        let whole = p.per_tick.apply_round(elapsed.min(p.duration) as i32);
        let part = (p.per_tick.apply_round(i32::from(frac)) + (1 << 15)) >> 16;
        p.mv.eval(crate::fixed::I16F16::from_bits(whole + part))
            .map(|s| s.pos.to_bits() as u32)
    }

    fn pulse(cal: &Self::Cal, pos: u32) -> u32 {
        let m = cal.map(crate::fixed::I16F16::from_bits(pos as i32));
        u32::try_from(m.value).unwrap_or(0)
    }
}

/// A queued segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
struct Queued<E: Engine> {
    id: u16,
    start: u32,
    duration: u32,
    outputs: Vec<u8, MAX_OUTPUTS>,
    plan: E::Plan,
    end: [u32; MAX_OUTPUTS],
}

impl<E: Engine> Queued<E> {
    fn end_tick(&self) -> u32 {
        self.start.saturating_add(self.duration)
    }
}

/// One output's state.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
struct Output<E: Engine> {
    cal: Option<E::Cal>,
    home: u32,
    /// The last position word set; `None` while not driven (duty 0).
    pos: Option<u32>,
}

/// A change of pace under way ([`Message::Pace`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PaceRamp {
    at: u32,
    ticks: u32,
    from: u32,
    to: u32,
    /// Ticks of it done.
    k: u32,
}

impl PaceRamp {
    /// The pace after `k` of its ticks: `from + (to − from)·S(k/ticks)`,
    /// `S(x) = 3x² − 2x³`, in integers (the same on every MCU and host).
    fn pace(&self) -> u32 {
        let x = (u64::from(self.k.min(self.ticks)) << 16) / u64::from(self.ticks.max(1));
        // S in 1/65536ths: x²·(3·65536 − 2x) / 65536².
        let s = (x * x * (3 * 65536 - 2 * x)) >> 32;
        let (from, to) = (i64::from(self.from), i64::from(self.to));
        (from + (((to - from) * s as i64) >> 16)) as u32
    }
}

/// How long a move home takes on [`OnStop::Home`]: one second.
const HOME_SECONDS: u32 = 1;

/// The executor: `Q` segments queued at most, `O` outputs (at most
/// [`MAX_OUTPUTS`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct Executor<E: Engine, const Q: usize, const O: usize> {
    tick_hz: u32,
    now: u32,
    /// The motion clock's fraction of a tick, in 1/65536ths.
    frac: u32,
    /// Its pace, in 1/65536ths of full speed, and a change under way.
    pace: u32,
    ramp: Option<PaceRamp>,
    /// Every tick counted ([`Message::Clock`]).
    wall: u32,
    queue: Deque<Queued<E>, Q>,
    outputs: [Output<E>; O],
    held: bool,
    stopped: bool,
    started: bool,
    executed: u32,
    fold: u32,
    active: u16,
    duties: [u16; O],
}

impl<E: Engine, const Q: usize, const O: usize> Executor<E, Q, O> {
    /// An executor ticking `tick_hz` times a second, its outputs not
    /// driven until a segment moves them.
    pub fn new(tick_hz: u32) -> Self {
        const { assert!(O <= MAX_OUTPUTS, "at most MAX_OUTPUTS outputs") };
        Executor {
            tick_hz: tick_hz.max(1),
            now: 0,
            frac: 0,
            pace: Pace::FULL,
            ramp: None,
            wall: 0,
            queue: Deque::new(),
            outputs: core::array::from_fn(|_| Output {
                cal: None,
                home: 0,
                pos: None,
            }),
            held: false,
            stopped: false,
            started: false,
            executed: 0,
            fold: 0,
            active: Status::IDLE,
            duties: [0; O],
        }
    }

    /// What it says of itself.
    pub fn identity(&self) -> Identity {
        Identity {
            version: VERSION,
            capabilities: Identity::CAN_HOME | Identity::CAN_OFF,
            tick_hz: self.tick_hz,
            queue: u16::try_from(Q).unwrap_or(u16::MAX),
            outputs: O as u8,
            numeric: E::NUMERIC,
        }
    }

    /// The motion clock, ticks.
    pub fn now(&self) -> u32 {
        self.now
    }

    /// Every tick counted, held or slowed or not ([`Message::Clock`]).
    pub fn wall(&self) -> u32 {
        self.wall
    }

    /// The motion clock with its fraction: ticks and 1/65536ths of one.
    pub fn motion(&self) -> (u32, u16) {
        (self.now, self.frac as u16)
    }

    /// The motion clock's pace, in 1/65536ths of full speed.
    pub fn pace(&self) -> u32 {
        self.pace
    }

    /// The position word output `output` was last set to (`None` while
    /// not driven).
    pub fn position(&self, output: usize) -> Option<u32> {
        self.outputs.get(output).and_then(|o| o.pos)
    }

    /// The motion clock one tick on, at its pace (which a change under way
    /// moves first).
    fn advance(&mut self) {
        // A change starts at its wall-clock tick.
        if let Some(r) = self.ramp.as_mut()
            && self.wall >= r.at
        {
            r.k += 1;
            self.pace = r.pace();
            if r.k >= r.ticks {
                self.ramp = None;
            }
        }
        let step = self.frac + self.pace;
        self.now = self.now.wrapping_add(step >> 16);
        self.frac = step & 0xFFFF;
    }

    /// Its state, as [`Message::Status`] reports it.
    pub fn status(&self) -> Status {
        let mut flags = 0;
        if self.held {
            flags |= Status::HELD;
        }
        if self.stopped {
            flags |= Status::STOPPED;
        }
        if self.pace < Pace::FULL {
            flags |= Status::SLOWED;
        }
        Status {
            ticks: self.now,
            active: self.active,
            depth: u8::try_from(self.queue.len()).unwrap_or(u8::MAX),
            flags,
            executed: self.executed,
            fold: self.fold,
            duties: self.duties.iter().copied().collect(),
        }
    }

    /// Carries out one host message; replies and faults go to `reply`.
    pub fn handle(&mut self, msg: &Message, reply: &mut impl FnMut(Message)) {
        let fault = |code, segment, detail| {
            Message::Fault(Fault {
                code,
                segment,
                detail,
            })
        };
        match msg {
            Message::Identify => reply(Message::Identity(self.identity())),
            Message::GetClock => reply(Message::Clock(self.wall)),
            Message::GetStatus => reply(Message::Status(self.status())),
            Message::Configure(c) => {
                let out = self.outputs.get_mut(usize::from(c.output));
                match (out, E::calibration(c)) {
                    (Some(o), Ok(cal)) => {
                        o.cal = Some(cal);
                        o.home = c.home;
                    }
                    _ => reply(fault(FaultCode::BadSegment, 0, u32::from(c.output))),
                }
            }
            Message::Segment(s) => {
                if let Err(code) = self.queue_segment(s) {
                    let detail = if code == FaultCode::QueueFull {
                        Q as u32
                    } else {
                        0
                    };
                    reply(fault(code, s.id, detail));
                } else if s.start < self.now {
                    reply(fault(FaultCode::LateSegment, s.id, self.now - s.start));
                }
            }
            Message::Hold => self.held = true,
            Message::Resume => self.held = false,
            Message::Pace(p) => {
                if p.ticks == 0 || p.to > Pace::FULL {
                    reply(fault(FaultCode::BadMessage, 0, p.to));
                } else {
                    if p.at < self.wall {
                        // Late: it starts now, and the host hears of it.
                        reply(fault(FaultCode::LateSegment, 0, self.wall - p.at));
                    }
                    self.ramp = Some(PaceRamp {
                        at: p.at,
                        ticks: u32::from(p.ticks),
                        from: self.pace,
                        to: p.to,
                        k: 0,
                    });
                }
            }
            Message::Stop(action) => self.stop(*action),
            // The MCU's own messages mean nothing to it.
            Message::Identity(_) | Message::Clock(_) | Message::Status(_) | Message::Fault(_) => {
                reply(fault(FaultCode::BadMessage, 0, 0));
            }
        }
    }

    fn queue_segment(&mut self, s: &Segment) -> Result<(), FaultCode> {
        if s.duration == 0 || s.targets.is_empty() {
            return Err(FaultCode::BadSegment);
        }
        // After the last queued one, and only outputs that are calibrated.
        if self.queue.back().is_some_and(|q| s.start < q.end_tick()) {
            return Err(FaultCode::BadSegment);
        }
        for t in &s.targets {
            let ok = self
                .outputs
                .get(usize::from(t.output))
                .is_some_and(|o| o.cal.is_some());
            if !ok || s.targets.iter().filter(|u| u.output == t.output).count() > 1 {
                return Err(FaultCode::BadSegment);
            }
        }
        if self.queue.is_full() {
            return Err(FaultCode::QueueFull);
        }
        let plan = E::plan(s, self.tick_hz)?;
        let end = E::positions(&plan, s.duration);
        let q = Queued {
            id: s.id,
            start: s.start,
            duration: s.duration,
            outputs: s.targets.iter().map(|t| t.output).collect(),
            plan,
            end,
        };
        self.stopped = false;
        self.queue.push_back(q).map_err(|_| FaultCode::QueueFull)
    }

    fn stop(&mut self, action: OnStop) {
        self.queue.clear();
        self.held = false;
        self.pace = Pace::FULL;
        self.ramp = None;
        self.frac = 0;
        self.stopped = true;
        self.active = Status::IDLE;
        match action {
            OnStop::Hold => {}
            OnStop::Off => self.outputs.iter_mut().for_each(|o| o.pos = None),
            OnStop::Home => {
                let targets: Vec<Target, MAX_OUTPUTS> = self
                    .outputs
                    .iter()
                    .enumerate()
                    .filter_map(|(i, o)| {
                        o.pos.map(|p| Target {
                            output: i as u8,
                            from: p,
                            to: o.home,
                        })
                    })
                    .collect();
                if targets.is_empty() {
                    return;
                }
                let home = Segment {
                    id: Status::IDLE,
                    start: self.now,
                    duration: self.tick_hz.saturating_mul(HOME_SECONDS),
                    shape: Shape::Sine,
                    targets,
                };
                // It cannot fail for outputs already driven but a home
                // outside their range; those then hold.
                let _ = self.queue_segment(&home);
                self.stopped = true;
            }
        }
    }

    /// One servo tick: every output set for the motion clock's present
    /// tick, then the clock advanced (unless held). The duties set come
    /// back.
    ///
    /// # Errors
    /// The first PWM error; the tick is then not counted.
    pub fn tick<P: SetDutyCycle>(
        &mut self,
        servos: &mut [PwmServo<P>],
    ) -> Result<[u16; O], P::Error> {
        let now = self.now;
        // Segments that have ended leave their end positions.
        while let Some(q) = self.queue.front() {
            if now < q.end_tick() {
                break;
            }
            for (&o, &p) in q.outputs.iter().zip(&q.end) {
                if let Some(out) = self.outputs.get_mut(usize::from(o)) {
                    out.pos = Some(p);
                }
            }
            self.started = true;
            self.queue.pop_front();
        }
        self.active = Status::IDLE;
        if let Some(q) = self.queue.front()
            && now >= q.start
        {
            let pos = E::positions_at(&q.plan, now - q.start, self.frac as u16);
            for (&o, &p) in q.outputs.iter().zip(&pos) {
                if let Some(out) = self.outputs.get_mut(usize::from(o)) {
                    out.pos = Some(p);
                }
            }
            self.active = q.id;
            self.started = true;
        }
        let mut duties = [0u16; O];
        for ((d, out), servo) in duties.iter_mut().zip(&self.outputs).zip(servos.iter_mut()) {
            match (&out.cal, out.pos) {
                (Some(cal), Some(p)) => {
                    servo.set_pulse_us(E::pulse(cal, p))?;
                    *d = servo.duty();
                }
                _ => servo.off()?,
            }
        }
        self.duties = duties;
        if self.started {
            self.executed = self.executed.wrapping_add(1);
            self.fold = fold_tick(self.fold, &duties);
        }
        self.wall = self.wall.wrapping_add(1);
        if !self.held {
            self.advance();
        }
        Ok(duties)
    }
}

/// A PWM channel that only keeps its duty, for boards without a PWM
/// peripheral (QEMU's), simulators and tests: 20 000 counts a period, one a
/// microsecond of the 20 ms period `PwmServo` expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RecordingPwm(pub u16);

impl embedded_hal::pwm::ErrorType for RecordingPwm {
    type Error = core::convert::Infallible;
}

impl SetDutyCycle for RecordingPwm {
    fn max_duty_cycle(&self) -> u16 {
        20_000
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        self.0 = duty;
        Ok(())
    }
}

/// The MCU's end of the link, whatever carries the bytes: blocks in, each
/// in-order block's messages to the executor, one block back with the
/// replies, its sequence field acking the block (Klipper's MCU: an empty
/// block with the expected number naks one out of order or damaged, once
/// per run of damage).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Endpoint {
    dec: BlockDecoder,
    /// The next sequence number expected from the host.
    expect: u8,
    /// A nak went out for the damage seen since the last good block.
    naked: bool,
}

impl Endpoint {
    /// A fresh endpoint, expecting sequence number 0.
    pub const fn new() -> Self {
        Endpoint {
            dec: BlockDecoder::new(),
            expect: 0,
            naked: false,
        }
    }

    /// One byte from the host; any block to send back goes to `send`.
    pub fn receive<E: Engine, const Q: usize, const O: usize>(
        &mut self,
        byte: u8,
        ex: &mut Executor<E, Q, O>,
        send: &mut impl FnMut(&[u8]),
    ) {
        let mut r = self.dec.push(byte);
        while let Some(block) = r {
            match block {
                Ok(block) => self.block(ex, &block, send),
                Err(_) if !self.naked => {
                    self.naked = true;
                    self.send(&[], send);
                }
                Err(_) => {}
            }
            r = self.dec.poll();
        }
    }

    fn block<E: Engine, const Q: usize, const O: usize>(
        &mut self,
        ex: &mut Executor<E, Q, O>,
        block: &link::Block,
        send: &mut impl FnMut(&[u8]),
    ) {
        self.naked = false;
        if block.seq != self.expect {
            // Lost or repeated: ask again for the expected one.
            self.send(&[], send);
            return;
        }
        self.expect = (self.expect + 1) & SEQ_MASK;
        let mut replies: Vec<Message, 4> = Vec::new();
        for m in link::messages(&block.payload) {
            match m {
                Ok(m) => ex.handle(&m, &mut |r| {
                    let _ = replies.push(r);
                }),
                Err(_) => {
                    let _ = replies.push(Message::Fault(Fault {
                        code: FaultCode::BadMessage,
                        segment: 0,
                        detail: 0,
                    }));
                }
            }
        }
        self.send(&replies, send);
    }

    /// Runs the executor's ticks from `done` up to `counted` (a tick
    /// counter that wraps, as a SysTick handler keeps it), every one in
    /// order, and sends a status every fiftieth of a second of them: the
    /// firmware's main loop after it has read the link.
    pub fn catch_up<E: Engine, const Q: usize, const O: usize, P: SetDutyCycle>(
        &self,
        ex: &mut Executor<E, Q, O>,
        servos: &mut [PwmServo<P>],
        done: &mut u32,
        counted: u32,
        send: &mut impl FnMut(&[u8]),
    ) {
        let every = (ex.tick_hz / 50).max(1);
        while *done != counted {
            let _ = ex.tick(servos);
            *done = done.wrapping_add(1);
            if done.is_multiple_of(every) {
                self.send(&[Message::Status(ex.status())], send);
            }
        }
    }

    /// One block of `messages` (as many as fit), acking what came in.
    pub fn send(&self, messages: &[Message], send: &mut impl FnMut(&[u8])) {
        let mut payload = [0u8; link::MAX_PAYLOAD];
        let mut n = 0;
        for m in messages {
            if let Some(rest) = payload.get_mut(n..)
                && let Ok(k) = link::encode_messages(core::slice::from_ref(m), rest)
            {
                n += k;
            }
        }
        let mut out = [0u8; link::MAX_BLOCK];
        if let Ok(len) = link::encode_block(self.expect, payload.get(..n).unwrap_or(&[]), &mut out)
        {
            send(out.get(..len).unwrap_or(&[]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::pwm::ErrorType;
    use std::vec::Vec as StdVec;

    /// Keeps the last duty.
    #[derive(Debug, Default)]
    struct Pwm(u16);

    impl ErrorType for Pwm {
        type Error = core::convert::Infallible;
    }

    impl SetDutyCycle for Pwm {
        fn max_duty_cycle(&self) -> u16 {
            20_000
        }
        fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> {
            self.0 = d;
            Ok(())
        }
    }

    fn servos<const O: usize>() -> [PwmServo<Pwm>; O] {
        core::array::from_fn(|_| PwmServo::new(Pwm(0), 500, 2500).unwrap())
    }

    fn f(x: f32) -> u32 {
        x.to_bits()
    }

    fn config(output: u8) -> Message {
        Message::Configure(OutputConfig {
            output,
            user_min: f(-90.0),
            user_max: f(90.0),
            out_min: 1000,
            out_max: 2000,
            offset: 0,
            home: f(0.0),
        })
    }

    fn seg(id: u16, start: u32, duration: u32, shape: Shape, moves: &[(u8, f32, f32)]) -> Message {
        Message::Segment(Segment {
            id,
            start,
            duration,
            shape,
            targets: moves
                .iter()
                .map(|&(output, a, b)| Target {
                    output,
                    from: f(a),
                    to: f(b),
                })
                .collect(),
        })
    }

    fn run<const Q: usize, const O: usize>(
        ex: &mut Executor<F32Engine, Q, O>,
        ticks: u32,
    ) -> StdVec<[u16; O]> {
        let mut s = servos::<O>();
        (0..ticks).map(|_| ex.tick(&mut s).unwrap()).collect()
    }

    /// The duty for `deg` through the test calibration: 1000 + (deg + 90)/180
    /// · 1000 µs, of a 20 000 µs period at a max duty of 20 000.
    fn duty(deg: f64) -> u16 {
        (1000.0 + (deg + 90.0) / 180.0 * 1000.0).round() as u16
    }

    #[test]
    fn segments_run_on_the_mcu_clock_and_a_dry_queue_holds() {
        let mut ex = Executor::<F32Engine, 8, 2>::new(1000);
        let mut faults = StdVec::new();
        let mut r = |m| faults.push(m);
        for m in [
            config(0),
            config(1),
            seg(
                1,
                100,
                1000,
                Shape::Sine,
                &[(0, 0.0, 90.0), (1, 0.0, -45.0)],
            ),
            seg(2, 1100, 500, Shape::Linear, &[(0, 90.0, 0.0)]),
        ] {
            ex.handle(&m, &mut r);
        }
        assert!(faults.is_empty(), "{faults:?}");
        let d = run(&mut ex, 3000);
        // Not driven before the first segment.
        assert_eq!(d[99], [0, 0]);
        assert_eq!(d[100], [duty(0.0), duty(0.0)]);
        // Halfway through the sine move: half the travel, to the µs.
        assert_eq!(d[600], [duty(45.0), duty(-22.5)]);
        for k in 100..1100 {
            // The closed form, rounded as the calibration rounds.
            let s = (1.0 - (core::f64::consts::PI * f64::from(k - 100) / 1000.0).cos()) / 2.0;
            let want = duty(90.0 * s);
            assert!(
                d[k as usize][0].abs_diff(want) <= 1,
                "tick {k}: {} {want}",
                d[k as usize][0]
            );
        }
        // The second segment moves output 0 alone; output 1 holds.
        assert_eq!(d[1100], [duty(90.0), duty(-45.0)]);
        assert_eq!(d[1350], [duty(45.0), duty(-45.0)]);
        // Dry queue: both hold, forever.
        assert!(d[1600..].iter().all(|&x| x == [duty(0.0), duty(-45.0)]));
        let st = ex.status();
        assert_eq!(st.executed, 2900);
        assert_eq!(st.fold, d[100..].iter().fold(0, |f, x| fold_tick(f, x)));
        assert_eq!(st.depth, 0);
        assert_eq!(st.active, Status::IDLE);
    }

    #[test]
    fn a_hold_stops_the_motion_clock_and_resume_continues_it() {
        let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
        let mut r = |_| {};
        ex.handle(&config(0), &mut r);
        ex.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
        let a = run(&mut ex, 400);
        ex.handle(&Message::Hold, &mut r);
        let held = run(&mut ex, 300);
        assert!(held.iter().all(|&x| x == held[0]));
        assert_eq!(ex.now(), 400);
        ex.handle(&Message::Resume, &mut r);
        let b = run(&mut ex, 700);
        // The same motion as without the hold, 300 ticks later.
        let mut plain = Executor::<F32Engine, 8, 1>::new(1000);
        plain.handle(&config(0), &mut r);
        plain.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
        let want = run(&mut plain, 1100);
        assert_eq!(a[..], want[..400]);
        assert_eq!(b[..], want[400..]);
    }

    /// The smoothstep pace of a change over `ticks` ticks, independently:
    /// in f64, after `k` of them.
    fn smooth_pace(from: f64, to: f64, ticks: u32, k: u32) -> f64 {
        let x = f64::from(k.min(ticks)) / f64::from(ticks);
        from + (to - from) * (3.0 * x * x - 2.0 * x * x * x)
    }

    #[test]
    fn a_pace_change_slows_the_motion_smoothly_to_rest_and_back() {
        let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
        let mut faults = StdVec::new();
        let mut r = |m| faults.push(m);
        ex.handle(&config(0), &mut r);
        // 0.09° a tick for 2000 ticks.
        ex.handle(&seg(1, 0, 2000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
        ex.handle(
            &Message::Pace(Pace {
                at: 500,
                ticks: 200,
                to: 0,
            }),
            &mut r,
        );
        let mut servo = servos::<1>();
        let mut pos = StdVec::new();
        let mut clock = StdVec::new();
        let mut flags = StdVec::new();
        for w in 0..3000u32 {
            if w == 1200 {
                // Resume from where it stands, at once.
                let at = ex.wall();
                ex.handle(
                    &Message::Pace(Pace {
                        at,
                        ticks: 200,
                        to: Pace::FULL,
                    }),
                    &mut r,
                );
            }
            ex.tick(&mut servo).unwrap();
            pos.push(f64::from(f32::from_bits(ex.outputs[0].pos.unwrap())));
            clock.push(f64::from(ex.now()) + f64::from(ex.frac) / 65536.0);
            flags.push(ex.status().flags);
        }
        assert!(faults.is_empty(), "{faults:?}");
        // The motion clock against the pace integrated in f64 (the MCU's
        // pace is rounded down to 1/65536 each tick): full speed to tick
        // 500, the change down over 200 ticks, still, the change up from
        // wall tick 1200.
        let mut model = 0.0f64;
        let mut pace = 1.0f64;
        let (mut down, mut up) = (0u32, 0u32);
        for w in 0..3000u32 {
            if w + 1 >= 500 && down < 200 {
                down += 1;
                pace = smooth_pace(1.0, 0.0, 200, down);
            }
            if w >= 1200 && up < 200 {
                up += 1;
                pace = smooth_pace(0.0, 1.0, 200, up);
            }
            model += pace;
            assert!(
                (clock[w as usize] - model).abs() < 1e-2,
                "wall {w}: {} vs {model}",
                clock[w as usize]
            );
        }
        // A smoothstep down loses half its length: rest at about 500 + 100.
        // (It starts as the wall clock reaches 500, the motion clock at
        // 499, and the discrete sum of the smoothstep is 99.5.)
        assert!((clock[1100] - 598.5).abs() < 0.01, "{}", clock[1100]);
        // Positions never go back, never faster than the plan, change
        // their speed by at most 1.5/200 of it a tick, stand still while
        // held, and reach the end.
        let step = 180.0 / 2000.0;
        let (mut worst_speed, mut worst_change) = (0.0f64, 0.0f64);
        // (A linear segment stops dead at its end: windows before it.)
        for w in pos.windows(3).filter(|w| w[2] < 90.0) {
            let (v0, v1) = (w[1] - w[0], w[2] - w[1]);
            assert!(v1 >= -1e-5, "{w:?}");
            worst_speed = worst_speed.max(v1);
            worst_change = worst_change.max((v1 - v0).abs());
        }
        assert!(worst_speed <= step * 1.0001 + 2e-5, "{worst_speed}");
        assert!(
            worst_change <= step * 1.5 / 200.0 * 1.01 + 3e-5,
            "{worst_change}"
        );
        assert!(pos[800..1200].iter().all(|&p| p == pos[800]));
        assert_eq!(pos[2999], 90.0);
        // Slowed from the change's start to the end of the resume.
        assert_eq!(flags[400] & Status::SLOWED, 0);
        assert_ne!(flags[900] & Status::SLOWED, 0);
        assert_eq!(flags[1500] & Status::SLOWED, 0);
        // The wall clock counted every tick.
        let mut clock_reply = None;
        ex.handle(&Message::GetClock, &mut |m| clock_reply = Some(m));
        assert_eq!(clock_reply, Some(Message::Clock(3000)));
    }

    #[test]
    fn a_bad_pace_is_refused_and_stop_runs_at_full_pace() {
        let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
        let mut got = StdVec::new();
        let mut r = |m| got.push(m);
        for bad in [
            Pace {
                at: 0,
                ticks: 0,
                to: 0,
            },
            Pace {
                at: 0,
                ticks: 10,
                to: Pace::FULL + 1,
            },
        ] {
            ex.handle(&Message::Pace(bad), &mut r);
        }
        assert_eq!(got.len(), 2);
        assert!(got.iter().all(|m| matches!(
            m,
            Message::Fault(Fault {
                code: FaultCode::BadMessage,
                ..
            })
        )));
        ex.handle(
            &Message::Pace(Pace {
                at: 0,
                ticks: 10,
                to: 0,
            }),
            &mut |_| {},
        );
        let _ = run(&mut ex, 20);
        assert_eq!(ex.pace(), 0);
        ex.handle(&Message::Stop(OnStop::Hold), &mut |_| {});
        assert_eq!(ex.pace(), Pace::FULL);
    }

    #[cfg(feature = "fixed")]
    #[test]
    fn the_fixed_engine_paces_the_same_way() {
        let mut ex = Executor::<FixedEngine, 8, 1>::new(500);
        let q = |x: f64| ((x * 65536.0).round() as i32) as u32;
        ex.handle(
            &Message::Configure(OutputConfig {
                output: 0,
                user_min: q(-90.0),
                user_max: q(90.0),
                out_min: 1000,
                out_max: 2000,
                offset: 0,
                home: q(0.0),
            }),
            &mut |_| {},
        );
        let targets = [Target {
            output: 0,
            from: q(-90.0),
            to: q(90.0),
        }]
        .into_iter()
        .collect();
        ex.handle(
            &Message::Segment(Segment {
                id: 1,
                start: 0,
                duration: 1000,
                shape: Shape::Linear,
                targets,
            }),
            &mut |_| {},
        );
        ex.handle(
            &Message::Pace(Pace {
                at: 300,
                ticks: 100,
                to: 0,
            }),
            &mut |_| {},
        );
        let mut servo = servos::<1>();
        let mut pos = StdVec::new();
        for w in 0..2000u32 {
            if w == 700 {
                let at = ex.wall();
                ex.handle(
                    &Message::Pace(Pace {
                        at,
                        ticks: 100,
                        to: Pace::FULL,
                    }),
                    &mut |_| {},
                );
            }
            ex.tick(&mut servo).unwrap();
            pos.push(f64::from(ex.outputs[0].pos.unwrap() as i32) / 65536.0);
        }
        let step = 180.0 / 1000.0;
        // (A linear segment stops dead at its end: windows before it.)
        for w in pos.windows(3).filter(|w| w[2] < 90.0) {
            let (v0, v1) = (w[1] - w[0], w[2] - w[1]);
            // I16F16 time steps a tick by 131 or 132 of its units at
            // 500 Hz, and a fraction of a tick rounds to a unit: steps
            // differ by up to 4 % of the plan's beside the pace's 1.5 %.
            assert!(v1 >= -1e-4 && v1 <= step * 1.02, "{w:?}");
            assert!((v1 - v0).abs() <= step * (1.5 / 100.0 + 0.04), "{w:?}");
        }
        assert!(pos[500..700].iter().all(|&p| p == pos[500]));
        assert_eq!(pos[1999], 90.0);
    }

    #[test]
    fn faults_are_reported_and_nothing_is_half_done() {
        let mut ex = Executor::<F32Engine, 2, 2>::new(1000);
        let mut got = StdVec::new();
        let mut r = |m| got.push(m);
        ex.handle(&config(0), &mut r);
        // Output 1 is not calibrated; 5 does not exist; zero duration.
        ex.handle(&seg(1, 10, 10, Shape::Sine, &[(1, 0.0, 1.0)]), &mut r);
        ex.handle(&seg(2, 10, 10, Shape::Sine, &[(5, 0.0, 1.0)]), &mut r);
        ex.handle(&seg(3, 10, 0, Shape::Sine, &[(0, 0.0, 1.0)]), &mut r);
        // Bad shape parameters (k1 > k2).
        let pw = Shape::PiecewiseSine {
            k1: f(0.8),
            k2: f(0.2),
        };
        ex.handle(&seg(4, 10, 10, pw, &[(0, 0.0, 1.0)]), &mut r);
        // Two good ones fill the queue; the third is refused; an
        // overlapping one too.
        ex.handle(&seg(5, 10, 10, Shape::Sine, &[(0, 0.0, 1.0)]), &mut r);
        ex.handle(&seg(6, 15, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
        ex.handle(&seg(7, 20, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
        ex.handle(&seg(8, 30, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
        let codes: StdVec<(FaultCode, u16)> = got
            .iter()
            .map(|m| match m {
                Message::Fault(f) => (f.code, f.segment),
                other => panic!("{other:?}"),
            })
            .collect();
        use FaultCode::*;
        assert_eq!(
            codes,
            [
                (BadSegment, 1),
                (BadSegment, 2),
                (BadSegment, 3),
                (BadSegment, 4),
                (BadSegment, 6),
                (QueueFull, 8)
            ]
        );
        // A late segment runs on its own schedule, reported.
        let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
        let mut got = StdVec::new();
        let mut r = |m| got.push(m);
        ex.handle(&config(0), &mut r);
        run(&mut ex, 50);
        ex.handle(&seg(9, 40, 100, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
        assert_eq!(
            got,
            [Message::Fault(Fault {
                code: LateSegment,
                segment: 9,
                detail: 10
            })]
        );
        let d = run(&mut ex, 1);
        assert_eq!(d[0], [duty(-90.0 + 18.0)]);
    }

    #[test]
    fn stop_holds_switches_off_or_goes_home() {
        for (action, want) in [
            (OnStop::Hold, [duty(45.0)]),
            (OnStop::Off, [0]),
            (OnStop::Home, [duty(0.0)]),
        ] {
            let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
            let mut r = |_| {};
            ex.handle(&config(0), &mut r);
            ex.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
            // Ticks 0 to 750: the last at 45°.
            run(&mut ex, 751);
            ex.handle(&Message::Stop(action), &mut r);
            let d = run(&mut ex, 1500);
            assert_eq!(*d.last().unwrap(), want, "{action:?}");
            // Home is a smooth move: no step over 5 µs a tick.
            assert!(
                d.windows(2)
                    .all(|w| w[0][0].abs_diff(w[1][0]) <= 5 || want == [0]),
                "{action:?}"
            );
            assert_ne!(ex.status().flags & Status::STOPPED, 0);
        }
    }

    /// Encodes `msgs` as block `seq`.
    fn block(seq: u8, msgs: &[Message]) -> StdVec<u8> {
        let mut p = [0u8; link::MAX_PAYLOAD];
        let n = link::encode_messages(msgs, &mut p).unwrap();
        let mut out = [0u8; link::MAX_BLOCK];
        let len = link::encode_block(seq, &p[..n], &mut out).unwrap();
        out[..len].to_vec()
    }

    /// What the endpoint sends back for `bytes`: each block's sequence
    /// field and messages.
    fn exchange(
        ep: &mut Endpoint,
        ex: &mut Executor<F32Engine, 8, 1>,
        bytes: &[u8],
    ) -> StdVec<(u8, StdVec<Message>)> {
        let mut sent = StdVec::new();
        for &b in bytes {
            ep.receive(b, ex, &mut |blk: &[u8]| sent.extend_from_slice(blk));
        }
        let mut d = BlockDecoder::new();
        let mut out = StdVec::new();
        d.feed(&sent, |r| {
            let b = r.unwrap();
            out.push((
                b.seq,
                link::messages(&b.payload).map(Result::unwrap).collect(),
            ));
        });
        out
    }

    #[test]
    fn the_endpoint_acks_in_order_and_naks_the_rest() {
        let mut ep = Endpoint::new();
        let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
        // Block 0 answered and acked with 1.
        let got = exchange(&mut ep, &mut ex, &block(0, &[Message::GetClock]));
        assert_eq!(got, [(1, std::vec![Message::Clock(0)])]);
        // Block 0 again (a retransmit whose ack was lost): not carried out
        // twice, acked with 1.
        let got = exchange(&mut ep, &mut ex, &block(0, &[config(0)]));
        assert_eq!(got, [(1, std::vec![])]);
        // Block 2 before 1: a nak (1 again), nothing done.
        let got = exchange(&mut ep, &mut ex, &block(2, &[Message::GetClock]));
        assert_eq!(got, [(1, std::vec![])]);
        // Damage: one nak; then block 1 is carried out.
        let mut bad = block(1, &[Message::GetClock]);
        bad[2] ^= 0xFF;
        let got = exchange(&mut ep, &mut ex, &bad);
        assert_eq!(got, [(1, std::vec![])]);
        let got = exchange(&mut ep, &mut ex, &block(1, &[Message::Identify]));
        assert_eq!(got, [(2, std::vec![Message::Identity(ex.identity())])]);
        // Sequence numbers wrap at 16.
        for seq in 2..20u8 {
            let got = exchange(&mut ep, &mut ex, &block(seq & 15, &[Message::GetClock]));
            assert_eq!(got, [((seq + 1) & 15, std::vec![Message::Clock(0)])]);
        }
    }

    #[cfg(feature = "fixed")]
    #[test]
    fn the_fixed_engine_sets_the_duties_of_the_f32_one_within_a_microsecond() {
        let q = |x: f32| crate::fixed::I16F16::from_num(x).to_bits() as u32;
        let msgs = |w: &dyn Fn(f32) -> u32| {
            let cfg = Message::Configure(OutputConfig {
                output: 0,
                user_min: w(-90.0),
                user_max: w(90.0),
                out_min: 1000,
                out_max: 2000,
                offset: 5,
                home: w(0.0),
            });
            let targets = [Target {
                output: 0,
                from: w(-30.0),
                to: w(60.0),
            }]
            .into_iter()
            .collect();
            let s = Segment {
                id: 1,
                start: 5,
                duration: 777,
                shape: Shape::SineAccel {
                    t1: w(0.25),
                    t2: w(0.75),
                },
                targets,
            };
            [cfg, Message::Segment(s)]
        };
        let mut a = Executor::<F32Engine, 4, 1>::new(500);
        let mut b = Executor::<FixedEngine, 4, 1>::new(500);
        let mut r = |_| {};
        for m in msgs(&|x| x.to_bits()) {
            a.handle(&m, &mut r);
        }
        for m in msgs(&q) {
            b.handle(&m, &mut r);
        }
        let (mut sa, mut sb) = (servos::<1>(), servos::<1>());
        for k in 0..900 {
            let (x, y) = (a.tick(&mut sa).unwrap(), b.tick(&mut sb).unwrap());
            assert!(x[0].abs_diff(y[0]) <= 1, "tick {k}: {x:?} {y:?}");
        }
        assert_eq!(a.status().duties, b.status().duties);
    }
}
