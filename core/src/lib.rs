#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    test,
    allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

#[cfg(test)]
extern crate std;

mod ease;
mod error;
mod float;
mod profile;

#[cfg(test)]
mod testing;

pub use ease::{
    AnyEase, ConstAccel, Cubic, Ease, Keyed, Linear, PiecewiseSine, Sample, Sine, VelocityCurve,
};
pub use error::Error;
pub use float::Float;
pub use profile::{
    AccelShape, Limits, Move, Profile, ProfileEase, Samples, Segment, SyncMove, TimeOptimal,
    Timeline,
};

/// The workspace README's examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
struct WorkspaceReadme;
