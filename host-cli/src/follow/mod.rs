//! `servoease follow`: the axes of a motion file track targets that come
//! live (stdin, UDP) or from a file of timed targets, through the core's
//! [`Tracker`], streamed as `stream` streams, or replayed (`--dry-run`)
//! as CSV.
//!
//! Timing: tick `k` is at `t = k / rate`. Tick 0 is where the axes start.
//! A line without `t` takes effect at the first tick after it arrives, a
//! line with `t` at the first tick at or after `t` (never tick 0): the
//! tracker replans from the previous tick's state, so that tick's
//! setpoint is the first to move towards it (ruckig's online semantics).

pub mod input;

use crate::motion::Motion;
use crate::stream::{self, Lateness, Outcome, StreamError};
use anyhow::{Result, anyhow};
use input::{Event, Line, Source};
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use std::collections::VecDeque;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::time::Instant;

/// Axes a tracker here carries; a file with more is refused.
pub const MAX_AXES: usize = 16;

/// How `follow` runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where targets come from.
    pub input: Source,
    /// A bad live line ends the run (after the on-stop action).
    pub strict: bool,
    /// How the axes arrive together.
    pub sync: Sync,
    /// Streaming: target, rate, verify, log, on-stop, dry run.
    pub stream: stream::Options,
    /// `--plot` of a dry run.
    pub plot: Option<std::path::PathBuf>,
}

/// What the targets did, for the summary.
#[derive(Debug, Default)]
pub struct Report {
    /// Lines taken.
    pub received: u64,
    /// Lines reported and skipped.
    pub skipped: u64,
    /// Target positions or velocities the tracker clamped.
    pub clamped: u32,
    /// From a target's arrival (or its `t`) to the first setpoint moving
    /// towards it, seconds.
    pub latency: Lateness,
    /// Per axis: name, peak |v|, |a|, |j| sent, and the limits.
    pub peaks: Vec<(String, [f64; 3], [Option<f64>; 3])>,
    /// Feed holds (each brought the axes to rest until resumed).
    pub holds: u32,
    /// Axes that started where `--verify` read them (the rest at home).
    pub started_at: usize,
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "targets: {} received, {} skipped, {} clamped",
            self.received, self.skipped, self.clamped
        )?;
        if self.started_at > 0 {
            writeln!(
                f,
                "start: {} axes where --verify read them",
                self.started_at
            )?;
        }
        if self.holds > 0 {
            writeln!(
                f,
                "feed hold: {} (the targets that came meanwhile were taken on resume)",
                self.holds
            )?;
        }
        if self.latency.count() > 0 {
            writeln!(
                f,
                "latency to the first setpoint moving towards a target: p50 {:.1} ms, p99 {:.1} ms",
                1e3 * self.latency.quantile(0.5),
                1e3 * self.latency.quantile(0.99)
            )?;
        }
        for (name, p, lim) in &self.peaks {
            let show = |x: f64, l: Option<f64>| match l {
                Some(l) => format!("{x:.3} (limit {l})"),
                None => format!("{x:.3}"),
            };
            writeln!(
                f,
                "  {name}: peak velocity {}, acceleration {}, jerk {}",
                show(p[0], lim[0]),
                show(p[1], lim[1]),
                show(p[2], lim[2])
            )?;
        }
        Ok(())
    }
}

/// Input line `n`, bad for `what`: said and counted as skipped; with
/// `strict`, the run's end (`fatal`; the caller stops).
pub(crate) fn bad_line(
    n: u64,
    what: &str,
    strict: bool,
    report: &mut Report,
    fatal: &mut Option<String>,
) {
    report.skipped += 1;
    if strict {
        crate::say!("servoease: input line {n}: {what}");
        *fatal = Some(format!("input line {n}: {what} (--strict)"));
    } else {
        crate::say!("servoease: input line {n}: {what}; skipped");
    }
}

/// The tracker's limits from the file's axes.
///
/// # Errors
/// An axis without `max_velocity` or `max_acceleration`, or too many axes.
pub fn limits(m: &Motion) -> Result<Vec<AxisLimits<f64>>> {
    if m.axes.len() > MAX_AXES {
        return Err(anyhow!(
            "{}: {} axes; follow tracks at most {MAX_AXES}",
            m.file.display(),
            m.axes.len()
        ));
    }
    m.axes
        .iter()
        .map(|a| {
            let (Some(v), Some(acc)) = (a.max_velocity, a.max_acceleration) else {
                return Err(anyhow!(
                    "{}: axis \"{}\" needs max_velocity and max_acceleration (and optionally max_jerk) to follow targets",
                    m.file.display(),
                    a.name
                ));
            };
            AxisLimits::new(a.min, a.max, v, acc, a.max_jerk)
                .map_err(|e| anyhow!("{}: axis \"{}\": {e}", m.file.display(), a.name))
        })
        .collect()
}

/// The tick loop over a tracker: takes lines as they come, steps, and
/// yields one setpoint per tick until the input has ended and every axis
/// rests at its last target.
pub struct Live<'a> {
    tracker: Tracker<f64, MAX_AXES>,
    n: usize,
    rate: f64,
    rx: Receiver<Event>,
    queue: VecDeque<(u64, Instant, Line)>,
    k: u64,
    start: Option<Instant>,
    ended: bool,
    /// Set when the run must end: a fatal line (`--strict`) or a failed
    /// input. Also counted in `interrupts` so the stream stops.
    pub fatal: Option<String>,
    strict: bool,
    interrupts: &'a AtomicU32,
    last_t: f64,
    /// Targets waiting for their first setpoint: (arrival or due, axes).
    waiting: Vec<(f64, Vec<usize>)>,
    prev: Vec<servoease::Sample<f64>>,
    report: Report,
    /// The last target set, for `--plot`: (t, position per axis).
    pub targets: Vec<(f64, Vec<(usize, f64)>)>,
    /// `--dry-run`: every line is there at the start (a file).
    replay: bool,
    /// Feed-hold requests: odd while held.
    feed: Arc<AtomicU32>,
    held: bool,
    /// The target the input asks for (the tracker's own while not held).
    wanted: Target<f64, MAX_AXES>,
    /// A stop (Ctrl-C, a fatal line, a failed input): the axes are being
    /// brought to rest, then the iteration ends.
    stopping: bool,
    /// Kept up to date for a watcher ([`run_from`]).
    sent: Option<Arc<std::sync::Mutex<Sent>>>,
}

impl<'a> Live<'a> {
    /// A tracker for `m`'s axes, at home, at `opts`' rate and sync,
    /// taking lines from `rx`. `replay`: a dry run of a file (every line
    /// there at the start, times from `t`, no feed hold).
    ///
    /// # Errors
    /// As [`limits`]; a home outside an axis's bounds.
    pub fn new(
        m: &Motion,
        opts: &Options,
        rx: Receiver<Event>,
        interrupts: &'a AtomicU32,
        replay: bool,
    ) -> Result<Self> {
        let (rate, sync, strict) = (opts.stream.rate_hz, opts.sync, opts.strict);
        let feed = if replay {
            Arc::default()
        } else {
            Arc::clone(&opts.stream.feed_hold)
        };
        let lim = limits(m)?;
        let n = lim.len();
        // Axes past the file's stay at rest at 0 and take no part.
        let idle = AxisLimits::new(0.0, 0.0, 1.0, 1.0, None)?;
        let all: [AxisLimits<f64>; MAX_AXES] =
            std::array::from_fn(|k| lim.get(k).copied().unwrap_or(idle));
        let start: [f64; MAX_AXES] = std::array::from_fn(|k| m.axes.get(k).map_or(0.0, |a| a.home));
        let tracker = Tracker::new(all, rate, sync, start)
            .map_err(|e| anyhow!("starting the tracker at home: {e}"))?;
        Ok(Live {
            wanted: *tracker.target(),
            feed,
            held: false,
            stopping: false,
            prev: tracker.state().iter().take(n).copied().collect(),
            tracker,
            n,
            rate,
            rx,
            queue: VecDeque::new(),
            k: 0,
            start: None,
            ended: false,
            fatal: None,
            strict,
            interrupts,
            last_t: 0.0,
            waiting: Vec::new(),
            report: Report {
                peaks: peaks(m),
                ..Report::default()
            },
            targets: Vec::new(),
            replay,
            sent: None,
        })
    }

    /// Tells the watcher, if any, what tick `self.k` sent.
    fn publish(&self, t: f64, state: &[servoease::Sample<f64>]) {
        let Some(sent) = &self.sent else { return };
        let mut w = sent
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        w.t = t;
        w.ticks = self.k;
        w.position.clear();
        w.position.extend(state.iter().take(self.n).map(|s| s.pos));
        w.velocity.clear();
        w.velocity.extend(state.iter().take(self.n).map(|s| s.vel));
        w.settled = self.tracker.is_settled();
    }

    /// The report so far.
    pub fn report(&self) -> &Report {
        &self.report
    }

    fn bad(&mut self, n: u64, what: &str) {
        bad_line(n, what, self.strict, &mut self.report, &mut self.fatal);
        if self.fatal.is_some() {
            self.interrupts.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Takes everything that has arrived.
    fn drain(&mut self) {
        loop {
            match self.rx.try_recv() {
                Ok(Event::Line(n, at, Ok(line))) => {
                    if let Some(t) = line.t {
                        if t < self.last_t {
                            let last = self.last_t;
                            self.bad(
                                n,
                                &format!(
                                    "\"t\": {t} goes back in time (an earlier line says {last})"
                                ),
                            );
                            continue;
                        }
                        self.last_t = t;
                    }
                    self.queue.push_back((n, at, line));
                }
                Ok(Event::Line(n, _, Err(e))) => self.bad(n, &e),
                Ok(Event::End) | Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.ended = true;
                    return;
                }
                Ok(Event::Failed(e)) => {
                    self.fatal = Some(e);
                    self.ended = true;
                    self.interrupts.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => return,
            }
        }
    }

    /// Sets every queued line due by `t` (seconds from the start).
    fn apply(&mut self, t: f64, now: f64) {
        let mut target = self.wanted;
        let mut changed = false;
        while let Some((_, at, line)) = self.queue.front() {
            if line.t.is_some_and(|due| due > t + 1e-9 / self.rate) {
                break;
            }
            let arrived = match (self.start, line.t) {
                (_, Some(due)) if self.replay => due,
                (Some(s), due) => at
                    .saturating_duration_since(s)
                    .as_secs_f64()
                    .max(due.unwrap_or(0.0)),
                (None, due) => due.unwrap_or(0.0),
            };
            for (k, p) in &line.to {
                if let (Some(tp), Some(tv)) =
                    (target.position.get_mut(*k), target.velocity.get_mut(*k))
                {
                    *tp = *p;
                    *tv = 0.0;
                }
            }
            for (k, v) in &line.velocity {
                if let Some(tv) = target.velocity.get_mut(*k) {
                    *tv = *v;
                }
            }
            self.targets.push((t, line.to.clone()));
            self.waiting
                .push((arrived.min(now), line.to.iter().map(|(k, _)| *k).collect()));
            self.report.received += 1;
            changed = true;
            self.queue.pop_front();
        }
        if changed {
            self.wanted = target;
            if !self.held && self.tracker.set_target(&target).is_ok() {
                self.report.clamped = self.tracker.clamped();
            }
        }
    }

    /// A stop or a feed hold asked for since the last tick: brings the
    /// axes to rest ([`Tracker::halt`]); a resume sets the input's target
    /// again.
    fn requests(&mut self) {
        let stop = self.interrupts.load(Ordering::Relaxed) > 0 || self.fatal.is_some();
        if stop && !self.stopping {
            self.stopping = true;
            self.tracker.halt();
        }
        if self.stopping {
            return;
        }
        let held = self.feed.load(Ordering::Relaxed) % 2 == 1;
        if held == self.held {
            return;
        }
        self.held = held;
        if held {
            self.report.holds += 1;
            self.tracker.halt();
        } else if self.tracker.set_target(&self.wanted).is_ok() {
            self.report.clamped = self.tracker.clamped();
        }
    }
}

impl stream::Live for Live<'_> {
    fn start_at(&mut self, found: &[Option<f64>]) {
        let mut state = *self.tracker.state();
        let axes = state.iter_mut().zip(self.tracker.limits()).zip(found);
        for (k, ((s, l), f)) in axes.enumerate() {
            let Some(p) = *f else { continue };
            let at = p.clamp(l.min(), l.max());
            if at != p {
                let name = self.report.peaks.get(k).map_or("?", |x| x.0.as_str());
                crate::say!(
                    "servoease: {name} reads {p:.3}, outside [{}, {}]: it starts from {at}",
                    l.min(),
                    l.max()
                );
            }
            *s = servoease::Sample::at_rest(at);
        }
        if self.tracker.set_state(state).is_ok() {
            self.prev = state.iter().take(self.n).copied().collect();
            // Until a target comes, the axes stay where they were found.
            self.wanted = servoease::track::Target::at(state.map(|s| s.pos));
            let _ = self.tracker.set_target(&self.wanted);
            self.report.started_at = found.iter().filter(|f| f.is_some()).count();
        }
    }
}

impl Iterator for Live<'_> {
    type Item = stream::Setpoint;

    fn next(&mut self) -> Option<stream::Setpoint> {
        let start = *self.start.get_or_insert_with(Instant::now);
        let t = self.k as f64 / self.rate;
        if self.k == 0 {
            self.k = 1;
            let state = *self.tracker.state();
            self.publish(0.0, &state);
            return Some((0.0, self.prev.iter().map(|s| s.pos).collect()));
        }
        if !self.replay {
            // Take the lines as late as the tick allows: a line that comes
            // before this tick's deadline (less a margin for the replan
            // and the pacer) moves this tick's setpoint.
            let margin = (0.25 / self.rate).min(0.002);
            let due = start + std::time::Duration::from_secs_f64((t - margin).max(0.0));
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
        self.drain();
        let now = if self.replay {
            t
        } else {
            start.elapsed().as_secs_f64().max(t)
        };
        self.requests();
        if self.stopping {
            if self.tracker.is_settled() {
                return None;
            }
        } else {
            self.apply(t, now);
            if self.ended && self.queue.is_empty() && !self.held && self.tracker.is_settled() {
                return None;
            }
        }
        let dt = self.tracker.period();
        let state = *self.tracker.step();
        // Latency: a target's first setpoint is this one.
        for (arrived, _) in self.waiting.drain(..) {
            self.report.latency.add((t - arrived).max(0.0));
        }
        for ((s, prev), peak) in state
            .iter()
            .zip(self.prev.iter_mut())
            .zip(self.report.peaks.iter_mut())
        {
            let j = (s.acc - prev.acc) / dt;
            peak.1[0] = peak.1[0].max(s.vel.abs());
            peak.1[1] = peak.1[1].max(s.acc.abs());
            peak.1[2] = peak.1[2].max(j.abs());
            *prev = *s;
        }
        self.k += 1;
        self.publish(t, &state);
        Some((t, state.iter().take(self.n).map(|s| s.pos).collect()))
    }
}

/// `follow --dry-run`: the setpoints of a file of timed targets as CSV on
/// `out`, and with `plot` an SVG of them.
///
/// # Errors
/// A line of the file without `t` (a replay needs the time of each), and
/// any error of the file ([`input::file`]): nothing is written then. A
/// failed write, or plot (after the rows).
pub fn replay(m: &Motion, opts: &Options, out: &mut dyn Write) -> Result<Report> {
    let Source::File(path) = &opts.input else {
        return Err(anyhow!(
            "--dry-run replays a file of timed targets: give --input PATH (stdin and UDP are live)"
        ));
    };
    let lines = input::file(path, &names(m)).map_err(|e| anyhow!(e))?;
    if let Some((n, _)) = lines.iter().find(|(_, l)| l.t.is_none()) {
        return Err(anyhow!(
            "{}:{n}: has no \"t\": a dry run replays timed targets (add \"t\": SECONDS to each line)",
            path.display()
        ));
    }
    let (tx, rx) = channel();
    let now = Instant::now();
    for (n, line) in lines {
        let _ = tx.send(Event::Line(n, now, Ok(line)));
    }
    let _ = tx.send(Event::End);
    let stop = AtomicU32::new(0);
    let mut live = Live::new(m, opts, rx, &stop, true)?;
    // Rows go out as they are computed (as `plan`'s do): the file was
    // checked whole before, and memory does not grow with the replay.
    write!(out, "t")?;
    for a in &m.axes {
        write!(out, ",{}", a.name)?;
    }
    writeln!(out)?;
    let mut rows = Vec::new();
    for (t, pos) in live.by_ref() {
        write!(out, "{t}")?;
        for p in &pos {
            write!(out, ",{p}")?;
        }
        writeln!(out)?;
        if opts.plot.is_some() {
            rows.push((t, pos));
        }
    }
    if let Some(p) = &opts.plot {
        plot(m, &rows, &live.targets, p)?;
    }
    Ok(std::mem::take(&mut live.report))
}

/// Every axis's name, no peaks yet, and its limits.
fn peaks(m: &Motion) -> Vec<(String, [f64; 3], [Option<f64>; 3])> {
    m.axes
        .iter()
        .map(|a| {
            (
                a.name.clone(),
                [0.0; 3],
                [a.max_velocity, a.max_acceleration, a.max_jerk],
            )
        })
        .collect()
}

fn names(m: &Motion) -> Vec<String> {
    m.axes.iter().map(|a| a.name.clone()).collect()
}

/// The setpoints per axis as lines and the targets as points, one panel
/// per axis.
fn plot(
    m: &Motion,
    rows: &[(f64, Vec<f64>)],
    targets: &[(f64, Vec<(usize, f64)>)],
    path: &std::path::Path,
) -> Result<()> {
    use plotters::prelude::*;
    let n = m.axes.len().max(1);
    let root = SVGBackend::new(path, (900, 220 * n as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_end = rows.last().map_or(1.0, |r| r.0).max(1e-3);
    for (k, (area, axis)) in root.split_evenly((n, 1)).iter().zip(&m.axes).enumerate() {
        let mut c = ChartBuilder::on(area)
            .caption(&axis.name, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(48)
            .build_cartesian_2d(0.0..t_end, axis.min..axis.max)?;
        c.configure_mesh().x_desc("t (s)").draw()?;
        c.draw_series(LineSeries::new(
            rows.iter().filter_map(|(t, p)| p.get(k).map(|&x| (*t, x))),
            &BLUE,
        ))?;
        c.draw_series(
            targets
                .iter()
                .filter_map(|(t, to)| to.iter().find(|(j, _)| *j == k).map(|&(_, x)| (*t, x)))
                .map(|(t, x)| Circle::new((t, x.clamp(axis.min, axis.max)), 3, RED.filled())),
        )?;
    }
    root.present()?;
    Ok(())
}

/// Streams the live targets of `opts.input` as `stream` would.
///
/// # Errors
/// Usage errors before anything moves (the outer `Result`); the stream's
/// own errors inside, with the report.
pub fn run(
    m: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<(Result<Outcome, StreamError>, Report, Option<String>)> {
    let names = names(m);
    let (tx, rx) = channel();
    // Checked whole first: a file with an error streams nothing.
    let file = match &opts.input {
        Source::File(path) => Some(input::file(path, &names).map_err(|e| anyhow!(e))?),
        _ => None,
    };
    check_target(m, opts)?;
    match &opts.input {
        Source::Stdin => {
            std::thread::spawn(move || input::stdin(names, tx));
        }
        Source::Udp(addr) => {
            let sock = input::bind(*addr)
                .map_err(|e| anyhow!("--input udp:{addr}: cannot listen: {e}"))?;
            std::thread::spawn(move || input::udp(sock, names, tx));
        }
        Source::File(_) => {
            let lines = file.unwrap_or_default();
            std::thread::spawn(move || {
                let start = Instant::now();
                for (n, line) in lines {
                    // Timed lines are released at their time, as if live.
                    if let Some(t) = line.t {
                        let due = start + std::time::Duration::from_secs_f64(t);
                        std::thread::sleep(due.saturating_duration_since(Instant::now()));
                    }
                    if tx.send(Event::Line(n, Instant::now(), Ok(line))).is_err() {
                        return;
                    }
                }
                let _ = tx.send(Event::End);
            });
        }
    }
    run_from(m, opts, rx, interrupts, None)
}

/// The options a stream of `m`'s targets cannot take, before any input
/// is read: another sync than time on the link, and the link's own
/// options elsewhere.
fn check_target(m: &Motion, opts: &Options) -> Result<()> {
    if m.controllers.iter().any(|c| c.protocol.onboard()) {
        if opts.sync != Sync::Time {
            return Err(anyhow!(
                "--sync {}: on the link the MCU's tracker synchronizes the axes in time (--sync time)",
                format!("{:?}", opts.sync).to_lowercase()
            ));
        }
        return Ok(());
    }
    if let Some(t) = &opts.stream.trace {
        return Err(anyhow!(
            "--trace {}: only the onboard link (protocol = \"link\") has MCU ticks to trace (--log records every frame sent)",
            t.display()
        ));
    }
    if let Some(ms) = opts.stream.deadline_ms {
        return Err(anyhow!(
            "--deadline {ms}: only the onboard link (protocol = \"link\") has an MCU that acts on the host's silence"
        ));
    }
    Ok(())
}

/// What the tick loop has sent so far, for a program that watches it
/// (the Python streamer): the last setpoint's time (s from the first)
/// and every axis's position and velocity.
#[derive(Debug, Clone, Default)]
pub struct Sent {
    /// Seconds from the first tick.
    pub t: f64,
    /// Ticks sent.
    pub ticks: u64,
    /// Position per axis, file order.
    pub position: Vec<f64>,
    /// Velocity per axis.
    pub velocity: Vec<f64>,
    /// The tracker is at rest at its target.
    pub settled: bool,
}

/// Streams the targets that come on `rx` as [`run`] streams those of its
/// input (the caller's own source: the Python streamer's). `sent`, if
/// given, is kept up to date tick by tick (not on the link, whose MCU
/// tracks).
///
/// # Errors
/// As [`run`].
pub fn run_from(
    m: &Motion,
    opts: &Options,
    rx: Receiver<Event>,
    interrupts: &AtomicU32,
    sent: Option<Arc<std::sync::Mutex<Sent>>>,
) -> Result<(Result<Outcome, StreamError>, Report, Option<String>)> {
    check_target(m, opts)?;
    if m.controllers.iter().any(|c| c.protocol.onboard()) {
        // The MCU tracks: the targets go up as they come.
        let mut input = stream::Targets {
            rx,
            strict: opts.strict,
            interrupts,
            report: Report {
                peaks: peaks(m),
                ..Report::default()
            },
            fatal: None,
        };
        let outcome = stream::run_targets(m, &opts.stream, interrupts, &mut input)?;
        return Ok((outcome, input.report, input.fatal));
    }
    let mut live = Live::new(m, opts, rx, interrupts, false)?;
    live.sent = sent;
    let outcome = stream::run_live(m, &opts.stream, interrupts, &mut live)?;
    let fatal = live.fatal.take();
    Ok((outcome, std::mem::take(&mut live.report), fatal))
}
