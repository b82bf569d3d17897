//! A bus of simulated ROBOTIS XL430-W250 servos, Protocol 2.0, after the
//! e-Manual's control table and instruction set.
//!
//! - Every item of the control table reads and writes at its address,
//!   size and initial value; a write is refused whole, with the error the
//!   e-Manual names: Access Error (read-only item, or EEPROM while torque
//!   is on), Data Range Error, Data Limit Error (Goal Position outside the
//!   position limits, Goal Velocity or PWM beyond their limits), Data
//!   Length Error (not whole items); a bad CRC answers CRC Error and an
//!   unknown instruction Instruction Error.
//! - Ping, Read, Write, Reg Write, Action, Factory Reset, Reboot, Clear,
//!   Sync Read, Sync Write, Bulk Read and Bulk Write; Status Return Level
//!   and Return Delay Time apply; broadcast ping and the sync and bulk
//!   reads answer in order, each after its servo's Return Delay Time.
//! - Motion: in position control (Operating Mode 3; other modes are held
//!   as values), a servo with torque on goes to Goal Position under its
//!   profile (velocity- or time-based, Drive Mode bit 2), or at its
//!   no-load speed when Profile Velocity is 0; present position, velocity,
//!   load, PWM, voltage, temperature, Moving and Moving Status follow it.

use crate::device::table::{Area, Bound, Item, Order, Refused, Sign, Table};
use crate::device::{Bus, Device, Fault, Physics, Reply, Servo, Setup};
use servoease::proto::Decoder as _;
use servoease::proto::dynamixel::{self, Packet, inst};
use std::collections::BTreeMap;
use std::sync::LazyLock;
use std::time::Duration;

use Area::{Eeprom, Ram};

/// The XL430-W250's model number.
pub const MODEL: u16 = 1060;
/// The firmware version it reports.
pub const FIRMWARE: u8 = 46;

/// Instructions beyond those the host streams with.
mod more {
    pub(super) const REG_WRITE: u8 = 0x04;
    pub(super) const ACTION: u8 = 0x05;
    pub(super) const FACTORY_RESET: u8 = 0x06;
    pub(super) const REBOOT: u8 = 0x08;
    pub(super) const CLEAR: u8 = 0x10;
    pub(super) const BULK_READ: u8 = 0x92;
    pub(super) const BULK_WRITE: u8 = 0x93;
}

/// Status packet error numbers (e-Manual, Protocol 2.0).
mod err {
    pub(super) const INSTRUCTION: u8 = 0x02;
    pub(super) const CRC: u8 = 0x03;
    pub(super) const RANGE: u8 = 0x04;
    pub(super) const LENGTH: u8 = 0x05;
    pub(super) const LIMIT: u8 = 0x06;
    pub(super) const ACCESS: u8 = 0x07;
}

/// Item addresses the model uses.
mod at {
    pub(super) const ID: u16 = 7;
    pub(super) const BAUD: u16 = 8;
    pub(super) const RETURN_DELAY: u16 = 9;
    pub(super) const DRIVE_MODE: u16 = 10;
    pub(super) const OPERATING_MODE: u16 = 11;
    pub(super) const HOMING_OFFSET: u16 = 20;
    pub(super) const MOVING_THRESHOLD: u16 = 24;
    pub(super) const PWM_LIMIT: u16 = 36;
    pub(super) const VELOCITY_LIMIT: u16 = 44;
    pub(super) const MAX_POSITION: u16 = 48;
    pub(super) const MIN_POSITION: u16 = 52;
    pub(super) const SHUTDOWN: u16 = 63;
    pub(super) const TORQUE_ENABLE: u16 = 64;
    pub(super) const HARDWARE_ERROR: u16 = 70;
    pub(super) const STATUS_RETURN_LEVEL: u16 = 68;
    pub(super) const REGISTERED: u16 = 69;
    pub(super) const GOAL_VELOCITY: u16 = 104;
    pub(super) const PROFILE_ACCELERATION: u16 = 108;
    pub(super) const PROFILE_VELOCITY: u16 = 112;
    pub(super) const GOAL_POSITION: u16 = 116;
    pub(super) const REALTIME_TICK: u16 = 120;
    pub(super) const MOVING: u16 = 122;
    pub(super) const MOVING_STATUS: u16 = 123;
    pub(super) const PRESENT_PWM: u16 = 124;
    pub(super) const PRESENT_LOAD: u16 = 126;
    pub(super) const PRESENT_VELOCITY: u16 = 128;
    pub(super) const PRESENT_POSITION: u16 = 132;
    pub(super) const VELOCITY_TRAJECTORY: u16 = 136;
    pub(super) const POSITION_TRAJECTORY: u16 = 140;
    pub(super) const PRESENT_VOLTAGE: u16 = 144;
    pub(super) const PRESENT_TEMPERATURE: u16 = 146;
}

/// Indirect Address 1–28 at 168, their data at 224; 29–56 at 578 and 634.
const INDIRECT: [(u16, u16); 2] = [(168, 224), (578, 634)];

/// The control table (e-Manual, XL430-W250), Indirect Address and Data
/// 1–56 included.
pub fn items() -> &'static [Item] {
    static ITEMS: LazyLock<Vec<Item>> = LazyLock::new(|| {
        let mut v = vec![
            Item::r(0, 2, "Model Number", Eeprom, i32::from(MODEL)),
            Item::r(2, 4, "Model Information", Eeprom, 0),
            Item::r(6, 1, "Firmware Version", Eeprom, i32::from(FIRMWARE)),
            Item::rw(7, 1, "ID", Eeprom, 1, 0, 253),
            Item::rw(8, 1, "Baud Rate", Eeprom, 1, 0, 7),
            Item::rw(9, 1, "Return Delay Time", Eeprom, 250, 0, 254),
            Item::rw(10, 1, "Drive Mode", Eeprom, 0, 0, 5),
            Item::rw(11, 1, "Operating Mode", Eeprom, 3, 0, 16),
            Item::rw(12, 1, "Secondary(Shadow) ID", Eeprom, 255, 0, 255),
            Item::rw(13, 1, "Protocol Type", Eeprom, 2, 1, 2),
            Item::rw(20, 4, "Homing Offset", Eeprom, 0, -1_044_479, 1_044_479).signed(Sign::Twos),
            Item::rw(24, 4, "Moving Threshold", Eeprom, 10, 0, 1023),
            Item::rw(31, 1, "Temperature Limit", Eeprom, 72, 0, 100),
            Item::rw(32, 2, "Max Voltage Limit", Eeprom, 140, 60, 140),
            Item::rw(34, 2, "Min Voltage Limit", Eeprom, 60, 60, 140),
            Item::rw(36, 2, "PWM Limit", Eeprom, 885, 0, 885),
            Item::rw(44, 4, "Velocity Limit", Eeprom, 265, 0, 1023),
            Item::rw(48, 4, "Max Position Limit", Eeprom, 4095, 0, 4095),
            Item::rw(52, 4, "Min Position Limit", Eeprom, 0, 0, 4095),
            Item::rw(60, 1, "Startup Configuration", Eeprom, 0, 0, 3),
            Item::rw(63, 1, "Shutdown", Eeprom, 52, 0, 255),
            Item::rw(64, 1, "Torque Enable", Ram, 0, 0, 1),
            Item::rw(65, 1, "LED", Ram, 0, 0, 1),
            Item::rw(68, 1, "Status Return Level", Ram, 2, 0, 2),
            Item::r(69, 1, "Registered Instruction", Ram, 0),
            Item::r(70, 1, "Hardware Error Status", Ram, 0),
            Item::rw(76, 2, "Velocity I Gain", Ram, 1000, 0, 16383),
            Item::rw(78, 2, "Velocity P Gain", Ram, 100, 0, 16383),
            Item::rw(80, 2, "Position D Gain", Ram, 4000, 0, 16383),
            Item::rw(82, 2, "Position I Gain", Ram, 0, 0, 16383),
            Item::rw(84, 2, "Position P Gain", Ram, 640, 0, 16383),
            Item::rw(88, 2, "Feedforward 2nd Gain", Ram, 0, 0, 16383),
            Item::rw(90, 2, "Feedforward 1st Gain", Ram, 0, 0, 16383),
            Item::rw(98, 1, "Bus Watchdog", Ram, 0, 0, 127),
            Item::rw(100, 2, "Goal PWM", Ram, 885, 0, 0)
                .within(Bound::Minus(at::PWM_LIMIT), Bound::Item(at::PWM_LIMIT))
                .signed(Sign::Twos),
            Item::rw(104, 4, "Goal Velocity", Ram, 0, 0, 0)
                .within(
                    Bound::Minus(at::VELOCITY_LIMIT),
                    Bound::Item(at::VELOCITY_LIMIT),
                )
                .signed(Sign::Twos),
            Item::rw(108, 4, "Profile Acceleration", Ram, 0, 0, 32767),
            Item::rw(112, 4, "Profile Velocity", Ram, 0, 0, 32767),
            Item::rw(116, 4, "Goal Position", Ram, 2048, 0, 0)
                .within(Bound::Item(at::MIN_POSITION), Bound::Item(at::MAX_POSITION))
                .signed(Sign::Twos),
            Item::r(120, 2, "Realtime Tick", Ram, 0),
            Item::r(122, 1, "Moving", Ram, 0),
            Item::r(123, 1, "Moving Status", Ram, 0),
            Item::r(124, 2, "Present PWM", Ram, 0).signed(Sign::Twos),
            Item::r(126, 2, "Present Load", Ram, 0).signed(Sign::Twos),
            Item::r(128, 4, "Present Velocity", Ram, 0).signed(Sign::Twos),
            Item::r(132, 4, "Present Position", Ram, 2048).signed(Sign::Twos),
            Item::r(136, 4, "Velocity Trajectory", Ram, 0).signed(Sign::Twos),
            Item::r(140, 4, "Position Trajectory", Ram, 2048).signed(Sign::Twos),
            Item::r(144, 2, "Present Input Voltage", Ram, 111),
            Item::r(146, 1, "Present Temperature", Ram, 28),
            Item::r(147, 1, "Backup Ready", Ram, 0),
        ];
        // Indirect Address k holds an address (initially its own data
        // item's); Indirect Data k reads and writes the byte there.
        for (addr, data) in INDIRECT {
            for k in 0..28u16 {
                v.push(Item::rw(
                    addr + 2 * k,
                    2,
                    "Indirect Address",
                    Eeprom,
                    i32::from(data + k),
                    64,
                    661,
                ));
                v.push(Item::rw(data + k, 1, "Indirect Data", Ram, 0, 0, 255));
            }
        }
        v
    });
    &ITEMS
}

/// The XL430-W250's figures (datasheet): 57 rpm with no load at 11.1 V,
/// 4096 ticks a turn.
pub const PHYSICS: Physics = Physics {
    speed: 57.0 / 60.0 * 4096.0,
    accel: 80_000.0,
    volts: 11.1,
    ambient: 28.0,
};

/// Ticks/s per unit of Profile Velocity, Goal and Present Velocity
/// (0.229 rpm).
const VELOCITY_UNIT: f64 = 0.229 * 4096.0 / 60.0;
/// Ticks/s² per unit of Profile Acceleration (214.577 rev/min²).
const ACCELERATION_UNIT: f64 = 214.577 * 4096.0 / 3600.0;

/// One simulated XL430-W250.
#[derive(Debug, Clone)]
pub struct Xl430 {
    /// Its control table.
    pub table: Table,
    /// Its horn, in ticks before the homing offset.
    pub servo: Servo,
    /// A Reg Write waiting for Action.
    registered: Option<(u16, Vec<u8>)>,
}

impl Xl430 {
    /// Factory settings, at `id`, the horn at 2048.
    pub fn new(id: u8) -> Self {
        let mut table = Table::new(items(), Order::Little);
        table.set(at::ID, i32::from(id));
        let mut servo = Servo::new(2048.0);
        servo.known = true;
        Xl430 {
            table,
            servo,
            registered: None,
        }
    }

    fn delay(&self) -> Duration {
        Duration::from_micros(2 * self.table.get(at::RETURN_DELAY).max(0) as u64)
    }

    fn offset(&self) -> f64 {
        f64::from(self.table.get(at::HOMING_OFFSET))
    }

    /// Brings the status items up to time `t`.
    fn refresh(&mut self, t: f64) {
        let s = &self.servo;
        let pos = s.pos(t) + self.offset();
        let vel = s.vel(t) / VELOCITY_UNIT;
        let threshold = f64::from(self.table.get(at::MOVING_THRESHOLD));
        let moving = s.track.moving(t) || vel.abs() > threshold;
        let load = PHYSICS.load(s, t);
        let pwm_limit = f64::from(self.table.get(at::PWM_LIMIT));
        let pwm = if s.torque {
            (0.9 * s.vel(t) / PHYSICS.speed + 0.1 * load) * pwm_limit
        } else {
            0.0
        };
        let volts = PHYSICS.volts(s, t);
        let temperature = PHYSICS.temperature(s, t);
        let t_ = &mut self.table;
        t_.set(at::PRESENT_POSITION, pos.round() as i32);
        t_.set(at::POSITION_TRAJECTORY, pos.round() as i32);
        t_.set(at::PRESENT_VELOCITY, vel.round() as i32);
        t_.set(at::VELOCITY_TRAJECTORY, vel.round() as i32);
        t_.set(at::MOVING, i32::from(moving));
        // Bit 0 in position, bit 1 profile ongoing, bits 4–5 trapezoidal.
        t_.set(at::MOVING_STATUS, if moving { 0x32 } else { 0x01 });
        t_.set(at::PRESENT_LOAD, (load * 1000.0).round() as i32);
        t_.set(at::PRESENT_PWM, pwm.round() as i32);
        t_.set(at::PRESENT_VOLTAGE, (volts * 10.0).round() as i32);
        t_.set(at::PRESENT_TEMPERATURE, temperature.round() as i32);
        t_.set(at::REALTIME_TICK, ((t * 1000.0) as i64 % 32768) as i32);
        for (addr, data) in INDIRECT {
            for k in 0..28u16 {
                let target = self.table.get(addr + 2 * k) as u16;
                let byte = self.table.read(target, 1).and_then(|b| b.first().copied());
                self.table.set(data + k, i32::from(byte.unwrap_or(0)));
            }
        }
    }

    /// The bytes a read of `len` from `addr` returns at `t`.
    fn read(&mut self, t: f64, addr: u16, len: u16) -> Result<Vec<u8>, u8> {
        self.refresh(t);
        self.table
            .read(addr, len)
            .map(<[u8]>::to_vec)
            .ok_or(err::ACCESS)
    }

    /// Writes `data` at `addr` at time `t`, as the servo does: whole items
    /// or nothing, EEPROM only with torque off, then acts on what changed.
    fn write(&mut self, t: f64, addr: u16, data: &[u8]) -> Result<Vec<&'static Item>, u8> {
        let locked = self.table.get(at::TORQUE_ENABLE) == 1;
        // Indirect Data writes land where their Indirect Address points.
        let mut runs: Vec<(u16, Vec<u8>)> = Vec::new();
        for (k, &b) in data.iter().enumerate() {
            let a = addr.saturating_add(k as u16);
            let target = INDIRECT
                .iter()
                .find(|(_, d)| (*d..*d + 28).contains(&a))
                .map_or(a, |(ia, d)| self.table.get(ia + 2 * (a - d)) as u16);
            match runs.last_mut() {
                Some((start, bytes)) if *start + bytes.len() as u16 == target => bytes.push(b),
                _ => runs.push((target, vec![b])),
            }
        }
        let mut written: Vec<&'static Item> = Vec::new();
        for (a, bytes) in runs {
            let w = self.table.write(a, &bytes, locked).map_err(|e| match e {
                Refused::Access(_) => err::ACCESS,
                Refused::Range(..) => err::RANGE,
                Refused::Limit(..) => err::LIMIT,
                Refused::Length => err::LENGTH,
            })?;
            written.extend(w);
        }
        for item in &written {
            self.act(t, item.addr);
        }
        Ok(written)
    }

    /// What the servo does when item `addr` has been written at `t`.
    fn act(&mut self, t: f64, addr: u16) {
        let torque = self.table.get(at::TORQUE_ENABLE) == 1;
        let mode = self.table.get(at::OPERATING_MODE);
        match addr {
            at::TORQUE_ENABLE => {
                self.servo.torque = torque;
                if !torque {
                    self.servo.halt(t);
                }
            }
            at::GOAL_POSITION if torque && mode == 3 => {
                let goal = f64::from(self.table.get(at::GOAL_POSITION)) - self.offset();
                self.profile(t, goal);
                self.servo.retarget(t, goal);
            }
            at::GOAL_VELOCITY if torque && mode == 1 => {
                let v = f64::from(self.table.get(at::GOAL_VELOCITY)) * VELOCITY_UNIT;
                self.profile(t, self.servo.pos(t));
                self.servo.speed = v.abs().min(PHYSICS.speed);
                if v == 0.0 {
                    let p = self.servo.pos(t);
                    self.servo.retarget(t, p);
                } else {
                    let far = self.servo.pos(t) + v.signum() * 1e9;
                    self.servo.retarget(t, far);
                }
            }
            _ => {}
        }
    }

    /// Sets the servo's speed and acceleration for a move to `goal` from
    /// where it is at `t`: the profile (velocity-based, or time-based with
    /// Drive Mode bit 2), or the motor's own when no profile is set.
    fn profile(&mut self, t: f64, goal: f64) {
        let pv = f64::from(self.table.get(at::PROFILE_VELOCITY));
        let pa = f64::from(self.table.get(at::PROFILE_ACCELERATION));
        let time_based = self.table.get(at::DRIVE_MODE) & 4 != 0;
        let (speed, accel) = if pv <= 0.0 {
            (PHYSICS.speed, PHYSICS.accel)
        } else if time_based {
            // The whole move in pv ms, accelerating for pa ms (at most half).
            let total = pv / 1000.0;
            let ramp = (pa / 1000.0).min(total / 2.0);
            let d = (goal - self.servo.pos(t)).abs();
            let v = d / (total - ramp).max(1e-6);
            let a = if ramp > 0.0 { v / ramp } else { PHYSICS.accel };
            (v.max(1e-3), a.max(1e-3))
        } else {
            let a = if pa > 0.0 {
                pa * ACCELERATION_UNIT
            } else {
                PHYSICS.accel
            };
            (pv * VELOCITY_UNIT, a)
        };
        self.servo.speed = speed.min(PHYSICS.speed);
        self.servo.accel = accel;
    }

    /// The status packet's Alert bit (0x80): set while Hardware Error
    /// Status is.
    fn alert(&self) -> u8 {
        if self.table.get(at::HARDWARE_ERROR) != 0 {
            0x80
        } else {
            0
        }
    }

    fn answers(&self, level: u8) -> bool {
        self.table.get(at::STATUS_RETURN_LEVEL) >= i32::from(level)
    }
}

/// The Baud Rate item's settings (e-Manual, address 8).
const BAUDS: [u32; 8] = [
    9600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
];

/// The Baud Rate item's setting for `baud`, if the servo can run at it.
fn baud_setting(baud: u32) -> Option<i32> {
    BAUDS.iter().position(|&b| b == baud).map(|k| k as i32)
}

/// A bus of simulated XL430-W250s.
pub struct Xl430Bus {
    /// The line's Baud Rate setting (`None`: a rate the servo cannot take).
    line: Option<i32>,
    dec: dynamixel::Decoder,
    /// Its servos by ID.
    pub servos: BTreeMap<u8, Xl430>,
    /// The bytes since the last packet, to find the ID of one whose CRC
    /// fails.
    raw: Vec<u8>,
}

impl Xl430Bus {
    /// One servo at each of `setup.ids`, at factory settings.
    pub fn new(setup: &Setup) -> Self {
        // Factory: 57 600 baud (setting 1).
        let rate = setup.baud.and_then(baud_setting).unwrap_or(1);
        let servo = |id| {
            let mut s = Xl430::new(id);
            s.servo.instant = setup.instant;
            s.table.set(at::BAUD, rate);
            if let Some(&p) = setup.start.get(&id) {
                s.servo.track = crate::device::Track::At(p);
            }
            (id, s)
        };
        Xl430Bus {
            line: Some(rate),
            dec: dynamixel::Decoder::new(),
            servos: setup.ids.iter().map(|&id| servo(id)).collect(),
            raw: Vec::new(),
        }
    }
}

impl Device for Xl430Bus {
    fn line(&mut self, baud: u32) {
        self.line = baud_setting(baud);
    }

    /// Hardware Error Status (70) gets the fault's bit (0 input voltage,
    /// 2 overheating, 5 overload), every status packet the Alert bit;
    /// where Shutdown (63, factory 0x34: overheating, electrical shock,
    /// overload) has the bit, torque goes off until a Reboot.
    fn fault(&mut self, t: f64, id: u8, fault: Fault) -> Result<(), String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        let bit = i32::from(fault.status_bit());
        let hw = s.table.get(at::HARDWARE_ERROR);
        s.table.set(at::HARDWARE_ERROR, hw | bit);
        s.servo.set_fault(fault, &PHYSICS);
        if s.table.get(at::SHUTDOWN) & bit != 0 {
            s.table.set(at::TORQUE_ENABLE, 0);
            s.servo.torque_off(t);
        }
        Ok(())
    }

    fn read_item(&mut self, t: f64, id: u8, addr: u16, len: u16) -> Result<Vec<u8>, String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        s.read(t, addr, len)
            .map_err(|e| format!("read of {len} at {addr} refused: error {e:#04x}"))
    }

    fn write_item(&mut self, t: f64, id: u8, addr: u16, data: &[u8]) -> Result<(), String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        s.write(t, addr, data)
            .map_err(|e| format!("write at {addr} refused: error {e:#04x}"))?;
        self.rekey(id);
        Ok(())
    }

    fn position(&self, t: f64, id: u8) -> Option<f64> {
        self.servos.get(&id).map(|s| s.servo.pos(t))
    }

    /// A status packet's ID, its fifth byte.
    fn reply_id(&self, reply: &[u8]) -> Option<u8> {
        reply.get(4).copied()
    }

    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply) {
        if self.raw.len() < 1024 {
            self.raw.push(byte);
        }
        let mut got = None;
        self.dec.feed(&[byte], |r| got = Some(r));
        match got {
            None => {}
            Some(Ok(p)) => {
                self.raw.clear();
                self.packet(t, &p, bus, reply);
            }
            Some(Err(e)) => {
                let id = self
                    .raw
                    .windows(5)
                    .find(|w| w.get(..4) == Some(&[0xFF, 0xFF, 0xFD, 0x00]))
                    .and_then(|w| w.get(4).copied());
                self.raw.clear();
                bus.reject(t, e);
                if e == servoease::proto::CodecError::Checksum
                    && let Some(s) = id.and_then(|id| self.servos.get(&id))
                {
                    reply.after(s.delay());
                    status(id.unwrap_or(0), err::CRC, &[], reply);
                }
            }
        }
    }
}

fn status(id: u8, error: u8, data: &[u8], reply: &mut Reply) {
    if let Ok(p) = Packet::status(id, error, data) {
        let _ = super::append::<1100>(reply, |buf| dynamixel::encode(&p, buf));
    }
}

/// A little-endian word of `p` at `i`.
fn word(p: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*p.get(i)?, *p.get(i + 1)?]))
}

impl Xl430Bus {
    fn packet(&mut self, t: f64, p: &Packet, bus: &mut Bus, reply: &mut Reply) {
        let id = p.id;
        let broadcast = id == dynamixel::BROADCAST;
        let params = p.params.as_slice();
        // Servos set to another baud rate than the line's hear noise.
        let line = self.line;
        let hears = |s: &Xl430| Some(s.table.get(at::BAUD)) == line;
        let deaf: Vec<u8> = self
            .servos
            .iter()
            .filter(|(_, s)| !hears(s))
            .map(|(&id, _)| id)
            .collect();
        let ids: Vec<u8> = if broadcast {
            self.servos
                .keys()
                .filter(|i| !deaf.contains(i))
                .copied()
                .collect()
        } else if self.servos.contains_key(&id) && !deaf.contains(&id) {
            vec![id]
        } else {
            // Not on the bus, or not at this rate: silence.
            bus.rec(t, "no_servo", id, p.instruction, "");
            return;
        };
        match p.instruction {
            inst::PING => {
                bus.rec(t, "ping", id, "", "");
                for id in ids {
                    if let Some(s) = self.servos.get(&id) {
                        let [lo, hi] = MODEL.to_le_bytes();
                        reply.after(s.delay());
                        status(id, s.alert(), &[lo, hi, FIRMWARE], reply);
                    }
                }
            }
            inst::READ if !broadcast => {
                let (Some(addr), Some(len)) = (word(params, 0), word(params, 2)) else {
                    return self.answer(id, 1, Err(err::LENGTH), reply);
                };
                let r = self.servos.get_mut(&id).map(|s| s.read(t, addr, len));
                let r = r.unwrap_or(Err(err::ACCESS));
                self.rec_read(t, bus, id, (addr, len), r.as_deref().ok(), "");
                self.answer(id, 1, r, reply);
            }
            inst::WRITE | more::REG_WRITE => {
                let Some(addr) = word(params, 0) else {
                    return self.answer(id, 2, Err(err::LENGTH), reply);
                };
                let data = params.get(2..).unwrap_or(&[]);
                for id in ids {
                    let r = if p.instruction == inst::WRITE {
                        self.write(t, bus, id, addr, data)
                    } else {
                        bus.rec(t, "reg_write", id, addr, data.len());
                        self.servos.get_mut(&id).map_or(Ok(()), |s| {
                            s.registered = Some((addr, data.to_vec()));
                            s.table.set(at::REGISTERED, 1);
                            Ok(())
                        })
                    };
                    if !broadcast {
                        self.answer(id, 2, r.map(|()| Vec::new()), reply);
                    }
                }
            }
            more::ACTION => {
                bus.rec(t, "action", id, "", "");
                for id in ids {
                    let pending = self.servos.get_mut(&id).and_then(|s| {
                        s.table.set(at::REGISTERED, 0);
                        s.registered.take()
                    });
                    let r = match pending {
                        Some((addr, data)) => self.write(t, bus, id, addr, &data),
                        None => Err(err::INSTRUCTION),
                    };
                    if !broadcast {
                        self.answer(id, 2, r.map(|()| Vec::new()), reply);
                    }
                }
            }
            more::FACTORY_RESET | more::REBOOT | more::CLEAR if !broadcast => {
                let what = match p.instruction {
                    more::FACTORY_RESET => "factory_reset",
                    more::REBOOT => "reboot",
                    _ => "clear",
                };
                bus.rec(t, what, id, params.first().copied().unwrap_or(0), "");
                self.answer(id, 2, Ok(Vec::new()), reply);
                let Some(s) = self.servos.get_mut(&id) else {
                    return;
                };
                match p.instruction {
                    more::FACTORY_RESET => {
                        // 0xFF: everything; 0x01: all but the ID; 0x02: all
                        // but the ID and baud rate.
                        let keep = params.first().copied().unwrap_or(0xFF);
                        let (old_id, baud) = (s.table.get(at::ID), s.table.get(at::BAUD));
                        s.table.reset();
                        if keep != 0xFF {
                            s.table.set(at::ID, old_id);
                        }
                        if keep == 0x02 {
                            s.table.set(at::BAUD, baud);
                        }
                        s.servo.torque_off(t);
                        self.rekey(id);
                    }
                    more::REBOOT => {
                        let eeprom: Vec<(u16, i32)> = s
                            .table
                            .items()
                            .iter()
                            .filter(|i| i.area == Area::Eeprom)
                            .map(|i| (i.addr, s.table.get(i.addr)))
                            .collect();
                        s.table.reset();
                        for (a, v) in eeprom {
                            s.table.set(a, v);
                        }
                        // Hardware Error Status is RAM: cleared.
                        s.servo.clear_faults();
                        s.servo.torque_off(t);
                    }
                    _ => {}
                }
            }
            inst::SYNC_READ | more::BULK_READ if broadcast => {
                // Sync: address, length, IDs; bulk: (ID, address, length)
                // blocks. Each servo answers in turn.
                let asks: Vec<(u8, u16, u16)> = if p.instruction == inst::SYNC_READ {
                    let (Some(addr), Some(len)) = (word(params, 0), word(params, 2)) else {
                        return;
                    };
                    let ids = params.get(4..).unwrap_or(&[]);
                    ids.iter().map(|&id| (id, addr, len)).collect()
                } else {
                    params
                        .chunks_exact(5)
                        .filter_map(|c| Some((*c.first()?, word(c, 1)?, word(c, 3)?)))
                        .collect()
                };
                let how = if p.instruction == inst::SYNC_READ {
                    "sync"
                } else {
                    "bulk"
                };
                for (id, addr, len) in asks {
                    let Some(s) = self.servos.get_mut(&id).filter(|_| !deaf.contains(&id)) else {
                        continue;
                    };
                    let r = s.read(t, addr, len);
                    self.rec_read(t, bus, id, (addr, len), r.as_deref().ok(), how);
                    self.answer(id, 1, r, reply);
                }
            }
            inst::SYNC_WRITE | more::BULK_WRITE if broadcast => {
                let blocks: Vec<(u8, u16, Vec<u8>)> = if p.instruction == inst::SYNC_WRITE {
                    let (Some(addr), Some(len)) = (word(params, 0), word(params, 2)) else {
                        return bus.reject(t, servoease::proto::CodecError::Malformed);
                    };
                    params
                        .get(4..)
                        .unwrap_or(&[])
                        .chunks(usize::from(len) + 1)
                        .filter_map(|c| Some((*c.first()?, addr, c.get(1..)?.to_vec())))
                        .collect()
                } else {
                    let mut v = Vec::new();
                    let mut rest = params;
                    while let (Some(&id), Some(addr), Some(len)) =
                        (rest.first(), word(rest, 1), word(rest, 3))
                    {
                        let end = 5 + usize::from(len);
                        let Some(data) = rest.get(5..end) else { break };
                        v.push((id, addr, data.to_vec()));
                        rest = rest.get(end..).unwrap_or(&[]);
                    }
                    v
                };
                for (id, addr, data) in blocks {
                    if self.servos.contains_key(&id) && !deaf.contains(&id) {
                        let _ = self.write(t, bus, id, addr, &data);
                    }
                }
            }
            other => {
                bus.rec(t, "instruction", id, other, "unknown");
                if !broadcast {
                    self.answer(id, 0, Err(err::INSTRUCTION), reply);
                }
            }
        }
    }

    /// Writes to servo `id` and records each item written.
    fn write(&mut self, t: f64, bus: &mut Bus, id: u8, addr: u16, data: &[u8]) -> Result<(), u8> {
        let Some(s) = self.servos.get_mut(&id) else {
            return Ok(());
        };
        match s.write(t, addr, data) {
            Ok(items) => {
                for item in items {
                    let v = s.table.get(item.addr);
                    bus.rec(t, &item.record_name(), id, v, "");
                }
                self.rekey(id);
                Ok(())
            }
            Err(e) => {
                bus.rec(t, "write_refused", id, addr, format!("error {e:#04x}"));
                Err(e)
            }
        }
    }

    fn rec_read(
        &self,
        t: f64,
        bus: &mut Bus,
        id: u8,
        (addr, len): (u16, u16),
        data: Option<&[u8]>,
        how: &str,
    ) {
        if (addr, len) == (at::PRESENT_POSITION, 4) {
            let v = data
                .and_then(|d| <[u8; 4]>::try_from(d).ok())
                .map_or(0, i32::from_le_bytes);
            bus.rec(t, "read_position", id, v, how);
        } else {
            bus.rec(t, "read", id, addr, format!("{len} {how}").trim());
        }
    }

    /// Answers servo `id`'s result if its Status Return Level reaches
    /// `level` (0: ping only, 1: reads too, 2: everything).
    fn answer(&self, id: u8, level: u8, r: Result<Vec<u8>, u8>, reply: &mut Reply) {
        let Some(s) = self.servos.get(&id) else {
            return;
        };
        if level > 0 && !s.answers(level) {
            return;
        }
        reply.after(s.delay());
        match r {
            Ok(data) => status(id, s.alert(), &data, reply),
            Err(e) => status(id, e | s.alert(), &[], reply),
        }
    }

    /// Moves servo `id` to the ID its table now holds.
    fn rekey(&mut self, id: u8) {
        let new = self.servos.get(&id).map(|s| s.table.get(at::ID));
        if let Some(new) = new.and_then(|n| u8::try_from(n).ok()) {
            crate::device::rekey(&mut self.servos, id, new);
        }
    }
}

#[cfg(test)]
mod tests;
