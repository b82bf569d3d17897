//! `servoease scan`, `setup` and `info`: the first hour with a bus of
//! servos.

use super::Failure;
use super::args::{Ids, InfoArgs, ScanArgs, SetupArgs};
use crate::bus::{self, BUSES, Client, Found, Port};
use crate::say;
use crate::signals::Stops;
use serde::Serialize;
use std::io::{IsTerminal as _, Write as _};
use std::time::Duration;

/// One servo found by a scan.
#[derive(Debug, Serialize)]
struct Row {
    port: String,
    protocol: &'static str,
    baud: u32,
    #[serde(flatten)]
    servo: Found,
}

/// Every ID a protocol addresses (its broadcast ID aside).
fn all_ids(protocol: &str) -> Vec<u8> {
    let top = if protocol == "dynamixel" { 252 } else { 253 };
    (0..=top).collect()
}

/// `path` at `baud`, a servo asked alone waited for `timeout` ms.
fn open(path: &str, baud: u32, timeout: u64) -> anyhow::Result<Port> {
    Ok(Port::open(path, baud)?.answer_within(Duration::from_millis(timeout)))
}

/// The ports a scan tries: `--port`, or every port listed.
fn ports(port: Option<&str>) -> Result<Vec<String>, Failure> {
    if let Some(p) = port {
        return Ok(vec![p.to_string()]);
    }
    let found = serialport::available_ports()
        .map_err(|e| Failure::from(anyhow::anyhow!("listing serial ports: {e}")))?;
    if found.is_empty() {
        return Err(Failure::from(anyhow::anyhow!(
            "no serial ports found (connect the bus's adapter, or give --port; \
             `servoease sim` makes a simulated one)"
        )));
    }
    Ok(found.into_iter().map(|p| p.port_name).collect())
}

/// The rates to try for `client`: `--baud` if it is one of them.
fn rates(client: &dyn Client, baud: Option<u32>) -> Result<Vec<u32>, Failure> {
    match baud {
        None => Ok(client.bauds().to_vec()),
        Some(b) if client.bauds().contains(&b) => Ok(vec![b]),
        Some(b) => Err(Failure::usage(format_args!(
            "--baud {b}: {} servos run at {}",
            client.protocol(),
            client
                .bauds()
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// A progress bar on a terminal, nothing elsewhere.
fn progress(len: u64) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}") {
        pb.set_style(style);
    }
    pb
}

/// `servoease scan`: exit 0 with servos found, 1 with none.
///
/// # Errors
/// Bad arguments (exit 2); no port to scan, or a failed port (1).
pub fn scan(a: ScanArgs) -> Result<u8, Failure> {
    if let Some(file) = a.file.as_deref() {
        return scan_file(file, a.port.as_deref(), a.json, a.answer.timeout);
    }
    let protocols: Vec<&str> = match a.protocol.as_deref() {
        Some(p) => vec![p],
        None => BUSES.to_vec(),
    };
    let mut plan = Vec::new();
    for &p in &protocols {
        let client = bus::client(p).map_err(Failure::Usage)?;
        let rates = match rates(client.as_ref(), a.baud) {
            Ok(r) => r,
            // Without --protocol, a rate one protocol lacks skips it.
            Err(_) if a.protocol.is_none() => continue,
            Err(e) => return Err(e),
        };
        plan.push((client, rates));
    }
    if plan.is_empty() {
        return Err(Failure::usage(format_args!(
            "--baud {}: no bus protocol runs at it",
            a.baud.unwrap_or(0)
        )));
    }
    let ports = ports(a.port.as_deref())?;
    let tries: usize = plan.iter().map(|(_, r)| r.len()).sum::<usize>() * ports.len();
    let pb = progress(tries as u64);
    let mut rows = Vec::new();
    let mut failed = Vec::new();
    for path in &ports {
        for (client, rates) in &mut plan {
            let ids = match &a.ids {
                Some(Ids(v)) => v.clone(),
                None => all_ids(client.protocol()),
            };
            for &baud in rates.iter() {
                pb.set_message(format!("{path} {} {baud}", client.protocol()));
                let found = open(path, baud, a.answer.timeout)
                    .and_then(|mut port| client.find(&mut port, &ids));
                pb.inc(1);
                match found {
                    Ok(v) => rows.extend(v.into_iter().map(|servo| Row {
                        port: path.clone(),
                        protocol: client.protocol(),
                        baud,
                        servo,
                    })),
                    Err(e) => {
                        failed.push(format!("{path}: {e:#}"));
                        break;
                    }
                }
            }
        }
    }
    pb.finish_and_clear();
    failed.dedup();
    for f in &failed {
        say!("servoease scan: {f}");
    }
    if failed.len() == ports.len() * plan.len() && rows.is_empty() {
        return Err(Failure::from(anyhow::anyhow!("no port could be scanned")));
    }
    let mut out = std::io::stdout().lock();
    if a.json {
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&rows).map_err(anyhow::Error::from)?
        )?;
    } else if !rows.is_empty() {
        writeln!(out, "PORT\tPROTOCOL\tBAUD\tID\tMODEL\tNUMBER\tFIRMWARE")?;
        for r in &rows {
            writeln!(
                out,
                "{}\t{}\t{}\t{}\t{}\t{}\t{}",
                r.port,
                r.protocol,
                r.baud,
                r.servo.id,
                r.servo.model,
                r.servo.model_number.map_or("-".into(), |n| n.to_string()),
                r.servo.firmware.as_deref().unwrap_or("-")
            )?;
        }
    }
    if rows.is_empty() {
        say!(
            "servoease scan: no servos answered on {} ({} at {} tried)",
            ports.join(", "),
            protocols.join(", "),
            if a.baud.is_some() {
                "that rate"
            } else {
                "each of its rates"
            }
        );
        return Ok(1);
    }
    say!(
        "servoease scan: {} servo{} found",
        rows.len(),
        if rows.len() == 1 { "" } else { "s" }
    );
    Ok(0)
}

/// One axis of a motion file, as the bus answered for it.
#[derive(Debug, Serialize)]
struct AxisCheck {
    axis: String,
    controller: String,
    protocol: &'static str,
    port: String,
    baud: u32,
    id: u8,
    answers: bool,
    model: Option<String>,
    expected_model: Option<String>,
    model_matches: bool,
}

/// `servoease scan FILE`: exit 0 when every axis's ID answers with the
/// model the file expects, 1 otherwise.
fn scan_file(
    file: &std::path::Path,
    port: Option<&str>,
    json: bool,
    timeout: u64,
) -> Result<u8, Failure> {
    let m = crate::motion::load_axes(file).map_err(|e| Failure::Usage(e.into()))?;
    let ports = ports(port)?;
    let mut checks = Vec::new();
    for (c, ctl) in m.controllers.iter().enumerate() {
        let name = ctl.info().name;
        let Ok(mut client) = bus::client(name) else {
            say!(
                "servoease scan: controller {} ({name}) is not a bus of servos; not checked",
                ctl.name
            );
            continue;
        };
        let expected = ctl.protocol.expects_model();
        // The first port where any of its IDs answers (or the only one).
        let mut best: Option<Vec<AxisCheck>> = None;
        for path in &ports {
            let mut port = open(path, ctl.baud, timeout)?;
            let mut v = Vec::new();
            for (_, axis) in m.axes_of(c) {
                let f = client.ping(&mut port, axis.channel)?;
                let model = f.as_ref().map(|f| f.model.clone());
                let matches = match (&model, &expected) {
                    (Some(got), Some(want)) => got.to_lowercase().starts_with(&want.to_lowercase()),
                    (Some(_), None) => true,
                    (None, _) => false,
                };
                v.push(AxisCheck {
                    axis: axis.name.clone(),
                    controller: ctl.name.clone(),
                    protocol: client.protocol(),
                    port: path.clone(),
                    baud: ctl.baud,
                    id: axis.channel,
                    answers: f.is_some(),
                    model,
                    expected_model: expected.clone(),
                    model_matches: matches,
                });
            }
            let any = v.iter().any(|a| a.answers);
            if best.is_none() || any {
                best = Some(v);
            }
            if any {
                break;
            }
        }
        checks.extend(best.unwrap_or_default());
    }
    let mut out = std::io::stdout().lock();
    if json {
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&checks).map_err(anyhow::Error::from)?
        )?;
    } else {
        for a in &checks {
            let what = match (&a.model, a.model_matches) {
                (Some(model), true) => format!("answers: {model}"),
                (Some(model), false) => format!(
                    "answers, but is a {model}, not the {} the file expects",
                    a.expected_model.as_deref().unwrap_or("model")
                ),
                (None, _) => format!("no answer at {} baud", a.baud),
            };
            writeln!(
                out,
                "{}\tID {}\t{} {}\t{what}",
                a.axis, a.id, a.protocol, a.port
            )?;
        }
    }
    let good = checks.iter().filter(|a| a.model_matches).count();
    say!(
        "servoease scan: {good} of {} axes answer as the file expects",
        checks.len()
    );
    Ok(if good == checks.len() { 0 } else { 1 })
}

/// Every servo on the bus at any of `client`'s rates: (rate, servo).
fn everyone(
    client: &mut dyn Client,
    path: &str,
    timeout: u64,
) -> Result<Vec<(u32, Found)>, Failure> {
    let ids = all_ids(client.protocol());
    let rates = client.bauds().to_vec();
    let pb = progress(rates.len() as u64);
    let mut all = Vec::new();
    for baud in rates {
        pb.set_message(format!("{} {baud}", client.protocol()));
        let mut port = open(path, baud, timeout)?;
        all.extend(client.find(&mut port, &ids)?.into_iter().map(|f| (baud, f)));
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(all)
}

/// `servoease setup`: exit 0 when the servo answers at its new ID and
/// rate.
///
/// # Errors
/// Bad arguments (2); none or several servos, or a servo that does not
/// take the change (1).
pub fn setup(a: SetupArgs) -> Result<u8, Failure> {
    let mut client = bus::client(&a.protocol).map_err(Failure::Usage)?;
    if let Some(b) = a.baud {
        rates(client.as_ref(), Some(b))?;
    }
    if !all_ids(client.protocol()).contains(&a.id) {
        return Err(Failure::usage(format_args!(
            "--id {}: {} IDs are 0 to {}",
            a.id,
            a.protocol,
            all_ids(client.protocol()).last().copied().unwrap_or(0)
        )));
    }
    let all = everyone(client.as_mut(), &a.port, a.answer.timeout)?;
    let (baud, servo) = match all.as_slice() {
        [] => {
            return Err(Failure::from(anyhow::anyhow!(
                "no {} servo answers on {} at any of its rates: is it powered and connected?",
                a.protocol,
                a.port
            )));
        }
        [one] => one.clone(),
        many => {
            let list: Vec<String> = many
                .iter()
                .map(|(b, f)| format!("ID {} at {b} baud", f.id))
                .collect();
            return Err(Failure::from(anyhow::anyhow!(
                "{} servos answer on {} ({}): connect only the one to set up; nothing was changed",
                many.len(),
                a.port,
                list.join(", ")
            )));
        }
    };
    let target = a.baud.unwrap_or(baud);
    let mut port = open(&a.port, baud, a.answer.timeout)?;
    if servo.id != a.id {
        client.set_id(&mut port, servo.id, a.id)?;
    }
    if target != baud {
        client.set_baud(&mut port, a.id, target)?;
    }
    port.set_baud(target)?;
    let Some(now) = client.ping(&mut port, a.id)? else {
        return Err(Failure::from(anyhow::anyhow!(
            "the servo does not answer at ID {} at {target} baud after the change",
            a.id
        )));
    };
    if servo.id != a.id && client.ping(&mut port, servo.id)?.is_some() {
        return Err(Failure::from(anyhow::anyhow!(
            "the servo still answers at its old ID {}",
            servo.id
        )));
    }
    say!(
        "servoease setup: {} on {}: ID {} at {baud} baud → ID {} at {target} baud; it answers there{}",
        now.model,
        a.port,
        servo.id,
        a.id,
        if (servo.id, baud) == (a.id, target) {
            " (it was already set)"
        } else {
            ""
        }
    );
    Ok(0)
}

/// `servoease info`: exit 0 with the reading(s), 1 without an answer.
///
/// # Errors
/// Bad arguments (2); no answer, or the port failing (1).
pub fn info(a: InfoArgs) -> Result<u8, Failure> {
    let mut client = bus::client(&a.protocol).map_err(Failure::Usage)?;
    let baud = match a.baud {
        Some(b) => {
            rates(client.as_ref(), Some(b))?;
            b
        }
        None => {
            let mut at = None;
            for &b in client.bauds() {
                let mut port = open(&a.port, b, a.answer.timeout)?;
                if client.ping(&mut port, a.id)?.is_some() {
                    at = Some(b);
                    break;
                }
            }
            at.ok_or_else(|| {
                Failure::from(anyhow::anyhow!(
                    "no {} servo at ID {} answers on {} at any of its rates",
                    a.protocol,
                    a.id,
                    a.port
                ))
            })?
        }
    };
    let mut port = open(&a.port, baud, a.answer.timeout)?;
    if a.reboot {
        client.reboot(&mut port, a.id)?;
        say!("servoease info: ID {} rebooted", a.id);
        // The e-Manual: it answers again after its boot.
        std::thread::sleep(Duration::from_millis(100));
    }
    if a.clear {
        client.clear(&mut port, a.id)?;
        say!("servoease info: ID {} cleared", a.id);
    }
    let stops = if a.watch {
        Some(Stops::install()?)
    } else {
        None
    };
    loop {
        let h = client.health(&mut port, a.id)?;
        let mut out = std::io::stdout().lock();
        if a.json {
            #[derive(Serialize)]
            struct Out<'a> {
                port: &'a str,
                protocol: &'a str,
                baud: u32,
                id: u8,
                #[serde(flatten)]
                health: &'a bus::Health,
            }
            let o = Out {
                port: &a.port,
                protocol: &a.protocol,
                baud,
                id: a.id,
                health: &h,
            };
            writeln!(
                out,
                "{}",
                serde_json::to_string(&o).map_err(anyhow::Error::from)?
            )?;
        } else {
            if a.watch && std::io::stdout().is_terminal() {
                // Home and clear: the reading in place.
                write!(out, "\x1b[H\x1b[2J")?;
            }
            writeln!(
                out,
                "ID {} on {} at {baud} baud ({})",
                a.id, a.port, a.protocol
            )?;
            let width = h.readings.iter().map(|r| r.0.len()).max().unwrap_or(0);
            for (name, value) in &h.readings {
                writeln!(out, "  {name:width$}  {value}")?;
            }
            let errors = if h.errors.is_empty() {
                "none".to_string()
            } else {
                h.errors.join(", ")
            };
            writeln!(out, "  {:width$}  {errors}", "Errors")?;
        }
        out.flush()?;
        drop(out);
        // Once without --watch; with it, until Ctrl-C, which may come
        // during the pause too (then no reading after it).
        let Some(s) = &stops else { break };
        if !s.asked() {
            std::thread::sleep(Duration::from_millis(200));
        }
        if s.asked() {
            break;
        }
    }
    Ok(0)
}
