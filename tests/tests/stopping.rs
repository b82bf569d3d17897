//! Stopping a stream: Ctrl-C's on-stop action on every protocol, its
//! log, the move home and a second Ctrl-C, each against the bytes the
//! manuals give and the simulator's record.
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

#[test]
fn on_stop_off_with_a_log_exits_130_and_the_log_stays_one_table() {
    for protocol in ["maestro", "dynamixel", "lx16a", "feetech"] {
        let dir = scratch(&format!("off-log-{protocol}"));
        let file = two_axis_motion(&dir, protocol, "", "");
        let log = dir.join("log.csv");
        let out = interrupted(
            &[
                "stream",
                file.to_str().unwrap(),
                "--sim",
                "-q",
                "--on-stop",
                "off",
                "--log",
                log.to_str().unwrap(),
            ],
            Duration::from_millis(700),
        );
        assert_eq!(out.status.code(), Some(130), "{protocol}: {}", stderr(&out));
        // csv's reader refuses a row of another length than the header's.
        let mut r = csv::Reader::from_path(&log).unwrap();
        let header = r.headers().unwrap().clone();
        assert_eq!(
            header.iter().collect::<Vec<_>>(),
            [
                "scheduled_s",
                "sent_s",
                "pan",
                "tilt",
                "bytes",
                "kind",
                "controller"
            ]
        );
        let rows: Vec<csv::StringRecord> = r.records().map(|x| x.expect(protocol)).collect();
        let last = rows.last().unwrap();
        assert_eq!(&last[5], "off", "{protocol}: the off frame is the last row");
        assert_eq!((&last[2], &last[3]), ("", ""), "no setpoint values");
        let setpoints = rows.iter().filter(|r| &r[5] == "setpoint").count();
        assert!(setpoints > 10 && setpoints < 501, "{protocol}: {setpoints}");
        // The off bytes, from the manuals, for IDs 1 and 2.
        let want = match protocol {
            // Set Target 0 on channels 1 and 2: 0x84, channel, 0, 0.
            "maestro" => "84 01 00 00 84 02 00 00".to_string(),
            // LOAD_OR_UNLOAD_WRITE (31) with 0: 55 55 id 4 31 0 checksum.
            "lx16a" => [1u8, 2]
                .iter()
                .map(|&id| {
                    let sum = !(id as u32 + 4 + 31) as u8;
                    format!("55 55 {id:02X} 04 1F 00 {sum:02X}")
                })
                .collect::<Vec<_>>()
                .join(" "),
            // Feetech Sync Write of Torque Enable (40): FF FF FE len 83 28 01
            // 01 00 02 00, checksum ~(sum from the ID on).
            "feetech" => {
                let body = [0xFEu8, 8, 0x83, 0x28, 1, 1, 0, 2, 0];
                let sum = !body.iter().map(|&b| b as u32).sum::<u32>() as u8;
                let mut v: Vec<String> = ["FF", "FF"].iter().map(|s| s.to_string()).collect();
                v.extend(body.iter().map(|b| format!("{b:02X}")));
                v.push(format!("{sum:02X}"));
                v.join(" ")
            }
            // Dynamixel Sync Write of Torque Enable (64) = 0: its CRC is
            // checked against the manual's algorithm below.
            _ => last[4].to_string(),
        };
        assert_eq!(&last[4], want.as_str(), "{protocol}");
        if protocol == "dynamixel" {
            let bytes: Vec<u8> = last[4]
                .split(' ')
                .map(|h| u8::from_str_radix(h, 16).unwrap())
                .collect();
            let (body, crc) = bytes.split_at(bytes.len() - 2);
            assert_eq!(
                body,
                &[
                    0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x0B, 0x00, 0x83, 64, 0, 1, 0, 1, 0, 2, 0
                ]
            );
            assert_eq!(u16::from_le_bytes([crc[0], crc[1]]), crc16_dynamixel(body));
        }
    }
}

#[test]
fn home_frames_are_counted_and_a_second_ctrl_c_stops_the_move_home() {
    let dir = scratch("home");
    let file = two_axis_motion(&dir, "maestro", "", "");
    let log = dir.join("log.csv");
    // One Ctrl-C: the move home runs out (a sine move over at least 1 s).
    let out = interrupted(
        &[
            "stream",
            file.to_str().unwrap(),
            "--sim",
            "-q",
            "--on-stop",
            "home",
            "--log",
            log.to_str().unwrap(),
        ],
        Duration::from_millis(700),
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(&log)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    let home = rows.iter().filter(|r| &r[5] == "home").count() as u64;
    let setpoints = rows.iter().filter(|r| &r[5] == "setpoint").count() as u64;
    // The move home from where it stopped takes 1 s: 101 frames at 100 Hz.
    assert_eq!(home, 101, "{err}");
    assert_eq!(number_after(&err, "sent "), setpoints, "{err}");
    assert_eq!(number_after(&err, "on stop: "), home, "{err}");
    // Bytes: 8 per frame (two Set Target commands), home frames included.
    assert_eq!(
        number_after(&err, "frames ("),
        8 * (setpoints + home),
        "{err}"
    );

    // Two: the second stops the move home at once, holding.
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "-q",
        "--on-stop",
        "home",
    ]);
    std::thread::sleep(Duration::from_millis(700));
    signal(child.id(), "INT");
    // After the brake to rest (a quarter second without axis limits),
    // into the move home.
    std::thread::sleep(Duration::from_millis(600));
    signal(child.id(), "INT");
    let second = Instant::now();
    let out = child.wait_with_output().unwrap();
    let took = second.elapsed();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        took < Duration::from_millis(500),
        "took {took:?} after the second Ctrl-C"
    );
    assert!(err.contains("cut short by a second Ctrl-C"), "{err}");
    let home = number_after(&err, "on stop: ");
    assert!(home > 5 && home < 101, "{home} home frames: {err}");
}

#[test]
fn ctrl_c_brakes_every_axis_to_rest_within_its_limits_before_the_on_stop_action() {
    // Issue 30, bug 5: with --on-stop home every joint went from about
    // 53 °/s to 0 within one frame, then home. Now the first Ctrl-C
    // brakes along the path within max_acceleration (the feed hold's
    // ramp), then the move home; the summary's drift is the motion's, not
    // the move home's length. Checked on the frames as sent (the log's
    // controller values, a quarter-µs = 0.075°): velocities over 50 ms
    // windows, their changes within the limit plus the rounding's share.
    let dir = scratch("brake");
    let file = motion(
        &dir,
        "brake.toml",
        r#"
rate_hz = 100
[controller]
protocol = "maestro"
[[axis]]
name = "pan"
channel = 0
min = -90.0
max = 90.0
out_min = 1200
out_max = 1800
max_velocity = 90.0
max_acceleration = 300.0
[[axis]]
name = "tilt"
channel = 1
min = -90.0
max = 90.0
out_min = 1200
out_max = 1800
max_velocity = 60.0
max_acceleration = 200.0
[[move]]
to = { pan = 80.0, tilt = 50.0 }
[[move]]
to = { pan = -80.0, tilt = -50.0 }
"#,
    );
    let log = dir.join("log.csv");
    let out = interrupted(
        &[
            "stream",
            file.to_str().unwrap(),
            "--sim",
            "-q",
            "--on-stop",
            "home",
            "--log",
            log.to_str().unwrap(),
        ],
        Duration::from_millis(700),
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(&log)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    assert!(rows.iter().any(|r| &r[5] == "home"), "{err}");
    let deg = |q: &str| (q.parse::<f64>().unwrap() / 4.0 - 1500.0) * 0.3;
    let frames: Vec<[f64; 2]> = rows
        .iter()
        .filter(|r| &r[5] == "setpoint" || &r[5] == "home")
        .map(|r| [deg(&r[2]), deg(&r[3])])
        .collect();
    let (dt, w) = (0.01, 5usize);
    let mut fastest = 0.0f64;
    for (axis, a_max) in [(0, 300.0), (1, 200.0)] {
        let v: Vec<f64> = frames
            .windows(w + 1)
            .map(|f| (f[w][axis] - f[0][axis]) / (w as f64 * dt))
            .collect();
        fastest = fastest.max(v.iter().fold(0.0f64, |m, x| m.max(x.abs())));
        // Each end rounded by half a unit: 0.075° over 50 ms each way.
        let slack = 2.0 * (0.075 / (w as f64 * dt)) / (w as f64 * dt);
        for (k, pair) in v.windows(w + 1).enumerate() {
            let a = (pair[w] - pair[0]) / (w as f64 * dt);
            assert!(
                a.abs() <= a_max + slack,
                "axis {axis}: {a:.0} °/s² over frames {k}..{} (limit {a_max}): {err}",
                k + 2 * w
            );
        }
    }
    // It was moving fast when stopped.
    assert!(fastest > 50.0, "{fastest} °/s");
    let line = err.lines().find(|l| l.starts_with("lateness:")).unwrap();
    let drift = decimal_after(line, "drift at the end ");
    assert!(drift.abs() < 50.0, "{line}");

    // A second Ctrl-C during the brake skips it (and the move home): the
    // tool ends at once, holding.
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "-q",
        "--on-stop",
        "home",
    ]);
    std::thread::sleep(Duration::from_millis(700));
    signal(child.id(), "INT");
    std::thread::sleep(Duration::from_millis(30));
    signal(child.id(), "INT");
    let second = Instant::now();
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(second.elapsed() < Duration::from_millis(250), "{err}");
    assert!(err.contains("cut short by a second Ctrl-C"), "{err}");
}
