//! Motion time from a tick counter, in fixed point.

use super::I16F16;
use crate::Error;

/// A tick counter at `hz` ticks a second, read as motion time: the seconds
/// from one tick to another in [`I16F16`], the nearest multiple of 2⁻¹⁶ s
/// to the exact `ticks / hz`, without a float instruction.
///
/// The ticks are a `u32` counter that may wrap (a SysTick handler's): the
/// interval is taken modulo 2³², so that any interval under 2³² ticks
/// comes out right (49.7 days at 1 kHz). Beyond `I16F16`'s range, 32 768 s
/// (9.1 hours), the time saturates at [`I16F16::MAX`], where every fixed
/// evaluator has long clamped to its end. (A hand-written `(k << 16) /
/// hz` in 32 bits overflows once `k` passes 65 535 ticks: 65 s at 1 kHz.)
///
/// ```
/// use servoease::fixed::{FixedEase, I16F16, TickClock};
/// let clock = TickClock::new(1000)?;
/// // 200 s after a start tick just before the counter wraps.
/// let start = u32::MAX - 499;
/// let now = start.wrapping_add(200_000);
/// assert_eq!(clock.seconds(start, now), I16F16::from_num(200));
/// // A third of a second: the nearest 2⁻¹⁶ s.
/// assert_eq!(clock.seconds(0, 333).to_bits(), (333 * 65536 + 500) / 1000);
/// // A 2 s sine ease, 1.5 s in.
/// let ease = FixedEase::Sine;
/// let u = clock.seconds(start, start.wrapping_add(1500)) / I16F16::from_num(2);
/// assert!(ease.eval(u).pos > I16F16::from_num(0.85));
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickClock {
    hz: u32,
}

impl TickClock {
    /// A clock of `hz` ticks a second.
    ///
    /// # Errors
    /// [`Error::NonPositiveLimit`] for a rate of zero.
    pub const fn new(hz: u32) -> Result<Self, Error> {
        if hz == 0 {
            Err(Error::NonPositiveLimit)
        } else {
            Ok(TickClock { hz })
        }
    }

    /// Its rate in ticks a second.
    pub const fn hz(&self) -> u32 {
        self.hz
    }

    /// The seconds from tick `from` to tick `to` (counted modulo 2³²),
    /// rounded to the nearest 2⁻¹⁶ s (a half up), at most [`I16F16::MAX`].
    pub fn seconds(&self, from: u32, to: u32) -> I16F16 {
        let k = to.wrapping_sub(from);
        let hz = self.hz;
        let bits = if k < 1 << 15 {
            // k·2¹⁶ + hz/2 < 2³¹ + 2³¹: 32-bit division (a Cortex-M0 has
            // no 64-bit one).
            u64::from(((k << 16) + hz / 2) / hz)
        } else {
            // k·2¹⁶ < 2⁴⁸: exact in 64 bits.
            ((u64::from(k) << 16) + u64::from(hz / 2)) / u64::from(hz)
        };
        I16F16::from_bits(i32::try_from(bits).unwrap_or(i32::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Rng;

    #[test]
    fn seconds_are_the_nearest_step_to_the_exact_ratio_across_the_wrap() {
        let mut r = Rng(0x71C);
        for case in 0..200_000u32 {
            let hz = match case % 4 {
                0 => 1000,
                1 => 1 + (r.next() * 100_000.0) as u32,
                2 => u32::MAX - (r.next() * 1000.0) as u32,
                _ => 1 + (r.next() * f64::from(u32::MAX)) as u32,
            };
            let k = match case % 3 {
                0 => (r.next() * 40_000.0) as u32,
                1 => (r.next() * f64::from(u32::MAX)) as u32,
                _ => 32_760 + (r.next() * 20.0) as u32,
            };
            let from = (r.next() * f64::from(u32::MAX)) as u32;
            let clock = TickClock::new(hz);
            assert!(clock.is_ok(), "{hz} Hz refused");
            let Ok(clock) = clock else { continue };
            let got = clock.seconds(from, from.wrapping_add(k));
            // The exact k/hz in units of 2⁻¹⁶, rounded half up, in u128.
            let want = ((u128::from(k) << 17) / u128::from(hz)).div_ceil(2);
            let want = i32::try_from(want).unwrap_or(i32::MAX);
            assert_eq!(got.to_bits(), want, "{k} ticks at {hz} Hz from {from}");
        }
        assert_eq!(TickClock::new(0), Err(Error::NonPositiveLimit));
    }
}
