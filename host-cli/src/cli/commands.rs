//! One function per command: each takes its checked options, does the
//! work through the library, says what it did on standard error, and
//! returns its exit code (0, or 128 + the signal that stopped it) or a
//! [`Failure`].

use super::args::{
    FollowArgs, Ids, JogArgs, PlanArgs, RosArgs, Series, SimArgs, StreamArgs, SyncArg,
};
use super::{Failure, checked};
use crate::output;
use crate::signals::Stops;
use crate::stream::{self, Outcome};
use crate::{jog, protocol, say};
use anyhow::Context as _;
use std::io::IsTerminal as _;
use std::path::Path;

/// `servoease plan`.
///
/// # Errors
/// Usage errors before any work; a failed write after.
pub fn plan(a: PlanArgs) -> Result<u8, Failure> {
    let (output, plot) = (a.output.as_deref(), a.plot.as_deref());
    checked::outputs(&[(output, "-o"), (plot, "--plot")])?;
    let m = checked::load(&a.file, None)?;
    let hz = checked::rate(a.rate, &m)?;
    let (format, derivatives) = (a.format, a.derivatives);
    let written = match output {
        Some(p) => {
            let f =
                std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?;
            let mut w = std::io::BufWriter::new(f);
            output::write(&m, hz, format, derivatives, &mut w)
        }
        None => {
            let mut w = std::io::BufWriter::new(std::io::stdout().lock());
            output::write(&m, hz, format, derivatives, &mut w)
        }
    };
    // A reader that closed standard output (`| head`) ends the rows, not
    // the plot.
    let closed = match written {
        Ok(w) => {
            if let Some(warning) = w.warning(&m) {
                say!("{warning}");
            }
            None
        }
        Err(e) => {
            let f = Failure::from(e);
            if !f.is_broken_pipe() {
                return Err(f);
            }
            Some(f)
        }
    };
    if let Some(p) = plot {
        output::plot(&m, p)?;
    }
    closed.map_or(Ok(0), Err)
}

/// `servoease stream`: exit 0 when every frame was sent, 128 + the signal
/// after a stop (Ctrl-C, SIGTERM, SIGHUP) and its on-stop action.
///
/// # Errors
/// Usage errors before anything opens; a port that failed, with the
/// summary of what was sent.
pub fn stream(a: StreamArgs) -> Result<u8, Failure> {
    checked::some_target(&a.port, a.sim, a.qemu, a.dry_run)?;
    if a.verify && a.dry_run {
        return Err(Failure::usage(
            "--verify needs a port to read positions back from; --dry-run opens none (drop one of them)",
        ));
    }
    checked::outputs(&[
        (a.log.as_deref(), "--log"),
        (a.sim_record.as_deref(), "--sim-record"),
    ])?;
    let m = checked::load(&a.file, a.protocol.as_deref())?;
    let rate_hz = checked::rate(a.rate, &m)?;
    let baud = checked::baud(a.baud, &m)?;
    let stops = Stops::install()?;
    // The space bar only where someone watches: not for a dry run.
    let requests = feed_hold_requests(!a.dry_run, a.quiet)?;
    let opts = stream::Options {
        target: checked::target(a.qemu, a.sim, &a.port),
        baud,
        rate_hz,
        log: a.log,
        trace: a.trace,
        deadline_ms: a.deadline,
        verify: a.verify,
        on_stop: a.on_stop,
        dry_run: a.dry_run,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        sim_record: a.sim_record,
        pacing: a.pacing,
        feed_hold: requests.counter(),
        read_back: None,
    };
    let outcome = stream::run(&m, &opts, stops.counter()).map_err(Failure::Usage)?;
    ended(outcome, &stops, !a.dry_run)
}

/// A stream's end as the exit code: 0 when every frame was sent (its
/// summary said, with `say_done`), 128 + the signal after a stop and its
/// on-stop action, a failure with what was sent.
fn ended(
    outcome: Result<Outcome, stream::StreamError>,
    stops: &Stops,
    say_done: bool,
) -> Result<u8, Failure> {
    match outcome {
        Ok(Outcome::Done(s)) => {
            if say_done {
                say!("{s}");
            }
            Ok(0)
        }
        Ok(Outcome::Interrupted(s)) => {
            say!("{s}");
            say!("servoease: interrupted; on-stop action: {}", s.on_stop_done);
            Ok(stops.exit_code())
        }
        Err(se) => Err(Failure::Failed {
            error: se.error,
            then: se.summary.after_failure(),
        }),
    }
}

/// SIGUSR1 and, with `keys`, the space bar as feed-hold requests; says so
/// when the space bar is read (unless `quiet`).
fn feed_hold_requests(keys: bool, quiet: bool) -> Result<stream::FeedHoldRequests, Failure> {
    let requests = stream::FeedHoldRequests::install(keys)?;
    if requests.keys() && !quiet {
        say!("servoease: space pauses and resumes (feed hold); Ctrl-C stops");
    }
    Ok(requests)
}

/// `servoease follow`: exit 0 at the end of the input (every axis at its
/// last target), 128 + the signal after a stop, 2 for a bad input file
/// (nothing moves) or a bad live line with `--strict` (after the on-stop
/// action).
///
/// # Errors
/// Usage errors before anything moves; a port that failed, with the
/// summary.
pub fn follow(a: FollowArgs) -> Result<u8, Failure> {
    use crate::follow;
    checked::some_target(&a.port, a.sim, a.qemu, a.dry_run)?;
    if a.verify && a.dry_run {
        return Err(Failure::usage(
            "--verify needs a port to read positions back from; --dry-run opens none (drop one of them)",
        ));
    }
    checked::outputs(&[
        (a.log.as_deref(), "--log"),
        (a.plot.as_deref(), "--plot"),
        (a.sim_record.as_deref(), "--sim-record"),
        (a.trace.as_deref(), "--trace"),
    ])?;
    let input = follow::input::Source::parse(&a.input).map_err(Failure::usage)?;
    let m = crate::motion::load_axes(&a.file).map_err(|e| Failure::Usage(anyhow::Error::new(e)))?;
    let rate_hz = checked::rate(a.rate, &m)?;
    let baud = checked::baud(a.baud, &m)?;
    let sync = match a.sync {
        SyncArg::Time => servoease::track::Sync::Time,
        SyncArg::Phase => servoease::track::Sync::Phase,
        SyncArg::None => servoease::track::Sync::None,
    };
    follow::limits(&m).map_err(Failure::Usage)?;
    if m.plan.duration() > 0.0 && !a.quiet {
        say!(
            "servoease: {}: its moves are not played; follow tracks the input's targets",
            a.file.display()
        );
    }
    let stops = Stops::install()?;
    // The space bar only where someone watches and standard input is not
    // the targets' source; SIGUSR1 always.
    let keys = !a.dry_run && !matches!(input, follow::input::Source::Stdin);
    let requests = feed_hold_requests(keys, a.quiet)?;
    let opts = follow::Options {
        input,
        strict: a.strict,
        sync,
        plot: a.plot,
        stream: stream::Options {
            target: checked::target(a.qemu, a.sim, &a.port),
            baud,
            rate_hz,
            log: a.log,
            trace: a.trace,
            deadline_ms: a.deadline,
            verify: a.verify,
            on_stop: a.on_stop,
            dry_run: a.dry_run,
            progress: false,
            sim_record: a.sim_record,
            pacing: a.pacing,
            feed_hold: requests.counter(),
            read_back: None,
        },
    };
    if a.dry_run {
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        let report = follow::replay(&m, &opts, &mut out).map_err(Failure::Usage)?;
        std::io::Write::flush(&mut out).context("writing the setpoints")?;
        if !a.quiet {
            say!("{report}");
        }
        return Ok(0);
    }
    let (outcome, report, fatal) =
        follow::run(&m, &opts, stops.counter()).map_err(Failure::Usage)?;
    let code = match outcome {
        Ok(Outcome::Done(s)) => {
            say!("{s}");
            0
        }
        Ok(Outcome::Interrupted(s)) => {
            say!("{s}");
            if fatal.is_none() {
                say!("servoease: interrupted; on-stop action: {}", s.on_stop_done);
            }
            stops.exit_code()
        }
        Err(se) => {
            // (Nothing received: refused before any target, or no line.)
            if report.received + report.skipped > 0 {
                say!("{report}");
            }
            return Err(Failure::Failed {
                error: se.error,
                then: se.summary.after_failure(),
            });
        }
    };
    say!("{report}");
    if let Some(f) = fatal {
        say!("servoease: {f}; stopped after the on-stop action");
        return Ok(2);
    }
    Ok(code)
}

/// `servoease ros`: a ROS 2 node until Ctrl-C (exit 130 after the on-stop
/// action).
///
/// # Errors
/// Usage errors before anything moves (a build without the `ros2`
/// feature among them); a port that failed, with the summary.
#[cfg(not(feature = "ros2"))]
pub fn ros(a: RosArgs) -> Result<u8, Failure> {
    let _ = a;
    Err(Failure::usage(
        "this servoease was built without ROS 2 support: build it with the ros2 feature (cargo install --path host-cli --features ros2)",
    ))
}

/// `servoease ros`: a ROS 2 node until Ctrl-C (exit 130 after the on-stop
/// action).
///
/// # Errors
/// Usage errors before anything moves; a port that failed, with the
/// summary.
#[cfg(feature = "ros2")]
pub fn ros(a: RosArgs) -> Result<u8, Failure> {
    use crate::{follow, ros};
    checked::some_target(&a.port, a.sim, None, false)?;
    checked::outputs(&[
        (a.log.as_deref(), "--log"),
        (a.sim_record.as_deref(), "--sim-record"),
    ])?;
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 1000.0) {
        return Err(Failure::usage(format_args!(
            "--rate {}: /joint_states per second, above 0 and at most 1000",
            a.rate
        )));
    }
    let domain = match (a.domain, std::env::var("ROS_DOMAIN_ID")) {
        (Some(d), _) => d,
        (None, Ok(v)) if !v.trim().is_empty() => v
            .trim()
            .parse()
            .map_err(|_| Failure::usage(format_args!("ROS_DOMAIN_ID={v}: not a domain number")))?,
        _ => 0,
    };
    let zenoh_config = a.zenoh_config.clone().or_else(|| {
        std::env::var_os("ZENOH_SESSION_CONFIG_URI")
            .filter(|v| !v.is_empty())
            .map(std::path::PathBuf::from)
    });
    let m = crate::motion::load_axes(&a.file).map_err(|e| Failure::Usage(anyhow::Error::new(e)))?;
    let rate_hz = m.rate_hz;
    let baud = checked::baud(a.baud, &m)?;
    follow::limits(&m).map_err(Failure::Usage)?;
    let stops = Stops::install()?;
    let requests = feed_hold_requests(false, true)?;
    let opts = ros::Options {
        name: a.name,
        namespace: a.namespace,
        domain,
        connect: a.connect,
        listen: a.listen,
        zenoh_config,
        state_rate: a.rate,
        follow: follow::Options {
            input: follow::input::Source::Stdin,
            strict: false,
            sync: servoease::track::Sync::Time,
            plot: None,
            stream: stream::Options {
                target: checked::target(None, a.sim, &a.port),
                baud,
                rate_hz,
                log: a.log,
                trace: None,
                deadline_ms: None,
                verify: a.verify,
                on_stop: a.on_stop,
                dry_run: false,
                progress: false,
                sim_record: a.sim_record,
                pacing: a.pacing,
                feed_hold: requests.counter(),
                read_back: None,
            },
        },
    };
    let (outcome, counts) = ros::run(&m, &opts, stops.counter()).map_err(Failure::Usage)?;
    say!("{counts}");
    ended(outcome, &stops, true)
}

/// `servoease sim`: the simulator on a fresh pseudo-terminal until
/// Ctrl-C, SIGTERM or SIGHUP (exit 0), or until the client closes the
/// port.
///
/// # Errors
/// Usage errors before the pseudo-terminal opens; where there are none,
/// a usage error saying what to use instead.
pub fn sim(a: SimArgs) -> Result<u8, Failure> {
    checked::outputs(&[(a.record.as_deref(), "--record")])?;
    // The simulated device is configured as a motion file's [controller]
    // table would configure it.
    let mut options = toml::Table::new();
    if a.crc {
        options.insert("crc".into(), true.into());
    }
    if a.series == Series::Scs {
        options.insert("series".into(), "scs".into());
    }
    let (info, proto) = protocol::configure(&a.protocol, options).map_err(|e| {
        let flag = if e.key.ends_with("crc") {
            "--crc"
        } else {
            "--series"
        };
        Failure::usage(format_args!("{flag}: {}", e.message))
    })?;
    let baud = match a.baud {
        None => info.default_baud,
        Some(b) => info
            .check_baud(b)
            .map_err(|why| Failure::usage(format_args!("--baud {why}")))?,
    };
    let ids = checked::ids(a.ids.map(|Ids(v)| v), info)?;
    let mut faults = crate::sim::faults::Faults::default();
    let options = [
        ("drop-replies", a.drop_replies.iter().collect::<Vec<_>>()),
        ("corrupt-replies", a.corrupt_replies.iter().collect()),
        ("reply-delay", a.reply_delay.iter().collect()),
        ("silent", a.silent.iter().collect()),
        ("fault", a.fault.iter().collect()),
    ];
    for (name, values) in options {
        for v in values {
            faults
                .set(name, v)
                .map_err(|why| Failure::usage(format_args!("--{name} {v}: {why}")))?;
        }
    }
    // A fault on a servo the bus does not hold would never show.
    let named = faults
        .servo
        .iter()
        .map(|f| ("--fault", f.0))
        .chain(faults.silent.keys().map(|&id| ("--silent", id)))
        .chain(faults.reply_delay.keys().map(|&id| ("--reply-delay", id)));
    for (flag, id) in named {
        if info.bus && !ids.contains(&id) {
            return Err(Failure::usage(format_args!(
                "{flag}: no servo at ID {id} on the bus (--ids gives {})",
                ids.iter().map(u8::to_string).collect::<Vec<_>>().join(", ")
            )));
        }
    }
    let mut start = std::collections::BTreeMap::new();
    for v in &a.start {
        let parsed = v.split_once('=').and_then(|(id, pos)| {
            Some((
                id.trim().parse::<u8>().ok()?,
                pos.trim().parse::<f64>().ok()?,
            ))
        });
        let Some((id, pos)) = parsed.filter(|(_, p)| p.is_finite()) else {
            return Err(Failure::usage(format_args!(
                "--start {v}: not ID=POSITION (e.g. 1=1024)"
            )));
        };
        start.insert(id, pos);
    }
    let setup = crate::device::Setup {
        ids,
        instant: a.instant,
        baud: a.baud.map(|_| baud),
        start,
    };
    let how = Serve {
        record: a.record.as_deref(),
        once: a.once,
        faults: &faults,
        seed: a.seed,
    };
    serve_sim(proto.as_ref(), baud, &setup, &how)
}

/// How `servoease sim` serves, beyond the device.
#[cfg_attr(not(unix), allow(dead_code))]
struct Serve<'a> {
    record: Option<&'a Path>,
    once: bool,
    faults: &'a crate::sim::faults::Faults,
    seed: u64,
}

#[cfg(unix)]
fn serve_sim(
    protocol: &dyn protocol::Protocol,
    baud: u32,
    setup: &crate::device::Setup,
    how: &Serve<'_>,
) -> Result<u8, Failure> {
    use crate::sim;
    use std::io::Write as _;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    // The handlers first: a SIGTERM right after the path is read (a
    // test's fixture that starts and stops a simulator) must stop it
    // with its summary, not kill it.
    let stops = Stops::install()?;
    let (mut master, path) = sim::pty()?;
    let mut s =
        sim::SimulatedLine::with_faults(protocol, baud, setup, how.record, how.faults, how.seed)?;
    s.bus.tell_rejections = true;
    s.tell_faults = true;
    // Fault options on standard input, one a line, while it runs.
    let faults = sim::FaultsHandle::of(&s);
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { break };
            if line.trim().is_empty() {
                continue;
            }
            match faults.set(&line) {
                Ok(()) => say!("servoease sim: {}", line.trim()),
                Err(e) => say!("servoease sim: {}: {e}", line.trim()),
            }
        }
    });
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{path}")?;
        out.flush()?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    std::thread::spawn(move || {
        while !stops.asked() {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        flag.store(true, Ordering::Relaxed);
    });
    sim::serve(&mut s, &mut master, &stop, how.once)?;
    say!(
        "servoease sim: {} commands decoded, {} frames rejected",
        s.bus.commands,
        s.bus.rejected
    );
    Ok(0)
}

/// Where there are no pseudo-terminals: says so.
#[cfg(not(unix))]
fn serve_sim(
    _protocol: &dyn protocol::Protocol,
    _baud: u32,
    _setup: &crate::device::Setup,
    _how: &Serve<'_>,
) -> Result<u8, Failure> {
    Err(Failure::usage(
        "`sim` serves a pseudo-terminal, which this platform does not have. \
         `stream --sim` runs the same simulator inside the stream; for other programs, \
         run `servoease sim` on Linux or macOS (or in WSL), or join two virtual COM \
         ports (com0com) by hand.",
    ))
}

/// `servoease jog`: exit 0 after `q`, 128 + the signal after Ctrl-C,
/// SIGTERM or SIGHUP, 1 when its terminal went away; the on-stop action
/// done first in each case.
///
/// # Errors
/// Usage errors before the screen opens; a port that failed (exit 1).
pub fn jog(a: JogArgs) -> Result<u8, Failure> {
    checked::outputs(&[(a.sim_record.as_deref(), "--sim-record")])?;
    if !std::io::stdin().is_terminal() || !std::io::stdout().is_terminal() {
        return Err(Failure::usage(
            "jog is a full-screen UI: run it in a terminal",
        ));
    }
    let m = checked::load(&a.file, None)?;
    let baud = checked::baud(a.baud, &m)?;
    let target = match a.port {
        Some(p) => jog::Target::Port(p),
        None => jog::Target::Sim {
            record: a.sim_record,
        },
    };
    let stops = Stops::install()?;
    let end = jog::run(&a.file, &m, &target, baud, a.on_stop, &stops).map_err(|e| {
        if e.is::<jog::PortGone>() {
            Failure::from(e)
        } else {
            Failure::Usage(e)
        }
    })?;
    say!(
        "servoease jog: {} frames sent; on quit: {}",
        end.frames,
        format!("{:?}", end.on_stop).to_lowercase()
    );
    if let Some(f) = end.saved {
        say!("servoease jog: calibration saved in {}", f.display());
    }
    if end.unsaved {
        say!("servoease jog: the last changes were not saved");
    }
    if let Some((c, r)) = end.simulator {
        say!("simulator: {c} commands decoded, {r} frames rejected");
    }
    Ok(if end.interrupted {
        stops.exit_code()
    } else if end.terminal_gone {
        say!("servoease jog: the terminal went away");
        super::EXIT_FAILED
    } else {
        0
    })
}
