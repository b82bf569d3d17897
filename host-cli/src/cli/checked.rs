//! Raw option values checked against what they apply to: the motion file
//! (`--protocol`, `--baud`, `--rate`), the output paths (before any work),
//! and the target of a stream. Each check fails with a [`Failure::Usage`]
//! that names the option.

use super::Failure;
use crate::motion::{self, Motion};
use crate::output;
use crate::stream::Target;
use std::path::Path;

/// Loads `file`; with `protocol`, checks that every controller speaks it.
///
/// # Errors
/// The motion file's own error, or the mismatch, naming the controller.
pub fn load(file: &Path, protocol: Option<&str>) -> Result<Motion, Failure> {
    // The motion error already names the file, line and key.
    let m = motion::load(file).map_err(|e| Failure::Usage(anyhow::Error::new(e)))?;
    if let Some(p) = protocol
        && let Some(c) = m.controllers.iter().find(|c| c.info().name != p)
    {
        return Err(Failure::usage(format_args!(
            "--protocol {p} does not match {}'s controller {} (protocol = \"{}\")",
            file.display(),
            c.name,
            c.info().name
        )));
    }
    Ok(m)
}

/// `--baud`, checked as the file's would be: a rate its one controller
/// runs at (with several, each gives its own in the file).
///
/// # Errors
/// A rate the controller does not run at, or a file with several.
pub fn baud(baud: Option<i64>, m: &Motion) -> Result<Option<u32>, Failure> {
    match (baud, m.controllers.as_slice()) {
        (None, _) => Ok(None),
        (Some(b), [c]) => c
            .info()
            .check_baud(b)
            .map(Some)
            .map_err(|why| Failure::usage(format_args!("--baud {why}"))),
        (Some(_), _) => Err(Failure::usage(
            "--baud: the file has several controllers; give each its baud in the file",
        )),
    }
}

/// `--rate`, or the file's `rate_hz`.
///
/// # Errors
/// A rate that is not above 0 and at most 10 kHz.
pub fn rate(r: Option<f64>, m: &Motion) -> Result<f64, Failure> {
    match r {
        Some(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => Ok(r),
        Some(r) => Err(Failure::usage(format_args!(
            "--rate {r} must be above 0 and at most 10000 Hz"
        ))),
        None => Ok(m.rate_hz),
    }
}

/// Checks every output path before any work: `(path, option)`.
///
/// # Errors
/// The first path that cannot be written, or a `--plot` of another kind
/// than `.svg` or `.png`.
pub fn outputs(paths: &[(Option<&Path>, &str)]) -> Result<(), Failure> {
    for (p, what) in paths {
        if let Some(p) = p {
            let checked = if *what == "--plot" {
                output::plottable(p)
            } else {
                output::writable(p, what)
            };
            checked.map_err(Failure::Usage)?;
        }
    }
    Ok(())
}

/// Refuses a stream or follow with nowhere to send to, naming every way
/// to choose one.
///
/// # Errors
/// No `--port`, `--sim`, `--qemu` or `--dry-run`.
pub fn some_target(
    ports: &[String],
    sim: bool,
    qemu: Option<crate::qemu::Machine>,
    dry_run: bool,
) -> Result<(), Failure> {
    if ports.is_empty() && !sim && qemu.is_none() && !dry_run {
        return Err(Failure::usage(
            "no target: give --port PATH (one --port NAME=PATH per controller with several), --sim for simulated controllers, --qemu [m4f|m0] for the firmware under QEMU (protocol = \"link\"), or --dry-run to print the frames",
        ));
    }
    Ok(())
}

/// The stream's target from `--qemu`, `--sim` or the `--port`s, each
/// `PATH` or `NAME=PATH` (a name has no slash).
pub fn target(qemu: Option<crate::qemu::Machine>, sim: bool, ports: &[String]) -> Target {
    if let Some(machine) = qemu {
        Target::Qemu(machine)
    } else if sim {
        Target::Sim
    } else {
        Target::Ports(
            ports
                .iter()
                .map(|p| match p.split_once('=') {
                    Some((n, path)) if !n.contains('/') && !n.contains('\\') => {
                        (Some(n.to_string()), path.to_string())
                    }
                    _ => (None, p.clone()),
                })
                .collect(),
        )
    }
}

/// `--ids` for a `servoease sim` of `info`: only on a bus, each ID one
/// it addresses; without it, ID 1, as servos leave the factory.
///
/// # Errors
/// `--ids` for a controller with channels, or an ID it cannot have.
pub fn ids(ids: Option<Vec<u8>>, info: &crate::protocol::Info) -> Result<Vec<u8>, Failure> {
    match (ids, info.bus) {
        (Some(_), false) => Err(Failure::usage(format_args!(
            "--ids applies to bus servos ({}); a {} has its own channels",
            crate::protocol::buses().join(", "),
            info.name
        ))),
        (Some(ids), true) => match ids.iter().find(|&&id| id > info.max_channel) {
            Some(id) => Err(Failure::usage(format_args!(
                "--ids: {id} is not a {} servo ID (0 to {})",
                info.name, info.max_channel
            ))),
            None => Ok(ids),
        },
        (None, _) => Ok(vec![1]),
    }
}
