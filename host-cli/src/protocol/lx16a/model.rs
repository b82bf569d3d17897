//! A bus of simulated HiWonder LX-16A servos after the "Bus Servo
//! Communication Protocol": every command, each `_READ` answered with its
//! own reply, each `_WRITE` checked against its documented range (a value
//! outside it is ignored, as the servo ignores it, with no answer: the
//! protocol has no status reply).
//!
//! - Moves: SERVO_MOVE_TIME_WRITE goes linearly in the time given, but no
//!   faster than the no-load speed (0.16 s/60° at 7.4 V, 1562.5 units of
//!   0.24° a second), within the angle limits; a move loads the motor.
//!   The _WAIT_ form waits for SERVO_MOVE_START; SERVO_MOVE_STOP stops
//!   where it is. Motor mode turns at its speed; positions then wrap a
//!   turn of 1500 units.
//! - Settings: ID, angle offset (adjust, then write to keep), angle, input
//!   voltage and temperature limits, motor mode, load, LED and LED alarm,
//!   at the manual's factory values.
//! - Readings: position, input voltage (mV) and temperature (°C), which
//!   follow the motion; a bad checksum, an unknown command or an ID not on
//!   the bus gets no answer. A read sent to the broadcast ID (254), which
//!   a lone servo answers with its ID, gets no answer when several share
//!   the bus (they would all answer at once).

use crate::device::{Bus, Device, Fault, Physics, Reply, Servo, Setup};
use servoease::proto::lx16a::{self, Frame};
use std::collections::BTreeMap;

/// The LX-16A at 7.4 V.
pub const PHYSICS: Physics = Physics {
    speed: 60.0 / 0.16 / 0.24,
    accel: 1e5,
    volts: 7.4,
    ambient: 28.0,
};

/// Command numbers (the protocol document's table).
mod cmd {
    pub(super) const MOVE_TIME_WRITE: u8 = 1;
    pub(super) const MOVE_TIME_READ: u8 = 2;
    pub(super) const MOVE_TIME_WAIT_WRITE: u8 = 7;
    pub(super) const MOVE_TIME_WAIT_READ: u8 = 8;
    pub(super) const MOVE_START: u8 = 11;
    pub(super) const MOVE_STOP: u8 = 12;
    pub(super) const ID_WRITE: u8 = 13;
    pub(super) const ID_READ: u8 = 14;
    pub(super) const ANGLE_OFFSET_ADJUST: u8 = 17;
    pub(super) const ANGLE_OFFSET_WRITE: u8 = 18;
    pub(super) const ANGLE_OFFSET_READ: u8 = 19;
    pub(super) const ANGLE_LIMIT_WRITE: u8 = 20;
    pub(super) const ANGLE_LIMIT_READ: u8 = 21;
    pub(super) const VIN_LIMIT_WRITE: u8 = 22;
    pub(super) const VIN_LIMIT_READ: u8 = 23;
    pub(super) const TEMP_MAX_LIMIT_WRITE: u8 = 24;
    pub(super) const TEMP_MAX_LIMIT_READ: u8 = 25;
    pub(super) const TEMP_READ: u8 = 26;
    pub(super) const VIN_READ: u8 = 27;
    pub(super) const POS_READ: u8 = 28;
    pub(super) const OR_MOTOR_MODE_WRITE: u8 = 29;
    pub(super) const OR_MOTOR_MODE_READ: u8 = 30;
    pub(super) const LOAD_OR_UNLOAD_WRITE: u8 = 31;
    pub(super) const LOAD_OR_UNLOAD_READ: u8 = 32;
    pub(super) const LED_CTRL_WRITE: u8 = 33;
    pub(super) const LED_CTRL_READ: u8 = 34;
    pub(super) const LED_ERROR_WRITE: u8 = 35;
    pub(super) const LED_ERROR_READ: u8 = 36;
}

/// One simulated LX-16A.
#[derive(Debug, Clone)]
pub struct Lx16aServo {
    /// Its horn, in 0.24° units.
    pub servo: Servo,
    /// The last SERVO_MOVE_TIME_WRITE: position, time.
    pub last_move: (u16, u16),
    /// A SERVO_MOVE_TIME_WAIT_WRITE waiting for SERVO_MOVE_START.
    pub waiting: Option<(u16, u16)>,
    /// Angle offset, −125 to 125 (in effect), and as kept.
    pub offset: (i8, i8),
    /// Angle limits, 0–1000.
    pub angle_limits: (u16, u16),
    /// Input voltage limits, mV.
    pub vin_limits: (u16, u16),
    /// Temperature limit, °C.
    pub temp_limit: u8,
    /// Motor mode and its speed (−1000 to 1000); `None` in servo mode.
    pub motor: Option<i16>,
    /// LED off (SERVO_LED_CTRL 1).
    pub led_off: bool,
    /// Which faults light the LED (bits: temperature, voltage, stall).
    pub led_error: u8,
}

impl Default for Lx16aServo {
    fn default() -> Self {
        let mut servo = Servo::new(500.0);
        servo.known = true;
        Lx16aServo {
            servo,
            last_move: (500, 0),
            waiting: None,
            offset: (0, 0),
            angle_limits: (0, 1000),
            vin_limits: (4500, 12000),
            temp_limit: 85,
            motor: None,
            led_off: false,
            led_error: 7,
        }
    }
}

impl Lx16aServo {
    /// Moves to `pos` in `time_ms`, no faster than it can.
    fn go(&mut self, t: f64, pos: u16, time_ms: u16) {
        let (lo, hi) = self.angle_limits;
        let to = f64::from(pos.clamp(lo, hi));
        let d = (to - self.servo.pos(t)).abs();
        let dur = (f64::from(time_ms) / 1000.0).max(d / PHYSICS.speed);
        self.servo.torque = true;
        self.servo.linear(t, to, dur);
    }

    /// Position as SERVO_POS_READ reports it.
    fn position(&self, t: f64) -> i16 {
        let p = self.servo.pos(t);
        let p = if self.motor.is_some() {
            p.rem_euclid(1500.0)
        } else {
            p
        };
        p.round().clamp(-32768.0, 32767.0) as i16
    }
}

/// A bus of simulated LX-16As.
pub struct Lx16aBus {
    /// Whether the line runs at the servos' one rate, 115 200 baud.
    hears: bool,
    dec: lx16a::Decoder,
    /// Its servos by ID.
    pub servos: BTreeMap<u8, Lx16aServo>,
}

impl Lx16aBus {
    /// One servo at factory settings at each of `setup.ids`.
    pub fn new(setup: &Setup) -> Self {
        let servo = |id| {
            let mut s = Lx16aServo::default();
            s.servo.instant = setup.instant;
            if let Some(&p) = setup.start.get(&id) {
                s.servo.track = crate::device::Track::At(p);
            }
            (id, s)
        };
        Lx16aBus {
            hears: true,
            dec: lx16a::Decoder::new(),
            servos: setup.ids.iter().map(|&id| servo(id)).collect(),
        }
    }
}

impl Device for Lx16aBus {
    fn line(&mut self, baud: u32) {
        self.hears = baud == 115_200;
    }

    /// The LX-16A has no fault register: an overload (locked rotor) or
    /// an overheat unloads the motor (LOAD_OR_UNLOAD_READ 0), an overheat
    /// reads 90 °C and a voltage fault half its nominal 7.4 V, past the
    /// limits SERVO_TEMP_MAX_LIMIT and SERVO_VIN_LIMIT read.
    fn fault(&mut self, t: f64, id: u8, fault: Fault) -> Result<(), String> {
        let s = self
            .servos
            .get_mut(&id)
            .ok_or_else(|| format!("no servo at ID {id}"))?;
        s.servo.set_fault(fault, &PHYSICS);
        if fault != Fault::Voltage {
            s.servo.torque_off(t);
        }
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
        if !self.hears {
            // At another rate the servos hear noise: nothing decodes.
            return;
        }
        match self.dec.push_frame(byte) {
            Some(Ok(f)) => self.frame(t, &f, bus, reply),
            Some(Err(e)) => bus.reject(t, e),
            None => {}
        }
    }
}

fn word(p: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([
        p.get(i).copied().unwrap_or(0),
        p.get(i + 1).copied().unwrap_or(0),
    ])
}

fn two_words(a: u16, b: u16) -> [u8; 4] {
    let ([a0, a1], [b0, b1]) = (a.to_le_bytes(), b.to_le_bytes());
    [a0, a1, b0, b1]
}

impl Lx16aBus {
    fn frame(&mut self, t: f64, f: &Frame, bus: &mut Bus, reply: &mut Reply) {
        let p = f.params();
        let ids: Vec<u8> = if f.id == lx16a::BROADCAST {
            self.servos.keys().copied().collect()
        } else if self.servos.contains_key(&f.id) {
            vec![f.id]
        } else {
            bus.rec(t, "no_servo", f.id, f.command, "");
            return;
        };
        // Reads to the broadcast ID: only a lone servo can answer.
        let answer = f.id != lx16a::BROADCAST || ids.len() == 1;
        for id in ids {
            let Some(s) = self.servos.get_mut(&id) else {
                continue;
            };
            let mut send = |data: &[u8]| {
                if answer && let Ok(fr) = Frame::new(id, f.command, data) {
                    let _ = super::super::append::<16>(reply, |buf| fr.encode(buf));
                }
            };
            let (len, c) = (p.len(), f.command);
            let mut new_id = None;
            let name = match (c, len) {
                (cmd::MOVE_TIME_WRITE, 4) => {
                    let (pos, time) = (word(p, 0), word(p, 2));
                    bus.rec(t, "move_time_write", id, pos, time);
                    if pos <= 1000 && time <= 30_000 && s.motor.is_none() {
                        s.last_move = (pos, time);
                        s.go(t, pos, time);
                    }
                    None
                }
                (cmd::MOVE_TIME_WAIT_WRITE, 4) => {
                    let (pos, time) = (word(p, 0), word(p, 2));
                    if pos <= 1000 && time <= 30_000 {
                        s.waiting = Some((pos, time));
                    }
                    Some("move_time_wait_write")
                }
                (cmd::MOVE_START, 0) => {
                    if let Some((pos, time)) = s.waiting.take()
                        && s.motor.is_none()
                    {
                        s.last_move = (pos, time);
                        s.go(t, pos, time);
                    }
                    Some("move_start")
                }
                (cmd::MOVE_STOP, 0) => {
                    s.servo.halt(t);
                    Some("move_stop")
                }
                (cmd::ID_WRITE, 1) => {
                    new_id = p.first().copied().filter(|&n| n <= 253);
                    Some("id_write")
                }
                (cmd::ANGLE_OFFSET_ADJUST, 1) => {
                    let o = p.first().copied().unwrap_or(0) as i8;
                    if (-125..=125).contains(&o) {
                        s.offset.0 = o;
                    }
                    Some("angle_offset_adjust")
                }
                (cmd::ANGLE_OFFSET_WRITE, 0) => {
                    s.offset.1 = s.offset.0;
                    Some("angle_offset_write")
                }
                (cmd::ANGLE_LIMIT_WRITE, 4) => {
                    let (lo, hi) = (word(p, 0), word(p, 2));
                    if lo < hi && hi <= 1000 {
                        s.angle_limits = (lo, hi);
                    }
                    Some("angle_limit_write")
                }
                (cmd::VIN_LIMIT_WRITE, 4) => {
                    let (lo, hi) = (word(p, 0), word(p, 2));
                    if lo < hi && lo >= 4500 && hi <= 12_000 {
                        s.vin_limits = (lo, hi);
                    }
                    Some("vin_limit_write")
                }
                (cmd::TEMP_MAX_LIMIT_WRITE, 1) => {
                    if let Some(&v) = p.first().filter(|&&v| (50..=100).contains(&v)) {
                        s.temp_limit = v;
                    }
                    Some("temp_max_limit_write")
                }
                (cmd::OR_MOTOR_MODE_WRITE, 4) => {
                    let (mode, speed) = (p.first().copied(), word(p, 2) as i16);
                    match mode {
                        Some(0) => {
                            s.motor = None;
                            s.servo.halt(t);
                        }
                        Some(1) if (-1000..=1000).contains(&speed) => {
                            s.motor = Some(speed);
                            let v = f64::from(speed) / 1000.0 * PHYSICS.speed;
                            let here = s.servo.pos(t);
                            s.servo.torque = true;
                            if v == 0.0 {
                                s.servo.halt(t);
                            } else {
                                let far = here + v.signum() * 1e9;
                                s.servo.linear(t, far, 1e9 / v.abs());
                            }
                        }
                        _ => {}
                    }
                    Some("or_motor_mode_write")
                }
                (cmd::LOAD_OR_UNLOAD_WRITE, 1) => {
                    let on = p.first().copied();
                    bus.rec(t, "load_or_unload", id, on.unwrap_or(0), "");
                    match on {
                        Some(1) => s.servo.torque = true,
                        Some(0) => {
                            s.servo.torque_off(t);
                        }
                        _ => {}
                    }
                    None
                }
                (cmd::LED_CTRL_WRITE, 1) => {
                    if let Some(&v) = p.first().filter(|&&v| v <= 1) {
                        s.led_off = v == 1;
                    }
                    Some("led_ctrl_write")
                }
                (cmd::LED_ERROR_WRITE, 1) => {
                    if let Some(&v) = p.first().filter(|&&v| v <= 7) {
                        s.led_error = v;
                    }
                    Some("led_error_write")
                }
                // Reads: the same command with the reply's parameters.
                (cmd::MOVE_TIME_READ, 0) => {
                    send(&two_words(s.last_move.0, s.last_move.1));
                    Some("move_time_read")
                }
                (cmd::MOVE_TIME_WAIT_READ, 0) => {
                    let (a, b) = s.waiting.unwrap_or((0, 0));
                    send(&two_words(a, b));
                    Some("move_time_wait_read")
                }
                (cmd::ID_READ, 0) => {
                    send(&[id]);
                    Some("id_read")
                }
                (cmd::ANGLE_OFFSET_READ, 0) => {
                    send(&[s.offset.0 as u8]);
                    Some("angle_offset_read")
                }
                (cmd::ANGLE_LIMIT_READ, 0) => {
                    send(&two_words(s.angle_limits.0, s.angle_limits.1));
                    Some("angle_limit_read")
                }
                (cmd::VIN_LIMIT_READ, 0) => {
                    send(&two_words(s.vin_limits.0, s.vin_limits.1));
                    Some("vin_limit_read")
                }
                (cmd::TEMP_MAX_LIMIT_READ, 0) => {
                    send(&[s.temp_limit]);
                    Some("temp_max_limit_read")
                }
                (cmd::TEMP_READ, 0) => {
                    send(&[PHYSICS.temperature(&s.servo, t).round() as u8]);
                    Some("temp_read")
                }
                (cmd::VIN_READ, 0) => {
                    let mv = (PHYSICS.volts(&s.servo, t) * 1000.0).round() as u16;
                    send(&mv.to_le_bytes());
                    Some("vin_read")
                }
                (cmd::POS_READ, 0) => {
                    let pos = s.position(t);
                    bus.rec(t, "pos_read", id, pos, "");
                    send(&pos.to_le_bytes());
                    None
                }
                (cmd::OR_MOTOR_MODE_READ, 0) => {
                    let (mode, speed) = s.motor.map_or((0, 0), |v| (1, v));
                    let [a, b] = speed.to_le_bytes();
                    send(&[mode, 0, a, b]);
                    Some("or_motor_mode_read")
                }
                (cmd::LOAD_OR_UNLOAD_READ, 0) => {
                    send(&[u8::from(s.servo.torque)]);
                    Some("load_or_unload_read")
                }
                (cmd::LED_CTRL_READ, 0) => {
                    send(&[u8::from(s.led_off)]);
                    Some("led_ctrl_read")
                }
                (cmd::LED_ERROR_READ, 0) => {
                    send(&[s.led_error]);
                    Some("led_error_read")
                }
                _ => {
                    bus.rec(t, "command", id, c, "unknown or bad length: no answer");
                    None
                }
            };
            if let Some(name) = name {
                bus.rec(t, name, id, "", "");
            }
            if let Some(n) = new_id {
                crate::device::rekey(&mut self.servos, id, n);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u8, command: u8, params: &[u8]) -> Vec<u8> {
        let mut b = [0u8; 16];
        let n = Frame::new(id, command, params)
            .unwrap()
            .encode(&mut b)
            .unwrap();
        b[..n].to_vec()
    }

    fn feed(dev: &mut Lx16aBus, t: f64, bytes: &[u8]) -> Vec<u8> {
        let mut bus = Bus::new(None).unwrap();
        let mut reply = Reply::default();
        for &b in bytes {
            dev.receive(t, b, &mut bus, &mut reply);
        }
        reply.to_vec()
    }

    #[test]
    fn reads_answer_with_their_own_command_and_moves_take_their_time() {
        let mut dev = Lx16aBus::new(&Setup {
            ids: vec![1],
            instant: false,
            ..Default::default()
        });
        // SERVO_TEMP_READ: 55 55 01 04 1A 1C ~(01+04+1A+1C)=0xC4.
        assert_eq!(
            feed(&mut dev, 0.0, &frame(1, 26, &[])),
            [0x55, 0x55, 1, 4, 26, 28, 0xC4]
        );
        assert!(feed(&mut dev, 0.0, &frame(2, 26, &[])).is_empty());
        // To 1000 in 1000 ms: linear, halfway at 750.
        feed(&mut dev, 0.0, &frame(1, 1, &[0xE8, 0x03, 0xE8, 0x03]));
        let pos = |dev: &mut Lx16aBus, t: f64| {
            let r = feed(dev, t, &frame(1, 28, &[]));
            i16::from_le_bytes([r[5], r[6]])
        };
        assert_eq!(pos(&mut dev, 0.5), 750);
        assert_eq!(pos(&mut dev, 1.0), 1000);
        // Back to 500 in 0 ms: no faster than 1562.5 units/s, 0.32 s.
        feed(&mut dev, 2.0, &frame(1, 1, &[0xF4, 0x01, 0, 0]));
        assert_eq!(pos(&mut dev, 2.16), 750);
        assert_eq!(pos(&mut dev, 2.32), 500);
        // Angle limits out of order are ignored; in order, kept.
        feed(&mut dev, 3.0, &frame(1, 20, &[0xE8, 0x03, 0, 0]));
        assert_eq!(
            feed(&mut dev, 3.0, &frame(1, 21, &[])),
            frame(1, 21, &[0, 0, 0xE8, 0x03])
        );
    }
}
