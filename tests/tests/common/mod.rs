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

/// The `servoease` binary, built once per test run.
pub fn bin() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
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

/// A `servoease sim` process and the device path it printed.
pub struct Sim {
    pub child: Child,
    pub path: String,
    pub record: PathBuf,
}

impl Sim {
    pub fn start(protocol: &str, dir: &Path) -> Sim {
        let record = dir.join(format!("record-{protocol}.csv"));
        let mut child = Command::new(bin())
            .args(["sim", "--protocol", protocol, "--record"])
            .arg(&record)
            .stdin(Stdio::null())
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
