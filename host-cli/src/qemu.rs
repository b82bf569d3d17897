//! `--qemu`: the onboard firmware (`examples/firmware`, binary `onboard`)
//! built for its board and booted under `qemu-system-arm` with its UART
//! on a pseudo-terminal, as `--sim` starts a simulator. Unix only (QEMU's
//! `-serial pty`).

use anyhow::{Context, Result, anyhow};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// The emulated board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Machine {
    /// MPS2-AN386, a Cortex-M4F: the f32 path at 1 kHz.
    M4f,
    /// The BBC micro:bit, a Cortex-M0: the fixed-point path at 500 Hz.
    M0,
}

impl Machine {
    fn target(self) -> &'static str {
        match self {
            Machine::M4f => "thumbv7em-none-eabihf",
            Machine::M0 => "thumbv6m-none-eabi",
        }
    }

    fn args(self) -> &'static [&'static str] {
        match self {
            Machine::M4f => &["-cpu", "cortex-m4", "-machine", "mps2-an386"],
            Machine::M0 => &["-machine", "microbit"],
        }
    }

    fn name(self) -> &'static str {
        match self {
            Machine::M4f => "Cortex-M4F (mps2-an386)",
            Machine::M0 => "Cortex-M0 (micro:bit)",
        }
    }
}

/// A running QEMU; killed when dropped, and by its watchdog when this
/// tool ends any other way.
pub struct Qemu {
    child: Child,
    /// `sh` waiting on a pipe only this process holds: when the tool ends
    /// however it ends (`kill -9` too), the pipe closes and it ends QEMU.
    watchdog: Option<Child>,
    /// The UART's pseudo-terminal.
    pub path: String,
    /// The board, as the summary names it.
    pub machine: &'static str,
}

/// Where the firmware's crate is: `SERVOEASE_FIRMWARE_DIR`, or the
/// `examples/firmware` of the checkout this binary was built from, if it
/// is still there (a binary from `cargo install` on another machine has
/// none).
///
/// # Errors
/// Neither names a folder with the firmware's `Cargo.toml`: the message
/// says what `--qemu` needs.
fn firmware_dir() -> Result<PathBuf> {
    let has_crate = |d: &std::path::Path| d.join("Cargo.toml").is_file();
    if let Some(d) = std::env::var_os("SERVOEASE_FIRMWARE_DIR").map(PathBuf::from) {
        return if has_crate(&d) {
            Ok(d)
        } else {
            Err(anyhow!(
                "SERVOEASE_FIRMWARE_DIR={}: no firmware crate there (it should name the \
                 examples/firmware folder of a servoease checkout)",
                d.display()
            ))
        };
    }
    let built_from = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/firmware");
    if has_crate(&built_from) {
        return Ok(built_from);
    }
    Err(anyhow!(
        "--qemu builds the onboard firmware from a servoease checkout, and the one this \
         binary was built from is not here; set SERVOEASE_FIRMWARE_DIR to the \
         examples/firmware folder of a checkout (with QEMU and the thumb targets installed)"
    ))
}

impl Qemu {
    /// Builds the firmware for `machine` (cargo, release) and boots it.
    ///
    /// # Errors
    /// If cargo or QEMU is missing or fails, or QEMU names no
    /// pseudo-terminal.
    pub fn boot(machine: Machine) -> Result<Qemu> {
        if cfg!(not(unix)) {
            return Err(anyhow!(
                "--qemu connects to QEMU's serial port on a pseudo-terminal, which this \
                 platform does not have; run it on Linux or macOS (or in WSL)"
            ));
        }
        let dir = firmware_dir()?;
        let target = machine.target();
        let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
            .args([
                "build",
                "--release",
                "-q",
                "--target",
                target,
                "--bin",
                "onboard",
            ])
            .current_dir(&dir)
            .status()
            .with_context(|| format!("building the onboard firmware in {}", dir.display()))?;
        if !status.success() {
            return Err(anyhow!(
                "building the onboard firmware for {target} failed (rustup target add {target})"
            ));
        }
        let elf = dir.join("target").join(target).join("release/onboard");
        let mut child = Command::new("qemu-system-arm")
            .args(machine.args())
            .args(["-nographic", "-monitor", "none", "-serial", "pty"])
            .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
            .arg(&elf)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            // Its own process group: a Ctrl-C at the terminal is the
            // tool's to handle (the on-stop action goes to the MCU), not
            // QEMU's to die of.
            .own_group()
            .spawn()
            .context("starting qemu-system-arm (Debian: apt-get install qemu-system-arm)")?;
        let watchdog = match watchdog(child.id()) {
            Ok(w) => w,
            Err(e) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(e);
            }
        };
        let out = child
            .stdout
            .take()
            .ok_or_else(|| anyhow!("no QEMU output"))?;
        let mut lines = BufReader::new(out).lines();
        let path = loop {
            match lines.next() {
                // "char device redirected to /dev/pts/3 (label serial0)"
                // (/dev/ttys003 on macOS).
                Some(Ok(l)) => {
                    const SAID: &str = "redirected to ";
                    if let Some(i) = l.find(SAID) {
                        let rest = &l[i + SAID.len()..];
                        let end = rest
                            .find(|c: char| c.is_whitespace() || c == ')')
                            .unwrap_or(rest.len());
                        break rest[..end].to_string();
                    }
                }
                _ => {
                    let _ = child.kill();
                    return Err(anyhow!(
                        "QEMU exited without naming its serial pseudo-terminal"
                    ));
                }
            }
        };
        // Keep draining QEMU's output so that it never blocks on it.
        std::thread::spawn(move || lines.for_each(drop));
        Ok(Qemu {
            child,
            watchdog,
            path,
            machine: machine.name(),
        })
    }

    /// Kills QEMU now (the MCU vanishing, for tests and Ctrl-C).
    pub fn kill(&mut self) {
        // The watchdog first: once QEMU is reaped its PID may be another
        // process's.
        if let Some(mut w) = self.watchdog.take() {
            let _ = w.kill();
            let _ = w.wait();
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the watchdog of QEMU's process `pid`: a POSIX `sh` (Linux and
/// macOS alike) that reads its standard input, a pipe whose writing end
/// only this process holds, and ends QEMU when that read ends: at this
/// process's exit, whether it returned, panicked or was killed (`kill
/// -9`, which no handler sees). In its own process group, so that a
/// Ctrl-C at the terminal does not end it first. (Elsewhere, none:
/// `--qemu` needs a Unix pseudo-terminal.)
fn watchdog(pid: u32) -> Result<Option<Child>> {
    if cfg!(not(unix)) {
        return Ok(None);
    }
    Command::new("sh")
        .arg("-c")
        .arg(format!("read -r _; kill {pid} 2>/dev/null"))
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .own_group()
        .spawn()
        .map(Some)
        .context("starting sh, QEMU's watchdog")
}

/// A child in a process group of its own (Unix).
trait OwnGroup {
    fn own_group(&mut self) -> &mut Self;
}

impl OwnGroup for Command {
    #[cfg(unix)]
    fn own_group(&mut self) -> &mut Self {
        std::os::unix::process::CommandExt::process_group(self, 0)
    }
    #[cfg(not(unix))]
    fn own_group(&mut self) -> &mut Self {
        self
    }
}

impl Drop for Qemu {
    fn drop(&mut self) {
        self.kill();
    }
}
