//! The closed-form eases in fixed point, their constants computed once
//! with integer division.

use super::trig::quarter;
use super::{I16F16, ONE16, ONE30, Scale, mul_shr, round_shr, to_fixed};
use crate::profile::{AccelShape, AnyEase, ProfileEase};
use crate::{Error, Float, Sample};

/// 2/π in Q30.
const TWO_OVER_PI: i64 = 683565276;
/// π/2 in Q30.
const PI_2: i64 = 1686629713;
/// π²/2 in Q28.
const PI2_2: i32 = 1324675879;
/// 1/π in Q30.
const INV_PI: i64 = 341782638;

/// An ease in fixed point: the closed forms of [`crate::ease`] (linear,
/// sine, cubic, piecewise sine, constant acceleration) and the shapes of
/// rest-to-rest time-optimal moves ([`ProfileEase`]), evaluated with
/// integer instructions only.
///
/// ```
/// use servoease::fixed::{FixedEase, I16F16};
/// let e = FixedEase::piecewise_sine(I16F16::from_num(0.2), I16F16::from_num(0.8))?;
/// let s = e.eval(I16F16::from_num(0.5));
/// assert_eq!(s.pos, I16F16::from_num(0.5));
/// assert_eq!(e.eval(I16F16::ONE).pos, I16F16::ONE);
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FixedEase {
    /// [`crate::Linear`]
    Linear,
    /// [`crate::Sine`]
    Sine,
    /// [`crate::Cubic`]
    Cubic,
    /// [`crate::PiecewiseSine`]
    PiecewiseSine(Pieces),
    /// [`crate::ConstAccel`]; also the shape of a rest-to-rest
    /// time-optimal trapezoid or triangle ([`AccelShape::Constant`]).
    ConstAccel(Pieces),
    /// [`crate::SineAccel`], the shape of a rest-to-rest time-optimal move
    /// with [`AccelShape::Sine`]: up to `t1` the acceleration is a half sine
    /// (velocity `V·(1 − cos(πu/t1))/2`), then a constant velocity `V`,
    /// and from `t2` the mirror image; `V = 2/(1 + t2 − t1)`.
    SineAccel(Pieces),
    /// [`crate::SCurveEase`]: a jerk-limited move's seven phases
    /// ([`FixedEase::s_curve`]).
    SCurve(Jerks),
}

/// The constants of a fixed-point S-curve ([`FixedEase::s_curve`]):
/// each phase's position and velocity where it starts, worked out once so
/// that evaluation multiplies by the phase's own fraction of a ramp.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Jerks {
    /// The jerk ramp and the acceleration hold, Q16 fractions of the move.
    ramp: i32,
    hold: i32,
    /// `x = t/ramp` in Q30 from `t` in Q16.
    per_ramp: Scale,
    /// Cruise velocity and peak acceleration, Q16.
    vel: i32,
    acc: i32,
    /// Velocity (Q16) and position (Q30) at the end of the first ramp and
    /// of the hold; the first ramp's position, and the position where the
    /// cruise starts (Q30).
    v1: i32,
    v2: i32,
    p1: i32,
    p2: i32,
    p3: i32,
}

/// The constants of a three-piece ease (ease-in up to `k1`, a constant
/// velocity to `k2`, ease-out after it), worked out once by its
/// constructor ([`FixedEase::piecewise_sine`], [`FixedEase::const_accel`],
/// [`FixedEase::sine_accel`]) so that evaluation only multiplies: opaque,
/// compared and copied as a whole; [`Pieces::breaks`] gives `k1` and `k2`.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pieces {
    /// `k1`, `k2` (or `t1`, `t2`) in Q16.
    k1: i32,
    k2: i32,
    /// Ease-in: its argument from `u`, position, velocity, acceleration.
    arg1: Scale,
    pos1: Scale,
    vel1: Scale,
    acc1: Scale,
    /// Middle: position from `u` in Q30 and the velocity in Q16.
    pos_mid: Scale,
    pos_mid0: i32,
    vel_mid: i32,
    /// Ease-out, as the ease-in.
    arg3: Scale,
    pos3: Scale,
    vel3: Scale,
    acc3: Scale,
    /// Peak |velocity| and |acceleration|, Q16.
    peak_v: i64,
    peak_a: i64,
}

/// `0 ≤ k ≤ 1`, raw Q16.
fn unit(k: I16F16) -> Result<i32, Error> {
    let r = k.to_bits();
    if (0..=ONE16).contains(&r) {
        Ok(r)
    } else {
        Err(Error::OutOfRange)
    }
}

/// `|c| < 2^15`: a velocity or acceleration the type holds.
fn fits(c: Scale) -> Result<Scale, Error> {
    if c.below(15) {
        Ok(c)
    } else {
        Err(Error::OutOfRange)
    }
}

impl FixedEase {
    /// [`crate::PiecewiseSine::new`] in fixed point.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] unless `0 ≤ k1, k2 ≤ 1`, or if the ease-in or
    /// ease-out is so short (below 10⁻⁴) that its acceleration reaches
    /// 32768; [`Error::ParametersOutOfOrder`] if `k1 > k2`.
    pub fn piecewise_sine(k1: I16F16, k2: I16F16) -> Result<Self, Error> {
        let (k1, k2) = (unit(k1)?, unit(k2)?);
        if k1 > k2 {
            return Err(Error::ParametersOutOfOrder);
        }
        let rest = ONE16 - k2;
        // f = k1·2/π + k2 − k1 + (1 − k2)·2/π, in Q46 and Q30.
        let f46 = i64::from(k1 + rest) * TWO_OVER_PI + (i64::from(k2 - k1) << 30);
        let f30 = f46 >> 16;
        let inv_f = Scale::ratio(1 << 46, f46)?;
        let vel = inv_f.shr(14);
        let mut p = Pieces {
            k1,
            k2,
            pos_mid: inv_f,
            pos_mid0: ((i64::from(k1) * TWO_OVER_PI) >> 16) as i32 - (k1 << 14),
            vel_mid: inv_f.apply(ONE30 >> 14),
            vel1: vel,
            vel3: vel,
            ..Pieces::default()
        };
        p.peak_v = i64::from(p.vel_mid);
        if k1 > 0 {
            p.arg1 = Scale::ratio(1 << 16, i64::from(k1))?;
            p.pos1 = Scale::ratio(i64::from(k1) * TWO_OVER_PI, f46)?;
            p.acc1 = fits(Scale::ratio(PI_2 << 16, i64::from(k1) * f30)?)?.shr(14);
            p.peak_a = i64::from(p.acc1.apply(ONE30));
        }
        if rest > 0 {
            p.arg3 = Scale::ratio(1 << 16, i64::from(rest))?;
            p.pos3 = Scale::ratio(i64::from(rest) * TWO_OVER_PI, f46)?;
            p.acc3 = fits(Scale::ratio(PI_2 << 16, i64::from(rest) * f30)?)?.shr(14);
            p.peak_a = p.peak_a.max(i64::from(p.acc3.apply(ONE30)));
        }
        Ok(FixedEase::PiecewiseSine(p))
    }

    /// [`crate::ConstAccel::new`] in fixed point.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] unless `0 ≤ t1, t2 ≤ 1`, or if the
    /// acceleration `v0/t1` or `v0/(1 − t2)` reaches 32768;
    /// [`Error::ParametersOutOfOrder`] if `t1 > t2`.
    pub fn const_accel(t1: I16F16, t2: I16F16) -> Result<Self, Error> {
        let (mut p, den) = Pieces::cruise(t1, t2)?;
        // a = v0/t1 = 2³³ / (den·t1) (reals from Q16 raws); s = a·u²/2.
        for (k, (vel, pos)) in [
            (p.k1, (&mut p.vel1, &mut p.pos1)),
            (ONE16 - p.k2, (&mut p.vel3, &mut p.pos3)),
        ] {
            if k > 0 {
                *vel = fits(Scale::ratio(1 << 33, den * i64::from(k))?)?;
                *pos = Scale::ratio(1 << 32, den * i64::from(k))?;
                p.peak_a = p.peak_a.max(i64::from(vel.apply(ONE16)));
            }
        }
        p.acc1 = p.vel1;
        p.acc3 = p.vel3;
        Ok(FixedEase::ConstAccel(p))
    }

    /// The [`FixedEase::SineAccel`] shape speeding up until `t1` and
    /// slowing down from `t2`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] unless `0 ≤ t1, t2 ≤ 1`, or if the peak
    /// acceleration `(π/2)·V/t1` or `(π/2)·V/(1 − t2)` reaches 32768;
    /// [`Error::ParametersOutOfOrder`] if `t1 > t2`.
    pub fn sine_accel(t1: I16F16, t2: I16F16) -> Result<Self, Error> {
        let (mut p, den) = Pieces::cruise(t1, t2)?;
        // With V/2 = 2¹⁶/den (reals from Q16 raws), over a ramp of length
        // k: s = (V/2)·u − V·k/(2π)·sin θ, v = (V/2)·(1 − cos θ),
        // a = (π/2)·(V/k)·sin θ, θ = πu/k (2u/k quarter turns).
        // V applied to (1 − cos θ)/2 in Q30, to Q16.
        let v = p.pos_mid.shr(14);
        for (k, (arg, pos, vel, acc)) in [
            (p.k1, (&mut p.arg1, &mut p.pos1, &mut p.vel1, &mut p.acc1)),
            (
                ONE16 - p.k2,
                (&mut p.arg3, &mut p.pos3, &mut p.vel3, &mut p.acc3),
            ),
        ] {
            if k > 0 {
                let k64 = i64::from(k);
                *arg = Scale::ratio(2 << 16, k64)?;
                *pos = Scale::ratio(k64 * INV_PI, den)?.shr(30);
                *vel = v;
                *acc = fits(Scale::ratio(PI_2 << 3, den * k64)?)?.shr(14);
                p.peak_a = p.peak_a.max(i64::from(acc.apply(ONE30)));
            }
        }
        Ok(FixedEase::SineAccel(p))
    }

    /// [`crate::SCurveEase::new`] in fixed point: jerk ramps of `ramp`
    /// and acceleration holds of `hold`, as fractions of the move.
    ///
    /// ```
    /// use servoease::fixed::{FixedEase, I16F16};
    /// use servoease::{Ease, SCurveEase};
    /// let (r, h) = (I16F16::from_num(0.125), I16F16::from_num(0.125));
    /// let fx = FixedEase::s_curve(r, h)?;
    /// let fl = SCurveEase::new(0.125f64, 0.125)?;
    /// let u = 0.3;
    /// let got = fx.eval(I16F16::from_num(u)).pos.to_num::<f64>();
    /// assert!((got - fl.eval(u).pos).abs() < 2e-5);
    /// assert_eq!(fx.split(), Some((r, h)));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::OutOfRange`] unless `ramp > 0`, `hold ≥ 0` and
    /// `4·ramp + 2·hold ≤ 1`, or if the peak acceleration reaches 32768.
    pub fn s_curve(ramp: I16F16, hold: I16F16) -> Result<Self, Error> {
        let (r, h) = (ramp.to_bits(), hold.to_bits());
        if r <= 0 || h < 0 || i64::from(r) * 4 + i64::from(h) * 2 > i64::from(ONE16) {
            return Err(Error::OutOfRange);
        }
        // v = 1/(1 − 2r − h), a = v/(r + h) (the cruise's half covers ½).
        let den = i64::from(ONE16 - 2 * r - h);
        let vel = (1i64 << 32) / den;
        let acc = (vel << 16) / i64::from(r + h);
        if acc >= 1 << 31 {
            return Err(Error::OutOfRange);
        }
        let (vel, acc) = (vel as i32, acc as i32);
        let ar = i64::from(acc) * i64::from(r);
        let mut j = Jerks {
            ramp: r,
            hold: h,
            per_ramp: Scale::ratio(1 << 30, i64::from(r))?,
            vel,
            acc,
            // a·r/2; a·r²/6 (Q24·Q16 = Q40, to Q30).
            v1: (ar >> 17) as i32,
            p1: ((((ar >> 8) * i64::from(r)) / 6) >> 10) as i32,
            ..Jerks::default()
        };
        // Where each phase ends is where the next starts: the phases'
        // own formulas at their ends, so that no step is left between.
        let (p2, v2, _) = j.hold_phase(h);
        (j.p2, j.v2) = (p2, v2);
        let (p3, _, _) = j.ramp_down(r);
        j.p3 = p3;
        Ok(FixedEase::SCurve(j))
    }

    /// The ease of a link [`Shape`](crate::proto::link::Shape) whose words
    /// are `I16F16` bits ([`LinkShape`](crate::proto::link::LinkShape)
    /// gives the shape of one): a dwell moves as [`FixedEase::Linear`]
    /// between equal ends.
    ///
    /// ```
    /// use servoease::fixed::{FixedEase, I16F16};
    /// use servoease::proto::link::{LinkShape, Numeric, Shape, Word};
    /// let e = FixedEase::sine_accel(I16F16::from_num(0.25), I16F16::from_num(0.5))?;
    /// let shape = e.link_shape(Numeric::I16F16)?;
    /// let (t1, t2) = (Word::from_bits(1 << 14), Word::from_bits(1 << 15));
    /// assert_eq!(shape, Shape::SineAccel { t1, t2 });
    /// assert_eq!(FixedEase::from_shape(&shape), Ok(e));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// As the constructors; [`Error::NoFixedForm`] for a Hermite piece
    /// (no ease: its velocities are its own).
    pub fn from_shape(shape: &crate::proto::link::Shape) -> Result<Self, Error> {
        use crate::proto::link::{Shape, Word};
        let q = Word::to_fixed;
        match *shape {
            Shape::Dwell | Shape::Linear => Ok(FixedEase::Linear),
            Shape::Sine => Ok(FixedEase::Sine),
            Shape::Cubic => Ok(FixedEase::Cubic),
            Shape::PiecewiseSine { k1, k2 } => FixedEase::piecewise_sine(q(k1), q(k2)),
            Shape::ConstAccel { t1, t2 } => FixedEase::const_accel(q(t1), q(t2)),
            Shape::SineAccel { t1, t2 } => FixedEase::sine_accel(q(t1), q(t2)),
            Shape::SCurve { ramp, hold } => FixedEase::s_curve(q(ramp), q(hold)),
            Shape::Hermite { .. } => Err(Error::NoFixedForm),
        }
    }

    /// The shape of a rest-to-rest time-optimal move, its switching
    /// fractions `t1` (end of the speed-up) and `t2` (start of the
    /// slow-down) rounded to `I16F16`: [`FixedEase::ConstAccel`] or
    /// [`FixedEase::SineAccel`] by the move's [`AccelShape`].
    ///
    /// # Errors
    /// As [`FixedEase::const_accel`] and [`FixedEase::sine_accel`].
    pub fn from_profile<F: Float>(e: &ProfileEase<F>) -> Result<Self, Error> {
        let (shape, t1, t2) = e.switches();
        let (t1, t2) = (to_fixed(t1)?, to_fixed(t2)?);
        match shape {
            AccelShape::Constant => FixedEase::const_accel(t1, t2),
            AccelShape::Sine => FixedEase::sine_accel(t1, t2),
        }
    }

    /// The fixed-point form of a float ease, its parameters rounded to
    /// `I16F16`.
    ///
    /// # Errors
    /// As the constructors; [`Error::NoFixedForm`] for the keyed and
    /// velocity-keyed eases, which are [`crate::fixed::FixedKeyed`]s (or
    /// take [`crate::fixed::FixedAnyEase::from_float`] for any ease).
    pub fn from_float<F: Float, const N: usize>(e: &AnyEase<F, N>) -> Result<Self, Error> {
        match e {
            AnyEase::Linear => Ok(FixedEase::Linear),
            AnyEase::Sine => Ok(FixedEase::Sine),
            AnyEase::Cubic => Ok(FixedEase::Cubic),
            AnyEase::PiecewiseSine(p) => {
                FixedEase::piecewise_sine(to_fixed(p.k1())?, to_fixed(p.k2())?)
            }
            AnyEase::ConstAccel(c) => FixedEase::const_accel(to_fixed(c.t1())?, to_fixed(c.t2())?),
            AnyEase::Profile(p) => FixedEase::from_profile(p),
            _ => Err(Error::NoFixedForm),
        }
    }

    /// The switching fractions of a three-piece ease (`k1, k2` of
    /// [`FixedEase::piecewise_sine`], `t1, t2` of the others): what its
    /// constructor took, to send or store the ease. `None` for the eases
    /// without parameters.
    ///
    /// ```
    /// use servoease::fixed::{FixedEase, I16F16};
    /// let (t1, t2) = (I16F16::from_num(0.25), I16F16::from_num(0.75));
    /// assert_eq!(FixedEase::sine_accel(t1, t2)?.split(), Some((t1, t2)));
    /// assert_eq!(FixedEase::Cubic.split(), None);
    /// # Ok::<(), servoease::Error>(())
    /// ```
    pub fn split(&self) -> Option<(I16F16, I16F16)> {
        match self {
            FixedEase::Linear | FixedEase::Sine | FixedEase::Cubic => None,
            FixedEase::PiecewiseSine(p) | FixedEase::ConstAccel(p) | FixedEase::SineAccel(p) => {
                Some((I16F16::from_bits(p.k1), I16F16::from_bits(p.k2)))
            }
            FixedEase::SCurve(j) => Some((I16F16::from_bits(j.ramp), I16F16::from_bits(j.hold))),
        }
    }

    /// The peak |velocity| and |acceleration| of the normalized ease, raw
    /// Q16.
    pub(crate) fn peaks(&self) -> (i64, i64) {
        match self {
            FixedEase::Linear => (i64::from(ONE16), 0),
            // π/2 and π²/2; 3/2 and 6.
            FixedEase::Sine => ((PI_2 + (1 << 13)) >> 14, i64::from(round_shr(PI2_2, 12))),
            FixedEase::Cubic => (3 << 15, 6 << 16),
            FixedEase::PiecewiseSine(p) | FixedEase::ConstAccel(p) | FixedEase::SineAccel(p) => {
                (p.peak_v, p.peak_a)
            }
            FixedEase::SCurve(j) => (i64::from(j.vel), i64::from(j.acc)),
        }
    }

    /// Whether a move of `travel` (raw Q16) in `duration` (raw Q16
    /// seconds) along this ease keeps its peak velocity and acceleration
    /// below 32768 units/s (units/s²), as [`FixedMove::new`](super::FixedMove::new)
    /// requires: products compared, no division (an MCU's check of every
    /// output of every segment it takes).
    pub(crate) fn fits(&self, travel: i64, duration: i64) -> bool {
        if duration <= 0 {
            return false;
        }
        let (pv, pa) = self.peaks();
        let (t, d) = (
            u128::from(travel.unsigned_abs()),
            u128::from(duration.unsigned_abs()),
        );
        let (pv, pa) = (u128::from(pv.unsigned_abs()), u128::from(pa.unsigned_abs()));
        // |travel|/d · pv < 2³¹ and |travel|·2¹⁶/d² · pa < 2³¹ (raw Q16).
        t * pv < (d << 31) && t * pa < (d * d) << 15
    }

    /// Position, velocity and acceleration at `u` (clamped to `[0, 1]`).
    pub fn eval(&self, u: I16F16) -> Sample<I16F16> {
        let (s, v, a) = self.eval_raw(u.to_bits());
        Sample {
            pos: I16F16::from_bits(round_shr(s, 14)),
            vel: I16F16::from_bits(v),
            acc: I16F16::from_bits(a),
        }
    }

    /// `(s` in Q30, `v` and `a` in Q16`)` at `u` in Q16, clamped; `s` is
    /// exactly 0 and 1 at the ends.
    #[inline(never)]
    pub(crate) fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        let u = u.clamp(0, ONE16);
        let (s, v, a) = match self {
            FixedEase::Linear => (u << 14, ONE16, 0),
            FixedEase::Sine => sine(u),
            FixedEase::Cubic => cubic(u),
            FixedEase::PiecewiseSine(p) => p.sines(u),
            FixedEase::ConstAccel(p) => p.parabolas(u),
            FixedEase::SineAccel(p) => p.half_sines(u),
            FixedEase::SCurve(j) => j.eval_raw(u),
        };
        let s = if u == 0 {
            0
        } else if u == ONE16 {
            ONE30
        } else {
            s
        };
        (s, v, a)
    }
}

/// `s = (1 − cos πu)/2`, `v = (π/2) sin πu`, `a = (π²/2) cos πu`.
#[inline]
fn sine(u: i32) -> (i32, i32, i32) {
    let (sn, cs) = half_turn((u << 1) as u32);
    (
        (ONE30 >> 1) - (cs >> 1),
        mul_shr(sn, PI_2 as i32, 44),
        mul_shr(cs, PI2_2, 42),
    )
}

/// `(sin, cos)` in Q30 of `x` quarter turns (Q16, `0 ≤ x ≤ 2`): past
/// one quarter, by symmetry.
#[inline]
fn half_turn(x: u32) -> (i32, i32) {
    if x <= ONE16 as u32 {
        quarter(x)
    } else {
        let (s, c) = quarter((2 * ONE16 as u32).saturating_sub(x));
        (s, -c)
    }
}

/// `s = 3u² − 2u³`, `v = 6u(1 − u)`, `a = 6 − 12u`.
#[inline]
fn cubic(u: i32) -> (i32, i32, i32) {
    let u30 = u << 14;
    let u2 = mul_shr(u30, u30, 30);
    let w = mul_shr(u30, ONE30 - u30, 30);
    (
        mul_shr(u2, (3 << 28) - (u30 >> 1), 28),
        (w * 6) >> 14,
        6 * ONE16 - 12 * u,
    )
}

impl Pieces {
    /// Where the ease-in ends and the ease-out starts (`k1`, `k2`, or
    /// `t1`, `t2`), as the ease's normalized time.
    ///
    /// ```
    /// use servoease::fixed::{FixedEase, I16F16};
    /// let e = FixedEase::piecewise_sine(I16F16::from_num(0.25), I16F16::from_num(0.75))?;
    /// let breaks = match e {
    ///     FixedEase::PiecewiseSine(p) => Some(p.breaks()),
    ///     _ => None,
    /// };
    /// assert_eq!(breaks, Some((I16F16::from_num(0.25), I16F16::from_num(0.75))));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    pub fn breaks(&self) -> (I16F16, I16F16) {
        (I16F16::from_bits(self.k1), I16F16::from_bits(self.k2))
    }

    /// The parts of a constant-acceleration or half-sine-acceleration
    /// ease that do not depend on the ramp's shape: the checked switching
    /// fractions and the cruise at `V = 2/(1 + t2 − t1)` (each ramp covers
    /// `V·k/2`), with `1 + t2 − t1` in Q16.
    fn cruise(t1: I16F16, t2: I16F16) -> Result<(Self, i64), Error> {
        let (t1, t2) = (unit(t1)?, unit(t2)?);
        if t1 > t2 {
            return Err(Error::ParametersOutOfOrder);
        }
        let den = i64::from(ONE16 + t2 - t1);
        let v0 = Scale::ratio(2 << 16, den)?;
        let vel_mid = v0.apply(ONE16);
        Ok((
            Pieces {
                k1: t1,
                k2: t2,
                pos_mid: v0,
                pos_mid0: -(t1 << 13),
                vel_mid,
                peak_v: i64::from(vel_mid),
                ..Pieces::default()
            },
            den,
        ))
    }

    /// The constant-velocity middle, the same for every kind.
    #[inline]
    fn middle(&self, u: i32) -> (i32, i32, i32) {
        (
            self.pos_mid.apply(self.pos_mid0 + (u << 14)),
            self.vel_mid,
            0,
        )
    }

    #[inline]
    fn sines(&self, u: i32) -> (i32, i32, i32) {
        if u <= self.k1 && self.k1 > 0 {
            let (sn, cs) = quarter(self.arg1.apply_round(u) as u32);
            (
                self.pos1.apply(ONE30 - cs),
                self.vel1.apply(sn),
                self.acc1.apply(cs),
            )
        } else if u <= self.k2 {
            self.middle(u)
        } else {
            let (sn, cs) = quarter(self.arg3.apply_round(ONE16 - u) as u32);
            (
                ONE30 - self.pos3.apply(ONE30 - cs),
                self.vel3.apply(sn),
                -self.acc3.apply(cs),
            )
        }
    }

    #[inline]
    fn half_sines(&self, u: i32) -> (i32, i32, i32) {
        // A ramp over k: (V/2)·u − pos·sin θ, with V/2 applied as the
        // middle's V to u/2.
        let ramp = |r: i32, arg: Scale, pos: Scale, vel: Scale, acc: Scale| {
            let (sn, cs) = half_turn(arg.apply_round(r) as u32);
            (
                self.pos_mid.apply(r << 13) - pos.apply(sn),
                vel.apply((ONE30 >> 1) - (cs >> 1)),
                acc.apply(sn),
            )
        };
        if u <= self.k1 && self.k1 > 0 {
            ramp(u, self.arg1, self.pos1, self.vel1, self.acc1)
        } else if u <= self.k2 {
            self.middle(u)
        } else {
            let (s, v, a) = ramp(ONE16 - u, self.arg3, self.pos3, self.vel3, self.acc3);
            (ONE30 - s, v, -a)
        }
    }

    #[inline]
    fn parabolas(&self, u: i32) -> (i32, i32, i32) {
        if u <= self.k1 && self.k1 > 0 {
            let u30 = u << 14;
            let a = self.acc1.apply(ONE16);
            (
                self.pos1.apply(mul_shr(u30, u30, 30)),
                self.vel1.apply(u),
                a,
            )
        } else if u <= self.k2 {
            self.middle(u)
        } else {
            let r = ONE16 - u;
            let r30 = r << 14;
            let a = self.acc3.apply(ONE16);
            (
                ONE30 - self.pos3.apply(mul_shr(r30, r30, 30)),
                self.vel3.apply(r),
                -a,
            )
        }
    }
}

impl Jerks {
    /// Both halves: the second is the first's mirror image.
    #[inline]
    fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        if u <= ONE16 / 2 {
            self.half(u)
        } else {
            let (s, v, a) = self.half(ONE16 - u);
            (ONE30 - s, v, -a)
        }
    }

    /// `(s` Q30, `v` Q16, `a` Q16`)` at `t ≤ ½` (Q16).
    fn half(&self, t: i32) -> (i32, i32, i32) {
        let (r, h) = (self.ramp, self.hold);
        if t < r {
            // s = p1·x³, v = v1·x², a = a·x with x = t/r.
            let x = self.per_ramp.apply(t).min(ONE30);
            let x2 = mul_shr(x, x, 30);
            let x3 = mul_shr(x2, x, 30);
            return (
                mul_shr(self.p1, x3, 30),
                mul_shr(self.v1, x2, 30),
                mul_shr(self.acc, x, 30),
            );
        }
        let d = t - r;
        if d < h {
            return self.hold_phase(d);
        }
        let d = d - h;
        if d < r {
            return self.ramp_down(d);
        }
        let c = i64::from(d - r);
        (
            self.p3 + ((i64::from(self.vel) * c) >> 2) as i32,
            self.vel,
            0,
        )
    }

    /// `d` (Q16) into the hold: `s = p1 + v1·d + a·d²/2`.
    fn hold_phase(&self, d: i32) -> (i32, i32, i32) {
        let d = i64::from(d);
        let ad = (i64::from(self.acc) * d) >> 16;
        let s = i64::from(self.p1) + ((i64::from(self.v1) * d) >> 2) + ((ad * d) >> 3);
        (s as i32, self.v1 + ad as i32, self.acc)
    }

    /// `d` (Q16) into the ramp down of the acceleration:
    /// `s = p2 + v2·d + p1·(3x² − x³)`, `v = v2 + v1·(2x − x²)`,
    /// `a = a·(1 − x)`, `x = d/r`.
    fn ramp_down(&self, d: i32) -> (i32, i32, i32) {
        let x = i64::from(self.per_ramp.apply(d).min(ONE30));
        let x2 = (x * x) >> 30;
        let x3 = (x2 * x) >> 30;
        let s = i64::from(self.p2)
            + ((i64::from(self.v2) * i64::from(d)) >> 2)
            + ((i64::from(self.p1) * (3 * x2 - x3)) >> 30);
        let v = i64::from(self.v2) + ((i64::from(self.v1) * (2 * x - x2)) >> 30);
        let a = i64::from(self.acc) - ((i64::from(self.acc) * x) >> 30);
        (s as i32, v as i32, a as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ConstAccel, Ease, PiecewiseSine};

    fn q(x: f64) -> I16F16 {
        I16F16::from_num(x)
    }

    /// The largest errors of `fx` against `fl` over 4097 points, as shares
    /// of the float ease's peak |velocity| and |acceleration| (position:
    /// absolute); acceleration is not compared within 2⁻¹⁶ of a point of
    /// `jumps`, where it steps.
    fn errors(fx: &FixedEase, fl: &dyn Ease<f64>, jumps: &[f64]) -> (f64, f64, f64) {
        let (mut ep, mut ev, mut ea) = (0.0f64, 0.0f64, 0.0f64);
        let (mut pv, mut pa) = (0.0f64, 0.0f64);
        let n = 4096;
        let mut rows = std::vec![(Sample::default(), Sample::<f64>::default()); 4097];
        for (k, row) in rows.iter_mut().enumerate() {
            let u = I16F16::from_bits((k as i32 * ONE16) / n);
            let want = fl.eval(f64::from(u.to_bits()) / 65536.0);
            let got = fx.eval(u);
            pv = pv.max(want.vel.abs());
            pa = pa.max(want.acc.abs());
            *row = (got, want);
        }
        for (k, (got, want)) in rows.into_iter().enumerate() {
            let got: Sample<I16F16> = got;
            ep = ep.max((got.pos.to_num::<f64>() - want.pos).abs());
            ev = ev.max((got.vel.to_num::<f64>() - want.vel).abs() / pv);
            let u = k as f64 / f64::from(n);
            let at_jump = jumps.iter().any(|j| (u - j).abs() <= 1.0 / 65536.0);
            if pa > 0.0 && !at_jump {
                ea = ea.max((got.acc.to_num::<f64>() - want.acc).abs() / pa);
            }
        }
        (ep, ev, ea)
    }

    #[test]
    fn every_ease_is_within_its_stated_bounds_of_f64() {
        let mut cases: std::vec::Vec<(FixedEase, AnyEase<f64>)> = std::vec![
            (FixedEase::Linear, AnyEase::Linear),
            (FixedEase::Sine, AnyEase::Sine),
            (FixedEase::Cubic, AnyEase::Cubic),
        ];
        for (a, b) in [(0.2, 0.8), (0.0, 1.0), (0.5, 0.5), (0.01, 0.97), (0.0, 0.3)] {
            cases.push((
                FixedEase::piecewise_sine(q(a), q(b)).unwrap(),
                AnyEase::PiecewiseSine(PiecewiseSine::new(q(a).to_num(), q(b).to_num()).unwrap()),
            ));
        }
        for (a, b) in [(0.25, 0.75), (0.0, 1.0), (0.5, 0.5), (0.02, 0.9)] {
            cases.push((
                FixedEase::const_accel(q(a), q(b)).unwrap(),
                AnyEase::ConstAccel(ConstAccel::new(q(a).to_num(), q(b).to_num()).unwrap()),
            ));
        }
        for (fx, fl) in &cases {
            let (ep, ev, ea) = errors(fx, fl, &[]);
            assert!(ep <= 2e-5, "{fx:?}: position {ep}");
            assert!(ev <= 5e-4, "{fx:?}: velocity {ev} of the peak");
            assert!(ea <= 2e-3, "{fx:?}: acceleration {ea} of the peak");
            assert_eq!(fx.eval(I16F16::ZERO).pos, I16F16::ZERO);
            assert_eq!(fx.eval(I16F16::ONE).pos, I16F16::ONE);
            assert_eq!(fx.eval(q(-3.0)).pos, I16F16::ZERO);
            assert_eq!(fx.eval(q(7.0)).pos, I16F16::ONE);
            assert_eq!(FixedEase::from_float(fl).as_ref(), Ok(fx));
        }
    }

    #[test]
    fn sine_accel_is_within_its_stated_bounds_of_f64() {
        for (a, b) in [
            (0.25, 0.75),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.02, 0.9),
            (0.0, 0.3),
        ] {
            let fx = FixedEase::sine_accel(q(a), q(b)).unwrap();
            let fl = crate::SineAccel::new(q(a).to_num::<f64>(), q(b).to_num()).unwrap();
            let (ep, ev, ea) = errors(&fx, &fl, &[]);
            assert!(ep <= 2e-5, "{a} {b}: position {ep}");
            assert!(ev <= 5e-4, "{a} {b}: velocity {ev} of the peak");
            assert!(ea <= 2e-3, "{a} {b}: acceleration {ea} of the peak");
            assert_eq!(fx.eval(I16F16::ONE).pos, I16F16::ONE);
            assert_eq!(fx.eval(I16F16::ZERO).pos, I16F16::ZERO);
        }
    }

    /// Random rest-to-rest time-optimal moves, both shapes, with the
    /// switching fractions of the f64 plan (not rounded): the shape's
    /// fixed form against the f64 profile itself.
    #[test]
    fn time_optimal_shapes_are_within_their_bounds_of_the_f64_profile() {
        use crate::{Limits, TimeOptimal};
        let mut seed = 0x5eed_u64;
        let mut rnd = |lo: f64, hi: f64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
        };
        let (mut worst_p, mut worst_v, mut worst_a) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..400 {
            let lim = Limits::new(rnd(10.0, 400.0), rnd(50.0, 4000.0))
                .and_then(|l| l.with_deceleration(rnd(50.0, 4000.0)))
                .unwrap();
            let dist = rnd(-300.0, 300.0);
            let shape = if k % 2 == 0 {
                AccelShape::Constant
            } else {
                AccelShape::Sine
            };
            let p = TimeOptimal::plan(0.0, 0.0, dist, lim, shape).unwrap();
            let fl = ProfileEase::new(&p).unwrap();
            let fx = FixedEase::from_profile(&fl).unwrap();
            let d = p.duration;
            let jumps: std::vec::Vec<f64> = p.switch_times().map(|t| t / d).collect();
            let (ep, ev, ea) = errors(&fx, &fl, &jumps);
            // Rounding the switching fractions to Q16 moves a switch by
            // up to δ = 2⁻¹⁷ of the move: a timing error that costs
            // velocity its slope (the peak acceleration) times δ, and
            // changes a ramp of length r (of the move) and its
            // acceleration by δ/r, with a half sine's slope of π/r of its
            // peak on top. Stated as shares of the peaks.
            let [pv, pa, pd] = fl.peaks();
            let ramp = p.phases.iter().map(|ph| ph.dur / d).fold(1.0, f64::min);
            let shift = 1.0 / 131072.0;
            let slack_v = pa.max(pd) / pv * shift;
            let slack_a = (2.0 + core::f64::consts::PI) * shift / ramp;
            worst_p = worst_p.max(ep);
            worst_v = worst_v.max(ev - slack_v);
            worst_a = worst_a.max(ea - slack_a);
            assert!(ep <= 2e-5, "{p:?}: position {ep}");
            assert!(ev <= 5e-4 + slack_v, "{p:?}: velocity {ev} of the peak");
            assert!(ea <= 2e-3 + slack_a, "{p:?}: acceleration {ea} of the peak");
            assert_eq!(fx.eval(I16F16::ONE).pos, I16F16::ONE);
            assert_eq!(FixedEase::from_float(&AnyEase::<f64>::Profile(fl)), Ok(fx));
        }
        std::println!(
            "worst: position {worst_p:e}, velocity {worst_v:e}, acceleration {worst_a:e} of the peak beyond the switch slack"
        );
    }

    /// S-curves against the f64 [`crate::SCurveEase`] at the same
    /// (rounded) ramp and hold: short ramps, no hold, no cruise.
    #[test]
    fn s_curves_are_within_their_stated_bounds_of_f64() {
        let mut n = 0;
        for (r, h) in [
            (0.125, 0.125),
            (0.25, 0.0),
            (0.05, 0.3),
            (0.01, 0.05),
            (0.2, 0.1),
            (0.003, 0.0),
            (0.1, 0.0),
        ] {
            let fx = FixedEase::s_curve(q(r), q(h));
            let fl = crate::SCurveEase::new(q(r).to_num::<f64>(), q(h).to_num());
            let (Ok(fx), Ok(fl)) = (fx, fl) else {
                panic!("{r} {h}: refused");
            };
            let (ep, ev, ea) = errors(&fx, &fl, &[]);
            assert!(ep <= 2e-5, "{r} {h}: position {ep}");
            assert!(ev <= 5e-4, "{r} {h}: velocity {ev} of the peak");
            assert!(ea <= 2e-3, "{r} {h}: acceleration {ea} of the peak");
            assert_eq!(fx.eval(I16F16::ONE).pos, I16F16::ONE);
            assert_eq!(fx.eval(I16F16::ZERO).pos, I16F16::ZERO);
            let [pv, pa, _] = fl.peaks();
            let (qv, qa) = FixedEase::peaks(&fx);
            assert!(
                (qv as f64 / 65536.0 - pv).abs() <= 1e-4 * pv,
                "{r} {h}: peak v"
            );
            assert!(
                (qa as f64 / 65536.0 - pa).abs() <= 1e-3 * pa,
                "{r} {h}: peak a"
            );
            n += 1;
        }
        assert_eq!(n, 7);
        assert_eq!(FixedEase::s_curve(q(0.3), q(0.0)), Err(Error::OutOfRange));
        assert_eq!(FixedEase::s_curve(q(0.0), q(0.2)), Err(Error::OutOfRange));
        assert_eq!(FixedEase::s_curve(q(0.1), q(-0.1)), Err(Error::OutOfRange));
        // A ramp of 2⁻¹⁶: acceleration ~3·10⁴·…, beyond I16F16.
        assert_eq!(
            FixedEase::s_curve(I16F16::from_bits(1), q(0.0)),
            Err(Error::OutOfRange)
        );
    }

    /// `fits` (products compared) against what `FixedMove::new` accepts
    /// (its rounded constants), for moves not within 10⁻³ of the limit.
    #[test]
    fn fits_accepts_what_a_move_accepts() {
        use crate::fixed::FixedMove;
        let mut seed = 0xf175_u64;
        let mut next = |n: u64| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 20) % n
        };
        let eases = [
            Ok(FixedEase::Sine),
            Ok(FixedEase::Cubic),
            Ok(FixedEase::Linear),
            FixedEase::const_accel(q(0.01), q(0.9)),
            FixedEase::sine_accel(q(0.2), q(0.7)),
            FixedEase::s_curve(q(0.01), q(0.02)),
        ];
        let (mut agreed, mut near, mut refused) = (0, 0, 0);
        for e in eases.iter().flatten() {
            let (pv, pa) = e.peaks();
            for _ in 0..20_000 {
                let travel = next(1 << 31) as i64 - (1 << 30);
                let bits = 8 + next(20);
                let d = 1 + next(1 << bits) as i64;
                let r = (travel.unsigned_abs() as f64 * pv as f64 / (d as f64 * 2f64.powi(31)))
                    .max(
                        travel.unsigned_abs() as f64 * pa as f64 / ((d * d) as f64 * 2f64.powi(15)),
                    );
                if (r - 1.0).abs() < 1e-3 {
                    near += 1;
                    continue;
                }
                let from = I16F16::from_bits(-(1 << 30) + (1 << 29));
                let to = I16F16::from_bits(from.to_bits() + travel as i32);
                let mv = FixedMove::new([from], [to], I16F16::from_bits(d as i32), *e);
                assert_eq!(e.fits(travel, d), mv.is_ok(), "{e:?}: {travel} in {d}");
                agreed += 1;
                refused += usize::from(mv.is_err());
            }
        }
        assert_eq!(agreed + near, 6 * 20_000);
        assert!(
            refused > 10_000 && agreed - refused > 10_000,
            "{refused} of {agreed}"
        );
    }

    #[test]
    fn parameters_outside_the_type_are_refused() {
        assert_eq!(
            FixedEase::piecewise_sine(q(0.9), q(0.2)),
            Err(Error::ParametersOutOfOrder)
        );
        assert_eq!(
            FixedEase::piecewise_sine(q(-0.1), q(0.2)),
            Err(Error::OutOfRange)
        );
        assert_eq!(
            FixedEase::const_accel(q(0.1), q(1.5)),
            Err(Error::OutOfRange)
        );
        // An ease-in of 2⁻¹⁶: acceleration ~10⁵, beyond I16F16.
        assert_eq!(
            FixedEase::piecewise_sine(I16F16::from_bits(1), q(0.5)),
            Err(Error::OutOfRange)
        );
        assert_eq!(
            FixedEase::const_accel(I16F16::from_bits(1), q(0.5)),
            Err(Error::OutOfRange)
        );
        assert!(FixedEase::piecewise_sine(q(1e-3), q(0.5)).is_ok());
    }
}
