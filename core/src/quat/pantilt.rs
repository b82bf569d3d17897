//! Pan/tilt(/roll) angles from orientations, with the choice of branch
//! over the top.

use super::*;

/// Turns a stream of orientations into pan/tilt(/roll) servo angles: yaw,
/// pitch and roll (intrinsic Z-Y-X), with yaw and roll unwrapped across ±π
/// so that a servo never swings the long way round.
///
/// # Gimbal lock
/// Near pitch ±π/2 the yaw is ill-defined (see [`Quat::to_ypr`]); within
/// `lock_margin` of it the previous yaw is held and the remaining turn goes
/// to roll, so pan does not whip round while the camera points straight up
/// or down. There the angles stand for the orientation only to within about
/// twice the margin (exactly at the pole, exactly).
///
/// # Through the pole
/// With pitch kept within `±π/2` ([`PanTilt::new`]), a path that goes over
/// the top comes out on the other side with yaw turned by π: pan then jumps
/// by that much in one step as the lock margin is left, which no servo
/// follows gently. A rig whose tilt can go past vertical should use
/// [`PanTilt::over_the_top`]: of the two angle triples of each orientation,
/// `(y, p, r)` and `(y + π, π − p, r + π)`, it takes the one closer to the
/// previous step, so a path through the pole keeps every angle continuous
/// and pitch runs past ±π/2. (A path that only grazes the pole, inside the
/// margin, needs pan to turn fast in either mode: that is the geometry, and
/// holding pan inside the margin defers the turn to its edge.)
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTilt<F> {
    pub(crate) last: Option<[F; 3]>,
    pub(crate) lock_margin: F,
    pub(crate) over_the_top: bool,
}

impl<F: Float> PanTilt<F> {
    /// A fresh unwrapper with the given gimbal-lock margin (radians), pitch
    /// within `±π/2`.
    pub fn new(lock_margin: F) -> Self {
        PanTilt {
            last: None,
            lock_margin: lock_margin.abs(),
            over_the_top: false,
        }
    }

    /// Like [`PanTilt::new`], but pitch may run past `±π/2` so that a path
    /// through the pole stays continuous in every angle (see the type's
    /// documentation). The first orientation is taken with pitch within
    /// `±π/2`.
    pub fn over_the_top(lock_margin: F) -> Self {
        PanTilt {
            over_the_top: true,
            ..PanTilt::new(lock_margin)
        }
    }

    /// `[yaw, pitch, roll]` in radians for `q`, continuous with the previous
    /// call's.
    pub fn angles(&mut self, q: Quat<F>) -> [F; 3] {
        let [mut yaw, mut pitch, mut roll] = q.to_ypr();
        let tau = F::TWO * F::PI;
        let unwrap = |a: F, prev: F| a - tau * ((a - prev) / tau + F::HALF).floor();
        if let Some([py, pp, pr]) = self.last {
            if self.over_the_top {
                // The other triple of the same rotation, unwrapped like the
                // first: the nearer one to the last step wins.
                let mirrored = [
                    unwrap(yaw + F::PI, py),
                    unwrap(F::PI - pitch, pp),
                    unwrap(roll + F::PI, pr),
                ];
                let plain = [unwrap(yaw, py), pitch, unwrap(roll, pr)];
                let step =
                    |[y, p, r]: [F; 3]| (y - py).abs().max((p - pp).abs()).max((r - pr).abs());
                if step(mirrored) < step(plain) {
                    [yaw, pitch, roll] = mirrored;
                }
            }
            // Distance from the nearest pole, pitch ≡ π/2 (mod π), however
            // far past vertical pitch has run.
            let t = pitch - F::FRAC_PI_2;
            let from_pole = (t - F::PI * (t / F::PI + F::HALF).floor()).abs();
            if from_pole < self.lock_margin {
                // Yaw and roll share an axis: keep pan still. Pointing up
                // the frame depends on yaw − roll, pointing down on
                // yaw + roll.
                let up = pitch.sin() > F::ZERO;
                let sum = if up { yaw - roll } else { yaw + roll };
                roll = if up { py - sum } else { sum - py };
                yaw = py;
            }
            yaw = unwrap(yaw, py);
            roll = unwrap(roll, pr);
        }
        let out = [yaw, pitch, roll];
        self.last = Some(out);
        out
    }
}
