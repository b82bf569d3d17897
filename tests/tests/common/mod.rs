//! Running the real `servoease` binary and simulated controllers.
#![allow(
    dead_code,
    unreachable_pub,
    missing_docs,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The `servoease` binary: `SERVOEASE_BIN` if set (scripts/test.sh builds
/// it once for every test process nextest starts), else built once per
/// test binary.
pub fn bin() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        if let Some(b) = std::env::var_os("SERVOEASE_BIN") {
            return PathBuf::from(b);
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .unwrap()
            .to_path_buf();
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-q", "-p", "servoease-cli", "--bin", "servoease"])
            .current_dir(&root)
            .status()
            .expect("running cargo build");
        assert!(status.success(), "building servoease failed");
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("target"));
        let exe = target
            .join("debug")
            .join(format!("servoease{}", std::env::consts::EXE_SUFFIX));
        assert!(exe.exists(), "no binary at {}", exe.display());
        exe
    })
}

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("servoease-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a motion file and returns its path.
pub fn motion(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `servoease ARGS` to completion.
pub fn run(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("running servoease")
}

/// Starts `servoease ARGS` with stderr piped.
pub fn spawn(args: &[&str]) -> Child {
    Command::new(bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting servoease")
}

/// Runs `servoease ARGS` and sends it one Ctrl-C (SIGINT) `after` its
/// start.
pub fn interrupted(args: &[&str], after: Duration) -> Output {
    stopped_by(args, after, "INT")
}

/// Runs `servoease ARGS`, sends it `sig` (`INT`, `TERM`, `HUP`) after
/// `after`, and waits for it to end.
pub fn stopped_by(args: &[&str], after: Duration, sig: &str) -> Output {
    let child = spawn(args);
    std::thread::sleep(after);
    signal(child.id(), sig);
    child.wait_with_output().expect("waiting for servoease")
}

/// A `servoease sim` process and the device path it printed.
pub struct Sim {
    pub child: Child,
    pub path: String,
    pub record: PathBuf,
}

impl Sim {
    pub fn start(protocol: &str, dir: &Path) -> Sim {
        Sim::start_with(protocol, dir, &[])
    }

    /// A bus of servos at `ids` (for a controller protocol, its own
    /// channels: no `--ids`).
    pub fn bus(protocol: &str, dir: &Path, ids: &str) -> Sim {
        let bus = servoease_cli::protocol::find(protocol).is_some_and(|r| r.info.bus);
        if bus {
            Sim::start_with(protocol, dir, &["--ids", ids])
        } else {
            Sim::start(protocol, dir)
        }
    }

    /// With more `servoease sim` arguments; `--once`: it exits when the
    /// client closes the port ([`Sim::wait`] waits for that).
    pub fn start_with(protocol: &str, dir: &Path, extra: &[&str]) -> Sim {
        let mut args = vec!["--once"];
        args.extend_from_slice(extra);
        Sim::serving(protocol, dir, &args)
    }

    /// `servoease sim --protocol P --record … ARGS`, serving until stopped
    /// (unless ARGS has `--once`).
    pub fn serving(protocol: &str, dir: &Path, extra: &[&str]) -> Sim {
        let record = dir.join(format!("record-{protocol}.csv"));
        let mut child = Command::new(bin())
            .args(["sim", "--protocol", protocol, "--record"])
            .arg(&record)
            .args(extra)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting servoease sim");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let path = line.trim().to_string();
        assert!(path.starts_with("/dev/"), "sim printed {path:?}");
        Sim {
            child,
            path,
            record,
        }
    }

    /// Waits for the sim to exit on its own (it does when the client closes).
    pub fn wait(mut self, within: Duration) -> Vec<Row> {
        let start = Instant::now();
        loop {
            if self.child.try_wait().unwrap().is_some() {
                break;
            }
            if start.elapsed() > within {
                let _ = self.child.kill();
                let _ = self.child.wait();
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        read_record(&self.record)
    }

    /// As [`Sim::wait`], with what the simulator said on stderr.
    pub fn wait_output(mut self, within: Duration) -> (Vec<Row>, String) {
        let mut err = self.child.stderr.take().unwrap();
        let rows = self.wait(within);
        let mut text = String::new();
        std::io::Read::read_to_string(&mut err, &mut text).unwrap();
        (rows, text)
    }

    /// Stops a serving simulator with SIGTERM; its record and what it said
    /// on stderr (the summary).
    pub fn terminate(self) -> (Vec<Row>, String) {
        signal(self.child.id(), "TERM");
        self.wait_output(Duration::from_secs(10))
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One row of a simulator's record.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub t: f64,
    pub command: String,
    pub id: String,
    pub value: String,
    pub arg: String,
}

pub fn read_record(path: &Path) -> Vec<Row> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            Row {
                t: rec[0].parse().unwrap(),
                command: rec[1].to_string(),
                id: rec[2].to_string(),
                value: rec[3].to_string(),
                arg: rec[4].to_string(),
            }
        })
        .collect()
}

/// The planned positions: `servoease plan FILE` parsed, one Vec per row
/// (without t).
pub fn planned(file: &Path) -> (Vec<f64>, Vec<Vec<f64>>) {
    let out = run(&["plan", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r = csv::Reader::from_reader(out.stdout.as_slice());
    let mut ts = Vec::new();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        ts.push(rec[0].parse().unwrap());
        rows.push(rec.iter().skip(1).map(|x| x.parse().unwrap()).collect());
    }
    (ts, rows)
}

/// The README's mapping, computed independently of the core: linear from
/// min..max onto out_min..out_max, clamped, rounded to nearest (halves away
/// from zero).
pub fn map(x: f64, min: f64, max: f64, out_min: f64, out_max: f64) -> i64 {
    let x = x.clamp(min, max);
    let v = out_min + (x - min) * (out_max - out_min) / (max - min);
    v.round() as i64
}

/// Sends SIGINT (or another signal) to a process.
pub fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{sig}"), &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig} {pid}");
}

/// A serial line that corrupts: a pseudo-terminal the tool opens (`path`),
/// forwarding to a simulator's device and back, flipping one random bit in
/// a given share of the bytes each way (seeded, so a run is repeatable),
/// able to go silent toward the host (a device that stops answering) and to
/// hold the device's bytes back once (a stalled USB adapter or host).
pub struct FaultyLine {
    pub path: String,
    mute: std::sync::Arc<std::sync::atomic::AtomicBool>,
    stall_ms: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// Bytes corrupted (host → device, device → host).
    pub flipped: std::sync::Arc<[std::sync::atomic::AtomicU64; 2]>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl FaultyLine {
    /// Between the tool and the device at `device` (a simulator's path):
    /// `share` of the bytes get one bit flipped, each way.
    pub fn start(device: &str, share: f64, seed: u64) -> FaultyLine {
        use serialport::SerialPort;
        use std::io::{Read, Write};
        use std::sync::Arc;
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let (master, slave) = serialport::TTYPort::pair().unwrap();
        let path = slave.name().unwrap();
        drop(slave);
        let dev = serialport::new(device, 115_200)
            .timeout(Duration::from_millis(10))
            .open_native()
            .unwrap();
        let mute = Arc::new(AtomicBool::new(false));
        let stall_ms = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let flipped = Arc::new([AtomicU64::new(0), AtomicU64::new(0)]);
        let mut threads = Vec::new();
        // A 64-bit LCG (Knuth's MMIX constants): share and bit from its top bits.
        let lcg = |s: &mut u64| {
            *s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *s >> 11
        };
        let ends = [
            (
                master.try_clone_native().unwrap(),
                dev.try_clone_native().unwrap(),
                0usize,
            ),
            (dev, master, 1usize),
        ];
        for (mut from, mut to, dir) in ends {
            let (mute, stop, flipped) = (mute.clone(), stop.clone(), flipped.clone());
            let stall_ms = stall_ms.clone();
            let mut state = seed ^ (dir as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            from.set_timeout(Duration::from_millis(10)).unwrap();
            threads.push(std::thread::spawn(move || {
                let mut buf = [0u8; 512];
                let mut connected = false;
                while !stop.load(Ordering::Relaxed) {
                    match from.read(&mut buf) {
                        Ok(0) => break,
                        Ok(n) => {
                            connected = true;
                            let bytes = &mut buf[..n];
                            for b in bytes.iter_mut() {
                                let r = lcg(&mut state);
                                if (r as f64 / (1u64 << 53) as f64) < share {
                                    *b ^= 1 << (lcg(&mut state) % 8);
                                    flipped[dir].fetch_add(1, Ordering::Relaxed);
                                }
                            }
                            // Toward the device: at the rate the tool set
                            // its end to (a bus servo hears only its own).
                            if dir == 0
                                && let Ok(b) = from.baud_rate()
                                && to.baud_rate().is_ok_and(|d| d != b)
                            {
                                let _ = to.set_baud_rate(b);
                            }
                            if dir == 1 && mute.load(Ordering::Relaxed) {
                                continue;
                            }
                            let stall = if dir == 1 {
                                stall_ms.swap(0, Ordering::Relaxed)
                            } else {
                                0
                            };
                            std::thread::sleep(Duration::from_millis(stall));
                            if to.write_all(bytes).is_err() {
                                break;
                            }
                        }
                        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                        // The tool has not opened its end yet, or has closed it.
                        Err(_) if !connected => std::thread::sleep(Duration::from_millis(5)),
                        Err(_) => break,
                    }
                }
                // Either end gone: stop the other direction too, so the
                // device's end closes and the simulator exits.
                stop.store(true, Ordering::Relaxed);
            }));
        }
        FaultyLine {
            path,
            mute,
            stall_ms,
            stop,
            flipped,
            threads,
        }
    }

    /// From now on nothing the device sends reaches the tool.
    pub fn mute(&self) {
        self.mute.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// The next bytes from the device reach the tool `ms` late (and those
    /// behind them with them).
    pub fn stall(&self, ms: u64) {
        self.stall_ms
            .store(ms, std::sync::atomic::Ordering::Relaxed);
    }

    /// Bytes corrupted so far, host → device and device → host.
    pub fn flips(&self) -> (u64, u64) {
        use std::sync::atomic::Ordering::Relaxed;
        (self.flipped[0].load(Relaxed), self.flipped[1].load(Relaxed))
    }
}

impl Drop for FaultyLine {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// A 5 s, 100 Hz two-axis move (501 frames) for `protocol`, with extra
/// controller keys and axis keys.
pub fn two_axis_motion(dir: &Path, protocol: &str, controller: &str, axis: &str) -> PathBuf {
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

pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The number after `prefix` in `text`.
pub fn number_after(text: &str, prefix: &str) -> u64 {
    text.split(prefix)
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number after {prefix:?} in {text}"))
}

/// The decimal number (sign, digits, point) that follows the first
/// `prefix` in `text`, as [`number_after`] for whole numbers.
pub fn decimal_after(text: &str, prefix: &str) -> f64 {
    text.split(prefix)
        .nth(1)
        .and_then(|s| {
            s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+'))
                .next()
        })
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number after {prefix:?} in {text}"))
}

/// Dynamixel Protocol 2.0 CRC-16 (polynomial 0x8005, MSB first, initial 0),
/// bit by bit as the ROBOTIS e-Manual gives it.
pub fn crc16_dynamixel(data: &[u8]) -> u16 {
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

/// A tool a test needs, and how to get it.
pub struct Needs {
    /// What is missing, in a few words.
    pub what: String,
    /// The command that installs it.
    pub install: String,
}

/// Whether `needs` are met; for the first that is not, the test is
/// skipped: one line on standard error (written past the test harness's
/// capture, so plain `cargo test` shows it), and one in the file
/// `SERVOEASE_SKIPPED` names, where `scripts/test.sh` counts skips and
/// fails on any.
pub fn have(needs: &[(bool, Needs)]) -> bool {
    let Some((_, n)) = needs.iter().find(|(ok, _)| !ok) else {
        return true;
    };
    let test = std::thread::current()
        .name()
        .unwrap_or("a test")
        .to_string();
    skipped(&test, n);
    false
}

/// Says `test` was skipped for want of `n`.
pub fn skipped(test: &str, n: &Needs) {
    use std::io::Write as _;
    let line = format!(
        "skipped: {test}: needs {} (install: {})\n",
        n.what, n.install
    );
    let _ = std::io::stderr().write_all(line.as_bytes());
    if let Some(log) = std::env::var_os("SERVOEASE_SKIPPED") {
        let _ = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .and_then(|mut f| f.write_all(line.as_bytes()));
    }
}

/// Whether `cmd ARGS` runs and exits 0 here.
pub fn runs(cmd: &str, args: &[&str]) -> bool {
    Command::new(cmd)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// QEMU for the Cortex-M boards.
pub fn qemu() -> (bool, Needs) {
    (
        runs("qemu-system-arm", &["--version"]),
        Needs {
            what: "qemu-system-arm".into(),
            install: "apt-get install qemu-system-arm".into(),
        },
    )
}

/// The Rust standard library for a thumb target, to build the firmware.
pub fn thumb_target(target: &str) -> (bool, Needs) {
    let sysroot = Command::new(std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into()))
        .args(["--print", "sysroot"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let have = sysroot.is_some_and(|s| Path::new(&s).join("lib/rustlib").join(target).is_dir());
    (
        have,
        Needs {
            what: target.into(),
            install: format!("rustup target add {target}"),
        },
    )
}

/// tmux, which gives `jog` a real terminal in the tests.
pub fn tmux() -> (bool, Needs) {
    (
        runs("tmux", &["-V"]),
        Needs {
            what: "tmux".into(),
            install: "apt-get install tmux".into(),
        },
    )
}

/// A font for the labels of PNG plots.
pub fn font() -> (bool, Needs) {
    (
        servoease_cli::plot::register_font().is_ok(),
        Needs {
            what: "a system font for PNG plots".into(),
            install: "apt-get install fonts-dejavu-core".into(),
        },
    )
}

/// The frames of the move from where bus servos were found to the
/// motion's start that the summary counts (`approach: N frames …`), 0 if
/// none: they come before the motion's own.
pub fn approach_frames(err: &str) -> usize {
    err.split("approach: ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .map_or(0, |n| n.parse().unwrap())
}
