//! The one tick loop's state, [`Ticker`], and everything it does: play
//! frames on the stream's clock, send them to each controller's port (or
//! print them for a dry run), log them, read positions back for
//! `--verify`, and mark a feed hold. The stream, its dry run and the
//! on-stop action all send through it.

use super::hold::Mark;
use super::log::{Kind, Log, hex};
use super::pacer::Pacer;
use super::summary::Summary;
use crate::motion::{Controller, Motion};
use crate::protocol::{self, ReadBack};
use anyhow::{Result, anyhow};
use std::io::Write;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// `--verify` takes a device that answers no query (a controller's
/// every servo, or one servo of a bus whose others answer) for gone once
/// this many rounds of queries in a row went unanswered and at least
/// [`SILENCE`] has passed since its last good reply (or the start): a
/// reply awaited while the frames go on holds up nothing, and a silent
/// servo's round takes about half a second (its wait, asked once more,
/// the line let go quiet), so under 2 s. A noisy line's corrupted replies
/// end their waits at once, and its lost ones are rarely lost three
/// rounds in a row.
pub const MAX_MISSES: u32 = 3;
/// See [`MAX_MISSES`].
pub const SILENCE: Duration = Duration::from_secs(1);

/// Where one controller's frames go: a port, or stdout for `--dry-run`.
pub(super) enum Sink {
    Port(Box<dyn serialport::SerialPort>),
    Print,
}

/// One controller of the stream: its protocol, axes, port and counts.
pub(super) struct Link<'a> {
    pub(super) ctl: &'a Controller,
    /// Indices of its axes in the motion's.
    pub(super) axes: Vec<usize>,
    pub(super) channels: Vec<u8>,
    pub(super) sink: Sink,
    /// The port's path (or how the summary names it).
    pub(super) path: String,
    pub(super) baud: u32,
    /// Rounds of queries in a row none of its channels answered.
    pub(super) misses: u32,
    /// Rounds in a row each of its channels has not answered.
    pub(super) silent: Vec<u32>,
    /// When each channel last answered (the first round's start before).
    pub(super) heard: Vec<Instant>,
    /// `--verify`'s read-back, a tick's time at a time.
    pub(super) reader: protocol::Reader,
    /// Failed: nothing more is sent to it.
    pub(super) failed: bool,
    /// Its last frame, for the log.
    pub(super) frame: Vec<u8>,
}

/// The one tick loop's state: the stream, its dry run and the on-stop
/// action all send through it.
pub(super) struct Ticker<'a> {
    pub(super) motion: &'a Motion,
    pub(super) links: Vec<Link<'a>>,
    /// See [`super::Options::read_back`].
    pub(super) read_back: Option<super::options::ReadBack>,
    pub(super) log: Option<Log>,
    pub(super) summary: Summary,
    pub(super) pacer: Pacer,
    pub(super) verify: bool,
    pub(super) tick_ms: u16,
    /// The time between two frames: what `--verify` may spend on replies
    /// after a frame.
    pub(super) period: Duration,
    pub(super) bar: Option<indicatif::ProgressBar>,
    /// When the motion started (the first frame's deadline).
    pub(super) t0: Instant,
    pub(super) out: Option<std::io::StdoutLock<'static>>,
    /// Every axis's last setpoint sent (the on-stop move home starts
    /// there).
    pub(super) last: Option<Vec<f64>>,
    /// Where a feed hold's motion is ([`super::hold::FeedHold::progress_into`]):
    /// the progress bar shows that, not the frames sent.
    pub(super) progress: Option<std::sync::Arc<std::sync::atomic::AtomicU64>>,
}

/// A failure that ends the stream (exit 1): a port failed or vanished, or a
/// device stopped answering (that controller is marked failed: nothing more
/// goes to it, and the on-stop action goes to the others).
pub(super) struct PortFailed {
    pub(super) error: anyhow::Error,
}

pub(super) fn failed(error: anyhow::Error) -> PortFailed {
    PortFailed { error }
}

impl Ticker<'_> {
    pub(super) fn several(&self) -> bool {
        self.links.len() > 1
    }

    /// Plays `ticks` (planned time, positions of every axis) as frames of
    /// `kind`, each due at `start + t` for every live controller, until they
    /// run out or `interrupts` reaches `stop_at`. Returns whether it was
    /// interrupted.
    pub(super) fn play(
        &mut self,
        kind: Kind,
        ticks: impl Iterator<Item = (f64, Vec<f64>, Option<Mark>)>,
        start: Instant,
        plan_offset: f64,
        interrupts: &AtomicU32,
        stop_at: u32,
    ) -> Result<bool, PortFailed> {
        let mut values: Vec<Option<i32>> = vec![None; self.motion.axes.len()];
        for (t, pos, mark) in ticks {
            if interrupts.load(Ordering::Relaxed) >= stop_at {
                return Ok(true);
            }
            if let Some(mark) = mark {
                self.mark(mark, plan_offset + t)?;
            }
            for ((v, a), &p) in values.iter_mut().zip(&self.motion.axes).zip(&pos) {
                let m = a.calibration.map(p);
                if kind == Kind::Setpoint {
                    self.summary.clamped += u64::from(m.clamped);
                    self.summary.saturated += u64::from(m.saturated);
                }
                *v = Some(m.value);
            }
            let planned = plan_offset + t;
            if self.out.is_none() {
                self.pacer.wait_until(start + Duration::from_secs_f64(t));
            }
            // Every controller's frame at the deadline, then the read-backs.
            let mut sent_to = Vec::new();
            let mut failure = None;
            for k in 0..self.links.len() {
                if self.links.get(k).is_none_or(|l| l.failed) {
                    continue;
                }
                match self.send(k, planned, &values) {
                    Ok(mine) => sent_to.push((k, mine)),
                    Err(e) => {
                        failure = Some(e);
                        break;
                    }
                }
            }
            if sent_to.is_empty() {
                return failure.map_or(Ok(false), Err);
            }
            let sent = self.t0.elapsed().as_secs_f64();
            if self.out.is_none() {
                self.summary.pacing = Some(self.pacer.report());
                self.summary.elapsed = sent;
            }
            match kind {
                Kind::Setpoint => {
                    if self.out.is_none() {
                        self.summary.lateness.add(sent - planned);
                    }
                    self.summary.frames += 1;
                    self.summary.planned_elapsed = planned;
                    if self.out.is_none() {
                        self.summary.drift = Some(sent - planned);
                    }
                    if let Some(b) = &self.bar {
                        match &self.progress {
                            // The plan's frames reached; held, it says so.
                            Some(p) => {
                                let v = p.load(Ordering::Relaxed);
                                b.set_position(v & !super::hold::HELD);
                                b.set_message(if v & super::hold::HELD != 0 {
                                    "  held"
                                } else {
                                    ""
                                });
                            }
                            None => {
                                if self.summary.frames > self.summary.planned {
                                    b.set_length(self.summary.frames);
                                }
                                b.inc(1);
                            }
                        }
                    }
                    self.last = Some(pos.clone());
                }
                Kind::Approach => self.summary.approach_frames += 1,
                _ => self.summary.on_stop_frames += 1,
            }
            // --verify's replies may take until shortly before the next
            // frame, shared among the controllers; what does not come by
            // then is waited for after the next.
            let next = start + Duration::from_secs_f64(t) + self.period.mul_f64(0.9);
            let n = sent_to.len();
            for (j, (k, mine)) in sent_to.iter().enumerate() {
                let left = next.saturating_duration_since(Instant::now());
                let until = Instant::now() + left / (n - j).max(1) as u32;
                if failure.is_some() {
                    // Still logged: the frame was sent.
                    let frame = self
                        .links
                        .get(*k)
                        .map(|l| l.frame.clone())
                        .unwrap_or_default();
                    let _ = self.log_row(*k, kind, planned, Some(&values), &frame, None);
                    continue;
                }
                if let Err(e) = self.after(*k, kind, (planned, until), &values, mine) {
                    failure = Some(e);
                }
            }
            if let Some(e) = failure {
                return Err(e);
            }
        }
        Ok(false)
    }

    /// One controller's frame of one tick: encoded and written. Returns
    /// its values (calibration units, in its axis order).
    pub(super) fn send(
        &mut self,
        k: usize,
        planned: f64,
        values: &[Option<i32>],
    ) -> Result<Vec<i32>, PortFailed> {
        let Some(link) = self.links.get_mut(k) else {
            return Ok(Vec::new());
        };
        let mine: Vec<i32> = link
            .axes
            .iter()
            .map(|&i| values.get(i).copied().flatten().unwrap_or(0))
            .collect();
        link.frame.clear();
        link.ctl
            .protocol
            .frame(&link.channels, &mine, self.tick_ms, &mut link.frame)
            .map_err(failed)?;
        let frame = std::mem::take(&mut link.frame);
        let put = self.put(k, Some(planned), &frame);
        if let Some(link) = self.links.get_mut(k) {
            link.frame = frame;
        }
        put?;
        Ok(mine)
    }

    /// After every controller's frame of a tick: this one's read-back
    /// (with `--verify`) and its row of the log.
    pub(super) fn after(
        &mut self,
        k: usize,
        kind: Kind,
        (planned, until): (f64, Instant),
        values: &[Option<i32>],
        mine: &[i32],
    ) -> Result<(), PortFailed> {
        // A port that fails while read: the frame is logged all the same.
        let (read, gone) =
            match (self.verify && kind == Kind::Setpoint).then(|| self.read_back(k, mine, until)) {
                Some(Ok(read)) => (read, None),
                Some(Err(e)) => (None, Some(e)),
                None => (None, None),
            };
        let frame = self
            .links
            .get_mut(k)
            .map(|l| std::mem::take(&mut l.frame))
            .unwrap_or_default();
        let row = self.log_row(k, kind, planned, Some(values), &frame, read.as_ref());
        if let Some(link) = self.links.get_mut(k) {
            link.frame = frame;
        }
        row?;
        if let Some(e) = gone {
            return Err(e);
        }
        let Some(link) = self.links.get_mut(k) else {
            return Ok(());
        };
        // A round under way: nothing to count yet.
        let Some(rb) = read else {
            return Ok(());
        };
        let now = Instant::now();
        let start = link.heard.first().copied().unwrap_or(now);
        link.heard.resize(rb.values.len(), start);
        link.silent.resize(rb.values.len(), 0);
        for ((n, heard), v) in link.silent.iter_mut().zip(&mut link.heard).zip(&rb.values) {
            if v.is_some() {
                (*n, *heard) = (0, now);
            } else {
                *n += 1;
            }
        }
        let gone = |n: u32, heard: Instant| n >= MAX_MISSES && now.duration_since(heard) >= SILENCE;
        if rb.lost as usize == rb.values.len() {
            link.misses += 1;
            let last = link.heard.iter().max().copied().unwrap_or(now);
            if gone(link.misses, last) {
                link.failed = true;
                return Err(failed(anyhow!(
                    "--verify: no position reply from {} for {:.1} s ({} queries in a row); is the controller powered, connected and at {} baud?",
                    link.path,
                    now.duration_since(last).as_secs_f64(),
                    link.misses,
                    link.baud
                )));
            }
            return Ok(());
        }
        link.misses = 0;
        // One servo of a bus gone quiet while the others answer: the bus
        // is there (it gets the on-stop action), the servo is not.
        if let Some(c) = (0..link.silent.len()).find(|&c| {
            gone(
                link.silent.get(c).copied().unwrap_or(0),
                link.heard.get(c).copied().unwrap_or(now),
            )
        }) {
            let id = link.channels.get(c).copied().unwrap_or(0);
            let axis = link
                .axes
                .get(c)
                .and_then(|&i| self.motion.axes.get(i))
                .map_or("?", |a| a.name.as_str());
            let quiet = link
                .heard
                .get(c)
                .map_or(0.0, |h| now.duration_since(*h).as_secs_f64());
            return Err(failed(anyhow!(
                "--verify: axis {axis} (ID {id}, controller {}) has not answered for {quiet:.1} s ({} queries in a row) while the others did; is it connected and powered?",
                link.ctl.name,
                link.silent.get(c).copied().unwrap_or(0)
            )));
        }
        Ok(())
    }

    /// `--verify` before anything is sent: where every axis is, in its
    /// units; refuses (naming each axis, ID and controller) when a servo
    /// does not answer, so that a motion never starts with one missing.
    pub(super) fn check_all_answer(&mut self) -> Result<Vec<Option<f64>>, PortFailed> {
        // A noisy line loses a reply now and then (each read asks twice):
        // three reads, each axis found in any of them.
        let mut found = self.read_start(false)?;
        for _ in 0..2 {
            if found.iter().all(Option::is_some) {
                break;
            }
            let again = self.read_start(false)?;
            for (f, a) in found.iter_mut().zip(again) {
                if f.is_none() {
                    *f = a;
                }
            }
        }
        let mut silent = Vec::new();
        for link in self
            .links
            .iter()
            .filter(|l| matches!(l.sink, Sink::Port(_)))
        {
            for (&i, &id) in link.axes.iter().zip(&link.channels) {
                if found.get(i).is_some_and(Option::is_none) {
                    let axis = self.motion.axes.get(i).map_or("?", |a| a.name.as_str());
                    silent.push(format!("{axis} (ID {id}, controller {})", link.ctl.name));
                }
            }
        }
        if silent.is_empty() {
            return Ok(found);
        }
        Err(failed(anyhow!(
            "--verify: {} not answer before the start: {}; nothing was sent",
            if silent.len() == 1 {
                "this axis does"
            } else {
                "these axes do"
            },
            silent.join(", ")
        )))
    }
}

impl Ticker<'_> {
    /// Writes `bytes` to link `k`, or for a dry run prints them after
    /// `lead` (the planned time, or `None` for the preamble).
    pub(super) fn put(
        &mut self,
        k: usize,
        lead: Option<f64>,
        bytes: &[u8],
    ) -> Result<(), PortFailed> {
        let several = self.several();
        let Some(link) = self.links.get_mut(k) else {
            return Ok(());
        };
        let written = match &mut link.sink {
            Sink::Port(port) => port.write_all(bytes).map_err(|e| {
                anyhow!(
                    "{} failed after {} of {} frames: {e}; the port is gone or the controller stopped answering",
                    link.path,
                    self.summary.frames,
                    self.summary.planned
                )
            }),
            Sink::Print => match self.out.as_mut() {
                Some(out) => {
                    let lead = lead.map_or_else(|| "preamble".to_string(), |t| format!("{t:.6}"));
                    let name = if several { format!(" {}", link.ctl.name) } else { String::new() };
                    writeln!(out, "{lead}{name} {}", hex(bytes)).map_err(Into::into)
                }
                None => Ok(()),
            },
        };
        if let Err(error) = written {
            link.failed = true;
            return Err(PortFailed { error });
        }
        if let Some(p) = self.summary.ports.get_mut(k) {
            p.2 += bytes.len() as u64;
        }
        self.summary.bytes += bytes.len() as u64;
        Ok(())
    }

    /// A feed hold or resume asked for at `planned`, as its own row of the
    /// log (no frame, no controller).
    pub(super) fn mark(&mut self, mark: Mark, planned: f64) -> Result<(), PortFailed> {
        let kind = match mark {
            Mark::Hold => Kind::Hold,
            Mark::Resume => Kind::Resume,
        };
        let sent = self.t0.elapsed().as_secs_f64();
        match self.log.as_mut() {
            Some(l) => l
                .row(kind, planned, sent, "", &[], None, &[], None)
                .map_err(failed),
            None => Ok(()),
        }
    }

    pub(super) fn log_row(
        &mut self,
        k: usize,
        kind: Kind,
        planned: f64,
        values: Option<&[Option<i32>]>,
        bytes: &[u8],
        read: Option<&ReadBack>,
    ) -> Result<(), PortFailed> {
        let (Some(l), Some(link)) = (self.log.as_mut(), self.links.get(k)) else {
            return Ok(());
        };
        l.row(
            kind,
            planned,
            self.summary.elapsed,
            &link.ctl.name,
            &link.axes,
            values,
            bytes,
            read,
        )
        .map_err(failed)
    }

    /// Sends each live controller's torque-on preamble.
    pub(super) fn preamble(&mut self) -> Result<(), PortFailed> {
        for k in 0..self.links.len() {
            let mut pre = Vec::new();
            if let Some(link) = self.links.get(k) {
                link.ctl
                    .protocol
                    .preamble(&link.channels, &mut pre)
                    .map_err(failed)?;
                // The axes' torque limits (a gripper's), before any motion.
                let limits: Vec<(u8, f64)> = link
                    .axes
                    .iter()
                    .filter_map(|&i| self.motion.axes.get(i))
                    .filter_map(|a| a.max_torque.map(|p| (a.channel, p)))
                    .collect();
                if !limits.is_empty()
                    && let Some(r) = link.ctl.protocol.torque_limit(&limits, &mut pre)
                {
                    r.map_err(failed)?;
                }
            }
            if pre.is_empty() {
                continue;
            }
            self.put(k, None, &pre).map_err(|mut f| {
                f.error = f.error.context("sending the torque-on preamble");
                f
            })?;
            self.log_row(k, Kind::Preamble, 0.0, None, &pre, None)?;
        }
        Ok(())
    }
}

impl Link<'_> {
    /// Reads its channels' positions back (`--verify`); a port that fails
    /// marks the link failed, the error saying `doing` and where.
    /// [`protocol::Reader::poll`] on its port.
    fn poll_positions(
        &mut self,
        sent: &[i32],
        until: Instant,
    ) -> Result<Option<(ReadBack, Vec<i32>)>, PortFailed> {
        let Sink::Port(port) = &mut self.sink else {
            return Err(failed(anyhow!("--verify needs a port")));
        };
        self.reader
            .poll(
                self.ctl.protocol.as_ref(),
                &self.channels,
                self.baud,
                port.as_mut(),
                until,
                sent,
            )
            .map_err(|e| {
                self.failed = true;
                PortFailed {
                    error: e.context(format!(
                        "--verify: reading positions back from {}",
                        self.path
                    )),
                }
            })
    }

    fn read_positions(&mut self, doing: &str) -> Result<ReadBack, PortFailed> {
        let Sink::Port(port) = &mut self.sink else {
            return Err(failed(anyhow!("--verify needs a port")));
        };
        protocol::read_back(
            self.ctl.protocol.as_ref(),
            &self.channels,
            self.baud,
            port.as_mut(),
        )
        .map_err(|e| {
            self.failed = true;
            PortFailed {
                error: e.context(format!("--verify: {doing} from {}", self.path)),
            }
        })
    }
}

impl Ticker<'_> {
    /// Before the first frame: where every axis is, in its units (`None`
    /// where its controller did not answer, or its protocol cannot say).
    /// With `bus_only`, only the bus servos' controllers are asked (the
    /// others report the target they were sent, not where they are).
    pub(super) fn read_start(&mut self, bus_only: bool) -> Result<Vec<Option<f64>>, PortFailed> {
        let mut found = vec![None; self.motion.axes.len()];
        for link in self.links.iter_mut().filter(|l| !l.failed) {
            let asked = link.ctl.protocol.query(&[0], &mut Vec::new()).is_some()
                && (link.ctl.info().bus || !bus_only);
            if !matches!(link.sink, Sink::Port(_)) || !asked {
                continue;
            }
            let rb = link.read_positions("reading the start positions")?;
            for (&i, v) in link.axes.iter().zip(&rb.values) {
                if let (Some(slot), Some(a), Some(v)) =
                    (found.get_mut(i), self.motion.axes.get(i), v)
                {
                    *slot = Some(a.calibration.unmap(*v));
                }
            }
        }
        Ok(found)
    }

    /// `--verify` after one frame of link `k` (`sent`, its values): works
    /// on reading its positions back until `until`; once a round has
    /// ended, counts what was lost and keeps the largest |sent − read|
    /// per axis, against the frame the round began after.
    pub(super) fn read_back(
        &mut self,
        k: usize,
        sent: &[i32],
        until: Instant,
    ) -> Result<Option<ReadBack>, PortFailed> {
        let Some(link) = self.links.get_mut(k) else {
            return Err(failed(anyhow!("no such controller")));
        };
        if link.heard.is_empty() {
            link.heard = vec![Instant::now(); link.channels.len()];
        }
        let Some((rb, asked)) = link.poll_positions(sent, until)? else {
            return Ok(None);
        };
        let axes = &self.motion.axes;
        if let Some(shared) = &self.read_back {
            let mut w = shared
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            w.resize(axes.len(), None);
            for (&i, v) in link.axes.iter().zip(&rb.values) {
                if let (Some(slot), Some(a), Some(v)) = (w.get_mut(i), axes.get(i), v) {
                    *slot = Some(a.calibration.unmap(*v));
                }
            }
        }
        let Some((_, r)) = self.summary.replies.get_mut(k) else {
            return Ok(Some(rb));
        };
        r.asked += rb.values.len() as u64;
        r.retried += u64::from(rb.retried);
        r.lost += u64::from(rb.lost);
        r.bad_checksums += u64::from(rb.bad_checksums);
        for (((tr, got), &s), v) in r
            .tracking
            .iter_mut()
            .zip(r.received.iter_mut())
            .zip(&asked)
            .zip(&rb.values)
        {
            *got += u64::from(v.is_some());
            if let (Some(v), Some(a)) = (v, axes.iter().find(|a| a.name == tr.0)) {
                let units = (i64::from(*v) - i64::from(s)).abs();
                if units > tr.1 {
                    tr.1 = units;
                    tr.2 = a.units_per_step() * units as f64;
                }
            }
        }
        Ok(Some(rb))
    }
}
