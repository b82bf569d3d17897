//! Plans a synchronized three-axis move (pan, tilt, roll, each with its own
//! limits) and prints it as CSV at 50 Hz: `t,pan,tilt,roll` and their
//! velocities.
//!
//! ```sh
//! cargo run -p servoease --example three_axis
//! ```
use servoease::{AccelShape, Limits, Profile, SyncMove};
use std::io::{ErrorKind, Write};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    match run() {
        // `| head` closing the pipe is not an error.
        Err(e)
            if e.downcast_ref::<std::io::Error>().map(|e| e.kind())
                == Some(ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        r => r,
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let limits = [
        Limits::new(180.0_f64, 720.0)?,
        Limits::new(90.0, 360.0)?,
        Limits::new(120.0, 240.0)?.with_deceleration(120.0)?,
    ];
    let mv = SyncMove::synchronized(
        [0.0, 0.0, 0.0],
        [90.0, -30.0, 45.0],
        limits,
        AccelShape::Constant,
    )?
    .ok_or(servoease::Error::ZeroDistance)?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "t,pan,tilt,roll,pan_vel,tilt_vel,roll_vel")?;
    for (t, [p, q, r]) in mv.samples(50.0)? {
        writeln!(
            out,
            "{t:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            p.pos, q.pos, r.pos, p.vel, q.vel, r.vel
        )?;
    }
    Ok(())
}
