//! The fixed-point run, shared word for word by the Cortex-M0 firmware
//! (`src/bin/fixed.rs`) and the host (`core/examples/fixed_expect.rs`):
//! the same integer code must give the same bits on both.

use servoease::Error;
use servoease::fixed::{FixedCalibration, FixedEase, FixedMove, I16F16};
use servoease::proto::maestro;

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
    // 2 s at 50 Hz, both ends: t = k/50 s, exactly k·1310.72 in Q16,
    // rounded.
    for k in 0..=100i32 {
        let t = I16F16::from_bits((k * 65536 + 25) / 50);
        for (ch, s) in mv.eval(t).iter().enumerate() {
            for v in [s.pos, s.vel, s.acc] {
                bits = bits.rotate_left(5) ^ v.to_bits() as u32;
            }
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
