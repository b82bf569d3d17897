//! Real-time streaming of a plan to a controller over a serial port.

use crate::controller::{OnStop, ReadBack, Wire};
use crate::motion::Motion;
use crate::sim;
use anyhow::{Context, Result, anyhow};
use servoease::{AnyEase, Profile};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Where to stream.
#[derive(Debug, Clone)]
pub enum Target {
    /// A serial port by path.
    Port(String),
    /// An in-process simulated controller on a pseudo-terminal.
    Sim,
}

/// Options of `servoease stream`.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where.
    pub target: Target,
    /// Baud rate (the file's, unless overridden).
    pub baud: u32,
    /// Setpoint rate (the file's, unless overridden).
    pub rate_hz: f64,
    /// Per-frame log.
    pub log: Option<PathBuf>,
    /// Read positions back and report tracking error.
    pub verify: bool,
    /// What Ctrl-C does.
    pub on_stop: OnStop,
    /// Encode everything, send nothing, print the frames.
    pub dry_run: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// For `--sim`: record what the simulator decoded.
    pub sim_record: Option<PathBuf>,
    /// How to wait for deadlines.
    pub pacing: Pacing,
}

/// How a stream ended.
#[derive(Debug)]
pub enum Outcome {
    /// Every frame was sent.
    Done(Summary),
    /// Stopped by Ctrl-C after the on-stop action.
    Interrupted(Summary),
}

/// What a stream did.
#[derive(Debug, Default)]
pub struct Summary {
    /// Frames of the motion sent.
    pub frames: u64,
    /// Frames planned.
    pub planned: u64,
    /// Frames of the on-stop action sent (the move home, or the off frame).
    pub on_stop_frames: u64,
    /// Bytes written, everything included.
    pub bytes: u64,
    /// Setpoints outside their axis limits, clamped to them.
    pub clamped: u64,
    /// Values the offset pushed past the controller range, held at its edge.
    pub saturated: u64,
    /// Lateness statistics, seconds.
    pub lateness: Lateness,
    /// Wall time from the first frame to the last.
    pub elapsed: f64,
    /// Planned time of the last frame sent.
    pub planned_elapsed: f64,
    /// With `--verify`: what came back.
    pub replies: Option<Replies>,
    /// The port used.
    pub port: String,
    /// How the stream waited for its deadlines.
    pub pacing: Option<PacingReport>,
    /// What the on-stop action did, for the closing message.
    pub on_stop_done: String,
    /// With `--sim`: (commands decoded, frames rejected) by the simulator.
    pub simulator: Option<(u64, u64)>,
}

/// What `--verify` read back over a stream.
#[derive(Debug, Clone, Default)]
pub struct Replies {
    /// Position replies asked for (one per axis per frame).
    pub asked: u64,
    /// Replies asked for again after the first query got no good one.
    pub retried: u64,
    /// Replies that never came (after the retry).
    pub lost: u64,
    /// Replies rejected for a bad checksum (a retry may have made up for
    /// them).
    pub bad_checksums: u64,
    /// Per axis: name, largest |sent − read back| in controller units, and
    /// in axis units.
    pub tracking: Vec<(String, i64, f64)>,
}

/// How a stream waited for its deadlines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacingReport {
    /// It spun (from the start, or since a sleep woke up too late).
    pub spun: bool,
    /// `auto` switched from sleeping to spinning.
    pub switched: bool,
    /// The latest a sleep woke up.
    pub worst_wake: Duration,
}

impl std::fmt::Display for PacingReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.spun, self.switched) {
            (false, _) => write!(f, "slept"),
            (true, false) => write!(f, "spun"),
            (true, true) => write!(
                f,
                "spun after a sleep woke up {:.1} ms late",
                self.worst_wake.as_secs_f64() * 1e3
            ),
        }
    }
}

/// Lateness of frames against their deadlines, in a fixed-size histogram
/// (10 µs bins up to 1 s), so memory does not grow with the stream.
#[derive(Debug, Clone)]
pub struct Lateness {
    bins: Vec<u32>,
    count: u64,
    max: f64,
    sum: f64,
}

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            bins: vec![0; 100_001],
            count: 0,
            max: 0.0,
            sum: 0.0,
        }
    }
}

impl Lateness {
    const BIN: f64 = 10e-6;

    /// Adds one frame's lateness (seconds; early counts as 0).
    pub fn add(&mut self, late: f64) {
        let late = late.max(0.0);
        let i = ((late / Self::BIN) as usize).min(self.bins.len() - 1);
        if let Some(b) = self.bins.get_mut(i) {
            *b += 1;
        }
        self.count += 1;
        self.max = self.max.max(late);
        self.sum += late;
    }

    /// The `q` quantile (0–1) by nearest rank: the upper edge of the bin
    /// that holds the `⌈q·n⌉`-th smallest value, never above the largest
    /// value seen (which the top bin's edge can be).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let want = ((self.count as f64) * q.clamp(0.0, 1.0)).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &b) in self.bins.iter().enumerate() {
            seen += u64::from(b);
            if seen >= want {
                // The last bin holds everything past the histogram: its
                // values are known only by the max.
                if i + 1 == self.bins.len() {
                    return self.max;
                }
                return ((i as f64 + 1.0) * Self::BIN).min(self.max);
            }
        }
        self.max
    }

    /// Largest lateness seen.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Frames counted.
    pub fn count(&self) -> u64 {
        self.count
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "sent {} of {} frames ({} bytes) to {} in {:.3} s",
            self.frames, self.planned, self.bytes, self.port, self.elapsed
        )?;
        if self.on_stop_frames > 0 {
            writeln!(
                f,
                "on stop: {} more frames ({})",
                self.on_stop_frames, self.on_stop_done
            )?;
        }
        writeln!(
            f,
            "lateness: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; drift at the end {:+.3} ms",
            self.lateness.quantile(0.5) * 1e3,
            self.lateness.quantile(0.99) * 1e3,
            self.lateness.max() * 1e3,
            (self.elapsed - self.planned_elapsed) * 1e3
        )?;
        if let Some(p) = self.pacing {
            writeln!(f, "pacing: {p}")?;
        }
        if self.clamped > 0 {
            writeln!(
                f,
                "clamped: {} setpoints were outside their axis limits (held at min or max)",
                self.clamped
            )?;
        }
        if self.saturated > 0 {
            writeln!(
                f,
                "saturated: {} values were pushed past the controller range by the axis offset (held at out_min or out_max)",
                self.saturated
            )?;
        }
        if let Some(r) = &self.replies {
            writeln!(
                f,
                "replies: {} asked, {} lost, {} with a bad checksum, {} asked again",
                r.asked, r.lost, r.bad_checksums, r.retried
            )?;
            let parts: Vec<String> = r
                .tracking
                .iter()
                .map(|(n, u, e)| format!("{n} {e:.3} ({u})"))
                .collect();
            writeln!(
                f,
                "tracking error (max |sent − read back|, axis units (controller units), on the {} replies received): {}",
                r.asked - r.lost,
                parts.join(", ")
            )?;
        }
        if let Some((cmds, rejected)) = self.simulator {
            writeln!(
                f,
                "simulator: {cmds} commands decoded, {rejected} frames rejected"
            )?;
        }
        Ok(())
    }
}

/// An error that ends a stream, with what was sent.
#[derive(Debug)]
pub struct StreamError {
    /// What happened.
    pub error: anyhow::Error,
    /// What had been sent by then.
    pub summary: Summary,
}

fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&format!("{b:02X}"));
    }
    s
}

/// Opens a port by path, listing the ports there are if it does not exist.
pub fn open(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>> {
    if !std::path::Path::new(path).exists() {
        let ports = serialport::available_ports().unwrap_or_default();
        let names: Vec<String> = ports.into_iter().map(|p| p.port_name).collect();
        let avail = if names.is_empty() {
            "none found".to_string()
        } else {
            names.join(", ")
        };
        return Err(anyhow!("no such port {path} (available: {avail})"));
    }
    serialport::new(path, baud)
        .timeout(Duration::from_millis(100))
        .open()
        .with_context(|| format!("opening {path} at {baud} baud"))
}

/// How a stream waits for each frame's deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Pacing {
    /// Sleep, until a sleep wakes up too late (more than 1 ms, or half a
    /// frame period if that is shorter): spin from then on.
    #[default]
    Auto,
    /// Sleep to 200 µs before each deadline, then spin: the least CPU.
    Sleep,
    /// Spin to every deadline: one core busy throughout, and the most
    /// precise where sleeps wake up late (virtual machines, power saving).
    Spin,
}

/// Waits for deadlines the [`Pacing`] way, and remembers whether it spun.
#[derive(Debug)]
struct Pacer {
    spinning: bool,
    adapt: bool,
    /// An `Auto` sleep that wakes up later than this turns spinning on.
    too_late: Duration,
    /// The worst wake-up seen, for the summary.
    worst: Duration,
}

impl Pacer {
    /// Sleeps end this long before the deadline; the rest is spun.
    const SPIN: Duration = Duration::from_micros(200);

    fn new(pacing: Pacing, rate_hz: f64) -> Self {
        let half_period = Duration::from_secs_f64(0.5 / rate_hz);
        Pacer {
            spinning: pacing == Pacing::Spin,
            adapt: pacing == Pacing::Auto,
            too_late: half_period.min(Duration::from_millis(1)),
            worst: Duration::ZERO,
        }
    }

    fn wait_until(&mut self, due: Instant) {
        loop {
            let now = Instant::now();
            if now >= due {
                return;
            }
            let left = due - now;
            if !self.spinning && left > Self::SPIN {
                let want = left - Self::SPIN;
                std::thread::sleep(want);
                self.woke(now.elapsed().saturating_sub(want));
            } else {
                std::hint::spin_loop();
            }
        }
    }

    /// A sleep woke up `late` after the time asked.
    fn woke(&mut self, late: Duration) {
        self.worst = self.worst.max(late);
        if self.adapt && late > self.too_late {
            self.spinning = true;
        }
    }

    /// How it paced, for the summary.
    fn report(&self) -> PacingReport {
        PacingReport {
            spun: self.spinning,
            switched: self.spinning && self.adapt,
            worst_wake: self.worst,
        }
    }
}

/// What a logged frame is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Sent once before the motion (torque on).
    Preamble,
    /// A setpoint of the motion.
    Setpoint,
    /// The on-stop action's outputs-off frame.
    Off,
    /// A frame of the on-stop move home.
    Home,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Preamble => "preamble",
            Kind::Setpoint => "setpoint",
            Kind::Off => "off",
            Kind::Home => "home",
        }
    }
}

/// The `--log` table: one row per frame sent, every row of the same shape:
/// `scheduled_s, sent_s, <axis>…, bytes, kind`, and with `--verify`
/// `reply, <axis>_read…` (controller units; empty where no reply came).
struct Log {
    w: csv::Writer<std::fs::File>,
    axes: usize,
    verify: bool,
}

impl Log {
    fn create(path: &std::path::Path, axes: &[String], verify: bool) -> Result<Self> {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("creating log {}", path.display()))?;
        let mut h = vec!["scheduled_s".to_string(), "sent_s".to_string()];
        h.extend(axes.iter().cloned());
        h.push("bytes".into());
        h.push("kind".into());
        if verify {
            h.push("reply".into());
            h.extend(axes.iter().map(|a| format!("{a}_read")));
        }
        w.write_record(&h)?;
        w.flush()?;
        Ok(Log {
            w,
            axes: axes.len(),
            verify,
        })
    }

    fn row(
        &mut self,
        kind: Kind,
        scheduled: f64,
        sent: f64,
        values: Option<&[i32]>,
        bytes: &[u8],
        read: Option<&ReadBack>,
    ) -> Result<()> {
        let mut r = vec![format!("{scheduled:.6}"), format!("{sent:.6}")];
        match values {
            Some(v) => r.extend(v.iter().map(i32::to_string)),
            None => r.extend(std::iter::repeat_n(String::new(), self.axes)),
        }
        r.push(hex(bytes));
        r.push(kind.name().into());
        if self.verify {
            match read {
                Some(rb) => {
                    r.push(
                        match (rb.lost as usize, rb.bad_checksums + rb.retried) {
                            (0, 0) => "ok",
                            (0, _) => "ok when asked again",
                            (n, _) if n == self.axes => "lost",
                            _ => "partial",
                        }
                        .into(),
                    );
                    r.extend(
                        rb.values
                            .iter()
                            .map(|v| v.map_or(String::new(), |x| x.to_string())),
                    );
                }
                None => r.extend(std::iter::repeat_n(String::new(), self.axes + 1)),
            }
        }
        self.w.write_record(&r)?;
        self.w.flush()?;
        Ok(())
    }
}

/// After this many frames in a row with no position reply at all,
/// `--verify` takes the device for gone and ends the stream.
pub const MAX_MISSES: u32 = 10;

/// Where frames go: a port, or stdout for `--dry-run`.
enum Sink {
    Port {
        port: Box<dyn serialport::SerialPort>,
        path: String,
    },
    Print(std::io::StdoutLock<'static>),
}

/// The one tick loop's state: the stream, its dry run and the on-stop
/// action all send through it.
struct Ticker<'a> {
    motion: &'a Motion,
    wire: Wire,
    sink: Sink,
    log: Option<Log>,
    summary: Summary,
    pacer: Pacer,
    frame: Vec<u8>,
    verify: bool,
    misses: u32,
    bar: Option<indicatif::ProgressBar>,
    /// When the motion started (the first frame's deadline).
    t0: Instant,
}

/// A failure that ends the stream (exit 1): the port failed or vanished, or
/// the device stopped answering.
struct PortFailed(anyhow::Error);

impl<'a> Ticker<'a> {
    /// Sends `bytes` once, before the first setpoint.
    fn preamble(&mut self) -> Result<(), PortFailed> {
        let mut pre = Vec::new();
        self.wire.preamble(&mut pre).map_err(PortFailed)?;
        if pre.is_empty() {
            return Ok(());
        }
        self.put(&pre)
            .map_err(|e| PortFailed(e.context("sending the torque-on preamble")))?;
        self.summary.bytes += pre.len() as u64;
        if let Some(l) = self.log.as_mut() {
            l.row(Kind::Preamble, 0.0, 0.0, None, &pre, None)
                .map_err(PortFailed)?;
        }
        Ok(())
    }

    fn put(&mut self, bytes: &[u8]) -> Result<()> {
        match &mut self.sink {
            Sink::Port { port, .. } => port.write_all(bytes)?,
            Sink::Print(out) => writeln!(out, "preamble {}", hex(bytes))?,
        }
        Ok(())
    }

    /// Plays `ticks` (planned time, positions) as frames of `kind`, each due
    /// at `start + t`, until they run out or `interrupts` reaches
    /// `stop_at`. Returns whether it was interrupted.
    fn play(
        &mut self,
        kind: Kind,
        ticks: impl Iterator<Item = (f64, Vec<f64>)>,
        start: Instant,
        plan_offset: f64,
        interrupts: &AtomicU32,
        stop_at: u32,
    ) -> Result<bool, PortFailed> {
        let mut values = Vec::new();
        for (t, pos) in ticks {
            if interrupts.load(Ordering::Relaxed) >= stop_at {
                return Ok(true);
            }
            let mapped = self.wire.map(&pos);
            if kind == Kind::Setpoint {
                self.summary.clamped += mapped.iter().filter(|m| m.clamped).count() as u64;
                self.summary.saturated += mapped.iter().filter(|m| m.saturated).count() as u64;
            }
            values.clear();
            values.extend(mapped.iter().map(|m| m.value));
            self.frame.clear();
            self.wire
                .frame(&values, &mut self.frame)
                .map_err(PortFailed)?;
            let frame = std::mem::take(&mut self.frame);
            let sent = self.send(
                kind,
                plan_offset + t,
                start + Duration::from_secs_f64(t),
                &frame,
            );
            self.frame = frame;
            sent?;
            let read = if self.verify && kind == Kind::Setpoint {
                Some(self.read_back(&values))
            } else {
                None
            };
            let nothing = ReadBack {
                values: vec![None; values.len()],
                bad_checksums: 0,
                retried: 0,
                lost: values.len() as u32,
            };
            let logged = read.as_ref().map(|r| r.as_ref().unwrap_or(&nothing));
            if let Some(l) = self.log.as_mut() {
                l.row(
                    kind,
                    plan_offset + t,
                    self.summary.elapsed,
                    Some(&values),
                    &self.frame,
                    logged,
                )
                .map_err(PortFailed)?;
            }
            if let Some(Err(e)) = read {
                return Err(e);
            }
            if let Some(Ok(rb)) = read
                && rb.lost as usize == rb.values.len()
            {
                self.misses += 1;
                if self.misses >= MAX_MISSES {
                    let path = match &self.sink {
                        Sink::Port { path, .. } => path.as_str(),
                        Sink::Print(_) => "",
                    };
                    return Err(PortFailed(anyhow!(
                        "--verify: no position reply from {path} to {MAX_MISSES} frames in a row; is the controller powered, connected and at {} baud?",
                        self.wire.baud()
                    )));
                }
            } else {
                self.misses = 0;
            }
        }
        Ok(false)
    }

    /// Waits for `due` and writes one frame, counting it.
    fn send(
        &mut self,
        kind: Kind,
        planned: f64,
        due: Instant,
        frame: &[u8],
    ) -> Result<(), PortFailed> {
        let written = match &mut self.sink {
            Sink::Port { port, path } => {
                self.pacer.wait_until(due);
                port.write_all(frame).map_err(|e| {
                    anyhow!(
                        "{path} failed after {} of {} frames: {e}; the port is gone or the controller stopped answering",
                        self.summary.frames,
                        self.summary.planned
                    )
                })
            }
            Sink::Print(out) => writeln!(out, "{planned:.6} {}", hex(frame)).map_err(Into::into),
        };
        let sent = self.t0.elapsed().as_secs_f64();
        if matches!(self.sink, Sink::Port { .. }) {
            self.summary.pacing = Some(self.pacer.report());
            self.summary.elapsed = sent;
        }
        if let Err(e) = written {
            if let Some(b) = &self.bar {
                b.abandon();
            }
            return Err(PortFailed(e));
        }
        self.summary.bytes += frame.len() as u64;
        match kind {
            Kind::Setpoint => {
                if matches!(self.sink, Sink::Port { .. }) {
                    self.summary.lateness.add(sent - planned);
                }
                self.summary.frames += 1;
                self.summary.planned_elapsed = planned;
                if let Some(b) = &self.bar {
                    b.inc(1);
                }
            }
            _ => self.summary.on_stop_frames += 1,
        }
        Ok(())
    }

    /// `--verify` after one frame: reads positions back, counts what was
    /// lost, keeps the largest |sent − read| per axis.
    fn read_back(&mut self, sent: &[i32]) -> Result<ReadBack, PortFailed> {
        let Sink::Port { port, path } = &mut self.sink else {
            return Err(PortFailed(anyhow!("--verify needs a port")));
        };
        let rb = self.wire.read_back(port.as_mut()).map_err(|e| {
            PortFailed(e.context(format!("--verify: reading positions back from {path}")))
        })?;
        let r = self.summary.replies.get_or_insert_with(|| Replies {
            tracking: self
                .motion
                .axes
                .iter()
                .map(|a| (a.name.clone(), 0, 0.0))
                .collect(),
            ..Replies::default()
        });
        r.asked += rb.values.len() as u64;
        r.retried += u64::from(rb.retried);
        r.lost += u64::from(rb.lost);
        r.bad_checksums += u64::from(rb.bad_checksums);
        for (((tr, a), &s), v) in r
            .tracking
            .iter_mut()
            .zip(&self.motion.axes)
            .zip(sent)
            .zip(&rb.values)
        {
            if let Some(v) = v {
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

/// Streams `motion` as `opts` say. `interrupts` counts Ctrl-C presses: the
/// first stops the motion at the next frame and performs the on-stop
/// action, a second one cuts a move home short.
///
/// # Errors
/// A [`StreamError`] (exit code 1): the port could not be opened, failed or
/// vanished mid-stream, or the device stopped answering `--verify`.
/// Problems with the options themselves (an on-stop action or `--verify`
/// the protocol cannot do, a motion the line is too slow for) are plain
/// errors returned before anything is opened.
pub fn run(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<Result<Outcome, StreamError>> {
    let mut ctl = motion.controller.clone();
    ctl.baud = opts.baud;
    let wire = Wire::new(&ctl, &motion.axes, opts.rate_hz);
    if opts.on_stop == OnStop::Off && !wire.can_switch_off() {
        return Err(anyhow!(
            "--on-stop off: the {} protocol has no command that switches outputs off; use hold or home",
            ctl.protocol.name()
        ));
    }
    if opts.verify && !wire.can_verify() {
        return Err(anyhow!(
            "--verify: {} positions cannot be read back by this tool",
            ctl.protocol.name()
        ));
    }
    check_line(&wire, opts)?;
    let samples = motion
        .plan
        .samples(opts.rate_hz)
        .map_err(|e| anyhow!("sampling at {} Hz: {e}", opts.rate_hz))?;
    let planned = samples.len() as u64;
    let names: Vec<String> = motion.axes.iter().map(|a| a.name.clone()).collect();
    let mut summary = Summary {
        planned,
        on_stop_done: match opts.on_stop {
            OnStop::Hold => "hold".into(),
            OnStop::Off => "off".into(),
            OnStop::Home => "home".into(),
        },
        ..Summary::default()
    };

    // Everything that can fail before a byte is sent has been checked.
    let log = match &opts.log {
        Some(p) => Some(Log::create(p, &names, opts.verify)?),
        None => None,
    };
    let running = match (&opts.target, opts.dry_run) {
        (Target::Sim, false) => Some(sim::Running::start(
            sim::Device::of(&ctl, &motion.axes),
            opts.sim_record.as_deref(),
        )?),
        _ => None,
    };
    let sink = if opts.dry_run {
        summary.port = "(dry run)".into();
        Sink::Print(std::io::stdout().lock())
    } else {
        let path = match (&opts.target, &running) {
            (Target::Port(p), _) => p.clone(),
            (Target::Sim, Some(r)) => r.path.clone(),
            (Target::Sim, None) => String::new(),
        };
        summary.port = if running.is_some() {
            format!("simulated {} at {path}", ctl.protocol.name())
        } else {
            path.clone()
        };
        match open(&path, opts.baud) {
            Ok(port) => Sink::Port { port, path },
            Err(e) => return Ok(Err(StreamError { error: e, summary })),
        }
    };

    let bar = (opts.progress && !opts.dry_run).then(|| {
        let pb = indicatif::ProgressBar::new(planned);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames  {elapsed_precise} elapsed, {eta_precise} left",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    let mut tk = Ticker {
        motion,
        wire,
        sink,
        log,
        summary,
        pacer: Pacer::new(opts.pacing, opts.rate_hz),
        frame: Vec::with_capacity(256),
        verify: opts.verify,
        misses: 0,
        bar,
        t0: Instant::now(),
    };
    let outcome = stream_all(&mut tk, opts, samples, interrupts);
    if let Some(b) = &tk.bar {
        b.finish_and_clear();
    }
    // Wait until the last bytes are on the wire (tcdrain): closing the port
    // with output still queued can discard it.
    let drained = match &mut tk.sink {
        Sink::Port { port, path } => port
            .flush()
            .map_err(|e| anyhow!(e).context(format!("draining {path}"))),
        Sink::Print(out) => out.flush().map_err(Into::into),
    };
    let Ticker {
        mut summary, sink, ..
    } = tk;
    drop(sink);
    if let Some(r) = running {
        summary.simulator = r.stop().ok();
    }
    let res = outcome.and_then(|stopped| drained.map(|()| stopped).map_err(PortFailed));
    Ok(match res {
        Ok(true) => Ok(Outcome::Interrupted(summary)),
        Ok(false) => Ok(Outcome::Done(summary)),
        Err(PortFailed(error)) => Err(StreamError { error, summary }),
    })
}

/// The preamble, the motion, and on Ctrl-C the on-stop action. Returns
/// whether it was interrupted.
fn stream_all(
    tk: &mut Ticker<'_>,
    opts: &Options,
    samples: servoease::Samples<'_, f64, crate::plan::Plan>,
    interrupts: &AtomicU32,
) -> Result<bool, PortFailed> {
    tk.preamble()?;
    let t0 = Instant::now();
    tk.t0 = t0;
    let ticks = samples.map(|(t, s)| (t, s.iter().map(|x| x.pos).collect::<Vec<f64>>()));
    let stopped = tk.play(Kind::Setpoint, ticks, t0, 0.0, interrupts, 1)?;
    if !stopped {
        return Ok(false);
    }
    let from = tk.motion.plan.at(tk.summary.planned_elapsed);
    let at = tk.summary.planned_elapsed;
    match opts.on_stop {
        OnStop::Hold => {}
        OnStop::Off => {
            let mut bytes = Vec::new();
            tk.wire.off(&mut bytes).map_err(PortFailed)?;
            tk.send(Kind::Off, at, Instant::now(), &bytes)
                .map_err(|PortFailed(e)| {
                    PortFailed(e.context("sending the outputs-off command"))
                })?;
            let sent = tk.summary.elapsed;
            if let Some(l) = tk.log.as_mut() {
                l.row(Kind::Off, at, sent, None, &bytes, None)
                    .map_err(PortFailed)?;
            }
        }
        OnStop::Home => {
            let mv = home_move(tk.motion, &from).map_err(PortFailed)?;
            let n = tk.motion.axes.len();
            let ticks = mv
                .samples(opts.rate_hz)
                .map_err(|e| PortFailed(anyhow!("planning the move home: {e}")))?
                .map(|(t, s)| (t, s.iter().take(n).map(|x| x.pos).collect::<Vec<f64>>()));
            if tk.play(Kind::Home, ticks, Instant::now(), at, interrupts, 2)? {
                tk.summary.on_stop_done =
                    "home, cut short by a second Ctrl-C: holding where it was".into();
            }
        }
    }
    Ok(true)
}

/// A sine move from `from` to every axis's home over one second, longer if
/// the axes' limits ask for it.
fn home_move(
    motion: &Motion,
    from: &[f64],
) -> Result<servoease::Move<f64, AnyEase<f64>, { crate::plan::MAX_AXES }>> {
    let home: Vec<f64> = motion.axes.iter().map(|a| a.home).collect();
    let mut dur = 1.0f64;
    for ((a, &p0), &p1) in motion.axes.iter().zip(from).zip(&home) {
        let d = (p1 - p0).abs();
        // Sine ease: peak velocity π/2·d/T, peak acceleration π²/2·d/T².
        if let Some(v) = a.max_velocity {
            dur = dur.max(d * std::f64::consts::FRAC_PI_2 / v);
        }
        if let Some(acc) = a.max_acceleration {
            dur = dur.max((d * std::f64::consts::PI * std::f64::consts::PI / 2.0 / acc).sqrt());
        }
    }
    let pad = |v: &[f64]| -> [f64; crate::plan::MAX_AXES] {
        std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0))
    };
    servoease::Move::new(pad(from), pad(&home), dur, AnyEase::<f64>::Sine)
        .map_err(|e| anyhow!("planning the move home: {e}"))
}

/// Refuses a motion the serial line cannot carry: each tick's bytes (and
/// with `--verify` the queries, replies and reply delays) must fit in one
/// period at the baud rate.
fn check_line(wire: &Wire, opts: &Options) -> Result<()> {
    let use_ = wire.tick_bytes(opts.verify)?;
    let delay = wire.protocol().reply_delay();
    let need = use_.seconds(opts.baud, delay);
    let period = 1.0 / opts.rate_hz;
    if need > period {
        let fits = (1.0 / need).floor();
        let what = if opts.verify {
            format!(
                "{} bytes out and {} back, {} replies",
                use_.sent, use_.received, use_.replies
            )
        } else {
            format!("{} bytes", use_.sent)
        };
        return Err(anyhow!(
            "the serial line is too slow: each frame takes {what}, {:.3} ms at {} baud, and {} Hz leaves {:.3} ms; the highest rate that fits is {fits} Hz (lower rate_hz or --rate, or raise the baud rate)",
            need * 1e3,
            opts.baud,
            opts.rate_hz,
            period * 1e3
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::LineUse;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn percentiles_are_nearest_rank_and_never_above_the_max() {
        // The report's case: every frame 0.189 ms late, in the bin whose
        // upper edge is 0.190 ms.
        let mut l = Lateness::default();
        for _ in 0..1000 {
            l.add(189e-6);
        }
        assert_eq!(l.quantile(0.99), 189e-6);
        assert_eq!(l.quantile(0.5), 189e-6);
        // 1..=100 µs: by nearest rank, p50 is the 50th value (50 µs), p99
        // the 99th; each is reported as its 10 µs bin's upper edge.
        let mut l = Lateness::default();
        for k in 1..=100 {
            l.add(f64::from(k) * 1e-6);
        }
        assert!(
            (l.quantile(0.5) - 50e-6).abs() < 1e-12,
            "{}",
            l.quantile(0.5)
        );
        assert!((l.quantile(0.99) - 100e-6).abs() < 1e-12);
        assert_eq!(l.max(), 100.0 * 1e-6);
        assert!(l.quantile(0.5) <= l.quantile(0.99) && l.quantile(0.99) <= l.max());
        // Past the histogram (over 1 s): the max itself.
        let mut l = Lateness::default();
        l.add(2.5);
        assert_eq!(l.quantile(0.99), 2.5);
    }

    #[test]
    fn a_tick_on_the_line_takes_ten_bits_a_byte_and_the_reply_delays() {
        let u = LineUse {
            sent: 44,
            received: 0,
            replies: 0,
        };
        assert!((u.seconds(57_600, Duration::ZERO) - 440.0 / 57_600.0).abs() < 1e-15);
        let u = LineUse {
            sent: 64,
            received: 90,
            replies: 6,
        };
        let want = 1540.0 / 1_000_000.0 + 6.0 * 500e-6;
        assert!((u.seconds(1_000_000, Duration::from_micros(500)) - want).abs() < 1e-15);
    }

    #[test]
    fn auto_pacing_spins_once_a_sleep_wakes_up_too_late() {
        // 500 Hz: half a period is 1 ms, the bound.
        let mut p = Pacer::new(Pacing::Auto, 500.0);
        p.woke(MS * 9 / 10);
        assert!(!p.spinning && p.report().to_string() == "slept");
        p.woke(MS * 3 / 2);
        assert!(p.spinning);
        assert_eq!(
            p.report().to_string(),
            "spun after a sleep woke up 1.5 ms late"
        );
        // 2 kHz: half a period, 0.25 ms, is the tighter bound.
        let mut p = Pacer::new(Pacing::Auto, 2000.0);
        p.woke(MS * 3 / 10);
        assert!(p.spinning);
        // 50 Hz: 1 ms still, not half of 20 ms.
        let mut p = Pacer::new(Pacing::Auto, 50.0);
        p.woke(MS * 11 / 10);
        assert!(p.spinning);
    }

    #[test]
    fn sleep_and_spin_pacing_never_change() {
        let mut p = Pacer::new(Pacing::Sleep, 500.0);
        p.woke(MS * 50);
        assert!(!p.spinning && p.report().to_string() == "slept");
        let p = Pacer::new(Pacing::Spin, 500.0);
        assert!(p.spinning && p.report().to_string() == "spun");
    }

    #[test]
    fn waiting_never_returns_before_the_deadline() {
        for pacing in [Pacing::Auto, Pacing::Sleep, Pacing::Spin] {
            let mut p = Pacer::new(pacing, 500.0);
            let start = Instant::now();
            for k in 1..=5u32 {
                let due = start + MS * 2 * k;
                p.wait_until(due);
                assert!(Instant::now() >= due, "{pacing:?}");
            }
        }
    }
}
