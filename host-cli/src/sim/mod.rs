//! Simulated controllers on pseudo-terminals: each protocol's device (in
//! its protocol module) behind a serial line at the rate the client sets,
//! served across any number of opens until stopped. [`Simulator`] starts
//! one for your own tests.

use crate::device::{Bus, Device, Reply, Setup};
use crate::protocol::Protocol;
use anyhow::Result;
use faults::{Fate, Faults};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Locks `m`, a poisoned lock's data being good still (a panic elsewhere
/// leaves the faults as they were).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

pub mod faults;
mod port;
#[cfg(unix)]
mod pty;

pub use port::InProcess;
#[cfg(unix)]
pub use pty::{OnPty, pty, serve};

/// One simulated controller and the line it is on.
pub struct SimulatedLine {
    device: Box<dyn Device>,
    /// Its servos and the record of what it decoded.
    pub bus: Bus,
    baud: u32,
    reply_delay: Duration,
    half_duplex: bool,
    t0: Instant,
    /// What it does wrong on purpose; shared with whoever changes it
    /// while it runs.
    pub faults: Arc<Mutex<Faults>>,
    rng: faults::Rng,
    /// Say each fault as it is set (the CLI's simulator).
    pub tell_faults: bool,
}

impl SimulatedLine {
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
        Self::with_faults(protocol, baud, setup, record, &Faults::default(), 0x5EED)
    }

    /// As [`SimulatedLine::new`], injecting `faults` (its random ones
    /// drawn from `seed`: a run repeats).
    ///
    /// # Errors
    /// If the record file cannot be created.
    pub fn with_faults(
        protocol: &dyn Protocol,
        baud: u32,
        setup: &Setup,
        record: Option<&Path>,
        setup_faults: &Faults,
        seed: u64,
    ) -> Result<Self> {
        let info = protocol.info();
        let mut bus = Bus::new(record)?;
        bus.instant = setup.instant;
        let mut device = protocol.device(setup);
        device.line(baud);
        Ok(SimulatedLine {
            device,
            bus,
            baud,
            reply_delay: info.reply_delay,
            half_duplex: info.half_duplex,
            t0: Instant::now(),
            faults: Arc::new(Mutex::new(setup_faults.clone())),
            rng: faults::Rng::new(seed),
            tell_faults: false,
        })
    }

    /// The record in memory so far (empty unless one is kept:
    /// [`Simulator::keep_record`]).
    pub fn record(&self) -> Vec<crate::device::Record> {
        self.bus
            .memory
            .as_ref()
            .map_or_else(Vec::new, |m| lock(m).clone())
    }

    /// Reads servo `id`'s control table at `t` (as a Read would).
    ///
    /// # Errors
    /// No such servo or items, or a device without a table.
    pub fn read_item(&mut self, t: f64, id: u8, addr: u16, len: u16) -> Result<Vec<u8>> {
        self.device
            .read_item(t, id, addr, len)
            .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// Writes servo `id`'s control table at `t` (as a Write would).
    ///
    /// # Errors
    /// No such servo, the write refused, or a device without a table.
    pub fn write_item(&mut self, t: f64, id: u8, addr: u16, data: &[u8]) -> Result<()> {
        self.device
            .write_item(t, id, addr, data)
            .map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// Where servo `id` is at `t`, in its units.
    pub fn position(&self, t: f64, id: u8) -> Option<f64> {
        self.device.position(t, id)
    }

    /// Sets the servo faults due by `t`.
    fn set_due_faults(&mut self, t: f64) {
        let due = lock(&self.faults).due(t);
        for (id, fault) in due {
            let r = self.device.fault(t, id, fault);
            match &r {
                Ok(()) => self.bus.note(t, "fault", id, fault),
                Err(why) => self.bus.note(t, "fault_refused", id, why),
            }
            if self.tell_faults {
                match r {
                    Ok(()) => eprintln!("servoease sim: at {t:.3} s: fault {id}={fault} set"),
                    Err(why) => eprintln!("servoease sim: fault {id}={fault}: {why}"),
                }
            }
        }
    }

    /// What happens to `reply` at `t`: `None` if it is not sent, else
    /// the extra delay (the reply changed if corrupted).
    fn fate(&mut self, t: f64, reply: &mut [u8]) -> Option<Duration> {
        let id = self.device.reply_id(reply);
        let fate = lock(&self.faults).fate(t, id, reply.len(), &mut self.rng);
        let who = id.map_or(String::new(), |i| i.to_string());
        match fate {
            Fate::Sent(late) => Some(late),
            Fate::Corrupted(k) => {
                let bit = (self.rng.bits() % 8) as u8;
                if let Some(b) = reply.get_mut(k) {
                    *b ^= 1 << bit;
                }
                self.bus.note(t, "reply_corrupted", who, k);
                Some(Duration::ZERO)
            }
            Fate::Dropped(why) => {
                self.bus.note(t, &format!("reply_{why}"), who, "");
                None
            }
        }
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
    /// A line free from `now`.
    fn at(sim: &SimulatedLine, now: Instant) -> Self {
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

    /// The client set its port to `baud`: bytes from now on take their
    /// time at it, and the device hears the line at it.
    fn set_baud(&mut self, sim: &mut SimulatedLine, baud: u32) {
        if baud != sim.baud {
            sim.baud = baud;
            self.byte = Duration::from_secs_f64(10.0 / f64::from(baud.max(1)));
            sim.device.line(baud);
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

    /// When the last byte written toward the device has crossed the line.
    fn sent_by(&self) -> Instant {
        self.rx_free
    }

    /// Bytes written that have not reached the device yet.
    fn in_flight(&self) -> usize {
        self.inbox.len()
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
    fn run(&mut self, sim: &mut SimulatedLine, now: Instant) -> Vec<u8> {
        let mut reply = Reply::default();
        while let Some(&(due, b)) = self.inbox.front() {
            if due > now {
                break;
            }
            self.inbox.pop_front();
            let t = sim.since(due);
            sim.set_due_faults(t);
            sim.receive_at(t, b, &mut reply);
            // Each reply starts its delay after the one before it ends.
            let mut from = due;
            for (delay, mut bytes) in reply.take() {
                let Some(late) = sim.fate(t, &mut bytes) else {
                    continue;
                };
                let delay = delay.unwrap_or(self.delay) + late;
                let start = (from + delay).max(self.tx_free);
                let end = start + self.byte * bytes.len() as u32;
                self.tx_free = end;
                from = end;
                if self.half_duplex {
                    self.rx_free = self.rx_free.max(end);
                }
                self.outbox.push_back((end, bytes));
            }
        }
        sim.set_due_faults(sim.since(now));
        let mut out = Vec::new();
        while self.outbox.front().is_some_and(|x| x.0 <= now) {
            if let Some((_, r)) = self.outbox.pop_front() {
                out.extend_from_slice(&r);
            }
        }
        out
    }
}

/// A running simulator's faults, changed while it runs: each change holds
/// from the next byte the simulator handles.
///
/// ```
/// # fn main() -> anyhow::Result<()> {
/// use servoease_cli::device::Fault;
/// use servoease_cli::sim::Simulator;
///
/// let sim = Simulator::new("feetech").ids(&[1, 2]).in_process()?;
/// // From now: servo 2 overloaded (torque off), half the replies lost.
/// sim.faults().change(|f| {
///     f.servo.push((2, Fault::Overload, 0.0));
///     f.drop_replies.p = 0.5;
/// });
/// // Or as `servoease sim` reads them on its standard input.
/// sim.faults().set("reply-delay 1=20")?;
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone)]
pub struct FaultsHandle(Arc<Mutex<Faults>>);

impl FaultsHandle {
    /// The faults of `sim`.
    pub fn of(sim: &SimulatedLine) -> Self {
        FaultsHandle(Arc::clone(&sim.faults))
    }

    /// Changes the faults.
    pub fn change(&self, f: impl FnOnce(&mut Faults)) {
        f(&mut lock(&self.0));
    }

    /// Takes one option as `servoease sim` does (`fault 3=overload@2`,
    /// `drop-replies 0.1`, `clear`, …).
    ///
    /// # Errors
    /// An option it cannot take, saying why.
    pub fn set(&self, line: &str) -> Result<()> {
        lock(&self.0).line(line).map_err(|e| anyhow::anyhow!("{e}"))
    }

    /// The faults as they are now (servo faults already set are gone
    /// from the list).
    pub fn get(&self) -> Faults {
        lock(&self.0).clone()
    }
}

/// A simulator `stream --sim` talks to: on a pseudo-terminal where there
/// are (Unix), opened by path like a real port; in this process elsewhere,
/// or where `SERVOEASE_SIM=in-process` says so.
pub enum Started {
    /// On a pseudo-terminal, served by a thread.
    #[cfg(unix)]
    Pty(OnPty),
    /// In this process.
    InProcess(InProcess),
}

impl Started {
    /// Starts `protocol`'s device holding what `setup` says on a line of
    /// `baud`.
    ///
    /// # Errors
    /// No pseudo-terminal, or a record file that cannot be created.
    pub fn start(
        protocol: &dyn Protocol,
        baud: u32,
        setup: &Setup,
        record: Option<&Path>,
    ) -> Result<Self> {
        let in_process = std::env::var("SERVOEASE_SIM").is_ok_and(|v| v == "in-process");
        #[cfg(unix)]
        if !in_process {
            return OnPty::start(protocol, baud, setup, record).map(Started::Pty);
        }
        let _ = in_process;
        let sim = SimulatedLine::new(protocol, baud, setup, record)?;
        Ok(Started::InProcess(InProcess::new(sim)))
    }

    /// Where it is, for messages: the device path, or "in-process".
    pub fn label(&self) -> String {
        match self {
            #[cfg(unix)]
            Started::Pty(r) => r.path.clone(),
            Started::InProcess(_) => "in-process".into(),
        }
    }

    /// Where it is, for a sentence: "at /dev/pts/3", "in this process".
    pub fn place(&self) -> String {
        match self {
            #[cfg(unix)]
            Started::Pty(r) => format!("at {}", r.path),
            Started::InProcess(_) => "in this process".into(),
        }
    }

    /// Its port, opened at `baud` (by path through serialport on a
    /// pseudo-terminal).
    ///
    /// # Errors
    /// If the pseudo-terminal cannot be opened.
    pub fn open(&self, baud: u32) -> Result<Box<dyn serialport::SerialPort>> {
        match self {
            #[cfg(unix)]
            Started::Pty(r) => crate::ports::open(&r.path, baud),
            Started::InProcess(p) => {
                let mut port = p.port();
                port.set_baud_rate(baud)?;
                Ok(port)
            }
        }
    }

    /// Stops it; returns (commands decoded, frames rejected).
    ///
    /// # Errors
    /// If the simulator failed.
    pub fn stop(self) -> Result<(u64, u64)> {
        match self {
            #[cfg(unix)]
            Started::Pty(r) => r.stop(),
            Started::InProcess(p) => p.stop(),
        }
    }
}

/// A simulated controller for your own tests: configure it, [`start`] it
/// on a fresh pseudo-terminal, and open its [`OnPty::path`] with your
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
    faults: Faults,
    seed: u64,
    keep: bool,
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
            faults: Faults::default(),
            seed: 0x5EED,
            keep: false,
        }
    }

    /// Where servo `id` stands at start, in its position units (default:
    /// the model's middle, e.g. 2048).
    pub fn start_at(mut self, id: u8, position: f64) -> Self {
        self.setup.start.insert(id, position);
        self
    }

    /// Sets `fault` on servo `id` at `at` seconds (its product's report
    /// and behaviour: see [`Fault`](crate::device::Fault)).
    pub fn fault(mut self, id: u8, fault: crate::device::Fault, at: f64) -> Self {
        self.faults.servo.push((id, fault, at));
        self
    }

    /// Drops each reply with probability `p` from `from` seconds.
    pub fn drop_replies(mut self, p: f64, from: f64) -> Self {
        self.faults.drop_replies = faults::Chance { p, from };
        self
    }

    /// Flips one bit of each reply with probability `p` from `from`
    /// seconds.
    pub fn corrupt_replies(mut self, p: f64, from: f64) -> Self {
        self.faults.corrupt_replies = faults::Chance { p, from };
        self
    }

    /// Servo `id`'s replies come `delay` late from `from` seconds.
    pub fn reply_delay(mut self, id: u8, delay: Duration, from: f64) -> Self {
        self.faults.reply_delay.insert(id, (delay, from));
        self
    }

    /// Servo `id` answers nothing from `from` seconds.
    pub fn silent(mut self, id: u8, from: f64) -> Self {
        self.faults.silent.insert(id, from);
        self
    }

    /// The seed of the random faults (a run repeats with the same one).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Keeps the record in memory too, typed ([`OnPty::record`],
    /// [`InProcess::record`]).
    pub fn keep_record(mut self) -> Self {
        self.keep = true;
        self
    }

    /// Runs it in this process on a manual clock: time moves only by
    /// [`InProcess::advance`] and while a client waits (see
    /// [`InProcess::on_clock`]), so a 13 s move is checked in no time.
    ///
    /// ```
    /// # fn main() -> anyhow::Result<()> {
    /// use servoease::proto::dynamixel::{self, Packet};
    /// use servoease_cli::sim::Simulator;
    /// use std::time::Duration;
    ///
    /// let sim = Simulator::new("dynamixel").manual_clock()?;
    /// let mut port = sim.port();
    /// let mut send = |p: &Packet| -> anyhow::Result<()> {
    ///     let mut buf = [0u8; 64];
    ///     let n = dynamixel::encode(p, &mut buf)?;
    ///     port.write_all(&buf[..n])?;
    ///     Ok(port.flush()?)
    /// };
    /// // Torque on; Profile Velocity 10 (2.29 rpm); Goal Position 3072.
    /// send(&Packet::write(1, 64, &[1])?)?;
    /// send(&Packet::write(1, 112, &10u32.to_le_bytes())?)?;
    /// send(&Packet::write(1, 116, &3072u32.to_le_bytes())?)?;
    /// // 1024 steps (90°) at 2.29 rpm: 6.55 s. Halfway, then past it.
    /// sim.advance(Duration::from_secs_f64(3.0));
    /// let mid = sim.with(|s, t| s.position(t, 1)).unwrap_or(0.0);
    /// sim.advance(Duration::from_secs(4));
    /// let end = sim.with(|s, t| s.position(t, 1)).unwrap_or(0.0);
    /// assert!((mid - (2048.0 + 3.0 / 6.55 * 1024.0)).abs() < 40.0, "{mid}");
    /// assert_eq!(end, 3072.0);
    /// assert!(sim.now() < 7.1); // the clock's own time, not the wall's
    /// # Ok(())
    /// # }
    /// ```
    ///
    /// # Errors
    /// As [`Simulator::in_process`].
    pub fn manual_clock(mut self) -> Result<InProcess> {
        let (protocol, baud) = self.check()?;
        Ok(InProcess::on_clock(
            self.line(protocol.as_ref(), baud)?,
            true,
        ))
    }

    fn line(&self, protocol: &dyn Protocol, baud: u32) -> Result<SimulatedLine> {
        let mut sim = SimulatedLine::with_faults(
            protocol,
            baud,
            &self.setup,
            self.record.as_deref(),
            &self.faults,
            self.seed,
        )?;
        if self.keep {
            sim.bus.memory = Some(crate::device::Memory::default());
        }
        Ok(sim)
    }

    /// A `[controller]` option, as a motion file gives it: `series`
    /// (feetech), `crc`, `variant`, `device` (maestro).
    pub fn option(mut self, key: &str, value: impl Into<toml::Value>) -> Self {
        self.options.insert(key.to_string(), value.into());
        self
    }

    /// The servos' baud rate (default: the product's factory rate). A
    /// bus servo answers only a client whose port is at its rate.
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

    /// Starts it on a fresh pseudo-terminal (Unix).
    ///
    /// # Errors
    /// An unknown protocol, an option or baud rate it does not take, an ID
    /// past its highest, or no pseudo-terminal.
    #[cfg(unix)]
    pub fn start(mut self) -> Result<OnPty> {
        let (protocol, baud) = self.check()?;
        OnPty::serving(self.line(protocol.as_ref(), baud)?)
    }

    /// Runs it in this process, on any platform: [`InProcess::port`] is a
    /// `Box<dyn SerialPort>` for code that takes one.
    ///
    /// # Errors
    /// As [`Simulator::start`], or a record file that cannot be created.
    pub fn in_process(mut self) -> Result<InProcess> {
        let (protocol, baud) = self.check()?;
        Ok(InProcess::new(self.line(protocol.as_ref(), baud)?))
    }

    /// The protocol configured, and the baud rate, if all is in order.
    fn check(&mut self) -> Result<(Box<dyn Protocol>, u32)> {
        let (info, protocol) = crate::protocol::configure(&self.protocol, self.options.clone())
            .map_err(|e| anyhow::anyhow!("{}: {}", e.key, e.message))?;
        let baud = match self.baud {
            None => info.default_baud,
            Some(b) => info
                .check_baud(i64::from(b))
                .map_err(|why| anyhow::anyhow!("baud: {why}"))?,
        };
        self.setup.baud = self.baud.map(|_| baud);
        if let Some(id) = self.setup.ids.iter().find(|&&id| id > info.max_channel) {
            anyhow::bail!(
                "ids: {id} is not a {} ID (0 to {})",
                info.name,
                info.max_channel
            );
        }
        Ok((protocol, baud))
    }
}
