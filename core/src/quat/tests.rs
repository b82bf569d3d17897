//! Quaternions against closed forms: rotations of known axes and angles,
//! slerp at its ends and middle, the double/bisect construction.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod tests;`), where the
//! crate links `std` and may unwrap; the library itself stays `no_std`
//! and panic-free.

use super::*;
use crate::ease::Linear;
use core::f64::consts::{FRAC_PI_2, PI};
use proptest::prelude::*;

type Q = Quat<f64>;

fn close3(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn same_rotation(a: Q, b: Q, tol: f64) -> bool {
    a.angle_to(b) <= tol
}

fn rot(axis: [f64; 3], angle: f64) -> Q {
    Q::from_axis_angle(axis, angle).unwrap()
}

/// Rodrigues' rotation formula, independent of quaternions.
fn rodrigues(axis: [f64; 3], angle: f64, v: [f64; 3]) -> [f64; 3] {
    let k = normalize(axis, 0.0).unwrap();
    let (s, c) = angle.sin_cos();
    let kxv = cross(k, v);
    let kv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    core::array::from_fn(|i| v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c))
}

fn matmul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

#[test]
fn rotates_known_vectors() {
    assert!(close3(
        rot([0.0, 0.0, 1.0], FRAC_PI_2).rotate([1.0, 0.0, 0.0]),
        [0.0, 1.0, 0.0],
        1e-15
    ));
    let q = rot([1.0, 1.0, 1.0], 2.0 * PI / 3.0);
    assert!(close3(q.rotate([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], 1e-15));
    assert!(close3(q.rotate([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0], 1e-15));
    for (axis, angle) in [
        ([0.3, -1.0, 2.0], 0.7),
        ([1.0, 0.0, 0.0], 3.0),
        ([-1.0, 2.0, 0.5], -2.2),
    ] {
        let v = [0.4, -1.3, 2.2];
        assert!(close3(
            rot(axis, angle).rotate(v),
            rodrigues(axis, angle, v),
            1e-14
        ));
    }
    // Products compose: (a·b)v = a(b v).
    let (a, b) = (rot([0.3, -1.0, 2.0], 0.7), rot([1.0, 0.0, 0.5], -1.1));
    let v = [1.0, 2.0, 3.0];
    assert!(close3((a * b).rotate(v), a.rotate(b.rotate(v)), 1e-14));
    let inv = a.inverse().unwrap();
    assert!(close3(
        (a * inv).to_array()[..3].try_into().unwrap(),
        [1.0, 0.0, 0.0],
        1e-15
    ));
    assert_eq!(a.conjugate(), Q::new(a.w, -a.x, -a.y, -a.z));
}

#[test]
fn matrix_axis_angle_and_euler_round_trips() {
    for (axis, angle) in [
        ([0.3, -1.0, 2.0], 0.7),
        ([1.0, 0.0, 0.0], PI),
        ([0.0, 1.0, 0.0], 3.1),
        ([0.0, 0.0, 1.0], 1e-9),
    ] {
        let q = rot(axis, angle);
        let m = q.to_matrix();
        // The matrix rotates as the quaternion does.
        let v = [0.5, -0.25, 2.0];
        let mv: [f64; 3] = core::array::from_fn(|i| (0..3).map(|k| m[i][k] * v[k]).sum());
        assert!(close3(mv, q.rotate(v), 1e-14));
        assert!(same_rotation(Q::from_matrix(m).unwrap(), q, 1e-12));
        let (ax, an) = q.to_axis_angle();
        assert!(same_rotation(rot(ax, an), q, 1e-12));
        assert!((an - angle.abs()).abs() < 1e-12);
    }
    // Z-Y-X against the product of the three elementary matrices.
    let (yaw, pitch, roll) = (0.4, -0.3, 1.2);
    let rz = [
        [yaw.cos(), -yaw.sin(), 0.0],
        [yaw.sin(), yaw.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    let ry = [
        [pitch.cos(), 0.0, pitch.sin()],
        [0.0, 1.0, 0.0],
        [-pitch.sin(), 0.0, pitch.cos()],
    ];
    let rx = [
        [1.0, 0.0, 0.0],
        [0.0, roll.cos(), -roll.sin()],
        [0.0, roll.sin(), roll.cos()],
    ];
    let want = matmul(matmul(rz, ry), rx);
    let got = Q::from_ypr(yaw, pitch, roll).unwrap().to_matrix();
    for i in 0..3 {
        assert!(close3(got[i], want[i], 1e-15));
    }
    let [y, p, r] = Q::from_ypr(yaw, pitch, roll).unwrap().to_ypr();
    assert!((y - yaw).abs() < 1e-14 && (p - pitch).abs() < 1e-14 && (r - roll).abs() < 1e-14);
}

#[test]
fn gimbal_lock_gives_a_valid_decomposition() {
    for pitch in [FRAC_PI_2, -FRAC_PI_2] {
        let q = Q::from_ypr(0.7, pitch, 0.2).unwrap();
        let [y, p, r] = q.to_ypr();
        assert_eq!(r, 0.0);
        assert!((p - pitch).abs() < 1e-7);
        assert!(
            same_rotation(Q::from_ypr(y, p, r).unwrap(), q, 1e-7),
            "{y} {p}"
        );
    }
}

#[test]
fn slerp_matches_axis_angle_interpolation() {
    let axis = [0.2, -0.5, 1.0];
    for phi in [1e-9, 1e-4, 0.05, 1.0, 3.0, PI] {
        let (a, b) = (Q::identity(), rot(axis, phi));
        for i in 0..=8 {
            let u = i as f64 / 8.0;
            let s = a.slerp(b, u);
            assert!(
                same_rotation(s, rot(axis, u * phi), 1e-12),
                "phi {phi} u {u}"
            );
            assert!((s.norm() - 1.0).abs() < 1e-15);
        }
        assert_eq!(a.slerp(b, 0.0), a);
        assert_eq!(a.slerp(b, 1.0), b.closest_to(a));
    }
    // Small angles stay equally spaced in f32 too (no lerp fallback).
    let (a, b) = (
        Quat::<f32>::identity(),
        Quat::<f32>::from_axis_angle([0.0, 0.0, 1.0], 0.02).unwrap(),
    );
    let quarter = a.slerp(b, 0.25);
    assert!(
        (quarter.angle_to(a) - 0.005).abs() < 2e-6,
        "{}",
        quarter.angle_to(a)
    );
    // Shorter arc: −b is the same rotation, the result is the same.
    let (a, b) = (rot([1.0, 0.0, 0.0], 0.3), rot([0.0, 1.0, 0.0], 2.0));
    assert!(same_rotation(a.slerp(-b, 0.4), a.slerp(b, 0.4), 1e-14));
    assert_eq!((-b).closest_to(a), b);
}

#[test]
fn lerp_is_not_equally_spaced_but_slerp_is() {
    let (a, b) = (Q::identity(), rot([0.0, 0.0, 1.0], 2.5));
    let ang = |f: &dyn Fn(f64) -> Q, u: f64| f(u).normalize().unwrap().angle_to(a);
    let lerp = |u| a.lerp(b, u);
    let slerp = |u| a.slerp(b, u);
    let steps: std::vec::Vec<f64> = (1..=4)
        .map(|i| ang(&lerp, i as f64 / 4.0) - ang(&lerp, (i - 1) as f64 / 4.0))
        .collect();
    assert!(steps[1] / steps[0] > 1.1, "{steps:?}");
    for i in 1..=4 {
        let d = ang(&slerp, i as f64 / 4.0) - ang(&slerp, (i - 1) as f64 / 4.0);
        assert!((d - 2.5 / 4.0).abs() < 1e-12);
    }
}

/// The same in `f32`, where the weights are polynomials: equally
/// spaced to 2e-6 of the angle at every size, so no lerp threshold hides
/// in them, and on the unit sphere to 3e-7.
#[test]
fn f32_slerp_matches_axis_angle_interpolation() {
    let axis = [0.2, -0.5, 1.0];
    let up = |q: Quat<f32>| Q::new(q.w.into(), q.x.into(), q.y.into(), q.z.into());
    let down = |q: Q| Quat::<f32>::new(q.w as f32, q.x as f32, q.y as f32, q.z as f32);
    for phi in [1e-5, 1e-3, 0.05, 1.0, 3.0, PI] {
        let (a, b) = (Quat::<f32>::identity(), down(rot(axis, phi)));
        // The keys once rounded to f32, and the angle they span.
        let (ua, ub) = (up(a), up(b).normalize().unwrap());
        let span = ua.angle_to(ub);
        for i in 0..=16 {
            let u = i as f64 / 16.0;
            let s = up(a.slerp(b, u as f32));
            assert!((s.norm() - 1.0).abs() < 3e-7, "phi {phi} u {u}");
            let s = s.normalize().unwrap();
            let (from_a, to_b) = (ua.angle_to(s), s.angle_to(ub));
            assert!(
                (from_a - u * span).abs() <= 2e-6 * span
                    && (to_b - (1.0 - u) * span).abs() <= 2e-6 * span,
                "phi {phi} u {u}: {from_a} {to_b} of {span}"
            );
        }
        assert_eq!(a.slerp(b, 0.0), a);
        assert_eq!(a.slerp(b, 1.0), b.closest_to(a));
    }
}

#[test]
fn double_and_bisect() {
    let (p, q) = (rot([1.0, 0.0, 0.0], 0.3), rot([0.3, 1.0, 0.0], 0.9));
    let r = Q::double(p, q);
    // q is halfway between p and r.
    assert!((p.angle_4d(q) - q.angle_4d(r)).abs() < 1e-14);
    assert!(same_rotation(Q::bisect(p, r).unwrap(), q, 1e-14));
    assert!((r.norm() - 1.0).abs() < 1e-14);
    assert!(Q::bisect(p, -p).is_none());
}

#[test]
fn spline_is_c1_through_its_keys() {
    let keys = [
        Q::from_ypr(0.0, 0.0, 0.0).unwrap(),
        Q::from_ypr(0.8, 0.3, 0.0).unwrap(),
        -Q::from_ypr(1.5, -0.2, 0.4).unwrap(), // the dual: must not matter
        Q::from_ypr(2.9, 0.1, -0.3).unwrap(),
        Q::from_ypr(-2.8, 0.5, 0.0).unwrap(), // across ±π in yaw
    ];
    let s = OrientationSpline::<f64, 8>::new(&keys).unwrap();
    for (i, k) in keys.iter().enumerate() {
        assert!(same_rotation(s.eval(i as f64 / 4.0), *k, 1e-12), "key {i}");
    }
    // Angular velocity ω = 2·(dq/du)·q* is continuous across keys.
    let omega = |u: f64, h: f64| {
        let (a, b) = (s.eval(u - h), s.eval(u + h));
        let d = Q::new(
            (b.w - a.w) / (2.0 * h),
            (b.x - a.x) / (2.0 * h),
            (b.y - a.y) / (2.0 * h),
            (b.z - a.z) / (2.0 * h),
        );
        let w = d * s.eval(u).conjugate();
        [2.0 * w.x, 2.0 * w.y, 2.0 * w.z]
    };
    for i in 1..4 {
        let u = i as f64 / 4.0;
        let (before, after) = (omega(u - 1e-4, 1e-6), omega(u + 1e-4, 1e-6));
        assert!(
            close3(
                before,
                after,
                2e-3 * (1.0 + before.iter().map(|x| x.abs()).sum::<f64>())
            ),
            "key {i}: {before:?} {after:?}"
        );
    }
    // Two keys: the slerp.
    let two = OrientationSpline::<f64, 2>::new(&keys[..2]).unwrap();
    for i in 0..=10 {
        let u = i as f64 / 10.0;
        assert!(same_rotation(two.eval(u), keys[0].slerp(keys[1], u), 1e-12));
    }
    assert_eq!(
        OrientationSpline::<f64, 2>::new(&keys[..1]).err(),
        Some(Error::TooFewKeys)
    );
    assert_eq!(
        OrientationSpline::<f64, 2>::new(&keys[..3]).err(),
        Some(Error::TooManyKeys)
    );
    assert_eq!(
        OrientationSpline::<f64, 2>::new(&[Q::new(0.0, 0.0, 0.0, 0.0), keys[0]]).err(),
        Some(Error::ZeroDistance)
    );
}

#[test]
fn equal_angular_steps_with_the_default_table() {
    let keys = [
        Q::identity(),
        Q::from_ypr(1.2, 0.2, 0.0).unwrap(),
        Q::from_ypr(1.4, 0.9, 0.5).unwrap(),
        Q::from_ypr(-0.3, 0.4, 0.2).unwrap(),
    ];
    let s = OrientationSpline::<f64, 4>::new(&keys).unwrap();
    let m = OrientationMotion::<f64, Linear, 4>::new(s.clone(), Linear, 2.0).unwrap();
    let n = 2000;
    let mean = m.total_angle() / n as f64;
    let mut worst: f64 = 0.0;
    for k in 1..=n {
        let (a, b) = (
            m.eval(2.0 * (k - 1) as f64 / n as f64),
            m.eval(2.0 * k as f64 / n as f64),
        );
        worst = worst.max((a.angle_to(b) / mean - 1.0).abs());
    }
    assert!(worst <= 0.005, "angular speed varies by {worst}");
    // Without reparameterization it varies a lot more.
    let mut plain: f64 = 0.0;
    let pm = (1..=n)
        .map(|k| {
            s.eval((k - 1) as f64 / n as f64)
                .angle_to(s.eval(k as f64 / n as f64))
        })
        .collect::<std::vec::Vec<_>>();
    for d in &pm {
        plain = plain.max((d / mean - 1.0).abs());
    }
    assert!(plain > 0.1, "{plain}");
    assert!(same_rotation(m.eval(2.0), keys[3], 1e-9));
}

#[test]
fn pan_tilt_unwraps_yaw_and_holds_pan_in_gimbal_lock() {
    let mut pt = PanTilt::new(0.01);
    let mut prev = None;
    for i in 0..=40 {
        let yaw = (150.0 + 2.0 * i as f64).to_radians(); // 150° → 230°
        let [y, _, _] = pt.angles(Q::from_ypr(yaw, 0.2, 0.0).unwrap());
        assert!((y - yaw).abs() < 1e-12, "{y} vs {yaw}");
        if let Some(p) = prev {
            assert!((y - p) < 0.1);
        }
        prev = Some(y);
    }
    // Pitching through straight up: pan stays where it was.
    let mut pt = PanTilt::new(0.02);
    let [y0, _, _] = pt.angles(Q::from_ypr(0.5, 1.5, 0.0).unwrap());
    let [y1, p1, _] = pt.angles(Q::from_ypr(0.5, FRAC_PI_2, 0.0).unwrap());
    assert!((y1 - y0).abs() < 1e-9 && (p1 - FRAC_PI_2).abs() < 1e-6);
}

#[test]
fn over_the_top_keeps_pan_still_through_the_pole() {
    // Tilt from 80° up, over the top, to 80° on the far side: the far
    // side is yaw π, pitch 80°, roll π. Along the slerp the camera
    // passes straight up with yaw 0 throughout.
    let (a, b) = (
        Q::from_ypr(0.0, 80f64.to_radians(), 0.0).unwrap(),
        Q::from_ypr(PI, 80f64.to_radians(), PI).unwrap(),
    );
    let (mut over, mut plain) = (PanTilt::over_the_top(0.02), PanTilt::new(0.02));
    let (mut pan_over, mut pan_plain) = (0.0f64, 0.0f64);
    let mut prev: Option<([f64; 3], [f64; 3])> = None;
    for i in 0..=200 {
        let q = a.slerp(b, f64::from(i) / 200.0);
        let (o, p) = (over.angles(q), plain.angles(q));
        // Far from the pole, both triples are the orientation itself.
        if (o[1] - FRAC_PI_2).abs() > 0.05 {
            assert!(same_rotation(
                Q::from_ypr(o[0], o[1], o[2]).unwrap(),
                q,
                1e-9
            ));
        }
        if let Some((po, pp)) = prev {
            pan_over = pan_over.max((o[0] - po[0]).abs());
            pan_plain = pan_plain.max((p[0] - pp[0]).abs());
            // Pitch moves by the 20°/200 steps of the path, past 90°.
            assert!((o[1] - po[1]).abs() < 0.01, "step {i}");
        }
        prev = Some((o, p));
    }
    let [y, p, _] = over.angles(b);
    assert!(y.abs() < 1e-9 && (p - 100f64.to_radians()).abs() < 1e-9);
    assert!(pan_over < 1e-9, "{pan_over}");
    // Kept within ±90°, pan flips by π in one step on the far side.
    assert!((pan_plain - PI).abs() < 1e-6, "{pan_plain}");
}

fn arb_quat() -> impl Strategy<Value = Q> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter_map("nonzero", |(w, x, y, z)| {
            Q::new(w, x, y, z).normalize().filter(|q| q.norm() > 0.5)
        })
}

proptest! {
    #[test]
    fn slerp_angle_is_u_theta(a in arb_quat(), b in arb_quat(), u in 0.0..=1.0f64) {
        let s = a.slerp(b, u);
        let theta = a.angle_4d(b.closest_to(a));
        prop_assert!((a.angle_4d(s) - u * theta).abs() < 1e-12);
        prop_assert!((s.norm() - 1.0).abs() < 1e-14);
    }

    /// `f32` against `f64` on the same (rounded) keys: within 3.5e-7 rad
    /// of rotation, the size of glam's error (BENCHMARKS.md).
    #[test]
    fn f32_slerp_is_as_accurate_as_f32_allows(a in arb_quat(), b in arb_quat(), u in 0.0..=1.0f32) {
        let down = |q: Q| Quat::<f32>::new(q.w as f32, q.x as f32, q.y as f32, q.z as f32);
        let up = |q: Quat<f32>| Q::new(q.w.into(), q.x.into(), q.y.into(), q.z.into());
        let (a, b) = (down(a), down(b));
        let want = up(a).slerp(up(b), u.into());
        let got = up(a.slerp(b, u));
        prop_assert!((got.norm() - 1.0).abs() < 3e-7);
        prop_assert!(want.angle_to(got.normalize().unwrap()) < 3.5e-7);
    }

    #[test]
    fn spline_passes_through_every_key(keys in proptest::collection::vec(arb_quat(), 2..8)) {
        prop_assume!(keys.windows(2).all(|w| w[0].angle_to(w[1]) < 3.0));
        let s = OrientationSpline::<f64, 8>::new(&keys).unwrap();
        let n = (keys.len() - 1) as f64;
        for (i, k) in keys.iter().enumerate() {
            prop_assert!(s.eval(i as f64 / n).angle_to(*k) < 1e-9);
        }
    }

    /// Along a random path, in both modes, the angles are the
    /// orientation, outside the lock margin.
    #[test]
    fn pan_tilt_angles_are_the_orientation(a in arb_quat(), b in arb_quat(), over in any::<bool>()) {
        let mut pt = if over { PanTilt::over_the_top(0.02) } else { PanTilt::new(0.02) };
        for i in 0..=100 {
            let q = a.slerp(b, f64::from(i) / 100.0);
            let [y, p, r] = pt.angles(q);
            let t = p - FRAC_PI_2;
            let from_pole = (t - PI * (t / PI + 0.5).floor()).abs();
            if from_pole > 0.05 {
                prop_assert!(same_rotation(Q::from_ypr(y, p, r).unwrap(), q, 1e-9));
            }
        }
    }

    #[test]
    fn ypr_round_trips_away_from_gimbal_lock(yaw in -3.1..3.1f64, pitch in -1.5..1.5f64, roll in -3.1..3.1f64) {
        let [y, p, r] = Q::from_ypr(yaw, pitch, roll).unwrap().to_ypr();
        prop_assert!((y - yaw).abs() < 1e-9 && (p - pitch).abs() < 1e-9 && (r - roll).abs() < 1e-9);
    }
}
