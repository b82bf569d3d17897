//! Errors in motion files, located: file, line, column, the key, and what
//! is wrong, in a user's words.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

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
pub fn plain_number(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A TOML value as a user would name it: `the text "x"`, `the whole number
/// 3`, `the number 1e308`, `true`, `a list`, `a table`.
pub fn found(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("the text {}", toml::Value::from(s.as_str())),
        toml::Value::Integer(i) => format!("the whole number {i}"),
        toml::Value::Float(f) => format!("the number {}", plain_number(*f)),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => format!("the date {d}"),
        toml::Value::Array(_) => "a list".into(),
        toml::Value::Table(_) => "a table".into(),
    }
}

/// A computed number to four significant digits (or in exponent form).
pub fn rounded_number(x: f64) -> String {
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

/// Turns byte offsets into line and column, and builds errors.
pub struct Locator<'a> {
    file: &'a Path,
    text: &'a str,
}

impl<'a> Locator<'a> {
    /// A locator for `text`, read from `file`.
    pub fn new(file: &'a Path, text: &'a str) -> Self {
        Locator { file, text }
    }

    fn line_col(&self, offset: usize) -> (usize, usize) {
        let upto = self.text.get(..offset.min(self.text.len())).unwrap_or("");
        let line = upto.matches('\n').count() + 1;
        let col = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    /// An error at `span`, naming `key`.
    pub fn at(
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
    pub fn key_at(&self, offset: usize) -> String {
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

    /// An error with no place in the text.
    pub fn nowhere(&self, key: impl Into<String>, message: impl Into<String>) -> MotionError {
        MotionError {
            file: self.file.to_path_buf(),
            line: 0,
            column: 0,
            key: key.into(),
            message: message.into(),
        }
    }
}

impl Locator<'_> {
    /// Where the `index`-th table with this `header` (`[controller]`,
    /// `[[controller]]`) is: its header line to the next header.
    pub fn table_region(&self, header: &str, index: usize) -> Option<Range<usize>> {
        let mut offset = 0;
        let mut seen = 0;
        let mut start = None;
        for line in self.text.split_inclusive('\n') {
            let bare = line.split('#').next().unwrap_or("").trim();
            if let Some(s) = start {
                if looks_like_header(bare) {
                    return Some(s..offset);
                }
            } else if bare == header {
                if seen == index {
                    start = Some(offset);
                }
                seen += 1;
            }
            offset += line.len();
        }
        start.map(|s| s..self.text.len())
    }

    /// Where `key`'s value is within `region` (a `key = value` line), or the
    /// region's start.
    pub fn value_span(&self, region: Range<usize>, key: &str) -> Range<usize> {
        let text = self.text.get(region.clone()).unwrap_or("");
        let mut offset = region.start;
        for line in text.split_inclusive('\n') {
            if let Some(rest) = line.trim_start().strip_prefix(key)
                && let Some(value) = rest.trim_start().strip_prefix('=')
            {
                let at = offset + line.len() - value.trim_start().len();
                return at..offset + line.trim_end().len();
            }
            offset += line.len();
        }
        region.start..region.start
    }
}

/// `[name]` or `[[name]]` (a TOML table header, or a line of an array that
/// looks like one: either way the file is read whole).
pub fn looks_like_header(bare: &str) -> bool {
    bare.starts_with('[')
        && bare.ends_with(']')
        && bare
            .trim_matches(|c| c == '[' || c == ']')
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.\" '".contains(c))
}

/// TOML `text` (which starts `offset` bytes into the file) into `T`, or an
/// error in a user's words, naming the key.
pub fn from_toml<T: serde::de::DeserializeOwned>(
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
            .map_or_else(|_| n.clone(), |x| format!("the number {}", plain_number(x)))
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

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(plain_number(1e308), "1e308");
        assert_eq!(plain_number(0.25), "0.25");
        assert_eq!(plain_number(-1e-12), "-1e-12");
        assert_eq!(rounded_number(0.740480), "0.7405");
        assert_eq!(rounded_number(39478.4), "39478");
        assert_eq!(rounded_number(2.0), "2");
        assert_eq!(rounded_number(3.168808e292), "3.169e292");
    }
}
