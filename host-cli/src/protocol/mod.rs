//! One module per controller protocol, each holding everything the tool
//! knows about that controller: its motion-file options and defaults, frame
//! encoding, torque-on preamble, off frame, read-back for `--verify`, and
//! its simulated device. [`REGISTRY`] is the one list of them: adding a
//! protocol is a core codec file, a module here, and a line there.

pub mod dynamixel;
pub mod feetech;
pub mod link;
pub mod lx16a;
pub mod maestro;
pub mod ssc32;

use crate::device::{Device, Setup};
use crate::error::{Locator, MotionError, found};
use anyhow::{Result, anyhow};
use std::fmt;
use std::ops::Range;
use std::time::{Duration, Instant};

mod replies;
pub use replies::*;

/// Every protocol: its facts, and how to configure it from a
/// `[controller]` table.
pub const REGISTRY: &[Registered] = &[
    Registered::new(&maestro::INFO, maestro::configure),
    Registered::new(&ssc32::INFO, ssc32::configure),
    Registered::new(&dynamixel::INFO, dynamixel::configure),
    Registered::new(&lx16a::INFO, lx16a::configure),
    Registered::new(&feetech::INFO, feetech::configure),
    Registered::new(&link::INFO, link::configure),
];

/// Builds a protocol from its `[controller]` options.
pub type Configure = fn(&mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError>;

/// A protocol in the registry: its facts and its constructor.
#[derive(Debug)]
pub struct Registered {
    /// What it is.
    pub info: &'static Info,
    /// How to build it.
    pub configure: Configure,
}

impl Registered {
    const fn new(info: &'static Info, configure: Configure) -> Self {
        Registered { info, configure }
    }
}

/// The protocol called `name` (or one of its aliases).
pub fn find(name: &str) -> Option<&'static Registered> {
    REGISTRY
        .iter()
        .find(|r| r.info.name == name || r.info.aliases.contains(&name))
}

/// The names of the protocols that are buses of servos with IDs
/// ([`Info::bus`]).
pub fn buses() -> Vec<&'static str> {
    REGISTRY
        .iter()
        .filter(|r| r.info.bus)
        .map(|r| r.info.name)
        .collect()
}

/// The protocol `name` configured with `options` (the keys a `[controller]`
/// table would give it), outside any motion file: for `servoease sim`.
///
/// # Errors
/// An unknown protocol, or an option it refuses (the error's key names it).
pub fn configure(
    name: &str,
    mut options: toml::Table,
) -> Result<(&'static Info, Box<dyn Protocol>), MotionError> {
    options.insert("protocol".into(), name.into());
    let text = toml::to_string(&options).unwrap_or_default();
    let loc = Locator::new(std::path::Path::new("options"), &text);
    let &Registered { info, configure } = find(name).ok_or_else(|| {
        loc.nowhere(
            "protocol",
            format!("\"{name}\" is not one of {}", names().join(", ")),
        )
    })?;
    let mut opts = Options::new(&loc, &options, 0..text.len(), "options".into(), info.name);
    let p = configure(&mut opts)?;
    opts.finish()?;
    Ok((info, p))
}

/// The protocols' names, as motion files and `--protocol` spell them.
pub fn names() -> Vec<&'static str> {
    REGISTRY.iter().map(|r| r.info.name).collect()
}

/// What a protocol is, whatever its options.
#[derive(Debug)]
pub struct Info {
    /// Lower-case name, as in motion files.
    pub name: &'static str,
    /// Other spellings accepted in motion files.
    pub aliases: &'static [&'static str],
    /// The `[controller]` keys it takes besides `protocol`, `baud`, `name`.
    pub keys: &'static [&'static str],
    /// The baud rates it runs at, from its manual.
    pub bauds: Bauds,
    /// Its default baud rate.
    pub default_baud: u32,
    /// How long the device waits before it answers a query.
    pub reply_delay: Duration,
    /// Whether requests and replies share one wire (TTL bus servos), so a
    /// reply and the next request cannot overlap.
    pub half_duplex: bool,
    /// The highest channel or ID it addresses.
    pub max_channel: u8,
    /// Whether it is a bus of servos with IDs (`servoease sim --ids`),
    /// rather than a controller with its own channels.
    pub bus: bool,
}

/// The baud rates a controller takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bauds {
    /// Any rate in this range (inclusive).
    Range(u32, u32),
    /// Exactly these rates.
    List(&'static [u32]),
}

impl Info {
    /// `Ok` if the controller runs at `baud`, else a sentence saying which
    /// rates it takes (the one check for motion files and `--baud`).
    ///
    /// # Errors
    /// That sentence.
    pub fn check_baud(&self, baud: i64) -> Result<u32, String> {
        let ok = u32::try_from(baud).ok().filter(|&b| match self.bauds {
            Bauds::Range(lo, hi) => (lo..=hi).contains(&b),
            Bauds::List(l) => l.contains(&b),
        });
        ok.ok_or_else(|| {
            let takes = match self.bauds {
                Bauds::Range(lo, hi) => format!("{lo} to {hi}"),
                Bauds::List([one]) => format!("only {one}"),
                Bauds::List(l) => {
                    let v: Vec<String> = l.iter().map(u32::to_string).collect();
                    format!("one of {}", v.join(", "))
                }
            };
            format!("{baud} is not a baud rate {} runs at: {takes}", self.name)
        })
    }
}

/// A configured controller protocol: what goes on the wire for it, and its
/// simulated device. Channels are the controller's channel numbers or servo
/// IDs, in axis order; values are in calibration units.
pub trait Protocol: Send + Sync + fmt::Debug {
    /// The facts.
    fn info(&self) -> &'static Info;

    /// Calibration units per motion-file controller unit (Maestro targets
    /// are quarter-microseconds: 4).
    fn scale(&self) -> i32 {
        1
    }

    /// `out_min`, `out_max` when the file gives none: by default the
    /// whole of [`Protocol::out_limits`].
    fn default_out(&self) -> (i32, i32) {
        self.out_limits()
    }

    /// The range `out_min`..`out_max` must stay in.
    fn out_limits(&self) -> (i32, i32);

    /// One tick's frame; `tick_ms` is the setpoint period (for protocols
    /// whose moves take a time).
    ///
    /// # Errors
    /// A value the protocol cannot carry.
    fn frame(&self, channels: &[u8], values: &[i32], tick_ms: u16, out: &mut Vec<u8>)
    -> Result<()>;

    /// Bytes to send once before the first setpoint (torque on).
    ///
    /// # Errors
    /// As [`Protocol::frame`].
    fn preamble(&self, _channels: &[u8], _out: &mut Vec<u8>) -> Result<()> {
        Ok(())
    }

    /// The frame that switches every output off; `None` if the protocol has
    /// no such command.
    fn off(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<()>>;

    /// The position query for `channels`, and a reader of its replies;
    /// `None` if positions cannot be read back.
    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>>;

    /// Whether each servo must be asked on its own (a half-duplex bus whose
    /// query is per servo: the next query would collide with a reply).
    fn one_query_per_servo(&self) -> bool {
        false
    }

    /// The simulated device: a fresh one, every servo at its factory
    /// settings. A bus holds servos at `setup.ids` only (the others stay
    /// silent); a controller has its own channels.
    fn device(&self, setup: &Setup) -> Box<dyn Device>;

    /// Whether the controller executes the motion itself, fed segments
    /// ahead of time (the link), rather than a setpoint a tick.
    fn onboard(&self) -> bool {
        false
    }

    /// The model (or the start of its name: a series) the file's servos
    /// are expected to be, for `servoease scan FILE`; `None`: any.
    fn expects_model(&self) -> Option<String> {
        None
    }

    /// The frame that limits each servo's torque to a percentage of its
    /// maximum, `(channel, percent)` (an axis's `max_torque`), sent with
    /// the preamble; `None` if the protocol has no torque limit.
    fn torque_limit(&self, _limits: &[(u8, f64)], _out: &mut Vec<u8>) -> Option<Result<()>> {
        None
    }
}

/// A `[controller]` table as a protocol reads its own keys from it: each
/// key read is marked, and [`Options::finish`] refuses the rest, naming the
/// protocol they belong to.
pub struct Options<'a> {
    loc: &'a Locator<'a>,
    table: &'a toml::Table,
    /// Where the table is in the text (its header to the next one).
    region: Range<usize>,
    /// How messages name it: `controller` or `controller[1]`.
    prefix: String,
    protocol: &'static str,
    used: Vec<String>,
}

impl<'a> Options<'a> {
    /// The options of `table`, for `protocol`.
    pub fn new(
        loc: &'a Locator<'a>,
        table: &'a toml::Table,
        region: Range<usize>,
        prefix: String,
        protocol: &'static str,
    ) -> Self {
        Options {
            loc,
            table,
            region,
            prefix,
            protocol,
            used: vec!["protocol".into(), "baud".into(), "name".into()],
        }
    }

    /// An error at `key`.
    pub fn error(&self, key: &str, message: impl Into<String>) -> MotionError {
        self.loc.at(
            self.loc.value_span(self.region.clone(), key),
            format!("{}.{key}", self.prefix),
            message,
        )
    }

    fn get(&mut self, key: &str) -> Option<&'a toml::Value> {
        self.used.push(key.into());
        self.table.get(key)
    }

    /// A `true`/`false` key.
    ///
    /// # Errors
    /// If it is there and not a boolean.
    pub fn bool(&mut self, key: &str) -> Result<Option<bool>, MotionError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Boolean(b)) => Ok(Some(*b)),
            Some(v) => Err(self.error(key, format!("expected true or false, found {}", found(v)))),
        }
    }

    /// A whole-number key.
    ///
    /// # Errors
    /// If it is there and not a whole number.
    pub fn int(&mut self, key: &str) -> Result<Option<i64>, MotionError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) => Ok(Some(*i)),
            Some(v) => Err(self.error(key, format!("expected a whole number, found {}", found(v)))),
        }
    }

    /// A text key.
    ///
    /// # Errors
    /// If it is there and not text.
    pub fn str(&mut self, key: &str) -> Result<Option<&'a str>, MotionError> {
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.as_str())),
            Some(v) => Err(self.error(key, format!("expected text in quotes, found {}", found(v)))),
        }
    }

    /// Refuses every key not read: another protocol's, or none at all.
    ///
    /// # Errors
    /// For the first such key.
    pub fn finish(self) -> Result<(), MotionError> {
        for key in self.table.keys() {
            if self.used.iter().any(|u| u == key) {
                continue;
            }
            let owner = REGISTRY
                .iter()
                .find(|r| r.info.keys.contains(&key.as_str()));
            let message = match owner {
                Some(r) => format!(
                    "only applies to protocol = \"{}\", not \"{}\"",
                    r.info.name, self.protocol
                ),
                None => {
                    let mut known = vec!["name", "protocol", "baud"];
                    known.extend(REGISTRY.iter().flat_map(|r| r.info.keys.iter().copied()));
                    format!("is not a controller key (they are {})", known.join(", "))
                }
            };
            return Err(self.error(key, message));
        }
        Ok(())
    }
}

/// Appends what `encode` writes into a buffer of `N` bytes to `out`: the
/// one way every protocol module turns a core encoder into bytes.
///
/// # Errors
/// The encoder's error.
pub fn append<const N: usize>(
    out: &mut Vec<u8>,
    encode: impl FnOnce(&mut [u8]) -> Result<usize, servoease::proto::CodecError>,
) -> Result<()> {
    let mut buf = [0u8; N];
    let n = encode(&mut buf)?;
    out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
    Ok(())
}

/// `v` as a `T`, or an error naming what it is.
///
/// # Errors
/// If it does not fit.
pub fn fit<T: TryFrom<i32>>(v: i32, what: &str) -> Result<T> {
    T::try_from(v).map_err(|_| anyhow!("{what} {v} does not fit the protocol"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_protocol_is_registered_once_under_its_own_name() {
        let names = names();
        assert_eq!(
            names,
            ["maestro", "ssc32", "dynamixel", "lx16a", "feetech", "link"]
        );
        for Registered { info, .. } in REGISTRY {
            assert_eq!(find(info.name).map(|r| r.info.name), Some(info.name));
            for a in info.aliases {
                assert_eq!(find(a).map(|r| r.info.name), Some(info.name));
            }
            // Its default baud rate is one it runs at.
            assert_eq!(
                info.check_baud(i64::from(info.default_baud)),
                Ok(info.default_baud)
            );
        }
        // No key is claimed by two protocols with different meanings.
        let mut keys: Vec<&str> = REGISTRY
            .iter()
            .flat_map(|r| r.info.keys.iter().copied())
            .collect();
        let n = keys.len();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), n);
    }

    #[test]
    fn baud_rates_are_the_manuals() {
        let info = |n: &str| find(n).map(|r| r.info).unwrap();
        assert!(info("maestro").check_baud(300).is_ok());
        assert!(info("maestro").check_baud(200_000).is_ok());
        assert!(info("maestro").check_baud(200_001).is_err());
        assert!(info("maestro").check_baud(0).is_err());
        assert_eq!(info("lx16a").check_baud(115_200), Ok(115_200));
        assert_eq!(
            info("lx16a").check_baud(57_600),
            Err("57600 is not a baud rate lx16a runs at: only 115200".into())
        );
        assert!(info("dynamixel").check_baud(4_500_000).is_ok());
        assert!(info("feetech").check_baud(1_000_000).is_ok());
        assert!(info("feetech").check_baud(-5).is_err());
    }

    #[test]
    fn a_tick_on_the_line_takes_ten_bits_a_byte_and_the_reply_delays() {
        let u = LineUse {
            sent: 44,
            received: 0,
            replies: 0,
        };
        assert!((u.seconds(57_600, Duration::ZERO) - 440.0 / 57_600.0).abs() < 1e-15);
        let u = LineUse {
            sent: 64,
            received: 90,
            replies: 6,
        };
        let want = 1540.0 / 1_000_000.0 + 6.0 * 500e-6;
        assert!((u.seconds(1_000_000, Duration::from_micros(500)) - want).abs() < 1e-15);
    }

    #[test]
    fn raw_replies_are_all_or_nothing() {
        let dec = |c: &[u8]| i32::from(c[0]) | (i32::from(c[1]) << 8);
        let mut r = Box::new(RawReplies::new(&[3, 5], 2, dec));
        assert!(!r.push(0x70) && !r.push(0x17) && !r.push(0x10));
        assert!(r.push(0x27));
        assert_eq!(r.finish().positions, [(3, 0x1770), (5, 0x2710)]);
        let mut r = Box::new(RawReplies::new(&[3, 5], 2, dec));
        for b in [1, 2, 3] {
            r.push(b);
        }
        assert_eq!(r.finish(), Answer::default());
    }
}
