#![no_main]
//! Any bytes into the SSC-32 line decoder: no panic; accepted lines
//! re-encode and decode to themselves.
use libfuzzer_sys::fuzz_target;
use servoease::proto::ssc32::{self, Decoder};

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok(cmd)) = d.push(b) {
            let mut buf = [0u8; 600];
            let n = ssc32::encode(&cmd, &mut buf).expect("a decoded line re-encodes");
            let mut again = Decoder::new();
            let back: Vec<_> = buf[..n].iter().filter_map(|&x| again.push(x)).collect();
            assert_eq!(back, [Ok(cmd)]);
        }
    }
});
