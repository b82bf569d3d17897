//! Encoding one six-axis frame in each protocol (what the host sends per
//! tick). Figures go to BENCHMARKS.md.
#![allow(clippy::unwrap_used, clippy::indexing_slicing, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use heapless::Vec;
use servoease::proto::{dynamixel, feetech, lx16a, maestro, ssc32};
use std::hint::black_box;

fn six_axis(c: &mut Criterion) {
    let quarter_us: [u16; 6] = [6000, 5000, 7000, 6400, 4800, 6100];
    let us = quarter_us.map(|q| q / 4);
    let ticks: [u32; 6] = [2048, 1000, 3000, 2500, 100, 4000];
    let mut buf = [0u8; 256];

    c.bench_function("encode6/maestro-set-multiple-targets", |b| {
        b.iter(|| {
            let cmd = maestro::Command::SetMultipleTargets {
                first: 0,
                targets: Vec::from_slice(black_box(&quarter_us)).unwrap(),
            };
            maestro::encode(&cmd, maestro::Framing::Compact, &mut buf).unwrap()
        })
    });
    c.bench_function("encode6/maestro-6x-set-target", |b| {
        b.iter(|| {
            let mut n = 0;
            for (ch, &t) in black_box(&quarter_us).iter().enumerate() {
                let cmd = maestro::Command::SetTarget {
                    channel: ch as u8,
                    target: t,
                };
                n += maestro::encode(&cmd, maestro::Framing::Compact, &mut buf[n..]).unwrap();
            }
            n
        })
    });
    c.bench_function("encode6/ssc32-group-move", |b| {
        b.iter(|| {
            let servos = black_box(&us)
                .iter()
                .enumerate()
                .map(|(ch, &p)| ssc32::ServoMove {
                    channel: ch as u8,
                    pulse_us: p,
                    speed: None,
                })
                .collect();
            ssc32::encode(
                &ssc32::Command::Move {
                    servos,
                    time_ms: Some(20),
                },
                &mut buf,
            )
            .unwrap()
        })
    });
    c.bench_function("encode6/dynamixel-sync-write", |b| {
        b.iter(|| {
            let data = black_box(&ticks).map(u32::to_le_bytes);
            let blocks: [(u8, &[u8]); 6] = core::array::from_fn(|i| (i as u8 + 1, &data[i][..]));
            dynamixel::encode_sync_write(dynamixel::GOAL_POSITION, 4, &blocks, &mut buf).unwrap()
        })
    });
    c.bench_function("encode6/lx16a-6x-move-time-write", |b| {
        b.iter(|| {
            let mut n = 0;
            for (i, &t) in black_box(&ticks).iter().enumerate() {
                let m = lx16a::Message::MoveTimeWrite {
                    position: (t / 5) as u16,
                    time_ms: 20,
                };
                n += lx16a::encode(i as u8 + 1, &m, &mut buf[n..]).unwrap();
            }
            n
        })
    });
    c.bench_function("encode6/feetech-sts-sync-write", |b| {
        b.iter(|| {
            let t: [(u8, u16); 6] =
                core::array::from_fn(|i| (i as u8 + 1, black_box(ticks)[i] as u16));
            let p = feetech::Packet::sync_write_goal(&t, feetech::Series::Sts).unwrap();
            feetech::encode(&p, &mut buf).unwrap()
        })
    });
}

criterion_group!(benches, six_axis);
criterion_main!(benches);
