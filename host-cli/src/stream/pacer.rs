//! How a stream waits for each frame's deadline: sleeping, spinning, or
//! sleeping until a sleep wakes up too late.

use super::summary::PacingReport;
use std::time::{Duration, Instant};

/// How a stream waits for each frame's deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Pacing {
    /// Sleep, until a sleep wakes up too late (more than 1 ms, or half a
    /// frame period if that is shorter): spin from then on.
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
        }
    }

    pub(crate) fn wait_until(&mut self, due: Instant) {
        loop {
            let now = Instant::now();
            if now >= due {
                return;
            }
            let left = due - now;
            if !self.spinning && left > Self::SPIN {
                let want = left - Self::SPIN;
                std::thread::sleep(want);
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
        if self.adapt && late > self.too_late {
            self.spinning = true;
        }
    }

    /// How it paced, for the summary.
    pub(crate) fn report(&self) -> PacingReport {
        PacingReport {
            spun: self.spinning,
            switched: self.spinning && self.adapt,
            worst_wake: self.worst,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn auto_pacing_spins_once_a_sleep_wakes_up_too_late() {
        // 500 Hz: half a period is 1 ms, the bound.
        let mut p = Pacer::new(Pacing::Auto, 500.0);
        p.woke(MS * 9 / 10);
        assert!(!p.spinning && p.report().to_string() == "slept");
        p.woke(MS * 3 / 2);
        assert!(p.spinning);
        assert_eq!(
            p.report().to_string(),
            "spun after a sleep woke up 1.5 ms late"
        );
        // 2 kHz: half a period, 0.25 ms, is the tighter bound.
        let mut p = Pacer::new(Pacing::Auto, 2000.0);
        p.woke(MS * 3 / 10);
        assert!(p.spinning);
        // 50 Hz: 1 ms still, not half of 20 ms.
        let mut p = Pacer::new(Pacing::Auto, 50.0);
        p.woke(MS * 11 / 10);
        assert!(p.spinning);
    }

    #[test]
    fn sleep_and_spin_pacing_never_change() {
        let mut p = Pacer::new(Pacing::Sleep, 500.0);
        p.woke(MS * 50);
        assert!(!p.spinning && p.report().to_string() == "slept");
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
