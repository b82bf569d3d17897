//! The vendors' own Python SDKs drive `servoease sim` as they drive real
//! servos: ROBOTIS's dynamixel-sdk, Feetech's feetech-servo-sdk and
//! pylx16a, from PyPI (tests/sdk/requirements.txt), each running a
//! script in tests/sdk/ that scans the bus, sets servos up, moves them,
//! polls until they arrive, syncs reads and writes, and provokes the
//! device's error replies. Each check in a script is an assert against the
//! manual's figures; here the simulator's record is checked too.
//!
//! The SDKs live in target/sdk-venv, made by scripts/sdk-venv.sh (the test
//! command runs it); without them each test says it is skipped.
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
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// The venv's Python, if `scripts/sdk-venv.sh` has made it (the test
/// command does; it installs from PyPI, which a test does not): `None`
/// after saying the test is skipped.
fn python() -> Option<PathBuf> {
    let py = root().join("target/sdk-venv/bin/python");
    let made = py.is_file() && runs(py.to_str().unwrap_or(""), &["--version"]);
    have(&[(
        made,
        Needs {
            what: "the vendors' Python SDKs in target/sdk-venv".into(),
            install: "scripts/sdk-venv.sh (python3 -m venv, then pip from PyPI)".into(),
        },
    )])
    .then_some(py)
}

/// The scripts are timed against the simulator's clock: one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Runs `tests/sdk/SCRIPT PORT ARGS` against `servoease sim --protocol P
/// SIM_ARGS`; returns the simulator's record, `None` where the SDKs are
/// not installed (the test is skipped).
fn drive(protocol: &str, sim_args: &[&str], script: &str, args: &[&str]) -> Option<Vec<Row>> {
    drive_sim(protocol, sim_args, script, args, true)
}

/// As [`drive`], the simulator serving every open until it is stopped
/// (`once`: until the script closes the port).
fn drive_sim(
    protocol: &str,
    sim_args: &[&str],
    script: &str,
    args: &[&str],
    once: bool,
) -> Option<Vec<Row>> {
    let py = python()?;
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(&format!("sdk-{protocol}-{script}-{}", sim_args.join("")));
    let sim = if once {
        Sim::start_with(protocol, &dir, sim_args)
    } else {
        Sim::serving(protocol, &dir, sim_args)
    };
    let out = Command::new(py)
        .arg(root().join("tests/sdk").join(script))
        .arg(&sim.path)
        .args(args)
        .output()
        .expect("running the SDK script");
    let said = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success() && said.contains("all checks held"),
        "{script} failed:\n{said}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(if once {
        sim.wait(Duration::from_secs(5))
    } else {
        sim.terminate().0
    })
}

fn ids_of(rec: &[Row], command: &str) -> Vec<String> {
    let mut v: Vec<String> = rec
        .iter()
        .filter(|r| r.command == command)
        .map(|r| r.id.clone())
        .collect();
    v.sort();
    v.dedup();
    v
}

#[test]
fn dynamixel_sdk_drives_a_bus_of_xl430s() {
    let Some(rec) = drive(
        "dynamixel",
        &["--ids", "1,2,5"],
        "dynamixel_xl430.py",
        &["57600"],
    ) else {
        return;
    };
    // The scan asked IDs 0–7; only 1, 2 and 5 were there to answer.
    assert_eq!(ids_of(&rec, "no_servo"), ["0", "3", "4", "6", "7"]);
    // The goals the script sent, to the tick.
    let goal = |id: &str| {
        rec.iter()
            .filter(|r| r.command == "goal_position" && r.id == id)
            .map(|r| r.value.parse::<i64>().unwrap())
            .next_back()
    };
    assert_eq!(goal("1"), Some(1000));
    assert_eq!(goal("2"), Some(3000));
    assert_eq!(goal("5"), Some(2100));
    // The refused writes: EEPROM under torque, out of range, past a limit.
    let refused: Vec<&str> = rec
        .iter()
        .filter(|r| r.command == "write_refused")
        .map(|r| r.arg.as_str())
        .collect();
    assert_eq!(refused, ["error 0x07", "error 0x04", "error 0x06"]);
    assert_eq!(rec.iter().filter(|r| r.command == "rejected").count(), 1);
}

#[test]
fn feetech_sdk_drives_a_bus_of_sts3215s() {
    let Some(rec) = drive(
        "feetech",
        &["--ids", "1,2,5"],
        "feetech_sts3215.py",
        &["1000000"],
    ) else {
        return;
    };
    assert_eq!(ids_of(&rec, "no_servo"), ["0", "3", "4", "6", "7"]);
    let last = |cmd: &str, id: &str| {
        rec.iter()
            .filter(|r| r.command == cmd && r.id == id)
            .map(|r| r.value.clone())
            .next_back()
    };
    // Goal 3500 is written as sent; the servo holds it at its limit.
    assert_eq!(last("goal_position", "2").as_deref(), Some("2500"));
    assert_eq!(last("max_angle_limit", "2").as_deref(), Some("3000"));
    assert_eq!(ids_of(&rec, "write_refused"), ["2"]);
    assert_eq!(rec.iter().filter(|r| r.command == "rejected").count(), 1);
}

#[test]
fn feetech_sdk_drives_an_scs0009_in_big_endian() {
    let Some(rec) = drive(
        "feetech",
        &["--series", "scs"],
        "feetech_sts3215.py",
        &["1000000", "scs"],
    ) else {
        return;
    };
    let goals: Vec<&str> = rec
        .iter()
        .filter(|r| r.command == "goal_position")
        .map(|r| r.value.as_str())
        .collect();
    assert_eq!(goals, ["1000"]);
}

#[test]
fn pylx16a_drives_a_bus_of_lx16as() {
    let Some(rec) = drive("lx16a", &["--ids", "1,2,5"], "lx16a.py", &[]) else {
        return;
    };
    assert_eq!(ids_of(&rec, "no_servo"), ["0", "3", "4", "6", "7"]);
    // The constructor's reads, for each servo found.
    for cmd in [
        "angle_offset_read",
        "angle_limit_read",
        "vin_limit_read",
        "temp_max_limit_read",
        "or_motor_mode_read",
        "load_or_unload_read",
        "led_ctrl_read",
        "led_error_read",
    ] {
        assert_eq!(ids_of(&rec, cmd), ["1", "2", "5"], "{cmd}");
    }
    let moves: Vec<(String, String)> = rec
        .iter()
        .filter(|r| r.command == "move_time_write")
        .map(|r| (r.value.clone(), r.arg.clone()))
        .collect();
    // 180° in 800 ms, then 60° at once: 750 and 250 units of 0.24°.
    assert_eq!(
        moves,
        [("750".into(), "800".into()), ("250".into(), "0".into())]
    );
}

#[test]
fn the_readmes_python_example_runs() {
    let Some(py) = python() else {
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let section = readme
        .split("## Testing your robot code")
        .nth(1)
        .expect("the README's section");
    let code = section
        .split("```python\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("its Python example");
    let dir = scratch("readme-python");
    let script = dir.join("example.py");
    std::fs::write(&script, code).unwrap();
    // `servoease` on the PATH, as the example says.
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut dirs = vec![bin().parent().unwrap().to_path_buf()];
    dirs.extend(std::env::split_paths(&path));
    let out = Command::new(py)
        .arg(&script)
        .env("PATH", std::env::join_paths(dirs).unwrap())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn feetech_sdk_sets_up_a_factory_servo_across_reopens_and_a_baud_change() {
    // LeRobot's setup_motor flow: every step its own open of the port.
    let Some(rec) = drive_sim("feetech", &[], "feetech_setup.py", &[], false) else {
        return;
    };
    // The ID write was decoded; the ping at the wrong rate reached no
    // servo at all (noise, not a command).
    assert_eq!(
        rec.iter()
            .filter(|r| r.command == "id")
            .map(|r| r.value.as_str())
            .collect::<Vec<_>>(),
        ["5"]
    );
}

#[test]
fn dynamixel_sdk_meets_each_fault_as_the_product_reports_it() {
    let Some(rec) = drive_sim(
        "dynamixel",
        &[
            "--ids",
            "1-5",
            "--fault",
            "2=overload",
            "--silent",
            "3",
            "--reply-delay",
            "1=40",
            "--fault",
            "4=voltage",
            "--fault",
            "5=overheat",
        ],
        "dynamixel_faults.py",
        &["servo"],
        true,
    ) else {
        return;
    };
    assert_eq!(ids_of(&rec, "fault"), ["2", "4", "5"]);
    assert_eq!(ids_of(&rec, "reply_silent"), ["3"]);
}

#[test]
fn dynamixel_sdk_times_out_on_dropped_replies_and_sees_corrupt_ones() {
    for (opt, mode) in [("--drop-replies", "drop"), ("--corrupt-replies", "corrupt")] {
        let Some(rec) = drive_sim(
            "dynamixel",
            &["--ids", "1,2,3", opt, "1"],
            "dynamixel_faults.py",
            &[mode],
            true,
        ) else {
            return;
        };
        let what = if mode == "drop" {
            "reply_dropped"
        } else {
            "reply_corrupted"
        };
        assert_eq!(ids_of(&rec, what), ["1", "2", "3"], "{mode}");
    }
}

#[test]
fn feetech_sdk_meets_an_overload_in_the_status_byte() {
    let Some(rec) = drive_sim(
        "feetech",
        &["--ids", "1,2", "--fault", "2=overload"],
        "feetech_faults.py",
        &[],
        true,
    ) else {
        return;
    };
    assert_eq!(ids_of(&rec, "fault"), ["2"]);
}
