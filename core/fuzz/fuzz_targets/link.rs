#![no_main]
//! Any bytes into the link's block decoder and message reader: no panic;
//! accepted blocks re-encode to themselves, accepted messages too.
use libfuzzer_sys::fuzz_target;
use servoease::proto::Decoder as _;
use servoease::proto::link::{self, BlockDecoder};

fuzz_target!(|data: &[u8]| {
    let mut d = BlockDecoder::new();
    d.feed(data, |r| {
        let Ok(block) = r else { return };
        let mut buf = [0u8; link::MAX_BLOCK];
        let n =
            link::encode_block(block.seq, &block.payload, &mut buf).expect("a block re-encodes");
        let mut again = BlockDecoder::new();
        let mut back = Vec::new();
        again.feed(&buf[..n], |x| back.push(x));
        assert_eq!(back, [Ok(block.clone())]);
        for m in link::messages(&block.payload).flatten() {
            let mut p = [0u8; link::MAX_PAYLOAD];
            let k = link::encode_messages(core::slice::from_ref(&m), &mut p)
                .expect("a message re-encodes");
            let again: Vec<_> = link::messages(&p[..k]).collect();
            assert_eq!(again, [Ok(m)]);
        }
    });
});
