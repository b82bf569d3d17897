//! What the onboard firmware drives, shared with the benchmark firmwares
//! that count its instructions: six `PwmServo`s over the core's
//! `RecordingPwm` (QEMU's boards have no PWM), and a busy executor.

use servoease::PwmServo;
use servoease::onboard::{Engine, Executor, RecordingPwm};
use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Target, Word};

/// Outputs driven.
pub const OUTPUTS: usize = 6;

/// The six outputs, 500 to 2500 µs; `None` if `PwmServo` refused them.
pub fn servos() -> Option<[PwmServo<RecordingPwm>; OUTPUTS]> {
    let servo = PwmServo::new(RecordingPwm(0), 500, 2500).ok()?;
    Some(core::array::from_fn(|_| servo.clone()))
}

/// Output `o` calibrated −90..90 onto 1000..2000 µs, home 0, with
/// `[max_velocity, max_acceleration, max_jerk]` words (0: none).
fn configure(o: u8, deg: &impl Fn(i32) -> Word, [v, a, j]: [Word; 3]) -> Message {
    Message::Configure(OutputConfig {
        output: o,
        user_min: deg(-90),
        user_max: deg(90),
        out_min: 1000,
        out_max: 2000,
        offset: 0,
        home: deg(0),
        max_velocity: v,
        max_acceleration: a,
        max_jerk: j,
    })
}

/// The busy executor's segment: all six outputs along one
/// half-sine-acceleration shape for a minute from `start`.
pub fn busy_segment(
    hz: u32,
    start: u32,
    deg: &impl Fn(i32) -> Word,
    milli: &impl Fn(i32) -> Word,
) -> Message {
    let mut targets = servoease::heapless::Vec::new();
    for o in 0..OUTPUTS as u8 {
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
    Message::Segment(Segment {
        id: 1,
        start,
        duration: hz * 60,
        targets,
        more: false,
        continued: false,
    })
}

/// An executor at `hz` with all six outputs calibrated (−90..90 onto
/// 1000..2000 µs) and one half-sine-acceleration segment moving all six
/// ([`busy_segment`]), started: what one tick of a busy MCU costs. `deg`
/// writes whole degrees in the engine's type, `milli` thousandths
/// (integers in, so that the fixed-point firmware stays free of float).
#[allow(dead_code)] // The onboard firmware runs the host's queue instead.
pub fn busy<E: Engine, const Q: usize>(
    hz: u32,
    deg: impl Fn(i32) -> Word,
    milli: impl Fn(i32) -> Word,
) -> Executor<E, Q, OUTPUTS> {
    let mut ex = Executor::<E, Q, OUTPUTS>::new(hz);
    let mut ignore = |_m: Message| {};
    for o in 0..OUTPUTS as u8 {
        ex.handle(&configure(o, &deg, [Word::ZERO; 3]), &mut ignore);
    }
    ex.handle(&busy_segment(hz, 0, &deg, &milli), &mut ignore);
    ex
}

/// As [`busy`], the outputs given limits (180°/s, 720°/s², 7200°/s³) and
/// one linear segment: `moving`, it ends moving, so that every tick runs
/// the executor's whole underrun check (the queue's end is a minute off:
/// it never slows); not, from = to, the same evaluation and the check's
/// first test alone. The difference is the check's cost per tick.
#[allow(dead_code)] // The onboard firmware runs the host's queue instead.
pub fn coasting<E: Engine, const Q: usize>(
    hz: u32,
    deg: impl Fn(i32) -> Word,
    moving: bool,
) -> Executor<E, Q, OUTPUTS> {
    let mut ex = Executor::<E, Q, OUTPUTS>::new(hz);
    let mut ignore = |_m: Message| {};
    let mut targets = servoease::heapless::Vec::new();
    for o in 0..OUTPUTS as u8 {
        let limits = [deg(180), deg(720), deg(7200)];
        ex.handle(&configure(o, &deg, limits), &mut ignore);
        let from = deg(-80 + i32::from(o));
        let _ = targets.push(Target {
            output: o,
            shape: Shape::Linear,
            from,
            to: if moving { deg(70 - i32::from(o)) } else { from },
        });
    }
    let seg = Segment {
        id: 1,
        start: 0,
        duration: hz * 60,
        targets,
        more: false,
        continued: false,
    };
    ex.handle(&Message::Segment(seg), &mut ignore);
    ex
}
