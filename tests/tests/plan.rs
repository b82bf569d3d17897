//! `servoease plan`: the CSV and JSON it prints, and its plots.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;

const FILE: &str = r#"
rate_hz = 100
[controller]
protocol = "dynamixel"

[[axis]]
name = "x"
channel = 1
min = -100.0
max = 100.0
home = 0.0
max_velocity = 200.0
max_acceleration = 800.0

[[axis]]
name = "y"
channel = 2
min = -100.0
max = 100.0
home = 0.0
# The path below, a piecewise sine over 3 s, is within these limits (over
# 2.5 s it would need 961/s² of x).
max_velocity = 160.0
max_acceleration = 800.0

# Time-optimal: x is the slower axis here (80 at 200/s vs 30 at 160/s).
[[move]]
to = { x = 80.0, y = 30.0 }

[[move]]
wait = 0.25

[[move]]
path = "catmull-rom"
axes = ["x", "y"]
points = [[80.0, 30.0], [40.0, 70.0], [-20.0, 50.0], [-60.0, -40.0], [0.0, -80.0]]
duration = 3.0
ease = "piecewise-sine"
k1 = 0.2
k2 = 0.8
"#;

fn csv_rows(text: &[u8]) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_reader(text);
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn csv_has_every_setpoint_to_the_exact_end_with_consistent_derivatives() {
    let dir = scratch("plan-csv");
    let file = motion(&dir, "m.toml", FILE);
    let out = run(&["plan", file.to_str().unwrap(), "--derivatives"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = csv_rows(&out.stdout);
    assert_eq!(header, ["t", "x", "y", "x_vel", "y_vel", "x_acc", "y_acc"]);
    // First move: x's trapezoid, d/vmax + vmax/amax = 0.4 + 0.25 = 0.65 s.
    let total = 0.65 + 0.25 + 3.0;
    assert_eq!(rows[0], [0.0, 0.0, 0.0, 0.0, 0.0, rows[0][5], rows[0][6]]);
    let last = rows.last().unwrap();
    assert!((last[0] - total).abs() < 1e-12, "ends at {}", last[0]);
    assert_eq!((last[1], last[2]), (0.0, -80.0));
    assert_eq!(
        rows.len(),
        (total * 100.0).floor() as usize + 1 + usize::from((total * 100.0).fract() > 1e-9)
    );
    // Both axes arrive together: at 0.65 s both are at the target.
    let at = |t: f64| rows.iter().find(|r| (r[0] - t).abs() < 1e-9).unwrap();
    assert!((at(0.65)[1] - 80.0).abs() < 1e-9 && (at(0.65)[2] - 30.0).abs() < 1e-9);
    // Limits hold, and velocity is the derivative of position.
    for w in rows.windows(3) {
        let (a, b, c) = (&w[0], &w[1], &w[2]);
        assert!(
            b[3].abs() <= 200.0 * (1.0 + 1e-9) && b[4].abs() <= 100.0 * (1.0 + 1e-6)
                || b[0] >= 0.9 - 1e-9
        );
        let h = c[0] - a[0];
        // Not across a move boundary (0.65 s, 0.9 s), where velocity may jump.
        let across = [0.65, 0.9]
            .iter()
            .any(|&bt| a[0] < bt + 1e-9 && c[0] > bt - 1e-9);
        if (h - 0.02).abs() < 1e-9 && !across {
            for k in 0..2 {
                let num = (c[1 + k] - a[1 + k]) / h;
                // At a switch of acceleration the central difference errs by a·h/8 = 2.
                assert!(
                    (num - b[3 + k]).abs() < 2.5,
                    "t {} axis {k}: {num} vs {}",
                    b[0],
                    b[3 + k]
                );
            }
        }
    }
    // The path at constant speed between its ease's ramps (a fifth of its
    // 3 s at each end, from and to rest): |v| constant within 0.5 %.
    let cruise = |t: f64| t > 0.9 + 0.6 + 0.01 && t < total - 0.6 - 0.01;
    let speeds: Vec<f64> = rows
        .iter()
        .filter(|r| cruise(r[0]))
        .map(|r| r[3].hypot(r[4]))
        .collect();
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    for s in &speeds {
        assert!((s / mean - 1.0).abs() < 0.005, "speed {s} vs mean {mean}");
    }
    // And the positions agree: chord lengths between rows are constant too.
    let path: Vec<&Vec<f64>> = rows.iter().filter(|r| cruise(r[0])).collect();
    let chords: Vec<f64> = path
        .windows(2)
        .map(|w| (w[1][1] - w[0][1]).hypot(w[1][2] - w[0][2]))
        .collect();
    let cm = chords.iter().sum::<f64>() / chords.len() as f64;
    assert!(chords.iter().all(|c| (c / cm - 1.0).abs() < 0.01));
}

#[test]
fn json_rate_output_file_and_plots() {
    let dir = scratch("plan-json");
    let file = motion(&dir, "m.toml", FILE);
    let f = file.to_str().unwrap();
    let csv_out = run(&["plan", f, "--rate", "20"]);
    let (_, rows) = csv_rows(&csv_out.stdout);
    let json_path = dir.join("out.json");
    let svg = dir.join("plot.svg");
    let png = dir.join("plot.png");
    let out = run(&[
        "plan",
        f,
        "--rate",
        "20",
        "--format",
        "json",
        "-o",
        json_path.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    let arr = v.as_array().unwrap();
    assert_eq!(arr.len(), rows.len());
    for (o, r) in arr.iter().zip(&rows) {
        assert_eq!(o["t"].as_f64().unwrap(), r[0]);
        assert_eq!(o["x"].as_f64().unwrap(), r[1]);
        assert_eq!(o["y"].as_f64().unwrap(), r[2]);
    }
    let s = std::fs::read_to_string(&svg).unwrap();
    assert!(
        s.starts_with("<svg")
            && s.contains("position")
            && s.contains("velocity")
            && s.contains("<polyline"),
        "svg"
    );
    if !have(&[font()]) {
        return;
    }
    let out = run(&[
        "plan",
        f,
        "--plot",
        png.to_str().unwrap(),
        "-o",
        dir.join("x.csv").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let out = run(&["plan", f, "--plot", dir.join("p.gif").to_str().unwrap()]);
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("must end in .svg or .png"));
}

#[test]
fn every_example_motion_file_plans() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml")
            || path.to_str().unwrap().contains("hour")
        {
            continue;
        }
        let out = run(&["plan", path.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let (_, rows) = csv_rows(&out.stdout);
        assert!(rows.len() > 10, "{}", path.display());
        // Rows are evenly spaced in time up to the exact end.
        let dt = rows[1][0] - rows[0][0];
        assert!(
            rows.windows(2)
                .all(|w| w[1][0] - w[0][0] <= dt * (1.0 + 1e-9))
        );
        n += 1;
    }
    assert!(n >= 4, "found {n} example files");
}

#[test]
fn a_velocity_step_at_a_move_end_larger_than_one_tick_allows_is_refused() {
    // Issue 30, bug 6: a linear move from rest jumped to 31 °/s in one
    // tick, a keyed ease to 160 °/s, on an axis with max_acceleration =
    // 300, and both were accepted. At 100 Hz one tick allows a step of
    // 300 / 100 = 3 °/s (the closed form): a linear move of 2.9 °/s
    // passes, one of 3.1 °/s does not, at its start (from rest) and, the
    // start allowed, at its end (to rest).
    let dir = scratch("velocity-steps");
    let file = |name: &str, moves: &str| {
        motion(
            &dir,
            name,
            &format!(
                "rate_hz = 100\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"pan\"\nchannel = 0\nmin = -90.0\nmax = 90.0\nhome = 0.0\nmax_velocity = 90.0\nmax_acceleration = 300.0\n{moves}"
            ),
        )
    };
    let plan = |f: &std::path::Path| run(&["plan", f.to_str().unwrap()]);
    // 29 ° in 10 s: 2.9 °/s.
    let slow = file(
        "slow.toml",
        "[[move]]\nto = { pan = 29.0 }\nduration = 10.0\nease = \"linear\"\n",
    );
    let out = plan(&slow);
    assert!(out.status.success(), "{}", stderr(&out));
    // 31 ° in 10 s: 3.1 °/s, from rest.
    let fast = file(
        "fast.toml",
        "[[move]]\nto = { pan = 31.0 }\nduration = 10.0\nease = \"linear\"\n",
    );
    let out = plan(&fast);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(out.stdout.is_empty());
    for want in [
        "fast.toml:",
        "moves[0]: starts with a velocity step on axis \"pan\": from 0/s to 3.1/s",
        "at 100 Hz",
        "allows a step of 3/s",
        "\"sine\"",
        "leave out its duration",
    ] {
        assert!(err.contains(want), "{want:?} in {err}");
    }
    // A keyed ease whose first piece is not flat: it starts moving.
    let keyed = file(
        "keyed.toml",
        "[[move]]\nto = { pan = 60.0 }\nduration = 4.0\nease = \"keyed\"\nkeys = [[0.0, 0.0], [0.2, 0.5], [1.0, 1.0]]\n",
    );
    let err = stderr(&plan(&keyed));
    assert!(
        err.contains("moves[0]: starts with a velocity step"),
        "{err}"
    );
    // Its ends flat (a key of the same value beside each): accepted.
    let flat = file(
        "flat.toml",
        "[[move]]\nto = { pan = 60.0 }\nduration = 4.0\nease = \"keyed\"\nkeys = [[0.0, 0.0], [0.1, 0.0], [0.4, 0.6], [0.9, 1.0], [1.0, 1.0]]\n",
    );
    assert!(plan(&flat).status.success(), "{}", stderr(&plan(&flat)));
    // From rest to moving: a velocity ease rising linearly covers 10 ° in
    // 4 s and ends at 2·10/4 = 5 °/s, a step to rest after it.
    let end = file(
        "end.toml",
        "[[move]]\nto = { pan = 10.0 }\nduration = 4.0\nease = \"velocity\"\nkeys = [[0.0, 0.0], [1.0, 1.0]]\n[[move]]\nwait = 1.0\n",
    );
    let err = stderr(&plan(&end));
    assert!(
        err.contains("moves[0]: ends with a velocity step on axis \"pan\": from 5/s to 0/s"),
        "{err}"
    );
    let cruise = file(
        "cruise.toml",
        "[[move]]\nto = { pan = 1.25 }\nduration = 0.5\nease = \"linear\"\n[[move]]\nto = { pan = 11.25 }\nduration = 4.0\nease = \"linear\"\n",
    );
    // 2.5 °/s from rest, then on at 2.5: allowed; the check is on steps,
    // not on linear moves.
    assert!(plan(&cruise).status.success(), "{}", stderr(&plan(&cruise)));
}

#[test]
fn every_command_an_example_suggests_works_as_written() {
    // Issue 30: dynamixel-arm.toml suggested `--verify` at 100 Hz on
    // 57 600 baud, which the tool refuses. Each `servoease …` (or `cargo
    // run … -- …`) line in an example's comments is run from the
    // checkout's root, its ports swapped for a target that needs no
    // hardware: `--sim` with `--verify` or on the link (`--qemu`, which
    // the onboard tests boot), `--dry-run` otherwise; a `--plot` goes to a
    // scratch folder. Each must exit 0.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out_dir = scratch("example-commands");
    let mut ran = 0;
    for entry in std::fs::read_dir(root.join("examples/motions")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            let Some(cmd) = line.strip_prefix('#').map(str::trim) else {
                continue;
            };
            let args = if let Some(rest) = cmd.strip_prefix("servoease ") {
                rest
            } else if let Some((_, rest)) = cmd.split_once("-p servoease-cli -- ") {
                rest
            } else {
                continue;
            };
            let words: Vec<&str> = args.split_whitespace().collect();
            let mut run_args: Vec<String> = Vec::new();
            let mut i = 0;
            let mut needs_sim = words.contains(&"--verify");
            while i < words.len() {
                match words[i] {
                    "--port" => i += 1,
                    "--qemu" => {
                        needs_sim = true;
                        if words.get(i + 1).is_some_and(|w| ["m4f", "m0"].contains(w)) {
                            i += 1;
                        }
                    }
                    "--plot" => {
                        i += 1;
                        run_args.push("--plot".into());
                        run_args.push(out_dir.join(words[i]).display().to_string());
                    }
                    w => run_args.push(w.to_string()),
                }
                i += 1;
            }
            if run_args.first().map(String::as_str) == Some("stream")
                && !run_args.iter().any(|a| a == "--sim")
            {
                run_args.push(if needs_sim { "--sim" } else { "--dry-run" }.into());
                run_args.push("-q".into());
            }
            let out = std::process::Command::new(bin())
                .args(&run_args)
                .current_dir(&root)
                .stdout(std::process::Stdio::null())
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}: `{cmd}` as `servoease {}`: {}",
                path.display(),
                run_args.join(" "),
                stderr(&out)
            );
            ran += 1;
        }
    }
    assert!(ran >= 9, "{ran} commands");
}

/// Two axes, `y` with its max at 60, on a Catmull-Rom path through (40,
/// 60) that overshoots it between the points.
const OVERSHOOT: &str = r#"
rate_hz = 100
[controller]
protocol = "maestro"
[[axis]]
name = "x"
channel = 0
min = -90.0
max = 90.0
home = 0.0
[[axis]]
name = "y"
channel = 1
min = -90.0
max = 60.0
home = 0.0
[[move]]
path = "catmull-rom"
axes = ["x", "y"]
points = [[0.0, 0.0], [20.0, 55.0], [40.0, 60.0], [60.0, 0.0]]
duration = 3.0
ease = "sine"
"#;

#[test]
fn plan_warns_of_the_setpoints_stream_would_clamp() {
    // Issue 30: plan printed 61.4 on an axis whose max is 60 and said
    // nothing; only stream reported `clamped: 24 setpoints`. The warning's
    // count and farthest value against the CSV's own rows.
    let dir = scratch("plan-overshoot");
    let file = motion(&dir, "o.toml", OVERSHOOT);
    let out = run(&["plan", file.to_str().unwrap()]);
    assert!(out.status.success());
    let (_, rows) = csv_rows(&out.stdout);
    let over: Vec<f64> = rows.iter().map(|r| r[2]).filter(|&y| y > 60.0).collect();
    assert!(!over.is_empty(), "the path overshoots");
    let worst = over.iter().fold(0.0f64, |m, &y| m.max(y));
    let err = stderr(&out);
    let want = format!(
        "warning: {} setpoints outside their axis's limits, which stream clamps: y {} of them (to {:.2}, max 60)",
        over.len(),
        over.len(),
        worst
    );
    assert!(err.contains(&want), "{want} in {err}");
    // And stream counts the same.
    let out = run(&["stream", file.to_str().unwrap(), "--sim", "-q"]);
    assert!(
        stderr(&out).contains(&format!("clamped: {} setpoints", over.len())),
        "{}",
        stderr(&out)
    );
    // Within the limits: no warning.
    let inside = motion(
        &dir,
        "in.toml",
        &OVERSHOOT.replace("max = 60.0", "max = 90.0"),
    );
    let out = run(&["plan", inside.to_str().unwrap()]);
    assert!(
        out.status.success() && stderr(&out).is_empty(),
        "{}",
        stderr(&out)
    );
}

#[test]
fn csv_times_are_the_shortest_decimals_of_the_tick() {
    // Issue 30: `0.036000000000000004`. Row k's time is k / rate, printed
    // as Rust prints that f64 (the shortest decimal that reads back), the
    // last row the exact end.
    let dir = scratch("plan-times");
    let file = motion(&dir, "o.toml", OVERSHOOT);
    for hz in ["1000", "30", "100"] {
        let out = run(&["plan", file.to_str().unwrap(), "--rate", hz]);
        let text = String::from_utf8(out.stdout).unwrap();
        let times: Vec<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        let rate: f64 = hz.parse().unwrap();
        let n = times.len();
        for (k, t) in times.iter().enumerate().take(n - 1) {
            assert_eq!(*t, format!("{}", k as f64 / rate), "{hz} Hz, row {k}");
        }
        assert_eq!(times[n - 1], "3", "{hz} Hz: the end");
    }
}

#[test]
fn a_closed_stdout_ends_the_rows_not_the_plot() {
    // Issue 30: `plan … --plot x.svg | head` exited 0 and wrote no plot.
    // 60 s at 1 kHz (some 3 MB of CSV): far more than a pipe holds, read
    // one line of, then closed.
    use std::io::BufRead;
    let dir = scratch("plan-head");
    let file = motion(
        &dir,
        "long.toml",
        &OVERSHOOT.replace("duration = 3.0", "duration = 60.0"),
    );
    let plot = dir.join("x.svg");
    let mut child = std::process::Command::new(bin())
        .args(["plan", file.to_str().unwrap(), "--rate", "1000", "--plot"])
        .arg(&plot)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert_eq!(first, "t,x,y\n");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg") && svg.len() > 1000, "{}", svg.len());
}

#[test]
fn the_plot_legend_stands_beside_the_data_not_on_it() {
    // Issue 30: the legend covered the last 0.3 s of every trace. In the
    // SVG, every axis name of the legend is to the right of every point of
    // every trace (the series are the 2-pixel polylines).
    let dir = scratch("plot-legend");
    let file = motion(&dir, "o.toml", OVERSHOOT);
    let svg_path = dir.join("o.svg");
    let out = run(&[
        "plan",
        file.to_str().unwrap(),
        "--plot",
        svg_path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let attr = |tag: &str, name: &str| -> Option<String> {
        let i = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[i..].split('"').next()?.to_string())
    };
    let mut trace_right = 0.0f64;
    let mut legend_left = f64::INFINITY;
    let mut traces = 0;
    for tag in svg.split('<').skip(1) {
        // A trace has a point a sample (a legend's line two).
        let points = attr(tag, "points").unwrap_or_default();
        if tag.starts_with("polyline")
            && attr(tag, "stroke-width").as_deref() == Some("2")
            && points.split_whitespace().count() > 2
        {
            traces += 1;
            for p in points.split_whitespace() {
                trace_right = trace_right.max(p.split(',').next().unwrap().parse().unwrap());
            }
        }
        if tag.starts_with("text") {
            let body = tag.split('>').nth(1).unwrap_or("").trim();
            if body == "x" || body == "y" {
                legend_left = legend_left.min(attr(tag, "x").unwrap().parse().unwrap());
            }
        }
    }
    assert_eq!(traces, 6, "two axes in three panels");
    assert!(legend_left.is_finite(), "no legend");
    assert!(
        legend_left > trace_right,
        "legend at x {legend_left}, traces to {trace_right}"
    );
}
