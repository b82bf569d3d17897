//! Multi-axis eased moves and servo calibration in fixed point.

use super::{FixedEase, FixedShape, I16F16, ONE16, Scale, mul_shr, to_fixed};
use crate::profile::{Move, ProfileEase, SyncMove, TimeOptimal};
use crate::servo::{Calibration, Mapped, PwmServo};
use crate::{Error, Float, Sample};

/// A move of `A` axes from `from` to `to` in `duration` seconds along one
/// ease `E` ([`FixedEase`] unless said: any [`FixedShape`]), evaluated in
/// fixed point (as [`crate::Move`]).
///
/// ```
/// use servoease::fixed::{FixedEase, FixedMove, I16F16};
/// let q = I16F16::from_num;
/// let mv = FixedMove::new([q(0), q(10)], [q(90), q(-45)], q(2), FixedEase::Sine)?;
/// let mid = mv.eval(q(1));
/// assert_eq!(mid[0].pos, q(45));
/// assert_eq!(mv.eval(q(2))[1].pos, q(-45));
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedMove<const A: usize, E = FixedEase> {
    axes: [AxisMove; A],
    ease: E,
    #[cfg_attr(feature = "defmt", defmt(Debug2Format))]
    duration: I16F16,
    /// `u = t / duration`.
    per_s: Scale,
}

/// One axis of a [`FixedMove`]: raw Q16 start and travel, and the scales
/// of the ease's velocity and acceleration, `travel / duration` and
/// `travel / duration²`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct AxisMove {
    from: i32,
    travel: i32,
    vel: Scale,
    acc: Scale,
}

impl AxisMove {
    /// The position at the ease's `s` (Q30): exactly `from` at 0 and the
    /// end at 1.
    #[inline]
    fn at(&self, s: i32) -> I16F16 {
        I16F16::from_bits(self.from.wrapping_add(mul_shr(self.travel, s, 30)))
    }
}

impl<const A: usize, E: FixedShape> FixedMove<A, E> {
    /// The move, its constants computed with integer division.
    ///
    /// # Errors
    /// [`Error::NonPositiveDuration`] for a duration of 0 or less;
    /// [`Error::OutOfRange`] if a travel reaches 32768 units or a peak
    /// velocity or acceleration 32768 units/s (units/s²).
    pub fn new(
        from: [I16F16; A],
        to: [I16F16; A],
        duration: I16F16,
        ease: E,
    ) -> Result<Self, Error> {
        let d = i64::from(duration.to_bits());
        if d <= 0 {
            return Err(Error::NonPositiveDuration);
        }
        let (pv, pa) = ease.peaks();
        let mut axes = [AxisMove::default(); A];
        for (ax, (f, t)) in axes.iter_mut().zip(from.iter().zip(&to)) {
            let (from, travel) = (f.to_bits(), i64::from(t.to_bits()) - i64::from(f.to_bits()));
            let travel = i32::try_from(travel)
                .ok()
                .filter(|&t| t != i32::MIN)
                .ok_or(Error::OutOfRange)?;
            // travel/duration = travel/d and travel/duration² =
            // travel·2¹⁶/d² (raws in Q16).
            let vel = Scale::ratio(i64::from(travel), d)?;
            let acc = vel.ratio_by(d)?;
            if vel.magnitude_q16(pv) >= 1 << 31 || acc.magnitude_q16(pa) >= 1 << 31 {
                return Err(Error::OutOfRange);
            }
            *ax = AxisMove {
                from,
                travel,
                vel,
                acc,
            };
        }
        Ok(FixedMove {
            axes,
            ease,
            duration,
            // u (Q16) = t (Q16) · 2¹⁶/d.
            per_s: Scale::ratio(1 << 16, d)?,
        })
    }

    /// The fixed-point form of a float move's endpoints and duration,
    /// rounded to `I16F16`, along `ease`.
    ///
    /// # Errors
    /// As [`FixedMove::new`]; [`Error::OutOfRange`] for values outside
    /// `I16F16`.
    pub fn from_float<F: Float>(
        from: [F; A],
        to: [F; A],
        duration: F,
        ease: E,
    ) -> Result<Self, Error> {
        let (mut f, mut t) = ([I16F16::ZERO; A], [I16F16::ZERO; A]);
        for ((fk, tk), (a, b)) in f.iter_mut().zip(t.iter_mut()).zip(from.iter().zip(&to)) {
            *fk = to_fixed(*a)?;
            *tk = to_fixed(*b)?;
        }
        FixedMove::new(f, t, to_fixed(duration)?, ease)
    }

    /// A float [`Move`]'s endpoints and duration, rounded to `I16F16`,
    /// along `ease` (the fixed form of the move's own ease).
    ///
    /// # Errors
    /// As [`FixedMove::from_float`].
    pub fn from_move<F: Float, G>(mv: &Move<F, G, A>, ease: E) -> Result<Self, Error> {
        Self::from_float(mv.start, mv.end, mv.duration, ease)
    }

    /// Seconds.
    pub fn duration(&self) -> I16F16 {
        self.duration
    }

    /// The ease every axis follows.
    pub fn ease(&self) -> &E {
        &self.ease
    }

    /// Where each axis starts.
    pub fn start(&self) -> [I16F16; A] {
        self.axes.map(|ax| I16F16::from_bits(ax.from))
    }

    /// Where each axis ends: exactly what [`FixedMove::eval`] gives at the
    /// end.
    pub fn end(&self) -> [I16F16; A] {
        self.axes
            .map(|ax| I16F16::from_bits(ax.from.wrapping_add(ax.travel)))
    }

    /// Each axis's position alone at `t` seconds (as [`FixedMove::eval`],
    /// without the velocity and acceleration: a third of the multiplies,
    /// for an executor that only sets outputs).
    pub fn positions(&self, t: I16F16) -> [I16F16; A] {
        let (s, _, _) = self.ease.eval_raw(self.fraction(t));
        self.axes.map(|ax| ax.at(s))
    }

    /// `u = t / duration` in Q16, `t` clamped to the move.
    fn fraction(&self, t: I16F16) -> i32 {
        let t = t.to_bits().clamp(0, self.duration.to_bits());
        self.per_s.apply_round(t).min(ONE16)
    }

    /// Each axis at `t` seconds from the start (clamped to the move):
    /// exactly `from` at the start and `to` at the end (where the ease's
    /// position is exactly 0 and 1).
    pub fn eval(&self, t: I16F16) -> [Sample<I16F16>; A] {
        let (s, v, a) = self.ease.eval_raw(self.fraction(t));
        let mut out = [Sample::default(); A];
        for (o, ax) in out.iter_mut().zip(&self.axes) {
            *o = Sample {
                pos: ax.at(s),
                vel: I16F16::from_bits(ax.vel.apply(v)),
                acc: I16F16::from_bits(ax.acc.apply(a)),
            };
        }
        out
    }
}

impl<const A: usize> FixedMove<A> {
    /// The move as integers: each axis's start and end and the duration
    /// (raw `I16F16` bits), and the ease as the link carries it (its own
    /// `I16F16` parameters): what a build script writes into a firmware
    /// for [`FixedMove::from_raw`], or a host sends to an MCU.
    ///
    /// ```
    /// use servoease::fixed::{FixedEase, FixedMove, I16F16};
    /// let q = I16F16::from_num::<f64>;
    /// let e = FixedEase::const_accel(q(0.25), q(0.75))?;
    /// let mv = FixedMove::new([q(0.0), q(10.0)], [q(90.0), q(-45.0)], q(2.0), e)?;
    /// let (from, to, duration, shape) = mv.to_raw()?;
    /// assert_eq!((from, duration), ([0, 10 << 16], 2 << 16));
    /// assert_eq!(FixedMove::from_raw(from, to, duration, &shape), Ok(mv));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// Never for a move built by the constructors (the type allows no
    /// other).
    pub fn to_raw(&self) -> Result<([i32; A], [i32; A], i32, crate::proto::link::Shape), Error> {
        use crate::proto::link::{LinkShape, Numeric};
        let bits = |x: [I16F16; A]| x.map(I16F16::to_bits);
        let shape = self.ease.link_shape(Numeric::I16F16)?;
        Ok((
            bits(self.start()),
            bits(self.end()),
            self.duration.to_bits(),
            shape,
        ))
    }

    /// The move of [`FixedMove::to_raw`]'s integers, its constants worked
    /// out again as [`FixedMove::new`] does.
    ///
    /// # Errors
    /// As [`FixedMove::new`] and [`FixedEase::from_shape`].
    pub fn from_raw(
        from: [i32; A],
        to: [i32; A],
        duration: i32,
        shape: &crate::proto::link::Shape,
    ) -> Result<Self, Error> {
        let q = |x: [i32; A]| x.map(I16F16::from_bits);
        let ease = FixedEase::from_shape(shape)?;
        FixedMove::new(q(from), q(to), I16F16::from_bits(duration), ease)
    }

    /// A synchronized move planned in float ([`SyncMove`]), its endpoints,
    /// duration and switching fractions rounded to `I16F16`: every axis
    /// along the slowest axis's time-optimal shape, as in float.
    ///
    /// ```
    /// use servoease::{AccelShape, Limits, SyncMove, Profile};
    /// use servoease::fixed::{FixedMove, I16F16};
    /// let lim = Limits::new(180.0f32, 720.0)?;
    /// let mv = SyncMove::synchronized([0.0; 3], [90.0, -45.0, 30.0], [lim; 3], AccelShape::Sine)?
    ///     .ok_or(servoease::Error::ZeroDistance)?;
    /// let fx = FixedMove::from_sync(&mv)?;
    /// let t = 0.3;
    /// let (want, got) = (mv.eval(t), fx.eval(I16F16::from_num(t)));
    /// assert!((got[0].pos.to_num::<f32>() - want[0].pos).abs() < 1e-2);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As [`FixedMove::from_float`] and [`FixedEase::from_profile`].
    pub fn from_sync<F: Float>(mv: &SyncMove<F, A>) -> Result<Self, Error> {
        Self::from_move(mv, FixedEase::from_profile(&mv.ease)?)
    }
}

impl FixedMove<1> {
    /// A rest-to-rest time-optimal move planned in float
    /// ([`TimeOptimal::trapezoid`], [`TimeOptimal::sine`]) as a one-axis
    /// move along its shape ([`FixedEase::from_profile`]), rounded to
    /// `I16F16`.
    ///
    /// ```
    /// use servoease::{Limits, Profile, TimeOptimal};
    /// use servoease::fixed::{FixedMove, I16F16};
    /// let tr = TimeOptimal::trapezoid(0.0f64, 90.0, Limits::new(180.0, 720.0)?)?;
    /// let fx = FixedMove::from_profile(&tr)?;
    /// let got = fx.eval(I16F16::from_num(0.4))[0];
    /// assert!((got.vel.to_num::<f64>() - tr.eval(0.4).vel).abs() < 0.05);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NoFixedForm`] for a move that starts in motion
    /// ([`TimeOptimal::retarget`]); [`Error::NonPositiveDuration`] for one
    /// that goes nowhere; as [`FixedMove::from_float`].
    pub fn from_profile<F: Float>(p: &TimeOptimal<F>) -> Result<Self, Error> {
        if p.v_start != F::ZERO {
            return Err(Error::NoFixedForm);
        }
        let ease = ProfileEase::new(p).ok_or(Error::NonPositiveDuration)?;
        Self::from_float(
            [p.start],
            [p.end],
            p.duration,
            FixedEase::from_profile(&ease)?,
        )
    }
}

impl Scale {
    /// The constant divided by `d > 0` (a raw Q16 duration, so the real
    /// constant is multiplied by 2¹⁶/d).
    fn ratio_by(self, d: i64) -> Result<Self, Error> {
        Scale::ratio_shr(i64::from(self.m) << 16, d, self.sh)
    }

    /// `|constant · x|` in raw Q16 for a raw Q16 `x ≥ 0`, in `i64`.
    fn magnitude_q16(self, x: i64) -> i64 {
        ((i128::from(self.m.unsigned_abs()) * i128::from(x)) >> self.sh.min(127)) as i64
    }
}

/// A [`Calibration`] in fixed point: user units (`I16F16`) to controller
/// units, with the same limits, reversal, offset and rounding (halves away
/// from zero).
///
/// ```
/// use servoease::fixed::{FixedCalibration, I16F16};
/// let cal = FixedCalibration::new(I16F16::from_num(-90), I16F16::from_num(90), 4000, 8000, 0)?;
/// assert_eq!(cal.map(I16F16::from_num(45)).value, 7000);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedCalibration {
    user_min: i32,
    user_max: i32,
    out_min: i32,
    out_max: i32,
    offset: i32,
    /// Q16 controller units per raw Q16 user unit.
    per_unit: Scale,
    /// Q16: `out_min + offset`, and the controller range's low and high
    /// ends (worked out once for [`FixedCalibration::value`]).
    base: i32,
    lo: i32,
    hi: i32,
}

impl FixedCalibration {
    /// `user_min..user_max` onto `out_min..out_max`, then `offset`
    /// controller units added (as [`Calibration::new`] with
    /// [`Calibration::with_offset`]; reversed when `out_min > out_max`).
    ///
    /// # Errors
    /// [`Error::ParametersOutOfOrder`] unless `user_min < user_max`;
    /// [`Error::EmptyRange`] if `out_min == out_max`; [`Error::OutOfRange`]
    /// if the user range is 32768 or more, or the controller range with
    /// the offset leaves ±2¹⁵ units (the mapped value then would not fit
    /// `I16F16`).
    pub fn new(
        user_min: I16F16,
        user_max: I16F16,
        out_min: i32,
        out_max: i32,
        offset: i32,
    ) -> Result<Self, Error> {
        let (lo, hi) = (user_min.to_bits(), user_max.to_bits());
        if lo >= hi {
            return Err(Error::ParametersOutOfOrder);
        }
        if out_min == out_max {
            return Err(Error::EmptyRange);
        }
        if i64::from(hi) - i64::from(lo) >= 1 << 31 {
            return Err(Error::OutOfRange);
        }
        let (omin, omax) = (out_min.min(out_max), out_min.max(out_max));
        let reach = i64::from(offset.unsigned_abs());
        if i64::from(omax) + reach >= 1 << 15 || i64::from(omin) - reach < -(1 << 15) {
            return Err(Error::OutOfRange);
        }
        Ok(FixedCalibration {
            user_min: lo,
            user_max: hi,
            out_min,
            out_max,
            offset,
            base: (out_min + offset) << 16,
            lo: omin << 16,
            hi: omax << 16,
            per_unit: Scale::ratio(
                (i64::from(out_max) - i64::from(out_min)) << 16,
                i64::from(hi) - i64::from(lo),
            )?,
        })
    }

    /// `cal` with its user limits rounded to `I16F16`.
    ///
    /// # Errors
    /// As [`FixedCalibration::new`]; [`Error::OutOfRange`] if a limit is
    /// outside `I16F16`.
    pub fn from_float<F: Float>(cal: &Calibration<F>) -> Result<Self, Error> {
        let (lo, hi) = cal.user_range();
        let (o0, o1) = cal.out_range();
        FixedCalibration::new(to_fixed(lo)?, to_fixed(hi)?, o0, o1, cal.offset())
    }

    /// [`FixedCalibration::map`]'s value alone (an executor's every tick).
    #[inline]
    pub fn value(&self, x: I16F16) -> i32 {
        let x = x.to_bits().clamp(self.user_min, self.user_max);
        let raw = (self.base + self.per_unit.apply(x - self.user_min)).clamp(self.lo, self.hi);
        // Halves away from zero.
        if raw >= 0 {
            (raw + (1 << 15)) >> 16
        } else {
            -((-raw + (1 << 15)) >> 16)
        }
    }

    /// `x` in controller units, as [`Calibration::map`].
    pub fn map(&self, x: I16F16) -> Mapped {
        let x = x.to_bits();
        let clamped = x < self.user_min || x > self.user_max;
        let x = x.clamp(self.user_min, self.user_max);
        // Q16 controller units: out_min + (x − min)·per_unit + offset.
        let raw = ((self.out_min + self.offset) << 16) + self.per_unit.apply(x - self.user_min);
        let (lo, hi) = (
            self.out_min.min(self.out_max),
            self.out_min.max(self.out_max),
        );
        let saturated = raw < (lo << 16) - (1 << 15) || raw > (hi << 16) + (1 << 15);
        let raw = raw.clamp(lo << 16, hi << 16);
        // Halves away from zero.
        let v = if raw >= 0 {
            (raw + (1 << 15)) >> 16
        } else {
            -((-raw + (1 << 15)) >> 16)
        };
        Mapped {
            value: v,
            clamped,
            saturated,
        }
    }
}

impl<P: embedded_hal::pwm::SetDutyCycle> PwmServo<P> {
    /// [`PwmServo::set`] in fixed point, through a
    /// [`FixedCalibration`] (integer instructions only).
    ///
    /// # Errors
    /// The PWM's own error.
    pub fn set_fixed(&mut self, cal: &FixedCalibration, x: I16F16) -> Result<Mapped, P::Error> {
        self.set_mapped(cal.map(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Ease, PiecewiseSine};

    fn q(x: f64) -> I16F16 {
        I16F16::from_num(x)
    }

    #[test]
    fn moves_are_within_1e4_of_the_travel_of_f64_and_exact_at_the_ends() {
        let ease = FixedEase::piecewise_sine(q(0.2), q(0.8)).unwrap();
        let fl = PiecewiseSine::new(0.2f64, 0.8).unwrap();
        let fl = PiecewiseSine::new(q(0.2).to_num(), q(0.8).to_num()).unwrap_or(fl);
        let (from, to, dur) = ([0.0, 10.0, -100.0], [90.0, -45.0, 3000.0], 2.5);
        let mv = FixedMove::from_float(from, to, dur, ease).unwrap();
        for k in 0..=2500 {
            let t = f64::from(k) * 0.001;
            let got = mv.eval(q(t));
            let tq = q(t).to_num::<f64>();
            let w = fl.eval(tq / dur);
            for a in 0..3 {
                let travel = to[a] - from[a];
                let want = from[a] + travel * w.pos;
                let e = (got[a].pos.to_num::<f64>() - want).abs() / travel.abs();
                assert!(e <= 1e-4, "axis {a} at {t}: {e}");
                let v = travel / dur * w.vel;
                let peak_v = (travel / dur * fl.peak_velocity()).abs();
                assert!(
                    (got[a].vel.to_num::<f64>() - v).abs() <= 1e-3 * peak_v,
                    "{t}"
                );
            }
        }
        assert_eq!(mv.eval(q(0.0)).map(|s| s.pos), [q(0.0), q(10.0), q(-100.0)]);
        assert_eq!(
            mv.eval(q(2.5)).map(|s| s.pos),
            [q(90.0), q(-45.0), q(3000.0)]
        );
        assert_eq!(
            mv.eval(q(99.0)).map(|s| s.pos),
            [q(90.0), q(-45.0), q(3000.0)]
        );
    }

    /// Synchronized and single-axis time-optimal moves planned in f64 and
    /// evaluated in fixed point: positions within 10⁻⁴ of each axis's
    /// travel plus what rounding the duration to 2⁻¹⁶ s moves a point by
    /// (the peak speed times 2⁻¹⁷ s), the ends exact.
    #[test]
    fn time_optimal_moves_are_within_1e4_of_the_travel_of_f64() {
        use crate::{AccelShape, Limits, Profile, SyncMove, TimeOptimal};
        const SHIFT: f64 = 1.0 / 131072.0;
        let mut seed = 0xfeed_u64;
        let mut rnd = |lo: f64, hi: f64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        for k in 0..60 {
            let shape = if k % 2 == 0 {
                AccelShape::Sine
            } else {
                AccelShape::Constant
            };
            let lims = [(); 3].map(|_| Limits::new(rnd(20.0, 300.0), rnd(100.0, 3000.0)).unwrap());
            let from = [(); 3].map(|_| rnd(-100.0, 100.0));
            let to = [(); 3].map(|_| rnd(-100.0, 100.0));
            let mv = SyncMove::synchronized(from, to, lims, shape)
                .unwrap()
                .unwrap();
            let fx = FixedMove::from_sync(&mv).unwrap();
            let one = TimeOptimal::plan(from[0], 0.0, to[0], lims[0], shape).unwrap();
            let fx1 = FixedMove::from_profile(&one).unwrap();
            for i in 0..=500 {
                let t = mv.duration() * f64::from(i) / 500.0;
                let tq = q(t);
                let (got, want) = (fx.eval(tq), mv.eval(tq.to_num()));
                for a in 0..3 {
                    let e = (got[a].pos.to_num::<f64>() - want[a].pos).abs();
                    let slack =
                        mv.ease.peaks()[0] * (to[a] - from[a]).abs() / mv.duration() * SHIFT;
                    assert!(
                        e <= 1e-4 * (to[a] - from[a]).abs() + slack,
                        "{k} axis {a} at {t}: {e}"
                    );
                }
                let t1 = one.duration() * f64::from(i) / 500.0;
                let e =
                    (fx1.eval(q(t1))[0].pos.to_num::<f64>() - one.eval(q(t1).to_num()).pos).abs();
                let slack = one.peak_velocity() * SHIFT;
                assert!(
                    e <= 1e-4 * (to[0] - from[0]).abs() + slack,
                    "{k} one axis at {t1}: {e}"
                );
            }
            assert_eq!(fx.eval(q(1e4)).map(|s| s.pos), to.map(q));
            for i in 0..=50 {
                let t = q(mv.duration() * f64::from(i) / 50.0);
                assert_eq!(fx.positions(t), fx.eval(t).map(|s| s.pos));
            }
            assert_eq!(fx.end(), to.map(q));
            assert_eq!(fx.start(), from.map(q));
        }
        let lim = Limits::new(100.0, 400.0).unwrap();
        let moving = TimeOptimal::retarget(0.0, 50.0, 10.0, lim).unwrap();
        assert_eq!(FixedMove::from_profile(&moving), Err(Error::NoFixedForm));
    }

    #[test]
    fn moves_beyond_the_type_are_refused() {
        let e = FixedEase::Sine;
        assert_eq!(
            FixedMove::new([q(-20000.0)], [q(20000.0)], q(10.0), e),
            Err(Error::OutOfRange)
        );
        // 1000 units in 0.05 s: 31 416 units/s peak, 2·10⁶ units/s².
        assert_eq!(
            FixedMove::new([q(0.0)], [q(1000.0)], q(0.05), e),
            Err(Error::OutOfRange)
        );
        assert_eq!(
            FixedMove::new([q(0.0)], [q(1.0)], q(0.0), e),
            Err(Error::NonPositiveDuration)
        );
        assert!(FixedMove::new([q(0.0)], [q(1000.0)], q(1.0), e).is_ok());
        // Short moves fit (their acceleration constant's quotient is
        // beyond 2³¹ before its shift).
        for (travel, dur) in [(21.0, 0.388), (5.0, 0.05), (1.0, 0.02)] {
            let mv = FixedMove::new([q(0.0)], [q(travel)], q(dur), e).unwrap();
            let d = q(dur).to_num::<f64>();
            let want = travel * core::f64::consts::PI.powi(2) / 2.0 / (d * d);
            let got = mv.eval(I16F16::ZERO)[0].acc.to_num::<f64>();
            assert!(
                (got - want).abs() <= 1e-4 * want,
                "{travel} in {dur}: {got} {want}"
            );
        }
    }

    #[test]
    fn calibration_maps_as_the_float_one() {
        let cals = [
            Calibration::new(-90.0f64, 90.0, 4000, 8000).unwrap(),
            Calibration::new(0.0f64, 180.0, 1000, 2000)
                .unwrap()
                .reversed()
                .with_offset(10),
            Calibration::new(-150.0f64, 150.0, 0, 4095)
                .unwrap()
                .with_offset(-30),
        ];
        for cal in &cals {
            let fx = FixedCalibration::from_float(cal).unwrap();
            for k in -4000..=4000 {
                let x = q(f64::from(k) * 0.061);
                let xf = x.to_num::<f64>();
                let (want, got) = (cal.map(xf), fx.map(x));
                assert_eq!(
                    (got.clamped, got.saturated),
                    (want.clamped, want.saturated),
                    "{xf}"
                );
                // Equal, but where the exact value is a hair from a half.
                let (lo, hi) = cal.user_range();
                let (o0, o1) = cal.out_range();
                let exact = f64::from(o0)
                    + (xf.clamp(lo, hi) - lo) / (hi - lo) * f64::from(o1 - o0)
                    + f64::from(cal.offset());
                if (exact.fract().abs() - 0.5).abs() > 1e-3 {
                    assert_eq!(got.value, want.value, "{xf}");
                }
            }
        }
    }

    #[test]
    fn a_fixed_calibration_sets_the_duty_the_float_one_sets() {
        let cal = Calibration::new(-90.0_f64, 90.0, 1000, 2000)
            .unwrap()
            .with_offset(7);
        let fx = FixedCalibration::from_float(&cal).unwrap();
        let new = || PwmServo::new(crate::onboard::RecordingPwm(0), 900, 2100).unwrap();
        let (mut a, mut b) = (new(), new());
        for k in -1000..=1000 {
            let x = I16F16::from_bits(k * 6143);
            let xf = x.to_num::<f64>();
            // Where the exact pulse is a hair from a half, either rounding
            // is right.
            let exact = 1007.0 + (xf + 90.0) / 180.0 * 1000.0;
            if (exact.fract() - 0.5).abs() < 1e-3 {
                continue;
            }
            let (ma, mb) = (a.set(&cal, xf).unwrap(), b.set_fixed(&fx, x).unwrap());
            assert_eq!(ma, mb, "{xf}");
            assert_eq!(a.duty(), b.duty(), "{xf}");
        }
    }

    /// The executor's `value` against `map` (and, through it, the float
    /// calibration's tests): every user value, reversed and offset
    /// ranges, clamped at both ends.
    #[test]
    fn the_value_alone_is_the_mapped_value() {
        let mut seed = 0x0ca1_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as i32
        };
        let mut checked = 0;
        for (lo, hi, o0, o1, off) in [
            (-90.0, 90.0, 1000, 2000, 0),
            (-45.0, 135.0, 2500, 500, -12),
            (0.0, 300.0, -1000, 30000, 7),
            (-1.0, 1.0, 0, 4095, 0),
        ] {
            let Ok(cal) = FixedCalibration::new(q(lo), q(hi), o0, o1, off) else {
                continue;
            };
            for _ in 0..20_000 {
                let x = I16F16::from_bits(next() % (400 << 16));
                assert_eq!(cal.value(x), cal.map(x).value, "{x} on {lo}..{hi}");
                checked += 1;
            }
        }
        assert_eq!(checked, 80_000);
    }
}
