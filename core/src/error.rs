//! The motion layer's error type.

use core::fmt;

/// Why a motion object could not be built.
///
/// Returned by the constructors of the ease functions, moves, curves and
/// tables, so that evaluating them afterwards cannot fail. `Copy`, so it can
/// be stored, compared and sent anywhere in a firmware.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Error {
    /// A parameter was NaN or infinite.
    NotFinite,
    /// A duration was zero or negative.
    NonPositiveDuration,
    /// A limit (velocity, acceleration, rate, tolerance) was zero or negative.
    NonPositiveLimit,
    /// A parameter lies outside its documented range (e.g. `k1` outside [0, 1]).
    OutOfRange,
    /// Two parameters are in the wrong order (`k1 > k2`, `t1 > t2`).
    ParametersOutOfOrder,
    /// Keys are not strictly increasing in time (or in parameter).
    KeysOutOfOrder,
    /// A key lies outside the documented range (e.g. `t` outside [0, 1]).
    KeyOutOfRange,
    /// Fewer keys than the object needs.
    TooFewKeys,
    /// More keys than the fixed capacity holds.
    TooManyKeys,
    /// The keys describe no motion (e.g. velocity keys with zero or negative
    /// area, so that no distance is covered).
    ZeroDistance,
    /// Two consecutive keys coincide where that would make the result
    /// undefined.
    DuplicateKeys,
    /// A sample rate would produce more samples than can be counted (`u32`).
    TooManySamples,
    /// Inputs whose lengths must match do not (tangents and points, TCB
    /// parameters and points, an output buffer and its input), or a count
    /// is not of the required form (Bézier control points: `3k + 1`).
    LengthMismatch,
    /// A move does not start where the one before it ended.
    NotContiguous,
    /// A range that must have extent has none (`out_min == out_max`, an
    /// empty height-field rectangle).
    EmptyRange,
    /// A window or kernel size is unusable (even, or too small for the
    /// kernel it must hold).
    BadWindow,
    /// A float object has no fixed-point form of the kind asked for
    /// (feature `fixed`): a time-optimal move that starts in motion, or a
    /// keyed ease asked of the closed forms' `FixedEase`.
    NoFixedForm,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Error::NotFinite => "a parameter is NaN or infinite",
            Error::NonPositiveDuration => "a duration is zero or negative",
            Error::NonPositiveLimit => "a limit is zero or negative",
            Error::OutOfRange => "a parameter is outside its range",
            Error::ParametersOutOfOrder => "parameters are out of order",
            Error::KeysOutOfOrder => "keys are not strictly increasing",
            Error::KeyOutOfRange => "a key is outside its range",
            Error::TooFewKeys => "too few keys",
            Error::TooManyKeys => "more keys than the capacity holds",
            Error::ZeroDistance => "the keys cover no distance",
            Error::DuplicateKeys => "two consecutive keys coincide",
            Error::TooManySamples => "too many samples to count",
            Error::LengthMismatch => "lengths that must match do not",
            Error::NotContiguous => "a move does not start where the previous one ended",
            Error::EmptyRange => "a range has no extent",
            Error::BadWindow => "a window size is even or too small for its kernel",
            Error::NoFixedForm => "this kind of motion has no fixed-point form",
        })
    }
}

impl core::error::Error for Error {}

/// `Ok(x)` if `x` is finite.
pub(crate) fn finite<F: crate::Float>(x: F) -> Result<F, Error> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::NotFinite)
    }
}

/// `Ok(x)` if `x` is finite and positive.
pub(crate) fn positive_duration<F: crate::Float>(x: F) -> Result<F, Error> {
    if finite(x)? > F::ZERO {
        Ok(x)
    } else {
        Err(Error::NonPositiveDuration)
    }
}

/// `Ok(x)` if `x` is finite and positive.
pub(crate) fn positive_limit<F: crate::Float>(x: F) -> Result<F, Error> {
    if finite(x)? > F::ZERO {
        Ok(x)
    } else {
        Err(Error::NonPositiveLimit)
    }
}

/// `Ok(x)` if `x` is finite and in `[0, 1]`.
pub(crate) fn unit<F: crate::Float>(x: F) -> Result<F, Error> {
    if finite(x)? >= F::ZERO && x <= F::ONE {
        Ok(x)
    } else {
        Err(Error::OutOfRange)
    }
}
