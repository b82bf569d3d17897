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

mod chord;
mod cubic;
mod gauss;
mod table;
pub use chord::*;
use cubic::*;
pub use gauss::*;
pub use table::*;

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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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

/// How an [`ArcLengthTable`] measures the length between its entries.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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
    /// backwards, even next to a near-cusp where `du/ds` is huge, and the arc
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
