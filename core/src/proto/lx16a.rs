//! HiWonder LX-16A serial bus servos.
//!
//! Source: HiWonder (LewanSoul) "Bus Servo Communication Protocol": a frame
//! is `55 55`, the ID, the length (parameters + 3), the command, the
//! parameters (16-bit values little-endian), and the checksum
//! `~(ID + Length + Cmd + Prm1 + … + PrmN) & 0xFF`. IDs are 0–253, 254
//! broadcasts.

use super::{CodecError, Window, Writer, inverted_sum};

/// SERVO_MOVE_TIME_WRITE: move to a position (0–1000, 0.24° each) in a time
/// (0–30000 ms).
pub const MOVE_TIME_WRITE: u8 = 1;
/// SERVO_POS_READ: ask for the position; the reply carries it as a signed
/// 16-bit value.
pub const POS_READ: u8 = 28;
/// SERVO_LOAD_OR_UNLOAD_WRITE: 0 unloads (motor off), 1 loads.
pub const LOAD_OR_UNLOAD_WRITE: u8 = 31;

/// The broadcast ID.
pub const BROADCAST: u8 = 254;

/// A message on an LX-16A bus.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Message {
    /// Move to `position` (0–1000) over `time_ms` (0–30000).
    MoveTimeWrite {
        /// Target, 0–1000.
        position: u16,
        /// Duration in ms, 0–30000.
        time_ms: u16,
    },
    /// Position request (host to servo).
    PosRead,
    /// Position reply (servo to host); may be slightly negative.
    PosReply(i16),
    /// Motor power on (`true`) or off.
    LoadOrUnload(bool),
}

/// Encodes `msg` for servo `id` into `out`; returns the length.
///
/// # Errors
/// [`CodecError::OutOfRange`] for an ID above 254, a position above 1000 or a
/// time above 30000 ms; [`CodecError::BufferTooSmall`].
pub fn encode(id: u8, msg: &Message, out: &mut [u8]) -> Result<usize, CodecError> {
    if id > BROADCAST {
        return Err(CodecError::OutOfRange);
    }
    let mut p = [0u8; 4];
    let (cmd, n) = match *msg {
        Message::MoveTimeWrite { position, time_ms } => {
            if position > 1000 || time_ms > 30_000 {
                return Err(CodecError::OutOfRange);
            }
            let [a, b] = position.to_le_bytes();
            let [c, d] = time_ms.to_le_bytes();
            p = [a, b, c, d];
            (MOVE_TIME_WRITE, 4)
        }
        Message::PosRead => (POS_READ, 0),
        Message::PosReply(v) => {
            let [a, b] = v.to_le_bytes();
            p[0] = a;
            p[1] = b;
            (POS_READ, 2)
        }
        Message::LoadOrUnload(on) => {
            p[0] = u8::from(on);
            (LOAD_OR_UNLOAD_WRITE, 1)
        }
    };
    let params = p.get(..n).unwrap_or(&[]);
    let mut w = Writer::new(out);
    w.bytes(&[0x55, 0x55, id, (n + 3) as u8, cmd])?;
    w.bytes(params)?;
    let sum = inverted_sum(w.written(2));
    w.byte(sum)?;
    Ok(w.len())
}

const HEADER: [u8; 2] = [0x55, 0x55];

/// One LX-16A frame of any command, undecoded: what a device model needs,
/// since the protocol has some thirty commands and [`Message`] names only
/// those a host streams with.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// The servo ID (254: broadcast).
    pub id: u8,
    /// The command number.
    pub command: u8,
    params: [u8; 4],
    len: u8,
}

impl Frame {
    /// A frame of `command` for `id` with up to four parameter bytes.
    ///
    /// # Errors
    /// [`CodecError::OutOfRange`] for an ID above 254 or more than four bytes.
    pub fn new(id: u8, command: u8, params: &[u8]) -> Result<Self, CodecError> {
        let mut p = [0u8; 4];
        if id > BROADCAST || params.len() > p.len() {
            return Err(CodecError::OutOfRange);
        }
        for (d, s) in p.iter_mut().zip(params) {
            *d = *s;
        }
        Ok(Frame {
            id,
            command,
            params: p,
            len: params.len() as u8,
        })
    }

    /// Its parameter bytes.
    pub fn params(&self) -> &[u8] {
        self.params.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Encodes it into `out`; returns the length.
    ///
    /// # Errors
    /// [`CodecError::BufferTooSmall`].
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, CodecError> {
        let mut w = Writer::new(out);
        w.bytes(&[0x55, 0x55, self.id, self.len + 3, self.command])?;
        w.bytes(self.params())?;
        let sum = inverted_sum(w.written(2));
        w.byte(sum)?;
        Ok(w.len())
    }
}

/// Streaming decoder for LX-16A frames, either direction.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    window: Window<16>,
}

impl Decoder {
    /// A decoder.
    pub fn new() -> Self {
        Decoder::default()
    }

    /// Feeds one byte; a good frame comes back as `(id, message)`.
    pub fn push(&mut self, byte: u8) -> Option<Result<(u8, Message), CodecError>> {
        self.push_frame(byte)
            .map(|r| r.and_then(|f| Self::message(&f).map(|m| (f.id, m))))
    }

    /// Feeds one byte; a frame with a good checksum comes back whatever its
    /// command.
    pub fn push_frame(&mut self, byte: u8) -> Option<Result<Frame, CodecError>> {
        let _ = self.window.push(byte);
        self.resync();
        let buf = self.window.as_slice();
        let len = usize::from(*buf.get(3)?);
        if !(3..=7).contains(&len) {
            self.window.drop_front(1);
            self.resync();
            return Some(Err(CodecError::Malformed));
        }
        let total = len + 3;
        if buf.len() < total {
            return None;
        }
        let r = Self::parse(buf.get(..total).unwrap_or(&[]));
        Some(self.window.settle(r, total, &HEADER))
    }

    fn resync(&mut self) {
        self.window.align(&HEADER);
    }

    fn parse(frame: &[u8]) -> Result<Frame, CodecError> {
        let (body, sum) = frame.split_at(frame.len().saturating_sub(1));
        if sum != [inverted_sum(body.get(2..).unwrap_or(&[]))] {
            return Err(CodecError::Checksum);
        }
        let b = |i: usize| body.get(i).copied().unwrap_or(0);
        Frame::new(b(2), b(4), body.get(5..).unwrap_or(&[])).map_err(|_| CodecError::Malformed)
    }

    fn message(f: &Frame) -> Result<Message, CodecError> {
        let b = |i: usize| f.params().get(i).copied().unwrap_or(0);
        let (len, cmd) = (f.len + 3, f.command);
        let word = |i: usize| u16::from_le_bytes([b(i), b(1 + i)]);
        let msg = match (cmd, len) {
            (MOVE_TIME_WRITE, 7) => Message::MoveTimeWrite {
                position: word(0),
                time_ms: word(2),
            },
            (POS_READ, 3) => Message::PosRead,
            (POS_READ, 5) => Message::PosReply(word(0) as i16),
            (LOAD_OR_UNLOAD_WRITE, 4) if b(0) <= 1 => Message::LoadOrUnload(b(0) == 1),
            _ => return Err(CodecError::Malformed),
        };
        Ok(msg)
    }
}

impl super::Decoder for Decoder {
    type Frame = (u8, Message);

    fn push(&mut self, byte: u8) -> Option<Result<(u8, Message), CodecError>> {
        Decoder::push(self, byte)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::testing::feed_all;
    use proptest::prelude::*;

    fn enc(id: u8, m: &Message) -> std::vec::Vec<u8> {
        let mut b = [0u8; 16];
        let n = encode(id, m, &mut b).unwrap();
        b[..n].to_vec()
    }

    #[test]
    fn hand_computed_vectors() {
        // The protocol document gives the layout but no full example; by
        // hand: ID 1 to position 500 (F4 01) in 1000 ms (E8 03), length 7,
        // command 1; checksum ~(01+07+01+F4+01+E8+03) = ~0x1E9 → 0x16.
        assert_eq!(
            enc(
                1,
                &Message::MoveTimeWrite {
                    position: 500,
                    time_ms: 1000
                }
            ),
            [0x55, 0x55, 0x01, 0x07, 0x01, 0xF4, 0x01, 0xE8, 0x03, 0x16]
        );
        // POS_READ to ID 1: length 3, command 28 (0x1C): ~(01+03+1C) = ~0x20 = 0xDF.
        assert_eq!(
            enc(1, &Message::PosRead),
            [0x55, 0x55, 0x01, 0x03, 0x1C, 0xDF]
        );
        // Its reply, position 500: ~(01+05+1C+F4+01) = ~0x117 → 0xE8.
        assert_eq!(
            enc(1, &Message::PosReply(500)),
            [0x55, 0x55, 0x01, 0x05, 0x1C, 0xF4, 0x01, 0xE8]
        );
        // Unload ID 1: length 4, command 31 (0x1F), 0: ~(01+04+1F+00) = ~0x24 = 0xDB.
        assert_eq!(
            enc(1, &Message::LoadOrUnload(false)),
            [0x55, 0x55, 0x01, 0x04, 0x1F, 0x00, 0xDB]
        );
        let mut b = [0u8; 16];
        assert_eq!(
            encode(
                1,
                &Message::MoveTimeWrite {
                    position: 1001,
                    time_ms: 0
                },
                &mut b
            ),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(
            encode(255, &Message::PosRead, &mut b),
            Err(CodecError::OutOfRange)
        );
    }

    #[test]
    fn bad_checksum_is_rejected_and_stream_recovers() {
        let good = enc(3, &Message::PosRead);
        let mut bad = good.clone();
        bad[5] ^= 1;
        let mut stream = std::vec![0x55, 0x00];
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&good);
        let mut d = Decoder::new();
        let out = feed_all(|x| d.push(x), &stream);
        assert!(out.contains(&Err(CodecError::Checksum)));
        assert_eq!(out.last(), Some(&Ok((3, Message::PosRead))));
    }

    #[test]
    fn any_command_comes_through_as_a_frame() {
        // SERVO_ANGLE_LIMIT_READ (21) to ID 2, and its reply 0..1000: by
        // hand ~(02+03+15) = ~0x1A = 0xE5; ~(02+07+15+00+00+E8+03) = ~0x109
        // → 0xF6.
        let mut d = Decoder::new();
        let got = feed_all(|x| d.push_frame(x), &[0x55, 0x55, 2, 3, 21, 0xE5]);
        assert_eq!(got, [Ok(Frame::new(2, 21, &[]).unwrap())]);
        let mut b = [0u8; 16];
        let f = Frame::new(2, 21, &[0, 0, 0xE8, 0x03]).unwrap();
        let n = f.encode(&mut b).unwrap();
        assert_eq!(&b[..n], [0x55, 0x55, 2, 7, 21, 0, 0, 0xE8, 3, 0xF6]);
        // A typed decoder refuses what it has no message for.
        let mut d = Decoder::new();
        assert_eq!(
            feed_all(|x| d.push(x), &b[..n]),
            [Err(CodecError::Malformed)]
        );
        assert_eq!(Frame::new(1, 1, &[0; 5]), Err(CodecError::OutOfRange));
    }

    fn arb() -> impl Strategy<Value = (u8, Message)> {
        (
            0u8..=254,
            prop_oneof![
                (0u16..=1000, 0u16..=30000)
                    .prop_map(|(position, time_ms)| Message::MoveTimeWrite { position, time_ms }),
                Just(Message::PosRead),
                any::<i16>().prop_map(Message::PosReply),
                any::<bool>().prop_map(Message::LoadOrUnload),
            ],
        )
    }

    proptest! {
        #[test]
        fn round_trips_between_garbage(ms in proptest::collection::vec(arb(), 1..10), junk in proptest::collection::vec(proptest::collection::vec(0u8..0x55, 0..6), 10)) {
            let mut stream = std::vec::Vec::new();
            for (i, (id, m)) in ms.iter().enumerate() {
                stream.extend_from_slice(&junk[i]);
                stream.extend_from_slice(&enc(*id, m));
            }
            let mut d = Decoder::new();
            let got: std::vec::Vec<(u8, Message)> = feed_all(|x| d.push(x), &stream).into_iter().filter_map(Result::ok).collect();
            prop_assert_eq!(got, ms);
        }

        #[test]
        fn decoder_never_panics(bytes in proptest::collection::vec(prop_oneof![Just(0x55u8), any::<u8>()], 0..300)) {
            let mut d = Decoder::new();
            for b in bytes { let _ = d.push(b); }
        }
    }
}
