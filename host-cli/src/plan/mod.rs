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

    /// The piece as one closed-form ease of every axis from its start to
    /// its end, for a microcontroller to execute (`protocol = "link"`);
    /// `None` for what has no such form (paths, orientations, keyed eases).
    fn closed_form(&self) -> Option<LinkEase> {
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
    /// How it moves between (`None`: a dwell).
    pub ease: Option<LinkEase>,
}

impl Plan {
    /// How many of its moves have no closed form on the link and go as
    /// linear pieces ([`Plan::link_pieces`]).
    pub fn linear_on_the_link(&self) -> usize {
        self.pieces
            .iter()
            .filter(|p| matches!(&p.kind, Kind::Drive(d) if d.closed_form().is_none()))
            .count()
    }

    /// The plan as pieces a microcontroller can execute: dwells and joint
    /// moves along a closed-form ease as they are, anything else (a path,
    /// an orientation, a keyed ease, an S-curve, a time-synchronized move
    /// whose axes' shapes differ) cut into linear pieces of at most
    /// `max_linear` seconds, cut where a tick of `tick_hz` falls: each
    /// piece's positions are the plan's at the ticks the MCU runs it
    /// between, so its speed is the plan's chord's (cut at fractions of a
    /// tick, a 50 ms piece rounded to 49 ticks went 2 % over the plan's
    /// speed, and its neighbour as much under).
    pub fn link_pieces(&self, max_linear: f64, tick_hz: f64) -> Vec<LinkPiece> {
        let mut out = Vec::new();
        let n = self.start.len();
        let mut buf = vec![Sample::default(); n];
        let mut at = |piece: &Piece, t: f64| -> Vec<f64> {
            piece.eval(t, &mut buf);
            buf.iter().map(|s| s.pos).collect()
        };
        for p in &self.pieces {
            match &p.kind {
                Kind::Dwell => out.push(LinkPiece {
                    t0: p.t0,
                    duration: p.duration,
                    from: p.hold.to_vec(),
                    to: p.hold.to_vec(),
                    ease: None,
                }),
                Kind::Drive(d) => match d.closed_form() {
                    Some(ease) => out.push(LinkPiece {
                        t0: p.t0,
                        duration: p.duration,
                        from: at(p, 0.0),
                        to: at(p, p.duration),
                        ease: Some(ease),
                    }),
                    None => {
                        let k = (p.duration / max_linear).ceil().max(1.0) as usize;
                        // Seconds into the move of cut j: its ends as
                        // they are, the cuts between on a tick.
                        let cut = |j: usize| {
                            if j == 0 || j == k {
                                return p.duration * j as f64 / k as f64;
                            }
                            let t = p.t0 + p.duration * j as f64 / k as f64;
                            ((t * tick_hz).round() / tick_hz - p.t0).clamp(0.0, p.duration)
                        };
                        for j in 0..k {
                            let (a, b) = (cut(j), cut(j + 1));
                            out.push(LinkPiece {
                                t0: p.t0 + a,
                                duration: b - a,
                                from: at(p, a),
                                to: at(p, b),
                                ease: Some(LinkEase::Linear),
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
pub(crate) fn build(
    loc: &Locator<'_>,
    axes: &[Axis],
    specs: impl Iterator<Item = Result<MoveSpec, MotionError>>,
    need_moves: bool,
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
    if !any && !need_moves {
        return Ok(plan);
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

    #[test]
    fn linear_pieces_are_cut_on_ticks_and_keep_the_plans_speed() {
        // Time-synchronized S-curves (no closed form on the link): 50 ms pieces, each move of a duration that is no
        // whole number of ticks. Every cut between a move's ends falls on
        // a tick, and each piece's chord speed over the ticks the MCU runs
        // it (its ends rounded, as the link's segments are) is within the
        // axis's 100°/s, at the plan's positions there.
        let axis = |name: &str, ch: u8| {
            format!(
                "[[axis]]\nname = \"{name}\"\nchannel = {ch}\nmin = -90.0\nmax = 90.0\nmax_velocity = 100.0\nmax_acceleration = 400.0\nmax_jerk = 3000.0\n"
            )
        };
        let text = format!(
            "rate_hz = 100\n[controller]\nprotocol = \"maestro\"\n{}{}[[move]]\nto = {{ a = 80.0, b = 40.0 }}\n[[move]]\nto = {{ a = -77.7, b = -41.3 }}\n",
            axis("a", 0),
            axis("b", 1)
        );
        let m = parse(Path::new("t.toml"), &text).unwrap();
        for hz in [1000.0, 500.0, 981.3] {
            let pieces = m.plan.link_pieces(0.05, hz);
            assert!(pieces.len() > 40, "{}", pieces.len());
            for (i, p) in pieces.iter().enumerate() {
                let (a, b) = ((p.t0 * hz).round(), ((p.t0 + p.duration) * hz).round());
                // A move's own start stays where it is.
                let ends = m.plan.pieces.iter().any(|q| q.t0 == p.t0);
                let on_tick = |t: f64| ((t * hz).round() - t * hz).abs() < 1e-6;
                assert!(ends || on_tick(p.t0), "{hz} Hz, piece {i} at {}", p.t0);
                assert_eq!(p.from, m.plan.at(p.t0), "{hz} Hz, piece {i}");
                assert_eq!(p.to, m.plan.at(p.t0 + p.duration), "{hz} Hz, piece {i}");
                let v = (p.to[0] - p.from[0]).abs() / ((b - a) / hz);
                assert!(v <= 100.0 * (1.0 + 1e-9), "{hz} Hz, piece {i}: {v}°/s");
            }
        }
    }

    #[test]
    fn moves_and_dwells_follow_each_other() {
        let m = plan(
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
