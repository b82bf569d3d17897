//! Joint moves (`to = { axis = position, … }`): with a duration along an
//! ease, or the shortest time under the axes' limits.

use super::{Kind, LinkEase, MAX_AXES, PieceEval, ease_peaks};
use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::moves::{MoveKind, MoveSpec, SyncMode, key};
use servoease::{
    AccelShape, AnyEase, Ease, JerkSyncMove, Limits, Move, Profile, SCurveEase, Sample, SyncEase,
    SyncMove, TimeSync,
};

/// An ease on the heap at its own size: nothing at all for the
/// parameter-free ones (a plan may hold many thousands of moves).
pub(crate) struct BoxedEase(Box<dyn Ease<f64> + Send + Sync>);

impl Ease<f64> for BoxedEase {
    fn eval(&self, t: f64) -> Sample<f64> {
        self.0.eval(t)
    }
}

impl BoxedEase {
    pub(crate) fn new(e: AnyEase<f64>) -> Self {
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
    /// The ease as the link carries it, if it can.
    closed: Option<LinkEase>,
    /// Where its ease is a cubic between ([`PieceEval::cubic_breaks`]).
    breaks: Option<Vec<f64>>,
}

impl<const A: usize> PieceEval for JointPiece<A> {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        for (o, s) in out.iter_mut().zip(self.mv.eval(t)) {
            *o = s;
        }
    }

    fn closed_forms(&self) -> Option<Vec<Option<LinkEase>>> {
        self.closed.map(|e| vec![Some(e); A])
    }

    fn cubic_breaks(&self) -> Option<Vec<f64>> {
        self.breaks.clone()
    }

    fn peaks(&self, duration: f64, out: &mut [(f64, f64)]) {
        let (vn, an) = self.ease_peaks;
        for ((o, p0), p1) in out.iter_mut().zip(self.mv.start()).zip(self.mv.end()) {
            let d = (p1 - p0).abs();
            *o = (d * vn / duration, d * an / (duration * duration));
        }
    }
}

/// The normalized shape a joint move follows: boxed at its own size, with
/// its peaks.
trait Shape: Ease<f64> + Clone {
    fn boxed(self) -> BoxedEase;
    fn peaks(&self) -> (f64, f64);
    fn closed(&self) -> Option<LinkEase>;
    /// Where it is a cubic between, as fractions of the move.
    fn breaks(&self) -> Option<Vec<f64>> {
        None
    }
}

/// The closed form of a time-optimal shape.
fn profile_closed(p: &servoease::ProfileEase<f64>) -> LinkEase {
    match p.switches() {
        (AccelShape::Constant, t1, t2) => LinkEase::ConstAccel(t1, t2),
        (AccelShape::Sine, t1, t2) => LinkEase::SineAccel(t1, t2),
    }
}

impl Shape for AnyEase<f64> {
    fn boxed(self) -> BoxedEase {
        BoxedEase::new(self)
    }
    fn peaks(&self) -> (f64, f64) {
        ease_peaks(self)
    }
    fn closed(&self) -> Option<LinkEase> {
        match self {
            AnyEase::Linear => Some(LinkEase::Linear),
            AnyEase::Sine => Some(LinkEase::Sine),
            AnyEase::Cubic => Some(LinkEase::Cubic),
            AnyEase::PiecewiseSine(e) => Some(LinkEase::PiecewiseSine(e.k1(), e.k2())),
            AnyEase::ConstAccel(e) => Some(LinkEase::ConstAccel(e.t1(), e.t2())),
            AnyEase::Profile(p) => Some(profile_closed(p)),
            _ => None,
        }
    }
    fn breaks(&self) -> Option<Vec<f64>> {
        match self {
            AnyEase::Keyed(k) => Some(k.keys().map(|(t, _, _)| t).collect()),
            AnyEase::Velocity(v) => Some(v.keys().map(|(t, _)| t).collect()),
            _ => None,
        }
    }
}

impl Shape for servoease::ProfileEase<f64> {
    fn boxed(self) -> BoxedEase {
        BoxedEase(Box::new(self))
    }
    fn peaks(&self) -> (f64, f64) {
        let [v, up, down] = servoease::ProfileEase::peaks(self);
        (v, up.max(down))
    }
    fn closed(&self) -> Option<LinkEase> {
        Some(profile_closed(self))
    }
}

impl Shape for SCurveEase<f64> {
    fn boxed(self) -> BoxedEase {
        BoxedEase(Box::new(self))
    }
    fn peaks(&self) -> (f64, f64) {
        let [v, a, _] = SCurveEase::peaks(self);
        (v, a)
    }
    fn closed(&self) -> Option<LinkEase> {
        Some(LinkEase::SCurve(self.ramp(), self.hold()))
    }
}

/// A time-synchronized joint move: each axis on its own profile.
struct TimePiece<const A: usize> {
    ts: TimeSync<f64, A>,
}

impl<const A: usize> PieceEval for TimePiece<A> {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        for (o, s) in out.iter_mut().zip(self.ts.eval(t)) {
            *o = s;
        }
    }

    /// Each moving axis along its own shape; the others hold.
    fn closed_forms(&self) -> Option<Vec<Option<LinkEase>>> {
        let (s, e) = (self.ts.start(), self.ts.end());
        let eases = self.ts.eases().iter().zip(s.iter().zip(&e));
        Some(
            eases
                .map(|(ease, (p0, p1))| {
                    (p0 != p1).then_some(match *ease {
                        SyncEase::ConstAccel(c) => LinkEase::ConstAccel(c.t1(), c.t2()),
                        SyncEase::SineAccel(c) => LinkEase::SineAccel(c.t1(), c.t2()),
                        SyncEase::SCurve(c) => LinkEase::SCurve(c.ramp(), c.hold()),
                    })
                })
                .collect(),
        )
    }
}

/// A time-synchronized move of `n` axes (from arrays padded to
/// [`MAX_AXES`]), stored for `n`.
fn time_piece(
    n: usize,
    (s16, e16): ([f64; MAX_AXES], [f64; MAX_AXES]),
    limits: &[Limits<f64>; MAX_AXES],
    jerks: &[Option<f64>; MAX_AXES],
) -> Result<(f64, Box<dyn PieceEval>), servoease::Error> {
    fn make<const A: usize>(
        (s16, e16): ([f64; MAX_AXES], [f64; MAX_AXES]),
        limits: &[Limits<f64>; MAX_AXES],
        jerks: &[Option<f64>; MAX_AXES],
    ) -> Result<(f64, Box<dyn PieceEval>), servoease::Error> {
        let ts = TimeSync::with_jerk(
            std::array::from_fn::<_, A, _>(|k| s16[k]),
            std::array::from_fn(|k| e16[k]),
            std::array::from_fn(|k| limits[k]),
            AccelShape::Constant,
            std::array::from_fn(|k| jerks[k]),
        )?;
        Ok((ts.duration(), Box::new(TimePiece { ts })))
    }
    macro_rules! by_axes {
        ($($n:literal)*) => {
            match n { $($n => make::<$n>((s16, e16), limits, jerks),)* _ => make::<MAX_AXES>((s16, e16), limits, jerks) }
        };
    }
    by_axes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
}

/// The joint move `mv` (padded to [`MAX_AXES`]) stored for `n` axes.
fn joint_piece<E: Shape>(
    n: usize,
    mv: &Move<f64, E, MAX_AXES>,
) -> Result<Box<dyn PieceEval>, servoease::Error> {
    fn make<const A: usize, E: Shape>(
        mv: &Move<f64, E, MAX_AXES>,
    ) -> Result<Box<dyn PieceEval>, servoease::Error> {
        let (s, e) = (mv.start(), mv.end());
        let take = |v: &[f64; MAX_AXES]| -> [f64; A] { std::array::from_fn(|k| v[k]) };
        let ease = mv.ease().clone();
        let ease_peaks = ease.peaks();
        let (closed, breaks) = (ease.closed(), ease.breaks());
        let mv = Move::new(take(&s), take(&e), mv.duration(), ease.boxed())?;
        Ok(Box::new(JointPiece {
            mv,
            ease_peaks,
            closed,
            breaks,
        }))
    }
    macro_rules! by_axes {
        ($($n:literal)*) => {
            match n { $($n => make::<$n, E>(mv),)* _ => make::<MAX_AXES, E>(mv) }
        };
    }
    by_axes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
}

/// A joint move from `here`: with its duration along its ease (sine by
/// default), or the shortest time under the moving axes' limits.
pub(crate) fn joint(
    loc: &Locator<'_>,
    spec: &MoveSpec,
    axes: &[Axis],
    here: &[f64],
) -> Result<(f64, Kind), MotionError> {
    let i = spec.i;
    let MoveKind::Joint {
        to,
        to_span,
        ease,
        optimal,
        sync,
    } = &spec.what
    else {
        return Err(loc.nowhere(key(i, "to"), "is not a joint move"));
    };
    let mut end = here.to_vec();
    for &(idx, v) in to {
        if let Some(slot) = end.get_mut(idx) {
            *slot = v;
        }
    }
    let ease = ease.clone();
    let to_span = to_span.clone();
    let pad = |v: &[f64]| -> [f64; MAX_AXES] {
        std::array::from_fn(|k| v.get(k).copied().unwrap_or(0.0))
    };
    let (s16, e16) = (pad(here), pad(&end));
    if let Some(d) = &spec.duration {
        let dur = d.value;
        let mv = Move::new(s16, e16, dur, ease.unwrap_or(AnyEase::Sine))
            .and_then(|mv| joint_piece(axes.len(), &mv))
            .map_err(|e| loc.at(d.span.clone(), key(i, "duration"), e.to_string()))?;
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
                return Err(loc.at(to_span.clone(), key(i, "duration"), format!("missing, and axis \"{}\" has no {what}: give the move a duration or the axis its limits", a.name)));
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
    let jerks: [Option<f64>; MAX_AXES] =
        std::array::from_fn(|k| axes.get(k).and_then(|a| a.max_jerk));
    let at_to = |e: servoease::Error| loc.at(to_span.clone(), key(i, "to"), e.to_string());
    let moving = |k: usize| here.get(k) != end.get(k);
    if *optimal {
        if ease.is_some()
            && let Some(a) = axes
                .iter()
                .enumerate()
                .find(|(k, a)| moving(*k) && a.max_jerk.is_some())
        {
            return Err(loc.at(
                to_span.clone(),
                key(i, "ease"),
                format!("= \"const-accel\" jumps in acceleration, and axis \"{}\" has max_jerk: leave out ease for a jerk-limited S-curve", a.1.name),
            ));
        }
        let any_jerk = (0..axes.len()).any(|k| moving(k) && jerks[k].is_some());
        let piece = match sync {
            SyncMode::Phase if any_jerk => JerkSyncMove::synchronized(s16, e16, limits, jerks)
                .and_then(|mv| {
                    mv.map(|mv| Ok((mv.duration(), joint_piece(axes.len(), &mv)?)))
                        .transpose()
                }),
            SyncMode::Phase => SyncMove::synchronized(s16, e16, limits, AccelShape::Constant)
                .and_then(|mv| {
                    mv.map(|mv| Ok((mv.duration(), joint_piece(axes.len(), &mv)?)))
                        .transpose()
                }),
            SyncMode::Time => time_piece(axes.len(), (s16, e16), &limits, &jerks).map(Some),
        }
        .map_err(at_to)?;
        return Ok(match piece {
            Some((dur, p)) if dur > 0.0 => (dur, Kind::Drive(p)),
            _ => (0.0, Kind::Dwell),
        });
    }
    match ease {
        None => Ok((0.0, Kind::Dwell)),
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
                .map_err(|err| loc.at(to_span.clone(), key(i, "to"), err.to_string()))?;
            Ok((dur, Kind::Drive(mv)))
        }
    }
}
