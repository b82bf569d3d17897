//! `cfg(no_long_multiply)` on the Arm profiles without a 32×32→64
//! multiply (ARMv6-M: Cortex-M0/M0+/M1; ARMv8-M Baseline: Cortex-M23),
//! for the fixed-point kernels. Stable Rust sets no `target_feature` for
//! Arm, so the target's name is the only sign.
use std::env;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(no_long_multiply)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv6m") || target.starts_with("thumbv8m.base") {
        println!("cargo::rustc-cfg=no_long_multiply");
    }
}
