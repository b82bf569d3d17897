//! Joint moves (`to = { axis = position, … }`): with a duration along an
//! ease, or the shortest time under the axes' limits.

use super::{Kind, LinkEase, MAX_AXES, PieceEval, ease_peaks};
use crate::axis::Axis;
use crate::error::{Locator, MotionError};
use crate::moves::{MoveSpec, What, key};
use servoease::{AccelShape, AnyEase, Ease, Limits, Move, Profile, Sample, SyncMove};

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
}

impl<const A: usize> PieceEval for JointPiece<A> {
    fn eval(&self, t: f64, out: &mut [Sample<f64>]) {
        for (o, s) in out.iter_mut().zip(self.mv.eval(t)) {
            *o = s;
        }
    }

    fn closed_form(&self) -> Option<LinkEase> {
        self.closed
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
        let closed = ease.closed();
        let mv = Move::new(take(&s), take(&e), mv.duration(), ease.boxed())?;
        Ok(Box::new(JointPiece {
            mv,
            ease_peaks,
            closed,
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
    let What::Joint { to, to_span, ease } = &spec.what else {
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
    match ease {
        None => {
            let mv = SyncMove::synchronized(s16, e16, limits, AccelShape::Constant)
                .map_err(|e| loc.at(to_span.clone(), key(i, "to"), e.to_string()))?;
            match mv {
                None => Ok((0.0, Kind::Dwell)),
                Some(mv) => Ok((
                    mv.duration(),
                    Kind::Drive(
                        joint_piece(axes.len(), &mv)
                            .map_err(|e| loc.at(to_span.clone(), key(i, "to"), e.to_string()))?,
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
                .map_err(|err| loc.at(to_span.clone(), key(i, "to"), err.to_string()))?;
            Ok((dur, Kind::Drive(mv)))
        }
    }
}
