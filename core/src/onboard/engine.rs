//! The executor's numeric paths ([`Engine`]): how a segment and a
//! calibration are built from the link's words and evaluated, in f32
//! ([`F32Engine`]) or, with the `fixed` feature, in fixed point
//! ([`FixedEngine`]).

use crate::ease::{ConstAccel, Cubic, Ease, Linear, PiecewiseSine, Sine, SineAccel};
use crate::profile::{Move, Profile, SCurveEase};
use crate::proto::link::{FaultCode, Numeric, OutputConfig, Shape, Target};
use crate::servo::Calibration;
use crate::{Float, Sample};

/// A numeric path of the executor: how a segment's outputs and a
/// calibration are built from the link's words and evaluated.
///
/// A segment is queued as its words; the outputs of the segment under way
/// are built once ([`Engine::plan`]), so that a queue of many segments
/// costs their words, not their evaluators.
pub trait Engine {
    /// What the position words mean.
    const NUMERIC: Numeric;
    /// One output's motion over a segment, ready to evaluate.
    type Plan: Clone + core::fmt::Debug;
    /// A segment's clock: its ticks in the engine's time.
    type Clock: Copy + core::fmt::Debug;
    /// A time within a segment.
    type Time: Copy;
    /// One output's calibration.
    type Cal: Clone + core::fmt::Debug;

    /// The calibration of `c`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] if the MCU's type cannot hold it.
    fn calibration(c: &OutputConfig) -> Result<Self::Cal, FaultCode>;

    /// The clock of a segment of `duration` ticks at `tick_hz`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a duration the type cannot time.
    fn clock(duration: u32, tick_hz: u32) -> Result<Self::Clock, FaultCode>;

    /// Output `t`'s motion over a segment of clock `c`.
    ///
    /// # Errors
    /// [`FaultCode::BadSegment`] for a shape, range or speed the type
    /// cannot execute.
    fn plan(t: &Target, c: &Self::Clock) -> Result<Self::Plan, FaultCode>;

    /// The time `elapsed + frac/65536` ticks into the segment (clamped to
    /// it), for a motion clock that runs below full pace
    /// ([`Message::Pace`](crate::proto::link::Message::Pace)).
    fn time(c: &Self::Clock, elapsed: u32, frac: u16) -> Self::Time;

    /// The position word of plan `p` at `t`.
    fn position(p: &Self::Plan, t: Self::Time) -> u32;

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
    /// [`SCurveEase`].
    SCurve(SCurveEase<F>),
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
            LinkEase::SCurve(e) => e.eval(t),
        }
    }
}

/// A target's ends in the engine's type (`word` reads a link word); a
/// dwell starts where it ends.
fn ends<T: Copy>(t: &Target, word: impl Fn(u32) -> T) -> (T, T) {
    let to = word(t.to);
    let from = if t.shape == Shape::Dwell {
        to
    } else {
        word(t.from)
    };
    (from, to)
}

/// The `f32` path (a Cortex-M4F): position words are `f32` bits, time is
/// `elapsed as f32 / tick_hz as f32` seconds.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Engine;

/// An `f32` segment's clock.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct F32Clock {
    hz: f32,
    duration: u32,
}

/// One output's `f32` motion over a segment.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub enum F32Plan {
    /// Along a closed-form ease.
    Eased(Move<f32, LinkEase<f32>, 1>),
    /// A cubic Hermite piece, `p(u) = a + b·u + c·u² + d·u³` over
    /// `u = t/T`.
    Hermite {
        /// The coefficients `a`, `b`, `c`, `d`.
        coeffs: [f32; 4],
        /// `1/T`, per second.
        per_s: f32,
    },
}

/// The coefficients of the cubic from `p0` at `m0` to `p1` at `m1`
/// (velocities times the duration), over `u` in `[0, 1]`.
fn hermite<T>(p0: T, p1: T, m0: T, m1: T) -> [T; 4]
where
    T: Copy + core::ops::Add<Output = T> + core::ops::Sub<Output = T> + core::ops::Mul<Output = T>,
    T: From<i8>,
{
    let d = p1 - p0;
    let (two, three) = (T::from(2), T::from(3));
    [p0, m0, three * d - two * m0 - m1, m0 + m1 - two * d]
}

impl Engine for F32Engine {
    const NUMERIC: Numeric = Numeric::F32;
    type Plan = F32Plan;
    type Clock = F32Clock;
    type Time = f32;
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

    fn clock(duration: u32, tick_hz: u32) -> Result<F32Clock, FaultCode> {
        if duration == 0 || tick_hz == 0 {
            return Err(FaultCode::BadSegment);
        }
        Ok(F32Clock {
            hz: tick_hz as f32,
            duration,
        })
    }

    fn plan(t: &Target, c: &F32Clock) -> Result<F32Plan, FaultCode> {
        let bad = |_| FaultCode::BadSegment;
        let f = f32::from_bits;
        let seconds = c.duration as f32 / c.hz;
        let ease = match t.shape {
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
            Shape::SCurve { ramp, hold } => {
                LinkEase::SCurve(SCurveEase::new(f(ramp), f(hold)).map_err(bad)?)
            }
            Shape::Hermite { start, end } => {
                let (p0, p1, m0, m1) = (f(t.from), f(t.to), f(start), f(end));
                let coeffs = hermite(p0, p1, m0, m1);
                if !coeffs.iter().all(|x| x.is_finite()) {
                    return Err(FaultCode::BadSegment);
                }
                return Ok(F32Plan::Hermite {
                    coeffs,
                    per_s: 1.0 / seconds,
                });
            }
        };
        let (from, to) = ends(t, f);
        let mv = Move::new([from], [to], seconds, ease).map_err(bad)?;
        Ok(F32Plan::Eased(mv))
    }

    fn time(c: &F32Clock, elapsed: u32, frac: u16) -> f32 {
        let ticks = if elapsed >= c.duration {
            c.duration as f32
        } else {
            // (A zero fraction adds exactly nothing.)
            elapsed as f32 + f32::from(frac) / 65536.0
        };
        ticks / c.hz
    }

    fn position(p: &F32Plan, t: f32) -> u32 {
        match p {
            F32Plan::Eased(mv) => mv.eval(t)[0].pos.to_bits(),
            F32Plan::Hermite {
                coeffs: [a, b, c, d],
                per_s,
            } => {
                let u = (t * per_s).clamp(0.0, 1.0);
                (a + u * (b + u * (c + u * d))).to_bits()
            }
        }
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

/// A fixed-point segment's clock.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy)]
pub struct FixedClock {
    /// Q16 seconds per tick, and Q16 of the segment per tick.
    per_tick: crate::fixed::Scale,
    per_duration: crate::fixed::Scale,
    duration: u32,
    #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
    seconds: crate::fixed::I16F16,
}

/// A time in a fixed-point segment: seconds, and the fraction of the
/// segment (both Q16; the fraction from the ticks themselves, not the
/// seconds, which a tick at most rates is no whole number of).
#[cfg(feature = "fixed")]
#[derive(Debug, Clone, Copy)]
pub struct FixedTime {
    seconds: crate::fixed::I16F16,
    u: i32,
}

/// One output's fixed-point motion over a segment.
#[cfg(feature = "fixed")]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub enum FixedPlan {
    /// Along a closed-form ease.
    Eased(crate::fixed::FixedMove<1>),
    /// A cubic Hermite piece, `p(u) = a + b·u + c·u² + d·u³` (raw Q16)
    /// over the fraction `u` of the segment (Q16).
    Hermite {
        /// The coefficients `a`, `b`, `c`, `d`.
        coeffs: [i64; 4],
    },
}

#[cfg(feature = "fixed")]
impl Engine for FixedEngine {
    const NUMERIC: Numeric = Numeric::I16F16;
    type Plan = FixedPlan;
    type Clock = FixedClock;
    type Time = FixedTime;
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

    fn clock(duration: u32, tick_hz: u32) -> Result<FixedClock, FaultCode> {
        use crate::fixed::{I16F16, Scale};
        let per_tick =
            Scale::ratio(1 << 16, i64::from(tick_hz)).map_err(|_| FaultCode::BadSegment)?;
        // Seconds in Q16, below 2¹⁴ s for the rounding's range.
        if duration == 0 || u64::from(duration) >= u64::from(tick_hz) << 14 {
            return Err(FaultCode::BadSegment);
        }
        Ok(FixedClock {
            per_tick,
            per_duration: Scale::ratio(1 << 16, i64::from(duration))
                .map_err(|_| FaultCode::BadSegment)?,
            duration,
            seconds: I16F16::from_bits(per_tick.apply_round(duration as i32)),
        })
    }

    fn plan(t: &Target, c: &FixedClock) -> Result<FixedPlan, FaultCode> {
        use crate::fixed::{FixedEase, FixedMove, I16F16};
        let bad = |_| FaultCode::BadSegment;
        let q = |x: u32| I16F16::from_bits(x as i32);
        let ease = match t.shape {
            Shape::Dwell | Shape::Linear => FixedEase::Linear,
            Shape::Sine => FixedEase::Sine,
            Shape::Cubic => FixedEase::Cubic,
            Shape::PiecewiseSine { k1, k2 } => {
                FixedEase::piecewise_sine(q(k1), q(k2)).map_err(bad)?
            }
            Shape::ConstAccel { t1, t2 } => FixedEase::const_accel(q(t1), q(t2)).map_err(bad)?,
            Shape::SineAccel { t1, t2 } => FixedEase::sine_accel(q(t1), q(t2)).map_err(bad)?,
            Shape::SCurve { ramp, hold } => FixedEase::s_curve(q(ramp), q(hold)).map_err(bad)?,
            Shape::Hermite { start, end } => {
                let w = |x: u32| i64::from(x as i32);
                let coeffs = hermite(w(t.from), w(t.to), w(start), w(end));
                return Ok(FixedPlan::Hermite { coeffs });
            }
        };
        let (from, to) = ends(t, q);
        let mv = FixedMove::new([from], [to], c.seconds, ease).map_err(bad)?;
        Ok(FixedPlan::Eased(mv))
    }

    fn time(c: &FixedClock, elapsed: u32, frac: u16) -> FixedTime {
        let frac = if elapsed >= c.duration { 0 } else { frac };
        let elapsed = elapsed.min(c.duration) as i32;
        // Q16 of the whole ticks, plus of the fraction: the scale of a
        // tick applied to frac/65536 of one, rounded (0 for none).
        let of = |s: crate::fixed::Scale| {
            s.apply_round(elapsed) + ((s.apply_round(i32::from(frac)) + (1 << 15)) >> 16)
        };
        FixedTime {
            seconds: crate::fixed::I16F16::from_bits(of(c.per_tick)),
            u: of(c.per_duration).clamp(0, 1 << 16),
        }
    }

    fn position(p: &FixedPlan, t: FixedTime) -> u32 {
        match p {
            FixedPlan::Eased(mv) => mv.positions(t.seconds)[0].to_bits() as u32,
            FixedPlan::Hermite {
                coeffs: [a, b, c, d],
            } => {
                let u = i64::from(t.u);
                let acc = c + ((d * u) >> 16);
                let acc = b + ((acc * u) >> 16);
                let p = a + ((acc * u) >> 16);
                p.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32 as u32
            }
        }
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
