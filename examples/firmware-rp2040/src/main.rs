//! The onboard executor on a Raspberry Pi Pico: the same core, endpoint and
//! executor as `examples/firmware`'s `onboard` binary (which QEMU runs),
//! here with the RP2040's own peripherals, built (not run) by
//! `scripts/test.sh`. The Cortex-M0+ takes the fixed-point path, 500
//! servo ticks a second.
//!
//! Pins (Pico pin numbers in brackets):
//!
//! | what | GPIO |
//! |---|---|
//! | link TX (to the host's RX) | GP0 [1] |
//! | link RX (from the host's TX) | GP1 [2] |
//! | output 0, 1 (PWM slice 0, A and B) | GP16 [21], GP17 [22] |
//! | output 2, 3 (slice 1) | GP18 [24], GP19 [25] |
//! | output 4, 5 (slice 2) | GP20 [26], GP21 [27] |
//!
//! The link runs at 115 200 baud, 8N1, 3.3 V logic (a USB-serial adapter,
//! or a second Pico as one). Servo signal wires go to the outputs, their
//! supply to a 5–6 V source with its ground joined to the Pico's. Each
//! slice runs at 50 Hz with one count a microsecond (125 MHz / 125,
//! 20 000 counts), the 20 ms period `PwmServo` expects. Flash with
//! `elf2uf2-rs` (drag the UF2 onto the Pico in BOOTSEL mode) or a debug
//! probe, then `servoease stream FILE --port /dev/ttyUSB0` with a
//! `protocol = "link"` file.
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use embedded_hal::pwm::SetDutyCycle;
use embedded_io::{Read, ReadReady, Write};
use fugit::RateExtU32;
use hal::Clock;
use hal::pac;
use rp2040_hal as hal;
use servoease::PwmServo;
use servoease::onboard::{Endpoint, Executor, FixedEngine};

/// The second-stage bootloader, for the Pico's W25Q080 flash.
#[unsafe(link_section = ".boot2")]
#[used]
pub static BOOT2: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

/// The Pico's crystal.
const XTAL_HZ: u32 = 12_000_000;
/// Servo ticks a second.
const TICK_HZ: u32 = 500;
/// Segments queued at most.
const QUEUE: usize = 32;

/// Ticks counted by SysTick: written by its handler only.
static TICKS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    TICKS.store(
        TICKS.load(Ordering::Relaxed).wrapping_add(1),
        Ordering::Relaxed,
    );
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

/// Waits forever: the board could not be brought up.
fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[hal::entry]
fn main() -> ! {
    let (Some(mut pac), Some(mut core)) = (pac::Peripherals::take(), pac::CorePeripherals::take())
    else {
        halt()
    };
    let mut watchdog = hal::Watchdog::new(pac.WATCHDOG);
    let Ok(clocks) = hal::clocks::init_clocks_and_plls(
        XTAL_HZ,
        pac.XOSC,
        pac.CLOCKS,
        pac.PLL_SYS,
        pac.PLL_USB,
        &mut pac.RESETS,
        &mut watchdog,
    ) else {
        halt()
    };
    let sio = hal::Sio::new(pac.SIO);
    let pins = hal::gpio::Pins::new(
        pac.IO_BANK0,
        pac.PADS_BANK0,
        sio.gpio_bank0,
        &mut pac.RESETS,
    );

    // The link on UART0.
    let uart_pins = (pins.gpio0.into_function(), pins.gpio1.into_function());
    let Ok(mut uart) = hal::uart::UartPeripheral::new(pac.UART0, uart_pins, &mut pac.RESETS)
        .enable(
            hal::uart::UartConfig::new(
                115_200.Hz(),
                hal::uart::DataBits::Eight,
                None,
                hal::uart::StopBits::One,
            ),
            clocks.peripheral_clock.freq(),
        )
    else {
        halt()
    };

    // Six outputs: three PWM slices at 50 Hz, a count a microsecond.
    let mut slices = hal::pwm::Slices::new(pac.PWM, &mut pac.RESETS);
    slices.pwm0.set_div_int(125);
    slices.pwm0.set_top(19_999);
    slices.pwm0.enable();
    slices.pwm1.set_div_int(125);
    slices.pwm1.set_top(19_999);
    slices.pwm1.enable();
    slices.pwm2.set_div_int(125);
    slices.pwm2.set_top(19_999);
    slices.pwm2.enable();
    slices.pwm0.channel_a.output_to(pins.gpio16);
    slices.pwm0.channel_b.output_to(pins.gpio17);
    slices.pwm1.channel_a.output_to(pins.gpio18);
    slices.pwm1.channel_b.output_to(pins.gpio19);
    slices.pwm2.channel_a.output_to(pins.gpio20);
    slices.pwm2.channel_b.output_to(pins.gpio21);
    let channels: [&mut dyn SetDutyCycle<Error = core::convert::Infallible>; 6] = [
        &mut slices.pwm0.channel_a,
        &mut slices.pwm0.channel_b,
        &mut slices.pwm1.channel_a,
        &mut slices.pwm1.channel_b,
        &mut slices.pwm2.channel_a,
        &mut slices.pwm2.channel_b,
    ];
    let built = channels.map(|c| PwmServo::new(c, 500, 2500).ok());
    if built.iter().any(Option::is_none) {
        halt()
    }
    let mut servos = built.map(|s| s.unwrap_or_else(|| halt()));

    let mut ex = Executor::<FixedEngine, QUEUE, 6>::new(TICK_HZ);
    let mut ep = Endpoint::new();
    let sys_hz = clocks.system_clock.freq().to_Hz();
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(sys_hz / TICK_HZ - 1);
    core.SYST.clear_current();
    core.SYST.enable_interrupt();
    core.SYST.enable_counter();

    let (mut done, mut buf) = (0u32, [0u8; 32]);
    loop {
        while uart.read_ready().unwrap_or(false) {
            let n = uart.read(&mut buf).unwrap_or(0);
            for &b in buf.get(..n).unwrap_or(&[]) {
                // A failed write is counted (`ep.send_errors()`): the
                // host sends again what goes unacked.
                let _ = ep.receive(b, &mut ex, &mut |blk| uart.write_all(blk));
            }
        }
        let counted = TICKS.load(Ordering::Relaxed);
        let _ = ep.catch_up(&mut ex, &mut servos, &mut done, counted, &mut |blk| {
            uart.write_all(blk)
        });
    }
}
