//! Moves in physical units: eased moves, time-optimal moves under velocity
//! and acceleration limits, synchronized multi-axis moves, timelines of moves
//! and dwells, and a fixed-rate sampler.
//!
//! ```
//! use servoease::{Limits, Profile, TimeOptimal};
//!
//! // 90° at up to 180°/s and 360°/s²: a trapezoid, d/vmax + vmax/amax long.
//! let lim = Limits::new(180.0_f64, 360.0)?;
//! let mv = TimeOptimal::trapezoid(0.0, 90.0, lim)?;
//! assert!((mv.duration() - (90.0 / 180.0 + 180.0 / 360.0)).abs() < 1e-12);
//! assert_eq!(mv.eval(mv.duration()).pos, 90.0);
//! // Sample at 50 Hz: t = 0, 0.02, …, and the exact end.
//! let last = mv.samples(50.0)?.last().unwrap();
//! assert_eq!(last.0, mv.duration());
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::ease::{
    ConstAccel, Cubic, Ease, Keyed, Linear, PiecewiseSine, Sample, Sine, SineAccel, VelocityCurve,
};
use crate::error::{Error, finite, positive_duration, positive_limit};
use heapless::Vec;

mod eased;
mod optimal;
mod phases;
pub(crate) mod scurve;
mod sync;
mod timeline;
pub use eased::*;
pub use optimal::*;
pub use scurve::*;
pub use sync::*;
pub use timeline::*;

/// Something that moves over a finite time: a pure function of time.
///
/// `t` outside `[0, duration]` is clamped (NaN is taken as 0), so before the
/// start the output is the start sample and after the end the end sample.
pub trait Profile<F: Float> {
    /// What one evaluation gives: a [`Sample`] per axis.
    type Output;

    /// Total duration in seconds (zero for a move that goes nowhere).
    fn duration(&self) -> F;

    /// The output at time `t` (clamped to `[0, duration]`).
    fn eval(&self, t: F) -> Self::Output;

    /// The output at `t = 0, 1/rate, 2/rate, …` and always at exactly
    /// `t = duration` last, as `(t, output)`.
    ///
    /// A tick that would land within a millionth of a period of the end is
    /// replaced by the end itself, so rounding never yields two samples a
    /// hair apart.
    ///
    /// # Errors
    /// [`Error::NonPositiveLimit`] / [`Error::NotFinite`] for a bad rate,
    /// [`Error::TooManySamples`] if more than `u32::MAX` ticks.
    fn samples(&self, rate_hz: F) -> Result<Samples<'_, F, Self>, Error>
    where
        Self: Sized,
    {
        Samples::new(self, rate_hz)
    }
}

impl<F: Float, P: Profile<F> + ?Sized> Profile<F> for &P {
    type Output = P::Output;
    fn duration(&self) -> F {
        (**self).duration()
    }
    fn eval(&self, t: F) -> P::Output {
        (**self).eval(t)
    }
}

#[inline]
fn clamp_time<F: Float>(t: F, duration: F) -> F {
    t.clamp(F::ZERO, duration)
}

/// Iterator of `(t, output)` at a fixed rate; see [`Profile::samples`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct Samples<'a, F, P> {
    profile: &'a P,
    rate: F,
    duration: F,
    k: u32,
    done: bool,
}

impl<'a, F: Float, P: Profile<F>> Samples<'a, F, P> {
    fn new(profile: &'a P, rate: F) -> Result<Self, Error> {
        let rate = positive_limit(rate)?;
        let duration = profile.duration();
        let ticks = finite(duration * rate)?;
        if ticks.to_f64() >= f64::from(u32::MAX) - 1.0 {
            return Err(Error::TooManySamples);
        }
        Ok(Samples {
            profile,
            rate,
            duration,
            k: 0,
            done: false,
        })
    }

    /// How many samples remain, including the final one: the first tick
    /// `k` that [`Samples::is_last`] accepts, found from an estimate and
    /// corrected by the same test `next` applies.
    fn remaining(&self) -> usize {
        if self.done {
            return 0;
        }
        let eps = F::from_f64(1e-6) / self.rate;
        let guess = ((self.duration - eps) * self.rate).to_f64().ceil().max(0.0);
        let mut k = if guess >= f64::from(u32::MAX) {
            u32::MAX - 1
        } else {
            (guess as u32).max(self.k)
        };
        while k > self.k && self.is_last(k - 1) {
            k -= 1;
        }
        while !self.is_last(k) && k < u32::MAX - 1 {
            k += 1;
        }
        (k - self.k) as usize + 1
    }

    fn time(&self, k: u32) -> F {
        F::from_u32(k) / self.rate
    }

    fn is_last(&self, k: u32) -> bool {
        let eps = F::from_f64(1e-6) / self.rate;
        self.time(k) >= self.duration - eps
    }
}

impl<F: Float, P: Profile<F>> Iterator for Samples<'_, F, P> {
    type Item = (F, P::Output);

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let t = if self.is_last(self.k) {
            self.done = true;
            self.duration
        } else {
            let t = self.time(self.k);
            self.k += 1;
            t
        };
        Some((t, self.profile.eval(t)))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.remaining();
        (n, Some(n))
    }
}

impl<F: Float, P: Profile<F>> ExactSizeIterator for Samples<'_, F, P> {}
impl<F: Float, P: Profile<F>> core::iter::FusedIterator for Samples<'_, F, P> {}

#[cfg(test)]
mod tests;
