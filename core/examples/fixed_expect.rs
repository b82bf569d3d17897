//! What `examples/firmware`'s fixed-point binaries must print under
//! QEMU's Cortex-M0: the same integer code, run here. `scripts/test.sh`
//! compares the first two lines with `fixed`'s and the third with
//! `small`'s.
#[path = "../../examples/firmware/src/fixed_run.rs"]
mod fixed_run;
#[path = "../../examples/firmware/src/plans.rs"]
mod plans;
#[path = "../../examples/firmware/src/small_run.rs"]
mod small_run;

use servoease::fixed::{FixedArcTable, FixedKeyed, FixedMove};

fn main() -> Result<(), servoease::Error> {
    let (n, bits, frames, end) = fixed_run::fingerprint()?;
    println!(
        "servoease fixed firmware: {n} samples, bits {bits:08x}, maestro bits {frames:08x}, end raw [{}, {}, {}]",
        end[0], end[1], end[2]
    );
    // The firmware gets these as integers from its build script; here the
    // host converts its own float plans.
    let sync = FixedMove::from_sync(&plans::sync()?)?;
    let trapezoid = FixedMove::from_profile(&plans::trapezoid()?)?;
    let table = FixedArcTable::from_float(&plans::table()?)?;
    let keyed = FixedKeyed::from_keyed(&plans::keyed()?)?;
    let (n, bits) = fixed_run::plans_fingerprint(&sync, &trapezoid, &table, &keyed)?;
    println!("servoease fixed plans: {n} samples, bits {bits:08x}");
    // The small firmware (src/bin/small.rs).
    let (n, bits) = small_run::fingerprint(&sync, &table)?;
    println!("servoease small firmware: {n} samples, bits {bits:08x}");
    Ok(())
}
