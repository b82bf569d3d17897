//! A replan, the tracker's and ruckig's, on the same state-to-state moves
//! (the reference table's: core/testdata/track-ruckig.csv), in one run.
//!
//! - `replan/<set>/servoease`: `Tracker::set_state`, `set_target` and the
//!   `step` that replans (and evaluates one tick), f64.
//! - `replan/<set>/ruckig`: `Ruckig::calculate` of the `ruckig` crate
//!   (its C++ library, through cxx: the wrapper copies the eleven input
//!   vectors into C++ on each call, which this time includes).
//!
//! After the groups, the mean of ruckig's own `calculation_duration` (timed
//! inside the C++ `update`, without the wrapper) for the same moves.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use std::hint::black_box;

const TABLE: &str = include_str!("../../../core/testdata/track-ruckig.csv");

/// One move: per axis (p0 v0 a0 pf vf vmax amax jmax).
struct Move {
    sync: Sync,
    axes: Vec<[f64; 8]>,
}

/// The first `count` jerk-limited moves of `n` axes synchronized by `sync`.
fn moves(n: usize, sync: &str, count: usize) -> Vec<Move> {
    TABLE
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            if f[0] != sync || f[1].parse::<usize>().ok()? != n {
                return None;
            }
            let axes: Vec<[f64; 8]> = (0..n)
                .map(|k| std::array::from_fn(|i| f[2 + 8 * k + i].parse().unwrap_or(f64::INFINITY)))
                .collect();
            if axes.iter().any(|a| a[7].is_infinite()) {
                return None;
            }
            let sync = match sync {
                "time" => Sync::Time,
                "phase" => Sync::Phase,
                _ => Sync::None,
            };
            Some(Move { sync, axes })
        })
        .take(count)
        .collect()
}

/// A tracker of `N` axes for a move, and its state and target.
fn tracker<const N: usize>(m: &Move) -> (Tracker<f64, N>, [Sample<f64>; N], Target<f64, N>) {
    let lim: [AxisLimits<f64>; N] = std::array::from_fn(|k| {
        let a = m.axes[k];
        AxisLimits::new(-1e6, 1e6, a[5], a[6], Some(a[7])).unwrap()
    });
    let tr = Tracker::new(lim, 1000.0, m.sync, [0.0; N]).unwrap();
    let state = std::array::from_fn(|k| Sample::new(m.axes[k][0], m.axes[k][1], m.axes[k][2]));
    let target = Target::passing(
        std::array::from_fn(|k| m.axes[k][3]),
        std::array::from_fn(|k| m.axes[k][4]),
    );
    (tr, state, target)
}

fn ruckig_input(m: &Move) -> ruckig::InputParameter {
    let n = m.axes.len();
    let mut inp = ruckig::InputParameter::new(n);
    let col = |i: usize| m.axes.iter().map(|a| a[i]).collect::<Vec<f64>>();
    inp.current_position = col(0);
    inp.current_velocity = col(1);
    inp.current_acceleration = col(2);
    inp.target_position = col(3);
    inp.target_velocity = col(4);
    inp.max_velocity = col(5);
    inp.max_acceleration = col(6);
    inp.max_jerk = col(7);
    inp.synchronization = match m.sync {
        Sync::Time => ruckig::Synchronization::Time,
        Sync::Phase => ruckig::Synchronization::Phase,
        Sync::None => ruckig::Synchronization::None,
    };
    inp
}

fn group<const N: usize>(c: &mut Criterion, name: &str, set: &[Move]) {
    let mut g = c.benchmark_group(format!("replan/{name}"));
    let mut ours: Vec<_> = set.iter().map(tracker::<N>).collect();
    let mut k = 0;
    g.bench_function("servoease", |b| {
        b.iter(|| {
            let (tr, state, target) = &mut ours[k % set.len()];
            k += 1;
            tr.set_state(*state).unwrap();
            tr.set_target(target).unwrap();
            black_box(tr.step()[0].pos)
        })
    });
    let mut inputs: Vec<_> = set.iter().map(ruckig_input).collect();
    let mut otg = ruckig::Ruckig::new_direct_and_offline(N);
    let mut traj = ruckig::Trajectory::new_direct(N);
    let mut k = 0;
    g.bench_function("ruckig", |b| {
        b.iter(|| {
            let inp = &mut inputs[k % set.len()];
            k += 1;
            black_box(otg.calculate(inp, &mut traj))
        })
    });
    g.finish();
    // Ruckig's own timing of its calculation, without the wrapper: update
    // recalculates when the input changes (each move in turn, many times).
    let mut otg = ruckig::Ruckig::new_direct(N, 0.001);
    let mut out = ruckig::OutputParameter::new_direct(N);
    let (mut sum, mut count) = (0.0, 0);
    for _ in 0..200 {
        for inp in inputs.iter_mut() {
            otg.update(inp, &mut out);
            if out.new_calculation {
                sum += out.calculation_duration;
                count += 1;
            }
        }
    }
    eprintln!(
        "replan/{name}/ruckig-internal: mean calculation_duration {:.3} µs over {count} calculations",
        sum / f64::from(count)
    );
}

fn replan(c: &mut Criterion) {
    group::<1>(c, "1-axis", &moves(1, "none", 500));
    group::<3>(c, "3-axis-time", &moves(3, "time", 200));
    group::<3>(c, "3-axis-none", &moves(3, "none", 200));
}

criterion_group!(benches, replan);
criterion_main!(benches);
