//! Writing to the controllers: one frame to one port (or, in a dry run, to
//! stdout), the torque-on preamble, and the log row of each.

use super::{Kind, PortFailed, Sink, Ticker, failed, hex};
use crate::protocol::ReadBack;
use anyhow::anyhow;
use std::io::Write;

impl Ticker<'_> {
    /// Writes `bytes` to link `k`, or for a dry run prints them after
    /// `lead` (the planned time, or `None` for the preamble).
    pub(super) fn put(
        &mut self,
        k: usize,
        lead: Option<f64>,
        bytes: &[u8],
    ) -> Result<(), PortFailed> {
        let several = self.several();
        let Some(link) = self.links.get_mut(k) else {
            return Ok(());
        };
        let written = match &mut link.sink {
            Sink::Port(port) => port.write_all(bytes).map_err(|e| {
                anyhow!(
                    "{} failed after {} of {} frames: {e}; the port is gone or the controller stopped answering",
                    link.path,
                    self.summary.frames,
                    self.summary.planned
                )
            }),
            Sink::Print => match self.out.as_mut() {
                Some(out) => {
                    let lead = lead.map_or_else(|| "preamble".to_string(), |t| format!("{t:.6}"));
                    let name = if several { format!(" {}", link.ctl.name) } else { String::new() };
                    writeln!(out, "{lead}{name} {}", hex(bytes)).map_err(Into::into)
                }
                None => Ok(()),
            },
        };
        if let Err(error) = written {
            link.failed = true;
            return Err(PortFailed { error });
        }
        if let Some(p) = self.summary.ports.get_mut(k) {
            p.2 += bytes.len() as u64;
        }
        self.summary.bytes += bytes.len() as u64;
        Ok(())
    }

    /// A feed hold or resume asked for at `planned`, as its own row of the
    /// log (no frame, no controller).
    pub(super) fn mark(&mut self, mark: super::hold::Mark, planned: f64) -> Result<(), PortFailed> {
        let kind = match mark {
            super::hold::Mark::Hold => Kind::Hold,
            super::hold::Mark::Resume => Kind::Resume,
        };
        let sent = self.t0.elapsed().as_secs_f64();
        match self.log.as_mut() {
            Some(l) => l
                .row(kind, planned, sent, "", &[], None, &[], None)
                .map_err(failed),
            None => Ok(()),
        }
    }

    pub(super) fn log_row(
        &mut self,
        k: usize,
        kind: Kind,
        planned: f64,
        values: Option<&[Option<i32>]>,
        bytes: &[u8],
        read: Option<&ReadBack>,
    ) -> Result<(), PortFailed> {
        let (Some(l), Some(link)) = (self.log.as_mut(), self.links.get(k)) else {
            return Ok(());
        };
        l.row(
            kind,
            planned,
            self.summary.elapsed,
            &link.ctl.name,
            &link.axes,
            values,
            bytes,
            read,
        )
        .map_err(failed)
    }

    /// Sends each live controller's torque-on preamble.
    pub(super) fn preamble(&mut self) -> Result<(), PortFailed> {
        for k in 0..self.links.len() {
            let mut pre = Vec::new();
            if let Some(link) = self.links.get(k) {
                link.ctl
                    .protocol
                    .preamble(&link.channels, &mut pre)
                    .map_err(failed)?;
            }
            if pre.is_empty() {
                continue;
            }
            self.put(k, None, &pre).map_err(|mut f| {
                f.error = f.error.context("sending the torque-on preamble");
                f
            })?;
            self.log_row(k, Kind::Preamble, 0.0, None, &pre, None)?;
        }
        Ok(())
    }
}
