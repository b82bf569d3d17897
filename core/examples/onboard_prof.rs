//! The onboard firmware benchmark's busy tick (six outputs along one
//! half-sine-acceleration segment, calibrated, at 1 kHz) on the host, for
//! a profile of where its instructions go:
//!
//! ```text
//! cargo build --profile bench -p servoease --features fixed --example onboard_prof
//! valgrind --tool=callgrind target/release/examples/onboard_prof [f32|fixed] [TICKS]
//! ```

use servoease::PwmServo;
use servoease::onboard::{Engine, Executor, F32Engine, FixedEngine, RecordingPwm};
use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Target, Word};
use std::hint::black_box;

fn busy<E: Engine>(deg: impl Fn(i32) -> Word, milli: impl Fn(i32) -> Word, ticks: u32) -> u32 {
    let mut ex = Executor::<E, 4, 6>::new(1000);
    let mut ignore = |_m: Message| {};
    let mut targets = servoease::heapless::Vec::new();
    for o in 0..6u8 {
        ex.handle(
            &Message::Configure(OutputConfig {
                output: o,
                user_min: deg(-90),
                user_max: deg(90),
                out_min: 1000,
                out_max: 2000,
                offset: 0,
                home: deg(0),
                max_velocity: Word::ZERO,
                max_acceleration: Word::ZERO,
                max_jerk: Word::ZERO,
            }),
            &mut ignore,
        );
        let _ = targets.push(Target {
            output: o,
            shape: Shape::SineAccel {
                t1: milli(250),
                t2: milli(750),
            },
            from: deg(-80 + i32::from(o)),
            to: deg(70 - i32::from(o)),
        });
    }
    let seg = Segment {
        id: 1,
        start: 0,
        duration: 60_000,
        targets,
        more: false,
        continued: false,
    };
    ex.handle(&Message::Segment(seg), &mut ignore);
    let Ok(servo) = PwmServo::new(RecordingPwm(0), 500, 2500) else {
        return 0;
    };
    let mut servos: [PwmServo<RecordingPwm>; 6] = core::array::from_fn(|_| servo.clone());
    let mut sum = 0u32;
    for _ in 0..ticks {
        let Ok(d) = ex.tick(black_box(&mut servos));
        sum = sum.wrapping_add(u32::from(d[0]));
    }
    sum
}

fn main() {
    let mut args = std::env::args().skip(1);
    let engine = args.next().unwrap_or_else(|| "fixed".into());
    let ticks = args.next().and_then(|t| t.parse().ok()).unwrap_or(100_000);
    let sum = if engine == "f32" {
        busy::<F32Engine>(
            |d| Word::of_f32(d as f32),
            |k| Word::of_f32(k as f32 / 1000.0),
            ticks,
        )
    } else {
        busy::<FixedEngine>(
            |d| Word::from_bits((d << 16) as u32),
            |k| Word::from_bits(((k << 16) / 1000) as u32),
            ticks,
        )
    };
    println!("{sum}");
}
