//! A bus of simulated Feetech servos after their memory tables: the
//! STS3215 (`series = "sts"`, little-endian words) and the SCS0009
//! (`series = "scs"`, big-endian).
//!
//! - Every item reads and writes at its address, size and initial value;
//!   a write outside an item's range, or not on whole items, is not
//!   carried out. The status byte has bits only for the servo's own
//!   faults (voltage, sensor, temperature, current, overload), so such a
//!   write is answered like any other; Goal Position is held within the
//!   angle limits, as the servo holds it.
//! - EEPROM items take effect when written; with Lock (STS 55, SCS 48)
//!   at 1, the factory setting, the manual says they are not kept
//!   through a power cycle (the simulator has none).
//! - Ping, Read, Write, Reg Write, Action, Reset (factory settings, ID
//!   kept), Sync Write, and on the STS Sync Read; Response Status Level
//!   and Return Delay Time apply. A bad checksum, a bad length or an
//!   unknown instruction gets no answer, as on the servo.
//! - Motion: with torque on, a servo goes to Goal Position at Goal Speed
//!   and Acceleration, in Goal Time when only a time is given, or at its
//!   no-load speed; present position, speed, load, voltage, temperature,
//!   current and Moving follow it.

use crate::device::table::{Area, Item, Order, Sign, Table};
use crate::device::{Bus, Device, Fault, Physics, Reply, Servo, Setup};
use servoease::proto::Decoder as _;
use servoease::proto::feetech::{self, Packet, Series};
use std::collections::BTreeMap;
use std::sync::LazyLock;
use std::time::Duration;

use Area::{Eeprom, Ram};

/// The STS3215's model number (address 3).
pub const STS3215: u16 = 777;
/// The SCS0009's.
pub const SCS0009: u16 = 1284;

mod inst {
    pub(super) const REG_WRITE: u8 = 0x04;
    pub(super) const ACTION: u8 = 0x05;
    pub(super) const RESET: u8 = 0x06;
    pub(super) const SYNC_READ: u8 = 0x82;
}

/// Addresses the model uses (the same on both series but where noted).
mod at {
    pub(super) const ID: u16 = 5;
    pub(super) const BAUD: u16 = 6;
    pub(super) const RETURN_DELAY: u16 = 7;
    pub(super) const STATUS_LEVEL: u16 = 8;
    pub(super) const MIN_ANGLE: u16 = 9;
    pub(super) const MAX_ANGLE: u16 = 11;
    pub(super) const OFFSET: u16 = 31; // STS only
    pub(super) const TORQUE_ENABLE: u16 = 40;
    pub(super) const ACCELERATION: u16 = 41;
    pub(super) const GOAL_POSITION: u16 = 42;
    pub(super) const GOAL_TIME: u16 = 44;
    pub(super) const GOAL_SPEED: u16 = 46;
    pub(super) const PRESENT_POSITION: u16 = 56;
    pub(super) const PRESENT_SPEED: u16 = 58;
    pub(super) const PRESENT_LOAD: u16 = 60;
    pub(super) const PRESENT_VOLTAGE: u16 = 62;
    pub(super) const PRESENT_TEMPERATURE: u16 = 63;
    pub(super) const STATUS: u16 = 65;
    pub(super) const UNLOADING: u16 = 19;
    pub(super) const MOVING: u16 = 66;
    pub(super) const PRESENT_CURRENT: u16 = 69; // STS only
}

/// The STS3215's memory table.
pub fn sts3215() -> &'static [Item] {
    static ITEMS: LazyLock<Vec<Item>> = LazyLock::new(|| {
        let mut v = common(STS3215, 4095, 80);
        v.extend([
            Item::rw(28, 2, "Protection Current", Eeprom, 500, 0, 511),
            Item::rw(30, 1, "Angular Resolution", Eeprom, 1, 1, 3),
            Item::rw(31, 2, "Position Correction", Eeprom, 0, -2047, 2047).signed(Sign::Bit(11)),
            Item::rw(33, 1, "Operating Mode", Eeprom, 0, 0, 3),
            Item::rw(34, 1, "Protective Torque", Eeprom, 20, 0, 100),
            Item::rw(35, 1, "Protection Time", Eeprom, 200, 0, 254),
            Item::rw(36, 1, "Overload Torque", Eeprom, 80, 0, 100),
            Item::rw(37, 1, "Speed Closed Loop P", Eeprom, 10, 0, 100),
            Item::rw(38, 1, "Overcurrent Protection Time", Eeprom, 200, 0, 254),
            Item::rw(39, 1, "Speed Closed Loop I", Eeprom, 200, 0, 254),
            Item::rw(40, 1, "Torque Enable", Ram, 0, 0, 128),
            Item::rw(41, 1, "Acceleration", Ram, 0, 0, 254),
            Item::rw(42, 2, "Goal Position", Ram, 2048, -30719, 30719).signed(Sign::Bit(15)),
            Item::rw(44, 2, "Goal Time", Ram, 0, 0, 65535),
            Item::rw(46, 2, "Goal Speed", Ram, 0, 0, 3400),
            Item::rw(48, 2, "Torque Limit", Ram, 1000, 0, 1000),
            Item::rw(55, 1, "Lock", Ram, 1, 0, 1),
            Item::r(56, 2, "Present Position", Ram, 2048).signed(Sign::Bit(15)),
            Item::r(58, 2, "Present Speed", Ram, 0).signed(Sign::Bit(15)),
            Item::r(60, 2, "Present Load", Ram, 0).signed(Sign::Bit(10)),
            Item::r(62, 1, "Present Voltage", Ram, 74),
            Item::r(63, 1, "Present Temperature", Ram, 28),
            Item::r(64, 1, "Async Write Flag", Ram, 0),
            Item::r(65, 1, "Status", Ram, 0),
            Item::r(66, 1, "Moving", Ram, 0),
            Item::r(69, 2, "Present Current", Ram, 0),
        ]);
        v
    });
    &ITEMS
}

/// The SCS0009's memory table.
pub fn scs0009() -> &'static [Item] {
    static ITEMS: LazyLock<Vec<Item>> = LazyLock::new(|| {
        let mut v = common(SCS0009, 1023, 80);
        v.extend([
            Item::rw(37, 1, "Protective Torque", Eeprom, 20, 0, 100),
            Item::rw(38, 1, "Protection Time", Eeprom, 200, 0, 254),
            Item::rw(40, 1, "Torque Enable", Ram, 0, 0, 1),
            Item::rw(41, 1, "Acceleration", Ram, 0, 0, 254),
            Item::rw(42, 2, "Goal Position", Ram, 512, 0, 1023),
            Item::rw(44, 2, "Goal Time", Ram, 0, 0, 65535),
            Item::rw(46, 2, "Goal Speed", Ram, 0, 0, 1000),
            Item::rw(48, 1, "Lock", Ram, 1, 0, 1),
            Item::r(56, 2, "Present Position", Ram, 512),
            Item::r(58, 2, "Present Speed", Ram, 0).signed(Sign::Bit(15)),
            Item::r(60, 2, "Present Load", Ram, 0).signed(Sign::Bit(10)),
            Item::r(62, 1, "Present Voltage", Ram, 60),
            Item::r(63, 1, "Present Temperature", Ram, 28),
            Item::r(64, 1, "Sync Write Flag", Ram, 0),
            Item::r(65, 1, "Status", Ram, 0),
            Item::r(66, 1, "Moving", Ram, 0),
        ]);
        v
    });
    &ITEMS
}

/// The items both series share, addresses 0–27.
fn common(model: u16, top: i32, max_volts: i32) -> Vec<Item> {
    vec![
        Item::r(0, 1, "Firmware Major Version", Eeprom, 3),
        Item::r(1, 1, "Firmware Minor Version", Eeprom, 6),
        Item::r(3, 2, "Model Number", Eeprom, i32::from(model)),
        Item::rw(5, 1, "ID", Eeprom, 1, 0, 253),
        Item::rw(6, 1, "Baud Rate", Eeprom, 0, 0, 7),
        Item::rw(7, 1, "Return Delay Time", Eeprom, 0, 0, 254),
        Item::rw(8, 1, "Response Status Level", Eeprom, 1, 0, 1),
        Item::rw(9, 2, "Min Angle Limit", Eeprom, 0, 0, top - 1),
        Item::rw(11, 2, "Max Angle Limit", Eeprom, top, 1, top),
        Item::rw(13, 1, "Max Temperature Limit", Eeprom, 70, 0, 100),
        Item::rw(14, 1, "Max Input Voltage", Eeprom, max_volts, 0, 254),
        Item::rw(15, 1, "Min Input Voltage", Eeprom, 40, 0, 254),
        Item::rw(16, 2, "Max Torque", Eeprom, 1000, 0, 1000),
        Item::rw(18, 1, "Phase", Eeprom, 12, 0, 254),
        Item::rw(19, 1, "Unloading Condition", Eeprom, 44, 0, 254),
        Item::rw(20, 1, "LED Alarm Condition", Eeprom, 47, 0, 254),
        Item::rw(21, 1, "P Coefficient", Eeprom, 32, 0, 254),
        Item::rw(22, 1, "D Coefficient", Eeprom, 32, 0, 254),
        Item::rw(23, 1, "I Coefficient", Eeprom, 0, 0, 254),
        Item::rw(24, 2, "Minimum Startup Force", Eeprom, 16, 0, 1000),
        Item::rw(26, 1, "CW Dead Zone", Eeprom, 1, 0, 32),
        Item::rw(27, 1, "CCW Dead Zone", Eeprom, 1, 0, 32),
    ]
}

/// The STS3215 at 7.4 V: 0.222 s/60° with no load, 4096 steps a turn.
pub const STS_PHYSICS: Physics = Physics {
    speed: 4096.0 / 360.0 * 60.0 / 0.222,
    accel: 50_000.0,
    volts: 7.4,
    ambient: 28.0,
};

/// The SCS0009 at 6 V: 0.1 s/60° with no load, 1024 steps in 300°.
pub const SCS_PHYSICS: Physics = Physics {
    speed: 1024.0 / 300.0 * 60.0 / 0.1,
    accel: 30_000.0,
    volts: 6.0,
    ambient: 28.0,
};

/// Steps/s² per unit of Acceleration.
const ACCELERATION_UNIT: f64 = 100.0;

/// One simulated Feetech servo.
#[derive(Debug, Clone)]
pub struct FeetechServo {
    /// Its memory table.
    pub table: Table,
    /// Its horn, in steps before the position correction.
    pub servo: Servo,
    physics: Physics,
    series: Series,
    registered: Option<(u16, Vec<u8>)>,
}

impl FeetechServo {
    /// Factory settings at `id`, the horn at mid travel.
    pub fn new(series: Series, id: u8) -> Self {
        let (items, order, physics) = match series {
            Series::Sts => (sts3215(), Order::Little, STS_PHYSICS),
            Series::Scs => (scs0009(), Order::Big, SCS_PHYSICS),
        };
        let mut table = Table::new(items, order);
        table.set(at::ID, i32::from(id));
        let mut servo = Servo::new(f64::from(table.get(at::PRESENT_POSITION)));
        servo.known = true;
        FeetechServo {
            table,
            servo,
            physics,
            series,
            registered: None,
        }
    }

    fn delay(&self) -> Duration {
        Duration::from_micros(2 * self.table.get(at::RETURN_DELAY).max(0) as u64)
    }

    fn offset(&self) -> f64 {
        match self.series {
            Series::Sts => f64::from(self.table.get(at::OFFSET)),
            Series::Scs => 0.0,
        }
    }

    fn refresh(&mut self, t: f64) {
        let s = &self.servo;
        let p = &self.physics;
        let pos = s.pos(t) - self.offset();
        let load = p.load(s, t);
        let moving = s.track.moving(t);
        let (vel, volts, temp) = (s.vel(t), p.volts(s, t), p.temperature(s, t));
        let tb = &mut self.table;
        tb.set(at::PRESENT_POSITION, pos.round() as i32);
        tb.set(at::PRESENT_SPEED, vel.round() as i32);
        tb.set(at::PRESENT_LOAD, (load * 1000.0).round() as i32);
        tb.set(at::PRESENT_VOLTAGE, (volts * 10.0).round() as i32);
        tb.set(at::PRESENT_TEMPERATURE, temp.round() as i32);
        tb.set(at::MOVING, i32::from(moving));
        if self.series == Series::Sts {
            // 6.5 mA a unit; about 2.7 A at stall.
            tb.set(at::PRESENT_CURRENT, (load.abs() * 415.0).round() as i32);
        }
    }

    fn read(&mut self, t: f64, addr: u16, len: u16) -> Option<Vec<u8>> {
        self.refresh(t);
        self.table.read(addr, len).map(<[u8]>::to_vec)
    }

    /// Writes as the servo does; `false` if it was not carried out.
    fn write(&mut self, t: f64, addr: u16, data: &[u8]) -> Result<Vec<&'static Item>, ()> {
        let items = self.table.write(addr, data, false).map_err(|_| ())?;
        for item in &items {
            self.act(t, item.addr);
        }
        Ok(items)
    }

    fn act(&mut self, t: f64, addr: u16) {
        let torque = self.table.get(at::TORQUE_ENABLE);
        match addr {
            at::TORQUE_ENABLE if torque == 128 && self.series == Series::Sts => {
                // 128: the present position becomes 2048 (calibration).
                let here = self.servo.pos(t);
                self.table.set(at::OFFSET, (here - 2048.0).round() as i32);
                self.table.set(at::TORQUE_ENABLE, 1);
                self.servo.torque = true;
            }
            at::TORQUE_ENABLE => {
                self.servo.torque = torque != 0;
                if torque == 0 {
                    self.servo.halt(t);
                }
            }
            at::GOAL_POSITION if torque != 0 => {
                let lo = f64::from(self.table.get(at::MIN_ANGLE));
                let hi = f64::from(self.table.get(at::MAX_ANGLE));
                let goal = f64::from(self.table.get(at::GOAL_POSITION)).clamp(lo, hi);
                let raw = goal + self.offset();
                let speed = f64::from(self.table.get(at::GOAL_SPEED));
                let time = f64::from(self.table.get(at::GOAL_TIME)) / 1000.0;
                let acc = f64::from(self.table.get(at::ACCELERATION)) * ACCELERATION_UNIT;
                let d = (raw - self.servo.pos(t)).abs();
                self.servo.speed = if speed > 0.0 {
                    speed
                } else if time > 0.0 {
                    d / time
                } else {
                    self.physics.speed
                }
                .clamp(1e-3, self.physics.speed);
                self.servo.accel = if acc > 0.0 { acc } else { self.physics.accel };
                self.servo.retarget(t, raw);
            }
            _ => {}
        }
    }
}

/// The Baud Rate item's settings (address 6).
const BAUDS: [u32; 8] = [
    1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400,
];

/// The Baud Rate item's setting for `baud`, if the servo can run at it.
fn baud_setting(baud: u32) -> Option<i32> {
    BAUDS.iter().position(|&b| b == baud).map(|k| k as i32)
}

/// A bus of simulated Feetech servos of one series.
pub struct FeetechBus {
    /// The line's Baud Rate setting (`None`: a rate the servo cannot take).
    line: Option<i32>,
    dec: feetech::Decoder,
    series: Series,
    /// Its servos by ID.
    pub servos: BTreeMap<u8, FeetechServo>,
}

impl FeetechBus {
    /// One servo of `series` at each of `setup.ids`.
    pub fn new(series: Series, setup: &Setup) -> Self {
        // Factory: 1 000 000 baud (setting 0).
        let rate = setup.baud.and_then(baud_setting).unwrap_or(0);
        let servo = |id| {
            let mut s = FeetechServo::new(series, id);
            s.servo.instant = setup.instant;
            s.table.set(at::BAUD, rate);
            if let Some(&p) = setup.start.get(&id) {
                s.servo.track = crate::device::Track::At(p);
            }
            (id, s)
        };
        FeetechBus {
            line: Some(rate),
            dec: feetech::Decoder::new(),
            series,
            servos: setup.ids.iter().map(|&id| servo(id)).collect(),
        }
    }
}

impl Device for FeetechBus {
    fn line(&mut self, baud: u32) {
        self.line = baud_setting(baud);
    }

    /// Status (65), and so every reply's status byte, gets the fault's
    /// bit (0 voltage, 2 overheat, 5 overload); where Unloading
    /// Condition (19, factory 44: overheat, current, overload) has it,
    /// torque goes off.
    fn fault(&mut self, t: f64, id: u8, fault: Fault) -> Result<(), String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        let bit = i32::from(fault.status_bit());
        let status = s.table.get(at::STATUS);
        s.table.set(at::STATUS, status | bit);
        s.servo.set_fault(fault, &s.physics);
        if s.table.get(at::UNLOADING) & bit != 0 {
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
            .ok_or_else(|| format!("no items at {addr}, {len} bytes"))
    }

    fn write_item(&mut self, t: f64, id: u8, addr: u16, data: &[u8]) -> Result<(), String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        s.write(t, addr, data)
            .map_err(|()| format!("write at {addr} not carried out (range or size)"))?;
        self.rekey(id);
        Ok(())
    }

    fn position(&self, t: f64, id: u8) -> Option<f64> {
        self.servos.get(&id).map(|s| s.servo.pos(t))
    }

    /// A reply's ID, its third byte.
    fn reply_id(&self, reply: &[u8]) -> Option<u8> {
        reply.get(2).copied()
    }

    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply) {
        let mut got = None;
        self.dec.feed(&[byte], |r| got = Some(r));
        match got {
            Some(Ok(p)) => self.packet(t, &p, bus, reply),
            Some(Err(e)) => bus.reject(t, e),
            None => {}
        }
    }
}

fn status(id: u8, error: u8, data: &[u8], reply: &mut Reply) {
    let mut params = servoease::heapless::Vec::new();
    if params.extend_from_slice(data).is_ok() {
        let p = Packet {
            id,
            instruction: error,
            params,
        };
        let _ = super::super::append::<300>(reply, |buf| feetech::encode(&p, buf));
    }
}

impl FeetechBus {
    /// The servo at `id` moves to the ID its table now gives (a write of
    /// its ID item).
    fn rekey(&mut self, id: u8) {
        let new = self.servos.get(&id).map(|s| s.table.get(at::ID));
        if let Some(Ok(new)) = new.map(u8::try_from) {
            crate::device::rekey(&mut self.servos, id, new);
        }
    }

    fn packet(&mut self, t: f64, p: &Packet, bus: &mut Bus, reply: &mut Reply) {
        let id = p.id;
        let broadcast = id == feetech::BROADCAST;
        let params = p.params.as_slice();
        // Servos set to another baud rate than the line's hear noise.
        let line = self.line;
        let hears = |s: &FeetechServo| Some(s.table.get(at::BAUD)) == line;
        if !broadcast && !self.servos.get(&id).is_some_and(hears) {
            bus.rec(t, "no_servo", id, p.instruction, "");
            return;
        }
        let ids: Vec<u8> = if broadcast {
            let all = self.servos.iter();
            all.filter(|(_, s)| hears(s)).map(|(&id, _)| id).collect()
        } else {
            vec![id]
        };
        let two = |i: usize| params.get(i).map(|&b| u16::from(b));
        match p.instruction {
            feetech::PING => {
                bus.rec(t, "ping", id, "", "");
                // To the broadcast ID every servo at the line's rate
                // answers, in ID order, each its Return Delay Time after
                // the one before ends (LeRobot's and the SDK's scans read
                // them one after another).
                for id in ids {
                    self.answer(id, true, Some(Vec::new()), reply);
                }
            }
            feetech::READ if !broadcast => {
                let (Some(addr), Some(len), 2) = (two(0), two(1), params.len()) else {
                    return bus.rec(t, "read", id, "", "bad length: no answer");
                };
                let data = self.servos.get_mut(&id).and_then(|s| s.read(t, addr, len));
                self.rec_read(t, bus, id, (addr, len), data.as_deref(), "");
                if data.is_some() {
                    self.answer(id, true, data, reply);
                }
            }
            feetech::WRITE | inst::REG_WRITE => {
                let Some(addr) = two(0) else {
                    return bus.rec(t, "write", id, "", "bad length: no answer");
                };
                let data = params.get(1..).unwrap_or(&[]);
                for id in ids {
                    if p.instruction == feetech::WRITE {
                        self.write(t, bus, id, addr, data);
                    } else if let Some(s) = self.servos.get_mut(&id) {
                        bus.rec(t, "reg_write", id, addr, data.len());
                        s.registered = Some((addr, data.to_vec()));
                    }
                    if !broadcast {
                        self.answer(id, false, Some(Vec::new()), reply);
                    }
                }
            }
            inst::ACTION => {
                bus.rec(t, "action", id, "", "");
                for id in ids {
                    let pending = self.servos.get_mut(&id).and_then(|s| s.registered.take());
                    if let Some((addr, data)) = pending {
                        self.write(t, bus, id, addr, &data);
                    }
                    if !broadcast {
                        self.answer(id, false, Some(Vec::new()), reply);
                    }
                }
            }
            inst::RESET if !broadcast => {
                bus.rec(t, "reset", id, "", "");
                self.answer(id, false, Some(Vec::new()), reply);
                if let Some(s) = self.servos.get_mut(&id) {
                    s.table.reset();
                    s.table.set(at::ID, i32::from(id));
                    s.servo.torque_off(t);
                }
            }
            inst::SYNC_READ if broadcast && self.series == Series::Sts => {
                let (Some(addr), Some(len)) = (two(0), two(1)) else {
                    return;
                };
                for &id in params.get(2..).unwrap_or(&[]) {
                    if !ids.contains(&id) {
                        continue;
                    }
                    let data = self.servos.get_mut(&id).and_then(|s| s.read(t, addr, len));
                    self.rec_read(t, bus, id, (addr, len), data.as_deref(), "sync");
                    if data.is_some() {
                        self.answer(id, true, data, reply);
                    }
                }
            }
            feetech::SYNC_WRITE if broadcast => {
                let (Some(addr), Some(len)) = (two(0), two(1)) else {
                    return bus.reject(t, servoease::proto::CodecError::Malformed);
                };
                let blocks: Vec<(u8, Vec<u8>)> = params
                    .get(2..)
                    .unwrap_or(&[])
                    .chunks_exact(usize::from(len) + 1)
                    .filter_map(|c| Some((*c.first()?, c.get(1..)?.to_vec())))
                    .collect();
                for (id, data) in blocks {
                    if ids.contains(&id) {
                        self.write(t, bus, id, addr, &data);
                    }
                }
            }
            other => bus.rec(t, "instruction", id, other, "unknown: no answer"),
        }
    }

    fn write(&mut self, t: f64, bus: &mut Bus, id: u8, addr: u16, data: &[u8]) {
        let Some(s) = self.servos.get_mut(&id) else {
            return;
        };
        match s.write(t, addr, data) {
            Ok(items) => {
                for item in items {
                    bus.rec(t, &item.record_name(), id, s.table.get(item.addr), "");
                }
                self.rekey(id);
            }
            Err(()) => bus.rec(t, "write_refused", id, addr, data.len()),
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
        match data {
            Some(&[a, b]) if addr == at::PRESENT_POSITION => {
                let v = self.series.read_word([a, b]);
                bus.rec(t, "read_position", id, v, how);
            }
            _ => bus.rec(t, "read", id, addr, format!("{len} {how}").trim()),
        }
    }

    /// Answers servo `id` if its Response Status Level lets it: level 0
    /// answers only reads and pings (`query`), level 1 everything.
    fn answer(&self, id: u8, query: bool, data: Option<Vec<u8>>, reply: &mut Reply) {
        let Some(s) = self.servos.get(&id) else {
            return;
        };
        if !query && s.table.get(at::STATUS_LEVEL) == 0 {
            return;
        }
        reply.after(s.delay());
        status(
            id,
            s.table.get(at::STATUS) as u8,
            &data.unwrap_or_default(),
            reply,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `FF FF ID LEN INST params… ~sum` by hand.
    fn frame(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
        let mut body = vec![id, (params.len() + 2) as u8, inst];
        body.extend_from_slice(params);
        let sum = !body.iter().map(|&b| u32::from(b)).sum::<u32>() as u8;
        let mut f = vec![0xFF, 0xFF];
        f.extend_from_slice(&body);
        f.push(sum);
        f
    }

    fn feed(dev: &mut FeetechBus, t: f64, bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut bus = Bus::new(None).unwrap();
        let mut reply = Reply::default();
        for &b in bytes {
            dev.receive(t, b, &mut bus, &mut reply);
        }
        reply.take().into_iter().map(|(_, b)| b).collect()
    }

    fn bus(series: Series, ids: &[u8]) -> FeetechBus {
        FeetechBus::new(
            series,
            &Setup {
                ids: ids.to_vec(),
                instant: false,
                ..Default::default()
            },
        )
    }

    #[test]
    fn a_broadcast_ping_is_answered_by_each_servo_at_the_lines_rate_in_id_order() {
        let mut sts = bus(Series::Sts, &[3, 1, 6]);
        // FF FF FE 02 01 ~(FE+02+01): every servo, lowest ID first.
        assert_eq!(
            feed(&mut sts, 0.0, &frame(0xFE, 1, &[])),
            [frame(1, 0, &[]), frame(3, 0, &[]), frame(6, 0, &[])]
        );
        // Factory rate 1 000 000: at 115 200 nobody hears.
        sts.line(115_200);
        assert!(feed(&mut sts, 0.0, &frame(0xFE, 1, &[])).is_empty());
        assert!(feed(&mut sts, 0.0, &frame(1, 1, &[])).is_empty());
        // Servo 3 set to 115 200 (Baud Rate 4) at 1 000 000: then only it
        // answers at 115 200.
        sts.line(1_000_000);
        let _ = feed(&mut sts, 0.0, &frame(3, 3, &[6, 4]));
        sts.line(115_200);
        assert_eq!(
            feed(&mut sts, 0.0, &frame(0xFE, 1, &[])),
            [frame(3, 0, &[])]
        );
    }

    #[test]
    fn ping_and_model_number_in_each_series_byte_order() {
        let mut sts = bus(Series::Sts, &[1, 2]);
        assert_eq!(feed(&mut sts, 0.0, &frame(1, 1, &[])), [frame(1, 0, &[])]);
        assert!(feed(&mut sts, 0.0, &frame(3, 1, &[])).is_empty());
        // Model Number, address 3: 777 = 0x0309 low byte first.
        assert_eq!(
            feed(&mut sts, 0.0, &frame(2, 2, &[3, 2])),
            [frame(2, 0, &[0x09, 0x03])]
        );
        let mut scs = bus(Series::Scs, &[1]);
        // 1284 = 0x0504 high byte first.
        assert_eq!(
            feed(&mut scs, 0.0, &frame(1, 2, &[3, 2])),
            [frame(1, 0, &[0x05, 0x04])]
        );
        // Sync Read, STS only: each servo in the order asked.
        assert_eq!(
            feed(&mut sts, 0.0, &frame(0xFE, 0x82, &[5, 1, 2, 1])),
            [frame(2, 0, &[2]), frame(1, 0, &[1])]
        );
        assert!(feed(&mut scs, 0.0, &frame(0xFE, 0x82, &[5, 1, 1])).is_empty());
        // A bad checksum, or an unknown instruction: silence.
        let mut bad = frame(1, 1, &[]);
        *bad.last_mut().unwrap() ^= 1;
        assert!(feed(&mut sts, 0.0, &bad).is_empty());
        assert!(feed(&mut sts, 0.0, &frame(1, 0x42, &[])).is_empty());
    }

    #[test]
    fn a_move_runs_at_goal_speed_with_its_acceleration() {
        let mut dev = bus(Series::Sts, &[1]);
        feed(&mut dev, 0.0, &frame(1, 3, &[40, 1])); // torque on
        feed(&mut dev, 0.0, &frame(1, 3, &[41, 20])); // 2000 steps/s²
        feed(&mut dev, 0.0, &frame(1, 3, &[46, 0xE8, 0x03])); // 1000 steps/s
        feed(&mut dev, 0.0, &frame(1, 3, &[42, 0xF0, 0x0A])); // goal 2800
        // 752 steps: ramps of 0.5 s (250 steps each), 252 steps of cruise.
        let total = 0.5 + 252.0 / 1000.0 + 0.5;
        let pos = |dev: &mut FeetechBus, t: f64| {
            let r = feed(dev, t, &frame(1, 2, &[56, 2]));
            i32::from(u16::from_le_bytes([r[0][5], r[0][6]]))
        };
        assert_eq!(pos(&mut dev, 0.25), 2048 + 63); // ½·2000·0.25²
        assert_eq!(pos(&mut dev, total / 2.0), 2424);
        assert_eq!(pos(&mut dev, total + 0.01), 2800);
        // The limits hold a goal past them.
        feed(&mut dev, 2.0, &frame(1, 3, &[11, 0xB8, 0x0B])); // max 3000
        feed(&mut dev, 2.0, &frame(1, 3, &[42, 0xAC, 0x0D])); // goal 3500
        assert_eq!(pos(&mut dev, 9.0), 3000);
    }
}
