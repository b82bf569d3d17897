//! `--verify`: reading positions back after each frame, and what the
//! summary keeps of it.

use super::{PortFailed, Sink, Ticker, failed};
use crate::protocol::{self, ReadBack};
use anyhow::anyhow;

impl Ticker<'_> {
    /// `--verify` after one frame of link `k`: reads positions back, counts
    /// what was lost, keeps the largest |sent − read| per axis.
    pub(super) fn read_back(&mut self, k: usize, sent: &[i32]) -> Result<ReadBack, PortFailed> {
        let Some(link) = self.links.get_mut(k) else {
            return Err(failed(anyhow!("no such controller")));
        };
        let Sink::Port(port) = &mut link.sink else {
            return Err(failed(anyhow!("--verify needs a port")));
        };
        let rb = protocol::read_back(
            link.ctl.protocol.as_ref(),
            &link.channels,
            link.baud,
            port.as_mut(),
        )
        .map_err(|e| {
            link.failed = true;
            PortFailed {
                error: e.context(format!(
                    "--verify: reading positions back from {}",
                    link.path
                )),
            }
        })?;
        let axes = &self.motion.axes;
        let Some((_, r)) = self.summary.replies.get_mut(k) else {
            return Ok(rb);
        };
        r.asked += rb.values.len() as u64;
        r.retried += u64::from(rb.retried);
        r.lost += u64::from(rb.lost);
        r.bad_checksums += u64::from(rb.bad_checksums);
        for ((tr, &s), v) in r.tracking.iter_mut().zip(sent).zip(&rb.values) {
            if let (Some(v), Some(a)) = (v, axes.iter().find(|a| a.name == tr.0)) {
                let units = (i64::from(*v) - i64::from(s)).abs();
                if units > tr.1 {
                    tr.1 = units;
                    tr.2 = a.units_per_step() * units as f64;
                }
            }
        }
        Ok(rb)
    }
}
