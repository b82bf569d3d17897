//! The motion executor a microcontroller runs behind the link
//! ([`crate::proto::link`]): a queue of segments timed on the MCU's own
//! clock, evaluated every servo tick, each output driven through a
//! [`PwmServo`](crate::PwmServo). The host runs the same executor to know every duty the
//! MCU will set, bit for bit.
//!
//! Time is the MCU's *motion clock*, in ticks: it advances one per
//! [`Executor::tick`] and stands still while the executor is held, so that
//! after [`Message::Resume`](crate::proto::link::Message::Resume) every queued segment runs as it would have,
//! later by the length of the hold. Segments run one after another; a gap
//! between them holds every output where the last left it, as does a queue
//! that runs dry. A segment that arrives after its start time is reported
//! ([`FaultCode::LateSegment`](crate::proto::link::FaultCode::LateSegment)) and runs on its own schedule, not shifted:
//! its first part is skipped.
//!
//! Two numeric paths ([`Engine`]): [`F32Engine`] for a Cortex-M4F and,
//! with the `fixed` feature, `FixedEngine` for a Cortex-M0.
//!
//! ```
//! use servoease::onboard::{Executor, F32Engine};
//! use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Target};
//! # use embedded_hal::pwm::{ErrorType, SetDutyCycle};
//! # struct Pwm(u16);
//! # impl ErrorType for Pwm { type Error = core::convert::Infallible; }
//! # impl SetDutyCycle for Pwm {
//! #     fn max_duty_cycle(&self) -> u16 { 20_000 }
//! #     fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> { self.0 = d; Ok(()) }
//! # }
//! let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
//! let mut servos = [servoease::PwmServo::new(Pwm(0), 500, 2500)?];
//! let f = |x: f32| x.to_bits();
//! let mut replies = |_m: Message| {};
//! ex.handle(&Message::Configure(OutputConfig {
//!     output: 0, user_min: f(-90.0), user_max: f(90.0), out_min: 1000, out_max: 2000, offset: 0, home: f(0.0),
//! }), &mut replies);
//! let targets = [Target { output: 0, from: f(0.0), to: f(90.0) }].into_iter().collect();
//! ex.handle(&Message::Segment(Segment { id: 1, start: 10, duration: 500, shape: Shape::Sine, targets }), &mut replies);
//! for _ in 0..600 {
//!     ex.tick(&mut servos).unwrap();
//! }
//! // 90° is 2000 µs of a 20 000 µs period: duty 2000 of 20 000.
//! assert_eq!(servos[0].pwm().0, 2000);
//! # Ok::<(), servoease::Error>(())
//! ```

mod endpoint;
mod engine;
mod executor;

pub use endpoint::{Endpoint, RecordingPwm};
pub use engine::*;
pub use executor::Executor;

#[cfg(test)]
mod tests;
