//! The ease a move asks for (`ease`, `k1`, `k2`, `t1`, `t2`, `keys`).

use crate::error::{Locator, MotionError, plain_number};
use crate::schema::RawMove;
use servoease::AnyEase;
use std::ops::Range;
use toml::Spanned;

/// An ease from a move's keys, or the error naming the key at fault.
pub(crate) fn ease(
    loc: &Locator<'_>,
    i: usize,
    m: &RawMove,
) -> Result<Option<AnyEase<f64>>, MotionError> {
    let key = |k: &str| format!("moves[{i}].{k}");
    let Some(name) = &m.ease else {
        for (f, k) in [(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")] {
            if let Some(f) = f {
                return Err(loc.at(
                    f.span(),
                    key(k),
                    "needs an ease that takes it (piecewise-sine: k1, k2; const-accel: t1, t2)",
                ));
            }
        }
        let stray = m.ease_keys.as_ref().map(|k| (k, "ease_keys")).or(m
            .keys
            .as_ref()
            .filter(|_| m.orientation.is_none())
            .map(|k| (k, "keys")));
        if let Some((k, which)) = stray {
            return Err(loc.at(
                k.span(),
                key(which),
                "needs ease = \"keyed\" or \"velocity\"",
            ));
        }
        return Ok(None);
    };
    let unit =
        |v: &Option<Spanned<f64>>, k: &str, d: f64| -> Result<(f64, Range<usize>), MotionError> {
            match v {
                Some(s) => {
                    let x = *s.get_ref();
                    if (0.0..=1.0).contains(&x) {
                        Ok((x, s.span()))
                    } else {
                        Err(loc.at(
                            s.span(),
                            key(k),
                            format!("= {} must be between 0 and 1", plain_number(x)),
                        ))
                    }
                }
                None => Ok((d, name.span())),
            }
        };
    let stray = |pairs: &[(&Option<Spanned<f64>>, &str)], ease: &str| -> Result<(), MotionError> {
        for (f, k) in pairs {
            if let Some(f) = f {
                return Err(loc.at(
                    f.span(),
                    key(k),
                    format!("does not apply to ease = \"{ease}\""),
                ));
            }
        }
        Ok(())
    };
    let e = match name.get_ref().as_str() {
        "linear" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "linear",
            )?;
            AnyEase::Linear
        }
        "sine" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "sine",
            )?;
            AnyEase::Sine
        }
        "cubic" => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                "cubic",
            )?;
            AnyEase::Cubic
        }
        "piecewise-sine" => {
            stray(&[(&m.t1, "t1"), (&m.t2, "t2")], "piecewise-sine")?;
            let (k1, _) = unit(&m.k1, "k1", 0.25)?;
            let (k2, s2) = unit(&m.k2, "k2", 0.75)?;
            if k1 > k2 {
                return Err(loc.at(
                    m.k1.as_ref().map_or(s2, Spanned::span),
                    key("k1"),
                    format!(
                        "= {} must not exceed k2 = {}",
                        plain_number(k1),
                        plain_number(k2)
                    ),
                ));
            }
            AnyEase::PiecewiseSine(
                servoease::PiecewiseSine::new(k1, k2)
                    .map_err(|e| loc.at(name.span(), key("ease"), e.to_string()))?,
            )
        }
        "const-accel" => {
            stray(&[(&m.k1, "k1"), (&m.k2, "k2")], "const-accel")?;
            let (t1, _) = unit(&m.t1, "t1", 0.25)?;
            let (t2, s2) = unit(&m.t2, "t2", 0.75)?;
            if t1 > t2 {
                return Err(loc.at(
                    m.t1.as_ref().map_or(s2, Spanned::span),
                    key("t1"),
                    format!(
                        "= {} must not exceed t2 = {}",
                        plain_number(t1),
                        plain_number(t2)
                    ),
                ));
            }
            AnyEase::ConstAccel(
                servoease::ConstAccel::new(t1, t2)
                    .map_err(|e| loc.at(name.span(), key("ease"), e.to_string()))?,
            )
        }
        kind @ ("keyed" | "velocity") => {
            stray(
                &[(&m.k1, "k1"), (&m.k2, "k2"), (&m.t1, "t1"), (&m.t2, "t2")],
                kind,
            )?;
            // In an orientation move `keys` are the orientation keys, so the
            // ease's keys go in `ease_keys` there (accepted everywhere).
            let ekeys = m.ease_keys.as_ref().or(if m.orientation.is_none() {
                m.keys.as_ref()
            } else {
                None
            });
            let keys = ekeys.ok_or_else(|| {
                loc.at(
                    name.span(),
                    key("keys"),
                    format!(
                        "missing: ease = \"{kind}\" needs keys = [[t, {}], …]",
                        if kind == "keyed" { "s" } else { "v" }
                    ),
                )
            })?;
            let mut pairs = Vec::new();
            for (j, k) in keys.get_ref().iter().enumerate() {
                match k.as_slice() {
                    [a, b] => pairs.push([*a, *b]),
                    _ => {
                        return Err(loc.at(
                            keys.span(),
                            format!("moves[{i}].keys[{j}]"),
                            format!(
                                "has {} numbers: each key is [t, {}]",
                                k.len(),
                                if kind == "keyed" { "s" } else { "v" }
                            ),
                        ));
                    }
                }
            }
            let why = |e: servoease::Error| -> String {
                match e {
                    servoease::Error::TooManyKeys => "more than 16 keys".into(),
                    servoease::Error::TooFewKeys => "needs at least 2 keys".into(),
                    servoease::Error::KeysOutOfOrder => {
                        "t must increase strictly from key to key".into()
                    }
                    servoease::Error::KeyOutOfRange if kind == "keyed" => {
                        "every t and s must be between 0 and 1".into()
                    }
                    servoease::Error::KeyOutOfRange => {
                        "t must be between 0 and 1, the first key at t = 0 and the last at t = 1"
                            .into()
                    }
                    servoease::Error::ZeroDistance => {
                        "the velocities cover no distance (their signed area must be positive)"
                            .into()
                    }
                    other => other.to_string(),
                }
            };
            if kind == "keyed" {
                let keyed = servoease::Keyed::new(&pairs)
                    .map_err(|e| loc.at(keys.span(), key("keys"), why(e)))?;
                // A move runs from where the axes are to its `to`: the keys
                // must too, or the first frame jumps or the move stops short.
                let near = |a: f64, b: f64| (a - b).abs() <= 1e-9;
                let (first, last) = (pairs.first().copied(), pairs.last().copied());
                if let (Some([t0, s0]), Some([t1, s1])) = (first, last)
                    && !(near(t0, 0.0) && near(s0, 0.0) && near(t1, 1.0) && near(s1, 1.0))
                {
                    return Err(loc.at(
                        keys.span(),
                        key("keys"),
                        format!(
                            "must start at [0, 0] and end at [1, 1] (the move starts where the axes are and ends at its `to`); they run from [{}, {}] to [{}, {}]",
                            plain_number(t0), plain_number(s0), plain_number(t1), plain_number(s1)
                        ),
                    ));
                }
                AnyEase::Keyed(keyed)
            } else {
                AnyEase::Velocity(
                    servoease::VelocityCurve::new(&pairs)
                        .map_err(|e| loc.at(keys.span(), key("keys"), why(e)))?,
                )
            }
        }
        other => {
            return Err(loc.at(name.span(), key("ease"), format!("\"{other}\" is not one of linear, sine, piecewise-sine, cubic, const-accel, keyed, velocity")));
        }
    };
    if !matches!(name.get_ref().as_str(), "keyed" | "velocity") {
        let stray_keys = m.ease_keys.as_ref().map(|k| (k, "ease_keys")).or(m
            .keys
            .as_ref()
            .filter(|_| m.orientation.is_none())
            .map(|k| (k, "keys")));
        if let Some((k, which)) = stray_keys {
            return Err(loc.at(
                k.span(),
                key(which),
                format!("does not apply to ease = \"{}\"", name.get_ref()),
            ));
        }
    }
    Ok(Some(e))
}
