//! What a stream did, as the summary prints it: frames, bytes, lateness,
//! clamps, and with `--verify` replies and tracking error per controller.

use std::time::Duration;

/// What a stream did.
#[derive(Debug, Default)]
pub struct Summary {
    /// Frames of the motion sent.
    pub frames: u64,
    /// Frames planned.
    pub planned: u64,
    /// Frames of the on-stop action sent (the move home, or the off frame).
    pub on_stop_frames: u64,
    /// Frames of the move from where the servos were found to the
    /// motion's start, and the axis that had the farthest to go (its name
    /// and distance, axis units).
    pub approach_frames: u64,
    /// See [`Summary::approach_frames`].
    pub approach_from: Option<(String, f64)>,
    /// Bytes written, everything included.
    pub bytes: u64,
    /// Setpoints outside their axis limits, clamped to them.
    pub clamped: u64,
    /// Values the offset pushed past the controller range, held at its edge.
    pub saturated: u64,
    /// Lateness statistics, seconds.
    pub lateness: Lateness,
    /// Wall time from the first frame to the last.
    pub elapsed: f64,
    /// Planned time of the last frame sent.
    pub planned_elapsed: f64,
    /// How late the motion's last frame went (sent − due, seconds): the
    /// drift at the end, which frames after it (the on-stop action's)
    /// do not change. `None`: `elapsed − planned_elapsed`.
    pub drift: Option<f64>,
    /// With `--verify`: what came back, per controller (by name).
    pub replies: Vec<(String, Replies)>,
    /// Per controller: its name, the port (as shown), bytes sent to it.
    pub ports: Vec<(String, String, u64)>,
    /// How the stream waited for its deadlines.
    pub pacing: Option<PacingReport>,
    /// What the on-stop action did, for the closing message.
    pub on_stop_done: String,
    /// With `--sim`, per controller: its name, commands decoded and frames
    /// rejected by its simulator.
    pub simulator: Vec<(String, u64, u64)>,
    /// A stream to a microcontroller on the link: what it did instead of
    /// frames.
    pub onboard: Option<super::onboard::report::OnboardReport>,
    /// Feed holds, if any was asked for.
    pub feed: Option<super::hold::FeedReport>,
}

/// What `--verify` read back over a stream.
#[derive(Debug, Clone, Default)]
pub struct Replies {
    /// Position replies asked for (one per axis per frame).
    pub asked: u64,
    /// Replies asked for again after the first query got no good one.
    pub retried: u64,
    /// Replies that never came (after the retry).
    pub lost: u64,
    /// Replies rejected for a bad checksum (a retry may have made up for
    /// them).
    pub bad_checksums: u64,
    /// Per axis: name, largest |sent − read back| in controller units, and
    /// in axis units.
    pub tracking: Vec<(String, i64, f64)>,
    /// Per axis (as `tracking`): good replies received.
    pub received: Vec<u64>,
}

/// How a stream waited for its deadlines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacingReport {
    /// It spun (from the start, or since a sleep woke up too late).
    pub spun: bool,
    /// `auto` switched from sleeping to spinning.
    pub switched: bool,
    /// The latest a sleep woke up.
    pub worst_wake: Duration,
    /// Sleeps, and those that woke up later than the bound (1 ms, or half
    /// a period).
    pub sleeps: u64,
    /// See [`PacingReport::sleeps`].
    pub late_wakes: u64,
}

impl std::fmt::Display for PacingReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let worst = self.worst_wake.as_secs_f64() * 1e3;
        match (self.spun, self.switched) {
            (false, _) if self.late_wakes > 0 => write!(
                f,
                "slept ({} of {} sleeps woke up over the bound, the latest {worst:.1} ms late)",
                self.late_wakes, self.sleeps
            ),
            (false, _) => write!(f, "slept"),
            (true, false) => write!(f, "spun"),
            (true, true) => write!(
                f,
                "spun after {} of {} sleeps woke up over the bound (the latest {worst:.1} ms late)",
                self.late_wakes, self.sleeps
            ),
        }
    }
}

/// Lateness of frames against their deadlines, in a histogram of bounded
/// size, so memory does not grow with the stream: 10 µs bins up to 1 s,
/// then bins 0.01 % wide up to a day (allocated only once a frame is over
/// a second late). A quantile is its bin's upper edge, never above the
/// largest value seen: within 10 µs below a second, within 0.01 % above.
#[derive(Debug, Clone)]
pub struct Lateness {
    bins: Vec<u32>,
    /// Past [`Lateness::LINEAR`]: bin `j` ends at `LINEAR · RATIO^(j+1)`.
    over: Vec<u32>,
    count: u64,
    max: f64,
    sum: f64,
}

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            bins: vec![0; Self::BINS],
            over: Vec::new(),
            count: 0,
            max: 0.0,
            sum: 0.0,
        }
    }
}

impl Lateness {
    const BIN: f64 = 10e-6;
    /// Where the 10 µs bins end.
    const LINEAR: f64 = 1.0;
    const BINS: usize = 100_000;
    /// Each bin past a second 0.01 % wider than the last.
    const RATIO: f64 = 1.0001;
    /// Bins past a second: to a day (ln 86 400 / ln 1.0001, about 113 700).
    const OVER: usize = 113_700;

    /// Adds one frame's lateness (seconds; early counts as 0).
    pub fn add(&mut self, late: f64) {
        let late = if late.is_finite() { late.max(0.0) } else { 0.0 };
        if late < Self::LINEAR {
            let i = ((late / Self::BIN) as usize).min(Self::BINS - 1);
            if let Some(b) = self.bins.get_mut(i) {
                *b += 1;
            }
        } else {
            if self.over.is_empty() {
                self.over = vec![0; Self::OVER];
            }
            let j = ((late / Self::LINEAR).ln() / Self::RATIO.ln()) as usize;
            if let Some(b) = self.over.get_mut(j.min(Self::OVER - 1)) {
                *b += 1;
            }
        }
        self.count += 1;
        self.max = self.max.max(late);
        self.sum += late;
    }

    /// The `q` quantile (0–1) by nearest rank: the upper edge of the bin
    /// that holds the `⌈q·n⌉`-th smallest value, never above the largest
    /// value seen.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let want = ((self.count as f64) * q.clamp(0.0, 1.0)).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &b) in self.bins.iter().enumerate() {
            seen += u64::from(b);
            if seen >= want {
                return ((i as f64 + 1.0) * Self::BIN).min(self.max);
            }
        }
        for (j, &b) in self.over.iter().enumerate() {
            seen += u64::from(b);
            if seen >= want {
                // The last bin holds everything past a day: known only by
                // the max.
                if j + 1 == Self::OVER {
                    return self.max;
                }
                let edge = Self::LINEAR * Self::RATIO.powi(j as i32 + 1);
                return edge.min(self.max);
            }
        }
        self.max
    }

    /// Largest lateness seen.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Frames counted.
    pub fn count(&self) -> u64 {
        self.count
    }
}

impl Summary {
    /// The summary to print after a failure: nothing when nothing was
    /// sent (a port that could not be opened: the error says it all).
    pub fn after_failure(&self) -> String {
        let sent = self.bytes > 0 || self.frames > 0 || self.on_stop_frames > 0;
        if sent || self.onboard.is_some() {
            self.to_string()
        } else {
            String::new()
        }
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(o) = &self.onboard {
            let to = self.ports.first().map_or("", |p| p.1.as_str());
            if o.targets.is_some() {
                writeln!(f, "followed targets on {to} for {:.3} s", self.elapsed)?;
            } else {
                writeln!(
                    f,
                    "streamed to {to} in {:.3} s (the motion: {:.3} s)",
                    self.elapsed, self.planned_elapsed
                )?;
            }
            if let Some(h) = &self.feed {
                writeln!(f, "{h}")?;
            }
            return write!(f, "{o}");
        }
        let several = self.ports.len() > 1;
        let to = match self.ports.as_slice() {
            [(_, port, _)] => port.clone(),
            p => format!("{} controllers", p.len()),
        };
        match &self.feed {
            // Frames of the motion and frames of the hold apart, finished
            // or not.
            Some(h) => writeln!(
                f,
                "sent {} frames, {} of the plan's {} and {} more for feed hold ({} bytes), to {to} in {:.3} s",
                self.frames,
                self.frames.saturating_sub(h.extra_frames),
                self.planned,
                h.extra_frames,
                self.bytes,
                self.elapsed
            )?,
            _ => writeln!(
                f,
                "sent {} of {} frames ({} bytes) to {to} in {:.3} s",
                self.frames, self.planned, self.bytes, self.elapsed
            )?,
        }
        if let Some(h) = &self.feed {
            writeln!(f, "{h}")?;
        }
        if several {
            for (name, port, bytes) in &self.ports {
                writeln!(f, "  {name}: {bytes} bytes to {port}")?;
            }
        }
        if let (true, Some((axis, d))) = (self.approach_frames > 0, &self.approach_from) {
            writeln!(
                f,
                "approach: {} frames from where the servos were to the start ({axis} the farthest, {})",
                self.approach_frames,
                crate::error::rounded_number(*d)
            )?;
        }
        if self.on_stop_frames > 0 {
            writeln!(
                f,
                "on stop: {} more frames ({})",
                self.on_stop_frames, self.on_stop_done
            )?;
        }
        writeln!(
            f,
            "lateness: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; drift at the end {:+.3} ms",
            self.lateness.quantile(0.5) * 1e3,
            self.lateness.quantile(0.99) * 1e3,
            self.lateness.max() * 1e3,
            self.drift.unwrap_or(self.elapsed - self.planned_elapsed) * 1e3
        )?;
        if let Some(p) = self.pacing {
            writeln!(f, "pacing: {p}")?;
        }
        if self.clamped > 0 {
            writeln!(
                f,
                "clamped: {} setpoints were outside their axis limits (held at min or max)",
                self.clamped
            )?;
        }
        if self.saturated > 0 {
            writeln!(
                f,
                "saturated: {} values were pushed past the controller range by the axis offset (held at out_min or out_max)",
                self.saturated
            )?;
        }
        for (name, r) in &self.replies {
            let of = if several {
                format!(" of {name}")
            } else {
                String::new()
            };
            writeln!(
                f,
                "replies{of}: {} asked, {} lost, {} with a bad checksum, {} asked again",
                r.asked, r.lost, r.bad_checksums, r.retried
            )?;
            // An axis that never answered has no error to show: it says so
            // rather than 0.
            let parts: Vec<String> = r
                .tracking
                .iter()
                .enumerate()
                .map(|(i, (n, u, e))| match r.received.get(i) {
                    Some(0) => format!("{n} no replies"),
                    _ => format!("{n} {e:.3} ({u})"),
                })
                .collect();
            if r.asked == r.lost {
                writeln!(f, "tracking error{of}: no replies received")?;
            } else {
                writeln!(
                    f,
                    "tracking error{of} (max |sent − read back|, axis units (controller units), on the {} replies received): {}",
                    r.asked - r.lost,
                    parts.join(", ")
                )?;
            }
        }
        for (name, cmds, rejected) in &self.simulator {
            let of = if several {
                format!(" of {name}")
            } else {
                String::new()
            };
            writeln!(
                f,
                "simulator{of}: {cmds} commands decoded, {rejected} frames rejected"
            )?;
        }
        Ok(())
    }
}

/// How a stream ended.
#[derive(Debug)]
pub enum Outcome {
    /// Every frame was sent.
    Done(Summary),
    /// Stopped by Ctrl-C after the on-stop action.
    Interrupted(Summary),
}

/// An error that ends a stream, with what was sent.
#[derive(Debug)]
pub struct StreamError {
    /// What happened.
    pub error: anyhow::Error,
    /// What had been sent by then.
    pub summary: Summary,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_and_never_above_the_max() {
        // The report's case: every frame 0.189 ms late, in the bin whose
        // upper edge is 0.190 ms.
        let mut l = Lateness::default();
        for _ in 0..1000 {
            l.add(189e-6);
        }
        assert_eq!(l.quantile(0.99), 189e-6);
        assert_eq!(l.quantile(0.5), 189e-6);
        // 1..=100 µs: by nearest rank, p50 is the 50th value (50 µs), p99
        // the 99th; each is reported as its 10 µs bin's upper edge.
        let mut l = Lateness::default();
        for k in 1..=100 {
            l.add(f64::from(k) * 1e-6);
        }
        assert!(
            (l.quantile(0.5) - 50e-6).abs() < 1e-12,
            "{}",
            l.quantile(0.5)
        );
        assert!((l.quantile(0.99) - 100e-6).abs() < 1e-12);
        assert_eq!(l.max(), 100.0 * 1e-6);
        assert!(l.quantile(0.5) <= l.quantile(0.99) && l.quantile(0.99) <= l.max());
        // Past a second: one value is the max itself.
        let mut l = Lateness::default();
        l.add(2.5);
        assert_eq!(l.quantile(0.99), 2.5);
    }

    #[test]
    fn an_axis_without_replies_says_so_not_a_zero_error() {
        // Issue 30: `on the 0 replies received: pan 0.000 (0)`.
        let replies = |asked, lost, received: Vec<u64>| {
            Summary {
                replies: vec![(
                    "bus".into(),
                    Replies {
                        asked,
                        lost,
                        tracking: vec![("pan".into(), 3, 0.27), ("tilt".into(), 0, 0.0)],
                        received,
                        ..Replies::default()
                    },
                )],
                ..Summary::default()
            }
            .to_string()
        };
        let none = replies(20, 20, vec![0, 0]);
        assert!(
            none.contains("tracking error: no replies received"),
            "{none}"
        );
        assert!(!none.contains("0.000 (0)"), "{none}");
        let one = replies(20, 10, vec![10, 0]);
        assert!(
            one.contains("on the 10 replies received): pan 0.270 (3), tilt no replies"),
            "{one}"
        );
    }

    #[test]
    fn frames_late_by_seconds_have_their_own_median_not_the_max() {
        // Issue 30, bug 3: past 1 s every quantile was the max (a median
        // of 45.6 s printed for a log whose median was 23 s). Frames k =
        // 1..=1000 late by k·0.05 s (0.05 s to 50 s): by nearest rank the
        // median is the 500th, 25 s, p99 the 990th, 49.5 s; each within
        // its bin's 0.01 % above a second, 10 µs below.
        let mut l = Lateness::default();
        for k in 1..=1000 {
            l.add(f64::from(k) * 0.05);
        }
        for (q, want) in [(0.5, 25.0), (0.99, 49.5), (0.01, 0.5), (0.02, 1.0)] {
            let got = l.quantile(q);
            assert!(
                got >= want - 1e-9 && got <= want * 1.0001 + 10e-6,
                "q {q}: {got}, want {want}"
            );
        }
        assert_eq!(l.max(), 50.0);
        // A day and more: the top bin, and the max.
        l.add(1e6);
        assert_eq!(l.quantile(1.0), 1e6);
        l.add(f64::NAN);
        assert_eq!(l.count(), 1002);
    }
}
