//! Feetech STS (little-endian words, e.g. STS3215) and SCS (big-endian,
//! e.g. SCS0009) bus servos: one Sync Write of Goal Position (42) a tick,
//! Torque Enable (40) on before the first and off on stop, Read of
//! Present Position (56) for `--verify`, one servo at a time (half-duplex
//! bus).
//!
//! The simulated bus is of STS3215s or SCS0009s: see [`model`].

pub mod model;

use super::{FramedReplies, Info, Options, Protocol, Replies, append, fit};
use crate::device::Device;
#[cfg(test)]
use crate::device::{Bus, Reply};
use crate::error::MotionError;
use anyhow::{Result, anyhow};
use servoease::proto::feetech::{self, Packet, Series};
use std::time::Duration;

/// Torque Enable: address 40, one byte.
const TORQUE_ENABLE: u8 = 0x28;

/// The Feetech facts: the Baud Rate register's rates (0 = 1 M … 7 =
/// 38400), Return Delay Time default 0.
pub const INFO: Info = Info {
    name: "feetech",
    aliases: &[],
    keys: &["series"],
    bauds: super::Bauds::List(&[
        38_400, 57_600, 76_800, 115_200, 128_000, 250_000, 500_000, 1_000_000,
    ]),
    default_baud: 1_000_000,
    reply_delay: Duration::ZERO,
    half_duplex: true,
    max_channel: 253,
    bus: true,
};

/// A configured Feetech bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Feetech {
    /// Byte order of 16-bit values.
    pub series: Series,
}

/// Reads `series` (`sts`, the default, or `scs`).
///
/// # Errors
/// For another series.
pub fn configure(o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    let series = match o.str("series")? {
        None | Some("sts") => Series::Sts,
        Some("scs") => Series::Scs,
        Some(other) => return Err(o.error("series", format!("\"{other}\" is not sts or scs"))),
    };
    Ok(Box::new(Feetech { series }))
}

fn put(p: &Packet, out: &mut Vec<u8>) -> Result<()> {
    append::<300>(out, |buf| feetech::encode(p, buf))
}

fn torque(channels: &[u8], on: bool, out: &mut Vec<u8>) -> Result<()> {
    let mut params: servoease::heapless::Vec<u8, { feetech::MAX_PARAMS }> =
        servoease::heapless::Vec::new();
    params
        .extend_from_slice(&[TORQUE_ENABLE, 1])
        .map_err(|_| anyhow!("too many axes"))?;
    for &c in channels {
        params
            .extend_from_slice(&[c, u8::from(on)])
            .map_err(|_| anyhow!("too many axes"))?;
    }
    put(
        &Packet {
            id: feetech::BROADCAST,
            instruction: feetech::SYNC_WRITE,
            params,
        },
        out,
    )
}

/// STS Torque Limit (RAM, 2 bytes, 0–1000 = 0–100 % of the maximum).
const TORQUE_LIMIT: u8 = 48;

impl Protocol for Feetech {
    fn torque_limit(&self, limits: &[(u8, f64)], out: &mut Vec<u8>) -> Option<Result<()>> {
        // The SCS series keeps its limit in EEPROM only (Max Torque, 16):
        // not rewritten at every stream.
        if self.series == Series::Scs {
            return None;
        }
        let mut params: servoease::heapless::Vec<u8, { feetech::MAX_PARAMS }> =
            servoease::heapless::Vec::new();
        let mut fill = || -> Result<()> {
            params
                .extend_from_slice(&[TORQUE_LIMIT, 2])
                .map_err(|_| anyhow!("too many axes"))?;
            for &(c, percent) in limits {
                let v = (percent * 10.0).round().clamp(1.0, 1000.0) as u16;
                params
                    .push(c)
                    .and_then(|()| params.extend_from_slice(&v.to_le_bytes()).map_err(|_| 0))
                    .map_err(|_| anyhow!("too many axes"))?;
            }
            Ok(())
        };
        Some(fill().and_then(|()| {
            put(
                &Packet {
                    id: feetech::BROADCAST,
                    instruction: feetech::SYNC_WRITE,
                    params,
                },
                out,
            )
        }))
    }

    fn expects_model(&self) -> Option<String> {
        Some(match self.series {
            Series::Sts => "STS".into(),
            Series::Scs => "SCS".into(),
        })
    }

    fn info(&self) -> &'static Info {
        &INFO
    }

    fn out_limits(&self) -> (i32, i32) {
        match self.series {
            Series::Scs => (0, 1023),
            Series::Sts => (0, 4095),
        }
    }

    fn frame(
        &self,
        channels: &[u8],
        values: &[i32],
        _tick_ms: u16,
        out: &mut Vec<u8>,
    ) -> Result<()> {
        let mut t = Vec::new();
        for (&c, &v) in channels.iter().zip(values) {
            t.push((c, fit::<u16>(v, "position")?));
        }
        put(&Packet::sync_write_goal(&t, self.series)?, out)
    }

    fn preamble(&self, channels: &[u8], out: &mut Vec<u8>) -> Result<()> {
        torque(channels, true, out)
    }

    fn off(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<()>> {
        Some(torque(channels, false, out))
    }

    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        let asked = channels
            .iter()
            .try_for_each(|&id| put(&Packet::read(id, feetech::PRESENT_POSITION, 2), out));
        // Status `FF FF ID 4 ERR word checksum`: 8 bytes each.
        let position: fn(&Packet) -> Option<(u8, i32)> = match self.series {
            Series::Sts => |p| word(p, Series::Sts),
            Series::Scs => |p| word(p, Series::Scs),
        };
        Some(asked.map(|()| {
            Box::new(FramedReplies::new(
                feetech::Decoder::new(),
                channels.len(),
                8,
                position,
            )) as Box<dyn Replies>
        }))
    }

    fn one_query_per_servo(&self) -> bool {
        true
    }

    fn device(&self, setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(model::FeetechBus::new(self.series, setup))
    }
}

/// The position word of a status packet with two data bytes.
fn word(p: &Packet, series: Series) -> Option<(u8, i32)> {
    match p.params.as_slice() {
        [a, b] => Some((p.id, i32::from(series.read_word([*a, *b])))),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scs_words_are_big_endian_and_present_position_reads_back() {
        // Sync Write of Goal Position, SCS: FF FF FE len 83 2A 02 id hi lo…
        let scs = Feetech {
            series: Series::Scs,
        };
        let mut out = Vec::new();
        scs.frame(&[1, 2], &[512, 1023], 10, &mut out).unwrap();
        let body = [0xFE, 10, 0x83, 0x2A, 2, 1, 0x02, 0x00, 2, 0x03, 0xFF];
        let sum = !body.iter().map(|&b| u32::from(b)).sum::<u32>() as u8;
        assert_eq!(&out[2..13], body);
        assert_eq!(out[13], sum);
        // The simulated SCS bus takes it, and a Read of Present Position of
        // ID 2 answers 1023 high byte first.
        // ID 2 answers 1023 high byte first once there (at 2048 steps/s,
        // half a second is enough for the 511 steps from mid travel).
        let mut dev = scs.device(&crate::device::Setup {
            ids: vec![1, 2],
            instant: false,
            ..Default::default()
        });
        let mut bus = Bus::new(None).unwrap();
        let mut q = Vec::new();
        let mut r = scs.query(&[2], &mut q).unwrap().unwrap();
        let mut reply = Reply::default();
        let mut on = Vec::new();
        scs.preamble(&[1, 2], &mut on).unwrap();
        for b in on.iter().chain(&out) {
            dev.receive(0.0, *b, &mut bus, &mut reply);
        }
        for b in &q {
            dev.receive(0.5, *b, &mut bus, &mut reply);
        }
        let body = [2u8, 4, 0, 0x03, 0xFF];
        let sum = !body.iter().map(|&b| u32::from(b)).sum::<u32>() as u8;
        assert_eq!(*reply, [0xFF, 0xFF, 2, 4, 0, 0x03, 0xFF, sum]);
        let mut done = false;
        for b in reply.iter().copied() {
            done = r.push(b);
        }
        assert!(done);
        assert_eq!(r.finish().positions, [(2, 1023)]);
    }
}
