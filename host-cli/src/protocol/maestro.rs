//! Pololu Maestro (Micro 6, Mini 12/18/24): Set Target per channel or Set
//! Multiple Targets, compact or Pololu framing, optional CRC-7; Get Position
//! for `--verify`; target 0 switches a channel off.
//!
//! The simulated Maestro moves each channel toward its target under its
//! speed (0.25 µs per 10 ms) and acceleration (0.25 µs per 10 ms per 80 ms)
//! limits with the core's time-optimal retargeting (0 means unlimited), on
//! the Maestro's 10 ms update grid; target 0 turns a channel off (Get
//! Position then says 0). It is a Mini Maestro 12 (a Mini 24 when the
//! motion uses channels past 11): a command for a channel it lacks, or a
//! malformed frame, sets bit 4 (serial protocol error) of Get Errors, a
//! bad CRC bit 3. Go Home sends every channel to its home setting, "Off"
//! from the factory.

use super::{Info, Options, Protocol, RawReplies, Replies, append, fit};
use crate::device::{Bus, Device, Reply};
use crate::error::MotionError;
use anyhow::Result;
use servoease::proto::Decoder as _;
use servoease::proto::maestro::{self, Command, Framing};
use std::time::Duration;

/// The Maestro's facts (Maestro user's guide, "Serial Settings": 300 to
/// 200 000 bps in UART mode; the USB Command Port ignores the baud rate).
pub const INFO: Info = Info {
    name: "maestro",
    aliases: &[],
    keys: &["variant", "device", "multiple", "crc"],
    bauds: super::Bauds::Range(300, 200_000),
    default_baud: 115_200,
    reply_delay: Duration::ZERO,
    half_duplex: false,
    max_channel: 23,
    bus: false,
};

/// A configured Maestro.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Maestro {
    /// Compact, or Pololu with a device number.
    pub framing: Framing,
    /// One Set Multiple Targets per run of consecutive channels (Mini
    /// Maestro) rather than a Set Target per channel.
    pub multiple: bool,
    /// Append CRC-7 bytes (the device's "Enable CRC").
    pub crc: bool,
}

/// Reads `variant` (compact | pololu), `device` (0-127, default 12, the
/// Maestro's own), `multiple` and `crc`.
///
/// # Errors
/// A located message for a bad value.
pub fn configure(o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    let device = match o.int("device")? {
        Some(v) => u8::try_from(v).ok().filter(|&d| d < 128).ok_or_else(|| {
            o.error(
                "device",
                format!("= {v} must be a Maestro device number 0-127"),
            )
        })?,
        None => 12,
    };
    let framing = match o.str("variant")? {
        None | Some("compact") => {
            if o.int("device")?.is_some() {
                return Err(o.error(
                    "device",
                    "needs variant = \"pololu\": the compact protocol has no device number",
                ));
            }
            Framing::Compact
        }
        Some("pololu") => Framing::Pololu { device },
        Some(other) => {
            return Err(o.error("variant", format!("\"{other}\" is not compact or pololu")));
        }
    };
    Ok(Box::new(Maestro {
        framing,
        multiple: o.bool("multiple")?.unwrap_or(false),
        crc: o.bool("crc")?.unwrap_or(false),
    }))
}

impl Maestro {
    fn put(&self, cmd: &Command, out: &mut Vec<u8>) -> Result<()> {
        append::<64>(out, |buf| {
            if self.crc {
                maestro::encode_with_crc(cmd, self.framing, buf)
            } else {
                maestro::encode(cmd, self.framing, buf)
            }
        })
    }
}

impl Protocol for Maestro {
    fn info(&self) -> &'static Info {
        &INFO
    }

    fn scale(&self) -> i32 {
        4
    }

    fn default_out(&self) -> (i32, i32) {
        (1000, 2000)
    }

    fn out_limits(&self) -> (i32, i32) {
        (0, 4095)
    }

    fn frame(
        &self,
        channels: &[u8],
        values: &[i32],
        _tick_ms: u16,
        out: &mut Vec<u8>,
    ) -> Result<()> {
        if !self.multiple {
            for (&channel, &v) in channels.iter().zip(values) {
                self.put(
                    &Command::SetTarget {
                        channel,
                        target: fit(v, "target")?,
                    },
                    out,
                )?;
            }
            return Ok(());
        }
        // One Set Multiple Targets per run of consecutive channels.
        let mut pairs: Vec<(u8, u16)> = Vec::new();
        for (&ch, &v) in channels.iter().zip(values) {
            pairs.push((ch, fit(v, "target")?));
        }
        pairs.sort_by_key(|p| p.0);
        let mut k = 0;
        while k < pairs.len() {
            let first = pairs.get(k).map_or(0, |p| p.0);
            let mut targets: servoease::heapless::Vec<u16, { maestro::MAX_TARGETS }> =
                servoease::heapless::Vec::new();
            while let Some(&(ch, t)) = pairs.get(k) {
                if usize::from(ch) != usize::from(first) + targets.len() || targets.is_full() {
                    break;
                }
                let _ = targets.push(t);
                k += 1;
            }
            self.put(&Command::SetMultipleTargets { first, targets }, out)?;
        }
        Ok(())
    }

    /// Target 0: "the Maestro stops sending pulses to the servo".
    fn off(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<()>> {
        Some(
            channels
                .iter()
                .try_for_each(|&channel| self.put(&Command::SetTarget { channel, target: 0 }, out)),
        )
    }

    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        let asked = channels
            .iter()
            .try_for_each(|&channel| self.put(&Command::GetPosition { channel }, out));
        Some(asked.map(|()| {
            Box::new(RawReplies::new(channels, 2, |c| {
                i32::from(maestro::decode_position([
                    c.first().copied().unwrap_or(0),
                    c.get(1).copied().unwrap_or(0),
                ]))
            })) as Box<dyn Replies>
        }))
    }

    fn device(&self, setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(SimMaestro {
            dec: maestro::Decoder::new(self.crc),
            errors: 0,
            channels: if setup.ids.iter().any(|&c| c >= 12) {
                24
            } else {
                12
            },
        })
    }
}

/// A simulated Mini Maestro 12 (a Mini Maestro 24 when asked for a channel
/// past 11).
struct SimMaestro {
    dec: maestro::Decoder,
    /// The Get Errors register.
    errors: u16,
    /// How many channels it has.
    channels: u8,
}

/// Get Errors bits (Maestro user's guide, "Errors").
mod bit {
    pub(super) const SERIAL_CRC: u16 = 1 << 3;
    pub(super) const SERIAL_PROTOCOL: u16 = 1 << 4;
}

/// The Maestro updates its outputs' positions every 10 ms.
const UPDATE: f64 = 0.01;

impl Device for SimMaestro {
    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply) {
        let mut got = None;
        self.dec.feed(&[byte], |r| got = Some(r));
        match got {
            Some(Ok(m)) => self.command(t, m, bus, reply),
            Some(Err(e)) => {
                bus.reject(t, e);
                self.errors |= if e == servoease::proto::CodecError::Checksum {
                    bit::SERIAL_CRC
                } else {
                    bit::SERIAL_PROTOCOL
                };
            }
            None => {}
        }
    }
}

impl SimMaestro {
    /// Whether `channel` exists; if not, the command is a serial protocol
    /// error and is ignored.
    fn has(&mut self, channel: u8) -> bool {
        if channel < self.channels {
            true
        } else {
            self.errors |= bit::SERIAL_PROTOCOL;
            false
        }
    }

    /// One command.
    fn command(&mut self, t: f64, m: maestro::Received, bus: &mut Bus, reply: &mut Reply) {
        let maestro::Received::Command { command, .. } = m else {
            if let maestro::Received::MiniSsc { channel, target } = m {
                bus.rec(t, "mini_ssc", channel, target, "");
            }
            return;
        };
        // Positions move on the 10 ms update grid.
        let tick = (t / UPDATE).floor() * UPDATE;
        let set = |bus: &mut Bus, ch: u8, target: u16| {
            let s = bus.servo(ch, 0.0);
            if target == 0 {
                // Off: no pulses, and Get Position says 0.
                s.halt(t);
                s.track = crate::device::Track::At(0.0);
            } else if s.pos(t) == 0.0 {
                // The first pulse after off is at once.
                s.track = crate::device::Track::At(f64::from(target));
            } else {
                s.retarget(tick, f64::from(target));
            }
        };
        match command {
            Command::SetTarget { channel, target } => {
                bus.rec(t, "set_target", channel, target, "");
                if self.has(channel) {
                    set(bus, channel, target);
                }
            }
            Command::SetMultipleTargets { first, targets } => {
                for (k, &target) in targets.iter().enumerate() {
                    let ch = first.saturating_add(k as u8);
                    bus.rec(t, "set_target", ch, target, "multiple");
                    if self.has(ch) {
                        set(bus, ch, target);
                    }
                }
            }
            Command::SetSpeed { channel, speed } => {
                bus.rec(t, "set_speed", channel, speed, "");
                if self.has(channel) {
                    bus.servo(channel, 0.0).speed = f64::from(speed) * 100.0;
                }
            }
            Command::SetAcceleration {
                channel,
                acceleration,
            } => {
                bus.rec(t, "set_acceleration", channel, acceleration, "");
                if self.has(channel) {
                    bus.servo(channel, 0.0).accel = f64::from(acceleration) * 1250.0;
                }
            }
            Command::GetPosition { channel } => {
                let p = if self.has(channel) {
                    bus.servo(channel, 0.0)
                        .pos(tick)
                        .round()
                        .clamp(0.0, 65535.0) as u16
                } else {
                    0
                };
                bus.rec(t, "get_position", channel, p, "");
                reply.extend_from_slice(&p.to_le_bytes());
            }
            Command::GetMovingState => {
                let moving = bus.moving(tick);
                bus.rec(t, "get_moving_state", "", u8::from(moving), "");
                reply.push(u8::from(moving));
            }
            Command::GetErrors => {
                let e = self.errors;
                self.errors = 0;
                bus.rec(t, "get_errors", "", e, "");
                reply.extend_from_slice(&e.to_le_bytes());
            }
            Command::GoHome => {
                // Every channel to its home setting: "Off" from the factory.
                bus.rec(t, "go_home", "", "", "");
                let ids: Vec<u8> = bus.servos.keys().copied().collect();
                for id in ids {
                    set(bus, id, 0);
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compact() -> Maestro {
        Maestro {
            framing: Framing::Compact,
            multiple: false,
            crc: false,
        }
    }

    #[test]
    fn frames_are_the_user_guides_bytes() {
        // Set Target, compact: 0x84, channel, target low 7 bits, high 7 bits;
        // 1500 µs = 6000 quarter-µs = 0x70 0x2E (user's guide example).
        let mut out = Vec::new();
        compact()
            .frame(&[0, 1], &[6000, 4000], 10, &mut out)
            .unwrap();
        assert_eq!(out, [0x84, 0, 0x70, 0x2E, 0x84, 1, 0x20, 0x1F]);
        // Pololu framing: 0xAA, device, command without its top bit.
        let p = Maestro {
            framing: Framing::Pololu { device: 12 },
            ..compact()
        };
        out.clear();
        p.frame(&[0], &[6000], 10, &mut out).unwrap();
        assert_eq!(out, [0xAA, 12, 0x04, 0, 0x70, 0x2E]);
        // Set Multiple Targets over channels 3, 4: 0x9F, count, first, targets.
        let m = Maestro {
            multiple: true,
            ..compact()
        };
        out.clear();
        m.frame(&[4, 3], &[4000, 6000], 10, &mut out).unwrap();
        assert_eq!(out, [0x9F, 2, 3, 0x70, 0x2E, 0x20, 0x1F]);
        // Off: target 0.
        out.clear();
        compact().off(&[2], &mut out).unwrap().unwrap();
        assert_eq!(out, [0x84, 2, 0, 0]);
        // Get Position: 0x90, channel; two bytes back, low first.
        out.clear();
        let mut r = compact().query(&[5], &mut out).unwrap().unwrap();
        assert_eq!(out, [0x90, 5]);
        assert_eq!(r.expected(), 2);
        r.push(0x70);
        r.push(0x17);
        assert_eq!(r.finish().positions, [(5, 6000)]);
    }

    #[test]
    fn the_simulated_maestro_answers_get_position_and_get_errors() {
        let mut dev = compact().device(&crate::device::Setup::default());
        let mut bus = Bus::new(None).unwrap();
        let mut reply = Reply::default();
        for b in [0x84, 3, 0x70, 0x2E, 0x90, 3] {
            dev.receive(0.0, b, &mut bus, &mut reply);
        }
        assert_eq!(*reply, [0x70, 0x17]);
        // A data byte where a command belongs: rejected, error bit 4.
        reply.clear();
        for b in [0x05, 0xA1] {
            dev.receive(0.0, b, &mut bus, &mut reply);
        }
        assert_eq!(*reply, [0x10, 0x00]);
        assert_eq!(bus.rejected, 1);
        // Channel 12 is not on a Mini Maestro 12: ignored, bit 4 again.
        reply.clear();
        for b in [0x84, 12, 0x70, 0x2E, 0x90, 12, 0xA1] {
            dev.receive(0.0, b, &mut bus, &mut reply);
        }
        assert_eq!(*reply, [0, 0, 0x10, 0x00]);
        // Speed 10 (0.25 µs / 10 ms: 1000 quarter-µs/s) from 6000 to 7000:
        // 1 s, the position stepping on the 10 ms grid.
        reply.clear();
        for b in [0x87, 3, 10, 0, 0x84, 3, 0x58, 0x36] {
            dev.receive(1.0, b, &mut bus, &mut reply);
        }
        for b in [0x90, 3] {
            dev.receive(1.5049, b, &mut bus, &mut reply);
        }
        assert_eq!(u16::from_le_bytes([reply[0], reply[1]]), 6500);
        // Target 0 switches it off: Get Position says 0 at once.
        reply.clear();
        for b in [0x84, 3, 0, 0, 0x90, 3] {
            dev.receive(1.6, b, &mut bus, &mut reply);
        }
        assert_eq!(*reply, [0, 0]);
    }
}
