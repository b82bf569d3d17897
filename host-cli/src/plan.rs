//! The planned motion of all axes: a timeline of joint moves, dwells, path
//! moves and orientation moves, evaluated at any time.

use crate::motion::{Axis, Locator, MotionError, RawMove};
use servoease::{
    AccelShape, AnyEase, ArcLengthTable, CurvePoint, Ease, Lagrange, Limits, Method, Move,
    OrientationMotion, OrientationSpline, PathMotion, Profile, Quat, Sample, Spline, SyncMove, Tcb,
};
use std::ops::Range;
use toml::Spanned;

/// Most axes a plan drives (joint moves pad to this many).
pub const MAX_AXES: usize = 16;
/// Most points in a path or keys in an orientation move.
pub const MAX_KEYS: usize = 64;
/// Entries of each path's arc-length table.
pub const TABLE: usize = 257;
/// How far from 1 a quaternion key's length may be: within it the key is
/// normalized (rounding in a file's digits), beyond it refused.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-3;
/// Most path and orientation moves in a file: each holds its curve and a
/// 257-entry arc-length table (about 10 KB), so 10 000 take about 100 MB.
pub const MAX_CURVE_MOVES: usize = 10_000;
/// The longest motion a file may plan: 24 hours.
pub const MAX_DURATION_S: f64 = 86_400.0;

/// The whole motion: evaluate it at any `t` for every axis.
pub struct Plan {
    start: Vec<f64>,
    pieces: Vec<Piece>,
    duration: f64,
}

struct Piece {
    t0: f64,
    duration: f64,
    /// Positions of all axes when the piece starts; axes it does not drive
    /// hold these.
    hold: Box<[f64]>,
    kind: Kind,
}

enum Kind {
    Dwell,
    /// A joint, path or orientation move.
    Drive(Box<dyn PieceEval>),
}

/// A piece that drives some axes.
trait PieceEval: Send + Sync {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]);

    /// Whether the acceleration it reports is its own (not a finite
    /// difference across a corner), so limits can be checked against it.
    fn smooth(&self) -> bool {
        true
    }

    /// Peak |velocity| and |acceleration| of each driven axis over
    /// `duration` (into `out`, indexed like the axes): by default from
    /// 2001 samples.
    fn peaks(&self, duration: f64, out: &mut [(f64, f64)]) {
        let mut buf = vec![Sample::default(); out.len()];
        const N: usize = 2000;
        for k in 0..=N {
            self.eval(duration * k as f64 / N as f64, &mut buf);
            for (o, s) in out.iter_mut().zip(&buf) {
                *o = (o.0.max(s.vel.abs()), o.1.max(s.acc.abs()));
            }
        }
    }
}

/// An ease on the heap at its own size: nothing at all for the
/// parameter-free ones (a plan may hold many thousands of moves).
struct BoxedEase(Box<dyn Ease<f64> + Send + Sync>);

impl Ease<f64> for BoxedEase {
    fn eval(&self, t: f64) -> Sample<f64> {
        self.0.eval(t)
    }
}

impl BoxedEase {
    fn new(e: AnyEase<f64>) -> Self {
        BoxedEase(match e {
            AnyEase::Linear => Box::new(servoease::Linear),
            AnyEase::Sine => Box::new(servoease::Sine),
            AnyEase::Cubic => Box::new(servoease::Cubic),
            AnyEase::PiecewiseSine(x) => Box::new(x),
            AnyEase::ConstAccel(x) => Box::new(x),
            AnyEase::Profile(x) => Box::new(x),
            other => Box::new(other),
        })
    }
}

/// A joint move of all `A` axes of the file (`A` = their number, so a
/// two-axis file stores two starts and ends, not [`MAX_AXES`]), with the
/// peaks of its normalized ease.
struct JointPiece<const A: usize> {
    mv: Move<f64, BoxedEase, A>,
    /// Peak |ds/dt| and |d²s/dt²| of the normalized ease.
    ease_peaks: (f64, f64),
}

impl<const A: usize> PieceEval for JointPiece<A> {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        for (o, s) in out.iter_mut().zip(self.mv.eval(t)) {
            *o = s;
        }
    }

    fn peaks(&self, duration: f64, out: &mut [(f64, f64)]) {
        let (vn, an) = self.ease_peaks;
        for ((o, p0), p1) in out.iter_mut().zip(self.mv.start()).zip(self.mv.end()) {
            let d = (p1 - p0).abs();
            *o = (d * vn / duration, d * an / (duration * duration));
        }
    }
}

/// The joint move `mv` (padded to [`MAX_AXES`]) stored for `n` axes.
fn joint_piece(
    n: usize,
    mv: &Move<f64, AnyEase<f64>, MAX_AXES>,
) -> Result<Box<dyn PieceEval>, servoease::Error> {
    fn make<const A: usize>(
        mv: &Move<f64, AnyEase<f64>, MAX_AXES>,
    ) -> Result<Box<dyn PieceEval>, servoease::Error> {
        let (s, e) = (mv.start(), mv.end());
        let take = |v: &[f64; MAX_AXES]| -> [f64; A] { std::array::from_fn(|k| v[k]) };
        let ease = mv.ease().clone();
        let ease_peaks = ease_peaks(&ease);
        let mv = Move::new(take(&s), take(&e), mv.duration(), BoxedEase::new(ease))?;
        Ok(Box::new(JointPiece { mv, ease_peaks }))
    }
    macro_rules! by_axes {
        ($($n:literal)*) => {
            match n { $($n => make::<$n>(mv),)* _ => make::<MAX_AXES>(mv) }
        };
    }
    by_axes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
}

impl Plan {
    /// Total duration, seconds.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Number of axes.
    pub fn axes(&self) -> usize {
        self.start.len()
    }

    /// Where every axis starts.
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// Number of moves and dwells.
    pub fn pieces(&self) -> usize {
        self.pieces.len()
    }

    /// Every axis's position at `t` (clamped to the plan).
    pub fn at(&self, t: f64) -> Vec<f64> {
        let mut out = vec![Sample::default(); self.start.len()];
        self.eval_into(t, &mut out);
        out.iter().map(|s| s.pos).collect()
    }

    /// Every axis at `t` (clamped to the plan), into `out`.
    pub fn eval_into(&self, t: f64, out: &mut [Sample<f64>]) {
        let t = if t.is_nan() {
            0.0
        } else {
            t.clamp(0.0, self.duration)
        };
        let i = self.pieces.partition_point(|p| p.t0 <= t);
        let Some(piece) = i.checked_sub(1).and_then(|i| self.pieces.get(i)) else {
            for (o, &p) in out.iter_mut().zip(&self.start) {
                *o = Sample::at_rest(p);
            }
            return;
        };
        // The exact end of the last piece, not t0 + (t - t0) rounding short.
        let local = if t >= self.duration && i == self.pieces.len() {
            piece.duration
        } else {
            (t - piece.t0).min(piece.duration)
        };
        piece.eval(local, out);
    }
}

impl Piece {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        for (o, &h) in out.iter_mut().zip(&self.hold) {
            *o = Sample::at_rest(h);
        }
        match &self.kind {
            Kind::Dwell => {}
            Kind::Drive(p) => p.eval(t, out),
        }
    }
}

impl Profile<f64> for Plan {
    type Output = Vec<Sample<f64>>;

    fn duration(&self) -> f64 {
        self.duration
    }

    fn eval(&self, t: f64) -> Vec<Sample<f64>> {
        let mut out = vec![Sample::default(); self.start.len()];
        self.eval_into(t, &mut out);
        out
    }
}

// ---- building ---------------------------------------------------------------

fn key(i: usize, k: &str) -> String {
    format!("moves[{i}].{k}")
}

/// Builds the plan of a file's moves over its axes, taking the moves one at
/// a time (the caller may parse each just before it is needed).
pub(crate) fn build(
    loc: &Locator<'_>,
    axes: &[Axis],
    moves: impl Iterator<Item = Result<Spanned<RawMove>, MotionError>>,
) -> Result<Plan, MotionError> {
    let start: Vec<f64> = axes.iter().map(|a| a.home).collect();
    let mut plan = Plan {
        start: start.clone(),
        pieces: Vec::new(),
        duration: 0.0,
    };
    let mut here = start;
    let mut any = false;
    let mut curves = 0usize;
    let mut end = vec![Sample::default(); axes.len()];
    for (i, sm) in moves.enumerate() {
        let sm = sm?;
        any = true;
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
        let (kind, kspan) = match kinds.as_slice() {
            [one] => one.clone(),
            [] => return Err(loc.at(sm.span(), format!("moves[{i}]"), "is not a move: give one of to = {…}, wait = seconds, path = \"…\" or orientation = \"…\"")),
            [_, (second, span), ..] => return Err(loc.at(span.clone(), key(i, second), format!("a move is one of to, wait, path, orientation; this one has both {} and {second}", kinds.first().map_or("", |k| k.0)))),
        };
        if matches!(kind, "path" | "orientation") {
            curves += 1;
            if curves > MAX_CURVE_MOVES {
                return Err(loc.at(kspan, format!("moves[{i}]"), format!("is path or orientation move number {curves}: a motion file may have at most {MAX_CURVE_MOVES} (split it into several files)")));
            }
        }
        let (duration, kind) = match kind {
            "wait" => dwell(loc, i, m)?,
            "to" => joint(loc, i, m, axes, &here)?,
            "path" => path(loc, i, m, axes, &here, kspan.clone())?,
            _ => orientation(loc, i, m, axes, &here, kspan.clone())?,
        };
        if duration <= 0.0 {
            // A joint move to where the axes already are, without duration.
            continue;
        }
        let total = plan.duration + duration;
        if total > MAX_DURATION_S {
            return Err(loc.at(
                m.duration.as_ref().or(m.wait.as_ref()).map_or(kspan, Spanned::span),
                format!("moves[{i}]"),
                format!(
                    "the motion would last {} ({} s) by the end of this move; a motion file may last at most 24 h (86400 s)",
                    human_duration(total),
                    crate::motion::num(total)
                ),
            ));
        }
        if let (Some(d), Kind::Drive(p)) = (&m.duration, &kind) {
            within_limits(loc, i, d, axes, p.as_ref(), duration)?;
        }
        let piece = Piece {
            t0: plan.duration,
            duration,
            hold: here.clone().into_boxed_slice(),
            kind,
        };
        piece.eval(duration, &mut end);
        for (h, s) in here.iter_mut().zip(&end) {
            *h = s.pos;
        }
        plan.duration = total;
        plan.pieces.push(piece);
    }
    if !any {
        return Err(loc.nowhere("moves", "no [[move]] entries: nothing to do"));
    }
    if plan.pieces.is_empty() {
        return Err(loc.nowhere("moves", "every move is empty: the axes never move"));
    }
    plan.pieces.shrink_to_fit();
    Ok(plan)
}

/// A duration in the largest unit that keeps it readable.
pub(crate) fn human_duration(s: f64) -> String {
    let (v, unit) = if s < 120.0 {
        (s, "s")
    } else if s < 7200.0 {
        (s / 60.0, "min")
    } else if s < 2.0 * 86_400.0 {
        (s / 3600.0, "h")
    } else if s < 730.0 * 86_400.0 {
        (s / 86_400.0, "days")
    } else {
        (s / (365.25 * 86_400.0), "years")
    };
    format!("{} {unit}", crate::motion::num_sig(v))
}

/// Refuses a move whose given `duration` needs more than an axis's
/// `max_velocity` or `max_acceleration`, saying the shortest duration that
/// fits. Speeds scale as 1/T and accelerations as 1/T² when a move is
/// stretched in time, so that duration follows from the peaks.
fn within_limits(
    loc: &Locator<'_>,
    i: usize,
    d: &Spanned<f64>,
    axes: &[Axis],
    piece: &dyn PieceEval,
    duration: f64,
) -> Result<(), MotionError> {
    if axes
        .iter()
        .all(|a| a.max_velocity.is_none() && a.max_acceleration.is_none())
    {
        return Ok(());
    }
    let mut peaks = vec![(0.0, 0.0); axes.len()];
    piece.peaks(duration, &mut peaks);
    let check_acc = piece.smooth();
    // The worst ratio over the axes: (needed stretch, axis, what, peak, limit).
    let mut worst: Option<(f64, usize, &str, f64, f64)> = None;
    for (k, (a, &(v, acc))) in axes.iter().zip(&peaks).enumerate() {
        let mut consider = |ratio: f64, what: &'static str, peak: f64, limit: f64| {
            if ratio > 1.0 + 1e-6 && worst.is_none_or(|w| ratio > w.0) {
                worst = Some((ratio, k, what, peak, limit));
            }
        };
        if let Some(vmax) = a.max_velocity {
            consider(v / vmax, "max_velocity", v, vmax);
        }
        if let (Some(amax), true) = (a.max_acceleration, check_acc) {
            consider((acc / amax).sqrt(), "max_acceleration", acc, amax);
        }
    }
    let Some((_, k, what, peak, limit)) = worst else {
        return Ok(());
    };
    // The shortest duration: stretched until every axis fits.
    let stretch = axes
        .iter()
        .zip(&peaks)
        .map(|(a, &(v, acc))| {
            let sv = a.max_velocity.map_or(0.0, |m| v / m);
            let sa = match (a.max_acceleration, check_acc) {
                (Some(m), true) => (acc / m).sqrt(),
                _ => 0.0,
            };
            sv.max(sa)
        })
        .fold(1.0f64, f64::max);
    let name = axes.get(k).map_or("", |a| a.name.as_str());
    let (per, noun) = if what == "max_velocity" {
        ("/s", "a velocity")
    } else {
        ("/s²", "an acceleration")
    };
    Err(loc.at(
        d.span(),
        key(i, "duration"),
        format!(
            "= {} s needs {noun} of {}{per} on axis \"{name}\", above its {what} = {}; the shortest duration within every axis's limits is {} s",
            crate::motion::num(duration),
            crate::motion::num_sig(peak),
            crate::motion::num(limit),
            crate::motion::num_sig(duration * stretch * (1.0 + 1e-9)),
        ),
    ))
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
    let present: [(&str, Option<Range<usize>>); 13] = [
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
                crate::motion::num(x)
            ),
        ))
    }
}

fn dwell(loc: &Locator<'_>, i: usize, m: &RawMove) -> Result<(f64, Kind), MotionError> {
    reject(loc, i, m, "wait", &[])?;
    let w = m
        .wait
        .as_ref()
        .ok_or_else(|| loc.nowhere(key(i, "wait"), "missing"))?;
    Ok((positive(loc, w, key(i, "wait"))?, Kind::Dwell))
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
                crate::motion::num(v),
                a.name,
                crate::motion::num(a.min),
                crate::motion::num(a.max)
            ),
        ));
    }
    Ok(v)
}

/// Peak |velocity| and |acceleration| of a normalized ease: closed forms
/// for the parameter-free ones, else the largest of 4001 samples.
fn ease_peaks(e: &AnyEase<f64>) -> (f64, f64) {
    use std::f64::consts::PI;
    match e {
        // s = t.
        AnyEase::Linear => return (1.0, 0.0),
        // s = (1 − cos πt)/2: s' = π/2 sin πt, s'' = π²/2 cos πt.
        AnyEase::Sine => return (PI / 2.0, PI * PI / 2.0),
        // s = 3t² − 2t³: s' = 6t(1 − t) ≤ 3/2, |s''| = |6 − 12t| ≤ 6.
        AnyEase::Cubic => return (1.5, 6.0),
        _ => {}
    }
    (0..=4000).fold((0.0f64, 0.0f64), |(v, a), k| {
        let s = e.eval(k as f64 / 4000.0);
        (v.max(s.vel.abs()), a.max(s.acc.abs()))
    })
}

fn joint(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
    axes: &[Axis],
    here: &[f64],
) -> Result<(f64, Kind), MotionError> {
    reject(loc, i, m, "joint", &["duration"])?;
    let to =
        m.to.as_ref()
            .ok_or_else(|| loc.nowhere(key(i, "to"), "missing"))?;
    let mut end = here.to_vec();
    if to.get_ref().is_empty() {
        return Err(loc.at(
            to.span(),
            key(i, "to"),
            "names no axis: give to = { axis = position, … }",
        ));
    }
    for (name, value) in to.get_ref() {
        let k = key(i, &format!("to.{name}"));
        let idx = axis_index(loc, axes, name, to.span(), k.clone())?;
        let v = value
            .as_float()
            .or_else(|| value.as_integer().map(|x| x as f64))
            .ok_or_else(|| loc.at(to.span(), k.clone(), format!("= {value} must be a number")))?;
        let a = axes
            .get(idx)
            .ok_or_else(|| loc.nowhere(k.clone(), "no such axis"))?;
        if let Some(slot) = end.get_mut(idx) {
            *slot = in_range(loc, a, v, to.span(), k)?;
        }
    }
    let ease = crate::motion::ease(loc, i, m)?;
    let pad = |v: &[f64]| -> [f64; MAX_AXES] {
        std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0))
    };
    let (s16, e16) = (pad(here), pad(&end));
    if let Some(d) = &m.duration {
        let dur = positive(loc, d, key(i, "duration"))?;
        let mv = Move::new(s16, e16, dur, ease.unwrap_or(AnyEase::Sine))
            .and_then(|mv| joint_piece(axes.len(), &mv))
            .map_err(|e| loc.at(d.span(), key(i, "duration"), e.to_string()))?;
        return Ok((dur, Kind::Drive(mv)));
    }
    // No duration: the shortest time under the limits of the moving axes.
    for ((a, &p0), &p1) in axes.iter().zip(here).zip(&end) {
        if p0 != p1 {
            let missing = if a.max_velocity.is_none() {
                Some("max_velocity")
            } else if a.max_acceleration.is_none() {
                Some("max_acceleration")
            } else {
                None
            };
            if let Some(what) = missing {
                return Err(loc.at(to.span(), key(i, "duration"), format!("missing, and axis \"{}\" has no {what}: give the move a duration or the axis its limits", a.name)));
            }
        }
    }
    // Axes that do not move get placeholder limits: zero distance takes
    // zero time whatever they are.
    let unit = Limits::new(1.0, 1.0).map_err(|e| loc.nowhere(key(i, "to"), e.to_string()))?;
    let limits: [Limits<f64>; MAX_AXES] = std::array::from_fn(|k| {
        axes.get(k)
            .and_then(|a| {
                Limits::new(
                    a.max_velocity.unwrap_or(1.0),
                    a.max_acceleration.unwrap_or(1.0),
                )
                .ok()
            })
            .unwrap_or(unit)
    });
    match ease {
        None => {
            let mv = SyncMove::synchronized(s16, e16, limits, AccelShape::Constant)
                .map_err(|e| loc.at(to.span(), key(i, "to"), e.to_string()))?;
            match mv {
                None => Ok((0.0, Kind::Dwell)),
                Some(mv) => Ok((
                    mv.duration(),
                    Kind::Drive(
                        joint_piece(axes.len(), &mv)
                            .map_err(|e| loc.at(to.span(), key(i, "to"), e.to_string()))?,
                    ),
                )),
            }
        }
        Some(e) => {
            let (vn, an) = ease_peaks(&e);
            let mut dur = 0.0f64;
            for ((a, &p0), &p1) in axes.iter().zip(here).zip(&end) {
                let d = (p1 - p0).abs();
                if d > 0.0 {
                    let (v, acc) = (
                        a.max_velocity.unwrap_or(f64::INFINITY),
                        a.max_acceleration.unwrap_or(f64::INFINITY),
                    );
                    dur = dur.max(d * vn / v).max((d * an / acc).sqrt());
                }
            }
            if dur <= 0.0 {
                return Ok((0.0, Kind::Dwell));
            }
            let mv = Move::new(s16, e16, dur, e)
                .and_then(|mv| joint_piece(axes.len(), &mv))
                .map_err(|err| loc.at(to.span(), key(i, "to"), err.to_string()))?;
            Ok((dur, Kind::Drive(mv)))
        }
    }
}

// ---- paths ------------------------------------------------------------------

/// Any of the path curves in `D` dimensions.
enum AnyCurve<const D: usize> {
    Spline(Spline<f64, D, MAX_KEYS>),
    Lagrange(Lagrange<f64, D, MAX_KEYS>),
}

impl<const D: usize> servoease::Curve<f64, D> for AnyCurve<D> {
    fn eval(&self, u: f64) -> CurvePoint<f64, D> {
        match self {
            AnyCurve::Spline(c) => c.eval(u),
            AnyCurve::Lagrange(c) => c.eval(u),
        }
    }
    fn point(&self, u: f64) -> [f64; D] {
        match self {
            AnyCurve::Spline(c) => c.point(u),
            AnyCurve::Lagrange(c) => c.point(u),
        }
    }
    fn deriv(&self, u: f64) -> [f64; D] {
        match self {
            AnyCurve::Spline(c) => c.deriv(u),
            AnyCurve::Lagrange(c) => c.deriv(u),
        }
    }
    fn pieces(&self) -> usize {
        match self {
            AnyCurve::Spline(c) => c.pieces(),
            AnyCurve::Lagrange(c) => c.pieces(),
        }
    }
    fn cubic_piece(&self, i: usize) -> Option<servoease::CubicSegment<f64, D>> {
        match self {
            AnyCurve::Spline(c) => c.cubic_piece(i),
            AnyCurve::Lagrange(c) => c.cubic_piece(i),
        }
    }
}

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
        servoease::Error::OutOfRange if kind == "bezier" => {
            "needs 3k + 1 points (4, 7, 10, …): each segment shares its end point with the next"
                .into()
        }
        servoease::Error::OutOfRange => "needs as many tangents as points".into(),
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

fn path(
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
    let ease = crate::motion::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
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

// ---- orientation --------------------------------------------------------------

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

fn orientation(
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
    let ease = crate::motion::ease(loc, i, m)?.unwrap_or(AnyEase::Linear);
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
                    return Err(loc.at(q.span(), format!("moves[{i}].keys[{j}]"), format!("has length {}: a rotation quaternion [w, x, y, z] has length 1 (within {QUAT_NORM_TOLERANCE} it is normalized)", crate::motion::num_sig(norm))));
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
