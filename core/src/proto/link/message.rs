//! The link's messages: every [`Message`], its fields and their
//! little-endian encoding in a block's payload.

use super::block::MAX_PAYLOAD;
use crate::proto::{CodecError, Writer};
use heapless::Vec;

/// The protocol version an [`Identity`] reports.
pub const VERSION: u8 = 5;
/// The most outputs one segment moves.
pub const MAX_OUTPUTS: usize = 8;

/// The MCU's numeric type: what a 32-bit position word means.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numeric {
    /// `f32` bits (a Cortex-M4F).
    F32,
    /// `I16F16` bits (a Cortex-M0, the `fixed` path).
    I16F16,
}

impl Numeric {
    fn code(self) -> u8 {
        match self {
            Numeric::F32 => 0,
            Numeric::I16F16 => 1,
        }
    }

    fn from_code(c: u8) -> Result<Self, CodecError> {
        match c {
            0 => Ok(Numeric::F32),
            1 => Ok(Numeric::I16F16),
            _ => Err(CodecError::Malformed),
        }
    }
}

/// A number as the link carries it: 32 bits in the MCU's numeric type
/// ([`Numeric`]), `f32` bits or `I16F16` bits. Positions, limits and shape
/// parameters are words; what one means depends on the MCU, so a word is
/// made from a number of its type ([`Word::of_f32`], [`Word::of_fixed`],
/// [`Numeric::word`]) and read as one ([`Word::to_f32`],
/// [`Word::to_fixed`], [`Numeric::value`]); a plain integer does not pass
/// for one, and bits off the line are `Word(bits)` ([`Word::from_bits`]).
///
/// ```
/// use servoease::proto::link::{Numeric, Word};
/// assert_eq!(Word::of_f32(1.5).to_f32(), 1.5);
/// assert_eq!(Numeric::F32.word(1.5f64), Ok(Word::of_f32(1.5)));
/// assert_eq!(Numeric::I16F16.word(1.5f64)?.bits(), 3 << 15);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
#[repr(transparent)]
pub struct Word(pub u32);

impl Word {
    /// Zero in either type (`0.0f32` and `I16F16` 0 are both all zero
    /// bits).
    pub const ZERO: Word = Word(0);

    /// The word of these bits, as they came off the line.
    pub const fn from_bits(bits: u32) -> Self {
        Word(bits)
    }

    /// Its bits, as they go on the line.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// An `f32` MCU's word for `x`.
    pub const fn of_f32(x: f32) -> Self {
        Word(x.to_bits())
    }

    /// The `f32` an `f32` MCU reads from it.
    pub const fn to_f32(self) -> f32 {
        f32::from_bits(self.0)
    }

    /// A fixed-point MCU's word for `x`.
    #[cfg(feature = "fixed")]
    pub const fn of_fixed(x: crate::fixed::I16F16) -> Self {
        Word(x.to_bits() as u32)
    }

    /// The `I16F16` a fixed-point MCU reads from it.
    #[cfg(feature = "fixed")]
    pub const fn to_fixed(self) -> crate::fixed::I16F16 {
        crate::fixed::I16F16::from_bits(self.0 as i32)
    }

    /// Its bits as a fixed-point MCU reads them: raw `I16F16`.
    pub const fn raw(self) -> i32 {
        self.0 as i32
    }
}

/// What the MCU says of itself.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    /// [`VERSION`] of the MCU's protocol.
    pub version: u8,
    /// Capability bits ([`Identity::CAN_HOME`], …).
    pub capabilities: u8,
    /// Servo ticks per second: the unit of every time on the link.
    pub tick_hz: u32,
    /// Segments the MCU's queue holds.
    pub queue: u16,
    /// Outputs it drives.
    pub outputs: u8,
    /// What its position words mean.
    pub numeric: Numeric,
}

impl Identity {
    /// The MCU can move to a configured home position on stop.
    pub const CAN_HOME: u8 = 1;
    /// The MCU can switch its outputs off on stop.
    pub const CAN_OFF: u8 = 2;
    /// The MCU runs the online tracker ([`Message::Track`]).
    pub const CAN_TRACK: u8 = 4;
}

/// One output's calibration: user units to a pulse in µs, and its home.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputConfig {
    /// The output's index.
    pub output: u8,
    /// The user range's low end, in the MCU's numeric type.
    pub user_min: Word,
    /// The user range's high end.
    pub user_max: Word,
    /// The pulse at `user_min`, µs (`out_min > out_max` reverses).
    pub out_min: u16,
    /// The pulse at `user_max`, µs.
    pub out_max: u16,
    /// Added to the pulse, µs.
    pub offset: i16,
    /// Where "home" is, in user units (numeric type). An output not yet
    /// driven is driven there from the `Configure` on (one already driven
    /// stays where it is); `Stop` with [`OnStop::Home`] returns there.
    pub home: Word,
    /// The axis's top speed, user units per second, in the numeric type
    /// (0: none given). With the acceleration and jerk below, it sets how
    /// long the MCU's own changes of pace take (an underrun, the host's
    /// loss: see [`crate::onboard`]).
    pub max_velocity: Word,
    /// Its top acceleration, user units/s² (0: none given).
    pub max_acceleration: Word,
    /// Its top jerk, user units/s³ (0: none given).
    pub max_jerk: Word,
}

/// What the MCU does when the host goes quiet ([`Message::Guard`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Guard {
    /// If no block arrives for this long while motion is queued, ms (0:
    /// never), the MCU slows its motion to rest within the axes' limits and
    /// then does `safe`, as Klipper's `max_duration` shuts a pin down.
    pub deadline_ms: u16,
    /// What it does then.
    pub safe: OnStop,
}

impl Guard {
    /// The deadline `servoease stream` sets unless told otherwise.
    pub const DEFAULT_MS: u16 = 500;
}

/// How one output of a segment moves from `from` to `to`. The
/// parameters are words in the MCU's numeric type ([`Numeric`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Holding at `to` (a dwell: `from` is not used).
    Dwell,
    /// [`crate::Linear`].
    Linear,
    /// [`crate::Sine`].
    Sine,
    /// [`crate::Cubic`].
    Cubic,
    /// [`crate::PiecewiseSine`].
    PiecewiseSine {
        /// End of the ease-in.
        k1: Word,
        /// Start of the ease-out.
        k2: Word,
    },
    /// [`crate::ConstAccel`]: also a time-optimal trapezoid's shape.
    ConstAccel {
        /// End of the speed-up.
        t1: Word,
        /// Start of the slow-down.
        t2: Word,
    },
    /// [`crate::SineAccel`]: a time-optimal move's shape with half-sine
    /// acceleration.
    SineAccel {
        /// End of the speed-up.
        t1: Word,
        /// Start of the slow-down.
        t2: Word,
    },
    /// [`crate::SCurveEase`]: a jerk-limited move's seven phases.
    SCurve {
        /// Each jerk ramp, a fraction of the segment.
        ramp: Word,
        /// Each acceleration hold, a fraction of the segment.
        hold: Word,
    },
    /// A cubic Hermite piece: the output leaves `from` at velocity
    /// `start / T` and reaches `to` at `end / T` (`T` the segment's
    /// duration; `start` and `end` in position units, the velocities
    /// times the duration). A path cut into such pieces, each starting at
    /// the velocity its neighbour ends with, moves without a corner.
    Hermite {
        /// Velocity at `from` times the duration.
        start: Word,
        /// Velocity at `to` times the duration.
        end: Word,
    },
}

impl Shape {
    fn code_and_params(self) -> (u8, Option<(Word, Word)>) {
        match self {
            Shape::Dwell => (0, None),
            Shape::Linear => (1, None),
            Shape::Sine => (2, None),
            Shape::Cubic => (3, None),
            Shape::PiecewiseSine { k1, k2 } => (4, Some((k1, k2))),
            Shape::ConstAccel { t1, t2 } => (5, Some((t1, t2))),
            Shape::SineAccel { t1, t2 } => (6, Some((t1, t2))),
            Shape::SCurve { ramp, hold } => (7, Some((ramp, hold))),
            Shape::Hermite { start, end } => (8, Some((start, end))),
        }
    }

    /// Whether the code's shape has parameters.
    fn has_params(code: u8) -> bool {
        (4..=8).contains(&code)
    }

    fn from_parts(code: u8, (a, b): (Word, Word)) -> Result<Self, CodecError> {
        Ok(match code {
            0 => Shape::Dwell,
            1 => Shape::Linear,
            2 => Shape::Sine,
            3 => Shape::Cubic,
            4 => Shape::PiecewiseSine { k1: a, k2: b },
            5 => Shape::ConstAccel { t1: a, t2: b },
            6 => Shape::SineAccel { t1: a, t2: b },
            7 => Shape::SCurve { ramp: a, hold: b },
            8 => Shape::Hermite { start: a, end: b },
            _ => return Err(CodecError::Malformed),
        })
    }

    /// The bytes one target of this shape takes in a segment.
    pub const fn target_len(&self) -> usize {
        match self {
            Shape::Dwell | Shape::Linear | Shape::Sine | Shape::Cubic => TARGET_LEN,
            _ => TARGET_LEN + 8,
        }
    }
}

/// One output of a segment, along its own shape.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// The output's index.
    pub output: u8,
    /// How it moves.
    pub shape: Shape,
    /// Where it starts, user units in the numeric type.
    pub from: Word,
    /// Where it ends.
    pub to: Word,
}

/// The bytes of a segment message before its targets: the id byte, `id`,
/// `start`, `duration` and the count.
pub const SEGMENT_HEAD: usize = 12;
/// The bytes of a target without shape parameters (`output`, the shape's
/// code, `from`, `to`); a shape with parameters adds 8.
pub const TARGET_LEN: usize = 10;

/// Work for the MCU's queue: outputs moving, each along its own shape,
/// from `start` (MCU ticks) for `duration` ticks.
///
/// A segment whose targets do not fit one block goes as parts
/// ([`Segment::parts`]): the same `id`, `start` and `duration`, `more`
/// set on all but the last, `continued` on all but the first. The MCU
/// queues it when the last part comes, as one segment; a part out of turn
/// is refused, and so is the segment it interrupted
/// ([`FaultCode::BadSegment`]): nothing of either runs.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Segment {
    /// The host's number for it, reported back in status and faults.
    pub id: u16,
    /// MCU tick at which it starts.
    pub start: u32,
    /// Ticks it lasts (at least 1).
    pub duration: u32,
    /// What moves, and how.
    pub targets: Vec<Target, MAX_OUTPUTS>,
    /// More targets of this segment follow in the next part.
    pub more: bool,
    /// This part continues the one before.
    pub continued: bool,
}

impl Segment {
    /// A segment of whole outputs moving along one shape, in one part.
    ///
    /// ```
    /// use servoease::proto::link::{Segment, Shape};
    /// use servoease::proto::link::Word;
    /// let w = Word::of_f32;
    /// let s = Segment::uniform(1, 100, 500, Shape::Sine, &[(0, w(0.0), w(90.0)), (1, w(0.0), w(45.0))]);
    /// assert_eq!(s.targets.len(), 2);
    /// assert!(s.targets.iter().all(|t| t.shape == Shape::Sine));
    /// ```
    ///
    /// Targets past [`MAX_OUTPUTS`] are left out.
    pub fn uniform(
        id: u16,
        start: u32,
        duration: u32,
        shape: Shape,
        targets: &[(u8, Word, Word)],
    ) -> Self {
        Segment {
            id,
            start,
            duration,
            targets: targets
                .iter()
                .take(MAX_OUTPUTS)
                .map(|&(output, from, to)| Target {
                    output,
                    shape,
                    from,
                    to,
                })
                .collect(),
            more: false,
            continued: false,
        }
    }

    /// The encoded length of this segment's message.
    pub fn encoded_len(&self) -> usize {
        SEGMENT_HEAD
            + self
                .targets
                .iter()
                .map(|t| t.shape.target_len())
                .sum::<usize>()
    }

    /// This segment as parts that each fit a block's payload with `room`
    /// bytes of it taken by other messages (0 for a block of its own):
    /// itself if it fits, else its targets in order, as many a part as
    /// fit, `more` set on all but the last. Every part fits when `room`
    /// leaves [`SEGMENT_HEAD`] and one target with parameters.
    ///
    /// ```
    /// use servoease::proto::link::{MAX_PAYLOAD, Segment, Shape, Target};
    /// use servoease::proto::link::Word;
    /// let (ramp, hold) = (Word::of_f32(0.1), Word::of_f32(0.2));
    /// let t = |o| Target { output: o, shape: Shape::SCurve { ramp, hold }, from: Word::ZERO, to: Word::of_f32(9.0) };
    /// let targets = (0..8).map(t).collect();
    /// let s = Segment { id: 7, start: 0, duration: 10, targets, more: false, continued: false };
    /// assert!(s.encoded_len() > MAX_PAYLOAD);
    /// let parts: Vec<_> = s.parts(0).collect();
    /// assert_eq!(parts.len(), 2);
    /// assert!(parts[0].more && !parts[1].more);
    /// assert!(!parts[0].continued && parts[1].continued);
    /// assert!(parts.iter().all(|p| p.encoded_len() <= MAX_PAYLOAD && p.id == 7));
    /// assert_eq!(parts.iter().map(|p| p.targets.len()).sum::<usize>(), 8);
    /// ```
    pub fn parts(&self, room: usize) -> impl Iterator<Item = Segment> + '_ {
        let limit = MAX_PAYLOAD.saturating_sub(room);
        let mut rest = self.targets.as_slice();
        let mut continued = self.continued;
        core::iter::from_fn(move || {
            if rest.is_empty() {
                return None;
            }
            let mut len = SEGMENT_HEAD;
            let mut n = 0;
            for t in rest {
                if n > 0 && len + t.shape.target_len() > limit {
                    break;
                }
                len += t.shape.target_len();
                n += 1;
            }
            let (now, later) = rest.split_at(n);
            rest = later;
            let part = Segment {
                id: self.id,
                start: self.start,
                duration: self.duration,
                targets: now.iter().copied().collect(),
                more: !later.is_empty() || self.more,
                continued,
            };
            continued = true;
            Some(part)
        })
    }
}

/// One output's target for the MCU's tracker.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackTarget {
    /// The output's index.
    pub output: u8,
    /// Where it goes, user units in the numeric type.
    pub position: Word,
    /// The velocity to pass it with, units/s in the numeric type (0:
    /// arrive at rest).
    pub velocity: Word,
}

/// A target for the MCU's online tracker ([`crate::track::Tracker`]),
/// taking effect at wall-clock tick `at` ([`Message::Clock`]; at once,
/// with a [`FaultCode::LateSegment`] fault naming `id`, if that has
/// passed): from that tick the MCU moves every output it names, the
/// fastest way its limits (its [`OutputConfig`]) allow, towards it, and
/// keeps the others' targets. No targets: come to rest where the motion
/// can stop (a feed hold). The first one starts tracking: the outputs
/// move on from where they are, every tick, with no segment queued and
/// no host clock in the loop; `Stop` ends it.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Track {
    /// The host's number for it (never 0), as [`Status::active`] and
    /// faults report it.
    pub id: u16,
    /// Wall-clock tick at which it takes effect.
    pub at: u32,
    /// The outputs' targets.
    pub targets: Vec<TrackTarget, MAX_OUTPUTS>,
}

/// What the MCU does on [`Message::Stop`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnStop {
    /// Hold every output where it is.
    Hold,
    /// Switch the outputs off (duty 0).
    Off,
    /// Move every output to its home, smoothly.
    Home,
}

impl OnStop {
    fn code(self) -> u8 {
        match self {
            OnStop::Hold => 0,
            OnStop::Off => 1,
            OnStop::Home => 2,
        }
    }

    fn from_code(c: u8) -> Result<Self, CodecError> {
        match c {
            0 => Ok(OnStop::Hold),
            1 => Ok(OnStop::Off),
            2 => Ok(OnStop::Home),
            _ => Err(CodecError::Malformed),
        }
    }
}

/// The MCU's state, sent when asked and at its own rate while it runs.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    /// The motion clock, ticks: the time segments are scheduled in.
    pub ticks: u32,
    /// The segment being executed (`u16::MAX`: none).
    pub active: u16,
    /// Segments queued, the active one included.
    pub depth: u8,
    /// Bits: [`Status::HELD`], [`Status::STOPPED`], [`Status::SLOWED`],
    /// [`Status::STARVED`], [`Status::LOST`].
    pub flags: u8,
    /// Ticks executed since the first segment began: the host recomputes
    /// this and `fold` from its plan.
    pub executed: u32,
    /// Every output's duty over those ticks, folded by [`fold_tick`].
    pub fold: u32,
    /// Each output's last duty.
    pub duties: Vec<u16, MAX_OUTPUTS>,
    /// The last message the MCU took late, if any: repeated in every
    /// status, so that the host learns when it was taken even where the
    /// [`FaultCode::LateSegment`] fault saying so was lost on the line.
    pub late: Option<LateTake>,
    /// The one taken late before it, repeated too: two faults lost in a
    /// row (a burst after a stall) can still be followed.
    pub before: Option<LateTake>,
}

/// A message taken late ([`FaultCode::LateSegment`]), as [`Status::late`]
/// repeats it.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LateTake {
    /// How many messages the MCU has taken late so far (wrapping).
    pub count: u16,
    /// The segment's id; 0 for a change of pace.
    pub segment: u16,
    /// The MCU's wall-clock tick when it took it.
    pub wall: u32,
}

impl Status {
    /// Held by [`Message::Hold`].
    pub const HELD: u8 = 1;
    /// Stopped by [`Message::Stop`].
    pub const STOPPED: u8 = 2;
    /// The motion clock runs below full pace ([`Message::Pace`], or an
    /// underrun's or a lost host's own slowing).
    pub const SLOWED: u8 = 4;
    /// Slowing to rest, or at rest, for want of segments: the queued
    /// motion ends moving and nothing has come to follow it (an underrun).
    pub const STARVED: u8 = 8;
    /// The host went quiet past the [`Guard`]'s deadline: the MCU slows to
    /// rest and then takes the safe state.
    pub const LOST: u8 = 16;
    /// Tracking targets ([`Message::Track`]).
    pub const TRACKING: u8 = 32;
    /// Tracking, and every output at rest at its target.
    pub const SETTLED: u8 = 64;
    /// No segment has been active: at rest before the first.
    pub const IDLE: u16 = u16::MAX;
}

/// A change of the motion clock's pace: at wall-clock tick `at`
/// ([`Message::Clock`]; at once, with a [`FaultCode::LateSegment`] fault,
/// if that has passed), the pace goes from what it is to `to` (1/65536ths
/// of full speed,
/// at most 65536) over `ticks` ticks along a smoothstep, `3x² − 2x³`, so
/// that it changes without a jump in its rate. At pace `r` the motion
/// clock advances `r/65536` of a tick each tick; 0 holds the motion (a
/// feed hold), 65536 runs it as planned.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pace {
    /// Wall-clock tick at which the change begins.
    pub at: u32,
    /// Ticks it takes (at least 1, at most 65535).
    pub ticks: u16,
    /// The pace reached, in 1/65536ths (65536: full speed).
    pub to: u32,
}

impl Pace {
    /// Full speed.
    pub const FULL: u32 = 1 << 16;
}

/// `fold` after one tick's duties: the telemetry's check of every tick.
pub fn fold_tick(fold: u32, duties: &[u16]) -> u32 {
    duties
        .iter()
        .fold(fold, |f, &d| f.rotate_left(5) ^ u32::from(d))
}

/// What went wrong on the MCU.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultCode {
    /// The queue was full: the segment was dropped.
    QueueFull,
    /// The segment cannot be executed (range, shape, outputs): dropped.
    BadSegment,
    /// The segment (or, with `segment` 0, the [`Pace`]) arrived after its
    /// start, or while the MCU slowed for want of it ([`Status::STARVED`]):
    /// a segment runs whole from its start, the motion clock shifted back
    /// to it (nothing is skipped), and ends an underrun's slowing; a change
    /// of pace starts at once. `detail` is the MCU's wall-clock tick
    /// ([`Message::Clock`]) when it took the message, which is all the host
    /// needs to follow the MCU exactly: how late that was, on either clock,
    /// follows from it.
    LateSegment,
    /// A message could not be decoded.
    BadMessage,
    /// A target the MCU cannot track ([`Message::Track`]): it has no
    /// tracker, segments are queued, or an output it names is not
    /// configured with a `max_velocity` and `max_acceleration`. `detail`:
    /// the output (255: none in particular).
    BadTarget,
}

/// A fault the MCU reports.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    /// What happened.
    pub code: FaultCode,
    /// The segment concerned (0 if none).
    pub segment: u16,
    /// A number that says more: ticks late, the queue's capacity.
    pub detail: u32,
}

/// Every message of the link.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Message {
    /// Host: who are you? Answered by [`Message::Identity`].
    Identify,
    /// Host: what time is it? Answered by [`Message::Clock`].
    GetClock,
    /// Host: calibrate an output, and drive it home if it is not driven
    /// yet ([`OutputConfig::home`]).
    Configure(OutputConfig),
    /// Host: queue a segment.
    Segment(Segment),
    /// Host: stop executing, holding every output, until resumed.
    Hold,
    /// Host: continue after a hold, every queued time shifted by its
    /// length.
    Resume,
    /// Host: drop the queue and do the action.
    Stop(OnStop),
    /// Host: report now. Answered by [`Message::Status`].
    GetStatus,
    /// Host: change the pace of the motion clock smoothly ([`Pace`]), for a
    /// feed hold that slows down instead of freezing.
    Pace(Pace),
    /// Host: what to do if it goes quiet ([`Guard`]).
    Guard(Guard),
    /// Host: a target for the MCU's tracker ([`Track`]).
    Track(Track),
    /// Host: how often the MCU sends its [`Message::Status`] by itself,
    /// in ms (0: only when asked; [`Message::Report`]'s default is 20, 50 a
    /// second). The status traffic is `24 + 2·O` bytes a status (`O`
    /// outputs; 8 more for each of the up to two late takes it repeats).
    Report(u16),
    /// MCU: itself.
    Identity(Identity),
    /// MCU: its time, ticks: every tick counted, held or slowed or not
    /// (the motion clock, which holds and paces slow, is in
    /// [`Status::ticks`]).
    Clock(u32),
    /// MCU: its state.
    Status(Status),
    /// MCU: a fault.
    Fault(Fault),
}

/// The count byte's bits for a segment part with more to come, and for
/// one that continues the part before.
const MORE: u8 = 0x80;
const CONTINUED: u8 = 0x40;

/// Reads little-endian fields.
struct Reader<'a> {
    buf: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take<const K: usize>(&mut self) -> Result<[u8; K], CodecError> {
        let (head, rest) = self.buf.split_at_checked(K).ok_or(CodecError::Malformed)?;
        self.buf = rest;
        let mut out = [0u8; K];
        out.copy_from_slice(head);
        Ok(out)
    }
    fn u8(&mut self) -> Result<u8, CodecError> {
        self.take::<1>().map(|[b]| b)
    }
    fn u16(&mut self) -> Result<u16, CodecError> {
        self.take().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Result<u32, CodecError> {
        self.take().map(u32::from_le_bytes)
    }
    fn word(&mut self) -> Result<Word, CodecError> {
        self.u32().map(Word)
    }
}

fn put_message(w: &mut Writer<'_>, m: &Message) -> Result<(), CodecError> {
    let u16s = |w: &mut Writer<'_>, x: u16| w.bytes(&x.to_le_bytes());
    let u32s = |w: &mut Writer<'_>, x: u32| w.bytes(&x.to_le_bytes());
    let words = |w: &mut Writer<'_>, x: Word| w.bytes(&x.bits().to_le_bytes());
    match m {
        Message::Identify => w.byte(0x01),
        Message::GetClock => w.byte(0x02),
        Message::Configure(c) => {
            w.byte(0x03)?;
            w.byte(c.output)?;
            words(w, c.user_min)?;
            words(w, c.user_max)?;
            u16s(w, c.out_min)?;
            u16s(w, c.out_max)?;
            w.bytes(&c.offset.to_le_bytes())?;
            words(w, c.home)?;
            words(w, c.max_velocity)?;
            words(w, c.max_acceleration)?;
            words(w, c.max_jerk)
        }
        Message::Segment(s) => {
            w.byte(0x04)?;
            u16s(w, s.id)?;
            u32s(w, s.start)?;
            u32s(w, s.duration)?;
            // The count, and bits for a part with more to come and one
            // that continues another.
            let bits = if s.more { MORE } else { 0 } | if s.continued { CONTINUED } else { 0 };
            w.byte(s.targets.len() as u8 | bits)?;
            for t in &s.targets {
                let (code, params) = t.shape.code_and_params();
                w.byte(t.output)?;
                w.byte(code)?;
                words(w, t.from)?;
                words(w, t.to)?;
                if let Some((a, b)) = params {
                    words(w, a)?;
                    words(w, b)?;
                }
            }
            Ok(())
        }
        Message::Hold => w.byte(0x05),
        Message::Resume => w.byte(0x06),
        Message::Stop(a) => {
            w.byte(0x07)?;
            w.byte(a.code())
        }
        Message::GetStatus => w.byte(0x08),
        Message::Pace(p) => {
            w.byte(0x09)?;
            u32s(w, p.at)?;
            u16s(w, p.ticks)?;
            u32s(w, p.to)
        }
        Message::Guard(g) => {
            w.byte(0x0A)?;
            u16s(w, g.deadline_ms)?;
            w.byte(g.safe.code())
        }
        Message::Report(ms) => {
            w.byte(0x0C)?;
            u16s(w, *ms)
        }
        Message::Track(t) => {
            w.byte(0x0B)?;
            u16s(w, t.id)?;
            u32s(w, t.at)?;
            w.byte(t.targets.len() as u8)?;
            for x in &t.targets {
                w.byte(x.output)?;
                words(w, x.position)?;
                words(w, x.velocity)?;
            }
            Ok(())
        }
        Message::Identity(i) => {
            w.byte(0x81)?;
            w.byte(i.version)?;
            w.byte(i.capabilities)?;
            u32s(w, i.tick_hz)?;
            u16s(w, i.queue)?;
            w.byte(i.outputs)?;
            w.byte(i.numeric.code())
        }
        Message::Clock(t) => {
            w.byte(0x82)?;
            u32s(w, *t)
        }
        Message::Status(s) => {
            w.byte(0x83)?;
            u32s(w, s.ticks)?;
            u16s(w, s.active)?;
            w.byte(s.depth)?;
            w.byte(s.flags)?;
            u32s(w, s.executed)?;
            u32s(w, s.fold)?;
            w.byte(s.duties.len() as u8)?;
            for &d in &s.duties {
                u16s(w, d)?;
            }
            // 0: none, 1: the last, 2: the one before and the last.
            let takes = match (s.before, s.late) {
                (Some(b), Some(l)) => [Some(b), Some(l)],
                (_, l) => [None, l],
            };
            w.byte(takes.iter().flatten().count() as u8)?;
            for l in takes.iter().flatten() {
                u16s(w, l.count)?;
                u16s(w, l.segment)?;
                u32s(w, l.wall)?;
            }
            Ok(())
        }
        Message::Fault(f) => {
            w.byte(0x84)?;
            w.byte(match f.code {
                FaultCode::QueueFull => 1,
                FaultCode::BadSegment => 2,
                FaultCode::LateSegment => 3,
                FaultCode::BadMessage => 4,
                FaultCode::BadTarget => 5,
            })?;
            u16s(w, f.segment)?;
            u32s(w, f.detail)
        }
    }
}

fn read_message(r: &mut Reader<'_>) -> Result<Message, CodecError> {
    Ok(match r.u8()? {
        0x01 => Message::Identify,
        0x02 => Message::GetClock,
        0x03 => Message::Configure(OutputConfig {
            output: r.u8()?,
            user_min: r.word()?,
            user_max: r.word()?,
            out_min: r.u16()?,
            out_max: r.u16()?,
            offset: i16::from_le_bytes(r.take()?),
            home: r.word()?,
            max_velocity: r.word()?,
            max_acceleration: r.word()?,
            max_jerk: r.word()?,
        }),
        0x04 => {
            let (id, start, duration) = (r.u16()?, r.u32()?, r.u32()?);
            let count = r.u8()?;
            let n = count & !(MORE | CONTINUED);
            if usize::from(n) > MAX_OUTPUTS {
                return Err(CodecError::OutOfRange);
            }
            let mut targets = Vec::new();
            for _ in 0..n {
                let (output, code) = (r.u8()?, r.u8()?);
                let (from, to) = (r.word()?, r.word()?);
                let params = if Shape::has_params(code) {
                    (r.word()?, r.word()?)
                } else {
                    (Word::ZERO, Word::ZERO)
                };
                let t = Target {
                    output,
                    shape: Shape::from_parts(code, params)?,
                    from,
                    to,
                };
                targets.push(t).map_err(|_| CodecError::OutOfRange)?;
            }
            Message::Segment(Segment {
                id,
                start,
                duration,
                targets,
                more: count & MORE != 0,
                continued: count & CONTINUED != 0,
            })
        }
        0x05 => Message::Hold,
        0x06 => Message::Resume,
        0x07 => Message::Stop(OnStop::from_code(r.u8()?)?),
        0x08 => Message::GetStatus,
        0x09 => Message::Pace(Pace {
            at: r.u32()?,
            ticks: r.u16()?,
            to: r.u32()?,
        }),
        0x0A => Message::Guard(Guard {
            deadline_ms: r.u16()?,
            safe: OnStop::from_code(r.u8()?)?,
        }),
        0x0C => Message::Report(r.u16()?),
        0x0B => {
            let (id, at, n) = (r.u16()?, r.u32()?, r.u8()?);
            if usize::from(n) > MAX_OUTPUTS {
                return Err(CodecError::OutOfRange);
            }
            let mut targets = Vec::new();
            for _ in 0..n {
                let x = TrackTarget {
                    output: r.u8()?,
                    position: r.word()?,
                    velocity: r.word()?,
                };
                targets.push(x).map_err(|_| CodecError::OutOfRange)?;
            }
            Message::Track(Track { id, at, targets })
        }
        0x81 => Message::Identity(Identity {
            version: r.u8()?,
            capabilities: r.u8()?,
            tick_hz: r.u32()?,
            queue: r.u16()?,
            outputs: r.u8()?,
            numeric: Numeric::from_code(r.u8()?)?,
        }),
        0x82 => Message::Clock(r.u32()?),
        0x83 => {
            let (ticks, active, depth, flags) = (r.u32()?, r.u16()?, r.u8()?, r.u8()?);
            let (executed, fold) = (r.u32()?, r.u32()?);
            let n = r.u8()?;
            if usize::from(n) > MAX_OUTPUTS {
                return Err(CodecError::OutOfRange);
            }
            let mut duties = Vec::new();
            for _ in 0..n {
                duties.push(r.u16()?).map_err(|_| CodecError::OutOfRange)?;
            }
            let n = r.u8()?;
            if n > 2 {
                return Err(CodecError::OutOfRange);
            }
            let mut takes = [None, None];
            for t in takes.iter_mut().take(usize::from(n)) {
                *t = Some(LateTake {
                    count: r.u16()?,
                    segment: r.u16()?,
                    wall: r.u32()?,
                });
            }
            let (before, late) = match takes {
                [Some(b), Some(l)] => (Some(b), Some(l)),
                [l, _] => (None, l),
            };
            Message::Status(Status {
                ticks,
                active,
                depth,
                flags,
                executed,
                fold,
                duties,
                late,
                before,
            })
        }
        0x84 => {
            let code = match r.u8()? {
                1 => FaultCode::QueueFull,
                2 => FaultCode::BadSegment,
                3 => FaultCode::LateSegment,
                4 => FaultCode::BadMessage,
                5 => FaultCode::BadTarget,
                _ => return Err(CodecError::Malformed),
            };
            Message::Fault(Fault {
                code,
                segment: r.u16()?,
                detail: r.u32()?,
            })
        }
        _ => return Err(CodecError::Malformed),
    })
}

/// Writes `messages` back to back into `out` (a block's payload); returns
/// the length.
///
/// # Errors
/// [`CodecError::BufferTooSmall`] if they do not fit.
pub fn encode_messages(messages: &[Message], out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out);
    for m in messages {
        put_message(&mut w, m)?;
    }
    Ok(w.len())
}

/// The encoded length of one message.
pub fn encoded_len(m: &Message) -> usize {
    let mut buf = [0u8; MAX_PAYLOAD];
    let mut w = Writer::new(&mut buf);
    match put_message(&mut w, m) {
        Ok(()) => w.len(),
        Err(_) => MAX_PAYLOAD + 1,
    }
}

/// The messages of a payload, in order. A message that does not decode
/// ends the iteration with its error (the rest of the payload cannot be
/// framed).
pub fn messages(payload: &[u8]) -> Messages<'_> {
    Messages {
        r: Reader { buf: payload },
        failed: false,
    }
}

/// The iterator [`messages`] returns.
pub struct Messages<'a> {
    r: Reader<'a>,
    failed: bool,
}

impl Iterator for Messages<'_> {
    type Item = Result<Message, CodecError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.r.buf.is_empty() {
            return None;
        }
        let m = read_message(&mut self.r);
        self.failed = m.is_err();
        Some(m)
    }
}
