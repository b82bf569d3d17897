//! `servoease._servoease`: the compiled half of the `servoease` Python
//! package. Everything here is a thin, checked layer over the Rust
//! crates: the core's eases, profiles and tracker, and the tool's motion
//! files, streaming and simulator. The package's `__init__.py`
//! re-exports it; `servoease/_servoease.pyi` gives its types.
//!
//! Errors: what the caller gave (a limit, a target, a motion file) is a
//! [`PlanError`] (a `ValueError`), carrying the core's or the motion
//! file's own message; what the line did (a port that cannot be opened
//! or vanished, a controller that stopped answering) is a [`LinkError`]
//! (an `OSError`).

// Host code: vectors are indexed where the bounds are plain.
#![allow(clippy::indexing_slicing)]

use pyo3::prelude::*;

mod arrays;
mod motion;
mod profiles;
mod sim;
mod streamer;
mod tracker;

pyo3::create_exception!(
    servoease,
    PlanError,
    pyo3::exceptions::PyValueError,
    "A limit, target, rate, ease or motion file servoease refuses; the message names what and where."
);
pyo3::create_exception!(
    servoease,
    MotionFileError,
    PlanError,
    "A motion file servoease refuses: the tool's message, and its `file`, `line`, `column` (0 where unknown), `key` and `reason`."
);
pyo3::create_exception!(
    servoease,
    LinkError,
    pyo3::exceptions::PyOSError,
    "A port that cannot be opened or failed, or a controller that stopped answering."
);

/// A [`PlanError`] with `message`.
pub(crate) fn plan_error(message: impl std::fmt::Display) -> PyErr {
    PlanError::new_err(message.to_string())
}

/// A [`LinkError`] with `message`.
pub(crate) fn link_error(message: impl std::fmt::Display) -> PyErr {
    LinkError::new_err(message.to_string())
}

/// An `anyhow` chain as one line: "outer: inner: …".
pub(crate) fn chain(e: &anyhow::Error) -> String {
    format!("{e:#}")
}

#[pymodule]
fn _servoease(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PlanError", py.get_type::<PlanError>())?;
    m.add("MotionFileError", py.get_type::<MotionFileError>())?;
    m.add("LinkError", py.get_type::<LinkError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("EASES", profiles::EASES.to_vec())?;
    m.add("PROTOCOLS", sim::protocols())?;
    m.add_class::<profiles::Ease>()?;
    m.add_class::<profiles::Profile>()?;
    m.add_class::<tracker::Axis>()?;
    m.add_class::<tracker::Tracker>()?;
    m.add_class::<motion::Motion>()?;
    m.add_class::<motion::Plan>()?;
    m.add_class::<streamer::Streamer>()?;
    m.add_class::<streamer::Summary>()?;
    m.add_class::<sim::Simulator>()?;
    Ok(())
}
