//! Plans a synchronized three-axis move on a Cortex-M4 and samples it at
//! 50 Hz, as a firmware would, then reports over semihosting and exits.
//!
//! Building this for `thumbv7em-none-eabihf` proves the core links without
//! std; `scripts/test.sh` also runs it under QEMU and checks its output.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use servoease::{AccelShape, Limits, Profile, SyncMove};

#[entry]
fn main() -> ! {
    let ok = run().is_ok();
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

fn run() -> Result<(), servoease::Error> {
    let lim = Limits::new(180.0_f32, 720.0)?;
    let start = [0.0_f32; 3];
    let end = [90.0, -45.0, 30.0];
    let Some(mv) = SyncMove::synchronized(start, end, [lim; 3], AccelShape::Sine)? else {
        return Err(servoease::Error::ZeroDistance);
    };
    let mut n = 0u32;
    let mut sum = 0.0_f32;
    let mut last = [0.0_f32; 3];
    for (_, s) in mv.samples(50.0)? {
        last = [s[0].pos, s[1].pos, s[2].pos];
        sum += last[0] + last[1] + last[2];
        n += 1;
    }
    // The same line as `cargo run -p servoease --example firmware_expect`
    // prints on the host: the core computes bit for bit the same there.
    hprintln!(
        "servoease firmware: {} samples, sum {:e}, end [{}, {}, {}]",
        n,
        sum,
        last[0],
        last[1],
        last[2]
    );
    Ok(())
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
