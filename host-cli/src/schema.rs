//! Motion files, stage one: the shapes serde reads TOML into, before any
//! validation, and the reading of a file one `[[move]]` at a time.

use crate::error::looks_like_header;
use serde::Deserialize;
use std::ops::Range;
use toml::Spanned;

/// Most moves a motion file may have: a million joint moves plan in about
/// 250 MB (see BENCHMARKS.md).
pub const MAX_MOVES: usize = 1_000_000;

/// The number of `[[move]]` lines, if more than [`MAX_MOVES`] (counted before
/// anything is parsed): from `chunks` when the file is read move by move,
/// else from the text.
pub(crate) fn max_moves_exceeded(text: &str, chunks: Option<&[Range<usize>]>) -> Option<usize> {
    let n = chunks.map_or_else(
        || {
            text.lines()
                .filter(|l| l.split('#').next().unwrap_or("").trim() == "[[move]]")
                .count()
        },
        |c| c.len().saturating_sub(1),
    );
    (n > MAX_MOVES).then_some(n)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFile {
    pub(crate) rate_hz: Option<Spanned<f64>>,
    /// `[controller]` (a table) or `[[controller]]` (an array of them):
    /// each protocol reads its own keys (see `protocol::Options`).
    pub(crate) controller: Option<toml::Value>,
    #[serde(default)]
    pub(crate) axis: Vec<Spanned<RawAxis>>,
    #[serde(default, rename = "move")]
    pub(crate) moves: Vec<Spanned<RawMove>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAxis {
    /// Which `[[controller]]` drives it, by name (optional with one).
    pub(crate) controller: Option<Spanned<String>>,
    pub(crate) name: Spanned<String>,
    pub(crate) channel: Spanned<i64>,
    pub(crate) min: Spanned<f64>,
    pub(crate) max: Spanned<f64>,
    pub(crate) out_min: Option<Spanned<i64>>,
    pub(crate) out_max: Option<Spanned<i64>>,
    pub(crate) offset: Option<Spanned<i64>>,
    pub(crate) home: Option<Spanned<f64>>,
    pub(crate) max_velocity: Option<Spanned<f64>>,
    pub(crate) max_acceleration: Option<Spanned<f64>>,
    pub(crate) max_jerk: Option<Spanned<f64>>,
    pub(crate) max_torque: Option<Spanned<f64>>,
    pub(crate) unit: Option<Spanned<String>>,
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
    pub(crate) sync: Option<Spanned<String>>,
}
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMoves {
    #[serde(rename = "move")]
    pub(crate) moves: Vec<Spanned<RawMove>>,
}

/// `v` with its span moved by `by` bytes.
fn shift<T>(v: Spanned<T>, by: usize) -> Spanned<T> {
    let span = v.span();
    Spanned::new(span.start + by..span.end + by, v.into_inner())
}

impl RawMove {
    /// The same move, its spans moved by `by` bytes (parsed from a chunk
    /// that starts `by` bytes into the file).
    pub(crate) fn shifted(self, by: usize) -> Self {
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
            sync: self.sync.map(|v| shift(v, by)),
        }
    }
}

/// Where each `[[move]]` starts, when the file can be read one move at a
/// time: nothing but moves after the first one (no other table header).
/// `None` means: parse the file as one document.
pub(crate) fn move_chunks(text: &str) -> Option<Vec<Range<usize>>> {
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
