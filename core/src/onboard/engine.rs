//! The executor's numeric paths ([`Engine`]): how a segment and a
//! calibration are built from the link's words and evaluated, in f32
//! ([`F32Engine`]) or, with the `fixed` feature, in fixed point
//! ([`FixedEngine`]).

use crate::ease::{ConstAccel, Cubic, Ease, Linear, PiecewiseSine, Sine, SineAccel};
use crate::profile::{Move, Profile};
use crate::proto::link::{FaultCode, MAX_OUTPUTS, Numeric, OutputConfig, Segment, Shape};
use crate::servo::Calibration;
use crate::{Float, Sample};

/// A numeric path of the executor: how a segment and a calibration are
/// built from the link's words and evaluated.
pub trait Engine {
    /// What the position words mean.
    const NUMERIC: Numeric;
    /// One segment, ready to evaluate.
    type Plan: Clone + core::fmt::Debug;
    /// One output's calibration.
    type Cal: Clone + core::fmt::Debug;

    /// The calibration of `c`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] if the MCU's type cannot hold it.
    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode>;

    /// The plan of `seg`'s targets (at most [`MAX_OUTPUTS`]) at `tick_hz`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a shape, range or duration the type
    /// cannot execute.
    fn plan(seg: &Segment, tick_hz: u32) -> Result<Self::Plan, FaultCode>;

    /// The position word of each of the plan's targets `elapsed` ticks in
    /// (clamped to the segment).
    fn positions(p: &Self::Plan, elapsed: u32) -> [u32; MAX_OUTPUTS] {
        Self::positions_at(p, elapsed, 0)
    }

    /// The same `elapsed + frac/65536` ticks in (clamped to the segment),
    /// for a motion clock that runs below full pace ([`Message::Pace`](crate::proto::link::Message::Pace)).
    fn positions_at(p: &Self::Plan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS];

    /// The pulse for a position word, µs.
    fn pulse(cal: &Self::Cal, pos: u32) -> u32;

    /// A positive word (a limit) in 1/65536ths, at most 32767 whole;
    /// `None` for zero, a negative number or, in `f32`, not a number.
    fn q16(w: u32) -> Option<u64>;

    /// A position word in 1/65536ths, signed (the executor's speed
    /// bounds and distances: integers, the same on the MCU and the host).
    fn q16_position(w: u32) -> i64;
}

/// The closed-form eases a segment's shape names, in float.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkEase<F> {
    /// [`Linear`], also a dwell (`from = to`).
    Linear,
    /// [`Sine`].
    Sine,
    /// [`Cubic`].
    Cubic,
    /// [`PiecewiseSine`].
    PiecewiseSine(PiecewiseSine<F>),
    /// [`ConstAccel`].
    ConstAccel(ConstAccel<F>),
    /// [`SineAccel`].
    SineAccel(SineAccel<F>),
}

impl<F: Float> Ease<F> for LinkEase<F> {
    fn eval(&self, t: F) -> Sample<F> {
        match self {
            LinkEase::Linear => Linear.eval(t),
            LinkEase::Sine => Sine.eval(t),
            LinkEase::Cubic => Cubic.eval(t),
            LinkEase::PiecewiseSine(e) => e.eval(t),
            LinkEase::ConstAccel(e) => e.eval(t),
            LinkEase::SineAccel(e) => e.eval(t),
        }
    }
}

/// Each slot's start and end in the engine's type (`word` reads a link
/// word), the unused slots at `zero`; a dwell starts where it ends.
fn endpoints<T: Copy>(
    seg: &Segment,
    zero: T,
    word: impl Fn(u32) -> T,
) -> ([T; MAX_OUTPUTS], [T; MAX_OUTPUTS]) {
    let (mut from, mut to) = ([zero; MAX_OUTPUTS], [zero; MAX_OUTPUTS]);
    for ((a, b), t) in from.iter_mut().zip(to.iter_mut()).zip(&seg.targets) {
        *b = word(t.to);
        *a = if seg.shape == Shape::Dwell {
            *b
        } else {
            word(t.from)
        };
    }
    (from, to)
}

/// The `f32` path (a Cortex-M4F): position words are `f32` bits, time is
/// `elapsed as f32 / tick_hz as f32` seconds.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Engine;

/// An `f32` segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct F32Plan {
    mv: Move<f32, LinkEase<f32>, MAX_OUTPUTS>,
    hz: f32,
    duration: u32,
}

impl Engine for F32Engine {
    const NUMERIC: Numeric = Numeric::F32;
    type Plan = F32Plan;
    type Cal = Calibration<f32>;

    fn calibration(c: &OutputConfig) -> Result<Calibration<f32>, FaultCode> {
        Calibration::new(
            f32::from_bits(c.user_min),
            f32::from_bits(c.user_max),
            i32::from(c.out_min),
            i32::from(c.out_max),
        )
        .map(|cal| cal.with_offset(i32::from(c.offset)))
        .map_err(|_| FaultCode::BadSegment)
    }

    fn plan(seg: &Segment, tick_hz: u32) -> Result<F32Plan, FaultCode> {
        let bad = |_| FaultCode::BadSegment;
        let f = f32::from_bits;
        let ease = match seg.shape {
            Shape::Dwell | Shape::Linear => LinkEase::Linear,
            Shape::Sine => LinkEase::Sine,
            Shape::Cubic => LinkEase::Cubic,
            Shape::PiecewiseSine { k1, k2 } => {
                LinkEase::PiecewiseSine(PiecewiseSine::new(f(k1), f(k2)).map_err(bad)?)
            }
            Shape::ConstAccel { t1, t2 } => {
                LinkEase::ConstAccel(ConstAccel::new(f(t1), f(t2)).map_err(bad)?)
            }
            Shape::SineAccel { t1, t2 } => {
                LinkEase::SineAccel(SineAccel::new(f(t1), f(t2)).map_err(bad)?)
            }
        };
        let (from, to) = endpoints(seg, 0.0, f);
        let hz = tick_hz as f32;
        let mv = Move::new(from, to, seg.duration as f32 / hz, ease).map_err(bad)?;
        Ok(F32Plan {
            mv,
            hz,
            duration: seg.duration,
        })
    }

    fn positions_at(p: &F32Plan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS] {
        let ticks = if elapsed >= p.duration {
            p.duration as f32
        } else {
            // (A zero fraction adds exactly nothing.)
            elapsed as f32 + f32::from(frac) / 65536.0
        };
        p.mv.eval(ticks / p.hz).map(|s| s.pos.to_bits())
    }

    fn pulse(cal: &Calibration<f32>, pos: u32) -> u32 {
        u32::try_from(cal.map(f32::from_bits(pos)).value).unwrap_or(0)
    }

    fn q16(w: u32) -> Option<u64> {
        let x = f32::from_bits(w);
        // NaN casts to 0; ∞ is clamped like any large limit.
        let q = (x.clamp(0.0, 32767.0) * 65536.0) as u64;
        (q > 0).then_some(q)
    }

    fn q16_position(w: u32) -> i64 {
        // NaN casts to 0, and a huge value saturates.
        (f32::from_bits(w) * 65536.0) as i64
    }
}

/// The fixed-point path (a Cortex-M0, feature `fixed`): position words
/// are `I16F16` bits, time is `elapsed / tick_hz` seconds in `I16F16`.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FixedEngine;

/// A fixed-point segment.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct FixedPlan {
    mv: crate::fixed::FixedMove<MAX_OUTPUTS>,
    /// Q16 seconds per tick.
    per_tick: crate::fixed::Scale,
    duration: u32,
}

#[cfg(feature = "fixed")]
impl Engine for FixedEngine {
    const NUMERIC: Numeric = Numeric::I16F16;
    type Plan = FixedPlan;
    type Cal = crate::fixed::FixedCalibration;

    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode> {
        use crate::fixed::{FixedCalibration, I16F16};
        let q = |x: u32| I16F16::from_bits(x as i32);
        FixedCalibration::new(
            q(c.user_min),
            q(c.user_max),
            i32::from(c.out_min),
            i32::from(c.out_max),
            i32::from(c.offset),
        )
        .map_err(|_| FaultCode::BadSegment)
    }

    fn plan(seg: &Segment, tick_hz: u32) -> Result<FixedPlan, FaultCode> {
        use crate::fixed::{FixedEase, FixedMove, I16F16, Scale};
        let bad = |_| FaultCode::BadSegment;
        let q = |x: u32| I16F16::from_bits(x as i32);
        let ease = match seg.shape {
            Shape::Dwell | Shape::Linear => FixedEase::Linear,
            Shape::Sine => FixedEase::Sine,
            Shape::Cubic => FixedEase::Cubic,
            Shape::PiecewiseSine { k1, k2 } => {
                FixedEase::piecewise_sine(q(k1), q(k2)).map_err(bad)?
            }
            Shape::ConstAccel { t1, t2 } => FixedEase::const_accel(q(t1), q(t2)).map_err(bad)?,
            Shape::SineAccel { t1, t2 } => FixedEase::sine_accel(q(t1), q(t2)).map_err(bad)?,
        };
        let (from, to) = endpoints(seg, I16F16::ZERO, q);
        let per_tick = Scale::ratio(1 << 16, i64::from(tick_hz)).map_err(bad)?;
        // Seconds in Q16, below 2¹⁴ s for the rounding's range.
        if u64::from(seg.duration) >= u64::from(tick_hz) << 14 {
            return Err(FaultCode::BadSegment);
        }
        let duration = I16F16::from_bits(per_tick.apply_round(seg.duration as i32));
        let mv = FixedMove::new(from, to, duration, ease).map_err(bad)?;
        Ok(FixedPlan {
            mv,
            per_tick,
            duration: seg.duration,
        })
    }

    fn positions_at(p: &FixedPlan, elapsed: u32, frac: u16) -> [u32; MAX_OUTPUTS] {
        let frac = if elapsed >= p.duration { 0 } else { frac };
        // Q16 seconds of the whole ticks, plus of the fraction: the scale
        // of a tick applied to frac/65536 of one, rounded (0 for none).
        let whole = p.per_tick.apply_round(elapsed.min(p.duration) as i32);
        let part = (p.per_tick.apply_round(i32::from(frac)) + (1 << 15)) >> 16;
        p.mv.eval(crate::fixed::I16F16::from_bits(whole + part))
            .map(|s| s.pos.to_bits() as u32)
    }

    fn pulse(cal: &Self::Cal, pos: u32) -> u32 {
        let m = cal.map(crate::fixed::I16F16::from_bits(pos as i32));
        u32::try_from(m.value).unwrap_or(0)
    }

    fn q16(w: u32) -> Option<u64> {
        let bits = w as i32;
        (bits > 0).then_some(bits as u64)
    }

    fn q16_position(w: u32) -> i64 {
        i64::from(w as i32)
    }
}
