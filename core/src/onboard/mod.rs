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
//! that runs dry at rest.
//!
//! # When the line fails
//!
//! No fault of the line makes an output jump or stop dead; the motion is
//! shifted in time, never cut ([`Executor::shifts`] counts what it lost):
//! - **Underrun.** A queue that ends moving (a linear or Hermite piece:
//!   the host cuts paths and orientations so) would stop dead at its end. Once less of it is
//!   left than a slowing can take ([`Executor::ramp_len`] ticks and 8, at
//!   most a tick of motion a tick), the executor slows to rest over
//!   `max(1.5·v/a, √(6·v/j))` from the limits in each output's
//!   `Configure`. Where every queued piece moves the outputs along one
//!   line (one output, a straight path), taking a piece's speed as its
//!   chord's,
//!   each output's *speed* follows the smoothstep, from the fastest it
//!   goes now or in the queue, and the pace on a linear piece is the
//!   greatest at which none exceeds its bound: the plan's own changes of
//!   speed do not add to it, and the outputs keep `a` and `j` wherever the
//!   plan is, braking or speeding up at its limit included. Outputs out of
//!   proportion (a curve) cannot all follow their own smoothstep on one clock; there
//!   the pace itself follows it, and since the pace's change adds to the
//!   plan's own acceleration, it goes along the smoothstep only as fast as
//!   leaves every output within `a` against the plan's acceleration at the
//!   ends of the piece under way: it waits while the plan brakes (or,
//!   speeding up again, speeds up) at its limit, and goes on at its full
//!   rate where it could otherwise not come to rest short of the queue's
//!   end. It waits at
//!   rest ([`Status::STARVED`](crate::proto::link::Status::STARVED)) and
//!   speeds up again (each output to its speed on the piece under way,
//!   then on to faster ones) once the queue is long enough to speed up
//!   before it must slow again, or as full as the tool lets it get. Of the
//!   segments taken meanwhile, the first and the one that starts the
//!   speeding up again (only a take at rest does) are reported like late
//!   ones, so that the host can follow to the tick.
//! - **A late segment** (its start passed) runs whole from its start: the
//!   motion clock is set back to it; a linear one starts from rest, each
//!   output's speed along the smoothstep. Reported ([`FaultCode::LateSegment`](crate::proto::link::FaultCode::LateSegment))
//!   with the wall tick that took it.
//! - **The host's loss.** With a [`Guard`](crate::proto::link::Guard)
//!   (none until one arrives), motion queued and no block for its deadline
//!   ([`Executor::heard`]; every message counts too), the executor slows
//!   to rest as in an underrun (on other shapes than linear pieces, the
//!   pace along the smoothstep; out of proportion, later by as long as the
//!   plan itself brakes at its limit meanwhile)
//!   ([`Status::LOST`](crate::proto::link::Status::LOST)), then does the
//!   guard's [`OnStop`](crate::proto::link::OnStop): hold, off, or a
//!   smooth move home. An executor with nothing queued stays as it is.
//!
//! Three numeric paths ([`Engine`]): [`F32Engine`] for a Cortex-M4F,
//! which also runs the online tracker for [`Message::Track`](crate::proto::link::Message::Track)
//! (targets taking effect at a tick: the MCU moves every output the
//! fastest way its limits allow, no host clock in the loop);
//! [`F32Untracked`], the same without the tracker's RAM; and, with the
//! `fixed` feature, `FixedEngine` for a Cortex-M0 (no tracker: it
//! refuses targets with [`FaultCode::BadTarget`](crate::proto::link::FaultCode::BadTarget)).
//!
//! ```
//! use servoease::onboard::{Executor, F32Engine};
//! use servoease::proto::link::{Message, OutputConfig, Segment, Shape, Word};
//! # use embedded_hal::pwm::{ErrorType, SetDutyCycle};
//! # struct Pwm(u16);
//! # impl ErrorType for Pwm { type Error = core::convert::Infallible; }
//! # impl SetDutyCycle for Pwm {
//! #     fn max_duty_cycle(&self) -> u16 { 20_000 }
//! #     fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> { self.0 = d; Ok(()) }
//! # }
//! let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
//! let mut servos = [servoease::PwmServo::new(Pwm(0), 500, 2500)?];
//! let f = Word::of_f32;
//! let mut replies = |_m: Message| {};
//! ex.handle(&Message::Configure(OutputConfig {
//!     output: 0, user_min: f(-90.0), user_max: f(90.0), out_min: 1000, out_max: 2000, offset: 0, home: f(0.0),
//!     max_velocity: f(180.0), max_acceleration: f(720.0), max_jerk: Word::ZERO,
//! }), &mut replies);
//! let seg = Segment::uniform(1, 10, 500, Shape::Sine, &[(0, f(0.0), f(90.0))]);
//! ex.handle(&Message::Segment(seg), &mut replies);
//! for _ in 0..600 {
//!     let Ok(_) = ex.tick(&mut servos);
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
pub use executor::{Executor, Shifts};

#[cfg(test)]
mod tests;

#[cfg(test)]
mod line_tests;
