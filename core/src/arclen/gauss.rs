//! Arc length by Gauss–Legendre quadrature (fixed orders, and adaptive
//! with splits at speed dips).

use super::*;

/// Tabulated Gauss–Legendre rules on `[-1, 1]`: nonnegative abscissae with
/// their weights (the rule is symmetric). Computed for this crate by Newton
/// iteration on the Legendre polynomials in 50-digit arithmetic; the tests
/// check each rule integrates polynomials of degree `2n − 1` exactly.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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

pub(crate) const GAUSS5: &[[f64; 2]] = &[
    [0.0, 0.5688888888888889],
    [0.5384693101056831, 0.47862867049936647],
    [0.906179845938664, 0.23692688505618908],
];
pub(crate) const GAUSS8: &[[f64; 2]] = &[
    [0.1834346424956498, 0.362683783378362],
    [0.525532409916329, 0.31370664587788727],
    [0.7966664774136267, 0.22238103445337448],
    [0.9602898564975363, 0.10122853629037626],
];
pub(crate) const GAUSS16: &[[f64; 2]] = &[
    [0.09501250983763744, 0.1894506104550685],
    [0.2816035507792589, 0.18260341504492358],
    [0.45801677765722737, 0.16915651939500254],
    [0.6178762444026438, 0.14959598881657674],
    [0.755404408355003, 0.12462897125553388],
    [0.8656312023878318, 0.09515851168249279],
    [0.9445750230732326, 0.062253523938647894],
    [0.9894009349916499, 0.027152459411754096],
];
pub(crate) const GAUSS24: &[[f64; 2]] = &[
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
pub(crate) fn by_piece<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    mut f: impl FnMut(F, F) -> Estimate<F>,
) -> Estimate<F> {
    each_piece(curve, u0, u1, |_, a, b| f(a, b))
}

/// As [`by_piece`], with the index of the piece each part lies in.
pub(crate) fn each_piece<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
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

/// Adaptive Gaussian quadrature of `|P'(u)|` to an absolute `accuracy`,
/// on each smooth piece, each interval getting its width's share.
///
/// - **Cubic pieces** ([`Curve::cubic_piece`]) are integrated on the
///   polynomial itself with an a-priori error model in kurbo's form
///   (`CubicBez::arclen`): the first of the 8-, 16- and 24-point rules
///   predicted good enough, else the interval is halved.
/// - **Other curves**: the 16-point result is taken where `|G16 − G8|` is
///   within a quarter of the interval's share and the speed has no dip
///   inside (found from the sign of `P'·P''`); otherwise the interval is
///   split at the dip or in halves, at most [`MAX_DEPTH`] deep.
///
/// Accuracy below `64·ε` of the length is not pursued, so `f32` meets a
/// tiny `accuracy` to its own precision. How reliable this is, over random
/// cubics with near-cusps, and how it compares with kurbo: BENCHMARKS.md.
///
/// # Errors
/// As [`supersample`].
#[inline]
pub fn adaptive_gauss<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
    curve: &C,
    u0: F,
    u1: F,
    accuracy: F,
) -> Result<Estimate<F>, Error> {
    check_range(u0, u1)?;
    let accuracy = positive_limit(accuracy)?;
    let pieces = F::from_usize(curve.pieces().max(1));
    Ok(each_piece(curve, u0, u1, |i, a, b| {
        // Each piece gets the share of the accuracy its width is of one piece.
        let tol = accuracy * (b - a) * pieces.max(F::ONE);
        // Where in the piece's own parameter.
        let start = F::from_usize(i);
        match curve.cubic_piece(i) {
            Some(seg) => cubic_rec(&seg, a * pieces - start, b * pieces - start, tol, 0),
            None => adaptive_gauss_rec(curve, a, b, tol, 0),
        }
    }))
}

pub(crate) fn adaptive_gauss_rec<F: Float, const D: usize, C: Curve<F, D> + ?Sized>(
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
pub(crate) struct Dips<F> {
    pub(crate) a: F,
    pub(crate) b: F,
    pub(crate) prev: Option<(F, F, F)>,
    /// Where, and how far its complex singularities are in half-widths.
    pub(crate) sharpest: Option<(F, F)>,
}

impl<F: Float> Dips<F> {
    pub(crate) fn new(a: F, b: F) -> Self {
        Dips {
            a,
            b,
            prev: None,
            sharpest: None,
        }
    }

    pub(crate) fn probe<const D: usize>(&mut self, u: F, p: CurvePoint<F, D>) {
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
