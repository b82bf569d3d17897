//! `Motion`: a motion file, loaded and validated as the tool does; its
//! plan sampled into numpy arrays (the rows `servoease plan` prints), and
//! streamed.

use crate::streamer::{self, Ran, Summary, Where};
use crate::{MotionFileError, plan_error};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use servoease::Profile as _;
use servoease_cli::error::MotionError;
use servoease_cli::motion;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicU32;

/// A [`MotionFileError`] with the file, line, column and key as
/// attributes.
fn motion_error(py: Python<'_>, e: &MotionError) -> PyErr {
    let err = MotionFileError::new_err(e.to_string());
    let v = err.value(py);
    let _ = v.setattr("file", e.file.display().to_string());
    let _ = v.setattr("line", e.line);
    let _ = v.setattr("column", e.column);
    let _ = v.setattr("key", e.key.clone());
    let _ = v.setattr("reason", e.message.clone());
    err
}

fn read(py: Python<'_>, path: &Path) -> PyResult<String> {
    // Read as the tool reads it, so that a file it cannot read fails alike.
    std::fs::read_to_string(path).map_err(|e| {
        motion_error(
            py,
            &MotionError {
                file: path.to_path_buf(),
                line: 0,
                column: 0,
                key: String::new(),
                message: format!("cannot read: {e}"),
            },
        )
    })
}

/// The axes of `m` (a path or a `Motion`), for a stream of live targets:
/// its moves are not needed.
pub(crate) fn axes_of(m: &Bound<'_, PyAny>) -> PyResult<motion::Motion> {
    let py = m.py();
    if let Ok(mo) = m.cast::<Motion>() {
        let mo = mo.get();
        return motion::parse_axes(&mo.path, &mo.text).map_err(|e| motion_error(py, &e));
    }
    let path: PathBuf = m
        .extract()
        .map_err(|_| plan_error("motion: give a path to a motion file or a Motion"))?;
    motion::load_axes(&path).map_err(|e| motion_error(py, &e))
}

/// A validated motion file: its axes, controllers and planned moves.
///
/// ```python
/// m = Motion("examples/motions/pan-tilt.toml")
/// plan = m.plan()                 # the rows of `servoease plan`
/// plan.t, plan.position[:, 0]     # numpy arrays
/// m.stream(sim=True)              # to simulated controllers
/// ```
///
/// Anything wrong with the file raises `MotionFileError` (a
/// `ValueError`) with the tool's message, and `file`, `line`, `column`,
/// `key` and `reason` attributes.
#[pyclass(module = "servoease", frozen)]
pub(crate) struct Motion {
    inner: motion::Motion,
    path: PathBuf,
    text: String,
}

#[pymethods]
impl Motion {
    /// Loads and validates the motion file at `path`.
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let text = read(py, &path)?;
        Self::from_toml(py, &text, Some(path), false)
    }

    /// A motion file's TOML text, validated (`path` names it in
    /// messages). `axes_only`: a file for a `Streamer`, whose moves are
    /// not played (it may have none).
    #[staticmethod]
    #[pyo3(signature = (text, path=None, *, axes_only=false))]
    fn from_toml(
        py: Python<'_>,
        text: &str,
        path: Option<PathBuf>,
        axes_only: bool,
    ) -> PyResult<Self> {
        let path = path.unwrap_or_else(|| PathBuf::from("<string>"));
        let parsed = if axes_only {
            motion::parse_axes(&path, text)
        } else {
            motion::parse(&path, text)
        };
        let inner = parsed.map_err(|e| motion_error(py, &e))?;
        Ok(Motion {
            inner,
            path,
            text: text.to_string(),
        })
    }

    /// The file's path.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The axes' names, in the file's order.
    #[getter]
    fn axes(&self) -> Vec<String> {
        self.inner.axes.iter().map(|a| a.name.clone()).collect()
    }

    /// Per axis, in the file's order: a dict of `name`, `min`, `max`,
    /// `home`, `max_velocity`, `max_acceleration`, `max_jerk` (the limits
    /// `None` where the file gives none), `controller` and `channel`.
    #[getter]
    fn axis_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for a in &self.inner.axes {
            let d = PyDict::new(py);
            d.set_item("name", &a.name)?;
            d.set_item("min", a.min)?;
            d.set_item("max", a.max)?;
            d.set_item("home", a.home)?;
            d.set_item("max_velocity", a.max_velocity)?;
            d.set_item("max_acceleration", a.max_acceleration)?;
            d.set_item("max_jerk", a.max_jerk)?;
            d.set_item(
                "controller",
                self.inner
                    .controllers
                    .get(a.controller)
                    .map(|c| c.name.clone()),
            )?;
            d.set_item("channel", a.channel)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The controllers: dicts of `name`, `protocol` and `baud`.
    #[getter]
    fn controllers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for c in &self.inner.controllers {
            let d = PyDict::new(py);
            d.set_item("name", &c.name)?;
            d.set_item("protocol", c.info().name)?;
            d.set_item("baud", c.baud)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The file's setpoint rate, Hz.
    #[getter]
    fn rate(&self) -> f64 {
        self.inner.rate_hz
    }

    /// The planned motion's duration, seconds.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.plan.duration()
    }

    /// Every axis's position at `t` seconds (clamped to the motion).
    fn at<'py>(&self, py: Python<'py>, t: f64) -> Bound<'py, numpy::PyArray1<f64>> {
        let mut s = vec![servoease::Sample::at_rest(0.0); self.inner.axes.len()];
        self.inner.plan.eval_into(t, &mut s);
        s.iter().map(|x| x.pos).collect::<Vec<_>>().into_pyarray(py)
    }

    /// The setpoints `servoease plan` prints, at `rate` Hz (default: the
    /// file's): a `Plan` of numpy arrays.
    #[pyo3(signature = (rate=None))]
    fn plan(&self, py: Python<'_>, rate: Option<f64>) -> PyResult<Plan> {
        let rate = match rate {
            Some(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => r,
            Some(r) => {
                return Err(plan_error(format!(
                    "rate={r} must be above 0 and at most 10000 Hz"
                )));
            }
            None => self.inner.rate_hz,
        };
        let m = &self.inner;
        let n = m.axes.len();
        let samples = m
            .plan
            .samples(rate)
            .map_err(|e| plan_error(format!("sampling at {rate} Hz: {e}")))?;
        let rows = samples.len();
        let (mut t, mut p, mut v, mut a) = (
            Vec::with_capacity(rows),
            Vec::with_capacity(rows * n),
            Vec::with_capacity(rows * n),
            Vec::with_capacity(rows * n),
        );
        let mut outside = 0u64;
        for (k, (tk, s)) in samples.enumerate() {
            t.push(servoease_cli::output::row_time(k, rate, tk));
            for (x, ax) in s.iter().zip(&m.axes) {
                let (lo, hi) = (ax.min.min(ax.max), ax.max.max(ax.min));
                if x.pos > hi + 1e-9 || x.pos < lo - 1e-9 {
                    outside += 1;
                }
                p.push(x.pos);
                v.push(x.vel);
                a.push(x.acc);
            }
        }
        let shape = |x: Vec<f64>| -> PyResult<Py<PyAny>> {
            Ok(Array2::from_shape_vec((rows, n), x)
                .map_err(|e| plan_error(e.to_string()))?
                .into_pyarray(py)
                .into_any()
                .unbind())
        };
        Ok(Plan {
            t: t.into_pyarray(py).into_any().unbind(),
            position: shape(p)?,
            velocity: shape(v)?,
            acceleration: shape(a)?,
            axes: self.axes(),
            rate,
            outside,
        })
    }

    /// Streams the motion to `port` (a path; one controller), `ports`
    /// (`{name: path}`) or the simulated controllers (`sim=True`), in
    /// real time, the GIL released; returns its `Summary`. Ctrl-C brings
    /// the axes to rest, runs the on-stop action, then raises
    /// `KeyboardInterrupt`. A port that fails raises `LinkError` with the
    /// summary of what was sent as `.summary`.
    #[pyo3(signature = (*, port=None, ports=None, sim=false, rate=None, baud=None, verify=false, log=None, on_stop="hold", pacing="auto"))]
    #[allow(clippy::too_many_arguments)]
    fn stream(
        &self,
        py: Python<'_>,
        port: Option<String>,
        ports: Option<HashMap<String, String>>,
        sim: bool,
        rate: Option<f64>,
        baud: Option<i64>,
        verify: bool,
        log: Option<PathBuf>,
        on_stop: &str,
        pacing: &str,
    ) -> PyResult<Py<Summary>> {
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
        let opts = w.options(&self.inner)?;
        // The thread streams its own copy of the file.
        let m = motion::parse(&self.path, &self.text).map_err(|e| motion_error(py, &e))?;
        let interrupts = Arc::new(AtomicU32::new(0));
        let stop = Arc::clone(&interrupts);
        let handle = std::thread::Builder::new()
            .name("servoease-stream".into())
            .spawn(move || -> Ran {
                let o = servoease_cli::stream::run(&m, &opts, &stop)?;
                Ok((o, None, None))
            })
            .map_err(|e| crate::link_error(format!("starting the stream's thread: {e}")))?;
        let (ran, signal) = streamer::wait(py, handle, &interrupts)?;
        let res = streamer::finished(py, ran);
        if let Some(sig) = signal {
            return Err(sig);
        }
        res
    }

    fn __repr__(&self) -> String {
        format!(
            "<Motion {}: {} axes, {:.3} s>",
            self.path.display(),
            self.inner.axes.len(),
            self.inner.plan.duration()
        )
    }
}

/// A motion's setpoints at a rate, as `servoease plan` prints them: `t`
/// (seconds), and `position`, `velocity`, `acceleration` of shape
/// `(len(t), len(axes))`, columns in the file's axis order.
#[pyclass(module = "servoease", frozen)]
pub(crate) struct Plan {
    /// Times, seconds.
    #[pyo3(get)]
    t: Py<PyAny>,
    /// Positions, one column per axis.
    #[pyo3(get)]
    position: Py<PyAny>,
    /// Velocities.
    #[pyo3(get)]
    velocity: Py<PyAny>,
    /// Accelerations.
    #[pyo3(get)]
    acceleration: Py<PyAny>,
    /// The columns' axes.
    #[pyo3(get)]
    axes: Vec<String>,
    /// The rate, Hz.
    #[pyo3(get)]
    rate: f64,
    /// Setpoints outside their axis's limits (which a stream clamps).
    #[pyo3(get)]
    outside: u64,
}

#[pymethods]
impl Plan {
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.t.bind(py).len()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "<Plan: {} rows of {} axes at {} Hz>",
            self.t.bind(py).len().unwrap_or(0),
            self.axes.len(),
            self.rate
        )
    }
}
