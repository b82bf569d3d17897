//! Klipper's message block: framing, CRC and the streaming block decoder
//! (see the [module docs](super) for the layout).

use crate::proto::{CodecError, Window, Writer};
use heapless::Vec;

/// The byte that ends every block.
pub const SYNC: u8 = 0x7E;
/// The high bits of every sequence byte.
pub const DEST: u8 = 0x10;
/// The sequence number's bits.
pub const SEQ_MASK: u8 = 0x0F;
/// The shortest block: header and trailer, no payload.
pub const MIN_BLOCK: usize = 5;
/// The longest block: below 0x7E, so that a length byte is never taken
/// for a sync byte.
pub const MAX_BLOCK: usize = 120;
/// The most payload a block carries.
pub const MAX_PAYLOAD: usize = MAX_BLOCK - MIN_BLOCK;

/// Klipper's `crc16_ccitt` (CRC-16/MCRF4XX): reflected polynomial 0x1021,
/// initial value 0xFFFF, no final xor.
///
/// ```
/// // The catalogue's check value for CRC-16/MCRF4XX.
/// assert_eq!(servoease::proto::link::crc16(b"123456789"), 0x6F91);
/// ```
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc: u16, &b| {
        let mut d = b ^ (crc as u8);
        d ^= d << 4;
        let d = u16::from(d);
        ((d << 8) | (crc >> 8)) ^ (d >> 4) ^ (d << 3)
    })
}

/// Writes one block of `payload` with sequence number `seq` (its low 4
/// bits) into `out`; returns its length.
///
/// # Errors
/// [`CodecError::TooLong`] for a payload over [`MAX_PAYLOAD`],
/// [`CodecError::BufferTooSmall`].
pub fn encode_block(seq: u8, payload: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    if payload.len() > MAX_PAYLOAD {
        return Err(CodecError::TooLong);
    }
    let len = payload.len() + MIN_BLOCK;
    let mut w = Writer::new(out);
    w.byte(len as u8)?;
    w.byte(DEST | (seq & SEQ_MASK))?;
    w.bytes(payload)?;
    let crc = crc16(w.written(0));
    w.bytes(&crc.to_be_bytes())?;
    w.byte(SYNC)?;
    Ok(w.len())
}

/// A good block: its sequence number and payload.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// The 4-bit sequence number.
    pub seq: u8,
    /// The messages, encoded.
    pub payload: Vec<u8, MAX_PAYLOAD>,
}

/// A streaming block decoder, fed a byte at a time: a good block comes out
/// as its sync byte arrives; after a bad one it resynchronizes on the next
/// 0x7E, as Klipper's `command_find_block` does (and, like it, takes a
/// sync byte at the start of a block as padding, not an error).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct BlockDecoder {
    win: Window<MAX_BLOCK>,
    /// Bytes are being dropped up to the next sync byte.
    resync: bool,
}

impl BlockDecoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        BlockDecoder {
            win: Window::new(),
            resync: false,
        }
    }

    /// What the window holds: a block, an error, or not yet.
    fn parse(&self) -> Option<Result<Block, CodecError>> {
        let buf = self.win.as_slice();
        let (&len, &seq) = match buf {
            [len, seq, ..] => (len, seq),
            [len] if usize::from(*len) < MIN_BLOCK || usize::from(*len) > MAX_BLOCK => {
                return Some(Err(CodecError::Malformed));
            }
            _ => return None,
        };
        let len = usize::from(len);
        if !(MIN_BLOCK..=MAX_BLOCK).contains(&len) || seq & !SEQ_MASK != DEST {
            return Some(Err(CodecError::Malformed));
        }
        let block = buf.get(..len)?;
        let (body, trailer) = block.split_at(len - 3);
        let [hi, lo, sync] = *trailer else {
            return Some(Err(CodecError::Malformed));
        };
        if sync != SYNC {
            return Some(Err(CodecError::Malformed));
        }
        if crc16(body) != u16::from_be_bytes([hi, lo]) {
            return Some(Err(CodecError::Checksum));
        }
        let payload = Vec::from_slice(body.get(2..).unwrap_or(&[])).ok()?;
        Some(Ok(Block {
            seq: seq & SEQ_MASK,
            payload,
        }))
    }
}

impl BlockDecoder {
    /// Parses what the window holds; a bad block is dropped through the
    /// next sync byte held (or all of it, and the bytes to the next sync
    /// to come).
    fn step(&mut self) -> Option<Result<Block, CodecError>> {
        // Sync bytes between blocks are padding.
        while self.win.as_slice().first() == Some(&SYNC) {
            self.win.drop_front(1);
        }
        let r = self.parse()?;
        match &r {
            Ok(b) => self.win.drop_front(b.payload.len() + MIN_BLOCK),
            Err(_) => match self.win.as_slice().iter().position(|&b| b == SYNC) {
                Some(i) => self.win.drop_front(i + 1),
                None => {
                    self.win.clear();
                    self.resync = true;
                }
            },
        }
        Some(r)
    }
}

impl crate::proto::Decoder for BlockDecoder {
    type Frame = Block;

    fn push(&mut self, byte: u8) -> Option<Result<Block, CodecError>> {
        if self.resync {
            self.resync = byte != SYNC;
            return None;
        }
        if self.win.push(byte).is_err() {
            // Never: a block is decided by its length before the window
            // fills. Start over at the next sync.
            self.win.clear();
            self.resync = byte != SYNC;
            return Some(Err(CodecError::TooLong));
        }
        self.step()
    }

    /// A block the bytes held after a bad one complete (a corrupted
    /// length can make the decoder wait through a whole good block).
    fn poll(&mut self) -> Option<Result<Block, CodecError>> {
        if self.resync {
            return None;
        }
        self.step()
    }
}
