//! What the executor does when the line fails it, in f32 and fixed point:
//! a queue that runs dry while moving slows to rest within the limits and
//! resumes, a late segment runs whole from its start, a silent host brings
//! the motion to rest and then to the safe state. Each trace is checked
//! against the straight line or sine it must follow, read at the motion
//! clock the executor reports (nothing skipped), and against the axis's
//! velocity, acceleration and jerk limits by differences over a stride.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod line_tests;`, as
//! `tests.rs`), where the crate links `std` and may unwrap; the library
//! itself stays `no_std` and panic-free.

use super::*;
use crate::proto::link::{
    Guard, Message, OnStop, OutputConfig, Segment, Shape, Status, Target, Word,
};
use crate::servo::PwmServo;
use std::vec::Vec as StdVec;

const V_MAX: f64 = 180.0;
const A_MAX: f64 = 720.0;
const J_MAX: f64 = 7200.0;

/// A numeric path's words, and how closely the test reads them.
struct Num {
    word: fn(f64) -> Word,
    value: fn(Word) -> f64,
    /// Position against the closed form, degrees.
    pos_tol: f64,
    /// Tick-to-tick noise of a position, degrees (what differences read
    /// beside the motion).
    noise: f64,
}

fn f32_word(x: f64) -> Word {
    Word::of_f32(x as f32)
}
fn f32_value(w: Word) -> f64 {
    f64::from(w.to_f32())
}
const F32: Num = Num {
    word: f32_word,
    value: f32_value,
    pos_tol: 1e-4,
    noise: 1e-5,
};

#[cfg(feature = "fixed")]
fn q16_word(x: f64) -> Word {
    Word::from_bits(((x * 65536.0).round() as i32) as u32)
}
#[cfg(feature = "fixed")]
fn q16_value(w: Word) -> f64 {
    f64::from(w.raw()) / 65536.0
}
/// The fixed path's positions wobble by some 0.004° tick to tick.
#[cfg(feature = "fixed")]
const Q16: Num = Num {
    word: q16_word,
    value: q16_value,
    pos_tol: 5e-3,
    noise: 5e-3,
};

struct Rig<E: Engine> {
    ex: Executor<E, 64, 1>,
    servos: [PwmServo<RecordingPwm>; 1],
    hz: f64,
    /// Per tick: the motion clock it was evaluated at, the position set.
    trace: StdVec<(f64, f64)>,
    flags: StdVec<u8>,
}

impl<E: Engine> Rig<E> {
    fn new(n: &Num, hz: u32) -> Self {
        let mut ex = Executor::new(hz);
        let w = n.word;
        ex.handle(
            &Message::Configure(OutputConfig {
                output: 0,
                user_min: w(-90.0),
                user_max: w(90.0),
                out_min: 1000,
                out_max: 2000,
                offset: 0,
                home: w(0.0),
                max_velocity: w(V_MAX),
                max_acceleration: w(A_MAX),
                max_jerk: w(J_MAX),
            }),
            &mut |m| panic!("{m:?}"),
        );
        let servo = PwmServo::new(RecordingPwm(0), 500, 2500).unwrap();
        Rig {
            ex,
            servos: [servo],
            hz: f64::from(hz),
            trace: StdVec::new(),
            flags: StdVec::new(),
        }
    }

    /// Queues a segment; returns its faults.
    fn send(
        &mut self,
        n: &Num,
        id: u16,
        (start, duration): (u32, u32),
        shape: Shape,
        (a, b): (f64, f64),
    ) -> StdVec<Message> {
        let targets = [Target {
            output: 0,
            shape,
            from: (n.word)(a),
            to: (n.word)(b),
        }]
        .into_iter()
        .collect();
        let mut got = StdVec::new();
        self.ex.handle(
            &Message::Segment(Segment {
                id,
                start,
                duration,
                targets,
                more: false,
                continued: false,
            }),
            &mut |m| got.push(m),
        );
        got
    }

    fn run(&mut self, n: &Num, ticks: u32) {
        for _ in 0..ticks {
            let (now, frac) = self.ex.motion();
            self.ex.tick(&mut self.servos).unwrap();
            let p = self.ex.position(0).map_or(f64::NAN, n.value);
            self.trace
                .push((f64::from(now) + f64::from(frac) / 65536.0, p));
            self.flags.push(self.ex.status().flags);
        }
    }

    /// Every difference over `stride` ticks within the limits, less what
    /// the positions' noise makes of it.
    /// Jerk too with `jerk` (a sine move's own acceleration steps at its
    /// ends).
    fn within_limits(&self, n: &Num, (from, to): (usize, usize), jerk: bool) {
        let x: StdVec<f64> = self.trace[from..to].iter().map(|t| t.1).collect();
        let check = |stride: usize, order: i32, limit: f64, what: &str| {
            let h = self.hz / stride as f64;
            let noise = n.noise * 2f64.powi(order) * h.powi(order);
            for k in 0..x.len().saturating_sub(order as usize * stride) {
                let d = match order {
                    1 => x[k + stride] - x[k],
                    2 => x[k + 2 * stride] - 2.0 * x[k + stride] + x[k],
                    _ => x[k + 3 * stride] - 3.0 * x[k + 2 * stride] + 3.0 * x[k + stride] - x[k],
                } * h.powi(order);
                assert!(
                    d.abs() <= limit * 1.02 + noise,
                    "{what} at tick {}: {d} against {limit}",
                    from + k
                );
            }
        };
        let s = (self.hz / 100.0) as usize;
        check(1.max(s / 10), 1, V_MAX, "velocity");
        check(s, 2, A_MAX, "acceleration");
        if jerk {
            check(2 * s, 3, J_MAX, "jerk");
        }
    }
}

/// A straight line at 150°/s from −90° cut into 50 ms linear pieces (as
/// the host cuts paths), the queue running dry after 8 of them and the
/// rest coming 0.4 s after that: the motion slows to rest within the
/// limits short of the queue's end, waits, resumes, and every position is
/// the line's at the motion clock it was set for.
fn underrun_slows_to_rest_and_resumes<E: Engine>(n: &Num, hz: u32) {
    let mut rig = Rig::<E>::new(n, hz);
    let piece = hz / 20;
    let speed = 150.0;
    let step = speed / 20.0;
    let line = |m: f64| (-90.0 + speed * m / f64::from(hz)).clamp(-90.0, 90.0);
    let send = |rig: &mut Rig<E>, k: u32| {
        let a = -90.0 + step * f64::from(k);
        let got = rig.send(
            n,
            k as u16 + 1,
            (k * piece, piece),
            Shape::Linear,
            (a, a + step),
        );
        got.len()
    };
    // The first makes the queue end moving within a slowing's reach (its
    // ramp and 8 ticks): told of with its wall tick, as the slowing would
    // start at the next tick; those after it, not.
    for k in 0..8 {
        assert_eq!(send(&mut rig, k), usize::from(k == 0), "piece {k}");
    }
    rig.run(n, 8 * piece + hz * 4 / 10);
    let sh = rig.ex.shifts();
    assert_eq!(sh.underruns, 1, "{sh:?}");
    assert!(sh.at_rest > 0, "{sh:?}");
    assert_ne!(rig.ex.status().flags & Status::STARVED, 0);
    // At rest short of the queue's end: the slowing began as the queue
    // came within its ramp and 8 ticks (as far as a slowing can move the
    // clock), and moved it (T − 1)/2 ticks (the smoothstep's mean).
    let (m, p) = *rig.trace.last().unwrap();
    let t = f64::from(rig.ex.ramp_len());
    let rest = f64::from(8 * piece) - (t + 8.0) + (t - 1.0) / 2.0;
    assert!((m - rest).abs() <= 3.0, "{m} against {rest}");
    assert!((p - line(m)).abs() <= n.pos_tol);
    // The rest, then the end of the stream at rest. Taken in an underrun:
    // the first told as a late take, with the wall tick, and the one that
    // makes the queue long enough to speed up and slow down again, which
    // starts the speeding up (here a later one: one piece is not enough);
    // those between and after, not.
    let mut replies = StdVec::new();
    let mut resumed_at = None;
    for k in 8..24 {
        replies.push(send(&mut rig, k));
        if resumed_at.is_none() && rig.ex.status().flags & Status::STARVED == 0 {
            resumed_at = Some(replies.len() - 1);
        }
    }
    let r = resumed_at.unwrap();
    assert!(r > 0, "{replies:?}");
    let told: StdVec<usize> = (0..replies.len()).filter(|&i| replies[i] == 1).collect();
    assert_eq!(told, [0, r], "{replies:?}");
    rig.send(n, 100, (24 * piece, 1), Shape::Dwell, (90.0, 90.0));
    rig.run(n, 2 * hz);
    assert_eq!(rig.ex.status().depth, 0);
    assert_eq!(rig.ex.status().flags & Status::STARVED, 0);
    // Nothing skipped: on the line at every tick's motion clock, to its
    // end.
    for (k, &(m, p)) in rig.trace.iter().enumerate() {
        assert!(
            (p - line(m)).abs() <= n.pos_tol,
            "tick {k}: {p} at {m}, the line {}",
            line(m)
        );
    }
    assert_eq!(rig.trace.last().unwrap().1, 90.0);
    assert_eq!(rig.ex.shifts().underruns, 1);
    // Within the limits from the start of the line to its end (the line
    // itself stops dead at 90°: the checks end before).
    let end = rig.trace.iter().position(|t| t.1 >= 90.0).unwrap();
    rig.within_limits(n, (0, end), true);
}

#[test]
fn f32_underrun_slows_to_rest_and_resumes() {
    underrun_slows_to_rest_and_resumes::<F32Engine>(&F32, 1000);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_underrun_slows_to_rest_and_resumes() {
    underrun_slows_to_rest_and_resumes::<FixedEngine>(&Q16, 500);
}

/// Sine moves: 0 → 30° from tick 100, then, after the queue ran dry, one
/// 30 → −30° that arrives 200 ticks after its start, and a linear piece
/// −30 → 0° late by 50. Each runs whole from its start, the clock set
/// back; the linear one starts from rest along a ramp.
fn late_segments_run_whole<E: Engine>(n: &Num, hz: u32) {
    let mut rig = Rig::<E>::new(n, hz);
    let half = hz;
    let sine = |m: f64, start: u32, a: f64, b: f64| {
        let x = ((m - f64::from(start)) / f64::from(half)).clamp(0.0, 1.0);
        a + (b - a) * (1.0 - (core::f64::consts::PI * x).cos()) / 2.0
    };
    assert!(
        rig.send(n, 1, (100, half), Shape::Sine, (0.0, 30.0))
            .is_empty()
    );
    rig.run(n, 100 + half + hz / 5);
    let late_by = 200;
    let start = rig.ex.now() - late_by;
    let first = rig.trace.len();
    let got = rig.send(n, 2, (start, half), Shape::Sine, (30.0, -30.0));
    assert!(matches!(got[..], [Message::Fault(_)]), "{got:?}");
    assert_eq!(rig.ex.shifts().late, late_by);
    rig.run(n, half + hz / 5);
    for (k, &(m, p)) in rig.trace[first..].iter().enumerate() {
        let want = sine(m, start, 30.0, -30.0);
        assert!(
            (p - want).abs() <= n.pos_tol,
            "tick {k}: {p} at {m}, the sine {want}"
        );
    }
    // A linear piece, late: from rest, along the ramp.
    let start = rig.ex.now() - 50;
    let second = rig.trace.len();
    let got = rig.send(n, 3, (start, hz / 5), Shape::Linear, (-30.0, 0.0));
    assert_eq!(got.len(), 1);
    rig.send(n, 4, (start + hz / 5, 1), Shape::Dwell, (0.0, 0.0));
    assert_eq!(rig.ex.pace(), 0);
    rig.run(n, 2 * hz);
    let line =
        |m: f64| (-30.0 + 30.0 * (m - f64::from(start)) / f64::from(hz / 5)).clamp(-30.0, 0.0);
    for &(m, p) in &rig.trace[second..] {
        assert!((p - line(m)).abs() <= n.pos_tol, "{p} at {m}");
    }
    assert_eq!(rig.ex.shifts().late, late_by + 50);
    // No jump anywhere: within the limits up to the line's dead stop at 0°
    // (a linear piece that ends the motion ends it so).
    let end = second + rig.trace[second..].iter().position(|t| t.1 >= 0.0).unwrap();
    rig.within_limits(n, (0, end), false);
}

#[test]
fn f32_late_segments_run_whole_from_their_start() {
    late_segments_run_whole::<F32Engine>(&F32, 1000);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_late_segments_run_whole_from_their_start() {
    late_segments_run_whole::<FixedEngine>(&Q16, 500);
}

/// A 1.5 s line across the range and a host that goes silent: after the
/// guard's 100 ms the motion slows to rest within the limits, then the
/// safe state: home (a smooth move there) or off.
fn a_silent_host_brings_the_motion_to_rest<E: Engine>(n: &Num, hz: u32, safe: OnStop) {
    let mut rig = Rig::<E>::new(n, hz);
    rig.ex.handle(
        &Message::Guard(Guard {
            deadline_ms: 100,
            safe,
        }),
        &mut |m| panic!("{m:?}"),
    );
    let long = hz * 3 / 2;
    rig.send(n, 1, (0, long), Shape::Linear, (-90.0, 90.0));
    rig.send(n, 2, (long, 1), Shape::Dwell, (90.0, 90.0));
    // Heard every 50 ms for the first 0.3 s: nothing happens.
    for _ in 0..6 {
        rig.run(n, hz / 20);
        rig.ex.handle(&Message::GetStatus, &mut |_| {});
    }
    assert_eq!(rig.ex.status().flags & Status::LOST, 0);
    let silent_from = rig.trace.len();
    rig.run(n, 3 * hz);
    let lost = rig
        .flags
        .iter()
        .position(|f| f & Status::LOST != 0)
        .unwrap();
    assert_eq!(lost - silent_from, (hz / 10) as usize);
    let stopped = rig
        .flags
        .iter()
        .position(|f| f & Status::STOPPED != 0)
        .unwrap();
    let ramp = rig.ex.ramp_len() as usize;
    assert!(stopped <= lost + ramp + 2, "{lost} {stopped} {ramp}");
    // At rest where it stopped, on the line (nothing skipped up to there).
    let line = |m: f64| -90.0 + 180.0 * m / f64::from(long);
    for &(m, p) in &rig.trace[..stopped] {
        assert!((p - line(m)).abs() <= n.pos_tol, "{p} at {m}");
    }
    let (before, after) = (rig.trace[stopped - 1].1, rig.trace[stopped - 2].1);
    assert!((before - after).abs() < 1e-3);
    match safe {
        OnStop::Home => {
            assert_eq!(rig.trace.last().unwrap().1, 0.0);
            rig.within_limits(n, (0, stopped), true);
            rig.within_limits(n, (0, rig.trace.len()), false);
        }
        _ => {
            rig.within_limits(n, (0, stopped), true);
            assert_eq!(rig.ex.status().duties[0], 0);
        }
    }
    // It does not fire again before the host is heard.
    assert_eq!(
        rig.flags.iter().filter(|f| *f & Status::LOST != 0).count(),
        stopped - lost
    );
}

#[test]
fn f32_a_silent_host_brings_the_motion_to_rest_then_home() {
    a_silent_host_brings_the_motion_to_rest::<F32Engine>(&F32, 1000, OnStop::Home);
}

#[test]
fn f32_a_silent_host_brings_the_motion_to_rest_then_off() {
    a_silent_host_brings_the_motion_to_rest::<F32Engine>(&F32, 1000, OnStop::Off);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_a_silent_host_brings_the_motion_to_rest_then_home() {
    a_silent_host_brings_the_motion_to_rest::<FixedEngine>(&Q16, 500, OnStop::Home);
}

#[test]
fn isqrt_is_the_floor_of_the_square_root() {
    for n in (0..10_000u64).chain([u64::MAX, u64::MAX - 1, 1 << 62, (1 << 32) - 1]) {
        let r = super::executor::isqrt(n);
        assert!(
            r * r <= n && (r + 1).checked_mul(r + 1).is_none_or(|q| q > n),
            "{n}: {r}"
        );
        assert_eq!(r, n.isqrt());
    }
}

#[test]
fn the_ramp_follows_the_limits() {
    // 1.5·v/a = 0.375 s, √(6·v/j) = √0.15 = 0.3873 s: 388 ticks at 1 kHz.
    let rig = Rig::<F32Engine>::new(&F32, 1000);
    assert_eq!(rig.ex.ramp_len(), 388);
    // Without a jerk limit: 375; with none: a quarter second.
    let mut ex = Executor::<F32Engine, 4, 1>::new(1000);
    let cfg = |v: f64, a: f64, j: f64| {
        Message::Configure(OutputConfig {
            output: 0,
            user_min: f32_word(-90.0),
            user_max: f32_word(90.0),
            out_min: 1000,
            out_max: 2000,
            offset: 0,
            home: Word::ZERO,
            max_velocity: f32_word(v),
            max_acceleration: f32_word(a),
            max_jerk: f32_word(j),
        })
    };
    ex.handle(&cfg(180.0, 720.0, 0.0), &mut |_| {});
    assert_eq!(ex.ramp_len(), 375);
    ex.handle(&cfg(0.0, 720.0, 0.0), &mut |_| {});
    assert_eq!(ex.ramp_len(), 250);
    ex.handle(&cfg(f64::NAN, f64::INFINITY, -1.0), &mut |_| {});
    assert_eq!(ex.ramp_len(), 250);
    // A huge velocity and a tiny acceleration: capped, not overflowed.
    ex.handle(&cfg(1e30, 1e-3, 0.0), &mut |_| {});
    assert_eq!(ex.ramp_len(), 65535);
}

/// A trapezoid at its limits (180°/s, 720°/s², −90 → 90°) cut into 50 ms
/// linear pieces, as the host cuts S-curves and time-synchronized moves,
/// its queue run dry after each piece in turn, then the rest sent: the
/// worst acceleration of what the MCU sets over every moment, by second
/// differences over one piece (the scale at which a piecewise-linear plan
/// has an acceleration), within the limit, where the plan cruises, where
/// it brakes itself and where it speeds up again during its own speeding
/// up. (A slowing of the pace alone adds to the plan's own: 1.41 times
/// the limit where it brakes, measured before the slowing went by each
/// output's speed.) Velocity within its limit at every tick.
fn an_underrun_on_a_plan_at_its_limits_keeps_them<E: Engine>(n: &Num, hz: u32) {
    let (v, a) = (V_MAX, A_MAX);
    // 0.25 s up, 0.75 s at speed, 0.25 s down.
    let (t2, tf) = (1.0, 1.25);
    let p = trapezoid;
    let piece = hz / 20;
    let n_pieces = (tf * f64::from(hz)) as u32 / piece;
    let at = |k: u32| p(f64::from(k * piece) / f64::from(hz));
    let h = f64::from(hz) / f64::from(piece);
    let s = piece as usize;
    let worst_over = |x: &[f64], from: usize, to: usize| {
        (from..to.min(x.len().saturating_sub(2 * s)))
            .map(|k| ((x[k + 2 * s] - 2.0 * x[k + s] + x[k]) * h * h).abs())
            .fold(0.0f64, f64::max)
    };
    let fastest = |x: &[f64]| {
        x.windows(2)
            .map(|w| (w[1] - w[0]).abs() * f64::from(hz))
            .fold(0.0f64, f64::max)
    };
    let (mut cruising, mut braking, mut again) = ((0.0f64, 0), (0.0f64, 0), (0.0f64, 0));
    // From a queue longer than a slowing can take (a shorter one, at the
    // very start, cannot be helped), while the plan still speeds up.
    let first = Rig::<E>::new(n, hz).ex.ramp_len() / piece + 1;
    for dry in first..n_pieces {
        let mut rig = Rig::<E>::new(n, hz);
        for k in 0..dry {
            rig.send(
                n,
                k as u16 + 1,
                (k * piece, piece),
                Shape::Linear,
                (at(k), at(k + 1)),
            );
        }
        rig.run(n, dry * piece + hz);
        assert_eq!(rig.ex.shifts().underruns, 1, "dry after {dry}");
        let x: StdVec<f64> = rig.trace.iter().map(|t| t.1).collect();
        // Short of the queue's end, at rest.
        let last = *x.last().unwrap();
        assert!(last < at(dry), "dry after {dry}: {last}");
        assert_eq!(x[x.len() - 1], x[x.len() - 2], "dry after {dry}");
        let worst = worst_over(&x, 0, x.len());
        let slot = if f64::from(dry * piece) / f64::from(hz) > t2 - 0.3 {
            &mut braking
        } else {
            &mut cruising
        };
        if worst > slot.0 {
            *slot = (worst, dry);
        }
        // The rest comes: the speeding up again, to the line's last piece
        // (whose own dead stop at 90° is the plan's).
        let resumed = x.len();
        for k in dry..n_pieces {
            rig.send(
                n,
                k as u16 + 1,
                (k * piece, piece),
                Shape::Linear,
                (at(k), at(k + 1)),
            );
        }
        rig.send(
            n,
            999,
            (n_pieces * piece, 1),
            Shape::Dwell,
            (at(n_pieces), at(n_pieces)),
        );
        rig.run(n, 2 * hz);
        let x: StdVec<f64> = rig.trace.iter().map(|t| t.1).collect();
        let end = x.iter().position(|&p| p >= at(n_pieces) - 1e-3).unwrap();
        let worst = worst_over(&x, resumed.saturating_sub(2 * s), end.saturating_sub(3 * s));
        if worst > again.0 {
            again = (worst, dry);
        }
        let top = fastest(&x[..end]);
        assert!(
            top <= v * 1.001 + n.noise * f64::from(hz),
            "dry after {dry}: {top}°/s"
        );
        // Nothing skipped: every position the pieces' at its motion clock.
        for (k, &(m, got)) in rig.trace.iter().enumerate() {
            let i = ((m / f64::from(piece)) as u32).min(n_pieces - 1);
            let f = (m - f64::from(i * piece)) / f64::from(piece);
            let want = at(i) + (at(i + 1) - at(i)) * f.min(1.0);
            assert!(
                (got - want).abs() <= n.pos_tol * 4.0,
                "dry after {dry}, tick {k}: {got} at {m}, {want}"
            );
        }
    }
    std::eprintln!(
        "worst |acc| over one piece at {hz} Hz (limit {a}): {:.1} cruising (dry after piece {}), {:.1} near the plan's braking (after {}), {:.1} speeding up again (after {})",
        cruising.0,
        cruising.1,
        braking.0,
        braking.1,
        again.0,
        again.1
    );
    let noise = n.noise * 4.0 * h * h;
    for (what, (got, dry)) in [
        ("cruising", cruising),
        ("braking", braking),
        ("again", again),
    ] {
        assert!(got <= a * 1.02 + noise, "{what}: {got} (dry after {dry})");
    }
}

#[test]
fn f32_an_underrun_on_a_plan_at_its_limits_keeps_them() {
    an_underrun_on_a_plan_at_its_limits_keeps_them::<F32Engine>(&F32, 1000);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_an_underrun_on_a_plan_at_its_limits_keeps_them() {
    an_underrun_on_a_plan_at_its_limits_keeps_them::<FixedEngine>(&Q16, 500);
}

/// Two outputs along `plan` (seconds → positions) cut into 50 ms linear
/// pieces over `tf` seconds, the queue run dry after each piece in turn,
/// then the rest sent: the worst acceleration of each output over one
/// piece, less what the positions' noise makes of it, and the piece after
/// which the queue ran dry for it.
fn two_outputs_run_dry<E: Engine>(
    n: &Num,
    hz: u32,
    plan: &dyn Fn(f64) -> [f64; 2],
    tf: f64,
) -> [(f64, u32); 2] {
    let w = n.word;
    let piece = hz / 20;
    let n_pieces = (tf * f64::from(hz)).round() as u32 / piece;
    let at = |k: u32| plan(f64::from(k * piece) / f64::from(hz));
    let (h, s) = (f64::from(hz) / f64::from(piece), piece as usize);
    let mut worst = [(0.0f64, 0u32); 2];
    // From a queue longer than a slowing can take (its ramp: 388 ticks).
    let ramp = (1.5 * V_MAX / A_MAX).max((6.0 * V_MAX / J_MAX).sqrt());
    let first = (ramp * f64::from(hz)) as u32 / piece + 2;
    for dry in first..n_pieces {
        let mut ex = Executor::<E, 64, 2>::new(hz);
        for o in 0..2u8 {
            ex.handle(
                &Message::Configure(OutputConfig {
                    output: o,
                    user_min: w(-90.0),
                    user_max: w(90.0),
                    out_min: 1000,
                    out_max: 2000,
                    offset: 0,
                    home: w(at(0)[usize::from(o)]),
                    max_velocity: w(V_MAX),
                    max_acceleration: w(A_MAX),
                    max_jerk: w(J_MAX),
                }),
                &mut |m| panic!("{m:?}"),
            );
        }
        let mut servos = [0, 1].map(|_| PwmServo::new(RecordingPwm(0), 500, 2500).unwrap());
        let mut xs: [StdVec<f64>; 2] = [StdVec::new(), StdVec::new()];
        let send = |ex: &mut Executor<E, 64, 2>, k: u32| {
            let (a, b) = (at(k), at(k + 1));
            let targets = (0..2)
                .map(|o| Target {
                    output: o as u8,
                    shape: Shape::Linear,
                    from: w(a[o]),
                    to: w(b[o]),
                })
                .collect();
            ex.handle(
                &Message::Segment(Segment {
                    id: k as u16 + 1,
                    start: k * piece,
                    duration: piece,
                    targets,
                    more: false,
                    continued: false,
                }),
                &mut |_| {},
            );
        };
        let mut run = |ex: &mut Executor<E, 64, 2>, xs: &mut [StdVec<f64>; 2], ticks: u32| {
            for _ in 0..ticks {
                ex.tick(&mut servos).unwrap();
                for (o, x) in xs.iter_mut().enumerate() {
                    x.push(ex.position(o).map_or(f64::NAN, n.value));
                }
            }
        };
        for k in 0..dry {
            send(&mut ex, k);
        }
        run(&mut ex, &mut xs, dry * piece + hz);
        assert_eq!(ex.shifts().underruns, 1, "dry after {dry}");
        for k in dry..n_pieces {
            send(&mut ex, k);
        }
        run(&mut ex, &mut xs, n_pieces * piece + 2 * hz);
        // Up to the last piece (whose dead stop is the plan's).
        let end = xs[0].len() - hz as usize - 3 * s;
        for (x, worst) in xs.iter().zip(worst.iter_mut()) {
            let w = (s..end)
                .map(|k| ((x[k + s] - 2.0 * x[k] + x[k - s]) * h * h).abs())
                .fold(0.0f64, f64::max)
                - n.noise * 4.0 * h * h;
            if w > worst.0 {
                *worst = (w, dry);
            }
        }
    }
    worst
}

/// The trapezoid of [`an_underrun_on_a_plan_at_its_limits_keeps_them`]
/// at 1 kHz.
fn trapezoid(t: f64) -> f64 {
    let (v, a) = (V_MAX, A_MAX);
    let (t1, t2, tf) = (0.25, 1.0, 1.25);
    let t = t.clamp(0.0, tf);
    -90.0
        + if t < t1 {
            0.5 * a * t * t
        } else if t < t2 {
            0.5 * a * t1 * t1 + v * (t - t1)
        } else {
            let d = tf - t;
            180.0 - 0.5 * a * d * d
        }
}

/// The trapezoid on output 0, and a third of it backwards on output 1 (a
/// straight path; a phase-synchronized move): both slow by their own
/// speed, and keep the limit wherever the queue runs dry.
fn two_outputs_in_proportion_keep_their_limits<E: Engine>(n: &Num, hz: u32) {
    let worst = two_outputs_run_dry::<E>(n, hz, &|t| [trapezoid(t), -trapezoid(t) / 3.0], 1.25);
    std::eprintln!("in proportion at {hz} Hz: {worst:?} (limit {A_MAX})");
    assert!(worst[0].0 <= A_MAX * 1.02, "{worst:?}");
    assert!(worst[1].0 <= A_MAX / 3.0 * 1.02 + 1e-3, "{worst:?}");
}

#[test]
fn f32_two_outputs_in_proportion_keep_their_limits() {
    two_outputs_in_proportion_keep_their_limits::<F32Engine>(&F32, 1000);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_two_outputs_in_proportion_keep_their_limits() {
    two_outputs_in_proportion_keep_their_limits::<FixedEngine>(&Q16, 500);
}

/// Output 0 at its limits up to 180°/s, braking at 720°/s² to 90°/s at
/// 0.6 s and going on at that: a queue that runs dry soon after must still
/// come to rest short of its end while the plan brakes.
fn brakes_to_half(t: f64) -> f64 {
    let a = A_MAX;
    let t = t.clamp(0.0, 1.25);
    let (up, cruise, down) = (0.25, 0.6, 0.725);
    -90.0
        + if t < up {
            0.5 * a * t * t
        } else if t < cruise {
            22.5 + V_MAX * (t - up)
        } else if t < down {
            let d = t - cruise;
            22.5 + V_MAX * (cruise - up) + V_MAX * d - 0.5 * a * d * d
        } else {
            let d = down - cruise;
            22.5 + V_MAX * (cruise - up) + V_MAX * d - 0.5 * a * d * d + V_MAX / 2.0 * (t - down)
        }
}

/// Outputs out of proportion (a curve, a time-synchronized move whose
/// axes' shapes differ) slow by the pace alone: by their speeds, the pace
/// would rise and fall with their ratio (1.8 times the limit on a circle,
/// measured). The pace's own change adds to the plan's acceleration, so
/// it waits while the plan brakes (or speeds up) at its limit. Measured
/// wherever the queue runs dry, and where it ends moving as the plan
/// brakes (the last piece, no dwell after it): a time-synchronized move
/// (a trapezoid at its limits beside a sine ease of the same duration;
/// 854°/s² against 720, 1.19 times, before the waiting), a circle at
/// 150°/s of 60° radius (375°/s² of its own), and a plan that brakes to
/// half speed beside a sine.
fn two_outputs_out_of_proportion_keep_their_limits<E: Engine>(n: &Num, hz: u32) {
    let tf = 1.25;
    let sine = move |t: f64| {
        let u = (t / tf).clamp(0.0, 1.0);
        -45.0 + 90.0 * (1.0 - (core::f64::consts::PI * u).cos()) / 2.0
    };
    let synced = two_outputs_run_dry::<E>(n, hz, &|t| [trapezoid(t), sine(t)], tf);
    let half = two_outputs_run_dry::<E>(n, hz, &|t| [brakes_to_half(t), sine(t)], tf);
    let (r, speed) = (60.0, 150.0);
    let w = speed / r;
    let circle = two_outputs_run_dry::<E>(
        n,
        hz,
        &|t| [r * (w * t).cos() - 20.0, r * (w * t).sin()],
        2.0 * core::f64::consts::PI / w,
    );
    std::eprintln!(
        "at {hz} Hz: time-synchronized trapezoid and sine: {synced:?}; braking to half speed: {half:?}; circle at 150°/s, r 60°: {circle:?} (limit {A_MAX})"
    );
    for (what, worst) in [("synced", synced), ("half", half), ("circle", circle)] {
        assert!(
            worst.iter().all(|w| w.0 <= A_MAX * 1.02),
            "{what}: {worst:?}"
        );
    }
}

#[test]
fn f32_two_outputs_out_of_proportion_keep_their_limits() {
    two_outputs_out_of_proportion_keep_their_limits::<F32Engine>(&F32, 1000);
}

#[cfg(feature = "fixed")]
#[test]
fn fixed_two_outputs_out_of_proportion_keep_their_limits() {
    two_outputs_out_of_proportion_keep_their_limits::<FixedEngine>(&Q16, 500);
}

#[test]
fn a_queue_as_full_as_it_gets_speeds_up_again() {
    // At rest in an underrun, short pieces come (5 ticks each, far less
    // than a speeding up needs): an executor deciding as a 16-segment MCU
    // speeds up again once 14 are queued (the tool keeps two places
    // free: nothing more can come), one of 64 waits on.
    for (limit, resumes_at) in [(Some(16), Some(14)), (None, None)] {
        let mut rig = Rig::<F32Engine>::new(&F32, 1000);
        if let Some(n) = limit {
            rig.ex.limit_queue(n);
            assert_eq!(rig.ex.identity().queue, 16);
        }
        for k in 0..8u32 {
            let a = f64::from(k);
            rig.send(
                &F32,
                k as u16 + 1,
                (k * 50, 50),
                Shape::Linear,
                (a, a + 1.0),
            );
        }
        rig.run(&F32, 1000);
        assert_ne!(rig.ex.status().flags & Status::STARVED, 0);
        let mut resumed = None;
        for k in 0..20u32 {
            let a = 8.0 + 0.1 * f64::from(k);
            rig.send(
                &F32,
                k as u16 + 9,
                (400 + k * 5, 5),
                Shape::Linear,
                (a, a + 0.1),
            );
            if resumed.is_none() && rig.ex.status().flags & Status::STARVED == 0 {
                resumed = Some(rig.ex.status().depth);
            }
            if rig.ex.status().depth >= 16 {
                break;
            }
        }
        assert_eq!(resumed, resumes_at.map(|n: u8| n), "{limit:?}");
    }
}
