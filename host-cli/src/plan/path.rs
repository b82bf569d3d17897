//! Path moves: 1 to 3 axes along a curve through (or near) the points, at
//! a speed along it that follows the ease through the arc-length table.

use super::{Kind, PieceEval, TABLE};
use crate::error::{Locator, MotionError};
use crate::moves::{MAX_KEYS, MoveKind, MoveSpec, PathKind, key};
use servoease::{AnyEase, ArcLengthTable, Lagrange, Method, PathMotion, Profile, Sample, Spline};

/// A path's curve.
type AnyCurve<const D: usize> = servoease::AnyCurve<f64, D, MAX_KEYS>;

struct PathPiece<const D: usize> {
    curve: AnyCurve<D>,
    table: ArcLengthTable<f64, TABLE>,
    ease: AnyEase<f64>,
    duration: f64,
    axes: [usize; D],
}

impl<const D: usize> PieceEval for PathPiece<D> {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        let Ok(m) = PathMotion::new(&self.curve, &self.table, &self.ease, self.duration) else {
            return;
        };
        let s = m.with_refinement(2).eval(t);
        for (k, &ax) in self.axes.iter().enumerate() {
            if let (Some(o), Some(&p), Some(&v), Some(&a)) =
                (out.get_mut(ax), s.pos.get(k), s.vel.get(k), s.acc.get(k))
            {
                *o = Sample::new(p, v, a);
            }
        }
    }
}

fn curve_error(e: servoease::Error, kind: &str) -> String {
    match e {
        servoease::Error::TooFewKeys => match kind {
            "bezier" => "needs at least 4 points".into(),
            "b-spline" => "needs at least 2 points".into(),
            _ => "needs at least 2 points".into(),
        },
        servoease::Error::TooManyKeys => format!("has more than {MAX_KEYS} points"),
        servoease::Error::DuplicateKeys => {
            "has two equal consecutive points: a segment of zero length has no direction".into()
        }
        servoease::Error::LengthMismatch if kind == "bezier" => {
            "needs 3k + 1 points (4, 7, 10, …): each segment shares its end point with the next"
                .into()
        }
        servoease::Error::LengthMismatch => "needs as many tangents as points".into(),
        servoease::Error::ZeroDistance => "has no length".into(),
        other => other.to_string(),
    }
}

/// The curve and arc-length table of a validated path move in `D`
/// dimensions.
fn build_path<const D: usize>(
    loc: &Locator<'_>,
    spec: &MoveSpec,
    duration: f64,
) -> Result<Box<dyn PieceEval>, MotionError> {
    let i = spec.i;
    let MoveKind::Path {
        kind,
        axes,
        axes_span,
        points,
        tangents,
        tcb,
        ease,
    } = &spec.what
    else {
        return Err(loc.nowhere(key(i, "path"), "is not a path move"));
    };
    let fixed = |rows: &[Vec<f64>]| -> Vec<[f64; D]> {
        rows.iter()
            .map(|p| std::array::from_fn(|k| p.get(k).copied().unwrap_or(0.0)))
            .collect()
    };
    let pts = fixed(&points.value);
    let axes: [usize; D] = axes
        .as_slice()
        .try_into()
        .map_err(|_| loc.at(axes_span.clone(), key(i, "axes"), format!("needs {D} axes")))?;
    let name = kind.name();
    let err =
        |e: servoease::Error| loc.at(points.span.clone(), key(i, "points"), curve_error(e, name));
    let curve =
        match kind {
            PathKind::Linear => AnyCurve::Spline(Spline::polyline(&pts).map_err(err)?),
            PathKind::CatmullRom => AnyCurve::Spline(Spline::catmull_rom(&pts).map_err(err)?),
            PathKind::Bezier => AnyCurve::Spline(Spline::bezier(&pts).map_err(err)?),
            PathKind::Lagrange => AnyCurve::Lagrange(Lagrange::new(&pts).map_err(err)?),
            PathKind::BSpline => {
                // Triple the end points so the curve starts and ends on them.
                let mut c = Vec::with_capacity(pts.len() + 4);
                if let (Some(&f), Some(&l)) = (pts.first(), pts.last()) {
                    c.extend([f, f]);
                    c.extend_from_slice(&pts);
                    c.extend([l, l]);
                }
                AnyCurve::Spline(Spline::b_spline(&c).map_err(err)?)
            }
            PathKind::Hermite => {
                let t = tangents
                    .as_ref()
                    .ok_or_else(|| loc.nowhere(key(i, "tangents"), "missing"))?;
                let tans = fixed(&t.value);
                AnyCurve::Spline(Spline::hermite(&pts, &tans).map_err(|e| {
                    loc.at(t.span.clone(), key(i, "tangents"), curve_error(e, name))
                })?)
            }
            PathKind::Tcb => {
                let params = vec![*tcb; pts.len()];
                AnyCurve::Spline(Spline::tcb(&pts, &params).map_err(err)?)
            }
        };
    let table = ArcLengthTable::new(&curve, Method::AdaptiveGauss(1e-9))
        .map_err(|e| loc.at(points.span.clone(), key(i, "points"), curve_error(e, name)))?;
    Ok(Box::new(PathPiece {
        curve,
        table,
        ease: ease.clone(),
        duration,
        axes,
    }))
}

/// A validated path move from `here`: its first point must be where its
/// axes are.
pub(crate) fn path(
    loc: &Locator<'_>,
    spec: &MoveSpec,
    here: &[f64],
) -> Result<(f64, Kind), MotionError> {
    let i = spec.i;
    let MoveKind::Path {
        axes: idx, points, ..
    } = &spec.what
    else {
        return Err(loc.nowhere(key(i, "path"), "is not a path move"));
    };
    let duration = spec.duration.as_ref().map_or(0.0, |d| d.value);
    if let Some(first) = points.value.first() {
        let now: Vec<f64> = idx
            .iter()
            .map(|&k| here.get(k).copied().unwrap_or(0.0))
            .collect();
        let off = first
            .iter()
            .zip(&now)
            .any(|(a, b)| (a - b).abs() > 1e-9 * (1.0 + b.abs()));
        if off {
            return Err(loc.at(points.span.clone(), format!("moves[{i}].points[0]"), format!("= {first:?} is not where the axes are: {now:?} (a path starts where the previous move ended)")));
        }
    }
    let piece = match idx.len() {
        1 => build_path::<1>(loc, spec, duration)?,
        2 => build_path::<2>(loc, spec, duration)?,
        _ => build_path::<3>(loc, spec, duration)?,
    };
    Ok((duration, Kind::Drive(piece)))
}
