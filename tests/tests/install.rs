//! What `cargo install --path host-cli` users get besides the binary:
//! shell completions and man pages generated from the clap definitions.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;

use common::*;
use std::process::Command;

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const COMMANDS: [&str; 6] = ["plan", "stream", "sim", "ports", "completions", "man"];

fn completions(shell: &str) -> String {
    let out = run(&["completions", shell]);
    assert!(out.status.success(), "{}", stderr(&out));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn bash_completes_commands_and_flags() {
    let script = completions("bash");
    // Sourced in bash, the completion function offers `stream` for `st`
    // and `--sim` for `servoease stream --si`.
    let dir = scratch("completions");
    let file = dir.join("servoease.bash");
    std::fs::write(&file, &script).unwrap();
    let complete = |words: &str| {
        let probe = format!(
            "source {}; COMP_WORDS=({words}); COMP_CWORD=$((${{#COMP_WORDS[@]}} - 1)); \
             _servoease servoease \"${{COMP_WORDS[COMP_CWORD]}}\" \"${{COMP_WORDS[COMP_CWORD-1]}}\"; \
             printf '%s\\n' \"${{COMPREPLY[@]}}\"",
            file.display()
        );
        let out = Command::new("bash").args(["-c", &probe]).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let got = complete("servoease st");
    assert_eq!(got.lines().collect::<Vec<_>>(), ["stream"], "{got}");
    let got = complete("servoease stream --si");
    let mut flags: Vec<&str> = got.lines().collect();
    flags.sort_unstable();
    assert_eq!(flags, ["--sim", "--sim-record"], "{got}");
}

#[test]
fn every_shell_gets_a_script_naming_every_command() {
    for (shell, marker) in [
        ("zsh", "#compdef servoease"),
        ("fish", "complete -c servoease"),
        (
            "powershell",
            "Register-ArgumentCompleter -Native -CommandName 'servoease'",
        ),
        ("elvish", "edit:completion:arg-completer[servoease]"),
    ] {
        let script = completions(shell);
        assert!(script.contains(marker), "{shell}: {script}");
        for c in COMMANDS {
            assert!(script.contains(c), "{shell} lacks {c}");
        }
    }
    let out = run(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("invalid value 'tcsh'"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn man_pages_cover_every_command_and_option() {
    let out = run(&["man"]);
    assert!(out.status.success());
    let page = String::from_utf8(out.stdout).unwrap();
    assert!(page.contains(".TH servoease 1"), "{page}");
    for c in COMMANDS {
        assert!(page.contains(&format!("servoease\\-{c}(1)")), "{c}: {page}");
    }
    // One page per command, each with its own options.
    let dir = scratch("man");
    let out = run(&["man", "--dir", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    for (c, flag) in [
        ("stream", "\\-\\-sim"),
        ("sim", "\\-\\-ids"),
        ("plan", "\\-\\-derivatives"),
        ("completions", "powershell"),
    ] {
        let p = std::fs::read_to_string(dir.join(format!("servoease-{c}.1"))).unwrap();
        assert!(p.contains(&format!(".TH servoease-{c} 1")), "{c}: {p}");
        assert!(p.contains(flag), "{c} lacks {flag}: {p}");
    }
    // A folder that does not exist yet is made (a fresh home has no
    // man1); a file is refused.
    let fresh = dir.join("share/man/man1");
    let out = run(&["man", "--dir", fresh.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(fresh.join("servoease-stream.1").is_file());
    let file = dir.join("servoease.1");
    let out = run(&["man", "--dir", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("a file, not a folder"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn the_readmes_completion_and_man_commands_work_on_a_fresh_home() {
    // Issue 30: they failed there (the folders did not exist). The
    // README's install block after `cargo install`, run by sh with HOME a
    // new folder and the binary on PATH.
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
    let block = readme
        .split("```sh\ncargo install --path host-cli")
        .nth(1)
        .and_then(|r| r.split("```").next())
        .unwrap();
    let script: String = block.lines().skip(1).collect::<Vec<_>>().join("\n");
    assert!(script.contains("servoease man --dir"), "{script}");
    let home = scratch("fresh-home");
    let bin_dir = std::path::Path::new(&bin()).parent().unwrap().to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = std::process::Command::new("sh")
        .args(["-ec", &script])
        .env("HOME", &home)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{script}: {}", stderr(&out));
    for f in [
        ".local/share/bash-completion/completions/servoease",
        ".zfunc/_servoease",
        ".local/share/man/man1/servoease.1",
    ] {
        let p = home.join(f);
        assert!(p.metadata().is_ok_and(|m| m.len() > 100), "{f}");
    }
}
