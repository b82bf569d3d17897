//! A `JointTrajectory` as joint_trajectory_controller plays it: from the
//! joints' state when it arrives to its first point, then point to point,
//! each segment linear (positions only), cubic (with velocities) or
//! quintic (with accelerations), and held at its last point. In the
//! file's axis units; the tracker keeps what it yields within the axes'
//! limits.

use super::msgs::{self, JointTrajectory};

/// Why a trajectory is refused: FollowJointTrajectory's error code and the
/// error string.
#[derive(Debug, Clone, PartialEq)]
pub struct Refused {
    /// `INVALID_GOAL` (-1) or `INVALID_JOINTS` (-2).
    pub code: i32,
    /// What is wrong, naming the joint or point.
    pub message: String,
}

/// FollowJointTrajectory's result codes.
pub mod code {
    /// Done, within the goal tolerances.
    pub const SUCCESSFUL: i32 = 0;
    /// NaN, times out of order, a point of the wrong size.
    pub const INVALID_GOAL: i32 = -1;
    /// Unknown joints, or none of the file's.
    pub const INVALID_JOINTS: i32 = -2;
    /// A joint left its path tolerance.
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    /// A joint ended outside its goal tolerance.
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

fn refuse(code: i32, message: String) -> Refused {
    Refused { code, message }
}

/// One knot: time from the start, and per joint position, velocity and
/// acceleration (axis units), the derivatives where the point gives them.
#[derive(Debug, Clone)]
struct Knot {
    t: f64,
    p: Vec<f64>,
    v: Option<Vec<f64>>,
    a: Option<Vec<f64>>,
}

/// A trajectory checked and in axis units, for the axes it names.
#[derive(Debug, Clone)]
pub struct Plan {
    /// For each of its joints, the file's axis index.
    pub axes: Vec<usize>,
    knots: Vec<Knot>,
}

impl Plan {
    /// Checks `msg` against the file's axes (`names`, and `scale[k]` axis
    /// units per ROS unit) and starts it from `start` (each of its axes'
    /// position and velocity now, axis units).
    ///
    /// # Errors
    /// A joint the file has not, no joint of the file's, a repeated
    /// joint, no points, a point whose sizes do not match the joints, a
    /// value that is not finite, times that do not increase.
    pub fn new(
        msg: &JointTrajectory,
        names: &[String],
        scale: &[f64],
        start: &dyn Fn(usize) -> (f64, f64),
    ) -> Result<Plan, Refused> {
        let mut axes = Vec::new();
        for j in &msg.joint_names {
            let Some(k) = names.iter().position(|n| n == j) else {
                return Err(refuse(
                    code::INVALID_JOINTS,
                    format!(
                        "unknown joint \"{j}\" (this node's joints: {})",
                        names.join(", ")
                    ),
                ));
            };
            if axes.contains(&k) {
                return Err(refuse(
                    code::INVALID_JOINTS,
                    format!("joint \"{j}\" is named twice"),
                ));
            }
            axes.push(k);
        }
        if axes.is_empty() {
            return Err(refuse(
                code::INVALID_JOINTS,
                format!("no joint names (this node's joints: {})", names.join(", ")),
            ));
        }
        if msg.points.is_empty() {
            return Err(refuse(code::INVALID_GOAL, "no points".into()));
        }
        let n = axes.len();
        let mut knots = vec![Knot {
            t: 0.0,
            p: axes.iter().map(|&k| start(k).0).collect(),
            v: Some(axes.iter().map(|&k| start(k).1).collect()),
            a: None,
        }];
        for (i, pt) in msg.points.iter().enumerate() {
            let t = msgs::seconds(&pt.time_from_start);
            let last = knots.last().map_or(0.0, |k| k.t);
            if !t.is_finite() || t < last || (i > 0 && t <= last) {
                return Err(refuse(
                    code::INVALID_GOAL,
                    format!(
                        "points[{i}].time_from_start = {t} s: times must increase from point to point"
                    ),
                ));
            }
            let field = |v: &Vec<f64>,
                         what: &str,
                         need: bool|
             -> Result<Option<Vec<f64>>, Refused> {
                if v.is_empty() && !need {
                    return Ok(None);
                }
                if v.len() != n {
                    return Err(refuse(
                        code::INVALID_GOAL,
                        format!("points[{i}].{what} has {} values for {n} joints", v.len()),
                    ));
                }
                let mut out = Vec::with_capacity(n);
                for (x, (&k, j)) in v.iter().zip(axes.iter().zip(&msg.joint_names)) {
                    if !x.is_finite() {
                        return Err(refuse(
                            code::INVALID_GOAL,
                            format!("points[{i}].{what} of \"{j}\" is {x}, not a finite number"),
                        ));
                    }
                    out.push(x * scale.get(k).copied().unwrap_or(1.0));
                }
                Ok(Some(out))
            };
            let p = field(&pt.positions, "positions", true)?.unwrap_or_default();
            let v = field(&pt.velocities, "velocities", false)?;
            let a = field(&pt.accelerations, "accelerations", false)?;
            if a.is_some() && v.is_none() {
                return Err(refuse(
                    code::INVALID_GOAL,
                    format!("points[{i}] has accelerations but no velocities"),
                ));
            }
            if i == 0 && t == 0.0 {
                // A first point at 0 replaces the start.
                knots.clear();
            }
            knots.push(Knot { t, p, v, a });
        }
        Ok(Plan { axes, knots })
    }

    /// Its end, seconds from its start.
    pub fn duration(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k.t)
    }

    /// The index of the point being approached at `t` (for feedback):
    /// the first whose time is at or after `t`.
    pub fn index(&self, t: f64) -> usize {
        let first = usize::from(
            self.knots
                .first()
                .is_some_and(|k| k.t == 0.0 && self.knots.len() > 1),
        );
        self.knots
            .iter()
            .position(|k| k.t >= t)
            .unwrap_or(self.knots.len().saturating_sub(1))
            .saturating_sub(first)
    }

    /// The last point's positions (axis units).
    pub fn end(&self) -> &[f64] {
        self.knots.last().map_or(&[], |k| k.p.as_slice())
    }

    /// Position, velocity and acceleration of each of its joints at `t`
    /// seconds from its start (held at the end).
    pub fn sample(&self, t: f64) -> Vec<(f64, f64, f64)> {
        let n = self.axes.len();
        let Some(last) = self.knots.last() else {
            return Vec::new();
        };
        if t >= last.t || self.knots.len() == 1 {
            return (0..n).map(|j| (last.p[j], 0.0, 0.0)).collect();
        }
        let i = self.knots.partition_point(|k| k.t <= t).saturating_sub(1);
        let (k0, k1) = (&self.knots[i], &self.knots[i + 1]);
        let h = k1.t - k0.t;
        let s = ((t - k0.t) / h).clamp(0.0, 1.0);
        (0..n)
            .map(|j| {
                let (p0, p1) = (k0.p[j], k1.p[j]);
                match (&k0.v, &k1.v) {
                    (Some(v0), Some(v1)) => {
                        let (v0, v1) = (v0[j], v1[j]);
                        let a0 = k0.a.as_ref().map(|a| a[j]);
                        let a1 = k1.a.as_ref().map(|a| a[j]);
                        match (a0, a1) {
                            (_, Some(a1)) => quintic(p0, v0, a0.unwrap_or(0.0), p1, v1, a1, h, s),
                            _ => cubic(p0, v0, p1, v1, h, s),
                        }
                    }
                    _ => ((1.0 - s) * p0 + s * p1, (p1 - p0) / h, 0.0),
                }
            })
            .collect()
    }
}

/// Cubic Hermite over `h` seconds at `s` in [0, 1]: position, velocity,
/// acceleration.
fn cubic(p0: f64, v0: f64, p1: f64, v1: f64, h: f64, s: f64) -> (f64, f64, f64) {
    let (m0, m1) = (v0 * h, v1 * h);
    let (s2, s3) = (s * s, s * s * s);
    let p = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
        + (s3 - 2.0 * s2 + s) * m0
        + (-2.0 * s3 + 3.0 * s2) * p1
        + (s3 - s2) * m1;
    let dp = (6.0 * s2 - 6.0 * s) * p0
        + (3.0 * s2 - 4.0 * s + 1.0) * m0
        + (-6.0 * s2 + 6.0 * s) * p1
        + (3.0 * s2 - 2.0 * s) * m1;
    let ddp = (12.0 * s - 6.0) * p0
        + (6.0 * s - 4.0) * m0
        + (-12.0 * s + 6.0) * p1
        + (6.0 * s - 2.0) * m1;
    (p, dp / h, ddp / (h * h))
}

/// The quintic through position, velocity and acceleration at both ends
/// over `h` seconds, at `s` in [0, 1].
#[allow(clippy::too_many_arguments)]
fn quintic(
    p0: f64,
    v0: f64,
    a0: f64,
    p1: f64,
    v1: f64,
    a1: f64,
    h: f64,
    s: f64,
) -> (f64, f64, f64) {
    let t = s * h;
    let (h2, h3, h4, h5) = (h * h, h * h * h, h * h * h * h, h * h * h * h * h);
    let c0 = p0;
    let c1 = v0;
    let c2 = a0 / 2.0;
    let c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h3);
    let c4 =
        (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h4);
    let c5 = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * h - (a0 - a1) * h2) / (2.0 * h5);
    let p = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))));
    let v = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)));
    let a = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5));
    (p, v, a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{Duration, JointTrajectoryPoint};

    fn point(t: f64, p: &[f64], v: &[f64], a: &[f64]) -> JointTrajectoryPoint {
        JointTrajectoryPoint {
            positions: p.to_vec(),
            velocities: v.to_vec(),
            accelerations: a.to_vec(),
            effort: Vec::new(),
            time_from_start: Duration {
                sec: t.trunc() as i32,
                nanosec: (t.fract() * 1e9).round() as u32,
            },
        }
    }

    fn names() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    fn traj(joints: &[&str], points: Vec<JointTrajectoryPoint>) -> JointTrajectory {
        JointTrajectory {
            joint_names: joints.iter().map(|s| s.to_string()).collect(),
            points,
            ..JointTrajectory::default()
        }
    }

    #[test]
    fn each_segment_meets_its_points_values_and_derivatives() {
        let scale = [2.0, 1.0];
        let rest = |_| (0.0, 0.0);
        // Linear, cubic and quintic segments, in axis units (×2 for a).
        for (v, a) in [
            (vec![], vec![]),
            (vec![0.5], vec![]),
            (vec![0.5], vec![-1.0]),
        ] {
            let t = traj(
                &["a"],
                vec![point(1.0, &[1.0], &v, &a), point(2.5, &[-0.5], &v, &a)],
            );
            let plan = Plan::new(&t, &names(), &scale, &rest).unwrap();
            assert_eq!(plan.axes, vec![0]);
            for (time, want) in [(1.0, 2.0), (2.5, -1.0)] {
                let (p, dp, ddp) = plan.sample(time - 1e-9)[0];
                assert!((p - want).abs() < 1e-6, "{v:?} {a:?} at {time}: {p}");
                if let Some(v) = v.first() {
                    assert!((dp - 2.0 * v).abs() < 1e-5, "velocity {dp}");
                }
                if let Some(a) = a.first() {
                    assert!((ddp - 2.0 * a).abs() < 1e-4, "acceleration {ddp}");
                }
            }
            // Held at the end.
            assert_eq!(plan.sample(10.0)[0], (-1.0, 0.0, 0.0));
            assert_eq!(plan.duration(), 2.5);
        }
    }

    #[test]
    fn a_cubic_is_the_hermite_closed_form_halfway() {
        // From rest at 0 to rest at 1 in 1 s: 3s² − 2s³, ½ at s = ½, with
        // velocity 1.5 there.
        let t = traj(&["b"], vec![point(1.0, &[1.0], &[0.0], &[])]);
        let plan = Plan::new(&t, &names(), &[1.0, 1.0], &|_| (0.0, 0.0)).unwrap();
        let (p, v, _) = plan.sample(0.5)[0];
        assert!((p - 0.5).abs() < 1e-12 && (v - 1.5).abs() < 1e-12);
    }

    #[test]
    fn bad_trajectories_are_refused_with_the_actions_codes() {
        let rest = |_| (0.0, 0.0);
        let ok = point(1.0, &[0.0], &[], &[]);
        let cases = [
            (
                traj(&["c"], vec![ok.clone()]),
                code::INVALID_JOINTS,
                "unknown joint \"c\"",
            ),
            (
                traj(&[], vec![ok.clone()]),
                code::INVALID_JOINTS,
                "no joint names",
            ),
            (
                traj(&["a", "a"], vec![point(1.0, &[0.0, 0.0], &[], &[])]),
                code::INVALID_JOINTS,
                "twice",
            ),
            (traj(&["a"], vec![]), code::INVALID_GOAL, "no points"),
            (
                traj(&["a"], vec![point(1.0, &[f64::NAN], &[], &[])]),
                code::INVALID_GOAL,
                "not a finite",
            ),
            (
                traj(&["a"], vec![point(1.0, &[0.0, 1.0], &[], &[])]),
                code::INVALID_GOAL,
                "2 values for 1 joints",
            ),
            (
                traj(&["a"], vec![ok.clone(), point(0.5, &[0.0], &[], &[])]),
                code::INVALID_GOAL,
                "must increase",
            ),
            (
                traj(&["a"], vec![point(1.0, &[0.0], &[], &[1.0])]),
                code::INVALID_GOAL,
                "no velocities",
            ),
        ];
        for (t, code, says) in cases {
            let e = Plan::new(&t, &names(), &[1.0, 1.0], &rest).unwrap_err();
            assert_eq!(e.code, code, "{}", e.message);
            assert!(e.message.contains(says), "{}", e.message);
        }
    }
}
