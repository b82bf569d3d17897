//! Plans as the link carries them: a number as a word in the MCU's type
//! ([`Numeric::word`], [`Numeric::value`]), an ease as a [`Shape`]
//! ([`LinkShape`]), a move as a [`Segment`] ([`Segment::of_move`],
//! [`Segment::of_time_sync`]).

use super::message::{MAX_OUTPUTS, Numeric, Segment, Shape, Target, Word};
use crate::ease::{ConstAccel, Cubic, Linear, PiecewiseSine, Sine, SineAccel};
use crate::profile::{
    AccelShape, AnyEase, Move, Profile, ProfileEase, SCurveEase, SyncEase, TimeSync,
};
use crate::{Error, Float};

impl Numeric {
    /// `x` as a word of this type: `f32` bits, or `I16F16` bits (rounded
    /// to nearest).
    ///
    /// ```
    /// use servoease::proto::link::Numeric;
    /// assert_eq!(Numeric::F32.word(1.5f64)?.bits(), 1.5f32.to_bits());
    /// assert_eq!(Numeric::I16F16.word(1.5f64)?.bits(), 3 << 15);
    /// assert_eq!(Numeric::I16F16.value(Numeric::I16F16.word(-0.25f64)?), -0.25);
    /// assert!(Numeric::I16F16.word(40_000.0f64).is_err());
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NotFinite`]; [`Error::OutOfRange`] outside `I16F16` (±32768).
    pub fn word<F: Float>(self, x: F) -> Result<Word, Error> {
        let x = crate::error::finite(x)?;
        match self {
            Numeric::F32 => Ok(Word::of_f32(x.to_f64() as f32)),
            Numeric::I16F16 => {
                let r = libm::round(x.to_f64() * 65536.0);
                if r >= f64::from(i32::MIN) && r <= f64::from(i32::MAX) {
                    Ok(Word::from_bits(r as i32 as u32))
                } else {
                    Err(Error::OutOfRange)
                }
            }
        }
    }

    /// The number a word of this type stands for ([`Numeric::word`]'s
    /// inverse).
    pub fn value(self, w: Word) -> f64 {
        match self {
            Numeric::F32 => f64::from(w.to_f32()),
            Numeric::I16F16 => f64::from(w.raw()) / 65536.0,
        }
    }
}

/// An ease the link carries as a [`Shape`].
pub trait LinkShape {
    /// Its shape, parameters in `numeric`'s words.
    ///
    /// # Errors
    /// [`Error::NoFixedForm`] for an ease the link has no shape for (keyed
    /// eases and velocity curves: cut them into [`Shape::Hermite`]
    /// pieces); as [`Numeric::word`].
    fn link_shape(&self, numeric: Numeric) -> Result<Shape, Error>;
}

impl LinkShape for Linear {
    fn link_shape(&self, _: Numeric) -> Result<Shape, Error> {
        Ok(Shape::Linear)
    }
}

impl LinkShape for Sine {
    fn link_shape(&self, _: Numeric) -> Result<Shape, Error> {
        Ok(Shape::Sine)
    }
}

impl LinkShape for Cubic {
    fn link_shape(&self, _: Numeric) -> Result<Shape, Error> {
        Ok(Shape::Cubic)
    }
}

impl<F: Float> LinkShape for PiecewiseSine<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        Ok(Shape::PiecewiseSine {
            k1: n.word(self.k1())?,
            k2: n.word(self.k2())?,
        })
    }
}

impl<F: Float> LinkShape for ConstAccel<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        Ok(Shape::ConstAccel {
            t1: n.word(self.t1())?,
            t2: n.word(self.t2())?,
        })
    }
}

impl<F: Float> LinkShape for SineAccel<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        Ok(Shape::SineAccel {
            t1: n.word(self.t1())?,
            t2: n.word(self.t2())?,
        })
    }
}

impl<F: Float> LinkShape for SCurveEase<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        Ok(Shape::SCurve {
            ramp: n.word(self.ramp())?,
            hold: n.word(self.hold())?,
        })
    }
}

impl<F: Float> LinkShape for ProfileEase<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        let (shape, t1, t2) = self.switches();
        let (t1, t2) = (n.word(t1)?, n.word(t2)?);
        Ok(match shape {
            AccelShape::Constant => Shape::ConstAccel { t1, t2 },
            AccelShape::Sine => Shape::SineAccel { t1, t2 },
        })
    }
}

impl<F: Float> LinkShape for SyncEase<F> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        match self {
            SyncEase::ConstAccel(e) => e.link_shape(n),
            SyncEase::SineAccel(e) => e.link_shape(n),
            SyncEase::SCurve(e) => e.link_shape(n),
        }
    }
}

impl<F: Float, const N: usize> LinkShape for AnyEase<F, N> {
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        match self {
            AnyEase::Linear => Ok(Shape::Linear),
            AnyEase::Sine => Ok(Shape::Sine),
            AnyEase::Cubic => Ok(Shape::Cubic),
            AnyEase::PiecewiseSine(e) => e.link_shape(n),
            AnyEase::ConstAccel(e) => e.link_shape(n),
            AnyEase::Profile(e) => e.link_shape(n),
            AnyEase::Keyed(_) | AnyEase::Velocity(_) => Err(Error::NoFixedForm),
        }
    }
}

#[cfg(feature = "fixed")]
impl LinkShape for crate::fixed::FixedEase {
    /// Its own parameters, exactly (`I16F16` words alone).
    fn link_shape(&self, n: Numeric) -> Result<Shape, Error> {
        use crate::fixed::FixedEase;
        if n != Numeric::I16F16 {
            return Err(Error::NoFixedForm);
        }
        let w = Word::of_fixed;
        let (a, b) = self
            .split()
            .map_or((Word::ZERO, Word::ZERO), |(a, b)| (w(a), w(b)));
        Ok(match self {
            FixedEase::Linear => Shape::Linear,
            FixedEase::Sine => Shape::Sine,
            FixedEase::Cubic => Shape::Cubic,
            FixedEase::PiecewiseSine(_) => Shape::PiecewiseSine { k1: a, k2: b },
            FixedEase::ConstAccel(_) => Shape::ConstAccel { t1: a, t2: b },
            FixedEase::SineAccel(_) => Shape::SineAccel { t1: a, t2: b },
            FixedEase::SCurve(_) => Shape::SCurve { ramp: a, hold: b },
        })
    }
}

/// Ticks of `seconds` at `tick_hz`, to nearest, at least 1.
fn ticks<F: Float>(seconds: F, tick_hz: u32) -> Result<u32, Error> {
    let t = libm::round(crate::error::finite(seconds)?.to_f64() * f64::from(tick_hz));
    if t >= 1.0 && t <= f64::from(u32::MAX) {
        Ok(t as u32)
    } else {
        Err(Error::OutOfRange)
    }
}

impl Segment {
    /// Move `mv` as a segment from MCU tick `start`, axis `k` on output
    /// `outputs[k]`, every one along its ease, in `numeric`'s words at
    /// `tick_hz` (its duration rounded to whole ticks).
    ///
    /// ```
    /// use servoease::proto::link::{Numeric, Segment, Shape};
    /// use servoease::{Move, Sine};
    /// let mv = Move::new([0.0f32, 10.0], [90.0, -45.0], 1.5, Sine)?;
    /// let s = Segment::of_move(1, 100, 1000, &mv, [0, 3], Numeric::F32)?;
    /// assert_eq!((s.start, s.duration), (100, 1500));
    /// assert_eq!(s.targets[1].output, 3);
    /// assert_eq!(s.targets[1].to.to_f32(), -45.0);
    /// assert!(s.targets.iter().all(|t| t.shape == Shape::Sine));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`LinkShape::link_shape`] and [`Numeric::word`];
    /// [`Error::OutOfRange`] for a duration under half a tick, or more
    /// than [`MAX_OUTPUTS`] axes.
    pub fn of_move<F: Float, E: LinkShape + crate::Ease<F>, const A: usize>(
        id: u16,
        start: u32,
        tick_hz: u32,
        mv: &Move<F, E, A>,
        outputs: [u8; A],
        numeric: Numeric,
    ) -> Result<Segment, Error> {
        let shape = mv.ease().link_shape(numeric)?;
        let ends = mv.start().into_iter().zip(mv.end());
        Self::of_ends(
            id,
            start,
            ticks(mv.duration(), tick_hz)?,
            ends,
            outputs,
            numeric,
            |_| Ok(shape),
        )
    }

    /// A time-synchronized move as a segment, each axis along its own
    /// shape (an axis that does not move as a dwell); as
    /// [`Segment::of_move`].
    ///
    /// ```
    /// use servoease::proto::link::{Numeric, Segment, Shape};
    /// use servoease::{AccelShape, Limits, Profile, TimeSync};
    /// let fast = Limits::new(400.0f32, 4000.0)?;
    /// let slow = Limits::new(60.0, 120.0)?;
    /// let ts = TimeSync::new([0.0; 3], [90.0, 30.0, 0.0], [fast, slow, slow], AccelShape::Sine)?;
    /// let s = Segment::of_time_sync(7, 0, 500, &ts, [0, 1, 2], Numeric::I16F16)?;
    /// assert!(matches!(s.targets[0].shape, Shape::SineAccel { .. }));
    /// assert_ne!(s.targets[0].shape, s.targets[1].shape);
    /// assert_eq!(s.targets[2].shape, Shape::Dwell);
    /// assert_eq!(s.duration, (ts.duration() * 500.0).round() as u32);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`Segment::of_move`].
    pub fn of_time_sync<F: Float, const A: usize>(
        id: u16,
        start: u32,
        tick_hz: u32,
        ts: &TimeSync<F, A>,
        outputs: [u8; A],
        numeric: Numeric,
    ) -> Result<Segment, Error> {
        let (from, to) = (ts.start(), ts.end());
        let ends = from.into_iter().zip(to);
        let eases = ts.eases();
        Self::of_ends(
            id,
            start,
            ticks(ts.duration(), tick_hz)?,
            ends,
            outputs,
            numeric,
            |k| match (eases.get(k), from.get(k) == to.get(k)) {
                (_, true) => Ok(Shape::Dwell),
                (Some(e), false) => e.link_shape(numeric),
                (None, false) => Err(Error::OutOfRange),
            },
        )
    }

    fn of_ends<F: Float, const A: usize>(
        id: u16,
        start: u32,
        duration: u32,
        ends: impl Iterator<Item = (F, F)>,
        outputs: [u8; A],
        numeric: Numeric,
        shape: impl Fn(usize) -> Result<Shape, Error>,
    ) -> Result<Segment, Error> {
        if A > MAX_OUTPUTS {
            return Err(Error::OutOfRange);
        }
        let mut targets = heapless::Vec::new();
        for (k, ((p0, p1), output)) in ends.zip(outputs).enumerate() {
            let t = Target {
                output,
                shape: shape(k)?,
                from: numeric.word(p0)?,
                to: numeric.word(p1)?,
            };
            targets.push(t).map_err(|_| Error::OutOfRange)?;
        }
        Ok(Segment {
            id,
            start,
            duration,
            targets,
            more: false,
            continued: false,
        })
    }
}
