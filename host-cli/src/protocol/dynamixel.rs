//! ROBOTIS Dynamixel X series, Protocol 2.0: one Sync Write of Goal
//! Position (116) a tick, Torque Enable (64) on before the first and off
//! on stop, Sync Read of Present Position (132) for `--verify`.
//!
//! The simulated bus is of XL430-W250s: see [`xl430`].

pub mod xl430;

use super::{FramedReplies, Info, Options, Protocol, Replies, append};
use crate::device::Device;
#[cfg(test)]
use crate::device::{Bus, Reply};
use crate::error::MotionError;
use anyhow::Result;
use servoease::proto::dynamixel::{self, Packet};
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
    bus: true,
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

/// X series Goal PWM (RAM, 2 bytes): the output's duty, at most PWM
/// Limit (factory 885 = 100 %); it bounds the torque in every mode.
const GOAL_PWM: u16 = 100;
/// The factory PWM Limit.
const PWM_MAX: f64 = 885.0;

impl Protocol for Dynamixel {
    fn torque_limit(&self, limits: &[(u8, f64)], out: &mut Vec<u8>) -> Option<Result<()>> {
        let values: Vec<(u8, [u8; 2])> = limits
            .iter()
            .map(|&(c, p)| {
                let v = (PWM_MAX * p / 100.0).round().clamp(1.0, PWM_MAX) as u16;
                (c, v.to_le_bytes())
            })
            .collect();
        let blocks: Vec<(u8, &[u8])> = values.iter().map(|(c, v)| (*c, &v[..])).collect();
        Some(
            Packet::sync_write(GOAL_PWM, 2, &blocks)
                .map_err(anyhow::Error::from)
                .and_then(|p| append::<600>(out, |buf| dynamixel::encode(&p, buf))),
        )
    }

    fn expects_model(&self) -> Option<String> {
        self.model.clone()
    }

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

    fn device(&self, setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(xl430::Xl430Bus::new(setup))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CRC-16 of the e-Manual (polynomial 0x8005, MSB first), bit by bit.
    pub(crate) fn crc(data: &[u8]) -> u16 {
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
        // The simulated bus answers it: torque on, goal 1000 and 3000 with
        // no profile velocity, so at the no-load speed (57 rpm, 3891
        // ticks/s) both are there within half a second.
        let mut dev = d.device(&crate::device::Setup {
            ids: vec![1, 2],
            instant: false,
            ..Default::default()
        });
        let mut bus = Bus::new(None).unwrap();
        let mut reply = Reply::default();
        let mut feed = Vec::new();
        d.preamble(&[1, 2], &mut feed).unwrap();
        d.frame(&[1, 2], &[1000, 3000], 10, &mut feed).unwrap();
        for b in feed {
            dev.receive(0.0, b, &mut bus, &mut reply);
        }
        for &b in &out {
            dev.receive(0.5, b, &mut bus, &mut reply);
        }
        let mut done = false;
        for b in reply.iter().copied() {
            done = r.push(b);
        }
        assert!(done);
        assert_eq!(r.finish().positions, [(1, 1000), (2, 3000)]);
    }
}
