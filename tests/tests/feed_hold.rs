//! Feed hold: the real binary streaming to its simulated Maestro, paused and
//! resumed with SIGUSR1 mid-motion.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;
use std::time::{Duration, Instant};

/// Two axes at their limits most of the way (moves without a duration),
/// the second jerk-limited. Maestro units are quarter-µs: 1000–2000 µs over
/// −90…90°, 0.045° a unit.
const FILE: &str = r#"
rate_hz = 100
[controller]
protocol = "maestro"

[[axis]]
name = "a"
channel = 0
min = -90.0
max = 90.0
home = 0.0
max_velocity = 180.0
max_acceleration = 720.0

[[axis]]
name = "b"
channel = 1
min = -90.0
max = 90.0
home = 0.0
max_velocity = 90.0
max_acceleration = 360.0
max_jerk = 3600.0

[[move]]
to = { a = 80.0, b = 60.0 }

[[move]]
to = { a = -80.0, b = -70.0 }

[[move]]
to = { a = 0.0, b = 0.0 }
sync = "phase"
"#;

/// Waits (up to 30 s) until the stream's `--log` has 30 setpoint rows:
/// the motion 0.3 s under way.
fn under_way(log: &std::path::Path) {
    let start = Instant::now();
    while std::fs::read_to_string(log).map_or(0, |t| t.matches(",setpoint,").count()) < 30 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the stream never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The log's setpoint rows as (kind, [a, b] in degrees).
fn rows(log: &str) -> Vec<(String, Option<[f64; 2]>)> {
    let mut lines = log.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (a, b, kind) = (col("a"), col("b"), col("kind"));
    let deg = |q: &str| {
        q.parse::<f64>()
            .ok()
            .map(|q| (q / 4.0 - 1500.0) * 180.0 / 1000.0)
    };
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let pos = deg(f[a]).zip(deg(f[b])).map(|(x, y)| [x, y]);
            (f[kind].to_string(), pos)
        })
        .collect()
}

#[test]
fn sigusr1_holds_and_resumes_within_the_limits_and_the_motion_completes() {
    let dir = scratch("feed-hold");
    let file = motion(&dir, "hold.toml", FILE);
    let log = dir.join("log.csv");
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "--log",
        log.to_str().unwrap(),
    ]);
    // Hold once the motion is well under way (0.3 s of setpoints logged),
    // resume 2 s later (rest comes within about a second).
    under_way(&log);
    signal(child.id(), "USR1");
    std::thread::sleep(Duration::from_millis(2000));
    signal(child.id(), "USR1");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("feed hold: held 1 time, resumed 1 time"),
        "{err}"
    );
    assert!(err.contains("more for feed hold"), "{err}");

    let text = std::fs::read_to_string(&log).unwrap();
    let all = rows(&text);
    let kinds: Vec<&str> = all
        .iter()
        .map(|(k, _)| k.as_str())
        .filter(|k| *k != "setpoint")
        .collect();
    assert!(
        kinds.contains(&"hold") && kinds.contains(&"resume"),
        "{kinds:?}"
    );
    let hold_at = all.iter().position(|(k, _)| k == "hold").unwrap();
    let resume_at = all.iter().position(|(k, _)| k == "resume").unwrap();
    assert!(hold_at < resume_at);
    let sp: Vec<[f64; 2]> = all
        .iter()
        .filter(|(k, _)| k == "setpoint")
        .filter_map(|(_, p)| *p)
        .collect();
    // The whole motion: it ends home, as planned.
    assert_eq!(sp.last(), Some(&[0.0, 0.0]));
    // Held: a second at least of frames that do not move.
    let longest_still = sp
        .windows(2)
        .fold((0, 0), |(run, best), w| {
            let run = if w[0] == w[1] { run + 1 } else { 0 };
            (run, best.max(run))
        })
        .1;
    assert!(longest_still >= 60, "{longest_still} still frames in a row");
    // Within the limits across the pause, from the logged setpoints (a
    // quarter-µs is 0.045°: first differences over one frame, second over
    // five, with that rounding allowed for).
    let lim = [(180.0, 720.0), (90.0, 360.0)];
    let q = 0.045;
    for (i, (v, a)) in lim.iter().enumerate() {
        for w in sp.windows(2) {
            let vel = (w[1][i] - w[0][i]) / 0.01;
            assert!(vel.abs() <= v * 1.01 + q / 0.01, "axis {i}: {vel}/s");
        }
        for k in 5..sp.len().saturating_sub(5) {
            let acc = (sp[k + 5][i] - 2.0 * sp[k][i] + sp[k - 5][i]) / (0.05 * 0.05);
            assert!(
                acc.abs() <= a * 1.03 + 2.0 * q / 0.0025,
                "axis {i} at frame {k}: {acc}/s²"
            );
        }
    }
}

#[test]
fn the_space_bar_holds_and_resumes_when_stdin_is_a_terminal() {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let dir = scratch("feed-hold-space");
    let file = motion(&dir, "hold.toml", FILE);
    let log = dir.join("log.csv");
    // The tool's standard input is a pseudo-terminal we type into.
    let (mut keyboard, tty) = servoease_cli::sim::pty().unwrap();
    let stdin = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&tty)
        .unwrap();
    let child = Command::new(bin())
        .args([
            "stream",
            file.to_str().unwrap(),
            "--sim",
            "--log",
            log.to_str().unwrap(),
        ])
        .stdin(Stdio::from(stdin))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    under_way(&log);
    keyboard.write_all(b" ").unwrap();
    std::thread::sleep(Duration::from_millis(800));
    // Other keys do nothing; the second space resumes.
    keyboard.write_all(b"x ").unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("space pauses and resumes"), "{err}");
    assert!(
        err.contains("feed hold: held 1 time, resumed 1 time"),
        "{err}"
    );
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(text.matches(",hold,").count(), 1);
    assert_eq!(text.matches(",resume,").count(), 1);
}

#[test]
fn frames_while_held_are_counted_apart_from_the_motion_s() {
    // Issue 30: stopped during a hold, the summary said `sent 906 of
    // 1251`, counting the held frames as the motion's (and the progress
    // bar moved while held). Held 1.5 s after 0.3 s of motion, then
    // Ctrl-C: the plan's frames reached are those of about half a second
    // (0.3 s and the brake), the hold's most of the rest.
    let dir = scratch("feed-hold-counts");
    let file = motion(&dir, "hold.toml", FILE);
    let log = dir.join("log.csv");
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "--log",
        log.to_str().unwrap(),
    ]);
    under_way(&log);
    signal(child.id(), "USR1");
    std::thread::sleep(Duration::from_millis(1500));
    signal(child.id(), "INT");
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    // "sent N frames, M of the plan's P and H more for feed hold"
    let line = err.lines().find(|l| l.starts_with("sent ")).unwrap();
    let n: Vec<u64> = line
        .split([' ', ','])
        .filter_map(|w| w.parse().ok())
        .collect();
    let (sent, motion, planned, held) = (n[0], n[1], n[2], n[3]);
    assert!(
        line.contains("of the plan's") && line.contains("more for feed hold"),
        "{line}"
    );
    assert_eq!(motion + held, sent, "{line}");
    let rows = std::fs::read_to_string(&log)
        .unwrap()
        .matches(",setpoint,")
        .count() as u64;
    assert_eq!(rows, sent, "{line}");
    assert!(motion < 100 && planned > 300, "{line}");
    assert!(held >= 60, "{line}");
}

#[test]
fn on_a_terminal_the_progress_bar_stands_still_and_says_held_while_held() {
    // Issue 30: the bar counted held frames as progress (296/1251 to
    // 901/1251 while held). The tool's stdin and stderr on one
    // pseudo-terminal: space holds; what the bar drew while the hold was
    // at rest shows one position, with `held` after it.
    use std::io::{Read, Write};
    use std::process::{Command, Stdio};
    let dir = scratch("feed-hold-bar");
    let file = motion(&dir, "hold.toml", FILE);
    let log = dir.join("log.csv");
    let (mut term, tty) = servoease_cli::sim::pty().unwrap();
    let open = || {
        std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&tty)
            .unwrap()
    };
    let mut child = Command::new(bin())
        .args([
            "stream",
            file.to_str().unwrap(),
            "--sim",
            "--log",
            log.to_str().unwrap(),
        ])
        .stdin(Stdio::from(open()))
        .stdout(Stdio::null())
        .stderr(Stdio::from(open()))
        .spawn()
        .unwrap();
    // What the terminal shows, read all along (a full pty blocks the tool).
    serialport::SerialPort::set_timeout(&mut term, Duration::from_millis(20)).unwrap();
    let mut shown = Vec::new();
    fn read_for(term: &mut serialport::TTYPort, d: Duration, shown: &mut Vec<u8>) {
        let until = Instant::now() + d;
        let mut buf = [0u8; 4096];
        while Instant::now() < until {
            if let Ok(n) = term.read(&mut buf) {
                shown.extend_from_slice(&buf[..n]);
            }
        }
    }
    let start = Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |t| t.matches(",setpoint,").count()) < 30 {
        assert!(start.elapsed() < Duration::from_secs(30), "never started");
        read_for(&mut term, Duration::from_millis(5), &mut shown);
    }
    term.write_all(b" ").unwrap();
    // The brake to rest (under a second), then a second at rest.
    read_for(&mut term, Duration::from_millis(2000), &mut shown);
    term.write_all(b" ").unwrap();
    read_for(&mut term, Duration::from_millis(500), &mut shown);
    signal(child.id(), "INT");
    read_for(&mut term, Duration::from_millis(500), &mut shown);
    let _ = child.wait();
    let text = String::from_utf8_lossy(&shown);
    // Each drawing: "… N/M frames … left[  held]", up to the next redraw.
    let draws: Vec<(u64, bool)> = text
        .split(" frames  ")
        .collect::<Vec<_>>()
        .windows(2)
        .filter_map(|w| {
            let pos = w[0].rsplit(' ').next()?.split('/').next()?.parse().ok()?;
            let rest = w[1].split(['\r', '\x1b']).next().unwrap_or("");
            Some((pos, rest.contains("held")))
        })
        .collect();
    let held: Vec<u64> = draws.iter().filter(|d| d.1).map(|d| d.0).collect();
    assert!(held.len() >= 2, "no bar said held: {draws:?}");
    assert!(
        held.iter().all(|&p| p == held[0]),
        "the bar moved while held: {held:?}"
    );
    // It moved before and after.
    let moving: Vec<u64> = draws.iter().filter(|d| !d.1).map(|d| d.0).collect();
    assert!(moving.iter().any(|&p| p < held[0]), "{draws:?}");
}
