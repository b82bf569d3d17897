//! Motion files in two stages: the serde shapes of [`crate::schema`], then
//! validated here (rate, controllers, axes) and planned by [`crate::plan`]
//! one move at a time; every error names the file, line, column and key.

use crate::axis::{Axis, axis};
use crate::error::{Locator, MotionError, found, from_toml, plain_number};
use crate::moves;
use crate::plan::{self, Plan};
use crate::protocol::{self, Info, Options, Protocol};
use crate::schema::{
    MAX_MOVES, RawAxis, RawFile, RawMove, RawMoves, max_moves_exceeded, move_chunks,
};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Most axes a motion file may have.
pub const MAX_AXES: usize = plan::MAX_AXES;

/// One controller of a motion file, validated: its name, its protocol with
/// the options the file gave it, and its baud rate.
#[derive(Debug)]
pub struct Controller {
    /// Its name (`name = …`, or the protocol's name when the file has one
    /// `[controller]` table without a name).
    pub name: String,
    /// The protocol, configured.
    pub protocol: Box<dyn Protocol>,
    /// Baud rate.
    pub baud: u32,
}

impl Controller {
    /// The protocol's facts.
    pub fn info(&self) -> &'static Info {
        self.protocol.info()
    }
}

/// A validated motion file.
pub struct Motion {
    /// Where it came from.
    pub file: PathBuf,
    /// Setpoint rate.
    pub rate_hz: f64,
    /// Controllers in file order.
    pub controllers: Vec<Controller>,
    /// Axes in file order (each names its controller by index).
    pub axes: Vec<Axis>,
    /// The planned motion.
    pub plan: Plan,
}

impl Motion {
    /// The axes of controller `c`: their indices in [`Motion::axes`] and
    /// the axes.
    pub fn axes_of(&self, c: usize) -> impl Iterator<Item = (usize, &Axis)> {
        self.axes
            .iter()
            .enumerate()
            .filter(move |(_, a)| a.controller == c)
    }
}

/// Reads and validates a motion file.
///
/// # Errors
/// A [`MotionError`] for anything wrong with it (I/O errors included).
pub fn load(file: &Path) -> Result<Motion, MotionError> {
    load_with(file, true)
}

/// As [`load`], for a file that may have no moves (its axes and
/// controllers are what `follow` needs).
///
/// # Errors
/// A [`MotionError`].
pub fn load_axes(file: &Path) -> Result<Motion, MotionError> {
    load_with(file, false)
}

fn load_with(file: &Path, need_moves: bool) -> Result<Motion, MotionError> {
    let fail = |line, column, message: String| MotionError {
        file: file.to_path_buf(),
        line,
        column,
        key: String::new(),
        message,
    };
    let bytes = std::fs::read(file).map_err(|e| fail(0, 0, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let good = e
            .as_bytes()
            .get(..e.utf8_error().valid_up_to())
            .unwrap_or(&[]);
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let last = good.rsplit(|&b| b == b'\n').next().unwrap_or(&[]);
        let column = String::from_utf8_lossy(last).chars().count() + 1;
        fail(
            line,
            column,
            "is not UTF-8 text here: a motion file is TOML, which is UTF-8 (save it as UTF-8)"
                .into(),
        )
    })?;
    parse_with(file, &text, need_moves)
}

/// Parses and validates motion-file text (`file` is only for messages).
///
/// Memory: the text is read one `[[move]]` at a time when everything after
/// the first move is moves (the usual layout), so a parsed move lives only
/// until it is planned.
///
/// # Errors
/// A [`MotionError`].
pub fn parse(file: &Path, text: &str) -> Result<Motion, MotionError> {
    parse_with(file, text, true)
}

/// As [`parse`], for a file whose moves are not played ([`load_axes`]).
///
/// # Errors
/// A [`MotionError`].
pub fn parse_axes(file: &Path, text: &str) -> Result<Motion, MotionError> {
    parse_with(file, text, false)
}

fn parse_with(file: &Path, text: &str, need_moves: bool) -> Result<Motion, MotionError> {
    let loc = Locator::new(file, text);
    let chunks = move_chunks(text);
    let head = match &chunks {
        Some(c) => c.first().and_then(|r| text.get(r.clone())).unwrap_or(""),
        None => text,
    };
    let raw: RawFile = from_toml(&loc, head, 0)?;
    let rate = raw.rate_hz.as_ref().ok_or_else(|| {
        loc.nowhere(
            "rate_hz",
            "missing: the setpoint rate in Hz, e.g. rate_hz = 100",
        )
    })?;
    let rate_hz = *rate.get_ref();
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0) {
        return Err(loc.at(
            rate.span(),
            "rate_hz",
            format!(
                "= {} must be above 0 and at most 10000",
                plain_number(rate_hz)
            ),
        ));
    }

    let controllers = controllers(&loc, raw.controller.as_ref())?;

    if raw.axis.is_empty() {
        return Err(loc.nowhere("axis", "no [[axis]] tables: at least one axis is needed"));
    }
    if raw.axis.len() > MAX_AXES {
        return Err(loc.at(
            raw.axis.get(MAX_AXES).map_or(0..0, Spanned::span),
            "axis",
            format!("{} axes: at most {MAX_AXES}", raw.axis.len()),
        ));
    }
    let mut axes: Vec<Axis> = Vec::new();
    for (i, a) in raw.axis.iter().enumerate() {
        let ci = controller_of(&loc, i, a.get_ref(), &controllers)?;
        let c = controllers
            .get(ci)
            .map(|c| c.protocol.as_ref())
            .ok_or_else(|| loc.nowhere(format!("axis[{i}].controller"), "no such controller"))?;
        let ax = axis(&loc, i, a.get_ref(), c, ci)?;
        if let Some(j) = axes.iter().position(|b| b.name == ax.name) {
            return Err(loc.at(
                a.get_ref().name.span(),
                format!("axis[{i}].name"),
                format!("\"{}\" is already the name of axis[{j}]", ax.name),
            ));
        }
        if let Some(j) = axes
            .iter()
            .position(|b| b.channel == ax.channel && b.controller == ax.controller)
        {
            return Err(loc.at(
                a.get_ref().channel.span(),
                format!("axis[{i}].channel"),
                format!(
                    "= {} is already used by axis[{j}] ({})",
                    ax.channel,
                    axes.get(j).map_or("", |b| b.name.as_str())
                ),
            ));
        }
        axes.push(ax);
    }
    if let Some(n) = max_moves_exceeded(text, chunks.as_deref()) {
        return Err(loc.nowhere(
            "moves",
            format!("{n} moves: a motion file may have at most {MAX_MOVES} (split it into several files)"),
        ));
    }
    let moves: Box<dyn Iterator<Item = Result<Spanned<RawMove>, MotionError>>> =
        match chunks {
            None => Box::new(raw.moves.into_iter().map(Ok)),
            Some(c) => Box::new(raw.moves.into_iter().map(Ok).chain(
                c.into_iter().skip(1).flat_map(|r| {
                    let at = r.start;
                    let parsed: Result<RawMoves, MotionError> =
                        from_toml(&loc, text.get(r).unwrap_or(""), at);
                    let v: Vec<_> = match parsed {
                        Ok(m) => m
                            .moves
                            .into_iter()
                            .map(|m| {
                                let span = m.span();
                                Ok(Spanned::new(
                                    span.start + at..span.end + at,
                                    m.into_inner().shifted(at),
                                ))
                            })
                            .collect(),
                        Err(e) => vec![Err(e)],
                    };
                    v
                }),
            )),
        };
    // Stage two for the moves: each validated on its own into a spec, which
    // is all the planner sees.
    let specs = moves
        .enumerate()
        .map(|(i, m)| m.and_then(|m| moves::spec(&loc, i, &m, &axes)));
    let plan = plan::build(&loc, &axes, specs, need_moves, rate_hz)?;
    Ok(Motion {
        file: file.to_path_buf(),
        rate_hz,
        controllers,
        axes,
        plan,
    })
}

/// The `[controller]` table, or the `[[controller]]` tables, validated.
fn controllers(
    loc: &Locator<'_>,
    value: Option<&toml::Value>,
) -> Result<Vec<Controller>, MotionError> {
    let missing = || {
        loc.nowhere(
            "controller",
            "missing: a [controller] table with a protocol (or [[controller]] tables, each with a name)",
        )
    };
    let tables: Vec<(&toml::Table, String, &str, usize)> = match value.ok_or_else(missing)? {
        toml::Value::Table(t) => vec![(t, "controller".to_string(), "[controller]", 0)],
        toml::Value::Array(a) if !a.is_empty() => a
            .iter()
            .enumerate()
            .map(|(k, v)| {
                v.as_table()
                    .map(|t| (t, format!("controller[{k}]"), "[[controller]]", k))
                    .ok_or_else(|| loc.nowhere(format!("controller[{k}]"), "must be a table"))
            })
            .collect::<Result<_, _>>()?,
        _ => return Err(missing()),
    };
    let several = tables.len() > 1;
    let mut out: Vec<Controller> = Vec::new();
    for (t, prefix, header, k) in tables {
        let region = loc.table_region(header, k).unwrap_or(0..0);
        let at = |key: &str, msg: String| {
            loc.at(
                loc.value_span(region.clone(), key),
                format!("{prefix}.{key}"),
                msg,
            )
        };
        let pname = match t.get("protocol") {
            Some(toml::Value::String(s)) => s.as_str(),
            Some(v) => {
                return Err(at(
                    "protocol",
                    format!(
                        "expected text in quotes, one of {}, found {}",
                        protocol::names().join(", "),
                        found(v)
                    ),
                ));
            }
            None => {
                return Err(loc.at(
                    region.start..region.start,
                    format!("{prefix}.protocol"),
                    format!("missing: one of {}", protocol::names().join(", ")),
                ));
            }
        };
        let &protocol::Registered { info, configure } = protocol::find(pname).ok_or_else(|| {
            at(
                "protocol",
                format!("\"{pname}\" is not one of {}", protocol::names().join(", ")),
            )
        })?;
        let name = match t.get("name") {
            Some(toml::Value::String(s)) => {
                let ok = !s.is_empty()
                    && s.chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
                if !ok {
                    return Err(at(
                        "name",
                        format!("\"{s}\" must be letters, digits, '_' or '-'"),
                    ));
                }
                s.clone()
            }
            Some(v) => {
                return Err(at(
                    "name",
                    format!("expected text in quotes, found {}", found(v)),
                ));
            }
            None if several => {
                return Err(loc.at(
                    region.start..region.start,
                    format!("{prefix}.name"),
                    "missing: with several [[controller]] tables each needs a name, for the axes to name it",
                ));
            }
            None => info.name.to_string(),
        };
        if let Some(j) = out.iter().position(|c| c.name == name) {
            return Err(at(
                "name",
                format!("\"{name}\" is already the name of controller[{j}]"),
            ));
        }
        let baud = match t.get("baud") {
            Some(toml::Value::Integer(b)) => info.check_baud(*b).map_err(|m| at("baud", m))?,
            Some(v) => {
                return Err(at(
                    "baud",
                    format!("expected a whole number, found {}", found(v)),
                ));
            }
            None => info.default_baud,
        };
        let mut opts = Options::new(loc, t, region.clone(), prefix.clone(), info.name);
        let protocol = configure(&mut opts)?;
        opts.finish()?;
        out.push(Controller {
            name,
            protocol,
            baud,
        });
    }
    Ok(out)
}

/// Which controller `axis[i]` belongs to: the one it names, or the only one.
fn controller_of(
    loc: &Locator<'_>,
    i: usize,
    a: &RawAxis,
    controllers: &[Controller],
) -> Result<usize, MotionError> {
    let names: Vec<&str> = controllers.iter().map(|c| c.name.as_str()).collect();
    match &a.controller {
        Some(n) => controllers
            .iter()
            .position(|c| c.name == *n.get_ref())
            .ok_or_else(|| {
                loc.at(
                    n.span(),
                    format!("axis[{i}].controller"),
                    format!(
                        "\"{}\" is not a controller of this file ({})",
                        n.get_ref(),
                        names.join(", ")
                    ),
                )
            }),
        None if controllers.len() == 1 => Ok(0),
        None => Err(loc.at(
            a.name.span(),
            format!("axis[{i}].controller"),
            format!(
                "missing: the file has several controllers ({}); name the one this axis is on",
                names.join(", ")
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Locator;
    use crate::schema::{RawFile, move_chunks};
    use servoease::Profile;

    const HEAD: &str = "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"pan\"\nchannel = 0\nmin = -90.0\nmax = 90.0\n";

    fn rows(m: &Motion) -> Vec<Vec<f64>> {
        m.plan
            .samples(m.rate_hz)
            .unwrap()
            .map(|(t, s)| std::iter::once(t).chain(s.iter().map(|x| x.pos)).collect())
            .collect()
    }

    #[test]
    fn reading_move_by_move_plans_what_reading_the_whole_document_does() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions");
        let mut n = 0;
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(move_chunks(&text).is_some(), "{}", p.display());
            let chunked = parse(&p, &text).unwrap();
            // A table header after the moves makes the whole document be
            // read as one: the same plan must come out.
            let whole_text = format!("{text}\n[whole]\n");
            assert!(move_chunks(&whole_text).is_none());
            let whole = parse(&p, &whole_text);
            // `[whole]` is not a key of a motion file: refused, located.
            let err = whole.err().unwrap();
            assert!(err.message.contains("unknown field `whole`"), "{err}");
            let whole = {
                let raw: RawFile = toml::from_str(&text).unwrap();
                let loc = Locator::new(&p, &text);
                let axes: Vec<Axis> = raw
                    .axis
                    .iter()
                    .enumerate()
                    .map(|(i, a)| {
                        let ci = chunked.axes[i].controller;
                        axis(
                            &loc,
                            i,
                            a.get_ref(),
                            chunked.controllers[ci].protocol.as_ref(),
                            ci,
                        )
                        .unwrap()
                    })
                    .collect();
                let specs = raw
                    .moves
                    .iter()
                    .enumerate()
                    .map(|(i, m)| crate::moves::spec(&loc, i, m, &axes));
                plan::build(&loc, &axes, specs, true, 100.0).unwrap()
            };
            if chunked.plan.duration() < 60.0 {
                let a = rows(&chunked);
                let b: Vec<Vec<f64>> = whole
                    .samples(chunked.rate_hz)
                    .unwrap()
                    .map(|(t, s)| std::iter::once(t).chain(s.iter().map(|x| x.pos)).collect())
                    .collect();
                assert_eq!(a, b, "{}", p.display());
            }
            n += 1;
        }
        assert!(n >= 4);
    }

    #[test]
    fn an_error_in_a_later_move_is_located_in_the_file() {
        let text = format!(
            "{HEAD}[[move]]\nwait = 1.0\n\n[[move]]\nwait = 1.0\n# a comment\n[[move]]\nto = {{ pan = 10.0 }}\nduration = \"soon\"\n"
        );
        let err = parse(Path::new("m.toml"), &text).err().unwrap();
        let line = text.lines().position(|l| l.contains("soon")).unwrap() + 1;
        assert_eq!((err.line, err.column), (line, 12));
        assert_eq!(err.key, "moves[2].duration");
        assert_eq!(err.message, "expected a number, found the text \"soon\"");
        // A semantic error in a later chunk is located too.
        let text = text.replace("\"soon\"", "-1.0");
        let err = parse(Path::new("m.toml"), &text).err().unwrap();
        assert_eq!((err.line, err.key.as_str()), (line, "moves[2].duration"));
    }

    #[test]
    fn a_quaternion_key_within_rounding_of_unit_length_is_normalized() {
        let text = format!(
            "{HEAD}[[axis]]\nname = \"tilt\"\nchannel = 1\nmin = -90.0\nmax = 90.0\n[[move]]\norientation = \"slerp\"\naxes = [\"pan\", \"tilt\"]\nkeys = [[1.0004, 0.0, 0.0, 0.0], [0.9659, 0.0, 0.2588, 0.0]]\nduration = 1.0\n"
        );
        let m = parse(Path::new("q.toml"), &text).unwrap();
        // The second key: 30° of pitch (cos 15°, sin 15° to 4 digits).
        let end = m.plan.at(m.plan.duration());
        assert!((end[1] - 30.0).abs() < 0.01, "{end:?}");
    }
}
