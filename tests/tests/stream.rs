//! The real binary streaming to `servoease sim` over pseudo-terminals.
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

struct Case {
    protocol: &'static str,
    extra: &'static str,
    ids: [u8; 2],
    out: [(f64, f64); 2],
    command: &'static str,
    /// Controller units per file unit (Maestro: quarter-µs).
    scale: f64,
}

fn file_for(c: &Case) -> String {
    format!(
        r#"
rate_hz = 50
[controller]
protocol = "{p}"
{extra}

[[axis]]
name = "a"
channel = {c0}
min = -90.0
max = 90.0

[[axis]]
name = "b"
channel = {c1}
min = 0.0
max = 180.0
home = 10.0

[[move]]
to = {{ a = 45.0, b = 100.0 }}
duration = 0.4
ease = "sine"

[[move]]
path = "catmull-rom"
axes = ["a", "b"]
points = [[45.0, 100.0], [0.0, 150.0], [-60.0, 40.0]]
duration = 0.4

[[move]]
to = {{ a = 90.0 }}
duration = 0.2
ease = "cubic"
"#,
        p = c.protocol,
        extra = c.extra,
        c0 = c.ids[0],
        c1 = c.ids[1]
    )
}

/// One case per protocol and framing.
fn cases() -> Vec<Case> {
    vec![
        Case {
            protocol: "maestro",
            extra: "",
            ids: [0, 1],
            out: [(1000.0, 2000.0); 2],
            command: "set_target",
            scale: 4.0,
        },
        Case {
            protocol: "maestro",
            extra: "multiple = true",
            ids: [3, 4],
            out: [(1000.0, 2000.0); 2],
            command: "set_target",
            scale: 4.0,
        },
        Case {
            protocol: "maestro",
            extra: "variant = \"pololu\"\ndevice = 12",
            ids: [0, 5],
            out: [(1000.0, 2000.0); 2],
            command: "set_target",
            scale: 4.0,
        },
        Case {
            protocol: "ssc32",
            extra: "",
            ids: [0, 1],
            out: [(1000.0, 2000.0); 2],
            command: "move",
            scale: 1.0,
        },
        Case {
            protocol: "dynamixel",
            extra: "",
            ids: [1, 2],
            out: [(0.0, 4095.0); 2],
            command: "goal_position",
            scale: 1.0,
        },
        Case {
            protocol: "lx16a",
            extra: "",
            ids: [1, 2],
            out: [(0.0, 1000.0); 2],
            command: "move_time_write",
            scale: 1.0,
        },
        Case {
            protocol: "feetech",
            extra: "",
            ids: [1, 2],
            out: [(0.0, 4095.0); 2],
            command: "goal_position",
            scale: 1.0,
        },
    ]
}

#[test]
fn every_protocol_receives_the_planned_setpoints_mapped_and_in_order() {
    for (n, c) in cases().iter().enumerate() {
        let dir = scratch(&format!("proto-{n}"));
        let file = motion(&dir, "m.toml", &file_for(c));
        let (ts, rows) = planned(&file);
        assert_eq!(ts.len(), 51, "1 s at 50 Hz, both ends included");
        assert_eq!(*ts.last().unwrap(), 1.0);
        let ids = format!("{},{}", c.ids[0], c.ids[1]);
        let sim = Sim::bus(c.protocol, &dir, &ids);
        let out = run(&["stream", file.to_str().unwrap(), "--port", &sim.path, "-q"]);
        let err = stderr(&out);
        assert!(out.status.success(), "{}: {err}", c.protocol);
        let rec = sim.wait(Duration::from_secs(5));
        // After the move from where bus servos stood to the start.
        let got: Vec<(u8, i64)> = rec
            .iter()
            .filter(|r| r.command == c.command)
            .skip(2 * approach_frames(&err))
            .map(|r| (r.id.parse().unwrap(), r.value.parse().unwrap()))
            .collect();
        let ranges = [(-90.0, 90.0), (0.0, 180.0)];
        let want: Vec<(u8, i64)> = rows
            .iter()
            .flat_map(|row| {
                (0..2).map(move |k| {
                    let (min, max) = ranges[k];
                    let (o0, o1) = c.out[k];
                    (c.ids[k], map(row[k], min, max, o0 * c.scale, o1 * c.scale))
                })
            })
            .collect();
        assert_eq!(
            got.len(),
            want.len(),
            "{}: every setpoint arrives",
            c.protocol
        );
        assert_eq!(got, want, "{} {}", c.protocol, c.extra);
        assert!(rec.windows(2).all(|w| w[0].t <= w[1].t), "in order");
        assert!(
            rec.iter().all(|r| r.command != "rejected"),
            "{}: nothing malformed",
            c.protocol
        );
        if c.protocol == "dynamixel" {
            assert_eq!(
                rec.iter()
                    .filter(|r| r.command == "torque_enable" && r.value == "1")
                    .count(),
                2,
                "torque enabled first"
            );
        }
    }
}

#[test]
fn pacing_at_200_hz_has_the_right_count_and_no_cumulative_drift() {
    // Sleeping and spinning both (auto is one or the other).
    for (pacing, said) in [("sleep", "pacing: slept"), ("spin", "pacing: spun")] {
        paced_at_200_hz(pacing, said);
    }
}

fn paced_at_200_hz(pacing: &str, said: &str) {
    let dir = scratch(&format!("pacing-{pacing}"));
    let file = motion(
        &dir,
        "p.toml",
        r#"
rate_hz = 200
[controller]
protocol = "ssc32"
[[axis]]
name = "a"
channel = 0
min = -90.0
max = 90.0
[[move]]
to = { a = 80.0 }
duration = 2.5
ease = "sine"
[[move]]
to = { a = -80.0 }
duration = 2.5
ease = "sine"
"#,
    );
    let sim = Sim::start("ssc32", &dir);
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "-q",
        "--pacing",
        pacing,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The summary goes to stderr.
    assert!(String::from_utf8_lossy(&out.stderr).contains(said));
    let rec = sim.wait(Duration::from_secs(5));
    let moves: Vec<&Row> = rec.iter().filter(|r| r.command == "move").collect();
    assert_eq!(moves.len(), 1001, "5 s at 200 Hz, both ends");
    // Every group move carries T = the tick, 5 ms.
    assert!(moves.iter().all(|r| r.arg == "5"));
    // Offsets of receive time from k/200, early against late: absolute
    // deadlines mean the offset does not grow (generous bound; this
    // machine stalls for tens of ms at times).
    let off: Vec<f64> = moves
        .iter()
        .enumerate()
        .map(|(k, r)| r.t - k as f64 / 200.0)
        .collect();
    let median = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (early, late) = (median(&off[..100]), median(&off[off.len() - 100..]));
    assert!((late - early).abs() < 0.05, "drift {early} → {late}");
    let span = moves.last().unwrap().t - moves.first().unwrap().t;
    assert!(
        (span - 5.0).abs() < 0.25,
        "first to last frame took {span} s"
    );
}

fn long_motion(dir: &std::path::Path) -> std::path::PathBuf {
    motion(
        dir,
        "long.toml",
        r#"
rate_hz = 100
[controller]
protocol = "maestro"
[[axis]]
name = "pan"
channel = 0
min = -90.0
max = 90.0
home = 0.0
[[axis]]
name = "tilt"
channel = 1
min = -45.0
max = 45.0
out_min = 1200
out_max = 1800
[[move]]
to = { pan = 80.0, tilt = 30.0 }
duration = 5.0
ease = "sine"
"#,
    )
}

#[test]
fn the_lateness_figures_are_the_quantiles_of_the_logged_frames() {
    // Issue 30, bug 3: past a second late, p50 and p99 printed as the max
    // (45 631 ms for a log whose median was 23 s). The tool is stopped
    // (SIGSTOP) 1.6 s in the middle of a 5 s motion: the frames due then go
    // out late by up to 1.6 s when it goes on. The summary's figures must
    // be the nearest-rank quantiles of the log's `sent_s - scheduled_s`,
    // within the histogram's bins (10 µs below a second, 0.01 % above),
    // the log's microseconds and the summary's printed ones.
    let dir = scratch("lateness-log");
    let file = long_motion(&dir);
    let sim = Sim::start("maestro", &dir);
    let log = dir.join("log.csv");
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "-q",
        "--log",
        log.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_millis(1500));
    signal(child.id(), "STOP");
    std::thread::sleep(Duration::from_millis(1600));
    signal(child.id(), "CONT");
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let text = std::fs::read_to_string(&log).unwrap();
    let mut late: Vec<f64> = text
        .lines()
        .skip(1)
        .filter(|l| l.contains(",setpoint,"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let (due, sent): (f64, f64) = (f[0].parse().unwrap(), f[1].parse().unwrap());
            (sent - due).max(0.0)
        })
        .collect();
    late.sort_by(f64::total_cmp);
    assert_eq!(late.len(), 501, "5 s at 100 Hz, both ends");
    let rank = |q: f64| late[((late.len() as f64 * q).ceil() as usize).max(1) - 1];
    let (p50, p99, max) = (rank(0.5), rank(0.99), *late.last().unwrap());
    assert!(p99 > 1.0 && max > p99 + 0.01, "the stop: {p99} {max}");
    let line = err.lines().find(|l| l.starts_with("lateness:")).unwrap();
    let said = |key: &str| -> f64 {
        let rest = &line[line.find(key).unwrap() + key.len()..];
        rest.trim_start()
            .split(' ')
            .next()
            .unwrap()
            .parse::<f64>()
            .unwrap()
            / 1e3
    };
    for (key, want) in [("p50", p50), ("p99", p99), ("max", max)] {
        let got = said(key);
        let tol = 12e-6 + want * 1e-4;
        assert!(
            (got - want).abs() <= tol,
            "{key}: the summary says {got} s, the log {want} s ({line})"
        );
    }
}

#[test]
fn a_bus_killed_under_verify_ends_with_exit_1_and_a_message_every_time() {
    // Issue 30's first bug: the killed simulator's pseudo-terminal broke
    // the port's pipe, taken for a closed standard output: exit 0 with
    // nothing said in 5 runs of 12. Four XL430s at 1 Mbaud, -q, a log.
    let dir = scratch("kill-verify");
    let axis = |name: &str, id: u8| {
        format!(
            "[[axis]]\nname = \"{name}\"\nchannel = {id}\nmin = -90.0\nmax = 90.0\nhome = 0.0\n\
             max_velocity = 90.0\nmax_acceleration = 300.0\n"
        )
    };
    let mut text =
        String::from("rate_hz = 100\n[controller]\nprotocol = \"dynamixel\"\nbaud = 1000000\n");
    for (k, name) in ["a", "b", "c", "d"].iter().enumerate() {
        text.push_str(&axis(name, k as u8 + 1));
    }
    text.push_str(
        "[[move]]\nto = { a = 60.0, b = -60.0, c = 30.0, d = -30.0 }\nduration = 2.5\n\
         [[move]]\nto = { a = -60.0, b = 60.0, c = -30.0, d = 30.0 }\nduration = 2.5\n",
    );
    let file = dir.join("arm.toml");
    std::fs::write(&file, text).unwrap();
    let log = dir.join("log.csv");
    for run in 0..12u64 {
        // As the issue ran it: no record (its writes change the timing).
        let mut sim = std::process::Command::new(bin())
            .args([
                "sim",
                "--protocol",
                "dynamixel",
                "--ids",
                "1-4",
                "--baud",
                "1000000",
            ])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let mut path = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(sim.stdout.take().unwrap()),
            &mut path,
        )
        .unwrap();
        let path = path.trim().to_string();
        let child = std::process::Command::new(bin())
            .args([
                "stream",
                file.to_str().unwrap(),
                "--port",
                &path,
                "-q",
                "--verify",
            ])
            .arg("--log")
            .arg(&log)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // At a different point of the 10 ms tick each run: during a
        // frame's write, a query's, or the wait for its replies.
        std::thread::sleep(Duration::from_millis(1200 + 3 * run));
        sim.kill().unwrap();
        let _ = sim.wait();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "run {run}: {err}");
        assert!(
            err.contains("servoease: ") && err.contains("sent "),
            "run {run}: {err}"
        );
    }
}

#[test]
fn simulator_killed_mid_stream_ends_it_within_a_second_with_a_complete_log() {
    let dir = scratch("kill");
    let file = long_motion(&dir);
    let log = dir.join("log.csv");
    let mut sim = Sim::start("maestro", &dir);
    let child = std::process::Command::new(bin())
        .args([
            "stream",
            file.to_str().unwrap(),
            "--port",
            &sim.path,
            "-q",
            "--log",
            log.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    sim.kill();
    let killed = Instant::now();
    let out = child.wait_with_output().unwrap();
    let took = killed.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(took < Duration::from_secs(1), "took {took:?}");
    assert!(err.contains("failed after"), "{err}");
    // "sent N of 501 frames": the log has exactly those N frames, each with
    // its bytes.
    let sent: usize = err
        .split("sent ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect(&err);
    assert!(sent > 50 && sent < 501, "{sent}");
    let mut r = csv::Reader::from_path(&log).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), sent);
    for (k, row) in rows.iter().enumerate() {
        assert!((row[0].parse::<f64>().unwrap() - k as f64 / 100.0).abs() < 1e-9);
        assert_eq!(row[4].split(' ').count(), 8, "two Set Target commands");
        assert!(row[4].starts_with("84 00"));
    }
}

#[test]
fn a_signal_stops_with_128_plus_its_number_and_the_on_stop_bytes() {
    // Ctrl-C, `kill`, and the terminal or SSH session closing all take
    // the same path.
    for (sig, code, action, want_pan, want_tilt) in [
        ("INT", 130, "off", 0i64, 0i64),
        ("INT", 130, "home", 6000, 6000),
        ("TERM", 143, "off", 0, 0),
        ("HUP", 129, "home", 6000, 6000),
    ] {
        let dir = scratch(&format!("signal-{sig}-{action}"));
        let file = long_motion(&dir);
        let sim = Sim::start("maestro", &dir);
        let out = stopped_by(
            &[
                "stream",
                file.to_str().unwrap(),
                "--port",
                &sim.path,
                "-q",
                "--on-stop",
                action,
            ],
            Duration::from_millis(800),
            sig,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "SIG{sig}: {err}");
        assert!(err.contains(&format!("on-stop action: {action}")), "{err}");
        let rec = sim.wait(Duration::from_secs(5));
        let targets: Vec<&Row> = rec.iter().filter(|r| r.command == "set_target").collect();
        assert!(targets.len() < 2 * 501, "stopped early");
        let last: Vec<(String, i64)> = targets[targets.len() - 2..]
            .iter()
            .map(|r| (r.id.clone(), r.value.parse().unwrap()))
            .collect();
        // off: target 0 stops the pulses; home: pan 0° → 1500 µs, tilt 0° → 1500 µs (6000 quarter-µs).
        assert_eq!(
            last,
            [("0".to_string(), want_pan), ("1".to_string(), want_tilt)],
            "SIG{sig}, {action}"
        );
    }
}

#[test]
fn the_simulator_ends_on_sigterm_and_sighup_with_its_counts() {
    for sig in ["INT", "TERM", "HUP"] {
        let dir = scratch(&format!("sim-{sig}"));
        let mut sim = Sim::start("maestro", &dir);
        std::thread::sleep(Duration::from_millis(200));
        signal(sim.child.id(), sig);
        let status = sim.child.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(sim.child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(0), "SIG{sig}: {err}");
        assert!(
            err.contains("0 commands decoded, 0 frames rejected"),
            "SIG{sig}: {err}"
        );
    }
}

#[test]
fn the_simulator_stopped_right_after_its_path_still_says_its_counts() {
    // A fixture that starts a simulator, reads its path and stops it at
    // once: the handlers are in before the path is printed (156 of 200
    // such stops once killed it without a word).
    let dir = scratch("sim-race");
    for k in 0..40 {
        let mut sim = Sim::start("maestro", &dir);
        signal(sim.child.id(), "TERM");
        let status = sim.child.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(sim.child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(0), "try {k}: {err}");
        assert!(
            err.contains("0 commands decoded, 0 frames rejected"),
            "try {k}: {err}"
        );
    }
}

#[test]
fn the_simulator_counts_a_rejected_frame_apart_from_the_commands() {
    // One Set Target and one frame with a data byte past 0x7F: one command
    // decoded, the rest rejected (and in the record as rejected).
    let dir = scratch("sim-rejected");
    let mut sim = Sim::start("maestro", &dir);
    let mut port = std::fs::OpenOptions::new()
        .write(true)
        .open(&sim.path)
        .unwrap();
    std::io::Write::write_all(&mut port, &[0x84, 0x00, 0x70, 0x2E, 0x84, 0x80, 0x70, 0x2E])
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    signal(sim.child.id(), "TERM");
    let status = sim.child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(sim.child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    let counts = err
        .lines()
        .find(|l| l.contains("commands decoded"))
        .unwrap_or_default()
        .to_string();
    let n: Vec<u64> = counts
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(n.len(), 2, "{err}");
    assert_eq!(n[0], 1, "{err}");
    assert!(n[1] >= 1, "{err}");
    drop(port);
}

#[test]
fn a_missing_port_lists_the_ports_there_are() {
    let dir = scratch("noport");
    let file = long_motion(&dir);
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        "/dev/servoease-no-such-port",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no such port /dev/servoease-no-such-port (available: "),
        "{err}"
    );
    // Issue 30: nothing was sent, so no summary of zeros after it.
    assert!(
        !err.contains("sent 0 of") && !err.contains("lateness"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn no_target_names_every_way_to_choose_one() {
    // Issue 30: without --port or --sim the error named only --port.
    let dir = scratch("notarget");
    let file = long_motion(&dir);
    for command in ["stream", "follow"] {
        let out = run(&[command, file.to_str().unwrap()]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{command}: {err}");
        for way in ["--port PATH", "NAME=PATH", "--sim", "--qemu", "--dry-run"] {
            assert!(err.contains(way), "{command}: {way} in {err}");
        }
    }
}

#[test]
fn in_process_sim_streams_the_demo_and_verifies_tracking() {
    let demo =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions/pan-tilt.toml");
    let out = run(&["stream", demo.to_str().unwrap(), "--sim", "--verify", "-q"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // 12.5 s at 100 Hz, both ends: 1251 frames, all of them sent.
    assert!(err.contains("sent 1251 of 1251 frames"), "{err}");
    // The simulated Maestro has no speed limit set, so it reads back the
    // target, off by at most the quarter-µs rounding (0.25 µs of 1000 µs over
    // 180° = 0.045°).
    let tracking = err
        .lines()
        .find(|l| l.starts_with("tracking error"))
        .expect(&err);
    // "pan 0.000 (0), tilt 0.000 (0)": axis units, then controller units.
    for part in tracking.split("): ").nth(1).unwrap().split(", ") {
        let e: f64 = part.split(' ').nth(1).unwrap().parse().unwrap();
        assert!(e <= 0.046, "{tracking}");
    }
    assert_all_answered(&err, 2502);
    assert!(
        err.contains(" 0 lost, 0 with a bad checksum, 0 asked again"),
        "{err}"
    );
}

#[test]
fn ports_lists_each_port_with_its_type() {
    let out = run(&["ports"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(!lines.is_empty());
    if lines != ["no serial ports found (try servoease sim, or stream --sim)"] {
        for l in lines {
            let (path, kind) = l.split_once('\t').expect(l);
            assert!(path.starts_with("/dev/"), "{l}");
            assert!(
                ["USB ", "PCI", "Bluetooth", "unknown"]
                    .iter()
                    .any(|k| kind.starts_with(k)),
                "{l}"
            );
        }
    }
}

#[test]
fn the_in_process_simulator_takes_what_the_pseudo_terminal_one_takes() {
    // `stream --sim` on Windows runs the simulator in the stream's own
    // process behind serialport's SerialPort trait; SERVOEASE_SIM says to
    // do so here, and both must see the same setpoints, and answer every
    // query.
    for (n, c) in cases().iter().enumerate() {
        let dir = scratch(&format!("in-process-{n}"));
        let file = motion(&dir, "m.toml", &file_for(c));
        let setpoints = |in_process: bool| {
            let rec = dir.join(format!("rec-{in_process}.csv"));
            let mut cmd = std::process::Command::new(bin());
            cmd.args(["stream", file.to_str().unwrap(), "--sim", "--verify", "-q"])
                .arg("--sim-record")
                .arg(&rec);
            if in_process {
                cmd.env("SERVOEASE_SIM", "in-process");
            }
            let out = cmd.output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{}: {err}", c.protocol);
            assert_eq!(err.contains("in this process"), in_process, "{err}");
            // Every query answered (one a frame, or fewer where a reply
            // came after the next frame was due: read-back waits while
            // the frames go on).
            assert_all_answered(&err, 102);
            let records = read_record(&rec)
                .into_iter()
                .filter(|r| r.command == c.command)
                .map(|r| (r.id, r.value))
                .collect::<Vec<_>>();
            (records, approach_frames(&err))
        };
        let (pty, here) = (setpoints(false), setpoints(true));
        assert_eq!(pty.0.len(), 102 + 2 * pty.1, "{}", c.protocol);
        assert_eq!(pty, here, "{} {}", c.protocol, c.extra);
    }
}

#[test]
fn feetech_positions_are_read_back_with_verify() {
    for series in ["sts", "scs"] {
        let dir = scratch(&format!("feetech-verify-{series}"));
        let file = motion(
            &dir,
            "f.toml",
            &format!(
                "rate_hz = 50\n[controller]\nprotocol = \"feetech\"\nseries = \"{series}\"\n[[axis]]\nname = \"a\"\nchannel = 3\nmin = -90.0\nmax = 90.0\n[[axis]]\nname = \"b\"\nchannel = 7\nmin = -90.0\nmax = 90.0\n[[move]]\nto = {{ a = 60.0, b = -30.0 }}\nduration = 1.0\n"
            ),
        );
        let out = run(&["stream", file.to_str().unwrap(), "--sim", "--verify", "-q"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{series}: {err}");
        // 51 frames, two servos each, all answered.
        assert_all_answered(&err, 102);
        // The simulated servo is fast enough for this move (its steps of at
        // most 2.1°, 105°/s, against 270°/s for the STS3215 and 600°/s for
        // the SCS0009), but it brakes to each goal before the next comes, so
        // it reads back a little behind: more than nothing (it has mass) and
        // within a few frames' steps. A word read in the wrong byte order
        // would be off by thousands.
        let (_, rows) = planned(&file);
        // A host descheduled for a while (a busy machine) sends its next
        // goal that much later: the servo is behind by the goals' travel
        // meanwhile too, in frames of 20 ms.
        let late_ms: f64 = err
            .lines()
            .find_map(|l| l.strip_prefix("lateness: "))
            .and_then(|l| l.split_once("max ").and_then(|(_, r)| r.split_once(" ms")))
            .map(|(n, _)| n.parse().unwrap())
            .expect(&err);
        let stalled = (late_ms / 20.0).ceil();
        let top = if series == "sts" { 4095.0 } else { 1023.0 };
        let units = |deg: f64| ((deg + 90.0) / 180.0 * top).round();
        for (k, name) in ["a", "b"].iter().enumerate() {
            let step = rows
                .windows(2)
                .map(|w| (units(w[1][k]) - units(w[0][k])).abs())
                .fold(0.0, f64::max);
            let line = err
                .lines()
                .find(|l| l.starts_with("tracking error"))
                .expect(&err);
            let at = line.find(&format!(" {name} ")).expect(&err) + 3;
            let shown: f64 = line[at..]
                .split_once('(')
                .and_then(|(_, r)| r.split_once(')'))
                .map(|(n, _)| n.parse().unwrap())
                .expect(&err);
            assert!(
                shown > 0.0 && shown <= (3.0 + stalled) * step && step >= 5.0,
                "{series} {name}: read back {shown} from the goal, steps up to {step}: {err}"
            );
        }
    }
}

/// `--verify`'s summary: every query answered, none lost or corrupted;
/// `most` asked where every frame's round ended before the next frame
/// (fewer where a reply came after it: read-back waits while the frames go
/// on, and a busy machine delays some).
fn assert_all_answered(err: &str, most: u64) {
    let asked = number_after(err, "replies: ");
    assert!(asked > 0 && asked <= most, "{asked} of {most}: {err}");
    assert!(
        err.contains(" asked, 0 lost, 0 with a bad checksum"),
        "{err}"
    );
}
