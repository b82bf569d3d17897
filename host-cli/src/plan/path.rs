//! Path moves: 1 to 3 axes along a curve through (or near) the points, at
//! a speed along it that follows the ease through the arc-length table.

use super::{Kind, MAX_KEYS, PieceEval, TABLE, axis_index, in_range, key, positive, reject};
use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::raw::RawMove;
use servoease::{
    AnyEase, ArcLengthTable, Lagrange, Method, PathMotion, Profile, Sample, Spline, Tcb,
};
use std::ops::Range;
use toml::Spanned;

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

/// What a path move was given, for building its curve in `D` dimensions.
struct PathSpec<'a, 'l> {
    loc: &'a Locator<'l>,
    i: usize,
    m: &'a RawMove,
    kind: &'a str,
    kspan: Range<usize>,
    points: &'a Spanned<Vec<Vec<f64>>>,
    axes: &'a [usize],
    ease: AnyEase<f64>,
    duration: f64,
}

fn build_path<const D: usize>(spec: PathSpec<'_, '_>) -> Result<Box<dyn PieceEval>, MotionError> {
    let PathSpec {
        loc,
        i,
        m,
        kind,
        kspan,
        points,
        axes,
        ease,
        duration,
    } = spec;
    let pts = fixed::<D>(loc, i, "points", points)?;
    let axes: [usize; D] = axes
        .try_into()
        .map_err(|_| loc.at(kspan.clone(), key(i, "axes"), format!("needs {D} axes")))?;
    let pspan = m.points.as_ref().map_or(kspan.clone(), Spanned::span);
    let err = |e: servoease::Error| loc.at(pspan.clone(), key(i, "points"), curve_error(e, kind));
    let curve = match kind {
        "linear" => AnyCurve::Spline(Spline::polyline(&pts).map_err(err)?),
        "catmull-rom" => AnyCurve::Spline(Spline::catmull_rom(&pts).map_err(err)?),
        "bezier" => AnyCurve::Spline(Spline::bezier(&pts).map_err(err)?),
        "lagrange" => AnyCurve::Lagrange(Lagrange::new(&pts).map_err(err)?),
        "b-spline" => {
            // Triple the end points so the curve starts and ends on them.
            let mut c = Vec::with_capacity(pts.len() + 4);
            if let (Some(&f), Some(&l)) = (pts.first(), pts.last()) {
                c.extend([f, f]);
                c.extend_from_slice(&pts);
                c.extend([l, l]);
            }
            AnyCurve::Spline(Spline::b_spline(&c).map_err(err)?)
        }
        "hermite" => {
            let t = m.tangents.as_ref().ok_or_else(|| loc.at(kspan.clone(), key(i, "tangents"), "missing: path = \"hermite\" needs a tangent per point"))?;
            let (nt, np) = (t.get_ref().len(), pts.len());
            if nt != np {
                let plural = |n: usize, w: &str| format!("{n} {w}{}", if n == 1 { "" } else { "s" });
                return Err(loc.at(t.span(), key(i, "tangents"), format!("has {} for {}: the tangents do not match the points (give one tangent per point)", plural(nt, "tangent"), plural(np, "point"))));
            }
            let tans = fixed::<D>(loc, i, "tangents", t)?;
            AnyCurve::Spline(Spline::hermite(&pts, &tans).map_err(|e| loc.at(t.span(), key(i, "tangents"), curve_error(e, kind)))?)
        }
        "tcb" => {
            let get = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0.0, |x| *x.get_ref());
            let p = Tcb { tension: get(&m.tension), continuity: get(&m.continuity), bias: get(&m.bias) };
            let params = vec![p; pts.len()];
            AnyCurve::Spline(Spline::tcb(&pts, &params).map_err(err)?)
        }
        other => return Err(loc.at(kspan, key(i, "path"), format!("\"{other}\" is not one of linear, hermite, bezier, catmull-rom, b-spline, tcb, lagrange"))),
    };
    let table = ArcLengthTable::new(&curve, Method::AdaptiveGauss(1e-9))
        .map_err(|e| loc.at(pspan.clone(), key(i, "points"), curve_error(e, kind)))?;
    Ok(Box::new(PathPiece {
        curve,
        table,
        ease,
        duration,
        axes,
    }))
}

fn fixed<const D: usize>(
    loc: &Locator<'_>,
    i: usize,
    k: &str,
    v: &Spanned<Vec<Vec<f64>>>,
) -> Result<Vec<[f64; D]>, MotionError> {
    v.get_ref()
        .iter()
        .enumerate()
        .map(|(j, p)| {
            <[f64; D]>::try_from(p.as_slice()).map_err(|_| {
                loc.at(
                    v.span(),
                    format!("moves[{i}].{k}[{j}]"),
                    format!("has {} numbers, one per axis of the move ({D})", p.len()),
                )
            })
        })
        .collect()
}

pub(crate) fn move_axes(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    span: Range<usize>,
) -> Result<Vec<usize>, MotionError> {
    let names = m.axes.as_ref().ok_or_else(|| {
        loc.at(
            span,
            key(i, "axes"),
            "missing: which axes the move drives, e.g. axes = [\"x\", \"y\"]",
        )
    })?;
    let mut idx = Vec::new();
    for (j, n) in names.get_ref().iter().enumerate() {
        let k = axis_index(loc, axes, n, names.span(), format!("moves[{i}].axes[{j}]"))?;
        if idx.contains(&k) {
            return Err(loc.at(
                names.span(),
                format!("moves[{i}].axes[{j}]"),
                format!("\"{n}\" is named twice"),
            ));
        }
        idx.push(k);
    }
    Ok(idx)
}

pub(crate) fn path(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    here: &[f64],
    kspan: Range<usize>,
) -> Result<(f64, Kind), MotionError> {
    reject(
        loc,
        i,
        m,
        "path",
        &[
            "duration",
            "axes",
            "points",
            "tangents",
            "tension",
            "continuity",
            "bias",
        ],
    )?;
    let kind = m.path.as_ref().map_or("", |p| p.get_ref().as_str());
    let idx = move_axes(loc, i, m, axes, kspan.clone())?;
    let d = m.duration.as_ref().ok_or_else(|| {
        loc.at(
            kspan.clone(),
            key(i, "duration"),
            "missing: a path move needs a duration",
        )
    })?;
    let duration = positive(loc, d, key(i, "duration"))?;
    let ease = super::ease::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
    let points = m.points.as_ref().ok_or_else(|| {
        loc.at(
            kspan.clone(),
            key(i, "points"),
            "missing: the points of the path",
        )
    })?;
    for (j, p) in points.get_ref().iter().enumerate() {
        if p.len() != idx.len() {
            return Err(loc.at(
                points.span(),
                format!("moves[{i}].points[{j}]"),
                format!(
                    "has {} numbers, one per axis of the move ({})",
                    p.len(),
                    idx.len()
                ),
            ));
        }
        for (&ax, &v) in idx.iter().zip(p) {
            if let Some(a) = axes.get(ax) {
                in_range(
                    loc,
                    a,
                    v,
                    points.span(),
                    format!("moves[{i}].points[{j}] ({})", a.name),
                )?;
            }
        }
    }
    if let Some(first) = points.get_ref().first() {
        let now: Vec<f64> = idx
            .iter()
            .map(|&k| here.get(k).copied().unwrap_or(0.0))
            .collect();
        let off = first
            .iter()
            .zip(&now)
            .any(|(a, b)| (a - b).abs() > 1e-9 * (1.0 + b.abs()));
        if off {
            return Err(loc.at(points.span(), format!("moves[{i}].points[0]"), format!("= {first:?} is not where the axes are: {now:?} (a path starts where the previous move ended)")));
        }
    }
    let spec = PathSpec {
        loc,
        i,
        m,
        kind,
        kspan: kspan.clone(),
        points,
        axes: &idx,
        ease,
        duration,
    };
    let piece = match idx.len() {
        1 => build_path::<1>(spec)?,
        2 => build_path::<2>(spec)?,
        3 => build_path::<3>(spec)?,
        n => {
            return Err(loc.at(
                m.axes.as_ref().map_or(kspan, Spanned::span),
                key(i, "axes"),
                format!("names {n} axes: a path drives 1 to 3"),
            ));
        }
    };
    Ok((duration, Kind::Drive(piece)))
}
