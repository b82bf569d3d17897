//! See `tests/`: end-to-end tests of the `servoease` binary.
