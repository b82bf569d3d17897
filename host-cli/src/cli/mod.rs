//! The command line: its arguments ([`args`], as clap reads them), the
//! checks of raw values against the motion file ([`checked`]), and one
//! function per command ([`commands`]). Every command returns its exit
//! code or a [`Failure`], which says which code it ends with; the binary
//! maps the two to the process's exit in one place.

pub mod args;
pub mod bus;
pub mod checked;
pub mod commands;

use std::fmt;

/// Exit code for bad input (motion files, options).
pub const EXIT_USAGE: u8 = 2;
/// Exit code for a port that failed or vanished, a device that stopped
/// answering, or anything else that went wrong while running.
pub const EXIT_FAILED: u8 = 1;

/// Why a command failed.
#[derive(Debug)]
pub enum Failure {
    /// Arguments or a motion file the command cannot take: nothing was
    /// done (exit 2).
    Usage(anyhow::Error),
    /// Something failed while running (exit 1); `then` is printed after
    /// the message (the stream's summary of what was sent by then).
    Failed {
        /// What went wrong.
        error: anyhow::Error,
        /// Printed after the message.
        then: String,
    },
}

impl Failure {
    /// A usage error saying `msg`.
    pub fn usage(msg: impl fmt::Display) -> Self {
        Failure::Usage(anyhow::anyhow!("{msg}"))
    }

    /// The exit code.
    pub fn code(&self) -> u8 {
        match self {
            Failure::Usage(_) => EXIT_USAGE,
            Failure::Failed { .. } => EXIT_FAILED,
        }
    }

    /// What went wrong.
    pub fn error(&self) -> &anyhow::Error {
        match self {
            Failure::Usage(e) | Failure::Failed { error: e, .. } => e,
        }
    }

    /// Whether it is only a closed pipe (`servoease … | head`), which is
    /// no error: exit 0, quietly. A broken pipe of a port (a
    /// pseudo-terminal whose simulator was killed) is no such thing: on
    /// Unix the error counts only while standard output is itself a pipe
    /// with nobody reading.
    pub fn is_broken_pipe(&self) -> bool {
        let broken = self.error().chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        });
        broken && stdout_closed()
    }
}

/// Whether standard output is a pipe whose reader has gone.
#[cfg(unix)]
fn stdout_closed() -> bool {
    use nix::poll::{PollFd, PollFlags, poll};
    let mut fds = [PollFd::new(1, PollFlags::POLLOUT)];
    poll(&mut fds, 0).is_ok_and(|n| n > 0)
        && fds[0]
            .revents()
            .is_some_and(|r| r.intersects(PollFlags::POLLERR | PollFlags::POLLHUP))
}

/// Elsewhere: taken as closed (the error said a pipe broke).
#[cfg(not(unix))]
fn stdout_closed() -> bool {
    true
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        Failure::Failed {
            error,
            then: String::new(),
        }
    }
}

impl From<std::io::Error> for Failure {
    fn from(error: std::io::Error) -> Self {
        Failure::from(anyhow::Error::from(error))
    }
}

impl fmt::Display for Failure {
    /// `servoease: ` and the message with its whole cause chain, then
    /// `then`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "servoease: {}", self.error())?;
        for cause in self.error().chain().skip(1) {
            write!(f, ": {cause}")?;
        }
        writeln!(f)?;
        if let Failure::Failed { then, .. } = self {
            f.write_str(then)?;
        }
        Ok(())
    }
}

/// Writes to standard error, ignoring a terminal that is gone (`eprint!`
/// would panic on it): what a command says last must not turn its exit
/// code into a crash.
pub fn say(msg: fmt::Arguments<'_>) {
    use std::io::Write as _;
    let _ = std::io::stderr().lock().write_fmt(msg);
}

/// `say!` is `eprintln!` that cannot panic.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::say(format_args!("{}\n", format_args!($($arg)*)))
    };
}
