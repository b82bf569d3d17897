//! Feed hold: pausing a stream along the motion itself, and resuming it.
//!
//! The stream does not freeze. It slows the motion's own time: frame k,
//! due at wall time `k/rate`, shows the plan at motion time `τ`, and `τ`
//! advances at a pace `r` between 0 (held) and 1 (as planned),
//! `τₖ₊₁ = τₖ + (rₖ + rₖ₊₁)/2 · dt`. The path stays the path, since only
//! the pace changes.
//!
//! Every frame, the pace's rate of change `ṙ` is the one that makes the
//! most progress towards the request (from ±[`RATE_MAX`] down) such that
//!
//! - the new frame, with the three sent before it, keeps every axis within
//!   its limits as the setpoints show them: `max_velocity` (first
//!   differences), `max_acceleration` (second) and `max_jerk` (third), and
//! - from there the change of pace can still be stopped (`ṙ` brought to 0
//!   in a straight line over 1, 2, 4, … 64 frames) within those limits.
//!
//! The second condition is what makes the first hold at every later frame:
//! there is always a way out, so an axis that is braking at its limit
//! leaves no room and the hold simply waits. Where the plan itself breaks
//! a limit (a corner of a linear path), the change of pace slows down and
//! waits too.
//!
//! Without a request the frames are the plan's own samples, to the bit.

use crate::axis::Axis;
use crate::plan::Plan;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// The fastest change of pace, 1/s: from full speed to held in no less
/// than a quarter second even where the axes have no limits.
pub const RATE_MAX: f64 = 4.0;

/// What a tick of the stream marks in the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Mark {
    /// A hold was asked for at this frame.
    Hold,
    /// A resume was asked for at this frame.
    Resume,
}

/// How the stream paused, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FeedReport {
    /// Holds asked for.
    pub holds: u32,
    /// Resumes asked for.
    pub resumes: u32,
    /// Seconds spent fully held.
    pub held_s: f64,
    /// Frames sent beyond the plan's own count (while slowed or held).
    pub extra_frames: u64,
}

impl std::fmt::Display for FeedReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let times = |n: u32| {
            if n == 1 {
                "1 time".into()
            } else {
                format!("{n} times")
            }
        };
        write!(
            f,
            "feed hold: held {}, resumed {}; {:.3} s at rest",
            times(self.holds),
            times(self.resumes),
            self.held_s,
        )?;
        if self.extra_frames > 0 {
            write!(f, ", {} frames beyond the plan's", self.extra_frames)?;
        }
        Ok(())
    }
}

/// The frames of a stream with feed hold: `(wall time, every axis's
/// position, mark)`.
pub(crate) struct FeedHold<'a> {
    plan: &'a Plan,
    /// Per axis: velocity, acceleration and jerk limits.
    limits: Vec<[Option<f64>; 3]>,
    rate: f64,
    /// Frames given so far.
    k: u64,
    /// Motion time of the last frame, its pace and the pace's rate.
    pace: Pace,
    /// Wall time minus motion time while at full pace.
    lag: f64,
    holding: bool,
    requests: Arc<AtomicU32>,
    seen: u32,
    done: bool,
    report: FeedReport,
    planned: u64,
    /// The last three frames sent, oldest first.
    recent: VecDeque<Vec<f64>>,
    /// Ticks of the checked way to stop the present change of pace (0:
    /// none under way).
    stop: u32,
    /// Once this counts a stop (Ctrl-C, a signal), the motion is brought
    /// to rest as a hold does and the frames end there.
    interrupts: Option<&'a AtomicU32>,
    stopping: bool,
    /// Where the motion is, for a progress bar: the plan's frames reached
    /// (by its own time), bit 63 set while held.
    progress: Option<Arc<AtomicU64>>,
}

/// Bit 63 of [`FeedHold::progress_into`]'s value: held.
pub(crate) const HELD: u64 = 1 << 63;

/// Where the pace is: motion time, pace, and its rate of change.
#[derive(Debug, Clone, Copy)]
struct Pace {
    tau: f64,
    r: f64,
    rdot: f64,
}

/// Each axis's `[velocity, acceleration, jerk]` limits, as
/// [`within_limits`] takes them.
pub(super) fn limits_of(axes: &[Axis]) -> Vec<[Option<f64>; 3]> {
    axes.iter()
        .map(|a| [a.max_velocity, a.max_acceleration, a.max_jerk])
        .collect()
}

/// Whether `frames` (every axis's position, `dt` apart) keep each axis
/// within its `[velocity, acceleration, jerk]` limits, by first, second
/// and third differences (to 1e-6 of the limit). The feed hold of a
/// stream and of the link both check their frames with it.
pub(super) fn within_limits(limits: &[[Option<f64>; 3]], dt: f64, frames: &[Vec<f64>]) -> bool {
    let over = |x: f64, lim: Option<f64>| lim.is_some_and(|l| x.abs() > l * (1.0 + 1e-6) + 1e-9);
    let at = |k: usize, i: usize| frames.get(k).and_then(|f| f.get(i)).copied().unwrap_or(0.0);
    for (i, [v, a, j]) in limits.iter().enumerate() {
        for k in 1..frames.len() {
            let (p0, p1) = (at(k - 1, i), at(k, i));
            if over((p1 - p0) / dt, *v) {
                return false;
            }
            if k >= 2 && over((p1 - 2.0 * p0 + at(k - 2, i)) / (dt * dt), *a) {
                return false;
            }
            if k >= 3 {
                let third = p1 - 3.0 * p0 + 3.0 * at(k - 2, i) - at(k - 3, i);
                if over(third / (dt * dt * dt), *j) {
                    return false;
                }
            }
        }
    }
    true
}

impl<'a> FeedHold<'a> {
    /// The frames of `plan` at `rate`, for the `axes`' limits; each
    /// increment of `requests` (from 0) asks for a hold, or a resume if
    /// held.
    /// `planned` is the plan's own frame count.
    pub(crate) fn new(
        plan: &'a Plan,
        axes: &[Axis],
        rate: f64,
        requests: Arc<AtomicU32>,
        planned: u64,
    ) -> Self {
        FeedHold {
            plan,
            limits: limits_of(axes),
            rate,
            k: 0,
            pace: Pace {
                tau: 0.0,
                r: 1.0,
                rdot: 0.0,
            },
            lag: 0.0,
            holding: false,
            requests,
            // The counter starts at 0 with the process: a request made
            // before the first frame counts too.
            seen: 0,
            done: false,
            report: FeedReport::default(),
            planned,
            recent: VecDeque::with_capacity(4),
            stop: 0,
            interrupts: None,
            stopping: false,
            progress: None,
        }
    }

    /// Keeps `progress` at the plan's frames the motion has reached, by
    /// its own time (frames sent while held or slowed reach less than one
    /// each), with [`HELD`] set while held.
    pub(crate) fn progress_into(mut self, progress: Arc<AtomicU64>) -> Self {
        self.progress = Some(progress);
        self
    }

    /// Ends the frames at rest once `interrupts` counts one: the motion
    /// slows along its path within every axis's limits, as a hold does,
    /// and the last frame is the first at rest.
    pub(crate) fn stop_on(mut self, interrupts: &'a AtomicU32) -> Self {
        self.interrupts = Some(interrupts);
        self
    }

    /// Whether the frames were ended at rest by a stop.
    pub(crate) fn stopped(&self) -> bool {
        self.stopping
    }

    /// What the holds did so far.
    pub(crate) fn report(&self) -> FeedReport {
        self.report
    }

    /// Whether `frames` (consecutive, one tick apart) keep every axis
    /// within its limits, by their differences.
    fn within(&self, frames: &[Vec<f64>]) -> bool {
        within_limits(&self.limits, 1.0 / self.rate, frames)
    }

    /// One tick on from `p` with the pace's new rate `rdot`; `None` if the
    /// pace would leave [0, 1].
    fn advance(&self, p: Pace, rdot: f64) -> Option<Pace> {
        let dt = 1.0 / self.rate;
        let r = p.r + rdot * dt;
        if !(-1e-12..=1.0 + 1e-12).contains(&r) {
            return None;
        }
        let r = r.clamp(0.0, 1.0);
        Some(Pace {
            tau: p.tau + dt * (p.r + r) * 0.5,
            r,
            rdot,
        })
    }

    /// Whether from `p`, whose frame ends `frames`, the change of pace can
    /// be stopped within the limits: `ṙ` down to 0 in a straight line over
    /// `hint` or 1, 2, 4, … 64 ticks, then three ticks at the pace
    /// reached; the number of ticks that works.
    fn can_stop(&self, p: Pace, frames: &mut Vec<Vec<f64>>, hint: Option<u32>) -> Option<u32> {
        let base = frames.len();
        let tries = hint.into_iter().chain([1u32, 2, 4, 8, 16, 32, 64]);
        for m in tries.filter(|&m| m >= 1) {
            frames.truncate(base);
            let mut q = p;
            let mut ok = true;
            for i in 1..=m + 3 {
                let rdot = p.rdot * f64::from(m.saturating_sub(i)) / f64::from(m);
                match self.advance(q, rdot) {
                    Some(n) => q = n,
                    None => {
                        ok = false;
                        break;
                    }
                }
                frames.push(self.plan.at(q.tau));
            }
            if ok && self.within(frames) {
                frames.truncate(base);
                return Some(m);
            }
        }
        frames.truncate(base);
        None
    }

    /// One tick of the pace towards the request (see the module's
    /// documentation).
    fn step(&mut self) {
        let target = if self.holding { 0.0 } else { 1.0 };
        let p = self.pace;
        let dt = 1.0 / self.rate;
        let toward = if target > self.pace.r { 1.0 } else { -1.0 };
        let mut frames: Vec<Vec<f64>> = self.recent.iter().cloned().collect();
        let base = frames.len();
        // Arriving in this tick, then staying: the last sliver.
        if (target - self.pace.r).abs() <= RATE_MAX * dt
            && let Some(mut q) = self.advance(p, (target - self.pace.r) / dt)
        {
            q.r = target;
            frames.push(self.plan.at(q.tau));
            let mut after = Pace { rdot: 0.0, ..q };
            for _ in 0..3 {
                after = Pace {
                    tau: after.tau + dt * target,
                    ..after
                };
                frames.push(self.plan.at(after.tau));
            }
            if self.within(&frames) {
                self.set(Pace { rdot: 0.0, ..q });
                self.stop = 0;
                return;
            }
            frames.truncate(base);
        }
        // The most progress first: full rate, halves of it, then keeping or
        // easing the present rate.
        let mut rates: Vec<(f64, Option<u32>)> = (0..12)
            .map(|k| (toward * RATE_MAX / f64::from(1u32 << k), None))
            .collect();
        rates.extend([1.0, 0.5, 0.0].map(|f| (self.pace.rdot * f, None)));
        // The stop found last time, one tick on: its frames were checked,
        // so there is always one rate that fits.
        if self.stop > 0 {
            let m = self.stop;
            rates.push((
                self.pace.rdot * f64::from(m - 1) / f64::from(m),
                Some(m - 1),
            ));
        }
        rates.sort_by(|a, b| (toward * b.0).total_cmp(&(toward * a.0)));
        for (rdot, hint) in rates {
            let Some(q) = self.advance(p, rdot) else {
                continue;
            };
            frames.push(self.plan.at(q.tau));
            let stop = if self.within(&frames) {
                self.can_stop(q, &mut frames, hint)
            } else {
                None
            };
            frames.truncate(base);
            if let Some(m) = stop {
                self.set(q);
                self.stop = if self.pace.rdot == 0.0 { 0 } else { m };
                return;
            }
        }
        // Nothing fits (the plan itself breaks a limit here): ease off.
        self.stop = 0;
        if let Some(q) = self.advance(p, self.pace.rdot * 0.5) {
            self.set(q);
        }
    }

    fn set(&mut self, q: Pace) {
        self.pace = q;
        self.pace.rdot = if q.r == 0.0 || q.r == 1.0 {
            0.0
        } else {
            q.rdot
        };
    }
}

impl Iterator for FeedHold<'_> {
    type Item = (f64, Vec<f64>, Option<Mark>);

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let wall = self.k as f64 / self.rate;
        let mut mark = None;
        if !self.stopping
            && self
                .interrupts
                .is_some_and(|i| i.load(Ordering::Relaxed) > 0)
        {
            self.stopping = true;
            self.holding = true;
        }
        // At rest after a stop (or stopped before the first frame, where
        // the motion starts at rest): the frames end.
        if self.stopping && (self.k == 0 || (self.pace.r == 0.0 && self.pace.rdot == 0.0)) {
            self.done = true;
            return None;
        }
        let now = self.requests.load(Ordering::Relaxed);
        while self.seen != now {
            self.seen = self.seen.wrapping_add(1);
            if self.stopping {
                continue;
            }
            self.holding = !self.holding;
            if self.holding {
                self.report.holds += 1;
                mark = Some(Mark::Hold);
            } else {
                self.report.resumes += 1;
                mark = Some(Mark::Resume);
            }
        }
        if self.k > 0 {
            if !self.holding && self.pace.r == 1.0 && self.pace.rdot == 0.0 {
                // At full pace: the plan's own sample times, shifted by
                // however long the holds took.
                self.pace.tau = wall - self.lag;
            } else {
                self.step();
                self.lag = wall - self.pace.tau;
                if self.pace.r == 0.0 {
                    self.report.held_s += 1.0 / self.rate;
                }
            }
        }
        // As `Profile::samples`: a tick within a millionth of a period of
        // the end is the end.
        let end = self.plan.duration();
        if self.pace.tau >= end - 1e-6 / self.rate {
            self.pace.tau = end;
            self.done = true;
        }
        self.k += 1;
        // The plan's frames reached by its own time: the rest of those sent
        // were for the hold (mid-motion too, when it is stopped there).
        let reached = if self.done {
            self.planned
        } else {
            ((self.pace.tau * self.rate + 1e-6).floor() as u64 + 1).min(self.planned)
        };
        self.report.extra_frames = self.k.saturating_sub(reached);
        if let Some(p) = &self.progress {
            let held = if self.holding && self.pace.r == 0.0 {
                HELD
            } else {
                0
            };
            p.store(reached | held, Ordering::Relaxed);
        }
        let pos = self.plan.at(self.pace.tau);
        if self.recent.len() == 3 {
            self.recent.pop_front();
        }
        self.recent.push_back(pos.clone());
        Some((wall, pos, mark))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Motion, parse};
    use servoease::Profile;
    use std::path::Path;

    /// Two axes with limits, one of them with a jerk limit, moving without
    /// durations (time-optimal: at their limits much of the way).
    fn motion() -> Motion {
        let text = "rate_hz = 100\n[controller]\nprotocol = \"maestro\"\n\
            [[axis]]\nname = \"a\"\nchannel = 0\nmin = -180.0\nmax = 180.0\nhome = 0.0\nmax_velocity = 180.0\nmax_acceleration = 720.0\n\
            [[axis]]\nname = \"b\"\nchannel = 1\nmin = -180.0\nmax = 180.0\nhome = 0.0\nmax_velocity = 90.0\nmax_acceleration = 360.0\nmax_jerk = 3600.0\n\
            [[move]]\nto = { a = 150.0, b = 60.0 }\n[[move]]\nto = { a = -120.0, b = -80.0 }\n";
        parse(Path::new("t.toml"), text).unwrap()
    }

    /// Runs the feed-hold frames, asking for a hold or resume at the given
    /// frames; returns the positions.
    fn frames(m: &Motion, asks: &[u64]) -> (Vec<Vec<f64>>, Vec<(u64, Mark)>, FeedReport) {
        let req = Arc::new(AtomicU32::new(0));
        let planned = m.plan.samples(100.0).unwrap().len() as u64;
        let mut fh = FeedHold::new(&m.plan, &m.axes, 100.0, Arc::clone(&req), planned);
        let (mut out, mut marks) = (Vec::new(), Vec::new());
        for k in 0.. {
            if asks.contains(&k) {
                req.fetch_add(1, Ordering::Relaxed);
            }
            let Some((t, pos, mark)) = fh.next() else {
                break;
            };
            assert!((t - k as f64 / 100.0).abs() < 1e-12);
            if let Some(mk) = mark {
                marks.push((k, mk));
            }
            out.push(pos);
        }
        (out, marks, fh.report())
    }

    #[test]
    fn without_a_request_the_frames_are_the_plan_s_samples_to_the_bit() {
        let m = motion();
        let (got, marks, rep) = frames(&m, &[]);
        let want: Vec<Vec<f64>> = m
            .plan
            .samples(100.0)
            .unwrap()
            .map(|(_, s)| s.iter().map(|x| x.pos).collect())
            .collect();
        assert_eq!(got, want);
        assert!(marks.is_empty());
        assert_eq!(rep, FeedReport::default());
    }

    #[test]
    fn a_hold_slows_every_axis_to_rest_within_its_limits_and_the_motion_completes() {
        let m = motion();
        let plain = m.plan.samples(100.0).unwrap().len() as u64;
        // Hold at several moments (full speed, speeding up, slowing down),
        // resume after 1.5 s.
        let (mut worst_jerk, mut slowest) = (0.0f64, 0usize);
        for at in [15u64, 40, 70, 95, 120, 170, 200] {
            let (got, marks, rep) = frames(&m, &[at, at + 150]);
            assert_eq!(marks, vec![(at, Mark::Hold), (at + 150, Mark::Resume)]);
            assert_eq!((rep.holds, rep.resumes), (1, 1));
            assert!(rep.held_s > 0.0, "hold at {at}: never at rest");
            assert_eq!(
                got.last(),
                Some(&m.plan.at(m.plan.duration())),
                "hold at {at}"
            );
            assert_eq!(rep.extra_frames, got.len() as u64 - plain);
            let dt = 0.01;
            let lim = [(180.0, 720.0, None), (90.0, 360.0, Some(3600.0))];
            for (i, (v, a, _)) in lim.iter().enumerate() {
                for w in got.windows(3) {
                    let vel = (w[2][i] - w[1][i]) / dt;
                    let acc = (w[2][i] - 2.0 * w[1][i] + w[0][i]) / (dt * dt);
                    assert!(
                        vel.abs() <= v * 1.001 + 1e-9,
                        "hold at {at}: axis {i} at {vel}/s"
                    );
                    // Second differences see the plan's own acceleration
                    // steps smeared over a tick: 2 % beyond the limit.
                    assert!(
                        acc.abs() <= a * 1.02 + 1e-6,
                        "hold at {at}: axis {i} at {acc}/s²"
                    );
                }
            }
            // The jerk-limited axis: third differences.
            let acc: Vec<f64> = got
                .windows(3)
                .map(|w| (w[2][1] - 2.0 * w[1][1] + w[0][1]) / (dt * dt))
                .collect();
            for w in acc.windows(2) {
                let jj = ((w[1] - w[0]) / dt).abs();
                worst_jerk = worst_jerk.max(jj);
            }
            // At rest while held: some frames in a row that do not move.
            let still = got.windows(2).filter(|w| w[0] == w[1]).count();
            assert!(still > 20, "hold at {at}: {still} still frames");
            // At rest within a second of the request.
            let rest = (at as usize..got.len() - 1)
                .find(|&k| got[k] == got[k + 1])
                .unwrap();
            slowest = slowest.max(rest - at as usize);
            std::eprintln!("hold at {at}: rest after {} frames", rest - at as usize);
        }
        assert!(slowest <= 150, "{slowest} frames to rest");
        std::eprintln!("slowest hold: {slowest} frames (10 ms each) from the request to rest");
        // Within max_jerk = 3600/s³, to the check's 1e-6.
        assert!(worst_jerk <= 3600.0 * (1.0 + 1e-6), "jerk {worst_jerk}");
        std::eprintln!("worst jerk across holds: {worst_jerk:.0}/s³ (max_jerk 3600)");
    }

    #[test]
    fn the_path_stays_the_path() {
        // Held or not, every frame is a point of the plan: the positions
        // at some motion time. The first axis's position is monotonic
        // within the first move, so the motion time of each frame follows
        // from it; the second axis must agree.
        let m = motion();
        let (got, _, _) = frames(&m, &[30, 90]);
        // The first move ends where the first axis peaks.
        let first_end = (0..=10_000)
            .map(|k| m.plan.duration() * f64::from(k) / 10_000.0)
            .fold((0.0, f64::MIN), |(bt, bp), t| {
                let p = m.plan.at(t)[0];
                if p > bp { (t, p) } else { (bt, bp) }
            })
            .0;
        // Frames of the first move: up to the first axis's highest.
        let peak = (0..got.len()).fold(0, |b, k| if got[k][0] > got[b][0] { k } else { b });
        for p in got[..peak].iter().filter(|p| p[0] > 1.0) {
            let (mut lo, mut hi) = (0.0, first_end);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if m.plan.at(mid)[0] < p[0] {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            let on = m.plan.at(0.5 * (lo + hi));
            assert!((on[1] - p[1]).abs() < 1e-6, "{p:?} vs {on:?}");
        }
    }
}
