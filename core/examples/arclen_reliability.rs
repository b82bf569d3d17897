//! Prints the reliability figures of BENCHMARKS.md: over random 2D cubics
//! (control points uniform in [−1, 1]², a fixed seed), how often each
//! arc-length method misses the accuracy asked, by how much at worst, and
//! the evaluations it spends on average; kurbo's `arclen` alongside.
//!
//! ```sh
//! cargo run --release -p servoease --example arclen_reliability [CURVES]
//! ```
//!
//! The reference is 24-point Gauss on 4096 equal intervals; where a method
//! seems to miss, it is recomputed on 2^17 intervals, so that a near-cusp
//! the coarse reference misses is not counted against the method.
use kurbo::{CubicBez, ParamCurveArclen};
use servoease::{CubicSegment, Curve, CurvePoint, Estimate, GaussOrder, arclen};

type Seg = CubicSegment<f64, 2>;

/// The same cubic, not saying it is one: adaptive Gauss's generic path.
struct Opaque<'a>(&'a Seg);

impl Curve<f64, 2> for Opaque<'_> {
    fn eval(&self, u: f64) -> CurvePoint<f64, 2> {
        self.0.eval(u)
    }
}

fn brute(c: &Seg, intervals: u32) -> Result<f64, servoease::Error> {
    let n = f64::from(intervals);
    (0..intervals).try_fold(0.0, |sum, i| {
        let e = arclen::gauss(c, f64::from(i) / n, f64::from(i + 1) / n, GaussOrder::G24)?;
        Ok(sum + e.length)
    })
}

/// Misses, worst miss in units of the accuracy, evaluations spent.
#[derive(Default)]
struct Tally {
    misses: u32,
    worst: f64,
    evaluations: u64,
}

fn main() -> Result<(), servoease::Error> {
    let curves: u32 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_000);
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut rnd = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let points: Vec<[[f64; 2]; 4]> = (0..curves)
        .map(|_| core::array::from_fn(|_| [rnd(), rnd()]))
        .collect();
    let segs = points
        .iter()
        .map(|&p| CubicSegment::bezier(p))
        .collect::<Result<Vec<Seg>, _>>()?;
    let refs = segs
        .iter()
        .map(|c| brute(c, 4096))
        .collect::<Result<Vec<f64>, _>>()?;
    type Method = fn(&Seg, f64) -> Result<Estimate<f64>, servoease::Error>;
    let methods: [(&str, Method, f64); 5] = [
        (
            "adaptive Gauss",
            |c, a| arclen::adaptive_gauss(c, 0.0, 1.0, a),
            1e-12,
        ),
        (
            "adaptive Gauss, generic curve",
            |c, a| arclen::adaptive_gauss(&Opaque(c), 0.0, 1.0, a),
            1e-12,
        ),
        (
            "adaptive subdivision",
            |c, a| arclen::adaptive_subdivision(c, 0.0, 1.0, a),
            1e-6,
        ),
        (
            "supersample",
            |c, a| arclen::supersample(c, 0.0, 1.0, a),
            1e-6,
        ),
        (
            "forward difference",
            |c, a| arclen::forward_difference(c, 0.0, 1.0, a),
            1e-6,
        ),
    ];
    println!("{curves} random cubics");
    println!("| method | accuracy | missed | worst | mean evaluations |");
    println!("|---|---|---|---|---|");
    for acc in [1e-3, 1e-6, 1e-9, 1e-12] {
        for (name, method, finest) in methods {
            if acc < finest {
                continue;
            }
            let mut t = Tally::default();
            for (c, &r) in segs.iter().zip(&refs) {
                let e = method(c, acc)?;
                t.evaluations += u64::from(e.evaluations);
                if (e.length - r).abs() > acc {
                    let miss = (e.length - brute(c, 1 << 17)?).abs() / acc;
                    if miss > 1.0 {
                        t.misses += 1;
                        t.worst = t.worst.max(miss);
                    }
                }
            }
            let mean = t.evaluations as f64 / f64::from(curves);
            println!(
                "| {name} | {acc:e} | {} | {:.2}× | {mean:.0} |",
                t.misses, t.worst
            );
        }
        let mut t = Tally::default();
        for ((c, p), &r) in segs.iter().zip(&points).zip(&refs) {
            let [a, b, c2, d] = p.map(|[x, y]| (x, y));
            let k = CubicBez::new(a, b, c2, d).arclen(acc);
            if (k - r).abs() > acc {
                let miss = (k - brute(c, 1 << 17)?).abs() / acc;
                if miss > 1.0 {
                    t.misses += 1;
                    t.worst = t.worst.max(miss);
                }
            }
        }
        println!(
            "| kurbo 0.13 | {acc:e} | {} | {:.2}× | — |",
            t.misses, t.worst
        );
    }
    Ok(())
}
