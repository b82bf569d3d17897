//! The float plans behind the fixed-point firmware's second line, made on
//! a host: by `build.rs`, which writes their fixed-point forms into the
//! firmware as integers (the Cortex-M0 builds the evaluators from them
//! without a float instruction), and by `core/examples/fixed_expect.rs`,
//! which converts them itself. Equal lines mean the two paths agree bit
//! for bit.

use servoease::{
    AccelShape, ArcLengthTable, Error, GaussOrder, Keyed, Limits, Method, Spline, SyncMove,
    TimeOptimal,
};

/// Three axes to `[90, −45, 30]` under one limit, half-sine acceleration.
pub(crate) fn sync() -> Result<SyncMove<f64, 3>, Error> {
    let lim = Limits::new(180.0, 720.0)?;
    SyncMove::synchronized([0.0; 3], [90.0, -45.0, 30.0], [lim; 3], AccelShape::Sine)?
        .ok_or(Error::ZeroDistance)
}

/// One axis over 90 units, a velocity trapezoid with a slower stop.
pub(crate) fn trapezoid() -> Result<TimeOptimal<f64>, Error> {
    TimeOptimal::trapezoid(
        0.0,
        90.0,
        Limits::new(180.0, 720.0)?.with_deceleration(360.0)?,
    )
}

/// A 256-entry arc-length table of a Catmull–Rom spline.
pub(crate) fn table() -> Result<ArcLengthTable<f64, 256>, Error> {
    let cr = Spline::<f64, 2, 8>::catmull_rom(&[
        [0.0, 0.0],
        [1.0, 1.0],
        [2.0, 0.0],
        [3.5, 1.5],
        [4.0, 0.0],
    ])?;
    ArcLengthTable::new(&cr, Method::Gauss(GaussOrder::G8))
}

/// A keyed distance-time ease that waits, backs up and arrives (its
/// Fritsch–Carlson tangents take a square root per key: the host's part).
pub(crate) fn keyed() -> Result<Keyed<f64, 8>, Error> {
    Keyed::new(&[[0.0, 0.0], [0.2, 0.0], [0.5, 0.6], [0.6, 0.5], [1.0, 1.0]])
}
