//! The profiles against closed forms, and the suite every profile runs.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod tests;`), where the
//! crate links `std` and may unwrap; the library itself stays `no_std`
//! and panic-free.

use super::*;
use crate::testing::diff;
use crate::{ConstAccel, Cubic, Linear, Sine};
use proptest::prelude::*;
use std::vec::Vec as StdVec;

fn lim(v: f64, a: f64) -> Limits<f64> {
    Limits::new(v, a).unwrap()
}

/// A 64-bit LCG in [lo, hi).
fn rng(seed: u64) -> impl FnMut(f64, f64) -> f64 {
    let mut s = seed;
    move |lo, hi| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Peak |velocity| and |acceleration| of `p` over 2001 samples and the
/// phase boundaries' insides.
fn sampled_peaks(p: &TimeOptimal<f64>) -> (f64, f64) {
    (0..=2000).fold((0.0f64, 0.0f64), |(v, a), k| {
        let s = p.eval(p.duration() * f64::from(k) / 2000.0);
        (v.max(s.vel.abs()), a.max(s.acc.abs()))
    })
}

#[test]
fn a_move_in_a_given_time_cruises_at_the_bisected_speed_within_its_limits() {
    let mut r = rng(0x71e5);
    for k in 0..2000 {
        let shape = if k % 2 == 0 {
            AccelShape::Constant
        } else {
            AccelShape::Sine
        };
        let l = lim(r(10.0, 400.0), r(50.0, 4000.0))
            .with_deceleration(r(50.0, 4000.0))
            .unwrap();
        let (p0, p1) = (r(-100.0, 100.0), r(-100.0, 100.0));
        let fastest = TimeOptimal::plan(p0, 0.0, p1, l, shape).unwrap();
        let t = fastest.duration() * r(1.0, 4.0);
        let mv = TimeOptimal::in_time(p0, p1, l, t, shape).unwrap();
        assert!(
            (mv.duration() - t).abs() <= 1e-12 * t,
            "{k}: {} {t}",
            mv.duration()
        );
        assert_eq!(mv.eval(t).pos, p1);
        // The cruise speed, independently: bisection on the distance
        // a trapezoid of peak v covers in t at the mean accelerations.
        let (a, d) = (shape.mean(l.acceleration()), shape.mean(l.deceleration()));
        let covered = |v: f64| v * t - v * v * (0.5 / a + 0.5 / d);
        let (mut lo, mut hi) = (0.0f64, l.velocity().min(t / (0.5 / a + 0.5 / d) / 2.0));
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if covered(mid) < (p1 - p0).abs() {
                lo = mid
            } else {
                hi = mid
            }
        }
        let vp = mv.peak_velocity();
        assert!((vp - lo).abs() <= 1e-9 * lo.max(1.0), "{k}: {vp} {lo}");
        let (pv, pa) = sampled_peaks(&mv);
        assert!(pv <= l.velocity() * (1.0 + 1e-12), "{k}: {pv}");
        assert!(
            pa <= l.acceleration().max(l.deceleration()) * (1.0 + 1e-9),
            "{k}: {pa}"
        );
    }
    let l = lim(100.0, 400.0);
    let fastest = TimeOptimal::trapezoid(0.0, 50.0, l).unwrap().duration();
    assert_eq!(
        TimeOptimal::in_time(0.0, 50.0, l, fastest * 0.99, AccelShape::Constant),
        Err(Error::OutOfRange)
    );
    assert!(TimeOptimal::in_time(0.0, 50.0, l, fastest, AccelShape::Constant).is_ok());
    assert_eq!(
        TimeOptimal::in_time(0.0, 50.0, l, 0.0, AccelShape::Constant),
        Err(Error::NonPositiveDuration)
    );
}

/// A random 3-axis move for case `k`: shape (constant acceleration for
/// even `k`, sine for odd), limits, start and end.
#[allow(clippy::type_complexity)]
fn three_axes(
    r: &mut impl FnMut(f64, f64) -> f64,
    k: usize,
) -> (AccelShape, [Limits<f64>; 3], [f64; 3], [f64; 3]) {
    let shape = if k.is_multiple_of(2) {
        AccelShape::Constant
    } else {
        AccelShape::Sine
    };
    let lims = [(); 3].map(|_| lim(r(10.0, 300.0), r(50.0, 3000.0)));
    let from = [(); 3].map(|_| r(-100.0, 100.0));
    let to = [(); 3].map(|_| r(-100.0, 100.0));
    (shape, lims, from, to)
}

#[test]
fn time_synchronized_axes_take_the_slowest_axis_s_shortest_time_and_keep_their_limits() {
    let mut r = rng(0x5e11);
    let mut shorter = 0;
    for k in 0..1000 {
        let (shape, lims, from, to) = three_axes(&mut r, k);
        let ts = TimeSync::new(from, to, lims, shape).unwrap();
        // The shortest time of each axis alone, by the closed forms
        // (trapezoid when the distance allows the cruise, triangle
        // otherwise; a = d here).
        let own = |i: usize| {
            let (d, v) = ((to[i] - from[i]).abs(), lims[i].velocity());
            let a = shape.mean(lims[i].acceleration());
            if d >= v * v / a {
                d / v + v / a
            } else {
                2.0 * (d / a).sqrt()
            }
        };
        let want = (0..3).map(own).fold(0.0, f64::max);
        assert!(
            (ts.duration() - want).abs() <= 1e-9 * want,
            "{k}: {} {want}",
            ts.duration()
        );
        assert_eq!(ts.eval(ts.duration()).map(|s| s.pos), to);
        // Each axis alone in the common time, by TimeOptimal::in_time,
        // is what the stored shape gives, and within its limits.
        for i in 0..3 {
            let alone =
                TimeOptimal::in_time(from[i], to[i], lims[i], ts.duration(), shape).unwrap();
            let (pv, pa) = sampled_peaks(&alone);
            assert!(pv <= lims[i].velocity() * (1.0 + 1e-12), "{k}: {pv}");
            assert!(pa <= lims[i].acceleration() * (1.0 + 1e-9), "{k}: {pa}");
            for n in 0..=100 {
                let t = ts.duration() * f64::from(n) / 100.0;
                let (a, b) = (ts.eval(t)[i], alone.eval(t));
                assert!(
                    (a.pos - b.pos).abs() < 1e-9 * (1.0 + b.pos.abs()),
                    "{k}/{i} at {t}: {a:?} {b:?}"
                );
                assert!(
                    (a.vel - b.vel).abs() < 1e-7 * (1.0 + b.vel.abs()),
                    "{k}/{i} at {t}: {a:?} {b:?}"
                );
            }
        }
        let phase = SyncMove::synchronized(from, to, lims, shape)
            .unwrap()
            .unwrap();
        assert!(ts.duration() <= phase.duration() * (1.0 + 1e-12), "{k}");
        shorter += usize::from(ts.duration() < phase.duration() * (1.0 - 1e-6));
    }
    // The phase-synchronized move is longer in many random cases (400
    // of these 1000).
    assert!(shorter > 300, "{shorter} of 1000");
}

#[test]
fn phase_synchronized_axes_take_the_shortest_straight_line() {
    let mut r = rng(0xfa5e);
    for k in 0..2000 {
        let (shape, lims, from, to) = three_axes(&mut r, k);
        let mv = SyncMove::synchronized(from, to, lims, shape)
            .unwrap()
            .unwrap();
        // The fraction of travel under the tightest limits over the
        // distances, by the closed forms of a unit move.
        let d = |i: usize| (to[i] - from[i]).abs();
        let vs = (0..3)
            .map(|i| lims[i].velocity() / d(i))
            .fold(f64::INFINITY, f64::min);
        let as_ = (0..3)
            .map(|i| shape.mean(lims[i].acceleration()) / d(i))
            .fold(f64::INFINITY, f64::min);
        let want = if 1.0 >= vs * vs / as_ {
            1.0 / vs + vs / as_
        } else {
            2.0 * (1.0 / as_).sqrt()
        };
        assert!(
            (mv.duration() - want).abs() <= 1e-9 * want,
            "{k}: {} {want}",
            mv.duration()
        );
        let ts = TimeSync::new(from, to, lims, shape).unwrap();
        assert!(ts.duration() <= mv.duration() * (1.0 + 1e-12), "{k}");
        for n in 0..=400 {
            let t = mv.duration() * f64::from(n) / 400.0;
            let at = mv.eval(t);
            let frac = (at[0].pos - from[0]) / (to[0] - from[0]);
            for i in 0..3 {
                // A straight line: every axis at the same fraction.
                let fi = (at[i].pos - from[i]) / (to[i] - from[i]);
                assert!((fi - frac).abs() < 1e-9, "{k}/{i} at {t}: {fi} vs {frac}");
                assert!(
                    at[i].vel.abs() <= lims[i].velocity() * (1.0 + 1e-9),
                    "{k}/{i}"
                );
                assert!(
                    at[i].acc.abs() <= lims[i].acceleration() * (1.0 + 1e-9),
                    "{k}/{i}"
                );
            }
        }
    }
}

/// The rest-to-rest S-curve's duration in closed form (distance `d`,
/// limits `v`, `a`, `j`): ramps of `a/j` if the acceleration limit is
/// reached, cruise if the velocity limit is.
fn scurve_closed_form(d: f64, v: f64, a: f64, j: f64) -> f64 {
    // Speeding up to v: jerk ramps tj, whole phase ta.
    let ta = if v * j >= a * a {
        a / j + v / a
    } else {
        2.0 * (v / j).sqrt()
    };
    let cruise = d / v - ta;
    if cruise >= 0.0 {
        return 2.0 * ta + cruise;
    }
    if d >= 2.0 * a * a * a / (j * j) {
        let tj = a / j;
        2.0 * (tj / 2.0 + ((tj / 2.0).powi(2) + d / a).sqrt())
    } else {
        4.0 * (d / (2.0 * j)).cbrt()
    }
}

#[test]
fn jerk_limited_sync_in_both_ways_agrees_with_closed_forms_and_keeps_the_limits() {
    let mut r = rng(0x5c0e);
    for k in 0..1500 {
        let lims = [(); 3].map(|_| lim(r(10.0, 300.0), r(50.0, 3000.0)));
        let jerks = [(); 3].map(|_| r(500.0, 50_000.0));
        let from = [(); 3].map(|_| r(-100.0, 100.0));
        let to = [(); 3].map(|_| r(-100.0, 100.0));
        let d = |i: usize| (to[i] - from[i]).abs();
        let own = |i: usize| {
            scurve_closed_form(d(i), lims[i].velocity(), lims[i].acceleration(), jerks[i])
        };
        let ts =
            TimeSync::with_jerk(from, to, lims, AccelShape::Constant, jerks.map(Some)).unwrap();
        let want = (0..3).map(own).fold(0.0, f64::max);
        assert!(
            (ts.duration() - want).abs() <= 1e-9 * want,
            "{k}: {} {want}",
            ts.duration()
        );
        // Phase: the unit move under the tightest of each limit.
        let tight =
            |f: &dyn Fn(usize) -> f64| (0..3).map(|i| f(i) / d(i)).fold(f64::INFINITY, f64::min);
        let line = scurve_closed_form(
            1.0,
            tight(&|i| lims[i].velocity()),
            tight(&|i| lims[i].acceleration()),
            tight(&|i| jerks[i]),
        );
        let ph = JerkSyncMove::synchronized(from, to, lims, jerks.map(Some))
            .unwrap()
            .unwrap();
        assert!(
            (ph.duration() - line).abs() <= 1e-9 * line,
            "{k}: {} {line}",
            ph.duration()
        );
        assert!(ts.duration() <= ph.duration() * (1.0 + 1e-12), "{k}");
        let n = 2000;
        for (dur, eval) in [
            (
                ts.duration(),
                &(|t| ts.eval(t)) as &dyn Fn(f64) -> [Sample<f64>; 3],
            ),
            (
                ph.duration(),
                &(|t| ph.eval(t)) as &dyn Fn(f64) -> [Sample<f64>; 3],
            ),
        ] {
            let dt = dur / f64::from(n);
            let mut prev = eval(0.0);
            for m in 1..=n {
                let at = eval(dt * f64::from(m));
                for i in 0..3 {
                    assert!(
                        at[i].vel.abs() <= lims[i].velocity() * (1.0 + 1e-9),
                        "{k}/{i}"
                    );
                    assert!(
                        at[i].acc.abs() <= lims[i].acceleration() * (1.0 + 1e-9),
                        "{k}/{i}"
                    );
                    let jerk = (at[i].acc - prev[i].acc).abs() / dt;
                    assert!(
                        jerk <= jerks[i] * (1.0 + 1e-6),
                        "{k}/{i}: jerk {jerk} over {}",
                        jerks[i]
                    );
                }
                prev = at;
            }
            assert_eq!(eval(dur).map(|s| s.pos), to);
        }
    }
}

/// Checks a single-axis profile against its own derivatives, its limits
/// and its endpoints; returns the peak |v| and |a| seen.
fn profile_suite<P: Profile<f64, Output = Sample<f64>>>(
    p: &P,
    start: f64,
    v_start: f64,
    end: f64,
) -> (f64, f64) {
    let t_end = p.duration();
    assert_eq!(p.eval(0.0).pos, start);
    assert!((p.eval(0.0).vel - v_start).abs() < 1e-9);
    assert_eq!(p.eval(t_end), Sample::at_rest(end));
    assert_eq!(p.eval(t_end + 1.0), p.eval(t_end));
    assert_eq!(p.eval(-1.0), p.eval(0.0));
    assert_eq!(p.eval(f64::NAN), p.eval(0.0));
    let (mut vmax, mut amax) = (0.0f64, 0.0f64);
    let n = 2000;
    let mut prev = p.eval(0.0);
    for i in 1..=n {
        let t = t_end * i as f64 / n as f64;
        let s = p.eval(t);
        // Continuity of position and velocity between neighbours.
        let dt = t_end / n as f64;
        assert!(
            (s.pos - prev.pos).abs() <= (s.vel.abs().max(prev.vel.abs()) + 1e-9) * dt * 1.01 + 1e-9
        );
        assert!(
            (s.vel - prev.vel).abs() <= (s.acc.abs().max(prev.acc.abs()) + 1e-9) * dt * 1.01 + 1e-9
        );
        // Analytic velocity matches the numeric derivative.
        let h = t_end * 1e-7;
        if t > 2.0 * h && t < t_end - 2.0 * h {
            let dv = diff(|x| p.eval(x).pos, t, h);
            assert!(
                (dv - s.vel).abs() < 1e-5 * (1.0 + s.vel.abs()),
                "t={t} {dv} {}",
                s.vel
            );
        }
        vmax = vmax.max(s.vel.abs());
        amax = amax.max(s.acc.abs());
        prev = s;
    }
    (vmax, amax)
}

#[test]
fn trapezoid_duration_is_closed_form() {
    let (d, v, a) = (90.0, 180.0, 720.0);
    // Reaches vmax: d/vmax + vmax/amax.
    let mv = TimeOptimal::trapezoid(10.0, 10.0 + d, lim(v, a)).unwrap();
    assert!((mv.duration() - (d / v + v / a)).abs() < 1e-12);
    let (pv, pa) = profile_suite(&mv, 10.0, 0.0, 10.0 + d);
    assert!((pv - v).abs() < 1e-9 && (pa - a).abs() < 1e-9);
    let times: StdVec<f64> = mv.switch_times().collect();
    assert_eq!(times.len(), 4);
    assert!((times[1] - v / a).abs() < 1e-12 && (times[2] - (d / v)).abs() < 1e-12);
    // Does not reach vmax: 2·sqrt(d/amax), downwards too.
    let d = 20.0;
    let mv = TimeOptimal::trapezoid(0.0, -d, lim(v, a)).unwrap();
    assert!((mv.duration() - 2.0 * (d / a).sqrt()).abs() < 1e-12);
    let (pv, _) = profile_suite(&mv, 0.0, 0.0, -d);
    assert!((pv - (d * a).sqrt()).abs() < 1e-9);
}

#[test]
fn asymmetric_deceleration_closed_form() {
    let (d, v, a, dec) = (100.0, 50.0, 100.0, 25.0);
    let l = lim(v, a).with_deceleration(dec).unwrap();
    let mv = TimeOptimal::trapezoid(0.0, d, l).unwrap();
    let cruise = d / v - v / (2.0 * a) - v / (2.0 * dec);
    assert!((mv.duration() - (v / a + cruise + v / dec)).abs() < 1e-12);
    let (pv, pa) = profile_suite(&mv, 0.0, 0.0, d);
    assert!(pv <= v * (1.0 + 1e-12) && pa <= a * (1.0 + 1e-12));
    // Triangle: vp = sqrt(2 D a d / (a + d)).
    let mv = TimeOptimal::trapezoid(0.0, 10.0, l).unwrap();
    let vp = (2.0 * 10.0 * a * dec / (a + dec)).sqrt();
    assert!((mv.peak_velocity() - vp).abs() < 1e-12);
    assert!((mv.duration() - (vp / a + vp / dec)).abs() < 1e-12);
}

#[test]
fn sine_acceleration_peaks_at_the_limit() {
    let (d, v, a) = (90.0, 180.0, 720.0);
    let mv = TimeOptimal::sine(0.0, d, lim(v, a)).unwrap();
    // Mean acceleration of a half sine is 2a/π.
    let ae = 2.0 * a / core::f64::consts::PI;
    assert!((mv.duration() - (d / v + v / ae)).abs() < 1e-12);
    let (pv, pa) = profile_suite(&mv, 0.0, 0.0, d);
    assert!((pv - v).abs() < 1e-9);
    assert!(pa <= a * (1.0 + 1e-9) && pa > a * 0.999);
    // No acceleration jump at start or end.
    assert!(mv.eval(0.0).acc.abs() < 1e-9);
    assert!(mv.eval(mv.duration() - 1e-9).acc.abs() < 1e-3);
    // Triangle: D = vp²/ae → vp = sqrt(D·ae).
    let mv = TimeOptimal::sine(0.0, 5.0, lim(v, a)).unwrap();
    assert!((mv.peak_velocity() - (5.0 * ae).sqrt()).abs() < 1e-9);
}

#[test]
fn retarget_keeps_velocity_and_never_dips_when_heading_for_the_target() {
    let l = lim(100.0, 200.0);
    // Under way towards the target at 60/s, 50 to go.
    let mv = TimeOptimal::retarget(0.0, 60.0, 50.0, l).unwrap();
    let (pv, pa) = profile_suite(&mv, 0.0, 60.0, 50.0);
    assert!(pv <= 100.0 + 1e-9 && pa <= 200.0 + 1e-9);
    let min_speed = (1..1000)
        .map(|i| mv.eval(mv.duration() * i as f64 / 1000.0).vel)
        .fold(f64::INFINITY, f64::min);
    assert!(min_speed > 0.0, "dipped to {min_speed}");
    // Closed form: vp² = (2adD + d·v0²)/(a + d) = 200·50 + 1800 → > vmax → trapezoid.
    let t_up = (100.0 - 60.0) / 200.0;
    let t_down = 100.0 / 200.0;
    let cruise = (50.0 - (60.0 + 100.0) / 2.0 * t_up - 100.0 / 2.0 * t_down) / 100.0;
    assert!((mv.duration() - (t_up + cruise + t_down)).abs() < 1e-12);
}

#[test]
fn retarget_reverses_or_overshoots_continuously() {
    let l = lim(100.0, 200.0);
    // Heading away: stop first (v0/d), then come back.
    let mv = TimeOptimal::retarget(0.0, -40.0, 30.0, l).unwrap();
    profile_suite(&mv, 0.0, -40.0, 30.0);
    let t_stop = 40.0 / 200.0;
    assert!(mv.eval(t_stop).vel.abs() < 1e-9);
    let back = TimeOptimal::trapezoid(-40.0 * 40.0 / 400.0, 30.0, l).unwrap();
    assert!((mv.duration() - (t_stop + back.duration())).abs() < 1e-12);
    // Too fast to stop in time: overshoot, then return.
    let mv = TimeOptimal::retarget(0.0, 90.0, 5.0, l).unwrap();
    profile_suite(&mv, 0.0, 90.0, 5.0);
    let peak = (0..1000)
        .map(|i| mv.eval(mv.duration() * i as f64 / 1000.0).pos)
        .fold(0.0, f64::max);
    assert!((peak - 90.0 * 90.0 / 400.0).abs() < 1e-3);
    // Faster than the limit: slow to vmax without stopping.
    let mv = TimeOptimal::retarget(0.0, 150.0, 1000.0, l).unwrap();
    let (pv, _) = profile_suite(&mv, 0.0, 150.0, 1000.0);
    assert!(pv < 150.0 && mv.eval(0.0).vel == 150.0);
    assert!((mv.eval(50.0 / 200.0).vel - 100.0).abs() < 1e-9);
    // At the target but moving: comes back to it.
    let mv = TimeOptimal::retarget(3.0, 10.0, 3.0, l).unwrap();
    profile_suite(&mv, 3.0, 10.0, 3.0);
    // At rest at the target: nothing to do.
    let mv = TimeOptimal::retarget(3.0, 0.0, 3.0, l).unwrap();
    assert_eq!(mv.duration(), 0.0);
    assert_eq!(mv.eval(1.0), Sample::at_rest(3.0));
}

#[test]
fn bad_input_is_rejected() {
    assert_eq!(Limits::new(0.0, 1.0), Err(Error::NonPositiveLimit));
    assert_eq!(Limits::new(1.0, -1.0), Err(Error::NonPositiveLimit));
    assert_eq!(Limits::new(f64::NAN, 1.0), Err(Error::NotFinite));
    assert_eq!(
        lim(1.0, 1.0).with_deceleration(0.0),
        Err(Error::NonPositiveLimit)
    );
    assert_eq!(
        TimeOptimal::trapezoid(f64::INFINITY, 1.0, lim(1.0, 1.0)),
        Err(Error::NotFinite)
    );
    assert_eq!(
        Move::new([0.0], [1.0], 0.0, Linear),
        Err(Error::NonPositiveDuration)
    );
    assert_eq!(
        Move::new([0.0], [1.0], -1.0, Linear),
        Err(Error::NonPositiveDuration)
    );
    assert_eq!(
        Move::new([0.0], [f64::NAN], 1.0, Linear),
        Err(Error::NotFinite)
    );
    assert_eq!(
        Move::new([0.0], [1.0], f64::INFINITY, Linear),
        Err(Error::NotFinite)
    );
    let mut tl = Timeline::<f64, Linear, 1, 2>::new([0.0]).unwrap();
    assert_eq!(tl.push_dwell(0.0), Err(Error::NonPositiveDuration));
    tl.push_dwell(1.0).unwrap();
    tl.push_move([1.0], 1.0, Linear).unwrap();
    assert_eq!(tl.push_dwell(1.0), Err(Error::TooManyKeys));
    let mv = Move::new([0.0], [1.0], 1.0, Sine).unwrap();
    assert_eq!(mv.samples(0.0).err(), Some(Error::NonPositiveLimit));
    assert_eq!(mv.samples(f64::NAN).err(), Some(Error::NotFinite));
    assert_eq!(mv.samples(1e10).err(), Some(Error::TooManySamples));
}

#[test]
fn eased_move_scales_derivatives() {
    let e = ConstAccel::new(0.25, 0.75).unwrap();
    let mv = Move::new([10.0], [50.0], 4.0, e).unwrap();
    for i in 0..=40 {
        let t = i as f64 / 10.0;
        let [s] = mv.eval(t);
        let n = e.eval(t / 4.0);
        assert!((s.pos - (10.0 + 40.0 * n.pos)).abs() < 1e-12);
        assert!((s.vel - 40.0 * n.vel / 4.0).abs() < 1e-12);
        assert!((s.acc - 40.0 * n.acc / 16.0).abs() < 1e-12);
    }
    // Peak velocity: distance/duration · 2/(1 + t2 − t1).
    assert!((mv.eval(2.0)[0].vel - 40.0 / 4.0 * 2.0 / 1.5).abs() < 1e-12);
    assert_eq!(mv.eval(4.0)[0].pos, 50.0);
}

#[test]
fn sampler_includes_the_exact_end() {
    let mv = Move::new([0.0], [1.0], 1.0, Cubic).unwrap();
    let ts: StdVec<f64> = mv.samples(4.0).unwrap().map(|(t, _)| t).collect();
    assert_eq!(ts, [0.0, 0.25, 0.5, 0.75, 1.0]);
    let mv = Move::new([0.0], [1.0], 1.1, Cubic).unwrap();
    let it = mv.samples(4.0).unwrap();
    assert_eq!(it.len(), 6);
    let ts: StdVec<f64> = it.map(|(t, _)| t).collect();
    assert_eq!(ts, [0.0, 0.25, 0.5, 0.75, 1.0, 1.1]);
    // 0.3 s at 10 Hz: 0.1·3 rounds above 0.3; no near-duplicate sample.
    let mv = Move::new([0.0], [1.0], 0.3, Cubic).unwrap();
    let ts: StdVec<f64> = mv.samples(10.0).unwrap().map(|(t, _)| t).collect();
    assert_eq!(ts.len(), 4);
    assert_eq!(*ts.last().unwrap(), 0.3);
    // A zero-length profile gives just its end.
    let mv = TimeOptimal::trapezoid(1.0, 1.0, lim(1.0, 1.0)).unwrap();
    let v: StdVec<_> = mv.samples(100.0).unwrap().collect();
    assert_eq!(v, [(0.0, Sample::at_rest(1.0))]);
}

#[test]
fn timeline_is_continuous_and_finds_segments() {
    let mut tl = Timeline::<f64, AnyEase<f64>, 2, 8>::new([0.0, 5.0]).unwrap();
    tl.push_move([90.0, -10.0], 1.5, AnyEase::Sine).unwrap();
    tl.push_dwell(0.5).unwrap();
    tl.push_move([30.0, 0.0], 0.7, AnyEase::Cubic).unwrap();
    let sync = SyncMove::synchronized(
        tl.end(),
        [-20.0, 40.0],
        [lim(100.0, 300.0), lim(50.0, 100.0)],
        AccelShape::Sine,
    )
    .unwrap()
    .unwrap();
    tl.push_planned(sync.clone().map_ease(AnyEase::from))
        .unwrap();
    assert!((tl.duration() - (2.7 + sync.duration())).abs() < 1e-12);
    assert_eq!(tl.eval(-1.0), tl.eval(0.0));
    assert_eq!([tl.eval(0.0)[0].pos, tl.eval(0.0)[1].pos], [0.0, 5.0]);
    assert_eq!(tl.eval(1.75)[0], Sample::at_rest(90.0));
    assert_eq!(tl.eval(tl.duration())[1].pos, 40.0);
    // Against a linear scan at many times.
    let segs: StdVec<(f64, Step<f64, AnyEase<f64>, 2>)> =
        tl.steps().map(|(t, s)| (t, s.clone())).collect();
    for i in 0..1000 {
        let t = tl.duration() * i as f64 / 1000.0;
        let (t0, seg) = segs.iter().rev().find(|(t0, _)| *t0 <= t).unwrap();
        assert_eq!(tl.eval(t), seg.eval(t - t0));
    }
    // Position is continuous at every boundary.
    for (t0, _) in &segs {
        let (a, b) = (tl.eval(t0 - 1e-9), tl.eval(t0 + 1e-9));
        for k in 0..2 {
            assert!((a[k].pos - b[k].pos).abs() < 1e-6, "{t0}");
        }
    }
    let wrong_start = Move::new([1.0, 1.0], [2.0, 2.0], 1.0, AnyEase::Linear).unwrap();
    assert_eq!(tl.push_planned(wrong_start), Err(Error::NotContiguous));
}

#[test]
fn sync_with_equal_limits_takes_the_slowest_time() {
    let l = lim(100.0, 400.0);
    let mv = SyncMove::synchronized(
        [0.0, 0.0, 0.0],
        [90.0, -45.0, 10.0],
        [l; 3],
        AccelShape::Constant,
    )
    .unwrap()
    .unwrap();
    let slow = TimeOptimal::trapezoid(0.0, 90.0, l).unwrap();
    assert!((mv.duration() - slow.duration()).abs() < 1e-12);
    // All on one straight line in joint space.
    for i in 0..=100 {
        let [a, b, c] = mv.eval(mv.duration() * i as f64 / 100.0);
        assert!((b.pos + a.pos / 2.0).abs() < 1e-9 && (c.pos - a.pos / 9.0).abs() < 1e-9);
    }
    assert!(
        SyncMove::synchronized([1.0; 2], [1.0; 2], [l; 2], AccelShape::Sine)
            .unwrap()
            .is_none()
    );
}

#[test]
fn a_straight_line_takes_longer_than_the_slowest_axis_when_another_binds() {
    // Axis 0 is slowest alone, with a triangle; axis 1's velocity limit
    // is tight, so on a straight line it binds the pace of both.
    let l0 = lim(1000.0, 10.0);
    let l1 = lim(3.0, 1000.0);
    let mv = SyncMove::synchronized([0.0, 0.0], [10.0, 5.9], [l0, l1], AccelShape::Constant)
        .unwrap()
        .unwrap();
    let t0 = TimeOptimal::trapezoid(0.0, 10.0, l0).unwrap().duration();
    let t1 = TimeOptimal::trapezoid(0.0, 5.9, l1).unwrap().duration();
    assert!(t0 > t1);
    assert!(mv.duration() > t0);
    let peak1 = (0..=1000)
        .map(|i| mv.eval(mv.duration() * i as f64 / 1000.0)[1].vel.abs())
        .fold(0.0, f64::max);
    assert!(peak1 <= 3.0 * (1.0 + 1e-9) && peak1 > 2.99);
}

proptest! {
    #[test]
    fn planned_moves_never_exceed_their_limits(
        p0 in -500.0..500.0f64, p1 in -500.0..500.0f64, v0f in -1.5..1.5f64,
        v in 1.0..500.0f64, a in 1.0..2000.0f64, d in 1.0..2000.0f64, sine in any::<bool>(),
    ) {
        let l = Limits::new(v, a).unwrap().with_deceleration(d).unwrap();
        let shape = if sine { AccelShape::Sine } else { AccelShape::Constant };
        let v0 = if sine { 0.0 } else { v0f * v };
        let mv = TimeOptimal::plan(p0, v0, p1, l, shape).unwrap();
        let tol = 1e-6;
        prop_assert_eq!(mv.eval(mv.duration()).pos, p1);
        prop_assert!((mv.eval(0.0).vel - v0).abs() <= tol * v.max(v0.abs()));
        for i in 0..=500 {
            let s = mv.eval(mv.duration() * i as f64 / 500.0);
            prop_assert!(s.vel.abs() <= v.max(v0.abs()) * (1.0 + tol), "v {} > {}", s.vel, v);
            prop_assert!(s.acc.abs() <= a.max(d) * (1.0 + tol), "a {} > {}", s.acc, a.max(d));
        }
        // Speeding up respects a, slowing down respects d.
        for ph in &mv.phases {
            let lim = if ph.speeds_up() { a } else { d };
            prop_assert!(ph.peak_acc(shape) <= lim * (1.0 + tol));
        }
    }

    #[test]
    fn synchronized_axes_end_together_within_limits(
        ends in proptest::collection::vec(-300.0..300.0f64, 4),
        vs in proptest::collection::vec(1.0..400.0f64, 4),
        accs in proptest::collection::vec(1.0..2000.0f64, 4),
        sine in any::<bool>(),
    ) {
        let l: [Limits<f64>; 4] = core::array::from_fn(|i| Limits::new(vs[i], accs[i]).unwrap());
        let end: [f64; 4] = core::array::from_fn(|i| ends[i]);
        let shape = if sine { AccelShape::Sine } else { AccelShape::Constant };
        let mv = SyncMove::synchronized([0.0; 4], end, l, shape).unwrap().unwrap();
        let t = mv.duration();
        let slowest = (0..4).map(|i| TimeOptimal::plan(0.0, 0.0, end[i], l[i], shape).unwrap().duration()).fold(0.0, f64::max);
        prop_assert!(t >= slowest * (1.0 - 1e-12));
        let fin = mv.eval(t);
        for i in 0..4 {
            prop_assert_eq!(fin[i].pos, end[i]);
        }
        for k in 0..=400 {
            let s = mv.eval(t * k as f64 / 400.0);
            for i in 0..4 {
                prop_assert!(s[i].vel.abs() <= vs[i] * (1.0 + 1e-6), "axis {} v {} > {}", i, s[i].vel, vs[i]);
                prop_assert!(s[i].acc.abs() <= accs[i] * (1.0 + 1e-6), "axis {} a {} > {}", i, s[i].acc, accs[i]);
            }
            // Every axis is at the same fraction of its way.
            let f0 = s[0].pos / end[0];
            for i in 1..4 {
                prop_assert!((s[i].pos - f0 * end[i]).abs() < 1e-6 * (1.0 + end[i].abs()));
            }
        }
    }

    #[test]
    fn samples_are_evenly_spaced_and_end_exactly(dur in 0.01..20.0f64, rate in 1.0..2000.0f64) {
        let mv = Move::new([0.0], [1.0], dur, Linear).unwrap();
        let it = mv.samples(rate).unwrap();
        let n = it.len();
        let ts: StdVec<f64> = it.map(|(t, _)| t).collect();
        prop_assert_eq!(ts.len(), n);
        prop_assert_eq!(*ts.last().unwrap(), dur);
        prop_assert_eq!(ts[0], 0.0);
        for w in ts.windows(2) {
            prop_assert!(w[1] > w[0]);
            prop_assert!(w[1] - w[0] <= 1.0 / rate * (1.0 + 1e-9));
        }
        let expected = (dur * rate).floor() as usize + 1;
        prop_assert!(n == expected || n == expected + 1);
    }
}
