//! The link's blocks and messages against Klipper's CRC, their
//! documented lengths, and damage on the line.
//!
//! Compiled only for `cargo test` (`#[cfg(test)] mod tests;`), where the
//! crate links `std` and may unwrap; the library itself stays `no_std`
//! and panic-free.

use super::*;
use crate::proto::CodecError;
use crate::proto::Decoder as _;
use crate::proto::testing::feed_all;
use heapless::Vec;
use std::vec::Vec as StdVec;

fn block(seq: u8, msgs: &[Message]) -> StdVec<u8> {
    let mut p = [0u8; MAX_PAYLOAD];
    let n = encode_messages(msgs, &mut p).unwrap();
    let mut out = [0u8; MAX_BLOCK];
    let len = encode_block(seq, &p[..n], &mut out).unwrap();
    out[..len].to_vec()
}

fn every_message() -> StdVec<Message> {
    #[allow(non_snake_case)]
    let W = Word::from_bits;
    // Every shape: one segment of every output (two with parameters),
    // and a part of one with the other four and more to come.
    let plain = [
        Shape::Dwell,
        Shape::Linear,
        Shape::Sine,
        Shape::Cubic,
        Shape::SineAccel {
            t1: W(0x4000),
            t2: W(0xC000),
        },
        Shape::Linear,
        Shape::SCurve {
            ramp: W(0x1000),
            hold: W(0x2000),
        },
        Shape::Dwell,
    ];
    let params = [
        Shape::PiecewiseSine { k1: W(1), k2: W(2) },
        Shape::ConstAccel { t1: W(3), t2: W(4) },
        Shape::SineAccel { t1: W(5), t2: W(6) },
        Shape::SCurve {
            ramp: W(7),
            hold: W(8),
        },
        Shape::Hermite {
            start: W(u32::MAX),
            end: W(0x8000_0000),
        },
    ];
    let seg = |id, shapes: &[Shape], more| Segment {
        id,
        start: 0x0102_0304,
        duration: 1500,
        targets: shapes
            .iter()
            .zip(0u8..)
            .map(|(&shape, o)| Target {
                output: o,
                shape,
                from: W(u32::from(o) * 7),
                to: W(u32::MAX - u32::from(o)),
            })
            .collect(),
        more,
        continued: more,
    };
    let (seg, part) = (seg(513, &plain, false), seg(514, &params, true));
    std::vec![
        Message::Identify,
        Message::GetClock,
        Message::Configure(OutputConfig {
            output: 2,
            user_min: W((-90i32 << 16) as u32),
            user_max: W(90 << 16),
            out_min: 2000,
            out_max: 1000,
            offset: -12,
            home: Word::ZERO,
            max_velocity: W(180 << 16),
            max_acceleration: W(720 << 16),
            max_jerk: Word::ZERO,
        }),
        Message::Segment(seg),
        Message::Segment(part),
        Message::Hold,
        Message::Resume,
        Message::Stop(OnStop::Home),
        Message::GetStatus,
        Message::Guard(Guard {
            deadline_ms: 500,
            safe: OnStop::Off,
        }),
        Message::Pace(Pace {
            at: 1234,
            ticks: 250,
            to: 0,
        }),
        Message::Identity(Identity {
            version: VERSION,
            capabilities: Identity::CAN_HOME | Identity::CAN_OFF,
            tick_hz: 1000,
            queue: 32,
            outputs: 6,
            numeric: Numeric::I16F16,
        }),
        Message::Clock(123_456),
        Message::Status(Status {
            ticks: 99,
            active: Status::IDLE,
            depth: 3,
            flags: Status::HELD,
            executed: 1000,
            fold: 0xDEAD_BEEF,
            duties: Vec::from_slice(&[1, 2, 65535]).unwrap(),
            late: None,
            before: None,
        }),
        Message::Status(Status {
            ticks: 100,
            active: 4,
            depth: 1,
            flags: Status::SLOWED,
            executed: 1,
            fold: 2,
            duties: Vec::new(),
            late: Some(LateTake {
                count: 65535,
                segment: 4,
                wall: 0xFEDC_BA98,
            }),
            before: None,
        }),
        Message::Status(Status {
            ticks: 101,
            active: 5,
            depth: 2,
            flags: Status::STARVED,
            executed: 2,
            fold: 3,
            duties: Vec::from_slice(&[7]).unwrap(),
            late: Some(LateTake {
                count: 0,
                segment: 5,
                wall: 0x0102_0304,
            }),
            before: Some(LateTake {
                count: 65535,
                segment: 4,
                wall: 0xFEDC_BA98,
            }),
        }),
        Message::Fault(Fault {
            code: FaultCode::LateSegment,
            segment: 7,
            detail: 12,
        }),
        Message::Track(Track {
            id: 9,
            at: 0x0A0B_0C0D,
            targets: (0..MAX_OUTPUTS as u8)
                .map(|o| TrackTarget {
                    output: o,
                    position: W(u32::from(o) << 20),
                    velocity: W(u32::MAX - u32::from(o)),
                })
                .collect(),
        }),
        Message::Track(Track {
            id: 10,
            at: 3,
            targets: Vec::new(),
        }),
        Message::Fault(Fault {
            code: FaultCode::BadTarget,
            segment: 9,
            detail: 255,
        }),
        Message::Report(100),
    ]
}

#[test]
fn the_crc_is_klippers() {
    // Klipper's crc16_ccitt is CRC-16/MCRF4XX: its catalogue check
    // value, and a bit-by-bit reflected CRC written out here.
    assert_eq!(crc16(b"123456789"), 0x6F91);
    let bitwise = |bytes: &[u8]| {
        let mut crc = 0xFFFFu16;
        for &b in bytes {
            crc ^= u16::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0x8408
                } else {
                    crc >> 1
                };
            }
        }
        crc
    };
    let data: StdVec<u8> = (0..=255u8).collect();
    for n in 0..data.len() {
        assert_eq!(crc16(&data[..n]), bitwise(&data[..n]), "{n} bytes");
    }
}

#[test]
fn every_message_round_trips_and_has_its_documented_length() {
    let lens = [
        1,
        1,
        32,
        12 + 6 * 10 + 2 * 18,
        12 + 5 * 18,
        1,
        1,
        2,
        1,
        4,
        11,
        11,
        5,
        19 + 2 * 3,
        19 + 8,
        19 + 2 + 2 * 8,
        8,
        8 + 9 * MAX_OUTPUTS,
        8,
        8,
        3,
    ];
    assert_eq!(every_message().len(), lens.len());
    for (m, len) in every_message().iter().zip(lens) {
        assert_eq!(encoded_len(m), len, "{m:?}");
        let bytes = block(5, core::slice::from_ref(m));
        assert!(bytes.len() <= MAX_BLOCK);
        let mut d = BlockDecoder::new();
        let blocks = feed_all(|b| d.push(b), &bytes);
        let [Ok(b)] = blocks.as_slice() else {
            panic!("{blocks:?}")
        };
        assert_eq!(b.seq, 5);
        let back: StdVec<_> = messages(&b.payload).collect();
        assert_eq!(back, [Ok(m.clone())]);
    }
}

#[test]
fn several_messages_share_a_block() {
    let msgs = [
        Message::GetClock,
        Message::Stop(OnStop::Off),
        Message::Clock(7),
    ];
    let bytes = block(15, &msgs);
    let mut d = BlockDecoder::new();
    let blocks = feed_all(|b| d.push(b), &bytes);
    let [Ok(b)] = blocks.as_slice() else { panic!() };
    let back: StdVec<_> = messages(&b.payload).map(Result::unwrap).collect();
    assert_eq!(back, msgs);
}

#[test]
fn the_decoder_resynchronizes_after_damage_and_ignores_padding() {
    let a = block(1, &[Message::GetClock]);
    let b = block(2, &[Message::Clock(42)]);
    // Padding sync bytes, a block with a flipped bit, a good block, a
    // block cut short, a good block.
    let mut bad = a.clone();
    bad[2] ^= 0x01;
    let cut = &a[..4];
    let mut stream = std::vec![SYNC, SYNC];
    stream.extend(&bad);
    stream.extend(&b);
    stream.extend(cut);
    stream.push(SYNC);
    stream.extend(&a);
    let mut d = BlockDecoder::new();
    let mut got = StdVec::new();
    d.feed(&stream, |r| got.push(r));
    let good: StdVec<u8> = got
        .iter()
        .filter_map(|r| r.as_ref().ok())
        .map(|b| b.seq)
        .collect();
    assert_eq!(good, [2, 1], "{got:?}");
    assert!(got.iter().any(|r| *r == Err(CodecError::Checksum)));
}

#[test]
fn a_block_behind_a_corrupted_length_is_not_lost() {
    let a = block(1, &[Message::GetClock]);
    let b = block(2, &[Message::Clock(42)]);
    // The first block's length says 40: the decoder waits through four
    // good blocks before it sees the first is bad, then finds them
    // all in what it holds.
    let mut bad = a.clone();
    bad[0] = 40;
    let mut stream = bad.clone();
    for _ in 0..5 {
        stream.extend(&b);
    }
    let mut d = BlockDecoder::new();
    let mut got = StdVec::new();
    d.feed(&stream, |r| got.push(r));
    let good: StdVec<u8> = got
        .iter()
        .filter_map(|r| r.as_ref().ok())
        .map(|b| b.seq)
        .collect();
    assert_eq!(good, [2; 5], "{got:?}");
}

#[test]
fn bad_payloads_are_errors_not_panics() {
    // A segment claiming more outputs than it may hold; cut fields;
    // an unknown id.
    for payload in [
        &[
            0x04, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 9,
        ][..],
        &[0x82, 1, 2],
        &[0x99],
    ] {
        let got: StdVec<_> = messages(payload).collect();
        assert!(matches!(got.last(), Some(Err(_))), "{payload:?}: {got:?}");
    }
    let mut out = [0u8; MAX_BLOCK];
    assert_eq!(
        encode_block(0, &[0u8; MAX_PAYLOAD + 1], &mut out),
        Err(CodecError::TooLong)
    );
    assert_eq!(
        encode_block(0, &[0u8; 10], &mut out[..12]),
        Err(CodecError::BufferTooSmall)
    );
}
