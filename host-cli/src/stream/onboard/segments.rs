//! The plan as the link carries it: segments timed in MCU ticks, numbers
//! in the MCU's own type.

use crate::plan::{LinkEase, LinkPiece};
use anyhow::{Result, anyhow};
use servoease::proto::link::{self, Numeric, Segment, Shape, Status, Target as LinkTarget, Word};

/// Longest Hermite piece a path or orientation move is cut into.
pub(super) const MAX_PIECE_S: f64 = 0.05;

/// The word of a number in the MCU's type ([`Numeric::word`], its error
/// in words).
pub(super) fn word(numeric: Numeric, x: f64) -> Result<Word> {
    numeric.word(x).map_err(|_| match numeric {
        Numeric::F32 => anyhow!("{x} is not a number the MCU's f32 holds"),
        Numeric::I16F16 => anyhow!("{x} does not fit the MCU's fixed point (±32768)"),
    })
}

/// The link's shape of an axis's ease (`None`: it holds), its words in
/// the MCU's type.
fn shape(numeric: Numeric, ease: Option<LinkEase>) -> Result<Shape> {
    let w = |x: f64| word(numeric, x);
    Ok(match ease {
        None => Shape::Dwell,
        Some(LinkEase::Linear) => Shape::Linear,
        Some(LinkEase::Sine) => Shape::Sine,
        Some(LinkEase::Cubic) => Shape::Cubic,
        Some(LinkEase::PiecewiseSine(a, b)) => Shape::PiecewiseSine {
            k1: w(a)?,
            k2: w(b)?,
        },
        Some(LinkEase::ConstAccel(a, b)) => Shape::ConstAccel {
            t1: w(a)?,
            t2: w(b)?,
        },
        Some(LinkEase::SineAccel(a, b)) => Shape::SineAccel {
            t1: w(a)?,
            t2: w(b)?,
        },
        Some(LinkEase::SCurve(a, b)) => Shape::SCurve {
            ramp: w(a)?,
            hold: w(b)?,
        },
        Some(LinkEase::Hermite(a, b)) => Shape::Hermite {
            start: w(a)?,
            end: w(b)?,
        },
    })
}

/// Whether segment `g` ends moving (a linear or Hermite piece that
/// does): the MCU takes a queue that ends so for an underrun to come.
pub(super) fn coasts(g: &Segment, numeric: Numeric) -> bool {
    g.targets.iter().any(|t| match t.shape {
        Shape::Linear => t.from != t.to,
        Shape::Hermite { end, .. } => numeric.value(end) != 0.0,
        _ => false,
    })
}

/// The link's segments of the plan from `base` (MCU ticks): every axis in
/// every segment, each along its own shape, durations rounded to whole
/// ticks. A segment may be longer than a block: send it as its
/// [`Segment::parts`].
pub(super) fn segments(
    pieces: &[LinkPiece],
    channels: &[u8],
    base: u32,
    hz: f64,
    numeric: Numeric,
) -> Result<Vec<Segment>> {
    let mut out = Vec::new();
    let mut id = 0u16;
    for p in pieces {
        let start = base + (p.t0 * hz).round() as u32;
        let end = base + ((p.t0 + p.duration) * hz).round() as u32;
        if end <= start {
            continue;
        }
        let w = |x: f64| word(numeric, x);
        let mut targets = servoease::heapless::Vec::new();
        for (((&output, &from), &to), &ease) in
            channels.iter().zip(&p.from).zip(&p.to).zip(&p.eases)
        {
            targets
                .push(LinkTarget {
                    output,
                    shape: shape(numeric, ease)?,
                    from: w(from)?,
                    to: w(to)?,
                })
                .map_err(|_| anyhow!("more than {} axes on the link", link::MAX_OUTPUTS))?;
        }
        id = next_id(id);
        out.push(Segment {
            id,
            start,
            duration: end - start,
            targets,
            more: false,
            continued: false,
        });
    }
    // A motion that ends on a piece that moves ends moving; the MCU takes
    // a queue that ends so for an underrun to come and slows to rest
    // short of it, waiting. A tick's dwell says the motion ends there.
    if let Some(last) = out.last()
        && coasts(last, numeric)
    {
        let end = dwell(last, next_id(id), (last.start + last.duration, 1), false);
        out.push(end);
    }
    Ok(out)
}

/// The segment id after `id` (never [`Status::IDLE`], never 0).
fn next_id(id: u16) -> u16 {
    match id.wrapping_add(1) {
        Status::IDLE | 0 => 1,
        n => n,
    }
}

/// A dwell of `g`'s outputs over `(start, duration)`: where `g` starts
/// (`at_start`) or where it ends.
pub(super) fn dwell(
    g: &Segment,
    id: u16,
    (start, duration): (u32, u32),
    at_start: bool,
) -> Segment {
    let mut d = g.clone();
    (d.id, d.start, d.duration) = (id, start, duration);
    for t in &mut d.targets {
        t.shape = Shape::Dwell;
        if at_start {
            t.to = t.from;
        } else {
            t.from = t.to;
        }
    }
    d
}
