//! What `examples/firmware` must print under QEMU: the same plan, and the
//! same slerps folded into their bits, computed on the host.
//! `scripts/test.sh` compares the two lines.
use servoease::{AccelShape, Limits, Profile, Quat, SyncMove};

fn main() -> Result<(), servoease::Error> {
    let lim = Limits::new(180.0_f32, 720.0)?;
    let mv = SyncMove::synchronized([0.0; 3], [90.0, -45.0, 30.0], [lim; 3], AccelShape::Sine)?
        .ok_or(servoease::Error::ZeroDistance)?;
    let (mut n, mut sum, mut last) = (0u32, 0.0_f32, [0.0_f32; 3]);
    for (_, s) in mv.samples(50.0)? {
        last = [s[0].pos, s[1].pos, s[2].pos];
        sum += last[0] + last[1] + last[2];
        n += 1;
    }
    let a = Quat::<f32>::from_ypr(0.3, -0.2, 0.1)?;
    let b = Quat::<f32>::from_ypr(1.9, 0.5, -0.4)?;
    let mut bits = 0u32;
    for k in 0..=16u8 {
        for c in a.slerp(b, f32::from(k) / 16.0).to_array() {
            bits = bits.rotate_left(5) ^ c.to_bits();
        }
    }
    println!(
        "servoease firmware: {n} samples, sum {sum:e}, end [{}, {}, {}], slerp bits {bits:08x}",
        last[0], last[1], last[2]
    );
    Ok(())
}
