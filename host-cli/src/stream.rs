//! Real-time streaming of a plan to a controller over a serial port.

use crate::controller::{OnStop, Wire};
use crate::motion::Motion;
use crate::sim;
use anyhow::{Context, Result, anyhow};
use servoease::{AnyEase, Profile};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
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
    /// Frames sent.
    pub frames: u64,
    /// Frames planned.
    pub planned: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Setpoints clamped by the axis limits.
    pub clamped: u64,
    /// Lateness statistics, seconds.
    pub lateness: Lateness,
    /// Wall time from the first frame to the last.
    pub elapsed: f64,
    /// Planned time of the last frame sent.
    pub planned_elapsed: f64,
    /// Max |commanded − read back| per axis, user units, with `--verify`.
    pub tracking: Option<Vec<(String, f64)>>,
    /// The port used.
    pub port: String,
    /// How the stream waited for its deadlines.
    pub pacing: Option<PacingReport>,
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

    /// The `q` quantile (0–1), to the bin's upper edge.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let want = ((self.count as f64) * q).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &b) in self.bins.iter().enumerate() {
            seen += u64::from(b);
            if seen >= want {
                return (i as f64 + 1.0) * Self::BIN;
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
                "clamped: {} setpoints were outside their axis limits",
                self.clamped
            )?;
        }
        if let Some(t) = &self.tracking {
            let parts: Vec<String> = t.iter().map(|(n, e)| format!("{n} {e:.3}")).collect();
            writeln!(
                f,
                "tracking error (max |commanded − read back|): {}",
                parts.join(", ")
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

struct Log {
    w: csv::Writer<std::fs::File>,
}

impl Log {
    fn create(path: &PathBuf, axes: &[String]) -> Result<Self> {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("creating log {}", path.display()))?;
        let mut h = vec!["scheduled_s".to_string(), "sent_s".to_string()];
        h.extend(axes.iter().cloned());
        h.push("bytes".into());
        w.write_record(&h)?;
        w.flush()?;
        Ok(Log { w })
    }

    fn row(&mut self, scheduled: f64, sent: f64, values: &[i32], bytes: &[u8]) -> Result<()> {
        let mut r = vec![format!("{scheduled:.6}"), format!("{sent:.6}")];
        r.extend(values.iter().map(i32::to_string));
        r.push(hex(bytes));
        self.w.write_record(&r)?;
        self.w.flush()?;
        Ok(())
    }
}

/// Streams `motion` as `opts` say. `interrupted` is set by the Ctrl-C
/// handler.
///
/// # Errors
/// A [`StreamError`] (exit code 1): the port could not be opened, or failed
/// or vanished mid-stream. Problems with the options themselves (an on-stop
/// action or `--verify` the protocol cannot do) are plain errors returned
/// before anything is opened.
pub fn run(
    motion: &Motion,
    opts: &Options,
    interrupted: &AtomicBool,
) -> Result<Result<Outcome, StreamError>> {
    let wire = Wire::new(&motion.controller, &motion.axes, opts.rate_hz);
    if opts.on_stop == OnStop::Off && !wire.can_switch_off() {
        return Err(anyhow!(
            "--on-stop off: the {} protocol has no command that switches outputs off; use hold or home",
            motion.controller.protocol.name()
        ));
    }
    if opts.verify && !wire.can_verify() {
        return Err(anyhow!(
            "--verify: {} positions cannot be read back by this tool",
            motion.controller.protocol.name()
        ));
    }
    let plan = &motion.plan;
    let samples = plan
        .samples(opts.rate_hz)
        .map_err(|e| anyhow!("sampling at {} Hz: {e}", opts.rate_hz))?;
    let planned = samples.len() as u64;
    let names: Vec<String> = motion.axes.iter().map(|a| a.name.clone()).collect();
    let mut summary = Summary {
        planned,
        ..Summary::default()
    };

    if opts.dry_run {
        let mut out = std::io::stdout().lock();
        let mut pre = Vec::new();
        wire.preamble(&mut pre)?;
        if !pre.is_empty() {
            writeln!(out, "preamble {}", hex(&pre))?;
        }
        let mut frame = Vec::new();
        for (t, s) in samples {
            encode_tick(&wire, &s, &mut summary, &mut frame)?;
            writeln!(out, "{t:.6} {}", hex(&frame))?;
            summary.frames += 1;
            summary.bytes += frame.len() as u64;
        }
        summary.port = "(dry run)".into();
        return Ok(Ok(Outcome::Done(summary)));
    }

    // Everything that can fail before a byte is sent has been checked.
    let mut log = match &opts.log {
        Some(p) => Some(Log::create(p, &names)?),
        None => None,
    };
    let running = match &opts.target {
        Target::Sim => Some(sim::Running::start(
            motion.controller.protocol,
            motion.controller.maestro_crc,
            opts.sim_record.as_deref(),
        )?),
        Target::Port(_) => None,
    };
    let path = match (&opts.target, &running) {
        (Target::Port(p), _) => p.clone(),
        (Target::Sim, Some(r)) => r.path.clone(),
        (Target::Sim, None) => String::new(),
    };
    summary.port = if running.is_some() {
        format!("simulated {} at {path}", motion.controller.protocol.name())
    } else {
        path.clone()
    };
    let mut port = match open(&path, opts.baud) {
        Ok(p) => p,
        Err(e) => return Ok(Err(StreamError { error: e, summary })),
    };

    let bar = opts.progress.then(|| {
        let pb = indicatif::ProgressBar::new(planned);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames  {elapsed_precise} elapsed, {eta_precise} left",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });

    let mut tracking: Option<Vec<f64>> = opts.verify.then(|| vec![0.0; names.len()]);
    let mut last_positions: Vec<f64> = plan.start().to_vec();
    let mut frame = Vec::with_capacity(256);
    let fail = |e: anyhow::Error, summary: Summary| -> Result<Result<Outcome, StreamError>> {
        Ok(Err(StreamError { error: e, summary }))
    };

    let mut pre = Vec::new();
    wire.preamble(&mut pre)?;
    if !pre.is_empty() {
        if let Err(e) = port.write_all(&pre) {
            return fail(anyhow!(e).context(format!("writing to {path}")), summary);
        }
        summary.bytes += pre.len() as u64;
    }

    let mut pacer = Pacer::new(opts.pacing, opts.rate_hz);
    let t0 = Instant::now();
    let mut stopped = false;
    for (t, s) in samples {
        if interrupted.load(Ordering::Relaxed) {
            stopped = true;
            break;
        }
        let due = t0 + Duration::from_secs_f64(t);
        let (pos, values) = encode_tick(&wire, &s, &mut summary, &mut frame)?;
        pacer.wait_until(due);
        let res = port.write_all(&frame);
        let sent = t0.elapsed().as_secs_f64();
        summary.pacing = Some(pacer.report());
        if let Err(e) = res {
            if let Some(b) = &bar {
                b.abandon();
            }
            summary.elapsed = sent;
            return fail(
                anyhow!(
                    "{path} failed after {} of {} frames: {e}; the port is gone or the controller stopped answering",
                    summary.frames,
                    planned
                ),
                summary,
            );
        }
        summary.lateness.add(sent - t);
        summary.frames += 1;
        summary.bytes += frame.len() as u64;
        summary.elapsed = sent;
        summary.planned_elapsed = t;
        last_positions = pos.clone();
        if let Some(l) = log.as_mut() {
            l.row(t, sent, &values, &frame)?;
        }
        if let Some(b) = &bar {
            b.inc(1);
        }
        if let Some(errs) = tracking.as_mut() {
            match verify_once(&wire, port.as_mut(), &motion.axes, &pos) {
                Ok(e) => {
                    for (m, x) in errs.iter_mut().zip(e) {
                        *m = m.max(x);
                    }
                }
                Err(e) => {
                    return fail(
                        e.context(format!("--verify: reading positions back from {path}")),
                        summary,
                    );
                }
            }
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    summary.tracking = tracking.map(|e| names.iter().cloned().zip(e).collect());

    if stopped
        && let Err(e) = on_stop(
            motion,
            &wire,
            opts,
            port.as_mut(),
            &last_positions,
            &mut summary,
            log.as_mut(),
        )
    {
        return fail(e, summary);
    }
    // Wait until the last bytes are on the wire (tcdrain): closing the port
    // with output still queued can discard it.
    if let Err(e) = port.flush() {
        return fail(anyhow!(e).context(format!("draining {path}")), summary);
    }
    drop(port);
    if let Some(r) = running {
        let _ = r.stop();
    }
    Ok(Ok(if stopped {
        Outcome::Interrupted(summary)
    } else {
        Outcome::Done(summary)
    }))
}

/// One tick: positions of `samples`, mapped (clamps counted in `summary`),
/// encoded into `frame`. Returns the positions and controller values.
fn encode_tick(
    wire: &Wire,
    samples: &[servoease::Sample<f64>],
    summary: &mut Summary,
    frame: &mut Vec<u8>,
) -> Result<(Vec<f64>, Vec<i32>)> {
    let pos: Vec<f64> = samples.iter().map(|x| x.pos).collect();
    let mapped = wire.map(&pos);
    summary.clamped += mapped.iter().filter(|m| m.clamped).count() as u64;
    let values: Vec<i32> = mapped.iter().map(|m| m.value).collect();
    frame.clear();
    wire.frame(&values, frame)?;
    Ok((pos, values))
}

/// How long `--verify` waits for a position reply.
const VERIFY_TIMEOUT: Duration = Duration::from_millis(500);

/// Sends the position query and returns |commanded − read| per axis.
fn verify_once(
    wire: &Wire,
    port: &mut dyn serialport::SerialPort,
    axes: &[crate::motion::Axis],
    commanded: &[f64],
) -> Result<Vec<f64>> {
    let mut q = Vec::new();
    let want = wire.query(&mut q)?;
    port.write_all(&q)?;
    let mut reply = vec![0u8; want];
    // Generous: a host that stalls (a busy or virtual machine) must not
    // fail the stream; a vanished port fails at once on the write anyway.
    port.set_timeout(VERIFY_TIMEOUT)?;
    port.read_exact(&mut reply)
        .with_context(|| format!("no complete reply within {} ms", VERIFY_TIMEOUT.as_millis()))?;
    let read = wire.parse_reply(&reply)?;
    Ok(axes
        .iter()
        .zip(read)
        .zip(commanded)
        .map(|((a, r), &c)| (a.calibration.unmap(r) - c).abs())
        .collect())
}

fn on_stop(
    motion: &Motion,
    wire: &Wire,
    opts: &Options,
    port: &mut dyn serialport::SerialPort,
    from: &[f64],
    summary: &mut Summary,
    mut log: Option<&mut Log>,
) -> Result<()> {
    let mut bytes = Vec::new();
    match opts.on_stop {
        OnStop::Hold => return Ok(()),
        OnStop::Off => {
            wire.off(&mut bytes)?;
            port.write_all(&bytes)
                .context("sending the outputs-off command")?;
            summary.bytes += bytes.len() as u64;
            if let Some(l) = log.as_mut() {
                l.row(summary.planned_elapsed, summary.elapsed, &[], &bytes)?;
            }
        }
        OnStop::Home => {
            // A sine move home over one second (longer if the limits ask),
            // streamed at the same rate.
            let home: Vec<f64> = motion.axes.iter().map(|a| a.home).collect();
            let mut dur = 1.0f64;
            for ((a, &p0), &p1) in motion.axes.iter().zip(from).zip(&home) {
                let d = (p1 - p0).abs();
                if let Some(v) = a.max_velocity {
                    dur = dur.max(d * std::f64::consts::FRAC_PI_2 / v);
                }
                if let Some(acc) = a.max_acceleration {
                    dur = dur
                        .max((d * std::f64::consts::PI * std::f64::consts::PI / 2.0 / acc).sqrt());
                }
            }
            let pad = |v: &[f64]| -> [f64; crate::plan::MAX_AXES] {
                std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0))
            };
            let mv = servoease::Move::new(pad(from), pad(&home), dur, AnyEase::<f64>::Sine)
                .map_err(|e| anyhow!("planning the move home: {e}"))?;
            let mut pacer = Pacer::new(opts.pacing, opts.rate_hz);
            let t0 = Instant::now();
            for (t, s) in mv.samples(opts.rate_hz).map_err(|e| anyhow!("{e}"))? {
                let pos: Vec<f64> = s.iter().take(motion.axes.len()).map(|x| x.pos).collect();
                let values: Vec<i32> = wire.map(&pos).iter().map(|m| m.value).collect();
                bytes.clear();
                wire.frame(&values, &mut bytes)?;
                pacer.wait_until(t0 + Duration::from_secs_f64(t));
                port.write_all(&bytes).context("sending the move home")?;
                summary.bytes += bytes.len() as u64;
                if let Some(l) = log.as_mut() {
                    l.row(
                        summary.planned_elapsed + t,
                        summary.elapsed + t0.elapsed().as_secs_f64(),
                        &values,
                        &bytes,
                    )?;
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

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
