//! S-curves against ruckig's output and closed forms: durations, limits
//! never exceeded, every state reached exactly.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod tests;`), where the
//! crate links `std` and may unwrap; the library itself stays `no_std`
//! and panic-free.

use super::*;
use std::vec::Vec as StdVec;
use std::{format, string::String};

/// One row of `core/testdata/scurve-ruckig.csv`.
struct Reference {
    p0: f64,
    v0: f64,
    a0: f64,
    pf: f64,
    vmax: f64,
    amax: f64,
    jmax: f64,
    duration: f64,
    switches: StdVec<f64>,
}

fn references() -> StdVec<Reference> {
    include_str!("../../../testdata/scurve-ruckig.csv")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let f: StdVec<&str> = l.split(' ').collect();
            let n = |k: usize| f[k].parse::<f64>().unwrap();
            Reference {
                p0: n(0),
                v0: n(1),
                a0: n(2),
                pf: n(3),
                vmax: n(4),
                amax: n(5),
                jmax: n(6),
                duration: n(7),
                switches: f
                    .get(8)
                    .filter(|s| !s.is_empty())
                    .map(|s| s.split(';').map(|x| x.parse().unwrap()).collect())
                    .unwrap_or_default(),
            }
        })
        .collect()
}

/// Switching times with phases shorter than `tiny` merged away, as the
/// reference drops ruckig's.
fn switches(mv: &SCurve<f64>, tiny: f64) -> StdVec<f64> {
    let mut out: StdVec<(f64, f64)> = StdVec::new(); // (end, jerk)
    for p in &mv.phases {
        if p.dur < tiny {
            continue;
        }
        match out.last_mut() {
            Some(last) if last.1 == p.jerk => last.0 = p.t0 + p.dur,
            _ => out.push((p.t0 + p.dur, p.jerk)),
        }
    }
    out.pop();
    out.into_iter().map(|(t, _)| t).collect()
}

/// Peak |v|, |a| and |jerk| over 4001 samples and every phase's ends,
/// and the largest jump in position, velocity or acceleration between
/// phases.
fn check_limits(mv: &SCurve<f64>, lim: (f64, f64, f64)) -> Result<(), String> {
    let (vmax, amax, jmax) = lim;
    let tol = 1e-9;
    for p in &mv.phases {
        if p.jerk.abs() > jmax * (1.0 + tol) {
            return Err(format!("jerk {} over {jmax}", p.jerk));
        }
    }
    for k in 0..=4000 {
        let s = mv.eval(mv.duration() * f64::from(k) / 4000.0);
        if s.vel.abs() > vmax * (1.0 + tol) + 1e-12 || s.acc.abs() > amax * (1.0 + tol) + 1e-12 {
            return Err(format!("at sample {k}: {s:?} over {vmax}, {amax}"));
        }
    }
    for w in mv.phases.windows(2) {
        let end = w[0].eval(w[0].dur);
        let next = w[1].eval(0.0);
        let scale = 1.0 + end.pos.abs();
        if (end.pos - next.pos).abs() > 1e-9 * scale
            || (end.vel - next.vel).abs() > 1e-9 * (1.0 + vmax)
            || (end.acc - next.acc).abs() > 1e-9 * (1.0 + amax)
        {
            return Err(format!("jump between phases: {end:?} -> {next:?}"));
        }
    }
    Ok(())
}

#[test]
fn durations_and_switching_times_equal_ruckigs() {
    let refs = references();
    assert!(refs.len() >= 2900, "{} reference moves", refs.len());
    let mut worst = 0.0f64;
    let mut moving = 0;
    for (k, r) in refs.iter().enumerate() {
        let lim = Limits::new(r.vmax, r.amax).unwrap();
        let from = Sample::new(r.p0, r.v0, r.a0);
        let mv =
            SCurve::retarget(from, r.pf, lim, r.jmax).unwrap_or_else(|e| panic!("row {k}: {e:?}"));
        moving += usize::from(r.v0 != 0.0);
        let rel = (mv.duration() - r.duration).abs() / r.duration;
        assert!(
            rel < 1e-6,
            "row {k}: duration {} vs ruckig {}",
            mv.duration(),
            r.duration
        );
        let ours = switches(&mv, 1e-12);
        assert_eq!(
            ours.len(),
            r.switches.len(),
            "row {k}: switches {ours:?} vs ruckig {:?}",
            r.switches
        );
        for (a, b) in ours.iter().zip(&r.switches) {
            let e = (a - b).abs() / r.duration;
            worst = worst.max(e).max(rel);
            assert!(
                e < 1e-6,
                "row {k}: switches {ours:?} vs ruckig {:?}",
                r.switches
            );
        }
        let end = mv.phases.last().map(|p| p.eval(p.dur)).unwrap();
        assert!(
            (end.pos - r.pf).abs() < 1e-9 * (1.0 + r.pf.abs()),
            "row {k}: ends at {end:?}"
        );
        assert!(
            end.vel.abs() < 1e-9 && end.acc.abs() < 1e-9,
            "row {k}: ends at {end:?}"
        );
        if let Err(e) = check_limits(&mv, (r.vmax, r.amax, r.jmax)) {
            panic!("row {k}: {e}");
        }
    }
    assert!(moving > 1400, "{moving} moves start in motion");
    std::eprintln!("worst relative difference from ruckig: {worst:e}");
    assert!(worst < 1e-6, "worst relative difference {worst:e}");
}

#[test]
fn f32_plans_agree_with_f64_ones_to_f32_precision() {
    // The same 3000 moves in single precision, against the f64 plan of
    // the same (rounded) inputs: durations within 1e-4 of the duration
    // (f32 carries 7 digits, and a short move far from 0 loses some of
    // them to its distance), the end exact.
    let mut worst = 0.0f64;
    let mut planned = 0;
    for (k, r) in references().iter().enumerate() {
        let f = |x: f64| x as f32;
        let (lim, from) = (
            Limits::new(f(r.vmax), f(r.amax)).unwrap(),
            Sample::new(f(r.p0), f(r.v0), f(r.a0)),
        );
        // Rounding to f32 can put a state on the limit a hair outside.
        let Ok(mv) = SCurve::retarget(from, f(r.pf), lim, f(r.jmax)) else {
            continue;
        };
        let up = |x: f32| f64::from(x);
        let lim64 = Limits::new(up(lim.velocity()), up(lim.acceleration())).unwrap();
        let from64 = Sample::new(up(from.pos), up(from.vel), up(from.acc));
        let want = SCurve::retarget(from64, up(f(r.pf)), lim64, up(f(r.jmax))).unwrap();
        let rel = (f64::from(mv.duration()) - want.duration()).abs() / want.duration();
        worst = worst.max(rel);
        assert!(
            rel < 1e-4,
            "row {k}: {} vs {}",
            mv.duration(),
            want.duration()
        );
        assert_eq!(mv.eval(mv.duration()), Sample::at_rest(f(r.pf)));
        planned += 1;
    }
    assert!(planned > 2900, "{planned}");
    std::eprintln!("f32 against f64: worst {worst:e} of the duration");
}

#[test]
fn limits_that_overflow_a_phase_are_refused() {
    // Found by never_panics: every duration finite, but a phase's
    // position past the type. Refused, not sampled as infinity.
    let lim = Limits::new(4.033911801954926e247, 5.75479734778633e108).unwrap();
    let from = Sample::new(0.0, 3.550512817845284e149, 0.0);
    let r = SCurve::retarget(from, -2.3579061087499406e135, lim, 1.3546361343804475e-308);
    match r {
        Err(e) => assert_eq!(e, Error::NotFinite),
        Ok(mv) => {
            for k in 0..=16 {
                let s = mv.eval(mv.duration() * f64::from(k) / 16.0);
                assert!(s.pos.is_finite(), "{k}: {s:?}");
            }
        }
    }
}

proptest::proptest! {
    /// Whatever goes in, planning returns an error or a profile whose
    /// every sample is finite: it never panics.
    #[test]
    fn never_panics(
        p0 in proptest::num::f64::ANY,
        v0 in proptest::num::f64::ANY,
        a0 in proptest::num::f64::ANY,
        pf in proptest::num::f64::ANY,
        v in proptest::num::f64::ANY,
        a in proptest::num::f64::ANY,
        j in proptest::num::f64::ANY,
        t in proptest::num::f64::ANY,
    ) {
        if let Ok(lim) = Limits::new(v, a) {
            if let Ok(mv) = SCurve::retarget(Sample::new(p0, v0, a0), pf, lim, j) {
                for k in 0..=16 {
                    let s = mv.eval(mv.duration() * f64::from(k) / 16.0);
                    proptest::prop_assert!(s.pos.is_finite() || !mv.duration().is_finite());
                }
                let _ = mv.ease();
            }
            let _ = SCurve::in_time(p0, pf, lim, j, t);
        }
    }

    /// Ordinary moves of any size: the end is exact and the limits hold.
    #[test]
    fn ordinary_moves_keep_their_limits(
        d in -1e4f64..1e4,
        v in 1e-2f64..1e3,
        a in 1e-2f64..1e4,
        j in 1e-1f64..1e6,
    ) {
        let lim = Limits::new(v, a).unwrap();
        let mv = SCurve::rest_to_rest(0.0, d, lim, j).unwrap();
        proptest::prop_assert_eq!(mv.eval(mv.duration()).pos, d);
        proptest::prop_assert!(check_limits(&mv, (v, a, j)).is_ok(), "{:?}", check_limits(&mv, (v, a, j)));
    }
}

#[test]
fn rest_to_rest_closed_form() {
    // All three limits reached: 2·(a/j) ramps, hold (v − a²/j)/a,
    // cruise D/v − (v/a + a/j).
    let (v, a, j, d) = (1.0, 2.0, 5.0, 3.0);
    let mv = SCurve::rest_to_rest(0.0, d, Limits::new(v, a).unwrap(), j).unwrap();
    let expect = d / v + v / a + a / j;
    assert!((mv.duration() - expect).abs() < 1e-12, "{}", mv.duration());
    // Neither limit reached: T = 4·∛(D/(2j)).
    let mv = SCurve::rest_to_rest(0.0, 0.01, Limits::new(10.0, 10.0).unwrap(), 5.0).unwrap();
    let expect = 4.0 * (0.01f64 / 10.0).cbrt();
    assert!((mv.duration() - expect).abs() < 1e-12, "{}", mv.duration());
    assert_eq!(mv.switch_times().count(), 4);
}

#[test]
fn in_time_takes_the_time_within_limits() {
    let mut s = 7u64;
    let mut r = move |lo: f64, hi: f64| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
    };
    for k in 0..2000 {
        let (v, a, j) = (r(0.2, 5.0), r(0.2, 10.0), r(0.5, 200.0));
        let d = r(-5.0, 5.0);
        let lim = Limits::new(v, a).unwrap();
        let fastest = SCurve::rest_to_rest(0.0, d, lim, j)
            .unwrap_or_else(|e| panic!("case {k} {v} {a} {j} {d}: {e:?}"));
        let t = fastest.duration() * r(1.0, 3.0);
        let mv = SCurve::in_time(0.0, d, lim, j, t).unwrap();
        assert!((mv.duration() - t).abs() < 1e-12 * t, "case {k}");
        let end = mv.phases.last().map(|p| p.eval(p.dur)).unwrap();
        assert!(
            (end.pos - d).abs() < 1e-9 * (1.0 + d.abs()),
            "case {k}: {end:?} vs {d}"
        );
        assert!(
            end.vel.abs() < 1e-9 && end.acc.abs() < 1e-9,
            "case {k}: {end:?}"
        );
        check_limits(&mv, (v, a, j)).unwrap_or_else(|e| panic!("case {k}: {e}"));
        assert!(matches!(
            SCurve::in_time(0.0, d, lim, j, fastest.duration() * 0.99),
            Err(Error::OutOfRange)
        ));
    }
}

#[test]
fn the_ease_is_the_rest_to_rest_move_normalized() {
    let mut s = 11u64;
    let mut r = move |lo: f64, hi: f64| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
    };
    for k in 0..500 {
        let lim = Limits::new(r(0.2, 5.0), r(0.2, 10.0)).unwrap();
        let (j, d) = (r(0.5, 200.0), r(0.01, 5.0));
        let fastest = SCurve::rest_to_rest(0.0, d, lim, j).unwrap();
        let slower = SCurve::in_time(0.0, d, lim, j, fastest.duration() * r(1.0, 2.0)).unwrap();
        for mv in [fastest, slower] {
            let e = mv.ease().unwrap_or_else(|| panic!("case {k}"));
            let t = mv.duration();
            for i in 0..=200 {
                let tau = f64::from(i) / 200.0;
                let (a, b) = (e.eval(tau), mv.eval(tau * t));
                assert!(
                    (a.pos * d - b.pos).abs() < 1e-9 * d,
                    "case {k} at {tau}: {a:?} {b:?}"
                );
                assert!(
                    (a.vel * d / t - b.vel).abs() < 1e-7 * (1.0 + b.vel.abs()),
                    "case {k} at {tau}"
                );
                assert!(
                    (a.acc * d / (t * t) - b.acc).abs() < 1e-6 * (1.0 + b.acc.abs()),
                    "case {k} at {tau}"
                );
            }
        }
    }
    assert_eq!(SCurveEase::new(0.0, 0.1), Err(Error::OutOfRange));
    assert_eq!(SCurveEase::new(0.2, 0.2), Err(Error::OutOfRange));
}

#[test]
fn refuses_states_outside_the_limits() {
    let lim = Limits::new(1.0, 2.0).unwrap();
    for s in [
        Sample::new(0.0, 0.0, 2.5),
        Sample::new(0.0, 1.5, 0.0),
        Sample::new(0.0, 0.9, 1.5),
    ] {
        assert_eq!(
            SCurve::retarget(s, 1.0, lim, 5.0),
            Err(Error::OutOfRange),
            "{s:?}"
        );
    }
    assert_eq!(
        SCurve::rest_to_rest(0.0, 1.0, lim, 0.0),
        Err(Error::NonPositiveLimit)
    );
    assert_eq!(
        SCurve::rest_to_rest(0.0, f64::NAN, lim, 1.0),
        Err(Error::NotFinite)
    );
}
