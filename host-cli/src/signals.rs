//! FeedHoldRequests to stop from outside the process: Ctrl-C (SIGINT), SIGTERM and
//! SIGHUP (the terminal or the SSH session that went away). Each one is
//! counted, and the last one remembered, so that a command can take the
//! path Ctrl-C takes and still exit with the code of the signal that ended
//! it (128 + its number, as a shell reports it).

use anyhow::{Context as _, Result};
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};

/// The signal number of Ctrl-C.
pub const SIGINT: i32 = 2;

/// Counts the stop requests; clones share the counts.
#[derive(Debug, Clone)]
pub struct Stops {
    count: Arc<AtomicU32>,
    last: Arc<AtomicI32>,
}

impl Stops {
    /// Starts counting SIGINT, SIGTERM and SIGHUP (on Windows: Ctrl-C,
    /// Ctrl-Break and the console closing). The first stops a stream at its
    /// next frame; a second also stops its on-stop move home.
    ///
    /// # Errors
    /// If the handler cannot be installed (a second call in one process).
    pub fn install() -> Result<Self> {
        let stops = Stops {
            count: Arc::new(AtomicU32::new(0)),
            last: Arc::new(AtomicI32::new(0)),
        };
        let (count, last) = (Arc::clone(&stops.count), Arc::clone(&stops.last));
        #[cfg(unix)]
        {
            use signal_hook::consts::{SIGHUP, SIGTERM};
            let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])
                .context("installing the handler of SIGINT, SIGTERM and SIGHUP")?;
            std::thread::spawn(move || {
                for signal in signals.forever() {
                    last.store(signal, Ordering::Relaxed);
                    count.fetch_add(1, Ordering::Relaxed);
                }
            });
        }
        #[cfg(not(unix))]
        ctrlc::set_handler(move || {
            last.store(SIGINT, Ordering::Relaxed);
            count.fetch_add(1, Ordering::Relaxed);
        })
        .context("installing the Ctrl-C handler")?;
        Ok(stops)
    }

    /// The counter the stream and jog read every frame.
    pub fn counter(&self) -> &Arc<AtomicU32> {
        &self.count
    }

    /// Counts a stop that came from inside (Ctrl-C read as a key by a
    /// terminal in raw mode, where it raises no signal).
    pub fn press(&self) {
        self.last.store(SIGINT, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
    }

    /// Whether a stop was asked for.
    pub fn asked(&self) -> bool {
        self.count.load(Ordering::Relaxed) > 0
    }

    /// The exit code for the last stop: 128 + the signal's number (130 for
    /// Ctrl-C, 143 for SIGTERM, 129 for SIGHUP), 130 if none came.
    pub fn exit_code(&self) -> u8 {
        match self.last.load(Ordering::Relaxed) {
            n @ 1..=127 => 128 + n as u8,
            _ => 128 + SIGINT as u8,
        }
    }
}
