//! Feed-hold requests from outside the stream: SIGUSR1 (for scripts), and
//! the space bar when standard input is a terminal. Each one adds 1 to a
//! counter the stream reads every frame: a hold, or a resume if held.

use anyhow::Result;
use std::sync::Arc;
use std::sync::atomic::AtomicU32;

/// The counter, and while it lives the terminal in key-at-a-time mode.
pub struct FeedHoldRequests {
    count: Arc<AtomicU32>,
    #[cfg(unix)]
    terminal: Option<nix::sys::termios::Termios>,
}

impl FeedHoldRequests {
    /// Counts SIGUSR1 (on Unix) and, with `keys` and a terminal on
    /// standard input, presses of the space bar: the terminal stops
    /// waiting for Enter and stops echoing until this is dropped. Ctrl-C
    /// still interrupts.
    ///
    /// # Errors
    /// If the signal handler cannot be installed.
    pub fn install(keys: bool) -> Result<Self> {
        let count = Arc::new(AtomicU32::new(0));
        #[cfg(unix)]
        {
            use anyhow::Context as _;
            use std::sync::atomic::Ordering;
            let c = Arc::clone(&count);
            let mut signals = signal_hook::iterator::Signals::new([signal_hook::consts::SIGUSR1])
                .context("installing the SIGUSR1 handler")?;
            std::thread::spawn(move || {
                for _ in signals.forever() {
                    c.fetch_add(1, Ordering::Relaxed);
                }
            });
            let terminal = if keys { space_bar(&count) } else { None };
            Ok(FeedHoldRequests { count, terminal })
        }
        #[cfg(not(unix))]
        {
            let _ = keys;
            Ok(FeedHoldRequests { count })
        }
    }

    /// The counter the stream reads.
    pub fn counter(&self) -> Arc<AtomicU32> {
        Arc::clone(&self.count)
    }

    /// Whether the space bar is being read.
    pub fn keys(&self) -> bool {
        #[cfg(unix)]
        {
            self.terminal.is_some()
        }
        #[cfg(not(unix))]
        {
            false
        }
    }
}

/// Puts the terminal on standard input in non-canonical mode without echo
/// (signals still on) and reads keys on a thread: each space adds 1 to
/// `count`. Returns the settings to restore, or `None` if standard input
/// is not a terminal.
#[cfg(unix)]
fn space_bar(count: &Arc<AtomicU32>) -> Option<nix::sys::termios::Termios> {
    use nix::sys::termios::{LocalFlags, SetArg, SpecialCharacterIndices, tcgetattr, tcsetattr};
    use std::io::{IsTerminal, Read};
    use std::os::fd::AsRawFd;
    use std::sync::atomic::Ordering;
    let stdin = std::io::stdin();
    if !stdin.is_terminal() {
        return None;
    }
    let fd = stdin.as_raw_fd();
    let saved = tcgetattr(fd).ok()?;
    let mut raw = saved.clone();
    raw.local_flags
        .remove(LocalFlags::ICANON | LocalFlags::ECHO);
    raw.control_chars[SpecialCharacterIndices::VMIN as usize] = 1;
    raw.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
    tcsetattr(fd, SetArg::TCSANOW, &raw).ok()?;
    let c = Arc::clone(count);
    std::thread::spawn(move || {
        let mut byte = [0u8; 1];
        let mut input = std::io::stdin();
        while let Ok(1) = input.read(&mut byte) {
            if byte[0] == b' ' {
                c.fetch_add(1, Ordering::Relaxed);
            }
        }
    });
    Some(saved)
}

impl Drop for FeedHoldRequests {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some(saved) = self.terminal.take() {
            use std::os::fd::AsRawFd;
            let _ = nix::sys::termios::tcsetattr(
                std::io::stdin().as_raw_fd(),
                nix::sys::termios::SetArg::TCSANOW,
                &saved,
            );
        }
    }
}
