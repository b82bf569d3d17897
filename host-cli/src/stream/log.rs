//! The `--log` table: one row per frame sent, every row of the same shape.

use crate::protocol::ReadBack;
use anyhow::{Context, Result};

pub(crate) fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&format!("{b:02X}"));
    }
    s
}

/// What a logged frame is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// Sent once before the motion (torque on).
    Preamble,
    /// A setpoint of the motion.
    Setpoint,
    /// The on-stop action's outputs-off frame.
    Off,
    /// A frame of the on-stop move home.
    Home,
    /// A frame of the move from where the servos were found to the
    /// motion's start, before it.
    Approach,
    /// A feed hold was asked for (a mark, no frame).
    Hold,
    /// A resume was asked for (a mark, no frame).
    Resume,
}

impl Kind {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Kind::Preamble => "preamble",
            Kind::Setpoint => "setpoint",
            Kind::Off => "off",
            Kind::Home => "home",
            Kind::Approach => "approach",
            Kind::Hold => "hold",
            Kind::Resume => "resume",
        }
    }
}

/// The `--log` table: one row per frame sent to a controller, every row of
/// the same shape: `scheduled_s, sent_s, <axis>…, bytes, kind`, with
/// `--verify` `reply, <axis>_read…` (controller units; empty where no reply
/// came), and last `controller`. A row fills the cells of its controller's
/// axes; the others are empty.
pub(crate) struct Log {
    w: csv::Writer<std::fs::File>,
    axes: usize,
    verify: bool,
}

impl Log {
    pub(crate) fn create(path: &std::path::Path, axes: &[String], verify: bool) -> Result<Self> {
        let mut w = csv::Writer::from_path(path)
            .with_context(|| format!("creating log {}", path.display()))?;
        let mut h = vec!["scheduled_s".to_string(), "sent_s".to_string()];
        h.extend(axes.iter().cloned());
        h.push("bytes".into());
        h.push("kind".into());
        if verify {
            h.push("reply".into());
            h.extend(axes.iter().map(|a| format!("{a}_read")));
        }
        h.push("controller".into());
        w.write_record(&h)?;
        w.flush()?;
        Ok(Log {
            w,
            axes: axes.len(),
            verify,
        })
    }

    /// One frame sent to `controller`, whose axes are `mine` (indices into
    /// every axis); `values` are every axis's, `read` this controller's.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn row(
        &mut self,
        kind: Kind,
        scheduled: f64,
        sent: f64,
        controller: &str,
        mine: &[usize],
        values: Option<&[Option<i32>]>,
        bytes: &[u8],
        read: Option<&ReadBack>,
    ) -> Result<()> {
        let cell = |v: Option<i32>| v.map_or(String::new(), |x| x.to_string());
        let mut r = vec![format!("{scheduled:.6}"), format!("{sent:.6}")];
        for i in 0..self.axes {
            let v = values
                .filter(|_| mine.contains(&i))
                .and_then(|v| v.get(i).copied().flatten());
            r.push(cell(v));
        }
        r.push(hex(bytes));
        r.push(kind.name().into());
        if self.verify {
            match read {
                Some(rb) => {
                    r.push(
                        match (rb.lost as usize, rb.bad_checksums + rb.retried) {
                            (0, 0) => "ok",
                            (0, _) => "ok when asked again",
                            (n, _) if n == rb.values.len() => "lost",
                            _ => "partial",
                        }
                        .into(),
                    );
                    for i in 0..self.axes {
                        let v = mine
                            .iter()
                            .position(|&m| m == i)
                            .and_then(|k| rb.values.get(k).copied().flatten());
                        r.push(cell(v));
                    }
                }
                None => r.extend(std::iter::repeat_n(String::new(), self.axes + 1)),
            }
        }
        r.push(controller.to_string());
        self.w.write_record(&r)?;
        self.w.flush()?;
        Ok(())
    }
}
