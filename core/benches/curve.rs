//! Curve evaluation, arc-length methods at 1e-6 and 1e-9 (with kurbo's
//! cubic Bézier `arclen` side by side), table build and U(s) lookup.
//! Figures go to BENCHMARKS.md.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kurbo::{CubicBez, ParamCurveArclen};
use servoease::{ArcLengthTable, CubicSegment, Curve, GaussOrder, Method, Spline, arclen};
use std::hint::black_box;

const BEZ: [[f64; 2]; 4] = [[0.0, 0.0], [0.2, 1.5], [1.4, -0.9], [2.0, 0.7]];

fn eval(c: &mut Criterion) {
    let seg32 = CubicSegment::bezier(BEZ.map(|p| p.map(|x| x as f32))).unwrap();
    let seg64 = CubicSegment::bezier(BEZ).unwrap();
    let cr = Spline::<f32, 3, 16>::catmull_rom(&[
        [0.0, 0.0, 0.0],
        [1.0, 1.0, 0.5],
        [2.0, 0.0, 1.0],
        [3.5, 1.5, 0.0],
        [4.0, 0.0, 0.5],
    ])
    .unwrap();
    let us: Vec<f32> = (0..64).map(|i| (i as f32 + 0.5) / 64.0).collect();
    c.bench_function("curve64/f32/cubic-eval", |b| {
        b.iter(|| {
            us.iter()
                .map(|&u| black_box(&seg32).eval(black_box(u)).pos[0])
                .sum::<f32>()
        })
    });
    c.bench_function("curve64/f64/cubic-eval", |b| {
        b.iter(|| {
            us.iter()
                .map(|&u| black_box(&seg64).eval(black_box(u as f64)).pos[0])
                .sum::<f64>()
        })
    });
    c.bench_function("curve64/f32/catmull-rom-3d-eval", |b| {
        b.iter(|| {
            us.iter()
                .map(|&u| black_box(&cr).eval(black_box(u)).pos[0])
                .sum::<f32>()
        })
    });
}

fn lengths(c: &mut Criterion) {
    let seg = CubicSegment::bezier(BEZ).unwrap();
    let kb = CubicBez::new((0.0, 0.0), (0.2, 1.5), (1.4, -0.9), (2.0, 0.7));
    let mut g = c.benchmark_group("arclen");
    for acc in [1e-6, 1e-9] {
        g.bench_with_input(BenchmarkId::new("kurbo", acc), &acc, |b, &acc| {
            b.iter(|| black_box(kb).arclen(black_box(acc)))
        });
        g.bench_with_input(BenchmarkId::new("adaptive-gauss", acc), &acc, |b, &acc| {
            b.iter(|| arclen::adaptive_gauss(black_box(&seg), 0.0, 1.0, black_box(acc)))
        });
        g.bench_with_input(
            BenchmarkId::new("adaptive-subdivision", acc),
            &acc,
            |b, &acc| {
                b.iter(|| arclen::adaptive_subdivision(black_box(&seg), 0.0, 1.0, black_box(acc)))
            },
        );
        g.bench_with_input(BenchmarkId::new("supersample", acc), &acc, |b, &acc| {
            b.iter(|| arclen::supersample(black_box(&seg), 0.0, 1.0, black_box(acc)))
        });
        g.bench_with_input(
            BenchmarkId::new("forward-difference", acc),
            &acc,
            |b, &acc| {
                b.iter(|| arclen::forward_difference(black_box(&seg), 0.0, 1.0, black_box(acc)))
            },
        );
    }
    for order in [
        GaussOrder::G5,
        GaussOrder::G8,
        GaussOrder::G16,
        GaussOrder::G24,
    ] {
        g.bench_function(BenchmarkId::new("gauss", order.nodes()), |b| {
            b.iter(|| arclen::gauss(black_box(&seg), 0.0, 1.0, order))
        });
    }
    g.finish();
}

fn tables(c: &mut Criterion) {
    let cr = Spline::<f32, 2, 8>::catmull_rom(&[
        [0.0, 0.0],
        [1.0, 1.0],
        [2.0, 0.0],
        [3.5, 1.5],
        [4.0, 0.0],
    ])
    .unwrap();
    c.bench_function("table/f32/build-64-gauss8", |b| {
        b.iter(|| ArcLengthTable::<f32, 64>::new(black_box(&cr), Method::Gauss(GaussOrder::G8)))
    });
    c.bench_function("table/f32/build-64-default", |b| {
        b.iter(|| ArcLengthTable::<f32, 64>::new(black_box(&cr), Method::default()))
    });
    c.bench_function("table/f32/build-256-gauss8", |b| {
        b.iter(|| ArcLengthTable::<f32, 256>::new(black_box(&cr), Method::Gauss(GaussOrder::G8)))
    });
    let table = ArcLengthTable::<f32, 256>::new(&cr, Method::Gauss(GaussOrder::G8)).unwrap();
    let ss: Vec<f32> = (0..64)
        .map(|i| ((i * 37) % 64) as f32 / 64.0 + 0.003)
        .collect();
    c.bench_function("table64/f32/u_at-256", |b| {
        b.iter(|| {
            ss.iter()
                .map(|&s| black_box(&table).u_at(black_box(s)))
                .sum::<f32>()
        })
    });
    c.bench_function("table64/f32/u_at_linear-256", |b| {
        b.iter(|| {
            ss.iter()
                .map(|&s| black_box(&table).u_at_linear(black_box(s)))
                .sum::<f32>()
        })
    });
    c.bench_function("table64/f32/u_at_refined1-256", |b| {
        b.iter(|| {
            ss.iter()
                .map(|&s| black_box(&table).u_at_refined(&cr, black_box(s), 1))
                .sum::<f32>()
        })
    });
}

criterion_group!(benches, eval, lengths, tables);
criterion_main!(benches);
