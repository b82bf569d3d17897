//! What a stream is asked to do: where it goes, at what rate, what it
//! logs and checks, and what a stop does. A leaf: it imports nothing else
//! of the stream but the pacing it names.

use super::pacer::Pacing;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU32;

/// What to do when a stream is stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnStop {
    /// Keep the last setpoint (send nothing more).
    Hold,
    /// Switch the outputs off (servos go limp).
    Off,
    /// Move every axis to its home position.
    Home,
}

/// Where to stream.
#[derive(Debug, Clone)]
pub enum Target {
    /// Serial ports by path, one per controller: `(controller name, path)`,
    /// the name optional when the file has one controller.
    Ports(Vec<(Option<String>, String)>),
    /// An in-process simulated controller per controller, on
    /// pseudo-terminals.
    Sim,
    /// The onboard firmware under QEMU on a pseudo-terminal (the link).
    Qemu(crate::qemu::Machine),
}

/// Options of `servoease stream`.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where.
    pub target: Target,
    /// Baud rate for a file with one controller (the file's, unless
    /// overridden).
    pub baud: Option<u32>,
    /// Setpoint rate (the file's, unless overridden).
    pub rate_hz: f64,
    /// Per-frame log.
    pub log: Option<PathBuf>,
    /// On the onboard link: every MCU tick's positions, from the host's
    /// run of its executor (CSV).
    pub trace: Option<PathBuf>,
    /// On the link: the MCU's deadline for the host's silence, ms (0:
    /// none; `None`: [`servoease::proto::link::Guard::DEFAULT_MS`]).
    pub deadline_ms: Option<u16>,
    /// Read positions back and report tracking error.
    pub verify: bool,
    /// What Ctrl-C does.
    pub on_stop: OnStop,
    /// Encode everything, send nothing, print the frames.
    pub dry_run: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// For `--sim`: record what the simulator decoded (with several
    /// controllers, one file each: `NAME-` before the file name).
    pub sim_record: Option<PathBuf>,
    /// How to wait for deadlines.
    pub pacing: Pacing,
    /// Feed hold: each increment asks for a hold, or a resume if held
    /// (SIGUSR1, the space bar).
    pub feed_hold: Arc<AtomicU32>,
    /// With `verify`: where the read-back last found each axis (axis
    /// units, the file's order; `None` until a servo answered), kept up
    /// to date for a program that watches the stream (the Python
    /// streamer's observations).
    pub read_back: Option<ReadBack>,
}

/// See [`Options::read_back`].
pub type ReadBack = Arc<std::sync::Mutex<Vec<Option<f64>>>>;
