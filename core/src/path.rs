//! Motion along a curve, `p = P(U(S(t)))`, and orientation frames along it.
//!
//! Parent, "Motivation - solution steps": a space curve `P(u)`, its
//! arc-length table `U(s)`, and an ease `S(t)`. [`PathMotion`] composes the
//! three; with [`crate::Linear`] the speed along the path is constant.
//!
//! ```
//! use servoease::{ArcLengthTable, Linear, Method, PathMotion, Profile, Spline};
//! let curve = Spline::<f64, 2, 8>::catmull_rom(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])?;
//! let table = ArcLengthTable::<f64, 64>::new(&curve, Method::default())?;
//! let motion = PathMotion::new(&curve, &table, Linear, 2.0)?;
//! let mid = motion.eval(1.0);
//! // Constant speed: total length over the duration.
//! let speed = mid.vel.iter().map(|v| v * v).sum::<f64>().sqrt();
//! assert!((speed - table.total() / 2.0).abs() < 1e-6 * speed);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::arclen::ArcLengthTable;
use crate::curve::Curve;
use crate::ease::Ease;
use crate::error::{Error, positive_duration};
use crate::profile::Profile;
use crate::vector::{axpy, cross, dot, normalize, scale};

/// Position, velocity and acceleration vectors at one instant on a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample<F, const D: usize> {
    /// Position.
    pub pos: [F; D],
    /// Velocity (units/s).
    pub vel: [F; D],
    /// Acceleration (units/s²).
    pub acc: [F; D],
}

/// `P(U(S(t/T)))` over a duration `T`: a curve, its arc-length table and an
/// ease.
///
/// Velocity and acceleration come from the chain rule with the exact
/// `du/ds = L/|P'(u)|` and `d²u/ds² = −L²(P'·P'')/|P'|⁴` of the curve, so
/// they are those of the position actually produced up to the table's
/// accuracy: `vel = P'·u̇`, `acc = P''·u̇² + P'·ü`, with
/// `u̇ = du/ds·ṡ`, `ü = d²u/ds²·ṡ² + du/ds·s̈`, `ṡ = S'(t/T)/T`,
/// `s̈ = S''(t/T)/T²`.
#[derive(Debug, Clone, Copy)]
pub struct PathMotion<'a, F, C: ?Sized, E, const D: usize, const N: usize> {
    _dim: core::marker::PhantomData<[F; D]>,
    curve: &'a C,
    table: &'a ArcLengthTable<F, N>,
    ease: E,
    duration: F,
    refine: u32,
}

impl<'a, F: Float, C: Curve<F, D> + ?Sized, E: Ease<F>, const D: usize, const N: usize>
    PathMotion<'a, F, C, E, D, N>
{
    /// Motion along `curve` (whose table is `table`) over `duration`
    /// seconds, with speed along the path following `ease`.
    ///
    /// # Errors
    /// [`Error::NonPositiveDuration`], [`Error::NotFinite`].
    pub fn new(
        curve: &'a C,
        table: &'a ArcLengthTable<F, N>,
        ease: E,
        duration: F,
    ) -> Result<Self, Error> {
        Ok(PathMotion {
            _dim: core::marker::PhantomData,
            curve,
            table,
            ease,
            duration: positive_duration(duration)?,
            refine: 0,
        })
    }

    /// Refine each `U(s)` lookup with up to `iterations` Newton steps
    /// ([`ArcLengthTable::u_at_refined`]).
    pub fn with_refinement(self, iterations: u32) -> Self {
        PathMotion {
            refine: iterations,
            ..self
        }
    }
}

impl<F: Float, const D: usize, C: Curve<F, D> + ?Sized, E: Ease<F>, const N: usize> Profile<F>
    for PathMotion<'_, F, C, E, D, N>
{
    type Output = PathSample<F, D>;

    fn duration(&self) -> F {
        self.duration
    }

    fn eval(&self, t: F) -> PathSample<F, D> {
        let t = t.clamp(F::ZERO, self.duration);
        let s = self.ease.eval(t / self.duration);
        let u = if self.refine > 0 {
            self.table.u_at_refined(self.curve, s.pos, self.refine)
        } else {
            self.table.u_at(s.pos)
        };
        let p = self.curve.eval(u);
        let (sd, sdd) = (
            s.vel / self.duration,
            s.acc / (self.duration * self.duration),
        );
        let len = self.table.total();
        let sp2 = dot(p.d1, p.d1);
        let (du_ds, d2u_ds2) = if sp2 > F::ZERO {
            let sp = sp2.sqrt();
            (len / sp, -len * len * dot(p.d1, p.d2) / (sp2 * sp2))
        } else {
            (F::ZERO, F::ZERO)
        };
        let ud = du_ds * sd;
        let udd = d2u_ds2 * sd * sd + du_ds * sdd;
        PathSample {
            pos: p.pos,
            vel: scale(p.d1, ud),
            acc: axpy(scale(p.d2, ud * ud), p.d1, udd),
        }
    }
}

/// An orthonormal frame: `tangent` (direction of travel, or of view),
/// `normal` and `binormal` completing a right-handed set
/// (`binormal = tangent × normal`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<F> {
    /// Unit direction.
    pub tangent: [F; 3],
    /// Unit normal ("up" for a look-at frame).
    pub normal: [F; 3],
    /// Unit binormal ("over" for a look-at frame).
    pub binormal: [F; 3],
}

/// The Frenet frame of a 3D curve at `u`: tangent along `P'`, binormal along
/// `P' × P''`, normal `binormal × tangent` (Parent, "Frenet Frame local
/// coordinate system").
///
/// `None` where the frame is undefined: where `P'` vanishes, or where the
/// curvature does (`|P' × P''|` below `eps·|P'|·|P''|`, a straight span or an
/// inflection point). Along such spans use the frames at either end, as the
/// notes advise, or a look-at frame.
pub fn frenet<F: Float, C: Curve<F, 3> + ?Sized>(curve: &C, u: F, eps: F) -> Option<Frame<F>> {
    let p = curve.eval(u);
    let tangent = normalize(p.d1, F::ZERO)?;
    let b = cross(p.d1, p.d2);
    let scale_b = dot(p.d1, p.d1).sqrt() * dot(p.d2, p.d2).sqrt();
    let binormal = normalize(b, eps * scale_b)?;
    let normal = cross(binormal, tangent);
    Some(Frame {
        tangent,
        normal,
        binormal,
    })
}

/// A frame looking along `direction`, keeping the head up: the binormal
/// ("over") is `direction × up` and the normal ("up") is
/// `over × direction`, so the normal lies in the plane of `direction` and
/// `up` (Parent, "Direction & Up vector": "use y-axis to compute over and up
/// vectors perpendicular to direction vector; if up vector supplied, use
/// that instead").
///
/// `up` defaults to the y axis. `None` if `direction` is zero or parallel to
/// `up`, where "up" is undefined.
pub fn look_along<F: Float>(direction: [F; 3], up: Option<[F; 3]>) -> Option<Frame<F>> {
    let up = up.unwrap_or([F::ZERO, F::ONE, F::ZERO]);
    let tangent = normalize(direction, F::ZERO)?;
    let over = normalize(cross(tangent, up), F::from_f64(1e-6) * F::from_f64(1e-3))?;
    let normal = cross(over, tangent);
    Some(Frame {
        tangent,
        normal,
        binormal: over,
    })
}

/// A frame at `from` looking at a center of interest `at`; see
/// [`look_along`].
pub fn look_at<F: Float>(from: [F; 3], at: [F; 3], up: Option<[F; 3]>) -> Option<Frame<F>> {
    look_along(crate::vector::sub(at, from), up)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arclen::Method;
    use crate::curve::{CubicSegment, Spline};
    use crate::ease::{Linear, Sine};
    use crate::testing::diff;
    use crate::vector::norm;

    #[test]
    fn linear_ease_gives_constant_speed_and_derivatives_match() {
        let c = Spline::<f64, 3, 8>::catmull_rom(&[
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 0.5],
            [2.0, 0.0, 1.0],
            [3.0, 1.0, 0.0],
            [4.0, 0.0, 0.5],
        ])
        .unwrap();
        let table = ArcLengthTable::<f64, 129>::new(&c, Method::AdaptiveGauss(1e-10)).unwrap();
        let m = PathMotion::new(&c, &table, Linear, 3.0)
            .unwrap()
            .with_refinement(3);
        let want = table.total() / 3.0;
        for i in 1..300 {
            let t = 3.0 * i as f64 / 300.0;
            let s = m.eval(t);
            assert!((norm(s.vel) / want - 1.0).abs() < 1e-6, "t={t}");
        }
        // With an ease, velocity and acceleration match numeric derivatives.
        let m = PathMotion::new(&c, &table, Sine, 3.0)
            .unwrap()
            .with_refinement(3);
        for i in 1..100 {
            let t = 3.0 * i as f64 / 100.0;
            let s = m.eval(t);
            for d in 0..3 {
                let v = diff(|x| m.eval(x).pos[d], t, 1e-5);
                assert!(
                    (v - s.vel[d]).abs() < 1e-5 * (1.0 + s.vel[d].abs()),
                    "vel t={t}"
                );
                let a = diff(|x| m.eval(x).vel[d], t, 1e-5);
                assert!(
                    (a - s.acc[d]).abs() < 1e-3 * (1.0 + s.acc[d].abs()),
                    "acc t={t} {a} {}",
                    s.acc[d]
                );
            }
        }
        assert_eq!(m.eval(3.0).pos, c.point(1.0));
        assert!(PathMotion::new(&c, &table, Linear, 0.0).is_err());
    }

    #[test]
    fn frenet_frame_of_a_helix_is_closed_form() {
        // Helix-like Hermite arc in the plane z = 0 bent upward: compare the
        // frame with T = P'/|P'|, B = P'×P''/|P'×P''| computed independently.
        let seg = CubicSegment::bezier([
            [1.0, 0.0, 0.0],
            [1.0, 0.55, 0.1],
            [0.55, 1.0, 0.2],
            [0.0, 1.0, 0.3],
        ])
        .unwrap();
        for i in 0..=10 {
            let u = i as f64 / 10.0;
            let f = frenet(&seg, u, 1e-9).unwrap();
            let p = seg.eval(u);
            let t = normalize(p.d1, 0.0).unwrap();
            let b = normalize(cross(p.d1, p.d2), 0.0).unwrap();
            for k in 0..3 {
                assert!(
                    (f.tangent[k] - t[k]).abs() < 1e-12 && (f.binormal[k] - b[k]).abs() < 1e-12
                );
            }
            assert!(dot(f.normal, f.tangent).abs() < 1e-12 && (norm(f.normal) - 1.0).abs() < 1e-12);
            // The normal points toward the center of curvature: P''·N > 0.
            assert!(dot(p.d2, f.normal) > 0.0);
        }
        // A straight segment has no Frenet frame.
        let line = CubicSegment::line([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]).unwrap();
        assert!(frenet(&line, 0.5, 1e-9).is_none());
    }

    #[test]
    fn look_at_keeps_the_head_up() {
        let f = look_at([0.0, 0.0, 0.0], [0.0, 0.0, -5.0], None).unwrap();
        assert_eq!(f.tangent, [0.0, 0.0, -1.0]);
        assert!((f.normal[1] - 1.0).abs() < 1e-15);
        assert!((f.binormal[0] - 1.0).abs() < 1e-15);
        // A supplied up vector is used instead of y.
        let f = look_along([1.0, 0.0, 0.0], Some([0.0, 0.0, 1.0])).unwrap();
        assert!((f.normal[2] - 1.0).abs() < 1e-15);
        // Looking straight up along y: no up vector to keep.
        assert!(look_along([0.0, 3.0, 0.0], None).is_none());
    }
}
