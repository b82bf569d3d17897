//! The `servoease` tool as a library: motion files, planning output,
//! real-time streaming over serial ports, simulated controllers and port
//! listing. The binary (`src/main.rs`) only parses arguments.
// Host code: vectors are indexed where the bounds are plain; the core keeps
// the stricter rule.
#![allow(clippy::indexing_slicing)]
// Tests may panic.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod axis;
pub mod device;
pub mod error;
pub mod jog;
pub mod motion;
pub mod moves;
pub mod output;
pub mod plan;
pub mod plot;
pub mod ports;
pub mod protocol;
pub mod qemu;
pub mod raw;
pub mod sim;
pub mod stream;

/// Exit code for bad input (motion files, options).
pub const EXIT_USAGE: u8 = 2;
/// Exit code for a port that failed or vanished.
pub const EXIT_PORT: u8 = 1;
/// Exit code after Ctrl-C.
pub const EXIT_INTERRUPTED: u8 = 130;
