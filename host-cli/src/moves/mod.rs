//! Motion files, stage two for moves: each `[[move]]` validated on its own
//! against the axes (the keys its kind takes, their types and ranges, its
//! ease) into a `MoveSpec`. The planner takes only these; what depends on
//! where the axes are when a move starts (a path's first point, the limits
//! a duration must respect) it checks itself.

mod ease;

use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::schema::RawMove;
use servoease::{AnyEase, Quat, Tcb};
use std::ops::Range;
use toml::Spanned;

/// Most points in a path or keys in an orientation move.
pub const MAX_KEYS: usize = 64;
/// How far from 1 a quaternion key's length may be: within it the key is
/// normalized (rounding in a file's digits), beyond it refused.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-3;

/// A value and where it is in the file.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Located<T> {
    pub(crate) value: T,
    pub(crate) span: Range<usize>,
}

impl<T: Clone> Located<T> {
    fn of(s: &Spanned<T>) -> Self {
        Located {
            value: s.get_ref().clone(),
            span: s.span(),
        }
    }
}

/// One validated `[[move]]`.
#[derive(Debug, Clone)]
pub(crate) struct MoveSpec {
    /// Its index in the file, as messages name it (`moves[i]`).
    pub(crate) i: usize,
    /// Where the key that says what kind of move it is stands.
    pub(crate) span: Range<usize>,
    /// Its duration, if it has one (a dwell's is its `wait`).
    pub(crate) duration: Option<Located<f64>>,
    /// MoveKind it does.
    pub(crate) what: MoveKind,
}

/// How the axes of a time-optimal joint move arrive together (`sync`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SyncMode {
    /// Each axis on its own profile in the common (shortest) time.
    Time,
    /// A straight line in joint space, in the shortest time a line takes.
    Phase,
}

/// The kinds of move.
#[derive(Debug, Clone)]
pub(crate) enum MoveKind {
    /// `wait = seconds`.
    Dwell,
    /// `to = { axis = position, … }`: axis indices and positions (in range).
    Joint {
        to: Vec<(usize, f64)>,
        to_span: Range<usize>,
        ease: Option<AnyEase<f64>>,
        /// Without a duration: the time-optimal profile (no ease, or
        /// const-accel without t1, t2).
        optimal: bool,
        /// How the axes of a time-optimal move arrive together.
        sync: SyncMode,
    },
    /// `path = "…"` through `points`, one number per axis each (in range).
    Path {
        kind: PathKind,
        axes: Vec<usize>,
        axes_span: Range<usize>,
        points: Located<Vec<Vec<f64>>>,
        /// Hermite: one per point, checked.
        tangents: Option<Located<Vec<Vec<f64>>>>,
        tcb: Tcb<f64>,
        ease: AnyEase<f64>,
    },
    /// `orientation = "slerp" | "bezier"` through unit quaternion keys.
    Orientation {
        slerp: bool,
        axes: Vec<usize>,
        keys: Located<Vec<Quat<f64>>>,
        /// `keys_ypr` or `keys`, for messages.
        keys_key: &'static str,
        ease: AnyEase<f64>,
    },
}

/// The curve of a path move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PathKind {
    Linear,
    Hermite,
    Bezier,
    CatmullRom,
    BSpline,
    Tcb,
    Lagrange,
}

impl PathKind {
    const ALL: [(&'static str, PathKind); 7] = [
        ("linear", PathKind::Linear),
        ("hermite", PathKind::Hermite),
        ("bezier", PathKind::Bezier),
        ("catmull-rom", PathKind::CatmullRom),
        ("b-spline", PathKind::BSpline),
        ("tcb", PathKind::Tcb),
        ("lagrange", PathKind::Lagrange),
    ];

    /// The name motion files use.
    pub(crate) fn name(self) -> &'static str {
        PathKind::ALL
            .iter()
            .find(|(_, k)| *k == self)
            .map_or("", |(n, _)| n)
    }
}

/// `moves[i].k`.
pub(crate) fn key(i: usize, k: &str) -> String {
    format!("moves[{i}].{k}")
}

/// Validates `moves[i]` against `axes`.
///
/// # Errors
/// The first thing wrong with it, located.
pub(crate) fn spec(
    loc: &Locator<'_>,
    i: usize,
    sm: &Spanned<RawMove>,
    axes: &[Axis],
) -> Result<MoveSpec, MotionError> {
    let m = sm.get_ref();
    let kinds: Vec<(&str, Range<usize>)> = [
        m.to.as_ref().map(|x| ("to", x.span())),
        m.wait.as_ref().map(|x| ("wait", x.span())),
        m.path.as_ref().map(|x| ("path", x.span())),
        m.orientation.as_ref().map(|x| ("orientation", x.span())),
    ]
    .into_iter()
    .flatten()
    .collect();
    let (kind, span) = match kinds.as_slice() {
        [one] => one.clone(),
        [] => return Err(loc.at(sm.span(), format!("moves[{i}]"), "is not a move: give one of to = {…}, wait = seconds, path = \"…\" or orientation = \"…\"")),
        [_, (second, span), ..] => return Err(loc.at(span.clone(), key(i, second), format!("a move is one of to, wait, path, orientation; this one has both {} and {second}", kinds.first().map_or("", |k| k.0)))),
    };
    let duration = |required: Option<&str>| -> Result<Option<Located<f64>>, MotionError> {
        match (&m.duration, required) {
            (Some(d), _) => Ok(Some(Located {
                value: positive(loc, d, key(i, "duration"))?,
                span: d.span(),
            })),
            (None, Some(what)) => Err(loc.at(
                span.clone(),
                key(i, "duration"),
                format!("missing: {what} needs a duration"),
            )),
            (None, None) => Ok(None),
        }
    };
    let what = match kind {
        "wait" => {
            reject(loc, i, m, "wait", &[])?;
            let w = m
                .wait
                .as_ref()
                .ok_or_else(|| loc.nowhere(key(i, "wait"), "missing"))?;
            let seconds = positive(loc, w, key(i, "wait"))?;
            return Ok(MoveSpec {
                i,
                span,
                duration: Some(Located {
                    value: seconds,
                    span: w.span(),
                }),
                what: MoveKind::Dwell,
            });
        }
        "to" => {
            reject(loc, i, m, "joint", &["duration", "sync"])?;
            let to =
                m.to.as_ref()
                    .ok_or_else(|| loc.nowhere(key(i, "to"), "missing"))?;
            if to.get_ref().is_empty() {
                return Err(loc.at(
                    to.span(),
                    key(i, "to"),
                    "names no axis: give to = { axis = position, … }",
                ));
            }
            let mut targets = Vec::new();
            for (name, value) in to.get_ref() {
                let k = key(i, &format!("to.{name}"));
                let idx = axis_index(loc, axes, name, to.span(), k.clone())?;
                let v = value
                    .as_float()
                    .or_else(|| value.as_integer().map(|x| x as f64))
                    .ok_or_else(|| {
                        loc.at(to.span(), k.clone(), format!("= {value} must be a number"))
                    })?;
                let a = axes
                    .get(idx)
                    .ok_or_else(|| loc.nowhere(k.clone(), "no such axis"))?;
                targets.push((idx, in_range(loc, a, v, to.span(), k)?));
            }
            let ease = ease::ease(loc, i, m)?;
            // No ease, or const-accel without t1, t2: the time-optimal
            // profile, when there is no duration.
            let optimal = match m.ease.as_ref().map(|e| e.get_ref().as_str()) {
                None => true,
                Some("const-accel") => m.t1.is_none() && m.t2.is_none(),
                Some(_) => false,
            } && m.duration.is_none();
            let sync = match &m.sync {
                None => SyncMode::Time,
                Some(s) => {
                    let mode = match s.get_ref().as_str() {
                        "time" => SyncMode::Time,
                        "phase" => SyncMode::Phase,
                        other => {
                            return Err(loc.at(
                                s.span(),
                                key(i, "sync"),
                                format!("= \"{other}\" is not a way to synchronize: use \"time\" (each axis on its own profile) or \"phase\" (a straight line in joint space)"),
                            ));
                        }
                    };
                    if m.duration.is_some() {
                        return Err(loc.at(s.span(), key(i, "sync"), "does not apply to a move with a duration: every axis follows its ease over it"));
                    }
                    if !optimal {
                        return Err(loc.at(s.span(), key(i, "sync"), "applies to time-optimal moves only: leave out ease (or give const-accel without t1, t2)"));
                    }
                    mode
                }
            };
            MoveKind::Joint {
                to: targets,
                to_span: to.span(),
                ease,
                optimal,
                sync,
            }
        }
        "path" => path(loc, i, m, axes, span.clone())?,
        _ => orientation(loc, i, m, axes, span.clone())?,
    };
    let required = match what {
        MoveKind::Path { .. } => Some("a path move"),
        MoveKind::Orientation { .. } => Some("an orientation move"),
        _ => None,
    };
    let duration = duration(required)?;
    Ok(MoveSpec {
        i,
        span,
        duration,
        what,
    })
}

fn path(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    kspan: Range<usize>,
) -> Result<MoveKind, MotionError> {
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
    let name = m.path.as_ref().map_or("", |p| p.get_ref().as_str());
    let kind = PathKind::ALL
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, k)| *k)
        .ok_or_else(|| {
            loc.at(
                kspan.clone(),
                key(i, "path"),
                format!("\"{name}\" is not one of linear, hermite, bezier, catmull-rom, b-spline, tcb, lagrange"),
            )
        })?;
    let idx = move_axes(loc, i, m, axes, kspan.clone())?;
    let axes_span = m.axes.as_ref().map_or(kspan.clone(), Spanned::span);
    if !(1..=3).contains(&idx.len()) {
        return Err(loc.at(
            axes_span,
            key(i, "axes"),
            format!("names {} axes: a path drives 1 to 3", idx.len()),
        ));
    }
    let ease = ease::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
    let points = m.points.as_ref().ok_or_else(|| {
        loc.at(
            kspan.clone(),
            key(i, "points"),
            "missing: the points of the path",
        )
    })?;
    per_axis(loc, i, "points", points, idx.len())?;
    for (j, p) in points.get_ref().iter().enumerate() {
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
    let tangents = match (kind, &m.tangents) {
        (PathKind::Hermite, None) => {
            return Err(loc.at(
                kspan,
                key(i, "tangents"),
                "missing: path = \"hermite\" needs a tangent per point",
            ));
        }
        (PathKind::Hermite, Some(t)) => {
            let (nt, np) = (t.get_ref().len(), points.get_ref().len());
            if nt != np {
                let plural =
                    |n: usize, w: &str| format!("{n} {w}{}", if n == 1 { "" } else { "s" });
                return Err(loc.at(
                    t.span(),
                    key(i, "tangents"),
                    format!(
                        "has {} for {}: the tangents do not match the points (give one tangent per point)",
                        plural(nt, "tangent"),
                        plural(np, "point")
                    ),
                ));
            }
            per_axis(loc, i, "tangents", t, idx.len())?;
            Some(Located::of(t))
        }
        (_, _) => None,
    };
    let get = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0.0, |x| *x.get_ref());
    Ok(MoveKind::Path {
        kind,
        axes: idx,
        axes_span,
        points: Located::of(points),
        tangents,
        tcb: Tcb {
            tension: get(&m.tension),
            continuity: get(&m.continuity),
            bias: get(&m.bias),
        },
        ease,
    })
}

/// Each row of `v` has one number per axis of the move.
fn per_axis(
    loc: &Locator<'_>,
    i: usize,
    k: &str,
    v: &Spanned<Vec<Vec<f64>>>,
    n: usize,
) -> Result<(), MotionError> {
    for (j, p) in v.get_ref().iter().enumerate() {
        if p.len() != n {
            return Err(loc.at(
                v.span(),
                format!("moves[{i}].{k}[{j}]"),
                format!("has {} numbers, one per axis of the move ({n})", p.len()),
            ));
        }
    }
    Ok(())
}

fn orientation(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    kspan: Range<usize>,
) -> Result<MoveKind, MotionError> {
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
    let ease = ease::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
    let (keys, keys_key, kspan2): (Vec<Quat<f64>>, &'static str, Range<usize>) = match (&m.keys_ypr, &m.keys) {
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
                    return Err(loc.at(q.span(), format!("moves[{i}].keys[{j}]"), format!("has length {}: a rotation quaternion [w, x, y, z] has length 1 (within {QUAT_NORM_TOLERANCE} it is normalized)", crate::error::rounded_number(norm))));
                }
                out.push(Quat::from_wxyz(wxyz).map_err(|_| loc.at(q.span(), format!("moves[{i}].keys[{j}]"), "is not a rotation (zero or not finite)"))?);
            }
            (out, "keys", q.span())
        }
    };
    if keys.len() < 2 {
        return Err(loc.at(kspan2, key(i, keys_key), "needs at least 2 orientations"));
    }
    if keys.len() > MAX_KEYS {
        return Err(loc.at(
            kspan2,
            key(i, keys_key),
            format!("has more than {MAX_KEYS} orientations"),
        ));
    }
    // Roll zero if there is no roll axis.
    for (j, q) in keys.iter().enumerate() {
        let ypr = q.to_ypr().map(f64::to_degrees);
        if idx.len() == 2 && ypr[2].abs() > 1e-6 {
            return Err(loc.at(kspan2.clone(), format!("moves[{i}].{keys_key}[{j}]"), format!("has roll {:.3}° but the move drives only {} axes (pan, tilt): add a roll axis or make roll 0", ypr[2], idx.len())));
        }
    }
    Ok(MoveKind::Orientation {
        slerp: kind == "slerp",
        axes: idx,
        keys: Located {
            value: keys,
            span: kspan2,
        },
        keys_key,
        ease,
    })
}

/// The axes a path or orientation move names (`axes = […]`), as indices.
fn move_axes(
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

const EASE_KEYS: [&str; 5] = ["ease", "k1", "k2", "t1", "t2"];

/// Errors on any key present that a move of this kind does not take.
fn reject(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    kind: &str,
    allowed: &[&str],
) -> Result<(), MotionError> {
    let present: [(&str, Option<Range<usize>>); 14] = [
        ("sync", m.sync.as_ref().map(Spanned::span)),
        ("duration", m.duration.as_ref().map(Spanned::span)),
        ("ease", m.ease.as_ref().map(Spanned::span)),
        ("k1", m.k1.as_ref().map(Spanned::span)),
        ("k2", m.k2.as_ref().map(Spanned::span)),
        ("t1", m.t1.as_ref().map(Spanned::span)),
        ("t2", m.t2.as_ref().map(Spanned::span)),
        ("axes", m.axes.as_ref().map(Spanned::span)),
        ("points", m.points.as_ref().map(Spanned::span)),
        ("tangents", m.tangents.as_ref().map(Spanned::span)),
        ("tension", m.tension.as_ref().map(Spanned::span)),
        ("continuity", m.continuity.as_ref().map(Spanned::span)),
        ("bias", m.bias.as_ref().map(Spanned::span)),
        ("keys_ypr", m.keys_ypr.as_ref().map(Spanned::span)),
    ];
    let eases_ok = kind != "wait";
    for (k, span) in present {
        let ok = allowed.contains(&k) || (eases_ok && EASE_KEYS.contains(&k));
        if let (Some(span), false) = (span, ok) {
            return Err(loc.at(span, key(i, k), format!("does not apply to a {kind} move")));
        }
    }
    if kind == "wait" {
        for (k, v) in [("keys", &m.keys), ("ease_keys", &m.ease_keys)] {
            if let Some(v) = v {
                return Err(loc.at(v.span(), key(i, k), "does not apply to a wait move"));
            }
        }
    }
    Ok(())
}

fn positive(loc: &Locator<'_>, v: &Spanned<f64>, k: String) -> Result<f64, MotionError> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(loc.at(
            v.span(),
            k,
            format!(
                "= {} must be a positive number of seconds",
                crate::error::plain_number(x)
            ),
        ))
    }
}

fn axis_index(
    loc: &Locator<'_>,
    axes: &[Axis],
    name: &str,
    span: Range<usize>,
    k: String,
) -> Result<usize, MotionError> {
    axes.iter().position(|a| a.name == name).ok_or_else(|| {
        let names: Vec<&str> = axes.iter().map(|a| a.name.as_str()).collect();
        loc.at(
            span,
            k,
            format!("no axis named \"{name}\" (axes: {})", names.join(", ")),
        )
    })
}

fn in_range(
    loc: &Locator<'_>,
    a: &Axis,
    v: f64,
    span: Range<usize>,
    k: String,
) -> Result<f64, MotionError> {
    if !v.is_finite() {
        return Err(loc.at(span, k, format!("= {v} must be a finite number")));
    }
    if v < a.min || v > a.max {
        return Err(loc.at(
            span,
            k,
            format!(
                "= {} is outside {}'s range {}..{}",
                crate::error::plain_number(v),
                a.name,
                crate::error::plain_number(a.min),
                crate::error::plain_number(a.max)
            ),
        ));
    }
    Ok(v)
}
