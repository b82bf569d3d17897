//! What a first-time user hit: each test here guards one fix, against an
//! answer worked out independently of the tool (bytes from the manuals,
//! closed forms, counts from the simulator's record).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A 5 s, 100 Hz two-axis move (501 frames) for `protocol`, with extra
/// controller keys and axis keys.
fn long_motion(dir: &Path, protocol: &str, controller: &str, axis: &str) -> PathBuf {
    let (out_min, out_max) = match protocol {
        "dynamixel" | "feetech" => (1024, 3072),
        "lx16a" => (200, 800),
        _ => (1200, 1800),
    };
    motion(
        dir,
        &format!("long-{protocol}.toml"),
        &format!(
            r#"
rate_hz = 100
[controller]
protocol = "{protocol}"
{controller}
[[axis]]
name = "pan"
channel = 1
min = -90.0
max = 90.0
out_min = {out_min}
out_max = {out_max}
{axis}
[[axis]]
name = "tilt"
channel = 2
min = -90.0
max = 90.0
out_min = {out_min}
out_max = {out_max}
[[move]]
to = {{ pan = 80.0, tilt = 30.0 }}
duration = 5.0
ease = "sine"
"#
        ),
    )
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The number after `prefix` in `text`.
fn number_after(text: &str, prefix: &str) -> u64 {
    text.split(prefix)
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number after {prefix:?} in {text}"))
}

#[test]
fn on_stop_off_with_a_log_exits_130_and_the_log_stays_one_table() {
    for protocol in ["maestro", "dynamixel", "lx16a", "feetech"] {
        let dir = scratch(&format!("off-log-{protocol}"));
        let file = long_motion(&dir, protocol, "", "");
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
            assert_eq!(u16::from_le_bytes([crc[0], crc[1]]), crc16_dxl(body));
        }
    }
}

/// Dynamixel Protocol 2.0 CRC-16 (polynomial 0x8005, MSB first, initial 0),
/// bit by bit as the ROBOTIS e-Manual gives it.
fn crc16_dxl(data: &[u8]) -> u16 {
    let mut crc = 0u16;
    for &b in data {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
        }
    }
    crc
}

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

#[test]
fn a_closed_pipe_is_not_an_error_anywhere() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions/pan-tilt.toml");
    let demo = demo.to_str().unwrap();
    for args in [
        vec!["stream", demo, "--dry-run"],
        vec!["plan", demo],
        vec!["plan", demo, "--format", "json"],
    ] {
        let mut child = Command::new(bin())
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = [0u8; 64];
        child
            .stdout
            .as_mut()
            .unwrap()
            .read_exact(&mut first)
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", stderr(&out));
        assert!(out.stderr.is_empty(), "{args:?}: {}", stderr(&out));
    }
}

#[test]
fn every_output_is_checked_before_any_work() {
    let dir = scratch("outputs");
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions/pan-tilt.toml");
    let demo = demo.to_str().unwrap();
    let missing = dir.join("no-such-folder").join("x.svg");
    let log_missing = dir.join("no-such-folder").join("log.csv");
    let folder = dir.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["plan", demo, "--plot", "x.jpg"],
            "--plot x.jpg: the file must end in .svg or .png",
        ),
        (
            vec!["plan", demo, "--plot", missing.to_str().unwrap()],
            "does not exist",
        ),
        (
            vec!["plan", demo, "-o", folder],
            "is a folder; give a file name",
        ),
        (
            vec![
                "stream",
                demo,
                "--dry-run",
                "--log",
                log_missing.to_str().unwrap(),
            ],
            "--log",
        ),
    ];
    for (args, want) in cases {
        let out = run(&args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(
            out.stdout.is_empty(),
            "{args:?}: work was done before the check"
        );
    }
    assert!(!dir.join("no-such-folder").exists());
}

#[test]
fn baud_and_option_combinations_are_checked_like_the_file() {
    let dir = scratch("baud");
    let file = long_motion(&dir, "dynamixel", "", "");
    let f = file.to_str().unwrap();
    // The file's own check, for the same value.
    let in_file = long_motion(&scratch("baud-file"), "dynamixel", "baud = 1234", "");
    let file_err = stderr(&run(&["plan", in_file.to_str().unwrap()]));
    let why = file_err.split("controller.baud: ").nth(1).unwrap().trim();
    for b in ["0", "1234"] {
        let out = run(&["stream", f, "--dry-run", "--baud", b]);
        assert_eq!(out.status.code(), Some(2), "--baud {b}");
        let err = stderr(&out);
        assert!(
            err.contains(&format!("--baud {}", why.replace("1234", b))),
            "{err} vs the file's {why}"
        );
        assert!(out.stdout.is_empty());
    }
    let out = run(&["stream", f, "--dry-run", "--verify"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("--verify needs a port"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn home_frames_are_counted_and_a_second_ctrl_c_stops_the_move_home() {
    let dir = scratch("home");
    let file = long_motion(&dir, "maestro", "", "");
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
    std::thread::sleep(Duration::from_millis(300));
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
fn json_rows_put_t_first_then_the_axes_in_file_order() {
    let dir = scratch("json-order");
    let file = motion(
        &dir,
        "order.toml",
        r#"
rate_hz = 10
[controller]
protocol = "maestro"
[[axis]]
name = "zeta"
channel = 0
min = -90.0
max = 90.0
[[axis]]
name = "alpha"
channel = 1
min = -90.0
max = 90.0
[[move]]
to = { zeta = 10.0, alpha = 5.0 }
duration = 0.2
"#,
    );
    for (extra, want) in [
        (None, vec!["t", "zeta", "alpha"]),
        (
            Some("--derivatives"),
            vec![
                "t",
                "zeta",
                "alpha",
                "zeta_vel",
                "alpha_vel",
                "zeta_acc",
                "alpha_acc",
            ],
        ),
    ] {
        let mut args = vec!["plan", file.to_str().unwrap(), "--format", "json"];
        args.extend(extra);
        let out = run(&args);
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        let row = text.lines().nth(1).unwrap();
        // Keys in the order they appear in the text.
        let keys: Vec<&str> = row
            .split('"')
            .enumerate()
            .filter(|(k, _)| k % 2 == 1)
            .map(|(_, s)| s)
            .collect();
        assert_eq!(keys, want, "{row}");
    }
}

#[test]
fn a_motion_the_line_cannot_carry_is_refused_with_the_rate_that_fits() {
    let six = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/motions/six-axis-hour.toml");
    let six = six.to_str().unwrap();
    // Six-axis Sync Write of Goal Position (e-Manual 2.0): header 4, ID,
    // length 2, instruction, address 2, data length 2, 6 × (ID + 4 bytes),
    // CRC 2 = 44 bytes; 10 bits a byte.
    let frame = 4 + 1 + 2 + 1 + 2 + 2 + 6 * 5 + 2;
    assert_eq!(frame, 44);
    let fits = 57_600 / (frame * 10);
    let out = run(&["stream", six, "--dry-run", "--baud", "57600"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("each frame takes 44 bytes"), "{err}");
    assert!(
        err.contains(&format!("the highest rate that fits is {fits} Hz")),
        "{err}"
    );
    assert!(out.stdout.is_empty());
    // With --verify: a Sync Read (14 + 6 IDs = 20 bytes) and six 15-byte
    // status packets, each after the 500 µs Return Delay Time.
    let file = motion(
        &scratch("line-verify"),
        "m.toml",
        &std::fs::read_to_string(six)
            .unwrap()
            .replace("baud = 1000000", "baud = 57600")
            .replace("rate_hz = 1000", "rate_hz = 10"),
    );
    let need: f64 = (44.0 + 20.0 + 6.0 * 15.0) * 10.0 / 57_600.0 + 6.0 * 500e-6;
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        "/dev/null",
        "--verify",
        "--rate",
        "50",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "the highest rate that fits is {} Hz",
            (1.0 / need).floor()
        )),
        "{err} ({need} s a frame)"
    );
    // The shipped example fits at its 1 Mbit/s.
    let out = run(&["stream", six, "--dry-run", "--rate", "1"]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn the_simulator_takes_bytes_at_the_baud_rate_and_answers_after_its_reply_delay() {
    let dir = scratch("sim-baud");
    let sim_at = |baud: &str| {
        let mut child = Command::new(bin())
            .args(["sim", "--protocol", "dynamixel", "--ids", "1,7"])
            .args(["--baud", baud, "--record"])
            .arg(dir.join(format!("rec-{baud}.csv")))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut path = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(child.stdout.take().unwrap()),
            &mut path,
        )
        .unwrap();
        (child, path.trim().to_string())
    };
    // Read Present Position (132, 4 bytes) of ID 1: 14 bytes out, a 15-byte
    // status back. At 9600 baud that is 14 ms + 500 µs + 15.6 ms.
    let read = |id: u8| {
        let mut p = vec![0xFF, 0xFF, 0xFD, 0x00, id, 7, 0, 0x02, 132, 0, 4, 0];
        let crc = crc16_dxl(&p);
        p.extend_from_slice(&crc.to_le_bytes());
        p
    };
    let (mut child, path) = sim_at("9600");
    let mut port = serialport::new(&path, 9600)
        .timeout(Duration::from_secs(2))
        .open()
        .unwrap();
    let q = read(1);
    let start = Instant::now();
    port.write_all(&q).unwrap();
    let mut reply = [0u8; 15];
    port.read_exact(&mut reply).unwrap();
    let took = start.elapsed().as_secs_f64();
    let line = (14.0 + 15.0) * 10.0 / 9600.0 + 500e-6;
    assert!(
        took >= line,
        "a reply after {took} s, the line needs {line} s"
    );
    assert_eq!(&reply[..4], &[0xFF, 0xFF, 0xFD, 0x00]);
    // 40 reads back to back: the last arrives no sooner than the line lets
    // 40 × 14 bytes through.
    let burst: Vec<u8> = (0..40).flat_map(|_| read(7)).collect();
    port.write_all(&burst).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    drop(port);
    let t_end = Instant::now() + Duration::from_secs(5);
    while child.try_wait().unwrap().is_none() && Instant::now() < t_end {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let rec = read_record(&dir.join("rec-9600.csv"));
    let reads: Vec<f64> = rec
        .iter()
        .filter(|r| r.command == "read_position" && r.id == "7")
        .map(|r| r.t)
        .collect();
    assert_eq!(reads.len(), 40);
    let spread = reads[39] - reads[0];
    let want = 39.0 * 14.0 * 10.0 / 9600.0;
    assert!(
        spread >= want * 0.999,
        "{spread} s for 40 reads, the line needs {want} s"
    );
}

/// [`long_motion`] cut to 2 s at 50 Hz: 101 frames.
fn short_motion(dir: &Path, protocol: &str, controller: &str) -> PathBuf {
    let long = std::fs::read_to_string(long_motion(dir, protocol, controller, "")).unwrap();
    let short = long
        .replace("duration = 5.0", "duration = 2.0")
        .replace("rate_hz = 100", "rate_hz = 50");
    motion(dir, &format!("short-{protocol}.toml"), &short)
}

/// Streams `protocol` through a line that corrupts 1 % of the bytes each
/// way, with `--verify` (Maestro: with `crc = true` if `crc`).
fn noisy(protocol: &str, crc: bool) -> (std::process::Output, FaultyLine, Vec<Row>, String) {
    let dir = scratch(&format!("noisy-{protocol}-{crc}"));
    let file = short_motion(&dir, protocol, if crc { "crc = true" } else { "" });
    let sim = if crc {
        Sim::start_with(protocol, &dir, &["--crc"])
    } else {
        Sim::bus(protocol, &dir, "1,2")
    };
    let line = FaultyLine::start(&sim.path, 0.01, 7);
    let log = dir.join("log.csv");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &line.path,
        "--verify",
        "-q",
        "--log",
        log.to_str().unwrap(),
    ]);
    let rec = sim.wait(Duration::from_secs(5));
    let log = std::fs::read_to_string(&log).unwrap();
    (out, line, rec, log)
}

#[test]
fn a_noisy_line_is_a_normal_line() {
    for (protocol, crc) in [
        ("dynamixel", false),
        ("lx16a", false),
        ("feetech", false),
        ("maestro", true),
        ("maestro", false),
    ] {
        let (out, line, rec, log) = noisy(protocol, crc);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(0), "{protocol}: {err}");
        let (to_dev, to_host) = line.flips();
        assert!(
            to_dev > 0 && to_host > 0,
            "{protocol}: the proxy flipped bytes"
        );
        // Every frame sent: 2 s at 50 Hz, both ends.
        assert!(err.contains("sent 101 of 101 frames"), "{protocol}: {err}");
        // The simulator rejected some frames by their checksums (or, for a
        // Maestro without CRC, as malformed).
        let rejected = rec.iter().filter(|r| r.command == "rejected").count();
        assert!(rejected > 0, "{protocol}");
        // The summary counts what was lost and what was corrupted, and the
        // log agrees row by row.
        let asked = number_after(&err, "replies: ");
        let lost = number_after(&err, " asked, ");
        let bad = number_after(&err, " lost, ");
        let again = number_after(&err, " bad checksum, ");
        assert_eq!(asked, 2 * 101, "{protocol}: {err}");
        // A Maestro's replies carry no checksum: without CRC on its
        // commands a corrupted one cannot be told from a good one.
        if protocol != "maestro" || crc {
            assert!(
                lost + bad + again > 0,
                "{protocol}: nothing went wrong? {err}"
            );
        }
        let mut r = csv::Reader::from_reader(log.as_bytes());
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        let empty_reads = rows
            .iter()
            .filter(|r| &r[5] == "setpoint")
            .map(|r| (7..9).filter(|&k| r[k].is_empty()).count() as u64)
            .sum::<u64>();
        assert_eq!(empty_reads, lost, "{protocol}: the log's missing reads");
        assert!(
            err.contains(&format!("on the {} replies received", asked - lost)),
            "{err}"
        );
    }
}

#[test]
fn without_verify_a_noisy_line_completes_and_the_simulator_says_what_it_rejected() {
    let dir = scratch("noisy-quiet");
    let file = long_motion(&dir, "dynamixel", "", "");
    let sim = Sim::bus("dynamixel", &dir, "1,2");
    let line = FaultyLine::start(&sim.path, 0.01, 11);
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &line.path,
        "--rate",
        "50",
        "-q",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stderr(&out).contains("sent 251 of 251 frames"));
    drop(line);
    let (rec, said) = sim.wait_output(Duration::from_secs(5));
    let rejected = rec.iter().filter(|r| r.command == "rejected").count();
    assert!(rejected > 0);
    let told = said.matches("rejected a frame: ").count();
    assert_eq!(told, rejected.min(20), "{said}");
    assert!(
        said.contains(&format!("{rejected} frames rejected")),
        "{said}"
    );
}

/// A line that holds the device's replies back for `stall_ms` once, half a
/// second into a `--verify` stream of `protocol`: the summary.
fn stalled(protocol: &str, stall_ms: u64) -> String {
    let dir = scratch(&format!("stall-{protocol}-{stall_ms}"));
    let file = short_motion(&dir, protocol, "");
    // Servos at each goal at once: any tracking error is then a reply
    // paired with the wrong query.
    let sim = if protocol == "maestro" {
        Sim::start(protocol, &dir)
    } else {
        Sim::start_with(protocol, &dir, &["--ids", "1,2", "--instant"])
    };
    let line = FaultyLine::start(&sim.path, 0.0, 1);
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &line.path,
        "--verify",
        "-q",
    ]);
    std::thread::sleep(Duration::from_millis(500));
    line.stall(stall_ms);
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    err
}

#[test]
fn a_late_reply_is_never_taken_for_the_answer_to_the_next_query() {
    // The simulators without a speed limit (a Maestro with none set, a
    // Dynamixel bus with --instant) read back exactly what was sent, so
    // any tracking error is a reply paired with the wrong query. A
    // Maestro's replies are two bare bytes: nothing in them tells which
    // query they answer.
    for protocol in ["maestro", "dynamixel"] {
        // Within the wait: late, not lost.
        let err = stalled(protocol, 150);
        assert!(
            err.contains(" 0 lost, 0 with a bad checksum, 0 asked again"),
            "{err}"
        );
        assert!(
            err.contains("pan 0.000 (0), tilt 0.000 (0)"),
            "{protocol}: {err}"
        );
        // Past it: asked again, and the late replies still not misread.
        // (One axis or both: a Dynamixel's statuses leave one by one, each
        // after its Return Delay Time, and the stall may start between
        // them.)
        let err = stalled(protocol, 400);
        assert!(
            number_after(&err, " bad checksum, ") >= 1,
            "{protocol}: {err}"
        );
        assert!(
            err.contains("pan 0.000 (0), tilt 0.000 (0)"),
            "{protocol}: {err}"
        );
    }
}

#[test]
fn a_device_that_stops_answering_ends_the_stream_after_the_documented_misses() {
    let dir = scratch("mute");
    let file = long_motion(&dir, "dynamixel", "", "");
    let sim = Sim::bus("dynamixel", &dir, "1,2");
    let line = FaultyLine::start(&sim.path, 0.0, 1);
    let log = dir.join("log.csv");
    let child = spawn(&[
        "stream",
        file.to_str().unwrap(),
        "--port",
        &line.path,
        "--verify",
        "--rate",
        "50",
        "-q",
        "--log",
        log.to_str().unwrap(),
    ]);
    std::thread::sleep(Duration::from_millis(600));
    line.mute();
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no position reply from"), "{err}");
    assert!(err.contains("to 10 frames in a row"), "{err}");
    // The log ends with those ten frames, every read empty.
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(&log)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    let tail: Vec<&str> = rows.iter().rev().take(10).map(|r| &r[6]).collect();
    assert_eq!(tail, ["lost"; 10]);
    assert_eq!(
        number_after(&err, "sent "),
        rows.iter().filter(|r| &r[5] == "setpoint").count() as u64
    );
}

#[test]
fn invalid_utf8_names_its_line() {
    let dir = scratch("utf8");
    let p = dir.join("latin1.toml");
    std::fs::write(&p, b"rate_hz = 50\n# caf\xe9 au lait\n").unwrap();
    let out = run(&["plan", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert!(err.contains("latin1.toml:2:6: is not UTF-8 text"), "{err}");
}

#[test]
fn more_moves_than_the_documented_cap_are_refused_before_parsing_them() {
    let dir = scratch("too-many");
    let mut text = String::from(
        "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[axis]]\nname = \"a\"\nchannel = 0\nmin = 0.0\nmax = 1.0\n",
    );
    for _ in 0..1_000_001 {
        text.push_str("[[move]]\n");
    }
    let p = motion(&dir, "many.toml", &text);
    let out = run(&["plan", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("1000001 moves: a motion file may have at most 1000000"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn sim_ids_are_checked_before_anything_starts() {
    for (args, want) in [
        (
            &["--protocol", "maestro", "--ids", "1"][..],
            "--ids applies to bus servos (dynamixel, lx16a, feetech); a maestro has its own channels",
        ),
        (
            &["--protocol", "dynamixel", "--ids", "1,253"][..],
            "--ids: 253 is not a dynamixel servo ID (0 to 252)",
        ),
        (
            &["--protocol", "lx16a", "--ids", "5-2"][..],
            "5-2 runs backwards",
        ),
        (
            &["--protocol", "feetech", "--ids", "1,2,1"][..],
            "1 is given twice",
        ),
        (
            &["--protocol", "feetech", "--ids", "one"][..],
            "\"one\" is not an ID (0 to 253)",
        ),
    ] {
        let mut a = vec!["sim"];
        a.extend(args);
        let out = run(&a);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}: no port was opened");
    }
}
