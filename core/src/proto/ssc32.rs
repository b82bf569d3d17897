//! Lynxmotion SSC-32 / SSC-32U servo controllers: the ASCII protocol.
//!
//! Source: Lynxmotion "SSC-32U USB Servo Controller Board User Guide",
//! "Serial Protocol": `# <ch> P <pw> S <spd> … T <time> <cr>`, with the pulse
//! width in µs (500–2500), the speed in µs per second, the time in ms for
//! the whole group; several servos in one command form a group move that
//! starts and ends together. `Q <cr>` answers `+` while a move is in
//! progress and `.` when done; `QP <ch> <cr>` answers one byte per channel,
//! the pulse width divided by 10. Spaces between fields are optional; this
//! encoder writes none.

use super::{CodecError, Window, Writer};
use heapless::Vec;

/// Channels on an SSC-32: 0–31.
pub const CHANNELS: usize = 32;

/// One servo of a (group) move.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoMove {
    /// Channel, 0–31.
    pub channel: u8,
    /// Pulse width in µs, 500–2500.
    pub pulse_us: u16,
    /// Optional speed limit in µs per second.
    pub speed: Option<u16>,
}

/// A command line.
// Without alloc the servo list is stored inline; a move is what this type
// is for, so the size is the point rather than waste.
#[allow(clippy::large_enum_variant)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// A move of one or more servos, optionally all finishing in `time_ms`.
    Move {
        /// The servos.
        servos: Vec<ServoMove, CHANNELS>,
        /// `T`: time for the whole group, ms.
        time_ms: Option<u16>,
    },
    /// `Q`: is a move in progress?
    QueryMovement,
    /// `QP`: the pulse widths of these channels.
    QueryPulse(Vec<u8, CHANNELS>),
    /// `VER`: the firmware version (the SSC-32U answers e.g.
    /// `SSC32-V2.50USB` and a carriage return).
    Version,
}

fn number(w: &mut Writer<'_>, mut v: u16) -> Result<(), CodecError> {
    let mut digits = [0u8; 5];
    let mut n = 0;
    loop {
        if let Some(d) = digits.get_mut(n) {
            *d = b'0' + (v % 10) as u8;
        }
        n += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    for i in (0..n).rev() {
        w.byte(digits.get(i).copied().unwrap_or(b'0'))?;
    }
    Ok(())
}

/// Encodes a command line (ending in `\r`); returns the length.
///
/// # Errors
/// [`CodecError::OutOfRange`] for a channel above 31, a pulse outside 500–2500,
/// an empty move or query; [`CodecError::BufferTooSmall`].
pub fn encode(cmd: &Command, out: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer::new(out);
    match cmd {
        Command::Move { servos, time_ms } => {
            if servos.is_empty() {
                return Err(CodecError::OutOfRange);
            }
            for s in servos {
                if usize::from(s.channel) >= CHANNELS || !(500..=2500).contains(&s.pulse_us) {
                    return Err(CodecError::OutOfRange);
                }
                w.byte(b'#')?;
                number(&mut w, u16::from(s.channel))?;
                w.byte(b'P')?;
                number(&mut w, s.pulse_us)?;
                if let Some(spd) = s.speed {
                    w.byte(b'S')?;
                    number(&mut w, spd)?;
                }
            }
            if let Some(t) = time_ms {
                w.byte(b'T')?;
                number(&mut w, *t)?;
            }
        }
        Command::QueryMovement => w.byte(b'Q')?,
        Command::Version => w.bytes(b"VER")?,
        Command::QueryPulse(chs) => {
            if chs.is_empty() {
                return Err(CodecError::OutOfRange);
            }
            for (i, &c) in chs.iter().enumerate() {
                if usize::from(c) >= CHANNELS {
                    return Err(CodecError::OutOfRange);
                }
                if i > 0 {
                    w.byte(b' ')?;
                }
                w.bytes(b"QP")?;
                number(&mut w, u16::from(c))?;
            }
        }
    }
    w.byte(b'\r')?;
    Ok(w.len())
}

/// The pulse width a `QP` reply byte stands for (µs).
pub fn decode_pulse_reply(byte: u8) -> u16 {
    u16::from(byte) * 10
}

/// The `QP` reply byte for a pulse width (µs/10, rounded, saturating).
pub fn pulse_reply(pulse_us: u16) -> u8 {
    u8::try_from((pulse_us + 5) / 10).unwrap_or(u8::MAX)
}

/// Whether a `Q` reply says a move is in progress (`+`) or done (`.`).
pub fn decode_movement_reply(byte: u8) -> Option<bool> {
    match byte {
        b'+' => Some(true),
        b'.' => Some(false),
        _ => None,
    }
}

/// Decodes command lines as an SSC-32 receives them.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    /// Longest line: 32 servos of `#31P2500S65535` and `T65535`, 454 bytes.
    line: Window<512>,
    overflow: bool,
}

/// A cursor over one line.
struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn skip_spaces(&mut self) {
        while self.s.get(self.i) == Some(&b' ') {
            self.i += 1;
        }
    }
    fn peek(&mut self) -> Option<u8> {
        self.skip_spaces();
        self.s.get(self.i).copied()
    }
    fn eat(&mut self, c: u8) -> bool {
        if self.peek().map(|b| b.to_ascii_uppercase()) == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }
    fn number(&mut self) -> Result<u16, CodecError> {
        self.skip_spaces();
        let start = self.i;
        let mut v: u32 = 0;
        while let Some(&d) = self.s.get(self.i) {
            if !d.is_ascii_digit() {
                break;
            }
            v = v * 10 + u32::from(d - b'0');
            if v > u32::from(u16::MAX) {
                return Err(CodecError::OutOfRange);
            }
            self.i += 1;
        }
        if self.i == start {
            return Err(CodecError::Malformed);
        }
        u16::try_from(v).map_err(|_| CodecError::OutOfRange)
    }
    fn done(&mut self) -> bool {
        self.peek().is_none()
    }
}

impl Decoder {
    /// A decoder.
    pub fn new() -> Self {
        Decoder::default()
    }

    /// Feeds one byte; at each `\r` the line is parsed. Line feeds are
    /// ignored, so `\r\n` works too.
    pub fn push(&mut self, byte: u8) -> Option<Result<Command, CodecError>> {
        match byte {
            b'\n' => None,
            b'\r' => {
                let r = if self.overflow {
                    Err(CodecError::TooLong)
                } else {
                    Self::parse(self.line.as_slice())
                };
                self.line.clear();
                self.overflow = false;
                Some(r)
            }
            _ => {
                if self.line.push(byte).is_err() {
                    self.overflow = true;
                }
                None
            }
        }
    }

    fn parse(line: &[u8]) -> Result<Command, CodecError> {
        if line.trim_ascii().eq_ignore_ascii_case(b"VER") {
            return Ok(Command::Version);
        }
        let mut c = Cursor { s: line, i: 0 };
        if c.eat(b'Q') {
            if c.done() {
                return Ok(Command::QueryMovement);
            }
            let mut chs = Vec::new();
            loop {
                if !c.eat(b'P') {
                    return Err(CodecError::Malformed);
                }
                let ch = c.number()?;
                if usize::from(ch) >= CHANNELS {
                    return Err(CodecError::OutOfRange);
                }
                chs.push(ch as u8).map_err(|_| CodecError::TooLong)?;
                if c.done() {
                    return Ok(Command::QueryPulse(chs));
                }
                if !c.eat(b'Q') {
                    return Err(CodecError::Malformed);
                }
            }
        }
        let mut servos: Vec<ServoMove, CHANNELS> = Vec::new();
        let mut time_ms = None;
        while c.eat(b'#') {
            let ch = c.number()?;
            if usize::from(ch) >= CHANNELS || !c.eat(b'P') {
                return Err(CodecError::Malformed);
            }
            let pulse_us = c.number()?;
            if !(500..=2500).contains(&pulse_us) {
                return Err(CodecError::OutOfRange);
            }
            let speed = if c.eat(b'S') { Some(c.number()?) } else { None };
            servos
                .push(ServoMove {
                    channel: ch as u8,
                    pulse_us,
                    speed,
                })
                .map_err(|_| CodecError::TooLong)?;
        }
        if c.eat(b'T') {
            time_ms = Some(c.number()?);
        }
        if servos.is_empty() || !c.done() {
            return Err(CodecError::Malformed);
        }
        Ok(Command::Move { servos, time_ms })
    }
}

impl super::Decoder for Decoder {
    type Frame = Command;

    fn push(&mut self, byte: u8) -> Option<Result<Command, CodecError>> {
        Decoder::push(self, byte)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::testing::feed_all;
    use proptest::prelude::*;

    fn enc(c: &Command) -> std::vec::Vec<u8> {
        let mut b = [0u8; 512];
        let n = encode(c, &mut b).unwrap();
        b[..n].to_vec()
    }

    #[test]
    fn ver_is_its_own_command() {
        assert_eq!(enc(&Command::Version), b"VER\r");
        let mut d = Decoder::new();
        assert_eq!(feed_all(|x| d.push(x), b"ver\r"), [Ok(Command::Version)]);
        assert_eq!(
            feed_all(|x| d.push(x), b"VERS\r"),
            [Err(CodecError::Malformed)]
        );
    }

    fn mv(list: &[(u8, u16, Option<u16>)], t: Option<u16>) -> Command {
        Command::Move {
            servos: list
                .iter()
                .map(|&(channel, pulse_us, speed)| ServoMove {
                    channel,
                    pulse_us,
                    speed,
                })
                .collect(),
            time_ms: t,
        }
    }

    #[test]
    fn manual_examples() {
        // User guide: "#5 P1600 S750 <cr>" (spaces optional).
        assert_eq!(enc(&mv(&[(5, 1600, Some(750))], None)), b"#5P1600S750\r");
        // Group move: "#5 P1600 #10 P750 T2500 <cr>".
        assert_eq!(
            enc(&mv(&[(5, 1600, None), (10, 750, None)], Some(2500))),
            b"#5P1600#10P750T2500\r"
        );
        assert_eq!(enc(&Command::QueryMovement), b"Q\r");
        assert_eq!(
            enc(&Command::QueryPulse(Vec::from_slice(&[5]).unwrap())),
            b"QP5\r"
        );
        // "QP" reply: pulse width / 10, so 1600 µs → 160.
        assert_eq!(decode_pulse_reply(160), 1600);
        assert_eq!(pulse_reply(1604), 160);
        assert_eq!(decode_movement_reply(b'+'), Some(true));
        // The manual's spaced form decodes.
        let mut d = Decoder::new();
        let out = feed_all(|b| d.push(b), b"#5 P1600 #10 P750 T2500 \r");
        assert_eq!(
            out,
            [Ok(mv(&[(5, 1600, None), (10, 750, None)], Some(2500)))]
        );
    }

    #[test]
    fn rejects_bad_lines() {
        let mut d = Decoder::new();
        let out = feed_all(
            |b| d.push(b),
            b"#5P1600X\r#40P1500\r#1P3000\rT100\rQP\r#1P1500\r",
        );
        assert_eq!(out[0], Err(CodecError::Malformed));
        assert_eq!(out[1], Err(CodecError::Malformed));
        assert_eq!(out[2], Err(CodecError::OutOfRange));
        assert_eq!(out[3], Err(CodecError::Malformed));
        assert_eq!(out[4], Err(CodecError::Malformed));
        assert_eq!(out[5], Ok(mv(&[(1, 1500, None)], None)));
        let long = [b'#'; 600];
        let out = feed_all(|b| d.push(b), &long);
        assert!(out.is_empty());
        assert_eq!(d.push(b'\r'), Some(Err(CodecError::TooLong)));
        let mut b = [0u8; 64];
        assert_eq!(
            encode(&mv(&[(32, 1500, None)], None), &mut b),
            Err(CodecError::OutOfRange)
        );
        assert_eq!(
            encode(&mv(&[(1, 400, None)], None), &mut b),
            Err(CodecError::OutOfRange)
        );
    }

    fn arb() -> impl Strategy<Value = Command> {
        prop_oneof![
            (
                proptest::collection::vec(
                    (0u8..32, 500u16..=2500, proptest::option::of(any::<u16>())),
                    1..12
                ),
                proptest::option::of(any::<u16>())
            )
                .prop_map(|(s, t)| mv(&s, t)),
            Just(Command::QueryMovement),
            proptest::collection::vec(0u8..32, 1..10)
                .prop_map(|c| Command::QueryPulse(Vec::from_slice(&c).unwrap())),
        ]
    }

    proptest! {
        #[test]
        fn round_trips(cmds in proptest::collection::vec(arb(), 1..10)) {
            let mut stream = std::vec::Vec::new();
            for c in &cmds {
                stream.extend_from_slice(&enc(c));
            }
            let mut d = Decoder::new();
            let got: std::vec::Vec<Command> = feed_all(|b| d.push(b), &stream).into_iter().filter_map(Result::ok).collect();
            prop_assert_eq!(got, cmds);
        }

        #[test]
        fn finds_every_line_after_garbage(cmds in proptest::collection::vec(arb(), 1..6), junk in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..20), 6)) {
            // Garbage then a line terminator: the garbage line is rejected,
            // the next line decodes.
            let mut stream = std::vec::Vec::new();
            for (i, c) in cmds.iter().enumerate() {
                let j: std::vec::Vec<u8> = junk[i].iter().copied().filter(|&b| b != b'\r').collect();
                stream.extend_from_slice(&j);
                stream.push(b'\r');
                stream.extend_from_slice(&enc(c));
            }
            let mut d = Decoder::new();
            let got: std::vec::Vec<Command> = feed_all(|b| d.push(b), &stream).into_iter().filter_map(Result::ok).collect();
            // Garbage can by chance be a valid line; the commands are a subsequence in order.
            let mut it = got.iter();
            for c in &cmds {
                prop_assert!(it.any(|g| g == c));
            }
        }

        #[test]
        fn decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..500)) {
            let mut d = Decoder::new();
            for b in bytes { let _ = d.push(b); }
        }
    }
}
