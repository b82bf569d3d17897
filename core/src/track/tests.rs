//! The leg's roots in closed form against the grid on the leg itself that
//! found them before ([`Leg::sampled_roots`]): over random legs, in f64 and
//! f32, with and without a jerk limit, every root the grid finds is found,
//! and every root found is one (the leg's own distance there is the
//! distance to go). Measured once on 400 000 legs with a jerk limit (a
//! count beside these assertions, BENCHMARKS.md), in f64 and in f32: the
//! closed form found 82 roots the grid missed (two close together between
//! its samples), and missed none. And the polynomials'
//! own roots against the roots they were multiplied out of.
#![allow(clippy::unwrap_used, clippy::indexing_slicing)]

use super::leg::{Bounds, Leg};
use super::poly::Poly;
use crate::Float;
use crate::testing::Rng;
use heapless::Vec;

fn legs<F: Float>(n: usize, jerk: bool) -> impl Iterator<Item = Leg<F>> {
    let mut r = Rng(0x9E37_79B9_7F4A_7C15 ^ n as u64 ^ u64::from(jerk));
    (0..n).map(move |_| {
        let (vel, acc) = (r.within(0.5, 5.0), r.within(0.5, 20.0));
        let jerk = jerk.then(|| r.within(1.0, 200.0));
        let f = F::from_f64;
        Leg {
            p0: f(r.within(-5.0, 5.0)),
            v0: f(r.within(-vel, vel)),
            a0: f(if jerk.is_some() {
                r.within(-acc, acc)
            } else {
                0.0
            }),
            pf: f(r.within(-5.0, 5.0)),
            vf: f(r.within(-vel, vel) * (r.next() < 0.7) as u8 as f64),
            b: Bounds {
                vel: f(vel),
                acc: f(acc),
                jerk: jerk.map(f),
            },
        }
    })
}

/// [`Leg::roots`] against [`Leg::sampled_roots`] on 30 000 legs with a
/// jerk limit and 30 000 without; `tol` the float's, relative.
fn roots_agree<F: Float>(tol: f64) {
    for jerk in [true, false] {
        let found = roots_agree_on::<F>(jerk, tol);
        assert!(found > 3_000, "jerk {jerk}: {found} roots");
    }
}

/// How many of the grid's roots it checked.
fn roots_agree_on<F: Float>(jerk: bool, tol: f64) -> usize {
    let mut found = 0;
    for leg in legs::<F>(30_000, jerk) {
        let new = leg.roots();
        let old = leg.sampled_roots();
        // Roots closer than √ε·scale are one (a double root, split by
        // rounding): the closed form keeps one of them.
        let scale = (leg.b.vel + leg.v0.abs() + leg.vf.abs()).to_f64();
        let same = tol.max(2.0 * F::EPSILON.sqrt().to_f64()) * scale;
        for &o in &old {
            assert!(
                new.iter().any(|&n| (n.to_f64() - o.to_f64()).abs() <= same),
                "{leg:?}: the grid's root {o:?} not among {new:?}"
            );
            found += 1;
        }
        let dist = (leg.pf - leg.p0).to_f64().abs() + 1.0;
        for &n in &new {
            let (d, _) = leg.shape(n);
            let miss = (d - (leg.pf - leg.p0)).to_f64().abs();
            assert!(miss <= tol * dist * 10.0, "{leg:?}: {n:?} misses by {miss}");
        }
    }
    found
}

#[test]
fn closed_form_roots_are_the_grids_and_roots_f64() {
    roots_agree::<f64>(1e-9);
}

#[test]
fn closed_form_roots_are_the_grids_and_roots_f32() {
    roots_agree::<f32>(2e-3);
}

/// [`Leg::dips`] in closed form against [`Leg::sampled_dips`] (eight ramp
/// times on the leg itself, Brent's method between): every dip the grid
/// finds is found, with its duration, and every dip found leaves no
/// distance to go.
fn dips_agree<F: Float>(tol: f64) {
    let (mut found, mut new_found, mut legs_seen) = (0, 0, 0);
    for leg in legs::<F>(200_000, true) {
        // Every leg here has a jerk limit (counted below).
        let Some(j) = leg.b.jerk else { continue };
        legs_seen += 1;
        let new = leg.dips();
        let old = leg.sampled_dips();
        let t_max = (leg.a0.abs() / j).to_f64();
        for o in &old {
            assert!(
                new.iter()
                    .any(|n| (n.dip - o.dip).to_f64().abs() <= tol * t_max
                        && (n.duration - o.duration).to_f64().abs() <= tol * o.duration.to_f64()),
                "{leg:?}: the grid's dip {o:?} not among {new:?}"
            );
            found += 1;
        }
        let dist = (leg.pf - leg.p0).to_f64().abs() + 1.0;
        for n in &new {
            let miss = leg.after_dip(n.dip).to_f64().abs();
            assert!(miss <= tol * dist * 10.0, "{leg:?}: {n:?} misses by {miss}");
            let l = leg.dipped(n.dip);
            let t = n.dip + l.shape(l.vf).1;
            assert!(
                (t - n.duration).to_f64().abs() <= tol * t.to_f64(),
                "{leg:?}: {n:?}, {t:?}"
            );
            new_found += 1;
        }
    }
    assert_eq!(legs_seen, 200_000, "legs with a jerk limit");
    assert!(found > 500, "{found} dips");
    assert!(new_found >= found, "{new_found} of {found}");
}

#[test]
fn closed_form_dips_are_the_grids_f64() {
    dips_agree::<f64>(1e-9);
}

#[test]
fn closed_form_dips_are_the_grids_f32() {
    dips_agree::<f32>(2e-3);
}

/// The coefficients of `Π (z − r)` over `roots`, lowest first.
fn from_roots(roots: &[f64]) -> [f64; 7] {
    let mut c = [0.0; 7];
    c[0] = 1.0;
    for &r in roots {
        for k in (0..7).rev() {
            c[k] = if k > 0 { c[k - 1] } else { 0.0 } - r * c[k];
        }
    }
    c
}

#[test]
fn polynomial_roots_are_the_roots_it_was_made_of() {
    // Degrees 1 to 6 from random simple roots, some close together, the
    // interval cutting some off: exactly the roots inside.
    let mut r = Rng(0x5EED);
    for case in 0..20_000 {
        let n = 1 + case % 6;
        let mut roots: Vec<f64, 6> = (0..n).map(|_| r.within(-3.0, 3.0)).collect();
        if n > 1 && case % 3 == 0 {
            roots[1] = roots[0] + r.within(1e-4, 1e-2);
        }
        roots.sort_unstable_by(f64::total_cmp);
        if roots.windows(2).any(|w| w[1] - w[0] < 1e-4) {
            continue;
        }
        let (lo, hi) = (r.within(-4.0, 0.0), r.within(0.0, 4.0));
        let inside: Vec<f64, 6> = roots
            .iter()
            .copied()
            .filter(|&x| x > lo + 1e-6 && x < hi - 1e-6)
            .collect();
        let scale = r.within(0.1, 10.0);
        let c = from_roots(&roots).map(|c| c * scale);
        let p = Poly::from(c);
        let got = p.roots_in(lo, hi);
        assert_eq!(
            got.len(),
            inside.len(),
            "{roots:?} in [{lo}, {hi}]: {got:?}"
        );
        // Each the one it was made of (a root of a clustered sixth degree
        // is ill-conditioned in the coefficients themselves, so to 1e-6),
        // and a root to rounding: its value within what rounding the
        // terms at it makes.
        for (&g, w) in got.iter().zip(&inside) {
            assert!((g - w).abs() <= 1e-6, "{roots:?}: {got:?}");
            // Σ |c_k|·|g|^k.
            let terms = c.iter().rev().fold(0.0, |acc, x| acc * g.abs() + x.abs());
            assert!(
                p.eval(g).abs() <= 64.0 * f64::EPSILON * terms,
                "{roots:?}: {g}"
            );
        }
    }
}

/// [`super::surely_inside`] (a bound from the fastest speed and the
/// duration) never passes a motion whose extent leaves the bounds: over
/// random legs, every motion of the family they list, with bounds drawn
/// around the start, some tight.
#[test]
fn surely_inside_is_sure() {
    let mut r = Rng(0x1A2B);
    let (mut sure, mut checked, mut bounded) = (0, 0, 0);
    for (n, leg) in legs::<f64>(20_000, true)
        .chain(legs::<f64>(20_000, false))
        .enumerate()
    {
        let reach = r.within(0.0, 20.0);
        let lo = leg.p0.min(leg.pf) - reach * r.next();
        let hi = leg.p0.max(leg.pf) + reach * r.next();
        let b = &leg.b;
        // Valid limits, every one (counted below).
        let Ok(l) = super::AxisLimits::new(lo, hi, b.vel, b.acc, b.jerk) else {
            continue;
        };
        bounded += 1;
        for c in leg.fastest() {
            let (min, max) = super::Motion::of(&leg, &c).extent();
            if super::surely_inside(&leg, &c, &l) {
                assert!(
                    min >= lo && max <= hi,
                    "{n}: {leg:?} {c:?}: [{min}, {max}] in [{lo}, {hi}]"
                );
                sure += 1;
            }
            checked += 1;
        }
    }
    assert_eq!(bounded, 40_000, "legs whose limits were accepted");
    assert!(sure > checked / 10 && sure < checked, "{sure} of {checked}");
}

/// [`Leg::timed`] (in closed form) against [`Leg::bracketed`] (Brent's
/// method on each span of durations): over random legs and durations
/// (inside the spans, at their ends, and past the fastest), in f64 it
/// finds a motion wherever the bracket does, of the duration asked for,
/// and the same one; in f32 it misses one in `misses` at most (and
/// [`Leg::with_duration`], falling back on the bracket, none). It finds
/// one where the bracket does not once in `more_than` at most: at a
/// span's end, whose duration the cuts take from the pieces' closed
/// forms, the bracket evaluates the leg, which in f32 rounds to another
/// duration.
fn durations_agree<F: Float>(tol: f64, misses: usize, more_than: usize) {
    let mut r = Rng(0xD0_0D);
    let (mut both, mut more, mut missed) = (0, 0, 0);
    for jerk in [true, false] {
        for leg in legs::<F>(20_000, jerk) {
            let found = leg.found();
            let (mut fastest, mut cuts, mut spans) = (Vec::new(), Vec::new(), Vec::new());
            leg.fastest_of(&found, &mut fastest);
            leg.cuts(&found.roots, &fastest, &mut cuts);
            leg.spans_of(&cuts, found.g_ends, &mut spans);
            let mut ts: Vec<F, 40> = Vec::new();
            for s in &spans {
                let hi = s.hi.unwrap_or(s.lo + F::from_f64(5.0));
                let _ =
                    ts.extend_from_slice(&[s.lo, hi, s.lo + (hi - s.lo) * F::from_f64(r.next())]);
            }
            for &t in &ts {
                let old = leg.bracketed(t, &spans);
                let new = leg.timed(t, &found.points, &cuts, &spans);
                if let Some(n) = new {
                    let e = (n.duration - t).to_f64().abs() / t.to_f64().max(1.0);
                    assert!(e <= tol, "{leg:?} at {t:?}: {n:?}");
                }
                match (old, new) {
                    (Some(o), Some(n)) => {
                        both += 1;
                        let scale = (leg.b.vel + leg.v0.abs()).to_f64();
                        assert!(
                            (o.vp - n.vp).to_f64().abs() <= 1e-6f64.max(tol.sqrt()) * scale,
                            "{leg:?} at {t:?}: {o:?} but {n:?}"
                        );
                    }
                    (Some(o), None) => {
                        assert!(misses > 0, "{leg:?} at {t:?}: {o:?} not found");
                        assert!(leg.with_duration(t, &found.points, &cuts, &spans).is_some());
                        missed += 1;
                    }
                    (None, Some(_)) => more += 1,
                    (None, None) => {}
                }
            }
        }
    }
    assert!(both > 50_000, "{both} found by both");
    assert!(more * more_than <= both, "{more} more than the bracket's");
    assert!(missed * misses.max(1) <= both, "{missed} missed of {both}");
}

#[test]
fn closed_form_durations_are_the_brackets_f64() {
    durations_agree::<f64>(1e-9, 0, 100);
}

#[test]
fn closed_form_durations_are_the_brackets_f32() {
    durations_agree::<f32>(2e-3, 10_000, 10);
}

/// [`Leg::spans_of`] with the sign of `D − d` at the velocity limits
/// (from the pieces) gives the spans that evaluating the leg between
/// every two cuts gives (`g_ends` of zero: no sign known), over random
/// legs in f64 and f32, with and without a jerk limit.
fn spans_agree<F: Float>() {
    let mut told = 0;
    for jerk in [true, false] {
        for leg in legs::<F>(20_000, jerk) {
            let found = leg.found();
            let (mut fastest, mut cuts) = (Vec::new(), Vec::new());
            leg.fastest_of(&found, &mut fastest);
            leg.cuts(&found.roots, &fastest, &mut cuts);
            let (mut told_spans, mut evaluated) = (Vec::new(), Vec::new());
            leg.spans_of(&cuts, found.g_ends, &mut told_spans);
            leg.spans_of(&cuts, [F::ZERO; 2], &mut evaluated);
            assert_eq!(told_spans, evaluated, "{leg:?}");
            told += told_spans.len();
        }
    }
    assert!(told > 40_000, "{told} spans");
}

#[test]
fn spans_from_the_limits_signs_are_the_evaluated_ones() {
    spans_agree::<f64>();
    spans_agree::<f32>();
}
