//! Feed hold: pausing a stream along the motion itself, and resuming it.
//!
//! The stream does not freeze. It slows the motion's own time: frame k,
//! due at wall time `k/rate`, shows the plan at motion time `τ`, and `τ`
//! advances at a rate `r` between 0 (held) and 1 (as planned). An axis
//! following `q(τ)` then moves at `q′·r` and accelerates at
//! `q″·r² + q′·ṙ`. The path stays the path, since only the pace changes,
//! and each axis keeps its own limits:
//!
//! - velocity: `|q′·r| ≤ v` holds for any `r ≤ 1`, because the plan does;
//! - acceleration: every tick `ṙ` is the fastest change towards the
//!   request (−[`RATE_MAX`] to hold, +[`RATE_MAX`] to resume) that keeps
//!   `|q″·r² + q′·ṙ| ≤ a` on every axis with `max_acceleration`. An axis
//!   that is already slowing down at its limit leaves no room, so the hold
//!   waits for that;
//! - jerk, where set: `ṙ` changes by at most `j/|q′|` per second, the part
//!   of the jerk that the change of pace adds (the acceleration limit wins
//!   when the two disagree).
//!
//! Without a request the frames are the plan's own samples, to the bit.

use crate::axis::Axis;
use crate::plan::Plan;
use servoease::Sample;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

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
            "feed hold: held {}, resumed {}; {:.3} s at rest, {} frames beyond the plan's",
            times(self.holds),
            times(self.resumes),
            self.held_s,
            self.extra_frames
        )
    }
}

/// The frames of a stream with feed hold: `(wall time, every axis's
/// position, mark)`.
pub(crate) struct FeedHold<'a> {
    plan: &'a Plan,
    /// Per axis: acceleration and jerk limits.
    limits: Vec<(Option<f64>, Option<f64>)>,
    rate: f64,
    /// Frames given so far.
    k: u64,
    /// Motion time of the last frame, its pace and the pace's rate.
    tau: f64,
    r: f64,
    rdot: f64,
    /// Wall time minus motion time while at full pace.
    lag: f64,
    holding: bool,
    requests: Arc<AtomicU32>,
    seen: u32,
    done: bool,
    report: FeedReport,
    planned: u64,
    buf: Vec<Sample<f64>>,
    next: Vec<Sample<f64>>,
}

impl<'a> FeedHold<'a> {
    /// The frames of `plan` at `rate`, for the `axes`' limits; each
    /// increment of `requests` asks for a hold, or a resume if held.
    /// `planned` is the plan's own frame count.
    pub(crate) fn new(
        plan: &'a Plan,
        axes: &[Axis],
        rate: f64,
        requests: Arc<AtomicU32>,
        planned: u64,
    ) -> Self {
        let seen = requests.load(Ordering::Relaxed);
        FeedHold {
            plan,
            limits: axes
                .iter()
                .map(|a| (a.max_acceleration, a.max_jerk))
                .collect(),
            rate,
            k: 0,
            tau: 0.0,
            r: 1.0,
            rdot: 0.0,
            lag: 0.0,
            holding: false,
            requests,
            seen,
            done: false,
            report: FeedReport::default(),
            planned,
            buf: vec![Sample::default(); plan.axes()],
            next: vec![Sample::default(); plan.axes()],
        }
    }

    /// What the holds did so far.
    pub(crate) fn report(&self) -> FeedReport {
        self.report
    }

    /// One tick of the pace: `ṙ` towards the request within every axis's
    /// limits at motion time `τ`, then `r` and `τ` advanced by `dt`.
    fn step(&mut self, dt: f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut jerk_room = f64::INFINITY;
        // The plan where the tick starts and where it will end: a move's
        // acceleration may step (a trapezoid starting to slow down) within
        // the tick, and the two give the plan's own jerk.
        let span = dt * self.r;
        self.plan.eval_into(self.tau, &mut self.buf);
        self.plan.eval_into(self.tau + span, &mut self.next);
        for ((s0, s1), &(a, j)) in self.buf.iter().zip(&self.next).zip(&self.limits) {
            for s in [s0, s1] {
                if let (Some(a), true) = (a, s.vel != 0.0) {
                    // q″·r² + q′·ṙ within ±a.
                    let c = s.acc * self.r * self.r;
                    let (x, y) = ((-a - c) / s.vel, (a - c) / s.vel);
                    lo = lo.max(x.min(y));
                    hi = hi.min(x.max(y));
                }
            }
            let vel = s0.vel.abs().max(s1.vel.abs());
            if let (Some(j), true) = (j, vel > 0.0) {
                // The jerk is q‴·r³ + 3·q″·r·ṙ + q′·r̈: what the plan's own
                // jerk and the present change of pace leave to r̈. A change
                // of pace waits for room to start; once under way it keeps
                // a tenth of the limit, so that it can always land.
                let own = if span > 0.0 {
                    ((s1.acc - s0.acc) / span).abs() * self.r.powi(3)
                } else {
                    0.0
                };
                let used = own + 3.0 * (s0.acc.abs().max(s1.acc.abs()) * self.r * self.rdot).abs();
                let floor = if self.rdot == 0.0 { 0.0 } else { 0.1 * j };
                jerk_room = jerk_room.min((j - used).max(floor) / vel);
            }
        }
        // Towards the request, and with a jerk limit slowing the change of
        // pace in time to land on 0 (or 1) with ṙ = 0: from ṙ, r̈ = ±ρ
        // stops it within ṙ²/(2ρ), less half a tick for the steps.
        let land = |left: f64| {
            if jerk_room.is_finite() {
                ((2.0 * jerk_room * left).sqrt() - 0.5 * jerk_room * dt).max(0.0)
            } else {
                RATE_MAX
            }
        };
        // Where landing leaves nothing to do, the last sliver goes in this
        // tick (less than half a tick of the slowest landing).
        let want = match (self.holding, land(self.r), land(1.0 - self.r)) {
            (true, 0.0, _) => -self.r / dt,
            (true, l, _) => -RATE_MAX.min(l),
            (false, _, 0.0) => (1.0 - self.r) / dt,
            (false, _, l) => RATE_MAX.min(l),
        };
        let mut rdot = want.clamp(self.rdot - jerk_room * dt, self.rdot + jerk_room * dt);
        if lo <= hi {
            rdot = rdot.clamp(lo, hi);
        } else {
            // Only if the plan itself breaks a limit: keep the pace.
            rdot = 0.0;
        }
        let mut r = (self.r + rdot * dt).clamp(0.0, 1.0);
        if !self.holding && r >= 1.0 - 1e-9 {
            r = 1.0;
        }
        self.tau += dt * (self.r + r) * 0.5;
        self.rdot = if r == 0.0 || r == 1.0 {
            0.0
        } else {
            (r - self.r) / dt
        };
        self.r = r;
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
        let now = self.requests.load(Ordering::Relaxed);
        while self.seen != now {
            self.seen = self.seen.wrapping_add(1);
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
            if !self.holding && self.r == 1.0 && self.rdot == 0.0 {
                // At full pace: the plan's own sample times, shifted by
                // however long the holds took.
                self.tau = wall - self.lag;
            } else {
                self.step(1.0 / self.rate);
                self.lag = wall - self.tau;
                if self.r == 0.0 {
                    self.report.held_s += 1.0 / self.rate;
                }
            }
        }
        // As `Profile::samples`: a tick within a millionth of a period of
        // the end is the end.
        let end = self.plan.duration();
        if self.tau >= end - 1e-6 / self.rate {
            self.tau = end;
            self.done = true;
        }
        self.k += 1;
        self.report.extra_frames = self.k.saturating_sub(self.planned);
        Some((wall, self.plan.at(self.tau), mark))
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
        let mut worst_jerk = 0.0f64;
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
        }
        // Within 7 % of max_jerk = 3600/s³, not exactly: where the change
        // of pace starts as the plan's own jerk does, the tick sees only
        // the one ahead.
        assert!(worst_jerk <= 3600.0 * 1.07, "jerk {worst_jerk}");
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
