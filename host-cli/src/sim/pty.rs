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
use std::sync::mpsc::Receiver;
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
    serve_jobs(sim, port, stop, once, None)
}

/// Work a test hands the serving thread: run on the simulator between
/// two bytes, at its time.
pub(super) type Job = Box<dyn FnOnce(&mut SimulatedLine, f64) + Send>;

fn serve_jobs(
    sim: &mut SimulatedLine,
    port: &mut serialport::TTYPort,
    stop: &AtomicBool,
    once: bool,
    jobs: Option<&Receiver<Job>>,
) -> Result<()> {
    let mut line = Line::at(sim, Instant::now());
    let res = serve_line(sim, port, stop, &mut line, jobs, once);
    // Bytes still on their way when the client closed, or when told to
    // stop: the device takes them all (nobody is left to answer).
    let _ = line.run(sim, Instant::now() + Duration::from_secs(3600));
    res
}

/// Serves until told to stop, or with `once` until the client that sent
/// something closes. One line for every client: a client that closes and
/// opens again at once (a baud change) may have written before the close
/// was seen, and its bytes and their replies are its own.
fn serve_line(
    sim: &mut SimulatedLine,
    port: &mut serialport::TTYPort,
    stop: &AtomicBool,
    line: &mut Line,
    jobs: Option<&Receiver<Job>>,
    once: bool,
) -> Result<()> {
    let mut buf = [0u8; 4096];
    let mut connected = false;
    const IDLE: Duration = Duration::from_millis(20);
    while !stop.load(Ordering::Relaxed) {
        while let Some(job) = jobs.and_then(|j| j.try_recv().ok()) {
            let now = Instant::now();
            let out = line.run(sim, now);
            // Nobody may be there to read it (a client between opens).
            let _ = port.write_all(&out);
            job(sim, sim.since(now));
        }
        let now = Instant::now();
        let wait = line
            .next_event()
            .map_or(IDLE, |due| due.saturating_duration_since(now).min(IDLE));
        port.set_timeout(wait)?;
        match port.read(&mut buf) {
            Ok(0) => {
                if connected && once {
                    return Ok(());
                }
                connected = false;
                std::thread::sleep(Duration::from_millis(5));
            }
            Ok(n) => {
                connected = true;
                arrive(sim, port, line, buf.get(..n).unwrap_or(&[]));
            }
            Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::Interrupted => {}
            Err(_) if !connected => std::thread::sleep(Duration::from_millis(5)),
            // EIO / hang-up: the client closed the port. What it wrote last
            // may still be queued; serialport reports the hang-up before
            // reading it, so read it directly.
            Err(_) => {
                drain(sim, port, line, true);
                if once {
                    return Ok(());
                }
                connected = false;
            }
        }
        let out = line.run(sim, Instant::now());
        if !out.is_empty() {
            // A reply to a client that has just closed is lost, as on a
            // real line; an error then is no failure of the simulator.
            match port.write_all(&out).and_then(|()| port.flush()) {
                Err(e) if connected => return Err(e.into()),
                _ => {}
            }
        }
    }
    // Told to stop: what the client wrote before that is still taken.
    drain(sim, port, line, false);
    Ok(())
}

/// Bytes the client wrote, at the rate its port is at (its termios,
/// which the master reads): set before it wrote them, so read once they
/// are here, not before the read waited for them.
fn arrive(sim: &mut SimulatedLine, port: &serialport::TTYPort, line: &mut Line, bytes: &[u8]) {
    if let Ok(baud) = port.baud_rate() {
        line.set_baud(sim, baud);
    }
    line.arrive(Instant::now(), bytes);
}

/// Reads what is still queued on the master: after the client `hung_up`,
/// until the kernel says there is nothing more (its last bytes may still be
/// in the pseudo-terminal's buffer, not yet counted as readable; a read
/// while the other end is closed waits for them and fails only once all
/// are read), but no further once a client has opened it again and
/// nothing is there (a read would wait for that client); otherwise only
/// what is counted as readable, so that the read cannot block.
fn drain(sim: &mut SimulatedLine, port: &mut serialport::TTYPort, line: &mut Line, hung_up: bool) {
    use nix::poll::{PollFd, PollFlags, poll};
    use std::os::fd::AsRawFd;
    let fd = port.as_raw_fd();
    let mut buf = [0u8; 4096];
    // Bounded: a client cannot keep the simulator here.
    for _ in 0..4096 {
        if !hung_up && !port.bytes_to_read().is_ok_and(|n| n > 0) {
            break;
        }
        if hung_up {
            let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
            let ready = poll(&mut fds, 10).unwrap_or(0);
            let flags = fds[0].revents().unwrap_or(PollFlags::empty());
            // Neither data nor a hang-up: a client is there again, with
            // nothing written yet.
            if ready <= 0 || !flags.intersects(PollFlags::POLLIN | PollFlags::POLLHUP) {
                break;
            }
        }
        match nix::unistd::read(fd, &mut buf) {
            Ok(n) if n > 0 => arrive(sim, port, line, buf.get(..n).unwrap_or(&[])),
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
    memory: Option<crate::device::Memory>,
    jobs: std::sync::mpsc::Sender<Job>,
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
        let memory = sim.bus.memory.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let (jobs, inbox) = std::sync::mpsc::channel::<Job>();
        let handle = std::thread::spawn(move || {
            serve_jobs(&mut sim, &mut master, &flag, false, Some(&inbox))?;
            Ok((sim.bus.commands, sim.bus.rejected))
        });
        Ok(OnPty {
            path,
            stop,
            handle: Some(handle),
            faults,
            memory,
            jobs,
        })
    }

    /// Its faults, to change while it runs.
    pub fn faults(&self) -> &super::FaultsHandle {
        &self.faults
    }

    /// The record so far, typed, where one is kept
    /// ([`super::Simulator::keep_record`]; empty otherwise).
    pub fn record(&self) -> Vec<crate::device::Record> {
        self.memory
            .as_ref()
            .map_or_else(Vec::new, |m| super::lock(m).clone())
    }

    /// Runs `f` on the simulator (its servos and their tables, at its time
    /// now) in its serving thread, between two bytes, and returns what it
    /// returns.
    ///
    /// ```
    /// # fn main() -> anyhow::Result<()> {
    /// use servoease_cli::sim::Simulator;
    ///
    /// let sim = Simulator::new("feetech").ids(&[1, 2]).start_at(2, 1000.0).start()?;
    /// // Servo 2 stands at 1000; Present Position (56) says so, low byte first.
    /// assert_eq!(sim.with(|s, t| s.position(t, 2))?, Some(1000.0));
    /// let word = sim.with(|s, t| s.read_item(t, 2, 56, 2))??;
    /// assert_eq!(word, 1000u16.to_le_bytes());
    /// // A write as the bus would make it: Max Angle Limit (11) 3000.
    /// sim.with(|s, t| s.write_item(t, 1, 11, &3000u16.to_le_bytes()))??;
    /// # Ok(())
    /// # }
    /// ```
    ///
    /// # Errors
    /// If the simulator has stopped.
    pub fn with<R: Send + 'static>(
        &self,
        f: impl FnOnce(&mut SimulatedLine, f64) -> R + Send + 'static,
    ) -> Result<R> {
        let (tx, rx) = std::sync::mpsc::channel();
        let job: Job = Box::new(move |sim, t| {
            let _ = tx.send(f(sim, t));
        });
        self.jobs
            .send(job)
            .map_err(|_| anyhow::anyhow!("the simulator has stopped"))?;
        rx.recv()
            .map_err(|_| anyhow::anyhow!("the simulator has stopped"))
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
