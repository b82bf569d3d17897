//! Options and inputs checked before any work: output paths, baud and
//! option combinations, a closed pipe, JSON rows, bad UTF-8, too many
//! moves, `sim --ids`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};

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
    let file = two_axis_motion(&dir, "dynamixel", "", "");
    let f = file.to_str().unwrap();
    // The file's own check, for the same value.
    let in_file = two_axis_motion(&scratch("baud-file"), "dynamixel", "baud = 1234", "");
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
