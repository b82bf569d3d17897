//! Orientation: unit quaternions, slerp, smooth orientation splines by the
//! notes' Bezier construction, equal angular steps, and pan/tilt angles.
//!
//! Parent, "Orientation interpolation" through "Bezier construction using
//! quaternion operators". Quaternions are `w + xi + yj + zk`; a unit
//! quaternion `(cos(φ/2), sin(φ/2)·axis)` rotates by `φ` about `axis`, and
//! `q` and `−q` rotate alike (the dual representation).
//!
//! ```
//! use servoease::Quat;
//! let a = Quat::from_axis_angle([0.0, 0.0, 1.0], 0.0_f64)?;
//! let b = Quat::from_axis_angle([0.0, 0.0, 1.0], core::f64::consts::FRAC_PI_2)?;
//! let mid = a.slerp(b, 0.5);
//! let v = mid.rotate([1.0, 0.0, 0.0]);
//! let h = core::f64::consts::FRAC_1_SQRT_2;
//! assert!((v[0] - h).abs() < 1e-15 && (v[1] - h).abs() < 1e-15);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::arclen::{ArcLengthTable, Method};
use crate::curve::{Curve, CurvePoint};
use crate::ease::Ease;
use crate::error::{Error, finite, positive_duration};
use crate::profile::Profile;
use crate::vector::{cross, normalize};
use core::ops::{Mul, Neg};
use heapless::Vec;

mod motion;
mod pantilt;
mod slerp;
mod spline;
pub use motion::*;
pub use pantilt::*;
pub use spline::*;

/// A quaternion `w + xi + yj + zk`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quat<F> {
    /// Scalar part.
    pub w: F,
    /// `i` component.
    pub x: F,
    /// `j` component.
    pub y: F,
    /// `k` component.
    pub z: F,
}

impl<F: Float> Quat<F> {
    /// The identity rotation.
    pub fn identity() -> Self {
        Quat::new(F::ONE, F::ZERO, F::ZERO, F::ZERO)
    }

    /// `w + xi + yj + zk`, as given (not normalized).
    pub const fn new(w: F, x: F, y: F, z: F) -> Self {
        Quat { w, x, y, z }
    }

    /// The unit quaternion along `[w, x, y, z]`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::ZeroDistance`] for a zero quaternion.
    pub fn from_wxyz(q: [F; 4]) -> Result<Self, Error> {
        for &c in &q {
            finite(c)?;
        }
        let [w, x, y, z] = q;
        Quat::new(w, x, y, z).normalize().ok_or(Error::ZeroDistance)
    }

    /// `[w, x, y, z]`.
    pub fn to_array(self) -> [F; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// Rotation by `angle` radians about `axis` (any nonzero length):
    /// `(cos(angle/2), sin(angle/2)·axis/|axis|)`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::ZeroDistance`] for a zero axis.
    pub fn from_axis_angle(axis: [F; 3], angle: F) -> Result<Self, Error> {
        for &c in axis.iter().chain(core::iter::once(&angle)) {
            finite(c)?;
        }
        let [x, y, z] = normalize(axis, F::ZERO).ok_or(Error::ZeroDistance)?;
        let (s, c) = (angle * F::HALF).sin_cos();
        Ok(Quat::new(c, x * s, y * s, z * s))
    }

    /// Unit axis and angle in `[0, π]` of a unit quaternion (its
    /// representative with `w ≥ 0`); the x axis for the identity.
    pub fn to_axis_angle(self) -> ([F; 3], F) {
        let q = if self.w < F::ZERO { -self } else { self };
        let s = (q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
        let angle = F::TWO * s.atan2(q.w);
        match normalize([q.x, q.y, q.z], F::ZERO) {
            Some(axis) => (axis, angle),
            None => ([F::ONE, F::ZERO, F::ZERO], F::ZERO),
        }
    }

    /// The rotation matrix (row-major, acting on column vectors) of a unit
    /// quaternion.
    pub fn to_matrix(self) -> [[F; 3]; 3] {
        let Quat { w, x, y, z } = self;
        let (one, two) = (F::ONE, F::TWO);
        [
            [
                one - two * (y * y + z * z),
                two * (x * y - w * z),
                two * (x * z + w * y),
            ],
            [
                two * (x * y + w * z),
                one - two * (x * x + z * z),
                two * (y * z - w * x),
            ],
            [
                two * (x * z - w * y),
                two * (y * z + w * x),
                one - two * (x * x + y * y),
            ],
        ]
    }

    /// The unit quaternion of a rotation matrix (Shepperd's method: build
    /// from the largest of `w, x, y, z` for accuracy).
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::ZeroDistance`] if the matrix is not
    /// close enough to a rotation to give a quaternion.
    pub fn from_matrix(m: [[F; 3]; 3]) -> Result<Self, Error> {
        for &c in m.iter().flatten() {
            finite(c)?;
        }
        let [[m00, m01, m02], [m10, m11, m12], [m20, m21, m22]] = m;
        let one = F::ONE;
        let quarter = F::from_f64(0.25);
        let trace = m00 + m11 + m22;
        let q = if trace > m00 && trace > m11 && trace > m22 {
            let s = (one + trace).sqrt() * F::TWO; // 4w
            Quat::new(
                quarter * s,
                (m21 - m12) / s,
                (m02 - m20) / s,
                (m10 - m01) / s,
            )
        } else if m00 > m11 && m00 > m22 {
            let s = (one + m00 - m11 - m22).sqrt() * F::TWO; // 4x
            Quat::new(
                (m21 - m12) / s,
                quarter * s,
                (m01 + m10) / s,
                (m02 + m20) / s,
            )
        } else if m11 > m22 {
            let s = (one + m11 - m00 - m22).sqrt() * F::TWO; // 4y
            Quat::new(
                (m02 - m20) / s,
                (m01 + m10) / s,
                quarter * s,
                (m12 + m21) / s,
            )
        } else {
            let s = (one + m22 - m00 - m11).sqrt() * F::TWO; // 4z
            Quat::new(
                (m10 - m01) / s,
                (m02 + m20) / s,
                (m12 + m21) / s,
                quarter * s,
            )
        };
        q.normalize().ok_or(Error::ZeroDistance)
    }

    /// Intrinsic Z-Y-X Tait–Bryan angles: yaw about z, then pitch about the
    /// new y, then roll about the new x (radians): `qz(yaw)·qy(pitch)·qx(roll)`.
    ///
    /// # Errors
    /// [`Error::NotFinite`].
    pub fn from_ypr(yaw: F, pitch: F, roll: F) -> Result<Self, Error> {
        let z = Quat::from_axis_angle([F::ZERO, F::ZERO, F::ONE], yaw)?;
        let y = Quat::from_axis_angle([F::ZERO, F::ONE, F::ZERO], pitch)?;
        let x = Quat::from_axis_angle([F::ONE, F::ZERO, F::ZERO], roll)?;
        Ok(z * y * x)
    }

    /// `[yaw, pitch, roll]` of a unit quaternion, intrinsic Z-Y-X, with yaw
    /// and roll in `(−π, π]` and pitch in `[−π/2, π/2]`.
    ///
    /// # Gimbal lock
    /// At pitch `±π/2` yaw and roll turn about the same axis and only their
    /// difference (pitch up) or sum (pitch down) is defined. Within about
    /// `1e-3` rad (f32) or `1e-6` rad (f64) of it the roll is reported as 0
    /// and the whole turn as yaw, so the result stays a valid, repeatable
    /// decomposition instead of noise.
    pub fn to_ypr(self) -> [F; 3] {
        let Quat { w, x, y, z } = self;
        let (one, two) = (F::ONE, F::TWO);
        let sp = (two * (w * y - z * x)).clamp(-one, one);
        let cp = (one - sp * sp).max(F::ZERO).sqrt();
        let pitch = sp.atan2(cp);
        let lock = F::from_f64(if F::EPSILON.to_f64() > 1e-10 {
            1e-3
        } else {
            1e-6
        });
        if cp < lock {
            // q = qz(ψ')·qy(±π/2): with c = √½, (w, x, y, z) is
            // c·(cos ψ'/2, ∓sin ψ'/2, ±cos ψ'/2, sin ψ'/2), so ψ'/2 follows
            // from either pair; sum both for accuracy.
            let half = if sp > F::ZERO {
                (z - x).atan2(w + y)
            } else {
                (z + x).atan2(w - y)
            };
            let mut yaw = two * half;
            if yaw > F::PI {
                yaw -= two * F::PI;
            } else if yaw <= -F::PI {
                yaw += two * F::PI;
            }
            return [yaw, pitch, F::ZERO];
        }
        let yaw = (two * (w * z + x * y)).atan2(one - two * (y * y + z * z));
        let roll = (two * (w * x + y * z)).atan2(one - two * (x * x + y * y));
        [yaw, pitch, roll]
    }

    /// `w·w + x·x + y·y + z·z` of two quaternions taken as 4-vectors.
    pub fn dot(self, o: Self) -> F {
        self.w * o.w + self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Length as a 4-vector.
    pub fn norm(self) -> F {
        self.dot(self).sqrt()
    }

    /// Scaled to unit length; `None` for zero or non-finite.
    pub fn normalize(self) -> Option<Self> {
        let n = self.norm();
        if n > F::ZERO && n.is_finite() {
            Some(self.scale(F::ONE / n))
        } else {
            None
        }
    }

    /// The conjugate `w − xi − yj − zk`.
    pub fn conjugate(self) -> Self {
        Quat::new(self.w, -self.x, -self.y, -self.z)
    }

    /// The inverse `conj(q)/|q|²` (the conjugate for a unit quaternion);
    /// `None` for zero.
    pub fn inverse(self) -> Option<Self> {
        let n2 = self.dot(self);
        if n2 > F::ZERO && n2.is_finite() {
            Some(self.conjugate().scale(F::ONE / n2))
        } else {
            None
        }
    }

    /// Rotates `v` by the unit quaternion: `q·(0, v)·q*`, computed as
    /// `v + 2w(u × v) + 2u × (u × v)` with `u = (x, y, z)`.
    pub fn rotate(self, v: [F; 3]) -> [F; 3] {
        let u = [self.x, self.y, self.z];
        let t = cross(u, v).map(|c| c * F::TWO);
        let ut = cross(u, t);
        let [vx, vy, vz] = v;
        let [tx, ty, tz] = t;
        let [ux, uy, uz] = ut;
        [
            vx + self.w * tx + ux,
            vy + self.w * ty + uy,
            vz + self.w * tz + uz,
        ]
    }

    fn scale(self, k: F) -> Self {
        Quat::new(self.w * k, self.x * k, self.y * k, self.z * k)
    }

    fn add(self, o: Self) -> Self {
        Quat::new(self.w + o.w, self.x + o.x, self.y + o.y, self.z + o.z)
    }

    /// Of `q` and `−q`, the one closer to `prev` (Parent, "Dual
    /// representation": compare `q1·q2` with `q1·(−q2)`, take the smaller
    /// angle).
    pub fn closest_to(self, prev: Self) -> Self {
        if prev.dot(self) < F::ZERO {
            -self
        } else {
            self
        }
    }

    /// The angle between two unit quaternions as 4-vectors, in `[0, π]`,
    /// computed as `2·atan2(|a − b|, |a + b|)`: accurate for tiny and large
    /// angles alike, where `acos(a·b)` loses half the digits near 0.
    pub fn angle_4d(self, o: Self) -> F {
        let d = self.add(-o).norm();
        let s = self.add(o).norm();
        F::TWO * d.atan2(s)
    }

    /// The rotation angle in `[0, π]` between two orientations (twice the
    /// 4D angle of the closer representatives).
    pub fn angle_to(self, o: Self) -> F {
        F::TWO * self.angle_4d(o.closest_to(self))
    }

    /// Componentwise linear interpolation `(1 − u)·q1 + u·q2`, not
    /// normalized: its points are not equally spaced in angle (the notes'
    /// first problem), which the tests show.
    pub fn lerp(self, o: Self, u: F) -> Self {
        self.scale(F::ONE - u).add(o.scale(u))
    }

    /// Normalized lerp along the shorter arc.
    pub fn nlerp(self, o: Self, u: F) -> Self {
        self.lerp(o.closest_to(self), u).normalize().unwrap_or(self)
    }

    /// Spherical linear interpolation along the shorter arc:
    /// `sin((1−u)θ)/sin θ · q1 + sin(uθ)/sin θ · q2` with `q1·q2 = cos θ`
    /// (Parent, "Interpolating quaternions with equal spacing").
    ///
    /// The weights come from `slerp::weights`, accurate at every
    /// angle, so no fallback threshold is needed: they are smooth functions
    /// of `cos θ` that tend to `(1 − u, u)` as `θ → 0`, and after the choice
    /// of the shorter arc `θ ≤ π/2`, so `sin θ` never approaches 0 from the
    /// far side. A fixed `cos θ > 0.9995 → lerp` cut-off, common elsewhere,
    /// would make rotations below about 3.6° unequally spaced. At a rotation
    /// of exactly π between the keys (`q1·q2 = 0`) both arcs are equally
    /// short and `q2` is taken as given. `u = 0` gives `q1` exactly. `u` is
    /// not clamped: outside `[0, 1]` it extrapolates along the same great
    /// circle.
    ///
    /// In `f32` on the shorter arc this is a handful of polynomials with no
    /// division, square root or libm call.
    pub fn slerp(self, o: Self, u: F) -> Self {
        let c = self.dot(o);
        let (o, c) = if c < F::ZERO { (-o, -c) } else { (o, c) };
        self.blend(o, slerp::weights(c, u))
    }

    /// Slerp without choosing the shorter arc: the de Casteljau steps of
    /// the Bezier construction interpolate between control points already
    /// chosen consistently.
    fn slerp_raw(self, o: Self, u: F) -> Self {
        self.blend(o, slerp::weights(self.dot(o), u))
    }

    /// `a·self + b·o`.
    #[inline]
    fn blend(self, o: Self, (a, b): (F, F)) -> Self {
        self.scale(a).add(o.scale(b))
    }

    /// `double(p, q) = 2(p·q)q − p`: the result of applying the rotation from
    /// `p` to `q` once more, to `q` (Parent, "Quaternion operators").
    pub fn double(p: Self, q: Self) -> Self {
        q.scale(F::TWO * p.dot(q)).add(-p)
    }

    /// `bisect(p, q) = (p + q)/|p + q|`: the orientation halfway between;
    /// `None` when `p = −q`.
    pub fn bisect(p: Self, q: Self) -> Option<Self> {
        p.add(q).normalize()
    }
}

impl<F: Float> Mul for Quat<F> {
    type Output = Self;
    /// The Hamilton product: rotation by `rhs`, then by `self`.
    fn mul(self, r: Self) -> Self {
        let Quat { w, x, y, z } = self;
        Quat::new(
            w * r.w - x * r.x - y * r.y - z * r.z,
            w * r.x + x * r.w + y * r.z - z * r.y,
            w * r.y - x * r.z + y * r.w + z * r.x,
            w * r.z + x * r.y - y * r.x + z * r.w,
        )
    }
}

impl<F: Float> Neg for Quat<F> {
    type Output = Self;
    fn neg(self) -> Self {
        Quat::new(-self.w, -self.x, -self.y, -self.z)
    }
}

#[cfg(test)]
mod tests {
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
}
