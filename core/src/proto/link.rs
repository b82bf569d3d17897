//! The servoease link: a host plans, a microcontroller executes on its own
//! clock. Blocks, messages and a streaming block decoder; the
//! retransmission state lives on the host (`servoease stream`), the
//! executor on the MCU ([`crate::onboard`]).
//!
//! # Blocks
//!
//! Klipper's message block, byte for byte:
//!
//! ```text
//! <len> <0x10 | seq> <payload …> <crc hi> <crc lo> <0x7E>
//! ```
//!
//! `len` counts the whole block, 5 to [`MAX_BLOCK`] bytes; `seq` is 4
//! bits; the CRC is Klipper's `crc16_ccitt` (CRC-16/MCRF4XX: reflected
//! 0x1021, initial 0xFFFF) over the length, sequence and payload; 0x7E
//! ends the block. Chosen over COBS because the length byte bounds the
//! decoder's buffer before the end arrives, a lost byte costs one block
//! (the decoder resynchronizes on the next 0x7E, as Klipper's does), the
//! sequence number rides in the header so an ack is an empty block, and
//! Klipper's retransmission scheme, which its users trust over flaky USB
//! adapters, maps onto it unchanged. The block is longer than Klipper's
//! 64 bytes so that a segment of [`MAX_OUTPUTS`] outputs fits one block.
//!
//! Host to MCU, `seq` numbers the block; MCU to host, it is the next
//! sequence number the MCU expects: an empty block from the MCU is an ack,
//! a repeated one a nak (the host retransmits at once).
//!
//! # Messages
//!
//! A payload holds whole messages back to back, each an id byte and
//! fixed little-endian fields ([`Message`]). Positions and shape
//! parameters travel as 32-bit words in the MCU's numeric type
//! ([`Numeric`]): `f32` bits or `I16F16` bits, as its [`Identity`] says.
//!
//! ```
//! use servoease::proto::link::{self, Message};
//! let mut buf = [0u8; link::MAX_BLOCK];
//! let mut payload = [0u8; link::MAX_PAYLOAD];
//! let n = link::encode_messages(&[Message::GetClock], &mut payload)?;
//! let len = link::encode_block(3, &payload[..n], &mut buf)?;
//! // len, seq, GetClock, CRC-16/MCRF4XX, sync.
//! assert_eq!(buf[..len], [6, 0x13, 0x02, buf[3], buf[4], 0x7E]);
//! assert_eq!(u16::from_be_bytes([buf[3], buf[4]]), link::crc16(&[6, 0x13, 0x02]));
//! # Ok::<(), servoease::proto::Error>(())
//! ```

use heapless::Vec;

use super::{Error, Window, Writer};

/// The protocol version an [`Identity`] reports.
pub const VERSION: u8 = 1;
/// The byte that ends every block.
pub const SYNC: u8 = 0x7E;
/// The high bits of every sequence byte.
pub const DEST: u8 = 0x10;
/// The sequence number's bits.
pub const SEQ_MASK: u8 = 0x0F;
/// The shortest block: header and trailer, no payload.
pub const MIN_BLOCK: usize = 5;
/// The longest block: below 0x7E, so that a length byte is never taken
/// for a sync byte.
pub const MAX_BLOCK: usize = 120;
/// The most payload a block carries.
pub const MAX_PAYLOAD: usize = MAX_BLOCK - MIN_BLOCK;
/// The most outputs one segment moves.
pub const MAX_OUTPUTS: usize = 8;

/// Klipper's `crc16_ccitt` (CRC-16/MCRF4XX): reflected polynomial 0x1021,
/// initial value 0xFFFF, no final xor.
///
/// ```
/// // The catalogue's check value for CRC-16/MCRF4XX.
/// assert_eq!(servoease::proto::link::crc16(b"123456789"), 0x6F91);
/// ```
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc: u16, &b| {
        let mut d = b ^ (crc as u8);
        d ^= d << 4;
        let d = u16::from(d);
        ((d << 8) | (crc >> 8)) ^ (d >> 4) ^ (d << 3)
    })
}

/// Writes one block of `payload` with sequence number `seq` (its low 4
/// bits) into `out`; returns its length.
///
/// # Errors
/// [`Error::TooLong`] for a payload over [`MAX_PAYLOAD`],
/// [`Error::BufferTooSmall`].
pub fn encode_block(seq: u8, payload: &[u8], out: &mut [u8]) -> Result<usize, Error> {
    if payload.len() > MAX_PAYLOAD {
        return Err(Error::TooLong);
    }
    let len = payload.len() + MIN_BLOCK;
    let mut w = Writer::new(out);
    w.byte(len as u8)?;
    w.byte(DEST | (seq & SEQ_MASK))?;
    w.bytes(payload)?;
    let crc = crc16(w.written(0));
    w.bytes(&crc.to_be_bytes())?;
    w.byte(SYNC)?;
    Ok(w.len())
}

/// A good block: its sequence number and payload.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// The 4-bit sequence number.
    pub seq: u8,
    /// The messages, encoded.
    pub payload: Vec<u8, MAX_PAYLOAD>,
}

/// A streaming block decoder, fed a byte at a time: a good block comes out
/// as its sync byte arrives; after a bad one it resynchronizes on the next
/// 0x7E, as Klipper's `command_find_block` does (and, like it, takes a
/// sync byte at the start of a block as padding, not an error).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct BlockDecoder {
    win: Window<MAX_BLOCK>,
    /// Bytes are being dropped up to the next sync byte.
    resync: bool,
}

impl BlockDecoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        BlockDecoder {
            win: Window::new(),
            resync: false,
        }
    }

    /// What the window holds: a block, an error, or not yet.
    fn parse(&self) -> Option<Result<Block, Error>> {
        let buf = self.win.as_slice();
        let (&len, &seq) = match buf {
            [len, seq, ..] => (len, seq),
            [len] if usize::from(*len) < MIN_BLOCK || usize::from(*len) > MAX_BLOCK => {
                return Some(Err(Error::Malformed));
            }
            _ => return None,
        };
        let len = usize::from(len);
        if !(MIN_BLOCK..=MAX_BLOCK).contains(&len) || seq & !SEQ_MASK != DEST {
            return Some(Err(Error::Malformed));
        }
        let block = buf.get(..len)?;
        let (body, trailer) = block.split_at(len - 3);
        let [hi, lo, sync] = *trailer else {
            return Some(Err(Error::Malformed));
        };
        if sync != SYNC {
            return Some(Err(Error::Malformed));
        }
        if crc16(body) != u16::from_be_bytes([hi, lo]) {
            return Some(Err(Error::Checksum));
        }
        let payload = Vec::from_slice(body.get(2..).unwrap_or(&[])).ok()?;
        Some(Ok(Block {
            seq: seq & SEQ_MASK,
            payload,
        }))
    }
}

impl BlockDecoder {
    /// Parses what the window holds; a bad block is dropped through the
    /// next sync byte held (or all of it, and the bytes to the next sync
    /// to come).
    fn step(&mut self) -> Option<Result<Block, Error>> {
        // Sync bytes between blocks are padding.
        while self.win.as_slice().first() == Some(&SYNC) {
            self.win.drop_front(1);
        }
        let r = self.parse()?;
        match &r {
            Ok(b) => self.win.drop_front(b.payload.len() + MIN_BLOCK),
            Err(_) => match self.win.as_slice().iter().position(|&b| b == SYNC) {
                Some(i) => self.win.drop_front(i + 1),
                None => {
                    self.win.clear();
                    self.resync = true;
                }
            },
        }
        Some(r)
    }
}

impl super::Decoder for BlockDecoder {
    type Frame = Block;

    fn push(&mut self, byte: u8) -> Option<Result<Block, Error>> {
        if self.resync {
            self.resync = byte != SYNC;
            return None;
        }
        if self.win.push(byte).is_err() {
            // Never: a block is decided by its length before the window
            // fills. Start over at the next sync.
            self.win.clear();
            self.resync = byte != SYNC;
            return Some(Err(Error::TooLong));
        }
        self.step()
    }

    /// A block the bytes held after a bad one complete (a corrupted
    /// length can make the decoder wait through a whole good block).
    fn poll(&mut self) -> Option<Result<Block, Error>> {
        if self.resync {
            return None;
        }
        self.step()
    }
}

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

    fn from_code(c: u8) -> Result<Self, Error> {
        match c {
            0 => Ok(Numeric::F32),
            1 => Ok(Numeric::I16F16),
            _ => Err(Error::Malformed),
        }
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
}

/// One output's calibration: user units to a pulse in µs, and its home.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputConfig {
    /// The output's index.
    pub output: u8,
    /// The user range's low end, in the MCU's numeric type.
    pub user_min: u32,
    /// The user range's high end.
    pub user_max: u32,
    /// The pulse at `user_min`, µs (`out_min > out_max` reverses).
    pub out_min: u16,
    /// The pulse at `user_max`, µs.
    pub out_max: u16,
    /// Added to the pulse, µs.
    pub offset: i16,
    /// Where "home" is, in user units (numeric type).
    pub home: u32,
}

/// How a segment's outputs move from `from` to `to`.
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
    /// [`crate::PiecewiseSine`], its parameters in the numeric type.
    PiecewiseSine {
        /// End of the ease-in.
        k1: u32,
        /// Start of the ease-out.
        k2: u32,
    },
    /// [`crate::ConstAccel`]: also a time-optimal trapezoid's shape.
    ConstAccel {
        /// End of the speed-up.
        t1: u32,
        /// Start of the slow-down.
        t2: u32,
    },
    /// [`crate::SineAccel`]: a time-optimal move's shape with half-sine
    /// acceleration.
    SineAccel {
        /// End of the speed-up.
        t1: u32,
        /// Start of the slow-down.
        t2: u32,
    },
}

impl Shape {
    fn code_and_params(self) -> (u8, u32, u32) {
        match self {
            Shape::Dwell => (0, 0, 0),
            Shape::Linear => (1, 0, 0),
            Shape::Sine => (2, 0, 0),
            Shape::Cubic => (3, 0, 0),
            Shape::PiecewiseSine { k1, k2 } => (4, k1, k2),
            Shape::ConstAccel { t1, t2 } => (5, t1, t2),
            Shape::SineAccel { t1, t2 } => (6, t1, t2),
        }
    }

    fn from_parts(code: u8, a: u32, b: u32) -> Result<Self, Error> {
        Ok(match code {
            0 => Shape::Dwell,
            1 => Shape::Linear,
            2 => Shape::Sine,
            3 => Shape::Cubic,
            4 => Shape::PiecewiseSine { k1: a, k2: b },
            5 => Shape::ConstAccel { t1: a, t2: b },
            6 => Shape::SineAccel { t1: a, t2: b },
            _ => return Err(Error::Malformed),
        })
    }
}

/// One output of a segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// The output's index.
    pub output: u8,
    /// Where it starts, user units in the numeric type.
    pub from: u32,
    /// Where it ends.
    pub to: u32,
}

/// Work for the MCU's queue: outputs moving along a shape from `start`
/// (MCU ticks) for `duration` ticks.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Segment {
    /// The host's number for it, reported back in status and faults.
    pub id: u16,
    /// MCU tick at which it starts.
    pub start: u32,
    /// Ticks it lasts (at least 1).
    pub duration: u32,
    /// How it moves.
    pub shape: Shape,
    /// What moves.
    pub targets: Vec<Target, MAX_OUTPUTS>,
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
    /// Bits: [`Status::HELD`], [`Status::STOPPED`], [`Status::SLOWED`].
    pub flags: u8,
    /// Ticks executed since the first segment began: the host recomputes
    /// this and `fold` from its plan.
    pub executed: u32,
    /// Every output's duty over those ticks, folded by [`fold_tick`].
    pub fold: u32,
    /// Each output's last duty.
    pub duties: Vec<u16, MAX_OUTPUTS>,
}

impl Status {
    /// Held by [`Message::Hold`].
    pub const HELD: u8 = 1;
    /// Stopped by [`Message::Stop`].
    pub const STOPPED: u8 = 2;
    /// The motion clock runs below full pace ([`Message::Pace`]).
    pub const SLOWED: u8 = 4;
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
    /// The segment arrived after its start: it runs from its start time,
    /// late; `detail` is how many ticks.
    LateSegment,
    /// A message could not be decoded.
    BadMessage,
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
    /// Host: calibrate an output.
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

/// Reads little-endian fields.
struct Reader<'a> {
    buf: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take<const K: usize>(&mut self) -> Result<[u8; K], Error> {
        let (head, rest) = self.buf.split_at_checked(K).ok_or(Error::Malformed)?;
        self.buf = rest;
        let mut out = [0u8; K];
        out.copy_from_slice(head);
        Ok(out)
    }
    fn u8(&mut self) -> Result<u8, Error> {
        self.take::<1>().map(|[b]| b)
    }
    fn u16(&mut self) -> Result<u16, Error> {
        self.take().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Result<u32, Error> {
        self.take().map(u32::from_le_bytes)
    }
}

fn put_message(w: &mut Writer<'_>, m: &Message) -> Result<(), Error> {
    let u16s = |w: &mut Writer<'_>, x: u16| w.bytes(&x.to_le_bytes());
    let u32s = |w: &mut Writer<'_>, x: u32| w.bytes(&x.to_le_bytes());
    match m {
        Message::Identify => w.byte(0x01),
        Message::GetClock => w.byte(0x02),
        Message::Configure(c) => {
            w.byte(0x03)?;
            w.byte(c.output)?;
            u32s(w, c.user_min)?;
            u32s(w, c.user_max)?;
            u16s(w, c.out_min)?;
            u16s(w, c.out_max)?;
            w.bytes(&c.offset.to_le_bytes())?;
            u32s(w, c.home)
        }
        Message::Segment(s) => {
            w.byte(0x04)?;
            u16s(w, s.id)?;
            u32s(w, s.start)?;
            u32s(w, s.duration)?;
            let (code, a, b) = s.shape.code_and_params();
            w.byte(code)?;
            u32s(w, a)?;
            u32s(w, b)?;
            w.byte(s.targets.len() as u8)?;
            for t in &s.targets {
                w.byte(t.output)?;
                u32s(w, t.from)?;
                u32s(w, t.to)?;
            }
            Ok(())
        }
        Message::Hold => w.byte(0x05),
        Message::Resume => w.byte(0x06),
        Message::Stop(a) => {
            w.byte(0x07)?;
            w.byte(match a {
                OnStop::Hold => 0,
                OnStop::Off => 1,
                OnStop::Home => 2,
            })
        }
        Message::GetStatus => w.byte(0x08),
        Message::Pace(p) => {
            w.byte(0x09)?;
            u32s(w, p.at)?;
            u16s(w, p.ticks)?;
            u32s(w, p.to)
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
            Ok(())
        }
        Message::Fault(f) => {
            w.byte(0x84)?;
            w.byte(match f.code {
                FaultCode::QueueFull => 1,
                FaultCode::BadSegment => 2,
                FaultCode::LateSegment => 3,
                FaultCode::BadMessage => 4,
            })?;
            u16s(w, f.segment)?;
            u32s(w, f.detail)
        }
    }
}

fn read_message(r: &mut Reader<'_>) -> Result<Message, Error> {
    Ok(match r.u8()? {
        0x01 => Message::Identify,
        0x02 => Message::GetClock,
        0x03 => Message::Configure(OutputConfig {
            output: r.u8()?,
            user_min: r.u32()?,
            user_max: r.u32()?,
            out_min: r.u16()?,
            out_max: r.u16()?,
            offset: i16::from_le_bytes(r.take()?),
            home: r.u32()?,
        }),
        0x04 => {
            let (id, start, duration) = (r.u16()?, r.u32()?, r.u32()?);
            let (code, a, b) = (r.u8()?, r.u32()?, r.u32()?);
            let shape = Shape::from_parts(code, a, b)?;
            let n = r.u8()?;
            if usize::from(n) > MAX_OUTPUTS {
                return Err(Error::OutOfRange);
            }
            let mut targets = Vec::new();
            for _ in 0..n {
                let t = Target {
                    output: r.u8()?,
                    from: r.u32()?,
                    to: r.u32()?,
                };
                targets.push(t).map_err(|_| Error::OutOfRange)?;
            }
            Message::Segment(Segment {
                id,
                start,
                duration,
                shape,
                targets,
            })
        }
        0x05 => Message::Hold,
        0x06 => Message::Resume,
        0x07 => Message::Stop(match r.u8()? {
            0 => OnStop::Hold,
            1 => OnStop::Off,
            2 => OnStop::Home,
            _ => return Err(Error::Malformed),
        }),
        0x08 => Message::GetStatus,
        0x09 => Message::Pace(Pace {
            at: r.u32()?,
            ticks: r.u16()?,
            to: r.u32()?,
        }),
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
                return Err(Error::OutOfRange);
            }
            let mut duties = Vec::new();
            for _ in 0..n {
                duties.push(r.u16()?).map_err(|_| Error::OutOfRange)?;
            }
            Message::Status(Status {
                ticks,
                active,
                depth,
                flags,
                executed,
                fold,
                duties,
            })
        }
        0x84 => {
            let code = match r.u8()? {
                1 => FaultCode::QueueFull,
                2 => FaultCode::BadSegment,
                3 => FaultCode::LateSegment,
                4 => FaultCode::BadMessage,
                _ => return Err(Error::Malformed),
            };
            Message::Fault(Fault {
                code,
                segment: r.u16()?,
                detail: r.u32()?,
            })
        }
        _ => return Err(Error::Malformed),
    })
}

/// Writes `messages` back to back into `out` (a block's payload); returns
/// the length.
///
/// # Errors
/// [`Error::BufferTooSmall`] if they do not fit.
pub fn encode_messages(messages: &[Message], out: &mut [u8]) -> Result<usize, Error> {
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
    type Item = Result<Message, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.r.buf.is_empty() {
            return None;
        }
        let m = read_message(&mut self.r);
        self.failed = m.is_err();
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::Decoder as _;
    use crate::proto::testing::feed_all;
    use std::vec::Vec as StdVec;

    fn block(seq: u8, msgs: &[Message]) -> StdVec<u8> {
        let mut p = [0u8; MAX_PAYLOAD];
        let n = encode_messages(msgs, &mut p).unwrap();
        let mut out = [0u8; MAX_BLOCK];
        let len = encode_block(seq, &p[..n], &mut out).unwrap();
        out[..len].to_vec()
    }

    fn every_message() -> StdVec<Message> {
        let seg = Segment {
            id: 513,
            start: 0x0102_0304,
            duration: 1500,
            shape: Shape::SineAccel {
                t1: 0x4000,
                t2: 0xC000,
            },
            targets: (0..MAX_OUTPUTS as u8)
                .map(|o| Target {
                    output: o,
                    from: u32::from(o) * 7,
                    to: u32::MAX - u32::from(o),
                })
                .collect(),
        };
        std::vec![
            Message::Identify,
            Message::GetClock,
            Message::Configure(OutputConfig {
                output: 2,
                user_min: (-90i32 << 16) as u32,
                user_max: 90 << 16,
                out_min: 2000,
                out_max: 1000,
                offset: -12,
                home: 0,
            }),
            Message::Segment(seg),
            Message::Hold,
            Message::Resume,
            Message::Stop(OnStop::Home),
            Message::GetStatus,
            Message::Pace(Pace {
                at: 1234,
                ticks: 250,
                to: 0,
            }),
            Message::Identity(Identity {
                version: VERSION,
                capabilities: Identity::CAN_HOME | Identity::CAN_OFF,
                tick_hz: 1000,
                queue: 32,
                outputs: 6,
                numeric: Numeric::I16F16,
            }),
            Message::Clock(123_456),
            Message::Status(Status {
                ticks: 99,
                active: Status::IDLE,
                depth: 3,
                flags: Status::HELD,
                executed: 1000,
                fold: 0xDEAD_BEEF,
                duties: Vec::from_slice(&[1, 2, 65535]).unwrap(),
            }),
            Message::Fault(Fault {
                code: FaultCode::LateSegment,
                segment: 7,
                detail: 12,
            }),
        ]
    }

    #[test]
    fn the_crc_is_klippers() {
        // Klipper's crc16_ccitt is CRC-16/MCRF4XX: its catalogue check
        // value, and a bit-by-bit reflected CRC written out here.
        assert_eq!(crc16(b"123456789"), 0x6F91);
        let bitwise = |bytes: &[u8]| {
            let mut crc = 0xFFFFu16;
            for &b in bytes {
                crc ^= u16::from(b);
                for _ in 0..8 {
                    crc = if crc & 1 != 0 {
                        (crc >> 1) ^ 0x8408
                    } else {
                        crc >> 1
                    };
                }
            }
            crc
        };
        let data: StdVec<u8> = (0..=255u8).collect();
        for n in 0..data.len() {
            assert_eq!(crc16(&data[..n]), bitwise(&data[..n]), "{n} bytes");
        }
    }

    #[test]
    fn every_message_round_trips_and_has_its_documented_length() {
        let lens = [
            1,
            1,
            20,
            21 + 9 * MAX_OUTPUTS,
            1,
            1,
            2,
            1,
            11,
            11,
            5,
            18 + 2 * 3,
            8,
        ];
        for (m, len) in every_message().iter().zip(lens) {
            assert_eq!(encoded_len(m), len, "{m:?}");
            let bytes = block(5, core::slice::from_ref(m));
            assert!(bytes.len() <= MAX_BLOCK);
            let mut d = BlockDecoder::new();
            let blocks = feed_all(|b| d.push(b), &bytes);
            let [Ok(b)] = blocks.as_slice() else {
                panic!("{blocks:?}")
            };
            assert_eq!(b.seq, 5);
            let back: StdVec<_> = messages(&b.payload).collect();
            assert_eq!(back, [Ok(m.clone())]);
        }
    }

    #[test]
    fn several_messages_share_a_block() {
        let msgs = [
            Message::GetClock,
            Message::Stop(OnStop::Off),
            Message::Clock(7),
        ];
        let bytes = block(15, &msgs);
        let mut d = BlockDecoder::new();
        let blocks = feed_all(|b| d.push(b), &bytes);
        let [Ok(b)] = blocks.as_slice() else { panic!() };
        let back: StdVec<_> = messages(&b.payload).map(Result::unwrap).collect();
        assert_eq!(back, msgs);
    }

    #[test]
    fn the_decoder_resynchronizes_after_damage_and_ignores_padding() {
        let a = block(1, &[Message::GetClock]);
        let b = block(2, &[Message::Clock(42)]);
        // Padding sync bytes, a block with a flipped bit, a good block, a
        // block cut short, a good block.
        let mut bad = a.clone();
        bad[2] ^= 0x01;
        let cut = &a[..4];
        let mut stream = std::vec![SYNC, SYNC];
        stream.extend(&bad);
        stream.extend(&b);
        stream.extend(cut);
        stream.push(SYNC);
        stream.extend(&a);
        let mut d = BlockDecoder::new();
        let mut got = StdVec::new();
        d.feed(&stream, |r| got.push(r));
        let good: StdVec<u8> = got
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .map(|b| b.seq)
            .collect();
        assert_eq!(good, [2, 1], "{got:?}");
        assert!(got.iter().any(|r| *r == Err(Error::Checksum)));
    }

    #[test]
    fn a_block_behind_a_corrupted_length_is_not_lost() {
        let a = block(1, &[Message::GetClock]);
        let b = block(2, &[Message::Clock(42)]);
        // The first block's length says 40: the decoder waits through four
        // good blocks before it sees the first is bad, then finds them
        // all in what it holds.
        let mut bad = a.clone();
        bad[0] = 40;
        let mut stream = bad.clone();
        for _ in 0..5 {
            stream.extend(&b);
        }
        let mut d = BlockDecoder::new();
        let mut got = StdVec::new();
        d.feed(&stream, |r| got.push(r));
        let good: StdVec<u8> = got
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .map(|b| b.seq)
            .collect();
        assert_eq!(good, [2; 5], "{got:?}");
    }

    #[test]
    fn bad_payloads_are_errors_not_panics() {
        // A segment claiming more outputs than it may hold; cut fields;
        // an unknown id.
        for payload in [
            &[
                0x04, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 9,
            ][..],
            &[0x82, 1, 2],
            &[0x99],
        ] {
            let got: StdVec<_> = messages(payload).collect();
            assert!(matches!(got.last(), Some(Err(_))), "{payload:?}: {got:?}");
        }
        let mut out = [0u8; MAX_BLOCK];
        assert_eq!(
            encode_block(0, &[0u8; MAX_PAYLOAD + 1], &mut out),
            Err(Error::TooLong)
        );
        assert_eq!(
            encode_block(0, &[0u8; 10], &mut out[..12]),
            Err(Error::BufferTooSmall)
        );
    }
}
