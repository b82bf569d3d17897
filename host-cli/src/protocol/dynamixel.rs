//! ROBOTIS Dynamixel X series, Protocol 2.0: one Sync Write of Goal
//! Position (116) a tick, Torque Enable (64) on before the first and off
//! on stop, Sync Read of Present Position (132) for `--verify`.
//!
//! The simulated bus holds any ID 0–252 (an XL430-W250: Ping answers model
//! 1060, firmware 46); a servo moves toward Goal Position at its Profile
//! Velocity (0.229 rpm units, 4096 ticks a turn; 0 = at once), only with
//! torque enabled; Present Position reads back where it is.

use super::{FramedReplies, Info, Options, Protocol, Replies, append};
use crate::device::{Bus, Device};
use crate::error::MotionError;
use anyhow::Result;
use servoease::proto::Decoder as _;
use servoease::proto::dynamixel::{self, Packet, inst};
use std::time::Duration;

/// The Dynamixel X's facts: the Baud Rate register's rates (e-Manual,
/// address 8), Return Delay Time default 250 × 2 µs.
pub const INFO: Info = Info {
    name: "dynamixel",
    aliases: &[],
    keys: &["model"],
    bauds: super::Bauds::List(&[
        9600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
    ]),
    default_baud: 57_600,
    reply_delay: Duration::from_micros(500),
    half_duplex: true,
    max_channel: 252,
};

/// A configured Dynamixel bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dynamixel {
    /// The model, for the record (e.g. "XL430-W250").
    pub model: Option<String>,
}

/// Reads `model` (for the record).
///
/// # Errors
/// If `model` is not text.
pub fn configure(o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    Ok(Box::new(Dynamixel {
        model: o.str("model")?.map(str::to_string),
    }))
}

fn torque(channels: &[u8], on: bool, out: &mut Vec<u8>) -> Result<()> {
    let v = [u8::from(on)];
    let blocks: Vec<(u8, &[u8])> = channels.iter().map(|&c| (c, &v[..])).collect();
    let p = Packet::sync_write(dynamixel::TORQUE_ENABLE, 1, &blocks)?;
    append::<600>(out, |buf| dynamixel::encode(&p, buf))
}

impl Protocol for Dynamixel {
    fn info(&self) -> &'static Info {
        &INFO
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
        let data: Vec<[u8; 4]> = values
            .iter()
            .map(|&v| (v.max(0) as u32).to_le_bytes())
            .collect();
        let blocks: Vec<(u8, &[u8])> = channels
            .iter()
            .zip(&data)
            .map(|(&c, d)| (c, &d[..]))
            .collect();
        append::<600>(out, |buf| {
            dynamixel::encode_sync_write(dynamixel::GOAL_POSITION, 4, &blocks, buf)
        })
    }

    fn preamble(&self, channels: &[u8], out: &mut Vec<u8>) -> Result<()> {
        torque(channels, true, out)
    }

    fn off(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<()>> {
        Some(torque(channels, false, out))
    }

    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        let asked = Packet::sync_read(dynamixel::PRESENT_POSITION, 4, channels)
            .map_err(anyhow::Error::from)
            .and_then(|p| append::<600>(out, |buf| dynamixel::encode(&p, buf)));
        // Each status: header 4, ID, length 2, instruction, error, 4 data,
        // CRC 2 (a position needs no byte stuffing).
        Some(asked.map(|()| {
            Box::new(FramedReplies::new(
                dynamixel::Decoder::new(),
                channels.len(),
                15,
                |p: &Packet| {
                    let (_, data) = p.as_status()?;
                    Some((p.id, i32::from_le_bytes(<[u8; 4]>::try_from(data).ok()?)))
                },
            )) as Box<dyn Replies>
        }))
    }

    fn device(&self) -> Box<dyn Device> {
        Box::new(SimDynamixel {
            dec: dynamixel::Decoder::new(),
        })
    }
}

/// A simulated Dynamixel bus.
struct SimDynamixel {
    dec: dynamixel::Decoder,
}

impl Device for SimDynamixel {
    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Vec<u8>) {
        self.dec.feed(&[byte], |r| match r {
            Ok(p) => packet(t, p, bus, reply),
            Err(e) => bus.reject(t, e),
        });
    }
}

fn status(id: u8, data: &[u8], reply: &mut Vec<u8>) {
    if let Ok(p) = Packet::status(id, 0, data) {
        let _ = append::<600>(reply, |buf| dynamixel::encode(&p, buf));
    }
}

fn write(t: f64, bus: &mut Bus, id: u8, addr: u16, data: &[u8]) {
    let word = |d: &[u8]| <[u8; 4]>::try_from(d).map(u32::from_le_bytes).ok();
    match (addr, data.len()) {
        (dynamixel::TORQUE_ENABLE, 1) => {
            let on = data.first() == Some(&1);
            bus.rec(t, "torque_enable", id, u8::from(on), "");
            bus.servo(id, 2048.0).torque = on;
        }
        (dynamixel::PROFILE_VELOCITY, 4) => {
            let v = word(data).unwrap_or(0);
            bus.rec(t, "profile_velocity", id, v, "");
            // 0.229 rpm per unit, 4096 ticks a turn.
            bus.servo(id, 2048.0).speed = f64::from(v) * 0.229 * 4096.0 / 60.0;
        }
        (dynamixel::GOAL_POSITION, 4) => {
            let g = word(data).unwrap_or(0) as i32;
            bus.rec(t, "goal_position", id, g, "");
            let s = bus.servo(id, 2048.0);
            if s.torque {
                s.retarget(t, f64::from(g));
            }
        }
        _ => bus.rec(t, "write", id, addr, format!("{} bytes", data.len())),
    }
}

fn packet(t: f64, p: Packet, bus: &mut Bus, reply: &mut Vec<u8>) {
    let id = p.id;
    let present = |bus: &mut Bus, id: u8| -> [u8; 4] {
        (bus.servo(id, 2048.0).pos(t).round() as i32).to_le_bytes()
    };
    match p.instruction {
        inst::PING => {
            bus.rec(t, "ping", id, "", "");
            if id != dynamixel::BROADCAST {
                // XL430-W250: model number 1060, firmware 46.
                status(id, &[0x24, 0x04, 46], reply);
            }
        }
        inst::WRITE => {
            let (Some(&a0), Some(&a1)) = (p.params.first(), p.params.get(1)) else {
                return bus.reject(t, servoease::proto::Error::Malformed);
            };
            let data = p.params.get(2..).unwrap_or(&[]).to_vec();
            write(t, bus, id, u16::from_le_bytes([a0, a1]), &data);
            if id != dynamixel::BROADCAST {
                status(id, &[], reply);
            }
        }
        inst::READ => {
            if let Some((dynamixel::PRESENT_POSITION, 4)) = p.address_length() {
                let d = present(bus, id);
                bus.rec(t, "read_position", id, i32::from_le_bytes(d), "");
                status(id, &d, reply);
            } else {
                bus.rec(t, "read", id, "", "unsupported address");
            }
        }
        inst::SYNC_WRITE => {
            let Some((addr, len)) = p.address_length() else {
                return bus.reject(t, servoease::proto::Error::Malformed);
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
                    write(t, bus, id, addr, data);
                }
            }
        }
        inst::SYNC_READ => {
            if let Some((dynamixel::PRESENT_POSITION, 4)) = p.address_length() {
                let ids = p.params.get(4..).unwrap_or(&[]).to_vec();
                for id in ids {
                    let d = present(bus, id);
                    bus.rec(t, "read_position", id, i32::from_le_bytes(d), "sync");
                    status(id, &d, reply);
                }
            }
        }
        other => bus.rec(t, "instruction", id, other, "unsupported"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CRC-16 of the e-Manual (polynomial 0x8005, MSB first), bit by bit.
    fn crc(data: &[u8]) -> u16 {
        let mut c = 0u16;
        for &b in data {
            c ^= u16::from(b) << 8;
            for _ in 0..8 {
                c = if c & 0x8000 != 0 {
                    (c << 1) ^ 0x8005
                } else {
                    c << 1
                };
            }
        }
        c
    }

    #[test]
    fn sync_write_torque_and_sync_read_are_the_e_manuals_packets() {
        let d = Dynamixel { model: None };
        let mut out = Vec::new();
        d.frame(&[1, 2], &[2048, 4095], 10, &mut out).unwrap();
        let body = [
            0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 116, 0, 4, 0, 1, 0x00, 0x08, 0, 0, 2,
            0xFF, 0x0F, 0, 0,
        ];
        assert_eq!(&out[..body.len()], body);
        assert_eq!(u16::from_le_bytes([out[22], out[23]]), crc(&body));
        out.clear();
        d.preamble(&[3], &mut out).unwrap();
        assert_eq!(
            &out[..14],
            [
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x83, 64, 0, 1, 0, 3, 1
            ]
        );
        // Sync Read of Present Position for IDs 1, 2; a status per ID back.
        out.clear();
        let mut r = d.query(&[1, 2], &mut out).unwrap().unwrap();
        assert_eq!(
            &out[..14],
            [
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 132, 0, 4, 0, 1, 2
            ]
        );
        assert_eq!(r.expected(), 30);
        // The simulated bus answers it: torque on, goal 1000 with no profile
        // velocity, so it is there at once.
        let mut dev = d.device();
        let mut bus = Bus::new(None).unwrap();
        let mut feed = Vec::new();
        d.preamble(&[1, 2], &mut feed).unwrap();
        d.frame(&[1, 2], &[1000, 3000], 10, &mut feed).unwrap();
        feed.extend_from_slice(&out);
        let mut reply = Vec::new();
        for b in feed {
            dev.receive(0.0, b, &mut bus, &mut reply);
        }
        let mut done = false;
        for b in reply {
            done = r.push(b);
        }
        assert!(done);
        assert_eq!(r.finish().positions, [(1, 1000), (2, 3000)]);
    }
}
