//! What every simulated device shares: servos that move as real ones do,
//! and the record of every command decoded. Each protocol's own device
//! (its decoder, control table and answers) is in its protocol module.

use anyhow::{Context, Result};
use servoease::{Limits, Profile, TimeOptimal};
use std::collections::BTreeMap;
use std::ops::{Deref, DerefMut};
use std::path::Path;
use std::time::Duration;

pub mod table;

/// A simulated controller or bus of servos: fed the bytes that reach it,
/// it moves its servos on `bus` and appends any answer to `reply`.
pub trait Device: Send {
    /// One byte that finished arriving at `t` (seconds since the simulator
    /// started).
    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply);

    /// The line now runs at `baud` (the client set its port to it): a bus
    /// servo whose Baud Rate item holds another rate hears noise and
    /// answers nothing, as on a real bus.
    fn line(&mut self, _baud: u32) {}

    /// Sets `fault` on servo `id` at `t`: reported as the product reports
    /// it, the servo then behaving as its manual says.
    ///
    /// # Errors
    /// No servo `id` on the bus, or a controller without servo faults.
    fn fault(&mut self, _t: f64, _id: u8, _fault: Fault) -> Result<(), String> {
        Err("this controller has no servo faults to simulate".into())
    }

    /// Reads `len` bytes of servo `id`'s control table at `addr`, as a
    /// Read instruction would (present values brought up to `t`).
    ///
    /// # Errors
    /// No servo `id`, an address it lacks, or a device without a table.
    fn read_item(&mut self, _t: f64, _id: u8, _addr: u16, _len: u16) -> Result<Vec<u8>, String> {
        Err("this device has no control table".into())
    }

    /// Writes `data` at `addr` of servo `id`'s control table, as a Write
    /// instruction would (checked the same way, acted on the same way).
    ///
    /// # Errors
    /// No servo `id`, or the write refused (saying why).
    fn write_item(&mut self, _t: f64, _id: u8, _addr: u16, _data: &[u8]) -> Result<(), String> {
        Err("this device has no control table".into())
    }

    /// Where servo (or channel) `id` is at `t`, in its units.
    fn position(&self, _t: f64, _id: u8) -> Option<f64> {
        None
    }

    /// The ID a reply comes from (`None`: a controller's, or not told).
    fn reply_id(&self, _reply: &[u8]) -> Option<u8> {
        None
    }
}

/// A fault of a servo the simulator can set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Overload (stall): the manuals' protection turns torque off.
    Overload,
    /// Input voltage out of its range: the reading is half the nominal.
    Voltage,
    /// Overheating: the reading is 90 °C, past every model's limit.
    Overheat,
}

impl Fault {
    /// Its bit in Dynamixel's Hardware Error Status and in Feetech's
    /// Status, the same in both manuals: 0 input voltage, 2 overheating,
    /// 5 overload.
    pub fn status_bit(self) -> u8 {
        match self {
            Fault::Voltage => 0x01,
            Fault::Overheat => 0x04,
            Fault::Overload => 0x20,
        }
    }
}

impl std::str::FromStr for Fault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "overload" => Ok(Fault::Overload),
            "voltage" => Ok(Fault::Voltage),
            "overheat" => Ok(Fault::Overheat),
            other => Err(format!(
                "\"{other}\" is not a fault (overload, voltage, overheat)"
            )),
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Fault::Overload => "overload",
            Fault::Voltage => "voltage",
            Fault::Overheat => "overheat",
        })
    }
}

/// The temperature an overheat fault reads, °C.
pub const OVERHEAT_C: f64 = 90.0;

/// Moves the servo at `id` in `servos` to `new` (a write of its ID),
/// unless another is there.
pub fn rekey<S>(servos: &mut BTreeMap<u8, S>, id: u8, new: u8) {
    if new != id
        && !servos.contains_key(&new)
        && let Some(s) = servos.remove(&id)
    {
        servos.insert(new, s);
    }
}

/// What a simulated device holds, beyond its protocol's options.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// The IDs on a bus of servos (a controller has its own channels; a
    /// Maestro takes a channel past 11 to mean a Mini Maestro 24).
    pub ids: Vec<u8>,
    /// Servos reach each goal at once, as if they had no mass: for tests
    /// of what is sent rather than of motion.
    pub instant: bool,
    /// The rate bus servos' Baud Rate items hold at start (`None`: the
    /// product's factory rate). A servo answers only a line at its rate.
    pub baud: Option<u32>,
    /// Where servos stand at start, by ID, in the device's position units
    /// (the others: where the product's model starts, e.g. 2048).
    pub start: BTreeMap<u8, f64>,
}

impl Default for Setup {
    /// One servo at ID 1, as servos come from the factory, moving as the
    /// model does.
    fn default() -> Self {
        Setup {
            ids: vec![1],
            instant: false,
            baud: None,
            start: BTreeMap::new(),
        }
    }
}

/// What a device answers to one request: bytes, in one or more replies
/// (one per servo of a bus, say), each starting its own delay after the
/// one before ends (the first: after the request), or after the
/// protocol's reply delay where none is given.
#[derive(Debug, Default)]
pub struct Reply {
    bytes: Vec<u8>,
    /// Where each reply with a delay of its own starts in `bytes`.
    starts: Vec<(usize, Duration)>,
}

impl Reply {
    /// A reply starts here, `delay` after the one before ends.
    pub fn after(&mut self, delay: Duration) {
        self.starts.push((self.bytes.len(), delay));
    }

    /// Takes the replies: each with its delay (`None`: the protocol's).
    pub fn take(&mut self) -> Vec<(Option<Duration>, Vec<u8>)> {
        let bytes = std::mem::take(&mut self.bytes);
        let starts = std::mem::take(&mut self.starts);
        let mut out = Vec::new();
        let first = starts.first().map_or(bytes.len(), |s| s.0);
        if first > 0 {
            out.push((None, bytes.get(..first).unwrap_or(&[]).to_vec()));
        }
        for (k, &(at, delay)) in starts.iter().enumerate() {
            let end = starts.get(k + 1).map_or(bytes.len(), |s| s.0);
            if end > at {
                out.push((Some(delay), bytes.get(at..end).unwrap_or(&[]).to_vec()));
            }
        }
        out
    }
}

impl Deref for Reply {
    type Target = Vec<u8>;
    fn deref(&self) -> &Vec<u8> {
        &self.bytes
    }
}

impl DerefMut for Reply {
    fn deref_mut(&mut self) -> &mut Vec<u8> {
        &mut self.bytes
    }
}

/// How a simulated servo gets to its target.
#[derive(Debug, Clone)]
pub enum Track {
    /// Standing at a position.
    At(f64),
    /// Linearly from `from` to `to` over `dur` seconds from `t0`.
    Linear {
        /// Start.
        from: f64,
        /// End.
        to: f64,
        /// When it started.
        t0: f64,
        /// How long it takes.
        dur: f64,
    },
    /// A time-optimal move under speed and acceleration limits.
    Planned {
        /// When it started.
        t0: f64,
        /// The move.
        mv: TimeOptimal<f64>,
    },
}

impl Track {
    /// Position and velocity at `t`.
    pub fn sample(&self, t: f64) -> (f64, f64) {
        match self {
            Track::At(p) => (*p, 0.0),
            Track::Linear { from, to, t0, dur } => {
                let u = if *dur > 0.0 {
                    ((t - t0) / dur).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let v = if u < 1.0 && *dur > 0.0 {
                    (to - from) / dur
                } else {
                    0.0
                };
                (from + (to - from) * u, v)
            }
            Track::Planned { t0, mv } => {
                let s = mv.eval(t - t0);
                (s.pos, s.vel)
            }
        }
    }

    /// Acceleration at `t`.
    pub fn acc(&self, t: f64) -> f64 {
        match self {
            Track::Planned { t0, mv } if t < t0 + mv.duration() => mv.eval(t - t0).acc,
            _ => 0.0,
        }
    }

    /// Seconds of motion from its start to `t`.
    fn moved(&self, t: f64) -> f64 {
        match self {
            Track::At(_) => 0.0,
            Track::Linear { t0, dur, .. } => (t - t0).clamp(0.0, *dur),
            Track::Planned { t0, mv } => (t - t0).clamp(0.0, mv.duration()),
        }
    }

    /// Whether it is still moving at `t`.
    pub fn moving(&self, t: f64) -> bool {
        match self {
            Track::At(_) => false,
            Track::Linear { t0, dur, .. } => t < t0 + dur,
            Track::Planned { t0, mv } => t < t0 + mv.duration(),
        }
    }
}

/// One simulated servo.
#[derive(Debug, Clone)]
pub struct Servo {
    /// How it moves.
    pub track: Track,
    /// Whether it has been given a position yet.
    pub known: bool,
    /// Speed limit, units/s (0: none).
    pub speed: f64,
    /// Acceleration limit, units/s² (0: none).
    pub accel: f64,
    /// Torque on.
    pub torque: bool,
    /// Seconds spent moving before the current track (it warms the motor).
    busy: f64,
    /// Reaches each target at once ([`Setup::instant`]).
    pub instant: bool,
    /// A voltage fault's reading, volts.
    pub fault_volts: Option<f64>,
    /// An overheat fault's reading, °C.
    pub fault_temp: Option<f64>,
}

/// How a model of servo behaves physically: the figures its datasheet
/// gives, in its own position units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// No-load speed at nominal voltage, units/s.
    pub speed: f64,
    /// The fastest it accelerates with no profile set, units/s².
    pub accel: f64,
    /// Nominal supply, volts.
    pub volts: f64,
    /// Temperature at rest, °C.
    pub ambient: f64,
}

impl Physics {
    /// Supply voltage at `t`: it sags by 2 % while the motor drives.
    pub fn volts(&self, s: &Servo, t: f64) -> f64 {
        if let Some(v) = s.fault_volts {
            v
        } else if s.torque && s.track.moving(t) {
            self.volts * 0.98
        } else {
            self.volts
        }
    }

    /// Temperature at `t`: ambient, rising toward ambient + 20 °C with a
    /// ten-minute time constant of motion.
    pub fn temperature(&self, s: &Servo, t: f64) -> f64 {
        if let Some(c) = s.fault_temp {
            return c;
        }
        let busy = s.busy + s.track.moved(t);
        self.ambient + 20.0 * (1.0 - (-busy / 600.0).exp())
    }

    /// Load at `t` as a signed fraction of stall torque: a holding load
    /// of 2 % with torque on, plus what accelerating the horn takes (half
    /// of stall at the fastest acceleration), in the direction of travel.
    pub fn load(&self, s: &Servo, t: f64) -> f64 {
        if !s.torque {
            return 0.0;
        }
        let (_, v) = s.track.sample(t);
        let a = s.track.acc(t);
        let hold = if v < 0.0 { -0.02 } else { 0.02 };
        (hold + 0.5 * a / self.accel.max(1.0)).clamp(-1.0, 1.0)
    }
}

impl Servo {
    /// Standing at `p`.
    pub fn new(p: f64) -> Self {
        Servo {
            track: Track::At(p),
            known: false,
            speed: 0.0,
            accel: 0.0,
            torque: false,
            busy: 0.0,
            instant: false,
            fault_volts: None,
            fault_temp: None,
        }
    }

    /// Velocity at `t`.
    pub fn vel(&self, t: f64) -> f64 {
        self.track.sample(t).1
    }

    /// Takes `fault`'s readings (voltage, temperature); `physics` is its
    /// model's.
    pub fn set_fault(&mut self, fault: Fault, physics: &Physics) {
        match fault {
            Fault::Voltage => self.fault_volts = Some(physics.volts * 0.5),
            Fault::Overheat => self.fault_temp = Some(OVERHEAT_C),
            Fault::Overload => {}
        }
    }

    /// Clears the faults' readings (a reboot).
    pub fn clear_faults(&mut self) {
        self.fault_volts = None;
        self.fault_temp = None;
    }

    /// Torque off at `t`: it stands where it is.
    pub fn torque_off(&mut self, t: f64) {
        self.torque = false;
        self.halt(t);
    }

    /// Stands where it is at `t` (a stop, or torque off).
    pub fn halt(&mut self, t: f64) {
        let p = self.pos(t);
        self.set_track(t, Track::At(p));
    }

    fn set_track(&mut self, t: f64, track: Track) {
        self.busy += self.track.moved(t);
        self.track = track;
    }

    /// Position at `t`.
    pub fn pos(&self, t: f64) -> f64 {
        self.track.sample(t).0
    }

    /// Toward `target` under speed/accel limits (units/s, units/s²; 0 =
    /// unlimited), from where and how fast it is now.
    pub fn retarget(&mut self, t: f64, target: f64) {
        let (p, v) = self.track.sample(t);
        self.known = true;
        if self.instant || (self.speed <= 0.0 && self.accel <= 0.0) {
            self.set_track(t, Track::At(target));
            return;
        }
        let vmax = if self.speed > 0.0 { self.speed } else { 1e12 };
        let amax = if self.accel > 0.0 { self.accel } else { 1e12 };
        let track =
            match Limits::new(vmax, amax).and_then(|l| TimeOptimal::retarget(p, v, target, l)) {
                Ok(mv) => Track::Planned { t0: t, mv },
                Err(_) => Track::At(target),
            };
        self.set_track(t, track);
    }

    /// Linearly to `target` over `dur` seconds (at once the first time).
    pub fn linear(&mut self, t: f64, target: f64, dur: f64) {
        let (p, _) = self.track.sample(t);
        let track = if self.known && dur > 0.0 && !self.instant {
            Track::Linear {
                from: p,
                to: target,
                t0: t,
                dur,
            }
        } else {
            Track::At(target)
        };
        self.set_track(t, track);
        self.known = true;
    }
}

/// One row of a simulator's record, as the CSV file has it: a command
/// decoded (named as its item or command, snake case), a frame rejected,
/// a fault set, a reply dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// When, s on the simulator's clock.
    pub t: f64,
    /// What (`goal_position`, `ping`, `rejected`, `fault`, `reply_dropped`, …).
    pub command: String,
    /// The servo or channel, where there is one.
    pub id: Option<u8>,
    /// The value written or read, where there is one.
    pub value: String,
    /// More: a read's length, a refusal's error, a fault's name.
    pub arg: String,
}

impl Record {
    /// The value as a whole number, if it is one.
    pub fn number(&self) -> Option<i64> {
        self.value.parse().ok()
    }
}

/// A record kept in memory, shared with whoever reads it while the
/// simulator runs.
pub type Memory = std::sync::Arc<std::sync::Mutex<Vec<Record>>>;

/// The servos of a simulated device and the record of what it decoded.
pub struct Bus {
    /// The record in memory, where one is kept.
    pub memory: Option<Memory>,
    /// Servos by channel or ID, created when first addressed.
    pub servos: BTreeMap<u8, Servo>,
    record: Option<csv::Writer<std::fs::File>>,
    /// Commands decoded so far.
    pub commands: u64,
    /// Frames rejected as malformed or for a bad checksum.
    pub rejected: u64,
    /// Say each rejected frame on stderr (the first few), as it happens.
    pub tell_rejections: bool,
    /// Servos made by [`Bus::servo`] reach each target at once.
    pub instant: bool,
}

/// How many rejected frames [`Bus::tell_rejections`] names one by one.
pub const REJECTIONS_TOLD: u64 = 20;

impl Bus {
    /// No servos yet; `record` writes every decoded command to a CSV file
    /// (`t, command, id, value, arg`).
    ///
    /// # Errors
    /// If the record file cannot be created.
    pub fn new(record: Option<&Path>) -> Result<Self> {
        let record = match record {
            Some(p) => {
                let mut w = csv::Writer::from_path(p)
                    .with_context(|| format!("creating {}", p.display()))?;
                w.write_record(["t", "command", "id", "value", "arg"])?;
                w.flush()?;
                Some(w)
            }
            None => None,
        };
        Ok(Bus {
            memory: None,
            servos: BTreeMap::new(),
            record,
            commands: 0,
            rejected: 0,
            tell_rejections: false,
            instant: false,
        })
    }

    /// Records one decoded command.
    pub fn rec(
        &mut self,
        t: f64,
        cmd: &str,
        id: impl ToString,
        value: impl ToString,
        arg: impl ToString,
    ) {
        self.commands += 1;
        self.row(t, cmd, id, value, arg);
    }

    /// A row of the record (a command, or a frame rejected): in the CSV
    /// file and in memory, where each is kept.
    fn row(
        &mut self,
        t: f64,
        cmd: &str,
        id: impl ToString,
        value: impl ToString,
        arg: impl ToString,
    ) {
        let (id, value, arg) = (id.to_string(), value.to_string(), arg.to_string());
        if let Some(w) = self.record.as_mut() {
            let _ = w.write_record([
                format!("{t:.6}"),
                cmd.to_string(),
                id.clone(),
                value.clone(),
                arg.clone(),
            ]);
            let _ = w.flush();
        }
        if let Some(m) = &self.memory {
            m.lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(Record {
                    t,
                    command: cmd.to_string(),
                    id: id.parse().ok(),
                    value,
                    arg,
                });
        }
    }

    /// Notes something in the record that is not a command decoded (a
    /// fault injected, a reply dropped).
    pub fn note(&mut self, t: f64, what: &str, id: impl ToString, arg: impl ToString) {
        self.row(t, what, id, "", arg);
    }

    /// Records (and with [`Bus::tell_rejections`] says) a rejected frame.
    pub fn reject(&mut self, t: f64, e: servoease::proto::CodecError) {
        self.rejected += 1;
        if self.tell_rejections {
            match self.rejected {
                n if n <= REJECTIONS_TOLD => {
                    eprintln!("servoease sim: at {t:.3} s rejected a frame: {e}");
                }
                n if n == REJECTIONS_TOLD + 1 => eprintln!(
                    "servoease sim: more frames rejected; the count comes when the simulator stops"
                ),
                _ => {}
            }
        }
        // In the record, not among the commands decoded.
        self.row(t, "rejected", "", "", e);
    }

    /// The servo at `id`, standing at `start` when first addressed.
    pub fn servo(&mut self, id: u8, start: f64) -> &mut Servo {
        let instant = self.instant;
        self.servos.entry(id).or_insert_with(|| {
            let mut s = Servo::new(start);
            s.instant = instant;
            s
        })
    }

    /// Whether any servo is moving at `t`.
    pub fn moving(&self, t: f64) -> bool {
        self.servos.values().any(|s| s.track.moving(t))
    }
}
