//! `Tracker`: the core's online trajectory generator, stepped from
//! Python.

use crate::arrays;
use crate::plan_error;
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target};

/// Axes a tracker carries.
pub(crate) const MAX_AXES: usize = 16;

/// One axis's limits: position bounds `[min, max]`, `max_velocity`
/// (units/s), `max_acceleration` (units/s²) and optionally `max_jerk`
/// (units/s³), in any unit, used consistently.
#[pyclass(module = "servoease", frozen, from_py_object)]
#[derive(Clone)]
pub(crate) struct Axis {
    pub(crate) limits: AxisLimits<f64>,
    #[pyo3(get)]
    name: Option<String>,
}

#[pymethods]
impl Axis {
    #[new]
    #[pyo3(signature = (min, max, max_velocity, max_acceleration, max_jerk=None, *, name=None))]
    fn new(
        min: f64,
        max: f64,
        max_velocity: f64,
        max_acceleration: f64,
        max_jerk: Option<f64>,
        name: Option<String>,
    ) -> PyResult<Self> {
        let limits = AxisLimits::new(min, max, max_velocity, max_acceleration, max_jerk)
            .map_err(|e| {
                let which = name.as_deref().map_or(String::new(), |n| format!("{n}: "));
                plan_error(format!(
                    "Axis({which}min={min}, max={max}, max_velocity={max_velocity}, max_acceleration={max_acceleration}, max_jerk={max_jerk:?}): {e}"
                ))
            })?;
        Ok(Axis { limits, name })
    }

    /// Lower position bound.
    #[getter]
    fn min(&self) -> f64 {
        self.limits.min()
    }
    /// Upper position bound.
    #[getter]
    fn max(&self) -> f64 {
        self.limits.max()
    }
    /// Velocity limit.
    #[getter]
    fn max_velocity(&self) -> f64 {
        self.limits.max_velocity()
    }
    /// Acceleration limit.
    #[getter]
    fn max_acceleration(&self) -> f64 {
        self.limits.max_acceleration()
    }
    /// Jerk limit, or `None`.
    #[getter]
    fn max_jerk(&self) -> Option<f64> {
        self.limits.max_jerk()
    }

    fn __repr__(&self) -> String {
        let name = self
            .name
            .as_deref()
            .map_or(String::new(), |n| format!(", name={n:?}"));
        format!(
            "Axis({}, {}, {}, {}, {:?}{name})",
            self.limits.min(),
            self.limits.max(),
            self.limits.max_velocity(),
            self.limits.max_acceleration(),
            self.limits.max_jerk()
        )
    }
}

pub(crate) fn sync(name: &str) -> PyResult<Sync> {
    match name {
        "time" => Ok(Sync::Time),
        "phase" => Ok(Sync::Phase),
        "none" => Ok(Sync::None),
        other => Err(plan_error(format!(
            "sync \"{other}\": give \"time\" (arrive together), \"phase\" (and along a straight line where possible) or \"none\" (each axis as fast as it can)"
        ))),
    }
}

/// The online tracker: each `step()` advances one tick of `1 / rate` s
/// towards the last target set, within every axis's limits, replanning
/// from the state it is in whenever a new target comes (ruckig's online
/// semantics, and its numbers).
///
/// ```python
/// tr = Tracker([Axis(-90, 90, 180, 720, 5000)], rate=100)
/// tr.set_target([45.0])
/// pos, vel, acc = tr.step()           # rows of one (3, axes) array
/// ```
#[pyclass(module = "servoease")]
pub(crate) struct Tracker {
    inner: servoease::track::Tracker<f64, MAX_AXES>,
    n: usize,
}

impl Tracker {
    fn values(&self, what: &str, v: Vec<f64>) -> PyResult<[f64; MAX_AXES]> {
        if v.len() != self.n {
            return Err(plan_error(format!(
                "{what} has {} values for {} axes",
                v.len(),
                self.n
            )));
        }
        let mut out = [0.0; MAX_AXES];
        out[..self.n].copy_from_slice(&v);
        Ok(out)
    }

    fn state_rows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        arrays::rows(py, &self.inner.state()[..self.n])
    }
}

#[pymethods]
impl Tracker {
    /// A tracker for `axes` (a list of `Axis`, up to 16) stepped at `rate`
    /// Hz, at rest at `start` (default: each axis at 0, or its nearest
    /// bound).
    #[new]
    #[pyo3(signature = (axes, rate, *, sync="time", start=None))]
    fn new(axes: Vec<Axis>, rate: f64, sync: &str, start: Option<Vec<f64>>) -> PyResult<Self> {
        let n = axes.len();
        if n == 0 || n > MAX_AXES {
            return Err(plan_error(format!(
                "axes: {n}; a tracker has 1 to {MAX_AXES}"
            )));
        }
        let idle = AxisLimits::new(0.0, 0.0, 1.0, 1.0, None).map_err(plan_error)?;
        let lim: [AxisLimits<f64>; MAX_AXES] =
            std::array::from_fn(|k| axes.get(k).map_or(idle, |a| a.limits));
        let mut at = [0.0; MAX_AXES];
        match start {
            Some(s) => {
                if s.len() != n {
                    return Err(plan_error(format!(
                        "start has {} values for {n} axes",
                        s.len()
                    )));
                }
                at[..n].copy_from_slice(&s);
            }
            None => {
                for (p, l) in at.iter_mut().zip(&lim) {
                    *p = 0.0f64.clamp(l.min(), l.max());
                }
            }
        }
        for (k, (p, l)) in at.iter().zip(&lim).take(n).enumerate() {
            if !(l.min()..=l.max()).contains(p) {
                return Err(plan_error(format!(
                    "start[{k}] = {p} is outside the axis's [{}, {}]",
                    l.min(),
                    l.max()
                )));
            }
        }
        let inner = servoease::track::Tracker::new(lim, rate, self::sync(sync)?, at)
            .map_err(|e| plan_error(format!("Tracker(rate={rate}): {e}")))?;
        Ok(Tracker { inner, n })
    }

    /// Sets the target: `position` (one value per axis), and the
    /// `velocity` to pass it with (default: arrive at rest). Values past
    /// an axis's limits are clamped to them (counted in `clamped`).
    #[pyo3(signature = (position, velocity=None))]
    fn set_target(&mut self, position: Vec<f64>, velocity: Option<Vec<f64>>) -> PyResult<()> {
        let p = self.values("position", position)?;
        let v = match velocity {
            Some(v) => self.values("velocity", v)?,
            None => [0.0; MAX_AXES],
        };
        self.inner
            .set_target(&Target::passing(p, v))
            .map_err(|e| plan_error(format!("set_target: {e}")))
    }

    /// Advances one tick; returns the new state as one array of shape
    /// `(3, axes)`: rows position, velocity, acceleration (`pos, vel, acc
    /// = tracker.step()`).
    fn step<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.inner.step();
        self.state_rows(py)
    }

    /// Advances `ticks` ticks; returns `(position, velocity,
    /// acceleration)`, arrays of shape `(ticks, axes)`.
    fn steps<'py>(&mut self, py: Python<'py>, ticks: usize) -> PyResult<Bound<'py, PyTuple>> {
        let mut out: Vec<Sample<f64>> = Vec::with_capacity(ticks * self.n);
        for _ in 0..ticks {
            out.extend_from_slice(&self.inner.step()[..self.n]);
        }
        arrays::columns(py, ticks, self.n, &out, false)
    }

    /// Brings every axis to rest as fast as its limits allow (the target
    /// is kept; `set_target` moves again).
    fn halt(&mut self) {
        self.inner.halt();
    }

    /// Sets where the axes are (say, as read back), to replan from:
    /// positions, and optionally velocities and accelerations.
    #[pyo3(signature = (position, velocity=None, acceleration=None))]
    fn set_state(
        &mut self,
        position: Vec<f64>,
        velocity: Option<Vec<f64>>,
        acceleration: Option<Vec<f64>>,
    ) -> PyResult<()> {
        let p = self.values("position", position)?;
        let v = match velocity {
            Some(v) => self.values("velocity", v)?,
            None => [0.0; MAX_AXES],
        };
        let a = match acceleration {
            Some(a) => self.values("acceleration", a)?,
            None => [0.0; MAX_AXES],
        };
        let state = std::array::from_fn(|k| Sample::new(p[k], v[k], a[k]));
        self.inner.set_state(state).map_err(|e| {
            plan_error(format!(
                "set_state: {e} (positions within the axes' bounds, velocities and accelerations within their limits)"
            ))
        })
    }

    /// The state after the last step, as `step()` returns it: rows
    /// position, velocity, acceleration.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.state_rows(py)
    }

    /// `True` once every axis rests at the target.
    #[getter]
    fn settled(&self) -> bool {
        self.inner.is_settled()
    }

    /// Seconds from the last step until each axis reaches its target.
    #[getter]
    fn time_to_target(&self) -> Vec<f64> {
        self.inner.time_to_target()[..self.n].to_vec()
    }

    /// Target values clamped to the axes' limits so far.
    #[getter]
    fn clamped(&self) -> u32 {
        self.inner.clamped()
    }

    /// Seconds per tick.
    #[getter]
    fn period(&self) -> f64 {
        self.inner.period()
    }

    /// Number of axes.
    #[getter]
    fn axes(&self) -> usize {
        self.n
    }

    fn __repr__(&self) -> String {
        format!(
            "<Tracker: {} axes at {} Hz>",
            self.n,
            1.0 / self.inner.period()
        )
    }
}
