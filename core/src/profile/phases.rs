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

/// A move made of phases back to back: its phases, what they share, how
/// long it lasts and where it rests after.
pub(crate) trait Phased<F: Float> {
    /// One of its phases.
    type Piece: Phase<F>;
    /// Its phases, in order.
    fn pieces(&self) -> &[Self::Piece];
    /// What every phase shares.
    fn ctx(&self) -> <Self::Piece as Phase<F>>::Ctx;
    /// Its length in seconds.
    fn total(&self) -> F;
    /// Where it rests after its end.
    fn rest(&self) -> F;
}

/// The sample of `m` at `t`: `t` clamped to the move, the phase it falls
/// in (the last one for the final instant) evaluated at its own time, at
/// rest at its end after it. Each field of `m` is read where it is used.
#[inline]
pub(crate) fn eval<F: Float, M: Phased<F>>(m: &M, t: F) -> Sample<F> {
    let t = clamp_time(t, m.total());
    if t >= m.total() {
        return Sample::at_rest(m.rest());
    }
    let phases = m.pieces();
    match phases
        .iter()
        .find(|p| t < p.start() + p.length())
        .or(phases.last())
    {
        Some(p) => p.sample(t - p.start(), m.ctx()),
        None => Sample::at_rest(m.rest()),
    }
}
