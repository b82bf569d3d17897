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
mod tests;
