//! What is checked and opened before a byte is sent: which port each
//! controller is on, and whether its serial line can carry the motion.

use super::options::{Options, Target};
use crate::motion::{Controller, Motion};
use crate::protocol::LineUse;
use anyhow::{Result, anyhow};

/// The port path of each controller, in file order.
pub(super) fn ports_for(motion: &Motion, target: &Target) -> Result<Vec<String>> {
    let Target::Ports(given) = target else {
        return Ok(Vec::new());
    };
    let names: Vec<&str> = motion.controllers.iter().map(|c| c.name.as_str()).collect();
    if let ([(None, path)], [_]) = (given.as_slice(), names.as_slice()) {
        return Ok(vec![path.clone()]);
    }
    let mut out = vec![None; names.len()];
    for (name, path) in given {
        let Some(name) = name else {
            return Err(anyhow!(
                "--port {path}: the file has several controllers ({}); give each as --port NAME=PATH",
                names.join(", ")
            ));
        };
        let k = names.iter().position(|n| n == name).ok_or_else(|| {
            anyhow!(
                "--port {name}={path}: no controller named \"{name}\" (the file has {})",
                names.join(", ")
            )
        })?;
        if let Some(slot) = out.get_mut(k) {
            if slot.is_some() {
                return Err(anyhow!("--port {name}=…: given twice"));
            }
            *slot = Some(path.clone());
        }
    }
    out.into_iter()
        .zip(&names)
        .map(|(p, n)| {
            p.ok_or_else(|| anyhow!("--port: none given for controller \"{n}\" (--port {n}=PATH)"))
        })
        .collect()
}

/// Refuses a motion a serial line cannot carry: each tick's bytes (and
/// with `--verify` the queries, replies and reply delays) must fit in one
/// period at the baud rate.
pub(super) fn check_line(
    motion: &Motion,
    ctl: &Controller,
    axes: &[usize],
    channels: &[u8],
    baud: u32,
    tick_ms: u16,
    opts: &Options,
) -> Result<()> {
    // The longest frame: every axis at the end of its range with the most
    // digits (only SSC-32's ASCII frames vary in length).
    let widest: Vec<i32> = axes
        .iter()
        .filter_map(|&i| motion.axes.get(i))
        .map(|a| {
            let (lo, hi) = a.calibration.out_range();
            lo.max(hi)
        })
        .collect();
    let u = LineUse::of(
        ctl.protocol.as_ref(),
        channels,
        &widest,
        tick_ms,
        opts.verify,
    )?;
    let need = u.seconds(baud, ctl.info().reply_delay);
    let period = 1.0 / opts.rate_hz;
    if need > period {
        let fits = (1.0 / need).floor();
        let what = if opts.verify {
            format!(
                "{} bytes out and {} back, {} replies",
                u.sent, u.received, u.replies
            )
        } else {
            format!("{} bytes", u.sent)
        };
        let whose = if motion.controllers.len() > 1 {
            format!(" to {}", ctl.name)
        } else {
            String::new()
        };
        return Err(anyhow!(
            "the serial line{whose} is too slow: each frame takes {what}, {:.3} ms at {baud} baud, and {} Hz leaves {:.3} ms; the highest rate that fits is {fits} Hz (lower rate_hz or --rate, or raise the baud rate)",
            need * 1e3,
            opts.rate_hz,
            period * 1e3
        ));
    }
    Ok(())
}
