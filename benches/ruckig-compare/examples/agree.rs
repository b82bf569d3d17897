//! The tracker's fastest one-axis motion against ruckig's on random
//! jerk-limited state-to-state moves (nonzero start velocity and
//! acceleration whose ramp to zero keeps the velocity within its limit, as
//! in the reference table; a target velocity 70 % of the time): how many
//! durations differ by more than 1e-9 relative, and by how much at worst.
//!
//! `cargo run --release --manifest-path benches/ruckig-compare/Cargo.toml
//! --example agree -- [MOVES] [SEED] [brake]` (200 000 and 1 by default;
//! `brake`: only the states whose velocity would pass its limit, which
//! ruckig brakes from first).
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use servoease::Sample;
use servoease::track::{AxisLimits, Sync, Target, Tracker};

/// xorshift64*.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn within(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let moves: usize = args.get(1).map_or(200_000, |a| a.parse().unwrap());
    let seed: u64 = args.get(2).map_or(1, |a| a.parse().unwrap());
    // `brake`: only the states the table leaves out, whose acceleration
    // ramped to zero would leave the velocity beyond its limit (ruckig
    // brakes first).
    let brake = args.get(3).is_some_and(|a| a == "brake");
    let mut r = Rng(0x9E37_79B9_7F4A_7C15 ^ seed);
    let mut otg = ruckig::Ruckig::new_direct_and_offline(1);
    let mut traj = ruckig::Trajectory::new_direct(1);
    let (mut slower, mut faster, mut worst, mut compared) = (0, 0, 0.0f64, 0);
    for _ in 0..moves {
        let (vel, acc, jerk) = (
            r.within(0.5, 5.0),
            r.within(0.5, 20.0),
            r.within(1.0, 200.0),
        );
        let (p0, v0, a0) = (
            r.within(-5.0, 5.0),
            r.within(-vel, vel),
            r.within(-acc, acc),
        );
        let (pf, vf) = (
            r.within(-5.0, 5.0),
            r.within(-vel, vel) * f64::from(u8::from(r.next() < 0.7)),
        );
        // As the reference table's states: the acceleration ramped to zero
        // leaves the velocity within its limit.
        if ((v0 + a0 * a0.abs() / (2.0 * jerk)).abs() > vel) != brake {
            continue;
        }
        let lim = AxisLimits::new(-1e6, 1e6, vel, acc, Some(jerk)).unwrap();
        let mut tr = Tracker::new([lim], 1000.0, Sync::None, [0.0]).unwrap();
        tr.set_state([Sample::new(p0, v0, a0)]).unwrap();
        tr.set_target(&Target::passing([pf], [vf])).unwrap();
        tr.step();
        let ours = tr.time_to_target()[0] + 0.001;
        let mut inp = ruckig::InputParameter::new(1);
        inp.current_position = vec![p0];
        inp.current_velocity = vec![v0];
        inp.current_acceleration = vec![a0];
        inp.target_position = vec![pf];
        inp.target_velocity = vec![vf];
        inp.max_velocity = vec![vel];
        inp.max_acceleration = vec![acc];
        inp.max_jerk = vec![jerk];
        if !matches!(
            otg.calculate(&mut inp, &mut traj),
            ruckig::Result::Working | ruckig::Result::Finished
        ) {
            continue;
        }
        let theirs = traj.get_duration();
        compared += 1;
        let rel = (ours - theirs) / theirs.max(1e-9);
        if rel > 1e-9 {
            slower += 1;
        } else if rel < -1e-9 {
            faster += 1;
        }
        worst = worst.max(rel.abs());
    }
    println!(
        "{compared} moves: {slower} slower than ruckig's, {faster} faster (by more than 1e-9), worst {worst:.3e} relative"
    );
}
