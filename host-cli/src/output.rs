//! `servoease plan` output: CSV or JSON rows streamed as they are
//! computed, and plots.

use crate::motion::Motion;
use anyhow::{Context, Result, anyhow};
use servoease::Profile;
use std::io::Write;
use std::path::Path;

/// Output format of `plan`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// `t,<axis>,…` with a header.
    Csv,
    /// A JSON array of objects `{"t": …, "<axis>": …}`.
    Json,
}

/// Setpoints of one axis outside its `min`..`max` (a path that overshoots
/// its points): how many, and the farthest.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outside {
    /// Setpoints past a limit.
    pub count: u64,
    /// The farthest of them, and the limit it passed.
    pub worst: Option<(f64, f64)>,
}

/// What [`write()`] wrote: rows, and per axis the setpoints outside its
/// limits (which `stream` clamps).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Written {
    /// Rows written.
    pub rows: u64,
    /// Per axis, in the file's order.
    pub outside: Vec<Outside>,
}

impl Written {
    /// The warning `plan` prints, as `stream` counts them (`clamped: N
    /// setpoints`): `None` when every setpoint is within its axis's limits.
    pub fn warning(&self, motion: &Motion) -> Option<String> {
        let total: u64 = self.outside.iter().map(|o| o.count).sum();
        if total == 0 {
            return None;
        }
        let num = crate::error::rounded_number;
        let axes: Vec<String> = motion
            .axes
            .iter()
            .zip(&self.outside)
            .filter_map(|(a, o)| {
                let (v, lim) = o.worst?;
                let which = if v > lim { "max" } else { "min" };
                Some(format!(
                    "{} {} of them (to {}, {which} {})",
                    a.name,
                    o.count,
                    num(v),
                    num(lim)
                ))
            })
            .collect();
        Some(format!(
            "servoease: warning: {total} setpoints outside their axis's limits, which stream clamps: {}",
            axes.join("; ")
        ))
    }
}

/// The time of row `k` at `rate_hz`: `k / rate_hz` where the sample is on
/// the grid (printed as the shortest decimal that reads back, `0.036`,
/// not the sum `0.036000000000000004`), else the sample's own (the exact
/// end).
pub fn row_time(k: usize, rate_hz: f64, t: f64) -> f64 {
    let on_grid = k as f64 / rate_hz;
    if (on_grid - t).abs() <= 1e-9 * t.abs().max(1.0) {
        on_grid
    } else {
        t
    }
}

/// Writes every setpoint of `motion` at `rate_hz` to `out`, row by row (memory
/// does not grow with the motion's length). With `derivatives`, adds
/// `<axis>_vel` and `<axis>_acc` after the positions. Returns the rows
/// written and the setpoints outside their axes' limits.
///
/// # Errors
/// I/O errors (a closed pipe among them, which the caller may treat as the
/// end).
pub fn write(
    motion: &Motion,
    rate_hz: f64,
    format: Format,
    derivatives: bool,
    out: &mut dyn Write,
) -> Result<Written> {
    let mut outside = vec![Outside::default(); motion.axes.len()];
    let mut check = |s: &[servoease::Sample<f64>]| {
        for ((o, a), x) in outside.iter_mut().zip(&motion.axes).zip(s) {
            let (lo, hi) = (a.min.min(a.max), a.max.max(a.min));
            let past = if x.pos > hi + 1e-9 {
                Some(hi)
            } else if x.pos < lo - 1e-9 {
                Some(lo)
            } else {
                None
            };
            if let Some(lim) = past {
                o.count += 1;
                if o.worst
                    .is_none_or(|(w, l)| (x.pos - lim).abs() > (w - l).abs())
                {
                    o.worst = Some((x.pos, lim));
                }
            }
        }
    };
    let names: Vec<&str> = motion.axes.iter().map(|a| a.name.as_str()).collect();
    let samples = motion
        .plan
        .samples(rate_hz)
        .map_err(|e| anyhow!("sampling at {rate_hz} Hz: {e}"))?;
    let mut rows = 0u64;
    match format {
        Format::Csv => {
            let mut header = String::from("t");
            for n in &names {
                header.push(',');
                header.push_str(n);
            }
            if derivatives {
                for n in &names {
                    header.push_str(&format!(",{n}_vel"));
                }
                for n in &names {
                    header.push_str(&format!(",{n}_acc"));
                }
            }
            writeln!(out, "{header}")?;
            let mut line = String::new();
            for (k, (t, s)) in samples.enumerate() {
                check(&s);
                line.clear();
                line.push_str(&row_time(k, rate_hz, t).to_string());
                for x in &s {
                    line.push(',');
                    line.push_str(&x.pos.to_string());
                }
                if derivatives {
                    for x in &s {
                        line.push(',');
                        line.push_str(&x.vel.to_string());
                    }
                    for x in &s {
                        line.push(',');
                        line.push_str(&x.acc.to_string());
                    }
                }
                writeln!(out, "{line}")?;
                rows += 1;
            }
        }
        Format::Json => {
            writeln!(out, "[")?;
            // Keys in the README's order, the CSV's columns: t, each axis in
            // file order, then their velocities and accelerations (a JSON
            // map would sort them).
            let q = |k: String| serde_json::Value::from(k).to_string();
            let mut keys: Vec<String> = names.iter().map(|n| q((*n).to_string())).collect();
            if derivatives {
                keys.extend(names.iter().map(|n| q(format!("{n}_vel"))));
                keys.extend(names.iter().map(|n| q(format!("{n}_acc"))));
            }
            let mut line = String::new();
            let mut values = Vec::with_capacity(keys.len());
            for (k, (t, s)) in samples.enumerate() {
                check(&s);
                let t = row_time(k, rate_hz, t);
                values.clear();
                values.extend(s.iter().map(|x| x.pos));
                if derivatives {
                    values.extend(s.iter().map(|x| x.vel));
                    values.extend(s.iter().map(|x| x.acc));
                }
                line.clear();
                line.push_str(if k == 0 { "{\"t\":" } else { ",\n{\"t\":" });
                line.push_str(&serde_json::Value::from(t).to_string());
                for (key, &v) in keys.iter().zip(&values) {
                    line.push(',');
                    line.push_str(key);
                    line.push(':');
                    line.push_str(&serde_json::Value::from(v).to_string());
                }
                line.push('}');
                out.write_all(line.as_bytes())?;
                rows += 1;
            }
            writeln!(out, "\n]")?;
        }
    }
    out.flush()?;
    Ok(Written { rows, outside })
}

/// Checks, before any work, that `path` can be written as `what` (e.g.
/// "-o", "--log"): not a folder, in a folder that exists, writable. A file
/// that is not there yet is not left behind.
///
/// # Errors
/// A message naming the option, the path and what is wrong with it.
pub fn writable(path: &Path, what: &str) -> Result<()> {
    let shown = path.display();
    if path.is_dir() {
        return Err(anyhow!("{what} {shown}: is a folder; give a file name"));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(anyhow!(
            "{what} {shown}: the folder {} does not exist",
            parent.display()
        ));
    }
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(|e| anyhow!("{what} {shown}: cannot be written: {e}"))?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// Checks a `--plot` path before any work: `.svg` or `.png`, writable.
///
/// # Errors
/// As [`writable`], or for another extension.
pub fn plottable(path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("svg" | "png")) {
        return Err(anyhow!(
            "--plot {}: the file must end in .svg or .png",
            path.display()
        ));
    }
    writable(path, "--plot")
}

/// Plots position, velocity and acceleration of every axis against time
/// into `path` (`.svg` or `.png`). At most 4000 points per curve.
///
/// # Errors
/// For an unknown extension or a drawing error.
pub fn plot(motion: &Motion, path: &Path) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => {
            crate::plot::register_font()?;
            let root = plotters::prelude::SVGBackend::new(path, (1000, 900));
            draw(motion, root).with_context(|| format!("plotting to {}", path.display()))
        }
        Some("png") => {
            crate::plot::register_font()?;
            let root = plotters::prelude::BitMapBackend::new(path, (1000, 900));
            draw(motion, root).with_context(|| format!("plotting to {}", path.display()))
        }
        _ => Err(anyhow!(
            "--plot {}: the file must end in .svg or .png",
            path.display()
        )),
    }
}

/// The legend's column, pixels.
const LEGEND: i32 = 110;

fn draw<B: plotters::prelude::DrawingBackend>(motion: &Motion, backend: B) -> Result<()>
where
    B::ErrorType: 'static,
{
    use plotters::prelude::*;
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let panels = root.split_evenly((3, 1));
    let n = 4000usize;
    let dur = motion.plan.duration();
    let mut data: Vec<Vec<[f64; 3]>> = vec![Vec::with_capacity(n + 1); motion.axes.len()];
    let mut buf = vec![servoease::Sample::default(); motion.axes.len()];
    let mut times = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = dur * k as f64 / n as f64;
        motion.plan.eval_into(t, &mut buf);
        times.push(t);
        for (d, s) in data.iter_mut().zip(&buf) {
            d.push([s.pos, s.vel, s.acc]);
        }
    }
    let titles = ["position", "velocity (/s)", "acceleration (/s²)"];
    for (q, (area, title)) in panels.iter().zip(titles).enumerate() {
        let (lo, hi) = data
            .iter()
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v[q]), hi.max(v[q]))
            });
        let pad = ((hi - lo) * 0.05).max(1e-9);
        // The legend goes in a column of its own on the right, outside the
        // data (inside, it covered the end of every trace).
        let (w, _) = area.dim_in_pixel();
        let legend_x = i32::try_from(w).unwrap_or(1000) - LEGEND;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(8)
            .margin_right(LEGEND + 8)
            .x_label_area_size(28)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..dur.max(1e-9), (lo - pad)..(hi + pad))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, (a, d)) in motion.axes.iter().zip(&data).enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    times.iter().zip(d).map(|(&t, v)| (t, v[q])),
                    color.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?;
            let y = 40 + 20 * i32::try_from(i).unwrap_or(0);
            area.draw(&PathElement::new(
                vec![(legend_x, y), (legend_x + 16, y)],
                color.stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e}"))?;
            area.draw(&Text::new(
                a.name.clone(),
                (legend_x + 22, y - 7),
                ("sans-serif", 14),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        }
    }
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}
