//! One `[[axis]]`, validated: its name, channel, limits and the map to its
//! controller's units.

use crate::error::{Locator, MotionError, plain_number};
use crate::protocol::Protocol;
use crate::schema::RawAxis;
use servoease::Calibration;
use toml::Spanned;

/// One axis, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Name.
    pub name: String,
    /// Channel or servo ID.
    pub channel: u8,
    /// User-unit limits.
    pub min: f64,
    /// User-unit limits.
    pub max: f64,
    /// Controller units at `min`.
    pub out_min: i32,
    /// Controller units at `max`.
    pub out_max: i32,
    /// Controller units added to every value (`offset`).
    pub offset: i32,
    /// Start position.
    pub home: f64,
    /// Velocity limit, units/s.
    pub max_velocity: Option<f64>,
    /// Acceleration limit, units/s².
    pub max_acceleration: Option<f64>,
    /// Jerk limit, units/s³: moves without a duration are S-curves.
    pub max_jerk: Option<f64>,
    /// Torque limit, percent of the servo's maximum, set before the first
    /// setpoint (`max_torque`: a gripper that must not crush or burn
    /// out); `None`: the servo's own.
    pub max_torque: Option<f64>,
    /// What the axis's numbers are in (`unit`): for ROS 2, which speaks
    /// radians and meters.
    pub unit: Unit,
    /// The map to controller units.
    pub calibration: Calibration<f64>,
    /// Which of the file's controllers drives it (index).
    pub controller: usize,
}

impl Axis {
    /// Axis units one controller unit stands for (the calibration's slope,
    /// unsigned), to express a difference in controller units in axis
    /// units.
    pub fn units_per_step(&self) -> f64 {
        let (lo, hi) = self.calibration.out_range();
        (self.max - self.min) / f64::from((hi - lo).unsigned_abs().max(1))
    }
}

fn finite(loc: &Locator<'_>, v: &Spanned<f64>, key: &str) -> Result<f64, MotionError> {
    let x = *v.get_ref();
    if x.is_finite() {
        Ok(x)
    } else {
        Err(loc.at(v.span(), key, format!("= {x} must be a finite number")))
    }
}

/// An axis's unit (`unit = "deg"`): what ROS 2's radians and meters are
/// converted from and to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Unit {
    /// Degrees (the default).
    #[default]
    Deg,
    /// Radians.
    Rad,
    /// Millimeters.
    Mm,
    /// Meters.
    M,
}

impl Unit {
    /// `deg`, `rad`, `mm` or `m`.
    pub fn parse(s: &str) -> Option<Unit> {
        match s {
            "deg" => Some(Unit::Deg),
            "rad" => Some(Unit::Rad),
            "mm" => Some(Unit::Mm),
            "m" => Some(Unit::M),
            _ => None,
        }
    }

    /// Axis units per SI unit (radian or meter): 180/π for degrees, 1000
    /// for millimeters.
    pub fn per_si(self) -> f64 {
        match self {
            Unit::Deg => 180.0 / std::f64::consts::PI,
            Unit::Mm => 1000.0,
            Unit::Rad | Unit::M => 1.0,
        }
    }

    /// Whether the axis is linear (a prismatic joint), not angular.
    pub fn linear(self) -> bool {
        matches!(self, Unit::Mm | Unit::M)
    }
}

/// Validates `axis[i]` for the controller `c` (index `ci`).
pub(crate) fn axis(
    loc: &Locator<'_>,
    i: usize,
    a: &RawAxis,
    c: &dyn Protocol,
    ci: usize,
) -> Result<Axis, MotionError> {
    let key = |k: &str| format!("axis[{i}].{k}");
    let name = a.name.get_ref().trim().to_string();
    let valid_name = !name.is_empty()
        && name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
        && name != "t";
    if !valid_name {
        return Err(loc.at(
            a.name.span(),
            key("name"),
            format!("\"{name}\" must be letters, digits, '_' or '-' (and not \"t\")"),
        ));
    }
    let ch = *a.channel.get_ref();
    let info = c.info();
    let max_ch = info.max_channel;
    let channel = u8::try_from(ch)
        .ok()
        .filter(|&v| v <= max_ch)
        .ok_or_else(|| {
            loc.at(
                a.channel.span(),
                key("channel"),
                format!("= {ch} must be 0-{max_ch} for {}", info.name),
            )
        })?;
    let (min, max) = (
        finite(loc, &a.min, &key("min"))?,
        finite(loc, &a.max, &key("max"))?,
    );
    if min >= max {
        return Err(loc.at(
            a.max.span(),
            key("max"),
            format!(
                "= {} must be above min = {}",
                plain_number(max),
                plain_number(min)
            ),
        ));
    }
    let (dmin, dmax) = c.default_out();
    let int = |v: &Option<Spanned<i64>>, k: &str, d: i32| -> Result<i32, MotionError> {
        match v {
            Some(s) => i32::try_from(*s.get_ref()).map_err(|_| {
                loc.at(
                    s.span(),
                    key(k),
                    format!("= {} is out of range", s.get_ref()),
                )
            }),
            None => Ok(d),
        }
    };
    let out_min = int(&a.out_min, "out_min", dmin)?;
    let out_max = int(&a.out_max, "out_max", dmax)?;
    let offset = int(&a.offset, "offset", 0)?;
    if out_min == out_max {
        return Err(loc.at(
            a.out_max.as_ref().map_or(a.name.span(), Spanned::span),
            key("out_max"),
            format!("= {out_max} equals out_min: the axis would not move"),
        ));
    }
    let (lo, hi) = (out_min.min(out_max), out_min.max(out_max));
    let (plo, phi) = c.out_limits();
    if lo < plo || hi > phi {
        let span = a
            .out_min
            .as_ref()
            .filter(|_| lo < plo)
            .or(a.out_max.as_ref())
            .map_or(a.name.span(), Spanned::span);
        return Err(loc.at(
            span,
            key(if lo < plo { "out_min" } else { "out_max" }),
            format!("{lo}..{hi} leaves the {} range {plo}..{phi}", info.name),
        ));
    }
    let home = match &a.home {
        Some(h) => {
            let v = finite(loc, h, &key("home"))?;
            if v < min || v > max {
                return Err(loc.at(
                    h.span(),
                    key("home"),
                    format!(
                        "= {} is outside min..max = {}..{}",
                        plain_number(v),
                        plain_number(min),
                        plain_number(max)
                    ),
                ));
            }
            v
        }
        None => (min + max) / 2.0,
    };
    let positive = |v: &Option<Spanned<f64>>, k: &str| -> Result<Option<f64>, MotionError> {
        match v {
            Some(s) => {
                let x = *s.get_ref();
                if x.is_finite() && x > 0.0 {
                    Ok(Some(x))
                } else {
                    Err(loc.at(
                        s.span(),
                        key(k),
                        format!("= {} must be a positive number", plain_number(x)),
                    ))
                }
            }
            None => Ok(None),
        }
    };
    let max_velocity = positive(&a.max_velocity, "max_velocity")?;
    let max_acceleration = positive(&a.max_acceleration, "max_acceleration")?;
    let max_jerk = positive(&a.max_jerk, "max_jerk")?;
    if let (Some(j), None) = (&a.max_jerk, max_acceleration) {
        return Err(loc.at(
            j.span(),
            key("max_jerk"),
            "needs max_acceleration too: an S-curve ramps the acceleration up to its limit",
        ));
    }
    let max_torque = match &a.max_torque {
        Some(s) => {
            let x = *s.get_ref();
            if !(x.is_finite() && x > 0.0 && x <= 100.0) {
                return Err(loc.at(
                    s.span(),
                    key("max_torque"),
                    format!(
                        "= {} must be a percentage of the servo's maximum torque, above 0 and at most 100",
                        plain_number(x)
                    ),
                ));
            }
            if c.torque_limit(&[(channel, x)], &mut Vec::new()).is_none() {
                return Err(loc.at(
                    s.span(),
                    key("max_torque"),
                    format!(
                        "{} has no torque limit to set (Feetech STS servos and Dynamixel X series do)",
                        info.name
                    ),
                ));
            }
            Some(x)
        }
        None => None,
    };
    let unit = match &a.unit {
        Some(u) => Unit::parse(u.get_ref()).ok_or_else(|| {
            loc.at(
                u.span(),
                key("unit"),
                format!(
                    "\"{}\" is not a unit: give \"deg\" (the default), \"rad\", \"mm\" or \"m\"",
                    u.get_ref()
                ),
            )
        })?,
        None => Unit::Deg,
    };
    // Calibrate to the protocol's own unit (Maestro: quarter-µs), so that
    // rounding is to it.
    let scale = c.scale();
    let calibration = Calibration::new(min, max, out_min * scale, out_max * scale)
        .map_err(|e| loc.at(a.name.span(), key("min"), e.to_string()))?
        .with_offset(offset * scale);
    Ok(Axis {
        name,
        channel,
        min,
        max,
        out_min,
        out_max,
        offset,
        home,
        max_velocity,
        max_acceleration,
        max_jerk,
        max_torque,
        unit,
        calibration,
        controller: ci,
    })
}
