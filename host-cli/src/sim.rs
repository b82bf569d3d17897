//! Simulated controllers on pseudo-terminals: each protocol's device (in
//! its protocol module) behind a serial line of a given baud rate, served
//! until the client closes the port. [`Simulator`] starts one for your own
//! tests.

use crate::device::{Bus, Device, Reply, Setup};
use crate::protocol::Protocol;
use anyhow::{Context, Result};
use serialport::SerialPort;
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// One simulated controller and the line it is on.
pub struct Sim {
    device: Box<dyn Device>,
    /// Its servos and the record of what it decoded.
    pub bus: Bus,
    baud: u32,
    reply_delay: Duration,
    half_duplex: bool,
    t0: Instant,
}

impl Sim {
    /// `protocol`'s device, holding what `setup` says, on a line of
    /// `baud`; `record` writes every decoded command to a CSV file.
    ///
    /// # Errors
    /// If the record file cannot be created.
    pub fn new(
        protocol: &dyn Protocol,
        baud: u32,
        setup: &Setup,
        record: Option<&Path>,
    ) -> Result<Self> {
        let info = protocol.info();
        let mut bus = Bus::new(record)?;
        bus.instant = setup.instant;
        let mut device = protocol.device(setup);
        device.line(baud);
        Ok(Sim {
            device,
            bus,
            baud,
            reply_delay: info.reply_delay,
            half_duplex: info.half_duplex,
            t0: Instant::now(),
        })
    }

    /// Seconds from the simulator's start to `at`.
    fn since(&self, at: Instant) -> f64 {
        at.saturating_duration_since(self.t0).as_secs_f64()
    }

    /// Feeds one byte that finished arriving at `t` (seconds since the
    /// simulator started), appending any reply.
    pub fn receive_at(&mut self, t: f64, b: u8, reply: &mut Reply) {
        self.device.receive(t, b, &mut self.bus, reply);
    }
}

/// The serial line between a host and a simulated device: bytes finish
/// arriving one byte time (10 bits at the baud rate) after the line is free,
/// replies start after the device's reply delay and take their byte times
/// too, and on a half-duplex bus the two directions share one wire.
struct Line {
    byte: Duration,
    delay: Duration,
    half_duplex: bool,
    /// When the last byte queued toward the device finishes arriving.
    rx_free: Instant,
    /// When the last reply queued finishes leaving.
    tx_free: Instant,
    inbox: VecDeque<(Instant, u8)>,
    outbox: VecDeque<(Instant, Vec<u8>)>,
}

impl Line {
    fn new(sim: &Sim) -> Self {
        let now = Instant::now();
        Line {
            byte: Duration::from_secs_f64(10.0 / f64::from(sim.baud.max(1))),
            delay: sim.reply_delay,
            half_duplex: sim.half_duplex,
            rx_free: now,
            tx_free: now,
            inbox: VecDeque::new(),
            outbox: VecDeque::new(),
        }
    }

    /// Bytes the host wrote, seen at `now`.
    fn arrive(&mut self, now: Instant, bytes: &[u8]) {
        for &b in bytes {
            let done = self.rx_free.max(now) + self.byte;
            self.rx_free = done;
            self.inbox.push_back((done, b));
        }
    }

    /// The next time something happens on the line.
    fn next_event(&self) -> Option<Instant> {
        let a = self.inbox.front().map(|x| x.0);
        let b = self.outbox.front().map(|x| x.0);
        match (a, b) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Hands the device every byte that has arrived by `now` and queues its
    /// replies; returns the replies whose last byte has left by `now`.
    fn run(&mut self, sim: &mut Sim, now: Instant) -> Vec<u8> {
        let mut reply = Reply::default();
        while let Some(&(due, b)) = self.inbox.front() {
            if due > now {
                break;
            }
            self.inbox.pop_front();
            sim.receive_at(sim.since(due), b, &mut reply);
            // Each reply starts its delay after the one before it ends.
            let mut from = due;
            for (delay, bytes) in reply.take() {
                let start = (from + delay.unwrap_or(self.delay)).max(self.tx_free);
                let end = start + self.byte * bytes.len() as u32;
                self.tx_free = end;
                from = end;
                if self.half_duplex {
                    self.rx_free = self.rx_free.max(end);
                }
                self.outbox.push_back((end, bytes));
            }
        }
        let mut out = Vec::new();
        while self.outbox.front().is_some_and(|x| x.0 <= now) {
            if let Some((_, r)) = self.outbox.pop_front() {
                out.extend_from_slice(&r);
            }
        }
        out
    }
}

/// Serves a simulator on `port` (the master side of a pseudo-terminal)
/// until `stop` is set or, once a client has connected and sent something,
/// the client closes its end. Bytes reach the device and replies reach the
/// client at the device's baud rate, after its reply delay.
///
/// # Errors
/// I/O errors other than the client going away.
pub fn serve(sim: &mut Sim, port: &mut serialport::TTYPort, stop: &AtomicBool) -> Result<()> {
    let mut line = Line::new(sim);
    let res = serve_line(sim, port, stop, &mut line);
    // Bytes still on their way when the client closed, or when told to
    // stop: the device takes them all (nobody is left to answer).
    let _ = line.run(sim, Instant::now() + Duration::from_secs(3600));
    res
}

fn serve_line(
    sim: &mut Sim,
    port: &mut serialport::TTYPort,
    stop: &AtomicBool,
    line: &mut Line,
) -> Result<()> {
    let mut buf = [0u8; 4096];
    let mut connected = false;
    const IDLE: Duration = Duration::from_millis(20);
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let wait = line
            .next_event()
            .map_or(IDLE, |due| due.saturating_duration_since(now).min(IDLE));
        port.set_timeout(wait)?;
        match port.read(&mut buf) {
            Ok(0) => {
                if connected {
                    return Ok(());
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
                return Ok(());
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
    Ok(())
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

/// A simulated controller for your own tests: configure it, [`start`] it
/// on a fresh pseudo-terminal, and open its [`Running::path`] with your
/// code exactly as you would open the real port.
///
/// Everything `servoease sim` does is here: the protocol (and its
/// `[controller]` options, such as `series = "scs"` or `crc = true`), the
/// line's baud rate, the IDs on a bus, servos without mass, and a record
/// of every command the device decoded.
///
/// ```
/// # fn main() -> anyhow::Result<()> {
/// use servoease::proto::Decoder as _;
/// use servoease::proto::dynamixel::{self, Packet};
/// use servoease_cli::sim::Simulator;
/// use std::io::{Read, Write};
/// use std::time::Duration;
///
/// // Two XL430-W250s at IDs 1 and 2.
/// let sim = Simulator::new("dynamixel").ids(&[1, 2]).start()?;
/// let mut port = serialport::new(&sim.path, 57_600)
///     .timeout(Duration::from_secs(1))
///     .open()?;
///
/// // Your code under test would do this: read Model Number (address 0,
/// // 2 bytes) of ID 2.
/// let mut buf = [0u8; 64];
/// let n = dynamixel::encode(&Packet::read(2, 0, 2), &mut buf)?;
/// port.write_all(&buf[..n])?;
///
/// // The status comes back after the servo's Return Delay Time.
/// let mut dec = dynamixel::Decoder::new();
/// let mut status = None;
/// while status.is_none() {
///     let mut b = [0u8; 1];
///     port.read_exact(&mut b)?;
///     status = dec.push(b[0]);
/// }
/// let status = status.unwrap()?;
/// assert_eq!(status.id, 2);
/// assert_eq!(status.as_status(), Some((0, &[0x24, 0x04][..]))); // 1060
///
/// drop(port);
/// let (decoded, rejected) = sim.stop()?;
/// assert_eq!((decoded, rejected), (1, 0));
/// # Ok(())
/// # }
/// ```
///
/// [`start`]: Simulator::start
#[derive(Debug, Clone)]
pub struct Simulator {
    protocol: String,
    options: toml::Table,
    baud: Option<u32>,
    setup: Setup,
    record: Option<std::path::PathBuf>,
}

impl Simulator {
    /// The simulated device of `protocol` (`maestro`, `ssc32`,
    /// `dynamixel`, `lx16a`, `feetech`, `link`), at its default baud
    /// rate, a bus holding one servo at ID 1.
    pub fn new(protocol: &str) -> Self {
        Simulator {
            protocol: protocol.to_string(),
            options: toml::Table::new(),
            baud: None,
            setup: Setup::default(),
            record: None,
        }
    }

    /// A `[controller]` option, as a motion file gives it: `series`
    /// (feetech), `crc`, `variant`, `device` (maestro).
    pub fn option(mut self, key: &str, value: impl Into<toml::Value>) -> Self {
        self.options.insert(key.to_string(), value.into());
        self
    }

    /// The line's baud rate.
    pub fn baud(mut self, baud: u32) -> Self {
        self.baud = Some(baud);
        self
    }

    /// The IDs on a bus of servos; the others stay silent.
    pub fn ids(mut self, ids: &[u8]) -> Self {
        self.setup.ids = ids.to_vec();
        self
    }

    /// Servos reach each goal at once (for tests of what is sent rather
    /// than of motion).
    pub fn instant(mut self, instant: bool) -> Self {
        self.setup.instant = instant;
        self
    }

    /// Records every decoded command to a CSV file (`t, command, id,
    /// value, arg`).
    pub fn record(mut self, path: impl Into<std::path::PathBuf>) -> Self {
        self.record = Some(path.into());
        self
    }

    /// Starts it on a fresh pseudo-terminal.
    ///
    /// # Errors
    /// An unknown protocol, an option or baud rate it does not take, an ID
    /// past its highest, or no pseudo-terminal.
    pub fn start(self) -> Result<Running> {
        let (info, protocol) = crate::protocol::configure(&self.protocol, self.options)
            .map_err(|e| anyhow::anyhow!("{}: {}", e.key, e.message))?;
        let baud = match self.baud {
            None => info.default_baud,
            Some(b) => info
                .check_baud(i64::from(b))
                .map_err(|why| anyhow::anyhow!("baud: {why}"))?,
        };
        if let Some(id) = self.setup.ids.iter().find(|&&id| id > info.max_channel) {
            anyhow::bail!(
                "ids: {id} is not a {} ID (0 to {})",
                info.name,
                info.max_channel
            );
        }
        Running::start(protocol.as_ref(), baud, &self.setup, self.record.as_deref())
    }
}

/// A simulator on a fresh pseudo-terminal: the path a client opens, and a
/// thread serving it.
pub struct Running {
    /// The device path (the pseudo-terminal's slave side).
    pub path: String,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<Result<(u64, u64)>>>,
}

impl Running {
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
        let (mut master, path) = pty()?;
        let mut sim = Sim::new(protocol, baud, setup, record)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::spawn(move || {
            serve(&mut sim, &mut master, &flag)?;
            Ok((sim.bus.commands, sim.bus.rejected))
        });
        Ok(Running {
            path,
            stop,
            handle: Some(handle),
        })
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
