//! Adaptive Gauss on cubic pieces: an a-priori error model (kurbo's form,
//! constants fitted here) on the polynomial itself.

use super::*;

/// The error model for cubic pieces: `n`-point Gauss on an interval errs by
/// at most `min(C·est^(3n/8), cap)·(|polygon| − |chord|)`, where `est` sums
/// `(h/2)²·|P''|²/|P'|²` over the 8-point nodes (how fast the speed turns,
/// in the interval's own scale) and polygon and chord are those of the
/// interval's Bézier control points. The form is that of kurbo's
/// `CubicBez::arclen` (R. Levien); how `C` and `cap` were fitted is in
/// BENCHMARKS.md ("Reliability over random cubics").
pub(crate) const CUBIC_MODEL: [(GaussOrder, f64, f64); 3] = [
    (GaussOrder::G8, 1.3832e-7, 4.35e-2),
    (GaussOrder::G16, 7.2608e-14, 1.11e-2),
    (GaussOrder::G24, 9.1889e-20, 4.2e-3),
];

/// Gauss rule `order` of `f` over `x ∈ [−1, 1]`.
pub(crate) fn rule<F: Float>(order: GaussOrder, f: impl Fn(F) -> F) -> F {
    order.table().iter().fold(F::ZERO, |s, &[x, w]| {
        let (x, w) = (F::from_f64(x), F::from_f64(w));
        if x == F::ZERO {
            s + w * f(x)
        } else {
            s + w * (f(-x) + f(x))
        }
    })
}

/// Length of the cubic `seg` over `t ∈ [ta, tb]` by [`CUBIC_MODEL`].
pub(crate) fn cubic_rec<F: Float, const D: usize>(
    seg: &CubicSegment<F, D>,
    ta: F,
    tb: F,
    tol: F,
    depth: u32,
) -> Estimate<F> {
    let [c3, c2, c1, c0] = *seg.coeffs();
    let (m, r) = ((ta + tb) * F::HALF, (tb - ta) * F::HALF);
    // P'(t) at t = m + r·x is A·x² + B·x + C.
    let three = F::from_f64(3.0);
    let qa = scale(c3, three * r * r);
    let qb = scale(add(scale(c3, three * F::TWO * m), scale(c2, F::TWO)), r);
    let qc = add(add(scale(c3, three * m * m), scale(c2, F::TWO * m)), c1);
    // est, |d²P/dx²|²/|dP/dx|² summed over the 8-point nodes; their |P'|²
    // are kept for the 8-point rule, whose square roots are taken only if
    // it is the rule chosen.
    let mut turns = F::ZERO;
    let mut speeds2 = [[F::ZERO; 2]; 4];
    for (&[x, _], pair) in GaussOrder::G8.table().iter().zip(&mut speeds2) {
        let x = F::from_f64(x);
        // P' at ±x share their even and odd parts, and so do the turns.
        let (even, odd) = (add(scale(qa, x * x), qc), scale(qb, x));
        let (bend_even, bend_odd) = (qb, scale(qa, F::TWO * x));
        for (sign, q2) in [-F::ONE, F::ONE].into_iter().zip(pair.iter_mut()) {
            let d = add(even, scale(odd, sign));
            let turn = add(bend_even, scale(bend_odd, sign));
            let q = dot(d, d);
            turns += if q > F::ZERO {
                dot(turn, turn) / q
            } else {
                F::from_f64(f64::INFINITY)
            };
            *q2 = q;
        }
    }
    // The interval's Bézier control polygon against its chord.
    let at = |t: F| add(scale(add(scale(add(scale(c3, t), c2), t), c1), t), c0);
    let (p0, p3) = (at(ta), at(tb));
    let third = (tb - ta) / three;
    let p1 = add(p0, scale(add(sub(qa, qb), qc), third));
    let p2 = sub(p3, scale(add(add(qa, qb), qc), third));
    let bend = (dist(p0, p1) + dist(p1, p2) + dist(p2, p3) - dist(p0, p3)).max(F::ZERO);
    // A rule of |P'| over ±x pairs, from the even and odd parts again.
    let speed_rule = |order: GaussOrder| {
        let sum = order.table().iter().fold(F::ZERO, |s, &[x, w]| {
            let x = F::from_f64(x);
            let (even, odd) = (add(scale(qa, x * x), qc), scale(qb, x));
            let pair = if x == F::ZERO {
                norm(even)
            } else {
                norm(add(even, odd)) + norm(sub(even, odd))
            };
            s + F::from_f64(w) * pair
        });
        sum * r
    };
    // The polygon's length bounds the arc's: the float's resolution.
    let polygon = bend + dist(p0, p3);
    let enough = tol.max(F::EPSILON * F::from_f64(64.0) * polygon);
    let here = GaussOrder::G8.nodes() + 2;
    let (t3, mut power) = (turns * turns * turns, F::ONE);
    for (order, c, cap) in CUBIC_MODEL {
        power *= t3;
        let predicted = (F::from_f64(c) * power).min(F::from_f64(cap)) * bend;
        let last = order == GaussOrder::G24;
        if predicted <= enough || (last && depth >= MAX_DEPTH) {
            return if order == GaussOrder::G8 {
                let weights = GaussOrder::G8.table().iter().map(|&[_, w]| F::from_f64(w));
                let sum = weights
                    .zip(&speeds2)
                    .fold(F::ZERO, |s, (w, &[lo, hi])| s + w * (lo.sqrt() + hi.sqrt()));
                Estimate {
                    length: sum * r,
                    evaluations: here,
                }
            } else {
                Estimate {
                    length: speed_rule(order),
                    evaluations: here + order.nodes(),
                }
            };
        }
    }
    let left = cubic_rec(seg, ta, m, tol * F::HALF, depth + 1);
    let right = cubic_rec(seg, m, tb, tol * F::HALF, depth + 1);
    Estimate {
        evaluations: left.evaluations + right.evaluations + here,
        ..left.plus(right)
    }
}
