//! Pololu Maestro servo controllers: the compact protocol, the Pololu
//! protocol, Mini SSC, and the optional CRC-7.
//!
//! Source: Pololu Maestro Servo Controller User's Guide, section 5.e
//! "Serial Servo Commands" and 5.d "Serial Interface" (CRC). Targets are in
//! quarter-microseconds, sent as two 7-bit bytes, low first: 1500 µs is
//! 6000 = `0x70, 0x2E`.

use super::{CodecError, Window, Writer};
use heapless::Vec;

/// Most targets in one Set Multiple Targets command (the Mini Maestro 24 has
/// 24 channels).
pub const MAX_TARGETS: usize = 24;

/// A command from the host to a Maestro.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Command {
    /// `0x84`: target of one channel in quarter-µs (0 turns the output off).
    SetTarget {
        /// Channel, 0–127.
        channel: u8,
        /// Quarter-µs, 0–16383.
        target: u16,
    },
    /// `0x9F` (Mini Maestro only): targets of consecutive channels.
    SetMultipleTargets {
        /// First channel.
        first: u8,
        /// Quarter-µs for channels `first, first + 1, …`.
        targets: Vec<u16, MAX_TARGETS>,
    },
    /// `0x87`: speed limit, in 0.25 µs per 10 ms (0 = unlimited).
    SetSpeed {
        /// Channel.
        channel: u8,
        /// Speed units, 0–16383.
        speed: u16,
    },
    /// `0x89`: acceleration limit, in 0.25 µs per 10 ms per 80 ms (0 =
    /// unlimited, maximum 255).
    SetAcceleration {
        /// Channel.
        channel: u8,
        /// Acceleration units, 0–255.
        acceleration: u16,
    },
    /// `0x90`: asks for a channel's position; the reply is two bytes, low
    /// then high, in quarter-µs ([`decode_position`]).
    GetPosition {
        /// Channel.
        channel: u8,
    },
    /// `0x93`: asks whether any servo is still moving; the reply is one byte,
    /// `0x00` or `0x01`.
    GetMovingState,
    /// `0xA1`: asks for and clears the error register; the reply is two
    /// bytes, low then high ([`decode_errors`]).
    GetErrors,
    /// `0xA2`: sends every servo to its home position.
    GoHome,
}

/// How a command is framed on the wire.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// The compact protocol: the command byte, then data.
    Compact,
    /// The Pololu protocol: `0xAA`, the device number (0–127), the command
    /// byte with its top bit cleared, then data; lets several devices share a
    /// line.
    Pololu {
        /// Device number, 0–127 (12 by default).
        device: u8,
    },
}

impl Command {
    fn code(&self) -> u8 {
        match self {
            Command::SetTarget { .. } => 0x84,
            Command::SetMultipleTargets { .. } => 0x9F,
            Command::SetSpeed { .. } => 0x87,
            Command::SetAcceleration { .. } => 0x89,
            Command::GetPosition { .. } => 0x90,
            Command::GetMovingState => 0x93,
            Command::GetErrors => 0xA1,
            Command::GoHome => 0xA2,
        }
    }

    /// Bytes of the reply a Maestro sends to this command.
    pub fn reply_len(&self) -> usize {
        match self {
            Command::GetPosition { .. } | Command::GetErrors => 2,
            Command::GetMovingState => 1,
            _ => 0,
        }
    }
}

fn seven(x: u8) -> Result<u8, CodecError> {
    if x < 0x80 {
        Ok(x)
    } else {
        Err(CodecError::OutOfRange)
    }
}

fn fourteen(w: &mut Writer<'_>, v: u16) -> Result<(), CodecError> {
    if v > 0x3FFF {
        return Err(CodecError::OutOfRange);
    }
    w.byte((v & 0x7F) as u8)?;
    w.byte((v >> 7) as u8)
}

fn data(cmd: &Command, w: &mut Writer<'_>) -> Result<(), CodecError> {
    match cmd {
        Command::SetTarget { channel, target: v }
        | Command::SetSpeed { channel, speed: v }
        | Command::SetAcceleration {
            channel,
            acceleration: v,
        } => {
            w.byte(seven(*channel)?)?;
            fourteen(w, *v)
        }
        Command::SetMultipleTargets { first, targets } => {
            let n = u8::try_from(targets.len()).map_err(|_| CodecError::OutOfRange)?;
            if n == 0 || usize::from(*first) + targets.len() > 128 {
                return Err(CodecError::OutOfRange);
            }
            w.byte(n)?;
            w.byte(seven(*first)?)?;
            targets.iter().try_for_each(|&t| fourteen(w, t))
        }
        Command::GetPosition { channel } => w.byte(seven(*channel)?),
        Command::GetMovingState | Command::GetErrors | Command::GoHome => Ok(()),
    }
}

/// Encodes `cmd` with the given framing into `out`, returning its length.
///
/// # Errors
/// [`CodecError::OutOfRange`] for a channel above 127, a value above 16383, or an
/// empty or over-long target list; [`CodecError::BufferTooSmall`].
pub fn encode(cmd: &Command, framing: Framing, out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out);
    match framing {
        Framing::Compact => w.byte(cmd.code())?,
        Framing::Pololu { device } => {
            w.byte(0xAA)?;
            w.byte(seven(device)?)?;
            w.byte(cmd.code() & 0x7F)?;
        }
    }
    data(cmd, &mut w)?;
    Ok(w.len())
}

/// As [`encode`], followed by the CRC-7 byte the Maestro checks when its
/// "Enable CRC" setting is on.
///
/// # Errors
/// As [`encode`].
pub fn encode_with_crc(
    cmd: &Command,
    framing: Framing,
    out: &mut [u8],
) -> Result<usize, CodecError> {
    let n = encode(cmd, framing, out)?;
    let crc = crc7(out.get(..n).unwrap_or(&[]));
    let slot = out.get_mut(n).ok_or(CodecError::BufferTooSmall)?;
    *slot = crc;
    Ok(n + 1)
}

/// A Mini SSC command: `0xFF`, the channel (plus the Maestro's Mini SSC
/// offset), and a target 0–254 spanning the channel's configured range.
///
/// # Errors
/// [`CodecError::OutOfRange`] for a channel or target of 255 (which would be read
/// as a new `0xFF` start byte); [`CodecError::BufferTooSmall`].
pub fn encode_mini_ssc(channel: u8, target: u8, out: &mut [u8]) -> Result<usize, CodecError> {
    if channel == 0xFF || target == 0xFF {
        return Err(CodecError::OutOfRange);
    }
    let mut w = Writer::new(out);
    w.bytes(&[0xFF, channel, target])?;
    Ok(w.len())
}

/// The Maestro's CRC-7: each byte is XORed in least-significant bit first
/// and the register is shifted right, XORing the polynomial `0x91` whenever a
/// 1 falls out (user's guide 5.d: "CRC-7 … polynomial 0x91").
pub fn crc7(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc ^ 0x91) >> 1
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// The position in quarter-µs from a Get Position reply (low byte first).
pub fn decode_position(reply: [u8; 2]) -> u16 {
    u16::from_le_bytes(reply)
}

/// The error bits from a Get Errors reply (low byte first).
pub fn decode_errors(reply: [u8; 2]) -> u16 {
    u16::from_le_bytes(reply)
}

/// What a Maestro receives, as its decoder sees it.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Received {
    /// A compact- or Pololu-protocol command (with the device number for
    /// the latter).
    Command {
        /// `None` for the compact protocol.
        device: Option<u8>,
        /// The command.
        command: Command,
    },
    /// A Mini SSC command.
    MiniSsc {
        /// Channel byte as sent.
        channel: u8,
        /// Target 0–254.
        target: u8,
    },
}

/// Decodes the byte stream a Maestro receives.
///
/// Like the device, it needs a command byte (top bit set) to start a frame;
/// data bytes have the top bit clear, so a command byte arriving where data
/// was expected aborts the frame in progress (reported as
/// [`CodecError::Malformed`]) and starts the new one. With CRC on, each frame's
/// CRC-7 byte is checked.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct Decoder {
    crc: bool,
    window: Window<64>,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new(false)
    }
}

/// Result of looking at the start of the window.
enum Scan {
    Need,
    Frame(usize, Received),
    Bad(usize),
}

impl Decoder {
    /// A decoder; `crc` says whether frames carry a CRC-7 byte.
    pub fn new(crc: bool) -> Self {
        Decoder {
            crc,
            window: Window::new(),
        }
    }

    /// Feeds one byte.
    ///
    /// After an error the bytes still held may already hold a complete
    /// frame; [`Decoder::poll`] returns it without waiting for another byte.
    pub fn push(&mut self, byte: u8) -> Option<Result<Received, CodecError>> {
        if let Err(e) = self.window.push(byte) {
            return Some(Err(e));
        }
        self.poll()
    }

    /// Looks for a frame in the bytes already held.
    pub fn poll(&mut self) -> Option<Result<Received, CodecError>> {
        match self.scan() {
            Scan::Need => None,
            Scan::Frame(n, r) => {
                self.window.drop_front(n);
                Some(Ok(r))
            }
            Scan::Bad(n) => {
                // Report once; what is left is rescanned on the next byte.
                self.window.drop_front(n.max(1));
                Some(Err(CodecError::Malformed))
            }
        }
    }

    fn scan(&self) -> Scan {
        let buf = self.window.as_slice();
        let Some(&first) = buf.first() else {
            return Scan::Need;
        };
        let crc_len = usize::from(self.crc);
        if first == 0xFF {
            // Mini SSC: raw bytes, no CRC.
            return match (buf.get(1), buf.get(2)) {
                (Some(&ch), Some(&t)) if ch != 0xFF && t != 0xFF => Scan::Frame(
                    3,
                    Received::MiniSsc {
                        channel: ch,
                        target: t,
                    },
                ),
                (Some(&0xFF), _) | (_, Some(&0xFF)) => Scan::Bad(1),
                _ => Scan::Need,
            };
        }
        if first < 0x80 {
            // A stray data byte: the device ignores it.
            return Scan::Bad(1);
        }
        let (device, code, start) = if first == 0xAA {
            match (buf.get(1), buf.get(2)) {
                (Some(&d), Some(&c)) if d < 0x80 && c < 0x80 => (Some(d), c | 0x80, 3),
                (Some(&d), _) if d >= 0x80 => return Scan::Bad(1),
                (_, Some(&c)) if c >= 0x80 => return Scan::Bad(2),
                _ => return Scan::Need,
            }
        } else {
            (None, first, 1)
        };
        let data_len = match code {
            0x84 | 0x87 | 0x89 => Some(3),
            0x90 => Some(1),
            0x93 | 0xA1 | 0xA2 => Some(0),
            0x9F => buf.get(start).map(|&n| 2 + 2 * usize::from(n)),
            _ => return Scan::Bad(start.max(1)),
        };
        // Any byte with the top bit set inside the data ends the frame.
        let Some(data_len) = data_len else {
            return Scan::Need;
        };
        let end = start + data_len;
        let body = buf.get(start..buf.len().min(end)).unwrap_or(&[]);
        if let Some(pos) = body.iter().position(|&b| b >= 0x80) {
            return Scan::Bad(start + pos);
        }
        if buf.len() < end + crc_len {
            return Scan::Need;
        }
        if self.crc {
            let want = crc7(buf.get(..end).unwrap_or(&[]));
            if buf.get(end) != Some(&want) {
                return Scan::Bad(1);
            }
        }
        let d = |i: usize| buf.get(start + i).copied().unwrap_or(0);
        let word = |i: usize| u16::from(d(i)) | (u16::from(d(i + 1)) << 7);
        let command = match code {
            0x84 => Command::SetTarget {
                channel: d(0),
                target: word(1),
            },
            0x87 => Command::SetSpeed {
                channel: d(0),
                speed: word(1),
            },
            0x89 => Command::SetAcceleration {
                channel: d(0),
                acceleration: word(1),
            },
            0x90 => Command::GetPosition { channel: d(0) },
            0x93 => Command::GetMovingState,
            0xA1 => Command::GetErrors,
            0xA2 => Command::GoHome,
            _ => {
                let n = usize::from(d(0));
                // Channels first..first+n must all exist (at most 127).
                if n == 0 || n > MAX_TARGETS || usize::from(d(1)) + n > 128 {
                    return Scan::Bad(1);
                }
                let mut targets = Vec::new();
                for k in 0..n {
                    let _ = targets.push(word(2 + 2 * k));
                }
                Command::SetMultipleTargets {
                    first: d(1),
                    targets,
                }
            }
        };
        Scan::Frame(end + crc_len, Received::Command { device, command })
    }

    /// Forgets any partial frame.
    pub fn reset(&mut self) {
        self.window.clear();
    }
}

impl super::Decoder for Decoder {
    type Frame = Received;

    fn push(&mut self, byte: u8) -> Option<Result<Received, CodecError>> {
        Decoder::push(self, byte)
    }

    fn poll(&mut self) -> Option<Result<Received, CodecError>> {
        Decoder::poll(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::testing::feed_all;
    use proptest::prelude::*;

    fn enc(cmd: &Command, f: Framing) -> std::vec::Vec<u8> {
        let mut b = [0u8; 64];
        let n = encode(cmd, f, &mut b).unwrap();
        b[..n].to_vec()
    }

    #[test]
    fn manual_vectors() {
        // User's guide 5.e, Set Target: "0x84, channel number, target low
        // bits, target high bits", example 1500 µs on channel 0 → 84 00 70 2E.
        assert_eq!(
            enc(
                &Command::SetTarget {
                    channel: 0,
                    target: 6000
                },
                Framing::Compact
            ),
            [0x84, 0x00, 0x70, 0x2E]
        );
        // Pololu protocol, device 12 (the guide's default device number):
        // AA 0C 04 00 70 2E, the command byte 0x84 with its top bit cleared.
        assert_eq!(
            enc(
                &Command::SetTarget {
                    channel: 0,
                    target: 6000
                },
                Framing::Pololu { device: 12 }
            ),
            [0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E]
        );
        // Set Multiple Targets: 0x9F, count, first channel, low/high pairs
        // (guide 5.e). Computed: channels 3 and 4 to 1500 µs and 1250 µs
        // (5000 = 0x1388 → low 7 bits 0x08, high 0x27).
        let t: Vec<u16, MAX_TARGETS> = Vec::from_slice(&[6000, 5000]).unwrap();
        assert_eq!(
            enc(
                &Command::SetMultipleTargets {
                    first: 3,
                    targets: t
                },
                Framing::Compact
            ),
            [0x9F, 0x02, 0x03, 0x70, 0x2E, 0x08, 0x27]
        );
        // Set Speed, computed from the guide's layout: 140 = 0x8C → 0C 01.
        assert_eq!(
            enc(
                &Command::SetSpeed {
                    channel: 5,
                    speed: 140
                },
                Framing::Compact
            ),
            [0x87, 0x05, 0x0C, 0x01]
        );
        // Set Acceleration 4 on channel 1, by the same layout: 89 01 04 00.
        assert_eq!(
            enc(
                &Command::SetAcceleration {
                    channel: 1,
                    acceleration: 4
                },
                Framing::Compact
            ),
            [0x89, 0x01, 0x04, 0x00]
        );
        assert_eq!(
            enc(&Command::GetPosition { channel: 2 }, Framing::Compact),
            [0x90, 0x02]
        );
        assert_eq!(enc(&Command::GetMovingState, Framing::Compact), [0x93]);
        assert_eq!(enc(&Command::GetErrors, Framing::Compact), [0xA1]);
        assert_eq!(
            enc(&Command::GoHome, Framing::Pololu { device: 12 }),
            [0xAA, 0x0C, 0x22]
        );
        // Get Position reply "low 8 bits, high 8 bits": 6000 = 70 17.
        assert_eq!(decode_position([0x70, 0x17]), 6000);
        let mut b = [0u8; 3];
        assert_eq!(encode_mini_ssc(0, 127, &mut b), Ok(3));
        assert_eq!(b, [0xFF, 0x00, 0x7F]);
    }

    #[test]
    fn crc7_matches_the_guide() {
        // User's guide 5.d: the CRC-7 of 0x83, 0x01 is 0x17.
        assert_eq!(crc7(&[0x83, 0x01]), 0x17);
        let mut b = [0u8; 8];
        let n = encode_with_crc(&Command::GoHome, Framing::Compact, &mut b).unwrap();
        assert_eq!(n, 2);
        assert_eq!(b[1], crc7(&[0xA2]));
        // A message followed by its CRC has CRC 0 (the property the device relies on).
        assert_eq!(crc7(&[0x83, 0x01, 0x17]), 0);
    }

    #[test]
    fn encoder_rejects_what_does_not_fit() {
        let mut b = [0u8; 64];
        assert_eq!(
            encode(
                &Command::SetTarget {
                    channel: 128,
                    target: 0
                },
                Framing::Compact,
                &mut b
            ),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(
            encode(
                &Command::SetTarget {
                    channel: 0,
                    target: 16384
                },
                Framing::Compact,
                &mut b
            ),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(
            encode(
                &Command::SetTarget {
                    channel: 0,
                    target: 1
                },
                Framing::Compact,
                &mut b[..3]
            ),
            Err(CodecError::BufferTooSmall)
        );
        assert_eq!(
            encode(&Command::GoHome, Framing::Pololu { device: 200 }, &mut b),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(
            encode(
                &Command::SetMultipleTargets {
                    first: 0,
                    targets: Vec::new()
                },
                Framing::Compact,
                &mut b
            ),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(encode_mini_ssc(0, 255, &mut b), Err(CodecError::OutOfRange));
    }

    #[test]
    fn decoder_resynchronizes_and_checks_crc() {
        let mut d = Decoder::new(false);
        // Garbage, a truncated command interrupted by a new one, then good frames.
        let bytes = [0x01, 0x02, 0x84, 0x00, 0x90, 0x03, 0xFF, 0x01, 0x10];
        let out = feed_all(|b| d.push(b), &bytes);
        assert_eq!(out[0], Err(CodecError::Malformed));
        assert!(out.contains(&Ok(Received::Command {
            device: None,
            command: Command::GetPosition { channel: 3 }
        })));
        assert_eq!(
            out.last(),
            Some(&Ok(Received::MiniSsc {
                channel: 1,
                target: 0x10
            }))
        );
        let mut d = Decoder::new(true);
        let mut b = [0u8; 8];
        let n = encode_with_crc(
            &Command::SetTarget {
                channel: 1,
                target: 4000,
            },
            Framing::Compact,
            &mut b,
        )
        .unwrap();
        let mut bad = b;
        bad[n - 1] ^= 0x01;
        let out = feed_all(|x| d.push(x), &bad[..n]);
        assert!(out.iter().any(|r| r.is_err()));
        let out = feed_all(|x| d.push(x), &b[..n]);
        assert_eq!(
            out.last(),
            Some(&Ok(Received::Command {
                device: None,
                command: Command::SetTarget {
                    channel: 1,
                    target: 4000
                }
            }))
        );
    }

    #[test]
    fn multiple_targets_past_channel_127_are_rejected() {
        // Found by the fuzzer: first 126 with 3 targets would reach channel 128.
        let mut d = Decoder::new(false);
        let out = feed_all(|b| d.push(b), &[0x9F, 0x03, 0x7E, 0, 0, 0, 0, 0, 0]);
        assert_eq!(out.first(), Some(&Err(CodecError::Malformed)));
        assert!(out.iter().all(|r| r.is_err()));
    }

    fn arb_command() -> impl Strategy<Value = Command> {
        prop_oneof![
            (0u8..128, 0u16..16384)
                .prop_map(|(channel, target)| Command::SetTarget { channel, target }),
            (0u8..100, proptest::collection::vec(0u16..16384, 1..=24)).prop_map(|(first, t)| {
                Command::SetMultipleTargets {
                    first,
                    targets: Vec::from_slice(&t).unwrap(),
                }
            }),
            (0u8..128, 0u16..16384)
                .prop_map(|(channel, speed)| Command::SetSpeed { channel, speed }),
            (0u8..128, 0u16..256).prop_map(|(channel, acceleration)| Command::SetAcceleration {
                channel,
                acceleration
            }),
            (0u8..128).prop_map(|channel| Command::GetPosition { channel }),
            Just(Command::GetMovingState),
            Just(Command::GetErrors),
            Just(Command::GoHome),
        ]
    }

    proptest! {
        #[test]
        fn decode_encode_round_trips_with_garbage_between(cmds in proptest::collection::vec((arb_command(), any::<bool>(), 0u8..128), 1..10), garbage in proptest::collection::vec(proptest::collection::vec(0u8..0x80, 0..5), 10), crc in any::<bool>()) {
            let mut stream = std::vec::Vec::new();
            let mut want = std::vec::Vec::new();
            for (i, (c, pololu, dev)) in cmds.iter().enumerate() {
                // Data-range garbage (< 0x80) is ignored by the device.
                stream.extend_from_slice(&garbage[i % garbage.len()]);
                let f = if *pololu { Framing::Pololu { device: *dev } } else { Framing::Compact };
                let mut b = [0u8; 64];
                let n = if crc { encode_with_crc(c, f, &mut b) } else { encode(c, f, &mut b) }.unwrap();
                stream.extend_from_slice(&b[..n]);
                want.push(Received::Command { device: pololu.then_some(*dev), command: c.clone() });
            }
            let mut d = Decoder::new(crc);
            let got: std::vec::Vec<Received> = feed_all(|b| d.push(b), &stream).into_iter().filter_map(Result::ok).collect();
            prop_assert_eq!(got, want);
        }

        #[test]
        fn decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300), crc in any::<bool>()) {
            let mut d = Decoder::new(crc);
            for b in bytes {
                let _ = d.push(b);
            }
        }
    }
}
