//! The fixed-point path on a Cortex-M0 (no FPU): a 3-axis eased move
//! sampled at 50 Hz, calibrated and encoded as Maestro frames, and moves,
//! a timeline and an arc-length table planned on the host (build.rs),
//! with integer instructions only, then reported over semihosting.
//!
//! `scripts/test.sh` runs it under QEMU's `microbit` machine, checks that
//! its line equals the host's (`cargo run -p servoease --example
//! fixed_expect --features fixed`: the same code, the same bits) and that
//! its symbol table holds no soft-float routine. Its regions are measured
//! by `scripts/firmware-bench.sh`.
#![no_std]
#![no_main]

use core::hint::black_box;
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;

use servoease::fixed::{FixedCalibration, FixedEase, FixedMove, I16F16};
use servoease::proto::maestro;

// `sync()`, `trapezoid()`, `TABLE` and `KEYED`, planned on the host by
// build.rs.
include!(concat!(env!("OUT_DIR"), "/plans.rs"));

#[path = "../bench.rs"]
mod bench;
#[path = "../fixed_run.rs"]
mod fixed_run;
#[path = "../onboard/outputs.rs"]
mod outputs;
use bench::region;

#[entry]
fn main() -> ! {
    bench::exit(run().is_ok() && bench().is_ok())
}

#[inline(never)]
fn run() -> Result<(), servoease::Error> {
    let (n, bits, frames, end) = fixed_run::fingerprint()?;
    hprintln!(
        "servoease fixed firmware: {} samples, bits {:08x}, maestro bits {:08x}, end raw [{}, {}, {}]",
        n,
        bits,
        frames,
        end[0],
        end[1],
        end[2]
    );
    let keyed = servoease::fixed::FixedKeyed::hermite(&KEYED)?;
    let (n, bits) = fixed_run::plans_fingerprint(&sync()?, &trapezoid()?, &TABLE, &keyed)?;
    hprintln!("servoease fixed plans: {} samples, bits {:08x}", n, bits);
    Ok(())
}

/// The measured regions, in the order `scripts/firmware-bench.sh` names
/// them (`insns <target> i16f16 <name>`).
#[inline(never)]
fn bench() -> Result<(), servoease::Error> {
    let u = |i: u32| I16F16::from_bits(i as i32 * 655);
    // 1. One piecewise-sine ease evaluation.
    let pw = FixedEase::piecewise_sine(I16F16::from_bits(13107), I16F16::from_bits(52429))?;
    region(|i| {
        black_box(pw.eval(u(i)));
    });
    // 2. One sine ease evaluation.
    region(|i| {
        black_box(FixedEase::Sine.eval(u(i)));
    });
    // 3. One constant-acceleration ease evaluation.
    let ca = FixedEase::const_accel(I16F16::from_bits(16384), I16F16::from_bits(49152))?;
    region(|i| {
        black_box(ca.eval(u(i)));
    });
    // 4. A 3-axis eased move, all axes at one instant.
    let q = I16F16::from_num::<i32>;
    let mv = FixedMove::new([q(0); 3], [q(90), q(-45), q(30)], q(2), pw)?;
    region(|i| {
        black_box(mv.eval(I16F16::from_bits(i as i32 * 1311)));
    });
    // 5. Six positions calibrated to quarter-µs and encoded as Set Target.
    let cal = FixedCalibration::new(q(-90), q(90), 4000, 8000, 0)?;
    let mut buf = [0u8; 32];
    region(|i| {
        let mut n = 0;
        for ch in 0..6u8 {
            let x = I16F16::from_bits((i as i32 * 111_411) - 80 * 65536 + i32::from(ch) * 65536);
            let target = cal.map(x).value as u16;
            let cmd = maestro::Command::SetTarget {
                channel: ch,
                target,
            };
            n += maestro::encode(
                &cmd,
                maestro::Framing::Compact,
                buf.get_mut(n..).unwrap_or(&mut []),
            )
            .unwrap_or(0);
        }
        black_box(n);
    });
    // 6. A time-optimal trapezoid planned on the host, one instant.
    let tr = trapezoid()?;
    region(|i| {
        black_box(tr.eval(I16F16::from_bits(i as i32 * 655)));
    });
    // 7. A synchronized 3-axis move planned on the host, one instant.
    let sy = sync()?;
    region(|i| {
        black_box(sy.eval(I16F16::from_bits(i as i32 * 655)));
    });
    // 8. U(s) in the 256-entry table in flash.
    region(|i| {
        black_box(TABLE.u_at(u(i)));
    });
    // 9. A keyed ease of five keys (tangents from the host), one instant.
    let keyed = servoease::fixed::FixedKeyed::<8>::hermite(&KEYED)?;
    region(|i| {
        black_box(keyed.eval(u(i)));
    });
    // 10. One I16F16 multiply by the `fixed` crate (widening to i64).
    region(|i| {
        black_box(black_box(u(i)) * black_box(I16F16::from_bits(0x1_8000)));
    });
    // 11. The same product by four 16×16 multiplies (the core's kernel).
    region(|i| {
        black_box(servoease::fixed::mul(
            black_box(u(i)),
            black_box(I16F16::from_bits(0x1_8000)),
        ));
    });
    // 12. One onboard executor tick, six outputs moving (the link's MCU).
    let mut ex = outputs::busy::<servoease::onboard::FixedEngine, 4>(
        1000,
        |d| servoease::proto::link::Word::from_bits((d << 16) as u32),
        |k| servoease::proto::link::Word::from_bits(((k << 16) / 1000) as u32),
    );
    let mut servos = outputs::servos().ok_or(servoease::Error::OutOfRange)?;
    // Past its first tick, which builds the segment's evaluators (region
    // 15 counts that: the 15th, after the two below).
    black_box(ex.tick(&mut servos).ok());
    region(|_| {
        black_box(ex.tick(&mut servos).ok());
    });
    // 13, 14. A linear segment ending moving (the underrun check in full)
    // and one standing still (its first test alone).
    for moving in [true, false] {
        let mut ex = outputs::coasting::<servoease::onboard::FixedEngine, 4>(
            1000,
            |d| servoease::proto::link::Word::from_bits((d << 16) as u32),
            moving,
        );
        black_box(ex.tick(&mut servos).ok());
        region(|_| {
            black_box(ex.tick(&mut servos).ok());
        });
    }
    // A new six-output segment taken (checked) and started (its
    // evaluators built): the latency of a segment's first tick.
    let (deg, milli) = (
        |d| servoease::proto::link::Word::from_bits((d << 16) as u32),
        |k| servoease::proto::link::Word::from_bits(((k << 16) / 1000) as u32),
    );
    region(|_| {
        let mut ignore = |_m: servoease::proto::link::Message| {};
        ex.handle(
            &servoease::proto::link::Message::Stop(servoease::proto::link::OnStop::Hold),
            &mut ignore,
        );
        ex.handle(
            &outputs::busy_segment(1000, ex.now(), &deg, &milli),
            &mut ignore,
        );
        black_box(ex.tick(&mut servos).ok());
    });
    Ok(())
}
