//! Streaming to a microcontroller that executes the motion itself
//! (`protocol = "link"`): the plan goes up as segments timed on the MCU's
//! clock, a bounded lookahead ahead of it, over Klipper's scheme of
//! blocks, acks and retransmission; the MCU's telemetry is checked tick
//! by tick against the host's own run of the same executor.
//!
//! - Clock: `GetClock` round trips, a least-squares fit of MCU ticks
//!   against host time over the last samples, refreshed twice a second.
//! - Window: at most 12 blocks unacknowledged; a block is sent again when
//!   its retransmission timeout (RFC 6298 from the measured round trips,
//!   25 ms to 5 s, doubling on each expiry) runs out, or at once on a nak.
//! - Lookahead: segments are sent once they start within a second of the
//!   MCU's estimated time, as long as its queue has room.
//! - Ctrl-C: `Stop` with the on-stop action, sent until it is acked.

use super::{OnStop, Options, Outcome, StreamError, Summary, Target};
use crate::motion::Motion;
use crate::plan::{LinkEase, LinkPiece};
use crate::protocol::link::outputs;
use anyhow::{Context, Result, anyhow};
use servoease::PwmServo;
use servoease::onboard::{Engine, Executor, F32Engine, FixedEngine};
use servoease::proto::Decoder as _;
use servoease::proto::link::{
    self, BlockDecoder, FaultCode, Identity, Message, Numeric, OutputConfig, Pace, SEQ_MASK,
    Segment, Shape, Status, Target as LinkTarget,
};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Blocks in flight at most (Klipper's `MAX_PENDING_BLOCKS`).
const WINDOW: usize = 12;
/// Retransmission timeout bounds (Klipper's `MIN_RTO`, `MAX_RTO`).
const MIN_RTO: f64 = 0.025;
const MAX_RTO: f64 = 5.0;
/// How far ahead of the MCU's clock segments go up.
const LOOKAHEAD_S: f64 = 1.0;
/// How far ahead of the MCU's clock the motion starts.
const LEAD_S: f64 = 0.5;
/// Longest linear piece a path or orientation move is cut into.
const MAX_LINEAR_S: f64 = 0.05;
/// Silence after which the MCU is taken for gone.
const GONE_S: f64 = 1.0;
/// How far ahead of the MCU's clock a change of pace (feed hold) is set.
const PACE_LEAD_S: f64 = 0.1;

/// What the onboard stream did, for the summary.
#[derive(Debug, Default, Clone)]
pub struct OnboardReport {
    /// The MCU's identity, as a sentence.
    pub mcu: String,
    /// Segments planned, and sent.
    pub segments: usize,
    pub sent: usize,
    /// Blocks sent, and sent again.
    pub blocks: u64,
    pub retransmits: u64,
    /// Naks received.
    pub naks: u64,
    /// Segments the MCU reported late, and by how many ticks at most.
    pub late: u64,
    pub late_ticks: u32,
    /// The clock fit: MCU ticks per host second.
    pub ticks_per_s: f64,
    /// Ticks whose every duty equalled the host's, of those reported.
    pub matched: u32,
    pub reported: u32,
    /// Moves with no closed form on the link, sent as linear pieces.
    pub linear_moves: usize,
}

impl std::fmt::Display for OnboardReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "mcu: {}", self.mcu)?;
        writeln!(
            f,
            "uploaded {} of {} segments in {} blocks ({} sent again, {} naks)",
            self.sent, self.segments, self.blocks, self.retransmits, self.naks
        )?;
        if self.linear_moves > 0 {
            writeln!(
                f,
                "linear: {} moves as {} ms linear pieces (paths, orientations, keyed eases, S-curves and time-synchronized moves whose axes' shapes differ have no closed form on the link; sync = \"phase\" on axes without max_jerk gives one)",
                self.linear_moves,
                (MAX_LINEAR_S * 1000.0).round()
            )?;
        }
        writeln!(
            f,
            "clock: {:.3} MCU ticks per host second",
            self.ticks_per_s
        )?;
        if self.late > 0 {
            writeln!(
                f,
                "late: {} segments reached the MCU after their start (by up to {} ticks)",
                self.late, self.late_ticks
            )?;
        }
        writeln!(
            f,
            "telemetry: {} of {} ticks equal to the plan",
            self.matched, self.reported
        )
    }
}

/// A block waiting for its ack.
struct Pending {
    seq: u64,
    bytes: Vec<u8>,
    sent: Instant,
    again: bool,
}

/// The host's end of the link over a serial port.
struct Session {
    port: Box<dyn serialport::SerialPort>,
    dec: BlockDecoder,
    /// Next sequence number to send, and the MCU's last ack (both
    /// unwrapped).
    send_seq: u64,
    acked: u64,
    pending: VecDeque<Pending>,
    srtt: f64,
    rttvar: f64,
    rto: f64,
    last_heard: Instant,
    log: Option<csv::Writer<std::fs::File>>,
    t0: Instant,
    report: OnboardReport,
    inbox: VecDeque<Message>,
    /// The sequence field of the last block heard.
    heard_seq: Option<u8>,
    /// When blocks were last sent again.
    last_retransmit: Option<Instant>,
}

impl Session {
    fn new(port: Box<dyn serialport::SerialPort>, log: Option<csv::Writer<std::fs::File>>) -> Self {
        let now = Instant::now();
        Session {
            port,
            dec: BlockDecoder::new(),
            send_seq: 0,
            acked: 0,
            pending: VecDeque::new(),
            srtt: 0.0,
            rttvar: 0.0,
            rto: 0.5,
            last_heard: now,
            log,
            t0: now,
            report: OnboardReport::default(),
            inbox: VecDeque::new(),
            heard_seq: None,
            last_retransmit: None,
        }
    }

    fn log(&mut self, what: &str, seq: u64, bytes: &[u8]) -> Result<()> {
        let t = self.t0.elapsed().as_secs_f64();
        if let Some(w) = &mut self.log {
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            w.write_record([format!("{t:.6}"), what.to_string(), seq.to_string(), hex])?;
            w.flush()?;
        }
        Ok(())
    }

    /// Sends `messages` in one new block.
    fn send(&mut self, messages: &[Message]) -> Result<()> {
        let mut payload = [0u8; link::MAX_PAYLOAD];
        let n = link::encode_messages(messages, &mut payload).map_err(|e| anyhow!("{e}"))?;
        let mut buf = [0u8; link::MAX_BLOCK];
        let seq = self.send_seq;
        let len = link::encode_block((seq & u64::from(SEQ_MASK)) as u8, &payload[..n], &mut buf)
            .map_err(|e| anyhow!("{e}"))?;
        let bytes = buf[..len].to_vec();
        self.write(&bytes)?;
        self.log("sent", seq, &bytes)?;
        self.pending.push_back(Pending {
            seq,
            bytes,
            sent: Instant::now(),
            again: false,
        });
        self.send_seq += 1;
        self.report.blocks += 1;
        Ok(())
    }

    /// Writes all of `bytes`, waiting up to a second for a slow line.
    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let until = Instant::now() + Duration::from_secs(1);
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.port.write(rest) {
                Ok(n) => rest = rest.get(n..).unwrap_or(&[]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) && Instant::now() < until => {}
                Err(e) => return Err(anyhow!("the MCU's line is gone ({e})")),
            }
        }
        self.port
            .flush()
            .map_err(|e| anyhow!("the MCU's line is gone ({e})"))
    }

    /// Sends every unacked block again.
    fn retransmit(&mut self) -> Result<()> {
        self.last_retransmit = Some(Instant::now());
        let blocks: Vec<(u64, Vec<u8>)> = self
            .pending
            .iter()
            .map(|p| (p.seq, p.bytes.clone()))
            .collect();
        let now = Instant::now();
        for (seq, bytes) in blocks {
            self.write(&bytes)?;
            self.log("sent again", seq, &bytes)?;
            self.report.retransmits += 1;
        }
        for p in &mut self.pending {
            p.sent = now;
            p.again = true;
        }
        Ok(())
    }

    /// Reads for up to `wait`, handling acks; messages go to the inbox.
    fn poll(&mut self, wait: Duration) -> Result<()> {
        let until = Instant::now() + wait;
        let mut buf = [0u8; 512];
        loop {
            let left = until
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(1));
            self.port.set_timeout(left.min(Duration::from_millis(20)))?;
            match self.port.read(&mut buf) {
                Ok(0) => {}
                Ok(n) => {
                    let mut blocks = Vec::new();
                    self.dec.feed(&buf[..n], |r| blocks.push(r));
                    for b in blocks.into_iter().flatten() {
                        self.block(&b)?;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                // A hang-up reads as a broken pipe: said in words, so that
                // it is not taken for stdout closing.
                Err(e) => return Err(anyhow!("the MCU's line is gone ({e})")),
            }
            // The oldest block's timer.
            if let Some(p) = self.pending.front()
                && p.sent.elapsed().as_secs_f64() > self.rto
            {
                self.rto = (self.rto * 2.0).min(MAX_RTO);
                self.retransmit()?;
            }
            // It reports at 50 Hz and answers every block: a second of
            // silence is a gone MCU (the first answer may take longer).
            let quiet = self.last_heard.elapsed().as_secs_f64();
            if quiet > GONE_S.max(self.rto * 2.0) && (self.heard_seq.is_some() || quiet > 10.0) {
                return Err(anyhow!(
                    "the MCU stopped answering ({quiet:.1} s without a word, {} blocks unacknowledged)",
                    self.pending.len()
                ));
            }
            if Instant::now() >= until {
                return Ok(());
            }
        }
    }

    fn block(&mut self, b: &link::Block) -> Result<()> {
        self.last_heard = Instant::now();
        self.heard_seq = Some(b.seq);
        let seq = self.acked + u64::from(b.seq.wrapping_sub((self.acked & 15) as u8) & SEQ_MASK);
        if seq != self.acked && seq <= self.send_seq {
            // Acks every block below seq; a round trip from one sent once.
            while let Some(p) = self.pending.front() {
                if p.seq >= seq {
                    break;
                }
                if !p.again {
                    let rtt = p.sent.elapsed().as_secs_f64();
                    if self.srtt == 0.0 {
                        (self.srtt, self.rttvar) = (rtt, rtt / 2.0);
                    } else {
                        self.rttvar = 0.75 * self.rttvar + 0.25 * (self.srtt - rtt).abs();
                        self.srtt = 0.875 * self.srtt + 0.125 * rtt;
                    }
                    self.rto = (self.srtt + (4.0 * self.rttvar).max(0.001)).clamp(MIN_RTO, MAX_RTO);
                }
                self.pending.pop_front();
            }
            self.acked = seq;
            // New ground: the backed-off timeout returns to the measured
            // one (a lossy line would otherwise double it to 5 s).
            if self.srtt > 0.0 {
                self.rto = (self.srtt + (4.0 * self.rttvar).max(0.001)).clamp(MIN_RTO, MAX_RTO);
            }
        } else if seq == self.acked && b.payload.is_empty() && !self.pending.is_empty() {
            // A repeated ack is a nak: the MCU lost a block. Sent again at
            // once, unless blocks were sent again less than two round trips
            // ago: their copies are still on their way, and each one the
            // MCU took out of order would draw a nak of its own (Klipper's
            // ignore_nak_seq, by time: on a lossy line a copy is lost too,
            // and its nak must count).
            self.report.naks += 1;
            let settled = self
                .last_retransmit
                .is_none_or(|t| t.elapsed().as_secs_f64() > (2.0 * self.srtt).max(0.02));
            if settled {
                self.retransmit()?;
            }
        }
        if !b.payload.is_empty() {
            self.log("received", seq, &b.payload)?;
        }
        for m in link::messages(&b.payload).flatten() {
            self.inbox.push_back(m);
        }
        Ok(())
    }

    /// Sends `msg` until its answer (`want`) arrives, for up to `within`.
    /// Sends the query `msg` until its answer (`want`) arrives, for up to
    /// `within`: the MCU does not send an answer twice, so a lost one is
    /// asked for again (queries are idempotent). Returns the answer and
    /// when the query it answers was sent (host seconds).
    fn ask(
        &mut self,
        msg: Message,
        within: Duration,
        want: impl Fn(&Message) -> bool,
    ) -> Result<(Message, f64)> {
        let start = Instant::now();
        let again = Duration::from_secs_f64((4.0 * self.srtt).clamp(0.05, 0.5));
        loop {
            let sent = self.t0.elapsed().as_secs_f64();
            self.send(std::slice::from_ref(&msg))?;
            let asked = Instant::now();
            while asked.elapsed() < again {
                self.poll(Duration::from_millis(5))?;
                if let Some(i) = self.inbox.iter().position(&want)
                    && let Some(m) = self.inbox.remove(i)
                {
                    return Ok((m, sent));
                }
            }
            if start.elapsed() > within {
                return Err(anyhow!(
                    "no answer from the MCU within {:.1} s",
                    within.as_secs_f64()
                ));
            }
        }
    }
}

/// A fit of MCU ticks against host seconds.
struct Clock {
    samples: VecDeque<(f64, f64)>,
    hz: f64,
}

impl Clock {
    fn add(&mut self, t: f64, ticks: u32) {
        self.samples.push_back((t, f64::from(ticks)));
        if self.samples.len() > 32 {
            self.samples.pop_front();
        }
    }

    /// `(offset, slope)`: ticks = offset + slope·t; the nominal rate until
    /// the samples span two seconds, and never more than a quarter off it
    /// (a busy host's samples are noisy; an emulated MCU's clock can run
    /// slower than the host's, but not by that much).
    fn fit(&self) -> (f64, f64) {
        let n = self.samples.len() as f64;
        let (mt, mk) = self
            .samples
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, k)| (a + t / n, b + k / n));
        let span =
            self.samples.back().map_or(0.0, |b| b.0) - self.samples.front().map_or(0.0, |f| f.0);
        let slope = if span > 2.0 {
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (t, k) in &self.samples {
                sxy += (t - mt) * (k - mk);
                sxx += (t - mt) * (t - mt);
            }
            (sxy / sxx).clamp(0.75 * self.hz, 1.25 * self.hz)
        } else {
            self.hz
        };
        (mk - slope * mt, slope)
    }

    fn at(&self, t: f64) -> f64 {
        let (a, b) = self.fit();
        a + b * t
    }
}

/// The 32-bit word of a number in the MCU's type.
fn word(numeric: Numeric, x: f64) -> Result<u32> {
    match numeric {
        Numeric::F32 => Ok((x as f32).to_bits()),
        Numeric::I16F16 => servoease::fixed::to_fixed(x)
            .map(|q| q.to_bits() as u32)
            .map_err(|_| anyhow!("{x} does not fit the MCU's fixed point (±32768)")),
    }
}

/// The link's segments of the plan from `base` (MCU ticks): every axis in
/// every segment, durations rounded to whole ticks.
fn segments(
    pieces: &[LinkPiece],
    channels: &[u8],
    base: u32,
    hz: f64,
    numeric: Numeric,
) -> Result<Vec<Segment>> {
    let mut out = Vec::new();
    let mut id = 0u16;
    for p in pieces {
        let start = base + (p.t0 * hz).round() as u32;
        let end = base + ((p.t0 + p.duration) * hz).round() as u32;
        if end <= start {
            continue;
        }
        let w = |x: f64| word(numeric, x);
        let shape = match p.ease {
            None => Shape::Dwell,
            Some(LinkEase::Linear) => Shape::Linear,
            Some(LinkEase::Sine) => Shape::Sine,
            Some(LinkEase::Cubic) => Shape::Cubic,
            Some(LinkEase::PiecewiseSine(a, b)) => Shape::PiecewiseSine {
                k1: w(a)?,
                k2: w(b)?,
            },
            Some(LinkEase::ConstAccel(a, b)) => Shape::ConstAccel {
                t1: w(a)?,
                t2: w(b)?,
            },
            Some(LinkEase::SineAccel(a, b)) => Shape::SineAccel {
                t1: w(a)?,
                t2: w(b)?,
            },
        };
        let mut targets = servoease::heapless::Vec::new();
        for ((&output, &from), &to) in channels.iter().zip(&p.from).zip(&p.to) {
            targets
                .push(LinkTarget {
                    output,
                    from: w(from)?,
                    to: w(to)?,
                })
                .map_err(|_| anyhow!("more than {} axes on the link", link::MAX_OUTPUTS))?;
        }
        id = id.wrapping_add(1);
        if id == Status::IDLE {
            id = 1;
        }
        out.push(Segment {
            id,
            start,
            duration: end - start,
            shape,
            targets,
        });
    }
    Ok(out)
}

/// The host's run of the MCU's executor, ticked to each status.
struct Mirror<E: Engine> {
    ex: Box<Executor<E, 64, 6>>,
    servos: [PwmServo<servoease::onboard::RecordingPwm>; 6],
}

impl<E: Engine + Clone> Mirror<E> {
    /// The shortest change of pace to `to` from wall tick `at` (to 2 %)
    /// whose ticks keep every axis of `motion` within its limits, by the
    /// differences of the plan's positions at the motion clock the MCU will
    /// show (the mirror's clone, ticked): velocity, acceleration and jerk.
    /// `base` is the motion tick of the plan's start. `None` if none of up
    /// to 16 s fits.
    fn pace_ramp(&self, motion: &Motion, base: u32, at: u32, to: u32) -> Option<u16> {
        let hz = f64::from(self.ex.identity().tick_hz);
        let limits = super::hold::limits_of(&motion.axes);
        let fits = |ticks: u16| -> bool {
            let mut ex = self.ex.clone();
            let mut servos = self.servos.clone();
            let mut frames: Vec<Vec<f64>> = Vec::new();
            let mut ignore = |_m: Message| {};
            let stop = at.saturating_add(u32::from(ticks)).saturating_add(4);
            let mut guard = 0u32;
            while ex.wall() < stop && guard < 1_000_000 {
                guard += 1;
                if ex.wall() == at {
                    ex.handle(&Message::Pace(Pace { at, ticks, to }), &mut ignore);
                }
                if ex.wall() + 3 >= at {
                    let (n, frac) = ex.motion();
                    let t = (f64::from(n.saturating_sub(base)) + f64::from(frac) / 65536.0) / hz;
                    frames.push(motion.plan.at(t));
                }
                let _ = ex.tick(&mut servos);
            }
            super::hold::within_limits(&limits, 1.0 / hz, &frames)
        };
        let mut lo = (0.05 * hz).ceil().clamp(2.0, 65535.0) as u16;
        if fits(lo) {
            return Some(lo);
        }
        let mut hi = lo.saturating_mul(2);
        while !fits(hi) {
            if f64::from(hi) > 16.0 * hz || hi == u16::MAX {
                return None;
            }
            lo = hi;
            hi = hi.saturating_mul(2);
        }
        while f64::from(hi - lo) > 0.02 * f64::from(hi) && hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// Ticks to `status.ticks`; whether the MCU's count and fold are its.
    fn check(&mut self, status: &Status) -> bool {
        let mut guard = 0u32;
        // The motion clock stands still while held: the count of ticks
        // executed says how far the MCU got.
        while (self.ex.now() < status.ticks || self.ex.status().executed < status.executed)
            && guard < 10_000_000
        {
            let _ = self.ex.tick(&mut self.servos);
            guard += 1;
        }
        let mine = self.ex.status();
        mine.executed == status.executed && mine.fold == status.fold
    }
}

/// Streams `motion` to the MCU on the link.
pub(super) fn run(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<Result<Outcome, StreamError>> {
    let [ctl] = motion.controllers.as_slice() else {
        return Err(anyhow!(
            "protocol \"link\": the file must have that controller alone (the MCU executes the whole motion on its clock)"
        ));
    };
    if opts.dry_run {
        return Err(anyhow!(
            "--dry-run: the link uploads segments, there are no frames to print"
        ));
    }
    let channels: Vec<u8> = motion.axes.iter().map(|a| a.channel).collect();
    let pieces = motion.plan.link_pieces(MAX_LINEAR_S);
    let baud = opts.baud.unwrap_or(ctl.baud);
    // Where the MCU is.
    let mut sim = None;
    let mut qemu = None;
    let path = match &opts.target {
        Target::Ports(p) => p
            .first()
            .map(|(_, p)| p.clone())
            .ok_or_else(|| anyhow!("no port given"))?,
        Target::Sim => {
            let r = crate::sim::Attached::start(
                ctl.protocol.as_ref(),
                baud,
                &crate::device::Setup {
                    ids: channels.clone(),
                    instant: false,
                },
                None,
            )?;
            let p = r.label();
            sim = Some(r);
            p
        }
        Target::Qemu(machine) => {
            let q = crate::qemu::Qemu::boot(*machine)?;
            let p = q.path.clone();
            qemu = Some(q);
            p
        }
    };
    let log = match &opts.log {
        Some(p) => {
            let mut w =
                csv::Writer::from_path(p).with_context(|| format!("creating {}", p.display()))?;
            w.write_record(["t_s", "what", "seq", "bytes"])?;
            Some(w)
        }
        None => None,
    };
    let mut summary = Summary {
        planned: pieces.len() as u64,
        on_stop_done: format!("{:?}", opts.on_stop).to_lowercase(),
        ..Summary::default()
    };
    let shown = match (&sim, &qemu) {
        (Some(r), _) => format!("the simulated MCU {}", r.place()),
        (_, Some(q)) => format!("the {} under QEMU at {path}", q.machine),
        _ => path.clone(),
    };
    summary.ports.push((ctl.name.clone(), shown, 0));
    let opened = match &sim {
        Some(r) => r.open(baud),
        None => crate::ports::open(&path, baud),
    };
    let port = match opened {
        Ok(p) => p,
        Err(error) => return Ok(Err(StreamError { error, summary })),
    };
    let mut s = Session::new(port, log);
    let r = session(
        motion,
        opts,
        interrupts,
        &mut s,
        &pieces,
        &channels,
        &mut summary,
    );
    summary.elapsed = s.t0.elapsed().as_secs_f64();
    summary.planned_elapsed = motion.plan.duration();
    summary.bytes = s.report.blocks;
    summary.onboard = Some(s.report.clone());
    if let Some(r) = sim {
        let _ = r.stop();
    }
    drop(qemu);
    Ok(match r {
        Ok(true) => Ok(Outcome::Interrupted(summary)),
        Ok(false) => Ok(Outcome::Done(summary)),
        Err(error) => Err(StreamError { error, summary }),
    })
}

/// Identify, configure, sync, upload and watch; `Ok(true)` if interrupted.
fn session(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    s: &mut Session,
    pieces: &[LinkPiece],
    channels: &[u8],
    summary: &mut Summary,
) -> Result<bool> {
    // An MCU that already runs (a host before this one, killed) sends its
    // status with the sequence number it expects: start from that one.
    s.poll(Duration::from_millis(100))?;
    if let Some(seq) = s.heard_seq {
        (s.send_seq, s.acked) = (u64::from(seq), u64::from(seq));
    }
    s.inbox.clear();
    // QEMU's first bytes can take a second to come through.
    let id = match s
        .ask(Message::Identify, Duration::from_secs(10), |m| {
            matches!(m, Message::Identity(_))
        })?
        .0
    {
        Message::Identity(i) => i,
        _ => unreachable!("asked for an identity"),
    };
    s.report.mcu = describe(&id);
    if id.version != link::VERSION {
        return Err(anyhow!(
            "the MCU speaks link version {}, this tool {}",
            id.version,
            link::VERSION
        ));
    }
    if let Some(&c) = channels.iter().find(|&&c| c >= id.outputs) {
        return Err(anyhow!(
            "channel {c}: the MCU has {} outputs (0 to {})",
            id.outputs,
            id.outputs.saturating_sub(1)
        ));
    }
    match id.numeric {
        Numeric::F32 => {
            watch::<F32Engine>(motion, opts, interrupts, s, pieces, channels, &id, summary)
        }
        Numeric::I16F16 => {
            watch::<FixedEngine>(motion, opts, interrupts, s, pieces, channels, &id, summary)
        }
    }
}

fn describe(id: &Identity) -> String {
    format!(
        "link v{}, {} ticks/s, {} outputs, a queue of {} segments, {}",
        id.version,
        id.tick_hz,
        id.outputs,
        id.queue,
        match id.numeric {
            Numeric::F32 => "f32",
            Numeric::I16F16 => "fixed point (I16F16)",
        }
    )
}

#[allow(clippy::too_many_arguments)]
fn watch<E: Engine + Clone>(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    s: &mut Session,
    pieces: &[LinkPiece],
    channels: &[u8],
    id: &Identity,
    summary: &mut Summary,
) -> Result<bool> {
    let hz = f64::from(id.tick_hz);
    let mut mirror = Mirror::<E> {
        ex: Box::new(Executor::new(id.tick_hz)),
        servos: outputs(),
    };
    let mut ignore = |_m: Message| {};
    // Every axis calibrated on the MCU and in the mirror.
    for (a, &ch) in motion.axes.iter().zip(channels) {
        let (lo, hi) = a.calibration.user_range();
        let (o0, o1) = a.calibration.out_range();
        let fit16 = |v: i32| {
            u16::try_from(v).map_err(|_| {
                anyhow!(
                    "axis \"{}\": {v} µs is not a pulse the link carries",
                    a.name
                )
            })
        };
        let c = Message::Configure(OutputConfig {
            output: ch,
            user_min: word(id.numeric, lo)?,
            user_max: word(id.numeric, hi)?,
            out_min: fit16(o0)?,
            out_max: fit16(o1)?,
            offset: i16::try_from(a.calibration.offset())
                .map_err(|_| anyhow!("axis \"{}\": offset too large", a.name))?,
            home: word(id.numeric, a.home)?,
        });
        mirror.ex.handle(&c, &mut ignore);
        s.send(&[c])?;
    }
    // The clock, from a few round trips.
    let mut clock = Clock {
        samples: VecDeque::new(),
        hz,
    };
    // A sample from a slow round trip (a stalled line, or an answer to an
    // earlier copy of the query) says little about when the MCU read its
    // clock: kept only within 50 ms.
    let sync = |s: &mut Session, clock: &mut Clock| -> Result<()> {
        let (m, sent) = s.ask(Message::GetClock, Duration::from_secs(5), |m| {
            matches!(m, Message::Clock(_))
        })?;
        let back = s.t0.elapsed().as_secs_f64();
        if let Message::Clock(t) = m
            && back - sent < 0.05
        {
            clock.add((sent + back) / 2.0, t);
        }
        Ok(())
    };
    for _ in 0..40 {
        if clock.samples.len() >= 4 {
            break;
        }
        sync(s, &mut clock)?;
    }
    if clock.samples.is_empty() {
        return Err(anyhow!(
            "no clock round trip of the MCU came back within 50 ms"
        ));
    }
    let base = (clock.at(s.t0.elapsed().as_secs_f64()) + LEAD_S * hz).round() as u32;
    let segs = segments(pieces, channels, base, hz, id.numeric)?;
    s.report.segments = segs.len();
    s.report.linear_moves = motion.plan.linear_on_the_link();
    let end = segs.last().map_or(base, |g| g.start + g.duration);
    let queue_room = usize::from(id.queue).saturating_sub(2).max(1);
    // Progress in MCU ticks of the motion.
    let bar = opts.progress.then(|| {
        let pb = indicatif::ProgressBar::new(u64::from(end - base));
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} MCU ticks  {elapsed_precise} elapsed, {eta_precise} left",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    let (mut next, mut last_sync) = (0usize, Instant::now());
    let mut last_status: Option<Status> = None;
    let mut last_report = Instant::now();
    let mut good = true;
    // Feed hold: requests seen, the pace asked of the MCU, and until which
    // wall tick its change runs.
    // The counter starts at 0 with the process: a request made while the
    // MCU was still being reached counts too.
    let mut feed_seen = 0u32;
    let (mut want_held, mut pace_to, mut pace_until) = (false, Pace::FULL, 0u32);
    let mut feed = super::FeedReport::default();
    let mut pace_retry = Instant::now();
    loop {
        let req = opts.feed_hold.load(Ordering::Relaxed);
        while feed_seen != req {
            feed_seen = feed_seen.wrapping_add(1);
            want_held = !want_held;
            if want_held {
                feed.holds += 1;
                s.log("hold", 0, &[])?;
            } else {
                feed.resumes += 1;
                s.log("resume", 0, &[])?;
            }
            summary.feed = Some(feed);
        }
        let target = if want_held { 0 } else { Pace::FULL };
        let wall_now = clock.at(s.t0.elapsed().as_secs_f64());
        if target != pace_to && f64::from(pace_until) <= wall_now && Instant::now() >= pace_retry {
            let at = (wall_now + PACE_LEAD_S * hz).round() as u32;
            // No ramp fits from here (an axis at a limit): look again a
            // little later rather than every pass.
            pace_retry = Instant::now() + Duration::from_millis(50);
            if let Some(ticks) = mirror.pace_ramp(motion, base, at, target) {
                let m = Message::Pace(Pace {
                    at,
                    ticks,
                    to: target,
                });
                mirror.ex.handle(&m, &mut ignore);
                s.send(&[m])?;
                if pace_to == 0 {
                    // At rest from the end of the hold's change to this one.
                    feed.held_s += f64::from(at.saturating_sub(pace_until)) / hz;
                    summary.feed = Some(feed);
                }
                pace_to = target;
                pace_until = at.saturating_add(u32::from(ticks));
            }
        }
        if interrupts.load(Ordering::Relaxed) > 0 {
            let action = match opts.on_stop {
                OnStop::Hold => link::OnStop::Hold,
                OnStop::Off => link::OnStop::Off,
                OnStop::Home => link::OnStop::Home,
            };
            s.send(&[Message::Stop(action)])?;
            let until = Instant::now() + Duration::from_secs(2);
            while !s.pending.is_empty() && Instant::now() < until {
                s.poll(Duration::from_millis(10))?;
            }
            return Ok(true);
        }
        let now_ticks = clock.at(s.t0.elapsed().as_secs_f64());
        // Segments the MCU is still to finish, by its last status.
        // Segments run back to back on the MCU's clock: those ended by its
        // last status are done.
        let done = last_status.as_ref().map_or(0, |st| {
            segs[..next].partition_point(|g| g.start + g.duration <= st.ticks)
        });
        while let Some(g) = segs.get(next) {
            let due = f64::from(g.start) <= now_ticks + LOOKAHEAD_S * hz;
            if !due || s.pending.len() >= WINDOW || next - done >= queue_room {
                break;
            }
            let m = Message::Segment(g.clone());
            mirror.ex.handle(&m, &mut ignore);
            s.send(&[m])?;
            next += 1;
            s.report.sent = next;
        }
        if last_sync.elapsed() > Duration::from_millis(500) && s.pending.len() < WINDOW {
            sync(s, &mut clock)?;
            last_sync = Instant::now();
        } else {
            // The firmware reports at 50 Hz by itself; a quiet MCU (the
            // simulated one answers only what it is sent) is asked.
            if last_report.elapsed() > Duration::from_millis(60) && s.pending.len() < WINDOW {
                s.send(&[Message::GetStatus])?;
                last_report = Instant::now();
            }
            s.poll(Duration::from_millis(10))?;
        }
        while let Some(m) = s.inbox.pop_front() {
            match m {
                Message::Status(st) => {
                    last_report = Instant::now();
                    if good && mirror.check(&st) {
                        s.report.matched = st.executed;
                    } else {
                        good = false;
                    }
                    s.report.reported = st.executed;
                    last_status = Some(st);
                }
                Message::Fault(f) => match f.code {
                    FaultCode::LateSegment => {
                        s.report.late += 1;
                        s.report.late_ticks = s.report.late_ticks.max(f.detail);
                    }
                    code => {
                        return Err(anyhow!(
                            "the MCU refused segment {}: {code:?} (detail {})",
                            f.segment,
                            f.detail
                        ));
                    }
                },
                _ => {}
            }
        }
        s.report.ticks_per_s = clock.fit().1;
        summary.frames = next as u64;
        if let (Some(pb), Some(st)) = (&bar, &last_status) {
            pb.set_position(u64::from(st.ticks.saturating_sub(base).min(end - base)));
        }
        let finished = next == segs.len()
            && s.pending.is_empty()
            && last_status
                .as_ref()
                .is_some_and(|st| st.ticks > end && st.depth == 0);
        if finished {
            if let Some(pb) = &bar {
                pb.finish_and_clear();
            }
            // With --verify, telemetry that left the plan fails the stream.
            if opts.verify && s.report.matched != s.report.reported {
                return Err(anyhow!(
                    "--verify: the MCU's duties left the plan after tick {} of {}",
                    s.report.matched,
                    s.report.reported
                ));
            }
            return Ok(false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A two-axis link motion: both axes at their limits on straight
    /// lines (trapezoids: one closed-form segment each move; S-curves
    /// would go as 50 ms linear pieces, whose corners no pace smooths).
    fn motion() -> Motion {
        let axis = |name: &str, ch: u8, v: f64, a: f64, extra: &str| {
            format!(
                "[[axis]]\nname = \"{name}\"\nchannel = {ch}\nmin = -90.0\nmax = 90.0\nout_min = 1000\nout_max = 2000\nhome = 0.0\nmax_velocity = {v}\nmax_acceleration = {a}\n{extra}"
            )
        };
        let text = format!(
            "rate_hz = 100\n[controller]\nprotocol = \"link\"\n{}{}[[move]]\nto = {{ a = 80.0, b = 60.0 }}\nsync = \"phase\"\n[[move]]\nto = {{ a = -80.0, b = -70.0 }}\nsync = \"phase\"\n",
            axis("a", 0, 180.0, 720.0, ""),
            axis("b", 1, 90.0, 360.0, ""),
        );
        crate::motion::parse(Path::new("t.toml"), &text).unwrap()
    }

    #[test]
    fn a_pace_ramp_keeps_the_mcu_s_own_positions_within_the_limits() {
        let m = motion();
        let hz = 1000.0;
        let base = 100;
        let pieces = m.plan.link_pieces(MAX_LINEAR_S);
        let segs = segments(&pieces, &[0, 1], base, hz, Numeric::F32).unwrap();
        let mut mirror = Mirror::<F32Engine> {
            ex: Box::new(Executor::new(1000)),
            servos: outputs(),
        };
        let mut ignore = |_m: Message| {};
        for ch in 0..2u8 {
            let c = Message::Configure(OutputConfig {
                output: ch,
                user_min: (-90.0f32).to_bits(),
                user_max: 90.0f32.to_bits(),
                out_min: 1000,
                out_max: 2000,
                offset: 0,
                home: 0.0f32.to_bits(),
            });
            mirror.ex.handle(&c, &mut ignore);
        }
        for g in segs {
            mirror.ex.handle(&Message::Segment(g), &mut ignore);
        }
        let lim = [(180.0, 720.0), (90.0, 360.0)];
        // Holds asked for at moments along the motion: speeding up, at
        // speed, slowing down, in the second move.
        for asked in [300u32, 500, 700, 1100, 1500, 1900] {
            let mut ex = mirror.ex.clone();
            let mut servos = mirror.servos.clone();
            // As the stream does: where no ramp fits (an axis braking at
            // its limit), 50 ms later.
            let mut at = asked;
            let ticks = loop {
                while ex.wall() < at - 50 {
                    let _ = ex.tick(&mut servos);
                }
                let probe = Mirror::<F32Engine> {
                    ex: ex.clone(),
                    servos: servos.clone(),
                };
                if let Some(t) = probe.pace_ramp(&m, base, at, 0) {
                    break t;
                }
                at += 50;
                assert!(at < asked + 1000, "no ramp within a second of {asked}");
            };
            ex.handle(&Message::Pace(Pace { at, ticks, to: 0 }), &mut ignore);
            let mut pos: Vec<[f64; 2]> = Vec::new();
            while ex.wall() < at + u32::from(ticks) + 200 {
                let _ = ex.tick(&mut servos);
                let p = |o: usize| f64::from(f32::from_bits(ex.position(o).unwrap_or(0)));
                pos.push([p(0), p(1)]);
            }
            // At rest at the end, and on the way there within the limits
            // by the MCU's own f32 positions (a little slack for f32).
            let last = pos[pos.len() - 1];
            assert!(
                pos[pos.len() - 100..].iter().all(|p| *p == last),
                "hold at {at}"
            );
            let dt = 1.0 / hz;
            for (i, (v, a)) in lim.iter().enumerate() {
                for w in pos.windows(3) {
                    let vel = (w[2][i] - w[1][i]) / dt;
                    let acc = (w[2][i] - 2.0 * w[1][i] + w[0][i]) / (dt * dt);
                    assert!(
                        vel.abs() <= v * 1.001 + 0.05,
                        "hold at {at}, axis {i}: {vel}/s"
                    );
                    assert!(
                        acc.abs() <= a * 1.01 + 30.0,
                        "hold at {at}, axis {i}: {acc}/s²"
                    );
                }
            }
        }
    }
}
