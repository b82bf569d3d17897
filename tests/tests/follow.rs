//! `servoease follow`: the real binary fed targets live (stdin, UDP) and
//! from files, checked from what its simulated Feetech bus decoded, not
//! from what the tool says it sent.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

/// Two jerk-limited joints on a Feetech bus; raw 0–4095 over each range.
const ARM: &str = r#"
rate_hz = 100
[controller]
protocol = "feetech"
[[axis]]
name = "shoulder"
channel = 1
min = -90.0
max = 90.0
home = 0.0
out_min = 0
out_max = 4095
max_velocity = 120.0
max_acceleration = 600.0
max_jerk = 6000.0
[[axis]]
name = "elbow"
channel = 2
min = -60.0
max = 60.0
home = 0.0
out_min = 0
out_max = 4095
max_velocity = 90.0
max_acceleration = 450.0
max_jerk = 4500.0
"#;

/// (min, max, max_velocity, max_acceleration, max_jerk) of ARM's axes.
const LIMITS: [(f64, f64, f64, f64, f64); 2] = [
    (-90.0, 90.0, 120.0, 600.0, 6000.0),
    (-60.0, 60.0, 90.0, 450.0, 4500.0),
];
const DT: f64 = 0.01;
const RAW: f64 = 4095.0;

/// A seeded generator (xorshift), so a run is repeatable.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// A policy-like stream: each line jumps somewhere in ±120 (past both
/// axes' bounds at times), some with a velocity to pass it at.
fn policy_line(rng: &mut Rng) -> String {
    let (s, e) = (rng.range(-120.0, 120.0), rng.range(-80.0, 80.0));
    if rng.next() < 0.25 {
        let (vs, ve) = (rng.range(-60.0, 60.0), rng.range(-40.0, 40.0));
        format!(
            r#"{{"to": {{"shoulder": {s}, "elbow": {e}}}, "velocity": {{"shoulder": {vs}, "elbow": {ve}}}}}"#
        )
    } else {
        format!(r#"{{"to": {{"shoulder": {s}, "elbow": {e}}}}}"#)
    }
}

/// Each axis's goal positions in the record, in degrees (raw mapped back).
fn goals(rec: &[Row]) -> [Vec<f64>; 2] {
    let mut out = [Vec::new(), Vec::new()];
    for r in rec.iter().filter(|r| r.command == "goal_position") {
        let k = match r.id.as_str() {
            "1" => 0,
            "2" => 1,
            id => panic!("a goal for servo {id}"),
        };
        let (min, max, ..) = LIMITS[k];
        let raw: f64 = r.value.parse().unwrap();
        out[k].push(min + raw * (max - min) / RAW);
    }
    out
}

/// Every frame within the bounds, and the velocity, acceleration and
/// jerk the finite differences of the positions give within the limits,
/// allowing for the rounding to raw units. A second difference over `h`
/// ticks is the acceleration averaged over a window, so it cannot exceed
/// the limit either; the same for the third and the jerk. Returns the
/// peaks found.
fn within_limits(p: &[Vec<f64>; 2], what: &str) -> [[f64; 3]; 2] {
    assert_eq!(
        p[0].len(),
        p[1].len(),
        "{what}: both servos get every frame"
    );
    let mut peaks = [[0.0; 3]; 2];
    for (k, p) in p.iter().enumerate() {
        let (min, max, v, a, j) = LIMITS[k];
        let q = (max - min) / RAW; // one raw unit
        for (i, x) in p.iter().enumerate() {
            assert!(
                *x >= min - q && *x <= max + q,
                "{what}: axis {k} frame {i} at {x}"
            );
        }
        for (i, w) in p.windows(2).enumerate() {
            let vel = (w[1] - w[0]) / DT;
            peaks[k][0] = f64::max(peaks[k][0], vel.abs());
            assert!(
                vel.abs() <= v + q / DT,
                "{what}: axis {k} frame {i}: {vel} /s, limit {v}"
            );
        }
        let h = 5;
        let span = h as f64 * DT;
        for i in h..p.len().saturating_sub(h) {
            let acc = (p[i + h] - 2.0 * p[i] + p[i - h]) / (span * span);
            peaks[k][1] = f64::max(peaks[k][1], acc.abs());
            assert!(
                acc.abs() <= a + 2.0 * q / (span * span),
                "{what}: axis {k} frame {i}: {acc} /s², limit {a}"
            );
        }
        for i in 0..p.len().saturating_sub(3 * h) {
            let d3 = p[i + 3 * h] - 3.0 * p[i + 2 * h] + 3.0 * p[i + h] - p[i];
            let jerk = d3 / span.powi(3);
            peaks[k][2] = f64::max(peaks[k][2], jerk.abs());
            assert!(
                jerk.abs() <= j + 4.0 * q / span.powi(3),
                "{what}: axis {k} frame {i}: {jerk} /s³, limit {j}"
            );
        }
    }
    peaks
}

/// The raw value a position maps to (the README's mapping).
fn raw(k: usize, x: f64) -> f64 {
    let (min, max, ..) = LIMITS[k];
    let r = map(x, min, max, 0.0, RAW) as f64;
    min + r * (max - min) / RAW
}

/// The raw goal positions of servos 1 and 2 in the record so far, read
/// while it grows (a half-written last line is left out).
fn raw_goals(rec: &Path) -> [Vec<i64>; 2] {
    let mut out = [Vec::new(), Vec::new()];
    for l in std::fs::read_to_string(rec).unwrap_or_default().lines() {
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != 5 || f[1] != "goal_position" {
            continue;
        }
        if let (Some(k), Ok(v)) = (["1", "2"].iter().position(|id| *id == f[2]), f[3].parse()) {
            out[k].push(v);
        }
    }
    out
}

/// Waits (up to 20 s, however slow the machine) until the record's goals
/// meet `cond`.
fn wait_for(rec: &Path, what: &str, cond: impl Fn(&[Vec<i64>; 2]) -> bool) {
    let start = Instant::now();
    while !cond(&raw_goals(rec)) {
        assert!(start.elapsed() < Duration::from_secs(20), "never {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits until the shoulder has passed `deg`: the motion is under way.
fn wait_past(rec: &Path, deg: f64) {
    let (min, max, ..) = LIMITS[0];
    let want = (deg - min) / (max - min) * RAW;
    wait_for(rec, &format!("past {deg}"), |g| {
        g[0].iter().any(|&v| v as f64 > want)
    });
}

/// One line to the tool's stdin, now.
fn send(stdin: &mut ChildStdin, line: &str) {
    writeln!(stdin, "{line}").unwrap();
    stdin.flush().unwrap();
}

/// The record up to the outputs-off frame (Feetech Torque Enable 0), and
/// from it on.
fn split_at_off<'a>(rows: &'a [Row], err: &str) -> (&'a [Row], &'a [Row]) {
    let off = rows
        .iter()
        .position(|r| r.command == "torque_enable" && r.value == "0")
        .unwrap_or_else(|| panic!("no torque off after Ctrl-C: {err}"));
    rows.split_at(off)
}

/// Every axis at rest at the end: its last three frames the same.
fn at_rest(p: &[Vec<f64>; 2], what: &str) {
    for (k, p) in p.iter().enumerate() {
        let tail = &p[p.len() - 3..];
        assert!(
            tail.iter().all(|x| *x == tail[0]),
            "{what}: axis {k} at rest: {tail:?}"
        );
    }
}

/// `servoease follow ARM --sim --sim-record REC ARGS` with stdin piped.
fn follow(dir: &Path, args: &[&str]) -> (Child, PathBuf) {
    follow_file(dir, ARM, args)
}

/// The same with another motion file.
fn follow_file(dir: &Path, text: &str, args: &[&str]) -> (Child, PathBuf) {
    let file = motion(dir, "arm.toml", text);
    let rec = dir.join("record.csv");
    let child = Command::new(bin())
        .arg("follow")
        .arg(&file)
        .args(["--sim", "--sim-record"])
        .arg(&rec)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting servoease follow");
    (child, rec)
}

/// Waits for `child` (killing it after `within`) and returns its exit
/// code and stderr.
fn finish(child: Child, within: Duration) -> (Option<i32>, String) {
    let pid = child.id();
    let watchdog = std::thread::spawn(move || {
        let start = Instant::now();
        while start.elapsed() < within {
            std::thread::sleep(Duration::from_millis(50));
            if !Path::new(&format!("/proc/{pid}")).exists() {
                return;
            }
        }
        let _ = Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status();
    });
    let out = child.wait_with_output().unwrap();
    let _ = watchdog.join();
    (out.status.code(), stderr(&out))
}

#[test]
fn a_30_hz_stream_on_stdin_stays_within_the_limits_and_ends_at_the_last_target() {
    let dir = scratch("follow-stdin");
    let (mut child, rec) = follow(&dir, &[]);
    let mut stdin = child.stdin.take().unwrap();
    let mut rng = Rng(0x5e7_0ea5e);
    for n in 1..=60 {
        let line = match n {
            // Two bad lines, reported and skipped: an unknown axis, not JSON.
            20 => r#"{"to": {"wrist": 10}}"#.to_string(),
            40 => "shoulder=10".to_string(),
            60 => r#"{"to": {"shoulder": 25.0, "elbow": -15.0}}"#.to_string(),
            _ => policy_line(&mut rng),
        };
        send(&mut stdin, &line);
        std::thread::sleep(Duration::from_millis(33));
    }
    drop(stdin);
    let (code, err) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("input line 20: \"to\" names an unknown axis \"wrist\""),
        "{err}"
    );
    assert!(err.contains("input line 40: is not JSON"), "{err}");
    assert!(err.contains("58 received, 2 skipped"), "{err}");
    let p = goals(&read_record(&rec));
    let peaks = within_limits(&p, "stdin");
    // The jumps ask for more than the limits give: the axes use them.
    assert!(peaks[0][0] > 0.8 * 120.0, "{peaks:?}");
    assert_eq!(*p[0].last().unwrap(), raw(0, 25.0));
    assert_eq!(*p[1].last().unwrap(), raw(1, -15.0));
    // And rest there.
    at_rest(&p, "stdin");
}

#[test]
fn udp_datagrams_are_followed_the_bad_skipped_and_the_last_target_reached() {
    let dir = scratch("follow-udp");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let input = format!("udp:127.0.0.1:{port}");
    let (child, rec) = follow(&dir, &["--input", &input, "--on-stop", "off"]);
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("127.0.0.1:{port}");
    // Until the tool listens, datagrams are lost: wait for the record.
    let start = Instant::now();
    while !rec.exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    let mut rng = Rng(0xdead_beef);
    let mut sent = 0;
    for n in 1..=60 {
        let msg = match n {
            15 => format!(r#"{{"to": {{"shoulder": {}}}}}"#, "1".repeat(9000)),
            30 => r#"{"to": {"elbow": "up"}}"#.to_string(),
            60 => r#"{"to": {"shoulder": 80.0, "elbow": -50.0}}"#.to_string(),
            _ => policy_line(&mut rng),
        };
        sock.send_to(msg.as_bytes(), &to).unwrap();
        sent += 1;
        std::thread::sleep(Duration::from_millis(33));
    }
    // UDP has no end: once the record shows both at the last target, Ctrl-C.
    let at = |k: usize, x: f64| map(x, LIMITS[k].0, LIMITS[k].1, 0.0, RAW);
    let (s_at, e_at) = (at(0, 80.0), at(1, -50.0));
    wait_for(&rec, "at the last target", |g| {
        g[0].last() == Some(&s_at) && g[1].last() == Some(&e_at)
    });
    std::thread::sleep(Duration::from_millis(200));
    signal(child.id(), "INT");
    let (code, err) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(130), "{err}");
    assert!(
        err.contains("datagram is more than the 8192 bytes"),
        "{err}"
    );
    assert!(
        err.contains("\"to.elbow\": \"up\" is not a finite number"),
        "{err}"
    );
    assert!(
        err.contains(&format!("{} received, 2 skipped", sent - 2)),
        "{err}"
    );
    let rows = read_record(&rec);
    let (before, after) = split_at_off(&rows, &err);
    let p = goals(before);
    within_limits(&p, "udp");
    // At the last target when the outputs went off.
    assert_eq!(*p[0].last().unwrap(), raw(0, 80.0));
    assert_eq!(*p[1].last().unwrap(), raw(1, -50.0));
    assert!(
        after.iter().all(|r| r.command != "goal_position"),
        "nothing moves after the off"
    );
}

/// Ctrl-C mid-motion: every axis brakes to rest within its limits, short
/// of its target, then the on-stop action (outputs off), exit 130.
#[test]
fn ctrl_c_brakes_to_rest_within_the_limits_then_stops() {
    let dir = scratch("follow-ctrl-c");
    let (mut child, rec) = follow(&dir, &["--on-stop", "off"]);
    let mut stdin = child.stdin.take().unwrap();
    send(&mut stdin, r#"{"to": {"shoulder": 85.0, "elbow": -55.0}}"#);
    wait_past(&rec, 20.0);
    signal(child.id(), "INT");
    let (code, err) = finish(child, Duration::from_secs(30));
    drop(stdin);
    assert_eq!(code, Some(130), "{err}");
    let rows = read_record(&rec);
    let p = goals(split_at_off(&rows, &err).0);
    within_limits(&p, "ctrl-c");
    let last = *p[0].last().unwrap();
    assert!(
        last > raw(0, 20.0) && last < raw(0, 85.0),
        "stopped at {last}"
    );
    at_rest(&p, "ctrl-c");
}

#[test]
fn a_feed_hold_brakes_to_rest_and_the_resume_takes_the_latest_target() {
    let dir = scratch("follow-hold");
    let (mut child, rec) = follow(&dir, &[]);
    let mut stdin = child.stdin.take().unwrap();
    send(&mut stdin, r#"{"to": {"shoulder": 80.0, "elbow": 50.0}}"#);
    wait_past(&rec, 20.0);
    signal(child.id(), "USR1");
    std::thread::sleep(Duration::from_millis(100));
    send(&mut stdin, r#"{"to": {"shoulder": -70.0, "elbow": -40.0}}"#);
    std::thread::sleep(Duration::from_millis(900));
    signal(child.id(), "USR1");
    drop(stdin);
    let (code, err) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("feed hold: 1"), "{err}");
    let p = goals(&read_record(&rec));
    within_limits(&p, "hold");
    // Held: a long run of frames at rest somewhere short of 80, not at
    // either target.
    let s = &p[0];
    let mut best = (0, 0.0);
    let mut run = 0;
    for w in s.windows(2) {
        run = if w[0] == w[1] { run + 1 } else { 0 };
        if run > best.0 {
            best = (run, w[1]);
        }
    }
    assert!(best.0 >= 40, "held for {} frames", best.0);
    assert!(best.1 > 0.0 && best.1 < raw(0, 80.0), "held at {}", best.1);
    assert_eq!(*s.last().unwrap(), raw(0, -70.0));
    assert_eq!(*p[1].last().unwrap(), raw(1, -40.0));
}

#[test]
fn strict_makes_a_bad_live_line_fatal_after_braking() {
    let dir = scratch("follow-strict");
    let (mut child, rec) = follow(&dir, &["--strict"]);
    let mut stdin = child.stdin.take().unwrap();
    send(&mut stdin, r#"{"to": {"shoulder": 80.0}}"#);
    wait_past(&rec, 20.0);
    send(&mut stdin, r#"{"to": {"shoulder": 1}, "speed": 3}"#);
    let (code, err) = finish(child, Duration::from_secs(30));
    drop(stdin);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("input line 2: has an unknown key \"speed\""),
        "{err}"
    );
    let p = goals(&read_record(&rec));
    within_limits(&p, "strict");
    let last = *p[0].last().unwrap();
    assert!(last > 0.0 && last < raw(0, 80.0), "stopped short at {last}");
}

#[test]
fn a_bad_line_in_an_input_file_sends_nothing_and_names_the_line() {
    let dir = scratch("follow-badfile");
    // Follows a file of targets that must be refused: exit 2, nothing
    // sent; returns what the tool said.
    let refused = |text: &str| {
        let input = dir.join("targets.jsonl");
        std::fs::write(&input, text).unwrap();
        let (child, rec) = follow(&dir, &["--input", input.to_str().unwrap()]);
        let (code, err) = finish(child, Duration::from_secs(30));
        assert_eq!(code, Some(2), "{err}");
        let sent = rec.exists()
            && read_record(&rec)
                .iter()
                .any(|r| r.command == "goal_position");
        assert!(!sent, "nothing is sent: {err}");
        err
    };
    let err = refused(
        "{\"t\": 0.0, \"to\": {\"shoulder\": 10}}\n\n{\"t\": 0.5, \"to\": {\"shoulder\": 1e999}}\n",
    );
    assert!(err.contains("targets.jsonl:3: "), "{err}");
    // Time going backwards, the same.
    let err = refused(
        "{\"t\": 1.0, \"to\": {\"shoulder\": 10}}\n{\"t\": 0.5, \"to\": {\"shoulder\": 0}}\n",
    );
    assert!(
        err.contains("targets.jsonl:2: \"t\": 0.5 goes back in time"),
        "{err}"
    );
}

/// The examples' dry runs: the same bytes every time, one row per tick,
/// ending at rest at each axis's last target.
#[test]
fn dry_runs_of_the_examples_are_byte_stable_and_end_at_the_last_targets() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let file = root.join("examples/targets/arm.toml");
    for name in ["policy-30hz.jsonl", "waypoints.jsonl"] {
        let input = root.join("examples/targets").join(name);
        let args = [
            "follow",
            file.to_str().unwrap(),
            "--dry-run",
            "--input",
            input.to_str().unwrap(),
        ];
        let a = run(&args);
        assert!(a.status.success(), "{name}: {}", stderr(&a));
        let b = run(&args);
        assert_eq!(a.stdout, b.stdout, "{name}: the same input, the same bytes");
        let text = String::from_utf8(a.stdout).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t,shoulder,elbow"));
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        for (k, r) in rows.iter().enumerate() {
            assert!((r[0] - k as f64 / 100.0).abs() < 1e-9, "{name}: row {k}");
        }
        // The last target of each axis, read from the file.
        let mut last = [0.0; 2];
        let mut t_last = 0.0;
        for l in std::fs::read_to_string(&input).unwrap().lines() {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            t_last = v["t"].as_f64().unwrap();
            for (k, axis) in ["shoulder", "elbow"].iter().enumerate() {
                if let Some(x) = v["to"][axis].as_f64() {
                    last[k] = x.clamp(LIMITS[k].0, LIMITS[k].1);
                }
            }
        }
        let end = rows.last().unwrap();
        assert!(end[0] > t_last, "{name}: runs past the last target's time");
        for k in 0..2 {
            assert!(
                (end[k + 1] - last[k]).abs() < 1e-9,
                "{name}: axis {k} ends at {} not {}",
                end[k + 1],
                last[k]
            );
        }
        let p = [
            rows.iter().map(|r| r[1]).collect(),
            rows.iter().map(|r| r[2]).collect(),
        ];
        within_limits(&p, name);
    }
}

/// With `--verify` the axes start where the servos are, not at home: the
/// simulated STS3215s power up at 2048, which this shoulder's calibration
/// puts at 60.02°, 60° from its home.
#[test]
fn verify_starts_from_where_the_servos_are() {
    let dir = scratch("follow-verify");
    let file = ARM.replacen("min = -90.0\nmax = 90.0", "min = -30.0\nmax = 150.0", 1);
    assert!(file.contains("min = -30.0"));
    let (mut child, rec) = follow_file(&dir, &file, &["--verify"]);
    let mut stdin = child.stdin.take().unwrap();
    send(&mut stdin, r#"{"to": {"shoulder": 70.0}}"#);
    drop(stdin);
    let (code, err) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("start: 2 axes where --verify read them"),
        "{err}"
    );
    let [shoulder, _] = raw_goals(&rec);
    // The first setpoint is where the servo was (home would be raw 683).
    assert_eq!(shoulder[0], 2048, "{:?}", &shoulder[..5]);
    // 10° at 120°/s in 0.01 s ticks: no step over 1.2° (27.3 raw) + 1.
    let step = 120.0 * 0.01 * 4095.0 / 180.0;
    for w in shoulder.windows(2) {
        assert!(((w[1] - w[0]) as f64).abs() <= step + 1.0, "{w:?}");
    }
    let want: f64 = (70.0 + 30.0) / 180.0 * 4095.0;
    assert_eq!(*shoulder.last().unwrap(), want.round() as i64);
}
