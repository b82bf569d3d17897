//! Puts the target's memory map where cortex-m-rt's link.x finds it, as
//! memory.x: memory-mps2.x (MPS2-AN386, Cortex-M4F) or, for thumbv6m,
//! memory-microbit.x (nRF51822, Cortex-M0). No memory.x lies beside
//! Cargo.toml: the linker would find that one first.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let target = env::var("TARGET").unwrap_or_default();
    let map = if target.starts_with("thumbv6m") {
        "memory-microbit.x"
    } else {
        "memory-mps2.x"
    };
    fs::copy(map, out.join("memory.x")).expect("the memory map beside Cargo.toml");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory-mps2.x");
    println!("cargo:rerun-if-changed=memory-microbit.x");
}
