//! The small fixed-point firmware's run, shared word for word by
//! `src/bin/small.rs` and the host (`core/examples/fixed_expect.rs`).

use servoease::Error;
use servoease::fixed::{FixedArcTable, FixedCalibration, FixedMove, I16F16};
use servoease::proto::maestro;

/// A host-planned synchronized move sampled at 50 Hz, each sample
/// calibrated to quarter-µs and encoded as three Maestro Set Target
/// commands, and an arc-length lookup per sample: `(samples, bits)` of the
/// frames and the looked-up parameters.
pub(crate) fn fingerprint(
    mv: &FixedMove<3>,
    table: &FixedArcTable<256>,
) -> Result<(u32, u32), Error> {
    let q = I16F16::from_num::<i32>;
    let cal = FixedCalibration::new(q(-90), q(90), 4000, 8000, 0)?;
    let (mut n, mut bits) = (0u32, 0u32);
    let mut buf = [0u8; 4];
    for k in 0.. {
        let t = I16F16::from_bits((k * 65536 + 25) / 50);
        if t > mv.duration() {
            break;
        }
        for (ch, s) in mv.eval(t).iter().enumerate() {
            let cmd = maestro::Command::SetTarget {
                channel: ch as u8,
                target: cal.map(s.pos).value as u16,
            };
            let len = maestro::encode(&cmd, maestro::Framing::Compact, &mut buf).unwrap_or(0);
            for &b in buf.get(..len).unwrap_or(&[]) {
                bits = bits.rotate_left(3) ^ u32::from(b);
            }
        }
        let u = table.u_at(I16F16::from_bits((k * 1311).min(65536)));
        bits = bits.rotate_left(5) ^ u.to_bits() as u32;
        n += 1;
    }
    Ok((n, bits))
}
