//! `servoease scan`, `setup` and `info` end to end against `servoease
//! sim`: what each finds is checked against what the simulator was given
//! (its `--ids`, `--baud`, `--fault`), and what setup changed is checked
//! by a scan of its own.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;

use common::*;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/motions")
        .join(name)
}

/// `servoease scan ARGS --json`: the servos found as (id, baud, model).
fn scan_json(args: &[&str]) -> (Option<i32>, Vec<(u64, u64, String)>, String) {
    // A busy two-core machine can keep the simulator waiting.
    let mut all = vec!["scan", "--json", "--timeout", "500"];
    all.extend_from_slice(args);
    let out = run(&all);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
    let rows = v
        .as_array()
        .map(|a| {
            a.iter()
                .map(|r| {
                    (
                        r["id"].as_u64().unwrap(),
                        r["baud"].as_u64().unwrap(),
                        r["model"].as_str().unwrap().to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    (
        out.status.code(),
        rows,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn scan_finds_exactly_the_ids_on_the_bus_at_its_rate_only() {
    let dir = scratch("scan-ids");
    let sim = Sim::serving("feetech", &dir, &["--ids", "2,4,6", "--baud", "500000"]);
    // Every rate the STS3215 has: the servos answer at 500 000 only.
    let (code, rows, err) = scan_json(&["--port", &sim.path, "--protocol", "feetech"]);
    assert_eq!(code, Some(0), "{err}");
    let want: Vec<(u64, u64, String)> = [2, 4, 6]
        .iter()
        .map(|&id| (id, 500_000, "STS3215".to_string()))
        .collect();
    assert_eq!(rows, want);
    // At another rate: nothing, exit 1.
    let (code, rows, err) = scan_json(&[
        "--port",
        &sim.path,
        "--protocol",
        "feetech",
        "--baud",
        "1000000",
    ]);
    assert_eq!((code, rows.len()), (Some(1), 0), "{err}");
    assert!(err.contains("no servos answered"), "{err}");
    // Bad arguments: exit 2, nothing scanned.
    let (code, _, err) = scan_json(&["--port", &sim.path, "--protocol", "maestro"]);
    assert_eq!(code, Some(2), "{err}");
    let (code, _, err) = scan_json(&[
        "--port",
        &sim.path,
        "--protocol",
        "feetech",
        "--baud",
        "12345",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("1000000, 500000"), "{err}");
    let (rec, summary) = sim.terminate();
    assert!(summary.contains("commands decoded"), "{summary}");
    assert!(rec.iter().any(|r| r.command == "ping"));
}

#[test]
fn setup_gives_a_factory_servo_its_id_and_rate_and_a_scan_finds_it_there() {
    let dir = scratch("setup-one");
    // A factory XL430: ID 1 at 57 600.
    let sim = Sim::serving("dynamixel", &dir, &[]);
    let out = run(&[
        "setup",
        "--timeout",
        "500",
        "--port",
        &sim.path,
        "--protocol",
        "dynamixel",
        "--id",
        "5",
        "--baud",
        "1000000",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("ID 1 at 57600 baud → ID 5 at 1000000 baud"),
        "{err}"
    );
    let (code, rows, err) = scan_json(&["--port", &sim.path, "--protocol", "dynamixel"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(rows, [(5, 1_000_000, "XL430-W250".to_string())]);
    let (rec, _) = sim.terminate();
    // Written as the e-Manual asks: torque off, then ID, then Baud Rate 3.
    let writes: Vec<(String, String)> = rec
        .iter()
        .filter(|r| ["torque_enable", "id", "baud_rate"].contains(&r.command.as_str()))
        .map(|r| (r.command.clone(), r.value.clone()))
        .collect();
    assert_eq!(
        writes,
        [
            ("torque_enable".into(), "0".into()),
            ("id".into(), "5".into()),
            ("torque_enable".into(), "0".into()),
            ("baud_rate".into(), "3".into()),
        ]
    );
}

#[test]
fn setup_refuses_two_servos_and_changes_nothing() {
    let dir = scratch("setup-two");
    let sim = Sim::serving("feetech", &dir, &["--ids", "1,2"]);
    let out = run(&[
        "setup",
        "--timeout",
        "500",
        "--port",
        &sim.path,
        "--protocol",
        "feetech",
        "--id",
        "5",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("2 servos answer"), "{err}");
    assert!(err.contains("nothing was changed"), "{err}");
    let (rec, _) = sim.terminate();
    let writes = rec
        .iter()
        .filter(|r| !["ping", "read", "no_servo"].contains(&r.command.as_str()))
        .count();
    assert_eq!(writes, 0, "{rec:?}");
}

#[test]
fn info_decodes_a_fault_set_in_the_simulator_and_reboot_clears_it() {
    let dir = scratch("info-fault");
    let mut sim = Sim::serving("dynamixel", &dir, &["--ids", "1,2"]);
    // Set while it runs, on its standard input.
    writeln!(sim.child.stdin.as_mut().unwrap(), "fault 2=overload").unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let info = |extra: &[&str]| {
        let mut args = vec![
            "info",
            "--timeout",
            "500",
            "--port",
            &sim.path,
            "--protocol",
            "dynamixel",
            "--id",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        let out = run(&args);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let v = info(&[]);
    assert_eq!(v["errors"], serde_json::json!(["Overload Error"]));
    assert_eq!(v["torque"], serde_json::json!(false));
    assert_eq!(v["baud"], serde_json::json!(57600));
    let v = info(&["--reboot"]);
    assert_eq!(v["errors"], serde_json::json!([]));
    // The same on a Feetech bus, set from the command line: its status
    // byte's overload bit.
    let fee = Sim::serving("feetech", &dir, &["--ids", "3", "--fault", "3=overheat"]);
    let out = run(&[
        "info",
        "--timeout",
        "500",
        "--port",
        &fee.path,
        "--protocol",
        "feetech",
        "--id",
        "3",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Overheat Error"), "{text}");
    assert!(text.contains("90 °C"), "{text}");
    // No such servo: exit 1 with the reason.
    let out = run(&[
        "info",
        "--timeout",
        "500",
        "--port",
        &fee.path,
        "--protocol",
        "feetech",
        "--id",
        "9",
        "--baud",
        "1000000",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no answer from ID 9"));
}

#[test]
fn scan_of_a_motion_file_names_the_axis_whose_id_does_not_answer() {
    let dir = scratch("scan-file");
    // dynamixel-arm.toml: XL430-W250s at IDs 1, 2 and 3; 3 is missing.
    let sim = Sim::serving("dynamixel", &dir, &["--ids", "1,2"]);
    let file = example("dynamixel-arm.toml");
    let out = run(&[
        "scan",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "--timeout",
        "500",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}{err}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(lines[0].contains("ID 1") && lines[0].contains("answers: XL430-W250"));
    assert!(lines[1].contains("ID 2") && lines[1].contains("answers: XL430-W250"));
    assert!(lines[2].contains("ID 3") && lines[2].contains("no answer at 57600 baud"));
    assert!(err.contains("2 of 3 axes"), "{err}");
}

/// `stream dynamixel-arm.toml --verify --rate 50` against a simulator
/// given `sim_args`: its exit code, stderr, and the simulator's record.
fn verified_stream(name: &str, sim_args: &[&str]) -> (Option<i32>, String, Vec<Row>) {
    verified_stream_with(name, sim_args, &[])
}

/// As [`verified_stream`], with more `stream` arguments.
fn verified_stream_with(
    name: &str,
    sim_args: &[&str],
    stream_args: &[&str],
) -> (Option<i32>, String, Vec<Row>) {
    let dir = scratch(name);
    let mut args = vec!["--ids", "1,2,3"];
    args.extend_from_slice(sim_args);
    let sim = Sim::serving("dynamixel", &dir, &args);
    let file = example("dynamixel-arm.toml");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "--verify",
        "--rate",
        "50",
    ]
    .into_iter()
    .chain(stream_args.iter().copied())
    .collect::<Vec<_>>());
    let (rec, _) = sim.terminate();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        rec,
    )
}

#[test]
fn every_reply_dropped_from_a_time_ends_a_verified_stream() {
    let (code, err, rec) = verified_stream("drop-stream", &["--drop-replies", "1@1"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no position reply"), "{err}");
    let first = rec.iter().find(|r| r.command == "reply_dropped").unwrap();
    assert!(first.t >= 1.0, "{first:?}");
}

#[test]
fn corrupt_replies_are_counted_by_a_verified_stream_and_it_completes() {
    let (code, err, rec) = verified_stream("corrupt-stream", &["--corrupt-replies", "0.2"]);
    assert_eq!(code, Some(0), "{err}");
    let corrupted = rec
        .iter()
        .filter(|r| r.command == "reply_corrupted")
        .count() as u64;
    // "replies: A asked, L lost, B with a bad checksum, R asked again"
    let line = err.lines().find(|l| l.starts_with("replies:")).unwrap();
    let n: Vec<u64> = line
        .split([' ', ','])
        .filter_map(|w| w.parse().ok())
        .collect();
    let bad = n[2];
    // A reply fails its CRC only if the simulator corrupted it (one lost
    // in its header is counted lost instead).
    assert!(corrupted > 0, "{line}");
    assert!(
        bad >= 1 && bad <= corrupted,
        "{line}: {corrupted} corrupted"
    );
    // Issue 30, bug 2: the replies awaited and asked again held up the
    // clock (a 4 s motion took 26 s).
    assert_not_held_up(&err);
}

/// Read-back held up no frame: p99 lateness under 100 ms (a busy
/// two-core machine stalls tens of ms at times; a reply awaited in the
/// tick costs 250 ms), and the motion took its own time.
fn assert_not_held_up(err: &str) {
    let line = err.lines().find(|l| l.starts_with("lateness:")).unwrap();
    let p99 = decimal_after(line, "p99 ");
    assert!(p99 < 100.0, "{line}");
    // "sent N of M frames (…) to PORT in T s": N frames at 50 Hz.
    let sent = err.lines().find(|l| l.starts_with("sent ")).unwrap();
    let n: f64 = sent.split(' ').nth(1).unwrap().parse().unwrap();
    let t: f64 = sent
        .rsplit(" in ")
        .next()
        .and_then(|r| r.split(' ').next())
        .unwrap()
        .parse()
        .unwrap();
    // The on-stop action's frames are on the same clock.
    let more: f64 = err
        .split("on stop: ")
        .nth(1)
        .map_or(0.0, |r| r.split(' ').next().unwrap().parse().unwrap());
    assert!(t < (n + more - 1.0) / 50.0 + 0.5, "{sent}");
}

#[test]
fn a_bus_gone_silent_ends_a_verified_stream_as_a_vanished_port_does() {
    let dir = scratch("silent-stream");
    // The whole bus gone silent at 1 s, as a bus whose power failed.
    let sim = Sim::serving(
        "dynamixel",
        &dir,
        &[
            "--ids", "1,2,3", "--silent", "1@1", "--silent", "2@1", "--silent", "3@1",
        ],
    );
    let file = example("dynamixel-arm.toml");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "--verify",
        "--rate",
        "50",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no position reply"), "{err}");
    let (rec, _) = sim.terminate();
    let silent: Vec<f64> = rec
        .iter()
        .filter(|r| r.command == "reply_silent")
        .map(|r| r.t)
        .collect();
    assert!(!silent.is_empty() && silent[0] >= 1.0, "{silent:?}");
}

#[test]
fn info_watch_reads_again_until_ctrl_c() {
    let dir = scratch("info-watch");
    let sim = Sim::serving("feetech", &dir, &["--ids", "3", "--start", "3=1000"]);
    let child = std::process::Command::new(bin())
        .args([
            "info",
            "--timeout",
            "500",
            "--port",
            &sim.path,
            "--protocol",
            "feetech",
            "--id",
            "3",
            "--baud",
            "1000000",
            "--watch",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    signal(child.id(), "INT");
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let readings: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Every 200 ms for 1.5 s: several, each the servo where --start put it.
    assert!(readings.len() >= 3, "{readings:?}");
    for r in &readings {
        let pos = r["readings"]
            .as_array()
            .unwrap()
            .iter()
            .find(|row| row[0] == "Present Position")
            .unwrap()[1]
            .as_str()
            .unwrap()
            .to_string();
        assert!(pos.starts_with("1000 "), "{pos}");
    }
}

#[test]
fn bad_fault_options_are_refused_naming_the_option_and_why() {
    for (args, why) in [
        (
            &["--ids", "1,2", "--fault", "3=overload"][..],
            "--fault: no servo at ID 3",
        ),
        (&["--fault", "1=fire"][..], "\"fire\" is not a fault"),
        (&["--drop-replies", "2"][..], "not a probability"),
        (&["--silent", "1@-1"][..], "not a time from the start"),
        (&["--start", "1=up"][..], "not ID=POSITION"),
    ] {
        let mut all = vec!["sim", "--protocol", "dynamixel"];
        all.extend_from_slice(args);
        let out = run(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(why), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}: no path printed");
    }
}

#[test]
fn one_servo_gone_silent_ends_a_verified_stream_with_the_on_stop_action() {
    // Servo 2 of three drops out at 1 s; the others answer on.
    let (code, err, rec) =
        verified_stream_with("one-silent", &["--silent", "2@1"], &["--on-stop", "home"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("axis shoulder (ID 2, controller dynamixel) has not answered for"),
        "{err}"
    );
    // Within a bounded silence (MAX_MISSES queries over at least SILENCE;
    // a silent servo's query takes about half a second) ...
    let quiet = decimal_after(&err, "has not answered for ");
    assert!((1.0..2.5).contains(&quiet), "{err}");
    // ... and the frames kept their clock while it was awaited.
    assert_not_held_up(&err);
    // The on-stop action went to the bus: frames after the stop.
    assert!(err.contains("on stop: "), "{err}");
    let silent_from = rec
        .iter()
        .find(|r| r.command == "reply_silent")
        .map(|r| r.t)
        .unwrap();
    assert!(silent_from >= 1.0);
    // Goals written after the silence began: the motion's last ones, then
    // home's (the servos that answer took them).
    let later = rec
        .iter()
        .filter(|r| r.command == "goal_position" && r.t > silent_from)
        .count();
    assert!(later > 0, "{err}");
}

#[test]
fn a_verified_stream_refuses_to_start_while_a_servo_does_not_answer() {
    let dir = scratch("preflight");
    // dynamixel-arm.toml has IDs 1, 2 and 3; 3 is not on the bus.
    let sim = Sim::serving("dynamixel", &dir, &["--ids", "1,2"]);
    let file = example("dynamixel-arm.toml");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &sim.path,
        "--verify",
        "--rate",
        "50",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("elbow (ID 3, controller dynamixel)") && err.contains("nothing was sent"),
        "{err}"
    );
    let (rec, _) = sim.terminate();
    let writes = rec
        .iter()
        .filter(|r| !r.command.starts_with("read") && r.command != "no_servo")
        .count();
    assert_eq!(writes, 0, "{rec:?}");
}

#[test]
fn the_motion_starts_from_where_the_bus_servos_are_with_a_limited_move() {
    // Issue 30, bug 7: the first frame sent every servo to its home at
    // once. A Dynamixel found at -60° (position 1365: 2048 − 60·2048/180)
    // with its home at 0: a move within max_velocity and max_acceleration
    // from there first (a sine of at least a second), with --verify and
    // without, then the motion's own frames from its home.
    for verify in [false, true] {
        let dir = scratch(&format!("approach-{verify}"));
        let file = motion(
            &dir,
            "a.toml",
            r#"
rate_hz = 50
[controller]
protocol = "dynamixel"
baud = 1000000
[[axis]]
name = "shoulder"
channel = 1
min = -90.0
max = 90.0
out_min = 1024
out_max = 3072
home = 0.0
max_velocity = 90.0
max_acceleration = 300.0
[[move]]
to = { shoulder = 30.0 }
"#,
        );
        let sim = Sim::serving(
            "dynamixel",
            &dir,
            &["--ids", "1", "--baud", "1000000", "--start", "1=1365"],
        );
        let mut args = vec!["stream", file.to_str().unwrap(), "--port", &sim.path, "-q"];
        if verify {
            args.push("--verify");
        }
        let out = run(&args);
        let err = stderr(&out);
        assert!(out.status.success(), "{err}");
        let (rec, _) = sim.terminate();
        let deg = |v: &str| (v.parse::<f64>().unwrap() - 2048.0) * 180.0 / 2048.0;
        let goals: Vec<f64> = rec
            .iter()
            .filter(|r| r.command == "goal_position")
            .map(|r| deg(&r.value))
            .collect();
        let before = approach_frames(&err);
        assert!(before >= 51, "a second at 50 Hz at least: {err}");
        assert!(
            err.contains("approach: ") && err.contains("shoulder the farthest, 60"),
            "{err}"
        );
        // From where it stood (within a unit), smoothly, to its home.
        assert!((goals[0] - -60.0).abs() < 0.1, "{:?}", &goals[..3]);
        assert!(goals[before - 1].abs() < 0.1);
        let dt = 0.02;
        for w in goals.windows(3) {
            let v = (w[2] - w[1]) / dt;
            let a = (w[2] - 2.0 * w[1] + w[0]) / (dt * dt);
            // One controller unit (0.088°) of rounding each way.
            assert!(v.abs() <= 90.0 + 0.09 / dt, "{v} °/s: {w:?}");
            assert!(
                a.abs() <= 300.0 + 4.0 * 0.045 / (dt * dt),
                "{a} °/s²: {w:?}"
            );
        }
    }
}
