//! The MCU's clock as the host sees it (Klipper's `clocksync.py`): a
//! least-squares fit of MCU ticks against host seconds over the last
//! `GetClock` round trips.

use std::collections::VecDeque;

/// The fit's bounds, as fractions of the nominal rate.
pub(super) const BOUND: (f64, f64) = (0.75, 1.25);

/// A fit of MCU ticks against host seconds.
pub(super) struct Clock {
    pub(super) samples: VecDeque<(f64, f64)>,
    pub(super) hz: f64,
}

impl Clock {
    pub(super) fn add(&mut self, t: f64, ticks: u32) {
        self.samples.push_back((t, f64::from(ticks)));
        if self.samples.len() > 32 {
            self.samples.pop_front();
        }
    }

    /// `(offset, slope)`: ticks = offset + slope·t; the nominal rate until
    /// the samples span two seconds, and never more than a quarter off it
    /// (a busy host's samples are noisy; an emulated MCU's clock can run
    /// slower than the host's, but not by that much).
    pub(super) fn fit(&self) -> (f64, f64) {
        let (mt, mk) = self.means();
        let slope = self
            .measured()
            .map_or(self.hz, |m| m.clamp(BOUND.0 * self.hz, BOUND.1 * self.hz));
        (mk - slope * mt, slope)
    }

    /// The least-squares slope of the samples, ticks per host second,
    /// unbounded; `None` until they span two seconds.
    pub(super) fn measured(&self) -> Option<f64> {
        let span =
            self.samples.back().map_or(0.0, |b| b.0) - self.samples.front().map_or(0.0, |f| f.0);
        if span <= 2.0 {
            return None;
        }
        let (mt, mk) = self.means();
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (t, k) in &self.samples {
            sxy += (t - mt) * (k - mk);
            sxx += (t - mt) * (t - mt);
        }
        Some(sxy / sxx)
    }

    fn means(&self) -> (f64, f64) {
        let n = self.samples.len() as f64;
        self.samples
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, k)| (a + t / n, b + k / n))
    }

    pub(super) fn at(&self, t: f64) -> f64 {
        let (a, b) = self.fit();
        a + b * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clock(rate: f64, seconds: f64) -> Clock {
        let mut c = Clock {
            samples: VecDeque::new(),
            hz: 1000.0,
        };
        for k in 0..=10 {
            let t = seconds * f64::from(k) / 10.0;
            c.add(5.0 + t, (123.0 + rate * t).round() as u32);
        }
        c
    }

    #[test]
    fn the_fit_is_the_measured_rate_within_its_bounds_and_says_when_not() {
        // Under two seconds: no measurement, the nominal rate.
        let c = clock(600.0, 1.5);
        assert_eq!((c.measured(), c.fit().1), (None, 1000.0));
        // A clock at 0.98 of nominal: measured (to the rounding of the
        // ticks) and used.
        let c = clock(980.0, 4.0);
        let m = c.measured().unwrap();
        assert!((m - 980.0).abs() < 0.1, "{m}");
        assert_eq!(c.fit().1, m);
        // At 0.6 of nominal (QEMU on a starved host): measured as such,
        // the fit held at its bound.
        let c = clock(600.0, 4.0);
        assert!((c.measured().unwrap() - 600.0).abs() < 0.1);
        assert_eq!(c.fit().1, 750.0);
        // Positions on the fitted line: at the mean of the samples the fit
        // passes through their mean.
        let (a, b) = c.fit();
        let (mt, mk) = c.means();
        assert!((a + b * mt - mk).abs() < 1e-9);
    }
}
