//! What `examples/firmware`'s fixed-point binary must print under QEMU's
//! Cortex-M0: the same integer code, run here. `scripts/test.sh` compares
//! the two lines.
#[path = "../../examples/firmware/src/fixed_run.rs"]
mod fixed_run;

fn main() -> Result<(), servoease::Error> {
    let (n, bits, frames, end) = fixed_run::fingerprint()?;
    println!(
        "servoease fixed firmware: {n} samples, bits {bits:08x}, maestro bits {frames:08x}, end raw [{}, {}, {}]",
        end[0], end[1], end[2]
    );
    Ok(())
}
