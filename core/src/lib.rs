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

pub mod arclen;
pub mod curve;
pub mod ease;
mod error;
#[cfg(feature = "fixed")]
pub mod fixed;
mod float;
pub mod onboard;
pub mod path;
pub mod profile;
pub mod proto;
pub mod quat;
pub mod servo;
pub mod smooth;
pub mod terrain;
pub mod track;
mod vector;

#[cfg(test)]
mod testing;

pub use arclen::{ArcLengthTable, Estimate, GaussOrder, Method};
pub use curve::{
    AnyCurve, B_SPLINE, BEZIER, Basis, CATMULL_ROM, CubicSegment, Curve, CurvePoint, HERMITE,
    Lagrange, Spline, SplineKind, Tcb,
};
pub use ease::{
    ConstAccel, Cubic, Ease, Keyed, Linear, PiecewiseSine, Sample, Sine, SineAccel, VelocityCurve,
};
pub use error::Error;
pub use float::Float;
/// The `heapless` this crate's types are built on (protocol messages hold
/// `heapless::Vec`s).
pub use heapless;
pub use path::{Frame, PathMotion, PathSample, frame_along, frenet, look_along, look_at};
pub use profile::{
    AccelShape, AnyEase, JerkSyncMove, Limits, Move, Profile, ProfileEase, SCurve, SCurveEase,
    Samples, Step, SyncEase, SyncMove, TimeOptimal, TimeSync, Timeline,
};
pub use quat::{OrientationMotion, OrientationSpline, PanTilt, Quat};
pub use servo::{Calibration, DEFAULT_PERIOD_US, Mapped, PwmServo};

/// The workspace README's examples, compiled and run as doctests (with
/// the `fixed` feature, which one of them needs; `scripts/test.sh` turns
/// it on).
#[cfg(all(doctest, feature = "fixed"))]
#[doc = include_str!("../../README.md")]
struct WorkspaceReadme;

/// With the `defmt` feature the public types log on target: checked here
/// for a type of each module (the test compiles only if they implement
/// `defmt::Format`).
#[cfg(all(test, feature = "defmt"))]
mod defmt_formats {
    fn formats<T: defmt::Format>() {}

    #[test]
    fn the_public_types_implement_format() {
        formats::<crate::Error>();
        formats::<crate::Sample<f32>>();
        formats::<crate::PiecewiseSine<f32>>();
        formats::<crate::AnyEase<f32>>();
        formats::<crate::Limits<f32>>();
        formats::<crate::TimeOptimal<f32>>();
        formats::<crate::Calibration<f32>>();
        formats::<crate::Mapped>();
        formats::<crate::Quat<f32>>();
        formats::<crate::proto::CodecError>();
        formats::<crate::proto::link::Message>();
        formats::<crate::proto::maestro::Command>();
        formats::<crate::onboard::Endpoint>();
        #[cfg(feature = "fixed")]
        {
            formats::<crate::fixed::FixedEase>();
            formats::<crate::fixed::FixedMove<3>>();
            formats::<crate::fixed::FixedKeyed<8>>();
        }
    }
}
