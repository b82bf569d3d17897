//! What the benchmark (benches/replan.rs) and the instruction count
//! (examples/count.rs) share: the reference table's moves, as a tracker
//! and as ruckig's input.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target, Tracker};

const TABLE: &str = include_str!("../../../core/testdata/track-ruckig.csv");

/// One move: per axis (p0 v0 a0 pf vf vmax amax jmax).
pub struct Move {
    pub sync: Sync,
    pub axes: Vec<[f64; 8]>,
}

/// The first `count` jerk-limited moves of `n` axes synchronized by `sync`.
pub fn moves(n: usize, sync: &str, count: usize) -> Vec<Move> {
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
pub fn tracker<const N: usize>(m: &Move) -> (Tracker<f64, N>, [Sample<f64>; N], Target<f64, N>) {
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

pub fn ruckig_input(m: &Move) -> ruckig::InputParameter {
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
