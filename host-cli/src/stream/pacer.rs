//! How a stream waits for each frame's deadline: sleeping, spinning, or
//! sleeping until a sleep wakes up too late.

use super::summary::PacingReport;
use std::time::{Duration, Instant};

/// How a stream waits for each frame's deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Pacing {
    /// Sleep while that keeps frames on time: once more than 1 in 200
    /// sleeps (and at least 3) has woken up too late (more than 1 ms, or
    /// half a frame period if that is shorter), spin from then on. A
    /// frame is late only when its sleep was, so p99 lateness stays under
    /// the bound while sleeping, at a fraction of the CPU.
    #[default]
    Auto,
    /// Sleep to 200 µs before each deadline, then spin: the least CPU.
    Sleep,
    /// Spin to every deadline: one core busy throughout, and the most
    /// precise where sleeps wake up late (virtual machines, power saving).
    Spin,
}

/// Waits for deadlines the [`Pacing`] way, and remembers whether it spun.
#[derive(Debug)]
pub(crate) struct Pacer {
    spinning: bool,
    adapt: bool,
    /// An `Auto` sleep that wakes up later than this turns spinning on.
    too_late: Duration,
    /// The worst wake-up seen, for the summary.
    worst: Duration,
    /// Sleeps, and those that woke up later than `too_late`.
    sleeps: u64,
    late: u64,
    timer: Option<Timer>,
}

impl Pacer {
    /// Sleeps end this long before the deadline; the rest is spun.
    const SPIN: Duration = Duration::from_micros(200);

    pub(crate) fn new(pacing: Pacing, rate_hz: f64) -> Self {
        let half_period = Duration::from_secs_f64(0.5 / rate_hz);
        Pacer {
            spinning: pacing == Pacing::Spin,
            adapt: pacing == Pacing::Auto,
            too_late: half_period.min(Duration::from_millis(1)),
            worst: Duration::ZERO,
            sleeps: 0,
            late: 0,
            timer: None,
        }
    }

    /// Auto turns spinning on once this many late wakes are more than
    /// 1 / `LATE_SHARE` of the sleeps.
    const LATE_MIN: u64 = 3;
    const LATE_SHARE: u64 = 200;

    pub(crate) fn wait_until(&mut self, due: Instant) {
        loop {
            let now = Instant::now();
            if now >= due {
                return;
            }
            let left = due - now;
            if !self.spinning && left > Self::SPIN {
                let want = left - Self::SPIN;
                sleep_until(&mut self.timer, now, want);
                self.woke(now.elapsed().saturating_sub(want));
            } else {
                // Spinning, but giving the core to any other thread that
                // wants it (the simulator's, on a machine with few cores):
                // a yield with nothing else to run returns at once.
                std::thread::yield_now();
            }
        }
    }

    /// A sleep woke up `late` after the time asked.
    fn woke(&mut self, late: Duration) {
        self.worst = self.worst.max(late);
        self.sleeps += 1;
        if late > self.too_late {
            self.late += 1;
            if self.adapt
                && self.late >= Self::LATE_MIN
                && self.late * Self::LATE_SHARE > self.sleeps
            {
                self.spinning = true;
            }
        }
    }

    /// How it paced, for the summary.
    pub(crate) fn report(&self) -> PacingReport {
        PacingReport {
            spun: self.spinning,
            switched: self.spinning && self.adapt,
            worst_wake: self.worst,
            sleeps: self.sleeps,
            late_wakes: self.late,
        }
    }
}

/// Sleeps until `want` after `from`: on Linux on a `timerfd` set to an
/// absolute time of the monotonic clock `Instant` reads (`TimerFd`,
/// `TFD_TIMER_ABSTIME`: no time lost between reading the clock and going
/// to sleep, however the thread is scheduled), elsewhere by a relative
/// sleep.
fn sleep_until(timer: &mut Option<Timer>, from: Instant, want: Duration) {
    #[cfg(target_os = "linux")]
    {
        use nix::sys::time::TimeSpec;
        use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};
        if timer.is_none() {
            *timer = TimerFd::new(ClockId::CLOCK_MONOTONIC, TimerFlags::TFD_CLOEXEC).ok();
        }
        if let (Some(t), Ok(now)) = (
            timer.as_ref(),
            nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC),
        ) {
            let left = want.saturating_sub(from.elapsed());
            // A zero expiration disarms the timer: at least a nanosecond.
            let left = left.max(Duration::from_nanos(1));
            let at = now + TimeSpec::from_duration(left);
            if t.set(
                Expiration::OneShot(at),
                TimerSetTimeFlags::TFD_TIMER_ABSTIME,
            )
            .is_ok()
            {
                loop {
                    match t.wait() {
                        Err(nix::errno::Errno::EINTR) => continue,
                        Ok(()) => return,
                        Err(_) => break,
                    }
                }
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = timer;
    std::thread::sleep(want.saturating_sub(from.elapsed()));
}

/// The timer [`sleep_until`] sleeps on (Linux: a timerfd; elsewhere none).
#[cfg(target_os = "linux")]
type Timer = nix::sys::timerfd::TimerFd;
#[cfg(not(target_os = "linux"))]
type Timer = ();

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    /// `n` sleeps of `p`, every `every`-th of them `late`, the others on
    /// time.
    fn sleeps(p: &mut Pacer, n: u64, every: u64, late: Duration) {
        for k in 1..=n {
            p.woke(if k % every == 0 { late } else { MS / 10 });
        }
    }

    #[test]
    fn auto_pacing_spins_once_late_wakes_would_make_p99_late() {
        // 500 Hz: half a period is 1 ms, the bound. One late wake in 1000
        // (p99 of the frames on time): it sleeps on.
        let mut p = Pacer::new(Pacing::Auto, 500.0);
        sleeps(&mut p, 10_000, 1000, MS * 3 / 2);
        assert!(!p.spinning);
        assert_eq!(
            p.report().to_string(),
            "slept (10 of 10000 sleeps woke up over the bound, the latest 1.5 ms late)"
        );
        // One in 100, as this machine's vCPUs: 1 % of the frames late, p99
        // at the bound: it spins, after 3 late of fewer than 600.
        let mut p = Pacer::new(Pacing::Auto, 500.0);
        sleeps(&mut p, 300, 100, MS * 3 / 2);
        assert!(p.spinning);
        assert_eq!(p.late, 3);
        assert_eq!(
            p.report().to_string(),
            "spun after 3 of 300 sleeps woke up over the bound (the latest 1.5 ms late)"
        );
        // Two late wakes at the very start are not enough.
        let mut p = Pacer::new(Pacing::Auto, 500.0);
        p.woke(MS * 2);
        p.woke(MS * 2);
        assert!(!p.spinning);
        p.woke(MS * 2);
        assert!(p.spinning);
        // 2 kHz: half a period, 0.25 ms, is the tighter bound.
        let mut p = Pacer::new(Pacing::Auto, 2000.0);
        sleeps(&mut p, 30, 10, MS * 3 / 10);
        assert!(p.spinning);
        // 50 Hz: 1 ms still, not half of 20 ms.
        let mut p = Pacer::new(Pacing::Auto, 50.0);
        sleeps(&mut p, 30, 10, MS * 9 / 10);
        assert!(!p.spinning);
        sleeps(&mut p, 30, 10, MS * 11 / 10);
        assert!(p.spinning);
    }

    #[test]
    fn sleep_and_spin_pacing_never_change() {
        let mut p = Pacer::new(Pacing::Sleep, 500.0);
        p.woke(MS * 50);
        assert!(!p.spinning);
        assert_eq!(
            p.report().to_string(),
            "slept (1 of 1 sleeps woke up over the bound, the latest 50.0 ms late)"
        );
        let p = Pacer::new(Pacing::Spin, 500.0);
        assert!(p.spinning && p.report().to_string() == "spun");
    }

    #[test]
    fn waiting_never_returns_before_the_deadline() {
        for pacing in [Pacing::Auto, Pacing::Sleep, Pacing::Spin] {
            let mut p = Pacer::new(pacing, 500.0);
            let start = Instant::now();
            for k in 1..=5u32 {
                let due = start + MS * 2 * k;
                p.wait_until(due);
                assert!(Instant::now() >= due, "{pacing:?}");
            }
        }
    }
}
