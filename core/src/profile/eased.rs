//! `Move`: every axis from its start to its end over a duration, along one
//! normalized ease.

use super::*;

/// Scales a normalized ease sample to a move of `distance` over `duration`.
#[inline]
pub(crate) fn scale<F: Float>(start: F, distance: F, duration: F, s: Sample<F>) -> Sample<F> {
    Sample::new(
        start + distance * s.pos,
        distance * s.vel / duration,
        distance * s.acc / (duration * duration),
    )
}

/// A move of `A` axes from `start` to `end` over `duration`, every axis
/// following the same ease, so that all arrive together on a straight line in
/// joint space.
///
/// `pos = p0 + (p1 − p0)·S(t/T)`, `vel = (p1 − p0)·S'(t/T)/T`,
/// `acc = (p1 − p0)·S''(t/T)/T²`.
///
/// # Units
/// Positions in the axis's units, `t` and `duration` in seconds, velocity in
/// units/s and acceleration in units/s².
///
/// ```
/// use servoease::{Move, Profile, Sine};
/// let mv = Move::new([0.0_f32, 10.0], [90.0, -10.0], 2.0, Sine)?;
/// let [pan, tilt] = mv.eval(1.0);
/// assert!((pan.pos - 45.0).abs() < 1e-4 && tilt.pos.abs() < 1e-4);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq)]
pub struct Move<F, E, const A: usize> {
    pub(crate) start: [F; A],
    pub(crate) end: [F; A],
    pub(crate) duration: F,
    pub(crate) ease: E,
}

impl<F: Float, E: Ease<F>, const A: usize> Move<F, E, A> {
    /// A move from `start` to `end` over `duration` seconds along `ease`.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a non-finite position,
    /// [`Error::NonPositiveDuration`].
    pub fn new(start: [F; A], end: [F; A], duration: F, ease: E) -> Result<Self, Error> {
        for &p in start.iter().chain(end.iter()) {
            finite(p)?;
        }
        Ok(Move {
            start,
            end,
            duration: positive_duration(duration)?,
            ease,
        })
    }

    /// Where the move starts.
    pub fn start(&self) -> [F; A] {
        self.start
    }

    /// Where the move ends.
    pub fn end(&self) -> [F; A] {
        self.end
    }

    /// The ease every axis follows.
    pub fn ease(&self) -> &E {
        &self.ease
    }

    /// The same move along `f(ease)`: e.g. a [`SyncMove`] as a move of
    /// [`AnyEase`], for a [`Timeline`] of mixed moves
    /// (`sync.map_ease(AnyEase::from)`).
    pub fn map_ease<E2>(self, f: impl FnOnce(E) -> E2) -> Move<F, E2, A> {
        Move {
            start: self.start,
            end: self.end,
            duration: self.duration,
            ease: f(self.ease),
        }
    }
}

impl<F: Float, E: Ease<F>, const A: usize> Profile<F> for Move<F, E, A> {
    type Output = [Sample<F>; A];

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> [Sample<F>; A] {
        let t = clamp_time(t, self.duration);
        let s = self.ease.eval(t / self.duration);
        let mut out = [Sample::default(); A];
        for ((o, &p0), &p1) in out.iter_mut().zip(&self.start).zip(&self.end) {
            *o = scale(p0, p1 - p0, self.duration, s);
            if s.pos == F::ONE {
                // Exactly the target, not p0 + (p1 - p0), which can round.
                o.pos = p1;
            }
        }
        out
    }
}
