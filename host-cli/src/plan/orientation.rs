//! Orientation moves: pan/tilt(/roll) from an orientation interpolated on
//! the unit sphere (piecewise slerp, or a smooth Bézier spline).

use super::path::move_axes;
use super::{Kind, MAX_KEYS, PieceEval, QUAT_NORM_TOLERANCE, key, positive, reject};
use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::raw::RawMove;
use servoease::{AnyEase, Ease, OrientationMotion, OrientationSpline, Profile, Quat, Sample};
use std::ops::Range;
use toml::Spanned;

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

pub(crate) fn orientation(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    here: &[f64],
    kspan: Range<usize>,
) -> Result<(f64, Kind), MotionError> {
    reject(loc, i, m, "orientation", &["duration", "axes", "keys_ypr"])?;
    let kind = m.orientation.as_ref().map_or("", |p| p.get_ref().as_str());
    if kind != "slerp" && kind != "bezier" {
        return Err(loc.at(
            kspan,
            key(i, "orientation"),
            format!("\"{kind}\" is not slerp or bezier"),
        ));
    }
    let idx = move_axes(loc, i, m, axes, kspan.clone())?;
    if !(2..=3).contains(&idx.len()) {
        return Err(loc.at(m.axes.as_ref().map_or(kspan, Spanned::span), key(i, "axes"), format!("names {} axes: an orientation move drives pan and tilt (yaw, pitch), and optionally roll", idx.len())));
    }
    let d = m.duration.as_ref().ok_or_else(|| {
        loc.at(
            kspan.clone(),
            key(i, "duration"),
            "missing: an orientation move needs a duration",
        )
    })?;
    let duration = positive(loc, d, key(i, "duration"))?;
    let ease = super::ease::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
    let (keys, kkey, kspan2): (Vec<Quat<f64>>, &str, Range<usize>) = match (&m.keys_ypr, &m.keys) {
        (Some(_), Some(q)) => return Err(loc.at(q.span(), key(i, "keys"), "give keys_ypr or keys, not both")),
        (None, None) => return Err(loc.at(kspan, key(i, "keys_ypr"), "missing: the orientations, keys_ypr = [[yaw, pitch, roll], …] in degrees or keys = [[w, x, y, z], …]")),
        (Some(y), None) => {
            let mut out = Vec::new();
            for (j, k) in y.get_ref().iter().enumerate() {
                let [yaw, pitch, roll] = <[f64; 3]>::try_from(k.as_slice()).map_err(|_| loc.at(y.span(), format!("moves[{i}].keys_ypr[{j}]"), format!("has {} numbers: each key is [yaw, pitch, roll] in degrees", k.len())))?;
                out.push(Quat::from_ypr(yaw.to_radians(), pitch.to_radians(), roll.to_radians()).map_err(|e| loc.at(y.span(), format!("moves[{i}].keys_ypr[{j}]"), e.to_string()))?);
            }
            (out, "keys_ypr", y.span())
        }
        (None, Some(q)) => {
            let mut out = Vec::new();
            for (j, k) in q.get_ref().iter().enumerate() {
                let wxyz = <[f64; 4]>::try_from(k.as_slice()).map_err(|_| loc.at(q.span(), format!("moves[{i}].keys[{j}]"), format!("has {} numbers: each key is [w, x, y, z]", k.len())))?;
                let norm = wxyz.iter().map(|c| c * c).sum::<f64>().sqrt();
                if !(norm - 1.0).abs().le(&QUAT_NORM_TOLERANCE) {
                    return Err(loc.at(q.span(), format!("moves[{i}].keys[{j}]"), format!("has length {}: a rotation quaternion [w, x, y, z] has length 1 (within {QUAT_NORM_TOLERANCE} it is normalized)", crate::error::num_sig(norm))));
                }
                out.push(Quat::from_wxyz(wxyz).map_err(|_| loc.at(q.span(), format!("moves[{i}].keys[{j}]"), "is not a rotation (zero or not finite)"))?);
            }
            (out, "keys", q.span())
        }
    };
    if keys.len() < 2 {
        return Err(loc.at(kspan2, key(i, kkey), "needs at least 2 orientations"));
    }
    if keys.len() > MAX_KEYS {
        return Err(loc.at(
            kspan2,
            key(i, kkey),
            format!("has more than {MAX_KEYS} orientations"),
        ));
    }
    // Every key's angles within the axes' ranges, and roll zero if no roll axis.
    for (j, q) in keys.iter().enumerate() {
        let ypr = q.to_ypr().map(f64::to_degrees);
        if idx.len() == 2 && ypr[2].abs() > 1e-6 {
            return Err(loc.at(kspan2.clone(), format!("moves[{i}].{kkey}[{j}]"), format!("has roll {:.3}° but the move drives only {} axes (pan, tilt): add a roll axis or make roll 0", ypr[2], idx.len())));
        }
    }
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
    let orient = if kind == "slerp" {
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
