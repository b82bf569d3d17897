//! Eases and profiles: `Ease(name)`, and `Profile.time_optimal`,
//! `.s_curve`, `.eased`, `.synchronized`, each evaluated at one time or
//! sampled at a rate into numpy arrays.

use crate::arrays::{self, Times};
use crate::plan_error;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use servoease::{
    AccelShape, AnyEase, ConstAccel, Ease as _, Keyed, Limits, Move, PiecewiseSine, Profile as _,
    SCurve, Sample, TimeOptimal, TimeSync, VelocityCurve,
};

/// The eases by the names motion files give them.
pub(crate) const EASES: [&str; 7] = [
    "linear",
    "sine",
    "cubic",
    "piecewise-sine",
    "const-accel",
    "keyed",
    "velocity",
];

/// Axes a synchronized move carries.
pub(crate) const MAX_AXES: usize = 16;

fn build_ease(
    name: &str,
    k1: Option<f64>,
    k2: Option<f64>,
    t1: Option<f64>,
    t2: Option<f64>,
    keys: Option<Vec<[f64; 2]>>,
) -> PyResult<AnyEase<f64>> {
    let err = |what: &str, e: servoease::Error| plan_error(format!("ease \"{name}\": {what}{e}"));
    let only = |allowed: &[&str]| -> PyResult<()> {
        let given = [
            ("k1", k1.is_some()),
            ("k2", k2.is_some()),
            ("t1", t1.is_some()),
            ("t2", t2.is_some()),
            ("keys", keys.is_some()),
        ];
        match given.iter().find(|(k, set)| *set && !allowed.contains(k)) {
            Some((k, _)) => Err(plan_error(format!(
                "ease \"{name}\" does not take {k} (it takes: {})",
                if allowed.is_empty() {
                    "nothing".to_string()
                } else {
                    allowed.join(", ")
                }
            ))),
            None => Ok(()),
        }
    };
    Ok(match name {
        "linear" => {
            only(&[])?;
            AnyEase::Linear
        }
        "sine" => {
            only(&[])?;
            AnyEase::Sine
        }
        "cubic" => {
            only(&[])?;
            AnyEase::Cubic
        }
        "piecewise-sine" => {
            only(&["k1", "k2"])?;
            AnyEase::PiecewiseSine(
                PiecewiseSine::new(k1.unwrap_or(0.25), k2.unwrap_or(0.75))
                    .map_err(|e| err("k1, k2: ", e))?,
            )
        }
        "const-accel" => {
            only(&["t1", "t2"])?;
            AnyEase::ConstAccel(
                ConstAccel::new(t1.unwrap_or(0.25), t2.unwrap_or(0.75))
                    .map_err(|e| err("t1, t2: ", e))?,
            )
        }
        "keyed" | "velocity" => {
            only(&["keys"])?;
            let keys = keys.ok_or_else(|| {
                plan_error(format!(
                    "ease \"{name}\" needs keys=[[t, {}], ...]",
                    if name == "keyed" { "s" } else { "v" }
                ))
            })?;
            if name == "keyed" {
                AnyEase::Keyed(Keyed::new(&keys).map_err(|e| err("keys: ", e))?)
            } else {
                AnyEase::Velocity(VelocityCurve::new(&keys).map_err(|e| err("keys: ", e))?)
            }
        }
        other => {
            return Err(plan_error(format!(
                "unknown ease \"{other}\" (the eases: {})",
                EASES.join(", ")
            )));
        }
    })
}

/// A normalized ease: progress `s` from 0 to 1 over `t` from 0 to 1, by
/// the names motion files use (`servoease.EASES`).
///
/// `ease(t)` gives `s` (a float, or an array for an array of `t`);
/// `ease.eval(t)` gives `(s, ds/dt, d²s/dt²)`.
#[pyclass(module = "servoease", frozen, from_py_object)]
#[derive(Clone)]
pub(crate) struct Ease {
    name: String,
    ease: AnyEase<f64>,
}

#[pymethods]
impl Ease {
    #[new]
    #[pyo3(signature = (name, *, k1=None, k2=None, t1=None, t2=None, keys=None))]
    fn new(
        name: &str,
        k1: Option<f64>,
        k2: Option<f64>,
        t1: Option<f64>,
        t2: Option<f64>,
        keys: Option<Vec<[f64; 2]>>,
    ) -> PyResult<Self> {
        Ok(Ease {
            name: name.to_string(),
            ease: build_ease(name, k1, k2, t1, t2, keys)?,
        })
    }

    /// The ease's name.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    fn __call__<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match Times::of(t)? {
            Times::One(t) => self.ease.eval(t).pos.into_pyobject(py)?.into_any(),
            Times::Many(ts) => ts
                .iter()
                .map(|&t| self.ease.eval(t).pos)
                .collect::<Vec<_>>()
                .into_pyarray(py)
                .into_any(),
        })
    }

    /// `(s, ds/dt, d²s/dt²)` at `t` (clamped to [0, 1]): floats, or
    /// arrays for an array of `t`.
    fn eval<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        match Times::of(t)? {
            Times::One(t) => arrays::one(py, &[self.ease.eval(t)], true),
            Times::Many(ts) => {
                let s: Vec<Sample<f64>> = ts.iter().map(|&t| self.ease.eval(t)).collect();
                arrays::columns(py, s.len(), 1, &s, true)
            }
        }
    }

    fn __repr__(&self) -> String {
        format!("Ease({:?})", self.name)
    }
}

#[derive(Clone)]
enum Kind {
    Optimal(TimeOptimal<f64>),
    SCurve(SCurve<f64>),
    Eased(Box<Move<f64, AnyEase<f64>, 1>>),
    Sync(Box<TimeSync<f64, MAX_AXES>>, usize),
}

impl Kind {
    fn duration(&self) -> f64 {
        match self {
            Kind::Optimal(p) => p.duration(),
            Kind::SCurve(p) => p.duration(),
            Kind::Eased(p) => p.duration(),
            Kind::Sync(p, _) => p.duration(),
        }
    }

    fn axes(&self) -> usize {
        match self {
            Kind::Sync(_, n) => *n,
            _ => 1,
        }
    }

    /// Appends the samples of every axis at `t`.
    fn eval_into(&self, t: f64, out: &mut Vec<Sample<f64>>) {
        match self {
            Kind::Optimal(p) => out.push(p.eval(t)),
            Kind::SCurve(p) => out.push(p.eval(t)),
            Kind::Eased(p) => out.extend(p.eval(t)),
            Kind::Sync(p, n) => out.extend(p.eval(t).into_iter().take(*n)),
        }
    }

    /// The times of `samples(rate)`: `k / rate`, and the exact end last.
    fn grid(&self, rate: f64) -> Result<Vec<f64>, servoease::Error> {
        Ok(match self {
            Kind::Optimal(p) => p.samples(rate)?.map(|(t, _)| t).collect(),
            Kind::SCurve(p) => p.samples(rate)?.map(|(t, _)| t).collect(),
            Kind::Eased(p) => p.samples(rate)?.map(|(t, _)| t).collect(),
            Kind::Sync(p, _) => p.samples(rate)?.map(|(t, _)| t).collect(),
        })
    }
}

fn limits(v: f64, a: f64, d: Option<f64>, axis: &str) -> PyResult<Limits<f64>> {
    let lim = Limits::new(v, a)
        .map_err(|e| plan_error(format!("{axis}max_velocity, max_acceleration: {e}")))?;
    match d {
        Some(d) => lim
            .with_deceleration(d)
            .map_err(|e| plan_error(format!("{axis}max_deceleration: {e}"))),
        None => Ok(lim),
    }
}

fn shape(name: &str) -> PyResult<AccelShape> {
    match name {
        "constant" | "trapezoid" => Ok(AccelShape::Constant),
        "sine" => Ok(AccelShape::Sine),
        other => Err(plan_error(format!(
            "shape \"{other}\": give \"constant\" (a trapezoid of velocity) or \"sine\" (sine-shaped acceleration)"
        ))),
    }
}

/// A move of one or more axes over a finite time: a pure function of time
/// `t` in seconds, clamped to `[0, duration]`.
///
/// Build one with `Profile.time_optimal`, `Profile.s_curve`,
/// `Profile.eased` or `Profile.synchronized`; evaluate with `at(t)`, or
/// sample with `sample(rate)` into numpy arrays.
#[pyclass(module = "servoease", frozen)]
pub(crate) struct Profile {
    kind: Kind,
}

#[pymethods]
impl Profile {
    /// The fastest move from `start` to `end` under a velocity and an
    /// acceleration limit (and a deceleration limit, if given), from rest
    /// or from `start_velocity`, ending at rest. `shape="sine"` makes the
    /// acceleration sine-shaped instead of constant.
    #[staticmethod]
    #[pyo3(signature = (start, end, max_velocity, max_acceleration, *, max_deceleration=None, start_velocity=0.0, shape="constant"))]
    fn time_optimal(
        start: f64,
        end: f64,
        max_velocity: f64,
        max_acceleration: f64,
        max_deceleration: Option<f64>,
        start_velocity: f64,
        shape: &str,
    ) -> PyResult<Self> {
        let lim = limits(max_velocity, max_acceleration, max_deceleration, "")?;
        let p = TimeOptimal::plan(start, start_velocity, end, lim, self::shape(shape)?)
            .map_err(|e| plan_error(format!("time_optimal({start}, {end}): {e}")))?;
        Ok(Profile {
            kind: Kind::Optimal(p),
        })
    }

    /// The fastest move under velocity, acceleration and jerk limits (a
    /// seven-phase S-curve, ruckig's), from rest or from
    /// `start_velocity` and `start_acceleration`, ending at rest.
    #[staticmethod]
    #[pyo3(signature = (start, end, max_velocity, max_acceleration, max_jerk, *, start_velocity=0.0, start_acceleration=0.0))]
    fn s_curve(
        start: f64,
        end: f64,
        max_velocity: f64,
        max_acceleration: f64,
        max_jerk: f64,
        start_velocity: f64,
        start_acceleration: f64,
    ) -> PyResult<Self> {
        let lim = limits(max_velocity, max_acceleration, None, "")?;
        let from = Sample {
            pos: start,
            vel: start_velocity,
            acc: start_acceleration,
        };
        let p = SCurve::retarget(from, end, lim, max_jerk)
            .map_err(|e| plan_error(format!("s_curve({start}, {end}): {e}")))?;
        Ok(Profile {
            kind: Kind::SCurve(p),
        })
    }

    /// A move from `start` to `end` in `duration` seconds along an ease
    /// (a name from `servoease.EASES`, or an `Ease`; default `"cubic"`).
    #[staticmethod]
    #[pyo3(signature = (start, end, duration, ease=None))]
    fn eased(
        start: f64,
        end: f64,
        duration: f64,
        ease: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let e = match ease.map(|e| (e, e.extract::<Ease>())) {
            None => AnyEase::Cubic,
            Some((_, Ok(e))) => e.ease,
            Some((ease, Err(_))) => {
                let name: String = ease
                    .extract()
                    .map_err(|_| plan_error("ease: give a name from servoease.EASES or an Ease"))?;
                build_ease(&name, None, None, None, None, None)?
            }
        };
        let p = Move::new([start], [end], duration, e)
            .map_err(|e| plan_error(format!("eased({start}, {end}, {duration}): {e}")))?;
        Ok(Profile {
            kind: Kind::Eased(Box::new(p)),
        })
    }

    /// Several axes from `start` to `end` (sequences of equal length, up
    /// to 16), each under its own limits (a number applies to every
    /// axis), arriving together: the slowest axis sets the duration and
    /// the others are planned to take exactly as long. Axes with a
    /// `max_jerk` move along S-curves.
    #[staticmethod]
    #[pyo3(signature = (start, end, max_velocity, max_acceleration, max_jerk=None, *, shape="constant"))]
    fn synchronized(
        start: Vec<f64>,
        end: Vec<f64>,
        max_velocity: &Bound<'_, PyAny>,
        max_acceleration: &Bound<'_, PyAny>,
        max_jerk: Option<&Bound<'_, PyAny>>,
        shape: &str,
    ) -> PyResult<Self> {
        let n = start.len();
        if n == 0 || n > MAX_AXES {
            return Err(plan_error(format!(
                "start: {n} axes; a synchronized move has 1 to {MAX_AXES}"
            )));
        }
        if end.len() != n {
            return Err(plan_error(format!(
                "end has {} values for {n} axes in start",
                end.len()
            )));
        }
        let v = per_axis(max_velocity, n, "max_velocity")?;
        let a = per_axis(max_acceleration, n, "max_acceleration")?;
        let j = match max_jerk {
            Some(j) if !j.is_none() => Some(per_axis(j, n, "max_jerk")?),
            _ => None,
        };
        let mut p0 = [0.0; MAX_AXES];
        let mut p1 = [0.0; MAX_AXES];
        let mut lim = [Limits::new(1.0, 1.0).map_err(plan_error)?; MAX_AXES];
        let mut jerk = [None; MAX_AXES];
        for k in 0..n {
            p0[k] = start[k];
            p1[k] = end[k];
            lim[k] = limits(v[k], a[k], None, &format!("axis {k}: "))?;
            jerk[k] = j.as_ref().map(|j| j[k]);
        }
        let p = TimeSync::with_jerk(p0, p1, lim, self::shape(shape)?, jerk)
            .map_err(|e| plan_error(format!("synchronized: {e}")))?;
        Ok(Profile {
            kind: Kind::Sync(Box::new(p), n),
        })
    }

    /// Total duration, seconds.
    #[getter]
    fn duration(&self) -> f64 {
        self.kind.duration()
    }

    /// How many axes it moves.
    #[getter]
    fn axes(&self) -> usize {
        self.kind.axes()
    }

    /// `(position, velocity, acceleration)` at `t` seconds (clamped to
    /// `[0, duration]`): floats for one axis and one `t`; arrays of one
    /// value per `t`, or per axis, or `(len(t), axes)`.
    fn at<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let flat = self.kind.axes() == 1;
        let mut out = Vec::new();
        match Times::of(t)? {
            Times::One(t) => {
                self.kind.eval_into(t, &mut out);
                arrays::one(py, &out, flat)
            }
            Times::Many(ts) => {
                out.reserve(ts.len() * self.kind.axes());
                for &t in &ts {
                    self.kind.eval_into(t, &mut out);
                }
                arrays::columns(py, ts.len(), self.kind.axes(), &out, flat)
            }
        }
    }

    /// Samples at `t = 0, 1/rate, 2/rate, …` and exactly at the end:
    /// `(t, position, velocity, acceleration)`, numpy arrays (2-D,
    /// `(len(t), axes)`, for several axes).
    fn sample<'py>(&self, py: Python<'py>, rate: f64) -> PyResult<Bound<'py, PyTuple>> {
        let ts = self
            .kind
            .grid(rate)
            .map_err(|e| plan_error(format!("rate {rate}: {e}")))?;
        let flat = self.kind.axes() == 1;
        let mut out = Vec::with_capacity(ts.len() * self.kind.axes());
        for &t in &ts {
            self.kind.eval_into(t, &mut out);
        }
        let cols = arrays::columns(py, ts.len(), self.kind.axes(), &out, flat)?;
        let mut items = vec![ts.into_pyarray(py).into_any()];
        items.extend(cols.iter());
        PyTuple::new(py, items)
    }

    fn __repr__(&self) -> String {
        let kind = match &self.kind {
            Kind::Optimal(_) => "time_optimal",
            Kind::SCurve(_) => "s_curve",
            Kind::Eased(_) => "eased",
            Kind::Sync(..) => "synchronized",
        };
        format!(
            "<Profile {kind}: {} axes, {:.6} s>",
            self.kind.axes(),
            self.kind.duration()
        )
    }
}

/// A limit per axis from a number (every axis) or a sequence of `n`.
fn per_axis(x: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(v) = x.extract::<f64>() {
        return Ok(vec![v; n]);
    }
    let v: Vec<f64> = x
        .extract()
        .map_err(|_| plan_error(format!("{what}: give a number or {n} numbers")))?;
    if v.len() != n {
        return Err(plan_error(format!(
            "{what} has {} values for {n} axes",
            v.len()
        )));
    }
    Ok(v)
}
