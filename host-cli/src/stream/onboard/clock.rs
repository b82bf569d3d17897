//! The MCU's clock as the host sees it (Klipper's `clocksync.py`): a
//! least-squares fit of MCU ticks against host seconds over the last
//! `GetClock` round trips.

use std::collections::VecDeque;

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
        let n = self.samples.len() as f64;
        let (mt, mk) = self
            .samples
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, k)| (a + t / n, b + k / n));
        let span =
            self.samples.back().map_or(0.0, |b| b.0) - self.samples.front().map_or(0.0, |f| f.0);
        let slope = if span > 2.0 {
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (t, k) in &self.samples {
                sxy += (t - mt) * (k - mk);
                sxx += (t - mt) * (t - mt);
            }
            (sxy / sxx).clamp(0.75 * self.hz, 1.25 * self.hz)
        } else {
            self.hz
        };
        (mk - slope * mt, slope)
    }

    pub(super) fn at(&self, t: f64) -> f64 {
        let (a, b) = self.fit();
        a + b * t
    }
}
