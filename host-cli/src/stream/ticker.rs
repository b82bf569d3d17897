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

/// After this many frames in a row with no position reply at all,
/// `--verify` takes the device for gone and ends the stream; after this
/// many without a reply from one servo of a bus whose others answer, it
/// ends the stream with the on-stop action.
pub const MAX_MISSES: u32 = 10;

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
    pub(super) misses: u32,
    /// Frames in a row each of its channels has not answered.
    pub(super) silent: Vec<u32>,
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
    pub(super) log: Option<Log>,
    pub(super) summary: Summary,
    pub(super) pacer: Pacer,
    pub(super) verify: bool,
    pub(super) tick_ms: u16,
    pub(super) bar: Option<indicatif::ProgressBar>,
    /// When the motion started (the first frame's deadline).
    pub(super) t0: Instant,
    pub(super) out: Option<std::io::StdoutLock<'static>>,
    /// Every axis's last setpoint sent (the on-stop move home starts
    /// there).
    pub(super) last: Option<Vec<f64>>,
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
                    if let Some(b) = &self.bar {
                        if self.summary.frames > self.summary.planned {
                            b.set_length(self.summary.frames);
                        }
                        b.inc(1);
                    }
                    self.last = Some(pos.clone());
                }
                _ => self.summary.on_stop_frames += 1,
            }
            for (k, mine) in &sent_to {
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
                if let Err(e) = self.after(*k, kind, planned, &values, mine) {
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
        planned: f64,
        values: &[Option<i32>],
        mine: &[i32],
    ) -> Result<(), PortFailed> {
        let read = (self.verify && kind == Kind::Setpoint).then(|| self.read_back(k, mine));
        let nothing = ReadBack::nothing(mine.len());
        let logged = read.as_ref().map(|r| r.as_ref().unwrap_or(&nothing));
        let frame = self
            .links
            .get_mut(k)
            .map(|l| std::mem::take(&mut l.frame))
            .unwrap_or_default();
        let row = self.log_row(k, kind, planned, Some(values), &frame, logged);
        if let Some(link) = self.links.get_mut(k) {
            link.frame = frame;
        }
        row?;
        let Some(link) = self.links.get_mut(k) else {
            return Ok(());
        };
        match read {
            Some(Err(e)) => return Err(e),
            Some(Ok(rb)) if rb.lost as usize == rb.values.len() => {
                link.misses += 1;
                if link.misses >= MAX_MISSES {
                    link.failed = true;
                    return Err(failed(anyhow!(
                        "--verify: no position reply from {} to {MAX_MISSES} frames in a row; is the controller powered, connected and at {} baud?",
                        link.path,
                        link.baud
                    )));
                }
            }
            Some(Ok(rb)) => {
                link.misses = 0;
                link.silent.resize(rb.values.len(), 0);
                for (n, v) in link.silent.iter_mut().zip(&rb.values) {
                    *n = if v.is_some() { 0 } else { *n + 1 };
                }
                // One servo of a bus gone quiet while the others answer:
                // the bus is there (it gets the on-stop action), the servo
                // is not.
                if let Some(k) = link.silent.iter().position(|&n| n >= MAX_MISSES) {
                    let id = link.channels.get(k).copied().unwrap_or(0);
                    let axis = link
                        .axes
                        .get(k)
                        .and_then(|&i| self.motion.axes.get(i))
                        .map_or("?", |a| a.name.as_str());
                    return Err(failed(anyhow!(
                        "--verify: axis {axis} (ID {id}, controller {}) has not answered {MAX_MISSES} frames in a row while the others did; is it connected and powered?",
                        link.ctl.name
                    )));
                }
            }
            None => {}
        }
        Ok(())
    }

    /// `--verify` before anything is sent: where every axis is, in its
    /// units; refuses (naming each axis, ID and controller) when a servo
    /// does not answer, so that a motion never starts with one missing.
    pub(super) fn check_all_answer(&mut self) -> Result<Vec<Option<f64>>, PortFailed> {
        // A noisy line loses a reply now and then (each read asks twice):
        // three reads, each axis found in any of them.
        let mut found = self.read_start()?;
        for _ in 0..2 {
            if found.iter().all(Option::is_some) {
                break;
            }
            let again = self.read_start()?;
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
    /// `--verify` before the first frame of a live source: where every
    /// axis is, in its units (`None` where its controller did not answer,
    /// or its protocol cannot say).
    pub(super) fn read_start(&mut self) -> Result<Vec<Option<f64>>, PortFailed> {
        let mut found = vec![None; self.motion.axes.len()];
        for link in self.links.iter_mut().filter(|l| !l.failed) {
            if !matches!(link.sink, Sink::Port(_)) {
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

    /// `--verify` after one frame of link `k`: reads positions back, counts
    /// what was lost, keeps the largest |sent − read| per axis.
    pub(super) fn read_back(&mut self, k: usize, sent: &[i32]) -> Result<ReadBack, PortFailed> {
        let Some(link) = self.links.get_mut(k) else {
            return Err(failed(anyhow!("no such controller")));
        };
        let rb = link.read_positions("reading positions back")?;
        let axes = &self.motion.axes;
        let Some((_, r)) = self.summary.replies.get_mut(k) else {
            return Ok(rb);
        };
        r.asked += rb.values.len() as u64;
        r.retried += u64::from(rb.retried);
        r.lost += u64::from(rb.lost);
        r.bad_checksums += u64::from(rb.bad_checksums);
        for ((tr, &s), v) in r.tracking.iter_mut().zip(sent).zip(&rb.values) {
            if let (Some(v), Some(a)) = (v, axes.iter().find(|a| a.name == tr.0)) {
                let units = (i64::from(*v) - i64::from(s)).abs();
                if units > tr.1 {
                    tr.1 = units;
                    tr.2 = a.units_per_step() * units as f64;
                }
            }
        }
        Ok(rb)
    }
}
