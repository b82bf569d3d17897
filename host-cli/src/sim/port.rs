//! A simulator in this process behind serialport's [`SerialPort`] trait:
//! what `stream --sim` uses where there are no pseudo-terminals (Windows),
//! and what a test can hand to code that takes a `Box<dyn SerialPort>`.
//!
//! There is no thread: the line runs whenever the port is read, written or
//! asked how much it holds, up to that moment, with the same timing as on a
//! pseudo-terminal (bytes 10 bits at the baud rate, each reply after its
//! delay).

use super::{Line, SimulatedLine};
use anyhow::Result;
use serialport::{ClearBuffer, DataBits, FlowControl, Parity, SerialPort, StopBits};
use std::io::{self, Read, Write};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The simulator and its line, shared by the port and its handle.
struct Shared {
    sim: SimulatedLine,
    line: Line,
    /// Reply bytes that have arrived and not been read.
    ready: Vec<u8>,
    /// The manual clock's time, where it has one (else real time).
    manual: Option<Instant>,
}

impl Shared {
    fn run(&mut self, now: Instant) {
        let out = self.line.run(&mut self.sim, now);
        self.ready.extend_from_slice(&out);
    }

    /// Now, on its clock.
    fn now(&self) -> Instant {
        self.manual.unwrap_or_else(Instant::now)
    }
}

/// A simulator running in this process; [`InProcess::port`] is its end of
/// the line.
pub struct InProcess {
    shared: Arc<Mutex<Shared>>,
    baud: u32,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl InProcess {
    /// `sim` on a line of its baud rate, in real time.
    pub fn new(sim: SimulatedLine) -> Self {
        Self::on_clock(sim, false)
    }

    /// `sim` on a line of its baud rate; with `manual`, on a clock of its
    /// own that moves only when [`InProcess::advance`] moves it, or when a
    /// client waits: a read that finds nothing takes the clock to the next
    /// thing on the line (a reply arriving) or to its timeout, a flush to
    /// when the bytes have left. Code under test runs as it would in real
    /// time, in no time.
    pub fn on_clock(sim: SimulatedLine, manual: bool) -> Self {
        let baud = sim.baud;
        let manual = manual.then_some(sim.t0);
        let line = Line::at(&sim, manual.unwrap_or_else(Instant::now));
        InProcess {
            shared: Arc::new(Mutex::new(Shared {
                sim,
                line,
                ready: Vec::new(),
                manual,
            })),
            baud,
        }
    }

    /// Moves a manual clock on by `dt` (servos move, faults due are set);
    /// on a real one, waits `dt`.
    pub fn advance(&self, dt: Duration) {
        let mut s = lock(&self.shared);
        match s.manual {
            Some(t) => {
                s.manual = Some(t + dt);
                let now = s.now();
                s.run(now);
            }
            None => {
                drop(s);
                std::thread::sleep(dt);
            }
        }
    }

    /// The simulator's time, s from its start.
    pub fn now(&self) -> f64 {
        let s = lock(&self.shared);
        s.sim.since(s.now())
    }

    /// Runs `f` on the simulator (its servos, their tables, the record)
    /// at its time now.
    pub fn with<R>(&self, f: impl FnOnce(&mut SimulatedLine, f64) -> R) -> R {
        let mut s = lock(&self.shared);
        let now = s.now();
        s.run(now);
        let t = s.sim.since(now);
        f(&mut s.sim, t)
    }

    /// The record so far, where one is kept ([`super::Simulator::keep_record`]).
    pub fn record(&self) -> Vec<crate::device::Record> {
        self.with(|sim, _| sim.record())
    }

    /// Its faults, to change while it runs.
    pub fn faults(&self) -> super::FaultsHandle {
        super::FaultsHandle(Arc::clone(&lock(&self.shared).sim.faults))
    }

    /// The port a client reads and writes, with a read timeout of 100 ms.
    pub fn port(&self) -> Box<dyn SerialPort> {
        Box::new(SimPort {
            shared: Arc::clone(&self.shared),
            baud: self.baud,
            timeout: Duration::from_millis(100),
        })
    }

    /// Delivers what is still on the line and returns (commands decoded,
    /// frames rejected).
    ///
    /// # Errors
    /// None so far; the signature is [`super::OnPty::stop`]'s.
    pub fn stop(self) -> Result<(u64, u64)> {
        let mut s = lock(&self.shared);
        let end = s.now() + Duration::from_secs(3600);
        s.run(end);
        Ok((s.sim.bus.commands, s.sim.bus.rejected))
    }
}

/// The client's end of an in-process simulator's line.
struct SimPort {
    shared: Arc<Mutex<Shared>>,
    baud: u32,
    timeout: Duration,
}

impl Read for SimPort {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        let deadline = lock(&self.shared).now() + self.timeout;
        loop {
            let (now, next) = {
                let mut s = lock(&self.shared);
                let now = s.now();
                s.run(now);
                if !s.ready.is_empty() {
                    let n = buf.len().min(s.ready.len());
                    buf[..n].copy_from_slice(&s.ready[..n]);
                    s.ready.drain(..n);
                    return Ok(n);
                }
                let next = s.line.next_event();
                if s.manual.is_some() {
                    // Waiting moves a manual clock: to the next event, or
                    // to the timeout.
                    if now >= deadline {
                        return Err(io::Error::new(io::ErrorKind::TimedOut, "no reply"));
                    }
                    s.manual = Some(
                        next.filter(|&t| t > now)
                            .map_or(deadline, |t| t.min(deadline)),
                    );
                    continue;
                }
                (now, next)
            };
            if now >= deadline {
                return Err(io::Error::new(io::ErrorKind::TimedOut, "no reply"));
            }
            let until = next.map_or(deadline, |t| t.min(deadline));
            std::thread::sleep(
                until
                    .saturating_duration_since(now)
                    .clamp(Duration::from_micros(50), Duration::from_millis(5)),
            );
        }
    }
}

impl Write for SimPort {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut s = lock(&self.shared);
        let now = s.now();
        s.run(now);
        s.line.arrive(now, buf);
        Ok(buf.len())
    }

    /// Waits until every byte written has crossed the line (tcdrain).
    fn flush(&mut self) -> io::Result<()> {
        let mut s = lock(&self.shared);
        let until = s.line.sent_by();
        let now = s.now();
        if until > now {
            match s.manual {
                Some(_) => s.manual = Some(until),
                None => {
                    drop(s);
                    std::thread::sleep(until - now);
                    s = lock(&self.shared);
                }
            }
        }
        let now = s.now();
        s.run(now);
        Ok(())
    }
}

fn unsupported(what: &str) -> serialport::Error {
    serialport::Error::new(
        serialport::ErrorKind::Unknown,
        format!("an in-process simulator has no {what}"),
    )
}

impl SerialPort for SimPort {
    fn name(&self) -> Option<String> {
        Some("in-process simulator".into())
    }
    fn baud_rate(&self) -> serialport::Result<u32> {
        Ok(self.baud)
    }
    fn data_bits(&self) -> serialport::Result<DataBits> {
        Ok(DataBits::Eight)
    }
    fn flow_control(&self) -> serialport::Result<FlowControl> {
        Ok(FlowControl::None)
    }
    fn parity(&self) -> serialport::Result<Parity> {
        Ok(Parity::None)
    }
    fn stop_bits(&self) -> serialport::Result<StopBits> {
        Ok(StopBits::One)
    }
    fn timeout(&self) -> Duration {
        self.timeout
    }
    /// The line runs at the new rate: bus servos at another rate than
    /// this stop hearing it, as on a real bus.
    fn set_baud_rate(&mut self, baud: u32) -> serialport::Result<()> {
        let mut s = lock(&self.shared);
        let now = s.now();
        s.run(now);
        let Shared { sim, line, .. } = &mut *s;
        line.set_baud(sim, baud);
        self.baud = baud;
        Ok(())
    }
    fn set_data_bits(&mut self, _: DataBits) -> serialport::Result<()> {
        Ok(())
    }
    fn set_flow_control(&mut self, _: FlowControl) -> serialport::Result<()> {
        Ok(())
    }
    fn set_parity(&mut self, _: Parity) -> serialport::Result<()> {
        Ok(())
    }
    fn set_stop_bits(&mut self, _: StopBits) -> serialport::Result<()> {
        Ok(())
    }
    fn set_timeout(&mut self, timeout: Duration) -> serialport::Result<()> {
        self.timeout = timeout;
        Ok(())
    }
    fn write_request_to_send(&mut self, _: bool) -> serialport::Result<()> {
        Ok(())
    }
    fn write_data_terminal_ready(&mut self, _: bool) -> serialport::Result<()> {
        Ok(())
    }
    fn read_clear_to_send(&mut self) -> serialport::Result<bool> {
        Ok(true)
    }
    fn read_data_set_ready(&mut self) -> serialport::Result<bool> {
        Ok(true)
    }
    fn read_ring_indicator(&mut self) -> serialport::Result<bool> {
        Ok(false)
    }
    fn read_carrier_detect(&mut self) -> serialport::Result<bool> {
        Ok(true)
    }
    fn bytes_to_read(&self) -> serialport::Result<u32> {
        let mut s = lock(&self.shared);
        let now = s.now();
        s.run(now);
        Ok(s.ready.len() as u32)
    }
    fn bytes_to_write(&self) -> serialport::Result<u32> {
        Ok(lock(&self.shared).line.in_flight() as u32)
    }
    fn clear(&self, which: ClearBuffer) -> serialport::Result<()> {
        let mut s = lock(&self.shared);
        let now = s.now();
        s.run(now);
        if matches!(which, ClearBuffer::Input | ClearBuffer::All) {
            s.ready.clear();
        }
        Ok(())
    }
    fn try_clone(&self) -> serialport::Result<Box<dyn SerialPort>> {
        Err(unsupported("second handle"))
    }
    fn set_break(&self) -> serialport::Result<()> {
        Err(unsupported("break condition"))
    }
    fn clear_break(&self) -> serialport::Result<()> {
        Err(unsupported("break condition"))
    }
}
