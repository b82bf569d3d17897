//! `servoease`: plan smooth servo motion and stream it to controllers.
use anyhow::Context;
use clap::{Parser, Subcommand};
use serialport::SerialPort;
use servoease_cli::controller::OnStop;
use servoease_cli::motion::{self, Protocol};
use servoease_cli::output::{self, Format};
use servoease_cli::stream::{self, Outcome, Pacing, Target};
use servoease_cli::{EXIT_INTERRUPTED, EXIT_PORT, EXIT_USAGE, ports, sim};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[derive(Parser)]
#[command(
    name = "servoease",
    version,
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
    Stream {
        /// The motion file (TOML).
        file: PathBuf,
        /// Serial port, e.g. /dev/ttyACM0.
        #[arg(long, conflicts_with = "sim", required_unless_present_any = ["sim", "dry_run"])]
        port: Option<String>,
        /// Stream to an in-process simulated controller on a pseudo-terminal.
        #[arg(long)]
        sim: bool,
        /// Override the file's protocol (must match the controller).
        #[arg(long, value_enum)]
        protocol: Option<Protocol>,
        /// Override the file's baud rate.
        #[arg(long)]
        baud: Option<u32>,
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
    /// Run a simulated controller on a pseudo-terminal; prints its path first.
    Sim {
        /// Which controller.
        #[arg(long, value_enum)]
        protocol: Protocol,
        /// Record every decoded command with its receive time (CSV).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Maestro: expect CRC-7 bytes.
        #[arg(long)]
        crc: bool,
    },
    /// List serial ports.
    Ports,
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

fn load(file: &std::path::Path, protocol: Option<Protocol>) -> Result<motion::Motion, ExitCode> {
    let m = motion::load(file).map_err(|e| {
        eprintln!("servoease: {e}");
        ExitCode::from(EXIT_USAGE)
    })?;
    if let Some(p) = protocol
        && p != m.controller.protocol
    {
        eprintln!(
            "servoease: --protocol {} does not match {}'s controller.protocol = \"{}\"",
            p.name(),
            file.display(),
            m.controller.protocol.name()
        );
        return Err(ExitCode::from(EXIT_USAGE));
    }
    Ok(m)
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
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            report(&e);
            ExitCode::from(EXIT_PORT)
        }
    }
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
            let m = match load(&file, protocol) {
                Ok(m) => m,
                Err(c) => return Ok(c),
            };
            let hz = match rate(r, &m) {
                Ok(h) => h,
                Err(c) => return Ok(c),
            };
            let interrupted = Arc::new(AtomicBool::new(false));
            let flag = Arc::clone(&interrupted);
            ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
                .context("installing the Ctrl-C handler")?;
            let opts = stream::Options {
                target: if sim {
                    Target::Sim
                } else {
                    Target::Port(port.unwrap_or_default())
                },
                baud: baud.unwrap_or(m.controller.baud),
                rate_hz: hz,
                log,
                verify,
                on_stop,
                dry_run,
                progress: !quiet && std::io::stderr().is_terminal(),
                sim_record,
                pacing,
            };
            let outcome = match stream::run(&m, &opts, &interrupted) {
                Ok(o) => o,
                Err(e) => {
                    report(&e);
                    return Ok(ExitCode::from(EXIT_USAGE));
                }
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
                    eprintln!("servoease: interrupted; on-stop action: {on_stop:?}");
                    Ok(ExitCode::from(EXIT_INTERRUPTED))
                }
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
        } => {
            let (mut master, slave) =
                serialport::TTYPort::pair().context("opening a pseudo-terminal pair")?;
            let path = slave.name().context("the pseudo-terminal has no path")?;
            drop(slave);
            let mut s = sim::Sim::new(protocol, crc, record.as_deref())?;
            {
                let mut out = std::io::stdout().lock();
                writeln!(out, "{path}")?;
                out.flush()?;
            }
            let stop = Arc::new(AtomicBool::new(false));
            let flag = Arc::clone(&stop);
            ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
                .context("installing the Ctrl-C handler")?;
            sim::serve(&mut s, &mut master, &stop)?;
            eprintln!(
                "servoease sim: {} commands decoded, {} frames rejected",
                s.commands, s.rejected
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Ports => {
            ports::list(&mut std::io::stdout().lock())?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
