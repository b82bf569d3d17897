//! What each controller does that the others do not: the Feetech SCS
//! series' big-endian words, and an offset past a controller's range.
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
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn the_feetech_scs_simulator_reads_big_endian_words() {
    let dir = scratch("scs");
    let mut sim = Command::new(bin())
        .args([
            "sim",
            "--protocol",
            "feetech",
            "--series",
            "scs",
            "--ids",
            "1,2",
            "--record",
        ])
        .arg(dir.join("rec.csv"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut path = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(sim.stdout.take().unwrap()),
        &mut path,
    )
    .unwrap();
    // Sync Write of Goal Position (0x2A), 2 bytes a servo: ID 1 → 512 and
    // ID 2 → 1023, high byte first (SCS), checksum ~(sum from the ID on).
    let body = [0xFEu8, 10, 0x83, 0x2A, 2, 1, 0x02, 0x00, 2, 0x03, 0xFF];
    let sum = !body.iter().map(|&b| b as u32).sum::<u32>() as u8;
    let mut frame = vec![0xFF, 0xFF];
    frame.extend_from_slice(&body);
    frame.push(sum);
    {
        let mut port = serialport::new(path.trim(), 1_000_000).open().unwrap();
        port.write_all(&frame).unwrap();
        port.flush().unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    let start = Instant::now();
    while sim.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = sim.kill();
    let rec = read_record(&dir.join("rec.csv"));
    let goals: Vec<(String, String)> = rec
        .iter()
        .filter(|r| r.command == "goal_position")
        .map(|r| (r.id.clone(), r.value.clone()))
        .collect();
    assert_eq!(
        goals,
        [("1".into(), "512".into()), ("2".into(), "1023".into())]
    );

    // And `stream --sim` with series = "scs": the record holds the values
    // the calibration gives (pan at 80° of -90..90 onto 0..1023, tilt 30°).
    let file = motion(
        &dir,
        "scs.toml",
        r#"
rate_hz = 50
[controller]
protocol = "feetech"
series = "scs"
[[axis]]
name = "pan"
channel = 1
min = -90.0
max = 90.0
[[axis]]
name = "tilt"
channel = 2
min = -90.0
max = 90.0
[[move]]
to = { pan = 80.0, tilt = 30.0 }
duration = 0.4
"#,
    );
    let rec_path = dir.join("stream-rec.csv");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "-q",
        "--sim-record",
        rec_path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let rec = read_record(&rec_path);
    let last = |id: &str| -> i64 {
        rec.iter()
            .rev()
            .find(|r| r.command == "goal_position" && r.id == id)
            .unwrap()
            .value
            .parse()
            .unwrap()
    };
    assert_eq!(last("1"), map(80.0, -90.0, 90.0, 0.0, 1023.0));
    assert_eq!(last("2"), map(30.0, -90.0, 90.0, 0.0, 1023.0));
}

#[test]
fn an_offset_past_the_controller_range_is_counted_apart_and_not_called_tracking_error() {
    let dir = scratch("offset");
    // Reversed (out_min 2000 > out_max 1000), trimmed by +20 µs: pan at -90°
    // maps to 2000 + 20, past the range 1000..2000, and is held at 2000.
    let file = motion(
        &dir,
        "offset.toml",
        r#"
rate_hz = 50
[controller]
protocol = "maestro"
[[axis]]
name = "pan"
channel = 0
min = -90.0
max = 90.0
out_min = 2000
out_max = 1000
offset = 20
home = 0.0
[[move]]
to = { pan = -90.0 }
duration = 0.5
"#,
    );
    let out = run(&["stream", file.to_str().unwrap(), "--sim", "--verify", "-q"]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        !err.contains("clamped:"),
        "no setpoint left its axis limits: {err}"
    );
    // Frames whose 2000 - 1000·(x + 90)/180 + 20 > 2000.5, i.e. x < -88.83°:
    // counted from the plan the tool prints.
    let (_, rows) = planned(&file);
    let want_exact = rows
        .iter()
        .filter(|r| 2000.0 - 1000.0 * (r[0] + 90.0) / 180.0 + 20.0 > 2000.5)
        .count();
    assert!(want_exact > 0);
    assert!(
        err.contains(&format!("saturated: {want_exact} values were pushed past the controller range by the axis offset")),
        "{err}"
    );
    // Read back in the units sent: the simulated Maestro, without speed
    // limits, is where it was sent, so the tracking error is 0.
    assert!(err.contains("pan 0.000 (0)"), "{err}");
}
