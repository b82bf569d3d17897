//! What both firmware binaries share: the markers
//! `scripts/firmware-bench.sh` counts instructions between, the exit
//! through semihosting and the panic handler.

use core::hint::black_box;
use cortex_m_semihosting::debug;

/// Ends the run: QEMU exits with 0 if `ok`, 1 otherwise.
pub fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    exit(false)
}

/// Start of a measured region (the plugin counts from its address). The
/// inline-assembly bodies cannot be optimized away, and differ so the
/// linker cannot merge the two.
#[inline(never)]
#[unsafe(no_mangle)]
pub extern "C" fn bench_start() {
    cortex_m::asm::nop();
}

/// End of a measured region.
#[inline(never)]
#[unsafe(no_mangle)]
pub extern "C" fn bench_end() {
    cortex_m::asm::nop();
    cortex_m::asm::nop();
}

/// Runs `f` 100 times between the markers.
#[allow(dead_code)] // src/bin/small.rs measures no region.
pub fn region(mut f: impl FnMut(u32)) {
    bench_start();
    for i in 0..100 {
        f(black_box(i));
    }
    bench_end();
}
