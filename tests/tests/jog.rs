//! `servoease jog` in a real terminal: tmux runs it against the simulator,
//! keys are sent with send-keys and the screen read with capture-pane; what
//! the simulator received and what the saved file holds are checked.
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
use std::time::{Duration, Instant};

const FILE: &str = "\
# A pan-tilt head, calibration guessed.
rate_hz = 100

[controller]
protocol = \"maestro\"

[[axis]]
name = \"pan\"
channel = 0
min = -90.0
max = 90.0
out_min = 1000       # µs at min (a guess)
out_max = 2000       # µs at max
home = 0.0
max_velocity = 180.0      # °/s: 1000 µs/s on this calibration

[[axis]]
name = \"tilt\"     # the second servo
channel = 1
min = -45.0
max = 45.0
max_velocity = 90.0

[[move]]
to = { pan = 10.0 }
duration = 1.0
";

/// A jog session in its own tmux server.
struct Tmux {
    socket: String,
    dir: PathBuf,
}

impl Tmux {
    /// `servoease ARGS` in a 130×16 terminal; its process ID, exit code
    /// and stderr go to files in `dir`.
    fn start(dir: &Path, args: &[&str]) -> Tmux {
        Tmux::start_in(dir, args, "")
    }

    /// The same, the shell around it first running `prelude` (e.g. a trap
    /// that keeps it alive to write the exit code when its terminal goes).
    fn start_in(dir: &Path, args: &[&str], prelude: &str) -> Tmux {
        let t = Tmux::launch(dir, args, prelude);
        t.wait_for("servoease jog");
        t
    }

    /// As [`Tmux::start_in`], without waiting for jog's screen (for a jog
    /// that ends before it opens one).
    fn launch(dir: &Path, args: &[&str], prelude: &str) -> Tmux {
        let socket = format!("servoease-jog-{}-{}", std::process::id(), dir.display())
            .replace(['/', '.'], "-");
        let cmd = format!(
            "sh -c '{prelude} sh -c \"echo \\$\\$ >{pid}; exec {bin} {args}\" 2>{err}; echo $? >{exit}; sleep 60'",
            pid = dir.join("pid").display(),
            bin = bin().display(),
            args = args.join(" "),
            err = dir.join("stderr").display(),
            exit = dir.join("exit").display()
        );
        let ok = Command::new("tmux")
            .args([
                "-L",
                &socket,
                "new-session",
                "-d",
                "-s",
                "jog",
                "-x",
                "130",
                "-y",
                "16",
            ])
            .arg(cmd)
            .status()
            .unwrap();
        assert!(ok.success());
        Tmux {
            socket,
            dir: dir.to_path_buf(),
        }
    }

    /// The jog process's ID.
    fn pid(&self) -> u32 {
        let start = Instant::now();
        loop {
            let pid = std::fs::read_to_string(self.dir.join("pid"));
            if let Some(pid) = pid.ok().and_then(|p| p.trim().parse().ok()) {
                return pid;
            }
            assert!(start.elapsed() < Duration::from_secs(30), "no pid");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Closes the terminal: the tmux server and its pseudo-terminal go.
    fn close(&self) {
        let _ = Command::new("tmux")
            .args(["-L", &self.socket, "kill-server"])
            .status();
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["-L", &self.socket, "capture-pane", "-p", "-t", "jog"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn wait_for(&self, text: &str) -> String {
        let start = Instant::now();
        loop {
            let s = self.screen();
            if s.contains(text) {
                return s;
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "no {text:?} on:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn keys(&self, keys: &[&str]) {
        for k in keys {
            let ok = Command::new("tmux")
                .args(["-L", &self.socket, "send-keys", "-t", "jog", k])
                .status()
                .unwrap();
            assert!(ok.success());
            std::thread::sleep(Duration::from_millis(30));
        }
    }

    /// The row of `axis`: its cells split on blanks.
    fn row(&self, axis: &str) -> Vec<String> {
        let s = self.screen();
        let line = s
            .lines()
            .find(|l| l.get(2..).is_some_and(|r| r.starts_with(axis)))
            .unwrap_or_else(|| panic!("no row for {axis}:\n{s}"));
        line[2..].split_whitespace().map(str::to_string).collect()
    }

    /// Waits until `axis` has been sent `value` (it arrived).
    fn wait_sent(&self, axis: &str, value: &str) {
        self.wait_cell(axis, 3, value);
    }

    /// Waits until cell `col` of `axis`'s row shows `value` (the screen is
    /// redrawn after each key, but a loaded machine may take a while).
    fn wait_cell(&self, axis: &str, col: usize, value: &str) {
        let start = Instant::now();
        while self.row(axis)[col] != value {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "{axis}'s cell {col} never showed {value}:\n{}",
                self.screen()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the process to end: its exit code and stderr.
    fn exit(&self) -> (i32, String) {
        let start = Instant::now();
        loop {
            // The shell creates the file before it writes the code.
            let code = std::fs::read_to_string(self.dir.join("exit"));
            if let Some(code) = code.ok().and_then(|c| c.trim().parse().ok()) {
                let err = std::fs::read_to_string(self.dir.join("stderr")).unwrap();
                return (code, err);
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "{}",
                self.screen()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["-L", &self.socket, "kill-server"])
            .status();
    }
}

/// The set_target values sent to `channel`, in µs.
fn targets(rec: &[Row], channel: &str) -> Vec<f64> {
    timed(rec, channel).into_iter().map(|(_, v)| v).collect()
}

/// The same with the simulator's receive times.
fn timed(rec: &[Row], channel: &str) -> Vec<(f64, f64)> {
    rec.iter()
        .filter(|r| r.command == "set_target" && r.id == channel)
        .map(|r| (r.t, r.value.parse::<f64>().unwrap() / 4.0))
        .collect()
}

#[test]
fn keys_move_the_servos_smoothly_and_the_calibration_is_saved_with_the_comments() {
    if !have(&[tmux()]) {
        return;
    }
    let dir = scratch("jog-save");
    let file = motion(&dir, "head.toml", FILE);
    let rec = dir.join("rec.csv");
    let t = Tmux::start(
        &dir,
        &[
            "jog",
            file.to_str().unwrap(),
            "--sim",
            "--sim-record",
            rec.to_str().unwrap(),
        ],
    );
    // Both axes at home: pan 1500 µs, tilt (default 1000..2000) 1500.
    t.wait_cell("pan", 2, "1500");
    // Pan up by two coarse steps (0.5 % of the Maestro's 0..4095 µs is 20
    // µs; coarse ×10) and one fine step: 1920 µs. Call it max.
    t.keys(&["S-Right", "S-Right", "Right"]);
    t.wait_cell("pan", 2, "1920");
    std::thread::sleep(Duration::from_millis(700));
    t.keys(&["]"]);
    t.wait_for("pan: out_max = 1920");
    // Tilt: type 1300 and call it min; then home at 1400.
    t.keys(&["Down", "=", "1", "3", "0", "0", "Enter"]);
    std::thread::sleep(Duration::from_millis(700));
    t.keys(&["["]);
    t.wait_for("tilt: out_min = 1300");
    t.keys(&["=", "1", "4", "0", "0", "Enter"]);
    std::thread::sleep(Duration::from_millis(300));
    t.keys(&["h"]);
    let s = t.wait_for("tilt: home = ");
    assert!(s.contains("(not saved)"), "{s}");
    // Out of the controller's range: refused, said.
    t.keys(&["=", "5", "0", "0", "0", "Enter"]);
    t.wait_for("5000 is outside the controller's range 0..4095");
    t.keys(&["s"]);
    t.wait_for("saved ");
    // Both arrived before quitting.
    t.wait_sent("pan", "1920");
    t.wait_sent("tilt", "1400");
    t.keys(&["q"]);
    let (code, err) = t.exit();
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("calibration saved in"), "{err}");

    // The file: the same text but for the calibration lines; pan's home
    // stays on its 1500 µs (now -90 + 180·500/920 = 7.826087°); tilt's
    // home is at 1400 µs on 1300..2000 (-45 + 90·100/700).
    let saved = std::fs::read_to_string(&file).unwrap();
    let want = FILE
        .replace(
            "out_max = 2000       # µs at max",
            "out_max = 1920       # µs at max",
        )
        .replace(
            "home = 0.0\nmax_velocity = 180.0",
            "home = 7.826087\nmax_velocity = 180.0",
        )
        .replace(
            "max_velocity = 90.0\n",
            "max_velocity = 90.0\nout_min = 1300\nout_max = 2000\nhome = -32.142857\n",
        );
    assert_eq!(saved, want);
    assert_eq!(
        std::fs::read_to_string(dir.join("head.toml.bak")).unwrap(),
        FILE
    );
    // The saved file still plans.
    let out = run(&["plan", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // What the simulated Maestro got: pan went to 1920 µs and tilt to
    // 1400 µs, and from one frame to the next never faster than each
    // axis's speed (pan 180°/s on 1000 µs per 180°: 1000 µs/s; tilt 90°/s
    // on its default 1000 µs per 90°: the same).
    let rec = read_record(&rec);
    let (pan, tilt) = (targets(&rec, "0"), targets(&rec, "1"));
    assert_eq!(pan.last(), Some(&1920.0));
    assert_eq!(tilt.last(), Some(&1400.0));
    for (name, ch) in [("pan", "0"), ("tilt", "1")] {
        let v = targets(&rec, ch);
        assert!(v.len() > 50, "{name}: {} frames", v.len());
        within_speed(name, &v);
        assert!(v.iter().all(|&x| x <= 2000.0), "{name}");
    }
}

/// At most 1000 µs/s (both axes' speed in FILE) for one frame at 100 Hz,
/// and 1 µs for the rounding of two whole-µs values: a step from one
/// frame to the next, whatever their receive times say.
fn within_speed(name: &str, v: &[f64]) {
    for (k, w) in v.windows(2).enumerate() {
        assert!(
            (w[1] - w[0]).abs() <= 1000.0 / 100.0 + 1.0,
            "{name}: frame {k}: {} → {} µs",
            w[0],
            w[1]
        );
    }
}

#[test]
fn a_stalled_jog_goes_on_from_where_it_was_without_a_step() {
    if !have(&[tmux()]) {
        return;
    }
    // A 400 µs move (1520 to 1920 µs, 0.4 s at 1000 µs/s), and jog
    // stopped for 300 ms in the middle of it, as a loaded host stalls it:
    // the next frame takes the move on by one frame's worth, not by the
    // 300 ms it missed.
    let (t, rec) = jog_off("jog-stall", "");
    t.keys(&["S-Right", "S-Right"]);
    std::thread::sleep(Duration::from_millis(100));
    let pid = t.pid();
    signal(pid, "STOP");
    std::thread::sleep(Duration::from_millis(300));
    signal(pid, "CONT");
    t.wait_sent("pan", "1920");
    t.keys(&["q"]);
    let (code, err) = t.exit();
    assert_eq!(code, 0, "{err}");
    // The last frame is the on-stop action's (off: 0).
    let rec = read_record(&rec);
    let pan = targets(&rec, "0");
    let (off, moved) = pan.split_last().unwrap();
    assert_eq!(*off, 0.0);
    assert_eq!(moved.last(), Some(&1920.0));
    within_speed("pan", moved);
}

/// Jog on the simulator with `--on-stop off` in a tmux terminal, the
/// shell around it first running `prelude`; the simulator's record path.
fn jog_off(name: &str, prelude: &str) -> (Tmux, PathBuf) {
    let dir = scratch(name);
    let file = motion(&dir, "head.toml", FILE);
    let rec = dir.join("rec.csv");
    let args = [
        "jog",
        file.to_str().unwrap(),
        "--sim",
        "--on-stop",
        "off",
        "--sim-record",
        rec.to_str().unwrap(),
    ];
    let t = Tmux::start_in(&dir, &args, prelude);
    t.keys(&["Right"]);
    std::thread::sleep(Duration::from_millis(300));
    (t, rec)
}

/// Its stderr says the on-stop action was `off`, and the simulator's last
/// target for both channels is 0 (the Maestro's outputs off).
fn ended_off(err: &str, rec: &Path, how: &str) {
    assert!(err.contains("on quit: off"), "{how}: {err}");
    let rec = read_record(rec);
    assert_eq!(targets(&rec, "0").last(), Some(&0.0), "{how}");
    assert_eq!(targets(&rec, "1").last(), Some(&0.0), "{how}");
}

#[test]
fn ctrl_c_does_the_on_stop_action_and_a_vanished_port_ends_it_like_stream() {
    if !have(&[tmux()]) {
        return;
    }
    // Ctrl-C with --on-stop off: the Maestro's outputs go to 0, exit 130.
    let (t, rec) = jog_off("jog-ctrl-c", "");
    t.keys(&["C-c"]);
    let (code, err) = t.exit();
    assert_eq!(code, 130, "{err}");
    ended_off(&err, &rec, "Ctrl-C");
    // Nothing was saved.
    let file = rec.with_file_name("head.toml");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), FILE);
    assert!(!rec.with_file_name("head.toml.bak").exists());

    // A port that vanishes: the message and exit code stream gives.
    let dir = scratch("jog-vanish");
    let file = motion(&dir, "head.toml", FILE);
    let mut sim = Sim::start("maestro", &dir);
    let t = Tmux::start(&dir, &["jog", file.to_str().unwrap(), "--port", &sim.path]);
    std::thread::sleep(Duration::from_millis(300));
    sim.kill();
    let (code, err) = t.exit();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(&format!("{} failed after", sim.path))
            && err.contains("the port is gone or the controller stopped answering"),
        "{err}"
    );

    // A port that is not there: exit 1, as stream (it was 2, a usage
    // error, in jog: issue 30).
    let dir = scratch("jog-noport");
    let file = motion(&dir, "head.toml", FILE);
    let t = Tmux::launch(
        &dir,
        &[
            "jog",
            file.to_str().unwrap(),
            "--port",
            "/dev/servoease-no-such-port",
        ],
        "",
    );
    let (code, err) = t.exit();
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("no such port /dev/servoease-no-such-port"),
        "{err}"
    );
}

/// Whether process `pid` is still running (and not a zombie waiting for
/// its parent).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit(')')
            .next()
            .is_some_and(|r| !r.trim_start().starts_with('Z'))
    })
}

/// Waits until `pid` is gone; how long that took.
fn gone_within(pid: u32, limit: Duration) -> Duration {
    let start = Instant::now();
    while alive(pid) {
        assert!(start.elapsed() < limit, "jog still running after {limit:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    start.elapsed()
}

#[test]
fn sigterm_sighup_and_a_closed_terminal_end_jog_within_a_second_after_its_on_stop() {
    if !have(&[tmux()]) {
        return;
    }
    // kill, and the SSH session or tmux pane closing: each ends jog with
    // its on-stop action (off: the Maestro's outputs to 0) in under 1 s.
    for (sig, code) in [("TERM", 143), ("HUP", 129)] {
        let (t, rec) = jog_off(&format!("jog-sig{sig}"), "");
        let pid = t.pid();
        signal(pid, sig);
        let took = gone_within(pid, Duration::from_secs(1));
        eprintln!("SIG{sig}: gone after {took:?}");
        let (exit, err) = t.exit();
        assert_eq!(exit, code, "SIG{sig}: {err}");
        ended_off(&err, &rec, &format!("SIG{sig}"));
    }
    // The terminal itself goes (its tmux server killed). The shell around
    // jog ignores SIGHUP to live on and write the exit code. Jog sees its
    // terminal hang up (exit 1) or, where the kernel also signals its
    // process group, SIGHUP first (129).
    let (t, rec) = jog_off("jog-closed", "trap \"\" HUP;");
    let pid = t.pid();
    t.close();
    let took = gone_within(pid, Duration::from_secs(1));
    eprintln!("closed terminal: gone after {took:?}");
    let (exit, err) = t.exit();
    assert!(exit == 1 || exit == 129, "exit {exit}: {err}");
    assert_eq!(exit == 1, err.contains("the terminal went away"), "{err}");
    ended_off(&err, &rec, "closed terminal");
}

#[test]
fn jog_needs_a_terminal_and_one_controller() {
    let dir = scratch("jog-refusals");
    let file = motion(&dir, "head.toml", FILE);
    let out = run(&["jog", file.to_str().unwrap(), "--sim"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("run it in a terminal"));
}
