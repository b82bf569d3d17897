//! Replans the reference table's first single-axis moves (500, or with
//! `time3` as its argument its first 200 three-axis moves in time sync)
//! 20 times each: a fixed workload for `valgrind --tool=callgrind`, whose
//! instruction count per replan BENCHMARKS.md gives beside criterion's
//! time (benches/ruckig-compare).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use std::hint::black_box;

const TABLE: &str = include_str!("../testdata/track-ruckig.csv");

/// A tracker with the state and target of one move.
type Move<const N: usize> = (Tracker<f64, N>, [Sample<f64>; N], Target<f64, N>);

/// The first `count` jerk-limited moves of `N` axes in the table's rows
/// starting with `prefix`, as trackers with their states and targets.
fn moves<const N: usize>(prefix: &str, sync: Sync, count: usize) -> Vec<Move<N>> {
    let mut set = Vec::new();
    for l in TABLE.lines().filter(|l| l.starts_with(prefix)) {
        let f: Vec<f64> = l
            .split(' ')
            .skip(2)
            .take(8 * N)
            .map(|x| x.parse().unwrap_or(f64::INFINITY))
            .collect();
        let axis = |k: usize| &f[8 * k..8 * k + 8];
        if (0..N).any(|k| axis(k)[7].is_infinite()) {
            continue;
        }
        let lim = std::array::from_fn(|k| {
            let a = axis(k);
            AxisLimits::new(-1e6, 1e6, a[5], a[6], Some(a[7])).unwrap()
        });
        let tr = Tracker::new(lim, 1000.0, sync, [0.0; N]).unwrap();
        let state = std::array::from_fn(|k| Sample::new(axis(k)[0], axis(k)[1], axis(k)[2]));
        let target = Target::passing(
            std::array::from_fn(|k| axis(k)[3]),
            std::array::from_fn(|k| axis(k)[4]),
        );
        set.push((tr, state, target));
        if set.len() == count {
            break;
        }
    }
    set
}

fn run<const N: usize>(mut set: Vec<Move<N>>) -> f64 {
    let mut total = 0.0;
    for _ in 0..20 {
        for (tr, s, t) in set.iter_mut() {
            tr.set_state(*s).unwrap();
            tr.set_target(t).unwrap();
            total += black_box(tr.step()[0].pos);
        }
    }
    total
}

fn main() {
    let total = if std::env::args().nth(1).as_deref() == Some("time3") {
        run(moves::<3>("time 3 ", Sync::Time, 200))
    } else {
        run(moves::<1>("none 1 ", Sync::None, 500))
    };
    println!("{total}");
}
