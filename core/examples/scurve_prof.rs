//! Plans the same short jerk-limited move 10 000 times: a fixed workload
//! for `valgrind --tool=callgrind`, whose instruction count per plan
//! BENCHMARKS.md gives beside criterion's time.
#![allow(clippy::unwrap_used)]

use servoease::{Limits, Profile, SCurve};
use std::hint::black_box;

fn main() {
    let lim = Limits::new(180.0f64, 720.0).unwrap();
    let mut total = 0.0;
    for _ in 0..10_000 {
        let mv = SCurve::rest_to_rest(black_box(0.0), black_box(2.0), black_box(lim), 3600.0);
        total += mv.unwrap().duration();
    }
    println!("{total}");
}
