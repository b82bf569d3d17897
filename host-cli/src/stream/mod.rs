//! Real-time streaming of a plan to its controllers over serial ports: one
//! clock for all of them (frame k of every controller is due at
//! t0 + k/rate), one tick loop for the motion, its dry run and the on-stop
//! action.

pub(crate) mod hold;
mod log;
mod onboard;
pub use onboard::follow::Targets;
mod options;
pub(crate) mod pacer;
mod requests;
mod setup;
mod stop;
mod summary;
mod ticker;

pub use hold::{FeedReport, RATE_MAX};
pub use options::{OnStop, Options, ReadBack, Target};
pub use pacer::Pacing;
pub use requests::FeedHoldRequests;
pub use summary::{Lateness, Outcome, PacingReport, Replies, StreamError, Summary};
pub use ticker::{MAX_MISSES, SILENCE};

use crate::motion::Motion;
use crate::sim;
use anyhow::{Result, anyhow};
use log::{Kind, Log};
use pacer::Pacer;
use servoease::Profile;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;
use ticker::{Link, PortFailed, Sink, Ticker, failed};

/// Streams `motion` as `opts` say. `interrupts` counts Ctrl-C presses: the
/// first stops the motion at the next frame and performs the on-stop
/// action on every controller, a second one cuts a move home short.
///
/// # Errors
/// A [`StreamError`] (exit code 1): a port could not be opened, failed or
/// vanished mid-stream (the on-stop action then runs on the others), or a
/// device stopped answering `--verify`. Problems with the options
/// themselves (an on-stop action or `--verify` a protocol cannot do, a
/// motion a line is too slow for, ports that do not match the
/// controllers) are plain errors returned before anything is opened.
pub fn run(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<Result<Outcome, StreamError>> {
    if motion.controllers.iter().any(|c| c.protocol.onboard()) {
        return onboard::run(motion, opts, interrupts);
    }
    if let (Some(ms), Some(c)) = (opts.deadline_ms, motion.controllers.first()) {
        return Err(anyhow!(
            "--deadline {ms}: only the onboard link (protocol = \"link\") has an MCU that acts on the host's silence; this file's controller speaks {}",
            c.protocol.info().name
        ));
    }
    if let (Some(t), Some(c)) = (&opts.trace, motion.controllers.first()) {
        return Err(anyhow!(
            "--trace {}: only the onboard link (protocol = \"link\") has MCU ticks to trace; this file's controller speaks {} (--log records every frame sent)",
            t.display(),
            c.protocol.info().name
        ));
    }
    run_with(motion, opts, interrupts, None)
}

/// The setpoints of one tick: `(t, position of every axis)`, `t` in
/// seconds from the first tick.
pub type Setpoint = (f64, Vec<f64>);

/// A live source of setpoints ([`run_live`]): one per tick, and where to
/// start.
pub trait Live: Iterator<Item = Setpoint> {
    /// Where `--verify` found the axes before the first setpoint, in axis
    /// units and the file's axis order (`None` where a controller did not
    /// answer): the source's motion starts there, not at home.
    fn start_at(&mut self, found: &[Option<f64>]);
}

/// Streams setpoints from a live source (`servoease follow`) with the very
/// pacing, read-back, log and on-stop action of [`run`]: `ticks` gives one
/// setpoint per tick at `opts.rate_hz` and ends when the motion does.
/// The source answers a first stop (`interrupts` at 1) and a feed hold
/// itself, bringing its axes to rest before it ends or while held; its
/// end with `interrupts` above 0 is a stop (the on-stop action follows),
/// and a second stop ends the stream at once.
///
/// # Errors
/// As [`run`]; the onboard link is refused (it streams segments, not
/// setpoints).
pub fn run_live(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    ticks: &mut dyn Live,
) -> Result<Result<Outcome, StreamError>> {
    if motion.controllers.iter().any(|c| c.protocol.onboard()) {
        return Err(anyhow!(
            "a controller with protocol = \"link\" tracks targets on the MCU: use run_targets"
        ));
    }
    run_with(motion, opts, interrupts, Some(ticks))
}

/// Tracks live targets on the MCU (`follow` on a file with `protocol =
/// "link"`): the MCU's tracker moves the outputs, each target sent a
/// moment ahead of its clock and every tick's duties checked.
///
/// # Errors
/// As [`run`]; an MCU without a tracker, before anything moves.
pub fn run_targets(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    input: &mut Targets<'_>,
) -> Result<Result<Outcome, StreamError>> {
    onboard::run_targets(motion, opts, interrupts, input)
}

fn run_with(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    live: Option<&mut dyn Live>,
) -> Result<Result<Outcome, StreamError>> {
    if matches!(opts.target, Target::Qemu(_)) {
        return Err(anyhow!(
            "--qemu boots the onboard firmware: the file's controller must have protocol = \"link\""
        ));
    }
    let tick_ms = (1000.0 / opts.rate_hz).round().clamp(1.0, 30_000.0) as u16;
    if opts.baud.is_some() && motion.controllers.len() > 1 {
        return Err(anyhow!(
            "--baud: the file has several controllers; give each its baud in the file"
        ));
    }
    let paths = if opts.dry_run {
        Vec::new()
    } else {
        setup::ports_for(motion, &opts.target)?
    };
    let mut links = Vec::new();
    for (k, ctl) in motion.controllers.iter().enumerate() {
        let name = ctl.info().name;
        let mut probe = Vec::new();
        if opts.on_stop == OnStop::Off && ctl.protocol.off(&[0], &mut probe).is_none() {
            return Err(anyhow!(
                "--on-stop off: the {name} protocol has no command that switches outputs off; use hold or home"
            ));
        }
        if opts.verify && ctl.protocol.query(&[0], &mut probe).is_none() {
            return Err(anyhow!(
                "--verify: {name} positions cannot be read back by this tool"
            ));
        }
        let axes: Vec<usize> = motion.axes_of(k).map(|(i, _)| i).collect();
        let channels: Vec<u8> = axes
            .iter()
            .filter_map(|&i| motion.axes.get(i).map(|a| a.channel))
            .collect();
        let baud = opts.baud.unwrap_or(ctl.baud);
        setup::check_line(motion, ctl, &axes, &channels, baud, tick_ms, opts)?;
        links.push(Link {
            ctl,
            axes,
            channels,
            sink: Sink::Print,
            path: paths.get(k).cloned().unwrap_or_default(),
            baud,
            misses: 0,
            silent: Vec::new(),
            heard: Vec::new(),
            reader: crate::protocol::Reader::default(),
            failed: false,
            frame: Vec::with_capacity(256),
        });
    }
    let samples = motion
        .plan
        .samples(opts.rate_hz)
        .map_err(|e| anyhow!("sampling at {} Hz: {e}", opts.rate_hz))?;
    let names: Vec<String> = motion.axes.iter().map(|a| a.name.clone()).collect();
    let mut summary = Summary {
        planned: if live.is_some() {
            0
        } else {
            samples.len() as u64
        },
        on_stop_done: format!("{:?}", opts.on_stop).to_lowercase(),
        ..Summary::default()
    };
    if opts.verify {
        summary.replies = links
            .iter()
            .map(|l| {
                let tracking: Vec<(String, i64, f64)> = l
                    .axes
                    .iter()
                    .filter_map(|&i| motion.axes.get(i))
                    .map(|a| (a.name.clone(), 0, 0.0))
                    .collect();
                (
                    l.ctl.name.clone(),
                    Replies {
                        received: vec![0; tracking.len()],
                        tracking,
                        ..Replies::default()
                    },
                )
            })
            .collect();
    }

    // Everything that can fail before a byte is sent has been checked.
    let log = match &opts.log {
        Some(p) => Some(Log::create(p, &names, opts.verify)?),
        None => None,
    };
    let several = links.len() > 1;
    let mut sims = Vec::new();
    if matches!(opts.target, Target::Sim) && !opts.dry_run {
        for link in &mut links {
            let record = opts.sim_record.as_ref().map(|p| {
                if several {
                    let file = p
                        .file_name()
                        .map_or_else(String::new, |f| f.to_string_lossy().into_owned());
                    p.with_file_name(format!("{}-{file}", link.ctl.name))
                } else {
                    p.clone()
                }
            });
            // The simulated bus holds the motion's servos.
            let r = sim::Started::start(
                link.ctl.protocol.as_ref(),
                link.baud,
                &crate::device::Setup {
                    ids: link.channels.clone(),
                    instant: false,
                    // Servos at the rate the file streams at.
                    baud: Some(link.baud),
                    ..Default::default()
                },
                record.as_deref(),
            )?;
            link.path = r.label();
            sims.push((link.ctl.name.clone(), r));
        }
    }
    for (k, link) in links.iter().enumerate() {
        let shown = match sims.get(k) {
            _ if opts.dry_run => "(dry run)".to_string(),
            None => link.path.clone(),
            Some((_, r)) => format!("simulated {} {}", link.ctl.info().name, r.place()),
        };
        summary.ports.push((link.ctl.name.clone(), shown, 0));
    }
    let mut out = None;
    if opts.dry_run {
        out = Some(std::io::stdout().lock());
    } else {
        for k in 0..links.len() {
            let Some(link) = links.get_mut(k) else {
                continue;
            };
            let opened = match sims.get(k) {
                Some((_, r)) => r.open(link.baud),
                None => crate::ports::open(&link.path, link.baud),
            };
            match opened {
                Ok(port) => link.sink = Sink::Port(port),
                Err(error) => {
                    drop(links);
                    stop_sims(sims, &mut summary);
                    return Ok(Err(StreamError { error, summary }));
                }
            }
        }
    }
    let bar = (opts.progress && !opts.dry_run && live.is_none()).then(|| {
        let pb = indicatif::ProgressBar::new(summary.planned);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} frames  {elapsed_precise} elapsed, {eta_precise} left{msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    let mut tk = Ticker {
        motion,
        links,
        log,
        summary,
        pacer: Pacer::new(opts.pacing, opts.rate_hz),
        verify: opts.verify,
        tick_ms,
        period: std::time::Duration::from_secs_f64(1.0 / opts.rate_hz),
        bar,
        t0: Instant::now(),
        out,
        last: None,
        progress: None,
        read_back: opts.read_back.clone(),
    };
    let outcome = stream_all(&mut tk, opts, samples, live, interrupts);
    if let Some(b) = &tk.bar {
        if outcome.is_err() {
            b.abandon();
        } else {
            b.finish_and_clear();
        }
    }
    // Wait until the last bytes are on the wire (tcdrain): closing a port
    // with output still queued can discard it.
    let mut drained = Ok(());
    for link in &mut tk.links {
        if let (Sink::Port(port), false) = (&mut link.sink, link.failed)
            && let Err(e) = port.flush()
            && drained.is_ok()
        {
            drained = Err(failed(
                anyhow!(e).context(format!("draining {}", link.path)),
            ));
        }
    }
    if let Some(o) = tk.out.as_mut() {
        let _ = o.flush();
    }
    let Ticker {
        mut summary, links, ..
    } = tk;
    drop(links);
    stop_sims(sims, &mut summary);
    let res = outcome.and_then(|stopped| drained.map(|()| stopped));
    Ok(match res {
        Ok(true) => Ok(Outcome::Interrupted(summary)),
        Ok(false) => Ok(Outcome::Done(summary)),
        Err(PortFailed { error, .. }) => Err(StreamError { error, summary }),
    })
}

fn stop_sims(sims: Vec<(String, sim::Started)>, summary: &mut Summary) {
    for (name, r) in sims {
        if let Ok((c, rj)) = r.stop() {
            summary.simulator.push((name, c, rj));
        }
    }
}

/// The preamble, the motion, and on Ctrl-C (or a port that failed) the
/// on-stop action on every controller still there. Returns whether it was
/// interrupted.
fn stream_all(
    tk: &mut Ticker<'_>,
    opts: &Options,
    samples: servoease::Samples<'_, f64, crate::plan::Plan>,
    mut live: Option<&mut dyn Live>,
    interrupts: &AtomicU32,
) -> Result<bool, PortFailed> {
    // Every servo must answer before anything is sent; a live source
    // starts where `--verify` finds the axes (read before the clock
    // starts, so that the first frame is not late).
    let on_port = tk.links.iter().any(|l| matches!(l.sink, Sink::Port(_)));
    let found = if opts.verify && on_port {
        Some(tk.check_all_answer()?)
    } else if on_port {
        // Bus servos say where they are: the motion starts from there
        // (nothing is asked of other controllers).
        Some(tk.read_start(true)?)
    } else {
        None
    };
    tk.preamble()?;
    if let (Some(l), Some(found)) = (live.as_mut(), &found) {
        l.start_at(found);
    } else if let (None, Some(found)) = (&live, &found)
        && let Err(f) = stop::approach(tk, opts, found, interrupts)
    {
        // As a failure during the motion: the controllers still there
        // get the on-stop action.
        if tk.links.iter().any(|l| !l.failed) {
            let _ = stop::on_stop(tk, opts, interrupts);
        }
        return Err(f);
    }
    let t0 = Instant::now();
    tk.t0 = t0;
    let played = if let Some(live) = live {
        // The source answers the first stop itself (it brings the axes
        // to rest, then ends); a second one stops at once.
        let ticks = live.map(|(t, p)| (t, p, None));
        let played = tk.play(Kind::Setpoint, ticks, t0, 0.0, interrupts, 2);
        tk.summary.planned = tk.summary.frames;
        match played {
            Ok(false) if interrupts.load(Ordering::Relaxed) > 0 => Ok(true),
            other => other,
        }
    } else {
        let planned = samples.len() as u64;
        // The first stop brings the motion to rest within the axes'
        // limits (the feed hold's ramp), then the on-stop action; a second
        // one stops at the next frame.
        let ticks = hold::FeedHold::new(
            &tk.motion.plan,
            &tk.motion.axes,
            opts.rate_hz,
            Arc::clone(&opts.feed_hold),
            planned,
        )
        .stop_on(interrupts);
        let progress = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let mut ticks = ticks.progress_into(Arc::clone(&progress));
        tk.progress = Some(progress);
        let played = tk.play(Kind::Setpoint, &mut ticks, t0, 0.0, interrupts, 2);
        let report = ticks.report();
        if report.holds > 0 {
            tk.summary.feed = Some(report);
        }
        match played {
            Ok(false) if ticks.stopped() => Ok(true),
            other => other,
        }
    };
    let stopped = match played {
        Ok(false) => return Ok(false),
        Ok(true) => true,
        // A port failed, or a servo went silent: the controllers still
        // there get the on-stop action.
        Err(f) if tk.links.iter().any(|l| !l.failed) => {
            let _ = stop::on_stop(tk, opts, interrupts);
            return Err(f);
        }
        Err(f) => return Err(f),
    };
    stop::on_stop(tk, opts, interrupts)?;
    Ok(stopped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serialport::SerialPort;
    use std::io::Read;
    use std::time::Duration;

    /// A motion of one Maestro axis, 0.1 s at 50 Hz (6 frames).
    fn motion() -> Motion {
        let text = "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"a\"\nchannel = 3\nmin = -90.0\nmax = 90.0\nhome = 0.0\n[[move]]\nto = { a = 45.0 }\nduration = 0.1\nease = \"linear\"\n";
        crate::motion::parse(std::path::Path::new("t.toml"), text).unwrap()
    }

    fn options(target: Target, on_stop: OnStop) -> Options {
        Options {
            target,
            baud: None,
            rate_hz: 50.0,
            log: None,
            trace: None,
            deadline_ms: None,
            verify: false,
            on_stop,
            dry_run: false,
            progress: false,
            sim_record: None,
            pacing: Pacing::Spin,
            feed_hold: Arc::default(),
            read_back: None,
        }
    }

    /// Set Target, compact (Maestro user's guide): 0x84, channel, then the
    /// target in quarter-µs, low 7 bits and high 7 bits.
    fn set_target(channel: u8, quarter_us: u16) -> [u8; 4] {
        [
            0x84,
            channel,
            (quarter_us & 0x7F) as u8,
            (quarter_us >> 7) as u8,
        ]
    }

    /// Streams `m` to a pseudo-terminal and returns what arrived.
    fn stream_to_pty(
        m: &Motion,
        on_stop: OnStop,
        presses: u32,
    ) -> (Result<Outcome, StreamError>, Vec<u8>) {
        let (mut master, path) = crate::sim::pty().unwrap();
        master.set_timeout(Duration::from_millis(50)).unwrap();
        let reader = std::thread::spawn(move || {
            let mut got = Vec::new();
            let mut buf = [0u8; 256];
            let mut idle = 0;
            while idle < 20 {
                match master.read(&mut buf) {
                    Ok(n) if n > 0 => {
                        got.extend_from_slice(&buf[..n]);
                        idle = 0;
                    }
                    // After a hang-up serialport reports it before the
                    // bytes still queued: read those directly.
                    Err(_) if master.bytes_to_read().is_ok_and(|n| n > 0) => {
                        use std::os::fd::AsRawFd;
                        if let Ok(n) = nix::unistd::read(master.as_raw_fd(), &mut buf) {
                            got.extend_from_slice(&buf[..n]);
                        }
                    }
                    _ => {
                        idle += 1;
                        std::thread::sleep(Duration::from_millis(50));
                    }
                }
            }
            got
        });
        let interrupts = AtomicU32::new(presses);
        let opts = options(Target::Ports(vec![(None, path)]), on_stop);
        let out = run(m, &opts, &interrupts).unwrap();
        (out, reader.join().unwrap())
    }

    #[test]
    fn every_frame_reaches_the_port_as_the_manual_encodes_it() {
        let m = motion();
        let (out, got) = stream_to_pty(&m, OnStop::Hold, 0);
        let s = match out {
            Ok(Outcome::Done(s)) => s,
            Ok(Outcome::Interrupted(s)) => panic!("interrupted: {s}"),
            Err(e) => panic!("{}: {}", e.error, e.summary),
        };
        assert_eq!((s.frames, s.planned), (6, 6));
        // Linear from 0° to 45° over 0.1 s: 1500 µs + 1000/180·a µs.
        let want: Vec<u8> = (0..6)
            .flat_map(|k| {
                let a = 45.0 * f64::from(k) / 5.0;
                let q = (4.0 * (1500.0 + 1000.0 * a / 180.0)).round() as u16;
                set_target(3, q)
            })
            .collect();
        assert_eq!(got, want);
        assert_eq!(s.bytes, 24);
        assert!(s.lateness.count() == 6 && s.elapsed >= 0.1);
    }

    #[test]
    fn an_interrupt_before_the_first_frame_sends_only_the_on_stop_action() {
        let m = motion();
        let (out, got) = stream_to_pty(&m, OnStop::Off, 1);
        let s = match out {
            Ok(Outcome::Interrupted(s)) => s,
            Ok(Outcome::Done(s)) => panic!("done: {s}"),
            Err(e) => panic!("{}: {}", e.error, e.summary),
        };
        assert_eq!((s.frames, s.on_stop_frames), (0, 1));
        assert_eq!(got, set_target(3, 0));
        // Hold: nothing at all.
        let (_, got) = stream_to_pty(&m, OnStop::Hold, 1);
        assert!(got.is_empty());
    }

    #[test]
    fn options_the_protocol_cannot_honour_are_refused_before_anything_opens() {
        let text = "rate_hz = 50\n[controller]\nprotocol = \"ssc32\"\n[[axis]]\nname = \"a\"\nchannel = 3\nmin = -90.0\nmax = 90.0\n[[move]]\nwait = 0.1\n";
        let m = crate::motion::parse(std::path::Path::new("t.toml"), text).unwrap();
        let opts = options(
            Target::Ports(vec![(None, "/nonexistent".into())]),
            OnStop::Off,
        );
        let err = run(&m, &opts, &AtomicU32::new(0)).err().unwrap();
        assert!(
            err.to_string()
                .contains("ssc32 protocol has no command that switches outputs off")
        );
    }
}
