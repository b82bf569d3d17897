//! ROBOTIS Dynamixel Protocol 2.0.
//!
//! Source: ROBOTIS e-Manual, "Protocol 2.0": a packet is the header
//! `FF FF FD 00`, the ID, the length (2 bytes, little-endian: instruction +
//! parameters + 2 CRC bytes, after stuffing), the instruction, the
//! parameters and a CRC-16 (polynomial `0x8005`, initial 0, not reflected)
//! over everything before it. Inside the instruction and parameters any
//! `FF FF FD` gets an extra `FD` (byte stuffing), so the header cannot
//! appear there.

use super::{CodecError, Window, Writer};
use heapless::Vec;

/// Most parameter bytes a [`Packet`] holds.
pub const MAX_PARAMS: usize = 250;
/// The broadcast ID.
pub const BROADCAST: u8 = 0xFE;

/// X-series control table: Torque Enable (1 byte).
pub const TORQUE_ENABLE: u16 = 64;
/// X-series control table: Profile Velocity (4 bytes, 0.229 rpm units).
pub const PROFILE_VELOCITY: u16 = 112;
/// X-series control table: Goal Position (4 bytes, ticks).
pub const GOAL_POSITION: u16 = 116;
/// X-series control table: Present Position (4 bytes, ticks).
pub const PRESENT_POSITION: u16 = 132;

/// Instruction codes.
pub mod inst {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read.
    pub const READ: u8 = 0x02;
    /// Write.
    pub const WRITE: u8 = 0x03;
    /// Sync Read.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync Write.
    pub const SYNC_WRITE: u8 = 0x83;
    /// Status (a device's reply).
    pub const STATUS: u8 = 0x55;
}

/// One packet: ID, instruction and parameters (unstuffed). A status
/// packet's first parameter is its error byte.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Device ID (0–252, `0xFE` broadcast).
    pub id: u8,
    /// Instruction code ([`inst`]).
    pub instruction: u8,
    /// Parameters, unstuffed.
    pub params: Vec<u8, MAX_PARAMS>,
}

fn params(bytes: &[u8]) -> Result<Vec<u8, MAX_PARAMS>, CodecError> {
    Vec::from_slice(bytes).map_err(|_| CodecError::OutOfRange)
}

impl Packet {
    /// A packet with raw parameters.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] for more than [`MAX_PARAMS`] bytes.
    pub fn new(id: u8, instruction: u8, p: &[u8]) -> Result<Self, CodecError> {
        Ok(Packet {
            id,
            instruction,
            params: params(p)?,
        })
    }

    /// Ping.
    pub fn ping(id: u8) -> Self {
        Packet {
            id,
            instruction: inst::PING,
            params: Vec::new(),
        }
    }

    /// Read `length` bytes from `address`.
    pub fn read(id: u8, address: u16, length: u16) -> Self {
        let [a0, a1] = address.to_le_bytes();
        let [l0, l1] = length.to_le_bytes();
        let mut p = Vec::new();
        let _ = p.extend_from_slice(&[a0, a1, l0, l1]);
        Packet {
            id,
            instruction: inst::READ,
            params: p,
        }
    }

    /// Write `data` at `address`.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] if the data does not fit.
    pub fn write(id: u8, address: u16, data: &[u8]) -> Result<Self, CodecError> {
        let mut p: Vec<u8, MAX_PARAMS> = Vec::new();
        p.extend_from_slice(&address.to_le_bytes())
            .map_err(|_| CodecError::OutOfRange)?;
        p.extend_from_slice(data)
            .map_err(|_| CodecError::OutOfRange)?;
        Ok(Packet {
            id,
            instruction: inst::WRITE,
            params: p,
        })
    }

    /// Sync Write: the same `length` bytes at `address` of each device, each
    /// `(id, data)` with `data.len() == length`; broadcast.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] if a data block has the wrong length or it does
    /// not fit.
    pub fn sync_write(
        address: u16,
        length: u16,
        blocks: &[(u8, &[u8])],
    ) -> Result<Self, CodecError> {
        let mut p: Vec<u8, MAX_PARAMS> = Vec::new();
        let e = |_| CodecError::OutOfRange;
        p.extend_from_slice(&address.to_le_bytes()).map_err(e)?;
        p.extend_from_slice(&length.to_le_bytes()).map_err(e)?;
        for (id, data) in blocks {
            if data.len() != usize::from(length) {
                return Err(CodecError::OutOfRange);
            }
            p.push(*id).map_err(|_| CodecError::OutOfRange)?;
            p.extend_from_slice(data).map_err(e)?;
        }
        Ok(Packet {
            id: BROADCAST,
            instruction: inst::SYNC_WRITE,
            params: p,
        })
    }

    /// Sync Read of `length` bytes at `address` from each of `ids`;
    /// broadcast. Each device answers with its own status packet.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] if it does not fit.
    pub fn sync_read(address: u16, length: u16, ids: &[u8]) -> Result<Self, CodecError> {
        let mut p: Vec<u8, MAX_PARAMS> = Vec::new();
        let e = |_| CodecError::OutOfRange;
        p.extend_from_slice(&address.to_le_bytes()).map_err(e)?;
        p.extend_from_slice(&length.to_le_bytes()).map_err(e)?;
        p.extend_from_slice(ids).map_err(e)?;
        Ok(Packet {
            id: BROADCAST,
            instruction: inst::SYNC_READ,
            params: p,
        })
    }

    /// A status packet (a device's reply) with its error byte and data.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] if it does not fit.
    pub fn status(id: u8, error: u8, data: &[u8]) -> Result<Self, CodecError> {
        let mut p: Vec<u8, MAX_PARAMS> = Vec::new();
        p.push(error).map_err(|_| CodecError::OutOfRange)?;
        p.extend_from_slice(data)
            .map_err(|_| CodecError::OutOfRange)?;
        Ok(Packet {
            id,
            instruction: inst::STATUS,
            params: p,
        })
    }

    /// For a status packet: its error byte (bit 7 the hardware-alert flag,
    /// bits 0–6 the error number) and data.
    pub fn as_status(&self) -> Option<(u8, &[u8])> {
        if self.instruction != inst::STATUS {
            return None;
        }
        let (&err, data) = self.params.split_first()?;
        Some((err, data))
    }

    /// For a Read or Sync Read / Write: the `(address, length)` fields.
    pub fn address_length(&self) -> Option<(u16, u16)> {
        match (
            self.params.first(),
            self.params.get(1),
            self.params.get(2),
            self.params.get(3),
        ) {
            (Some(&a0), Some(&a1), Some(&l0), Some(&l1)) => {
                Some((u16::from_le_bytes([a0, a1]), u16::from_le_bytes([l0, l1])))
            }
            _ => None,
        }
    }
}

/// The bitwise CRC-16 of one byte shifted in, for the table.
const fn crc16_byte(b: u8) -> u16 {
    let mut crc = (b as u16) << 8;
    let mut k = 0;
    while k < 8 {
        crc = if crc & 0x8000 != 0 {
            (crc << 1) ^ 0x8005
        } else {
            crc << 1
        };
        k += 1;
    }
    crc
}

/// 256 entries, computed at compile time (512 bytes of flash). The index is
/// checked by the compiler during const evaluation, so it cannot panic at
/// run time; `get_mut` is not yet usable in constants.
#[allow(clippy::indexing_slicing)]
const CRC16_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        t[i] = crc16_byte(i as u8);
        i += 1;
    }
    t
};

/// The table for two bytes at a time: `T2[x]` is the CRC step of byte `x`
/// followed by a zero byte, `((T[x] & 0xFF) << 8) ^ T[T[x] >> 8]`. Because
/// the table is linear over XOR, two bytes `b0, b1` then step as
/// `T2[(crc >> 8) ^ b0] ^ T[(crc & 0xFF) ^ b1]`: two independent look-ups
/// instead of a chain of two.
#[allow(clippy::indexing_slicing)]
const CRC16_TABLE2: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let x = CRC16_TABLE[i];
        t[i] = ((x & 0xFF) << 8) ^ CRC16_TABLE[(x >> 8) as usize];
        i += 1;
    }
    t
};

/// The e-Manual's CRC-16: polynomial `0x8005`, initial 0, MSB first, by
/// table (the e-Manual's `update_crc` is the one-byte table method; this
/// takes two bytes a step with a second table).
pub fn crc16(bytes: &[u8]) -> u16 {
    let t1 = |i: u16| CRC16_TABLE.get(usize::from(i & 0xFF)).copied().unwrap_or(0);
    let t2 = |i: u16| {
        CRC16_TABLE2
            .get(usize::from(i & 0xFF))
            .copied()
            .unwrap_or(0)
    };
    let mut pairs = bytes.chunks_exact(2);
    let mut crc = 0u16;
    for p in &mut pairs {
        if let [b0, b1] = *p {
            crc = t2((crc >> 8) ^ u16::from(b0)) ^ t1(crc ^ u16::from(b1));
        }
    }
    for &b in pairs.remainder() {
        crc = (crc << 8) ^ t1((crc >> 8) ^ u16::from(b));
    }
    crc
}

/// Writes `bytes`, adding an `FD` after every `FF FF FD`.
fn stuffed(w: &mut Writer<'_>, bytes: impl IntoIterator<Item = u8>) -> Result<(), CodecError> {
    let mut run = 0u8; // how much of FF FF FD has just been written
    for b in bytes {
        w.byte(b)?;
        run = match (run, b) {
            (0, 0xFF) | (1, 0xFF) => run + 1,
            (2, 0xFF) => 2,
            (2, 0xFD) => {
                w.byte(0xFD)?;
                0
            }
            _ => 0,
        };
    }
    Ok(())
}

/// Removes the `FD` stuffed after each `FF FF FD`.
fn unstuff(bytes: &[u8]) -> Result<Vec<u8, { MAX_PARAMS + 1 }>, CodecError> {
    let mut out: Vec<u8, { MAX_PARAMS + 1 }> = Vec::new();
    let mut run = 0u8;
    let mut skip = false;
    for &b in bytes {
        if skip {
            skip = false;
            if b != 0xFD {
                return Err(CodecError::Malformed);
            }
            continue;
        }
        out.push(b).map_err(|_| CodecError::TooLong)?;
        run = match (run, b) {
            (0, 0xFF) | (1, 0xFF) => run + 1,
            (2, 0xFF) => 2,
            (2, 0xFD) => {
                skip = true;
                0
            }
            _ => 0,
        };
    }
    if skip {
        return Err(CodecError::Malformed);
    }
    Ok(out)
}

/// Whether `bytes` holds `FF FF FD`, the sequence stuffing must break.
fn needs_stuffing(bytes: &[u8]) -> bool {
    bytes.windows(3).any(|w| w == [0xFF, 0xFF, 0xFD])
}

/// Fills in the length field of a packet written up to its body and
/// appends the CRC; returns the packet's length.
fn seal(w: &mut Writer<'_>) -> Result<usize, CodecError> {
    let len = u16::try_from(w.len() - 7 + 2).map_err(|_| CodecError::OutOfRange)?;
    let [l0, l1] = len.to_le_bytes();
    w.set(5, l0)?;
    w.set(6, l1)?;
    let crc = crc16(w.written(0));
    w.bytes(&crc.to_le_bytes())?;
    Ok(w.len())
}

/// Header, ID, length, the stuffed `body` (instruction and parameters) and
/// the CRC. The body is copied in one go unless it holds `FF FF FD`.
fn frame(id: u8, body: &[u8], out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out);
    w.bytes(&[0xFF, 0xFF, 0xFD, 0x00, id, 0, 0])?;
    if needs_stuffing(body) {
        stuffed(&mut w, body.iter().copied())?;
    } else {
        w.bytes(body)?;
    }
    seal(&mut w)
}

/// Encodes `p` into `out`, stuffing and adding the CRC; returns the length.
///
/// # Errors
/// [`CodecError::BufferTooSmall`].
pub fn encode(p: &Packet, out: &mut [u8]) -> Result<usize, CodecError> {
    let mut body = [0u8; MAX_PARAMS + 1];
    let n = p.params.len() + 1;
    let dst = body.get_mut(..n).ok_or(CodecError::OutOfRange)?;
    if let Some((first, rest)) = dst.split_first_mut() {
        *first = p.instruction;
        rest.copy_from_slice(&p.params);
    }
    frame(p.id, body.get(..n).unwrap_or(&[]), out)
}

/// Encodes a Sync Write of `length` bytes at `address` for each `(id, data)`
/// straight into `out`: the same bytes as `encode(&Packet::sync_write(…))`
/// without building the packet first (the per-tick hot path).
///
/// # Errors
/// [`CodecError::OutOfRange`] if a block has the wrong length or they do not fit
/// one packet; [`CodecError::BufferTooSmall`].
pub fn encode_sync_write(
    address: u16,
    length: u16,
    blocks: &[(u8, &[u8])],
    out: &mut [u8],
) -> Result<usize, CodecError> {
    // Written in place, unstuffed; stuffed afterwards only if needed (rare).
    let mut w = Writer::new(out);
    let [a0, a1] = address.to_le_bytes();
    let [l0, l1] = length.to_le_bytes();
    w.bytes(&[
        0xFF,
        0xFF,
        0xFD,
        0x00,
        BROADCAST,
        0,
        0,
        inst::SYNC_WRITE,
        a0,
        a1,
        l0,
        l1,
    ])?;
    for (id, data) in blocks {
        if data.len() != usize::from(length) {
            return Err(CodecError::OutOfRange);
        }
        w.byte(*id)?;
        w.bytes(data)?;
    }
    if w.len() - 7 > MAX_PARAMS + 1 {
        return Err(CodecError::OutOfRange);
    }
    if needs_stuffing(w.written(7)) {
        let mut body = [0u8; MAX_PARAMS + 1];
        let n = w.len() - 7;
        body.get_mut(..n)
            .ok_or(CodecError::OutOfRange)?
            .copy_from_slice(w.written(7));
        return frame(BROADCAST, body.get(..n).unwrap_or(&[]), out);
    }
    seal(&mut w)
}

/// Streaming decoder for Protocol 2.0 packets (instruction or status).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    window: Window<{ 2 * MAX_PARAMS + 16 }>,
}

const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];

impl Decoder {
    /// A decoder.
    pub fn new() -> Self {
        Decoder::default()
    }

    /// Feeds one byte.
    pub fn push(&mut self, byte: u8) -> Option<Result<Packet, CodecError>> {
        if let Err(e) = self.window.push(byte) {
            self.resync();
            return Some(Err(e));
        }
        self.resync();
        let buf = self.window.as_slice();
        if buf.len() < 7 {
            return None;
        }
        let len = usize::from(u16::from_le_bytes([
            buf.get(5).copied().unwrap_or(0),
            buf.get(6).copied().unwrap_or(0),
        ]));
        if len < 3 || 7 + len > 2 * MAX_PARAMS + 16 {
            self.window.drop_front(1);
            self.resync();
            return Some(Err(if len < 3 {
                CodecError::Malformed
            } else {
                CodecError::TooLong
            }));
        }
        let total = 7 + len;
        if buf.len() < total {
            return None;
        }
        let result = Self::parse(buf.get(..total).unwrap_or(&[]));
        Some(self.window.settle(result, total, &HEADER))
    }

    fn resync(&mut self) {
        self.window.align(&HEADER);
    }

    fn parse(frame: &[u8]) -> Result<Packet, CodecError> {
        let n = frame.len();
        let (body, crc) = frame.split_at(n.saturating_sub(2));
        let want = crc16(body);
        if crc != want.to_le_bytes() {
            return Err(CodecError::Checksum);
        }
        let id = *body.get(4).ok_or(CodecError::Malformed)?;
        let rest = unstuff(body.get(7..).unwrap_or(&[]))?;
        let (&instruction, p) = rest.split_first().ok_or(CodecError::Malformed)?;
        Ok(Packet {
            id,
            instruction,
            params: Vec::from_slice(p).map_err(|_| CodecError::TooLong)?,
        })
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
        let mut b = [0u8; 600];
        let n = encode(p, &mut b).unwrap();
        b[..n].to_vec()
    }

    #[test]
    fn e_manual_vectors() {
        // e-Manual, Protocol 2.0, "Ping" example 1: ID 1.
        assert_eq!(
            enc(&Packet::ping(1)),
            [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]
        );
        // Its status packet: model 1030 (06 04), firmware 38 (26).
        assert_eq!(
            enc(&Packet::status(1, 0, &[0x06, 0x04, 0x26]).unwrap()),
            [
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D
            ]
        );
        // "Read": Present Position (132), 4 bytes, ID 1.
        assert_eq!(
            enc(&Packet::read(1, PRESENT_POSITION, 4)),
            [
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15
            ]
        );
        // "Write": 512 to Goal Position (116), ID 1.
        assert_eq!(
            enc(&Packet::write(1, GOAL_POSITION, &512u32.to_le_bytes()).unwrap()),
            [
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x09, 0x00, 0x03, 0x74, 0x00, 0x00, 0x02, 0x00, 0x00,
                0xCA, 0x89
            ]
        );
        // "Sync Write": Goal Position 150 to ID 1 and 170 to ID 2.
        let p = Packet::sync_write(
            GOAL_POSITION,
            4,
            &[(1, &150u32.to_le_bytes()), (2, &170u32.to_le_bytes())],
        )
        .unwrap();
        assert_eq!(
            enc(&p),
            [
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 0x74, 0x00, 0x04, 0x00, 0x01, 0x96,
                0x00, 0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00, 0x82, 0x87
            ]
        );
        // "Sync Read": Present Position of IDs 1 and 2.
        assert_eq!(
            enc(&Packet::sync_read(PRESENT_POSITION, 4, &[1, 2]).unwrap()),
            [
                0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02,
                0xCE, 0xFA
            ]
        );
    }

    #[test]
    fn table_crc_matches_the_bitwise_definition() {
        fn bitwise(bytes: &[u8]) -> u16 {
            let mut crc = 0u16;
            for &b in bytes {
                crc ^= u16::from(b) << 8;
                for _ in 0..8 {
                    crc = if crc & 0x8000 != 0 {
                        (crc << 1) ^ 0x8005
                    } else {
                        crc << 1
                    };
                }
            }
            crc
        }
        let data: std::vec::Vec<u8> = (0..1000u32).map(|i| (i * 37 + i / 7) as u8).collect();
        for n in 0..data.len() {
            assert_eq!(crc16(&data[..n]), bitwise(&data[..n]));
        }
    }

    #[test]
    fn stuffing_adds_fd_and_counts_it_in_the_length() {
        // e-Manual: "FF FF FD" inside the packet becomes "FF FF FD FD".
        let p = Packet::write(1, 0x0000, &[0xFF, 0xFF, 0xFD]).unwrap();
        let b = enc(&p);
        assert_eq!(&b[7..14], &[0x03, 0x00, 0x00, 0xFF, 0xFF, 0xFD, 0xFD]);
        assert_eq!(u16::from_le_bytes([b[5], b[6]]), 9);
        let mut d = Decoder::new();
        assert_eq!(feed_all(|x| d.push(x), &b), [Ok(p)]);
    }

    #[test]
    fn decoder_rejects_bad_crc_and_finds_the_next_packet() {
        let good = enc(&Packet::ping(7));
        let mut bad = good.clone();
        bad[7] = 0x02;
        let mut stream = std::vec![0x00, 0xFF, 0xFF, 0x12];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let mut d = Decoder::new();
        let out = feed_all(|x| d.push(x), &stream);
        assert!(out.contains(&Err(CodecError::Checksum)));
        assert_eq!(out.last(), Some(&Ok(Packet::ping(7))));
    }

    fn arb_packet() -> impl Strategy<Value = Packet> {
        (
            0u8..=0xFE,
            any::<u8>(),
            proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(0xFD), any::<u8>()], 0..120),
        )
            .prop_map(|(id, i, p)| Packet::new(id, i, &p).unwrap())
    }

    proptest! {
        #[test]
        fn every_frame_is_found_between_garbage(ps in proptest::collection::vec(arb_packet(), 1..8), junk in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..12), 8)) {
            let mut stream = std::vec::Vec::new();
            for (i, p) in ps.iter().enumerate() {
                // Garbage that cannot complete a header before the frame.
                let j: std::vec::Vec<u8> = junk[i].iter().map(|&b| if b == 0xFF { 0x00 } else { b }).collect();
                stream.extend_from_slice(&j);
                stream.extend_from_slice(&enc(p));
            }
            let mut d = Decoder::new();
            let got: std::vec::Vec<Packet> = feed_all(|x| d.push(x), &stream).into_iter().filter_map(Result::ok).collect();
            prop_assert_eq!(got, ps);
        }

        #[test]
        fn stuffing_round_trips(data in proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(0xFD), Just(0x00)], 0..200)) {
            let mut b = [0u8; 600];
            let mut w = Writer::new(&mut b);
            stuffed(&mut w, data.iter().copied()).unwrap();
            let n = w.len();
            let s = &b[..n];
            // No unstuffed header remains: every FF FF FD is followed by FD.
            for k in 0..n.saturating_sub(2) {
                if s[k..k + 3] == [0xFF, 0xFF, 0xFD] {
                    prop_assert_eq!(s.get(k + 3), Some(&0xFD));
                }
            }
            let back = unstuff(s).unwrap();
            prop_assert_eq!(back.as_slice(), data.as_slice());
        }

        #[test]
        fn decoder_never_panics(bytes in proptest::collection::vec(prop_oneof![Just(0xFFu8), Just(0xFD), Just(0x00), any::<u8>()], 0..600)) {
            let mut d = Decoder::new();
            for b in bytes {
                let _ = d.push(b);
            }
        }
    }
}
