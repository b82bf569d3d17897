//! `servoease`: plan smooth servo motion and stream it to controllers.
//!
//! This file parses the arguments, hands each command to its function in
//! the library (`servoease_cli::cli::commands`) and turns what it returns
//! into the process's exit code, in one place.
use clap::{CommandFactory, Parser};
use servoease_cli::cli::args::{Cli, Command};
use servoease_cli::cli::commands;
use servoease_cli::cli::{Failure, say};
use std::io::Write as _;
use std::process::ExitCode;

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(code) => ExitCode::from(code),
        // `servoease … | head`: a closed pipe ends the output, quietly.
        Err(f) if f.is_broken_pipe() => ExitCode::SUCCESS,
        Err(f) => {
            say(format_args!("{f}"));
            ExitCode::from(f.code())
        }
    }
}

fn run(command: Command) -> Result<u8, Failure> {
    match command {
        Command::Plan(a) => commands::plan(a),
        Command::Stream(a) => commands::stream(a),
        Command::Follow(a) => commands::follow(a),
        Command::Ros(a) => commands::ros(a),
        Command::Sim(a) => commands::sim(a),
        Command::Jog(a) => commands::jog(a),
        Command::Scan(a) => servoease_cli::cli::bus::scan(a),
        Command::Setup(a) => servoease_cli::cli::bus::setup(a),
        Command::Info(a) => servoease_cli::cli::bus::info(a),
        Command::Ports => {
            servoease_cli::ports::list(&mut std::io::stdout().lock())?;
            Ok(0)
        }
        Command::Completions { shell } => {
            let mut buf = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "servoease", &mut buf);
            std::io::stdout().lock().write_all(&buf)?;
            Ok(0)
        }
        Command::Man { dir: Some(d) } if d.exists() && !d.is_dir() => Err(Failure::usage(
            format_args!("--dir {}: a file, not a folder", d.display()),
        )),
        Command::Man { dir: Some(d) } => {
            // A fresh home has no man1 folder yet: made, as `mkdir -p`.
            std::fs::create_dir_all(&d)
                .map_err(|e| anyhow::anyhow!("--dir {}: cannot create it: {e}", d.display()))?;
            clap_mangen::generate_to(Cli::command(), &d)?;
            Ok(0)
        }
        Command::Man { dir: None } => {
            let mut buf = Vec::new();
            clap_mangen::Man::new(Cli::command()).render(&mut buf)?;
            std::io::stdout().lock().write_all(&buf)?;
            Ok(0)
        }
    }
}
