//! The serial line: what it can carry at its baud rate, the simulator's
//! timing, and a noisy, stalled or silent line, each against counts
//! worked out independently of the tool.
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
            .args(["sim", "--once", "--protocol", "dynamixel", "--ids", "1,7"])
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
        let crc = crc16_dynamixel(&p);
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
    let long = std::fs::read_to_string(two_axis_motion(dir, protocol, controller, "")).unwrap();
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
        // A round of queries whose reply is lost waits for it while the
        // next frames go: those frames' rows have no read of their own.
        let mut r = csv::Reader::from_reader(log.as_bytes());
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        let read: Vec<&csv::StringRecord> = rows
            .iter()
            .filter(|r| &r[5] == "setpoint" && !r[6].is_empty())
            .collect();
        assert_eq!(asked, 2 * read.len() as u64, "{protocol}: {err}");
        // Each lost reply is waited for about 0.3 s (then asked again),
        // while the frames go on: reads all through, the clock kept.
        assert!(read.len() >= 4, "{protocol}: {} reads", read.len());
        let took = decimal_after(&err, " in ");
        assert!(took < 2.5, "{protocol}: held up: {err}");
        // A Maestro's replies carry no checksum: without CRC on its
        // commands a corrupted one cannot be told from a good one.
        if protocol != "maestro" || crc {
            assert!(
                lost + bad + again > 0,
                "{protocol}: nothing went wrong? {err}"
            );
        }
        let empty_reads = read
            .iter()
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
    let file = two_axis_motion(&dir, "dynamixel", "", "");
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
    let file = two_axis_motion(&dir, "dynamixel", "", "");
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
    // After MAX_MISSES (3) queries unanswered over at least SILENCE (1 s),
    // each about half a second: the bound --help and the README give.
    assert!(err.contains(" (3 queries in a row)"), "{err}");
    let quiet = decimal_after(&err, " for ");
    assert!((1.0..2.5).contains(&quiet), "{err}");
    // The log's last three reads are those queries', every one lost (the
    // rows between them, frames sent while a reply was awaited, have no
    // read).
    let rows: Vec<csv::StringRecord> = csv::Reader::from_path(&log)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    let tail: Vec<&str> = rows
        .iter()
        .rev()
        .map(|r| &r[6])
        .filter(|s| !s.is_empty())
        .take(3)
        .collect();
    assert_eq!(tail, ["lost"; 3]);
    assert_eq!(
        number_after(&err, "sent "),
        rows.iter().filter(|r| &r[5] == "setpoint").count() as u64
    );
}
