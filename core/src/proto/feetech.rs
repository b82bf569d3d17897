//! Feetech STS and SCS serial bus servos.
//!
//! Source: Feetech "SCS/STS communication protocol" manual: a packet is
//! `FF FF`, the ID, the length (parameters + 2), the instruction, the
//! parameters and the checksum `~(ID + Length + Instruction + params) &
//! 0xFF`. Goal Position is at address 42 (`0x2A`), two bytes: the STS series
//! stores them little-endian, the SCS series big-endian.

use super::{CodecError, Window, Writer, inverted_sum};
use heapless::Vec;

/// Most parameter bytes in a packet.
pub const MAX_PARAMS: usize = 128;
/// The broadcast ID.
pub const BROADCAST: u8 = 0xFE;
/// Goal Position address.
pub const GOAL_POSITION: u8 = 0x2A;
/// Present Position: address 56 (0x38), two bytes (STS3215 and SCS0009
/// memory tables).
pub const PRESENT_POSITION: u8 = 0x38;
/// Write instruction.
pub const WRITE: u8 = 0x03;
/// Sync Write instruction.
pub const SYNC_WRITE: u8 = 0x83;
/// Read instruction.
pub const READ: u8 = 0x02;
/// Ping instruction.
pub const PING: u8 = 0x01;

/// Which series' byte order 16-bit values take.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Series {
    /// STS: little-endian.
    Sts,
    /// SCS: big-endian.
    Scs,
}

impl Series {
    /// A 16-bit value in this series' byte order.
    pub fn word(self, v: u16) -> [u8; 2] {
        match self {
            Series::Sts => v.to_le_bytes(),
            Series::Scs => v.to_be_bytes(),
        }
    }

    /// A 16-bit value read in this series' byte order.
    pub fn read_word(self, b: [u8; 2]) -> u16 {
        match self {
            Series::Sts => u16::from_le_bytes(b),
            Series::Scs => u16::from_be_bytes(b),
        }
    }
}

/// One packet.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Servo ID (`0xFE` broadcast).
    pub id: u8,
    /// Instruction (or, in a reply, the error byte).
    pub instruction: u8,
    /// Parameters.
    pub params: Vec<u8, MAX_PARAMS>,
}

impl Packet {
    /// Write of Goal Position to one servo.
    pub fn write_goal(id: u8, position: u16, series: Series) -> Self {
        let [a, b] = series.word(position);
        let mut params = Vec::new();
        let _ = params.extend_from_slice(&[GOAL_POSITION, a, b]);
        Packet {
            id,
            instruction: WRITE,
            params,
        }
    }

    /// Read of `length` bytes from `address` of one servo; the servo
    /// answers with a status packet (its error byte where the instruction
    /// is) holding the bytes.
    pub fn read(id: u8, address: u8, length: u8) -> Self {
        let mut params = Vec::new();
        let _ = params.extend_from_slice(&[address, length]);
        Packet {
            id,
            instruction: READ,
            params,
        }
    }

    /// Sync Write of Goal Position to several servos: address, data length
    /// 2, then `id, position` for each.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] if it does not fit.
    pub fn sync_write_goal(targets: &[(u8, u16)], series: Series) -> Result<Self, CodecError> {
        let mut params: Vec<u8, MAX_PARAMS> = Vec::new();
        let e = |_| CodecError::OutOfRange;
        params.extend_from_slice(&[GOAL_POSITION, 2]).map_err(e)?;
        for &(id, pos) in targets {
            let [a, b] = series.word(pos);
            params.extend_from_slice(&[id, a, b]).map_err(e)?;
        }
        Ok(Packet {
            id: BROADCAST,
            instruction: SYNC_WRITE,
            params,
        })
    }

    /// For a Sync Write of Goal Position: the `(id, position)` pairs.
    pub fn goals(&self, series: Series) -> Option<impl Iterator<Item = (u8, u16)> + '_> {
        match (self.instruction, self.params.first(), self.params.get(1)) {
            (SYNC_WRITE, Some(&GOAL_POSITION), Some(&2))
                if (self.params.len() - 2).is_multiple_of(3) =>
            {
                Some(
                    self.params
                        .get(2..)
                        .unwrap_or(&[])
                        .chunks_exact(3)
                        .map(move |c| match c {
                            [id, a, b] => (*id, series.read_word([*a, *b])),
                            _ => (0, 0),
                        }),
                )
            }
            _ => None,
        }
    }
}

/// Encodes `p` into `out`; returns the length.
///
/// # Errors
/// [`CodecError::BufferTooSmall`].
pub fn encode(p: &Packet, out: &mut [u8]) -> Result<usize, CodecError> {
    let len = u8::try_from(p.params.len() + 2).map_err(|_| CodecError::OutOfRange)?;
    let mut w = Writer::new(out);
    w.bytes(&[0xFF, 0xFF, p.id, len, p.instruction])?;
    w.bytes(&p.params)?;
    let sum = inverted_sum(w.written(2));
    w.byte(sum)?;
    Ok(w.len())
}

const HEADER: [u8; 2] = [0xFF, 0xFF];

/// Streaming decoder for Feetech packets.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    window: Window<{ MAX_PARAMS + 8 }>,
}

impl Decoder {
    /// A decoder.
    pub fn new() -> Self {
        Decoder::default()
    }

    /// Feeds one byte.
    pub fn push(&mut self, byte: u8) -> Option<Result<Packet, CodecError>> {
        let _ = self.window.push(byte);
        self.resync();
        let buf = self.window.as_slice();
        let len = usize::from(*buf.get(3)?);
        // An ID of 0xFF cannot follow the header (it would be a third FF).
        if !(2..=MAX_PARAMS + 2).contains(&len) || buf.get(2) == Some(&0xFF) {
            self.window.drop_front(1);
            self.resync();
            return Some(Err(CodecError::Malformed));
        }
        let total = len + 4;
        if buf.len() < total {
            return None;
        }
        let frame = buf.get(..total).unwrap_or(&[]);
        let (body, sum) = frame.split_at(total - 1);
        let r = if sum == [inverted_sum(body.get(2..).unwrap_or(&[]))] {
            let b = |i: usize| body.get(i).copied().unwrap_or(0);
            Vec::from_slice(body.get(5..).unwrap_or(&[]))
                .map(|params| Packet {
                    id: b(2),
                    instruction: b(4),
                    params,
                })
                .map_err(|_| CodecError::TooLong)
        } else {
            Err(CodecError::Checksum)
        };
        Some(self.window.settle(r, total, &HEADER))
    }

    fn resync(&mut self) {
        self.window.align(&HEADER);
    }
}

impl super::Decoder for Decoder {
    type Frame = Packet;

    fn push(&mut self, byte: u8) -> Option<Result<Packet, CodecError>> {
        Decoder::push(self, byte)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::testing::feed_all;
    use proptest::prelude::*;

    fn enc(p: &Packet) -> std::vec::Vec<u8> {
        let mut b = [0u8; 200];
        let n = encode(p, &mut b).unwrap();
        b[..n].to_vec()
    }

    #[test]
    fn read_of_present_position_is_the_manuals_packet() {
        // FF FF ID LEN=4 READ=02 addr=0x38 len=2 checksum ~(1+4+2+0x38+2).
        let mut buf = [0u8; 16];
        let n = encode(&Packet::read(1, PRESENT_POSITION, 2), &mut buf).unwrap();
        let sum = !(1u32 + 4 + 2 + 0x38 + 2) as u8;
        assert_eq!(&buf[..n], &[0xFF, 0xFF, 1, 4, 2, 0x38, 2, sum]);
    }

    #[test]
    fn hand_computed_vectors() {
        // Write Goal Position 2048 (0x0800) to ID 1, STS (little-endian):
        // FF FF 01 05 03 2A 00 08, checksum ~(01+05+03+2A+00+08) = ~0x3B = 0xC4.
        assert_eq!(
            enc(&Packet::write_goal(1, 2048, Series::Sts)),
            [0xFF, 0xFF, 0x01, 0x05, 0x03, 0x2A, 0x00, 0x08, 0xC4]
        );
        // The same on SCS (big-endian): 08 00, same checksum.
        assert_eq!(
            enc(&Packet::write_goal(1, 2048, Series::Scs)),
            [0xFF, 0xFF, 0x01, 0x05, 0x03, 0x2A, 0x08, 0x00, 0xC4]
        );
        // Sync Write IDs 1 and 2 to 0x0100 and 0x0200 (STS): FE, length 10,
        // 83, 2A 02, 01 00 01, 02 00 02; ~(FE+0A+83+2A+02+01+00+01+02+00+02) = ~0x1BD → 0x42.
        let p = Packet::sync_write_goal(&[(1, 0x100), (2, 0x200)], Series::Sts).unwrap();
        assert_eq!(
            enc(&p),
            [
                0xFF, 0xFF, 0xFE, 0x0A, 0x83, 0x2A, 0x02, 0x01, 0x00, 0x01, 0x02, 0x00, 0x02, 0x42
            ]
        );
        assert_eq!(
            p.goals(Series::Sts).unwrap().collect::<std::vec::Vec<_>>(),
            [(1, 0x100), (2, 0x200)]
        );
    }

    proptest! {
        #[test]
        fn round_trips_between_garbage(targets in proptest::collection::vec(proptest::collection::vec((0u8..0xFE, any::<u16>()), 1..8), 1..6), junk in proptest::collection::vec(proptest::collection::vec(0u8..0xFF, 0..6), 6), scs in any::<bool>()) {
            let series = if scs { Series::Scs } else { Series::Sts };
            let ps: std::vec::Vec<Packet> = targets.iter().map(|t| Packet::sync_write_goal(t, series).unwrap()).collect();
            let mut stream = std::vec::Vec::new();
            for (i, p) in ps.iter().enumerate() {
                stream.extend_from_slice(&junk[i]);
                stream.extend_from_slice(&enc(p));
            }
            let mut d = Decoder::new();
            let got: std::vec::Vec<Packet> = feed_all(|x| d.push(x), &stream).into_iter().filter_map(Result::ok).collect();
            prop_assert_eq!(&got, &ps);
            for (p, t) in got.iter().zip(&targets) {
                prop_assert_eq!(&p.goals(series).unwrap().collect::<std::vec::Vec<_>>(), t);
            }
        }

        #[test]
        fn decoder_never_panics(bytes in proptest::collection::vec(prop_oneof![Just(0xFFu8), any::<u8>()], 0..400)) {
            let mut d = Decoder::new();
            for b in bytes { let _ = d.push(b); }
        }
    }
}
