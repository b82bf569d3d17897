//! What a time-optimal trapezoid and a jerk-limited S-curve share: a move
//! is a list of phases back to back, each starting at `t0` and lasting
//! `dur`, and is evaluated by finding the phase `t` falls in.

use super::clamp_time;
use crate::{Float, Sample};

/// One phase of a move: where it starts, how long it lasts, and its
/// sample `tau` seconds in, with `ctx` (what every phase of the move
/// shares, e.g. its acceleration shape).
pub(crate) trait Phase<F: Float> {
    /// What every phase of the move shares.
    type Ctx: Copy;
    /// Its start, seconds from the move's.
    fn start(&self) -> F;
    /// Its length in seconds.
    fn length(&self) -> F;
    /// Its sample `tau` seconds after its start.
    fn sample(&self, tau: F, ctx: Self::Ctx) -> Sample<F>;
}

/// The sample at `t` of a move made of `phases` that lasts `duration` and
/// rests at `end` after it: `t` clamped to the move, the phase it falls
/// in (the last one for the final instant) evaluated at its own time.
pub(crate) fn eval<F: Float, P: Phase<F>>(
    phases: &[P],
    ctx: P::Ctx,
    duration: F,
    end: F,
    t: F,
) -> Sample<F> {
    let t = clamp_time(t, duration);
    if t >= duration {
        return Sample::at_rest(end);
    }
    match phases
        .iter()
        .find(|p| t < p.start() + p.length())
        .or(phases.last())
    {
        Some(p) => p.sample(t - p.start(), ctx),
        None => Sample::at_rest(end),
    }
}
