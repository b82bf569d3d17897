//! The motion on the microcontroller (`protocol = "link"`): the real tool
//! against the onboard firmware under QEMU on both boards, and against the
//! in-process simulated MCU; a faulty line between them; either end dying.
//! Every tick's duty the firmware sets must equal the host's own run of the
//! same executor, bit for bit: the summary's telemetry line says how many.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

mod common;

use common::*;
use servoease::proto::Decoder as _;
use servoease::proto::link::{self, BlockDecoder, Message};
use servoease_cli::qemu::{Machine, Qemu};
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// One of these tests at a time: several QEMUs (or a firmware build beside
/// a stream) on a two-core machine starve each other's clocks.
static QEMU: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_qemu() -> std::sync::MutexGuard<'static, ()> {
    QEMU.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Whether this machine cannot run the firmware under QEMU (no QEMU, or
/// no thumb target to build it for); the test then says it is skipped.
fn no_qemu() -> bool {
    !have(&[
        qemu(),
        thumb_target("thumbv7em-none-eabihf"),
        thumb_target("thumbv6m-none-eabi"),
    ])
}

/// The MCUs a link stream can run on here, with their tick rates: the
/// simulated one, and both QEMU boards where QEMU is installed.
fn mcus() -> Vec<(&'static [&'static str], f64)> {
    let mut out: Vec<(&[&str], f64)> = vec![(&["--sim"], 1000.0)];
    if !no_qemu() {
        out.push((&["--qemu", "m4f"], 1000.0));
        out.push((&["--qemu", "m0"], 500.0));
    }
    out
}

const DEMO: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../examples/motions/onboard.toml"
);

/// `(matched, reported)` from the summary's telemetry line.
fn telemetry(stderr: &str) -> (u32, u32) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("telemetry: "))
        .unwrap_or_else(|| panic!("no telemetry line in:\n{stderr}"));
    let w: Vec<&str> = line.split_whitespace().collect();
    (w[1].parse().unwrap(), w[3].parse().unwrap())
}

/// The planned duration of the demo, from `servoease plan`.
fn demo_duration() -> f64 {
    let (t, _) = planned(Path::new(DEMO));
    *t.last().unwrap()
}

/// Every tick of the motion and its hold after it: at least the planned
/// duration's worth of ticks (the count starts at the first segment).
fn assert_all_ticks(stderr: &str, hz: f64) {
    let (matched, reported) = telemetry(stderr);
    let planned = (demo_duration() * hz).round() as u32;
    assert_eq!(matched, reported, "{stderr}");
    assert!(
        reported >= planned,
        "{reported} ticks reported, {planned} planned:\n{stderr}"
    );
}

#[test]
fn the_onboard_demo_runs_on_the_simulated_mcu_and_every_tick_matches() {
    // Not beside a QEMU test building the firmware: a starved tool sends
    // segments late, and the telemetry rightly says so.
    let _one = one_qemu();
    let out = run(&["stream", DEMO, "--sim", "--quiet"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("simulated MCU"), "{err}");
    assert_all_ticks(&err, 1000.0);
}

#[test]
fn under_qemu_every_tick_s_duty_equals_the_host_s_on_both_boards() {
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    for (machine, hz, numeric) in [("m4f", 1000.0, "f32"), ("m0", 500.0, "fixed point")] {
        let out = run(&["stream", DEMO, "--qemu", machine, "--quiet"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{machine}: {err}");
        assert!(err.contains(numeric), "{machine}: {err}");
        assert_all_ticks(&err, hz);
    }
}

/// The example motion files without a path or an orientation, each as
/// the link carries it: its controller made `protocol = "link"` (the
/// axes' channels are MCU outputs already), and the 60 s pacing example
/// at a tenth of its moves' durations (the same shapes, sine and cubic).
fn examples_on_the_link(dir: &Path) -> Vec<std::path::PathBuf> {
    let examples = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/motions");
    let mut out = Vec::new();
    for name in [
        "onboard.toml",
        "link-s-curves.toml",
        "lx16a-leg.toml",
        "s-curves.toml",
        "pacing-500hz.toml",
    ] {
        let text = std::fs::read_to_string(Path::new(examples).join(name)).unwrap();
        assert!(
            !text.contains("path = ") && !text.contains("orientation = "),
            "{name} has a path or an orientation"
        );
        let text: String = text
            .lines()
            .map(|l| {
                if l.starts_with("protocol = ") {
                    "protocol = \"link\"".to_string()
                } else if name == "pacing-500hz.toml" && l == "duration = 30.0" {
                    "duration = 3.0".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        out.push(motion(dir, name, &text));
    }
    out
}

#[test]
fn every_example_without_a_path_streams_in_its_own_shapes_and_every_tick_matches() {
    // Eases, time-optimal trapezoids and S-curves, time- and
    // phase-synchronized, keyed and velocity-keyed eases: each move one
    // segment (keyed ones a cubic piece between keys), each output its own
    // shape, on the simulated MCU and both boards (f32 and fixed point):
    // no `paths:` line, every tick of the motion reported and equal.
    let _one = one_qemu();
    let dir = scratch("onboard-examples");
    for file in examples_on_the_link(&dir) {
        let (t, _) = planned(&file);
        let duration = *t.last().unwrap();
        for (machine, hz) in mcus() {
            let mut args = vec!["stream", file.to_str().unwrap(), "--quiet"];
            args.extend_from_slice(machine);
            let out = run(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            let what = format!("{} {machine:?}", file.display());
            assert!(out.status.success(), "{what}: {err}");
            assert!(
                !err.contains("paths: ") && !err.contains("linear"),
                "{what}: {err}"
            );
            let (matched, reported) = telemetry(&err);
            assert_eq!(matched, reported, "{what}: {err}");
            let planned = (duration * hz).round() as u32;
            assert!(
                reported >= planned,
                "{what}: {reported} of {planned} ticks: {err}"
            );
        }
    }
}

/// 30 Hz targets for the demo's two axes for 3 s, with jumps (a step of
/// 40° on pan every second): a policy's action stream, timed.
fn thirty_hz_targets(dir: &Path) -> std::path::PathBuf {
    let mut text = String::new();
    for k in 0..90 {
        let t = f64::from(k) / 30.0;
        let pan = 50.0 * (1.3 * t).sin() + if k % 30 < 5 { 40.0 } else { 0.0 };
        let tilt = 30.0 * (0.9 * t).cos();
        text.push_str(&format!(
            "{{\"t\": {t:.4}, \"to\": {{\"pan\": {pan:.3}, \"tilt\": {tilt:.3}}}}}\n"
        ));
    }
    let path = dir.join("targets.jsonl");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn follow_tracks_30_hz_targets_on_the_mcu_and_every_tick_matches_within_the_limits() {
    // The MCU's own tracker, at its tick rate, from 30 Hz targets: exit 0
    // at the input's end with every axis at rest at its last target;
    // every tick's duties equal the host's run of the MCU's tracker
    // (telemetry), and the trace of those ticks within the demo's limits.
    let _one = one_qemu();
    let dir = scratch("onboard-follow");
    let input = thirty_hz_targets(&dir);
    let trace = dir.join("trace.csv");
    let mut machines: Vec<&[&str]> = vec![&["--sim"]];
    if !no_qemu() {
        machines.push(&["--qemu", "m4f"]);
    }
    for machine in machines {
        let _ = std::fs::remove_file(&trace);
        let mut args = vec![
            "follow",
            DEMO,
            "--input",
            input.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
            "--verify",
            "--quiet",
        ];
        args.extend_from_slice(machine);
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{machine:?}: {err}");
        assert!(
            err.contains("sent 90 targets to the MCU's tracker"),
            "{machine:?}: {err}"
        );
        assert!(
            err.contains("targets: 90 received, 0 skipped"),
            "{machine:?}: {err}"
        );
        // (A target that reached a starved QEMU after its tick is taken
        // at once and said so: "late:"; the telemetry follows it.)
        let (matched, reported) = telemetry(&err);
        assert_eq!(matched, reported, "{machine:?}: {err}");
        // Three seconds of targets, and the settling after the last.
        assert!(reported >= 3000, "{machine:?}: {reported} ticks: {err}");
        assert!(err.contains(", proved: "), "{machine:?}: {err}");
        let text = std::fs::read_to_string(&trace).unwrap();
        assert_trace_within_limits(&text, 1000.0, &format!("{machine:?}"));
        // The pan axis went to its jumps' targets: 90° at t = 0 clamped
        // to 90, reached within the motion.
        let rows = text.lines().count() - 1;
        assert_eq!(rows as u32, reported, "{machine:?}");
    }
}

#[test]
fn follow_on_the_link_from_stdin_reports_a_bad_line_skips_it_and_goes_on() {
    // A live source: the lines come on stdin (all at once, then its end);
    // the bad one is said and skipped, the others tracked on the MCU to
    // rest at the last, every tick's telemetry equal.
    let _one = one_qemu();
    let mut child = std::process::Command::new(bin())
        .args(["follow", DEMO, "--sim", "--quiet"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"{\"to\": {\"pan\": 30}}\nnot json\n{\"to\": {\"tilt\": -20}}\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("input line 2: is not JSON"), "{err}");
    assert!(err.contains("targets: 2 received, 1 skipped"), "{err}");
    let (matched, reported) = telemetry(&err);
    assert_eq!(matched, reported, "{err}");
    // 30° at 180°/s, 720°/s²: some 0.42 s of motion at 1 kHz.
    assert!(reported > 400, "{reported}: {err}");
}

#[test]
fn follow_on_the_fixed_point_mcu_is_refused_with_why() {
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    let dir = scratch("onboard-follow-m0");
    let input = thirty_hz_targets(&dir);
    let out = run(&[
        "follow",
        DEMO,
        "--input",
        input.to_str().unwrap(),
        "--qemu",
        "m0",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("fixed point (I16F16) and has no tracker"),
        "{err}"
    );
    assert!(err.contains("--qemu m4f"), "{err}");
    assert!(!err.contains("targets: "), "{err}");
}

/// What a [`ByteProxy`] does to the bytes, each way, seeded.
#[derive(Debug, Clone, Copy)]
struct Faults {
    /// Chance of a byte having one bit flipped, being dropped, being sent
    /// twice.
    flip: f64,
    drop: f64,
    double: f64,
    /// Once, a second after the first byte from the tool, nothing goes to
    /// the MCU for this long.
    stall_ms: u64,
    seed: u64,
    /// From this many seconds after the first byte from the tool on,
    /// nothing goes to the MCU at all.
    mute_after_s: Option<f64>,
}

/// Between the tool and QEMU, both ways: bytes flipped, dropped and
/// doubled at [`Faults`]' rates, and one stall of the tool's direction.
struct ByteProxy {
    path: String,
    stop: Arc<AtomicBool>,
    /// Bytes flipped, dropped, doubled.
    counts: Arc<[AtomicU64; 3]>,
}

impl ByteProxy {
    fn start(device: &str, f: Faults) -> ByteProxy {
        use serialport::SerialPort;
        let (master, slave) = serialport::TTYPort::pair().unwrap();
        let path = slave.name().unwrap();
        drop(slave);
        let dev = serialport::new(device, 115_200)
            .timeout(Duration::from_millis(5))
            .open_native()
            .unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let counts = Arc::new([AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)]);
        let ends = [
            (
                master.try_clone_native().unwrap(),
                dev.try_clone_native().unwrap(),
            ),
            (dev, master),
        ];
        for (dir, (mut from, mut to)) in ends.into_iter().enumerate() {
            let (stop, counts) = (stop.clone(), counts.clone());
            from.set_timeout(Duration::from_millis(5)).unwrap();
            std::thread::spawn(move || {
                let mut s = f.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (dir as u64 + 1);
                let mut lcg = move || {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (s >> 11) as f64 / (1u64 << 53) as f64
                };
                let mut buf = [0u8; 256];
                let mut first: Option<Instant> = None;
                let mut stalled = false;
                // Towards the MCU, the longest time nothing went (besides
                // the stall): said when it nears the MCU's 500 ms deadline,
                // for a run that fails to say whether the tool stopped
                // sending or the line lost what it sent.
                let mut last_out: Option<Instant> = None;
                while !stop.load(Ordering::Relaxed) {
                    match from.read(&mut buf) {
                        Ok(n) if n > 0 => {
                            let t0 = *first.get_or_insert_with(Instant::now);
                            if dir == 0
                                && let Some(gap) = last_out.map(|l| l.elapsed())
                                && gap > Duration::from_millis(150)
                            {
                                eprintln!(
                                    "proxy: nothing from the tool for {:.0} ms, to {:.3} s after its first byte",
                                    gap.as_secs_f64() * 1e3,
                                    t0.elapsed().as_secs_f64()
                                );
                            }
                            if dir == 0 && !stalled && t0.elapsed() > Duration::from_secs(1) {
                                stalled = true;
                                std::thread::sleep(Duration::from_millis(f.stall_ms));
                            }
                            let muted = f
                                .mute_after_s
                                .is_some_and(|m| t0.elapsed().as_secs_f64() > m);
                            if dir == 0 && muted {
                                continue;
                            }
                            let mut out = Vec::with_capacity(2 * n);
                            for &b in &buf[..n] {
                                let r = lcg();
                                if r < f.drop {
                                    counts[1].fetch_add(1, Ordering::Relaxed);
                                    continue;
                                }
                                let mut b = b;
                                if lcg() < f.flip {
                                    b ^= 1 << ((lcg() * 8.0) as u32 % 8);
                                    counts[0].fetch_add(1, Ordering::Relaxed);
                                }
                                out.push(b);
                                if r < f.drop + f.double {
                                    counts[2].fetch_add(1, Ordering::Relaxed);
                                    out.push(b);
                                }
                            }
                            // Before the tool opens its end, the MCU's
                            // reports go nowhere.
                            if let Err(e) = to.write_all(&out)
                                && dir == 0
                            {
                                eprintln!(
                                    "proxy: {} bytes towards the MCU not written at {:.3} s ({e})",
                                    out.len(),
                                    t0.elapsed().as_secs_f64()
                                );
                            }
                            last_out = Some(Instant::now());
                        }
                        Ok(_) => {}
                        Err(_) => std::thread::sleep(Duration::from_millis(2)),
                    }
                }
                stop.store(true, Ordering::Relaxed);
            });
        }
        ByteProxy { path, stop, counts }
    }
}

impl Drop for ByteProxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Where [`through_faults`] keeps the `--log` of seed `seed`.
fn faults_log(seed: u64) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "servoease-e2e-{}-faults-{seed}.csv",
        std::process::id()
    ))
}

/// Where a [`ByteProxy`] leads: the firmware under QEMU, or the
/// simulated MCU in a `servoease sim --protocol link` of its own (whose
/// clock runs on whatever the tool does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Board {
    Qemu(Machine),
    Sim,
}

impl Board {
    /// Its tick rate.
    fn hz(self) -> f64 {
        match self {
            Board::Qemu(Machine::M0) => 500.0,
            _ => 1000.0,
        }
    }
}

/// Where [`through_faults`] keeps the `--trace` of seed `seed`.
fn faults_trace(seed: u64) -> std::path::PathBuf {
    faults_log(seed).with_extension("trace.csv")
}

/// The onboard demo through a [`ByteProxy`] to `board`: the tool's exit
/// code, its summary, and the proxy's counts; its `--log` is
/// [`faults_log`], its `--trace` [`faults_trace`].
fn through_faults(board: Board, f: Faults, extra: &[&str]) -> (Option<i32>, String, [u64; 3]) {
    through_faults_with(DEMO, board, f, extra)
}

/// [`through_faults`] with the motion file `file`.
fn through_faults_with(
    file: &str,
    board: Board,
    f: Faults,
    extra: &[&str],
) -> (Option<i32>, String, [u64; 3]) {
    let (mut _qemu, mut _sim) = (None, None);
    let device = match board {
        Board::Qemu(machine) => _qemu.insert(Qemu::boot(machine).unwrap()).path.clone(),
        Board::Sim => _sim
            .insert(Sim::start("link", &scratch("onboard-faults-sim")))
            .path
            .clone(),
    };
    let proxy = ByteProxy::start(&device, f);
    let (log, trace) = (faults_log(f.seed), faults_trace(f.seed));
    let mut args = vec![
        "stream",
        file,
        "--port",
        &proxy.path,
        "--quiet",
        "--verify",
        "--log",
        log.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    let counts = [0, 1, 2].map(|i| proxy.counts[i].load(Ordering::Relaxed));
    (out.status.code(), stderr(&out), counts)
}

#[test]
fn the_link_survives_one_percent_byte_faults_each_way_and_a_stall() {
    // 1 % of the bytes flipped, 1 % dropped and 1 % doubled in both
    // directions, and 300 ms of silence towards the MCU: the stream still
    // ends cleanly (--verify: every tick's duties equal the host's run of
    // the executor), and its trace keeps the axes' limits. Two seeds a
    // board here, on both QEMU boards and the simulated MCU; BENCHMARKS.md
    // gives ten (`measure_the_link_under_byte_faults`).
    let _one = one_qemu();
    let mut boards = vec![Board::Sim];
    if !no_qemu() {
        boards.extend([Board::Qemu(Machine::M4f), Board::Qemu(Machine::M0)]);
    }
    for machine in boards {
        for seed in [1, 2] {
            let f = Faults {
                flip: 0.01,
                drop: 0.01,
                double: 0.01,
                stall_ms: 300,
                seed,
                mute_after_s: None,
            };
            let (code, err, counts) = through_faults(machine, f, &[]);
            assert_eq!(code, Some(0), "{machine:?} seed {seed}: {err}");
            assert!(counts.iter().all(|&n| n > 0), "{counts:?}");
            // Nothing lost, nothing run twice, nothing skipped: every tick
            // equals the plan, and the motion takes at least its planned
            // ticks (a late segment runs whole, later).
            let hz = machine.hz();
            let (matched, reported) = telemetry(&err);
            assert_eq!(matched, reported, "{machine:?} seed {seed}: {err}");
            let planned = (demo_duration() * hz).round() as u32;
            assert!(
                reported >= planned,
                "{machine:?} seed {seed}: {reported} ticks, {planned} planned: {err}"
            );
            assert!(err.contains(", proved: "), "{machine:?} seed {seed}: {err}");
            let trace = std::fs::read_to_string(faults_trace(seed)).unwrap();
            assert_trace_within_limits(&trace, hz, &format!("{machine:?} seed {seed}"));
            // The log holds every block sent and every copy sent again.
            let uploaded = err
                .lines()
                .find_map(|l| l.strip_prefix("uploaded "))
                .unwrap();
            let number_before = |word: &str| -> usize {
                uploaded
                    .split(word)
                    .next()
                    .and_then(|l| l.rsplit([' ', '(']).next())
                    .unwrap()
                    .parse()
                    .unwrap()
            };
            let (blocks, again) = (number_before(" blocks"), number_before(" sent again"));
            assert!(again > 0, "{err}");
            let log = faults_log(seed);
            let text = std::fs::read_to_string(log).unwrap();
            assert_eq!(
                text.lines().filter(|l| l.contains(",sent,")).count(),
                blocks
            );
            assert_eq!(
                text.lines().filter(|l| l.contains(",sent again,")).count(),
                again
            );
        }
    }
}

#[test]
fn an_mcu_that_reports_but_takes_nothing_ends_the_stream_with_a_clear_error() {
    // Nothing reaches the MCU after 1.5 s (its receive side stuck, as once
    // seen under 2 % faults); it goes on reporting at 50 Hz, so it is not
    // silent. It hears nothing past its deadline, brings the motion to rest
    // and says so (LOST): the stream ends, exit 1, with that reason. With
    // no deadline (--deadline 0), the tool ends it once no block has been
    // taken for 10 s, saying so, rather than asking forever.
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    let f = Faults {
        flip: 0.0,
        drop: 0.0,
        double: 0.0,
        stall_ms: 0,
        seed: 0,
        mute_after_s: Some(1.5),
    };
    let t = Instant::now();
    let (code, err, _) = through_faults(Board::Qemu(Machine::M4f), f, &[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("the MCU heard nothing from this tool for over 500 ms"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(15), "{:?}", t.elapsed());
    let t = Instant::now();
    let (code, err, _) = through_faults(Board::Qemu(Machine::M4f), f, &["--deadline", "0"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("the MCU has taken none of the blocks sent to it for 10.")
            && err.contains("though it still reports"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(30), "{:?}", t.elapsed());
}

#[test]
#[ignore = "issue 25's fault matrix (scripts/test.sh runs it alone, idle and beside two busy loops; BENCHMARKS.md), a minute or more a board: SERVOEASE_FAULTS=flip,drop,double,stall_ms,seeds,m4f|m0|sim"]
fn measure_the_link_under_byte_faults() {
    let spec =
        std::env::var("SERVOEASE_FAULTS").unwrap_or_else(|_| "0.01,0.01,0.01,300,10,m4f".into());
    let v: Vec<&str> = spec.split(',').collect();
    let num = |i: usize| v[i].parse::<f64>().unwrap();
    let machine = match v[5] {
        "m0" => Board::Qemu(Machine::M0),
        "sim" => Board::Sim,
        _ => Board::Qemu(Machine::M4f),
    };
    let _one = one_qemu();
    let mut clean = 0;
    for seed in 0..num(4) as u64 {
        let f = Faults {
            flip: num(0),
            drop: num(1),
            double: num(2),
            stall_ms: num(3) as u64,
            seed,
            mute_after_s: None,
        };
        let (code, err, counts) = through_faults(machine, f, &[]);
        let ok = code == Some(0);
        clean += u32::from(ok);
        if ok {
            // Clean is clean throughout: nothing skipped, the trace
            // within the limits.
            let (matched, reported) = telemetry(&err);
            let planned = (demo_duration() * machine.hz()).round() as u32;
            assert!(
                matched == reported && reported >= planned,
                "seed {seed}: {err}"
            );
            let trace = std::fs::read_to_string(faults_trace(seed)).unwrap();
            assert_trace_within_limits(&trace, machine.hz(), &format!("seed {seed}"));
        }
        let brief: Vec<&str> = err
            .lines()
            .filter(|l| {
                [
                    "servoease:",
                    "uploaded",
                    "late",
                    "clock",
                    "underruns",
                    "telemetry",
                ]
                .iter()
                .any(|p| l.starts_with(p))
            })
            .collect();
        eprintln!("seed {seed}: exit {code:?}, {counts:?} flipped/dropped/doubled; {brief:?}");
        if !ok {
            // All the tool said, for the run that failed.
            for line in err.lines() {
                eprintln!("seed {seed} said: {line}");
            }
        }
    }
    eprintln!("{spec}: {clean} clean");
    assert_eq!(f64::from(clean), num(4), "{spec}");
}

#[test]
fn qemu_killed_mid_move_ends_the_stream_within_a_second() {
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    let mut qemu = Qemu::boot(Machine::M4f).unwrap();
    let mut child = stream_moving(&qemu, "onboard-qemu-killed", &[]);
    qemu.kill();
    let killed = Instant::now();
    let status = child.wait().unwrap();
    let took = killed.elapsed();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(took < Duration::from_millis(1500), "{took:?}: {err}");
    assert!(err.contains("MCU"), "{err}");
}

#[test]
fn kill_9_of_stream_qemu_leaves_no_qemu_behind() {
    // Issue 30, bug 4: `kill -9` of `stream --qemu` left qemu-system-arm
    // running, adopted by init at full CPU. Its watchdog ends it when the
    // tool is gone, however the tool ended.
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    let log = scratch("onboard-kill-9").join("link.csv");
    let mut child = spawn(&[
        "stream",
        DEMO,
        "--qemu",
        "m4f",
        "--quiet",
        "--log",
        log.to_str().unwrap(),
    ]);
    wait_moving(&log);
    let qemus = children_named(child.id(), "qemu-system-arm");
    assert_eq!(qemus.len(), 1, "{qemus:?}");
    child.kill().unwrap(); // SIGKILL: no handler, no Drop.
    child.wait().unwrap();
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until && running(qemus[0]) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        !running(qemus[0]),
        "QEMU (PID {}) still runs after the tool was killed",
        qemus[0]
    );
}

/// The PIDs of `pid`'s children whose command is `name` (Linux's
/// `/proc`).
fn children_named(pid: u32, name: &str) -> Vec<u32> {
    let list = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).unwrap();
    list.split_whitespace()
        .map(|c| c.parse().unwrap())
        .filter(|c: &u32| {
            std::fs::read_to_string(format!("/proc/{c}/comm")).is_ok_and(|comm| comm.trim() == name)
        })
        .collect()
}

/// Whether process `pid` exists and is not a zombie (a container's init
/// may not reap the orphans it adopts).
fn running(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        // "PID (comm) STATE …": the state follows the last ')'.
        stat.rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with(['Z', 'X']))
    })
}

#[test]
fn the_host_killed_mid_move_brings_the_mcu_to_rest_then_home_within_the_deadline() {
    // Klipper's max_duration for the whole motion: the tool killed 0.3 s
    // into the demo (a second of it queued), the MCU hears nothing for the
    // guard's 500 ms, slows to rest along its 375-tick ramp (the demo's
    // axes: 1.5 · 180/720 s) and then takes the safe state, --on-stop
    // home: a smooth move home (pan and tilt at 0: 1500 µs), and holds.
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    let qemu = Qemu::boot(Machine::M4f).unwrap();
    let log = scratch("onboard-host-killed").join("link.csv");
    let mut child = stream_moving(&qemu, "onboard-host-killed", &["--on-stop", "home"]);
    child.kill().unwrap();
    let _ = child.wait();
    let heard = logged_statuses(&log);
    let last_heard = heard.last().unwrap().executed;
    // The MCU's own status reports, until it has held still for 40 of
    // them (0.8 s) with its queue empty.
    let statuses = held_statuses(&qemu.path);
    assert!(holds(&statuses), "{:?}", statuses.last());
    let lost = statuses
        .iter()
        .find(|s| s.flags & link::Status::LOST != 0)
        .unwrap_or_else(|| panic!("never lost the host: {:?}", statuses.last()));
    let stopped = statuses
        .iter()
        .find(|s| s.flags & link::Status::STOPPED != 0)
        .unwrap();
    assert!(lost.depth > 0, "{lost:?}");
    // In ticks counted since the motion began (the MCU's wall clock from
    // there): not before the deadline after the last status the tool read,
    // at rest within the deadline plus the ramp (and the 20 ms between
    // statuses, and the killed tool's last 100 ms of heartbeat).
    let (to_lost, to_stopped) = (lost.executed - last_heard, stopped.executed - last_heard);
    assert!(to_lost >= 380, "{to_lost}");
    assert!(to_stopped <= 500 + 375 + 150, "{to_stopped}");
    let last = statuses.last().unwrap();
    assert_eq!(last.duties[..2], [1500, 1500], "{last:?}");
    assert_ne!(last.flags & link::Status::STOPPED, 0, "{last:?}");
}

/// Whether the last 40 statuses have an empty queue and the same duties.
fn holds(st: &[link::Status]) -> bool {
    st.len() >= 40 && {
        let tail = &st[st.len() - 40..];
        tail.iter()
            .all(|s| s.depth == 0 && s.duties == tail[0].duties)
    }
}

/// The MCU's status reports on `path` until they hold (or 10 s pass).
fn held_statuses(path: &str) -> Vec<link::Status> {
    let mut port = serialport::new(path, 115_200)
        .timeout(Duration::from_millis(20))
        .open()
        .unwrap();
    let (mut dec, mut statuses, mut buf) = (BlockDecoder::new(), Vec::new(), [0u8; 512]);
    let until = Instant::now() + Duration::from_secs(10);
    while Instant::now() < until && !holds(&statuses) {
        if let Ok(n) = port.read(&mut buf) {
            dec.feed(&buf[..n], |r| {
                if let Ok(b) = r {
                    for m in link::messages(&b.payload).flatten() {
                        if let Message::Status(s) = m {
                            statuses.push(s);
                        }
                    }
                }
            });
        }
    }
    statuses
}

#[test]
fn ctrl_c_asks_the_mcu_for_the_on_stop_action() {
    if no_qemu() {
        return;
    }
    let _one = one_qemu();
    for (action, want) in [("home", [1500, 1500]), ("off", [0, 0])] {
        let qemu = Qemu::boot(Machine::M4f).unwrap();
        let child = stream_moving(
            &qemu,
            &format!("onboard-ctrl-c-{action}"),
            &["--on-stop", action],
        );
        signal(child.id(), "INT");
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{action}: {err}");
        assert!(
            err.contains(&format!("on-stop action: {action}")),
            "{action}: {err}"
        );
        let statuses = held_statuses(&qemu.path);
        assert!(holds(&statuses), "{action}: {:?}", statuses.last());
        let last = statuses.last().unwrap();
        // Home: pan and tilt at 0, the middle of 1000..2000 and
        // 1200..1800 µs; off: duty 0. Stopped, in either case.
        assert_eq!(last.duties[..2], want, "{action}: {last:?}");
        assert_ne!(last.flags & link::Status::STOPPED, 0, "{action}: {last:?}");
    }
}

/// The tool streaming the demo to `qemu` (and `extra` options), returned
/// a little after the MCU reports its first segment under way, however
/// slow the start on a loaded machine.
fn stream_moving(qemu: &Qemu, name: &str, extra: &[&str]) -> std::process::Child {
    let log = scratch(name).join("link.csv");
    let log_arg = log.to_str().unwrap().to_string();
    let mut args = vec![
        "stream", DEMO, "--port", &qemu.path, "--quiet", "--log", &log_arg,
    ];
    args.extend_from_slice(extra);
    let child = spawn(&args);
    wait_moving(&log);
    std::thread::sleep(Duration::from_millis(300));
    child
}

/// Waits (up to 15 s) until the tool's `--log` shows the MCU reporting a
/// segment under way: a status (0x83) whose active segment is not 0xFFFF.
fn wait_moving(log: &Path) {
    let until = Instant::now() + Duration::from_secs(15);
    let moving = |text: &str| {
        text.lines().any(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f.len() == 4
                && f[1] == "received"
                && f[3].starts_with("83")
                && f[3].get(10..14).is_some_and(|a| a != "ffff")
        })
    };
    while Instant::now() < until && !moving(&std::fs::read_to_string(log).unwrap_or_default()) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn feed_hold_on_the_link_slows_the_mcu_to_rest_and_every_tick_still_matches() {
    let _one = one_qemu();
    let targets = mcus();
    for (target, hz) in targets {
        let log = scratch("onboard-feed-hold").join("link.csv");
        let log_arg = log.to_str().unwrap().to_string();
        let mut args = vec!["stream", DEMO, "--quiet", "--log", &log_arg];
        args.extend_from_slice(target);
        let child = spawn(&args);
        // Under way first (building and booting the firmware can take a
        // while on a loaded machine).
        for _ in 0..4 {
            wait_moving(&log);
        }
        std::thread::sleep(Duration::from_millis(300));
        signal(child.id(), "USR1");
        std::thread::sleep(Duration::from_millis(1500));
        signal(child.id(), "USR1");
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{target:?}: {err}");
        assert!(
            err.contains("feed hold: held 1 time, resumed 1 time"),
            "{target:?}: {err}"
        );
        // The whole motion, and the hold's ticks besides: the MCU's duties
        // at every tick of it what the host's mirror computed, pace and
        // all.
        let (matched, reported) = telemetry(&err);
        assert_eq!(matched, reported, "{target:?}: {err}");
        // The MCU's count of ticks takes in the time it stood at rest, by
        // the host's account of the ticks between the two changes of pace
        // (on a busy machine QEMU's clock runs slow: the 1.5 s apart the
        // signals were sent can be fewer of its ticks).
        let at_rest: f64 = err
            .split_once("s at rest")
            .and_then(|(before, _)| before.rsplit_once("; "))
            .and_then(|(_, n)| n.trim().parse().ok())
            .unwrap_or_else(|| panic!("{target:?}: no time at rest in:\n{err}"));
        assert!(at_rest > 0.1, "{target:?}: {err}");
        let planned = (demo_duration() * hz).round() as u32;
        assert!(
            f64::from(reported) >= f64::from(planned) + at_rest * hz - 1.0,
            "{target:?}: {reported} ticks, {planned} planned, {at_rest} s at rest:\n{err}"
        );
        let text = std::fs::read_to_string(&log).unwrap();
        assert_eq!(text.matches(",hold,").count(), 1, "{target:?}");
        assert_eq!(text.matches(",resume,").count(), 1, "{target:?}");
    }
}

/// Two axes of [`CURVE_LIMITS`], three paths at about their shortest
/// durations: the first and last straight (the axes in proportion: the MCU
/// slows them by their own speeds), the second a Catmull-Rom curve (out of
/// proportion: by the pace, which waits while the plan brakes or speeds
/// up). The link carries them as 50 ms Hermite pieces, which end moving:
/// a queue of them runs dry in a stall. (Every other move goes whole, and
/// ends at rest.)
fn curves(dir: &Path) -> std::path::PathBuf {
    let axis = |name: &str, ch: u8| {
        format!(
            "[[axis]]\nname = \"{name}\"\nchannel = {ch}\nmin = -90.0\nmax = 90.0\nout_min = 1000\nout_max = 2000\nmax_velocity = 90.0\nmax_acceleration = 360.0\nmax_jerk = 3600.0\n"
        )
    };
    let path = |kind: &str, points: &str, duration: f64| {
        format!(
            "[[move]]\npath = \"{kind}\"\naxes = [\"a\", \"b\"]\npoints = {points}\nduration = {duration}\nease = \"sine\"\n"
        )
    };
    motion(
        dir,
        "curves.toml",
        &format!(
            "rate_hz = 100\n[controller]\nprotocol = \"link\"\n{}{}{}{}{}",
            axis("a", 0),
            axis("b", 1),
            path("linear", "[[0.0, 0.0], [80.0, 40.0]]", 1.4),
            path(
                "catmull-rom",
                "[[80.0, 40.0], [10.0, 70.0], [-80.0, 20.0]]",
                3.2
            ),
            path("linear", "[[-80.0, 20.0], [0.0, 0.0]]", 1.4),
        ),
    )
}

/// [`curves`]' axes' limits (max_velocity, max_acceleration).
const CURVE_LIMITS: [(f64, f64); 2] = [(90.0, 360.0); 2];

/// A `--trace` of [`curves`] at `hz` within its limits, the acceleration
/// over two pieces (a move's pieces are equal but for whole ticks, up to
/// 50 ms: a window of one straddles two corners and reads up to 2 % over
/// the plan's own acceleration, 367°/s² on the M0, measured).
fn assert_curves_within_limits(text: &str, hz: f64, what: &str) {
    assert_trace_within(text, hz, &CURVE_LIMITS, Some(0.1), what);
}

#[test]
fn byte_faults_and_a_stall_past_the_lookahead_run_dry_within_the_limits() {
    // 1 % of the bytes flipped, dropped and doubled each way, and 800 ms
    // of silence towards the MCU (its deadline set past it): the queue of
    // path pieces runs dry, the MCU slows to rest within the limits,
    // waits, and speeds up again as the segments come back through the
    // faults. Exit 0, every tick equal to the host's run, the trace
    // within the limits through it, on the simulated MCU and both boards.
    // One seed here (DRY_SEED=N, DRY_STALL=MS for others; 7 and 800 by
    // default): seeds 1 to 10 were clean on all three, idle, and 1 to 5
    // beside two busy loops (BENCHMARKS.md, fourteenth session).
    let _one = one_qemu();
    let mut boards = vec![Board::Sim];
    if !no_qemu() {
        boards.extend([Board::Qemu(Machine::M4f), Board::Qemu(Machine::M0)]);
    }
    let file = curves(&scratch("onboard-faults-dry"));
    for machine in boards {
        let f = Faults {
            flip: 0.01,
            drop: 0.01,
            double: 0.01,
            stall_ms: std::env::var("DRY_STALL").map_or(800, |v| v.parse().unwrap()),
            seed: std::env::var("DRY_SEED").map_or(7, |v| v.parse().unwrap()),
            mute_after_s: None,
        };
        let (code, err, _) =
            through_faults_with(file.to_str().unwrap(), machine, f, &["--deadline", "3000"]);
        assert_eq!(code, Some(0), "{machine:?}: {err}");
        assert!(err.contains("underruns: "), "{machine:?}: {err}");
        let (matched, reported) = telemetry(&err);
        assert_eq!(matched, reported, "{machine:?}: {err}");
        assert!(err.contains(", proved: "), "{machine:?}: {err}");
        let trace = std::fs::read_to_string(faults_trace(f.seed)).unwrap();
        assert_curves_within_limits(&trace, machine.hz(), &format!("{machine:?}"));
    }
}

#[test]
fn a_host_stalled_past_its_lookahead_sends_late_segments_and_every_tick_still_matches() {
    // The tool stopped for 2.5 s, a second of segments ahead: the MCU runs
    // its queue dry, holds, and takes the next segments after their start.
    // It says when it took each; the host's mirror takes them then too, and
    // every tick's duties still equal the MCU's (--verify fails the stream
    // otherwise). The simulated MCU stops with the tool, so its clock
    // jumps by the stall: segments are late every time. QEMU runs on; on a
    // busy machine its clock can slow until none is late, but the burst
    // after the stall must still cross the link whole (it once ended in
    // hundreds of copies and a stale one taken for a new block).
    let _one = one_qemu();
    let targets = mcus();
    // Paths go up as 50 ms Hermite pieces: whatever the moment of the
    // stall, some start during it.
    let dir = scratch("onboard-stalled-host");
    let file = curves(&dir);
    let duration = *planned(&file).0.last().unwrap();
    for (target, hz) in targets {
        let log = dir.join("link.csv");
        // Not the last target's log: waiting for the motion reads it.
        let _ = std::fs::remove_file(&log);
        let log_arg = log.to_str().unwrap().to_string();
        let trace = dir.join("trace.csv");
        let trace_arg = trace.to_str().unwrap().to_string();
        let file_arg = file.to_str().unwrap();
        // Past the MCU's 500 ms deadline for the tool's silence too: set
        // longer here (the default's test is the one below).
        let mut args = vec![
            "stream",
            file_arg,
            "--quiet",
            "--verify",
            "--log",
            &log_arg,
            "--deadline",
            "5000",
            "--trace",
            &trace_arg,
        ];
        args.extend_from_slice(target);
        let child = spawn(&args);
        wait_moving(&log);
        std::thread::sleep(Duration::from_millis(300));
        // Longer than the lookahead on a QEMU starved to 0.6 of real time.
        signal(child.id(), "STOP");
        std::thread::sleep(Duration::from_millis(2500));
        signal(child.id(), "CONT");
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{target:?}: {err}");
        // The queue ran dry on path pieces (even a QEMU slowed to 0.6 of
        // real time runs 1.5 s of its 1 s lookahead in the stop): an
        // underrun, the motion slowed to rest and resumed when the
        // segments came.
        assert!(err.contains("underruns: "), "{target:?}: {err}");
        let (matched, reported) = telemetry(&err);
        assert_eq!(matched, reported, "{target:?}: {err}");
        let planned = (duration * hz).round() as u32;
        assert!(
            reported >= planned,
            "{target:?}: {reported} of {planned}:\n{err}"
        );
        // Within the axes' limits through it all, the underrun's slowing
        // and speeding up again included.
        assert!(err.contains(", proved: "), "{target:?}: {err}");
        let text = std::fs::read_to_string(&trace).unwrap();
        assert_curves_within_limits(&text, hz, &format!("{target:?}"));
    }
}

#[test]
fn a_host_stalled_past_the_deadline_finds_the_mcu_at_rest_and_says_so() {
    // The simulated MCU, whose clock jumps by the tool's 1.5 s stop: it
    // heard nothing for longer than the default 500 ms, slowed to rest and
    // took the safe state; the tool, back, ends the stream with the reason
    // (exit 1) instead of streaming into a stopped MCU.
    let log = scratch("onboard-past-deadline").join("link.csv");
    let log_arg = log.to_str().unwrap().to_string();
    let child = spawn(&["stream", DEMO, "--quiet", "--sim", "--log", &log_arg]);
    wait_moving(&log);
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id(), "STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(child.id(), "CONT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the MCU heard nothing from this tool for over 500 ms (--deadline) and brought the motion to rest, then to its safe state (hold)"),
        "{err}"
    );
    // It had: its statuses say so.
    assert!(
        logged_statuses(&log)
            .iter()
            .any(|s| s.flags & (link::Status::LOST | link::Status::STOPPED) != 0),
        "{err}"
    );
}

/// The demo's axes' limits: pan, tilt (max_velocity, max_acceleration).
const DEMO_LIMITS: [(f64, f64); 2] = [(180.0, 720.0), (90.0, 360.0)];

/// A `--trace` of the demo at `hz` within its axes' limits, tick by tick:
/// first and second differences, less what the MCU's number type
/// resolves (f32, or the M0's fixed point at 500 Hz, whose positions
/// wobble by up to some 0.004° from tick to tick, within the engine's
/// stated 1e-4 of the travel: second differences at 500 Hz read that as
/// up to 1800°/s² against a limit of 720, so its limits are checked over
/// 10 ticks, 20 ms, where the motion's own acceleration shows: 725°/s²
/// there, measured).
fn assert_trace_within_limits(text: &str, hz: f64, what: &str) {
    assert_trace_within(text, hz, &DEMO_LIMITS, None, what);
}

/// A `--trace` at `hz` within `limits` (per axis: max_velocity,
/// max_acceleration), as [`assert_trace_within_limits`] checks it; with
/// `piece` (seconds), the acceleration by second differences over that
/// long instead, for a plan the host cut into linear pieces of it (whose
/// corners are the plan's own velocity steps: issue 26 makes them native).
fn assert_trace_within(text: &str, hz: f64, limits: &[(f64, f64)], piece: Option<f64>, what: &str) {
    let (eps, stride) = if hz < 1000.0 { (1.6e-5, 10) } else { (8e-6, 1) };
    let acc_stride = piece.map_or(stride, |p| (p * hz).round() as usize);
    let ticks: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    for (a, &(v_max, a_max)) in limits.iter().enumerate() {
        let x: Vec<f64> = ticks.iter().map(|r| r[2 + a]).collect();
        let h = hz / stride as f64;
        for k in stride..x.len() - stride {
            let v = (x[k + stride] - x[k]) * h;
            assert!(
                v.abs() <= v_max * 1.001 + 2.0 * eps * h,
                "{what} axis {a}, tick {k}: {v}/s"
            );
        }
        let (s, h) = (acc_stride, hz / acc_stride as f64);
        for k in s..x.len() - s {
            let acc = (x[k + s] - 2.0 * x[k] + x[k - s]) * h * h;
            assert!(
                acc.abs() <= a_max * 1.02 + 4.0 * eps * h * h,
                "{what} axis {a}, tick {k}: {acc}/s²"
            );
        }
    }
}

/// The MCU's statuses in a `--log`, in order.
fn logged_statuses(log: &Path) -> Vec<link::Status> {
    let text = std::fs::read_to_string(log).unwrap();
    let mut out = Vec::new();
    for l in text.lines() {
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != 4 || f[1] != "received" {
            continue;
        }
        let bytes: Vec<u8> = (0..f[3].len() / 2)
            .map(|i| u8::from_str_radix(&f[3][2 * i..2 * i + 2], 16).unwrap())
            .collect();
        for m in link::messages(&bytes).flatten() {
            if let Message::Status(st) = m {
                out.push(st);
            }
        }
    }
    out
}

#[test]
fn the_trace_is_proved_follows_the_plan_keeps_the_limits_and_starts_at_home() {
    // `--trace`: every MCU tick's positions from the host's run of the
    // executor. Checked against the plan (`servoease plan`, 100 Hz) at
    // the ticks its rows fall on, and, tick by tick, against the axes'
    // max_velocity and max_acceleration ([`assert_trace_within_limits`]).
    //
    // Boot state, from the same run: the demo starts at home and ends
    // there (its plan's first and last rows), so the duties the MCU holds
    // after the motion are home's; between Configure and the first segment
    // (half a second of lead) the MCU reports those already, not 0 (limp).
    let (t, rows) = planned(Path::new(DEMO));
    assert!(rows[0] == rows[rows.len() - 1] && t.len() > 2, "{rows:?}");
    let _one = one_qemu();
    for (target, hz) in mcus() {
        let dir = scratch("onboard-trace");
        let trace = dir.join("trace.csv");
        let log = dir.join("link.csv");
        let mut args = vec![
            "stream",
            DEMO,
            "--quiet",
            "--trace",
            trace.to_str().unwrap(),
            "--log",
            log.to_str().unwrap(),
        ];
        args.extend_from_slice(target);
        let out = run(&args);
        let err = stderr(&out);
        assert!(out.status.success(), "{target:?}: {err}");
        let (matched, reported) = telemetry(&err);
        assert_eq!(matched, reported, "{target:?}: {err}");
        assert!(
            err.contains(&format!("trace: {reported} ticks in ")) && err.contains(", proved: "),
            "{target:?}: {err}"
        );
        let st = logged_statuses(&log);
        let first = st
            .iter()
            .position(|s| s.active != link::Status::IDLE)
            .unwrap_or_else(|| panic!("{target:?}: no segment ran"));
        // The lead's dwell holds where the motion starts, home, where it
        // ends; before it every output is home or not driven yet (the
        // statuses come at 50 Hz: set-up can take less than one apart).
        let (lead, last) = (&st[first], st.last().unwrap());
        assert_eq!(last.depth, 0, "{target:?}: {last:?}");
        assert!(
            last.duties[..2].iter().all(|&d| d > 0),
            "{target:?}: {last:?}"
        );
        assert_eq!(lead.duties[..2], last.duties[..2], "{target:?}: {lead:?}");
        for before in &st[..first] {
            let home_or_off = before.duties[..2]
                .iter()
                .zip(&last.duties[..2])
                .all(|(&d, &h)| d == 0 || d == h);
            assert!(home_or_off, "{target:?}: {before:?}");
        }
        let text = std::fs::read_to_string(&trace).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("tick,t_s,pan,tilt"));
        let ticks: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(ticks.len(), reported as usize, "{target:?}");
        for (k, row) in ticks.iter().enumerate() {
            assert_eq!(row[0], k as f64);
            assert!((row[1] - k as f64 / hz).abs() < 1e-6);
        }
        // The plan's rows, at the ticks they fall on.
        // The trace starts with the lead: half a second at the motion's
        // first positions (a dwell the MCU runs from when it arrives),
        // then the plan.
        let lead = (0.5 * hz).round() as usize;
        assert!(
            ticks[..lead].iter().all(|r| r[2..] == ticks[0][2..]),
            "{target:?}"
        );
        let per_row = (hz / 100.0).round() as usize;
        for (i, (ti, want)) in t.iter().zip(&rows).enumerate() {
            let k = (ti * hz).round() as usize;
            if i + 1 == t.len() || (ti * hz - k as f64).abs() > 1e-6 {
                continue;
            }
            assert_eq!(k, i * per_row);
            // Segments start and end on whole ticks: within a tick's
            // travel at the axis's top speed.
            for a in 0..2 {
                let got = ticks[lead + k][2 + a];
                assert!(
                    (got - want[a]).abs() <= DEMO_LIMITS[a].0 / hz,
                    "{target:?} t = {ti}, axis {a}: {got} against the plan's {}",
                    want[a]
                );
            }
        }
        assert_trace_within_limits(&text, hz, &format!("{target:?}"));
    }
}

#[test]
fn trace_off_the_link_is_refused_before_anything_is_sent() {
    let dir = scratch("trace-refused");
    let file = two_axis_motion(&dir, "maestro", "", "");
    let trace = dir.join("t.csv");
    let out = run(&[
        "stream",
        file.to_str().unwrap(),
        "--sim",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("only the onboard link (protocol = \"link\") has MCU ticks to trace")
            && err.contains("speaks maestro"),
        "{err}"
    );
    assert!(!trace.exists());
}

#[test]
fn qemu_without_the_firmware_sources_says_what_it_needs_and_exits_2() {
    // What an installed binary meets away from its checkout: nothing to
    // build the firmware from.
    let out = std::process::Command::new(bin())
        .args(["stream", DEMO, "--qemu", "m4f", "--quiet"])
        .env(
            "SERVOEASE_FIRMWARE_DIR",
            "/nonexistent/servoease/examples/firmware",
        )
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("SERVOEASE_FIRMWARE_DIR=/nonexistent/servoease/examples/firmware")
            && err.contains("examples/firmware folder of a servoease checkout"),
        "{err}"
    );
}
