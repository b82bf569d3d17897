//! Moves and dwells in sequence, in fixed point.

use heapless::Vec;

use super::{FixedAnyEase, FixedEase, FixedMove, FixedShape, I16F16, to_fixed};
use crate::profile::{AnyEase, Step, Timeline};
use crate::{Error, Float, Sample};

/// One entry of a [`FixedTimeline`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixedStep<const A: usize, E = FixedEase> {
    /// A move.
    Move(FixedMove<A, E>),
    /// Holding still at a position for a time.
    Dwell {
        /// Where.
        #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
        at: [I16F16; A],
        /// How long, in seconds.
        #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
        duration: I16F16,
    },
}

impl<const A: usize, E: FixedShape> FixedStep<A, E> {
    /// Seconds.
    pub fn duration(&self) -> I16F16 {
        match self {
            FixedStep::Move(m) => m.duration(),
            FixedStep::Dwell { duration, .. } => *duration,
        }
    }

    /// Where it ends.
    pub fn end(&self) -> [I16F16; A] {
        match self {
            FixedStep::Move(m) => m.end(),
            FixedStep::Dwell { at, .. } => *at,
        }
    }

    /// Each axis `t` seconds into the step (clamped to it).
    pub fn eval(&self, t: I16F16) -> [Sample<I16F16>; A] {
        match self {
            FixedStep::Move(m) => m.eval(t),
            FixedStep::Dwell { at, .. } => at.map(|p| Sample {
                pos: p,
                ..Sample::default()
            }),
        }
    }
}

/// Moves and dwells of `A` axes in sequence, at most `N` of them, along
/// eases `E` ([`FixedEase`] unless said), in fixed point (as [`Timeline`]): each starts where the one before ended, and
/// the start times are sums of the steps' `I16F16` durations, exact,
/// so a long timeline does not drift. A timeline is at most 32767 s long.
///
/// ```
/// use servoease::fixed::{FixedEase, FixedTimeline, I16F16};
/// let q = I16F16::from_num::<f32>;
/// let mut tl = FixedTimeline::<2, 8>::new([q(0.0), q(0.0)]);
/// tl.push_move([q(90.0), q(10.0)], q(1.5), FixedEase::Sine)?;
/// tl.push_dwell(q(0.5))?;
/// tl.push_move([q(0.0), q(0.0)], q(1.0), FixedEase::Cubic)?;
/// assert_eq!(tl.duration(), q(3.0));
/// assert_eq!(tl.eval(q(1.75))[0].pos, q(90.0));
/// assert_eq!(tl.eval(q(9.0))[1].pos, q(0.0));
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FixedTimeline<const A: usize, const N: usize, E = FixedEase> {
    #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
    start: [I16F16; A],
    /// Raw Q16 start times with their steps.
    steps: Vec<(i32, FixedStep<A, E>), N>,
    duration: i32,
}

impl<const A: usize, const N: usize, const K: usize> FixedTimeline<A, N, FixedAnyEase<K>> {
    /// The fixed-point form of a float timeline: every move's endpoints,
    /// duration and ease rounded as [`FixedMove::from_move`] and
    /// [`FixedAnyEase::from_float`] round them, every dwell's duration to
    /// `I16F16`.
    ///
    /// # Errors
    /// As those conversions; [`Error::OutOfRange`] if the whole timeline
    /// is 32768 s or longer.
    pub fn from_float<F: Float, const M: usize>(
        tl: &Timeline<F, AnyEase<F, M>, A, N>,
    ) -> Result<Self, Error> {
        let mut start = [I16F16::ZERO; A];
        for (s, &x) in start.iter_mut().zip(&tl.start) {
            *s = to_fixed(x)?;
        }
        let mut out = FixedTimeline::new(start);
        for (_, seg) in &tl.steps {
            match seg {
                Step::Move(mv) => {
                    let ease = FixedAnyEase::from_float(&mv.ease)?;
                    out.push_planned(FixedMove::from_move(mv, ease)?)?;
                }
                Step::Dwell { duration, .. } => out.push_dwell(to_fixed(*duration)?)?,
            }
        }
        Ok(out)
    }
}

impl<const A: usize, const N: usize, E: FixedShape> FixedTimeline<A, N, E> {
    /// An empty timeline with the axes at `start`.
    pub fn new(start: [I16F16; A]) -> Self {
        FixedTimeline {
            start,
            steps: Vec::new(),
            duration: 0,
        }
    }

    /// Seconds, from the start of the first step to the end of the
    /// last.
    pub fn duration(&self) -> I16F16 {
        I16F16::from_bits(self.duration)
    }

    /// Where the last step ends (the start if there is none).
    pub fn end(&self) -> [I16F16; A] {
        self.steps.last().map_or(self.start, |(_, s)| s.end())
    }

    /// The steps with their start times.
    pub fn steps(&self) -> impl Iterator<Item = (I16F16, &FixedStep<A, E>)> {
        self.steps.iter().map(|(t, s)| (I16F16::from_bits(*t), s))
    }

    /// Appends a move from the current end to `to`.
    ///
    /// # Errors
    /// As [`FixedMove::new`]; [`Error::OutOfRange`] past 32767 s;
    /// [`Error::TooManyKeys`] when `N` steps are already there.
    pub fn push_move(&mut self, to: [I16F16; A], duration: I16F16, ease: E) -> Result<(), Error> {
        let mv = FixedMove::new(self.end(), to, duration, ease)?;
        self.push(FixedStep::Move(mv))
    }

    /// Appends a pre-built move; it must start where the timeline ends.
    ///
    /// # Errors
    /// [`Error::NotContiguous`] if `mv` starts elsewhere;
    /// [`Error::OutOfRange`], [`Error::TooManyKeys`].
    pub fn push_planned(&mut self, mv: FixedMove<A, E>) -> Result<(), Error> {
        if mv.start() != self.end() {
            return Err(Error::NotContiguous);
        }
        self.push(FixedStep::Move(mv))
    }

    /// Appends a dwell of `duration` seconds at the current end.
    ///
    /// # Errors
    /// [`Error::NonPositiveDuration`], [`Error::OutOfRange`],
    /// [`Error::TooManyKeys`].
    pub fn push_dwell(&mut self, duration: I16F16) -> Result<(), Error> {
        if duration <= I16F16::ZERO {
            return Err(Error::NonPositiveDuration);
        }
        self.push(FixedStep::Dwell {
            at: self.end(),
            duration,
        })
    }

    fn push(&mut self, seg: FixedStep<A, E>) -> Result<(), Error> {
        let end = self
            .duration
            .checked_add(seg.duration().to_bits())
            .ok_or(Error::OutOfRange)?;
        self.steps
            .push((self.duration, seg))
            .map_err(|_| Error::TooManyKeys)?;
        self.duration = end;
        Ok(())
    }

    /// Each axis at `t` seconds (clamped to the timeline): at rest at the
    /// start before the first step, exactly at the end after the last.
    pub fn eval(&self, t: I16F16) -> [Sample<I16F16>; A] {
        let t = t.to_bits().clamp(0, self.duration);
        // The last step that starts at or before t; at the very end,
        // the last one (a zero-length tail cannot exist).
        let i = self.steps.partition_point(|(t0, _)| *t0 <= t);
        match i.checked_sub(1).and_then(|i| self.steps.get(i)) {
            Some((t0, seg)) => seg.eval(I16F16::from_bits(t - t0)),
            None => self.start.map(|p| Sample {
                pos: p,
                ..Sample::default()
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Profile;

    fn q(x: f64) -> I16F16 {
        I16F16::from_num(x)
    }

    #[test]
    fn a_float_timeline_in_fixed_point_follows_the_f64_one() {
        let mut tl = Timeline::<f64, AnyEase<f64>, 2, 8>::new([0.0, 5.0]).unwrap();
        tl.push_move([90.0, 10.0], 1.5, AnyEase::Sine).unwrap();
        tl.push_dwell(0.5).unwrap();
        tl.push_move([-30.0, 0.0], 1.25, AnyEase::Cubic).unwrap();
        tl.push_move([0.0, 20.0], 2.0, AnyEase::Linear).unwrap();
        let keyed = crate::Keyed::new(&[[0.0, 0.0], [0.25, 0.5], [0.75, 0.5], [1.0, 1.0]]).unwrap();
        tl.push_move([40.0, -20.0], 1.0, AnyEase::Keyed(keyed))
            .unwrap();
        let vel = crate::VelocityCurve::new(&[[0.0, 0.0], [0.5, 1.0], [1.0, 0.0]]).unwrap();
        tl.push_move([0.0, 0.0], 1.0, AnyEase::Velocity(vel))
            .unwrap();
        let fx = FixedTimeline::<2, 8, FixedAnyEase>::from_float(&tl).unwrap();
        assert_eq!(fx.duration(), q(7.25));
        assert_eq!(fx.steps().count(), 6);
        for k in -10..=800 {
            let t = q(f64::from(k) * 0.01);
            let (got, want) = (fx.eval(t), tl.eval(t.to_num()));
            for a in 0..2 {
                let e = (got[a].pos.to_num::<f64>() - want[a].pos).abs();
                // 10⁻⁴ of the largest travel (120).
                assert!(e <= 0.012, "{t} axis {a}: {e}");
                let ev = (got[a].vel.to_num::<f64>() - want[a].vel).abs();
                assert!(ev <= 0.1, "{t} axis {a}: velocity {ev}");
            }
        }
        // Exact at the joins and the end.
        assert_eq!(fx.eval(q(1.5)).map(|s| s.pos), [q(90.0), q(10.0)]);
        assert_eq!(fx.eval(q(2.0)).map(|s| s.pos), [q(90.0), q(10.0)]);
        assert_eq!(fx.eval(q(3.25)).map(|s| s.pos), [q(-30.0), q(0.0)]);
        assert_eq!(fx.eval(q(5.25)).map(|s| s.pos), [q(0.0), q(20.0)]);
        assert_eq!(fx.eval(q(6.25)).map(|s| s.pos), [q(40.0), q(-20.0)]);
        assert_eq!(fx.eval(q(100.0)).map(|s| s.pos), [q(0.0), q(0.0)]);
        assert_eq!(fx.eval(q(-1.0)).map(|s| s.pos), [q(0.0), q(5.0)]);
        assert_eq!(fx.end(), [q(0.0), q(0.0)]);
    }

    #[test]
    fn a_timeline_refuses_what_it_cannot_hold() {
        let mut tl = FixedTimeline::<1, 2>::new([q(0.0)]);
        assert_eq!(tl.eval(q(1.0))[0].pos, q(0.0));
        assert_eq!(tl.push_dwell(q(0.0)), Err(Error::NonPositiveDuration));
        tl.push_dwell(q(20000.0)).unwrap();
        assert_eq!(tl.push_dwell(q(20000.0)), Err(Error::OutOfRange));
        tl.push_move([q(1.0)], q(1.0), FixedEase::Sine).unwrap();
        assert_eq!(tl.push_dwell(q(1.0)), Err(Error::TooManyKeys));
        let elsewhere = FixedMove::new([q(5.0)], [q(6.0)], q(1.0), FixedEase::Sine).unwrap();
        let mut tl = FixedTimeline::<1, 2>::new([q(0.0)]);
        assert_eq!(tl.push_planned(elsewhere), Err(Error::NotContiguous));
        let mut keyed = Timeline::<f64, AnyEase<f64, 4>, 1, 2>::new([0.0]).unwrap();
        let k = crate::Keyed::new(&[[0.0, 0.0], [0.5, 0.7], [1.0, 1.0]]).unwrap();
        keyed.push_move([1.0], 1.0, AnyEase::Keyed(k)).unwrap();
        // Three keys do not fit a capacity of two.
        assert_eq!(
            FixedTimeline::<1, 2, FixedAnyEase<2>>::from_float(&keyed),
            Err(Error::TooManyKeys)
        );
    }
}
