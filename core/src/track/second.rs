//! Second-order (no jerk limit) motions of a given duration, as ruckig
//! chooses them.
//!
//! A second-order axis that is not the slowest has a whole family of
//! motions of the synchronized duration `tf` (any peak velocity with its
//! cruise, or a lower acceleration). Ruckig's answer is the first of a
//! fixed list of closed forms that keeps within the limits and arrives
//! (`PositionSecondOrderStep2`: for a distance forwards, accelerating
//! forwards first, then backwards first; each time full acceleration,
//! cruise, full deceleration; full acceleration twice around a cruise;
//! and a reduced acceleration then a cruise at the target velocity). The
//! same list in the same order here gives the very same motion, which is
//! what "equal to ruckig" asks of a synchronized axis; the closed forms
//! are solved here from the conditions (distance and velocity in `tf`).

use super::leg::Leg;
use crate::Float;

/// Up to three phases of constant acceleration: `(duration, acceleration)`.
pub(crate) type Phases<F> = [(F, F); 3];

/// The motion of `leg` (no jerk limit) that takes exactly `tf`, in
/// ruckig's order of preference, or `None` if none of the list fits.
pub(crate) fn timed<F: Float>(leg: &Leg<F>, tf: F) -> Option<Phases<F>> {
    let (vmax, amax) = (leg.b.vel, leg.b.acc);
    let order = if leg.pf - leg.p0 > F::ZERO {
        [amax, -amax]
    } else {
        [-amax, amax]
    };
    for up in order {
        for cand in candidates(leg, tf, up) {
            if let Some(c) = cand
                && arrives(leg, tf, vmax, &c)
            {
                return Some(c);
            }
        }
    }
    None
}

/// The closed forms with `up` the first acceleration (its negative the
/// second), in ruckig's order.
fn candidates<F: Float>(leg: &Leg<F>, tf: F, up: F) -> [Option<Phases<F>>; 5] {
    let (v0, vf) = (leg.v0, leg.vf);
    let pd = leg.pf - leg.p0;
    let vd = vf - v0;
    let down = -up;
    let z = (F::ZERO, F::ZERO);
    // Up for t0, cruise for h, down for the rest: velocity and distance.
    let ud = {
        let h = ((F::TWO * up * (pd - tf * vf) - F::TWO * down * (pd - tf * v0) + vd * vd)
            / (up * down)
            + tf * tf)
            .sqrt();
        let t0 = (up * vd - up * down * (tf - h)) / (up * (up - down));
        Some([(t0, up), (h, F::ZERO), (tf - (t0 + h), down)])
    };
    // Up, cruise, up again.
    let uu = {
        let h = up * tf - vd;
        (h != F::ZERO).then(|| {
            let t0 = -vd * vd / (F::TWO * up * h) + (pd - v0 * tf) / h;
            let t1 = tf - vd / up;
            [(t0, up), (t1, F::ZERO), (tf - (t0 + t1), up)]
        })
    };
    // Cruise, then up.
    let uu2 = Some([(tf - vd / up, F::ZERO), (vd / up, up), z]);
    // At rest, staying there.
    let eps = F::EPSILON;
    let still =
        (v0.abs() < eps && vf.abs() < eps && pd.abs() < eps).then_some([(tf, F::ZERO), z, z]);
    // A lower acceleration to the target velocity, then a cruise at it.
    let reduced = {
        let h = F::TWO * (vf * tf - pd);
        let af = vd * vd / h;
        let a_eps = F::from_f64(1e-12);
        // As ruckig bounds it: between this order's second and first
        // acceleration, so only when the first is forwards.
        (h != F::ZERO && vd != F::ZERO && af > down - a_eps && af < up + a_eps)
            .then(|| [(h / vd, af), (tf - h / vd, F::ZERO), z])
    };
    [ud, uu, uu2, still, reduced]
}

/// Whether `c` is a motion: no negative phase, within the velocity limit
/// at every corner, and at the target in `tf` (to ruckig's precision,
/// 1e-8, or a float's rounding of the distances, if larger).
fn arrives<F: Float>(leg: &Leg<F>, tf: F, vmax: F, c: &Phases<F>) -> bool {
    let (mut p, mut v, mut t) = (leg.p0, leg.v0, F::ZERO);
    let v_eps = F::from_f64(1e-12);
    for &(d, a) in c {
        if d.is_nan() || d < F::ZERO || !a.is_finite() {
            return false;
        }
        p += d * (v + F::HALF * d * a);
        v += d * a;
        t += d;
        if v.abs() > vmax + v_eps {
            return false;
        }
    }
    let scale = leg.p0.abs() + leg.pf.abs() + F::ONE;
    let tol = F::from_f64(1e-8).max(F::from_f64(64.0) * F::EPSILON * scale);
    (p - leg.pf).abs() < tol && (v - leg.vf).abs() < tol && (t - tf).abs() <= tol * tf.max(F::ONE)
}
