//! The executor against closed forms and the link's bytes: timing to the
//! tick, every message's effect, faults, pace, the endpoint's acks.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod tests;`), where the
//! crate links `std` and may unwrap; the library itself stays `no_std`
//! and panic-free.

use super::*;
use crate::proto::Decoder as _;
use crate::proto::link::{
    self, BlockDecoder, Fault, FaultCode, Message, OnStop, OutputConfig, Pace, Segment, Shape,
    Status, Target, Word, fold_tick,
};
use crate::servo::PwmServo;
use core::convert::Infallible;
use embedded_hal::pwm::ErrorType;
use embedded_hal::pwm::SetDutyCycle;
use std::boxed::Box;
use std::vec::Vec as StdVec;

/// Keeps the last duty.
#[derive(Debug, Default)]
struct Pwm(u16);

impl ErrorType for Pwm {
    type Error = core::convert::Infallible;
}

impl SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        20_000
    }
    fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> {
        self.0 = d;
        Ok(())
    }
}

fn servos<const O: usize>() -> [PwmServo<Pwm>; O] {
    core::array::from_fn(|_| PwmServo::new(Pwm(0), 500, 2500).unwrap())
}

fn f(x: f32) -> Word {
    Word::of_f32(x)
}

fn config(output: u8) -> Message {
    config_in(output, &|x| f(x as f32))
}

/// `output` calibrated −90..90 onto 1000..2000 µs, home 0, no limits, in
/// an engine's words (`word`).
fn config_in(output: u8, word: &dyn Fn(f64) -> Word) -> Message {
    Message::Configure(OutputConfig {
        output,
        user_min: word(-90.0),
        user_max: word(90.0),
        out_min: 1000,
        out_max: 2000,
        offset: 0,
        home: word(0.0),
        max_velocity: Word::ZERO,
        max_acceleration: Word::ZERO,
        max_jerk: Word::ZERO,
    })
}

fn seg(id: u16, start: u32, duration: u32, shape: Shape, moves: &[(u8, f32, f32)]) -> Message {
    Message::Segment(Segment {
        id,
        start,
        duration,
        targets: moves
            .iter()
            .map(|&(output, a, b)| Target {
                output,
                shape,
                from: f(a),
                to: f(b),
            })
            .collect(),
        more: false,
        continued: false,
    })
}

fn run<const Q: usize, const O: usize>(
    ex: &mut Executor<F32Engine, Q, O>,
    ticks: u32,
) -> StdVec<[u16; O]> {
    let mut s = servos::<O>();
    (0..ticks).map(|_| ex.tick(&mut s).unwrap()).collect()
}

/// The duty for `deg` through the test calibration: 1000 + (deg + 90)/180
/// · 1000 µs, of a 20 000 µs period at a max duty of 20 000.
fn duty(deg: f64) -> u16 {
    (1000.0 + (deg + 90.0) / 180.0 * 1000.0).round() as u16
}

#[test]
fn segments_run_on_the_mcu_clock_and_a_dry_queue_holds() {
    let mut ex = Executor::<F32Engine, 8, 2>::new(1000);
    let mut faults = StdVec::new();
    let mut r = |m| faults.push(m);
    for m in [
        config(0),
        config(1),
        seg(
            1,
            100,
            1000,
            Shape::Sine,
            &[(0, 0.0, 90.0), (1, 0.0, -45.0)],
        ),
        seg(2, 1100, 500, Shape::Linear, &[(0, 90.0, 0.0)]),
        // A queue ends at rest (a linear piece last would be an underrun
        // to come: the host ends a stream so).
        seg(3, 1600, 1, Shape::Dwell, &[(0, 0.0, 0.0)]),
    ] {
        ex.handle(&m, &mut r);
    }
    assert!(faults.is_empty(), "{faults:?}");
    let d = run(&mut ex, 3000);
    // At home (0°) from the Configure on, before the first segment.
    assert_eq!(d[0], [duty(0.0), duty(0.0)]);
    assert_eq!(d[99], [duty(0.0), duty(0.0)]);
    assert_eq!(d[100], [duty(0.0), duty(0.0)]);
    // Halfway through the sine move: half the travel, to the µs.
    assert_eq!(d[600], [duty(45.0), duty(-22.5)]);
    for k in 100..1100 {
        // The closed form, rounded as the calibration rounds.
        let s = (1.0 - (core::f64::consts::PI * f64::from(k - 100) / 1000.0).cos()) / 2.0;
        let want = duty(90.0 * s);
        assert!(
            d[k as usize][0].abs_diff(want) <= 1,
            "tick {k}: {} {want}",
            d[k as usize][0]
        );
    }
    // The second segment moves output 0 alone; output 1 holds.
    assert_eq!(d[1100], [duty(90.0), duty(-45.0)]);
    assert_eq!(d[1350], [duty(45.0), duty(-45.0)]);
    // Dry queue: both hold, forever.
    assert!(d[1600..].iter().all(|&x| x == [duty(0.0), duty(-45.0)]));
    let st = ex.status();
    assert_eq!(st.executed, 2900);
    assert_eq!(st.fold, d[100..].iter().fold(0, |f, x| fold_tick(f, x)));
    assert_eq!(st.depth, 0);
    assert_eq!(st.active, Status::IDLE);
}

#[test]
fn a_hold_stops_the_motion_clock_and_resume_continues_it() {
    let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
    let mut r = |_| {};
    ex.handle(&config(0), &mut r);
    ex.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
    let a = run(&mut ex, 400);
    ex.handle(&Message::Hold, &mut r);
    let held = run(&mut ex, 300);
    assert!(held.iter().all(|&x| x == held[0]));
    assert_eq!(ex.now(), 400);
    ex.handle(&Message::Resume, &mut r);
    let b = run(&mut ex, 700);
    // The same motion as without the hold, 300 ticks later.
    let mut plain = Executor::<F32Engine, 8, 1>::new(1000);
    plain.handle(&config(0), &mut r);
    plain.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
    let want = run(&mut plain, 1100);
    assert_eq!(a[..], want[..400]);
    assert_eq!(b[..], want[400..]);
}

/// The smoothstep pace of a change over `ticks` ticks, independently:
/// in f64, after `k` of them.
fn smooth_pace(from: f64, to: f64, ticks: u32, k: u32) -> f64 {
    let x = f64::from(k.min(ticks)) / f64::from(ticks);
    from + (to - from) * (3.0 * x * x - 2.0 * x * x * x)
}

#[test]
fn a_pace_change_slows_the_motion_smoothly_to_rest_and_back() {
    let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
    let mut faults = StdVec::new();
    let mut r = |m| faults.push(m);
    ex.handle(&config(0), &mut r);
    // 0.09° a tick for 2000 ticks, and the end.
    ex.handle(&seg(1, 0, 2000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
    ex.handle(&seg(2, 2000, 1, Shape::Dwell, &[(0, 90.0, 90.0)]), &mut r);
    ex.handle(
        &Message::Pace(Pace {
            at: 500,
            ticks: 200,
            to: 0,
        }),
        &mut r,
    );
    let mut servo = servos::<1>();
    let mut pos = StdVec::new();
    let mut clock = StdVec::new();
    let mut flags = StdVec::new();
    for w in 0..3000u32 {
        if w == 1200 {
            // Resume from where it stands, at once.
            let at = ex.wall();
            ex.handle(
                &Message::Pace(Pace {
                    at,
                    ticks: 200,
                    to: Pace::FULL,
                }),
                &mut r,
            );
        }
        ex.tick(&mut servo).unwrap();
        pos.push(f64::from(ex.outputs[0].pos.unwrap().to_f32()));
        clock.push(f64::from(ex.now()) + f64::from(ex.frac) / 65536.0);
        flags.push(ex.status().flags);
    }
    assert!(faults.is_empty(), "{faults:?}");
    // The motion clock against the pace integrated in f64 (the MCU's
    // pace is rounded down to 1/65536 each tick): full speed to tick
    // 500, the change down over 200 ticks, still, the change up from
    // wall tick 1200.
    let mut model = 0.0f64;
    let mut pace = 1.0f64;
    let (mut down, mut up) = (0u32, 0u32);
    for w in 0..3000u32 {
        if w + 1 >= 500 && down < 200 {
            down += 1;
            pace = smooth_pace(1.0, 0.0, 200, down);
        }
        if w >= 1200 && up < 200 {
            up += 1;
            pace = smooth_pace(0.0, 1.0, 200, up);
        }
        model += pace;
        assert!(
            (clock[w as usize] - model).abs() < 1e-2,
            "wall {w}: {} vs {model}",
            clock[w as usize]
        );
    }
    // A smoothstep down loses half its length: rest at about 500 + 100.
    // (It starts as the wall clock reaches 500, the motion clock at
    // 499, and the discrete sum of the smoothstep is 99.5.)
    assert!((clock[1100] - 598.5).abs() < 0.01, "{}", clock[1100]);
    // Positions never go back, never faster than the plan, change
    // their speed by at most 1.5/200 of it a tick, stand still while
    // held, and reach the end.
    let step = 180.0 / 2000.0;
    let (mut worst_speed, mut worst_change) = (0.0f64, 0.0f64);
    // (A linear segment stops dead at its end: windows before it.)
    for w in pos.windows(3).filter(|w| w[2] < 90.0) {
        let (v0, v1) = (w[1] - w[0], w[2] - w[1]);
        assert!(v1 >= -1e-5, "{w:?}");
        worst_speed = worst_speed.max(v1);
        worst_change = worst_change.max((v1 - v0).abs());
    }
    assert!(worst_speed <= step * 1.0001 + 2e-5, "{worst_speed}");
    assert!(
        worst_change <= step * 1.5 / 200.0 * 1.01 + 3e-5,
        "{worst_change}"
    );
    assert!(pos[800..1200].iter().all(|&p| p == pos[800]));
    assert_eq!(pos[2999], 90.0);
    // Slowed from the change's start to the end of the resume.
    assert_eq!(flags[400] & Status::SLOWED, 0);
    assert_ne!(flags[900] & Status::SLOWED, 0);
    assert_eq!(flags[1500] & Status::SLOWED, 0);
    // The wall clock counted every tick.
    let mut clock_reply = None;
    ex.handle(&Message::GetClock, &mut |m| clock_reply = Some(m));
    assert_eq!(clock_reply, Some(Message::Clock(3000)));
}

#[test]
fn a_bad_pace_is_refused_and_stop_runs_at_full_pace() {
    let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    for bad in [
        Pace {
            at: 0,
            ticks: 0,
            to: 0,
        },
        Pace {
            at: 0,
            ticks: 10,
            to: Pace::FULL + 1,
        },
    ] {
        ex.handle(&Message::Pace(bad), &mut r);
    }
    assert_eq!(got.len(), 2);
    assert!(got.iter().all(|m| matches!(
        m,
        Message::Fault(Fault {
            code: FaultCode::BadMessage,
            ..
        })
    )));
    ex.handle(
        &Message::Pace(Pace {
            at: 0,
            ticks: 10,
            to: 0,
        }),
        &mut |_| {},
    );
    let _ = run(&mut ex, 20);
    assert_eq!(ex.pace(), 0);
    ex.handle(&Message::Stop(OnStop::Hold), &mut |_| {});
    assert_eq!(ex.pace(), Pace::FULL);
}

#[cfg(feature = "fixed")]
#[test]
fn the_fixed_engine_paces_the_same_way() {
    let mut ex = Executor::<FixedEngine, 8, 1>::new(500);
    let q = |x: f64| Word::from_bits(((x * 65536.0).round() as i32) as u32);
    ex.handle(
        &Message::Configure(OutputConfig {
            output: 0,
            user_min: q(-90.0),
            user_max: q(90.0),
            out_min: 1000,
            out_max: 2000,
            offset: 0,
            home: q(0.0),
            max_velocity: Word::ZERO,
            max_acceleration: Word::ZERO,
            max_jerk: Word::ZERO,
        }),
        &mut |_| {},
    );
    let targets = [Target {
        output: 0,
        shape: Shape::Linear,
        from: q(-90.0),
        to: q(90.0),
    }]
    .into_iter()
    .collect();
    ex.handle(
        &Message::Segment(Segment {
            id: 1,
            start: 0,
            duration: 1000,
            targets,
            more: false,
            continued: false,
        }),
        &mut |_| {},
    );
    let end = [Target {
        output: 0,
        shape: Shape::Dwell,
        from: q(90.0),
        to: q(90.0),
    }]
    .into_iter()
    .collect();
    ex.handle(
        &Message::Segment(Segment {
            id: 2,
            start: 1000,
            duration: 1,
            targets: end,
            more: false,
            continued: false,
        }),
        &mut |_| {},
    );
    ex.handle(
        &Message::Pace(Pace {
            at: 300,
            ticks: 100,
            to: 0,
        }),
        &mut |_| {},
    );
    let mut servo = servos::<1>();
    let mut pos = StdVec::new();
    for w in 0..2000u32 {
        if w == 700 {
            let at = ex.wall();
            ex.handle(
                &Message::Pace(Pace {
                    at,
                    ticks: 100,
                    to: Pace::FULL,
                }),
                &mut |_| {},
            );
        }
        ex.tick(&mut servo).unwrap();
        pos.push(f64::from(ex.outputs[0].pos.unwrap().raw()) / 65536.0);
    }
    let step = 180.0 / 1000.0;
    // (A linear segment stops dead at its end: windows before it.)
    for w in pos.windows(3).filter(|w| w[2] < 90.0) {
        let (v0, v1) = (w[1] - w[0], w[2] - w[1]);
        // I16F16 time steps a tick by 131 or 132 of its units at
        // 500 Hz, and a fraction of a tick rounds to a unit: steps
        // differ by up to 4 % of the plan's beside the pace's 1.5 %.
        assert!(v1 >= -1e-4 && v1 <= step * 1.02, "{w:?}");
        assert!((v1 - v0).abs() <= step * (1.5 / 100.0 + 0.04), "{w:?}");
    }
    assert!(pos[500..700].iter().all(|&p| p == pos[500]));
    assert_eq!(pos[1999], 90.0);
}

#[test]
fn faults_are_reported_and_nothing_is_half_done() {
    let mut ex = Executor::<F32Engine, 2, 2>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&config(0), &mut r);
    // Output 1 is not calibrated; 5 does not exist; zero duration.
    ex.handle(&seg(1, 10, 10, Shape::Sine, &[(1, 0.0, 1.0)]), &mut r);
    ex.handle(&seg(2, 10, 10, Shape::Sine, &[(5, 0.0, 1.0)]), &mut r);
    ex.handle(&seg(3, 10, 0, Shape::Sine, &[(0, 0.0, 1.0)]), &mut r);
    // Bad shape parameters (k1 > k2).
    let pw = Shape::PiecewiseSine {
        k1: f(0.8),
        k2: f(0.2),
    };
    ex.handle(&seg(4, 10, 10, pw, &[(0, 0.0, 1.0)]), &mut r);
    // Two good ones fill the queue; the third is refused; an
    // overlapping one too.
    ex.handle(&seg(5, 10, 10, Shape::Sine, &[(0, 0.0, 1.0)]), &mut r);
    ex.handle(&seg(6, 15, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
    ex.handle(&seg(7, 20, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
    ex.handle(&seg(8, 30, 10, Shape::Sine, &[(0, 1.0, 2.0)]), &mut r);
    let codes: StdVec<(FaultCode, u16)> = got
        .iter()
        .map(|m| match m {
            Message::Fault(f) => (f.code, f.segment),
            other => panic!("{other:?}"),
        })
        .collect();
    use FaultCode::*;
    assert_eq!(
        codes,
        [
            (BadSegment, 1),
            (BadSegment, 2),
            (BadSegment, 3),
            (BadSegment, 4),
            (BadSegment, 6),
            (QueueFull, 8)
        ]
    );
    // A late segment runs whole from its start, the motion clock set back
    // to it, reported with the wall tick that took it (the wall clock runs
    // on through a hold; the motion clock stood still for 20 ticks of it).
    let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&config(0), &mut r);
    run(&mut ex, 30);
    ex.handle(&Message::Hold, &mut r);
    run(&mut ex, 20);
    ex.handle(&Message::Resume, &mut r);
    run(&mut ex, 20);
    assert_eq!((ex.now(), ex.wall()), (50, 70));
    ex.handle(&seg(9, 40, 100, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
    assert_eq!(
        got,
        [Message::Fault(Fault {
            code: LateSegment,
            segment: 9,
            detail: 70
        })]
    );
    // Every status repeats it, counted, until the next late one.
    let late = |count, segment, wall| {
        Some(crate::proto::link::LateTake {
            count,
            segment,
            wall,
        })
    };
    assert_eq!(ex.status().late, late(1, 9, 70));
    assert_eq!((ex.now(), ex.shifts().late), (40, 10));
    // A linear piece starts moving: from rest, along a ramp.
    assert_eq!(ex.pace(), 0);
    let d = run(&mut ex, 1);
    assert_eq!(d[0], [duty(-90.0)]);
    assert_eq!(ex.status().late, late(1, 9, 70));
    ex.handle(
        &Message::Pace(Pace {
            at: 5,
            ticks: 10,
            to: Pace::FULL,
        }),
        &mut |_m| {},
    );
    assert_eq!(ex.status().late, late(2, 0, 71));
}

#[test]
fn stop_holds_switches_off_or_goes_home() {
    for (action, want) in [
        (OnStop::Hold, [duty(45.0)]),
        (OnStop::Off, [0]),
        (OnStop::Home, [duty(0.0)]),
    ] {
        let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
        let mut r = |_| {};
        ex.handle(&config(0), &mut r);
        ex.handle(&seg(1, 0, 1000, Shape::Linear, &[(0, -90.0, 90.0)]), &mut r);
        // Ticks 0 to 750: the last at 45°.
        run(&mut ex, 751);
        ex.handle(&Message::Stop(action), &mut r);
        let d = run(&mut ex, 1500);
        assert_eq!(*d.last().unwrap(), want, "{action:?}");
        // Home is a smooth move: no step over 5 µs a tick.
        assert!(
            d.windows(2)
                .all(|w| w[0][0].abs_diff(w[1][0]) <= 5 || want == [0]),
            "{action:?}"
        );
        assert_ne!(ex.status().flags & Status::STOPPED, 0);
    }
}

/// Encodes `msgs` as block `seq`.
fn block(seq: u8, msgs: &[Message]) -> StdVec<u8> {
    let mut p = [0u8; link::MAX_PAYLOAD];
    let n = link::encode_messages(msgs, &mut p).unwrap();
    let mut out = [0u8; link::MAX_BLOCK];
    let len = link::encode_block(seq, &p[..n], &mut out).unwrap();
    out[..len].to_vec()
}

/// What the endpoint sends back for `bytes`: each block's sequence
/// field and messages.
fn exchange(
    ep: &mut Endpoint,
    ex: &mut Executor<F32Engine, 8, 1>,
    bytes: &[u8],
) -> StdVec<(u8, StdVec<Message>)> {
    let mut sent = StdVec::new();
    for &b in bytes {
        let taken = ep.receive(b, ex, &mut |blk: &[u8]| {
            sent.extend_from_slice(blk);
            Ok::<(), Infallible>(())
        });
        assert_eq!(taken, Ok(()));
    }
    let mut d = BlockDecoder::new();
    let mut out = StdVec::new();
    d.feed(&sent, |r| {
        let b = r.unwrap();
        out.push((
            b.seq,
            link::messages(&b.payload).map(Result::unwrap).collect(),
        ));
    });
    out
}

#[test]
fn a_send_that_fails_is_returned_counted_and_the_next_block_still_taken() {
    // A UART that refuses the first write: receive says so, the endpoint
    // counts it, and the next block (the host's resend of the lost ack's
    // block is a repeat, acked again) still goes through.
    let mut ep = Endpoint::new();
    let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
    let (mut fail, mut sent) = (true, StdVec::new());
    let mut uart = |blk: &[u8]| {
        if core::mem::take(&mut fail) {
            return Err("tx full");
        }
        sent.extend_from_slice(blk);
        Ok(())
    };
    let first = block(0, &[Message::GetClock]);
    let results: StdVec<_> = first
        .iter()
        .map(|&b| ep.receive(b, &mut ex, &mut uart))
        .collect();
    assert_eq!(
        results.last(),
        Some(&Err("tx full")),
        "the byte that ends the block"
    );
    assert!(results.iter().rev().skip(1).all(Result::is_ok));
    assert_eq!(ep.send_errors(), 1);
    // The host sends block 0 again: a repeat now, answered with an ack of
    // 1 (the block was taken); then block 1 as usual.
    for &b in first.iter().chain(&block(1, &[Message::GetClock])) {
        assert_eq!(ep.receive(b, &mut ex, &mut uart), Ok(()));
    }
    assert_eq!(ep.send_errors(), 1);
    let mut seqs = StdVec::new();
    BlockDecoder::new().feed(&sent, |r| seqs.push(r.map(|b| b.seq)));
    assert_eq!(seqs, [Ok(1), Ok(2)]);
}

#[test]
fn the_endpoint_acks_in_order_and_naks_the_rest() {
    let mut ep = Endpoint::new();
    let mut ex = Executor::<F32Engine, 8, 1>::new(1000);
    // Block 0 answered and acked with 1.
    let got = exchange(&mut ep, &mut ex, &block(0, &[Message::GetClock]));
    assert_eq!(got, [(1, std::vec![Message::Clock(0)])]);
    // Block 0 again (a retransmit whose ack was lost): not carried out
    // twice, acked with 1.
    let got = exchange(&mut ep, &mut ex, &block(0, &[config(0)]));
    assert_eq!(got, [(1, std::vec![])]);
    // Block 2 before 1: a nak (1 again), nothing done.
    let got = exchange(&mut ep, &mut ex, &block(2, &[Message::GetClock]));
    assert_eq!(got, [(1, std::vec![])]);
    // Damage: one nak; then block 1 is carried out.
    let mut bad = block(1, &[Message::GetClock]);
    bad[2] ^= 0xFF;
    let got = exchange(&mut ep, &mut ex, &bad);
    assert_eq!(got, [(1, std::vec![])]);
    let got = exchange(&mut ep, &mut ex, &block(1, &[Message::Identify]));
    assert_eq!(got, [(2, std::vec![Message::Identity(ex.identity())])]);
    // Sequence numbers wrap at 16.
    for seq in 2..20u8 {
        let got = exchange(&mut ep, &mut ex, &block(seq & 15, &[Message::GetClock]));
        assert_eq!(got, [((seq + 1) & 15, std::vec![Message::Clock(0)])]);
    }
}

#[cfg(feature = "fixed")]
#[test]
fn the_fixed_engine_sets_the_duties_of_the_f32_one_within_a_microsecond() {
    let q = |x: f32| Word::of_fixed(crate::fixed::I16F16::from_num(x));
    let msgs = |w: &dyn Fn(f32) -> Word| {
        let cfg = Message::Configure(OutputConfig {
            output: 0,
            user_min: w(-90.0),
            user_max: w(90.0),
            out_min: 1000,
            out_max: 2000,
            offset: 5,
            home: w(0.0),
            max_velocity: Word::ZERO,
            max_acceleration: Word::ZERO,
            max_jerk: Word::ZERO,
        });
        let targets = [Target {
            output: 0,
            shape: Shape::SineAccel {
                t1: w(0.25),
                t2: w(0.75),
            },
            from: w(-30.0),
            to: w(60.0),
        }]
        .into_iter()
        .collect();
        let s = Segment {
            id: 1,
            start: 5,
            duration: 777,
            targets,
            more: false,
            continued: false,
        };
        [cfg, Message::Segment(s)]
    };
    let mut a = Executor::<F32Engine, 4, 1>::new(500);
    let mut b = Executor::<FixedEngine, 4, 1>::new(500);
    let mut r = |_| {};
    for m in msgs(&Word::of_f32) {
        a.handle(&m, &mut r);
    }
    for m in msgs(&q) {
        b.handle(&m, &mut r);
    }
    let (mut sa, mut sb) = (servos::<1>(), servos::<1>());
    for k in 0..900 {
        let (x, y) = (a.tick(&mut sa).unwrap(), b.tick(&mut sb).unwrap());
        assert!(x[0].abs_diff(y[0]) <= 1, "tick {k}: {x:?} {y:?}");
    }
    assert_eq!(a.status().duties, b.status().duties);
}

#[test]
fn catching_up_sends_one_status_for_however_many_ticks() {
    let statuses = |steps: &[u32]| {
        let (mut ep, mut ex) = (Endpoint::new(), Executor::<F32Engine, 8, 1>::new(1000));
        let mut s = servos::<1>();
        let (mut done, mut sent) = (0u32, StdVec::new());
        for &counted in steps {
            let sent_ok = ep.catch_up(&mut ex, &mut s, &mut done, counted, &mut |blk: &[u8]| {
                sent.extend_from_slice(blk);
                Ok::<(), Infallible>(())
            });
            assert_eq!(sent_ok, Ok(()));
        }
        let mut out = StdVec::new();
        BlockDecoder::new().feed(&sent, |r| {
            for m in link::messages(&r.unwrap().payload) {
                if let Ok(Message::Status(st)) = m {
                    out.push(st.ticks);
                }
            }
        });
        out
    };
    // One tick at a time: a status every 20 (50 Hz at 1 kHz).
    let one_by_one: StdVec<u32> = (1..=100).collect();
    assert_eq!(statuses(&one_by_one), [20, 40, 60, 80, 100]);
    // Held up for 95 ticks, then 5 more: one for the 95 (the latest state,
    // its count covering all of them), then none until the next 20th.
    assert_eq!(statuses(&[95, 100]), [95, 100]);
    assert_eq!(statuses(&[95, 99]), [95]);
    // Fewer than 20 and no twentieth crossed: none.
    assert_eq!(statuses(&[19]), StdVec::<u32>::new());
}

#[test]
fn configure_drives_an_output_home_unless_it_is_already_driven() {
    let at_home = |home: f32| {
        Message::Configure(OutputConfig {
            home: f(home),
            ..match config(0) {
                Message::Configure(c) => c,
                _ => unreachable!(),
            }
        })
    };
    let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
    let mut r = |_m: Message| {};
    // Unconfigured: limp.
    assert_eq!(run(&mut ex, 1)[0], [0]);
    ex.handle(&at_home(30.0), &mut r);
    assert_eq!(run(&mut ex, 1)[0], [duty(30.0)]);
    // A move, then a new calibration mid-way: it stays where it is.
    ex.handle(
        &seg(1, ex.now(), 100, Shape::Linear, &[(0, 30.0, 60.0)]),
        &mut r,
    );
    let d = run(&mut ex, 50);
    ex.handle(&at_home(-60.0), &mut r);
    let next = run(&mut ex, 1)[0];
    assert!(
        next[0].abs_diff(d[49][0]) <= 2,
        "{next:?} after {:?}",
        d[49]
    );
    // Switched off, then configured again: home once more.
    run(&mut ex, 100);
    ex.handle(&Message::Stop(OnStop::Off), &mut r);
    assert_eq!(run(&mut ex, 1)[0], [0]);
    ex.handle(&at_home(-60.0), &mut r);
    assert_eq!(run(&mut ex, 1)[0], [duty(-60.0)]);
}

/// Eight outputs, each along its own shape (an S-curve, time-optimal
/// shapes, eases, a dwell): too long for a block, so sent as its two
/// parts. Every tick each output is its f64 ease's position (f32 within
/// 10⁻³°, fixed point within 10⁻²°), on both engines.
fn own_shapes<E: Engine>(
    word: &dyn Fn(f64) -> Word,
    back: &dyn Fn(Word) -> f64,
    tol: f64,
) -> Result<(), crate::Error> {
    use crate::{ConstAccel, Ease, PiecewiseSine, SCurveEase, Sine, SineAccel};
    let shapes: [(Shape, Box<dyn Ease<f64>>); 8] = [
        (
            Shape::SCurve {
                ramp: word(0.125),
                hold: word(0.125),
            },
            Box::new(SCurveEase::new(0.125, 0.125)?),
        ),
        (
            Shape::SCurve {
                ramp: word(0.0625),
                hold: word(0.0),
            },
            Box::new(SCurveEase::new(0.0625, 0.0)?),
        ),
        (
            Shape::ConstAccel {
                t1: word(0.25),
                t2: word(0.5),
            },
            Box::new(ConstAccel::new(0.25, 0.5)?),
        ),
        (
            Shape::SineAccel {
                t1: word(0.375),
                t2: word(0.75),
            },
            Box::new(SineAccel::new(0.375, 0.75)?),
        ),
        (
            Shape::PiecewiseSine {
                k1: word(0.25),
                k2: word(0.625),
            },
            Box::new(PiecewiseSine::new(0.25, 0.625)?),
        ),
        (Shape::Sine, Box::new(Sine)),
        (Shape::Cubic, Box::new(crate::Cubic)),
        (Shape::Dwell, Box::new(crate::Linear)),
    ];
    let ends = |o: usize| (-60.0 + 10.0 * o as f64, 70.0 - 15.0 * o as f64);
    let mut ex = Executor::<E, 4, 8>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    for o in 0..8 {
        ex.handle(&config_in(o, word), &mut r);
    }
    let (start, duration) = (10u32, 1500u32);
    let seg = Segment {
        id: 3,
        start,
        duration,
        targets: shapes
            .iter()
            .enumerate()
            .map(|(o, (shape, _))| Target {
                output: o as u8,
                shape: *shape,
                from: word(ends(o).0),
                to: word(ends(o).1),
            })
            .collect(),
        more: false,
        continued: false,
    };
    let parts: StdVec<Segment> = seg.parts(0).collect();
    assert_eq!(parts.len(), 2);
    for p in &parts {
        let m = Message::Segment(p.clone());
        assert!(link::encoded_len(&m) <= link::MAX_PAYLOAD);
        // Through the bytes, as the MCU takes it.
        let mut buf = [0u8; link::MAX_PAYLOAD];
        let n = link::encode_messages(core::slice::from_ref(&m), &mut buf);
        let bytes = buf.get(..n.unwrap_or(0)).unwrap_or_default();
        let taken: StdVec<_> = link::messages(bytes).collect();
        assert_eq!(taken, [Ok(m.clone())]);
        assert_eq!(ex.status().depth, 0, "queued before its last part");
        ex.handle(&m, &mut r);
    }
    assert!(got.is_empty(), "{got:?}");
    assert_eq!(ex.status().depth, 1);
    let mut s = servos::<8>();
    let mut worst = 0.0f64;
    for k in 0..duration + 20 {
        let now = ex.now();
        let Ok(_) = ex.tick(&mut s);
        for (o, (_, ease)) in shapes.iter().enumerate() {
            let (a, b) = ends(o);
            let u = (f64::from(now) - f64::from(start)) / f64::from(duration);
            let want = if o == 7 {
                // A dwell holds at its end.
                if now >= start { b } else { 0.0 }
            } else if now < start {
                0.0
            } else {
                a + (b - a) * ease.eval(u.clamp(0.0, 1.0)).pos
            };
            let pos = ex.position(o).map_or(f64::NAN, back);
            worst = worst.max((pos - want).abs());
            assert!(
                (pos - want).abs() <= tol,
                "tick {k}, output {o}: {pos} {want}"
            );
        }
    }
    std::println!("worst {worst:e}");
    Ok(())
}

/// A number's `I16F16` word (0 for one out of its range: no test's).
#[cfg(feature = "fixed")]
fn q16_word(x: f64) -> Word {
    crate::fixed::to_fixed(x).map_or(Word::ZERO, Word::of_fixed)
}

#[test]
fn f32_every_output_moves_along_its_own_shape() -> Result<(), crate::Error> {
    own_shapes::<F32Engine>(
        &|x| Word::of_f32(x as f32),
        &|w| f64::from(w.to_f32()),
        1e-3,
    )
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_every_output_moves_along_its_own_shape() -> Result<(), crate::Error> {
    own_shapes::<FixedEngine>(&q16_word, &|w| f64::from(w.raw()) / 65536.0, 1e-2)
}

#[test]
fn a_part_out_of_turn_is_refused_with_the_segment_it_interrupts() {
    let mut ex = Executor::<F32Engine, 4, 2>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&config(0), &mut r);
    ex.handle(&config(1), &mut r);
    let t = |o: u8| Target {
        output: o,
        shape: Shape::Sine,
        from: f(0.0),
        to: f(10.0),
    };
    let part = |id, targets: &[u8], more, continued| {
        Message::Segment(Segment {
            id,
            start: 100,
            duration: 100,
            targets: targets.iter().map(|&o| t(o)).collect(),
            more,
            continued,
        })
    };
    // 5's first part, then a whole 6: 5 is refused, 6 queued; 5's last
    // part, continuing nothing, is refused too.
    ex.handle(&part(5, &[0], true, false), &mut r);
    ex.handle(&part(6, &[0, 1], false, false), &mut r);
    ex.handle(&part(5, &[1], false, true), &mut r);
    let faults: StdVec<(FaultCode, u16)> = got
        .iter()
        .filter_map(|m| match m {
            Message::Fault(f) => Some((f.code, f.segment)),
            _ => None,
        })
        .collect();
    assert_eq!(
        faults,
        [(FaultCode::BadSegment, 5), (FaultCode::BadSegment, 5)]
    );
    assert_eq!(ex.status().depth, 1);
    // A part continuing another id (or start) does not join it either.
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&part(7, &[0], true, false), &mut r);
    ex.handle(&part(8, &[1], false, true), &mut r);
    assert_eq!(got.len(), 2, "{got:?}");
    assert_eq!(ex.status().depth, 1);
    // A Hermite piece beside an eased output: refused (a path's pieces
    // end moving; an ease ends at rest: one segment cannot be both).
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    let mixed = Segment {
        id: 9,
        start: 300,
        duration: 50,
        targets: [
            t(0),
            Target {
                output: 1,
                shape: Shape::Hermite {
                    start: f(1.0),
                    end: f(1.0),
                },
                from: f(0.0),
                to: f(1.0),
            },
        ]
        .into_iter()
        .collect(),
        more: false,
        continued: false,
    };
    ex.handle(&Message::Segment(mixed), &mut r);
    assert!(
        matches!(
            got[..],
            [Message::Fault(Fault {
                code: FaultCode::BadSegment,
                segment: 9,
                ..
            })]
        ),
        "{got:?}"
    );
}

/// A sine ease cut into 40 Hermite pieces (its positions and velocities
/// at the cuts): every tick within 10⁻³° of it in f32 (10⁻²° fixed),
/// each piece the cubic of its ends, and the motion C1 (its velocity
/// from one tick to the next changes by less than a tick's worth of the
/// sine's acceleration across every cut).
fn hermite_pieces<E: Engine>(word: &dyn Fn(f64) -> Word, back: &dyn Fn(Word) -> f64, tol: f64) {
    let (ulp, hermite) = curve_pieces::<E>(word, back, tol, true);
    let (_, linear) = curve_pieces::<E>(word, back, f64::INFINITY, false);
    // The sine ease's own second difference is amp·(π/T)²/2/hz² at most,
    // 3.0·10⁻⁴° here; linear pieces step the velocity at every corner by
    // about that times the piece's ticks.
    let peak = 60.0 * (std::f64::consts::PI).powi(2) / 2.0 / 1e6;
    assert!(
        hermite <= peak * 1.1 + 4.0 * ulp,
        "{hermite} against {peak}"
    );
    assert!(linear > 10.0 * peak, "linear pieces: {linear}");
}

/// [`hermite_pieces`]' run, of Hermite pieces or linear ones: the
/// position's resolution and the greatest second difference.
fn curve_pieces<E: Engine>(
    word: &dyn Fn(f64) -> Word,
    back: &dyn Fn(Word) -> f64,
    tol: f64,
    hermite: bool,
) -> (f64, f64) {
    use std::f64::consts::PI;
    let hz = 1000u32;
    let (amp, len, n) = (60.0, 25u32, 40u32);
    let total = f64::from(len * n) / f64::from(hz);
    let pos = |t: f64| amp * (1.0 - (PI * t / total).cos()) / 2.0;
    let vel = |t: f64| amp * PI / total * (PI * t / total).sin() / 2.0;
    let mut ex = Executor::<E, 64, 1>::new(hz);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&config_in(0, word), &mut r);
    let piece_s = f64::from(len) / f64::from(hz);
    for k in 0..n {
        let (a, b) = (f64::from(k) * piece_s, f64::from(k + 1) * piece_s);
        let shape = if hermite {
            Shape::Hermite {
                start: word(vel(a) * piece_s),
                end: word(vel(b) * piece_s),
            }
        } else {
            Shape::Linear
        };
        let t = Target {
            output: 0,
            shape,
            from: word(pos(a)),
            to: word(pos(b)),
        };
        let s = Segment {
            id: k as u16 + 1,
            start: k * len,
            duration: len,
            targets: [t].into_iter().collect(),
            more: false,
            continued: false,
        };
        ex.handle(&Message::Segment(s), &mut r);
    }
    // Only the first piece is told of: the queue then ended moving within
    // a slowing's reach (the rest came before it had to slow).
    assert!(
        matches!(
            got[..],
            [Message::Fault(Fault {
                code: FaultCode::LateSegment,
                segment: 1,
                ..
            })]
        ),
        "{got:?}"
    );
    let mut s = servos::<1>();
    let mut xs = StdVec::new();
    for k in 0..len * n {
        let Ok(_) = ex.tick(&mut s);
        let x = ex.position(0).map_or(f64::NAN, back);
        let want = pos(f64::from(k) / f64::from(hz));
        assert!((x - want).abs() <= tol, "tick {k}: {x} {want}");
        xs.push(x);
    }
    // Hermite pieces end at the ease's rest; linear ones end moving.
    assert_eq!(ex.shifts().underruns, u32::from(!hermite));
    let ulp = back(word(amp)) - back(Word::from_bits(word(amp).bits() - 1));
    let worst = xs
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .fold(0.0, f64::max);
    (ulp, worst)
}

#[test]
fn f32_hermite_pieces_follow_the_curve_without_corners() {
    hermite_pieces::<F32Engine>(
        &|x| Word::of_f32(x as f32),
        &|w| f64::from(w.to_f32()),
        1e-3,
    );
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_hermite_pieces_follow_the_curve_without_corners() {
    hermite_pieces::<FixedEngine>(&q16_word, &|w| f64::from(w.raw()) / 65536.0, 1e-2);
}

/// `config` with the tracker's limits: 180°/s, 720°/s², 7200°/s³.
fn tracked(output: u8) -> Message {
    match config(output) {
        Message::Configure(c) => Message::Configure(OutputConfig {
            max_velocity: f(180.0),
            max_acceleration: f(720.0),
            max_jerk: f(7200.0),
            ..c
        }),
        other => other,
    }
}

fn track(id: u16, at: u32, targets: &[(u8, f32)]) -> Message {
    Message::Track(link::Track {
        id,
        at,
        targets: targets
            .iter()
            .map(|&(output, p)| link::TrackTarget {
                output,
                position: f(p),
                velocity: Word::ZERO,
            })
            .collect(),
    })
}

#[test]
fn targets_at_30_hz_are_tracked_on_the_mcu_as_the_core_s_tracker_tracks_them() {
    use crate::track::{AxisLimits, Sync, Target, Tracker};
    // Two outputs, 1 kHz, a target every 33 ticks with jumps: every
    // tick's position within 0.01° of the core's tracker in f64 given the
    // same targets at the same ticks, and within 180°/s.
    let mut ex = Executor::<F32Engine, 4, 2>::new(1000);
    let mut got = StdVec::new();
    let mut r = |m| got.push(m);
    ex.handle(&tracked(0), &mut r);
    ex.handle(&tracked(1), &mut r);
    assert_ne!(ex.identity().capabilities & link::Identity::CAN_TRACK, 0);
    let lim = AxisLimits::new(-90.0, 90.0, 180.0, 720.0, Some(7200.0));
    let Ok(lim) = lim else { panic!("{lim:?}") };
    let reference = Tracker::new([lim; 2], 1000.0, Sync::Time, [0.0, 0.0]);
    let Ok(mut reference) = reference else {
        panic!("{reference:?}")
    };
    let mut s = servos::<2>();
    let goals = [
        (60.0, -30.0),
        (-70.0, 20.0),
        (10.0, 85.0),
        (-10.0, -85.0),
        (0.0, 0.0),
    ];
    let (mut prev, mut worst, mut fastest) = ([0.0f64; 2], 0.0f64, 0.0f64);
    for k in 0..4000u32 {
        // Sent 20 ticks ahead of when it takes effect.
        if k % 33 == 0 && (k / 33) < 60 {
            let (a, b) = goals[(k / 33) as usize % goals.len()];
            let (a, b) = (a * (1.0 - f32::from(k as u16 % 7) / 10.0), b);
            ex.handle(
                &track((k / 33) as u16 + 1, k + 20, &[(0, a), (1, b)]),
                &mut r,
            );
        }
        if k >= 20 && (k - 20) % 33 == 0 && ((k - 20) / 33) < 60 {
            let (a, b) = goals[((k - 20) / 33) as usize % goals.len()];
            let a = a * (1.0 - f32::from((k - 20) as u16 % 7) / 10.0);
            let set = reference.set_target(&Target::at([f64::from(a), f64::from(b)]));
            assert_eq!(set, Ok(()));
        }
        let Ok(_) = ex.tick(&mut s);
        let want = reference.step();
        for o in 0..2 {
            let x = ex.position(o).map_or(f64::NAN, |w| f64::from(w.to_f32()));
            worst = worst.max((x - want[o].pos).abs());
            fastest = fastest.max((x - prev[o]).abs() * 1000.0);
            prev[o] = x;
        }
    }
    assert!(got.is_empty(), "{got:?}");
    assert!(worst < 0.01, "{worst}° from the f64 tracker");
    assert!(fastest <= 180.0 * 1.001, "{fastest}°/s");
    let st = ex.status();
    assert_ne!(st.flags & Status::TRACKING, 0);
    assert_ne!(st.flags & Status::SETTLED, 0, "{st:?}");
    assert_eq!(st.active, 60);
    // A late target is taken at once and told of with the wall tick.
    let mut got = StdVec::new();
    ex.handle(&track(61, 10, &[(0, 5.0)]), &mut |m| got.push(m));
    assert_eq!(
        got,
        [Message::Fault(Fault {
            code: FaultCode::LateSegment,
            segment: 61,
            detail: ex.wall()
        })]
    );
    // Segments wait for a Stop, which ends the tracking.
    let mut got = StdVec::new();
    ex.handle(
        &seg(70, ex.now(), 100, Shape::Sine, &[(0, 5.0, 6.0)]),
        &mut |m| got.push(m),
    );
    assert!(
        matches!(
            got[..],
            [Message::Fault(Fault {
                code: FaultCode::BadSegment,
                segment: 70,
                ..
            })]
        ),
        "{got:?}"
    );
    ex.handle(&Message::Stop(OnStop::Hold), &mut |_| {});
    assert_eq!(ex.status().flags & Status::TRACKING, 0);
}

#[test]
fn a_host_lost_while_tracking_brings_the_outputs_to_rest_then_the_safe_state() {
    let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
    ex.handle(&tracked(0), &mut |_| {});
    ex.handle(
        &Message::Guard(link::Guard {
            deadline_ms: 100,
            safe: OnStop::Off,
        }),
        &mut |_| {},
    );
    ex.handle(&track(1, 0, &[(0, 80.0)]), &mut |_| {});
    let mut s = servos::<1>();
    let (mut prev, mut fastest, mut lost_at, mut off_at) = (0.0f64, 0.0f64, None, None);
    for k in 0..3000u32 {
        let Ok(_) = ex.tick(&mut s);
        let st = ex.status();
        if st.flags & Status::LOST != 0 && lost_at.is_none() {
            lost_at = Some(k);
        }
        match ex.position(0) {
            Some(w) => {
                let x = f64::from(w.to_f32());
                fastest = fastest.max((x - prev).abs() * 1000.0);
                prev = x;
            }
            None if off_at.is_none() => off_at = Some(k),
            None => {}
        }
    }
    // Silent past 100 ms: lost, slowed to rest within 180°/s (not at its
    // 80° target), then off.
    assert_eq!(lost_at, Some(100));
    assert!(off_at.is_some_and(|t| t > 150), "{off_at:?}");
    assert!(prev > 0.5 && prev < 80.0, "{prev}");
    assert!(fastest <= 180.0 * 1.001, "{fastest}");
}

#[cfg(feature = "fixed")]
#[test]
fn the_fixed_point_mcu_refuses_targets() {
    let mut ex = Executor::<FixedEngine, 4, 1>::new(500);
    ex.handle(&config(0), &mut |_| {});
    assert_eq!(ex.identity().capabilities & link::Identity::CAN_TRACK, 0);
    let mut got = StdVec::new();
    ex.handle(&track(1, 0, &[(0, 1.0)]), &mut |m| got.push(m));
    assert_eq!(
        got,
        [Message::Fault(Fault {
            code: FaultCode::BadTarget,
            segment: 1,
            detail: 255
        })]
    );
    assert_eq!(ex.status().flags & Status::TRACKING, 0);
}

/// A plan made on the MCU's side, in its own words: a time-synchronized
/// move with an S-curve axis through `Segment::of_time_sync`, executed:
/// every tick each output at the f64 plan's position (f32 within 10⁻³°,
/// fixed point within 10⁻²°).
fn planned_in_core<E: Engine>(numeric: link::Numeric, tol: f64) -> Result<(), crate::Error> {
    use crate::{AccelShape, Limits, Profile, TimeSync};
    let lim = [
        Limits::new(120.0, 480.0)?,
        Limits::new(90.0, 360.0)?,
        Limits::new(180.0, 900.0)?,
    ];
    let (a, b) = ([0.0, 0.0, 0.0], [70.0, -40.0, 30.0]);
    let want = TimeSync::with_jerk(
        a,
        b,
        lim,
        AccelShape::Constant,
        [Some(4800.0), Some(2400.0), None],
    )?;
    let lim32 = [
        Limits::new(120.0f32, 480.0)?,
        Limits::new(90.0, 360.0)?,
        Limits::new(180.0, 900.0)?,
    ];
    let ts = TimeSync::with_jerk(
        [0.0f32; 3],
        [70.0, -40.0, 30.0],
        lim32,
        AccelShape::Constant,
        [Some(4800.0), Some(2400.0), None],
    )?;
    let seg = Segment::of_time_sync(1, 0, 1000, &ts, [0, 1, 2], numeric)?;
    assert!(matches!(seg.targets[0].shape, Shape::SCurve { .. }));
    assert!(matches!(seg.targets[2].shape, Shape::ConstAccel { .. }));
    let mut ex = Executor::<E, 4, 3>::new(1000);
    let mut got = StdVec::new();
    let word = |x: f64| numeric.word(x).unwrap_or(Word::ZERO);
    for o in 0..3 {
        ex.handle(&config_in(o, &word), &mut |m| got.push(m));
    }
    for part in seg.parts(0) {
        ex.handle(&Message::Segment(part), &mut |m| got.push(m));
    }
    assert!(got.is_empty(), "{got:?}");
    let mut s = servos::<3>();
    let mut worst = 0.0f64;
    for k in 0..=seg.duration {
        let Ok(_) = ex.tick(&mut s);
        let p =
            want.eval(f64::from(k) / 1000.0 * want.duration() / (f64::from(seg.duration) / 1000.0));
        for (o, w) in p.iter().enumerate() {
            let x = ex.position(o).map_or(f64::NAN, |w| numeric.value(w));
            worst = worst.max((x - w.pos).abs());
        }
    }
    assert!(worst <= tol, "{numeric:?}: {worst}°");
    Ok(())
}

#[test]
fn f32_a_core_plan_goes_as_a_segment_in_the_mcus_words() -> Result<(), crate::Error> {
    planned_in_core::<F32Engine>(link::Numeric::F32, 1e-3)
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_a_core_plan_goes_as_a_segment_in_the_mcus_words() -> Result<(), crate::Error> {
    planned_in_core::<FixedEngine>(link::Numeric::I16F16, 1e-2)
}

/// Every fixed ease to its link shape and back, and a move to its
/// integers and back: the same ease and move.
#[cfg(feature = "fixed")]
#[test]
fn fixed_eases_and_moves_round_trip_through_their_integers() -> Result<(), crate::Error> {
    use crate::fixed::{FixedEase, FixedMove, I16F16};
    use crate::proto::link::LinkShape;
    let q = I16F16::from_num::<f64>;
    let eases = [
        FixedEase::Linear,
        FixedEase::Sine,
        FixedEase::Cubic,
        FixedEase::piecewise_sine(q(0.2), q(0.7))?,
        FixedEase::const_accel(q(0.1), q(0.6))?,
        FixedEase::sine_accel(q(0.3), q(0.9))?,
        FixedEase::s_curve(q(0.1), q(0.15))?,
    ];
    let mut n = 0;
    for e in eases {
        let shape = e.link_shape(link::Numeric::I16F16)?;
        assert_eq!(FixedEase::from_shape(&shape), Ok(e));
        assert_eq!(
            e.link_shape(link::Numeric::F32),
            Err(crate::Error::NoFixedForm)
        );
        let mv = FixedMove::new([q(-10.0), q(3.5)], [q(80.0), q(-40.25)], q(1.75), e)?;
        let (a, b, d, s) = mv.to_raw()?;
        assert_eq!(FixedMove::from_raw(a, b, d, &s), Ok(mv));
        n += 1;
    }
    assert_eq!(n, 7);
    Ok(())
}

#[test]
fn a_segment_s_outputs_in_any_order_set_the_same_duties() {
    // Outputs 0, 1, 2 in order take the one-pass way (driven as each
    // position is worked out); the same segment listed 2, 0, 1 takes the
    // other: every tick's duties the same.
    let run_with = |order: &[u8]| {
        let mut ex = Executor::<F32Engine, 4, 3>::new(1000);
        for o in 0..3 {
            ex.handle(&config(o), &mut |_| {});
        }
        let moves: StdVec<(u8, f32, f32)> = order
            .iter()
            .map(|&o| (o, -10.0 * f32::from(o), 20.0 + 15.0 * f32::from(o)))
            .collect();
        ex.handle(&seg(1, 5, 300, Shape::Cubic, &moves), &mut |_| {});
        run(&mut ex, 320)
    };
    let (a, b) = (run_with(&[0, 1, 2]), run_with(&[2, 0, 1]));
    assert_eq!(a.len(), 320);
    assert_eq!(a, b);
    // And they move: the first and last tick differ on every output.
    assert!(
        (0..3).all(|o| a[0][o] != a[319][o]),
        "{:?} {:?}",
        a[0],
        a[319]
    );
}
