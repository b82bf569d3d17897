//! A simulator on a pseudo-terminal (Unix): its device path opens like a
//! real port's, from this process or any other.

use super::{Line, Setup, SimulatedLine};
use crate::protocol::Protocol;
use anyhow::{Context, Result};
use serialport::SerialPort;
use std::io::{ErrorKind, Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Serves a simulator on `port` (the master side of a pseudo-terminal)
/// until `stop` is set: across any number of client opens and closes (a
/// program run, a baud-rate change by reopening), the servos keeping their
/// state, or with `once` until the first client that sent something
/// closes its end. Bytes reach the device and replies reach the client at
/// the rate the client set its port to (the master sees the client's
/// termios), after the device's reply delay; a bus servo at another rate
/// hears nothing.
///
/// # Errors
/// I/O errors other than the client going away.
pub fn serve(
    sim: &mut SimulatedLine,
    port: &mut serialport::TTYPort,
    stop: &AtomicBool,
    once: bool,
) -> Result<()> {
    loop {
        let mut line = Line::new(sim);
        let res = serve_line(sim, port, stop, &mut line);
        // Bytes still on their way when the client closed, or when told to
        // stop: the device takes them all (nobody is left to answer).
        let _ = line.run(sim, Instant::now() + Duration::from_secs(3600));
        match res {
            Ok(Ended::HungUp) if !once => {}
            Ok(_) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}

/// Why serving a client ended.
enum Ended {
    /// The client closed the port.
    HungUp,
    /// Told to stop.
    Stopped,
}

fn serve_line(
    sim: &mut SimulatedLine,
    port: &mut serialport::TTYPort,
    stop: &AtomicBool,
    line: &mut Line,
) -> Result<Ended> {
    let mut buf = [0u8; 4096];
    let mut connected = false;
    const IDLE: Duration = Duration::from_millis(20);
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let wait = line
            .next_event()
            .map_or(IDLE, |due| due.saturating_duration_since(now).min(IDLE));
        port.set_timeout(wait)?;
        // The rate the client's port is at (its termios, which the master
        // reads): set before it writes, so before its bytes are read here.
        if let Ok(baud) = port.baud_rate() {
            line.set_baud(sim, baud);
        }
        match port.read(&mut buf) {
            Ok(0) => {
                if connected {
                    return Ok(Ended::HungUp);
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Ok(n) => {
                connected = true;
                line.arrive(Instant::now(), buf.get(..n).unwrap_or(&[]));
            }
            Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::Interrupted => {}
            Err(_) if !connected => std::thread::sleep(Duration::from_millis(5)),
            // EIO / hang-up: the client closed the port. What it wrote last
            // may still be queued; serialport reports the hang-up before
            // reading it, so read it directly.
            Err(_) => {
                drain(port, line, true);
                return Ok(Ended::HungUp);
            }
        }
        let out = line.run(sim, Instant::now());
        if !out.is_empty() {
            port.write_all(&out)?;
            port.flush()?;
        }
    }
    // Told to stop: what the client wrote before that is still taken.
    drain(port, line, false);
    Ok(Ended::Stopped)
}

/// Reads what is still queued on the master: after the client `hung_up`,
/// until the kernel says there is nothing more (its last bytes may still be
/// in the pseudo-terminal's buffer, not yet counted as readable; a read
/// then waits for them and fails only once all are read); otherwise only
/// what is counted as readable, so that the read cannot block.
fn drain(port: &mut serialport::TTYPort, line: &mut Line, hung_up: bool) {
    use std::os::fd::AsRawFd;
    let fd = port.as_raw_fd();
    let mut buf = [0u8; 4096];
    // Bounded: a client cannot keep the simulator here.
    for _ in 0..4096 {
        if !hung_up && !port.bytes_to_read().is_ok_and(|n| n > 0) {
            break;
        }
        match nix::unistd::read(fd, &mut buf) {
            Ok(n) if n > 0 => line.arrive(Instant::now(), buf.get(..n).unwrap_or(&[])),
            _ => break,
        }
    }
}

/// A fresh pseudo-terminal: the master side a simulator serves, and the
/// device path a client opens by name, exactly as a real port (the pair's
/// own slave handle is closed: it would hold the device exclusively).
///
/// # Errors
/// If no pseudo-terminal can be opened.
pub fn pty() -> Result<(serialport::TTYPort, String)> {
    let (master, slave) = serialport::TTYPort::pair().context("opening a pseudo-terminal pair")?;
    let path = slave
        .name()
        .context("the pseudo-terminal has no device path")?;
    drop(slave);
    Ok((master, path))
}

/// A simulator on a fresh pseudo-terminal: the path a client opens, and a
/// thread serving it, across any number of opens and closes, until
/// [`OnPty::stop`].
pub struct OnPty {
    /// The device path (the pseudo-terminal's slave side).
    pub path: String,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Result<(u64, u64)>>>,
    faults: super::FaultsHandle,
}

impl OnPty {
    /// Starts a simulator of `protocol`'s device, holding what `setup`
    /// says, on a line of `baud` on a new pseudo-terminal.
    ///
    /// # Errors
    /// If no pseudo-terminal can be opened.
    pub fn start(
        protocol: &dyn Protocol,
        baud: u32,
        setup: &Setup,
        record: Option<&Path>,
    ) -> Result<Self> {
        OnPty::serving(SimulatedLine::new(protocol, baud, setup, record)?)
    }

    /// Serves `sim` on a new pseudo-terminal.
    ///
    /// # Errors
    /// If no pseudo-terminal can be opened.
    pub fn serving(mut sim: SimulatedLine) -> Result<Self> {
        let (mut master, path) = pty()?;
        let faults = super::FaultsHandle(Arc::clone(&sim.faults));
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::spawn(move || {
            serve(&mut sim, &mut master, &flag, false)?;
            Ok((sim.bus.commands, sim.bus.rejected))
        });
        Ok(OnPty {
            path,
            stop,
            handle: Some(handle),
            faults,
        })
    }

    /// Its faults, to change while it runs.
    pub fn faults(&self) -> &super::FaultsHandle {
        &self.faults
    }

    /// Stops the simulator; returns (commands decoded, frames rejected).
    ///
    /// # Errors
    /// If the simulator failed.
    pub fn stop(mut self) -> Result<(u64, u64)> {
        self.stop.store(true, Ordering::Relaxed);
        match self.handle.take().map(std::thread::JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => anyhow::bail!("the simulator thread panicked"),
            None => Ok((0, 0)),
        }
    }
}
