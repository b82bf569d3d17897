//! Prints the accuracy figures of BENCHMARKS.md: for each arc-length method
//! and requested accuracy, the error reached against a high-precision
//! reference and the curve evaluations spent; then the constant-speed error
//! of `ArcLengthTable` against its size.
//!
//! ```sh
//! cargo run --release -p servoease --example arclen_report
//! ```
use servoease::{ArcLengthTable, CubicSegment, Curve, GaussOrder, Method, Spline, arclen};

fn main() -> Result<(), servoease::Error> {
    let seg = CubicSegment::<f64, 2>::bezier([[0.0, 0.0], [0.2, 1.5], [1.4, -0.9], [2.0, 0.7]])?;
    let reference = arclen::adaptive_gauss(&seg, 0.0, 1.0, 1e-14)?.length;
    println!("2D cubic Bezier, reference length {reference:.15}");
    println!("| method | accuracy asked | error reached | evaluations |");
    println!("|---|---|---|---|");
    for acc in [1e-3, 1e-6, 1e-9] {
        let rows = [
            ("supersample", arclen::supersample(&seg, 0.0, 1.0, acc)?),
            (
                "forward difference",
                arclen::forward_difference(&seg, 0.0, 1.0, acc)?,
            ),
            (
                "adaptive subdivision",
                arclen::adaptive_subdivision(&seg, 0.0, 1.0, acc)?,
            ),
            (
                "adaptive Gauss",
                arclen::adaptive_gauss(&seg, 0.0, 1.0, acc)?,
            ),
        ];
        for (name, e) in rows {
            println!(
                "| {name} | {acc:e} | {:.1e} | {} |",
                (e.length - reference).abs(),
                e.evaluations
            );
        }
    }
    for order in [
        GaussOrder::G5,
        GaussOrder::G8,
        GaussOrder::G16,
        GaussOrder::G24,
    ] {
        let e = arclen::gauss(&seg, 0.0, 1.0, order)?;
        println!(
            "| Gauss {} | (fixed) | {:.1e} | {} |",
            order.nodes(),
            (e.length - reference).abs(),
            e.evaluations
        );
    }

    let cr = Spline::<f64, 2, 8>::catmull_rom(&[
        [0.0, 0.0],
        [1.0, 1.0],
        [2.0, 0.0],
        [3.5, 1.5],
        [4.0, 0.0],
    ])?;
    println!("\nConstant speed along a four-segment Catmull-Rom curve: max |speed/mean - 1|");
    println!("(instantaneous, central differences at 4000 points)");
    println!(
        "| entries | linear interpolation | Hermite (default) | Hermite + 1 Newton step | + 3 Newton steps |"
    );
    println!("|---|---|---|---|---|");
    macro_rules! row {
        ($n:literal) => {{
            let t = ArcLengthTable::<f64, $n>::new(&cr, Method::AdaptiveGauss(1e-10))?;
            let l = t.total();
            println!(
                "| {} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
                $n,
                variation(&cr, l, |s| t.u_at_linear(s)),
                variation(&cr, l, |s| t.u_at(s)),
                variation(&cr, l, |s| t.u_at_refined(&cr, s, 1)),
                variation(&cr, l, |s| t.u_at_refined(&cr, s, 3)),
            );
        }};
    }
    row!(8);
    row!(16);
    row!(32);
    row!(64);
    row!(128);
    row!(256);
    let total = ArcLengthTable::<f64, 64>::new(&cr, Method::default())?.total();
    println!(
        "\nwithout reparameterization (u = s): {:.2e}",
        variation(&cr, total, |s| s)
    );
    Ok(())
}

fn variation(c: &Spline<f64, 2, 8>, total: f64, lookup: impl Fn(f64) -> f64) -> f64 {
    let (m, h) = (4000, 1e-5);
    (1..m)
        .map(|k| {
            let s = k as f64 / m as f64;
            let (a, b) = (c.point(lookup(s + h)), c.point(lookup(s - h)));
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            (d / (2.0 * h * total) - 1.0).abs()
        })
        .fold(0.0, f64::max)
}
