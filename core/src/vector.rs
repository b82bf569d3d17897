//! Small helpers on points `[F; D]`, so curve code reads like the formulas.

use crate::Float;

#[inline]
pub(crate) fn add<F: Float, const D: usize>(a: [F; D], b: [F; D]) -> [F; D] {
    let mut o = a;
    o.iter_mut().zip(b).for_each(|(o, b)| *o += b);
    o
}

#[inline]
pub(crate) fn sub<F: Float, const D: usize>(a: [F; D], b: [F; D]) -> [F; D] {
    let mut o = a;
    o.iter_mut().zip(b).for_each(|(o, b)| *o -= b);
    o
}

#[inline]
pub(crate) fn scale<F: Float, const D: usize>(a: [F; D], k: F) -> [F; D] {
    a.map(|x| x * k)
}

/// `a + b·k`
#[inline]
pub(crate) fn axpy<F: Float, const D: usize>(a: [F; D], b: [F; D], k: F) -> [F; D] {
    let mut o = a;
    o.iter_mut().zip(b).for_each(|(o, b)| *o += b * k);
    o
}

#[inline]
pub(crate) fn dot<F: Float, const D: usize>(a: [F; D], b: [F; D]) -> F {
    a.iter().zip(b).fold(F::ZERO, |s, (&a, b)| s + a * b)
}

#[inline]
pub(crate) fn norm<F: Float, const D: usize>(a: [F; D]) -> F {
    dot(a, a).sqrt()
}

#[inline]
pub(crate) fn dist<F: Float, const D: usize>(a: [F; D], b: [F; D]) -> F {
    norm(sub(a, b))
}

/// `a` scaled to unit length, or `None` if its length is below `eps`.
#[inline]
pub(crate) fn normalize<F: Float, const D: usize>(a: [F; D], eps: F) -> Option<[F; D]> {
    let n = norm(a);
    if n > eps && n.is_finite() {
        Some(scale(a, F::ONE / n))
    } else {
        None
    }
}

#[inline]
pub(crate) fn cross<F: Float>(a: [F; 3], b: [F; 3]) -> [F; 3] {
    let [ax, ay, az] = a;
    let [bx, by, bz] = b;
    [ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx]
}

#[inline]
pub(crate) fn all_finite<F: Float, const D: usize>(a: &[F; D]) -> bool {
    a.iter().all(|x| x.is_finite())
}
