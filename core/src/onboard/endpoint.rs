//! The MCU's end of the link ([`Endpoint`]), and a PWM that only
//! remembers its duty ([`RecordingPwm`]), for the host's mirror of the
//! MCU and for tests.

use embedded_hal::pwm::SetDutyCycle;
use heapless::Vec;

use super::engine::Engine;
use super::executor::Executor;
use crate::proto::Decoder as _;
use crate::proto::link::{self, BlockDecoder, Fault, FaultCode, Message, SEQ_MASK};
use crate::servo::PwmServo;

/// A PWM channel that only keeps its duty, for boards without a PWM
/// peripheral (QEMU's), simulators and tests: 20 000 counts a period, one a
/// microsecond of the 20 ms period `PwmServo` expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RecordingPwm(pub u16);

impl embedded_hal::pwm::ErrorType for RecordingPwm {
    type Error = core::convert::Infallible;
}

impl SetDutyCycle for RecordingPwm {
    fn max_duty_cycle(&self) -> u16 {
        20_000
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        self.0 = duty;
        Ok(())
    }
}

/// The MCU's end of the link, whatever carries the bytes: blocks in, each
/// in-order block's messages to the executor, one block back with the
/// replies, its sequence field acking the block (Klipper's MCU: an empty
/// block with the expected number naks one out of order or damaged, once
/// per run of damage).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Default)]
pub struct Endpoint {
    dec: BlockDecoder,
    /// The next sequence number expected from the host.
    expect: u8,
    /// A nak went out for the damage seen since the last good block.
    naked: bool,
    /// Blocks `send` failed to write, and ticks whose PWM failed.
    send_errors: u32,
    tick_errors: u32,
}

impl Endpoint {
    /// A fresh endpoint, expecting sequence number 0.
    pub const fn new() -> Self {
        Endpoint {
            dec: BlockDecoder::new(),
            expect: 0,
            naked: false,
            send_errors: 0,
            tick_errors: 0,
        }
    }

    /// How many blocks the `send` closures failed to write so far (each
    /// one the host times out and sends again, or naks).
    pub const fn send_errors(&self) -> u32 {
        self.send_errors
    }

    /// How many of [`Endpoint::catch_up`]'s ticks failed on a PWM (the
    /// tick then not counted: the executor runs it again next time).
    pub const fn tick_errors(&self) -> u32 {
        self.tick_errors
    }

    /// One byte from the host; any block to send back goes to `send` (a
    /// UART write, say).
    ///
    /// # Errors
    /// The first error `send` returned; the byte is taken all the same
    /// (the host sends again what was not acked), and every failure is
    /// counted in [`Endpoint::send_errors`].
    pub fn receive<E: Engine, const Q: usize, const O: usize, W>(
        &mut self,
        byte: u8,
        ex: &mut Executor<E, Q, O>,
        send: &mut impl FnMut(&[u8]) -> Result<(), W>,
    ) -> Result<(), W> {
        let mut first = Ok(());
        let mut r = self.dec.push(byte);
        while let Some(block) = r {
            let sent = match block {
                Ok(block) => self.block(ex, &block, send),
                Err(_) if !self.naked => {
                    self.naked = true;
                    self.send(&[], send)
                }
                Err(_) => Ok(()),
            };
            if first.is_ok() {
                first = sent;
            }
            r = self.dec.poll();
        }
        first
    }

    fn block<E: Engine, const Q: usize, const O: usize, W>(
        &mut self,
        ex: &mut Executor<E, Q, O>,
        block: &link::Block,
        send: &mut impl FnMut(&[u8]) -> Result<(), W>,
    ) -> Result<(), W> {
        self.naked = false;
        // Any good block, a repeat too, says the host is there.
        ex.heard();
        if block.seq != self.expect {
            // Lost or repeated: ask again for the expected one.
            return self.send(&[], send);
        }
        self.expect = (self.expect + 1) & SEQ_MASK;
        let mut replies: Vec<Message, 4> = Vec::new();
        for m in link::messages(&block.payload) {
            match m {
                Ok(m) => ex.handle(&m, &mut |r| {
                    let _ = replies.push(r);
                }),
                Err(_) => {
                    let _ = replies.push(Message::Fault(Fault {
                        code: FaultCode::BadMessage,
                        segment: 0,
                        detail: 0,
                    }));
                }
            }
        }
        self.send(&replies, send)
    }

    /// Runs the executor's ticks from `done` up to `counted` (a tick
    /// counter that wraps, as a SysTick handler keeps it), every one in
    /// order, and sends a status when they cross a multiple of
    /// [`Executor::report_every`] (a fiftieth of a second unless the host
    /// sends [`Message::Report`]; never for 0): the firmware's main loop
    /// after it has read the link. One status
    /// however many ticks it caught up (a main loop held up for a while):
    /// its count and fold cover every tick before it, and a burst of stale
    /// ones would only delay the acks behind them.
    ///
    /// The status traffic: a block of `24 + 2·O` bytes a status (`O`
    /// outputs; 8 more for each of the up to two late takes it repeats),
    /// so at 50 a second `1200 + 100·O` bytes a second: for two outputs
    /// 1 400 (12 % of a 115 200-baud line's 11 520 bytes a second), for
    /// eight 2 000 (17 %); at 10 a second (`Message::Report(100)`) a fifth
    /// of that. The host's blocks are acked by the same blocks, or by an
    /// empty one of 5 bytes.
    ///
    /// ```
    /// use servoease::PwmServo;
    /// use servoease::onboard::{Endpoint, Executor, F32Engine, RecordingPwm};
    /// let (mut ep, mut ex) = (Endpoint::new(), Executor::<F32Engine, 8, 2>::new(1000));
    /// let servo = || PwmServo::new(RecordingPwm(0), 500, 2500);
    /// let mut servos = [servo()?, servo()?];
    /// let (mut done, mut bytes) = (0u32, 0usize);
    /// // A second of ticks, caught up 10 ms at a time.
    /// for counted in (10..=1000).step_by(10) {
    ///     let sent = ep.catch_up(&mut ex, &mut servos, &mut done, counted, &mut |blk: &[u8]| {
    ///         bytes += blk.len();
    ///         Ok::<(), core::convert::Infallible>(())
    ///     });
    ///     assert_eq!(sent, Ok(()));
    /// }
    /// assert_eq!(bytes, 1200 + 100 * 2);
    /// // The host asks for ten a second: a fifth of the traffic.
    /// ex.handle(&servoease::proto::link::Message::Report(100), &mut |_| {});
    /// bytes = 0;
    /// for counted in (1010..=2000).step_by(10) {
    ///     let sent = ep.catch_up(&mut ex, &mut servos, &mut done, counted, &mut |blk: &[u8]| {
    ///         bytes += blk.len();
    ///         Ok::<(), core::convert::Infallible>(())
    ///     });
    ///     assert_eq!(sent, Ok(()));
    /// }
    /// assert_eq!(bytes, (1200 + 100 * 2) / 5);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`Endpoint::receive`], for the status block. A tick whose PWM
    /// fails is counted in [`Endpoint::tick_errors`], and `done` moves on
    /// past it all the same (the motion's clock does not wait for a
    /// servo).
    pub fn catch_up<E: Engine, const Q: usize, const O: usize, P: SetDutyCycle, W>(
        &mut self,
        ex: &mut Executor<E, Q, O>,
        servos: &mut [PwmServo<P>; O],
        done: &mut u32,
        counted: u32,
        send: &mut impl FnMut(&[u8]) -> Result<(), W>,
    ) -> Result<(), W> {
        let every = ex.report_every();
        let mut due = false;
        while *done != counted {
            if ex.tick(servos).is_err() {
                self.tick_errors = self.tick_errors.saturating_add(1);
            }
            *done = done.wrapping_add(1);
            due |= every > 0 && done.is_multiple_of(every);
        }
        if due {
            self.send(&[Message::Status(ex.status())], send)
        } else {
            Ok(())
        }
    }

    /// One block of `messages` (as many as fit), acking what came in.
    ///
    /// # Errors
    /// What `send` returned (counted in [`Endpoint::send_errors`]).
    pub fn send<W>(
        &mut self,
        messages: &[Message],
        send: &mut impl FnMut(&[u8]) -> Result<(), W>,
    ) -> Result<(), W> {
        let mut payload = [0u8; link::MAX_PAYLOAD];
        let mut n = 0;
        for m in messages {
            if let Some(rest) = payload.get_mut(n..)
                && let Ok(k) = link::encode_messages(core::slice::from_ref(m), rest)
            {
                n += k;
            }
        }
        let mut out = [0u8; link::MAX_BLOCK];
        let Ok(len) = link::encode_block(self.expect, payload.get(..n).unwrap_or(&[]), &mut out)
        else {
            return Ok(());
        };
        let sent = send(out.get(..len).unwrap_or(&[]));
        if sent.is_err() {
            self.send_errors = self.send_errors.saturating_add(1);
        }
        sent
    }
}
