//! The replan's time, ours and ruckig's, measured in alternation: rounds
//! of one pass over a set's moves by each in turn, so that a shared
//! machine's load, which drifts over seconds, weighs on both alike. Prints
//! each one's median time per replan over the rounds and the median of
//! the rounds' ratios (criterion runs one for five seconds, then the
//! other, and its ratios vary by a fifth from run to run here).
//!
//! `cargo run --release --manifest-path benches/ruckig-compare/Cargo.toml
//! --example interleave -- [ROUNDS]` (2000 by default).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use servoease_ruckig_compare::{Move, moves, ruckig_input, tracker};
use std::hint::black_box;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn compare<const N: usize>(name: &str, set: &[Move], rounds: usize) {
    let mut ours: Vec<_> = set.iter().map(tracker::<N>).collect();
    let mut inputs: Vec<_> = set.iter().map(ruckig_input).collect();
    let mut otg = ruckig::Ruckig::new_direct_and_offline(N);
    let mut traj = ruckig::Trajectory::new_direct(N);
    let n = set.len() as f64;
    let (mut a, mut b, mut r) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds + 10 {
        let t0 = Instant::now();
        for (tr, state, target) in ours.iter_mut() {
            tr.set_state(*state).unwrap();
            tr.set_target(target).unwrap();
            black_box(tr.step()[0].pos);
        }
        let t1 = Instant::now();
        for inp in inputs.iter_mut() {
            black_box(otg.calculate(inp, &mut traj));
        }
        let t2 = Instant::now();
        // The first rounds warm the caches and the branch predictors.
        if round >= 10 {
            let (x, y) = ((t1 - t0).as_secs_f64() / n, (t2 - t1).as_secs_f64() / n);
            a.push(x);
            b.push(y);
            r.push(x / y);
        }
    }
    println!(
        "{name}: servoease {:.3} µs, ruckig {:.3} µs, ratio {:.3} (median of {rounds} rounds)",
        median(&mut a) * 1e6,
        median(&mut b) * 1e6,
        median(&mut r)
    );
}

fn main() {
    let rounds = std::env::args().nth(1).map_or(2000, |a| a.parse().unwrap());
    compare::<1>("1-axis", &moves(1, "none", 500), rounds);
    compare::<3>("3-axis-time", &moves(3, "time", 200), rounds);
    compare::<3>("3-axis-none", &moves(3, "none", 200), rounds);
}
