//! One bus of servos through a port, as `scan`, `setup` and `info` talk to
//! it: ping (broadcast where the protocol has it), read and write a
//! servo's items, change its ID and baud rate, read its health. Each
//! protocol's client is in its own module, on the core's codecs.

use anyhow::{Context as _, Result, anyhow};
use serde::Serialize;
use std::io::{Read as _, Write as _};
use std::time::{Duration, Instant};

pub mod dynamixel;
pub mod feetech;
pub mod lx16a;

/// A servo that answered.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Found {
    /// Its ID.
    pub id: u8,
    /// Its model's name ("XL430-W250"; "unknown" for a number not known
    /// here).
    pub model: String,
    /// Its model number, where the protocol has one.
    pub model_number: Option<u16>,
    /// Its firmware version, where the protocol reports one.
    pub firmware: Option<String>,
}

/// One reading of a servo's state, the manual's names and units.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Health {
    /// `(name, value)` rows in the order the manual lists them.
    pub readings: Vec<(String, String)>,
    /// Faults and alarms set, in the manual's words (empty: none).
    pub errors: Vec<String>,
    /// Whether torque is on.
    pub torque: Option<bool>,
}

/// A protocol's client for one bus.
pub trait Client {
    /// The protocol's name.
    fn protocol(&self) -> &'static str;
    /// The baud rates its servos can be set to, in the order a scan tries
    /// them (fastest first: each try is quickest there).
    fn bauds(&self) -> &'static [u32];
    /// Whether a broadcast ping finds every servo at once.
    fn broadcasts(&self) -> bool;
    /// The servos among `ids` that answer at the port's rate (a broadcast
    /// ping where the protocol has one, else each ID in turn).
    ///
    /// # Errors
    /// I/O errors of the port.
    fn find(&mut self, port: &mut Port, ids: &[u8]) -> Result<Vec<Found>>;
    /// Whether servo `id` answers, and what it is.
    ///
    /// # Errors
    /// I/O errors of the port.
    fn ping(&mut self, port: &mut Port, id: u8) -> Result<Option<Found>>;
    /// Gives servo `id` the ID `new` (torque off first, where that is
    /// needed to write it).
    ///
    /// # Errors
    /// No answer, or the servo refusing it.
    fn set_id(&mut self, port: &mut Port, id: u8, new: u8) -> Result<()>;
    /// Sets servo `id` to `baud` (it answers at the old rate, then only
    /// at the new one).
    ///
    /// # Errors
    /// A rate the servo cannot take, no answer, or the servo refusing it.
    fn set_baud(&mut self, port: &mut Port, id: u8, baud: u32) -> Result<()>;
    /// Its position, load, voltage, temperature, torque and faults.
    ///
    /// # Errors
    /// No answer.
    fn health(&mut self, port: &mut Port, id: u8) -> Result<Health>;
    /// Reboots it (clearing a fault that turned torque off), where the
    /// protocol can.
    ///
    /// # Errors
    /// No such instruction in the protocol, or no answer.
    fn reboot(&mut self, port: &mut Port, id: u8) -> Result<()>;
    /// Clears it, where the protocol can (Dynamixel Clear: the multi-turn
    /// position).
    ///
    /// # Errors
    /// No such instruction in the protocol, or no answer.
    fn clear(&mut self, port: &mut Port, id: u8) -> Result<()>;
}

/// The client of protocol `name` (`dynamixel`, `feetech`, `lx16a`).
///
/// # Errors
/// A protocol that is not a bus of servos with IDs.
pub fn client(name: &str) -> Result<Box<dyn Client>> {
    match name {
        "dynamixel" => Ok(Box::new(dynamixel::Dynamixel)),
        "feetech" => Ok(Box::new(feetech::Feetech)),
        "lx16a" => Ok(Box::new(lx16a::Lx16a)),
        other => Err(anyhow!(
            "{other} is not a bus of servos with IDs (one of {})",
            BUSES.join(", ")
        )),
    }
}

/// The protocols `scan` tries, in its order.
pub const BUSES: [&str; 3] = ["dynamixel", "feetech", "lx16a"];

/// An open port to a bus.
pub struct Port {
    port: Box<dyn serialport::SerialPort>,
    /// Its path.
    pub path: String,
    /// The rate it is at.
    pub baud: u32,
    /// How long a servo asked alone is waited for ([`ANSWER`] unless
    /// set).
    pub answer: Duration,
}

/// How long a servo is waited for after a request to it alone, unless
/// told (`--timeout`): its reply delay (at most 0.5 ms on these buses) and
/// a USB adapter's latency (16 ms on an FTDI chip at its default), with
/// room.
pub const ANSWER: Duration = Duration::from_millis(50);

impl Port {
    /// Opens `path` at `baud`.
    ///
    /// # Errors
    /// A missing port (with the list there is), or the open failing.
    pub fn open(path: &str, baud: u32) -> Result<Self> {
        let port = crate::ports::open(path, baud)?;
        Ok(Port {
            port,
            path: path.to_string(),
            baud,
            answer: ANSWER,
        })
    }

    /// Waits `answer` for a servo asked alone.
    pub fn answer_within(mut self, answer: Duration) -> Self {
        self.answer = answer;
        self
    }

    /// Sets the port's rate.
    ///
    /// # Errors
    /// If the port refuses it.
    pub fn set_baud(&mut self, baud: u32) -> Result<()> {
        self.port
            .set_baud_rate(baud)
            .with_context(|| format!("setting {} to {baud} baud", self.path))?;
        self.baud = baud;
        Ok(())
    }

    /// The time `bytes` bytes take on the line.
    pub fn bytes_time(&self, bytes: usize) -> Duration {
        Duration::from_secs_f64(bytes as f64 * 10.0 / f64::from(self.baud.max(1)))
    }

    /// Sends `request`, then feeds each byte that comes back to `take`
    /// until it says it has all it waits for, or `window` has passed since
    /// the request left.
    ///
    /// # Errors
    /// I/O errors of the port (a read timing out is not one).
    pub fn ask(
        &mut self,
        request: &[u8],
        window: Duration,
        mut take: impl FnMut(u8) -> bool,
    ) -> Result<()> {
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.port
            .write_all(request)
            .with_context(|| format!("writing to {}", self.path))?;
        self.port.flush().ok();
        let end = Instant::now() + self.bytes_time(request.len()) + window;
        let mut buf = [0u8; 256];
        loop {
            let now = Instant::now();
            if now >= end {
                return Ok(());
            }
            let _ = self
                .port
                .set_timeout((end - now).min(Duration::from_millis(20)));
            match self.port.read(&mut buf) {
                Ok(n) => {
                    for &b in buf.get(..n).unwrap_or(&[]) {
                        if take(b) {
                            return Ok(());
                        }
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(e).with_context(|| format!("reading {}", self.path)),
            }
        }
    }

    /// Sends `request` and decodes what comes back with `dec`: the
    /// replies (the frames `reply_id` gives an ID) from servo `want`, up to
    /// the first; with `many`, every reply within the window (a broadcast).
    /// The window is the port's [`Port::answer`] unless given.
    ///
    /// # Errors
    /// I/O errors of the port.
    pub fn ask_replies<D: servoease::proto::Decoder>(
        &mut self,
        request: &[u8],
        (window, many): (Option<Duration>, bool),
        mut dec: D,
        want: u8,
        reply_id: impl Fn(&D::Frame) -> Option<u8>,
    ) -> Result<Vec<D::Frame>> {
        let window = window.unwrap_or(self.answer);
        let mut got = Vec::new();
        self.ask(request, window, |b| {
            if let Some(Ok(frame)) = dec.push(b)
                && let Some(id) = reply_id(&frame)
            {
                if many || id == want {
                    got.push(frame);
                }
                return !many && id == want;
            }
            false
        })?;
        Ok(got)
    }

    /// The error for servo `id` not answering on this port.
    pub fn no_answer(&self, id: u8) -> anyhow::Error {
        anyhow!(
            "no answer from ID {id} on {} at {} baud",
            self.path,
            self.baud
        )
    }

    /// Sends `request` and waits for nothing (a command without an
    /// answer), but for it to leave.
    ///
    /// # Errors
    /// I/O errors of the port.
    pub fn send(&mut self, request: &[u8]) -> Result<()> {
        self.port
            .write_all(request)
            .with_context(|| format!("writing to {}", self.path))?;
        self.port.flush().ok();
        std::thread::sleep(self.bytes_time(request.len()) + Duration::from_millis(2));
        Ok(())
    }
}

/// The names of the bits set in `bits`, from `names` (bit 0 first; an
/// empty name is a bit the manual leaves unnamed).
pub fn bit_names(bits: u8, names: &[&str]) -> Vec<String> {
    (0..8)
        .filter(|k| bits & (1 << k) != 0)
        .map(|k| match names.get(k) {
            Some(n) if !n.is_empty() => (*n).to_string(),
            _ => format!("bit {k}"),
        })
        .collect()
}

/// The model named for `number` in `table`, or "unknown".
pub fn model_name(table: &[(u16, &str)], number: u16) -> String {
    table
        .iter()
        .find(|(n, _)| *n == number)
        .map_or_else(|| "unknown".to_string(), |(_, name)| (*name).to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_are_named_from_bit_0() {
        assert_eq!(
            bit_names(
                0b10_0101,
                &["voltage", "sensor", "temperature", "", "", "overload"]
            ),
            ["voltage", "temperature", "overload"]
        );
        assert_eq!(bit_names(0b1000, &["a"]), ["bit 3"]);
    }
}
