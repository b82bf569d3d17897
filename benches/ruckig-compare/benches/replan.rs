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
use servoease_ruckig_compare::{Move, moves, ruckig_input, tracker};
use std::hint::black_box;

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
