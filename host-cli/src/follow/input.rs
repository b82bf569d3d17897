//! Targets as JSON lines, and where they come from: stdin, a file, or UDP
//! datagrams. A leaf: it knows axis names, not the tracker.

use serde_json::Value;
use std::io::BufRead;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::mpsc::Sender;
use std::time::Instant;

/// The largest line or datagram taken, in bytes; a longer one is counted
/// and skipped.
pub const MAX_LINE: usize = 8192;

/// One target line: `{"to": {"pan": 30.0}, "velocity": {"pan": 5.0},
/// "t": 1.25}`, axes by index into the file's axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Positions of the axes it names.
    pub to: Vec<(usize, f64)>,
    /// Velocities at them (axes left out: zero).
    pub velocity: Vec<(usize, f64)>,
    /// When it takes effect, in seconds from the start.
    pub t: Option<f64>,
}

/// Parses one line of input against the file's axis names.
///
/// # Errors
/// What is wrong, in words that name the key: not JSON, not an object, an
/// unknown key or axis, a value that is not a finite number, a negative
/// `t`, a velocity for an axis without a position.
pub fn parse_line(text: &str, axes: &[String]) -> Result<Line, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("is not JSON: {e}"))?;
    let Value::Object(map) = v else {
        return Err("is not a JSON object: write {\"to\": {\"AXIS\": NUMBER, ...}}".into());
    };
    let mut line = Line {
        to: Vec::new(),
        velocity: Vec::new(),
        t: None,
    };
    for (key, value) in &map {
        match key.as_str() {
            "to" => line.to = per_axis(value, "to", axes)?,
            "velocity" => line.velocity = per_axis(value, "velocity", axes)?,
            "t" => {
                let t = number(value, "t")?;
                if t < 0.0 {
                    return Err(format!(
                        "\"t\": {t} is before the start (seconds from it, 0 or more)"
                    ));
                }
                line.t = Some(t);
            }
            other => {
                return Err(format!(
                    "has an unknown key \"{other}\": a target has \"to\", and optionally \"velocity\" and \"t\""
                ));
            }
        }
    }
    if !map.contains_key("to") {
        return Err(
            "has no \"to\": give the target positions, {\"to\": {\"AXIS\": NUMBER}}".into(),
        );
    }
    if let Some((k, _)) = line
        .velocity
        .iter()
        .find(|(k, _)| !line.to.iter().any(|(j, _)| j == k))
    {
        let name = axes.get(*k).map_or("?", String::as_str);
        return Err(format!(
            "\"velocity\" names \"{name}\" but \"to\" does not: a velocity is the one to pass the target with"
        ));
    }
    Ok(line)
}

fn number(v: &Value, key: &str) -> Result<f64, String> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(format!("\"{key}\": {v} is not a finite number")),
    }
}

fn per_axis(v: &Value, key: &str, axes: &[String]) -> Result<Vec<(usize, f64)>, String> {
    let Value::Object(map) = v else {
        return Err(format!(
            "\"{key}\" is not an object of axis names and numbers"
        ));
    };
    let mut out = Vec::new();
    for (name, x) in map {
        let Some(k) = axes.iter().position(|a| a == name) else {
            return Err(format!(
                "\"{key}\" names an unknown axis \"{name}\" (the file's axes: {})",
                axes.join(", ")
            ));
        };
        out.push((k, number(x, &format!("{key}.{name}"))?));
    }
    Ok(out)
}

/// Where targets come from (`--input`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// Standard input, line by line, as it arrives.
    Stdin,
    /// A file, read whole and checked before anything moves.
    File(PathBuf),
    /// UDP datagrams on this address, one JSON object each.
    Udp(SocketAddr),
}

impl Source {
    /// `-`, `udp:HOST:PORT` or a path.
    ///
    /// # Errors
    /// An address after `udp:` that does not parse.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "-" {
            return Ok(Source::Stdin);
        }
        if let Some(addr) = s.strip_prefix("udp:") {
            return addr.parse().map(Source::Udp).map_err(|_| {
                format!(
                    "--input {s}: give udp:HOST:PORT with a numeric host, e.g. udp:127.0.0.1:9870"
                )
            });
        }
        Ok(Source::File(PathBuf::from(s)))
    }
}

/// What an input thread tells the tick loop.
#[derive(Debug)]
pub enum Event {
    /// Line `n` (1-based) arrived at `at`: parsed, or what is wrong.
    Line(u64, Instant, Result<Line, String>),
    /// The input ended (end of file; never for UDP).
    End,
    /// The input could not be read any more.
    Failed(String),
}

/// Reads stdin line by line into `tx` until it ends.
pub fn stdin(axes: Vec<String>, tx: Sender<Event>) {
    let stdin = std::io::stdin();
    let mut lock = stdin.lock();
    let mut n = 0;
    let mut buf = Vec::new();
    loop {
        match read_bounded(&mut lock, &mut buf) {
            Ok(0) => break,
            Ok(len) => {
                n += 1;
                let at = Instant::now();
                let parsed = if len > MAX_LINE {
                    Err(format!(
                        "is {len} bytes, more than the {MAX_LINE} a line may have"
                    ))
                } else {
                    match std::str::from_utf8(&buf) {
                        Ok(s) if s.trim().is_empty() => continue,
                        Ok(s) => parse_line(s.trim(), &axes),
                        Err(_) => Err("is not UTF-8 text".into()),
                    }
                };
                if tx.send(Event::Line(n, at, parsed)).is_err() {
                    return;
                }
            }
            Err(e) => {
                let _ = tx.send(Event::Failed(format!("reading stdin: {e}")));
                return;
            }
        }
    }
    let _ = tx.send(Event::End);
}

/// Reads one line (through its `\n`) into `buf`, keeping no more than
/// `MAX_LINE + 1` bytes of it, so that a line without an end cannot fill
/// the memory: returns the line's whole length (0 at the end of input).
fn read_bounded(r: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<usize> {
    buf.clear();
    let mut total = 0;
    loop {
        let chunk = r.fill_buf()?;
        if chunk.is_empty() {
            return Ok(total);
        }
        let end = chunk.iter().position(|&b| b == b'\n');
        let take = end.map_or(chunk.len(), |i| i + 1);
        let room = (MAX_LINE + 1).saturating_sub(buf.len());
        buf.extend_from_slice(chunk.get(..take.min(room)).unwrap_or(&[]));
        total += take;
        r.consume(take);
        if end.is_some() {
            return Ok(total);
        }
    }
}

/// Binds `addr` (before anything moves, so a taken port is an error).
///
/// # Errors
/// The bind's.
pub fn bind(addr: SocketAddr) -> std::io::Result<UdpSocket> {
    UdpSocket::bind(addr)
}

/// Receives datagrams into `tx` until the receiver goes away; each is one
/// line, numbered in order of arrival.
pub fn udp(sock: UdpSocket, axes: Vec<String>, tx: Sender<Event>) {
    let mut buf = vec![0u8; MAX_LINE + 1];
    let mut n = 0;
    let _ = sock.set_read_timeout(Some(std::time::Duration::from_millis(200)));
    loop {
        match sock.recv(&mut buf) {
            Ok(len) => {
                n += 1;
                let at = Instant::now();
                let parsed = if len > MAX_LINE {
                    Err(format!(
                        "datagram is more than the {MAX_LINE} bytes a target may have"
                    ))
                } else {
                    match std::str::from_utf8(buf.get(..len).unwrap_or(&[])) {
                        Ok(s) => parse_line(s.trim(), &axes),
                        Err(_) => Err("is not UTF-8 text".into()),
                    }
                };
                if tx.send(Event::Line(n, at, parsed)).is_err() {
                    return;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                // Still wanted? A send of nothing would not tell; the tick
                // loop drops the receiver when it ends, and the next
                // datagram's send fails. Keep waiting.
            }
            Err(e) => {
                let _ = tx.send(Event::Failed(format!("receiving UDP: {e}")));
                return;
            }
        }
    }
}

/// Reads and checks a whole file of targets: every line, or the first
/// error with its line number.
///
/// # Errors
/// `line N: what is wrong`, or the read's error.
pub fn file(path: &std::path::Path, axes: &[String]) -> Result<Vec<(u64, Line)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut out = Vec::new();
    let mut last_t = 0.0;
    for (i, raw) in text.lines().enumerate() {
        let n = i as u64 + 1;
        let s = raw.trim();
        if s.is_empty() {
            continue;
        }
        let at = |m: String| format!("{}:{n}: {m}", path.display());
        if s.len() > MAX_LINE {
            return Err(at(format!(
                "is {} bytes, more than the {MAX_LINE} a line may have",
                s.len()
            )));
        }
        let line = parse_line(s, axes).map_err(at)?;
        if let Some(t) = line.t {
            if t < last_t {
                return Err(at(format!(
                    "\"t\": {t} goes back in time (the line before says {last_t})"
                )));
            }
            last_t = t;
        }
        out.push((n, line));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes() -> Vec<String> {
        vec!["pan".into(), "tilt".into()]
    }

    #[test]
    fn a_full_line_parses_to_axis_indices() {
        let l = parse_line(
            r#"{"t": 1.25, "to": {"tilt": -10.5, "pan": 30}, "velocity": {"pan": 5}}"#,
            &axes(),
        )
        .unwrap();
        assert_eq!(l.t, Some(1.25));
        let mut to = l.to.clone();
        to.sort_by_key(|x| x.0);
        assert_eq!(to, vec![(0, 30.0), (1, -10.5)]);
        assert_eq!(l.velocity, vec![(0, 5.0)]);
    }

    #[test]
    fn each_fault_is_named() {
        let cases = [
            ("{\"to\": {\"pan\": 1}", "is not JSON"),
            ("[1, 2]", "is not a JSON object"),
            ("{\"t\": 1}", "has no \"to\""),
            (
                "{\"to\": {\"roll\": 1}}",
                "unknown axis \"roll\" (the file's axes: pan, tilt)",
            ),
            (
                "{\"to\": {\"pan\": \"x\"}}",
                "\"to.pan\": \"x\" is not a finite number",
            ),
            (
                "{\"to\": {\"pan\": null}}",
                "\"to.pan\": null is not a finite number",
            ),
            ("{\"to\": {\"pan\": 1e999}}", "is not JSON"),
            (
                "{\"to\": {\"pan\": 1}, \"t\": -1}",
                "\"t\": -1 is before the start",
            ),
            (
                "{\"to\": {\"pan\": 1}, \"speed\": 1}",
                "unknown key \"speed\"",
            ),
            ("{\"to\": 3}", "\"to\" is not an object"),
            (
                "{\"to\": {\"pan\": 1}, \"velocity\": {\"tilt\": 2}}",
                "\"velocity\" names \"tilt\" but \"to\" does not",
            ),
        ];
        for (text, want) in cases {
            let e = parse_line(text, &axes()).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn a_long_line_is_measured_not_kept() {
        let text = format!("{}\n{{\"to\": {{\"pan\": 1}}}}\n", "x".repeat(100_000));
        let mut r = std::io::BufReader::with_capacity(64, text.as_bytes());
        let mut buf = Vec::new();
        assert_eq!(read_bounded(&mut r, &mut buf).unwrap(), 100_001);
        assert_eq!(buf.len(), MAX_LINE + 1);
        assert_eq!(read_bounded(&mut r, &mut buf).unwrap(), 19);
        assert_eq!(buf, b"{\"to\": {\"pan\": 1}}\n");
        assert_eq!(read_bounded(&mut r, &mut buf).unwrap(), 0);
    }

    #[test]
    fn sources_parse_and_a_bad_address_is_refused() {
        assert_eq!(Source::parse("-"), Ok(Source::Stdin));
        assert_eq!(
            Source::parse("udp:127.0.0.1:9870"),
            Ok(Source::Udp("127.0.0.1:9870".parse().unwrap()))
        );
        assert_eq!(Source::parse("t.jsonl"), Ok(Source::File("t.jsonl".into())));
        assert!(
            Source::parse("udp:localhost")
                .unwrap_err()
                .contains("udp:HOST:PORT")
        );
    }

    #[test]
    fn a_file_is_checked_whole_with_line_numbers() {
        let dir = std::env::temp_dir().join(format!("servoease-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.jsonl");
        std::fs::write(
            &p,
            "{\"to\": {\"pan\": 1}}\n\n{\"to\": {\"pan\": 2}, \"t\": 0.5}\n",
        )
        .unwrap();
        let lines = file(&p, &axes()).unwrap();
        assert_eq!(lines.iter().map(|x| x.0).collect::<Vec<_>>(), [1, 3]);
        std::fs::write(
            &p,
            format!("{{\"to\": {{\"pan\": {}}}}}\n", "1".repeat(MAX_LINE)),
        )
        .unwrap();
        let e = file(&p, &axes()).unwrap_err();
        assert!(
            e.ends_with(&format!(
                "t.jsonl:1: is {} bytes, more than the 8192 a line may have",
                MAX_LINE + 17
            )),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
