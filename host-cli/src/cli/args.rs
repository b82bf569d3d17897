//! The command line as clap reads it: the commands, their options and the
//! checks of single raw values (an ID list, a protocol name). What needs
//! the motion file to check (`--rate`, `--baud`, `--protocol` against the
//! file's) is in [`super::checked`].

use crate::output::Format;
use crate::protocol;
use crate::stream::{OnStop, Pacing};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `servoease`'s arguments.
#[derive(Parser)]
#[command(
    name = "servoease",
    version,
    propagate_version = true,
    about = "Smooth servo motion: plan motion files and stream them to servo controllers, real or simulated"
)]
pub struct Cli {
    #[command(subcommand)]
    /// The command.
    pub command: Command,
}

/// A command and its options.
#[derive(Subcommand)]
pub enum Command {
    /// Plan a motion file and print its setpoints (CSV by default).
    Plan(PlanArgs),
    /// Stream a motion file to a controller in real time.
    ///
    /// Feed hold: `kill -USR1 PID` (or the space bar, when standard input
    /// is a terminal) slows every axis to rest along its motion within its
    /// limits; the same again resumes. Ctrl-C stops.
    Stream(StreamArgs),
    /// Track targets from a live source (JSON lines on stdin, a file or
    /// UDP): each axis moves the fastest way its limits allow to the
    /// latest target, never outside [min, max]. End of input: arrive at
    /// the last target, then stop; Ctrl-C: brake to rest within the
    /// limits, then the on-stop action (a second Ctrl-C: at once).
    ///
    /// Feed hold: `kill -USR1 PID` (or the space bar, when the targets do
    /// not come on standard input and it is a terminal) brakes every axis
    /// to rest; the same again resumes towards the latest target.
    ///
    /// A line: {"to": {"pan": 30.0}, "velocity": {"pan": 5.0}, "t": 1.25}
    /// (velocity and t optional; an axis left out keeps its target).
    Follow(FollowArgs),
    /// Be a ROS 2 node on rmw_zenoh (no ROS install needed): publish
    /// /joint_states, follow trajectories on ~/joint_trajectory, each
    /// axis within its limits. Needs the build's `ros2` feature
    /// (`cargo install --path host-cli --features ros2`).
    ///
    /// Peer mode, connecting to a Zenoh router at tcp/localhost:7447 as
    /// rmw_zenoh does (`ros2 run rmw_zenoh_cpp rmw_zenohd`); it listens
    /// on no port unless --listen says so. Ctrl-C: brake to rest, then
    /// the on-stop action.
    Ros(RosArgs),
    /// Move each axis by hand in a terminal UI: find its ends and home,
    /// then save them into the motion file (comments kept, FILE.bak the old
    /// one). Every move is smooth and within the axis's limits.
    Jog(JogArgs),
    /// Run a simulated controller on a pseudo-terminal; prints its path
    /// first, then serves any number of opens of it until SIGINT or
    /// SIGTERM (`--once`: until the first client closes).
    Sim(SimArgs),
    /// Find the servos on a bus: every port `ports` lists (or --port),
    /// each bus protocol at each of its baud rates (or --protocol,
    /// --baud); one row per servo. With a motion file: which of its axes'
    /// IDs answer, at the file's baud, with the model it expects. Exit 0
    /// with servos found (every axis answering), 1 with none, 2 for bad
    /// arguments.
    Scan(ScanArgs),
    /// Give the one servo on a bus its ID (and baud rate): found at any
    /// rate, written, checked at the new ones. Refuses, changing nothing,
    /// when it finds none or more than one.
    Setup(SetupArgs),
    /// A servo's position, load, voltage, temperature, torque and faults,
    /// in the manual's words; live with --watch.
    Info(InfoArgs),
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
        /// Write servoease.1 and servoease-COMMAND.1 (one per command) into this folder.
        #[arg(long)]
        dir: Option<PathBuf>,
    },
}

/// `servoease plan`'s options.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The motion file (TOML).
    pub file: PathBuf,
    /// Setpoint rate in Hz (default: the file's rate_hz).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Write to this file instead of stdout.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Add `<axis>_vel` and `<axis>_acc` columns.
    #[arg(long)]
    pub derivatives: bool,
    /// Also plot position, velocity and acceleration (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// `servoease stream`'s options.
#[derive(Debug, clap::Args)]
pub struct StreamArgs {
    /// The motion file (TOML).
    pub file: PathBuf,
    /// Serial port, e.g. /dev/ttyACM0; with several controllers one
    /// `--port NAME=PATH` each.
    #[arg(long, conflicts_with_all = ["sim", "qemu"])]
    pub port: Vec<String>,
    /// Stream to in-process simulated controllers (one per controller)
    /// on pseudo-terminals.
    #[arg(long, conflicts_with = "qemu")]
    pub sim: bool,
    /// Boot the onboard firmware under QEMU and stream to it over the
    /// link (protocol = "link"): m4f (f32, the default) or m0 (fixed
    /// point).
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "m4f")]
    pub qemu: Option<crate::qemu::Machine>,
    /// The protocol the controller must speak (a check against the
    /// file's).
    #[arg(long, value_parser = protocol_name)]
    pub protocol: Option<String>,
    /// Override the file's baud rate (checked like the file's: a rate
    /// the controller runs at).
    #[arg(long)]
    pub baud: Option<i64>,
    /// Override the file's setpoint rate (Hz).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Log every frame (scheduled and sent time, values, bytes) as CSV.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Read positions back and report the tracking error, never holding
    /// up the frames (a reply is awaited while they go on). Every servo
    /// must answer before anything is sent (exit 1 naming those that do
    /// not); one silent for 3 queries in a row and at least a second
    /// while the others answer ends the stream with the --on-stop action
    /// (exit 1), a controller that answers nothing so long ends it at
    /// once.
    #[arg(long)]
    pub verify: bool,
    /// On the onboard link: every MCU tick of the motion as CSV
    /// (tick,t_s,AXIS,...), positions from the host's run of the MCU's
    /// executor; the summary says whether the MCU's telemetry proves it.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// On the onboard link: if no block reaches the MCU for this many ms
    /// while motion is queued (the tool killed, the cable pulled), it slows
    /// to rest within the axes' limits and then does the --on-stop action
    /// by itself. 0: never. [default: 500]
    #[arg(long, value_name = "MS")]
    pub deadline: Option<u16>,
    /// What Ctrl-C does once the axes have braked to rest within their
    /// limits, before exiting (code 130); a second Ctrl-C stops at once.
    #[arg(long, value_enum, default_value = "hold")]
    pub on_stop: OnStop,
    /// Plan and encode, print the frames, send nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// No progress bar, summary only.
    #[arg(short, long)]
    pub quiet: bool,
    /// With --sim: record what the simulator decoded (CSV).
    #[arg(long, requires = "sim")]
    pub sim_record: Option<PathBuf>,
    /// How to wait for each frame's deadline: sleep, spin (one core
    /// busy, precise where sleeps wake up late), or auto: sleep until a
    /// sleep wakes up more than 1 ms late, then spin.
    #[arg(long, value_enum, default_value = "auto")]
    pub pacing: Pacing,
}

/// `servoease follow`'s options.
#[derive(Debug, clap::Args)]
pub struct FollowArgs {
    /// The motion file (TOML): its axes, limits and controllers (its
    /// moves, if any, are not played).
    pub file: PathBuf,
    /// Serial port, e.g. /dev/ttyACM0; with several controllers one
    /// `--port NAME=PATH` each.
    #[arg(long, conflicts_with_all = ["sim", "qemu"])]
    pub port: Vec<String>,
    /// Stream to in-process simulated controllers on pseudo-terminals.
    #[arg(long, conflicts_with = "qemu")]
    pub sim: bool,
    /// With protocol = "link": boot the onboard firmware under QEMU, whose
    /// own tracker follows the targets: m4f (f32, the default); m0 (fixed
    /// point) has no tracker and is refused.
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "m4f")]
    pub qemu: Option<crate::qemu::Machine>,
    /// On the link: every MCU tick as CSV (tick,t_s,AXIS,...), from the
    /// host's run of the MCU's tracker, which the telemetry proves.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// On the link: if no block reaches the MCU for this many ms, its
    /// tracker brings the axes to rest and then does the --on-stop
    /// action by itself. 0: never. [default: 500]
    #[arg(long, value_name = "MS")]
    pub deadline: Option<u16>,
    /// Where targets come from: - (stdin), a file, or udp:HOST:PORT.
    #[arg(long, default_value = "-")]
    pub input: String,
    /// Setpoint rate (Hz; default: the file's rate_hz). On the link the
    /// MCU's own tick rate.
    #[arg(long)]
    pub rate: Option<f64>,
    /// How the axes arrive together: time (together), phase (and along a
    /// straight line where the states allow) or none (each on its own).
    #[arg(long, value_enum, default_value = "time")]
    pub sync: SyncArg,
    /// Override the file's baud rate.
    #[arg(long)]
    pub baud: Option<i64>,
    /// Start where the servos are (read back before the first frame),
    /// and read positions back after each frame for the tracking error.
    #[arg(long)]
    pub verify: bool,
    /// Log every frame as CSV.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// What Ctrl-C does once the axes have braked to rest, before exiting
    /// (code 130); a second Ctrl-C stops at once.
    #[arg(long, value_enum, default_value = "hold")]
    pub on_stop: OnStop,
    /// Replay a file of timed targets (--input PATH): print the setpoints
    /// as CSV (t,AXIS,...), send nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// With --dry-run: plot the setpoints and targets (.svg).
    #[arg(long, requires = "dry_run")]
    pub plot: Option<PathBuf>,
    /// With --sim: record what the simulator decoded (CSV).
    #[arg(long, requires = "sim")]
    pub sim_record: Option<PathBuf>,
    /// A bad live line ends the run (after the on-stop action) instead of
    /// being reported and skipped.
    #[arg(long)]
    pub strict: bool,
    /// Summary only.
    #[arg(short, long)]
    pub quiet: bool,
    /// How to wait for each frame's deadline (as for stream).
    #[arg(long, value_enum, default_value = "auto")]
    pub pacing: Pacing,
}

/// `servoease ros`.
#[derive(Debug, clap::Args)]
pub struct RosArgs {
    /// The motion file (TOML): its axes (the joints; `unit` converts
    /// ROS's radians and meters), limits and controllers.
    pub file: PathBuf,
    /// Serial port; with several controllers one `--port NAME=PATH` each.
    #[arg(long, conflicts_with = "sim")]
    pub port: Vec<String>,
    /// Stream to in-process simulated controllers.
    #[arg(long)]
    pub sim: bool,
    /// With --sim: record what the simulator decoded (CSV).
    #[arg(long, requires = "sim")]
    pub sim_record: Option<PathBuf>,
    /// The node's name.
    #[arg(long, default_value = "servoease")]
    pub name: String,
    /// The node's namespace.
    #[arg(long, default_value = "/")]
    pub namespace: String,
    /// The ROS domain [default: $ROS_DOMAIN_ID, else 0].
    #[arg(long)]
    pub domain: Option<u32>,
    /// A Zenoh endpoint to connect to, e.g. tcp/192.168.1.5:7447 (again
    /// for more) [default: tcp/localhost:7447].
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7448 [default:
    /// none].
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// The Zenoh session config (JSON5) rmw_zenoh reads from
    /// ZENOH_SESSION_CONFIG_URI: TLS, access control [default:
    /// $ZENOH_SESSION_CONFIG_URI, else rmw_zenoh's defaults].
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// /joint_states per second.
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Start where the servos are, and publish the positions read back.
    #[arg(long)]
    pub verify: bool,
    /// Override the file's baud rate.
    #[arg(long)]
    pub baud: Option<i64>,
    /// Log every frame as CSV.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// What Ctrl-C does once the axes have braked to rest.
    #[arg(long, value_enum, default_value = "hold")]
    pub on_stop: OnStop,
    /// How to wait for each frame's deadline (as for stream).
    #[arg(long, value_enum, default_value = "auto")]
    pub pacing: Pacing,
}

/// `--sync`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SyncArg {
    /// Every axis arrives together.
    Time,
    /// Together, along a straight line where the states allow.
    Phase,
    /// Each axis on its own.
    None,
}

/// `servoease jog`'s options.
#[derive(Debug, clap::Args)]
pub struct JogArgs {
    /// The motion file (TOML).
    pub file: PathBuf,
    /// Serial port, e.g. /dev/ttyACM0 or COM3.
    #[arg(long, conflicts_with = "sim", required_unless_present = "sim")]
    pub port: Option<String>,
    /// A simulated controller instead of a port.
    #[arg(long)]
    pub sim: bool,
    /// Override the file's baud rate.
    #[arg(long)]
    pub baud: Option<i64>,
    /// What quitting (q, Ctrl-C) does first, as for stream.
    #[arg(long, value_enum, default_value = "hold")]
    pub on_stop: OnStop,
    /// With --sim: record what the simulator decoded (CSV).
    #[arg(long, requires = "sim")]
    pub sim_record: Option<PathBuf>,
}

/// `servoease sim`'s options.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Which controller.
    #[arg(long, value_parser = protocol_name)]
    pub protocol: String,
    /// Record every decoded command with its receive time (CSV).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Maestro: expect CRC-7 bytes.
    #[arg(long)]
    pub crc: bool,
    /// Feetech: the servo series (byte order of 16-bit values).
    #[arg(long, value_enum, default_value = "sts")]
    pub series: Series,
    /// The servos' baud rate (default: the product's factory rate:
    /// Dynamixel 57 600, Feetech 1 000 000, LX-16A 115 200). A bus servo
    /// answers only when the client's port is at its rate, as on a real
    /// bus; bytes cross the line at the client's rate.
    #[arg(long)]
    pub baud: Option<i64>,
    /// Bus servos: the IDs on the bus, e.g. `1,2,5` or `1-6` (default
    /// 1, a servo as it comes from the factory). The others stay
    /// silent. A Maestro or SSC-32 has its own channels.
    #[arg(long, value_parser = id_list)]
    pub ids: Option<Ids>,
    /// Servos reach each goal at once, as if they had no mass (for
    /// tests of what is sent rather than of motion).
    #[arg(long)]
    pub instant: bool,
    /// Drop each reply with probability P (from T seconds), e.g. `0.1`
    /// or `1@5`.
    #[arg(long, value_name = "P[@T]")]
    pub drop_replies: Option<String>,
    /// Flip one bit of each reply with probability P (from T seconds).
    #[arg(long, value_name = "P[@T]")]
    pub corrupt_replies: Option<String>,
    /// Servo ID's replies come MS milliseconds late (from T seconds);
    /// once per servo.
    #[arg(long, value_name = "ID=MS[@T]")]
    pub reply_delay: Vec<String>,
    /// Servo ID answers nothing from T seconds (it still hears and
    /// moves); once per servo.
    #[arg(long, value_name = "ID[@T]")]
    pub silent: Vec<String>,
    /// Set a fault on servo ID at T seconds, as the product reports it
    /// (Dynamixel Hardware Error Status and the Alert bit, Feetech's
    /// status byte, LX-16A's readings) and behaves then (torque off on
    /// overload). Standard input takes the same options while it runs,
    /// one a line (`fault 2=overheat`, `drop-replies 0`, `clear`).
    #[arg(long, value_name = "ID=overload|voltage|overheat[@T]")]
    pub fault: Vec<String>,
    /// Where servo ID stands at start, in its units (default: the
    /// model's middle); once per servo.
    #[arg(long, value_name = "ID=POSITION")]
    pub start: Vec<String>,
    /// The seed of the random faults (a run repeats with the same one).
    #[arg(long, default_value_t = 0x5EED)]
    pub seed: u64,
    /// Exit when the first client closes the port (by default the
    /// simulator serves any number of opens and closes, the servos
    /// keeping their state, until SIGINT or SIGTERM).
    #[arg(long)]
    pub once: bool,
}

/// `servoease scan`'s options.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// A motion file: check its axes' IDs on the bus instead.
    pub file: Option<PathBuf>,
    /// Only this port (default: every port `servoease ports` lists).
    #[arg(long)]
    pub port: Option<String>,
    /// Only this protocol.
    #[arg(long, value_parser = bus_name)]
    pub protocol: Option<String>,
    /// Only this baud rate.
    #[arg(long)]
    pub baud: Option<u32>,
    /// Only these IDs, e.g. `1-6` (default: all; fewer make a scan by
    /// ID, LX-16A's, quicker).
    #[arg(long, value_parser = id_list)]
    pub ids: Option<Ids>,
    /// One JSON array of the servos found, for scripts.
    #[arg(long)]
    pub json: bool,
    /// `--timeout`.
    #[command(flatten)]
    pub answer: AnswerArgs,
}

/// `servoease setup`'s options.
#[derive(Debug, clap::Args)]
pub struct SetupArgs {
    /// The port the one servo is on.
    #[arg(long)]
    pub port: String,
    /// Its protocol.
    #[arg(long, value_parser = bus_name)]
    pub protocol: String,
    /// The ID to give it.
    #[arg(long)]
    pub id: u8,
    /// The baud rate to give it (default: keep its own).
    #[arg(long)]
    pub baud: Option<u32>,
    /// `--timeout`.
    #[command(flatten)]
    pub answer: AnswerArgs,
}

/// `servoease info`'s options.
#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// The port.
    #[arg(long)]
    pub port: String,
    /// The servo's protocol.
    #[arg(long, value_parser = bus_name)]
    pub protocol: String,
    /// The servo's ID.
    #[arg(long)]
    pub id: u8,
    /// Its baud rate (default: found, trying each).
    #[arg(long)]
    pub baud: Option<u32>,
    /// Read again every 200 ms until Ctrl-C (then exit 0).
    #[arg(long)]
    pub watch: bool,
    /// Reboot it first (Dynamixel: clears a hardware error, torque off).
    #[arg(long)]
    pub reboot: bool,
    /// Clear it first (Dynamixel Clear: the multi-turn position).
    #[arg(long)]
    pub clear: bool,
    /// JSON, for scripts.
    #[arg(long)]
    pub json: bool,
    /// `--timeout`.
    #[command(flatten)]
    pub answer: AnswerArgs,
}

/// How long the bus commands wait for a servo's answer.
#[derive(Debug, clap::Args)]
pub struct AnswerArgs {
    /// How long a servo asked alone is waited for, ms (raise it for a
    /// slow USB adapter or a busy machine).
    #[arg(long, value_name = "MS", default_value_t = 50, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub timeout: u64,
}

/// `--protocol` of the bus commands: a bus of servos with IDs.
pub fn bus_name(s: &str) -> Result<String, String> {
    let name = protocol_name(s)?;
    if crate::bus::BUSES.contains(&name.as_str()) {
        Ok(name)
    } else {
        Err(format!(
            "{name} is not a bus of servos with IDs (one of {})",
            crate::bus::BUSES.join(", ")
        ))
    }
}

/// The IDs of `--ids`.
#[derive(Debug, Clone)]
pub struct Ids(pub Vec<u8>);

/// `--ids`: IDs and ranges, `1,2,5` or `1-6`, each once.
pub fn id_list(s: &str) -> Result<Ids, String> {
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
pub enum Series {
    /// STS (little-endian), e.g. STS3215.
    Sts,
    /// SCS (big-endian), e.g. SCS0009.
    Scs,
}

/// `--protocol`: one of the registry's names or aliases, as its name.
pub fn protocol_name(s: &str) -> Result<String, String> {
    protocol::find(s)
        .map(|r| r.info.name.to_string())
        .ok_or_else(|| format!("\"{s}\" is not one of {}", protocol::names().join(", ")))
}
