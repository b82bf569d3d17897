//! Streaming to a microcontroller that executes the motion itself
//! (`protocol = "link"`): the plan goes up as segments timed on the MCU's
//! clock, a bounded lookahead ahead of it, over Klipper's scheme of
//! blocks, acks and retransmission; the MCU's telemetry is checked tick
//! by tick against the host's own run of the same executor.
//!
//! - Clock: `GetClock` round trips, a least-squares fit of MCU ticks
//!   against host time over the last samples, refreshed twice a second.
//! - Window: at most 12 blocks unacknowledged; a block is sent again when
//!   its retransmission timeout (RFC 6298 from the measured round trips,
//!   25 ms to 5 s, doubling on each expiry) runs out, or at once on a nak.
//! - Lookahead: segments are sent once they start within a second of the
//!   MCU's estimated time, as long as its queue has room.
//! - Ctrl-C: `Stop` with the on-stop action, sent until it is acked.

mod clock;
pub(crate) mod follow;
mod mirror;
pub(super) mod report;
mod segments;
mod session;
mod watch;

use segments::MAX_PIECE_S;
use session::Session;
use watch::watch;

use super::options::{Options, Target};
use super::summary::{Outcome, StreamError, Summary};
use crate::motion::Motion;
use anyhow::{Context, Result, anyhow};
use servoease::onboard::{F32Engine, FixedEngine};
use servoease::proto::link::{self, Identity, Message, Numeric};
use std::sync::atomic::AtomicU32;
use std::time::Duration;

/// Streams `motion` to the MCU on the link.
pub(in crate::stream) fn run(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<Result<Outcome, StreamError>> {
    if opts.dry_run {
        return Err(anyhow!(
            "--dry-run: the link uploads segments, there are no frames to print"
        ));
    }
    // How many pieces (the count does not depend on the tick rate, which
    // the MCU tells: `watch` cuts them at its ticks).
    let planned = motion.plan.link_pieces(MAX_PIECE_S, 1000.0).len();
    on_the_link(motion, opts, planned, |s, channels, id, summary| {
        match id.numeric {
            Numeric::F32 => watch::<F32Engine>(motion, opts, interrupts, s, channels, id, summary),
            Numeric::I16F16 => {
                watch::<FixedEngine>(motion, opts, interrupts, s, channels, id, summary)
            }
        }
    })
}

/// Tracks the live targets of `input` on the MCU (`servoease follow` on
/// the link): each goes up as a [`Message::Track`] a moment ahead of the
/// MCU's clock, and the MCU's tracker moves the outputs at its tick rate.
///
/// # Errors
/// As [`run`]; an MCU without a tracker (the fixed-point one) before
/// anything moves.
pub(in crate::stream) fn run_targets(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    input: &mut follow::Targets<'_>,
) -> Result<Result<Outcome, StreamError>> {
    if opts.dry_run {
        return Err(anyhow!(
            "--dry-run on the link: the MCU runs the tracker; a dry run of the host's tracker needs a file of another protocol"
        ));
    }
    on_the_link(motion, opts, 0, |s, channels, id, summary| {
        match id.numeric {
            Numeric::F32 => follow::follow::<F32Engine>(
                motion, opts, interrupts, s, channels, id, summary, input,
            ),
            Numeric::I16F16 => Err(anyhow!(
                "the MCU computes in fixed point (I16F16) and has no tracker: the core's tracker is f32, which a Cortex-M0 runs in soft float with some 10 KiB of stack for a six-axis replan, beyond the micro:bit's 16 KiB; follow needs an MCU with an FPU (--qemu m4f), or stream a planned motion to this one"
            )),
        }
    })
}

/// The MCU reached (`--port`, `--sim` or `--qemu`), identified and
/// checked, and `body` run on the session with its channels, identity
/// and summary: `Ok(true)` from it for an interrupted run.
fn on_the_link(
    motion: &Motion,
    opts: &Options,
    planned: usize,
    body: impl FnOnce(&mut Session, &[u8], &Identity, &mut Summary) -> Result<bool>,
) -> Result<Result<Outcome, StreamError>> {
    let [ctl] = motion.controllers.as_slice() else {
        return Err(anyhow!(
            "protocol \"link\": the file must have that controller alone (the MCU executes the whole motion on its clock)"
        ));
    };
    let channels: Vec<u8> = motion.axes.iter().map(|a| a.channel).collect();
    let baud = opts.baud.unwrap_or(ctl.baud);
    // Where the MCU is.
    let mut sim = None;
    let mut qemu = None;
    let path = match &opts.target {
        Target::Ports(p) => p
            .first()
            .map(|(_, p)| p.clone())
            .ok_or_else(|| anyhow!("no port given"))?,
        Target::Sim => {
            let r = crate::sim::Started::start(
                ctl.protocol.as_ref(),
                baud,
                &crate::device::Setup {
                    ids: channels.clone(),
                    instant: false,
                    // Servos at the rate the file streams at.
                    baud: Some(baud),
                    ..Default::default()
                },
                None,
            )?;
            let p = r.label();
            sim = Some(r);
            p
        }
        Target::Qemu(machine) => {
            let q = crate::qemu::Qemu::boot(*machine)?;
            let p = q.path.clone();
            qemu = Some(q);
            p
        }
    };
    let log = match &opts.log {
        Some(p) => {
            let mut w =
                csv::Writer::from_path(p).with_context(|| format!("creating {}", p.display()))?;
            w.write_record(["t_s", "what", "seq", "bytes"])?;
            Some(w)
        }
        None => None,
    };
    let mut summary = Summary {
        planned: planned as u64,
        on_stop_done: format!("{:?}", opts.on_stop).to_lowercase(),
        ..Summary::default()
    };
    let shown = match (&sim, &qemu) {
        (Some(r), _) => format!("the simulated MCU {}", r.place()),
        (_, Some(q)) => format!("the {} under QEMU at {path}", q.machine),
        _ => path.clone(),
    };
    summary.ports.push((ctl.name.clone(), shown, 0));
    let opened = match &sim {
        Some(r) => r.open(baud),
        None => crate::ports::open(&path, baud),
    };
    let port = match opened {
        Ok(p) => p,
        Err(error) => return Ok(Err(StreamError { error, summary })),
    };
    let mut s = Session::new(port, log);
    let r = identify(&mut s, &channels).and_then(|id| body(&mut s, &channels, &id, &mut summary));
    summary.elapsed = s.t0.elapsed().as_secs_f64();
    summary.planned_elapsed = motion.plan.duration();
    summary.bytes = s.report.blocks;
    summary.onboard = Some(s.report.clone());
    if let Some(r) = sim {
        let _ = r.stop();
    }
    drop(qemu);
    Ok(match r {
        Ok(true) => Ok(Outcome::Interrupted(summary)),
        Ok(false) => Ok(Outcome::Done(summary)),
        Err(error) => Err(StreamError { error, summary }),
    })
}

/// Who the MCU is, checked against this tool and the file's channels.
fn identify(s: &mut Session, channels: &[u8]) -> Result<Identity> {
    // An MCU that already runs (a host before this one, killed) sends its
    // status with the sequence number it expects: start from that one.
    s.poll(Duration::from_millis(100))?;
    if let Some(seq) = s.heard_seq {
        (s.send_seq, s.acked) = (u64::from(seq), u64::from(seq));
    }
    s.inbox.clear();
    // QEMU's first bytes can take a second to come through.
    let id = match s.ask(Message::Identify, Duration::from_secs(10), |m| {
        matches!(m, Message::Identity(_))
    })? {
        Some((Message::Identity(i), _)) => i,
        _ => return Err(anyhow!("no answer from the MCU within 10.0 s")),
    };
    s.report.mcu = describe(&id);
    if id.version != link::VERSION {
        return Err(anyhow!(
            "the MCU speaks link version {}, this tool {}",
            id.version,
            link::VERSION
        ));
    }
    if let Some(&c) = channels.iter().find(|&&c| c >= id.outputs) {
        return Err(anyhow!(
            "channel {c}: the MCU has {} outputs (0 to {})",
            id.outputs,
            id.outputs.saturating_sub(1)
        ));
    }
    Ok(id)
}

fn describe(id: &Identity) -> String {
    format!(
        "link v{}, {} ticks/s, {} outputs, a queue of {} segments, {}",
        id.version,
        id.tick_hz,
        id.outputs,
        id.queue,
        match id.numeric {
            Numeric::F32 => "f32",
            Numeric::I16F16 => "fixed point (I16F16)",
        }
    )
}
