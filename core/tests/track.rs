//! The tracker, through its public API, against ruckig's tables
//! (scripts/tracker-reference.py), closed forms, and random target
//! streams. An integration test: its own crate, with `std`; the library
//! stays `no_std` and panic-free.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::needless_range_loop,
    missing_docs
)]

use proptest::prelude::*;
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use servoease::{Error, Sample};

const MOVES: &str = include_str!("../testdata/track-ruckig.csv");
const ONLINE: &str = include_str!("../testdata/track-online-ruckig.csv");
/// As `MOVES`, from states whose velocity would pass its limit: ruckig
/// brakes first.
const BRAKES: &str = include_str!("../testdata/track-brake-ruckig.csv");

fn num(s: &str) -> f64 {
    if s == "inf" {
        f64::INFINITY
    } else {
        s.parse().unwrap()
    }
}

fn limits(v: f64, a: f64, j: f64) -> AxisLimits<f64> {
    AxisLimits::new(-1e6, 1e6, v, a, j.is_finite().then_some(j)).unwrap()
}

fn sync_of(s: &str) -> Sync {
    match s {
        "time" => Sync::Time,
        "phase" => Sync::Phase,
        _ => Sync::None,
    }
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(1.0)
}

/// One state-to-state move of the table: a tracker set in the state, one
/// replan, and the motions it planned.
struct Case {
    sync: Sync,
    n: usize,
    axes: [[f64; 8]; 3],
    duration: f64,
    positions: [[f64; 3]; 3],
    /// How far ruckig's own profile of each axis ends from its target.
    miss: [f64; 3],
}

fn cases() -> impl Iterator<Item = Case> {
    cases_of(MOVES)
}

fn cases_of(table: &'static str) -> impl Iterator<Item = Case> {
    table.lines().filter(|l| !l.starts_with('#')).map(|l| {
        let f: Vec<&str> = l.split(' ').collect();
        let n: usize = f[1].parse().unwrap();
        let mut axes = [[0.0; 8]; 3];
        for k in 0..n {
            for i in 0..8 {
                axes[k][i] = num(f[2 + 8 * k + i]);
            }
        }
        let duration = num(f[2 + 8 * n]);
        let mut positions = [[0.0; 3]; 3];
        let mut miss = [0.0; 3];
        for k in 0..n {
            let g: Vec<f64> = f[3 + 8 * n + k].split(';').map(num).collect();
            positions[k] = [g[0], g[1], g[2]];
            miss[k] = g[3];
        }
        Case {
            sync: sync_of(f[0]),
            n,
            axes,
            duration,
            positions,
            miss,
        }
    })
}

/// A tracker of `N` axes in `state`, moving to `target`, stepped at
/// `rate_hz`: the plan does not depend on the rate, so the first step
/// lands where the plan is at `1 / rate_hz`.
fn placed<const N: usize>(
    lim: [AxisLimits<f64>; N],
    sync: Sync,
    rate_hz: f64,
    state: [Sample<f64>; N],
    target: &Target<f64, N>,
) -> Tracker<f64, N> {
    let mut tr = Tracker::new(lim, rate_hz, sync, state.map(|s| s.pos)).unwrap();
    tr.set_state(state).unwrap();
    tr.set_target(target).unwrap();
    tr
}

/// A case on a tracker of `N` axes at `rate_hz`, before its first step.
fn plan<const N: usize>(c: &Case, rate_hz: f64) -> Tracker<f64, N> {
    let lim = core::array::from_fn(|k| {
        let a = c.axes[k];
        limits(a[5], a[6], a[7])
    });
    let state = core::array::from_fn(|k| Sample::new(c.axes[k][0], c.axes[k][1], c.axes[k][2]));
    let pos: [f64; N] = core::array::from_fn(|k| c.axes[k][3]);
    let vel: [f64; N] = core::array::from_fn(|k| c.axes[k][4]);
    placed(lim, c.sync, rate_hz, state, &Target::passing(pos, vel))
}

/// Where the plan of a case has each axis after `t` seconds.
fn at<const N: usize>(c: &Case, t: f64) -> [Sample<f64>; N] {
    *plan::<N>(c, 1.0 / t).step()
}

fn check_case<const N: usize>(c: &Case, worst: &mut (f64, f64)) -> bool {
    // When each axis arrives: after the first step of 1 ms, what is left.
    let mut first = plan::<N>(c, 1000.0);
    first.step();
    let arrives = first.time_to_target().map(|t| t + 1e-3);
    let arrive = arrives.iter().copied().fold(0.0, f64::max);
    let ed = rel(arrive, c.duration, c.duration);
    worst.0 = worst.0.max(ed);
    let mut ok = ed < 1e-9;
    // Ticks at the quarters of ruckig's duration.
    let mut quarters = plan::<N>(c, 4.0 / c.duration);
    let q: [[Sample<f64>; N]; 3] = core::array::from_fn(|_| *quarters.step());
    for k in 0..N {
        // Ours arrives at the target to rounding.
        let a = c.axes[k];
        let end = at::<N>(c, arrives[k])[k];
        ok &= rel(end.pos, a[3], a[3].abs()) < 1e-12 && (end.vel - a[4]).abs() < 1e-12;
        for i in 0..3 {
            let t = c.duration * (i + 1) as f64 / 4.0;
            // Past its arrival ruckig coasts on at the target velocity;
            // the tracker stops (by design): compare with the coast.
            let p = if t > arrives[k] {
                a[3] + a[4] * (t - arrives[k])
            } else {
                q[i][k].pos
            };
            let want = c.positions[k][i];
            // Ruckig accepts a profile that ends up to 1e-8 from its
            // target; where it does, ours may differ by as much.
            let e = rel(p, want, want.abs()) - c.miss[k].abs() / want.abs().max(1.0);
            worst.1 = worst.1.max(e);
            ok &= e < 1e-9;
        }
    }
    ok
}

#[test]
fn state_to_state_moves_equal_ruckig() {
    let (mut total, mut bad) = (0, Vec::new());
    let mut worst = (0.0, 0.0);
    let mut per = [(0, 0); 3];
    for (row, c) in cases().enumerate() {
        let ok = if c.n == 1 {
            check_case::<1>(&c, &mut worst)
        } else {
            check_case::<3>(&c, &mut worst)
        };
        total += 1;
        let s = if c.n == 1 {
            0
        } else {
            1 + (c.sync != Sync::Time) as usize
        };
        per[s].0 += 1;
        if !ok {
            per[s].1 += 1;
            bad.push(row + 2);
        }
    }
    assert!(total >= 3000 + 900, "{total} cases");
    assert!(
        bad.is_empty(),
        "{} of {total} differ from ruckig (one axis, time, phase/none: {per:?}); worst duration {:.1e}, position {:.1e}; lines {:?}",
        bad.len(),
        worst.0,
        worst.1,
        &bad[..bad.len().min(20)]
    );
}

#[test]
fn moves_from_states_past_the_velocity_limit_equal_ruckig_and_its_brake() {
    // The first table's states ramp their acceleration to zero within the
    // velocity limit; these would pass it (set_state accepts them: the
    // velocity and acceleration are within their limits), and ruckig
    // brakes back to the limit first. 400 one-axis moves, 200 three-axis
    // in time sync whose first axis so starts.
    let (mut total, mut bad) = (0, Vec::new());
    let mut worst = (0.0, 0.0);
    for (row, c) in cases_of(BRAKES).enumerate() {
        let ok = if c.n == 1 {
            check_case::<1>(&c, &mut worst)
        } else {
            check_case::<3>(&c, &mut worst)
        };
        total += 1;
        if !ok {
            bad.push(row + 2);
        }
    }
    assert!(total >= 600, "{total} cases");
    assert!(
        bad.is_empty(),
        "{} of {total} differ from ruckig; worst duration {:.1e}, position {:.1e}; lines {:?}",
        bad.len(),
        worst.0,
        worst.1,
        &bad[..bad.len().min(20)]
    );
}

/// How one online run compared with ruckig's (its fields are read in the
/// failure message).
#[derive(Debug)]
#[allow(dead_code)]
enum Online {
    /// Every tick within 1e-9.
    Equal,
    /// Equal up to a replan where ruckig's synchronized duration is longer
    /// than needed and ours, shorter, was checked against the limits: ruckig
    /// takes the durations between two of an axis's time-optimal
    /// candidates as blocked (its `Block::calculate_block`), where the
    /// family here shows a motion of every such duration. The ticks after
    /// it differ, as they must.
    Faster { tick: usize, ours: f64, ruckig: f64 },
    /// A tick off by this much.
    Off(f64),
}

#[test]
fn online_runs_equal_ruckig_tick_by_tick() {
    let mut lines = ONLINE.lines().filter(|l| !l.starts_with('#')).peekable();
    let mut runs = Vec::new();
    while let Some(head) = lines.next() {
        let f: Vec<&str> = head.split(' ').collect();
        assert_eq!(f[0], "run");
        let (sync, rate, n) = (sync_of(f[1]), num(f[2]), f[3].parse::<usize>().unwrap());
        let mut lim = [limits(1.0, 1.0, 1.0); 3];
        for l in lim.iter_mut().take(n) {
            let g: Vec<f64> = lines.next().unwrap().split(' ').skip(1).map(num).collect();
            *l = limits(g[0], g[1], g[2]);
        }
        let start: Vec<f64> = lines.next().unwrap().split(' ').skip(1).map(num).collect();
        let mut run = Vec::new();
        while let Some(l) = lines.next_if(|l| !l.starts_with("run")) {
            run.push(l);
        }
        let got = match n {
            1 => online::<1>(sync, rate, &lim, &start, &run),
            2 => online::<2>(sync, rate, &lim, &start, &run),
            _ => online::<3>(sync, rate, &lim, &start, &run),
        };
        runs.push((sync, n, got));
    }
    assert!(runs.len() >= 10);
    let equal = runs.iter().filter(|r| matches!(r.2, Online::Equal)).count();
    assert!(
        runs.iter().all(|r| !matches!(r.2, Online::Off(_))),
        "{runs:#?}"
    );
    // Most runs never meet a blocked interval of ruckig's.
    assert!(equal * 4 >= runs.len() * 3, "{runs:#?}");
}

fn online<const N: usize>(
    sync: Sync,
    rate: f64,
    lim: &[AxisLimits<f64>; 3],
    start: &[f64],
    run: &[&str],
) -> Online {
    let lim: [AxisLimits<f64>; N] = core::array::from_fn(|k| lim[k]);
    let start: [f64; N] = core::array::from_fn(|k| start[k]);
    let mut tr = Tracker::new(lim, rate, sync, start).unwrap();
    let mut worst: f64 = 0.0;
    let mut planned: Option<f64> = None;
    for l in run {
        let f: Vec<&str> = l.split(' ').collect();
        let g: Vec<f64> = f[2..].iter().map(|x| num(x)).collect();
        if f[0] == "target" {
            let p: [f64; N] = core::array::from_fn(|k| g[k]);
            let v: [f64; N] = core::array::from_fn(|k| g[N + k]);
            tr.set_target(&Target::passing(p, v)).unwrap();
            planned = Some(g[2 * N]);
            continue;
        }
        let before = *tr.state();
        let s = *tr.step();
        if let Some(ruckig) = planned.take() {
            let arrives = tr.time_to_target().map(|t| t + tr.period());
            let ours = arrives.iter().copied().fold(0.0, f64::max);
            if rel(ours, ruckig, ruckig) >= 1e-9 {
                assert!(ours < ruckig, "{l}: ours {ours} s, ruckig's {ruckig} s");
                check_motions(lim, sync, before, tr.target(), arrives);
                return Online::Faster {
                    tick: f[1].parse().unwrap(),
                    ours,
                    ruckig,
                };
            }
        }
        for k in 0..N {
            worst = worst.max(rel(s[k].pos, g[k], g[k].abs()));
        }
    }
    if worst < 1e-9 {
        Online::Equal
    } else {
        Online::Off(worst)
    }
}

/// The motions planned from `state` to `target`: sampled finely, inside
/// every limit, and each axis at its target when it `arrives`.
fn check_motions<const N: usize>(
    lim: [AxisLimits<f64>; N],
    sync: Sync,
    state: [Sample<f64>; N],
    target: &Target<f64, N>,
    arrives: [f64; N],
) {
    let h = 1e-4;
    let mut fine = placed(lim, sync, 1.0 / h, state, target);
    let mut prev = state;
    let last = arrives.iter().copied().fold(0.0, f64::max);
    let mut t = 0.0;
    while t < last {
        t += h;
        let s = *fine.step();
        for k in 0..N {
            let l = lim[k];
            assert!(
                s[k].vel.abs() <= l.max_velocity() * (1.0 + 1e-9),
                "axis {k} at {t}: v {}",
                s[k].vel
            );
            assert!(
                s[k].acc.abs() <= l.max_acceleration() * (1.0 + 1e-9),
                "axis {k} at {t}: a {}",
                s[k].acc
            );
            if let Some(j) = l.max_jerk() {
                assert!(
                    (s[k].acc - prev[k].acc).abs() <= j * h * (1.0 + 1e-6),
                    "axis {k} at {t}: jerk"
                );
            }
        }
        prev = s;
    }
    for k in 0..N {
        let end = placed(lim, sync, 1.0 / arrives[k], state, target).step()[k];
        assert!(
            (end.pos - target.position[k]).abs() < 1e-9,
            "axis {k} ends at {}",
            end.pos
        );
        assert!(
            (end.vel - target.velocity[k]).abs() < 1e-9,
            "axis {k} ends at v {}",
            end.vel
        );
    }
}

#[test]
fn a_via_point_stops_where_the_docs_say() {
    // Jerk-limited: 2/s with a = 4, j = 20: |v|·j = 40 ≥ a² = 16, so the
    // stop holds the acceleration limit: p + v·(|v|/a + a/j)/2.
    let lim = AxisLimits::new(-100.0_f64, 100.0, 3.0, 4.0, Some(20.0)).unwrap();
    let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    tr.set_target(&Target::passing([1.0], [2.0])).unwrap();
    while !tr.is_settled() {
        tr.step();
    }
    let want = 1.0 + 2.0 * (2.0 / 4.0 + 4.0 / 20.0) / 2.0;
    assert!(
        (tr.state()[0].pos - want).abs() < 1e-12,
        "{}",
        tr.state()[0].pos
    );
    // Without a jerk limit: p + v·|v|/(2a).
    let lim = AxisLimits::new(-100.0_f64, 100.0, 3.0, 4.0, None).unwrap();
    let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    tr.set_target(&Target::passing([1.0], [-2.0])).unwrap();
    while !tr.is_settled() {
        tr.step();
    }
    assert!((tr.state()[0].pos - (1.0 - 4.0 / 8.0)).abs() < 1e-12);
}

#[test]
fn a_rest_to_rest_move_takes_the_closed_form_time() {
    // 1 unit at 1/s, 2/s², 5/s³: d/v + v/a + a/j = 1.9 s, as SCurve's.
    use servoease::{Limits, Profile, SCurve};
    let mut tr = Tracker::new([limits(1.0, 2.0, 5.0)], 1000.0, Sync::Time, [0.0]).unwrap();
    tr.set_target(&Target::at([1.0])).unwrap();
    tr.step();
    let took = tr.time_to_target()[0] + tr.period();
    assert!((took - 1.9).abs() < 1e-12, "{took}");
    let sc = SCurve::rest_to_rest(0.0, 1.0, Limits::new(1.0, 2.0).unwrap(), 5.0).unwrap();
    assert!((took - sc.duration()).abs() < 1e-12);
}

#[test]
fn targets_beyond_the_bounds_are_clamped_and_counted() {
    let lim = AxisLimits::new(-1.0, 1.0, 2.0, 4.0, Some(40.0)).unwrap();
    let mut tr = Tracker::new([lim, lim], 50.0, Sync::Time, [0.0, 0.0]).unwrap();
    tr.set_target(&Target::at([5.0, 0.5])).unwrap();
    assert_eq!(tr.target().position, [1.0, 0.5]);
    assert_eq!(tr.clamped(), 1);
    assert_eq!(
        tr.set_target(&Target::at([f64::NAN, 0.0])),
        Err(Error::NotFinite)
    );
    assert_eq!(
        tr.target().position,
        [1.0, 0.5],
        "a bad target changes nothing"
    );
    // A via point next to a bound: its velocity lowered so the stop ends at it.
    tr.set_target(&Target::passing([0.9, 0.0], [2.0, 0.0]))
        .unwrap();
    assert!(tr.target().velocity[0] < 2.0 && tr.target().velocity[0] > 0.0);
    assert_eq!(tr.clamped(), 2);
    while !tr.is_settled() {
        tr.step();
    }
    assert!(
        (tr.state()[0].pos - 1.0).abs() < 1e-9,
        "{}",
        tr.state()[0].pos
    );
}

#[test]
fn bad_limits_are_refused() {
    assert_eq!(
        AxisLimits::new(1.0, -1.0, 1.0, 1.0, None).err(),
        Some(Error::ParametersOutOfOrder)
    );
    assert_eq!(
        AxisLimits::new(-1.0, 1.0, 0.0, 1.0, None).err(),
        Some(Error::NonPositiveLimit)
    );
    assert_eq!(
        AxisLimits::new(-1.0, 1.0, 1.0, 1.0, Some(f64::NAN)).err(),
        Some(Error::NotFinite)
    );
    let lim = AxisLimits::new(-1.0, 1.0, 1.0, 1.0, None).unwrap();
    assert_eq!(
        Tracker::new([lim], 50.0, Sync::Time, [2.0]).err(),
        Some(Error::OutOfRange)
    );
}

/// One random target: a tick, a position (some beyond the bounds) and a
/// velocity (some beyond the limit).
fn target() -> impl Strategy<Value = (u16, [f64; 2], [f64; 2])> {
    (
        0u16..60,
        prop::array::uniform2(-1.5f64..1.5),
        prop::array::uniform2(prop_oneof![Just(0.0), -3.0f64..3.0]),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random target streams (jumps, reversals, targets beyond the bounds,
    /// at random ticks): every tick inside the bounds and the limits, no
    /// NaN, and at the end at rest at the last target.
    #[test]
    fn every_tick_stays_within_bounds_and_limits(
        targets in prop::collection::vec(target(), 1..12),
        jerk in prop_oneof![Just(None), (5.0f64..400.0).prop_map(Some)],
        sync in prop_oneof![Just(Sync::Time), Just(Sync::Phase), Just(Sync::None)],
        vmax in 0.5f64..3.0,
        amax in 1.0f64..20.0,
        halt_after in prop::option::of(0usize..12),
    ) {
        let lim = AxisLimits::new(-1.0, 1.0, vmax, amax, jerk).unwrap();
        let lim2 = AxisLimits::new(-0.5, 1.0, vmax * 0.7, amax * 1.3, jerk.map(|j| j * 0.5)).unwrap();
        let mut tr = Tracker::new([lim, lim2], 100.0, sync, [0.0, 0.0]).unwrap();
        let dt = tr.period();
        let mut prev = *tr.state();
        let tol = 1e-6;
        let check = |s: &[Sample<f64>; 2], prev: &mut [Sample<f64>; 2]| -> Result<(), TestCaseError> {
            for (k, l) in [lim, lim2].iter().enumerate() {
                let a = s[k];
                prop_assert!(a.pos.is_finite() && a.vel.is_finite() && a.acc.is_finite());
                prop_assert!(a.pos >= l.min() - tol && a.pos <= l.max() + tol, "axis {k} at {}", a.pos);
                prop_assert!(a.vel.abs() <= l.max_velocity() * (1.0 + tol), "axis {k} v {}", a.vel);
                prop_assert!(a.acc.abs() <= l.max_acceleration() * (1.0 + tol), "axis {k} a {}", a.acc);
                if let Some(j) = l.max_jerk() {
                    let jk = (a.acc - prev[k].acc) / dt;
                    prop_assert!(jk.abs() <= j * (1.0 + tol), "axis {k} jerk {jk}");
                }
                // Velocity is the integral of the acceleration: no jump.
                let dv = a.vel - prev[k].vel;
                prop_assert!(dv.abs() <= l.max_acceleration() * dt * (1.0 + tol) + 1e-12, "axis {k} dv {dv}");
            }
            *prev = *s;
            Ok(())
        };
        for (i, (wait, p, v)) in targets.iter().enumerate() {
            tr.set_target(&Target::passing(*p, *v)).unwrap();
            for _ in 0..*wait {
                let s = *tr.step();
                check(&s, &mut prev)?;
            }
            if halt_after == Some(i) {
                // A feed hold: to rest, within the limits, and (each axis
                // on its own) without turning back, but where the present
                // acceleration carries the velocity through zero first.
                tr.halt();
                let mut last_sign = tr.state().map(|s| s.vel.signum());
                let mut flips = [0u32; 2];
                let mut n = 0;
                while !tr.is_settled() && n < 100_000 {
                    let s = *tr.step();
                    check(&s, &mut prev)?;
                    for k in 0..2 {
                        if s[k].vel.abs() > 1e-9 && s[k].vel.signum() != last_sign[k] {
                            flips[k] += 1;
                            last_sign[k] = s[k].vel.signum();
                        }
                    }
                    n += 1;
                }
                if sync == Sync::None {
                    prop_assert!(flips[0] <= 1 && flips[1] <= 1, "turns back: {flips:?}");
                }
                prop_assert!(tr.is_settled());
            }
        }
        let last = *tr.target();
        tr.set_target(&Target::at(last.position)).unwrap();
        let mut n = 0;
        while !tr.is_settled() && n < 100_000 {
            let s = *tr.step();
            check(&s, &mut prev)?;
            n += 1;
        }
        prop_assert!(tr.is_settled());
        for k in 0..2 {
            prop_assert!((tr.state()[k].pos - last.position[k]).abs() < 1e-9);
        }
    }
}

#[test]
fn f32_tracks_like_f64() {
    let l64 = AxisLimits::new(-90.0, 90.0, 180.0, 720.0, Some(5000.0)).unwrap();
    let l32 = AxisLimits::new(-90.0f32, 90.0, 180.0, 720.0, Some(5000.0)).unwrap();
    let mut a = Tracker::new([l64; 2], 100.0, Sync::Time, [0.0, 0.0]).unwrap();
    let mut b = Tracker::new([l32; 2], 100.0, Sync::Time, [0.0, 0.0]).unwrap();
    a.set_target(&Target::passing([60.0, -20.0], [30.0, 0.0]))
        .unwrap();
    b.set_target(&Target::passing([60.0, -20.0], [30.0, 0.0]))
        .unwrap();
    for _ in 0..200 {
        let (x, y) = (*a.step(), *b.step());
        for k in 0..2 {
            assert!((x[k].pos - f64::from(y[k].pos)).abs() < 1e-2, "{x:?} {y:?}");
        }
    }
}

/// Found by the property test: a via point moving away from a bound
/// close behind it (the axis must turn beyond it to pass at that speed)
/// has its velocity lowered, and from a state whose own motion turns
/// short of the other bound (with an acceleration no stop to rest allows),
/// the axis keeps that motion until it can stop inside.
#[test]
fn a_via_point_needs_room_behind_it_too() {
    let (vmax, amax, jerk) = (2.1866071513486975, 8.732727091651183, 40.646690153060746);
    let lim = AxisLimits::new(-0.5, 1.0, vmax * 0.7, amax * 1.3, Some(jerk * 0.5)).unwrap();
    let mut tr = Tracker::new([lim], 100.0, Sync::Time, [0.0]).unwrap();
    tr.set_target(&Target::passing(
        [-0.22004625319402304],
        [1.2006681716015368],
    ))
    .unwrap();
    let stops = |v: f64| {
        // The jerk-limited stop from v without reaching the acceleration
        // limit: v·sqrt(v/j) (the module docs).
        v * (v / (jerk * 0.5)).sqrt()
    };
    let v = tr.target().velocity[0];
    assert!(v < 1.2006681716015368, "lowered: {v}");
    assert!(
        (-0.22004625319402304 - stops(v) - -0.5).abs() < 1e-9,
        "to the room behind: {v}"
    );
    let mut low: f64 = 0.0;
    for _ in 0..24 {
        low = low.min(tr.step()[0].pos);
    }
    tr.set_target(&Target::passing(
        [0.7326619928995838],
        [-2.9830838426515918],
    ))
    .unwrap();
    while !tr.is_settled() {
        let s = tr.step()[0];
        low = low.min(s.pos);
        assert!(s.pos <= 1.0 + 1e-9, "{s:?}");
    }
    assert!(low >= -0.5 - 1e-9, "{low}");
}

/// f32 against f64 over many target streams (a firmware's type against
/// the host's): the same motions, to f32's rounding, synchronization and
/// all (a tolerance fixed at 1e-9 once made f32 drop the sync).
#[test]
fn f32_tracks_like_f64_over_many_streams() {
    let mut seed = 0x05ee_df32_u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let l64 = AxisLimits::new(-90.0, 90.0, 180.0, 720.0, Some(5000.0)).unwrap();
    let l32 = AxisLimits::new(-90.0f32, 90.0, 180.0, 720.0, Some(5000.0)).unwrap();
    let mut worst: f64 = 0.0;
    for sync in [Sync::Time, Sync::Phase, Sync::None] {
        let mut a = Tracker::new([l64; 3], 100.0, sync, [0.0; 3]).unwrap();
        let mut b = Tracker::new([l32; 3], 100.0, sync, [0.0; 3]).unwrap();
        for _ in 0..40 {
            let p: [f64; 3] = core::array::from_fn(|_| next() * 160.0 - 80.0);
            let v: [f64; 3] = core::array::from_fn(|_| {
                if next() < 0.5 {
                    0.0
                } else {
                    next() * 60.0 - 30.0
                }
            });
            a.set_target(&Target::passing(p, v)).unwrap();
            b.set_target(&Target::passing(p.map(|x| x as f32), v.map(|x| x as f32)))
                .unwrap();
            let ticks = 3 + (next() * 40.0) as usize;
            for _ in 0..ticks {
                let (x, y) = (*a.step(), *b.step());
                for k in 0..3 {
                    worst = worst.max((x[k].pos - f64::from(y[k].pos)).abs());
                }
            }
        }
    }
    // Degrees: f32 resolves 90° to 8e-6; the replans compound it.
    assert!(worst < 0.05, "{worst}");
}
