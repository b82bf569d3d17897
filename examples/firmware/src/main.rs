//! Plans a synchronized three-axis move on a Cortex-M4 and samples it at
//! 50 Hz, as a firmware would, then reports over semihosting and exits.
//!
//! Building this for `thumbv7em-none-eabihf` proves the core links without
//! std; `scripts/test.sh` also runs it under QEMU and checks its output
//! against the host's. Between the marker functions `bench_start` and
//! `bench_end` it runs each core operation 100 times, so that
//! `scripts/firmware-bench.sh` can count their instructions exactly with
//! the QEMU plugin in `../shared/tools/qemu-insn-count`.
#![no_std]
#![no_main]

use core::hint::black_box;
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use servoease::proto::maestro;
use servoease::{
    AccelShape, ArcLengthTable, Calibration, ConstAccel, Ease, GaussOrder, Limits, Method,
    PiecewiseSine, Profile, Quat, Sine, Spline, SyncMove, TimeOptimal,
};

mod bench;
#[path = "onboard/outputs.rs"]
mod outputs;
use bench::region;

#[entry]
fn main() -> ! {
    bench::exit(run().is_ok() && bench().is_ok())
}

// Out of line: inlined into `main` with `bench`, their locals would share
// one frame, too large for the Cortex-M0's 16 KiB of RAM.
#[inline(never)]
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
    // The slerp kernel's bits, folded: polynomials only, so they must match
    // the host's to the last bit.
    let a = Quat::<f32>::from_ypr(0.3, -0.2, 0.1)?;
    let b = Quat::<f32>::from_ypr(1.9, 0.5, -0.4)?;
    let mut bits = 0u32;
    for k in 0..=16u8 {
        for c in a.slerp(b, f32::from(k) / 16.0).to_array() {
            bits = bits.rotate_left(5) ^ c.to_bits();
        }
    }
    // The same line as `cargo run -p servoease --example firmware_expect`
    // prints on the host: the core computes bit for bit the same there.
    hprintln!(
        "servoease firmware: {} samples, sum {:e}, end [{}, {}, {}], slerp bits {:08x}",
        n,
        sum,
        last[0],
        last[1],
        last[2],
        bits
    );
    Ok(())
}

/// The measured regions, in the order `scripts/firmware-bench.sh` names
/// them.
/// The 256-entry table of region 4, built out of line: its construction's
/// temporaries then leave the stack before the regions run (the Cortex-M0
/// has 16 KiB of RAM).
#[inline(never)]
fn table() -> Result<ArcLengthTable<f32, 256>, servoease::Error> {
    let cr = Spline::<f32, 2, 8>::catmull_rom(&[
        [0.0, 0.0],
        [1.0, 1.0],
        [2.0, 0.0],
        [3.5, 1.5],
        [4.0, 0.0],
    ])?;
    ArcLengthTable::new(&cr, Method::Gauss(GaussOrder::G8))
}

#[inline(never)]
fn bench() -> Result<(), servoease::Error> {
    // 1. One piecewise-sine ease evaluation (f32).
    let ease = PiecewiseSine::new(0.2_f32, 0.8)?;
    region(|i| {
        black_box(ease.eval(i as f32 * 0.01));
    });
    // 2. Planning a time-optimal trapezoid (f32).
    let lim = Limits::new(180.0_f32, 720.0)?;
    region(|i| {
        black_box(TimeOptimal::trapezoid(0.0, 10.0 + i as f32, lim).ok());
    });
    // 3. slerp (f32).
    let a = Quat::<f32>::from_ypr(0.3, -0.2, 0.1)?;
    let b = Quat::<f32>::from_ypr(1.9, 0.5, -0.4)?;
    region(|i| {
        black_box(a.slerp(b, i as f32 * 0.01));
    });
    // 4. U(s) lookup in a 256-entry table (f32).
    // In a static, not on `bench`'s stack.
    let built = table()?;
    let table: &'static ArcLengthTable<f32, 256> =
        cortex_m::singleton!(: ArcLengthTable<f32, 256> = built)
            .ok_or(servoease::Error::TooManyKeys)?;
    region(|i| {
        black_box(table.u_at(i as f32 * 0.01));
    });
    // 5. Encoding a six-channel Maestro frame (six Set Target commands).
    let mut buf = [0u8; 64];
    region(|i| {
        let mut n = 0;
        for ch in 0..6u8 {
            let cmd = maestro::Command::SetTarget {
                channel: ch,
                target: 4000 + (i as u16) * 10 + u16::from(ch),
            };
            n += maestro::encode(&cmd, maestro::Framing::Compact, &mut buf[n..]).unwrap_or(0);
        }
        black_box(n);
    });
    // 6. Evaluating a three-axis synchronized move (f32).
    let mv = SyncMove::synchronized(
        [0.0_f32; 3],
        [90.0, -45.0, 30.0],
        [lim; 3],
        AccelShape::Sine,
    )?
    .ok_or(servoease::Error::ZeroDistance)?;
    region(|i| {
        black_box(mv.eval(i as f32 * 0.01));
    });
    // 7. One sine ease evaluation (f32).
    region(|i| {
        black_box(Sine.eval(i as f32 * 0.01));
    });
    // 8. One constant-acceleration ease evaluation (f32).
    let ca = ConstAccel::new(0.25_f32, 0.75)?;
    region(|i| {
        black_box(ca.eval(i as f32 * 0.01));
    });
    // 9. Evaluating a time-optimal trapezoid (f32).
    let tr = TimeOptimal::trapezoid(0.0_f32, 90.0, lim)?;
    region(|i| {
        black_box(tr.eval(i as f32 * 0.01));
    });
    // 10. Six setpoints through their calibrations (degrees to
    // quarter-microseconds).
    let cal = Calibration::new(-90.0_f32, 90.0, 4000, 8000)?;
    region(|i| {
        let mut sum = 0;
        for ch in 0..6u8 {
            sum += cal.map(i as f32 * 1.7 - 80.0 + f32::from(ch)).value;
        }
        black_box(sum);
    });
    // 11 to 14: the onboard executor, each in its own frame (an f32
    // executor of six outputs holds its tracker: 4 KiB or so, and three at
    // once overflow the micro:bit's stack).
    onboard_tick()?;
    for moving in [true, false] {
        onboard_coast(moving)?;
    }
    onboard_segment()?;
    #[cfg(target_abi = "eabihf")]
    tracker()?;
    Ok(())
}

/// The f32 executor: with its tracker on the Cortex-M4F; on the
/// Cortex-M0 (f32 in soft float, 16 KiB of RAM) without, as a firmware
/// there would be (the same segments, bit for bit).
#[cfg(target_abi = "eabihf")]
type F32 = servoease::onboard::F32Engine;
#[cfg(not(target_abi = "eabihf"))]
type F32 = servoease::onboard::F32Untracked;

/// The f32 executor's words: whole degrees, thousandths.
use servoease::proto::link::Word;

fn deg(d: i32) -> Word {
    Word::of_f32(d as f32)
}

fn milli(k: i32) -> Word {
    Word::of_f32(k as f32 / 1000.0)
}

/// Region 11: one onboard executor tick, six outputs moving (the link's
/// MCU), past its first tick (which builds the segment's evaluators:
/// region 14 counts that).
#[inline(never)]
fn onboard_tick() -> Result<(), servoease::Error> {
    let mut ex = outputs::busy::<F32, 4>(1000, deg, milli);
    let mut servos = outputs::servos().ok_or(servoease::Error::OutOfRange)?;
    black_box(ex.tick(&mut servos).ok());
    region(|_| {
        black_box(ex.tick(&mut servos).ok());
    });
    Ok(())
}

/// Regions 12 and 13: a linear segment ending moving (the underrun
/// check in full) and one standing still (its first test alone).
#[inline(never)]
fn onboard_coast(moving: bool) -> Result<(), servoease::Error> {
    let mut ex = outputs::coasting::<F32, 4>(1000, deg, moving);
    let mut servos = outputs::servos().ok_or(servoease::Error::OutOfRange)?;
    black_box(ex.tick(&mut servos).ok());
    region(|_| {
        black_box(ex.tick(&mut servos).ok());
    });
    Ok(())
}

/// Region 14: a new six-output segment taken (checked) and started (its
/// evaluators built): the latency of a segment's first tick.
#[inline(never)]
fn onboard_segment() -> Result<(), servoease::Error> {
    use servoease::proto::link::{Message, OnStop};
    let mut ex = outputs::busy::<F32, 4>(1000, deg, milli);
    let mut servos = outputs::servos().ok_or(servoease::Error::OutOfRange)?;
    region(|_| {
        let mut ignore = |_m: Message| {};
        ex.handle(&Message::Stop(OnStop::Hold), &mut ignore);
        ex.handle(
            &outputs::busy_segment(1000, ex.now(), &deg, &milli),
            &mut ignore,
        );
        black_box(ex.tick(&mut servos).ok());
    });
    Ok(())
}

/// The six-axis online tracker in f32: regions 15 and 16, in their own
/// frame, on the Cortex-M4F only: a six-axis replan's temporaries (some
/// 10 KiB of stack) do not fit in the micro:bit's 16 KiB of RAM beside
/// the rest of this firmware.
#[cfg(target_abi = "eabihf")]
#[inline(never)]
fn tracker() -> Result<(), servoease::Error> {
    use servoease::track::{AxisLimits, Sync, Target, Tracker};
    let lim = AxisLimits::new(-90.0_f32, 90.0, 180.0, 720.0, Some(5000.0))?;
    let mut tr = Tracker::new([lim; 6], 100.0, Sync::Time, [0.0; 6])?;
    tr.set_target(&Target::at([80.0, -60.0, 45.0, -30.0, 20.0, 70.0]))?;
    for _ in 0..10 {
        tr.step();
    }
    // 14. One tick of six axes under way (no replan).
    region(|_| {
        black_box(tr.step()[5].pos);
    });
    // 15. A new target for six moving axes and the tick that replans
    // towards it (synchronized in time; minus region 14: the replan).
    region(|i| {
        let x = i as f32 * 0.3;
        let to = [70.0 - x, -50.0 + x, 40.0, -20.0 - x, 30.0 + x, 60.0 - x];
        black_box(tr.set_target(&Target::at(to)).ok());
        black_box(tr.step()[5].pos);
    });
    Ok(())
}
