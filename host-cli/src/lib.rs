//! The `servoease` tool as a library: motion files, planning output,
//! real-time streaming over serial ports, simulated controllers and port
//! listing, and the command line itself (`cli`). The binary
//! (`src/main.rs`) only parses arguments and maps the result to an exit
//! code.
//!
//! Without the default `cli` feature it is the simulator alone
//! ([`sim::Simulator`], the simulated devices, the protocols, the bus
//! clients and port listing), for a robot project's dev-dependency:
//!
//! ```toml
//! [dev-dependencies]
//! servoease-cli = { version = "0.1", default-features = false }
//! ```
// Host code: vectors are indexed where the bounds are plain; the core keeps
// the stricter rule.
#![allow(clippy::indexing_slicing)]
// Tests may panic.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

// The simulator, the protocols and the bus clients: the library without
// the `cli` feature.
pub mod bus;
pub mod device;
pub mod error;
pub mod ports;
pub mod protocol;
pub mod sim;

// The tool.
#[cfg(feature = "cli")]
pub mod axis;
#[cfg(feature = "cli")]
pub mod cli;
#[cfg(feature = "cli")]
pub mod follow;
#[cfg(feature = "cli")]
pub mod jog;
#[cfg(feature = "cli")]
pub mod motion;
#[cfg(feature = "cli")]
pub mod moves;
#[cfg(feature = "cli")]
pub mod output;
#[cfg(feature = "cli")]
pub mod plan;
#[cfg(feature = "cli")]
pub mod plot;
#[cfg(feature = "cli")]
pub mod qemu;
#[cfg(feature = "ros2")]
pub mod ros;
#[cfg(feature = "cli")]
pub mod schema;
#[cfg(feature = "cli")]
pub mod signals;
#[cfg(feature = "cli")]
pub mod stream;
