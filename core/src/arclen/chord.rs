//! Arc length by chords: the analytic form, chord sums by doubling,
//! supersampling, forward differencing and adaptive subdivision.

use super::*;

pub(crate) fn check_range<F: Float>(u0: F, u1: F) -> Result<(), Error> {
    finite(u0)?;
    finite(u1)?;
    if u0 >= F::ZERO && u0 <= u1 && u1 <= F::ONE {
        Ok(())
    } else {
        Err(Error::OutOfRange)
    }
}

/// Exact length of a cubic segment whose derivative keeps one direction
/// (straight segments, and straight lines traversed non-uniformly); `None`
/// for any other segment.
///
/// With `P'(u) = 3a·u² + 2b·u + c` all along a unit `e`, the speed is the
/// quadratic `f(u) = P'(u)·e`, and `∫|f|` is the antiderivative
/// `a·e u³ + b·e u² + c·e u` summed between the roots of `f`.
pub fn analytic<F: Float, const D: usize>(
    seg: &CubicSegment<F, D>,
    u0: F,
    u1: F,
) -> Option<Estimate<F>> {
    check_range(u0, u1).ok()?;
    let [a, b, c, _] = *seg.coeffs();
    let biggest = [a, b, c].into_iter().max_by(|x, y| {
        norm(*x)
            .partial_cmp(&norm(*y))
            .unwrap_or(core::cmp::Ordering::Equal)
    })?;
    let scale_len = norm(biggest);
    let Some(e) = normalize(biggest, F::ZERO) else {
        // All coefficients zero: a point.
        return Some(Estimate {
            length: F::ZERO,
            evaluations: 0,
        });
    };
    let tol = F::from_f64(64.0) * F::EPSILON * scale_len;
    for x in [a, b, c] {
        let off = sub(x, scale(e, dot(x, e)));
        if norm(off) > tol {
            return None;
        }
    }
    let (qa, qb, qc) = (F::from_f64(3.0) * dot(a, e), F::TWO * dot(b, e), dot(c, e));
    let anti = |u: F| ((dot(a, e) * u + dot(b, e)) * u + qc) * u;
    // Roots of qa u² + qb u + qc inside (u0, u1), in order.
    let mut cuts: Vec<F, 4> = Vec::new();
    let _ = cuts.push(u0);
    let mut roots = [F::ZERO; 2];
    let mut nr = 0;
    if qa == F::ZERO {
        if qb != F::ZERO {
            roots[0] = -qc / qb;
            nr = 1;
        }
    } else {
        let disc = qb * qb - F::from_f64(4.0) * qa * qc;
        if disc > F::ZERO {
            let sq = disc.sqrt();
            // Numerically stable pair.
            let q = -F::HALF * (qb + qb.signum0() * sq + if qb == F::ZERO { sq } else { F::ZERO });
            let (r1, r2) = (q / qa, if q != F::ZERO { qc / q } else { F::ZERO });
            roots = if r1 < r2 { [r1, r2] } else { [r2, r1] };
            nr = 2;
        }
    }
    for &r in roots.iter().take(nr) {
        if r > u0 && r < u1 {
            let _ = cuts.push(r);
        }
    }
    let _ = cuts.push(u1);
    let length = cuts.windows(2).fold(F::ZERO, |s, w| match w {
        [x, y] => s + (anti(*y) - anti(*x)).abs(),
        _ => s,
    });
    Some(Estimate {
        length,
        evaluations: 0,
    })
}

/// Sum of `n` chords between points at equal steps of `u`.
pub fn chords<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    n: u32,
) -> Estimate<F> {
    let n = n.max(1);
    let h = (u1 - u0) / F::from_u32(n);
    let mut prev = curve.point(u0);
    let mut length = F::ZERO;
    for i in 1..=n {
        let p = curve.point(u0 + h * F::from_u32(i));
        length += dist(p, prev);
        prev = p;
    }
    Estimate {
        length,
        evaluations: n + 1,
    }
}

/// Doubles `n` from 16 until successive estimates agree within `accuracy`
/// twice in a row, then extrapolates (chord sums err as `1/n²`, so the limit is
/// about `L₂ₙ + (L₂ₙ − Lₙ)/3`).
pub(crate) fn doubling<F: Float>(
    accuracy: F,
    mut est: impl FnMut(u32) -> Estimate<F>,
) -> Estimate<F> {
    let mut n = 16;
    let mut prev = est(n);
    let mut spent = prev.evaluations;
    let mut agreed = false;
    loop {
        n = n.saturating_mul(2);
        let cur = est(n);
        spent = spent.saturating_add(cur.evaluations);
        let diff = cur.length - prev.length;
        // Two agreements in a row: one alone can be a coincidence before
        // the sums converge (near a cusp, chords cut the dip short at one
        // density and again at the next).
        let agrees = diff.abs() <= accuracy;
        if (agrees && agreed) || n >= MAX_CHORDS {
            return Estimate {
                length: cur.length + diff / F::from_f64(3.0),
                evaluations: spent,
            };
        }
        agreed = agrees;
        prev = cur;
    }
}

/// Supersampling: chords at small increments of `u`, doubled until
/// successive sums agree within `accuracy` twice in a row (at most
/// [`MAX_CHORDS`]).
///
/// # Errors
/// [`Error::OutOfRange`] unless `0 ≤ u0 ≤ u1 ≤ 1`, [`Error::NonPositiveLimit`]
/// for an accuracy that is not positive.
pub fn supersample<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    accuracy: F,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    let accuracy = positive_limit(accuracy)?;
    Ok(doubling(accuracy, |n| chords(curve, u0, u1, n)))
}

/// Chord sum of one cubic segment with its points stepped by forward
/// differences (three additions per point, no polynomial evaluation).
pub fn forward_difference_steps<F: Float, const D: usize>(
    seg: &CubicSegment<F, D>,
    u0: F,
    u1: F,
    n: u32,
) -> Estimate<F> {
    let n = n.max(1);
    let [a, b, c, d] = *seg.coeffs();
    let h = (u1 - u0) / F::from_u32(n);
    let (h2, h3) = (h * h, h * h * h);
    let three = F::from_f64(3.0);
    let six = F::from_f64(6.0);
    // Differences of a u³ + b u² + c u + d at u0 with step h.
    let mut p = add(scale(add(scale(add(scale(a, u0), b), u0), c), u0), d);
    let mut d1 = add(
        add(
            scale(a, three * u0 * u0 * h + three * u0 * h2 + h3),
            scale(b, F::TWO * u0 * h + h2),
        ),
        scale(c, h),
    );
    let mut d2 = add(scale(a, six * u0 * h2 + six * h3), scale(b, F::TWO * h2));
    let d3 = scale(a, six * h3);
    let mut length = F::ZERO;
    for _ in 0..n {
        let next = add(p, d1);
        length += dist(next, p);
        p = next;
        d1 = add(d1, d2);
        d2 = add(d2, d3);
    }
    Estimate {
        length,
        evaluations: n + 1,
    }
}

/// Forward differencing over one cubic segment, doubled until successive
/// sums agree within `accuracy` twice in a row.
///
/// # Errors
/// As [`supersample`].
pub fn forward_difference<F: Float, const D: usize>(
    seg: &CubicSegment<F, D>,
    u0: F,
    u1: F,
    accuracy: F,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    let accuracy = positive_limit(accuracy)?;
    Ok(doubling(accuracy, |n| {
        forward_difference_steps(seg, u0, u1, n)
    }))
}

/// The adaptive approach: compare the chord of an interval with the two
/// chords of its halves; subdivide where they disagree by more than the
/// interval's share of `accuracy`. Every interval is subdivided to
/// [`MIN_DEPTH`] before any test, since the test can pass too early (an S
/// curve whose halves happen to have the chord's length), and no deeper than
/// [`MAX_DEPTH`]. The test can also pass too early across a sharp dip in the
/// speed (a near-cusp, which chords cut short at every level until they
/// resolve it), so an interval where `P'·P''` at its ends and middle shows
/// such a dip (as in [`adaptive_gauss`]) is subdivided regardless; and an
/// interval that passes is confirmed one level down, by its quarters
/// against its halves, before it is accepted.
///
/// # Errors
/// As [`supersample`].
pub fn adaptive_subdivision<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    accuracy: F,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    let accuracy = positive_limit(accuracy)?;
    let (p0, p1) = (curve.eval(u0), curve.eval(u1));
    let rest = subdivide(curve, (u0, p0), (u1, p1), accuracy, 0);
    Ok(Estimate {
        length: rest.length,
        evaluations: rest.evaluations + 2,
    })
}

pub(crate) fn subdivide<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    (a, pa): (F, CurvePoint<F, D>),
    (b, pb): (F, CurvePoint<F, D>),
    tol: F,
    depth: u32,
) -> Estimate<F> {
    let m = (a + b) * F::HALF;
    let pm = curve.eval(m);
    let whole = dist(pa.pos, pb.pos);
    let halves = dist(pa.pos, pm.pos) + dist(pm.pos, pb.pos);
    let mut dips = Dips::new(a, b);
    for (u, p) in [(a, pa), (m, pm), (b, pb)] {
        dips.probe(u, p);
    }
    if depth >= MAX_DEPTH {
        return Estimate {
            length: halves + (halves - whole) / F::from_f64(3.0),
            evaluations: 1,
        };
    }
    let mut spent = 1;
    if depth >= MIN_DEPTH && dips.sharpest.is_none() && (halves - whole).abs() <= tol {
        // Confirm one level down: a symmetric S between the ends can make
        // the halves match the chord by coincidence, but not the quarters
        // the halves as well.
        let quarter = (b - a) * F::from_f64(0.25);
        let (q1, q3) = (curve.point(a + quarter), curve.point(b - quarter));
        spent += 2;
        let quarters = dist(pa.pos, q1) + dist(q1, pm.pos) + dist(pm.pos, q3) + dist(q3, pb.pos);
        if (quarters - halves).abs() <= tol * F::from_f64(0.25) {
            return Estimate {
                length: quarters + (quarters - halves) / F::from_f64(3.0),
                evaluations: spent,
            };
        }
    }
    let left = subdivide(curve, (a, pa), (m, pm), tol * F::HALF, depth + 1);
    let right = subdivide(curve, (m, pm), (b, pb), tol * F::HALF, depth + 1);
    Estimate {
        evaluations: left.evaluations + right.evaluations + spent,
        ..left.plus(right)
    }
}
