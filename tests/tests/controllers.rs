//! Several controllers in one motion file: one clock, one simulator each,
//! reports per controller, and a failing port ending all of them.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions/arm-and-head.toml")
}

/// Which axis columns of the plan belong to which controller, and their
/// calibrations, as the example file says (independent of the tool).
struct Cal {
    col: usize,
    min: f64,
    max: f64,
    out: (f64, f64),
    /// Controller units per motion-file unit (Maestro: quarter-µs).
    scale: f64,
}

fn last_value(rec: &[Row], command: &str, id: &str) -> i64 {
    rec.iter()
        .rev()
        .find(|r| r.command == command && r.id == id)
        .unwrap_or_else(|| panic!("no {command} for {id}"))
        .value
        .parse()
        .unwrap()
}

#[test]
fn plan_prints_one_column_per_axis_whatever_its_controller() {
    let out = run(&["plan", example().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.lines().next().unwrap(), "t,shoulder,elbow,pan,tilt");
}

#[test]
fn each_controller_gets_its_own_axes_on_one_clock() {
    let dir = scratch("two-sims");
    let rec = dir.join("rec.csv");
    let log = dir.join("log.csv");
    let out = run(&[
        "stream",
        example().to_str().unwrap(),
        "--sim",
        "--verify",
        "-q",
        "--sim-record",
        rec.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let (ts, rows) = planned(&example());
    let n = ts.len();
    assert!(err.contains(&format!("sent {n} of {n} frames")), "{err}");
    assert!(err.contains("arm: ") && err.contains("head: "), "{err}");
    assert!(
        err.contains("replies of arm: ") && err.contains("replies of head: "),
        "{err}"
    );
    let arm = read_record(&dir.join("arm-rec.csv"));
    let head = read_record(&dir.join("head-rec.csv"));
    // The arm bus saw only its IDs, as Dynamixel goal positions; the head
    // only its channels, as Maestro targets: one per axis per frame.
    // Both after the move from where the arm's servos were to the start
    // (the head's held at home meanwhile).
    let goals: Vec<&Row> = arm
        .iter()
        .filter(|r| r.command == "goal_position")
        .collect();
    let before = approach_frames(&err);
    assert_eq!(goals.len(), 2 * (n + before));
    assert!(goals.iter().all(|r| r.id == "1" || r.id == "2"));
    let targets: Vec<&Row> = head.iter().filter(|r| r.command == "set_target").collect();
    assert_eq!(targets.len(), 2 * (n + before));
    assert!(targets.iter().all(|r| r.id == "0" || r.id == "1"));
    // The last of each equals the plan's end, mapped by the file's numbers.
    let end = rows.last().unwrap();
    for (command, rec, id, c) in [
        (
            "goal_position",
            &arm,
            "1",
            Cal {
                col: 0,
                min: -90.0,
                max: 90.0,
                out: (1024.0, 3072.0),
                scale: 1.0,
            },
        ),
        (
            "goal_position",
            &arm,
            "2",
            Cal {
                col: 1,
                min: 0.0,
                max: 135.0,
                out: (2048.0, 3584.0),
                scale: 1.0,
            },
        ),
        (
            "set_target",
            &head,
            "0",
            Cal {
                col: 2,
                min: -90.0,
                max: 90.0,
                out: (4000.0, 8000.0),
                scale: 4.0,
            },
        ),
        (
            "set_target",
            &head,
            "1",
            Cal {
                col: 3,
                min: -45.0,
                max: 45.0,
                out: (4000.0, 8000.0),
                scale: 4.0,
            },
        ),
    ] {
        let want = map(end[c.col], c.min, c.max, c.out.0, c.out.1);
        assert_eq!(
            last_value(rec, command, id),
            want,
            "{command} {id} (×{})",
            c.scale
        );
    }
    // Both controllers' frames of a tick were sent within the same tick:
    // the log has one row per controller per frame, at the same times.
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(&log)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    let ctl = rows[0].len() - 1;
    let arm_rows: Vec<&csv::StringRecord> = rows
        .iter()
        .filter(|r| &r[ctl] == "arm" && &r[7] == "setpoint")
        .collect();
    let head_rows: Vec<&csv::StringRecord> = rows
        .iter()
        .filter(|r| &r[ctl] == "head" && &r[7] == "setpoint")
        .collect();
    assert_eq!((arm_rows.len(), head_rows.len()), (n, n));
    for (a, h) in arm_rows.iter().zip(&head_rows) {
        assert_eq!(&a[0], &h[0], "scheduled together");
        // An arm row fills the arm's axes only.
        assert!(!a[2].is_empty() && !a[3].is_empty() && a[4].is_empty() && a[5].is_empty());
        assert!(h[2].is_empty() && h[3].is_empty() && !h[4].is_empty() && !h[5].is_empty());
    }
}

#[test]
fn ports_are_given_by_controller_name() {
    let f = example();
    let f = f.to_str().unwrap();
    for (args, want) in [
        (vec!["--port", "/dev/null"], "give each as --port NAME=PATH"),
        (
            vec!["--port", "arm=/dev/null"],
            "none given for controller \"head\"",
        ),
        (
            vec!["--port", "arm=/dev/null", "--port", "neck=/dev/null"],
            "no controller named \"neck\" (the file has arm, head)",
        ),
        (
            vec![
                "--port",
                "arm=/dev/null",
                "--port",
                "head=/dev/null",
                "--baud",
                "9600",
            ],
            "several controllers",
        ),
    ] {
        let mut a = vec!["stream", f];
        a.extend(args.iter());
        let out = run(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn a_port_that_fails_ends_all_and_the_others_get_the_on_stop_action() {
    let dir = scratch("two-fail");
    let arm = Sim::start_with("dynamixel", &dir, &["--baud", "1000000", "--ids", "1,2"]);
    let mut head = Sim::start("maestro", &dir);
    let child = std::process::Command::new(bin())
        .args([
            "stream",
            example().to_str().unwrap(),
            "--port",
            &format!("arm={}", arm.path),
            "--port",
            &format!("head={}", head.path),
            "--on-stop",
            "off",
            "-q",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    head.kill();
    let killed = Instant::now();
    let out = child.wait_with_output().unwrap();
    assert!(killed.elapsed() < Duration::from_secs(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("failed after"), "{err}");
    // The arm's bus got its torque switched off after the head failed.
    let rec = arm.wait(Duration::from_secs(5));
    let last: Vec<(&str, &str)> = rec
        .iter()
        .rev()
        .take(2)
        .map(|r| (r.command.as_str(), r.value.as_str()))
        .collect();
    assert_eq!(last, [("torque_enable", "0"); 2], "{err} {rec:?}");
}

#[test]
fn ctrl_c_performs_the_on_stop_action_on_every_controller() {
    let dir = scratch("two-int");
    let rec = dir.join("rec.csv");
    let out = interrupted(
        &[
            "stream",
            example().to_str().unwrap(),
            "--sim",
            "--on-stop",
            "off",
            "-q",
            "--sim-record",
            rec.to_str().unwrap(),
        ],
        Duration::from_millis(800),
    );
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let arm = read_record(&dir.join("arm-rec.csv"));
    let head = read_record(&dir.join("head-rec.csv"));
    let tail = |r: &[Row]| -> Vec<(String, String)> {
        r.iter()
            .rev()
            .take(2)
            .map(|x| (x.command.clone(), x.value.clone()))
            .collect()
    };
    assert_eq!(
        tail(&arm),
        vec![("torque_enable".to_string(), "0".to_string()); 2]
    );
    assert_eq!(
        tail(&head),
        vec![("set_target".to_string(), "0".to_string()); 2]
    );
}

/// A file of two bus servos, the second a gripper with `max_torque`.
fn gripper_file(dir: &Path, protocol: &str, torque: &str) -> PathBuf {
    let f = dir.join(format!("{protocol}.toml"));
    // Within every bus's position range (the LX-16A's is 0..1000).
    let (lo, hi) = if protocol == "lx16a" {
        (200, 800)
    } else {
        (1024, 3072)
    };
    std::fs::write(
        &f,
        format!(
            "rate_hz = 50\n[controller]\nprotocol = \"{protocol}\"\n\
             [[axis]]\nname = \"wrist\"\nchannel = 1\nmin = -90.0\nmax = 90.0\nout_min = {lo}\nout_max = {hi}\n\
             [[axis]]\nname = \"gripper\"\nchannel = 6\nmin = 0.0\nmax = 100.0\nout_min = {lo}\nout_max = {hi}\nmax_torque = {torque}\n\
             [[move]]\nto = {{ wrist = 10.0, gripper = 80.0 }}\nduration = 0.2\n"
        ),
    )
    .unwrap();
    f
}

#[test]
fn max_torque_limits_the_gripper_before_its_first_goal() {
    let dir = scratch("max-torque");
    // The manuals' scales: Feetech STS Torque Limit (48) 0–1000 is 0–100 %
    // of the maximum; Dynamixel X Goal PWM (100) 885 is 100 %.
    for (protocol, item, want) in [
        ("feetech", "torque_limit", 500),
        ("dynamixel", "goal_pwm", (885.0f64 * 0.5).round() as i64),
    ] {
        let file = gripper_file(&dir, protocol, "50");
        let rec = dir.join(format!("{protocol}-rec.csv"));
        let out = run(&[
            "stream",
            file.to_str().unwrap(),
            "--sim",
            "-q",
            "--sim-record",
            rec.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let rows = read_record(&rec);
        let limits: Vec<&Row> = rows.iter().filter(|r| r.command == item).collect();
        assert_eq!(limits.len(), 1, "{protocol}: {limits:?}");
        assert_eq!(limits[0].id, "6", "{protocol}: only the gripper");
        assert_eq!(limits[0].value.parse::<i64>().unwrap(), want, "{protocol}");
        let first_goal = rows
            .iter()
            .position(|r| r.command == "goal_position" && r.id == "6")
            .expect("a goal for the gripper");
        let at = rows.iter().position(|r| r.command == item).unwrap();
        assert!(at < first_goal, "{protocol}: the limit comes first");
    }
    // Out of range, and on a controller without a torque limit: refused,
    // naming the key.
    let bad = gripper_file(&dir, "feetech", "150");
    let out = run(&["plan", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("axis[1].max_torque") && err.contains("at most 100"),
        "{err}"
    );
    let lx = gripper_file(&dir, "lx16a", "50");
    let out = run(&["plan", lx.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("max_torque") && err.contains("no torque limit"),
        "{err}"
    );
}

#[test]
fn an_axis_unit_is_one_ros_converts() {
    let dir = scratch("unit");
    let f = dir.join("unit.toml");
    std::fs::write(
        &f,
        "rate_hz = 50\n[controller]\nprotocol = \"feetech\"\n[[axis]]\nname = \"a\"\nchannel = 1\nmin = -1.0\nmax = 1.0\nunit = \"furlong\"\n[[move]]\nto = { a = 0.5 }\nduration = 1.0\n",
    )
    .unwrap();
    let out = run(&["plan", f.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("axis[0].unit")
            && err.contains("\"furlong\" is not a unit")
            && err.contains("\"rad\""),
        "{err}"
    );
    std::fs::write(
        &f,
        std::fs::read_to_string(&f)
            .unwrap()
            .replace("furlong", "rad"),
    )
    .unwrap();
    assert!(run(&["plan", f.to_str().unwrap()]).status.success());
}
