//! Replans the reference table's first 500 single-axis moves 20 times
//! each: a fixed workload for `valgrind --tool=callgrind`, whose
//! instruction count per replan BENCHMARKS.md gives beside criterion's
//! time (benches/ruckig-compare).
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use std::hint::black_box;

const TABLE: &str = include_str!("../testdata/track-ruckig.csv");

fn main() {
    let mut set = Vec::new();
    for l in TABLE.lines().filter(|l| l.starts_with("none 1 ")) {
        let f: Vec<f64> = l
            .split(' ')
            .skip(2)
            .take(8)
            .map(|x| x.parse().unwrap_or(f64::INFINITY))
            .collect();
        if f[7].is_infinite() {
            continue;
        }
        let lim = AxisLimits::new(-1e6, 1e6, f[5], f[6], Some(f[7])).unwrap();
        let tr = Tracker::new([lim], 1000.0, Sync::None, [0.0]).unwrap();
        set.push((
            tr,
            Sample::new(f[0], f[1], f[2]),
            Target::passing([f[3]], [f[4]]),
        ));
        if set.len() == 500 {
            break;
        }
    }
    let mut total = 0.0;
    for _ in 0..20 {
        for (tr, s, t) in set.iter_mut() {
            tr.set_state([*s]).unwrap();
            tr.set_target(t).unwrap();
            total += black_box(tr.step()[0].pos);
        }
    }
    println!("{total}");
}
