//! Numbers in, numbers out: one time or an array of them, and samples as
//! numpy arrays (one column per axis) built without a Python loop.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use servoease::Sample;

/// Times asked for: one `float`, or anything numpy reads as a 1-D array.
pub(crate) enum Times {
    One(f64),
    Many(Vec<f64>),
}

impl Times {
    /// `t` as a float or an array of floats.
    pub(crate) fn of(t: &Bound<'_, PyAny>) -> PyResult<Times> {
        if let Ok(x) = t.extract::<f64>() {
            return Ok(Times::One(x));
        }
        let a: PyArrayLike1<'_, f64, AllowTypeChange> = t.extract().map_err(|_| {
            crate::plan_error(format!(
                "t: expected a float or a 1-D array of floats, got {}",
                t.get_type()
                    .name()
                    .map_or_else(|_| "?".to_string(), |n| n.to_string())
            ))
        })?;
        Ok(Times::Many(a.as_array().to_vec()))
    }
}

/// Rows of samples, `axes` to a row, as `(position, velocity,
/// acceleration)` arrays: 1-D for one axis (`flat`), else `(rows, axes)`.
pub(crate) fn columns<'py>(
    py: Python<'py>,
    rows: usize,
    axes: usize,
    samples: &[Sample<f64>],
    flat: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    let pick = |f: fn(&Sample<f64>) -> f64| -> Vec<f64> { samples.iter().map(f).collect() };
    let (p, v, a) = (pick(|s| s.pos), pick(|s| s.vel), pick(|s| s.acc));
    if flat {
        return PyTuple::new(
            py,
            [
                p.into_pyarray(py).into_any(),
                v.into_pyarray(py).into_any(),
                a.into_pyarray(py).into_any(),
            ],
        );
    }
    let shape = |x: Vec<f64>| {
        Array2::from_shape_vec((rows, axes), x).map_err(|e| crate::plan_error(e.to_string()))
    };
    PyTuple::new(
        py,
        [
            shape(p)?.into_pyarray(py).into_any(),
            shape(v)?.into_pyarray(py).into_any(),
            shape(a)?.into_pyarray(py).into_any(),
        ],
    )
}

/// One sample per axis as a tuple: floats for one axis, else arrays.
pub(crate) fn one<'py>(
    py: Python<'py>,
    samples: &[Sample<f64>],
    flat: bool,
) -> PyResult<Bound<'py, PyTuple>> {
    match (flat, samples.first()) {
        (true, Some(s)) => PyTuple::new(py, [s.pos, s.vel, s.acc]),
        _ => columns(py, 1, samples.len(), samples, true),
    }
}

/// One sample per axis as one `(3, axes)` array: rows position, velocity,
/// acceleration (`pos, vel, acc = a` unpacks it). One allocation, for a
/// call made every tick.
pub(crate) fn rows<'py>(
    py: Python<'py>,
    samples: &[Sample<f64>],
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let n = samples.len();
    let mut v = Vec::with_capacity(3 * n);
    v.extend(samples.iter().map(|s| s.pos));
    v.extend(samples.iter().map(|s| s.vel));
    v.extend(samples.iter().map(|s| s.acc));
    Ok(Array2::from_shape_vec((3, n), v)
        .map_err(|e| crate::plan_error(e.to_string()))?
        .into_pyarray(py))
}
