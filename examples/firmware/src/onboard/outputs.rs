//! What the onboard firmware drives, shared with the benchmark firmwares
//! that count its instructions: six `PwmServo`s over recording
//! `SetDutyCycle`s (QEMU's boards have no PWM), and a busy executor.

use servoease::PwmServo;
use servoease::onboard::{Engine, Executor};
use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Target};

/// Outputs driven.
pub const OUTPUTS: usize = 6;

/// A PWM channel that keeps its duty: 20 000 counts a 20 ms period, 1 µs
/// a count.
pub struct Recorder(pub u16);

impl embedded_hal::pwm::ErrorType for Recorder {
    type Error = core::convert::Infallible;
}

impl embedded_hal::pwm::SetDutyCycle for Recorder {
    fn max_duty_cycle(&self) -> u16 {
        20_000
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        self.0 = duty;
        Ok(())
    }
}

/// The six outputs, 500 to 2500 µs; `None` if `PwmServo` refused them.
pub fn servos() -> Option<[PwmServo<Recorder>; OUTPUTS]> {
    let mut ok = true;
    let s = core::array::from_fn(|_| match PwmServo::new(Recorder(0), 500, 2500) {
        Ok(s) => Some(s),
        Err(_) => {
            ok = false;
            None
        }
    });
    ok.then(|| s.map(|x: Option<PwmServo<Recorder>>| x.unwrap_or_else(|| unreachable!())))
}

/// An executor at `hz` with all six outputs calibrated (−90..90 onto
/// 1000..2000 µs) and one half-sine-acceleration segment moving all six,
/// started: what one tick of a busy MCU costs. `deg` writes whole degrees
/// in the engine's type, `milli` thousandths (integers in, so that the
/// fixed-point firmware stays free of float).
#[allow(dead_code)] // The onboard firmware runs the host's queue instead.
pub fn busy<E: Engine, const Q: usize>(
    hz: u32,
    deg: impl Fn(i32) -> u32,
    milli: impl Fn(i32) -> u32,
) -> Executor<E, Q, OUTPUTS> {
    let mut ex = Executor::<E, Q, OUTPUTS>::new(hz);
    let mut ignore = |_m: Message| {};
    let mut targets = servoease::heapless::Vec::new();
    for o in 0..OUTPUTS as u8 {
        let cfg = OutputConfig {
            output: o,
            user_min: deg(-90),
            user_max: deg(90),
            out_min: 1000,
            out_max: 2000,
            offset: 0,
            home: deg(0),
        };
        ex.handle(&Message::Configure(cfg), &mut ignore);
        let _ = targets.push(Target {
            output: o,
            from: deg(-80 + i32::from(o)),
            to: deg(70 - i32::from(o)),
        });
    }
    let seg = Segment {
        id: 1,
        start: 0,
        duration: hz * 60,
        shape: Shape::SineAccel {
            t1: milli(250),
            t2: milli(750),
        },
        targets,
    };
    ex.handle(&Message::Segment(seg), &mut ignore);
    ex
}
