//! Streaming from Python: `Motion.stream` plays a file; `Streamer` takes
//! targets at any rate and sends tracked setpoints at the servo rate.
//! Both run the tool's own stream (its pacing, read-back, log, on-stop
//! action and feed hold) on a thread of their own, the GIL released.

use crate::{link_error, plan_error};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use servoease_cli::follow::{self, Sent, input::Event, input::Line};
use servoease_cli::motion::Motion;
use servoease_cli::stream::{self, OnStop, Outcome, Pacing, StreamError, Target};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a stream's thread returns: the stream's outcome, and for a
/// tracked stream the targets' report and a fatal input error.
pub(crate) type Ran = anyhow::Result<(
    Result<Outcome, StreamError>,
    Option<follow::Report>,
    Option<String>,
)>;

/// Where and how to stream, as the keyword arguments give it.
pub(crate) struct Where {
    pub(crate) port: Option<String>,
    pub(crate) ports: Option<HashMap<String, String>>,
    pub(crate) sim: bool,
    pub(crate) rate: Option<f64>,
    pub(crate) baud: Option<i64>,
    pub(crate) verify: bool,
    pub(crate) log: Option<PathBuf>,
    pub(crate) on_stop: String,
    pub(crate) pacing: String,
}

impl Where {
    /// The stream's options for `m`, every argument checked.
    pub(crate) fn options(self, m: &Motion) -> PyResult<stream::Options> {
        let names: Vec<&str> = m.controllers.iter().map(|c| c.name.as_str()).collect();
        if self.port.is_some() && names.len() > 1 {
            return Err(plan_error(format!(
                "port=: the file has {} controllers ({}); give ports={{NAME: PATH, ...}}",
                names.len(),
                names.join(", ")
            )));
        }
        if let Some(ps) = &self.ports {
            if let Some(extra) = ps.keys().find(|k| !names.contains(&k.as_str())) {
                return Err(plan_error(format!(
                    "ports: \"{extra}\" is not a controller of the file (its controllers: {})",
                    names.join(", ")
                )));
            }
            if let Some(missing) = names.iter().find(|n| !ps.contains_key(**n)) {
                return Err(plan_error(format!(
                    "ports: no port for controller \"{missing}\" (its controllers: {})",
                    names.join(", ")
                )));
            }
        }
        let target = match (self.port, self.ports, self.sim) {
            (Some(p), None, false) => Target::Ports(vec![(None, p)]),
            (None, Some(ps), false) => {
                let mut v: Vec<(Option<String>, String)> =
                    ps.into_iter().map(|(n, p)| (Some(n), p)).collect();
                v.sort();
                Target::Ports(v)
            }
            (None, None, true) => Target::Sim,
            (None, None, false) => {
                return Err(plan_error(
                    "give port=PATH (one controller), ports={NAME: PATH, ...} (several) or sim=True",
                ));
            }
            _ => {
                return Err(plan_error(
                    "give one of port=, ports= and sim=True, not several",
                ));
            }
        };
        let rate_hz = match self.rate {
            Some(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => r,
            Some(r) => {
                return Err(plan_error(format!(
                    "rate={r} must be above 0 and at most 10000 Hz"
                )));
            }
            None => m.rate_hz,
        };
        let baud = match (self.baud, m.controllers.as_slice()) {
            (None, _) => None,
            (Some(b), [c]) => Some(
                c.info()
                    .check_baud(b)
                    .map_err(|why| plan_error(format!("baud={why}")))?,
            ),
            (Some(_), _) => {
                return Err(plan_error(
                    "baud=: the file has several controllers; give each its baud in the file",
                ));
            }
        };
        if let Some(p) = &self.log {
            servoease_cli::output::writable(p, "log").map_err(|e| plan_error(crate::chain(&e)))?;
        }
        let on_stop = match self.on_stop.as_str() {
            "hold" => OnStop::Hold,
            "off" => OnStop::Off,
            "home" => OnStop::Home,
            other => {
                return Err(plan_error(format!(
                    "on_stop=\"{other}\": give \"hold\" (keep the last setpoint), \"off\" (outputs off, servos limp) or \"home\" (move every axis home)"
                )));
            }
        };
        let pacing = match self.pacing.as_str() {
            "auto" => Pacing::Auto,
            "sleep" => Pacing::Sleep,
            "spin" => Pacing::Spin,
            other => {
                return Err(plan_error(format!(
                    "pacing=\"{other}\": give \"auto\", \"sleep\" or \"spin\""
                )));
            }
        };
        Ok(stream::Options {
            target,
            baud,
            rate_hz,
            log: self.log,
            trace: None,
            deadline_ms: None,
            verify: self.verify,
            on_stop,
            dry_run: false,
            progress: false,
            sim_record: None,
            pacing,
            feed_hold: Arc::default(),
            read_back: None,
        })
    }
}

/// What a stream did: frames sent, lateness, and what the targets did.
/// `str(summary)` is the tool's own summary.
#[pyclass(module = "servoease", frozen)]
pub(crate) struct Summary {
    /// Frames of the motion sent.
    #[pyo3(get)]
    frames: u64,
    /// Bytes written, everything included.
    #[pyo3(get)]
    bytes: u64,
    /// Setpoints clamped to their axis's limits.
    #[pyo3(get)]
    clamped: u64,
    /// Wall time from the first frame to the last, seconds.
    #[pyo3(get)]
    elapsed: f64,
    /// How late frames went, seconds: p50.
    #[pyo3(get)]
    lateness_p50: f64,
    /// p99.
    #[pyo3(get)]
    lateness_p99: f64,
    /// The latest.
    #[pyo3(get)]
    lateness_max: f64,
    /// Stopped (`stop()`, Ctrl-C) rather than finished: the on-stop
    /// action ran.
    #[pyo3(get)]
    interrupted: bool,
    /// What the on-stop action did.
    #[pyo3(get)]
    on_stop: String,
    /// Targets taken (a Streamer's).
    #[pyo3(get)]
    targets: u64,
    /// Latency from a target's arrival to the first setpoint moving
    /// towards it, p99, seconds (a Streamer's; 0 without targets).
    #[pyo3(get)]
    latency_p99: f64,
    text: String,
}

#[pymethods]
impl Summary {
    fn __str__(&self) -> &str {
        &self.text
    }

    fn __repr__(&self) -> String {
        format!(
            "<Summary: {} frames in {:.3} s, p99 lateness {:.2} ms{}>",
            self.frames,
            self.elapsed,
            1e3 * self.lateness_p99,
            if self.interrupted { ", stopped" } else { "" }
        )
    }
}

fn summary(s: &stream::Summary, interrupted: bool, report: Option<&follow::Report>) -> Summary {
    let mut text = s.to_string();
    if let Some(r) = report {
        text.push('\n');
        text.push_str(r.to_string().trim_end());
    }
    Summary {
        frames: s.frames,
        bytes: s.bytes,
        clamped: s.clamped,
        elapsed: s.elapsed,
        lateness_p50: s.lateness.quantile(0.5),
        lateness_p99: s.lateness.quantile(0.99),
        lateness_max: s.lateness.max(),
        interrupted,
        on_stop: s.on_stop_done.clone(),
        targets: report.map_or(0, |r| r.received),
        latency_p99: report
            .filter(|r| r.latency.count() > 0)
            .map_or(0.0, |r| r.latency.quantile(0.99)),
        text: text.trim_end().to_string(),
    }
}

/// The Python answer to a stream's end: its summary, or the error (a
/// [`crate::LinkError`] carrying the summary as `.summary`).
pub(crate) fn finished(py: Python<'_>, ran: Ran) -> PyResult<Py<Summary>> {
    let (outcome, report, fatal) = ran.map_err(|e| plan_error(crate::chain(&e)))?;
    match outcome {
        Ok(Outcome::Done(s)) => Py::new(py, summary(&s, false, report.as_ref())),
        Ok(Outcome::Interrupted(s)) => {
            let sum = summary(&s, true, report.as_ref());
            if let Some(f) = fatal {
                return Err(link_error(format!("{f}; stopped after the on-stop action")));
            }
            Py::new(py, sum)
        }
        Err(se) => {
            let after = se.summary.after_failure();
            let sum = Py::new(py, summary(&se.summary, true, report.as_ref()))?;
            let msg = if after.is_empty() {
                crate::chain(&se.error)
            } else {
                format!("{}\n{}", crate::chain(&se.error), after.trim_end())
            };
            let err = link_error(msg);
            err.value(py).setattr("summary", sum)?;
            Err(err)
        }
    }
}

/// Waits for a stream's thread with the GIL released, taking Ctrl-C
/// (Python's `KeyboardInterrupt`) as the tool does: the first brings the
/// axes to rest and runs the on-stop action, a second stops at once;
/// the interrupt is raised once the stream has ended.
pub(crate) fn wait(
    py: Python<'_>,
    handle: JoinHandle<Ran>,
    interrupts: &AtomicU32,
) -> PyResult<(Ran, Option<PyErr>)> {
    let mut signal = None;
    while !handle.is_finished() {
        py.detach(|| {
            let until = Instant::now() + Duration::from_millis(50);
            while !handle.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        if let Err(e) = py.check_signals() {
            interrupts.fetch_add(1, Ordering::Relaxed);
            signal.get_or_insert(e);
        }
    }
    let ran = py
        .detach(|| handle.join())
        .map_err(|_| link_error("the stream's thread panicked"))?;
    Ok((ran, signal))
}

/// Streams live targets: a thread sends tracked setpoints to the
/// controllers at the servo rate while Python sets targets at any rate
/// (a policy at 30 Hz, a teleoperation loop), each axis kept within the
/// limits of its motion file's axis.
///
/// ```python
/// with Streamer("arm.toml", port="/dev/ttyUSB0", verify=True) as s:
///     for action in policy():
///         s.set_target(action)          # {"shoulder_pan": 12.5, ...}
///         observation = s.read_back     # positions read back
/// print(s.summary)
/// ```
#[pyclass(module = "servoease")]
pub(crate) struct Streamer {
    names: Vec<String>,
    tx: Option<Sender<Event>>,
    interrupts: Arc<AtomicU32>,
    feed: Arc<AtomicU32>,
    sent: Arc<Mutex<Sent>>,
    read_back: Option<stream::ReadBack>,
    handle: Option<JoinHandle<Ran>>,
    lines: u64,
    done: Option<Py<Summary>>,
    failed: Option<String>,
}

impl Streamer {
    /// The axis values of `x` (a dict by name, or a sequence in file
    /// order) as `(axis index, value)`.
    fn per_axis(&self, x: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<(usize, f64)>> {
        let mut out = Vec::new();
        if let Ok(d) = x.cast::<PyDict>() {
            for (k, v) in d.iter() {
                let name: String = k
                    .extract()
                    .map_err(|_| plan_error(format!("{what}: keys are axis names (str)")))?;
                // LeRobot's actions name joints "<joint>.pos".
                let bare = name.strip_suffix(".pos").unwrap_or(&name);
                let Some(i) = self.names.iter().position(|n| n == bare) else {
                    return Err(plan_error(format!(
                        "{what}: unknown axis \"{name}\" (the file's axes: {})",
                        self.names.join(", ")
                    )));
                };
                out.push((i, number(&v, &format!("{what}[{name:?}]"))?));
            }
        } else {
            let v: Vec<f64> = x.extract().map_err(|_| {
                plan_error(format!(
                    "{what}: give a dict {{axis: value}} or {} numbers in the file's axis order",
                    self.names.len()
                ))
            })?;
            if v.len() != self.names.len() {
                return Err(plan_error(format!(
                    "{what} has {} values for {} axes ({})",
                    v.len(),
                    self.names.len(),
                    self.names.join(", ")
                )));
            }
            for (i, x) in v.into_iter().enumerate() {
                if !x.is_finite() {
                    return Err(plan_error(format!(
                        "{what}[{i}] ({}) = {x} is not a finite number",
                        self.names[i]
                    )));
                }
                out.push((i, x));
            }
        }
        Ok(out)
    }

    /// Ends the stream (`stop`: as Ctrl-C) and waits for it.
    fn end(&mut self, py: Python<'_>, stop: bool) -> PyResult<Py<Summary>> {
        if let Some(s) = &self.done {
            return Ok(s.clone_ref(py));
        }
        if stop {
            self.interrupts.fetch_add(1, Ordering::Relaxed);
        }
        self.tx = None;
        let Some(h) = self.handle.take() else {
            return Err(link_error(
                self.failed
                    .clone()
                    .unwrap_or_else(|| "the stream has ended".into()),
            ));
        };
        let (ran, signal) = wait(py, h, &self.interrupts)?;
        let res = finished(py, ran);
        match &res {
            Ok(s) => self.done = Some(s.clone_ref(py)),
            Err(e) => self.failed = Some(e.to_string()),
        }
        if let Some(sig) = signal {
            return Err(sig);
        }
        res
    }

    /// An error if the stream has ended by itself (a port that vanished,
    /// a controller gone quiet): its message, once joined.
    fn alive(&mut self, py: Python<'_>) -> PyResult<()> {
        if self.handle.as_ref().is_some_and(|h| !h.is_finished()) {
            return Ok(());
        }
        match self.end(py, false) {
            Ok(_) => Err(link_error(
                "the stream has ended (close() or stop() was called)",
            )),
            Err(e) => Err(e),
        }
    }
}

fn number(v: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    match v.extract::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(x) => Err(plan_error(format!("{what} = {x} is not a finite number"))),
        Err(_) => Err(plan_error(format!("{what}: not a number"))),
    }
}

#[pymethods]
impl Streamer {
    /// Starts streaming the axes of `motion` (a path to a motion file, or
    /// a `Motion`) to `port` (a path; one controller), `ports` (`{name:
    /// path}`, several controllers) or the simulated controllers
    /// (`sim=True`). The axes stay where they are (read back from bus
    /// servos with `verify`, else at home) until a target comes. Needs
    /// each axis's `max_velocity` and `max_acceleration` (and optionally
    /// `max_jerk`).
    #[new]
    #[pyo3(signature = (motion, *, port=None, ports=None, sim=false, rate=None, baud=None, verify=false, log=None, on_stop="hold", pacing="auto", sync="time"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        motion: &Bound<'_, PyAny>,
        port: Option<String>,
        ports: Option<HashMap<String, String>>,
        sim: bool,
        rate: Option<f64>,
        baud: Option<i64>,
        verify: bool,
        log: Option<PathBuf>,
        on_stop: &str,
        pacing: &str,
        sync: &str,
    ) -> PyResult<Self> {
        let m = crate::motion::axes_of(motion)?;
        follow::limits(&m).map_err(|e| plan_error(crate::chain(&e)))?;
        let w = Where {
            port,
            ports,
            sim,
            rate,
            baud,
            verify,
            log,
            on_stop: on_stop.to_string(),
            pacing: pacing.to_string(),
        };
        let mut sopts = w.options(&m)?;
        let read_back = verify.then(|| Arc::new(Mutex::new(vec![None; m.axes.len()])));
        sopts.read_back = read_back.clone();
        let feed = Arc::clone(&sopts.feed_hold);
        let opts = follow::Options {
            // Not read: the targets come on the channel.
            input: follow::input::Source::Stdin,
            strict: false,
            sync: crate::tracker::sync(sync)?,
            stream: sopts,
            plot: None,
        };
        let names: Vec<String> = m.axes.iter().map(|a| a.name.clone()).collect();
        let sent = Arc::new(Mutex::new(Sent {
            position: m.axes.iter().map(|a| a.home).collect(),
            velocity: vec![0.0; m.axes.len()],
            settled: true,
            ..Sent::default()
        }));
        let interrupts = Arc::new(AtomicU32::new(0));
        let (tx, rx) = std::sync::mpsc::channel();
        let (stop, watch) = (Arc::clone(&interrupts), Arc::clone(&sent));
        let handle = std::thread::Builder::new()
            .name("servoease-stream".into())
            .spawn(move || -> Ran {
                let (o, r, f) = follow::run_from(&m, &opts, rx, &stop, Some(watch))?;
                Ok((o, Some(r), f))
            })
            .map_err(|e| link_error(format!("starting the stream's thread: {e}")))?;
        let mut s = Streamer {
            names,
            tx: Some(tx),
            interrupts,
            feed,
            sent,
            read_back,
            handle: Some(handle),
            lines: 0,
            done: None,
            failed: None,
        };
        // A port that cannot be opened, a controller that does not
        // answer: said here, not at the first target.
        let until = Instant::now() + Duration::from_secs(5);
        py.detach(|| {
            while Instant::now() < until
                && s.handle.as_ref().is_some_and(|h| !h.is_finished())
                && s.sent.lock().map(|w| w.ticks == 0).unwrap_or(false)
            {
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        s.alive(py)?;
        Ok(s)
    }

    /// Sets the target: `position` as `{axis: value}` (the axes left out
    /// keep theirs; LeRobot's `"<joint>.pos"` keys are taken) or one
    /// value per axis in the file's order; `velocity` the same, to pass
    /// the target at (default: arrive at rest). Values past an axis's
    /// limits are clamped to them. Takes effect at the next tick.
    #[pyo3(signature = (position, velocity=None))]
    fn set_target(
        &mut self,
        py: Python<'_>,
        position: &Bound<'_, PyAny>,
        velocity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let to = self.per_axis(position, "position")?;
        let velocity = match velocity {
            Some(v) if !v.is_none() => self.per_axis(v, "velocity")?,
            _ => Vec::new(),
        };
        if let Some((k, _)) = velocity
            .iter()
            .find(|(k, _)| !to.iter().any(|(j, _)| j == k))
        {
            return Err(plan_error(format!(
                "velocity names \"{}\" but position does not: a velocity is the one to pass the target with",
                self.names[*k]
            )));
        }
        self.alive(py)?;
        self.lines += 1;
        let line = Line {
            to,
            velocity,
            t: None,
        };
        let sent = self.tx.as_ref().is_some_and(|tx| {
            tx.send(Event::Line(self.lines, Instant::now(), Ok(line)))
                .is_ok()
        });
        if !sent {
            self.alive(py)?;
        }
        Ok(())
    }

    /// Feed hold: brings every axis to rest within its limits and keeps
    /// it there (targets that come meanwhile are taken on `resume()`).
    fn hold(&self) {
        if self.feed.load(Ordering::Relaxed).is_multiple_of(2) {
            self.feed.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Ends a feed hold: the axes move to the latest target.
    fn resume(&self) {
        if self.feed.load(Ordering::Relaxed) % 2 == 1 {
            self.feed.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// `True` while held.
    #[getter]
    fn held(&self) -> bool {
        self.feed.load(Ordering::Relaxed) % 2 == 1
    }

    /// The axes' names, in the file's order.
    #[getter]
    fn axes(&self) -> Vec<String> {
        self.names.clone()
    }

    /// The last setpoint sent: position per axis (numpy array, axis units).
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        let w = self
            .sent
            .lock()
            .map(|w| w.position.clone())
            .unwrap_or_default();
        w.into_pyarray(py)
    }

    /// The last setpoint's velocity per axis (numpy array, units/s).
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        let w = self
            .sent
            .lock()
            .map(|w| w.velocity.clone())
            .unwrap_or_default();
        w.into_pyarray(py)
    }

    /// With `verify=True`: where each axis was last read back (axis
    /// units; `None` until its servo answered). `None` without `verify`.
    #[getter]
    fn read_back(&self) -> Option<Vec<Option<f64>>> {
        self.read_back
            .as_ref()
            .map(|r| r.lock().map(|v| v.clone()).unwrap_or_default())
    }

    /// Ticks sent so far, and the last one's time (s from the first).
    #[getter]
    fn ticks(&self) -> (u64, f64) {
        self.sent.lock().map(|w| (w.ticks, w.t)).unwrap_or((0, 0.0))
    }

    /// `True` while the stream runs.
    #[getter]
    fn running(&self) -> bool {
        self.handle.as_ref().is_some_and(|h| !h.is_finished())
    }

    /// Waits (the GIL released) until every axis rests at the latest
    /// target, at most `timeout` seconds; `True` if they do.
    #[pyo3(signature = (timeout=None))]
    fn wait_settled(&mut self, py: Python<'_>, timeout: Option<f64>) -> PyResult<bool> {
        self.alive(py)?;
        let until = timeout.map(|t| Instant::now() + Duration::from_secs_f64(t.max(0.0)));
        let from = self.sent.lock().map(|w| w.ticks).unwrap_or(0);
        loop {
            let settled = py.detach(|| {
                let slice = Instant::now() + Duration::from_millis(50);
                loop {
                    let (ticks, settled) = self
                        .sent
                        .lock()
                        .map(|w| (w.ticks, w.settled))
                        .unwrap_or((0, false));
                    if ticks >= from + 2 && settled {
                        return true;
                    }
                    if Instant::now() >= slice || until.is_some_and(|u| Instant::now() >= u) {
                        return false;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            });
            if settled {
                return Ok(true);
            }
            py.check_signals()?;
            self.alive(py)?;
            if until.is_some_and(|u| Instant::now() >= u) {
                return Ok(false);
            }
        }
    }

    /// Ends the input: every axis comes to rest at the latest target,
    /// then the stream ends. Returns its `Summary`; a stream that failed
    /// raises `LinkError`. Closing twice returns the same summary.
    fn close(&mut self, py: Python<'_>) -> PyResult<Py<Summary>> {
        self.end(py, false)
    }

    /// Stops now, as Ctrl-C does: every axis brakes to rest within its
    /// limits, then the on-stop action runs. Returns the `Summary`.
    fn stop(&mut self, py: Python<'_>) -> PyResult<Py<Summary>> {
        self.end(py, true)
    }

    /// The summary, once the stream has ended (else `None`).
    #[getter]
    fn summary(&self, py: Python<'_>) -> Option<Py<Summary>> {
        self.done.as_ref().map(|s| s.clone_ref(py))
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// Leaving the block closes the stream (the axes settle at the last
    /// target); leaving it on an exception stops it (they brake to rest,
    /// then the on-stop action).
    fn __exit__(
        &mut self,
        py: Python<'_>,
        exc_type: Option<&Bound<'_, PyAny>>,
        exc_value: Option<&Bound<'_, PyAny>>,
        traceback: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let _ = (exc_value, traceback);
        let failing = exc_type.is_some_and(|t| !t.is_none());
        match self.end(py, failing) {
            // The block's own exception goes on.
            Err(_) if failing => Ok(false),
            Err(e) => Err(e),
            Ok(_) => Ok(false),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "<Streamer {} axes, {}>",
            self.names.len(),
            if self.running() { "running" } else { "ended" }
        )
    }
}

impl Drop for Streamer {
    fn drop(&mut self) {
        // Garbage-collected while running: the axes brake to rest and the
        // on-stop action runs; the thread does not outlive the object.
        if let Some(h) = self.handle.take() {
            self.interrupts.fetch_add(1, Ordering::Relaxed);
            self.tx = None;
            let _ = h.join();
        }
    }
}
