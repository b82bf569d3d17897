#![no_main]
//! Any bytes into the Dynamixel 2.0 decoder: no panic; accepted packets
//! re-encode and decode to themselves.
use libfuzzer_sys::fuzz_target;
use servoease::proto::dynamixel::{self, Decoder};

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    for &b in data {
        if let Some(Ok(p)) = d.push(b) {
            let mut buf = [0u8; 1024];
            let n = dynamixel::encode(&p, &mut buf).expect("a decoded packet re-encodes");
            let mut again = Decoder::new();
            let back: Vec<_> = buf[..n].iter().filter_map(|&x| again.push(x)).collect();
            assert_eq!(back, [Ok(p)]);
        }
    }
});
