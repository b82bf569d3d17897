//! A fixed workload for `valgrind --tool=callgrind`: the reference
//! table's moves of one set replanned `REPS` times each, by the tracker or
//! by ruckig, so that the two instruction counts per replan (less a run
//! with `REPS = 0`, the set-up) compare the same inputs exactly, where
//! criterion's times on a shared machine vary by a fifth from run to run.
//!
//! `count servoease|ruckig 1-axis|3-axis-time|3-axis-none REPS`
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use servoease_ruckig_compare::{Move, moves, ruckig_input, tracker};
use std::hint::black_box;

fn run<const N: usize>(who: &str, set: &[Move], reps: usize) -> f64 {
    let mut total = 0.0;
    if who == "servoease" {
        let mut ours: Vec<_> = set.iter().map(tracker::<N>).collect();
        for _ in 0..reps {
            for (tr, state, target) in ours.iter_mut() {
                tr.set_state(*state).unwrap();
                tr.set_target(target).unwrap();
                total += black_box(tr.step()[0].pos);
            }
        }
    } else {
        let mut inputs: Vec<_> = set.iter().map(ruckig_input).collect();
        let mut otg = ruckig::Ruckig::new_direct_and_offline(N);
        let mut traj = ruckig::Trajectory::new_direct(N);
        for _ in 0..reps {
            for inp in inputs.iter_mut() {
                black_box(otg.calculate(inp, &mut traj));
                total += traj.get_duration();
            }
        }
    }
    total
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args[3].parse().unwrap();
    let total = match args[2].as_str() {
        "1-axis" => run::<1>(&args[1], &moves(1, "none", 500), reps),
        "3-axis-time" => run::<3>(&args[1], &moves(3, "time", 200), reps),
        _ => run::<3>(&args[1], &moves(3, "none", 200), reps),
    };
    println!("{total}");
}
