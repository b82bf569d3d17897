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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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

impl<F: Float, C: Curve<F, 3> + ?Sized, E: Ease<F>, const N: usize> PathMotion<'_, F, C, E, 3, N> {
    /// A frame at time `t` looking along the path toward where it will be
    /// `dt` seconds later, `P(U(S(t + dt)))` (Parent, "Use point P(s+ds) for
    /// direction"), head up along `up` (default y); see [`look_along`].
    /// Near the end, where `t + dt` passes the end, it looks back from
    /// `t − dt` instead. `None` where the path does not move or runs along
    /// `up`.
    pub fn look_ahead(&self, t: F, dt: F, up: Option<[F; 3]>) -> Option<Frame<F>> {
        let here = self.eval(t).pos;
        let ahead = if t + dt <= self.duration {
            crate::vector::sub(self.eval(t + dt).pos, here)
        } else {
            crate::vector::sub(here, self.eval(t - dt).pos)
        };
        look_along(ahead, up)
    }
}

/// An orthonormal frame: `tangent` (direction of travel, or of view),
/// `normal` and `binormal` completing a right-handed set
/// (`binormal = tangent × normal`).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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

/// A frame along a 3D curve at `u`, defined everywhere the curve is: the
/// Frenet frame where the curvature is nonzero, and on a span where it
/// vanishes (a straight stretch, an inflection point), the frames at either
/// end of the span blended by turning the normal about the tangent in
/// proportion to `u` (Parent, "Frenet Frame - undefined").
///
/// The span is found by probing the curve at `probes` equal steps of `u`.
/// Also reports whether the binormal flips between the probe before `u` and
/// the one after (Parent, "Frenet Frame - discontinuity": at an inflection
/// point the normal swings to the other side).
///
/// `None` if the curve has no curvature anywhere it was probed.
pub fn frame_along<F: Float, C: Curve<F, 3> + ?Sized>(
    curve: &C,
    u: F,
    probes: u32,
    eps: F,
) -> Option<(Frame<F>, bool)> {
    let u = u.clamp(F::ZERO, F::ONE);
    let probes = probes.max(2);
    let step = F::ONE / F::from_u32(probes);
    let k = F::from_u32(probes);
    let here = (u * k).floor().to_f64() as u32;
    let at = |i: u32| F::from_u32(i.min(probes)) / k;
    // Nearest defined frames at or below and above u.
    let below = (0..=here.min(probes))
        .rev()
        .find_map(|i| frenet(curve, at(i), eps).map(|f| (at(i), f)));
    let above = (here.saturating_add(1)..=probes)
        .find_map(|i| frenet(curve, at(i), eps).map(|f| (at(i), f)));
    let flip = match (below, above) {
        (Some((_, a)), Some((_, b))) => dot(a.binormal, b.binormal) < F::ZERO,
        _ => false,
    };
    if let Some(f) = frenet(curve, u, eps) {
        return Some((f, flip));
    }
    let tangent = normalize(curve.deriv(u), F::ZERO)?;
    let (ua, a, ub, b) = match (below, above) {
        (Some((ua, a)), Some((ub, b))) => (ua, a, ub, b),
        (Some((ua, a)), None) => (ua, a, ua + step, a),
        (None, Some((ub, b))) => (ub - step, b, ub, b),
        (None, None) => return None,
    };
    let w = if ub > ua {
        (u - ua) / (ub - ua)
    } else {
        F::ZERO
    };
    // Normals projected onto the plane normal to this tangent.
    let project = |n: [F; 3]| normalize(axpy(n, tangent, -dot(n, tangent)), eps);
    let na = project(a.normal)?;
    let nb = project(b.normal).unwrap_or(na);
    let angle = dot(cross(na, nb), tangent).atan2(dot(na, nb));
    let (sin, cos) = (angle * w).sin_cos();
    let normal = axpy(scale(na, cos), cross(tangent, na), sin);
    Some((
        Frame {
            tangent,
            normal,
            binormal: cross(tangent, normal),
        },
        flip,
    ))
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
        // Looking ahead points along the velocity.
        let f = m.look_ahead(1.0, 1e-4, None).unwrap();
        let v = normalize(m.eval(1.0).vel, 0.0).unwrap();
        assert!(dot(f.tangent, v) > 1.0 - 1e-6);
        let f = m.look_ahead(3.0, 1e-4, None).unwrap();
        assert!(dot(f.tangent, normalize(c.deriv(1.0), 0.0).unwrap()) > 1.0 - 1e-6);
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
    fn frames_blend_across_a_straight_span_and_report_flips() {
        // Curve in the plane z=0 bending left, a straight middle, then
        // bending up out of the plane: the span's frames turn from the one
        // at its start to the one at its end.
        let pts = [
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [5.0, 0.0, 1.0],
        ];
        let c = Spline::<f64, 3, 8>::polyline(&pts).unwrap();
        // Polylines have no curvature anywhere: nothing to go on.
        assert!(frame_along(&c, 0.5, 64, 1e-9).is_none());
        let c = Spline::<f64, 3, 8>::b_spline(&[
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 0.0, 1.0],
        ])
        .unwrap();
        // u = 0.5 is inside the straight B-spline span (control points 1..5 collinear).
        assert!(frenet(&c, 0.5, 1e-9).is_none());
        let (f, _) = frame_along(&c, 0.5, 64, 1e-9).unwrap();
        assert!((norm(f.normal) - 1.0).abs() < 1e-12 && dot(f.normal, f.tangent).abs() < 1e-12);
        assert!((norm(f.binormal) - 1.0).abs() < 1e-12);
        // It lies between the frames at the ends of the span (u = 1/4, 3/4),
        // halfway round at the middle.
        let angle = |a: [f64; 3], b: [f64; 3]| dot(a, b).clamp(-1.0, 1.0).acos();
        let na = frenet(&c, 0.25 - 1e-3, 1e-9).unwrap().normal;
        let nb = frenet(&c, 0.75 + 1e-3, 1e-9).unwrap().normal;
        let (x, y, z) = (angle(f.normal, na), angle(f.normal, nb), angle(na, nb));
        assert!(
            z > 1.0 && (x + y - z).abs() < 0.05 && (x - y).abs() < 0.1,
            "{x} {y} {z}"
        );
        // Defined frames are returned as they are.
        let (g, _) = frame_along(&c, 0.1, 64, 1e-9).unwrap();
        assert_eq!(g, frenet(&c, 0.1, 1e-9).unwrap());
        // An S curve in the plane: the binormal flips at the inflection.
        let s = CubicSegment::bezier([
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [2.0, -1.0, 0.0],
            [3.0, 0.0, 0.0],
        ])
        .unwrap();
        let (_, flip) = frame_along(&s, 0.5, 16, 1e-9).unwrap();
        assert!(flip);
        let (_, flip) = frame_along(&s, 0.2, 16, 1e-9).unwrap();
        assert!(!flip);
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
