//! Lynxmotion SSC-32 / SSC-32U: one group move a tick (`#<ch>P<µs>…T<ms>`,
//! the tick as its time), `QP` for `--verify`; the protocol has no command
//! that switches outputs off.
//!
//! The simulated SSC-32U has 32 channels. It moves a group of servos
//! linearly so that all arrive together, over `T` ms or as each one's `S`
//! µs/s allows (the slowest), at once when neither is given or a channel
//! had no pulse yet; `Q` says whether anything moves (`+`/`.`), `QP` gives
//! each pulse in tens of µs, `VER` the firmware version.

use super::{Info, Options, Protocol, RawReplies, Replies, append, fit};
use crate::device::{Bus, Device, Reply};
use crate::error::MotionError;
use anyhow::{Result, anyhow};
use servoease::proto::Decoder as _;
use servoease::proto::ssc32::{self, Command, ServoMove};
use std::time::Duration;

/// The SSC-32's facts: 2400, 9600, 38400 (SSC-32 jumpers), 57600 and
/// 115200 (SSC-32U).
pub const INFO: Info = Info {
    name: "ssc32",
    aliases: &["ssc-32"],
    keys: &[],
    bauds: super::Bauds::List(&[2400, 9600, 38_400, 57_600, 115_200]),
    default_baud: 115_200,
    reply_delay: Duration::ZERO,
    half_duplex: false,
    max_channel: 31,
    bus: false,
};

/// A configured SSC-32 (it has no options).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ssc32;

/// An SSC-32: no options of its own.
///
/// # Errors
/// None; the signature is the registry's.
pub fn configure(_o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    Ok(Box::new(Ssc32))
}

impl Protocol for Ssc32 {
    fn info(&self) -> &'static Info {
        &INFO
    }

    fn default_out(&self) -> (i32, i32) {
        (1000, 2000)
    }

    fn out_limits(&self) -> (i32, i32) {
        (500, 2500)
    }

    fn frame(
        &self,
        channels: &[u8],
        values: &[i32],
        tick_ms: u16,
        out: &mut Vec<u8>,
    ) -> Result<()> {
        let mut servos = servoease::heapless::Vec::new();
        for (&channel, &v) in channels.iter().zip(values) {
            servos
                .push(ServoMove {
                    channel,
                    pulse_us: fit(v, "pulse")?,
                    speed: None,
                })
                .map_err(|_| anyhow!("more than 32 axes"))?;
        }
        let cmd = Command::Move {
            servos,
            time_ms: Some(tick_ms),
        };
        append::<600>(out, |buf| ssc32::encode(&cmd, buf))
    }

    fn off(&self, _channels: &[u8], _out: &mut Vec<u8>) -> Option<Result<()>> {
        None
    }

    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        let cmd = Command::QueryPulse(channels.iter().copied().collect());
        Some(
            append::<200>(out, |buf| ssc32::encode(&cmd, buf)).map(|()| {
                Box::new(RawReplies::new(channels, 1, |c| {
                    i32::from(ssc32::decode_pulse_reply(c.first().copied().unwrap_or(0)))
                })) as Box<dyn Replies>
            }),
        )
    }

    fn device(&self, _setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(SimSsc32 {
            dec: ssc32::Decoder::new(),
        })
    }
}

/// A simulated SSC-32.
struct SimSsc32 {
    dec: ssc32::Decoder,
}

impl Device for SimSsc32 {
    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply) {
        self.dec.feed(&[byte], |r| match r {
            Ok(c) => command(t, c, bus, reply),
            Err(e) => bus.reject(t, e),
        });
    }
}

/// What the SSC-32U's `VER` answers.
pub const VERSION: &[u8] = b"SSC32-V2.50USB\r";

fn command(t: f64, c: Command, bus: &mut Bus, reply: &mut Reply) {
    match c {
        Command::Move { servos, time_ms } => {
            // A group move: every servo in it arrives together, at the
            // latest of `T` and each one's distance over its own `S`
            // (µs/s). A channel's first pulse is at once.
            let by_time = time_ms.map_or(0.0, |ms| f64::from(ms) / 1000.0);
            let dur = servos.iter().fold(by_time, |d, s| {
                let target = f64::from(s.pulse_us);
                let here = bus.servo(s.channel, target).pos(t);
                let by_speed = s
                    .speed
                    .filter(|&v| v > 0)
                    .map_or(0.0, |v| (target - here).abs() / f64::from(v));
                d.max(by_speed)
            });
            for s in &servos {
                let target = f64::from(s.pulse_us);
                bus.rec(
                    t,
                    "move",
                    s.channel,
                    s.pulse_us,
                    time_ms.map_or(String::new(), |m| m.to_string()),
                );
                bus.servo(s.channel, target).linear(t, target, dur);
            }
        }
        Command::QueryMovement => {
            let moving = bus.moving(t);
            bus.rec(t, "query_movement", "", u8::from(moving), "");
            reply.push(if moving { b'+' } else { b'.' });
        }
        Command::QueryPulse(chs) => {
            for ch in chs {
                let p = bus.servo(ch, 1500.0).pos(t).round().clamp(0.0, 2550.0) as u16;
                bus.rec(t, "query_pulse", ch, p, "");
                reply.push(ssc32::pulse_reply(p));
            }
        }
        Command::Version => {
            bus.rec(t, "version", "", "", "");
            reply.extend_from_slice(VERSION);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_group_move_is_the_manuals_ascii_and_qp_reads_tens_of_microseconds() {
        let mut out = Vec::new();
        Ssc32.frame(&[0, 5], &[1500, 2250], 20, &mut out).unwrap();
        assert_eq!(out, b"#0P1500#5P2250T20\r");
        out.clear();
        let mut r = Ssc32.query(&[0, 5], &mut out).unwrap().unwrap();
        assert_eq!(out, b"QP0 QP5\r");
        // The reply is one byte a servo: the pulse width / 10.
        assert!(!r.push(150));
        assert!(r.push(225));
        assert_eq!(r.finish().positions, [(0, 1500), (5, 2250)]);
        assert!(Ssc32.off(&[0], &mut out).is_none());
    }

    #[test]
    fn a_group_arrives_together_and_ver_names_the_firmware() {
        let mut dev = Ssc32.device(&crate::device::Setup::default());
        let mut bus = Bus::new(None).unwrap();
        let mut reply = Reply::default();
        let mut send = |t: f64, line: &[u8], reply: &mut Reply| {
            for &b in line {
                dev.receive(t, b, &mut bus, reply);
            }
        };
        send(0.0, b"#0P1000#1P1000\r", &mut reply);
        // 1000 µs at 1000 µs/s and 500 µs at 2000 µs/s: both take 1 s,
        // the slower's time, so halfway both are halfway.
        send(1.0, b"#0P2000S1000#1P1500S2000\r", &mut reply);
        send(1.5, b"QP0 QP1\r", &mut reply);
        assert_eq!(*reply, [150, 125]);
        reply.clear();
        send(1.5, b"Q\r", &mut reply);
        send(2.01, b"Q\r", &mut reply);
        send(2.01, b"VER\r", &mut reply);
        assert_eq!(&reply[..2], b"+.");
        assert_eq!(&reply[2..], VERSION);
    }
}
