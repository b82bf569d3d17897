//! Simulated controllers: decode what a host sends with the core's
//! decoders, move each servo as the real controller would, answer queries,
//! and record every decoded command with its receive time.
//!
//! How each one moves a servo:
//! - Maestro: toward the target under its speed (0.25 µs per 10 ms) and
//!   acceleration (0.25 µs per 10 ms per 80 ms) limits, planned with the
//!   core's time-optimal retargeting from the current position and
//!   velocity; 0 means unlimited. Go Home sends every channel to 1500 µs.
//! - SSC-32: linearly, over `T` ms for a group or at `S` µs/s (the slower),
//!   at once when neither is given or the servo had no position yet.
//! - Dynamixel (X series, any ID 0–252): toward Goal Position at Profile
//!   Velocity (0.229 rpm units, 4096 ticks a turn; 0 = at once), only with
//!   torque enabled; Present Position reads back the simulated position.
//! - LX-16A: linearly to the target over the move time; starts at 500.
//! - Feetech: at once.

use crate::motion::Protocol;
use anyhow::{Context, Result};
use serialport::SerialPort;
use servoease::proto::{dynamixel, feetech, lx16a, maestro, ssc32};
use servoease::{Limits, Profile, TimeOptimal};
use std::collections::{BTreeMap, VecDeque};
use std::io::{ErrorKind, Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How a simulated servo gets to its target.
#[derive(Debug, Clone)]
enum Track {
    At(f64),
    Linear {
        from: f64,
        to: f64,
        t0: f64,
        dur: f64,
    },
    Planned {
        t0: f64,
        mv: TimeOptimal<f64>,
    },
}

impl Track {
    fn sample(&self, t: f64) -> (f64, f64) {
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

    fn moving(&self, t: f64) -> bool {
        match self {
            Track::At(_) => false,
            Track::Linear { t0, dur, .. } => t < t0 + dur,
            Track::Planned { t0, mv } => t < t0 + mv.duration(),
        }
    }
}

#[derive(Debug, Clone)]
struct Servo {
    track: Track,
    known: bool,
    speed: f64,
    accel: f64,
    torque: bool,
}

impl Servo {
    fn new(p: f64) -> Self {
        Servo {
            track: Track::At(p),
            known: false,
            speed: 0.0,
            accel: 0.0,
            torque: false,
        }
    }

    fn pos(&self, t: f64) -> f64 {
        self.track.sample(t).0
    }

    /// Toward `target` under speed/accel limits (units/s, units/s²; 0 =
    /// unlimited), from where and how fast it is now.
    fn retarget(&mut self, t: f64, target: f64) {
        let (p, v) = self.track.sample(t);
        self.known = true;
        if self.speed <= 0.0 && self.accel <= 0.0 {
            self.track = Track::At(target);
            return;
        }
        let vmax = if self.speed > 0.0 { self.speed } else { 1e12 };
        let amax = if self.accel > 0.0 { self.accel } else { 1e12 };
        self.track =
            match Limits::new(vmax, amax).and_then(|l| TimeOptimal::retarget(p, v, target, l)) {
                Ok(mv) => Track::Planned { t0: t, mv },
                Err(_) => Track::At(target),
            };
    }

    fn linear(&mut self, t: f64, target: f64, dur: f64) {
        let (p, _) = self.track.sample(t);
        self.track = if self.known && dur > 0.0 {
            Track::Linear {
                from: p,
                to: target,
                t0: t,
                dur,
            }
        } else {
            Track::At(target)
        };
        self.known = true;
    }
}

enum Dec {
    Maestro(maestro::Decoder),
    Ssc32(ssc32::Decoder),
    Dynamixel(dynamixel::Decoder),
    Lx16a(lx16a::Decoder),
    Feetech(feetech::Decoder),
}

/// What a simulated controller is: its protocol and options, and the
/// serial line it sits on.
#[derive(Debug, Clone, PartialEq)]
pub struct Device {
    /// The protocol.
    pub protocol: Protocol,
    /// Maestro: commands carry CRC-7 bytes.
    pub maestro_crc: bool,
    /// Feetech: SCS byte order (big-endian) rather than STS.
    pub feetech_scs: bool,
    /// The line's baud rate: bytes arrive and replies leave at 10 bits a
    /// byte at this rate (a pseudo-terminal has no speed of its own).
    pub baud: u32,
    /// How long the device waits before it answers.
    pub reply_delay: Duration,
}

impl Device {
    /// A device of `protocol` with its defaults: default baud rate and reply
    /// delay, no CRC, STS series.
    pub fn new(protocol: Protocol) -> Self {
        Device {
            protocol,
            maestro_crc: false,
            feetech_scs: false,
            baud: protocol.default_baud(),
            reply_delay: protocol.reply_delay(),
        }
    }

    /// The device a motion file's controller describes.
    pub fn of(ctl: &crate::motion::Controller, _axes: &[crate::motion::Axis]) -> Self {
        Device {
            maestro_crc: ctl.maestro_crc,
            feetech_scs: ctl.feetech_scs,
            baud: ctl.baud,
            ..Device::new(ctl.protocol)
        }
    }

    /// Seconds one byte takes on the line.
    fn byte_time(&self) -> f64 {
        10.0 / f64::from(self.baud.max(1))
    }

    fn series(&self) -> feetech::Series {
        if self.feetech_scs {
            feetech::Series::Scs
        } else {
            feetech::Series::Sts
        }
    }
}

/// One simulated controller.
pub struct Sim {
    device: Device,
    dec: Dec,
    servos: BTreeMap<u8, Servo>,
    maestro_errors: u16,
    record: Option<csv::Writer<std::fs::File>>,
    t0: Instant,
    /// Decoded commands so far.
    pub commands: u64,
    /// Frames rejected as malformed.
    pub rejected: u64,
    /// Say each rejected frame on stderr (the first few), as it happens.
    pub tell_rejections: bool,
}

/// How many rejected frames [`Sim::tell_rejections`] names one by one.
pub const REJECTIONS_TOLD: u64 = 20;

impl Sim {
    /// A simulator of `device`; `record` writes every decoded command to a
    /// CSV file.
    ///
    /// # Errors
    /// If the record file cannot be created.
    pub fn new(device: Device, record: Option<&Path>) -> Result<Self> {
        let dec = match device.protocol {
            Protocol::Maestro => Dec::Maestro(maestro::Decoder::new(device.maestro_crc)),
            Protocol::Ssc32 => Dec::Ssc32(ssc32::Decoder::new()),
            Protocol::Dynamixel => Dec::Dynamixel(dynamixel::Decoder::new()),
            Protocol::Lx16a => Dec::Lx16a(lx16a::Decoder::new()),
            Protocol::Feetech => Dec::Feetech(feetech::Decoder::new()),
        };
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
        Ok(Sim {
            device,
            dec,
            servos: BTreeMap::new(),
            maestro_errors: 0,
            record,
            t0: Instant::now(),
            commands: 0,
            rejected: 0,
            tell_rejections: false,
        })
    }

    /// The device simulated.
    pub fn device(&self) -> &Device {
        &self.device
    }

    fn now(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// Seconds from the simulator's start to `at`.
    fn since(&self, at: Instant) -> f64 {
        at.saturating_duration_since(self.t0).as_secs_f64()
    }

    fn rec(
        &mut self,
        t: f64,
        cmd: &str,
        id: impl ToString,
        value: impl ToString,
        arg: impl ToString,
    ) {
        self.commands += 1;
        if let Some(w) = self.record.as_mut() {
            let _ = w.write_record([
                format!("{t:.6}"),
                cmd.to_string(),
                id.to_string(),
                value.to_string(),
                arg.to_string(),
            ]);
            let _ = w.flush();
        }
    }

    fn servo(&mut self, id: u8, start: f64) -> &mut Servo {
        self.servos.entry(id).or_insert_with(|| Servo::new(start))
    }

    /// Feeds bytes received now; returns the reply bytes to send back.
    pub fn receive(&mut self, bytes: &[u8]) -> Vec<u8> {
        let t = self.now();
        let mut reply = Vec::new();
        for &b in bytes {
            self.receive_at(t, b, &mut reply);
        }
        reply
    }

    /// Feeds one byte that finished arriving at `t` (seconds since the
    /// simulator started), appending any reply.
    pub fn receive_at(&mut self, t: f64, b: u8, reply: &mut Vec<u8>) {
        {
            match &mut self.dec {
                Dec::Maestro(d) => {
                    let mut r = d.push(b);
                    while let Some(res) = r {
                        match res {
                            Ok(m) => self.maestro(t, m, reply),
                            Err(e) => self.reject(t, e),
                        }
                        r = match &mut self.dec {
                            Dec::Maestro(d) => d.poll(),
                            _ => None,
                        };
                    }
                }
                Dec::Ssc32(d) => match d.push(b) {
                    Some(Ok(c)) => self.ssc32(t, c, reply),
                    Some(Err(e)) => self.reject(t, e),
                    None => {}
                },
                Dec::Dynamixel(d) => match d.push(b) {
                    Some(Ok(p)) => self.dynamixel(t, p, reply),
                    Some(Err(e)) => self.reject(t, e),
                    None => {}
                },
                Dec::Lx16a(d) => match d.push(b) {
                    Some(Ok((id, m))) => self.lx16a(t, id, m, reply),
                    Some(Err(e)) => self.reject(t, e),
                    None => {}
                },
                Dec::Feetech(d) => match d.push(b) {
                    Some(Ok(p)) => self.feetech(t, p),
                    Some(Err(e)) => self.reject(t, e),
                    None => {}
                },
            }
        }
    }

    fn reject(&mut self, t: f64, e: servoease::proto::Error) {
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
        // Maestro error register bit 4: serial protocol error.
        self.maestro_errors |= 1 << 4;
        self.rec(t, "rejected", "", "", e);
    }

    fn maestro(&mut self, t: f64, m: maestro::Received, reply: &mut Vec<u8>) {
        let maestro::Received::Command { command, .. } = m else {
            if let maestro::Received::MiniSsc { channel, target } = m {
                self.rec(t, "mini_ssc", channel, target, "");
            }
            return;
        };
        match command {
            maestro::Command::SetTarget { channel, target } => {
                self.rec(t, "set_target", channel, target, "");
                self.servo(channel, 0.0).retarget(t, f64::from(target));
            }
            maestro::Command::SetMultipleTargets { first, targets } => {
                for (k, &target) in targets.iter().enumerate() {
                    let ch = first.saturating_add(k as u8);
                    self.rec(t, "set_target", ch, target, "multiple");
                    self.servo(ch, 0.0).retarget(t, f64::from(target));
                }
            }
            maestro::Command::SetSpeed { channel, speed } => {
                self.rec(t, "set_speed", channel, speed, "");
                self.servo(channel, 0.0).speed = f64::from(speed) * 100.0;
            }
            maestro::Command::SetAcceleration {
                channel,
                acceleration,
            } => {
                self.rec(t, "set_acceleration", channel, acceleration, "");
                self.servo(channel, 0.0).accel = f64::from(acceleration) * 1250.0;
            }
            maestro::Command::GetPosition { channel } => {
                let p = self.servo(channel, 0.0).pos(t).round().clamp(0.0, 65535.0) as u16;
                self.rec(t, "get_position", channel, p, "");
                reply.extend_from_slice(&p.to_le_bytes());
            }
            maestro::Command::GetMovingState => {
                let moving = self.servos.values().any(|s| s.track.moving(t));
                self.rec(t, "get_moving_state", "", u8::from(moving), "");
                reply.push(u8::from(moving));
            }
            maestro::Command::GetErrors => {
                let e = self.maestro_errors;
                self.maestro_errors = 0;
                self.rec(t, "get_errors", "", e, "");
                reply.extend_from_slice(&e.to_le_bytes());
            }
            maestro::Command::GoHome => {
                self.rec(t, "go_home", "", "", "");
                let ids: Vec<u8> = self.servos.keys().copied().collect();
                for id in ids {
                    self.servo(id, 0.0).retarget(t, 6000.0);
                }
            }
            _ => {}
        }
    }

    fn ssc32(&mut self, t: f64, c: ssc32::Command, reply: &mut Vec<u8>) {
        match c {
            ssc32::Command::Move { servos, time_ms } => {
                for s in &servos {
                    let target = f64::from(s.pulse_us);
                    let here = self.servo(s.channel, target).pos(t);
                    let by_time = time_ms.map_or(0.0, |ms| f64::from(ms) / 1000.0);
                    let by_speed = s
                        .speed
                        .filter(|&v| v > 0)
                        .map_or(0.0, |v| (target - here).abs() / f64::from(v));
                    self.rec(
                        t,
                        "move",
                        s.channel,
                        s.pulse_us,
                        time_ms.map_or(String::new(), |m| m.to_string()),
                    );
                    self.servo(s.channel, target)
                        .linear(t, target, by_time.max(by_speed));
                }
            }
            ssc32::Command::QueryMovement => {
                let moving = self.servos.values().any(|s| s.track.moving(t));
                self.rec(t, "query_movement", "", u8::from(moving), "");
                reply.push(if moving { b'+' } else { b'.' });
            }
            ssc32::Command::QueryPulse(chs) => {
                for ch in chs {
                    let p = self.servo(ch, 1500.0).pos(t).round().clamp(0.0, 2550.0) as u16;
                    self.rec(t, "query_pulse", ch, p, "");
                    reply.push(ssc32::pulse_reply(p));
                }
            }
        }
    }

    fn dyn_status(&self, id: u8, data: &[u8], reply: &mut Vec<u8>) {
        if let Ok(p) = dynamixel::Packet::status(id, 0, data) {
            let mut buf = [0u8; 600];
            if let Ok(n) = dynamixel::encode(&p, &mut buf) {
                reply.extend_from_slice(buf.get(..n).unwrap_or(&[]));
            }
        }
    }

    fn dyn_write(&mut self, t: f64, id: u8, addr: u16, data: &[u8]) {
        let word = |d: &[u8]| <[u8; 4]>::try_from(d).map(u32::from_le_bytes).ok();
        match (addr, data.len()) {
            (dynamixel::TORQUE_ENABLE, 1) => {
                let on = data.first() == Some(&1);
                self.rec(t, "torque_enable", id, u8::from(on), "");
                self.servo(id, 2048.0).torque = on;
            }
            (dynamixel::PROFILE_VELOCITY, 4) => {
                let v = word(data).unwrap_or(0);
                self.rec(t, "profile_velocity", id, v, "");
                // 0.229 rpm per unit, 4096 ticks a turn.
                self.servo(id, 2048.0).speed = f64::from(v) * 0.229 * 4096.0 / 60.0;
            }
            (dynamixel::GOAL_POSITION, 4) => {
                let g = word(data).unwrap_or(0) as i32;
                self.rec(t, "goal_position", id, g, "");
                let s = self.servo(id, 2048.0);
                if s.torque {
                    s.retarget(t, f64::from(g));
                }
            }
            _ => self.rec(t, "write", id, addr, format!("{} bytes", data.len())),
        }
    }

    fn dynamixel(&mut self, t: f64, p: dynamixel::Packet, reply: &mut Vec<u8>) {
        let id = p.id;
        let pres = |s: &mut Self, id: u8| -> [u8; 4] {
            (s.servo(id, 2048.0).pos(t).round() as i32).to_le_bytes()
        };
        match p.instruction {
            dynamixel::inst::PING => {
                self.rec(t, "ping", id, "", "");
                if id != dynamixel::BROADCAST {
                    // XL430-W250: model number 1060, firmware 46.
                    self.dyn_status(id, &[0x24, 0x04, 46], reply);
                }
            }
            dynamixel::inst::WRITE => {
                let (Some(&a0), Some(&a1)) = (p.params.first(), p.params.get(1)) else {
                    return self.reject(t, servoease::proto::Error::Malformed);
                };
                let data = p.params.get(2..).unwrap_or(&[]).to_vec();
                self.dyn_write(t, id, u16::from_le_bytes([a0, a1]), &data);
                if id != dynamixel::BROADCAST {
                    self.dyn_status(id, &[], reply);
                }
            }
            dynamixel::inst::READ => {
                if let Some((dynamixel::PRESENT_POSITION, 4)) = p.address_length() {
                    let d = pres(self, id);
                    self.rec(t, "read_position", id, i32::from_le_bytes(d), "");
                    self.dyn_status(id, &d, reply);
                } else {
                    self.rec(t, "read", id, "", "unsupported address");
                }
            }
            dynamixel::inst::SYNC_WRITE => {
                let Some((addr, len)) = p.address_length() else {
                    return self.reject(t, servoease::proto::Error::Malformed);
                };
                let blocks: Vec<Vec<u8>> = p
                    .params
                    .get(4..)
                    .unwrap_or(&[])
                    .chunks(usize::from(len) + 1)
                    .map(<[u8]>::to_vec)
                    .collect();
                for b in blocks {
                    if let Some((&id, data)) = b.split_first() {
                        self.dyn_write(t, id, addr, data);
                    }
                }
            }
            dynamixel::inst::SYNC_READ => {
                if let Some((dynamixel::PRESENT_POSITION, 4)) = p.address_length() {
                    let ids = p.params.get(4..).unwrap_or(&[]).to_vec();
                    for id in ids {
                        let d = pres(self, id);
                        self.rec(t, "read_position", id, i32::from_le_bytes(d), "sync");
                        self.dyn_status(id, &d, reply);
                    }
                }
            }
            other => self.rec(t, "instruction", id, other, "unsupported"),
        }
    }

    fn lx16a(&mut self, t: f64, id: u8, m: lx16a::Message, reply: &mut Vec<u8>) {
        match m {
            lx16a::Message::MoveTimeWrite { position, time_ms } => {
                self.rec(t, "move_time_write", id, position, time_ms);
                let s = self.servo(id, 500.0);
                s.known = true;
                s.linear(
                    t,
                    f64::from(position.min(1000)),
                    f64::from(time_ms) / 1000.0,
                );
            }
            lx16a::Message::PosRead => {
                let p = self.servo(id, 500.0).pos(t).round() as i16;
                self.rec(t, "pos_read", id, p, "");
                let mut buf = [0u8; 16];
                if let Ok(n) = lx16a::encode(id, &lx16a::Message::PosReply(p), &mut buf) {
                    reply.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                }
            }
            lx16a::Message::LoadOrUnload(on) => {
                self.rec(t, "load_or_unload", id, u8::from(on), "");
                self.servo(id, 500.0).torque = on;
            }
            lx16a::Message::PosReply(_) => {
                self.rec(t, "pos_reply", id, "", "unexpected from a host")
            }
            _ => {}
        }
    }

    fn feetech(&mut self, t: f64, p: feetech::Packet) {
        if let Some(goals) = p.goals(self.device.series()) {
            let goals: Vec<(u8, u16)> = goals.collect();
            for (id, g) in goals {
                self.rec(t, "goal_position", id, g, "");
                self.servo(id, 2048.0).track = Track::At(f64::from(g));
            }
        } else if p.instruction == feetech::SYNC_WRITE && p.params.first() == Some(&0x28) {
            let pairs: Vec<(u8, u8)> = p
                .params
                .get(2..)
                .unwrap_or(&[])
                .chunks_exact(2)
                .map(|c| {
                    (
                        c.first().copied().unwrap_or(0),
                        c.get(1).copied().unwrap_or(0),
                    )
                })
                .collect();
            for (id, on) in pairs {
                self.rec(t, "torque_enable", id, on, "");
            }
        } else {
            self.rec(t, "instruction", p.id, p.instruction, "unsupported");
        }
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
    fn new(d: &Device) -> Self {
        let now = Instant::now();
        Line {
            byte: Duration::from_secs_f64(d.byte_time()),
            delay: d.reply_delay,
            half_duplex: d.protocol.half_duplex(),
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
        let mut reply = Vec::new();
        while let Some(&(due, b)) = self.inbox.front() {
            if due > now {
                break;
            }
            self.inbox.pop_front();
            sim.receive_at(sim.since(due), b, &mut reply);
            if !reply.is_empty() {
                let start = (due + self.delay).max(self.tx_free);
                let end = start + self.byte * reply.len() as u32;
                self.tx_free = end;
                if self.half_duplex {
                    self.rx_free = self.rx_free.max(end);
                }
                self.outbox.push_back((end, std::mem::take(&mut reply)));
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
    let mut line = Line::new(sim.device());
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
                drain(port, line);
                return Ok(());
            }
        }
        let out = line.run(sim, Instant::now());
        if !out.is_empty() {
            port.write_all(&out)?;
            port.flush()?;
        }
    }
    Ok(())
}

/// Reads what is still queued on the master after the client hung up.
fn drain(port: &mut serialport::TTYPort, line: &mut Line) {
    use std::os::fd::AsRawFd;
    let fd = port.as_raw_fd();
    let mut buf = [0u8; 4096];
    // Only while bytes are queued, so the blocking read cannot wait.
    while port.bytes_to_read().is_ok_and(|n| n > 0) {
        match nix::unistd::read(fd, &mut buf) {
            Ok(n) if n > 0 => line.arrive(Instant::now(), buf.get(..n).unwrap_or(&[])),
            _ => break,
        }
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
    /// Starts a simulator of `device` on a new pseudo-terminal.
    ///
    /// # Errors
    /// If no pseudo-terminal can be opened.
    pub fn start(device: Device, record: Option<&Path>) -> Result<Self> {
        let (mut master, slave) =
            serialport::TTYPort::pair().context("opening a pseudo-terminal pair")?;
        let path = slave
            .name()
            .context("the pseudo-terminal has no device path")?;
        // The client opens the device by path, exactly as a real port; the
        // pair's own handle would hold it exclusively.
        drop(slave);
        let mut sim = Sim::new(device, record)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::spawn(move || {
            serve(&mut sim, &mut master, &flag)?;
            Ok((sim.commands, sim.rejected))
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
