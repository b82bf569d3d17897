//! Arc length `s = ∫|P'(u)| du`, by every method of the notes, and the
//! table `ArcLengthTable` that turns it around into `u = U(s)`.
//!
//! Parent, "Reparameterizing by Arc Length": analytic, forward differencing,
//! supersampling, the adaptive approach, Gaussian quadrature and adaptive
//! Gaussian quadrature. Each estimate reports how many curve evaluations it
//! spent ([`Estimate::evaluations`]); numeric integration splits the range
//! at the curve's piece boundaries ([`Curve::pieces`]), where `|P'|` can
//! have a kink. Every loop and recursion has a named cap.
//!
//! ```
//! use servoease::{arclen, CubicSegment};
//! // A straight line traversed non-uniformly: length is exactly 5.
//! let seg = CubicSegment::bezier([[0.0, 0.0], [0.3, 0.4], [2.7, 3.6], [3.0, 4.0]])?;
//! let est = arclen::adaptive_gauss(&seg, 0.0, 1.0, 1e-12)?;
//! assert!((est.length - 5.0_f64).abs() < 1e-12);
//! assert!((arclen::analytic(&seg, 0.0, 1.0).unwrap().length - 5.0).abs() < 1e-14);
//! # Ok::<(), servoease::Error>(())
//! ```

use crate::Float;
use crate::curve::{CubicSegment, Curve, CurvePoint};
use crate::error::{Error, finite, positive_limit};
use crate::vector::{add, dist, dot, norm, normalize, scale, sub};
use heapless::Vec;

/// The accuracy the crate uses where none is given: `1e-6` of the unit of
/// length (absolute).
pub const DEFAULT_ACCURACY: f64 = 1e-6;

/// Deepest recursion of the adaptive methods.
pub const MAX_DEPTH: u32 = 24;

/// Subdivision level the adaptive subdivision reaches before it starts to
/// compare estimates (the notes: "Test can fail – subdivide to predefined
/// level, then start testing").
pub const MIN_DEPTH: u32 = 3;

/// Most chords a doubling method tries before it settles (`2^22`).
pub const MAX_CHORDS: u32 = 1 << 22;

/// An arc length with the work it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate<F> {
    /// The length.
    pub length: F,
    /// Curve evaluations (`P(u)` or `P'(u)`) spent on it.
    pub evaluations: u32,
}

impl<F: Float> Estimate<F> {
    fn plus(self, o: Self) -> Self {
        Estimate {
            length: self.length + o.length,
            evaluations: self.evaluations.saturating_add(o.evaluations),
        }
    }
}

fn check_range<F: Float>(u0: F, u1: F) -> Result<(), Error> {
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
fn doubling<F: Float>(accuracy: F, mut est: impl FnMut(u32) -> Estimate<F>) -> Estimate<F> {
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

fn subdivide<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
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

/// Tabulated Gauss–Legendre rules on `[-1, 1]`: nonnegative abscissae with
/// their weights (the rule is symmetric). Computed for this crate by Newton
/// iteration on the Legendre polynomials in 50-digit arithmetic; the tests
/// check each rule integrates polynomials of degree `2n − 1` exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaussOrder {
    /// 5 nodes, exact to degree 9.
    G5,
    /// 8 nodes, exact to degree 15.
    G8,
    /// 16 nodes, exact to degree 31.
    G16,
    /// 24 nodes, exact to degree 47.
    G24,
}

const GAUSS5: &[[f64; 2]] = &[
    [0.0, 0.5688888888888889],
    [0.5384693101056831, 0.47862867049936647],
    [0.906179845938664, 0.23692688505618908],
];
const GAUSS8: &[[f64; 2]] = &[
    [0.1834346424956498, 0.362683783378362],
    [0.525532409916329, 0.31370664587788727],
    [0.7966664774136267, 0.22238103445337448],
    [0.9602898564975363, 0.10122853629037626],
];
const GAUSS16: &[[f64; 2]] = &[
    [0.09501250983763744, 0.1894506104550685],
    [0.2816035507792589, 0.18260341504492358],
    [0.45801677765722737, 0.16915651939500254],
    [0.6178762444026438, 0.14959598881657674],
    [0.755404408355003, 0.12462897125553388],
    [0.8656312023878318, 0.09515851168249279],
    [0.9445750230732326, 0.062253523938647894],
    [0.9894009349916499, 0.027152459411754096],
];
const GAUSS24: &[[f64; 2]] = &[
    [0.06405689286260563, 0.12793819534675216],
    [0.1911188674736163, 0.1258374563468283],
    [0.3150426796961634, 0.12167047292780339],
    [0.4337935076260451, 0.1155056680537256],
    [0.5454214713888396, 0.10744427011596563],
    [0.6480936519369755, 0.09761865210411388],
    [0.7401241915785544, 0.08619016153195327],
    [0.820001985973903, 0.0733464814110803],
    [0.8864155270044011, 0.05929858491543678],
    [0.9382745520027328, 0.04427743881741981],
    [0.9747285559713095, 0.028531388628933663],
    [0.9951872199970213, 0.0123412297999872],
];

impl GaussOrder {
    /// Nonnegative abscissae and weights.
    pub fn table(self) -> &'static [[f64; 2]] {
        match self {
            GaussOrder::G5 => GAUSS5,
            GaussOrder::G8 => GAUSS8,
            GaussOrder::G16 => GAUSS16,
            GaussOrder::G24 => GAUSS24,
        }
    }

    /// Number of nodes.
    pub fn nodes(self) -> u32 {
        match self {
            GaussOrder::G5 => 5,
            GaussOrder::G8 => 8,
            GaussOrder::G16 => 16,
            GaussOrder::G24 => 24,
        }
    }
}

/// `∫ f` over `[a, b]` by the rule: `(b−a)/2 · Σ wᵢ f(m + xᵢ(b−a)/2)`.
pub(crate) fn gauss_rule<F: Float>(order: GaussOrder, a: F, b: F, f: impl Fn(F) -> F) -> F {
    let (m, r) = ((a + b) * F::HALF, (b - a) * F::HALF);
    rule(order, |x| f(m + r * x)) * r
}

/// Calls `f(a, b)` for each smooth piece of `[u0, u1]`.
fn by_piece<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    mut f: impl FnMut(F, F) -> Estimate<F>,
) -> Estimate<F> {
    each_piece(curve, u0, u1, |_, a, b| f(a, b))
}

/// As [`by_piece`], with the index of the piece each part lies in.
fn each_piece<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    mut f: impl FnMut(usize, F, F) -> Estimate<F>,
) -> Estimate<F> {
    let n = u32::try_from(curve.pieces().max(1)).unwrap_or(u32::MAX);
    let nf = F::from_u32(n);
    let mut total = Estimate {
        length: F::ZERO,
        evaluations: 0,
    };
    let mut a = u0;
    // First boundary strictly above u0.
    let mut k = u32::try_from((u0 * nf).floor().to_f64().max(0.0) as u64).unwrap_or(n) + 1;
    while a < u1 {
        let b = if k >= n {
            u1
        } else {
            (F::from_u32(k) / nf).min(u1)
        };
        if b > a {
            let piece = usize::try_from(k.saturating_sub(1).min(n - 1)).unwrap_or(0);
            total = total.plus(f(piece, a, b));
        }
        a = b;
        k += 1;
        if k > n + 1 {
            break;
        }
    }
    total
}

/// Gauss–Legendre quadrature of `|P'(u)|` with the given rule, on each
/// smooth piece.
///
/// # Errors
/// [`Error::OutOfRange`] unless `0 ≤ u0 ≤ u1 ≤ 1`.
pub fn gauss<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    order: GaussOrder,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    Ok(by_piece(curve, u0, u1, |a, b| Estimate {
        length: gauss_rule(order, a, b, |u| norm(curve.deriv(u))),
        evaluations: order.nodes(),
    }))
}

/// Adaptive Gaussian quadrature, reliable at every accuracy: the error
/// estimate that decides where to stop is checked over tens of thousands of
/// random cubics, near-cusps included (BENCHMARKS.md), and each interval
/// gets its width's share of `accuracy`.
///
/// **Cubic pieces** ([`Curve::cubic_piece`]: cubic segments and splines)
/// are integrated on the polynomial itself, in each interval's own
/// coordinate, with an a-priori model in the manner of kurbo's
/// `CubicBez::arclen`: from how fast the speed turns at the 8-point nodes
/// and the interval's Bézier control polygon, predict the 8-, 16- and
/// 24-point errors, and use the first rule predicted good enough, or split
/// in halves. The model's constants were fitted here on one set of random
/// cubics and checked on another.
///
/// **Any other curve** takes a check after the fact: the 8- and 16-point
/// rules are compared, and the 16-point result is accepted when they agree
/// to a quarter of the interval's share, unless the speed dips inside;
/// otherwise the interval is split (at most [`MAX_DEPTH`] deep). Two things
/// make this reliable rather than merely fast:
///
/// - **Dips.** Where `|P'|` nearly vanishes (a near-cusp) the integrand has
///   complex singularities close to the real axis, and Gauss rules of every
///   order can agree with each other while all missing the dip. The sign of
///   `P'·P''` (half the derivative of `|P'|²`) at the 16 nodes and just
///   inside both ends finds each local minimum of the speed; one whose
///   singularities lie within a quarter of the interval's width of the
///   real axis (from `|P'|²` and the slope of `P'·P''` there) becomes the
///   split point, so that it sits at an end of both halves, where Gauss
///   rules converge fast. (A tenth instead of a quarter let one of 20 000
///   random cubics miss its accuracy.)
/// - **A plain error estimate.** `|G16 − G8|` bounds the 16-point result's
///   error; it is not squared or extrapolated, and the factor 4 of margin
///   covers intervals whose errors add up. Predictions like
///   `e16 ≈ e8²/L`, which assume fast convergence, were accepted on
///   intervals where both rules were wrong by the same amount: over 20 000
///   random cubics such a rule missed the accuracy asked on 24 % of them at
///   `1e-6`, by up to 4 700 times.
///
/// Below the float's own resolution (`64·ε` of the length) neither asks for
/// more, so `f32` meets a tiny `accuracy` to its own precision without
/// subdividing to the limit. The tests hold 500 random cubics to `1e-3`,
/// `1e-6` and `1e-9` on both paths, against an independent reference graded
/// toward each speed minimum.
///
/// # Errors
/// As [`supersample`].
pub fn adaptive_gauss<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    accuracy: F,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    let accuracy = positive_limit(accuracy)?;
    let pieces = F::from_u32(u32::try_from(curve.pieces().max(1)).unwrap_or(1));
    Ok(each_piece(curve, u0, u1, |i, a, b| {
        // Each piece gets the share of the accuracy its width is of one piece.
        let tol = accuracy * (b - a) * pieces.max(F::ONE);
        // Where in the piece's own parameter.
        let start = F::from_u32(u32::try_from(i).unwrap_or(0));
        match curve.cubic_piece(i) {
            Some(seg) => cubic_rec(&seg, a * pieces - start, b * pieces - start, tol, 0),
            None => adaptive_gauss_rec(curve, a, b, tol, 0),
        }
    }))
}

/// The error model for cubic pieces: `n`-point Gauss on an interval errs by
/// at most `min(C·est^(3n/8), cap)·(|polygon| − |chord|)`, where `est` sums
/// `(h/2)²·|P''|²/|P'|²` over the 8-point nodes (how fast the speed turns,
/// in the interval's own scale) and polygon and chord are those of the
/// interval's Bézier control points. The form is that of kurbo's
/// `CubicBez::arclen` (R. Levien); `C` and `cap` were fitted here, as the
/// largest ratio seen over 378 000 intervals of 6000 random cubics (down to
/// 1/32 of each), times 4 and 1.5 for margin.
const CUBIC_MODEL: [(GaussOrder, f64, f64); 3] = [
    (GaussOrder::G8, 1.3832e-7, 4.35e-2),
    (GaussOrder::G16, 7.2608e-14, 1.11e-2),
    (GaussOrder::G24, 9.1889e-20, 4.2e-3),
];

/// Gauss rule `order` of `f` over `x ∈ [−1, 1]`.
fn rule<F: Float>(order: GaussOrder, f: impl Fn(F) -> F) -> F {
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
fn cubic_rec<F: Float, const D: usize>(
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

fn adaptive_gauss_rec<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    a: F,
    b: F,
    tol: F,
    depth: u32,
) -> Estimate<F> {
    let (m, r) = ((a + b) * F::HALF, (b - a) * F::HALF);
    let lo = gauss_rule(GaussOrder::G8, a, b, |u| norm(curve.deriv(u)));
    // The 16-point rule, its nodes visited in order from a to b, with a
    // probe just inside each end (beyond the outermost nodes) for dips
    // there.
    let mut dips = Dips::new(a, b);
    let edge = F::ONE - F::from_f64(1e-3);
    dips.probe(m - r * edge, curve.eval(m - r * edge));
    let mut hi = F::ZERO;
    let left = GAUSS16.iter().rev().map(|&[x, w]| (-x, w));
    for (x, w) in left.chain(GAUSS16.iter().map(|&[x, w]| (x, w))) {
        let u = m + r * F::from_f64(x);
        let p = curve.eval(u);
        hi += F::from_f64(w) * norm(p.d1);
        dips.probe(u, p);
    }
    dips.probe(m + r * edge, curve.eval(m + r * edge));
    let hi = hi * r;
    let here = GaussOrder::G8.nodes() + GaussOrder::G16.nodes() + 2;
    let done = Estimate {
        length: hi,
        evaluations: here,
    };
    if depth >= MAX_DEPTH {
        return done;
    }
    let enough = (tol * F::from_f64(0.25)).max(F::EPSILON * F::from_f64(64.0) * hi.abs());
    let split = match dips.sharpest {
        Some((at, _)) => at,
        None if (hi - lo).abs() <= enough => return done,
        None => m,
    };
    let share = (split - a) / (b - a);
    let left = adaptive_gauss_rec(curve, a, split, tol * share, depth + 1);
    let right = adaptive_gauss_rec(curve, split, b, tol * (F::ONE - share), depth + 1);
    Estimate {
        evaluations: left.evaluations + right.evaluations + here,
        ..left.plus(right)
    }
}

/// Local minima of the speed on `[a, b]`, from the sign changes of
/// `g = P'·P''` (half the derivative of `q = |P'|²`) between probes taken
/// in order, and the sharpest of them worth splitting at.
struct Dips<F> {
    a: F,
    b: F,
    prev: Option<(F, F, F)>,
    /// Where, and how far its complex singularities are in half-widths.
    sharpest: Option<(F, F)>,
}

impl<F: Float> Dips<F> {
    fn new(a: F, b: F) -> Self {
        Dips {
            a,
            b,
            prev: None,
            sharpest: None,
        }
    }

    fn probe<const D: usize>(&mut self, u: F, p: CurvePoint<F, D>) {
        let (g, q) = (dot(p.d1, p.d2), dot(p.d1, p.d1));
        if let Some((u0, g0, q0)) = self.prev
            && g0 < F::ZERO
            && g >= F::ZERO
            && u > u0
        {
            // Near the minimum q ≈ q_min + slope·(u − u*)², with slope the
            // rise of g: its roots are √(q_min/slope) off the real axis.
            let slope = (g - g0) / (u - u0);
            let at = u0 - g0 / slope;
            let half = (self.b - self.a) * F::HALF;
            let reach = (q0.min(q) / slope).sqrt() / half;
            let margin = (self.b - self.a) * F::from_f64(1e-4);
            let inside = at > self.a + margin && at < self.b - margin;
            let sharper = self.sharpest.is_none_or(|(_, r)| reach < r);
            if inside && reach < F::HALF && sharper {
                self.sharpest = Some((at, reach));
            }
        }
        self.prev = Some((u, g, q));
    }
}

/// How an [`ArcLengthTable`] measures the length between its entries.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Method<F> {
    /// One chord per entry: the notes' supersampled table, cheapest and
    /// least accurate.
    Chords,
    /// [`supersample`] at this accuracy.
    Supersample(F),
    /// [`adaptive_subdivision`] at this accuracy.
    AdaptiveSubdivision(F),
    /// [`gauss`] with this rule.
    Gauss(GaussOrder),
    /// [`adaptive_gauss`] at this accuracy.
    AdaptiveGauss(F),
}

impl<F: Float> Default for Method<F> {
    fn default() -> Self {
        Method::AdaptiveGauss(F::from_f64(DEFAULT_ACCURACY))
    }
}

/// Length of `curve` on `[u0, u1]` by `method`.
///
/// # Errors
/// As the method's own function.
pub fn measure<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    method: Method<F>,
) -> Result<Estimate<F>, Error> {
    match method {
        Method::Chords => {
            check_range(u0, u1)?;
            Ok(chords(curve, u0, u1, 1))
        }
        Method::Supersample(acc) => supersample(curve, u0, u1, acc),
        Method::AdaptiveSubdivision(acc) => adaptive_subdivision(curve, u0, u1, acc),
        Method::Gauss(order) => gauss(curve, u0, u1, order),
        Method::AdaptiveGauss(acc) => adaptive_gauss(curve, u0, u1, acc),
    }
}

/// A table of `N` pairs `(u, s)`, `u` at equal steps over `[0, 1]` and `s`
/// the arc length from `u = 0` normalized by the total (which is kept), so
/// that `u = U(s)` can be looked up without integrating: binary search and
/// interpolation, optionally refined by Newton's method on the curve.
///
/// Parent, "Reparameterizing by Arc Length - supersample": "build table of
/// (parametric value, arc length) pairs … normalize total distance to 1.0".
///
/// Between entries `U(s)` is a cubic Hermite in `s` whose end slopes are
/// the exact `du/ds = L/|P'(u)|` at the entries (taken just inside the
/// interval, so a kink of a polyline does not leak across), limited to
/// three times the interval's secant slope (Fritsch–Carlson, so that it is
/// monotone even next to a cusp) and clamped to the bracketing entries;
/// where `|P'|` vanishes at an entry it falls back to linear interpolation. That costs a few multiplications over linear
/// interpolation and cuts the speed error by orders of magnitude (see
/// BENCHMARKS.md).
///
/// Memory: `3·N` floats plus the total.
#[derive(Debug, Clone, PartialEq)]
pub struct ArcLengthTable<F, const N: usize> {
    /// `s` at `u = i/(N−1)`, normalized.
    s: [F; N],
    /// `du/ds` at the start and end of the interval from entry `i`.
    du_ds: [[F; 2]; N],
    total: F,
    evaluations: u32,
}

impl<F: Float, const N: usize> ArcLengthTable<F, N> {
    /// Measures `curve` between consecutive entries by `method`.
    ///
    /// # Errors
    /// [`Error::ZeroDistance`] if the curve has no length, and the method's
    /// errors.
    pub fn new<const D: usize, C: Curve<F, D> + ?Sized>(
        curve: &C,
        method: Method<F>,
    ) -> Result<Self, Error> {
        const { assert!(N >= 2, "an arc-length table needs at least 2 entries") };
        let mut s = [F::ZERO; N];
        let last = F::from_u32(u32::try_from(N - 1).unwrap_or(u32::MAX));
        let mut acc = F::ZERO;
        let mut evaluations = 0u32;
        let mut prev_u = F::ZERO;
        for (i, slot) in s.iter_mut().enumerate().skip(1) {
            let u = if i == N - 1 {
                F::ONE
            } else {
                F::from_u32(u32::try_from(i).unwrap_or(0)) / last
            };
            let est = measure(curve, prev_u, u, method)?;
            acc += est.length;
            evaluations = evaluations.saturating_add(est.evaluations);
            *slot = acc;
            prev_u = u;
        }
        let total = finite(acc)?;
        if total <= F::ZERO {
            return Err(Error::ZeroDistance);
        }
        let inv = F::ONE / total;
        s.iter_mut().for_each(|x| *x *= inv);
        if let Some(x) = s.last_mut() {
            *x = F::ONE;
        }
        // du/ds = L/|P'| just inside each end of each interval.
        let mut du_ds = [[F::ZERO; 2]; N];
        let inset = F::from_f64(1e-9) / last;
        let slope = |u: F| {
            let speed = norm(curve.deriv(u));
            if speed > F::ZERO && speed.is_finite() {
                total / speed
            } else {
                F::ZERO
            }
        };
        for (i, m) in du_ds.iter_mut().enumerate().take(N - 1) {
            let ua = F::from_u32(u32::try_from(i).unwrap_or(0)) / last;
            let ub = F::from_u32(u32::try_from(i + 1).unwrap_or(0)) / last;
            // Fritsch–Carlson: slopes of at most three times the secant's
            // keep the cubic monotone inside its interval. Near a cusp
            // L/|P'| grows without bound, and the cubic would overshoot,
            // turn back and stall the motion.
            let ds = match (s.get(i), s.get(i + 1)) {
                (Some(&a), Some(&b)) => b - a,
                _ => F::ZERO,
            };
            let cap = if ds > F::ZERO {
                F::from_f64(3.0) / (last * ds)
            } else {
                F::ZERO
            };
            *m = [slope(ua + inset).min(cap), slope(ub - inset).min(cap)];
        }
        evaluations = evaluations.saturating_add(2 * u32::try_from(N - 1).unwrap_or(0));
        Ok(ArcLengthTable {
            s,
            du_ds,
            total,
            evaluations,
        })
    }

    /// Total arc length of the curve.
    pub fn total(&self) -> F {
        self.total
    }

    /// Curve evaluations spent building the table.
    pub fn evaluations(&self) -> u32 {
        self.evaluations
    }

    /// The `(u, s)` pairs.
    pub fn entries(&self) -> impl Iterator<Item = (F, F)> + '_ {
        let last = F::from_u32(u32::try_from(N - 1).unwrap_or(1));
        self.s
            .iter()
            .enumerate()
            .map(move |(i, &s)| (F::from_u32(u32::try_from(i).unwrap_or(0)) / last, s))
    }

    /// Normalized arc length `s` at `u`, interpolated linearly in the table.
    pub fn s_at(&self, u: F) -> F {
        let last = F::from_u32(u32::try_from(N - 1).unwrap_or(1));
        let x = u.clamp(F::ZERO, F::ONE) * last;
        let i = (x.floor().to_f64() as usize).min(N - 2);
        let f = x - F::from_u32(u32::try_from(i).unwrap_or(0));
        match (self.s.get(i), self.s.get(i + 1)) {
            (Some(&a), Some(&b)) => a + (b - a) * f,
            _ => F::ONE,
        }
    }

    /// `u = U(s)` for normalized `s` (clamped to `[0, 1]`): binary search,
    /// then Hermite interpolation between the two entries.
    pub fn u_at(&self, s: F) -> F {
        let (u, _, _) = self.bracket(s);
        u
    }

    /// `U(s)` by plain linear interpolation between entries, for comparison.
    pub fn u_at_linear(&self, s: F) -> F {
        let s = s.clamp(F::ZERO, F::ONE);
        let (i, a, b, ua, ub) = self.find(s);
        let _ = i;
        let f = if b > a { (s - a) / (b - a) } else { F::ZERO };
        ua + (ub - ua) * f
    }

    /// `U(s)` with `U(s)` from the table refined by up to `iterations`
    /// Newton steps on the curve: `u ← u − (S(u) − s)/(|P'(u)|/L)`, where
    /// `S(u)` is the table entry below plus an 8-point Gauss integral from
    /// it (split at the curve's piece boundaries), kept within the
    /// bracketing entries.
    pub fn u_at_refined<const D: usize, C: Curve<F, D> + ?Sized>(
        &self,
        curve: &C,
        s: F,
        iterations: u32,
    ) -> F {
        let s = s.clamp(F::ZERO, F::ONE);
        let (mut u, (ua, sa), ub) = self.bracket(s);
        let inv_total = F::ONE / self.total;
        for _ in 0..iterations {
            // Split at piece boundaries: |P'| has a kink there.
            let part = by_piece(curve, ua, u, |a, b| Estimate {
                length: gauss_rule(GaussOrder::G8, a, b, |x| norm(curve.deriv(x))),
                evaluations: 0,
            });
            let here = sa + part.length * inv_total;
            let speed = norm(curve.deriv(u)) * inv_total;
            if speed <= F::ZERO {
                break;
            }
            let next = (u - (here - s) / speed).clamp(ua, ub);
            let done = (next - u).abs() <= F::EPSILON * F::from_f64(4.0);
            u = next;
            if done {
                break;
            }
        }
        u
    }

    /// `(i, s_i, s_i+1, u_i, u_i+1)` for the interval holding `s`.
    #[inline]
    fn find(&self, s: F) -> (usize, F, F, F, F) {
        let last = F::from_u32(u32::try_from(N - 1).unwrap_or(1));
        // First entry with s_i >= s, so the bracket is (i-1, i).
        let i = self.s.partition_point(|&x| x < s).clamp(1, N - 1) - 1;
        let a = self.s.get(i).copied().unwrap_or(F::ZERO);
        let b = self.s.get(i + 1).copied().unwrap_or(F::ONE);
        let ua = F::from_u32(u32::try_from(i).unwrap_or(0)) / last;
        let ub = F::from_u32(u32::try_from(i + 1).unwrap_or(0)) / last;
        (i, a, b, ua, ub)
    }

    /// `(u, (u_i, s_i), u_i+1)`: the interpolated `u` and its bracket.
    #[inline]
    fn bracket(&self, s: F) -> (F, (F, F), F) {
        let s = s.clamp(F::ZERO, F::ONE);
        let (i, a, b, ua, ub) = self.find(s);
        let h = b - a;
        if h <= F::ZERO {
            return (ua, (ua, a), ub);
        }
        let x = (s - a) / h;
        let [ma, mb] = self.du_ds.get(i).copied().unwrap_or([F::ZERO; 2]);
        let du = ub - ua;
        let u = if ma > F::ZERO && mb > F::ZERO {
            // Hermite basis on x in [0, 1] with tangents scaled by h.
            let (x2, x3) = (x * x, x * x * x);
            let three = F::from_f64(3.0);
            let h01 = three * x2 - F::TWO * x3;
            let h10 = x3 - F::TWO * x2 + x;
            let h11 = x3 - x2;
            ua + du * h01 + h * (ma * h10 + mb * h11)
        } else {
            ua + du * x
        };
        (u.clamp(ua, ub), (ua, a), ub)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curve::{Curve, Spline};

    fn curvy() -> CubicSegment<f64, 2> {
        CubicSegment::bezier([[0.0, 0.0], [0.2, 1.5], [1.4, -0.9], [2.0, 0.7]]).unwrap()
    }

    /// The four-segment Catmull-Rom curve of the table goal: a zig-zag
    /// whose speed in `u` varies by tens of percent.
    pub(crate) fn four_segment_cr() -> Spline<f64, 2, 8> {
        Spline::catmull_rom(&[[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.5, 1.5], [4.0, 0.0]]).unwrap()
    }

    /// A harsher one: uneven key spacing, speed in `u` varying by over 100 %.
    pub(crate) fn uneven_cr() -> Spline<f64, 2, 8> {
        Spline::catmull_rom(&[[0.0, 0.0], [1.0, 2.0], [2.0, 2.2], [4.0, -1.0], [4.5, 0.0]]).unwrap()
    }

    /// An independent reference for a cubic's length, built to survive
    /// near-cusps: split at every minimum of the speed (sign changes of
    /// `P'·P''` on a 4096-point grid, refined by bisection), then 24-point
    /// Gauss on intervals graded geometrically, halving 30 times, toward
    /// both ends of each piece, where such a minimum sits.
    fn graded_reference(c: &CubicSegment<f64, 2>) -> f64 {
        let g = |u: f64| {
            let p = c.eval(u);
            dot(p.d1, p.d2)
        };
        let mut cuts = std::vec![0.0];
        let n = 4096;
        for i in 0..n {
            let (mut lo, mut hi) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            if g(lo) < 0.0 && g(hi) >= 0.0 {
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if g(mid) < 0.0 { lo = mid } else { hi = mid }
                }
                cuts.push(0.5 * (lo + hi));
            }
        }
        cuts.push(1.0);
        let speed = |u: f64| norm(c.deriv(u));
        let mut total = 0.0;
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let mut h = 0.5 * (b - a);
            for _ in 0..30 {
                total += gauss_rule(GaussOrder::G24, a + h * 0.5, a + h, speed)
                    + gauss_rule(GaussOrder::G24, b - h, b - h * 0.5, speed);
                h *= 0.5;
            }
            total += gauss_rule(GaussOrder::G24, a, a + h, speed)
                + gauss_rule(GaussOrder::G24, b - h, b, speed);
        }
        total
    }

    /// A curve that does not say it is polynomial: the generic path.
    struct Opaque(CubicSegment<f64, 2>);

    impl Curve<f64, 2> for Opaque {
        fn eval(&self, u: f64) -> crate::CurvePoint<f64, 2> {
            self.0.eval(u)
        }
    }

    /// Cubics with control points uniform in the square [−1, 1]², from a
    /// fixed seed (xorshift): many have near-cusps.
    fn random_cubics() -> impl Iterator<Item = ([[f64; 2]; 4], CubicSegment<f64, 2>)> {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        core::iter::repeat_with(move || {
            let p: [[f64; 2]; 4] = core::array::from_fn(|_| [rnd(), rnd()]);
            (p, CubicSegment::bezier(p).unwrap())
        })
    }

    /// 500 random cubics, control points uniform in the square [−1, 1]²:
    /// many have near-cusps, where an error estimate that assumes fast
    /// convergence is fooled (the earlier one of adaptive Gauss missed 1e-6
    /// on a quarter of such curves, by up to 4 700 times).
    #[test]
    fn arc_length_methods_meet_their_accuracy_on_random_cubics() {
        for (i, (p, c)) in random_cubics().take(500).enumerate() {
            let want = graded_reference(&c);
            for acc in [1e-3, 1e-6, 1e-9] {
                // The error model fitted to cubics, and the generic checks.
                let fitted = adaptive_gauss(&c, 0.0, 1.0, acc).unwrap().length;
                let generic = adaptive_gauss(&Opaque(c), 0.0, 1.0, acc).unwrap().length;
                for (how, got) in [("fitted", fitted), ("generic", generic)] {
                    assert!(
                        (got - want).abs() <= acc,
                        "{how} {p:?} at {acc:e}: {got} vs {want}"
                    );
                }
            }
            // The notes' methods, costlier, on the first 200 (3 % of such
            // curves fooled adaptive subdivision at 1e-6 before it confirmed
            // each interval one level down).
            if i < 200 {
                for acc in [1e-3, 1e-6] {
                    for (name, got) in [
                        ("subdivision", adaptive_subdivision(&c, 0.0, 1.0, acc)),
                        ("supersample", supersample(&c, 0.0, 1.0, acc)),
                        ("forward difference", forward_difference(&c, 0.0, 1.0, acc)),
                    ] {
                        let got = got.unwrap().length;
                        assert!((got - want).abs() <= acc, "{name} {p:?} at {acc:e}");
                    }
                }
            }
        }
    }

    /// Random cubics again, through a 64-entry table: `U(s)` never runs
    /// backwards, even next to a near-cusp where `du/ds` is huge (before
    /// its slopes were limited, 5 in 2000 such tables did), and the arc
    /// length at `U(s)`, integrated independently, is within 1e-3 of `s`.
    #[test]
    fn table_lookup_is_monotone_on_random_cubics() {
        for (i, (p, c)) in random_cubics().take(2000).enumerate() {
            let table = ArcLengthTable::<f64, 64>::new(&c, Method::default()).unwrap();
            let mut prev = 0.0;
            for k in 0..=4000 {
                let s = f64::from(k) / 4000.0;
                let u = table.u_at(s);
                assert!(u >= prev, "{p:?}: U({s}) = {u} < {prev}");
                prev = u;
                if i < 50 && k % 100 == 0 {
                    let at = adaptive_gauss(&c, 0.0, u, 1e-12).unwrap().length;
                    assert!((at / table.total() - s).abs() < 1e-3, "{p:?} at s = {s}");
                }
            }
        }
    }

    /// Reference length: adaptive Gauss at 1e-13, cross-checked.
    fn reference<C: Curve<f64, 2>>(c: &C) -> f64 {
        let g = adaptive_gauss(c, 0.0, 1.0, 1e-13).unwrap().length;
        let g24 = by_piece(c, 0.0, 1.0, |a, b| {
            // 24-point Gauss on 64 sub-intervals per piece: an independent
            // rule and partition.
            let mut s = 0.0;
            for k in 0..64 {
                let (x, y) = (
                    a + (b - a) * k as f64 / 64.0,
                    a + (b - a) * (k + 1) as f64 / 64.0,
                );
                s += gauss_rule(GaussOrder::G24, x, y, |u| norm(c.deriv(u)));
            }
            Estimate {
                length: s,
                evaluations: 0,
            }
        })
        .length;
        assert!((g - g24).abs() < 1e-12, "references disagree: {g} {g24}");
        g
    }

    #[test]
    fn gauss_tables_integrate_polynomials_exactly() {
        for order in [
            GaussOrder::G5,
            GaussOrder::G8,
            GaussOrder::G16,
            GaussOrder::G24,
        ] {
            let n = order.nodes() as i32;
            let wsum: f64 = order
                .table()
                .iter()
                .map(|&[x, w]| if x == 0.0 { w } else { 2.0 * w })
                .sum();
            assert!((wsum - 2.0).abs() < 1e-14, "{order:?} weights");
            for k in 0..(2 * n) {
                let got = gauss_rule(order, -1.0, 1.0, |x: f64| x.powi(k));
                let want = if k % 2 == 0 {
                    2.0 / (k + 1) as f64
                } else {
                    0.0
                };
                assert!(
                    (got - want).abs() < 1e-13,
                    "{order:?} x^{k}: {got} vs {want}"
                );
            }
            // Degree 2n is no longer exact: the rule really has n nodes
            // (measurable in f64 for the lower orders).
            if n <= 8 {
                let k = 2 * n;
                let got = gauss_rule(order, -1.0, 1.0, |x: f64| x.powi(k));
                assert!((got - 2.0 / (k + 1) as f64).abs() > 1e-10);
            }
        }
    }

    #[test]
    fn every_method_gets_straight_lines_right() {
        // A straight line traversed non-uniformly: length 5 exactly.
        let seg = CubicSegment::bezier([[0.0, 0.0], [0.3, 0.4], [2.7, 3.6], [3.0, 4.0]]).unwrap();
        assert!((analytic(&seg, 0.0, 1.0).unwrap().length - 5.0).abs() < 1e-14);
        assert!((gauss(&seg, 0.0, 1.0, GaussOrder::G5).unwrap().length - 5.0).abs() < 1e-6);
        assert!((adaptive_gauss(&seg, 0.0, 1.0, 1e-12).unwrap().length - 5.0).abs() < 1e-12);
        assert!((adaptive_subdivision(&seg, 0.0, 1.0, 1e-9).unwrap().length - 5.0).abs() < 1e-9);
        assert!((supersample(&seg, 0.0, 1.0, 1e-9).unwrap().length - 5.0).abs() < 1e-9);
        assert!((forward_difference(&seg, 0.0, 1.0, 1e-9).unwrap().length - 5.0).abs() < 1e-9);
        // Part of it: from u = 0.5 the line is at (1.5, 2) by symmetry.
        assert!((analytic(&seg, 0.5, 1.0).unwrap().length - 2.5).abs() < 1e-14);
        // A line that backs up: 0 → 2 → 1 (Hermite with reversing tangent): 2 + 1 = 3.
        let back = CubicSegment::hermite([0.0, 0.0], [1.0, 0.0], [6.0, 0.0], [-3.0, 0.0]).unwrap();
        let want = adaptive_gauss(&back, 0.0, 1.0, 1e-12).unwrap().length;
        let got = analytic(&back, 0.0, 1.0).unwrap().length;
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        // A curved segment has no closed form here.
        assert!(analytic(&curvy(), 0.0, 1.0).is_none());
        // A polyline: sum of the sides.
        let poly = Spline::<f64, 2, 4>::polyline(&[[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]]).unwrap();
        assert!((gauss(&poly, 0.0, 1.0, GaussOrder::G5).unwrap().length - 11.0).abs() < 1e-12);
    }

    #[test]
    fn methods_converge_to_the_reference() {
        let c = curvy();
        let want = reference(&c);
        let mut prev = [f64::INFINITY; 4];
        for acc in [1e-3, 1e-5, 1e-7, 1e-9] {
            let errs = [
                (supersample(&c, 0.0, 1.0, acc).unwrap().length - want).abs(),
                (forward_difference(&c, 0.0, 1.0, acc).unwrap().length - want).abs(),
                (adaptive_subdivision(&c, 0.0, 1.0, acc).unwrap().length - want).abs(),
                (adaptive_gauss(&c, 0.0, 1.0, acc).unwrap().length - want).abs(),
            ];
            for (k, e) in errs.iter().enumerate() {
                assert!(*e <= acc * 10.0, "method {k} at {acc}: error {e}");
                // Improves until it reaches the rounding floor.
                assert!(*e <= prev[k].max(1e-11), "method {k} did not improve: {e}");
            }
            prev = errs;
        }
        // Fixed rules converge with order.
        let e5 = (gauss(&c, 0.0, 1.0, GaussOrder::G5).unwrap().length - want).abs();
        let e16 = (gauss(&c, 0.0, 1.0, GaussOrder::G16).unwrap().length - want).abs();
        assert!(e16 < e5 && e16 < 1e-6, "{e5} {e16}");
        // Chord sums converge as 1/n².
        let e1 = (chords(&c, 0.0, 1.0, 100).length - want).abs();
        let e2 = (chords(&c, 0.0, 1.0, 200).length - want).abs();
        assert!((e1 / e2 - 4.0).abs() < 0.2, "{}", e1 / e2);
    }

    #[test]
    fn bad_ranges_and_accuracies_are_rejected() {
        let c = curvy();
        assert_eq!(
            adaptive_gauss(&c, 0.0, 1.0, 0.0),
            Err(Error::NonPositiveLimit)
        );
        assert_eq!(supersample(&c, 0.5, 0.2, 1e-6), Err(Error::OutOfRange));
        assert_eq!(gauss(&c, 0.0, 1.5, GaussOrder::G8), Err(Error::OutOfRange));
        assert_eq!(
            adaptive_subdivision(&c, f64::NAN, 1.0, 1e-6),
            Err(Error::NotFinite)
        );
        let point =
            Spline::<f64, 2, 4>::bezier(&[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]).unwrap();
        assert!(ArcLengthTable::<f64, 8>::new(&point, Method::default()).is_ok());
    }

    /// Max relative deviation of speed from constant when moving at constant
    /// normalized s through `lookup`: the instantaneous speed
    /// `|dP(U(s))/ds| / L`, by central differences, at 4000 points.
    fn speed_variation(c: &Spline<f64, 2, 8>, total: f64, lookup: impl Fn(f64) -> f64) -> f64 {
        let (m, h) = (4000, 1e-5);
        (1..m)
            .map(|k| {
                let s = k as f64 / m as f64;
                let speed =
                    dist(c.point(lookup(s + h)), c.point(lookup(s - h))) / (2.0 * h * total);
                (speed - 1.0).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn table_gives_constant_speed_on_four_segment_catmull_rom() {
        let c = four_segment_cr();
        let table = ArcLengthTable::<f64, 64>::new(&c, Method::AdaptiveGauss(1e-10)).unwrap();
        let total = reference(&c);
        assert!((table.total() - total).abs() < 1e-6);
        let plain = speed_variation(&c, total, |s| s);
        let linear = speed_variation(&c, total, |s| table.u_at_linear(s));
        let hermite = speed_variation(&c, total, |s| table.u_at(s));

        let refined = speed_variation(&c, total, |s| table.u_at_refined(&c, s, 3));
        assert!(plain > 0.2, "without reparameterization: {plain}");
        assert!(hermite <= 0.005, "64-entry table: {hermite}");
        assert!(linear > hermite);
        assert!(refined <= 0.0001, "refined: {refined}");
        // U(S(u)) round trip and monotone s.
        for i in 0..=100 {
            let u = i as f64 / 100.0;
            assert!((table.u_at_linear(table.s_at(u)) - u).abs() < 1e-12);
        }
        // The harsh curve: the same table still holds speed within 1.5 %, and
        // refinement brings it to the goal.
        let c = uneven_cr();
        let table = ArcLengthTable::<f64, 64>::new(&c, Method::AdaptiveGauss(1e-10)).unwrap();
        let total = table.total();
        let hermite = speed_variation(&c, total, |s| table.u_at(s));
        let refined = speed_variation(&c, total, |s| table.u_at_refined(&c, s, 3));

        assert!(hermite < 0.015 && refined < 0.0001, "{hermite} {refined}");
        assert!(
            table
                .entries()
                .map(|(_, s)| s)
                .collect::<std::vec::Vec<_>>()
                .windows(2)
                .all(|w| w[1] >= w[0])
        );
    }
}
