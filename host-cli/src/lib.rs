//! The `servoease` tool as a library: motion files, planning output,
//! real-time streaming over serial ports, simulated controllers and port
//! listing, and the command line itself ([`cli`]). The binary
//! (`src/main.rs`) only parses arguments and maps the result to an exit
//! code.
// Host code: vectors are indexed where the bounds are plain; the core keeps
// the stricter rule.
#![allow(clippy::indexing_slicing)]
// Tests may panic.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod axis;
pub mod bus;
pub mod cli;
pub mod device;
pub mod error;
pub mod follow;
pub mod jog;
pub mod motion;
pub mod moves;
pub mod output;
pub mod plan;
pub mod plot;
pub mod ports;
pub mod protocol;
pub mod qemu;
pub mod schema;

pub mod signals;
pub mod sim;
pub mod stream;
