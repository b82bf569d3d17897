//! slerp (against glam's, in the same run), orientation-spline evaluation
//! and equal-angle motion. Figures go to BENCHMARKS.md.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use servoease::{Linear, OrientationMotion, OrientationSpline, Profile, Quat};
use std::hint::black_box;

fn slerp(c: &mut Criterion) {
    let a = Quat::<f32>::from_ypr(0.3, -0.2, 0.1).unwrap();
    let b = Quat::<f32>::from_ypr(1.9, 0.5, -0.4).unwrap();
    let ga = glam::Quat::from_xyzw(a.x, a.y, a.z, a.w);
    let gb = glam::Quat::from_xyzw(b.x, b.y, b.z, b.w);
    let us: Vec<f32> = (0..64).map(|i| (i as f32 + 0.5) / 64.0).collect();
    c.bench_function("quat64/f32/slerp", |bch| {
        bch.iter(|| {
            us.iter()
                .map(|&u| black_box(a).slerp(black_box(b), black_box(u)).w)
                .sum::<f32>()
        })
    });
    c.bench_function("quat64/f32/glam-slerp", |bch| {
        bch.iter(|| {
            us.iter()
                .map(|&u| black_box(ga).slerp(black_box(gb), black_box(u)).w)
                .sum::<f32>()
        })
    });
    c.bench_function("quat64/f32/nlerp", |bch| {
        bch.iter(|| {
            us.iter()
                .map(|&u| black_box(a).nlerp(black_box(b), black_box(u)).w)
                .sum::<f32>()
        })
    });
    let keys = [
        Quat::<f32>::identity(),
        Quat::from_ypr(1.2, 0.2, 0.0).unwrap(),
        Quat::from_ypr(1.4, 0.9, 0.5).unwrap(),
        Quat::from_ypr(-0.3, 0.4, 0.2).unwrap(),
    ];
    let spline = OrientationSpline::<f32, 8>::new(&keys).unwrap();
    c.bench_function("quat64/f32/spline-eval", |bch| {
        bch.iter(|| {
            us.iter()
                .map(|&u| black_box(&spline).eval(black_box(u)).w)
                .sum::<f32>()
        })
    });
    let motion = OrientationMotion::<f32, Linear, 8>::new(spline.clone(), Linear, 1.0).unwrap();
    c.bench_function("quat64/f32/equal-angle-motion-eval", |bch| {
        bch.iter(|| {
            us.iter()
                .map(|&t| black_box(&motion).eval(black_box(t)).w)
                .sum::<f32>()
        })
    });
    c.bench_function("quat/f32/spline-build-4-keys", |bch| {
        bch.iter(|| OrientationSpline::<f32, 8>::new(black_box(&keys)))
    });
}

criterion_group!(benches, slerp);
criterion_main!(benches);
