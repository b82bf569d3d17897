//! HiWonder LX-16A bus servos: SERVO_MOVE_TIME_WRITE per servo with the
//! tick as its time, SERVO_LOAD_OR_UNLOAD_WRITE 0 to switch off,
//! SERVO_POS_READ for `--verify`, one servo at a time (half-duplex bus).
//!
//! The simulated bus is of LX-16As: see [`model`].

pub mod model;

use super::{FramedReplies, Info, Options, Protocol, Replies, append, fit};
use crate::device::Device;
use crate::error::MotionError;
use anyhow::Result;
use servoease::proto::lx16a::{self, Message};
use std::time::Duration;

/// The LX-16A's facts: 115200 baud only.
pub const INFO: Info = Info {
    name: "lx16a",
    aliases: &["lx-16a"],
    keys: &[],
    bauds: super::Bauds::List(&[115_200]),
    default_baud: 115_200,
    reply_delay: Duration::ZERO,
    half_duplex: true,
    max_channel: 253,
    bus: true,
};

/// A configured LX-16A bus (it has no options).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lx16a;

/// An LX-16A bus: no options of its own.
///
/// # Errors
/// None; the signature is the registry's.
pub fn configure(_o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    Ok(Box::new(Lx16a))
}

fn put(id: u8, m: &Message, out: &mut Vec<u8>) -> Result<()> {
    append::<16>(out, |buf| lx16a::encode(id, m, buf))
}

impl Protocol for Lx16a {
    fn info(&self) -> &'static Info {
        &INFO
    }

    fn out_limits(&self) -> (i32, i32) {
        (0, 1000)
    }

    fn frame(
        &self,
        channels: &[u8],
        values: &[i32],
        tick_ms: u16,
        out: &mut Vec<u8>,
    ) -> Result<()> {
        for (&id, &v) in channels.iter().zip(values) {
            let m = Message::MoveTimeWrite {
                position: fit(v, "position")?,
                time_ms: tick_ms,
            };
            put(id, &m, out)?;
        }
        Ok(())
    }

    fn off(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<()>> {
        Some(
            channels
                .iter()
                .try_for_each(|&id| put(id, &Message::LoadOrUnload(false), out)),
        )
    }

    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        let asked = channels
            .iter()
            .try_for_each(|&id| put(id, &Message::PosRead, out));
        // SERVO_POS_READ replies: 8 bytes each.
        Some(asked.map(|()| {
            Box::new(FramedReplies::new(
                lx16a::Decoder::new(),
                channels.len(),
                8,
                |f: &(u8, Message)| match *f {
                    (id, Message::PosReply(v)) => Some((id, i32::from(v))),
                    _ => None,
                },
            )) as Box<dyn Replies>
        }))
    }

    fn one_query_per_servo(&self) -> bool {
        true
    }

    fn device(&self, setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(model::Lx16aBus::new(setup))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn move_time_write_and_pos_read_are_the_manuals_bytes() {
        // 55 55 ID LEN CMD params… checksum = ~(ID + LEN + CMD + params).
        let sum = |b: &[u8]| !b.iter().map(|&x| u32::from(x)).sum::<u32>() as u8;
        let mut out = Vec::new();
        Lx16a.frame(&[1], &[500], 20, &mut out).unwrap();
        let body = [1, 7, 1, 0xF4, 0x01, 20, 0];
        let mut want = vec![0x55, 0x55];
        want.extend_from_slice(&body);
        want.push(sum(&body));
        assert_eq!(out, want);
        out.clear();
        let mut r = Lx16a.query(&[1], &mut out).unwrap().unwrap();
        assert_eq!(out, [0x55, 0x55, 1, 3, 28, sum(&[1, 3, 28])]);
        // The reply: 55 55 ID 5 28 low high checksum.
        let body = [1, 5, 28, 0x2C, 0x01];
        let mut reply = vec![0x55, 0x55];
        reply.extend_from_slice(&body);
        reply.push(sum(&body));
        let mut done = false;
        for b in reply {
            done = r.push(b);
        }
        assert!(done);
        assert_eq!(r.finish().positions, [(1, 300)]);
    }
}
