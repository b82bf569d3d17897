//! `servoease`: plan smooth servo motion and stream it to controllers.
use anyhow::Context;
use clap::{CommandFactory, Parser, Subcommand};
use servoease_cli::jog;
use servoease_cli::motion;
use servoease_cli::output::{self, Format};
use servoease_cli::protocol;
use servoease_cli::stream::{self, OnStop, Outcome, Pacing, Target};
use servoease_cli::{EXIT_INTERRUPTED, EXIT_PORT, EXIT_USAGE, ports};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

#[derive(Parser)]
#[command(
    name = "servoease",
    version,
    propagate_version = true,
    about = "Smooth servo motion: plan motion files and stream them to servo controllers, real or simulated"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a motion file and print its setpoints (CSV by default).
    Plan {
        /// The motion file (TOML).
        file: PathBuf,
        /// Setpoint rate in Hz (default: the file's rate_hz).
        #[arg(long)]
        rate: Option<f64>,
        /// Output format.
        #[arg(long, value_enum, default_value = "csv")]
        format: Format,
        /// Write to this file instead of stdout.
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
        /// Add `<axis>_vel` and `<axis>_acc` columns.
        #[arg(long)]
        derivatives: bool,
        /// Also plot position, velocity and acceleration (.svg or .png).
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Stream a motion file to a controller in real time.
    ///
    /// Feed hold: `kill -USR1 PID` (or the space bar, when standard input
    /// is a terminal) slows every axis to rest along its motion within its
    /// limits; the same again resumes. Ctrl-C stops.
    Stream {
        /// The motion file (TOML).
        file: PathBuf,
        /// Serial port, e.g. /dev/ttyACM0; with several controllers one
        /// `--port NAME=PATH` each.
        #[arg(long, conflicts_with_all = ["sim", "qemu"], required_unless_present_any = ["sim", "dry_run", "qemu"])]
        port: Vec<String>,
        /// Stream to in-process simulated controllers (one per controller)
        /// on pseudo-terminals.
        #[arg(long, conflicts_with = "qemu")]
        sim: bool,
        /// Boot the onboard firmware under QEMU and stream to it over the
        /// link (protocol = "link"): m4f (f32, the default) or m0 (fixed
        /// point).
        #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "m4f")]
        qemu: Option<servoease_cli::qemu::Machine>,
        /// The protocol the controller must speak (a check against the
        /// file's).
        #[arg(long, value_parser = protocol_name)]
        protocol: Option<String>,
        /// Override the file's baud rate (checked like the file's: a rate
        /// the controller runs at).
        #[arg(long)]
        baud: Option<i64>,
        /// Override the file's setpoint rate (Hz).
        #[arg(long)]
        rate: Option<f64>,
        /// Log every frame (scheduled and sent time, values, bytes) as CSV.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Read positions back and report the tracking error.
        #[arg(long)]
        verify: bool,
        /// What Ctrl-C does before exiting (code 130).
        #[arg(long, value_enum, default_value = "hold")]
        on_stop: OnStop,
        /// Plan and encode, print the frames, send nothing.
        #[arg(long)]
        dry_run: bool,
        /// No progress bar, summary only.
        #[arg(short, long)]
        quiet: bool,
        /// With --sim: record what the simulator decoded (CSV).
        #[arg(long, requires = "sim")]
        sim_record: Option<PathBuf>,
        /// How to wait for each frame's deadline: sleep, spin (one core
        /// busy, precise where sleeps wake up late), or auto: sleep until a
        /// sleep wakes up more than 1 ms late, then spin.
        #[arg(long, value_enum, default_value = "auto")]
        pacing: Pacing,
    },
    /// Move each axis by hand in a terminal UI: find its ends and home,
    /// then save them into the motion file (comments kept, FILE.bak the old
    /// one). Every move is smooth and within the axis's limits.
    Jog {
        /// The motion file (TOML).
        file: PathBuf,
        /// Serial port, e.g. /dev/ttyACM0 or COM3.
        #[arg(long, conflicts_with = "sim", required_unless_present = "sim")]
        port: Option<String>,
        /// A simulated controller instead of a port.
        #[arg(long)]
        sim: bool,
        /// Override the file's baud rate.
        #[arg(long)]
        baud: Option<i64>,
        /// What quitting (q, Ctrl-C) does first, as for stream.
        #[arg(long, value_enum, default_value = "hold")]
        on_stop: OnStop,
        /// With --sim: record what the simulator decoded (CSV).
        #[arg(long, requires = "sim")]
        sim_record: Option<PathBuf>,
    },
    /// Run a simulated controller on a pseudo-terminal; prints its path first.
    Sim {
        /// Which controller.
        #[arg(long, value_parser = protocol_name)]
        protocol: String,
        /// Record every decoded command with its receive time (CSV).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Maestro: expect CRC-7 bytes.
        #[arg(long)]
        crc: bool,
        /// Feetech: the servo series (byte order of 16-bit values).
        #[arg(long, value_enum, default_value = "sts")]
        series: Series,
        /// The line's baud rate (default: the protocol's); bytes are
        /// delivered and answered at this speed.
        #[arg(long)]
        baud: Option<i64>,
        /// Bus servos: the IDs on the bus, e.g. `1,2,5` or `1-6` (default
        /// 1, a servo as it comes from the factory). The others stay
        /// silent. A Maestro or SSC-32 has its own channels.
        #[arg(long, value_parser = id_list)]
        ids: Option<Ids>,
        /// Servos reach each goal at once, as if they had no mass (for
        /// tests of what is sent rather than of motion).
        #[arg(long)]
        instant: bool,
    },
    /// List serial ports.
    Ports,
    /// Print a completion script for a shell (e.g. `servoease completions
    /// bash > ~/.local/share/bash-completion/completions/servoease`).
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff; `servoease man | man -l -`), or write one
    /// page per command into a folder.
    Man {
        /// Write servoease.1 and servoease-<command>.1 into this folder.
        #[arg(long)]
        dir: Option<PathBuf>,
    },
}

/// `servoease sim`: the simulator on a fresh pseudo-terminal until Ctrl-C
/// or until the client closes the port.
#[cfg(unix)]
fn serve_sim(
    protocol: &dyn servoease_cli::protocol::Protocol,
    baud: u32,
    setup: &servoease_cli::device::Setup,
    record: Option<&std::path::Path>,
) -> anyhow::Result<ExitCode> {
    use servoease_cli::sim;
    use std::io::Write;
    use std::sync::atomic::AtomicBool;
    let (mut master, path) = sim::pty()?;
    let mut s = sim::Sim::new(protocol, baud, setup, record)?;
    s.bus.tell_rejections = true;
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "{path}")?;
        out.flush()?;
    }
    let presses = interrupts()?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    std::thread::spawn(move || {
        while presses.load(Ordering::Relaxed) == 0 {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        flag.store(true, Ordering::Relaxed);
    });
    sim::serve(&mut s, &mut master, &stop)?;
    eprintln!(
        "servoease sim: {} commands decoded, {} frames rejected",
        s.bus.commands, s.bus.rejected
    );
    Ok(ExitCode::SUCCESS)
}

/// `servoease sim` where there are no pseudo-terminals: says so.
#[cfg(not(unix))]
fn serve_sim(
    _protocol: &dyn servoease_cli::protocol::Protocol,
    _baud: u32,
    _setup: &servoease_cli::device::Setup,
    _record: Option<&std::path::Path>,
) -> anyhow::Result<ExitCode> {
    eprintln!(
        "servoease: `sim` serves a pseudo-terminal, which this platform does not have. \
         `stream --sim` runs the same simulator inside the stream; for other programs, \
         run `servoease sim` on Linux or macOS (or in WSL), or join two virtual COM \
         ports (com0com) by hand."
    );
    Ok(ExitCode::from(EXIT_USAGE))
}

/// The IDs of `--ids`.
#[derive(Debug, Clone)]
struct Ids(Vec<u8>);

/// `--ids`: IDs and ranges, `1,2,5` or `1-6`, each once.
fn id_list(s: &str) -> Result<Ids, String> {
    let id = |t: &str| {
        t.trim()
            .parse::<u8>()
            .map_err(|_| format!("\"{}\" is not an ID (0 to 253)", t.trim()))
    };
    let mut ids = Vec::new();
    for part in s.split(',') {
        let (lo, hi) = match part.split_once('-') {
            Some((a, b)) => (id(a)?, id(b)?),
            None => (id(part)?, id(part)?),
        };
        if lo > hi {
            return Err(format!("{lo}-{hi} runs backwards"));
        }
        for i in lo..=hi {
            if ids.contains(&i) {
                return Err(format!("{i} is given twice"));
            }
            ids.push(i);
        }
    }
    ids.sort_unstable();
    Ok(Ids(ids))
}

/// A Feetech servo series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Series {
    /// STS (little-endian), e.g. STS3215.
    Sts,
    /// SCS (big-endian), e.g. SCS0009.
    Scs,
}

/// Prints an error with its cause chain.
fn report(e: &anyhow::Error) {
    let mut msg = format!("servoease: {e}");
    for cause in e.chain().skip(1) {
        msg.push_str(&format!(": {cause}"));
    }
    eprintln!("{msg}");
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn protocol_name(s: &str) -> Result<String, String> {
    protocol::find(s)
        .map(|(i, _)| i.name.to_string())
        .ok_or_else(|| format!("\"{s}\" is not one of {}", protocol::names().join(", ")))
}

fn load(file: &std::path::Path, protocol: Option<&str>) -> Result<motion::Motion, ExitCode> {
    let m = motion::load(file).map_err(|e| {
        eprintln!("servoease: {e}");
        ExitCode::from(EXIT_USAGE)
    })?;
    if let Some(p) = protocol
        && let Some(c) = m.controllers.iter().find(|c| c.info().name != p)
    {
        eprintln!(
            "servoease: --protocol {p} does not match {}'s controller {} (protocol = \"{}\")",
            file.display(),
            c.name,
            c.info().name
        );
        return Err(ExitCode::from(EXIT_USAGE));
    }
    Ok(m)
}

/// `--baud`, checked as the file's would be: a rate its one controller
/// runs at (with several, each gives its own in the file).
fn baud_for(baud: Option<i64>, m: &motion::Motion) -> Result<Option<u32>, ExitCode> {
    match (baud, m.controllers.as_slice()) {
        (None, _) => Ok(None),
        (Some(b), [c]) => c.info().check_baud(b).map(Some).map_err(|why| {
            eprintln!("servoease: --baud {why}");
            ExitCode::from(EXIT_USAGE)
        }),
        (Some(_), _) => {
            eprintln!(
                "servoease: --baud: the file has several controllers; give each its baud in the file"
            );
            Err(ExitCode::from(EXIT_USAGE))
        }
    }
}

fn rate(r: Option<f64>, m: &motion::Motion) -> Result<f64, ExitCode> {
    match r {
        Some(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => Ok(r),
        Some(r) => {
            eprintln!("servoease: --rate {r} must be above 0 and at most 10000 Hz");
            Err(ExitCode::from(EXIT_USAGE))
        }
        None => Ok(m.rate_hz),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => fail(&e, EXIT_PORT),
    }
}

/// Reports `e` and returns `code`; a closed pipe (`servoease … | head`) is
/// not an error: exit 0, quietly, whatever the command.
fn fail(e: &anyhow::Error, code: u8) -> ExitCode {
    if is_broken_pipe(e) {
        return ExitCode::SUCCESS;
    }
    report(e);
    ExitCode::from(code)
}

/// Checks every output path before any work (exit 2 if one is wrong).
fn outputs(paths: &[(Option<&std::path::Path>, &str)]) -> Result<(), ExitCode> {
    for (p, what) in paths {
        if let Some(p) = p {
            let checked = if *what == "--plot" {
                output::plottable(p)
            } else {
                output::writable(p, what)
            };
            checked.map_err(|e| fail(&e, EXIT_USAGE))?;
        }
    }
    Ok(())
}

/// Counts Ctrl-C presses (SIGINT, SIGTERM): the first stops a stream at the
/// next frame, a second one also stops its on-stop move home.
fn interrupts() -> anyhow::Result<Arc<AtomicU32>> {
    let count = Arc::new(AtomicU32::new(0));
    let c = Arc::clone(&count);
    ctrlc::set_handler(move || {
        c.fetch_add(1, Ordering::Relaxed);
    })
    .context("installing the Ctrl-C handler")?;
    Ok(count)
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Plan {
            file,
            rate: r,
            format,
            output,
            derivatives,
            plot,
        } => {
            if let Err(c) = outputs(&[(output.as_deref(), "-o"), (plot.as_deref(), "--plot")]) {
                return Ok(c);
            }
            let m = match load(&file, None) {
                Ok(m) => m,
                Err(c) => return Ok(c),
            };
            let hz = match rate(r, &m) {
                Ok(h) => h,
                Err(c) => return Ok(c),
            };
            match output {
                Some(p) => {
                    let f = std::fs::File::create(&p)
                        .with_context(|| format!("creating {}", p.display()))?;
                    let mut w = std::io::BufWriter::new(f);
                    output::write(&m, hz, format, derivatives, &mut w)?;
                }
                None => {
                    let mut w = std::io::BufWriter::new(std::io::stdout().lock());
                    output::write(&m, hz, format, derivatives, &mut w)?;
                }
            }
            if let Some(p) = plot {
                output::plot(&m, &p)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Stream {
            file,
            port,
            sim,
            qemu,
            protocol,
            baud,
            rate: r,
            log,
            verify,
            on_stop,
            dry_run,
            quiet,
            sim_record,
            pacing,
        } => {
            if verify && dry_run {
                eprintln!(
                    "servoease: --verify needs a port to read positions back from; --dry-run opens none (drop one of them)"
                );
                return Ok(ExitCode::from(EXIT_USAGE));
            }
            if let Err(c) = outputs(&[
                (log.as_deref(), "--log"),
                (sim_record.as_deref(), "--sim-record"),
            ]) {
                return Ok(c);
            }
            let m = match load(&file, protocol.as_deref()) {
                Ok(m) => m,
                Err(c) => return Ok(c),
            };
            let hz = match rate(r, &m) {
                Ok(h) => h,
                Err(c) => return Ok(c),
            };
            let baud = match baud_for(baud, &m) {
                Ok(b) => b,
                Err(c) => return Ok(c),
            };
            let interrupted = interrupts()?;
            // The space bar only where someone watches: not for a dry run.
            let keys = !dry_run;
            let requests = stream::Requests::install(keys)?;
            if requests.keys() && !quiet {
                eprintln!("servoease: space pauses and resumes (feed hold); Ctrl-C stops");
            }
            let opts = stream::Options {
                target: if let Some(machine) = qemu {
                    Target::Qemu(machine)
                } else if sim {
                    Target::Sim
                } else {
                    Target::Ports(
                        port.iter()
                            .map(|p| match p.split_once('=') {
                                Some((n, path)) if !n.contains('/') && !n.contains('\\') => {
                                    (Some(n.to_string()), path.to_string())
                                }
                                _ => (None, p.clone()),
                            })
                            .collect(),
                    )
                },
                baud,
                rate_hz: hz,
                log,
                verify,
                on_stop,
                dry_run,
                progress: !quiet && std::io::stderr().is_terminal(),
                sim_record,
                pacing,
                feed_hold: requests.counter(),
            };
            let outcome = match stream::run(&m, &opts, &interrupted) {
                Ok(o) => o,
                Err(e) => return Ok(fail(&e, EXIT_USAGE)),
            };
            match outcome {
                Ok(Outcome::Done(s)) => {
                    if !dry_run {
                        eprint!("{s}");
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Ok(Outcome::Interrupted(s)) => {
                    eprint!("{s}");
                    eprintln!("servoease: interrupted; on-stop action: {}", s.on_stop_done);
                    Ok(ExitCode::from(EXIT_INTERRUPTED))
                }
                Err(se) if is_broken_pipe(&se.error) => Ok(ExitCode::SUCCESS),
                Err(se) => {
                    report(&se.error);
                    eprint!("{}", se.summary);
                    Ok(ExitCode::from(EXIT_PORT))
                }
            }
        }
        Command::Sim {
            protocol,
            record,
            crc,
            series,
            baud,
            ids,
            instant,
        } => {
            if let Err(c) = outputs(&[(record.as_deref(), "--record")]) {
                return Ok(c);
            }
            // The simulated device is configured as a motion file's
            // [controller] table would configure it.
            let mut options = toml::Table::new();
            if crc {
                options.insert("crc".into(), true.into());
            }
            if series == Series::Scs {
                options.insert("series".into(), "scs".into());
            }
            let (info, proto) = match protocol::configure(&protocol, options) {
                Ok(p) => p,
                Err(e) => {
                    let flag = if e.key.ends_with("crc") {
                        "--crc"
                    } else {
                        "--series"
                    };
                    eprintln!("servoease: {flag}: {}", e.message);
                    return Ok(ExitCode::from(EXIT_USAGE));
                }
            };
            let baud = match baud.map(|b| info.check_baud(b)) {
                None => info.default_baud,
                Some(Ok(b)) => b,
                Some(Err(why)) => {
                    eprintln!("servoease: --baud {why}");
                    return Ok(ExitCode::from(EXIT_USAGE));
                }
            };
            let ids = match (ids, info.bus) {
                (Some(_), false) => {
                    eprintln!(
                        "servoease: --ids applies to bus servos (dynamixel, lx16a, feetech); \
                         a {} has its own channels",
                        info.name
                    );
                    return Ok(ExitCode::from(EXIT_USAGE));
                }
                (Some(Ids(ids)), true) => match ids.iter().find(|&&id| id > info.max_channel) {
                    Some(id) => {
                        eprintln!(
                            "servoease: --ids: {id} is not a {} servo ID (0 to {})",
                            info.name, info.max_channel
                        );
                        return Ok(ExitCode::from(EXIT_USAGE));
                    }
                    None => ids,
                },
                (None, _) => vec![1],
            };
            let setup = servoease_cli::device::Setup { ids, instant };
            serve_sim(proto.as_ref(), baud, &setup, record.as_deref())
        }
        Command::Jog {
            file,
            port,
            sim,
            baud,
            on_stop,
            sim_record,
        } => {
            if let Err(c) = outputs(&[(sim_record.as_deref(), "--sim-record")]) {
                return Ok(c);
            }
            if !std::io::stdin().is_terminal() || !std::io::stdout().is_terminal() {
                eprintln!("servoease: jog is a full-screen UI: run it in a terminal");
                return Ok(ExitCode::from(EXIT_USAGE));
            }
            let m = match load(&file, None) {
                Ok(m) => m,
                Err(c) => return Ok(c),
            };
            let baud = match baud_for(baud, &m) {
                Ok(b) => b,
                Err(c) => return Ok(c),
            };
            let target = match (port, sim) {
                (Some(p), _) => jog::Target::Port(p),
                (None, _) => jog::Target::Sim { record: sim_record },
            };
            let interrupted = interrupts()?;
            match jog::run(&file, &m, &target, baud, on_stop, &interrupted) {
                Ok(end) => {
                    eprintln!(
                        "servoease jog: {} frames sent; on quit: {}",
                        end.frames,
                        format!("{:?}", end.on_stop).to_lowercase()
                    );
                    if let Some(f) = end.saved {
                        eprintln!("servoease jog: calibration saved in {}", f.display());
                    }
                    if end.unsaved {
                        eprintln!("servoease jog: the last changes were not saved");
                    }
                    if let Some((c, r)) = end.simulator {
                        eprintln!("simulator: {c} commands decoded, {r} frames rejected");
                    }
                    Ok(ExitCode::from(if end.interrupted {
                        EXIT_INTERRUPTED
                    } else {
                        0
                    }))
                }
                Err(e) => {
                    let code = if e.is::<jog::PortGone>() {
                        EXIT_PORT
                    } else {
                        EXIT_USAGE
                    };
                    Ok(fail(&e, code))
                }
            }
        }
        Command::Ports => {
            ports::list(&mut std::io::stdout().lock())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Completions { shell } => {
            let mut buf = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "servoease", &mut buf);
            std::io::Write::write_all(&mut std::io::stdout().lock(), &buf)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Man { dir } => {
            match dir {
                Some(d) => {
                    if !d.is_dir() {
                        eprintln!("servoease: --dir {}: not a folder", d.display());
                        return Ok(ExitCode::from(EXIT_USAGE));
                    }
                    clap_mangen::generate_to(Cli::command(), &d)?;
                }
                None => {
                    let mut buf = Vec::new();
                    clap_mangen::Man::new(Cli::command()).render(&mut buf)?;
                    std::io::Write::write_all(&mut std::io::stdout().lock(), &buf)?;
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
