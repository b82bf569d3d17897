//! The online tracker: one tick of six axes under way (the goal:
//! ≤ 100 ns in f32 on the host), and a replan of six moving axes. The
//! replan beside ruckig's is in benches/ruckig-compare. Figures go to
//! BENCHMARKS.md.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use servoease::Float;
use servoease::track::{AxisLimits, Sync, Target, Tracker};
use std::hint::black_box;

/// Six axes 10 ticks into a synchronized move, jerk-limited.
fn six<F: Float>() -> Tracker<F, 6> {
    let f = F::from_f64;
    let lim = AxisLimits::new(f(-90.0), f(90.0), f(180.0), f(720.0), Some(f(5000.0))).unwrap();
    let mut tr = Tracker::new([lim; 6], f(100.0), Sync::Time, [F::ZERO; 6]).unwrap();
    let to = [80.0, -60.0, 45.0, -30.0, 20.0, 70.0].map(f);
    tr.set_target(&Target::at(to)).unwrap();
    for _ in 0..10 {
        tr.step();
    }
    tr
}

fn tick<F: Float>(c: &mut Criterion, name: &str) {
    let start = six::<F>();
    let mut tr = start.clone();
    c.bench_function(&format!("track/tick6/{name}"), |b| {
        b.iter(|| {
            if tr.is_settled() {
                tr = start.clone();
            }
            black_box(tr.step()[5].pos)
        })
    });
}

fn replan<F: Float>(c: &mut Criterion, name: &str) {
    let f = F::from_f64;
    let mut tr = six::<F>();
    let mut k = 0u32;
    c.bench_function(&format!("track/replan6/{name}"), |b| {
        b.iter(|| {
            k = (k + 1) % 64;
            let x = f(f64::from(k) * 0.3);
            let to = [
                f(70.0) - x,
                f(-50.0) + x,
                f(40.0),
                f(-20.0) - x,
                f(30.0) + x,
                f(60.0) - x,
            ];
            tr.set_target(&Target::at(to)).unwrap();
            black_box(tr.step()[5].pos)
        })
    });
}

fn benches(c: &mut Criterion) {
    tick::<f32>(c, "f32");
    tick::<f64>(c, "f64");
    replan::<f32>(c, "f32");
    replan::<f64>(c, "f64");
}

criterion_group!(track, benches);
criterion_main!(track);
