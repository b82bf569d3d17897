//! The planned motion of all axes: a timeline of joint moves, dwells, path
//! moves and orientation moves, evaluated at any time. Built move by move
//! from the validated file (`build`); each kind of move in its own file.

mod ease;
mod joint;
mod orientation;
mod path;

use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::moves::{Located, MoveKind, MoveSpec, key};
use servoease::{Profile, Sample};

pub(crate) use ease::ease_peaks;

/// Most axes a plan drives (joint moves pad to this many).
pub const MAX_AXES: usize = 16;
/// Entries of each path's arc-length table.
pub const TABLE: usize = 257;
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

pub(crate) struct Piece {
    t0: f64,
    duration: f64,
    /// Positions of all axes when the piece starts; axes it does not drive
    /// hold these.
    hold: Box<[f64]>,
    kind: Kind,
}

pub(crate) enum Kind {
    Dwell,
    /// A joint, path or orientation move.
    Drive(Box<dyn PieceEval>),
}

/// A piece that drives some axes.
pub(crate) trait PieceEval: Send + Sync {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]);

    /// The piece as a closed-form ease of each axis from its start to its
    /// end (`None` in an axis's place: it holds), for a microcontroller to
    /// execute (`protocol = "link"`); `None` for what has no such form
    /// (paths, orientations, keyed eases).
    fn closed_forms(&self) -> Option<Vec<Option<LinkEase>>> {
        None
    }

    /// Where, as fractions of the piece, it is a cubic in time between
    /// (keyed eases: between keys; velocity curves: a quadratic), so that
    /// Hermite pieces cut there are the piece itself; `None` for a curve
    /// (a path, an orientation), cut on a grid.
    fn cubic_breaks(&self) -> Option<Vec<f64>> {
        None
    }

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

/// A closed-form ease with its parameters, as the link carries them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkEase {
    /// Linear.
    Linear,
    /// Sine.
    Sine,
    /// Cubic.
    Cubic,
    /// Piecewise sine (k1, k2).
    PiecewiseSine(f64, f64),
    /// Constant acceleration (t1, t2), also the time-optimal trapezoid.
    ConstAccel(f64, f64),
    /// Half-sine acceleration (t1, t2), the sinusoidal time-optimal shape.
    SineAccel(f64, f64),
    /// A jerk-limited S-curve (ramp, hold).
    SCurve(f64, f64),
    /// A cubic Hermite piece: velocity at the start and at the end times
    /// the piece's duration (position units).
    Hermite(f64, f64),
}

/// One piece of the plan as the link sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkPiece {
    /// Start, seconds into the plan.
    pub t0: f64,
    /// Duration, seconds.
    pub duration: f64,
    /// Every axis at its start and end.
    pub from: Vec<f64>,
    /// Every axis at its end.
    pub to: Vec<f64>,
    /// How each axis moves between (`None`: it holds).
    pub eases: Vec<Option<LinkEase>>,
    /// It starts where the piece before of the same move ends (a cut).
    pub cut: bool,
}

impl LinkPiece {
    /// Each axis's acceleration at the piece's start and end, where it is
    /// a Hermite piece (units/s²).
    pub fn hermite_accelerations(&self) -> Vec<Option<(f64, f64)>> {
        let t2 = self.duration * self.duration;
        self.eases
            .iter()
            .zip(self.from.iter().zip(&self.to))
            .map(|(e, (&p0, &p1))| match e {
                Some(LinkEase::Hermite(m0, m1)) => {
                    let [_, _, c, d] = hermite(p0, p1, *m0, *m1);
                    Some((2.0 * c / t2, (2.0 * c + 6.0 * d) / t2))
                }
                _ => None,
            })
            .collect()
    }
}

/// The coefficients of the cubic `a + b·u + c·u² + d·u³` from `p0` at
/// `m0` to `p1` at `m1` (velocities times the duration), `u` in [0, 1].
pub fn hermite(p0: f64, p1: f64, m0: f64, m1: f64) -> [f64; 4] {
    let d = p1 - p0;
    [p0, m0, 3.0 * d - 2.0 * m0 - m1, m0 + m1 - 2.0 * d]
}

/// The steepest step of acceleration where one Hermite piece meets the
/// next of its move (a cut), and its axis: the MCU's motion there is C1,
/// its acceleration steps by this much (the curve's own steps, at a
/// Catmull-Rom path's points, included).
pub fn hermite_steps(pieces: &[LinkPiece]) -> Option<(usize, f64)> {
    let mut worst: Option<(usize, f64)> = None;
    for w in pieces.windows(2) {
        let [a, b] = w else { continue };
        if !b.cut {
            continue;
        }
        for (k, (x, y)) in a
            .hermite_accelerations()
            .into_iter()
            .zip(b.hermite_accelerations())
            .enumerate()
        {
            if let (Some((_, end)), Some((start, _))) = (x, y) {
                let step = (end - start).abs();
                if worst.is_none_or(|(_, s)| step > s) {
                    worst = Some((k, step));
                }
            }
        }
    }
    worst
}

impl Plan {
    /// How many of its moves are curves (paths, orientations) that go to
    /// the link as Hermite pieces on a grid ([`Plan::link_pieces`]).
    pub fn curves_on_the_link(&self) -> usize {
        self.pieces
            .iter()
            .filter(|p| {
                matches!(&p.kind, Kind::Drive(d)
                    if d.closed_forms().is_none() && d.cubic_breaks().is_none())
            })
            .count()
    }

    /// The plan as pieces a microcontroller can execute: dwells and joint
    /// moves along closed-form eases as they are (each axis its own);
    /// keyed eases and velocity curves as cubic Hermite pieces between
    /// their keys (exactly the plan there); paths and orientations as
    /// Hermite pieces of at most `max_piece` seconds. A piece's ends are
    /// the plan's positions and velocities, so one piece starts as the one
    /// before ends (C1), and the cuts between a move's ends fall where a
    /// tick of `tick_hz` does: each piece's ends are the plan's at the
    /// ticks the MCU runs it between.
    pub fn link_pieces(&self, max_piece: f64, tick_hz: f64) -> Vec<LinkPiece> {
        let mut out = Vec::new();
        let n = self.start.len();
        let mut buf = vec![Sample::default(); n];
        let mut at = |piece: &Piece, t: f64| -> Vec<Sample<f64>> {
            piece.eval(t, &mut buf);
            buf.clone()
        };
        let pos = |s: &[Sample<f64>]| s.iter().map(|x| x.pos).collect::<Vec<f64>>();
        for p in &self.pieces {
            match &p.kind {
                Kind::Dwell => out.push(LinkPiece {
                    t0: p.t0,
                    duration: p.duration,
                    from: p.hold.to_vec(),
                    to: p.hold.to_vec(),
                    eases: vec![None; n],
                    cut: false,
                }),
                Kind::Drive(d) => match d.closed_forms() {
                    Some(eases) => out.push(LinkPiece {
                        t0: p.t0,
                        duration: p.duration,
                        from: pos(&at(p, 0.0)),
                        to: pos(&at(p, p.duration)),
                        eases,
                        cut: false,
                    }),
                    None => {
                        let on_tick = |t: f64| ((p.t0 + t) * tick_hz).round() / tick_hz - p.t0;
                        // Seconds into the move of each cut: its ends as
                        // they are, the cuts between on a tick.
                        let mut cuts: Vec<f64> = match d.cubic_breaks() {
                            Some(b) => b.iter().map(|&u| on_tick(u * p.duration)).collect(),
                            None => {
                                let k = (p.duration / max_piece).ceil().max(1.0) as usize;
                                (1..k)
                                    .map(|j| on_tick(p.duration * j as f64 / k as f64))
                                    .collect()
                            }
                        };
                        let half = 0.5 / tick_hz;
                        cuts.retain(|&t| t > half && t < p.duration - half);
                        cuts.dedup_by(|a, b| (*a - *b).abs() < half);
                        cuts.insert(0, 0.0);
                        cuts.push(p.duration);
                        for w in cuts.windows(2) {
                            let [a, b] = w else { continue };
                            let (sa, sb) = (at(p, *a), at(p, *b));
                            let len = b - a;
                            let eases = sa
                                .iter()
                                .zip(&sb)
                                .map(|(x, y)| {
                                    let still = x.pos == y.pos && x.vel == 0.0 && y.vel == 0.0;
                                    (!still).then_some(LinkEase::Hermite(x.vel * len, y.vel * len))
                                })
                                .collect();
                            out.push(LinkPiece {
                                t0: p.t0 + a,
                                duration: len,
                                from: pos(&sa),
                                to: pos(&sb),
                                eases,
                                cut: *a > 0.0,
                            });
                        }
                    }
                },
            }
        }
        out
    }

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

/// Builds the plan of a file's validated moves over its axes, one at a
/// time (the caller may parse and validate each just before it is needed).
///
/// `rate_hz` is the file's setpoint rate: a move may not change an axis's
/// velocity at its start or end (from the last move's end, or from rest)
/// by more than its `max_acceleration` allows in one tick.
pub(crate) fn build(
    loc: &Locator<'_>,
    axes: &[Axis],
    specs: impl Iterator<Item = Result<MoveSpec, MotionError>>,
    need_moves: bool,
    rate_hz: f64,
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
    // Each axis's velocity where the last move ended (at rest before the
    // first), and where that move was, for the step into rest after it.
    let mut vel = vec![0.0; axes.len()];
    let mut last: Option<(usize, std::ops::Range<usize>)> = None;
    let mut first = vec![Sample::default(); axes.len()];
    for spec in specs {
        let spec = spec?;
        any = true;
        let i = spec.i;
        if matches!(
            spec.what,
            MoveKind::Path { .. } | MoveKind::Orientation { .. }
        ) {
            curves += 1;
            if curves > MAX_CURVE_MOVES {
                return Err(loc.at(spec.span.clone(), format!("moves[{i}]"), format!("is path or orientation move number {curves}: a motion file may have at most {MAX_CURVE_MOVES} (split it into several files)")));
            }
        }
        let (duration, kind) = match &spec.what {
            MoveKind::Dwell => (spec.duration.as_ref().map_or(0.0, |d| d.value), Kind::Dwell),
            MoveKind::Joint { .. } => joint::joint(loc, &spec, axes, &here)?,
            MoveKind::Path { .. } => path::path(loc, &spec, &here)?,
            MoveKind::Orientation { .. } => orientation::orientation(loc, &spec, axes, &here)?,
        };
        if duration <= 0.0 {
            // A joint move to where the axes already are, without duration.
            continue;
        }
        let total = plan.duration + duration;
        if total > MAX_DURATION_S {
            return Err(loc.at(
                spec.duration.as_ref().map_or(spec.span.clone(), |d| d.span.clone()),
                format!("moves[{i}]"),
                format!(
                    "the motion would last {} ({} s) by the end of this move; a motion file may last at most 24 h (86400 s)",
                    human_duration(total),
                    crate::error::plain_number(total)
                ),
            ));
        }
        if let (Some(d), Kind::Drive(p)) = (&spec.duration, &kind) {
            within_limits(loc, i, d, axes, p.as_ref(), duration)?;
        }
        match &kind {
            Kind::Drive(p) => {
                p.eval(0.0, &mut first);
                let into: Vec<f64> = first.iter().map(|s| s.vel).collect();
                velocity_steps(loc, (i, &spec.span), axes, rate_hz, &vel, &into, "starts")?;
            }
            Kind::Dwell => {
                if let Some((j, span)) = &last {
                    let rest = vec![0.0; axes.len()];
                    velocity_steps(loc, (*j, span), axes, rate_hz, &vel, &rest, "ends")?;
                }
            }
        }
        let piece = Piece {
            t0: plan.duration,
            duration,
            hold: here.clone().into_boxed_slice(),
            kind,
        };
        piece.eval(duration, &mut end);
        for ((h, v), s) in here.iter_mut().zip(&mut vel).zip(&end) {
            *h = s.pos;
            *v = s.vel;
        }
        last = Some((i, spec.span.clone()));
        plan.duration = total;
        plan.pieces.push(piece);
    }
    if !any && !need_moves {
        return Ok(plan);
    }
    if !any {
        return Err(loc.nowhere("moves", "no [[move]] entries: nothing to do"));
    }
    if plan.pieces.is_empty() {
        return Err(loc.nowhere("moves", "every move is empty: the axes never move"));
    }
    // The motion ends at rest.
    if let Some((j, span)) = &last {
        let rest = vec![0.0; axes.len()];
        velocity_steps(loc, (*j, span), axes, rate_hz, &vel, &rest, "ends")?;
    }
    plan.pieces.shrink_to_fit();
    Ok(plan)
}

/// Refuses a step of an axis's velocity from `from` to `to` between two
/// ticks at `rate_hz` larger than its `max_acceleration` allows in one
/// (`amax / rate`), at the start of move `i` (`what` = "starts") or at its
/// end: a servo asked for it jumps. The message names the move, the axis
/// and the step, and the shapes that do not step.
fn velocity_steps(
    loc: &Locator<'_>,
    (i, span): (usize, &std::ops::Range<usize>),
    axes: &[Axis],
    rate_hz: f64,
    from: &[f64],
    to: &[f64],
    what: &str,
) -> Result<(), MotionError> {
    for ((a, &v0), &v1) in axes.iter().zip(from).zip(to) {
        let Some(amax) = a.max_acceleration else {
            continue;
        };
        let allowed = amax / rate_hz;
        let step = (v1 - v0).abs();
        if step > allowed * (1.0 + 1e-6) + 1e-9 {
            let num = crate::error::rounded_number;
            let edge = if what == "starts" {
                "its start"
            } else {
                "its end"
            };
            return Err(loc.at(
                span.clone(),
                format!("moves[{i}]"),
                format!(
                    "{what} with a velocity step on axis \"{}\": from {}/s to {}/s in one tick at {} Hz, which needs {}/s² (its max_acceleration = {} allows a step of {}/s); give the move an ease that is at rest at {edge} (\"sine\", \"cubic\", \"piecewise-sine\", \"const-accel\") or leave out its duration for a time-optimal move within the limits",
                    a.name,
                    // (+ 0.0: no "-0".)
                    num(v0 + 0.0),
                    num(v1 + 0.0),
                    crate::error::plain_number(rate_hz),
                    num(step * rate_hz),
                    crate::error::plain_number(amax),
                    num(allowed),
                ),
            ));
        }
    }
    Ok(())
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
    format!("{} {unit}", crate::error::rounded_number(v))
}

/// Refuses a move whose given `duration` needs more than an axis's
/// `max_velocity` or `max_acceleration`, saying the shortest duration that
/// fits. Speeds scale as 1/T and accelerations as 1/T² when a move is
/// stretched in time, so that duration follows from the peaks.
fn within_limits(
    loc: &Locator<'_>,
    i: usize,
    d: &Located<f64>,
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
    // The worst ratio is the stretch that makes every axis fit.
    let Some((stretch, k, what, peak, limit)) = worst else {
        return Ok(());
    };
    let name = axes.get(k).map_or("", |a| a.name.as_str());
    let (per, noun) = if what == "max_velocity" {
        ("/s", "a velocity")
    } else {
        ("/s²", "an acceleration")
    };
    Err(loc.at(
        d.span.clone(),
        key(i, "duration"),
        format!(
            "= {} s needs {noun} of {}{per} on axis \"{name}\", above its {what} = {}; the shortest duration within every axis's limits is {} s",
            crate::error::plain_number(duration),
            crate::error::rounded_number(peak),
            crate::error::plain_number(limit),
            crate::error::rounded_number(duration * stretch * (1.0 + 1e-9)),
        ),
    ))
}

#[cfg(test)]
mod tests {
    use crate::motion::{Motion, parse};
    use servoease::Profile;
    use std::f64::consts::PI;
    use std::path::Path;

    const HEAD: &str = "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"a\"\nchannel = 0\nmin = -180.0\nmax = 180.0\nhome = 0.0\nmax_velocity = 100.0\nmax_acceleration = 400.0\n[[axis]]\nname = \"b\"\nchannel = 1\nmin = -180.0\nmax = 180.0\nhome = 10.0\n";

    fn plan(moves: &str) -> Motion {
        parse(Path::new("t.toml"), &format!("{HEAD}{moves}")).unwrap()
    }

    /// As [`plan`], axis `a` without its limits: for moves that leave or
    /// reach rest with a velocity step (linear, keyed), which its
    /// `max_acceleration` refuses.
    fn plan_unlimited(moves: &str) -> Motion {
        let head = HEAD.replace("max_velocity = 100.0\nmax_acceleration = 400.0\n", "");
        parse(Path::new("t.toml"), &format!("{head}{moves}")).unwrap()
    }

    #[test]
    fn a_sine_joint_move_is_the_closed_form_and_the_other_axis_holds() {
        // s = (1 − cos πu)/2 over 90° in 2 s (peak 70.7°/s, 111°/s²).
        let m = plan("[[move]]\nto = { a = 90.0 }\nduration = 2.0\nease = \"sine\"\n");
        assert_eq!(m.plan.duration(), 2.0);
        for k in 0..=20 {
            let t = 0.1 * f64::from(k);
            let s = m.plan.eval(t);
            let u = t / 2.0;
            assert!(
                (s[0].pos - 45.0 * (1.0 - (PI * u).cos())).abs() < 1e-9,
                "t {t}"
            );
            assert!((s[0].vel - 45.0 * PI / 2.0 * (PI * u).sin()).abs() < 1e-9);
            assert!((s[0].acc - 45.0 * PI * PI / 4.0 * (PI * u).cos()).abs() < 1e-9);
            assert_eq!((s[1].pos, s[1].vel, s[1].acc), (10.0, 0.0, 0.0));
        }
        // Clamped outside, and exactly the target at the end.
        assert_eq!(m.plan.at(-1.0), vec![0.0, 10.0]);
        assert_eq!(m.plan.at(5.0), vec![90.0, 10.0]);
    }

    /// The cubic of a Hermite link piece's axis `k` at `u` (its own
    /// formula, not [`super::hermite`]'s).
    fn cubic(p: &super::LinkPiece, k: usize, u: f64) -> Option<f64> {
        let Some(super::LinkEase::Hermite(m0, m1)) = p.eases[k] else {
            return None;
        };
        let (h00, h10) = (
            2.0 * u.powi(3) - 3.0 * u * u + 1.0,
            u.powi(3) - 2.0 * u * u + u,
        );
        let (h01, h11) = (-2.0 * u.powi(3) + 3.0 * u * u, u.powi(3) - u * u);
        Some(h00 * p.from[k] + h10 * m0 + h01 * p.to[k] + h11 * m1)
    }

    #[test]
    fn paths_go_as_hermite_pieces_cut_on_ticks_each_starting_as_the_last_ends() {
        // A Catmull-Rom path of two axes over 4.51 s: pieces of at most
        // 50 ms, every cut between its ends on a tick, each piece's ends
        // the plan's positions and (times its duration) velocities there,
        // so that one piece leaves at the velocity the one before arrives
        // with; between its ends the cubic stays within 0.05° of the plan.
        let m = plan(
            "[[move]]\npath = \"catmull-rom\"\naxes = [\"a\", \"b\"]\npoints = [[0.0, 10.0], [30.0, 40.0], [60.0, 0.0], [20.0, -20.0]]\nduration = 4.51\nease = \"sine\"\n",
        );
        assert_eq!(m.plan.curves_on_the_link(), 1);
        for hz in [1000.0, 500.0, 981.3] {
            let pieces = m.plan.link_pieces(0.05, hz);
            assert!(pieces.len() >= 91, "{}", pieces.len());
            let mut worst = 0.0f64;
            for (i, p) in pieces.iter().enumerate() {
                assert!(p.duration <= 0.05 + 1.0 / hz, "{hz} Hz, piece {i}");
                let on_tick = |t: f64| ((t * hz).round() - t * hz).abs() < 1e-6;
                assert!(i == 0 || on_tick(p.t0), "{hz} Hz, piece {i} at {}", p.t0);
                let (s0, s1) = (m.plan.eval(p.t0), m.plan.eval(p.t0 + p.duration));
                for k in 0..2 {
                    assert_eq!(p.from[k], s0[k].pos);
                    assert_eq!(p.to[k], s1[k].pos);
                    let Some(super::LinkEase::Hermite(m0, m1)) = p.eases[k] else {
                        panic!("{hz} Hz, piece {i}, axis {k}: {:?}", p.eases[k]);
                    };
                    assert!((m0 - s0[k].vel * p.duration).abs() < 1e-9);
                    assert!((m1 - s1[k].vel * p.duration).abs() < 1e-9);
                    for j in 1..10 {
                        let u = f64::from(j) / 10.0;
                        let want = m.plan.eval(p.t0 + u * p.duration)[k].pos;
                        worst = worst.max((cubic(p, k, u).unwrap_or(f64::NAN) - want).abs());
                    }
                }
                if let Some(q) = pieces.get(i + 1) {
                    for k in 0..2 {
                        let (
                            Some(super::LinkEase::Hermite(_, end)),
                            Some(super::LinkEase::Hermite(start, _)),
                        ) = (p.eases[k], q.eases[k])
                        else {
                            panic!("not Hermite");
                        };
                        let (v1, v0) = (end / p.duration, start / q.duration);
                        assert!(
                            (v1 - v0).abs() <= 1e-9 * v1.abs().max(1.0),
                            "{hz} Hz, {i}: {v1} {v0}"
                        );
                    }
                }
            }
            assert!(worst < 0.05, "{hz} Hz: {worst}°");
        }
    }

    #[test]
    fn keyed_eases_go_as_hermite_pieces_between_their_keys_exactly() {
        // Keys at 0.3 and 0.55 of a 4 s move fall on ticks of 1 kHz: three
        // pieces, each the monotone cubic itself (to 1e-9 anywhere), and
        // not counted as a curve. A velocity curve likewise (a quadratic).
        for (ease, breaks) in [
            (
                "ease = \"keyed\"\nkeys = [[0.0, 0.0], [0.3, 0.7], [0.55, 0.6], [1.0, 1.0]]",
                4,
            ),
            (
                "ease = \"velocity\"\nkeys = [[0.0, 0.0], [0.3, 1.0], [0.55, 1.0], [1.0, 0.0]]",
                4,
            ),
        ] {
            let m = plan_unlimited(&format!(
                "[[move]]\nto = {{ a = 90.0 }}\nduration = 4.0\n{ease}\n"
            ));
            assert_eq!(m.plan.curves_on_the_link(), 0, "{ease}");
            let pieces = m.plan.link_pieces(0.05, 1000.0);
            assert_eq!(pieces.len(), breaks - 1, "{ease}");
            for p in &pieces {
                assert_eq!(p.eases[1], None, "b holds");
                for j in 0..=20 {
                    let u = f64::from(j) / 20.0;
                    let want = m.plan.eval(p.t0 + u * p.duration)[0].pos;
                    let got = cubic(p, 0, u).unwrap_or(f64::NAN);
                    assert!(
                        (got - want).abs() < 1e-9,
                        "{ease} at {}: {got} {want}",
                        p.t0 + u * p.duration
                    );
                }
            }
        }
    }

    #[test]
    fn time_synchronized_moves_give_each_axis_its_own_shape() {
        // Two axes, one with a jerk limit: an S-curve beside a trapezoid,
        // in the common time, as TimeSync plans them; b's next move holds a.
        let text = "rate_hz = 100\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"a\"\nchannel = 0\nmin = -90.0\nmax = 90.0\nmax_velocity = 100.0\nmax_acceleration = 400.0\nmax_jerk = 3000.0\n[[axis]]\nname = \"b\"\nchannel = 1\nmin = -90.0\nmax = 90.0\nmax_velocity = 50.0\nmax_acceleration = 100.0\n[[move]]\nto = { a = 80.0, b = 10.0 }\n[[move]]\nto = { b = -20.0 }\n";
        let m = parse(Path::new("t.toml"), text).unwrap();
        let pieces = m.plan.link_pieces(0.05, 1000.0);
        assert_eq!(pieces.len(), 2);
        let lim = |v, a| servoease::Limits::new(v, a).unwrap();
        let ts = servoease::TimeSync::with_jerk(
            [0.0, 0.0],
            [80.0, 10.0],
            [lim(100.0, 400.0), lim(50.0, 100.0)],
            servoease::AccelShape::Constant,
            [Some(3000.0), None],
        )
        .unwrap();
        let want: Vec<_> = ts
            .eases()
            .iter()
            .map(|e| match *e {
                servoease::SyncEase::SCurve(c) => super::LinkEase::SCurve(c.ramp(), c.hold()),
                servoease::SyncEase::ConstAccel(c) => super::LinkEase::ConstAccel(c.t1(), c.t2()),
                servoease::SyncEase::SineAccel(c) => super::LinkEase::SineAccel(c.t1(), c.t2()),
            })
            .map(Some)
            .collect();
        assert!(matches!(want[0], Some(super::LinkEase::SCurve(..))));
        assert!(matches!(want[1], Some(super::LinkEase::ConstAccel(..))));
        assert_eq!(pieces[0].eases, want);
        assert_eq!(pieces[0].duration, ts.duration());
        assert!(matches!(pieces[1].eases[..], [None, Some(_)]));
    }

    #[test]
    fn moves_and_dwells_follow_each_other() {
        let m = plan_unlimited(
            "[[move]]\nto = { a = 30.0, b = 20.0 }\nduration = 1.0\nease = \"linear\"\n[[move]]\nwait = 0.5\n[[move]]\nto = { a = 0.0 }\nduration = 1.5\nease = \"cubic\"\n",
        );
        assert_eq!(m.plan.duration(), 3.0);
        assert_eq!(m.plan.pieces(), 3);
        assert_eq!(m.plan.at(0.5), vec![15.0, 15.0]);
        assert_eq!(m.plan.at(1.2), vec![30.0, 20.0]);
        // Cubic 3u² − 2u³ at u = 0.5: half way.
        assert!((m.plan.at(2.25)[0] - 15.0).abs() < 1e-12);
        assert_eq!(m.plan.at(3.0), vec![0.0, 20.0]);
    }

    #[test]
    fn a_move_without_duration_is_time_optimal_under_the_limits() {
        // Trapezoid: 160° at 100°/s and 400°/s²: 160/100 + 100/400 = 1.85 s.
        let m = plan("[[move]]\nto = { a = 160.0 }\n");
        assert!(
            (m.plan.duration() - 1.85).abs() < 1e-12,
            "{}",
            m.plan.duration()
        );
        let peak = (0..=1850)
            .map(|k| m.plan.eval(f64::from(k) * 1e-3)[0].vel.abs())
            .fold(0.0, f64::max);
        assert!(peak <= 100.0 * (1.0 + 1e-9) && peak > 99.9);
    }

    #[test]
    fn a_duration_too_short_for_the_limits_names_the_shortest_that_fits() {
        // Sine over 90°: v = π/2·90/T ≤ 100 and a = π²/2·90/T² ≤ 400, so
        // T ≥ max(1.414, 1.054) = 1.4137 s.
        let err = parse(
            Path::new("t.toml"),
            &format!("{HEAD}[[move]]\nto = {{ a = 90.0 }}\nduration = 1.0\n"),
        )
        .err()
        .unwrap();
        assert_eq!(err.key, "moves[0].duration");
        assert!(
            err.message
                .contains("needs a velocity of 141.4/s on axis \"a\""),
            "{}",
            err.message
        );
        assert!(err.message.contains("is 1.414 s"), "{}", err.message);
        // At that duration it is accepted.
        assert!(
            parse(
                Path::new("t.toml"),
                &format!("{HEAD}[[move]]\nto = {{ a = 90.0 }}\nduration = 1.4138\n"),
            )
            .is_ok()
        );
    }

    /// Three axes with limits (v, a) = (100, 400), (50, 400), (200, 800),
    /// the third with max_jerk when `jerk` is set.
    fn three(jerk: &str, moves: &str) -> Result<Motion, crate::error::MotionError> {
        let axis = |name: &str, ch: u8, v: f64, a: f64, extra: &str| {
            format!(
                "[[axis]]\nname = \"{name}\"\nchannel = {ch}\nmin = -180.0\nmax = 180.0\nhome = 0.0\nmax_velocity = {v}\nmax_acceleration = {a}\n{extra}"
            )
        };
        let text = format!(
            "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n{}{}{}{moves}",
            axis("x", 0, 100.0, 400.0, ""),
            axis("y", 1, 50.0, 400.0, ""),
            axis("z", 2, 200.0, 800.0, jerk),
        );
        parse(Path::new("t.toml"), &text)
    }

    /// The peak |v| and |a| of every axis over 4001 samples.
    fn peaks(m: &Motion) -> Vec<(f64, f64)> {
        let n = m.plan.eval(0.0).len();
        let mut out = vec![(0.0f64, 0.0f64); n];
        for k in 0..=4000 {
            let at = m.plan.eval(m.plan.duration() * f64::from(k) / 4000.0);
            for (o, s) in out.iter_mut().zip(&at) {
                *o = (o.0.max(s.vel.abs()), o.1.max(s.acc.abs()));
            }
        }
        out
    }

    /// A rest-to-rest trapezoid's (or triangle's) shortest time.
    fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
        if d >= v * v / a {
            d / v + v / a
        } else {
            2.0 * (d / a).sqrt()
        }
    }

    #[test]
    fn sync_time_is_the_default_and_the_slowest_axis_s_own_time() {
        let lim = [(100.0f64, 400.0f64), (50.0, 400.0), (200.0, 800.0)];
        let to = [120.0f64, 80.0, -150.0];
        let own = |k: usize| trapezoid(to[k].abs(), lim[k].0, lim[k].1);
        let want = (0..3).map(own).fold(0.0, f64::max);
        let line = "[[move]]\nto = { x = 120.0, y = 80.0, z = -150.0 }\n";
        for extra in ["", "sync = \"time\"\n", "ease = \"const-accel\"\n"] {
            let m = three("", &format!("{line}{extra}")).unwrap();
            assert!(
                (m.plan.duration() - want).abs() < 1e-9,
                "{extra}: {} vs {want}",
                m.plan.duration()
            );
            assert_eq!(m.plan.at(m.plan.duration()), to.to_vec());
            for (k, &(v, a)) in peaks(&m).iter().enumerate() {
                assert!(
                    v <= lim[k].0 * (1.0 + 1e-9) && a <= lim[k].1 * (1.0 + 1e-9),
                    "{extra} axis {k}: {v} {a}"
                );
            }
        }
        // Phase: a straight line, in the unit move's time under the
        // tightest of v/D and a/D.
        let m = three("", &format!("{line}sync = \"phase\"\n")).unwrap();
        let vs = (0..3)
            .map(|k| lim[k].0 / to[k].abs())
            .fold(f64::INFINITY, f64::min);
        let as_ = (0..3)
            .map(|k| lim[k].1 / to[k].abs())
            .fold(f64::INFINITY, f64::min);
        let line_t = trapezoid(1.0, vs, as_);
        assert!(
            (m.plan.duration() - line_t).abs() < 1e-9,
            "{} vs {line_t}",
            m.plan.duration()
        );
        assert!(line_t > want);
        for k in 0..=100 {
            let at = m.plan.at(line_t * f64::from(k) / 100.0);
            let f = at[0] / to[0];
            assert!((at[1] / to[1] - f).abs() < 1e-9 && (at[2] / to[2] - f).abs() < 1e-9);
        }
        // t1/t2 given keep the old meaning: that shape, stretched to fit.
        let m = three(
            "",
            &format!("{line}ease = \"const-accel\"\nt1 = 0.25\nt2 = 0.75\n"),
        )
        .unwrap();
        assert!(m.plan.duration() > want * 1.01);
    }

    #[test]
    fn max_jerk_makes_the_move_an_s_curve_within_every_limit() {
        // z alone: 150° at 200°/s, 800°/s², 4000°/s³ reaches all three
        // limits: d/v + v/a + a/j.
        let m = three("max_jerk = 4000.0\n", "[[move]]\nto = { z = 150.0 }\n").unwrap();
        let want = 150.0 / 200.0 + 200.0 / 800.0 + 800.0 / 4000.0;
        assert!(
            (m.plan.duration() - want).abs() < 1e-9,
            "{}",
            m.plan.duration()
        );
        let dt = m.plan.duration() / 4000.0;
        let mut prev = m.plan.eval(0.0)[2];
        for k in 1..=4000 {
            let s = m.plan.eval(dt * f64::from(k))[2];
            assert!(s.vel.abs() <= 200.0 * (1.0 + 1e-9) && s.acc.abs() <= 800.0 * (1.0 + 1e-9));
            assert!(
                (s.acc - prev.acc).abs() / dt <= 4000.0 * (1.0 + 1e-6),
                "jerk at {k}"
            );
            prev = s;
        }
        // With others, both ways: the z axis keeps its jerk limit.
        for sync in ["time", "phase"] {
            let m = three(
                "max_jerk = 4000.0\n",
                &format!("[[move]]\nto = {{ x = 60.0, z = 150.0 }}\nsync = \"{sync}\"\n"),
            )
            .unwrap();
            assert!(m.plan.duration() >= want - 1e-9, "{sync}");
            let dt = m.plan.duration() / 4000.0;
            let mut prev = m.plan.eval(0.0)[2];
            for k in 1..=4000 {
                let s = m.plan.eval(dt * f64::from(k))[2];
                assert!(
                    (s.acc - prev.acc).abs() / dt <= 4000.0 * (1.0 + 1e-6),
                    "{sync}: jerk at {k}"
                );
                prev = s;
            }
        }
        // const-accel named on a jerk-limited axis is refused.
        let err = three(
            "max_jerk = 4000.0\n",
            "[[move]]\nto = { z = 150.0 }\nease = \"const-accel\"\n",
        )
        .err()
        .unwrap();
        assert_eq!(err.key, "moves[0].ease");
        assert!(err.message.contains("max_jerk"), "{}", err.message);
    }

    #[test]
    fn bad_sync_and_jerk_keys_are_refused_by_name() {
        let cases = [
            (
                "",
                "[[move]]\nto = { x = 10.0 }\nsync = \"fast\"\n",
                "moves[0].sync",
                "is not a way to synchronize",
            ),
            (
                "",
                "[[move]]\nto = { x = 10.0 }\nsync = \"phase\"\nduration = 1.0\n",
                "moves[0].sync",
                "does not apply to a move with a duration",
            ),
            (
                "",
                "[[move]]\nto = { x = 10.0 }\nsync = \"phase\"\nease = \"sine\"\n",
                "moves[0].sync",
                "time-optimal moves only",
            ),
            (
                "",
                "[[move]]\nwait = 1.0\nsync = \"time\"\n",
                "moves[0].sync",
                "does not apply to a wait move",
            ),
            (
                "max_jerk = -1.0\n",
                "",
                "axis[2].max_jerk",
                "must be a positive number",
            ),
        ];
        for (jerk, moves, key, words) in cases {
            let err = three(jerk, moves)
                .err()
                .unwrap_or_else(|| panic!("{moves} accepted"));
            assert_eq!(err.key, key, "{moves}");
            assert!(err.message.contains(words), "{moves}: {}", err.message);
        }
    }

    #[test]
    fn durations_read_in_their_largest_unit() {
        assert_eq!(super::human_duration(90.0), "90 s");
        assert_eq!(super::human_duration(600.0), "10 min");
        assert_eq!(super::human_duration(86_400.0 * 3.0), "3 days");
        assert_eq!(super::human_duration(1e12), "31688 years");
    }
}
