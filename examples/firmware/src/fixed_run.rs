//! The fixed-point run, shared word for word by the Cortex-M0 firmware
//! (`src/bin/fixed.rs`) and the host (`core/examples/fixed_expect.rs`):
//! the same integer code must give the same bits on both.

use servoease::fixed::{
    FixedArcTable, FixedCalibration, FixedEase, FixedKeyed, FixedMove, FixedTimeline, I16F16,
};
use servoease::proto::maestro;
use servoease::{Error, Sample};

/// `k/50` s in Q16, rounded: 50 Hz.
fn at_50hz(k: i32) -> I16F16 {
    I16F16::from_bits((k * 65536 + 25) / 50)
}

/// Folds a sample's three words into `bits`.
fn fold(bits: &mut u32, s: &Sample<I16F16>) {
    for v in [s.pos, s.vel, s.acc] {
        *bits = bits.rotate_left(5) ^ v.to_bits() as u32;
    }
}

/// Plans made on a host (`plans.rs`), evaluated here: a synchronized
/// 3-axis move and a trapezoid sampled at 50 Hz, a timeline of the
/// synchronized move, a dwell and a move back, 257 lookups in the
/// arc-length table, and the keyed ease and a velocity-keyed one (built
/// here from integers) at 257 instants, folded into 32 bits: `(samples,
/// bits)`.
pub(crate) fn plans_fingerprint(
    sync: &FixedMove<3>,
    trapezoid: &FixedMove<1>,
    table: &FixedArcTable<256>,
    keyed: &FixedKeyed<8>,
) -> Result<(u32, u32), Error> {
    let (mut n, mut bits) = (0u32, 0u32);
    let mut tl = FixedTimeline::<3, 4>::new(sync.start());
    tl.push_planned(*sync)?;
    tl.push_dwell(I16F16::from_bits(1 << 15))?;
    tl.push_move(sync.start(), I16F16::ONE, FixedEase::Cubic)?;
    for k in 0.. {
        let t = at_50hz(k);
        if t > tl.duration() {
            break;
        }
        for s in sync
            .eval(t)
            .iter()
            .chain(&trapezoid.eval(t))
            .chain(&tl.eval(t))
        {
            fold(&mut bits, s);
        }
        n += 1;
    }
    let q = I16F16::from_num::<f32>;
    let velocity = FixedKeyed::<8>::velocity(&[
        [q(0.0), q(0.0)],
        [q(0.25), q(-0.5)],
        [q(0.5), q(2.0)],
        [q(1.0), q(0.0)],
    ])?;
    for k in 0..=256 {
        let u = I16F16::from_bits(k * 256);
        bits = bits.rotate_left(5) ^ table.u_at(u).to_bits() as u32;
        fold(&mut bits, &keyed.eval(u));
        fold(&mut bits, &velocity.eval(u));
    }
    Ok((n, bits))
}

/// A 3-axis piecewise-sine move sampled at 50 Hz, every sample's position,
/// velocity and acceleration folded into 32 bits, and the Maestro frames
/// of its calibrated positions folded too: `(samples, sample bits, frame
/// bits, end)`.
pub(crate) fn fingerprint() -> Result<(u32, u32, u32, [i32; 3]), Error> {
    let q = I16F16::from_num::<i32>;
    let ease = FixedEase::piecewise_sine(I16F16::from_bits(13107), I16F16::from_bits(52429))?;
    let mv = FixedMove::new([q(0), q(0), q(0)], [q(90), q(-45), q(30)], q(2), ease)?;
    let cal = FixedCalibration::new(q(-90), q(90), 4000, 8000, 0)?;
    let (mut n, mut bits, mut frames) = (0u32, 0u32, 0u32);
    let mut end = [0; 3];
    let mut buf = [0u8; 4];
    // 2 s at 50 Hz, both ends.
    for k in 0..=100i32 {
        for (ch, s) in mv.eval(at_50hz(k)).iter().enumerate() {
            fold(&mut bits, s);
            let target = cal.map(s.pos).value as u16;
            let cmd = maestro::Command::SetTarget {
                channel: ch as u8,
                target,
            };
            let len = maestro::encode(&cmd, maestro::Framing::Compact, &mut buf).unwrap_or(0);
            for &b in buf.get(..len).unwrap_or(&[]) {
                frames = frames.rotate_left(3) ^ u32::from(b);
            }
            if let Some(e) = end.get_mut(ch) {
                *e = s.pos.to_bits();
            }
        }
        n += 1;
    }
    Ok((n, bits, frames, end))
}
