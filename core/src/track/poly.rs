//! Polynomials of low degree and their real roots in an interval: the
//! distance of a leg's two speed changes, between two of its breakpoints,
//! is a polynomial in the right variable, or one plus another times a
//! square root ([`super::leg`]), so that its roots are found without
//! evaluating the leg itself over a grid.

use crate::Float;
use heapless::Vec;

/// `c[k]·z^k` summed, `N` terms (degree `N − 1` at most).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Poly<F, const N: usize> {
    c: [F; N],
}

impl<F: Float, const N: usize> From<[F; N]> for Poly<F, N> {
    fn from(c: [F; N]) -> Self {
        Poly { c }
    }
}

impl<F: Float, const N: usize> Poly<F, N> {
    pub(crate) fn coefficients(&self) -> [F; N] {
        self.c
    }

    /// Its value at `z` (Horner's rule over all `N` terms: a loop of
    /// fixed length, unrolled, is faster here than one over the degree).
    pub(crate) fn eval(&self, z: F) -> F {
        self.c.iter().rev().fold(F::ZERO, |acc, &x| acc * z + x)
    }

    fn degree(&self) -> usize {
        self.c.iter().rposition(|&x| x != F::ZERO).unwrap_or(0)
    }

    /// Its product with `other`, in `M` terms (those beyond dropped: the
    /// caller knows the degree).
    pub(crate) fn times<const K: usize, const M: usize>(&self, other: &Poly<F, K>) -> Poly<F, M> {
        let mut c = [F::ZERO; M];
        for (i, &a) in self.c.iter().enumerate() {
            for (k, &b) in other.c.iter().enumerate() {
                if let Some(x) = c.get_mut(i + k) {
                    *x += a * b;
                }
            }
        }
        Poly { c }
    }

    /// `self − other` (`other` no longer than it).
    pub(crate) fn minus<const K: usize>(mut self, other: &Poly<F, K>) -> Self {
        for (x, &y) in self.c.iter_mut().zip(&other.c) {
            *x -= y;
        }
        self
    }

    pub(crate) fn derivative(&self) -> Self {
        Poly {
            c: core::array::from_fn(|k| {
                self.c
                    .get(k + 1)
                    .map_or(F::ZERO, |&y| y * F::from_u32(k as u32 + 1))
            }),
        }
    }

    /// Its real roots in `[lo, hi]`, in order: in closed form up to degree
    /// two; above, between the roots of its derivative (found the same
    /// way) it is monotone, so each change of sign there is one root,
    /// refined by [`refine`]. A root where it touches zero without
    /// crossing is missed unless it is zero there to the bit.
    pub(crate) fn roots_in(&self, lo: F, hi: F) -> Vec<F, 8> {
        // Not `lo > hi` alone: a NaN end gives no roots either.
        let empty = lo
            .partial_cmp(&hi)
            .is_none_or(|o| o == core::cmp::Ordering::Greater);
        if empty || (self.degree() > 2 && self.clear_of_zero(lo, hi)) {
            return Vec::new();
        }
        self.isolate(lo, hi)
    }

    /// [`Poly::roots_in`] without the bound first (its derivative's roots:
    /// turning points, which the bound seldom rules out).
    fn isolate(&self, lo: F, hi: F) -> Vec<F, 8> {
        let mut out: Vec<F, 8> = Vec::new();
        if self.degree() <= 2 {
            for r in self.quadratic() {
                if r >= lo && r <= hi && out.last() != Some(&r) {
                    let _ = out.push(r);
                }
            }
            return out;
        }
        let slope = self.derivative();
        let turns = slope.isolate(lo, hi);
        let inside = turns.iter().copied().filter(|&t| t > lo && t < hi);
        between(
            |z| self.eval(z),
            |z| (self.eval(z), slope.eval(z)),
            lo,
            inside.chain(core::iter::once(hi)),
        )
    }

    /// Whether it has no root in `[lo, hi]` for certain: about the middle
    /// `m`, `f(m + t) = Σ b_k·t^k`, and `|b_0|` exceeds what the other
    /// terms reach over the half width.
    fn clear_of_zero(&self, lo: F, hi: F) -> bool {
        let (b0, reach) = self.around(lo, hi);
        b0.abs() > reach * (F::ONE + F::from_f64(16.0) * F::EPSILON)
    }

    /// Its value at the middle of `[lo, hi]` and how far from it the
    /// polynomial can go over the interval (at most): the shifted
    /// coefficients' magnitudes times the half width's powers.
    pub(crate) fn around(&self, lo: F, hi: F) -> (F, F) {
        let (m, r) = (F::HALF * (lo + hi), F::HALF * (hi - lo));
        // Taylor shift by m (repeated synthetic division): after round i,
        // b[i] is f's i-th derivative at m over i!.
        let mut b = self.c;
        for i in 0..N {
            if let Some(rest) = b.get_mut(i..) {
                let mut next = F::ZERO;
                for x in rest.iter_mut().rev() {
                    *x += m * next;
                    next = *x;
                }
            }
        }
        let mut reach = F::ZERO;
        let mut rk = F::ONE;
        for &x in b.iter().skip(1) {
            rk *= r;
            reach += x.abs() * rk;
        }
        (b.first().copied().unwrap_or(F::ZERO), reach)
    }

    /// The real roots of a polynomial of degree two at most, in order.
    fn quadratic(&self) -> Vec<F, 2> {
        let at = |k: usize| self.c.get(k).copied().unwrap_or(F::ZERO);
        let (c, b, a) = (at(0), at(1), at(2));
        let mut out: Vec<F, 2> = Vec::new();
        if a == F::ZERO {
            if b != F::ZERO {
                let _ = out.push(-c / b);
            }
            return out;
        }
        let disc = b * b - F::from_f64(4.0) * a * c;
        if disc < F::ZERO {
            return out;
        }
        // The stable pair: no cancellation in either.
        let sd = disc.sqrt();
        let q = -F::HALF * if b >= F::ZERO { b + sd } else { b - sd };
        let (r1, r2) = if q == F::ZERO {
            (F::ZERO, F::ZERO)
        } else {
            (q / a, c / q)
        };
        let (r1, r2) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
        let _ = out.push(r1);
        if r2 != r1 {
            let _ = out.push(r2);
        }
        out
    }
}

/// The roots of `f` from `lo` through `cuts` (in order, the last the
/// interval's end), between each two of which it has one root at most: a
/// zero at a point, or a change of sign between two, refined by [`refine`]
/// (`both` gives `f`'s value and slope).
pub(crate) fn between<F: Float>(
    f: impl Fn(F) -> F,
    both: impl Fn(F) -> (F, F),
    lo: F,
    cuts: impl Iterator<Item = F>,
) -> Vec<F, 8> {
    let mut out: Vec<F, 8> = Vec::new();
    let mut prev = (lo, f(lo));
    if prev.1 == F::ZERO {
        let _ = out.push(lo);
    }
    for x in cuts {
        let fx = f(x);
        if fx == F::ZERO {
            if out.last() != Some(&x) {
                let _ = out.push(x);
            }
        } else if prev.1 != F::ZERO && (prev.1 < F::ZERO) != (fx < F::ZERO) {
            let _ = out.push(refine(&both, prev, (x, fx)));
        }
        prev = (x, fx);
    }
    out
}

/// The root between `a` and `b`, where `f` changes sign (`f` gives its
/// value and slope): Newton's steps from where the chord between the ends
/// crosses zero, each kept inside the bracket; where a step would leave
/// it (near a turning point, as at a root that is nearly double), the
/// chord's zero instead, the Illinois way (the value at an end kept twice
/// in a row halved, so that a root at the bracket's end does not take a
/// halving a bit).
pub(crate) fn refine<F: Float>(
    f: &impl Fn(F) -> (F, F),
    (mut a, mut fa): (F, F),
    (mut b, mut fb): (F, F),
) -> F {
    // Keep f(a) < 0 < f(b).
    if fa > F::ZERO {
        (a, fa, b, fb) = (b, fb, a, fa);
    }
    let chord = |a: F, fa: F, b: F, fb: F| a - fa * (b - a) / (fb - fa);
    let strictly = |x: F, a: F, b: F| (x - a) * (x - b) < F::ZERO;
    let mut x = chord(a, fa, b, fb);
    if !strictly(x, a, b) {
        x = F::HALF * (a + b);
    }
    // Which end the last step replaced: -1 for `a`, 1 for `b`.
    let mut last = 0;
    for _ in 0..60 {
        let (fx, d) = f(x);
        if fx == F::ZERO {
            return x;
        }
        if fx < F::ZERO {
            (a, fa) = (x, fx);
            if last == -1 {
                fb *= F::HALF;
            }
            last = -1;
        } else {
            (b, fb) = (x, fx);
            if last == 1 {
                fa *= F::HALF;
            }
            last = 1;
        }
        let newton = if d == F::ZERO { a } else { x - fx / d };
        let next = if strictly(newton, a, b) {
            newton
        } else {
            let c = chord(a, fa, b, fb);
            if strictly(c, a, b) {
                c
            } else {
                F::HALF * (a + b)
            }
        };
        if (next - x).abs() <= F::from_f64(4.0) * F::EPSILON * x.abs().max(F::EPSILON)
            || next == a
            || next == b
        {
            return next;
        }
        x = next;
    }
    x
}
