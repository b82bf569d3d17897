//! From user units to what a servo receives: axis calibration with clamping
//! that is reported, and an embedded-hal 1.0 PWM servo driver.
//!
//! ```
//! use servoease::{Calibration, Mapped};
//! // 0..180 degrees onto 1000..2000 µs, reversed, trimmed by +10 µs.
//! let cal = Calibration::new(0.0_f32, 180.0, 1000, 2000)?.reversed().with_offset(10);
//! assert_eq!(cal.map(90.0), Mapped { value: 1510, clamped: false, saturated: false });
//! // 2000 + 10 leaves the controller range: kept at 2000, and reported as
//! // saturated (the setpoint itself was inside the axis limits).
//! assert_eq!(cal.map(0.0), Mapped { value: 2000, clamped: false, saturated: true });
//! // 200 is outside the axis limits: clamped to 180, then mapped.
//! assert_eq!(cal.map(200.0), Mapped { value: 1010, clamped: true, saturated: false });
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::error::{Error, finite};
use embedded_hal::pwm::SetDutyCycle;

/// A value in controller units, and whether getting there took a clamp, for
/// each of the two causes apart.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Mapped {
    /// Controller units (µs, quarter-µs, ticks, …).
    pub value: i32,
    /// `true` if the setpoint was outside the axis's limits (or NaN) and was
    /// clamped to them.
    pub clamped: bool,
    /// `true` if the mapped value (after the offset) left the controller
    /// range (or a servo's pulse limits) and was held at its edge.
    pub saturated: bool,
}

/// A linear map from an axis's user units (degrees, millimetres) to
/// controller units (pulse width, ticks), with limits, reversal and a trim
/// offset.
///
/// `user_min..user_max` maps onto `out_min..out_max` (`out_min > out_max`
/// is allowed and reverses the axis, as does [`Calibration::reversed`]).
/// A setpoint outside `user_min..user_max` is clamped there and reported
/// as [`Mapped::clamped`]. The offset (controller units) is added after
/// mapping, and the result is kept inside the controller range
/// `min(out)..max(out)`, reported as [`Mapped::saturated`].
/// Rounding is to the nearest controller unit, halves away from zero.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration<F> {
    user_min: F,
    user_max: F,
    out_min: i32,
    out_max: i32,
    offset: i32,
}

impl<F: Float> Calibration<F> {
    /// `user_min..user_max` onto `out_min..out_max`.
    ///
    /// # Errors
    /// [`Error::NotFinite`], [`Error::ParametersOutOfOrder`] unless
    /// `user_min < user_max`, [`Error::EmptyRange`] if `out_min == out_max`.
    pub fn new(user_min: F, user_max: F, out_min: i32, out_max: i32) -> Result<Self, Error> {
        let (user_min, user_max) = (finite(user_min)?, finite(user_max)?);
        if user_min >= user_max {
            return Err(Error::ParametersOutOfOrder);
        }
        if out_min == out_max {
            return Err(Error::EmptyRange);
        }
        Ok(Calibration {
            user_min,
            user_max,
            out_min,
            out_max,
            offset: 0,
        })
    }

    /// The same calibration running the other way.
    pub fn reversed(self) -> Self {
        Calibration {
            out_min: self.out_max,
            out_max: self.out_min,
            ..self
        }
    }

    /// The same calibration with a trim of `offset` controller units.
    pub fn with_offset(self, offset: i32) -> Self {
        Calibration { offset, ..self }
    }

    /// The trim, in controller units.
    pub fn offset(&self) -> i32 {
        self.offset
    }

    /// User-unit limits.
    pub fn user_range(&self) -> (F, F) {
        (self.user_min, self.user_max)
    }

    /// Controller units at `user_min` and `user_max` (before the offset).
    pub fn out_range(&self) -> (i32, i32) {
        (self.out_min, self.out_max)
    }

    /// Maps a setpoint to controller units, in `F` itself (no `f64` on a
    /// target without a double-precision FPU): exact for controller ranges
    /// up to 2²⁴ in `f32`.
    pub fn map(&self, x: F) -> Mapped {
        let clamped = !(x >= self.user_min && x <= self.user_max);
        let x = x.clamp(self.user_min, self.user_max);
        let (o0, o1) = (F::from_i32(self.out_min), F::from_i32(self.out_max));
        let frac = (x - self.user_min) / (self.user_max - self.user_min);
        let raw = o0 + (o1 - o0) * frac + F::from_i32(self.offset);
        let (lo, hi) = (o0.min(o1), o0.max(o1));
        let saturated = raw < lo - F::HALF || raw > hi + F::HALF;
        let v = round_half_away(raw.clamp(lo, hi));
        Mapped {
            value: v.clamp(
                self.out_min.min(self.out_max),
                self.out_min.max(self.out_max),
            ),
            clamped,
            saturated,
        }
    }

    /// The user-unit value a controller value stands for (the inverse map,
    /// without clamping), e.g. to report a position read back.
    pub fn unmap(&self, value: i32) -> F {
        let (o0, o1) = (f64::from(self.out_min), f64::from(self.out_max));
        let frac = (f64::from(value) - f64::from(self.offset) - o0) / (o1 - o0);
        self.user_min + (self.user_max - self.user_min) * F::from_f64(frac)
    }
}

/// Nearest integer, halves away from zero, saturating at the `i32` range.
fn round_half_away<F: Float>(x: F) -> i32 {
    let r = if x >= F::ZERO {
        (x + F::HALF).floor()
    } else {
        -((-x + F::HALF).floor())
    };
    r.to_i32()
}

/// A hobby servo on a PWM channel: pulse widths in microseconds, turned into
/// a duty cycle at the channel's period, within the servo's pulse limits.
///
/// Duty is `round(pulse·max_duty/period)` computed in `u64`, so it cannot
/// overflow for any `max_duty_cycle` (a `u16`) and any period up to
/// `u32::MAX` µs.
///
/// Any `embedded-hal` 1.0 [`SetDutyCycle`] drives it: a HAL's PWM channel
/// on a board (an `embassy-rp` or `stm32` channel, a PCA9685's), or, as
/// here, a stand-in that records the duty (a 12-bit counter):
///
/// ```
/// use embedded_hal::pwm::{ErrorType, SetDutyCycle};
/// struct Pwm(u16);
/// impl ErrorType for Pwm {
///     type Error = core::convert::Infallible;
/// }
/// impl SetDutyCycle for Pwm {
///     fn max_duty_cycle(&self) -> u16 {
///         4095
///     }
///     fn set_duty_cycle(&mut self, d: u16) -> Result<(), Self::Error> {
///         self.0 = d;
///         Ok(())
///     }
/// }
/// use servoease::PwmServo;
/// let mut servo = PwmServo::new(Pwm(0), 1000, 2000)?; // 20 ms period
/// let applied = servo.set_pulse_us(1500).unwrap();
/// assert_eq!(applied.value, 1500);
/// assert_eq!(servo.pwm().0, 307); // 1500/20000 of 4095, rounded
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct PwmServo<P> {
    pwm: P,
    /// The duty last set.
    duty: u16,
    period_us: u32,
    min_us: u32,
    max_us: u32,
}

/// The PWM period hobby servos expect: 20 ms (50 Hz).
pub const DEFAULT_PERIOD_US: u32 = 20_000;

impl<P: SetDutyCycle> PwmServo<P> {
    /// A servo accepting pulses from `min_us` to `max_us` at the default
    /// 20 ms period.
    ///
    /// # Errors
    /// As [`PwmServo::with_period`].
    pub fn new(pwm: P, min_us: u32, max_us: u32) -> Result<Self, Error> {
        Self::with_period(pwm, DEFAULT_PERIOD_US, min_us, max_us)
    }

    /// A servo with its own PWM period.
    ///
    /// # Errors
    /// [`Error::NonPositiveDuration`] for a zero period,
    /// [`Error::ParametersOutOfOrder`] unless `min_us ≤ max_us ≤ period`.
    pub fn with_period(pwm: P, period_us: u32, min_us: u32, max_us: u32) -> Result<Self, Error> {
        if period_us == 0 {
            return Err(Error::NonPositiveDuration);
        }
        if min_us > max_us || max_us > period_us {
            return Err(Error::ParametersOutOfOrder);
        }
        Ok(PwmServo {
            pwm,
            period_us,
            min_us,
            max_us,
            duty: 0,
        })
    }

    /// The duty value for a pulse of `us` (after limiting).
    pub fn duty_for(&self, us: u32) -> u16 {
        let us = us.clamp(self.min_us, self.max_us);
        let max = self.pwm.max_duty_cycle();
        // A timer counting microseconds (its top the period): the duty is
        // the pulse itself, `(us·p + p/2)/p`, with no division at all.
        if u32::from(max) == self.period_us {
            return u16::try_from(us).unwrap_or(max);
        }
        // Every servo period fits 16 bits of µs: then the product and the
        // rounding fit 32 bits, and the division is one instruction on a
        // Cortex-M3/M4 (a short routine on an M0) instead of a 64-bit
        // division routine. The same value either way.
        if let (Ok(us16), Ok(period)) = (u16::try_from(us), u16::try_from(self.period_us)) {
            let (p, m) = (u32::from(period), u32::from(max));
            let duty = (u32::from(us16) * m + p / 2) / p;
            return u16::try_from(duty.min(m)).unwrap_or(u16::MAX);
        }
        let period = u64::from(self.period_us);
        let duty = (u64::from(us) * u64::from(max) + period / 2) / period;
        u16::try_from(duty.min(u64::from(max))).unwrap_or(u16::MAX)
    }

    /// Sets a pulse of `us` microseconds, limited to the servo's range,
    /// as [`PwmServo::set_pulse_us`]; the duty set comes back (an executor's
    /// every tick: nothing else worked out).
    ///
    /// # Errors
    /// The PWM's own error.
    #[inline]
    pub fn drive_us(&mut self, us: u32) -> Result<u16, P::Error> {
        let duty = self.duty_for(us);
        self.pwm.set_duty_cycle(duty)?;
        self.duty = duty;
        Ok(duty)
    }

    /// Sets a pulse of `us` microseconds, limited to the servo's range; the
    /// pulse applied and whether it was limited come back.
    ///
    /// # Errors
    /// The PWM's own error.
    pub fn set_pulse_us(&mut self, us: u32) -> Result<Mapped, P::Error> {
        let applied = us.clamp(self.min_us, self.max_us);
        let duty = self.duty_for(us);
        self.pwm.set_duty_cycle(duty)?;
        self.duty = duty;
        Ok(Mapped {
            value: i32::try_from(applied).unwrap_or(i32::MAX),
            clamped: false,
            saturated: applied != us,
        })
    }

    /// Maps a user-unit setpoint through `cal` (whose controller units are
    /// µs) and sets it: clamped as the calibration clamped it, saturated if
    /// the calibration or the servo's pulse limits held it at an edge.
    ///
    /// # Errors
    /// The PWM's own error.
    pub fn set<F: Float>(&mut self, cal: &Calibration<F>, x: F) -> Result<Mapped, P::Error> {
        self.set_mapped(cal.map(x))
    }

    /// Sets the pulse of a calibration's mapping, keeping its flags.
    pub(crate) fn set_mapped(&mut self, m: Mapped) -> Result<Mapped, P::Error> {
        let us = u32::try_from(m.value.max(0)).unwrap_or(0);
        let out = self.set_pulse_us(us)?;
        Ok(Mapped {
            clamped: m.clamped,
            saturated: out.saturated || m.saturated,
            ..out
        })
    }

    /// Switches the output off (duty 0: most servos then go limp).
    ///
    /// # Errors
    /// The PWM's own error.
    pub fn off(&mut self) -> Result<(), P::Error> {
        self.pwm.set_duty_cycle(0)?;
        self.duty = 0;
        Ok(())
    }

    /// The duty cycle last set (0 before any, and after [`PwmServo::off`]).
    pub fn duty(&self) -> u16 {
        self.duty
    }

    /// The PWM channel.
    pub fn pwm(&self) -> &P {
        &self.pwm
    }

    /// Gives the PWM channel back.
    pub fn release(self) -> P {
        self.pwm
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::pwm::ErrorType;
    use proptest::prelude::*;

    /// Records every duty cycle set.
    struct Recorder {
        max: u16,
        log: std::vec::Vec<u16>,
    }

    impl ErrorType for Recorder {
        type Error = core::convert::Infallible;
    }

    impl SetDutyCycle for Recorder {
        fn max_duty_cycle(&self) -> u16 {
            self.max
        }
        fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
            assert!(duty <= self.max);
            self.log.push(duty);
            Ok(())
        }
    }

    #[test]
    fn the_duty_is_the_64_bit_rounding_for_every_pulse_and_period() {
        for (max, period) in [
            (4095, 20_000),
            (65_535, 65_535),
            (20_000, 20_000),
            (1000, 3000),
            (65_535, 100_000),
        ] {
            let s = PwmServo::with_period(
                Recorder {
                    max,
                    log: std::vec::Vec::new(),
                },
                period,
                0,
                period,
            )
            .unwrap();
            for us in (0..=period).step_by(7).chain([period]) {
                let want =
                    (u64::from(us) * u64::from(max) + u64::from(period) / 2) / u64::from(period);
                assert_eq!(
                    u64::from(s.duty_for(us)),
                    want.min(u64::from(max)),
                    "{us} of {period} at {max}"
                );
            }
        }
    }

    #[test]
    fn calibration_maps_rounds_and_reports_clamps() {
        let cal = Calibration::new(-90.0_f64, 90.0, 1000, 2000).unwrap();
        assert_eq!(
            cal.map(0.0),
            Mapped {
                value: 1500,
                clamped: false,
                saturated: false
            }
        );
        assert_eq!(cal.map(-90.0).value, 1000);
        assert_eq!(cal.map(90.0).value, 2000);
        // 1000 + 1000·(0.09 + 90)/180 = 1500.5 → 1501 (half away from zero).
        assert_eq!(cal.map(0.09).value, 1501);
        assert_eq!(cal.map(0.08).value, 1500);
        assert_eq!(
            cal.map(100.0),
            Mapped {
                value: 2000,
                clamped: true,
                saturated: false
            }
        );
        assert_eq!(
            cal.map(f64::NAN),
            Mapped {
                value: 1000,
                clamped: true,
                saturated: false
            }
        );
        assert_eq!(
            cal.map(f64::INFINITY),
            Mapped {
                value: 2000,
                clamped: true,
                saturated: false
            }
        );
        let rev = cal.reversed();
        assert_eq!(rev.map(-90.0).value, 2000);
        assert_eq!(rev.map(45.0).value, 1250);
        let trim = cal.with_offset(-20);
        assert_eq!(trim.map(0.0).value, 1480);
        // The trim, not the setpoint, leaves the controller range.
        assert_eq!(
            trim.map(-90.0),
            Mapped {
                value: 1000,
                clamped: false,
                saturated: true
            }
        );
        // A reversed axis trimmed by +20: its min maps to 2000 + 20.
        let rev_trim = cal.reversed().with_offset(20);
        assert_eq!(
            rev_trim.map(-90.0),
            Mapped {
                value: 2000,
                clamped: false,
                saturated: true
            }
        );
        assert_eq!(rev_trim.map(90.0).value, 1020);
        // Both causes at once: outside the limits, and the trim pushes past.
        assert_eq!(
            rev_trim.map(-100.0),
            Mapped {
                value: 2000,
                clamped: true,
                saturated: true
            }
        );
        assert!((cal.unmap(1250) - -45.0).abs() < 1e-12);
        assert_eq!(
            Calibration::new(1.0, 1.0, 0, 10),
            Err(Error::ParametersOutOfOrder)
        );
        assert_eq!(Calibration::new(0.0, 1.0, 10, 10), Err(Error::EmptyRange));
    }

    #[test]
    fn pwm_duty_is_exact_for_several_resolutions() {
        for max in [255u16, 1000, 4095, 20_000, 65_535] {
            let mut s = PwmServo::new(
                Recorder {
                    max,
                    log: std::vec::Vec::new(),
                },
                500,
                2500,
            )
            .unwrap();
            for us in [400u32, 500, 1000, 1500, 2000, 2500, 3000] {
                let r = s.set_pulse_us(us).unwrap();
                let applied = us.clamp(500, 2500);
                assert_eq!(
                    r,
                    Mapped {
                        value: applied as i32,
                        clamped: false,
                        saturated: applied != us
                    }
                );
                // Independent: exact rational rounding in u128.
                let want = ((applied as u128 * max as u128 * 2 + 20_000) / 40_000) as u16;
                assert_eq!(*s.pwm().log.last().unwrap(), want, "max {max} us {us}");
            }
            s.off().unwrap();
            assert_eq!(*s.pwm().log.last().unwrap(), 0);
        }
        let cal = Calibration::new(0.0_f32, 180.0, 1000, 2000).unwrap();
        let mut s = PwmServo::new(
            Recorder {
                max: 20_000,
                log: std::vec::Vec::new(),
            },
            1100,
            1900,
        )
        .unwrap();
        assert_eq!(
            s.set(&cal, 90.0).unwrap(),
            Mapped {
                value: 1500,
                clamped: false,
                saturated: false
            }
        );
        assert_eq!(s.pwm().log, [1500]);
        assert_eq!(
            s.set(&cal, 0.0).unwrap(),
            Mapped {
                value: 1100,
                clamped: false,
                saturated: true
            }
        );
        assert!(
            PwmServo::with_period(
                Recorder {
                    max: 1,
                    log: std::vec::Vec::new()
                },
                0,
                0,
                0
            )
            .is_err()
        );
        assert!(
            PwmServo::new(
                Recorder {
                    max: 1,
                    log: std::vec::Vec::new()
                },
                2000,
                1000
            )
            .is_err()
        );
        assert!(
            PwmServo::new(
                Recorder {
                    max: 1,
                    log: std::vec::Vec::new()
                },
                1000,
                30_000
            )
            .is_err()
        );
    }

    proptest! {
        #[test]
        fn mapping_is_within_range_and_monotone(a in -1000.0..1000.0f64, b in -1000.0..1000.0f64, x in proptest::num::f64::ANY, lo in -5000i32..5000, span in 1i32..5000) {
            prop_assume!(a < b);
            let cal = Calibration::new(a, b, lo, lo + span).unwrap();
            let m = cal.map(x);
            prop_assert!(m.value >= lo && m.value <= lo + span);
            prop_assert_eq!(m.clamped, !(x >= a && x <= b));
            prop_assert!(!m.saturated, "no offset: nothing leaves the controller range");
            let y = a + (b - a) * 0.3;
            let z = a + (b - a) * 0.7;
            prop_assert!(cal.map(y).value <= cal.map(z).value);
        }
    }
}
