#![no_main]
//! Any bytes into the Maestro decoder (with and without CRC): no panic, and
//! every frame it accepts re-encodes to bytes it decodes to the same frame.
use libfuzzer_sys::fuzz_target;
use servoease::proto::maestro::{self, Decoder, Framing, Received};

fuzz_target!(|data: &[u8]| {
    for crc in [false, true] {
        let mut d = Decoder::new(crc);
        for &b in data {
            let mut r = d.push(b);
            while let Some(res) = r {
                if let Ok(Received::Command { device, command }) = res {
                    let f = device.map_or(Framing::Compact, |device| Framing::Pololu { device });
                    let mut buf = [0u8; 64];
                    let n = if crc {
                        maestro::encode_with_crc(&command, f, &mut buf)
                    } else {
                        maestro::encode(&command, f, &mut buf)
                    }
                    .expect("a decoded command re-encodes");
                    let mut again = Decoder::new(crc);
                    let back: Vec<_> = buf[..n].iter().filter_map(|&x| again.push(x)).collect();
                    assert_eq!(back, [Ok(Received::Command { device, command })]);
                }
                r = d.poll();
            }
        }
    }
});
