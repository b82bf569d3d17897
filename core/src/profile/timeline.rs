//! `Timeline`: moves and dwells one after another, each starting where
//! the last ended.

use super::*;

/// One entry of a [`Timeline`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub enum Step<F, E, const A: usize> {
    /// A move.
    Move(Move<F, E, A>),
    /// Holding still at a position for a time.
    Dwell {
        /// Where.
        at: [F; A],
        /// How long, in seconds.
        duration: F,
    },
}

impl<F: Float, E: Ease<F>, const A: usize> Step<F, E, A> {
    pub(crate) fn duration(&self) -> F {
        match self {
            Step::Move(m) => m.duration,
            Step::Dwell { duration, .. } => *duration,
        }
    }

    pub(crate) fn end(&self) -> [F; A] {
        match self {
            Step::Move(m) => m.end,
            Step::Dwell { at, .. } => *at,
        }
    }

    pub(crate) fn eval(&self, t: F) -> [Sample<F>; A] {
        match self {
            Step::Move(m) => m.eval(t),
            Step::Dwell { at, .. } => at.map(Sample::at_rest),
        }
    }
}

/// Moves and dwells of `A` axes in sequence, at most `N` of them, evaluated
/// at any time by binary search over the step start times.
///
/// Each move starts where the previous step ended, so position is
/// continuous everywhere. Before the first step (or in an empty timeline)
/// the axes rest at the start position.
///
/// ```
/// use servoease::{AnyEase, Profile, Timeline};
/// let mut tl = Timeline::<f64, AnyEase<f64>, 2, 8>::new([0.0, 0.0])?;
/// tl.push_move([90.0, 10.0], 1.5, AnyEase::Sine)?;
/// tl.push_dwell(0.5)?;
/// tl.push_move([0.0, 0.0], 1.0, AnyEase::Cubic)?;
/// assert_eq!(tl.duration(), 3.0);
/// assert_eq!(tl.eval(1.75)[0].pos, 90.0);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline<F, E, const A: usize, const N: usize> {
    pub(crate) start: [F; A],
    pub(crate) steps: Vec<(F, Step<F, E, A>), N>,
    pub(crate) duration: F,
}

impl<F: Float, E: Ease<F>, const A: usize, const N: usize> Timeline<F, E, A, N> {
    /// An empty timeline with the axes at `start`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn new(start: [F; A]) -> Result<Self, Error> {
        for &p in &start {
            finite(p)?;
        }
        Ok(Timeline {
            start,
            steps: Vec::new(),
            duration: F::ZERO,
        })
    }

    /// Where the last step ends (the start if there is none).
    pub fn end(&self) -> [F; A] {
        self.steps.last().map_or(self.start, |(_, s)| s.end())
    }

    /// The steps with their start times.
    pub fn steps(&self) -> impl Iterator<Item = (F, &Step<F, E, A>)> {
        self.steps.iter().map(|(t, s)| (*t, s))
    }

    /// Appends a move from the current end to `to`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveDuration`],
    /// [`Error::TooManyKeys`] when `N` steps are already there.
    pub fn push_move(&mut self, to: [F; A], duration: F, ease: E) -> Result<(), Error> {
        let mv = Move::new(self.end(), to, duration, ease)?;
        self.push(Step::Move(mv))
    }

    /// Appends a pre-built move; it must start where the timeline ends.
    ///
    /// # Errors
    /// [`Error::NotContiguous`] if `mv` starts elsewhere, [`Error::TooManyKeys`].
    pub fn push_planned(&mut self, mv: Move<F, E, A>) -> Result<(), Error> {
        if mv.start != self.end() {
            return Err(Error::NotContiguous);
        }
        self.push(Step::Move(mv))
    }

    /// Appends a dwell of `duration` seconds at the current end.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::NonPositiveDuration`],
    /// [`Error::TooManyKeys`].
    pub fn push_dwell(&mut self, duration: F) -> Result<(), Error> {
        let duration = positive_duration(duration)?;
        self.push(Step::Dwell {
            at: self.end(),
            duration,
        })
    }

    pub(crate) fn push(&mut self, seg: Step<F, E, A>) -> Result<(), Error> {
        let d = seg.duration();
        let end = self.duration + d;
        if !end.is_finite() {
            return Err(Error::NotFinite);
        }
        self.steps
            .push((self.duration, seg))
            .map_err(|_| Error::TooManyKeys)?;
        self.duration = end;
        Ok(())
    }
}

impl<F: Float, E: Ease<F>, const A: usize, const N: usize> Profile<F> for Timeline<F, E, A, N> {
    type Output = [Sample<F>; A];

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> [Sample<F>; A] {
        let t = clamp_time(t, self.duration);
        if t >= self.duration {
            // The exact end: `duration - t0` can round below the last
            // step's own duration.
            if let Some((_, seg)) = self.steps.last() {
                return seg.eval(seg.duration());
            }
        }
        // The last step that starts at or before t.
        let i = self.steps.partition_point(|(t0, _)| *t0 <= t);
        match i.checked_sub(1).and_then(|i| self.steps.get(i)) {
            Some((t0, seg)) => seg.eval(t - *t0),
            None => self.start.map(Sample::at_rest),
        }
    }
}
