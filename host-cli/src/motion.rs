//! Motion files: TOML parsed into a validated [`Motion`], every error
//! naming the file, line, column and key, and what is wrong.

use crate::plan::{self, Plan};
use serde::Deserialize;
use servoease::{AnyEase, Calibration};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Most moves a motion file may have: a million joint moves plan in about
/// 250 MB (see BENCHMARKS.md).
pub const MAX_MOVES: usize = 1_000_000;

/// The number of `[[move]]` lines, if more than [`MAX_MOVES`] (counted before
/// anything is parsed).
fn max_moves_exceeded(text: &str) -> Option<usize> {
    let n = text
        .lines()
        .filter(|l| l.split('#').next().unwrap_or("").trim() == "[[move]]")
        .count();
    (n > MAX_MOVES).then_some(n)
}

/// Most axes a motion file may have.
pub const MAX_AXES: usize = plan::MAX_AXES;

/// A controller protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    /// Pololu Maestro (compact or Pololu protocol).
    Maestro,
    /// Lynxmotion SSC-32 / SSC-32U.
    Ssc32,
    /// ROBOTIS Dynamixel Protocol 2.0 (X series).
    Dynamixel,
    /// HiWonder LX-16A bus servos.
    Lx16a,
    /// Feetech STS/SCS bus servos.
    Feetech,
}

impl Protocol {
    /// Controller units at `min` and `max` when the file gives none.
    pub fn default_out_range(self, feetech_scs: bool) -> (i32, i32) {
        match self {
            Protocol::Maestro | Protocol::Ssc32 => (1000, 2000),
            Protocol::Dynamixel => (0, 4095),
            Protocol::Lx16a => (0, 1000),
            Protocol::Feetech if feetech_scs => (0, 1023),
            Protocol::Feetech => (0, 4095),
        }
    }

    /// The highest channel or ID the protocol addresses.
    pub fn max_channel(self) -> u8 {
        match self {
            Protocol::Maestro => 23,
            Protocol::Ssc32 => 31,
            Protocol::Dynamixel => 252,
            Protocol::Lx16a => 253,
            Protocol::Feetech => 253,
        }
    }

    /// Default baud rate.
    pub fn default_baud(self) -> u32 {
        match self {
            Protocol::Maestro => 115_200,
            Protocol::Ssc32 => 115_200,
            Protocol::Dynamixel => 57_600,
            Protocol::Lx16a => 115_200,
            Protocol::Feetech => 1_000_000,
        }
    }

    /// The baud rates the controller runs at, from its manual: Maestro
    /// 300–200 000 bps (UART mode; the USB Command Port ignores it), SSC-32
    /// 2400, 9600, 38400 (SSC-32) and 57600, 115200 (SSC-32U), Dynamixel X
    /// the Baud Rate register's 9600 to 4.5 M, LX-16A 115200 only, Feetech
    /// STS/SCS the Baud Rate register's 38400 to 1 M.
    pub fn bauds(self) -> Bauds {
        match self {
            Protocol::Maestro => Bauds::Range(300, 200_000),
            Protocol::Ssc32 => Bauds::List(&[2400, 9600, 38_400, 57_600, 115_200]),
            Protocol::Dynamixel => Bauds::List(&[
                9600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
            ]),
            Protocol::Lx16a => Bauds::List(&[115_200]),
            Protocol::Feetech => Bauds::List(&[
                38_400, 57_600, 76_800, 115_200, 128_000, 250_000, 500_000, 1_000_000,
            ]),
        }
    }

    /// `Ok` if the controller runs at `baud`; otherwise what it runs at,
    /// for a message (the one check for motion files and `--baud`).
    ///
    /// # Errors
    /// A sentence saying which rates the protocol takes.
    pub fn check_baud(self, baud: i64) -> Result<u32, String> {
        let ok = u32::try_from(baud).ok().filter(|&b| match self.bauds() {
            Bauds::Range(lo, hi) => (lo..=hi).contains(&b),
            Bauds::List(l) => l.contains(&b),
        });
        ok.ok_or_else(|| {
            let takes = match self.bauds() {
                Bauds::Range(lo, hi) => format!("{lo} to {hi}"),
                Bauds::List([one]) => format!("only {one}"),
                Bauds::List(l) => {
                    let v: Vec<String> = l.iter().map(u32::to_string).collect();
                    format!("one of {}", v.join(", "))
                }
            };
            format!("{baud} is not a baud rate {} runs at: {takes}", self.name())
        })
    }

    /// How long the device waits before it answers a query: Dynamixel X
    /// Return Delay Time's default (250 × 2 µs); the others answer as soon
    /// as the query is in (Feetech STS/SCS Return Delay default 0; Maestro,
    /// SSC-32 and LX-16A document none).
    pub fn reply_delay(self) -> std::time::Duration {
        match self {
            Protocol::Dynamixel => std::time::Duration::from_micros(500),
            _ => std::time::Duration::ZERO,
        }
    }

    /// Whether requests and replies share one wire (TTL bus servos), so a
    /// reply and the next request cannot overlap.
    pub fn half_duplex(self) -> bool {
        matches!(
            self,
            Protocol::Dynamixel | Protocol::Lx16a | Protocol::Feetech
        )
    }

    /// Lower-case name, as in motion files.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Maestro => "maestro",
            Protocol::Ssc32 => "ssc32",
            Protocol::Dynamixel => "dynamixel",
            Protocol::Lx16a => "lx16a",
            Protocol::Feetech => "feetech",
        }
    }
}

/// The baud rates a controller takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bauds {
    /// Any rate in this range (inclusive).
    Range(u32, u32),
    /// Exactly these rates.
    List(&'static [u32]),
}

/// How a Maestro is addressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaestroVariant {
    /// Compact protocol.
    Compact,
    /// Pololu protocol with a device number.
    Pololu(u8),
}

/// The `[controller]` table, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    /// Protocol.
    pub protocol: Protocol,
    /// Baud rate.
    pub baud: u32,
    /// Maestro: compact or Pololu protocol.
    pub maestro_variant: MaestroVariant,
    /// Maestro: one Set Multiple Targets per tick (Mini Maestro) rather than
    /// a Set Target per channel.
    pub maestro_multiple: bool,
    /// Maestro: append CRC-7 bytes.
    pub maestro_crc: bool,
    /// Feetech: SCS byte order (big-endian) rather than STS.
    pub feetech_scs: bool,
    /// Dynamixel model name, for the record.
    pub model: Option<String>,
}

/// One axis, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Name.
    pub name: String,
    /// Channel or servo ID.
    pub channel: u8,
    /// User-unit limits.
    pub min: f64,
    /// User-unit limits.
    pub max: f64,
    /// Controller units at `min`.
    pub out_min: i32,
    /// Controller units at `max`.
    pub out_max: i32,
    /// Start position.
    pub home: f64,
    /// Velocity limit, units/s.
    pub max_velocity: Option<f64>,
    /// Acceleration limit, units/s².
    pub max_acceleration: Option<f64>,
    /// The map to controller units.
    pub calibration: Calibration<f64>,
}

impl Axis {
    /// Axis units one controller unit stands for (the calibration's slope,
    /// unsigned), to express a difference in controller units in axis
    /// units.
    pub fn units_per_step(&self) -> f64 {
        let (lo, hi) = self.calibration.out_range();
        (self.max - self.min) / f64::from((hi - lo).unsigned_abs().max(1))
    }
}

/// A validated motion file.
pub struct Motion {
    /// Where it came from.
    pub file: PathBuf,
    /// Setpoint rate.
    pub rate_hz: f64,
    /// Controller settings.
    pub controller: Controller,
    /// Axes in file order.
    pub axes: Vec<Axis>,
    /// The planned motion.
    pub plan: Plan,
}

/// An error in a motion file, located.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MotionError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, 0 if unknown.
    pub line: usize,
    /// 1-based column, 0 if unknown.
    pub column: usize,
    /// The key, like `moves[3].k1`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for MotionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for MotionError {}

/// A number as a person reads it: plain when moderate, in exponent form
/// when huge or tiny (`1e308`, not 309 digits).
pub(crate) fn num(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A computed number to four significant digits (or in exponent form).
pub(crate) fn num_sig(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() || a == 0.0 {
        return format!("{x}");
    }
    if !(1e-4..1e9).contains(&a) {
        return format!("{x:.3e}");
    }
    let digits = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

// ---- raw TOML shapes -------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    rate_hz: Option<Spanned<f64>>,
    controller: Option<Spanned<RawController>>,
    #[serde(default)]
    axis: Vec<Spanned<RawAxis>>,
    #[serde(default, rename = "move")]
    moves: Vec<Spanned<RawMove>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    protocol: Spanned<String>,
    baud: Option<Spanned<i64>>,
    variant: Option<Spanned<String>>,
    device: Option<Spanned<i64>>,
    multiple: Option<Spanned<bool>>,
    crc: Option<Spanned<bool>>,
    series: Option<Spanned<String>>,
    model: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxis {
    name: Spanned<String>,
    channel: Spanned<i64>,
    min: Spanned<f64>,
    max: Spanned<f64>,
    out_min: Option<Spanned<i64>>,
    out_max: Option<Spanned<i64>>,
    offset: Option<Spanned<i64>>,
    home: Option<Spanned<f64>>,
    max_velocity: Option<Spanned<f64>>,
    max_acceleration: Option<Spanned<f64>>,
}

/// One `[[move]]`: every key any kind of move takes; which kind it is
/// follows from `to`, `wait`, `path` or `orientation`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMove {
    pub(crate) to: Option<Spanned<toml::Table>>,
    pub(crate) wait: Option<Spanned<f64>>,
    pub(crate) path: Option<Spanned<String>>,
    pub(crate) orientation: Option<Spanned<String>>,
    pub(crate) duration: Option<Spanned<f64>>,
    pub(crate) ease: Option<Spanned<String>>,
    pub(crate) k1: Option<Spanned<f64>>,
    pub(crate) k2: Option<Spanned<f64>>,
    pub(crate) t1: Option<Spanned<f64>>,
    pub(crate) t2: Option<Spanned<f64>>,
    pub(crate) keys: Option<Spanned<Vec<Vec<f64>>>>,
    pub(crate) ease_keys: Option<Spanned<Vec<Vec<f64>>>>,
    pub(crate) axes: Option<Spanned<Vec<String>>>,
    pub(crate) points: Option<Spanned<Vec<Vec<f64>>>>,
    pub(crate) tangents: Option<Spanned<Vec<Vec<f64>>>>,
    pub(crate) tension: Option<Spanned<f64>>,
    pub(crate) continuity: Option<Spanned<f64>>,
    pub(crate) bias: Option<Spanned<f64>>,
    pub(crate) keys_ypr: Option<Spanned<Vec<Vec<f64>>>>,
}

// ---- locating errors -------------------------------------------------------

/// Turns byte offsets into line and column, and builds errors.
pub(crate) struct Locator<'a> {
    file: &'a Path,
    text: &'a str,
}

impl<'a> Locator<'a> {
    pub(crate) fn new(file: &'a Path, text: &'a str) -> Self {
        Locator { file, text }
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let upto = self.text.get(..offset.min(self.text.len())).unwrap_or("");
        let line = upto.matches('\n').count() + 1;
        let col = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    pub(crate) fn at(
        &self,
        span: Range<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> MotionError {
        let (line, column) = self.line_col(span.start);
        MotionError {
            file: self.file.to_path_buf(),
            line,
            column,
            key: key.into(),
            message: message.into(),
        }
    }

    /// The key a byte offset is in, as messages name it (`rate_hz`,
    /// `controller.baud`, `axis[1].channel`, `moves[3].to.pan`), read off
    /// the text: the table header above it and the `key =` before it.
    pub(crate) fn key_at(&self, offset: usize) -> String {
        let upto = self.text.get(..offset.min(self.text.len())).unwrap_or("");
        let mut table = String::new();
        let (mut axes, mut moves) = (0usize, 0usize);
        let mut lines = upto.split('\n').peekable();
        let mut last = "";
        while let Some(line) = lines.next() {
            if lines.peek().is_none() {
                last = line;
                break;
            }
            let bare = line.split('#').next().unwrap_or("").trim();
            match bare {
                "[[axis]]" => {
                    table = format!("axis[{axes}]");
                    axes += 1;
                }
                "[[move]]" => {
                    table = format!("moves[{moves}]");
                    moves += 1;
                }
                h if looks_like_header(h) => {
                    table = h.trim_matches(|c| c == '[' || c == ']').into()
                }
                _ => {}
            }
        }
        // `key = value` (or `key = { inner = value`) before the offset.
        let ident = |s: &str| -> String {
            s.trim()
                .rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
                .next()
                .unwrap_or("")
                .to_string()
        };
        let mut parts: Vec<String> = Vec::new();
        let left = last.rsplit_once('=').map_or("", |(l, _)| l);
        if let Some((outer, inner)) = left.rsplit_once('{') {
            parts.push(ident(outer.rsplit_once('=').map_or(outer, |(l, _)| l)));
            parts.push(ident(inner));
        } else {
            parts.push(ident(left));
        }
        let path: Vec<String> = std::iter::once(table)
            .chain(parts)
            .filter(|p| !p.is_empty())
            .collect();
        path.join(".")
    }

    pub(crate) fn nowhere(
        &self,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> MotionError {
        MotionError {
            file: self.file.to_path_buf(),
            line: 0,
            column: 0,
            key: key.into(),
            message: message.into(),
        }
    }
}

/// Reads and validates a motion file.
///
/// # Errors
/// A [`MotionError`] for anything wrong with it (I/O errors included).
pub fn load(file: &Path) -> Result<Motion, MotionError> {
    let fail = |line, column, message: String| MotionError {
        file: file.to_path_buf(),
        line,
        column,
        key: String::new(),
        message,
    };
    let bytes = std::fs::read(file).map_err(|e| fail(0, 0, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let good = e
            .as_bytes()
            .get(..e.utf8_error().valid_up_to())
            .unwrap_or(&[]);
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let last = good.rsplit(|&b| b == b'\n').next().unwrap_or(&[]);
        let column = String::from_utf8_lossy(last).chars().count() + 1;
        fail(
            line,
            column,
            "is not UTF-8 text here: a motion file is TOML, which is UTF-8 (save it as UTF-8)"
                .into(),
        )
    })?;
    parse(file, &text)
}

/// Where each `[[move]]` starts, when the file can be read one move at a
/// time: nothing but moves after the first one (no other table header).
/// `None` means: parse the file as one document.
fn move_chunks(text: &str) -> Option<Vec<Range<usize>>> {
    let mut starts = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let bare = line.split('#').next().unwrap_or("").trim();
        if bare == "[[move]]" {
            starts.push(offset);
        } else if !starts.is_empty() && looks_like_header(bare) {
            return None;
        }
        offset += line.len();
    }
    let first = *starts.first()?;
    let mut chunks = Vec::with_capacity(starts.len() + 1);
    chunks.push(0..first);
    for (k, &a) in starts.iter().enumerate() {
        chunks.push(a..starts.get(k + 1).copied().unwrap_or(text.len()));
    }
    Some(chunks)
}

/// `[name]` or `[[name]]` (a TOML table header, or a line of an array that
/// looks like one: either way the file is read whole).
fn looks_like_header(bare: &str) -> bool {
    bare.starts_with('[')
        && bare.ends_with(']')
        && bare
            .trim_matches(|c| c == '[' || c == ']')
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.\" '".contains(c))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMoves {
    #[serde(rename = "move")]
    moves: Vec<Spanned<RawMove>>,
}

/// `v` with its span moved by `by` bytes.
fn shift<T>(v: Spanned<T>, by: usize) -> Spanned<T> {
    let span = v.span();
    Spanned::new(span.start + by..span.end + by, v.into_inner())
}

impl RawMove {
    /// The same move, its spans moved by `by` bytes (parsed from a chunk
    /// that starts `by` bytes into the file).
    fn shifted(self, by: usize) -> Self {
        let s = |o: Option<Spanned<_>>| o.map(|v| shift(v, by));
        RawMove {
            to: self.to.map(|v| shift(v, by)),
            wait: s(self.wait),
            path: self.path.map(|v| shift(v, by)),
            orientation: self.orientation.map(|v| shift(v, by)),
            duration: s(self.duration),
            ease: self.ease.map(|v| shift(v, by)),
            k1: s(self.k1),
            k2: s(self.k2),
            t1: s(self.t1),
            t2: s(self.t2),
            keys: self.keys.map(|v| shift(v, by)),
            ease_keys: self.ease_keys.map(|v| shift(v, by)),
            axes: self.axes.map(|v| shift(v, by)),
            points: self.points.map(|v| shift(v, by)),
            tangents: self.tangents.map(|v| shift(v, by)),
            tension: s(self.tension),
            continuity: s(self.continuity),
            bias: s(self.bias),
            keys_ypr: self.keys_ypr.map(|v| shift(v, by)),
        }
    }
}

/// TOML `text` (which starts `offset` bytes into the file) into `T`, or an
/// error in a user's words, naming the key.
fn from_toml<T: serde::de::DeserializeOwned>(
    loc: &Locator<'_>,
    text: &str,
    offset: usize,
) -> Result<T, MotionError> {
    toml::from_str(text).map_err(|e| {
        let span = e
            .span()
            .map_or(offset..offset, |s| s.start + offset..s.end + offset);
        let key = loc.key_at(span.start);
        loc.at(span, key, plain_words(e.message().trim()))
    })
}

/// serde's "invalid type: string \"x\", expected f64" in a user's words:
/// "expected a number, found the text \"x\"".
fn plain_words(msg: &str) -> String {
    let Some(rest) = msg.strip_prefix("invalid type: ") else {
        return msg.replace("expected f64", "expected a number");
    };
    let Some((found, expected)) = rest.rsplit_once(", expected ") else {
        return msg.to_string();
    };
    let expected = match expected {
        "f64" | "f32" => "a number",
        "i64" | "i32" | "u64" | "u32" | "u16" | "u8" | "usize" => "a whole number",
        "a boolean" => "true or false",
        "a string" => "text in quotes",
        "a sequence" => "a list [ … ]",
        "a map" => "a table { … }",
        e if e.starts_with("struct ") => "a table",
        e => e,
    };
    let between = |s: &str| s.split('`').nth(1).unwrap_or(s).to_string();
    let found = if let Some(t) = found.strip_prefix("string ") {
        format!("the text {t}")
    } else if found.starts_with("integer ") && found.contains(" as i128") {
        format!("{}, which is too large", between(found))
    } else if found.starts_with("integer ") {
        format!("the whole number {}", between(found))
    } else if found.starts_with("floating point ") {
        let n = between(found);
        n.parse::<f64>()
            .map_or_else(|_| n.clone(), |x| format!("the number {}", num(x)))
    } else if found.starts_with("boolean ") {
        between(found)
    } else if found == "sequence" {
        "a list".into()
    } else if found == "map" {
        "a table".into()
    } else {
        found.to_string()
    };
    format!("expected {expected}, found {found}")
}

/// Parses and validates motion-file text (`file` is only for messages).
///
/// Memory: the text is read one `[[move]]` at a time when everything after
/// the first move is moves (the usual layout), so a parsed move lives only
/// until it is planned.
///
/// # Errors
/// A [`MotionError`].
pub fn parse(file: &Path, text: &str) -> Result<Motion, MotionError> {
    let loc = Locator::new(file, text);
    let chunks = move_chunks(text);
    let head = match &chunks {
        Some(c) => c.first().and_then(|r| text.get(r.clone())).unwrap_or(""),
        None => text,
    };
    let raw: RawFile = from_toml(&loc, head, 0)?;
    let rate = raw.rate_hz.as_ref().ok_or_else(|| {
        loc.nowhere(
            "rate_hz",
            "missing: the setpoint rate in Hz, e.g. rate_hz = 100",
        )
    })?;
    let rate_hz = *rate.get_ref();
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0) {
        return Err(loc.at(
            rate.span(),
            "rate_hz",
            format!("= {} must be above 0 and at most 10000", num(rate_hz)),
        ));
    }

    let rc = raw.controller.as_ref().ok_or_else(|| {
        loc.nowhere(
            "controller",
            "missing: a [controller] table with a protocol",
        )
    })?;
    let controller = controller(&loc, rc)?;

    if raw.axis.is_empty() {
        return Err(loc.nowhere("axis", "no [[axis]] tables: at least one axis is needed"));
    }
    if raw.axis.len() > MAX_AXES {
        return Err(loc.at(
            raw.axis.get(MAX_AXES).map_or(0..0, Spanned::span),
            "axis",
            format!("{} axes: at most {MAX_AXES}", raw.axis.len()),
        ));
    }
    let mut axes: Vec<Axis> = Vec::new();
    for (i, a) in raw.axis.iter().enumerate() {
        let ax = axis(&loc, i, a.get_ref(), &controller)?;
        if let Some(j) = axes.iter().position(|b| b.name == ax.name) {
            return Err(loc.at(
                a.get_ref().name.span(),
                format!("axis[{i}].name"),
                format!("\"{}\" is already the name of axis[{j}]", ax.name),
            ));
        }
        if let Some(j) = axes.iter().position(|b| b.channel == ax.channel) {
            return Err(loc.at(
                a.get_ref().channel.span(),
                format!("axis[{i}].channel"),
                format!(
                    "= {} is already used by axis[{j}] ({})",
                    ax.channel,
                    axes.get(j).map_or("", |b| b.name.as_str())
                ),
            ));
        }
        axes.push(ax);
    }
    if let Some(n) = max_moves_exceeded(text) {
        return Err(loc.nowhere(
            "moves",
            format!("{n} moves: a motion file may have at most {MAX_MOVES} (split it into several files)"),
        ));
    }
    let moves: Box<dyn Iterator<Item = Result<Spanned<RawMove>, MotionError>>> =
        match chunks {
            None => Box::new(raw.moves.into_iter().map(Ok)),
            Some(c) => Box::new(raw.moves.into_iter().map(Ok).chain(
                c.into_iter().skip(1).flat_map(|r| {
                    let at = r.start;
                    let parsed: Result<RawMoves, MotionError> =
                        from_toml(&loc, text.get(r).unwrap_or(""), at);
                    let v: Vec<_> = match parsed {
                        Ok(m) => m
                            .moves
                            .into_iter()
                            .map(|m| {
                                let span = m.span();
                                Ok(Spanned::new(
                                    span.start + at..span.end + at,
                                    m.into_inner().shifted(at),
                                ))
                            })
                            .collect(),
                        Err(e) => vec![Err(e)],
                    };
                    v
                }),
            )),
        };
    let plan = plan::build(&loc, &axes, moves)?;
    Ok(Motion {
        file: file.to_path_buf(),
        rate_hz,
        controller,
        axes,
        plan,
    })
}

fn controller(loc: &Locator<'_>, rc: &Spanned<RawController>) -> Result<Controller, MotionError> {
    let c = rc.get_ref();
    let name = c.protocol.get_ref().as_str();
    let protocol = match name {
        "maestro" => Protocol::Maestro,
        "ssc32" | "ssc-32" => Protocol::Ssc32,
        "dynamixel" => Protocol::Dynamixel,
        "lx16a" | "lx-16a" => Protocol::Lx16a,
        "feetech" => Protocol::Feetech,
        other => {
            return Err(loc.at(
                c.protocol.span(),
                "controller.protocol",
                format!("\"{other}\" is not one of maestro, ssc32, dynamixel, lx16a, feetech"),
            ));
        }
    };
    let only = |span: Option<Range<usize>>, key: &str, p: Protocol| -> Result<(), MotionError> {
        match span {
            Some(s) if protocol != p => Err(loc.at(
                s,
                format!("controller.{key}"),
                format!(
                    "only applies to protocol = \"{}\", not \"{}\"",
                    p.name(),
                    protocol.name()
                ),
            )),
            _ => Ok(()),
        }
    };
    only(
        c.variant.as_ref().map(Spanned::span),
        "variant",
        Protocol::Maestro,
    )?;
    only(
        c.device.as_ref().map(Spanned::span),
        "device",
        Protocol::Maestro,
    )?;
    only(
        c.multiple.as_ref().map(Spanned::span),
        "multiple",
        Protocol::Maestro,
    )?;
    only(c.crc.as_ref().map(Spanned::span), "crc", Protocol::Maestro)?;
    only(
        c.series.as_ref().map(Spanned::span),
        "series",
        Protocol::Feetech,
    )?;
    only(
        c.model.as_ref().map(Spanned::span),
        "model",
        Protocol::Dynamixel,
    )?;
    let baud = match &c.baud {
        Some(b) => protocol
            .check_baud(*b.get_ref())
            .map_err(|m| loc.at(b.span(), "controller.baud", m))?,
        None => protocol.default_baud(),
    };
    let device = match &c.device {
        Some(d) => {
            let v = *d.get_ref();
            u8::try_from(v).ok().filter(|&v| v < 128).ok_or_else(|| {
                loc.at(
                    d.span(),
                    "controller.device",
                    format!("= {v} must be a Maestro device number 0-127"),
                )
            })?
        }
        None => 12,
    };
    let maestro_variant = match c.variant.as_ref().map(|v| (v.get_ref().as_str(), v.span())) {
        None | Some(("compact", _)) => {
            if let Some(d) = &c.device {
                return Err(loc.at(
                    d.span(),
                    "controller.device",
                    "needs variant = \"pololu\": the compact protocol has no device number",
                ));
            }
            MaestroVariant::Compact
        }
        Some(("pololu", _)) => MaestroVariant::Pololu(device),
        Some((other, span)) => {
            return Err(loc.at(
                span,
                "controller.variant",
                format!("\"{other}\" is not compact or pololu"),
            ));
        }
    };
    let feetech_scs = match c.series.as_ref().map(|v| (v.get_ref().as_str(), v.span())) {
        None | Some(("sts", _)) => false,
        Some(("scs", _)) => true,
        Some((other, span)) => {
            return Err(loc.at(
                span,
                "controller.series",
                format!("\"{other}\" is not sts or scs"),
            ));
        }
    };
    Ok(Controller {
        protocol,
        baud,
        maestro_variant,
        maestro_multiple: c.multiple.as_ref().is_some_and(|m| *m.get_ref()),
        maestro_crc: c.crc.as_ref().is_some_and(|m| *m.get_ref()),
        feetech_scs,
        model: c.model.as_ref().map(|m| m.get_ref().clone()),
    })
}

fn finite(loc: &Locator<'_>, v: &Spanned<f64>, key: &str) -> Result<f64, MotionError> {
    let x = *v.get_ref();
    if x.is_finite() {
        Ok(x)
    } else {
        Err(loc.at(v.span(), key, format!("= {x} must be a finite number")))
    }
}

fn axis(loc: &Locator<'_>, i: usize, a: &RawAxis, c: &Controller) -> Result<Axis, MotionError> {
    let key = |k: &str| format!("axis[{i}].{k}");
    let name = a.name.get_ref().trim().to_string();
    let valid_name = !name.is_empty()
        && name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
        && name != "t";
    if !valid_name {
        return Err(loc.at(
            a.name.span(),
            key("name"),
            format!("\"{name}\" must be letters, digits, '_' or '-' (and not \"t\")"),
        ));
    }
    let ch = *a.channel.get_ref();
    let max_ch = c.protocol.max_channel();
    let channel = u8::try_from(ch)
        .ok()
        .filter(|&v| v <= max_ch)
        .ok_or_else(|| {
            loc.at(
                a.channel.span(),
                key("channel"),
                format!("= {ch} must be 0-{max_ch} for {}", c.protocol.name()),
            )
        })?;
    let (min, max) = (
        finite(loc, &a.min, &key("min"))?,
        finite(loc, &a.max, &key("max"))?,
    );
    if min >= max {
        return Err(loc.at(
            a.max.span(),
            key("max"),
            format!("= {} must be above min = {}", num(max), num(min)),
        ));
    }
    let (dmin, dmax) = c.protocol.default_out_range(c.feetech_scs);
    let int = |v: &Option<Spanned<i64>>, k: &str, d: i32| -> Result<i32, MotionError> {
        match v {
            Some(s) => i32::try_from(*s.get_ref()).map_err(|_| {
                loc.at(
                    s.span(),
                    key(k),
                    format!("= {} is out of range", s.get_ref()),
                )
            }),
            None => Ok(d),
        }
    };
    let out_min = int(&a.out_min, "out_min", dmin)?;
    let out_max = int(&a.out_max, "out_max", dmax)?;
    let offset = int(&a.offset, "offset", 0)?;
    if out_min == out_max {
        return Err(loc.at(
            a.out_max.as_ref().map_or(a.name.span(), Spanned::span),
            key("out_max"),
            format!("= {out_max} equals out_min: the axis would not move"),
        ));
    }
    let (lo, hi) = (out_min.min(out_max), out_min.max(out_max));
    let (plo, phi) = match c.protocol {
        Protocol::Maestro => (0, 4095),
        Protocol::Ssc32 => (500, 2500),
        Protocol::Dynamixel => (0, 4095),
        Protocol::Lx16a => (0, 1000),
        Protocol::Feetech if c.feetech_scs => (0, 1023),
        Protocol::Feetech => (0, 4095),
    };
    if lo < plo || hi > phi {
        let span = a
            .out_min
            .as_ref()
            .filter(|_| lo < plo)
            .or(a.out_max.as_ref())
            .map_or(a.name.span(), Spanned::span);
        return Err(loc.at(
            span,
            key(if lo < plo { "out_min" } else { "out_max" }),
            format!(
                "{lo}..{hi} leaves the {} range {plo}..{phi}",
                c.protocol.name()
            ),
        ));
    }
    let home = match &a.home {
        Some(h) => {
            let v = finite(loc, h, &key("home"))?;
            if v < min || v > max {
                return Err(loc.at(
                    h.span(),
                    key("home"),
                    format!(
                        "= {} is outside min..max = {}..{}",
                        num(v),
                        num(min),
                        num(max)
                    ),
                ));
            }
            v
        }
        None => (min + max) / 2.0,
    };
    let positive = |v: &Option<Spanned<f64>>, k: &str| -> Result<Option<f64>, MotionError> {
        match v {
            Some(s) => {
                let x = *s.get_ref();
                if x.is_finite() && x > 0.0 {
                    Ok(Some(x))
                } else {
                    Err(loc.at(
                        s.span(),
                        key(k),
                        format!("= {} must be a positive number", num(x)),
                    ))
                }
            }
            None => Ok(None),
        }
    };
    let max_velocity = positive(&a.max_velocity, "max_velocity")?;
    let max_acceleration = positive(&a.max_acceleration, "max_acceleration")?;
    // Maestro targets are quarter-microseconds: calibrate to those, so
    // rounding is to the protocol's own unit.
    let scale = if c.protocol == Protocol::Maestro {
        4
    } else {
        1
    };
    let calibration = Calibration::new(min, max, out_min * scale, out_max * scale)
        .map_err(|e| loc.at(a.name.span(), key("min"), e.to_string()))?
        .with_offset(offset * scale);
    Ok(Axis {
        name,
        channel,
        min,
        max,
        out_min,
        out_max,
        home,
        max_velocity,
        max_acceleration,
        calibration,
    })
}

/// An ease from a move's keys, or the error naming the key at fault.
pub(crate) fn ease(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
) -> Result<Option<AnyEase<f64>>, MotionError> {
    let key = |k: &str| format!("moves[{i}].{k}");
    let Some(name) = &m.ease else {
        for (f, k) in [(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")] {
            if let Some(f) = f {
                return Err(loc.at(
                    f.span(),
                    key(k),
                    "needs an ease that takes it (piecewise-sine: k1, k2; const-accel: t1, t2)",
                ));
            }
        }
        let stray = m.ease_keys.as_ref().map(|k| (k, "ease_keys")).or(m
            .keys
            .as_ref()
            .filter(|_| m.orientation.is_none())
            .map(|k| (k, "keys")));
        if let Some((k, which)) = stray {
            return Err(loc.at(
                k.span(),
                key(which),
                "needs ease = \"keyed\" or \"velocity\"",
            ));
        }
        return Ok(None);
    };
    let unit =
        |v: &Option<Spanned<f64>>, k: &str, d: f64| -> Result<(f64, Range<usize>), MotionError> {
            match v {
                Some(s) => {
                    let x = *s.get_ref();
                    if (0.0..=1.0).contains(&x) {
                        Ok((x, s.span()))
                    } else {
                        Err(loc.at(
                            s.span(),
                            key(k),
                            format!("= {} must be between 0 and 1", num(x)),
                        ))
                    }
                }
                None => Ok((d, name.span())),
            }
        };
    let stray = |pairs: &[(&Option<Spanned<f64>>, &str)], ease: &str| -> Result<(), MotionError> {
        for (f, k) in pairs {
            if let Some(f) = f {
                return Err(loc.at(
                    f.span(),
                    key(k),
                    format!("does not apply to ease = \"{ease}\""),
                ));
            }
        }
        Ok(())
    };
    let e = match name.get_ref().as_str() {
        "linear" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "linear",
            )?;
            AnyEase::Linear
        }
        "sine" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "sine",
            )?;
            AnyEase::Sine
        }
        "cubic" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "cubic",
            )?;
            AnyEase::Cubic
        }
        "piecewise-sine" => {
            stray(&[(&m.t1, "t1"), (&m.t2, "t2")], "piecewise-sine")?;
            let (k1, _) = unit(&m.k1, "k1", 0.25)?;
            let (k2, s2) = unit(&m.k2, "k2", 0.75)?;
            if k1 > k2 {
                return Err(loc.at(
                    m.k1.as_ref().map_or(s2, Spanned::span),
                    key("k1"),
                    format!("= {} must not exceed k2 = {}", num(k1), num(k2)),
                ));
            }
            AnyEase::PiecewiseSine(
                servoease::PiecewiseSine::new(k1, k2)
                    .map_err(|e| loc.at(name.span(), key("ease"), e.to_string()))?,
            )
        }
        "const-accel" => {
            stray(&[(&m.k1, "k1"), (&m.k2, "k2")], "const-accel")?;
            let (t1, _) = unit(&m.t1, "t1", 0.25)?;
            let (t2, s2) = unit(&m.t2, "t2", 0.75)?;
            if t1 > t2 {
                return Err(loc.at(
                    m.t1.as_ref().map_or(s2, Spanned::span),
                    key("t1"),
                    format!("= {} must not exceed t2 = {}", num(t1), num(t2)),
                ));
            }
            AnyEase::ConstAccel(
                servoease::ConstAccel::new(t1, t2)
                    .map_err(|e| loc.at(name.span(), key("ease"), e.to_string()))?,
            )
        }
        kind @ ("keyed" | "velocity") => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                kind,
            )?;
            // In an orientation move `keys` are the orientation keys, so the
            // ease's keys go in `ease_keys` there (accepted everywhere).
            let ekeys = m.ease_keys.as_ref().or(if m.orientation.is_none() {
                m.keys.as_ref()
            } else {
                None
            });
            let keys = ekeys.ok_or_else(|| {
                loc.at(
                    name.span(),
                    key("keys"),
                    format!(
                        "missing: ease = \"{kind}\" needs keys = [[t, {}], …]",
                        if kind == "keyed" { "s" } else { "v" }
                    ),
                )
            })?;
            let mut pairs = Vec::new();
            for (j, k) in keys.get_ref().iter().enumerate() {
                match k.as_slice() {
                    [a, b] => pairs.push([*a, *b]),
                    _ => {
                        return Err(loc.at(
                            keys.span(),
                            format!("moves[{i}].keys[{j}]"),
                            format!(
                                "has {} numbers: each key is [t, {}]",
                                k.len(),
                                if kind == "keyed" { "s" } else { "v" }
                            ),
                        ));
                    }
                }
            }
            let why = |e: servoease::Error| -> String {
                match e {
                    servoease::Error::TooManyKeys => "more than 16 keys".into(),
                    servoease::Error::TooFewKeys => "needs at least 2 keys".into(),
                    servoease::Error::KeysOutOfOrder => {
                        "t must increase strictly from key to key".into()
                    }
                    servoease::Error::KeyOutOfRange if kind == "keyed" => {
                        "every t and s must be between 0 and 1".into()
                    }
                    servoease::Error::KeyOutOfRange => {
                        "t must be between 0 and 1, the first key at t = 0 and the last at t = 1"
                            .into()
                    }
                    servoease::Error::ZeroDistance => {
                        "the velocities cover no distance (their signed area must be positive)"
                            .into()
                    }
                    other => other.to_string(),
                }
            };
            if kind == "keyed" {
                let keyed = servoease::Keyed::new(&pairs)
                    .map_err(|e| loc.at(keys.span(), key("keys"), why(e)))?;
                // A move runs from where the axes are to its `to`: the keys
                // must too, or the first frame jumps or the move stops short.
                let near = |a: f64, b: f64| (a - b).abs() <= 1e-9;
                let (first, last) = (pairs.first().copied(), pairs.last().copied());
                if let (Some([t0, s0]), Some([t1, s1])) = (first, last)
                    && !(near(t0, 0.0) && near(s0, 0.0) && near(t1, 1.0) && near(s1, 1.0))
                {
                    return Err(loc.at(
                        keys.span(),
                        key("keys"),
                        format!(
                            "must start at [0, 0] and end at [1, 1] (the move starts where the axes are and ends at its `to`); they run from [{}, {}] to [{}, {}]",
                            num(t0), num(s0), num(t1), num(s1)
                        ),
                    ));
                }
                AnyEase::Keyed(keyed)
            } else {
                AnyEase::Velocity(
                    servoease::VelocityCurve::new(&pairs)
                        .map_err(|e| loc.at(keys.span(), key("keys"), why(e)))?,
                )
            }
        }
        other => {
            return Err(loc.at(name.span(), key("ease"), format!("\"{other}\" is not one of linear, sine, piecewise-sine, cubic, const-accel, keyed, velocity")));
        }
    };
    if !matches!(name.get_ref().as_str(), "keyed" | "velocity") {
        let stray_keys = m.ease_keys.as_ref().map(|k| (k, "ease_keys")).or(m
            .keys
            .as_ref()
            .filter(|_| m.orientation.is_none())
            .map(|k| (k, "keys")));
        if let Some((k, which)) = stray_keys {
            return Err(loc.at(
                k.span(),
                key(which),
                format!("does not apply to ease = \"{}\"", name.get_ref()),
            ));
        }
    }
    Ok(Some(e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use servoease::Profile;

    const HEAD: &str = "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"pan\"\nchannel = 0\nmin = -90.0\nmax = 90.0\n";

    fn rows(m: &Motion) -> Vec<Vec<f64>> {
        m.plan
            .samples(m.rate_hz)
            .unwrap()
            .map(|(t, s)| std::iter::once(t).chain(s.iter().map(|x| x.pos)).collect())
            .collect()
    }

    #[test]
    fn reading_move_by_move_plans_what_reading_the_whole_document_does() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions");
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(move_chunks(&text).is_some(), "{}", p.display());
            let chunked = parse(&p, &text).unwrap();
            // A table header after the moves makes the whole document be
            // read as one: the same plan must come out.
            let whole_text = format!("{text}\n[whole]\n");
            assert!(move_chunks(&whole_text).is_none());
            let whole = parse(&p, &whole_text);
            // `[whole]` is not a key of a motion file: refused, located.
            let err = whole.err().unwrap();
            assert!(err.message.contains("unknown field `whole`"), "{err}");
            let whole = {
                let raw: RawFile = toml::from_str(&text).unwrap();
                let loc = Locator::new(&p, &text);
                let axes: Vec<Axis> = raw
                    .axis
                    .iter()
                    .enumerate()
                    .map(|(i, a)| axis(&loc, i, a.get_ref(), &chunked.controller).unwrap())
                    .collect();
                plan::build(&loc, &axes, raw.moves.into_iter().map(Ok)).unwrap()
            };
            if chunked.plan.duration() < 60.0 {
                let a = rows(&chunked);
                let b: Vec<Vec<f64>> = whole
                    .samples(chunked.rate_hz)
                    .unwrap()
                    .map(|(t, s)| std::iter::once(t).chain(s.iter().map(|x| x.pos)).collect())
                    .collect();
                assert_eq!(a, b, "{}", p.display());
            }
            n += 1;
        }
        assert!(n >= 4);
    }

    #[test]
    fn an_error_in_a_later_move_is_located_in_the_file() {
        let text = format!(
            "{HEAD}[[move]]\nwait = 1.0\n\n[[move]]\nwait = 1.0\n# a comment\n[[move]]\nto = {{ pan = 10.0 }}\nduration = \"soon\"\n"
        );
        let err = parse(Path::new("m.toml"), &text).err().unwrap();
        let line = text.lines().position(|l| l.contains("soon")).unwrap() + 1;
        assert_eq!((err.line, err.column), (line, 12));
        assert_eq!(err.key, "moves[2].duration");
        assert_eq!(err.message, "expected a number, found the text \"soon\"");
        // A semantic error in a later chunk is located too.
        let text = text.replace("\"soon\"", "-1.0");
        let err = parse(Path::new("m.toml"), &text).err().unwrap();
        assert_eq!((err.line, err.key.as_str()), (line, "moves[2].duration"));
    }

    #[test]
    fn keys_are_named_from_the_text() {
        let text = "rate_hz = 5\n[controller]\nbaud = 1\n[[axis]]\nname = \"a\"\n[[axis]]\nchannel = 2\n[[move]]\nto = { a = 1 }\n";
        let loc = Locator::new(Path::new("x"), text);
        let at = |needle: &str| loc.key_at(text.find(needle).unwrap());
        assert_eq!(at("5"), "rate_hz");
        assert_eq!(at("1\n[[axis]]"), "controller.baud");
        assert_eq!(at("2"), "axis[1].channel");
        assert_eq!(at("1 }"), "moves[0].to.a");
    }

    #[test]
    fn serde_type_errors_in_plain_words() {
        for (serde, plain) in [
            (
                "invalid type: string \"fast\", expected i64",
                "expected a whole number, found the text \"fast\"",
            ),
            (
                "invalid type: integer `99999999999999999999` as i128, expected i64",
                "expected a whole number, found 99999999999999999999, which is too large",
            ),
            (
                "invalid type: floating point `1e308`, expected i64",
                "expected a whole number, found the number 1e308",
            ),
            (
                "invalid type: boolean `true`, expected f64",
                "expected a number, found true",
            ),
            (
                "invalid type: integer `3`, expected a string",
                "expected text in quotes, found the whole number 3",
            ),
            (
                "invalid type: string \"x\", expected a sequence",
                "expected a list [ … ], found the text \"x\"",
            ),
        ] {
            assert_eq!(plain_words(serde), plain);
        }
    }

    #[test]
    fn numbers_print_readably() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(-1e-12), "-1e-12");
        assert_eq!(num_sig(0.740480), "0.7405");
        assert_eq!(num_sig(39478.4), "39478");
        assert_eq!(num_sig(2.0), "2");
        assert_eq!(num_sig(3.168808e292), "3.169e292");
    }

    #[test]
    fn baud_rates_are_the_manuals_and_one_check_serves_file_and_command_line() {
        assert!(Protocol::Maestro.check_baud(300).is_ok());
        assert!(Protocol::Maestro.check_baud(200_000).is_ok());
        assert!(Protocol::Maestro.check_baud(200_001).is_err());
        assert!(Protocol::Maestro.check_baud(0).is_err());
        assert_eq!(Protocol::Lx16a.check_baud(115_200), Ok(115_200));
        assert_eq!(
            Protocol::Lx16a.check_baud(57_600),
            Err("57600 is not a baud rate lx16a runs at: only 115200".into())
        );
        assert!(Protocol::Dynamixel.check_baud(4_500_000).is_ok());
        assert!(Protocol::Feetech.check_baud(1_000_000).is_ok());
        assert!(Protocol::Feetech.check_baud(-5).is_err());
        for p in [
            Protocol::Maestro,
            Protocol::Ssc32,
            Protocol::Dynamixel,
            Protocol::Lx16a,
            Protocol::Feetech,
        ] {
            assert_eq!(
                p.check_baud(i64::from(p.default_baud())),
                Ok(p.default_baud())
            );
        }
    }

    #[test]
    fn a_quaternion_key_within_rounding_of_unit_length_is_normalized() {
        let text = format!(
            "{HEAD}[[axis]]\nname = \"tilt\"\nchannel = 1\nmin = -90.0\nmax = 90.0\n[[move]]\norientation = \"slerp\"\naxes = [\"pan\", \"tilt\"]\nkeys = [[1.0004, 0.0, 0.0, 0.0], [0.9659, 0.0, 0.2588, 0.0]]\nduration = 1.0\n"
        );
        let m = parse(Path::new("q.toml"), &text).unwrap();
        // The second key: 30° of pitch (cos 15°, sin 15° to 4 digits).
        let end = m.plan.at(m.plan.duration());
        assert!((end[1] - 30.0).abs() < 0.01, "{end:?}");
    }
}
