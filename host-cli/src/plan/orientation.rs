//! Orientation moves: pan/tilt(/roll) from an orientation interpolated on
//! the unit sphere (piecewise slerp, or a smooth Bézier spline).

use super::{Kind, PieceEval};
use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::moves::{MAX_KEYS, MoveKind, MoveSpec, key};
use servoease::{AnyEase, Ease, OrientationMotion, OrientationSpline, Profile, Quat, Sample};

enum Orient {
    /// Piecewise slerp through the keys, parameterized by angle.
    Slerp {
        keys: Vec<Quat<f64>>,
        cum: Vec<f64>,
    },
    Bezier(Box<OrientationMotion<f64, AnyEase<f64>, MAX_KEYS, 128>>),
}

struct OrientationPiece {
    orient: Orient,
    ease: AnyEase<f64>,
    duration: f64,
    axes: Vec<usize>,
    /// Unwrapped [yaw, roll] in degrees at 1024 + 1 equal steps of time,
    /// so that evaluation at any time unwraps the same way.
    unwrap_ref: Vec<[f64; 2]>,
}

impl OrientationPiece {
    fn quat(&self, t: f64) -> Quat<f64> {
        match &self.orient {
            Orient::Bezier(m) => m.eval(t),
            Orient::Slerp { keys, cum } => {
                let s = self.ease.eval(t / self.duration).pos;
                let total = cum.last().copied().unwrap_or(0.0);
                let angle = s * total;
                let k = cum
                    .partition_point(|&c| c <= angle)
                    .clamp(1, cum.len().saturating_sub(1).max(1));
                let (a0, a1) = (
                    cum.get(k - 1).copied().unwrap_or(0.0),
                    cum.get(k).copied().unwrap_or(0.0),
                );
                let (q0, q1) = (
                    keys.get(k - 1).copied().unwrap_or_else(Quat::identity),
                    keys.get(k).copied().unwrap_or_else(Quat::identity),
                );
                let u = if a1 > a0 {
                    (angle - a0) / (a1 - a0)
                } else {
                    0.0
                };
                q0.slerp(q1, u)
            }
        }
    }

    /// [yaw, pitch, roll] in degrees, unwrapped against `reference`.
    fn ypr(&self, t: f64, reference: Option<[f64; 2]>) -> [f64; 3] {
        let [y, p, r] = self.quat(t).to_ypr().map(f64::to_degrees);
        match reference {
            Some([ry, rr]) => [unwrap_deg(y, ry), p, unwrap_deg(r, rr)],
            None => [y, p, r],
        }
    }

    fn angles(&self, t: f64) -> [f64; 3] {
        let n = self.unwrap_ref.len().saturating_sub(1).max(1);
        let k = ((t / self.duration).clamp(0.0, 1.0) * n as f64).round() as usize;
        self.ypr(t, self.unwrap_ref.get(k).copied())
    }
}

fn unwrap_deg(a: f64, reference: f64) -> f64 {
    a - 360.0 * ((a - reference) / 360.0).round()
}

impl PieceEval for OrientationPiece {
    /// A piecewise slerp turns at its keys: its acceleration there is a
    /// finite difference across the corner, not a limit to hold it to.
    fn smooth(&self) -> bool {
        matches!(self.orient, Orient::Bezier(_))
    }

    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        let h = (self.duration * 1e-4).min(1e-3);
        let (lo, hi) = ((t - h).max(0.0), (t + h).min(self.duration));
        let (a, b, c) = (self.angles(lo), self.angles(t), self.angles(hi));
        for (k, &ax) in self.axes.iter().enumerate() {
            let (pa, pb, pc) = (
                a.get(k).copied().unwrap_or(0.0),
                b.get(k).copied().unwrap_or(0.0),
                c.get(k).copied().unwrap_or(0.0),
            );
            let vel = if hi > lo { (pc - pa) / (hi - lo) } else { 0.0 };
            let acc = if hi - t > 0.0 && t - lo > 0.0 {
                2.0 * ((pc - pb) / (hi - t) - (pb - pa) / (t - lo)) / (hi - lo)
            } else {
                0.0
            };
            if let Some(o) = out.get_mut(ax) {
                *o = Sample::new(pb, vel, acc);
            }
        }
    }
}

/// A validated orientation move from `here`: its first key must be where
/// its axes are, and the angles stay inside the axes' ranges.
pub(crate) fn orientation(
    loc: &Locator<'_>,
    spec: &MoveSpec,
    axes: &[Axis],
    here: &[f64],
) -> Result<(f64, Kind), MotionError> {
    let i = spec.i;
    let MoveKind::Orientation {
        slerp,
        axes: idx,
        keys,
        keys_key: kkey,
        ease,
    } = &spec.what
    else {
        return Err(loc.nowhere(key(i, "orientation"), "is not an orientation move"));
    };
    let (idx, kkey, ease) = (idx.clone(), *kkey, ease.clone());
    let kspan2 = keys.span.clone();
    let keys = keys.value.clone();
    let duration = spec.duration.as_ref().map_or(0.0, |d| d.value);
    let first = keys
        .first()
        .map_or([0.0; 3], |q| q.to_ypr().map(f64::to_degrees));
    let now: Vec<f64> = idx
        .iter()
        .map(|&k| here.get(k).copied().unwrap_or(0.0))
        .collect();
    let off = now.iter().enumerate().any(|(k, &n)| {
        let f = first.get(k).copied().unwrap_or(0.0);
        let d = if k == 1 { f - n } else { unwrap_deg(f, n) - n };
        d.abs() > 1e-6
    });
    if off {
        return Err(loc.at(kspan2, format!("moves[{i}].{kkey}[0]"), format!("= yaw/pitch/roll {:?}° is not where the axes are: {now:?} (the first orientation must be the current one)", &first[..idx.len()])));
    }
    let orient = if *slerp {
        let mut keys = keys;
        for k in 1..keys.len() {
            let prev = keys[k - 1];
            keys[k] = keys[k].closest_to(prev);
        }
        let mut cum = vec![0.0];
        for w in keys.windows(2) {
            let last = cum.last().copied().unwrap_or(0.0);
            cum.push(last + w[0].angle_to(w[1]));
        }
        if cum.last().copied().unwrap_or(0.0) <= 0.0 {
            return Err(loc.at(
                kspan2,
                key(i, kkey),
                "the orientations are all the same: nothing turns",
            ));
        }
        Orient::Slerp { keys, cum }
    } else {
        let spline = OrientationSpline::new(&keys).map_err(|e| {
            loc.at(
                kspan2.clone(),
                key(i, kkey),
                format!("cannot make a spline: {e}"),
            )
        })?;
        Orient::Bezier(Box::new(
            OrientationMotion::new(spline, ease.clone(), duration).map_err(|e| {
                loc.at(
                    kspan2.clone(),
                    key(i, kkey),
                    format!("cannot make a motion: {e}"),
                )
            })?,
        ))
    };
    let mut piece = OrientationPiece {
        orient,
        ease,
        duration,
        axes: idx,
        unwrap_ref: Vec::new(),
    };
    // Unwrap yaw and roll continuously from the axes' current positions.
    let mut prev = [
        now.first().copied().unwrap_or(0.0),
        now.get(2).copied().unwrap_or(0.0),
    ];
    let n = 1024;
    let mut refs = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = duration * k as f64 / n as f64;
        let [y, _, r] = piece.ypr(t, Some(prev));
        prev = [y, r];
        refs.push(prev);
    }
    piece.unwrap_ref = refs;
    // The servo angles must stay inside the axes' ranges.
    for k in 0..=200 {
        let t = duration * k as f64 / 200.0;
        let ang = piece.angles(t);
        for (j, &ax) in piece.axes.iter().enumerate() {
            if let (Some(a), Some(&v)) = (axes.get(ax), ang.get(j))
                && (v < a.min - 1e-6 || v > a.max + 1e-6)
            {
                return Err(loc.at(
                    kspan2.clone(),
                    key(i, kkey),
                    format!(
                        "turns {} to {v:.2}°, outside its range {}..{}",
                        a.name, a.min, a.max
                    ),
                ));
            }
        }
    }
    Ok((duration, Kind::Drive(Box::new(piece))))
}
