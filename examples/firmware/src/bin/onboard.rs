//! The onboard executor: motion run on the microcontroller's own clock,
//! fed ahead of time by `servoease stream` over the link
//! (`servoease::proto::link`). A SysTick interrupt at `TICK_HZ` counts the
//! servo ticks; the main loop reads the UART, carries out the host's
//! messages and, for every tick counted, sets each output through a
//! `PwmServo` (here over a recording `SetDutyCycle`: QEMU's boards have no
//! PWM) and reports status at 50 Hz.
//!
//! MPS2-AN386 (Cortex-M4F): f32, 1 kHz. micro:bit (Cortex-M0): the fixed
//! path, 500 Hz. `servoease stream FILE --qemu` boots it.
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use embedded_io::{Read, ReadReady, Write};
use servoease::onboard::{Endpoint, Executor};

#[path = "../bench.rs"]
mod bench;
#[path = "../onboard/outputs.rs"]
mod outputs;
#[path = "../onboard/uart.rs"]
mod uart;

#[cfg(not(microbit))]
type Engine = servoease::onboard::F32Engine;
#[cfg(microbit)]
type Engine = servoease::onboard::FixedEngine;

/// Servo ticks a second, and the core clock SysTick divides.
#[cfg(not(microbit))]
const TICK_HZ: u32 = 1000;
#[cfg(not(microbit))]
const CORE_HZ: u32 = 25_000_000;
#[cfg(microbit)]
const TICK_HZ: u32 = 500;
#[cfg(microbit)]
const CORE_HZ: u32 = 16_000_000;

/// Segments queued at most.
#[cfg(not(microbit))]
const QUEUE: usize = 32;
#[cfg(microbit)]
const QUEUE: usize = 16;

/// Ticks counted by SysTick: written by its handler only.
static TICKS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    TICKS.store(
        TICKS.load(Ordering::Relaxed).wrapping_add(1),
        Ordering::Relaxed,
    );
}

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        bench::exit(false)
    };
    let Some(mut servos) = outputs::servos() else {
        bench::exit(false)
    };
    let mut ex = Executor::<Engine, QUEUE, { outputs::OUTPUTS }>::new(TICK_HZ);
    let mut ep = Endpoint::new();
    let mut uart = uart::Uart::take();
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(CORE_HZ / TICK_HZ - 1);
    cp.SYST.clear_current();
    cp.SYST.enable_interrupt();
    cp.SYST.enable_counter();
    let mut done = 0u32;
    let mut buf = [0u8; 32];
    loop {
        // The host's bytes, any answer straight back.
        while uart.read_ready().unwrap_or(false) {
            let n = uart.read(&mut buf).unwrap_or(0);
            for &b in buf.get(..n).unwrap_or(&[]) {
                // A failed write is counted (`ep.send_errors()`): the
                // host sends again what goes unacked.
                let _ = ep.receive(b, &mut ex, &mut |blk| uart.write_all(blk));
            }
        }
        // Every tick counted, in order, and status at 50 Hz.
        let counted = TICKS.load(Ordering::Relaxed);
        let _ = ep.catch_up(&mut ex, &mut servos, &mut done, counted, &mut |blk| {
            uart.write_all(blk)
        });
    }
}
