//! The servoease link: a host plans, a microcontroller executes on its own
//! clock. Blocks, messages and a streaming block decoder; the
//! retransmission state lives on the host (`servoease stream`), the
//! executor on the MCU ([`crate::onboard`]).
//!
//! # Blocks
//!
//! Klipper's message block, byte for byte:
//!
//! ```text
//! <len> <0x10 | seq> <payload …> <crc hi> <crc lo> <0x7E>
//! ```
//!
//! `len` counts the whole block, 5 to [`MAX_BLOCK`] bytes; `seq` is 4
//! bits; the CRC is Klipper's `crc16_ccitt` (CRC-16/MCRF4XX: reflected
//! 0x1021, initial 0xFFFF) over the length, sequence and payload; 0x7E
//! ends the block. Chosen over COBS because the length byte bounds the
//! decoder's buffer before the end arrives, a lost byte costs one block
//! (the decoder resynchronizes on the next 0x7E, as Klipper's does), the
//! sequence number rides in the header so an ack is an empty block, and
//! Klipper's retransmission scheme, which its users trust over flaky USB
//! adapters, maps onto it unchanged. The block is longer than Klipper's
//! 64 bytes so that a segment of [`MAX_OUTPUTS`] outputs fits one block.
//!
//! Host to MCU, `seq` numbers the block; MCU to host, it is the next
//! sequence number the MCU expects: an empty block from the MCU is an ack,
//! a repeated one a nak (the host retransmits at once).
//!
//! # Messages
//!
//! A payload holds whole messages back to back, each an id byte and
//! little-endian fields ([`Message`]). Positions, limits and shape
//! parameters travel as [`Word`]s, 32 bits in the MCU's numeric type
//! ([`Numeric`]): `f32` bits or `I16F16` bits, as its [`Identity`] says.
//! A segment gives each output its own [`Shape`] (parameters only where
//! the shape has them), and one too long for a block goes as parts
//! ([`Segment::parts`]); a core plan becomes one with
//! [`Segment::of_move`] or [`Segment::of_time_sync`].
//!
//! ```
//! use servoease::proto::link::{self, Message};
//! let mut buf = [0u8; link::MAX_BLOCK];
//! let mut payload = [0u8; link::MAX_PAYLOAD];
//! let n = link::encode_messages(&[Message::GetClock], &mut payload)?;
//! let len = link::encode_block(3, &payload[..n], &mut buf)?;
//! // len, seq, GetClock, CRC-16/MCRF4XX, sync.
//! assert_eq!(buf[..len], [6, 0x13, 0x02, buf[3], buf[4], 0x7E]);
//! assert_eq!(u16::from_be_bytes([buf[3], buf[4]]), link::crc16(&[6, 0x13, 0x02]));
//! # Ok::<(), servoease::proto::CodecError>(())
//! ```

mod block;
mod convert;
mod message;

pub use block::*;
pub use convert::LinkShape;
pub use message::*;

#[cfg(test)]
mod tests;
