//! The smallest useful fixed-point firmware for the Cortex-M0: one kind of
//! move (a synchronized 3-axis move planned on the host by build.rs), the
//! arc-length table lookup and one codec (Maestro), with integer
//! instructions only. `scripts/firmware-bench.sh` reports its size against
//! the goal of 16 KiB of flash and 2 KiB of static RAM; `scripts/test.sh`
//! runs it under QEMU's `microbit` and compares its line with the host's.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use servoease::Error;

// `sync()`, `trapezoid()`, `TABLE` and `KEYED`, planned on the host by
// build.rs.
include!(concat!(env!("OUT_DIR"), "/plans.rs"));

#[path = "../bench.rs"]
mod bench;
#[path = "../small_run.rs"]
mod small_run;

#[entry]
fn main() -> ! {
    bench::exit(run().is_ok())
}

fn run() -> Result<(), Error> {
    let (n, bits) = small_run::fingerprint(&sync()?, &TABLE)?;
    hprintln!("servoease small firmware: {} samples, bits {:08x}", n, bits);
    Ok(())
}
