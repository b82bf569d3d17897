//! Cost of one ease evaluation (f32 and f64) and of planning a time-optimal
//! move. Figures go to BENCHMARKS.md.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use servoease::{
    AccelShape, AnyEase, ConstAccel, Cubic, Ease, Float, Keyed, Limits, Linear, PiecewiseSine,
    SCurve, Sample, Sine, SyncMove, TimeOptimal, VelocityCurve,
};
use std::hint::black_box;

/// Evaluates `e` at 64 spread-out times per iteration, so the figure is per
/// sample with loop overhead amortized; criterion reports per iteration, so
/// BENCHMARKS.md divides by 64.
fn bench_ease<F: Float, E: Ease<F>>(c: &mut Criterion, name: &str, e: E) {
    let ts: Vec<F> = (0..64)
        .map(|i| F::from_f64((i as f64 + 0.5) / 64.0))
        .collect();
    c.bench_function(name, |b| {
        b.iter(|| {
            let mut acc = F::ZERO;
            for &t in &ts {
                let s = black_box(&e).eval(black_box(t));
                acc += s.pos + s.vel + s.acc;
            }
            acc
        })
    });
}

fn eases(c: &mut Criterion) {
    macro_rules! both {
        ($name:literal, $make:expr) => {{
            bench_ease::<f32, _>(c, concat!("ease64/f32/", $name), $make(0.0f32));
            bench_ease::<f64, _>(c, concat!("ease64/f64/", $name), $make(0.0f64));
        }};
    }
    both!("linear", |_z| Linear);
    both!("sine", |_z| Sine);
    both!("cubic", |_z| Cubic);
    both!("piecewise-sine", |z| PiecewiseSine::new(z + 0.2, z + 0.8)
        .unwrap());
    both!("const-accel", |z| ConstAccel::new(z + 0.25, z + 0.75)
        .unwrap());
    both!("keyed-8", |z| Keyed::<_, 8>::new(&[
        [z, z],
        [z + 0.1, z + 0.05],
        [z + 0.3, z + 0.2],
        [z + 0.4, z + 0.5],
        [z + 0.6, z + 0.6],
        [z + 0.7, z + 0.55],
        [z + 0.9, z + 0.9],
        [z + 1.0, z + 1.0],
    ])
    .unwrap());
    both!("velocity-8", |z| VelocityCurve::<_, 8>::new(&[
        [z, z],
        [z + 0.1, z + 0.5],
        [z + 0.3, z + 1.0],
        [z + 0.4, z + 1.2],
        [z + 0.6, z + 1.2],
        [z + 0.7, z + 0.8],
        [z + 0.9, z + 0.3],
        [z + 1.0, z],
    ])
    .unwrap());
    both!("any-sine", |_z| AnyEase::<_, 16>::Sine);
}

fn planning(c: &mut Criterion) {
    let lim32 = Limits::new(180.0f32, 720.0).unwrap();
    let lim64 = Limits::new(180.0f64, 720.0).unwrap();
    c.bench_function("plan/f32/trapezoid", |b| {
        b.iter(|| TimeOptimal::trapezoid(black_box(0.0f32), black_box(90.0), black_box(lim32)))
    });
    c.bench_function("plan/f64/trapezoid", |b| {
        b.iter(|| TimeOptimal::trapezoid(black_box(0.0f64), black_box(90.0), black_box(lim64)))
    });
    c.bench_function("plan/f32/sine", |b| {
        b.iter(|| TimeOptimal::sine(black_box(0.0f32), black_box(90.0), black_box(lim32)))
    });
    c.bench_function("plan/f32/retarget", |b| {
        b.iter(|| {
            TimeOptimal::retarget(
                black_box(10.0f32),
                black_box(-50.0),
                black_box(90.0),
                black_box(lim32),
            )
        })
    });
    // Jerk-limited: a move that reaches every limit, one that reaches none,
    // and one retargeted from a velocity and acceleration under way.
    for (name, end) in [("scurve-long", 90.0), ("scurve-short", 2.0)] {
        c.bench_function(&format!("plan/f64/{name}"), |b| {
            b.iter(|| {
                SCurve::rest_to_rest(black_box(0.0f64), black_box(end), black_box(lim64), 3600.0)
            })
        });
    }
    c.bench_function("plan/f32/scurve-long", |b| {
        b.iter(|| {
            SCurve::rest_to_rest(black_box(0.0f32), black_box(90.0), black_box(lim32), 3600.0)
        })
    });
    c.bench_function("plan/f64/scurve-retarget", |b| {
        b.iter(|| {
            SCurve::retarget(
                black_box(Sample::new(10.0f64, -50.0, 300.0)),
                black_box(90.0),
                black_box(lim64),
                3600.0,
            )
        })
    });
    c.bench_function("plan/f32/sync-6-axes", |b| {
        b.iter(|| {
            SyncMove::synchronized(
                black_box([0.0f32; 6]),
                black_box([90.0, -30.0, 15.0, 40.0, 5.0, -60.0]),
                black_box([lim32; 6]),
                AccelShape::Constant,
            )
        })
    });
}

criterion_group!(benches, eases, planning);
criterion_main!(benches);
