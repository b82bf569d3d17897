#![no_main]
//! Any bytes into the LX-16A decoder: no panic; accepted frames re-encode
//! and decode to themselves.
use libfuzzer_sys::fuzz_target;
use servoease::proto::lx16a::{self, Decoder};

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok((id, m))) = d.push(b) {
            let mut buf = [0u8; 16];
            // Positions above 1000 decode (the servo would clamp) but do not
            // encode; only check what the encoder accepts.
            if let Ok(n) = lx16a::encode(id, &m, &mut buf) {
                let mut again = Decoder::new();
                let back: Vec<_> = buf[..n].iter().filter_map(|&x| again.push(x)).collect();
                assert_eq!(back, [Ok((id, m))]);
            }
        }
    }
});
