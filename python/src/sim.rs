//! `Simulator`: a simulated controller on a fresh pseudo-terminal, for
//! users' own tests: open its `port` as a real one, then read its record.

use crate::{link_error, plan_error};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::collections::HashMap;

/// The protocols' names, as motion files spell them.
pub(crate) fn protocols() -> Vec<&'static str> {
    servoease_cli::protocol::names()
}

/// A simulated controller (`"dynamixel"`, `"feetech"`, `"lx16a"`,
/// `"maestro"`, `"ssc32"`) on a fresh pseudo-terminal (Linux, macOS): its
/// `port` opens like a real serial port, it answers as the product does,
/// and it records every command it decoded.
///
/// ```python
/// with Simulator("feetech", ids=[1, 2], baud=1_000_000) as sim:
///     ...  # point your code (or a Streamer) at sim.port
///     goals = sim.goal_positions(1)
/// ```
#[pyclass(module = "servoease")]
pub(crate) struct Simulator {
    protocol: String,
    #[cfg(unix)]
    running: Option<servoease_cli::sim::OnPty>,
    port: String,
    counts: Option<(u64, u64)>,
}

impl Simulator {
    #[cfg(unix)]
    fn on(&self) -> PyResult<&servoease_cli::sim::OnPty> {
        self.running
            .as_ref()
            .ok_or_else(|| link_error(format!("the {} simulator is closed", self.protocol)))
    }

    #[cfg(unix)]
    fn records(&self) -> PyResult<Vec<servoease_cli::device::Record>> {
        Ok(self.on()?.record())
    }
}

#[pymethods]
impl Simulator {
    /// Starts it: `ids` the servos on the bus (default: one at ID 1),
    /// `baud` their rate (default: the product's factory rate), `start`
    /// where each stands, `{id: position}` in its own units (default: the
    /// middle), `instant` servos that reach each goal at once, and
    /// `options` a motion file's `[controller]` options (`series`,
    /// `crc`, `device`).
    #[new]
    #[pyo3(signature = (protocol, *, ids=None, baud=None, start=None, instant=false, options=None, seed=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        protocol: &str,
        ids: Option<Vec<u8>>,
        baud: Option<u32>,
        start: Option<HashMap<u8, f64>>,
        instant: bool,
        options: Option<HashMap<String, Bound<'_, PyAny>>>,
        seed: Option<u64>,
    ) -> PyResult<Self> {
        let mut s = servoease_cli::sim::Simulator::new(protocol)
            .keep_record()
            .instant(instant);
        if let Some(ids) = &ids {
            s = s.ids(ids);
        }
        if let Some(b) = baud {
            s = s.baud(b);
        }
        for (id, p) in start.unwrap_or_default() {
            s = s.start_at(id, p);
        }
        for (k, v) in options.unwrap_or_default() {
            let value: toml::Value = if let Ok(b) = v.extract::<bool>() {
                b.into()
            } else if let Ok(i) = v.extract::<i64>() {
                i.into()
            } else if let Ok(t) = v.extract::<String>() {
                t.into()
            } else {
                return Err(plan_error(format!(
                    "options[{k:?}]: give a bool, an int or a str"
                )));
            };
            s = s.option(&k, value);
        }
        if let Some(seed) = seed {
            s = s.seed(seed);
        }
        #[cfg(unix)]
        {
            let on = s.start().map_err(|e| {
                plan_error(format!("Simulator({protocol:?}): {}", crate::chain(&e)))
            })?;
            Ok(Simulator {
                protocol: protocol.to_string(),
                port: on.path.clone(),
                running: Some(on),
                counts: None,
            })
        }
        #[cfg(not(unix))]
        {
            let _ = s;
            Err(link_error(
                "Simulator: the simulated controllers serve pseudo-terminals, which this platform lacks (use Linux or macOS, or `servoease sim` on one)",
            ))
        }
    }

    /// The device path to open, as a real serial port.
    #[getter]
    fn port(&self) -> &str {
        &self.port
    }

    /// The protocol it speaks.
    #[getter]
    fn protocol(&self) -> &str {
        &self.protocol
    }

    /// Every command decoded so far: dicts of `t` (seconds on the
    /// simulator's clock), `command` (`goal_position`, `torque`, `ping`,
    /// `read`, `rejected`, …), `id` (or `None`), `value` and `arg` (str).
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        #[cfg(unix)]
        {
            let out = PyList::empty(py);
            for r in self.records()? {
                let d = PyDict::new(py);
                d.set_item("t", r.t)?;
                d.set_item("command", &r.command)?;
                d.set_item("id", r.id)?;
                d.set_item("value", &r.value)?;
                d.set_item("arg", &r.arg)?;
                out.append(d)?;
            }
            Ok(out)
        }
        #[cfg(not(unix))]
        {
            let _ = (py, PyDict::new(py));
            Err(link_error("the simulator is not running"))
        }
    }

    /// The goal positions servo (or channel) `id` received, in its own
    /// units: `(t, value)` numpy arrays (`command` names another
    /// command of the record).
    #[pyo3(signature = (id, command="goal_position"))]
    fn goal_positions<'py>(
        &self,
        py: Python<'py>,
        id: u8,
        command: &str,
    ) -> PyResult<Bound<'py, PyTuple>> {
        #[cfg(unix)]
        let recs = self.records()?;
        #[cfg(not(unix))]
        let recs: Vec<servoease_cli::device::Record> = Vec::new();
        let (mut t, mut v) = (Vec::new(), Vec::new());
        for r in recs
            .iter()
            .filter(|r| r.id == Some(id) && r.command == command)
        {
            if let Ok(x) = r.value.parse::<f64>() {
                t.push(r.t);
                v.push(x);
            }
        }
        PyTuple::new(
            py,
            [t.into_pyarray(py).into_any(), v.into_pyarray(py).into_any()],
        )
    }

    /// Where servo `id` is now, in its own units (`None`: no such servo).
    fn position(&self, py: Python<'_>, id: u8) -> PyResult<Option<f64>> {
        #[cfg(unix)]
        {
            let on = self.on()?;
            py.detach(|| on.with(move |s, t| s.position(t, id)))
                .map_err(|e| link_error(crate::chain(&e)))
        }
        #[cfg(not(unix))]
        {
            let _ = (py, id);
            Err(link_error("the simulator is not running"))
        }
    }

    /// Changes its faults as `servoease sim` takes them: `"fault
    /// 3=overload@2"`, `"drop-replies 0.1"`, `"silent 2"`, `"clear"`, …
    fn faults(&self, line: &str) -> PyResult<()> {
        #[cfg(unix)]
        {
            self.on()?
                .faults()
                .set(line)
                .map_err(|e| plan_error(format!("faults({line:?}): {}", crate::chain(&e))))
        }
        #[cfg(not(unix))]
        {
            let _ = line;
            Err(link_error("the simulator is not running"))
        }
    }

    /// Stops it; returns `(commands decoded, frames rejected)`. Closing
    /// twice returns the same.
    fn close(&mut self, py: Python<'_>) -> PyResult<(u64, u64)> {
        if let Some(c) = self.counts {
            return Ok(c);
        }
        #[cfg(unix)]
        {
            let Some(on) = self.running.take() else {
                return Ok((0, 0));
            };
            let c = py
                .detach(|| on.stop())
                .map_err(|e| link_error(crate::chain(&e)))?;
            self.counts = Some(c);
            Ok(c)
        }
        #[cfg(not(unix))]
        {
            let _ = py;
            Ok((0, 0))
        }
    }

    /// `True` until `close()`.
    #[getter]
    fn running(&self) -> bool {
        #[cfg(unix)]
        {
            self.running.is_some()
        }
        #[cfg(not(unix))]
        {
            false
        }
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &mut self,
        py: Python<'_>,
        exc_type: Option<&Bound<'_, PyAny>>,
        exc_value: Option<&Bound<'_, PyAny>>,
        traceback: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<bool> {
        let _ = (exc_type, exc_value, traceback);
        self.close(py)?;
        Ok(false)
    }

    fn __repr__(&self) -> String {
        format!("<Simulator {} on {}>", self.protocol, self.port)
    }
}

impl Drop for Simulator {
    fn drop(&mut self) {
        // Garbage-collected without close(): its thread ends too.
        #[cfg(unix)]
        if let Some(on) = self.running.take() {
            let _ = on.stop();
        }
    }
}
