//! servoease's own link to a microcontroller that executes the motion on
//! its own clock (`servoease::proto::link`, `servoease::onboard`): the
//! tool uploads segments ahead of time instead of sending a setpoint a
//! tick. Controller units are pulse widths in µs; `channel` is the MCU's
//! output index. `stream::onboard` drives it; this module holds its facts
//! and its simulated MCU (the core's executor, on the simulator's clock).

use super::{Info, Options, Protocol, Replies};
use crate::device::{Bus, Device, Reply};
use crate::error::MotionError;
use anyhow::{Result, anyhow};
use servoease::PwmServo;
use servoease::onboard::{Endpoint, Executor, F32Engine, RecordingPwm};
use std::time::Duration;

/// The link's facts: any baud rate a UART runs at (QEMU's ignore it).
pub const INFO: Info = Info {
    name: "link",
    aliases: &["onboard"],
    keys: &[],
    bauds: super::Bauds::Range(9600, 4_000_000),
    default_baud: 115_200,
    reply_delay: Duration::ZERO,
    half_duplex: false,
    max_channel: (servoease::proto::link::MAX_OUTPUTS - 1) as u8,
    bus: false,
};

/// A configured link (it has no options).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Link;

/// A link: no options of its own.
///
/// # Errors
/// None; the signature is the registry's.
pub fn configure(_o: &mut Options<'_>) -> Result<Box<dyn Protocol>, MotionError> {
    Ok(Box::new(Link))
}

impl Protocol for Link {
    fn info(&self) -> &'static Info {
        &INFO
    }

    fn default_out(&self) -> (i32, i32) {
        (1000, 2000)
    }

    fn out_limits(&self) -> (i32, i32) {
        (500, 2500)
    }

    fn frame(&self, _: &[u8], _: &[i32], _: u16, _: &mut Vec<u8>) -> Result<()> {
        Err(anyhow!(
            "the link uploads segments to the microcontroller; it has no frame a tick"
        ))
    }

    fn off(&self, _channels: &[u8], _out: &mut Vec<u8>) -> Option<Result<()>> {
        // Stop(Off) on the link; no frame, but the action exists.
        Some(Ok(()))
    }

    fn query(&self, _channels: &[u8], _out: &mut Vec<u8>) -> Option<Result<Box<dyn Replies>>> {
        None
    }

    fn onboard(&self) -> bool {
        true
    }

    fn device(&self, _setup: &crate::device::Setup) -> Box<dyn Device> {
        Box::new(SimMcu::new())
    }
}

/// The simulated MCU's servo ticks a second.
pub const SIM_TICK_HZ: u32 = 1000;
/// Its queue.
pub const SIM_QUEUE: usize = 32;

/// Six servo outputs as the firmware has them.
pub fn outputs() -> [PwmServo<RecordingPwm>; 6] {
    let servo = PwmServo::new(RecordingPwm(0), 500, 2500)
        .unwrap_or_else(|_| unreachable!("500..2500 µs fits"));
    std::array::from_fn(|_| servo.clone())
}

/// The simulated MCU: the firmware's executor and endpoint (f32), its
/// ticks caught up on the simulator's clock as bytes arrive, a status
/// every 20 ticks as the firmware sends it.
struct SimMcu {
    ex: Box<Executor<F32Engine, SIM_QUEUE, 6>>,
    ep: Endpoint,
    servos: [PwmServo<RecordingPwm>; 6],
    done: u32,
}

impl SimMcu {
    fn new() -> Self {
        SimMcu {
            ex: Box::new(Executor::new(SIM_TICK_HZ)),
            ep: Endpoint::new(),
            servos: outputs(),
            done: 0,
        }
    }
}

impl Device for SimMcu {
    fn receive(&mut self, t: f64, byte: u8, bus: &mut Bus, reply: &mut Reply) {
        let due = (t * f64::from(SIM_TICK_HZ)) as u32;
        // Replies go into a Vec: they cannot fail.
        let mut out = |b: &[u8]| {
            reply.extend_from_slice(b);
            Ok::<(), std::convert::Infallible>(())
        };
        let _ = self.ep.catch_up(
            &mut self.ex,
            &mut self.servos,
            &mut self.done,
            due,
            &mut out,
        );
        let _ = bus;
        let _ = self.ep.receive(byte, &mut self.ex, &mut out);
    }
}
