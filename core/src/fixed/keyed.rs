//! Keyed distance-time and velocity-time eases in fixed point: piecewise
//! cubics in each interval's own unit time.

use heapless::Vec;

use super::{FixedEase, I16F16, ONE16, ONE30, Scale, mul_shr, to_fixed};
use crate::profile::AnyEase;
use crate::{Error, Float, Keyed, Sample, VelocityCurve};

/// One interval of a [`FixedKeyed`]: `s = s0 + c1·x + c2·x² + c3·x³` with
/// `x = (u − t0)/h` in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Piece {
    /// Start, Q16.
    t0: i32,
    /// Position at the start, Q30.
    s0: i32,
    /// `x` (Q16) from `u − t0` (Q16): `1/h`.
    per_h: Scale,
    /// Coefficients, Q28.
    c: [i32; 3],
    /// `ds/du` (Q16) from `ds/dx` (Q26): `1/h`; `d²s/du²` from `d²s/dx²`:
    /// `1/h²`.
    vel: Scale,
    acc: Scale,
}

/// A keyed ease in fixed point: [`Keyed`] (a monotone cubic through
/// distance-time keys) and [`VelocityCurve`] (piecewise-linear velocity,
/// integrated) alike, as one cubic per interval between keys, evaluated
/// with integer instructions only. `N` is the key capacity.
///
/// Built from keys with their tangents ([`FixedKeyed::hermite`]) or from
/// velocity keys ([`FixedKeyed::velocity`]) by integer division, so a
/// microcontroller can build one from keys a host sent; the tangents of a
/// [`Keyed`] ease (Fritsch–Carlson, a square root per interval) are the
/// host's part ([`FixedKeyed::from_keyed`]).
///
/// Refused at construction ([`Error::OutOfRange`]): a normalized position
/// outside `(−2, 2)`, or a normalized velocity or acceleration bound that
/// reaches 32768 (keys very close in time).
///
/// ```
/// use servoease::{Ease, Keyed};
/// use servoease::fixed::{FixedKeyed, I16F16};
/// let keys = [[0.0, 0.0], [0.2, 0.0], [0.5, 0.6], [0.6, 0.5], [1.0, 1.0]];
/// let fl = Keyed::<f64, 8>::new(&keys)?;
/// let fx = FixedKeyed::<8>::from_keyed(&fl)?;
/// let u = 0.55;
/// let got = fx.eval(I16F16::from_num(u)).pos.to_num::<f64>();
/// assert!((got - fl.pos(u)).abs() < 1e-4);
/// assert_eq!(fx.eval(I16F16::from_num(0.5)).pos, I16F16::from_num(0.6));
/// # Ok::<(), servoease::Error>(())
/// ```
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FixedKeyed<const N: usize> {
    pieces: Vec<Piece, N>,
    /// The last key, Q16 and Q30; the first key's position, Q30.
    t_end: i32,
    s_end: i32,
    s_start: i32,
    /// Bounds of the normalized |velocity| and |acceleration|, Q16.
    peak_v: i64,
    peak_a: i64,
}

/// `num · 2^sh / den` (`den > 0`), floored, if it fits `i32`: at
/// construction only, without a 128-bit division.
fn q_ratio(num: i64, sh: u32, den: i64) -> Result<i32, Error> {
    let c = Scale::ratio_shr(num, den, 0)?;
    let wide = i128::from(c.m) << sh;
    let v = if c.sh >= 64 { 0 } else { wide >> c.sh };
    i32::try_from(v).map_err(|_| Error::OutOfRange)
}

impl<const N: usize> FixedKeyed<N> {
    /// A cubic Hermite through `keys`, each `[t, s, ds/dt]` (`t` strictly
    /// increasing in `[0, 1]`): between two keys `s` follows their values
    /// and tangents, before the first and after the last it holds still.
    /// No tangent is changed: pass monotone ones (as [`Keyed`] computes)
    /// for a curve that never overshoots.
    ///
    /// # Errors
    /// [`Error::TooFewKeys`], [`Error::TooManyKeys`],
    /// [`Error::KeyOutOfRange`] (`t` outside `[0, 1]`),
    /// [`Error::KeysOutOfOrder`], [`Error::OutOfRange`] (see the type).
    pub fn hermite(keys: &[[I16F16; 3]]) -> Result<Self, Error> {
        check(keys.iter().map(|k| k[0]), keys.len())?;
        let mut pieces = Vec::new();
        let (mut peak_v, mut peak_a) = (0i64, 0i64);
        for w in keys.windows(2) {
            let (&[t0, s0, m0], &[t1, s1, m1]) = match w {
                [a, b] => (a, b),
                _ => continue,
            };
            let h = i64::from(t1.to_bits()) - i64::from(t0.to_bits());
            // Q28: Δs from Q16 raws, m·h from Q16·Q16 = Q32.
            let ds = (i64::from(s1.to_bits()) - i64::from(s0.to_bits())) << 12;
            let (m0h, m1h) = (
                (i64::from(m0.to_bits()) * h) >> 4,
                (i64::from(m1.to_bits()) * h) >> 4,
            );
            let c = [m0h, 3 * ds - 2 * m0h - m1h, m0h + m1h - 2 * ds];
            let (p, v, a) = piece(t0.to_bits(), i64::from(s0.to_bits()) << 14, c, h)?;
            peak_v = peak_v.max(v);
            peak_a = peak_a.max(a);
            pieces.push(p).map_err(|_| Error::TooManyKeys)?;
        }
        let (first, last) = match (keys.first(), keys.last()) {
            (Some(f), Some(l)) => (f, l),
            _ => return Err(Error::TooFewKeys),
        };
        Ok(FixedKeyed {
            pieces,
            t_end: last[0].to_bits(),
            s_end: q30(last[1])?,
            s_start: q30(first[1])?,
            peak_v,
            peak_a,
        })
    }

    /// Piecewise-linear velocity through `keys`, each `[t, v]` (from
    /// `t = 0` to `t = 1`, strictly increasing), integrated exactly and
    /// scaled so that the signed area, the distance, is 1, as
    /// [`VelocityCurve::new`].
    ///
    /// # Errors
    /// As [`FixedKeyed::hermite`]; [`Error::KeyOutOfRange`] unless the
    /// keys start at 0 and end at 1; [`Error::ZeroDistance`] for an area of
    /// zero or less.
    pub fn velocity(keys: &[[I16F16; 2]]) -> Result<Self, Error> {
        check(keys.iter().map(|k| k[0]), keys.len())?;
        let spans = keys.first().is_some_and(|k| k[0] == I16F16::ZERO)
            && keys.last().is_some_and(|k| k[0] == I16F16::ONE);
        if !spans {
            return Err(Error::KeyOutOfRange);
        }
        // Twice the area in Q32 (h·(v0 + v1) of Q16 raws), exact.
        let twice = |[t0, v0]: [I16F16; 2], [t1, v1]: [I16F16; 2]| {
            (i64::from(t1.to_bits()) - i64::from(t0.to_bits()))
                * (i64::from(v0.to_bits()) + i64::from(v1.to_bits()))
        };
        let area2: i64 = keys
            .windows(2)
            .map(|w| match w {
                [a, b] => twice(*a, *b),
                _ => 0,
            })
            .sum();
        if area2 <= 0 {
            return Err(Error::ZeroDistance);
        }
        let mut pieces = Vec::new();
        let (mut peak_v, mut peak_a) = (0i64, 0i64);
        let mut below = 0i64;
        for w in keys.windows(2) {
            let (&[t0, v0], &[t1, v1]) = match w {
                [a, b] => (a, b),
                _ => continue,
            };
            let h = i64::from(t1.to_bits()) - i64::from(t0.to_bits());
            // s = (below + v0·τ + (v1 − v0)/(2h)·τ²)/area with τ = x·h:
            // c1 = v0·h/area, c2 = (v1 − v0)·h/(2·area), in Q28.
            let s0 = q_ratio(below, 30, area2)?;
            let c1 = q_ratio(i64::from(v0.to_bits()) * h, 29, area2)?;
            let c2 = q_ratio(
                (i64::from(v1.to_bits()) - i64::from(v0.to_bits())) * h,
                28,
                area2,
            )?;
            let (p, v, a) = piece(t0.to_bits(), i64::from(s0), [c1.into(), c2.into(), 0], h)?;
            peak_v = peak_v.max(v);
            peak_a = peak_a.max(a);
            pieces.push(p).map_err(|_| Error::TooManyKeys)?;
            below += twice([t0, v0], [t1, v1]);
        }
        Ok(FixedKeyed {
            pieces,
            t_end: ONE16,
            s_end: ONE30,
            s_start: 0,
            peak_v,
            peak_a,
        })
    }

    /// A [`Keyed`] ease with its keys and tangents rounded to `I16F16`.
    ///
    /// # Errors
    /// As [`FixedKeyed::hermite`]; [`Error::OutOfRange`] for a tangent
    /// outside `I16F16`.
    pub fn from_keyed<F: Float, const M: usize>(e: &Keyed<F, M>) -> Result<Self, Error> {
        let mut keys: Vec<[I16F16; 3], N> = Vec::new();
        for (t, s, m) in e.keys() {
            keys.push([to_fixed(t)?, to_fixed(s)?, to_fixed(m)?])
                .map_err(|_| Error::TooManyKeys)?;
        }
        FixedKeyed::hermite(&keys)
    }

    /// A [`VelocityCurve`] with its keys rounded to `I16F16`.
    ///
    /// # Errors
    /// As [`FixedKeyed::velocity`]; [`Error::OutOfRange`] for a velocity
    /// key outside `I16F16`.
    pub fn from_velocity<F: Float, const M: usize>(e: &VelocityCurve<F, M>) -> Result<Self, Error> {
        let mut keys: Vec<[I16F16; 2], N> = Vec::new();
        for &[t, v, _] in &e.keys {
            keys.push([to_fixed(t)?, to_fixed(v)?])
                .map_err(|_| Error::TooManyKeys)?;
        }
        FixedKeyed::velocity(&keys)
    }

    /// Position, velocity and acceleration at `u` (clamped to `[0, 1]`).
    pub fn eval(&self, u: I16F16) -> Sample<I16F16> {
        let (s, v, a) = self.eval_raw(u.to_bits());
        Sample {
            pos: I16F16::from_bits(super::round_shr(s, 14)),
            vel: I16F16::from_bits(v),
            acc: I16F16::from_bits(a),
        }
    }

    /// `(s` in Q30, `v` and `a` in Q16`)` at `u` in Q16, clamped; each
    /// key's own position exactly. At the last key the last piece's end
    /// (an abrupt stop keeps its velocity there, as [`Keyed`] does); past
    /// it, at rest.
    pub(crate) fn eval_raw(&self, u: i32) -> (i32, i32, i32) {
        let u = u.clamp(0, ONE16);
        if u > self.t_end {
            return (self.s_end, 0, 0);
        }
        let i = self
            .pieces
            .partition_point(|p| p.t0 <= u)
            .min(self.pieces.len());
        let Some(p) = i.checked_sub(1).and_then(|i| self.pieces.get(i)) else {
            return (self.s_start, 0, 0);
        };
        let x = p.per_h.apply(u - p.t0).clamp(0, ONE16);
        let [c1, c2, c3] = p.c;
        // Horner in Q28; the derivatives in Q26 (|ds/dx| ≤ 27).
        let mut q = c3;
        q = c2 + mul_shr(q, x, 16);
        q = c1 + mul_shr(q, x, 16);
        // The last key's own position exactly (its velocity is the
        // curve's, as in float).
        let s = if u == self.t_end {
            self.s_end
        } else {
            p.s0 + (mul_shr(q, x, 16) << 2)
        };
        let (c3x3, c2x2) = ((c3 >> 2) * 3, c2 >> 1);
        let d = (c1 >> 2) + mul_shr(x, c2x2 + mul_shr(x, c3x3, 16), 16);
        let dd = c2x2 + mul_shr(x, (c3 >> 2) * 6, 16);
        (s, p.vel.apply(d), p.acc.apply(dd))
    }

    /// Bounds of the normalized |velocity| and |acceleration|, raw Q16.
    pub(crate) fn peaks(&self) -> (i64, i64) {
        (self.peak_v, self.peak_a)
    }
}

/// 2 to `N` keys with `t` strictly increasing in `[0, 1]`.
fn check(times: impl Iterator<Item = I16F16>, n: usize) -> Result<(), Error> {
    if n < 2 {
        return Err(Error::TooFewKeys);
    }
    let mut prev: Option<I16F16> = None;
    for t in times {
        if !(I16F16::ZERO..=I16F16::ONE).contains(&t) {
            return Err(Error::KeyOutOfRange);
        }
        if prev.is_some_and(|p| t <= p) {
            return Err(Error::KeysOutOfOrder);
        }
        prev = Some(t);
    }
    Ok(())
}

/// A position of `I16F16` in Q30, inside `(−2, 2)`.
fn q30(s: I16F16) -> Result<i32, Error> {
    i32::try_from(i64::from(s.to_bits()) << 14).map_err(|_| Error::OutOfRange)
}

/// The piece from `t0` (Q16) at `s0` (Q30) with coefficients `c` (Q28)
/// over `h` (Q16 raw, `> 0`), and bounds of its normalized |velocity| and
/// |acceleration| (Q16).
fn piece(t0: i32, s0: i64, c: [i64; 3], h: i64) -> Result<(Piece, i64, i64), Error> {
    let fit = |x: i64| i32::try_from(x).map_err(|_| Error::OutOfRange);
    let c = [fit(c[0])?, fit(c[1])?, fit(c[2])?];
    let [a, b, d] = c.map(|x| i64::from(x.unsigned_abs()));
    // Horner's partial sums below 8 (Q28 in an i32).
    if a + b + d >= 8 << 28 {
        return Err(Error::OutOfRange);
    }
    // |ds/dx| ≤ |c1| + 2|c2| + 3|c3|, |d²s/dx²| ≤ 2|c2| + 6|c3| (Q28).
    let (dv, da) = (a + 2 * b + 3 * d, 2 * b + 6 * d);
    // Every position of the piece inside (−2, 2) in Q30: at 65 points,
    // and between them by the slope bound (no point is more than 1/128
    // from one of them).
    let [c1, c2, c3] = c.map(i64::from);
    let mut reach = 0i64;
    for k in 0..=64 {
        let x = k << 10;
        let mut ds = c3;
        for c in [c2, c1] {
            ds = ((ds * x) >> 16) + c;
        }
        let ds = (ds * x) >> 16;
        reach = reach.max((s0 + 4 * ds).abs());
    }
    if reach + 4 * dv / 128 >= 1 << 31 {
        return Err(Error::OutOfRange);
    }
    // Over h: velocity = ds/dx·2⁴/h_raw (Q16), acceleration
    // d²s/dx²·2²⁰/h_raw²; below 32768 each.
    let peak_v = q_ratio(dv, 4, h)?;
    let peak_a = q_ratio(da, 20, h * h)?;
    Ok((
        Piece {
            t0,
            s0: fit(s0)?,
            per_h: Scale::ratio(1 << 16, h)?,
            c,
            // Q26 → Q16 over h: 2⁶/h_raw; over h²: 2²²/h_raw².
            vel: Scale::ratio(1 << 6, h)?,
            acc: Scale::ratio(1 << 22, h * h)?,
        },
        i64::from(peak_v),
        i64::from(peak_a),
    ))
}

/// An ease the fixed-point path evaluates: the closed forms and shapes of
/// [`FixedEase`], or a keyed ease ([`FixedKeyed`]) of up to `K` keys: the
/// fixed-point form of [`AnyEase`].
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FixedAnyEase<const K: usize = 16> {
    /// A closed-form ease or a time-optimal shape.
    Ease(FixedEase),
    /// A keyed distance-time or velocity-time ease.
    Keyed(FixedKeyed<K>),
}

impl<const K: usize> FixedAnyEase<K> {
    /// The fixed-point form of any float ease.
    ///
    /// # Errors
    /// As [`FixedEase::from_float`], [`FixedKeyed::from_keyed`] and
    /// [`FixedKeyed::from_velocity`].
    pub fn from_float<F: Float, const N: usize>(e: &AnyEase<F, N>) -> Result<Self, Error> {
        match e {
            AnyEase::Keyed(k) => FixedKeyed::from_keyed(k).map(FixedAnyEase::Keyed),
            AnyEase::Velocity(v) => FixedKeyed::from_velocity(v).map(FixedAnyEase::Keyed),
            other => FixedEase::from_float(other).map(FixedAnyEase::Ease),
        }
    }

    /// Position, velocity and acceleration at `u` (clamped to `[0, 1]`).
    pub fn eval(&self, u: I16F16) -> Sample<I16F16> {
        match self {
            FixedAnyEase::Ease(e) => e.eval(u),
            FixedAnyEase::Keyed(k) => k.eval(u),
        }
    }
}

impl<const K: usize> From<FixedEase> for FixedAnyEase<K> {
    fn from(e: FixedEase) -> Self {
        FixedAnyEase::Ease(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Ease;

    /// The largest errors of `fx` against `fl` over 4097 points: position
    /// absolute, velocity and acceleration as shares of the float ease's
    /// peaks; not at the keys (where acceleration steps).
    fn errors<const N: usize>(fx: &FixedKeyed<N>, fl: &dyn Ease<f64>) -> (f64, f64, f64) {
        let pts: std::vec::Vec<(Sample<I16F16>, Sample<f64>)> = (0..=4096)
            .map(|k| {
                let u = I16F16::from_bits(k * 16);
                (fx.eval(u), fl.eval(u.to_num()))
            })
            .collect();
        let pv = pts.iter().fold(0.0f64, |m, (_, w)| m.max(w.vel.abs()));
        let pa = pts.iter().fold(0.0f64, |m, (_, w)| m.max(w.acc.abs()));
        pts.iter().fold((0.0, 0.0, 0.0), |(ep, ev, ea), (g, w)| {
            (
                ep.max((g.pos.to_num::<f64>() - w.pos).abs()),
                ev.max((g.vel.to_num::<f64>() - w.vel).abs() / pv),
                ea.max((g.acc.to_num::<f64>() - w.acc).abs() / pa),
            )
        })
    }

    fn q(x: f64) -> I16F16 {
        I16F16::from_num(x)
    }

    #[test]
    fn keyed_eases_are_within_their_bounds_of_f64() {
        // Keys on the Q16 grid, so that only the tangents round.
        let sets: [&[[f64; 2]]; 4] = [
            &[[0.0, 0.0], [1.0, 1.0]],
            &[
                [0.0, 0.0],
                [0.25, 0.0],
                [0.5, 0.625],
                [0.625, 0.5],
                [1.0, 1.0],
            ],
            &[[0.125, 0.25], [0.375, 0.375], [0.75, 0.875], [0.875, 0.875]],
            &[
                [0.0, 0.0],
                [0.0625, 0.25],
                [0.5, 0.5],
                [0.9375, 0.75],
                [1.0, 1.0],
            ],
        ];
        for keys in sets {
            let fl = Keyed::<f64, 8>::new(keys).unwrap();
            let fx = FixedKeyed::<8>::from_keyed(&fl).unwrap();
            let (ep, ev, ea) = errors(&fx, &fl);
            assert!(ep <= 2e-5, "{keys:?}: position {ep}");
            assert!(ev <= 5e-4, "{keys:?}: velocity {ev} of the peak");
            assert!(ea <= 2e-3, "{keys:?}: acceleration {ea} of the peak");
            for &[t, s] in keys {
                assert_eq!(fx.eval(q(t)).pos, q(s), "{keys:?} at the key {t}");
            }
            assert_eq!(fx.eval(q(-1.0)).pos, q(keys[0][1]));
            assert_eq!(fx.eval(q(2.0)).pos, q(keys[keys.len() - 1][1]));
            let any = FixedAnyEase::<8>::from_float(&AnyEase::<f64, 8>::Keyed(fl)).unwrap();
            assert_eq!(any, FixedAnyEase::Keyed(fx));
        }
    }

    #[test]
    fn velocity_eases_are_within_their_bounds_of_f64() {
        let sets: [&[[f64; 2]]; 4] = [
            &[[0.0, 0.0], [0.5, 1.0], [1.0, 0.0]],
            &[[0.0, 0.0], [0.25, 2.0], [0.75, 2.0], [1.0, 0.0]],
            // Backing up before going forward.
            &[
                [0.0, 0.0],
                [0.125, -1.0],
                [0.25, 0.0],
                [0.75, 3.0],
                [1.0, 0.0],
            ],
            &[[0.0, 1.0], [1.0, 1.0]],
        ];
        for keys in sets {
            let fl = VelocityCurve::<f64, 8>::new(keys).unwrap();
            let fx = FixedKeyed::<8>::from_velocity(&fl).unwrap();
            let (ep, ev, ea) = errors(&fx, &fl);
            assert!(ep <= 2e-5, "{keys:?}: position {ep}");
            assert!(ev <= 5e-4, "{keys:?}: velocity {ev} of the peak");
            assert!(ea <= 2e-3, "{keys:?}: acceleration {ea} of the peak");
            assert_eq!(fx.eval(I16F16::ZERO).pos, I16F16::ZERO);
            assert_eq!(fx.eval(I16F16::ONE).pos, I16F16::ONE);
        }
    }

    #[test]
    fn keys_the_type_cannot_hold_are_refused() {
        let k = |t: f64, s: f64, m: f64| [q(t), q(s), q(m)];
        assert_eq!(
            FixedKeyed::<4>::hermite(&[k(0.0, 0.0, 0.0)]),
            Err(Error::TooFewKeys)
        );
        assert_eq!(
            FixedKeyed::<4>::hermite(&[k(0.5, 0.0, 0.0), k(0.5, 1.0, 0.0)]),
            Err(Error::KeysOutOfOrder)
        );
        assert_eq!(
            FixedKeyed::<4>::hermite(&[k(0.0, 0.0, 0.0), k(1.5, 1.0, 0.0)]),
            Err(Error::KeyOutOfRange)
        );
        assert_eq!(
            FixedKeyed::<1>::hermite(&[k(0.0, 0.0, 0.0), k(0.5, 0.5, 1.0), k(1.0, 1.0, 0.0)]),
            Err(Error::TooManyKeys)
        );
        // Two keys 2⁻¹⁶ apart a whole unit apart: velocity 65536.
        let close = [
            k(0.0, 0.0, 0.0),
            [q(0.5), q(0.0), q(0.0)],
            [I16F16::from_bits(32769), q(1.0), q(0.0)],
        ];
        assert_eq!(FixedKeyed::<4>::hermite(&close), Err(Error::OutOfRange));
        let v = |t: f64, v: f64| [q(t), q(v)];
        assert_eq!(
            FixedKeyed::<4>::velocity(&[v(0.0, 1.0), v(1.0, -1.0)]),
            Err(Error::ZeroDistance)
        );
        assert_eq!(
            FixedKeyed::<4>::velocity(&[v(0.0, 1.0), v(0.9, 1.0)]),
            Err(Error::KeyOutOfRange)
        );
    }
}
