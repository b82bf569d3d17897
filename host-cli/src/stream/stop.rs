//! The on-stop action: hold, outputs off, or a limited move home, on every
//! controller still there.

use super::log::Kind;
use super::options::{OnStop, Options};
use super::ticker::{PortFailed, Ticker, failed};
use crate::motion::Motion;
use anyhow::{Result, anyhow};
use servoease::{AnyEase, Profile};
use std::sync::atomic::AtomicU32;
use std::time::Instant;

/// The on-stop action on every live controller.
pub(super) fn on_stop(
    tk: &mut Ticker<'_>,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<(), PortFailed> {
    let at = tk.summary.planned_elapsed;
    match opts.on_stop {
        OnStop::Hold => {}
        OnStop::Off => {
            for k in 0..tk.links.len() {
                let mut bytes = Vec::new();
                match tk.links.get(k) {
                    Some(l) if !l.failed => {
                        if let Some(r) = l.ctl.protocol.off(&l.channels, &mut bytes) {
                            r.map_err(failed)?;
                        }
                    }
                    _ => continue,
                }
                tk.put(k, Some(at), &bytes).map_err(|mut f| {
                    f.error = f.error.context("sending the outputs-off command");
                    f
                })?;
                tk.log_row(k, Kind::Off, at, None, &bytes, None)?;
            }
            tk.summary.on_stop_frames += 1;
        }
        OnStop::Home => {
            let from = tk.last.clone().unwrap_or_else(|| tk.motion.plan.at(at));
            let mv = home_move(tk.motion, &from).map_err(failed)?;
            let n = tk.motion.axes.len();
            let ticks = mv
                .samples(opts.rate_hz)
                .map_err(|e| failed(anyhow!("planning the move home: {e}")))?
                .map(|(t, s)| {
                    let pos = s.iter().take(n).map(|x| x.pos).collect::<Vec<f64>>();
                    (t, pos, None)
                });
            if tk.play(Kind::Home, ticks, Instant::now(), at, interrupts, 2)? {
                tk.summary.on_stop_done =
                    "home, cut short by a second Ctrl-C: holding where it was".into();
            }
        }
    }
    Ok(())
}

/// A sine move from `from` to every axis's home over one second, longer if
/// the axes' limits ask for it.
pub(super) fn home_move(
    motion: &Motion,
    from: &[f64],
) -> Result<servoease::Move<f64, AnyEase<f64>, { crate::plan::MAX_AXES }>> {
    let home: Vec<f64> = motion.axes.iter().map(|a| a.home).collect();
    let mut dur = 1.0f64;
    let (vn, an) = crate::plan::ease_peaks(&AnyEase::Sine);
    for ((a, &p0), &p1) in motion.axes.iter().zip(from).zip(&home) {
        let d = (p1 - p0).abs();
        if let Some(v) = a.max_velocity {
            dur = dur.max(d * vn / v);
        }
        if let Some(acc) = a.max_acceleration {
            dur = dur.max((d * an / acc).sqrt());
        }
    }
    let pad = |v: &[f64]| -> [f64; crate::plan::MAX_AXES] {
        std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0))
    };
    servoease::Move::new(pad(from), pad(&home), dur, AnyEase::<f64>::Sine)
        .map_err(|e| anyhow!("planning the move home: {e}"))
}

/// Before the motion: where `found` (the positions read back, axis units)
/// says a bus servo stands away from the motion's start (its home), a
/// limited move there (as the move home), so that the first frame does
/// not jump. Axes not found, or whose controller reports only the target
/// it was sent (Maestro, SSC-32), start at their home as before. A Ctrl-C
/// during it lets it end (at rest at the start), then the motion's own
/// stop takes over; a second stops at once.
pub(super) fn approach(
    tk: &mut Ticker<'_>,
    opts: &Options,
    found: &[Option<f64>],
    interrupts: &AtomicU32,
) -> Result<(), PortFailed> {
    let motion = tk.motion;
    let mut from: Vec<f64> = motion.axes.iter().map(|a| a.home).collect();
    let mut farthest: Option<(String, f64)> = None;
    for link in tk.links.iter().filter(|l| l.ctl.info().bus && !l.failed) {
        for &i in &link.axes {
            let (Some(a), Some(Some(p)), Some(f)) =
                (motion.axes.get(i), found.get(i), from.get_mut(i))
            else {
                continue;
            };
            let p = p.clamp(a.min.min(a.max), a.max.max(a.min));
            let d = (p - a.home).abs();
            // Within one controller unit: already there.
            if d > a.units_per_step() {
                *f = p;
                if farthest.as_ref().is_none_or(|(_, m)| d > *m) {
                    farthest = Some((a.name.clone(), d));
                }
            }
        }
    }
    if farthest.is_none() {
        return Ok(());
    }
    tk.summary.approach_from = farthest;
    let mv = home_move(motion, &from).map_err(failed)?;
    let n = motion.axes.len();
    let ticks = mv
        .samples(opts.rate_hz)
        .map_err(|e| failed(anyhow!("planning the move to the start: {e}")))?
        .map(|(t, s)| {
            let pos = s.iter().take(n).map(|x| x.pos).collect::<Vec<f64>>();
            (t, pos, None)
        });
    tk.play(Kind::Approach, ticks, Instant::now(), 0.0, interrupts, 2)?;
    Ok(())
}
