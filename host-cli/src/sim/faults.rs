//! What a simulator does wrong on purpose, for tests of the failure
//! paths: replies dropped, corrupted or late, a servo gone silent, and a
//! servo's own fault (overload, voltage, overheat) as its product reports
//! it. Each from a time on the simulator's clock (seconds since it
//! started; its manual clock where it has one), changeable while it runs.

use crate::device::Fault;
use std::collections::BTreeMap;
use std::time::Duration;

/// A share of the replies, from a time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Chance {
    /// Probability, 0 to 1.
    pub p: f64,
    /// From this time, s.
    pub from: f64,
}

/// The faults a simulator injects.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Each reply is dropped with this probability.
    pub drop_replies: Chance,
    /// Each reply gets one bit flipped with this probability.
    pub corrupt_replies: Chance,
    /// A servo's replies come this much later, from a time.
    pub reply_delay: BTreeMap<u8, (Duration, f64)>,
    /// A servo answers nothing from a time (it still hears and moves).
    pub silent: BTreeMap<u8, f64>,
    /// Faults to set on servos at a time (each once).
    pub servo: Vec<(u8, Fault, f64)>,
}

/// `VALUE[@T]`: the value and the time (0 without one).
fn at(v: &str) -> Result<(&str, f64), String> {
    match v.split_once('@') {
        Some((x, t)) => {
            let t: f64 = t
                .trim()
                .parse()
                .map_err(|_| format!("\"{t}\" is not a time in seconds"))?;
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!("{t} is not a time from the start (≥ 0 s)"));
            }
            Ok((x.trim(), t))
        }
        None => Ok((v.trim(), 0.0)),
    }
}

fn id(v: &str) -> Result<u8, String> {
    v.trim()
        .parse()
        .map_err(|_| format!("\"{}\" is not an ID (0 to 253)", v.trim()))
}

fn chance(v: &str) -> Result<Chance, String> {
    let (p, from) = at(v)?;
    let p: f64 = p
        .parse()
        .map_err(|_| format!("\"{p}\" is not a probability (0 to 1)"))?;
    if !(0.0..=1.0).contains(&p) {
        return Err(format!("{p} is not a probability (0 to 1)"));
    }
    Ok(Chance { p, from })
}

/// The options' names, as `servoease sim` and its standard input take
/// them.
pub const OPTIONS: [&str; 5] = [
    "drop-replies P[@T]",
    "corrupt-replies P[@T]",
    "reply-delay ID=MS[@T]",
    "silent ID[@T]",
    "fault ID=overload|voltage|overheat[@T]",
];

impl Faults {
    /// Takes one option as `servoease sim` gives it (`name` with or
    /// without its dashes): `drop-replies 0.1`, `corrupt-replies 1@5`,
    /// `reply-delay 3=20`, `silent 2@4.5`, `fault 3=overload@2`; `clear`
    /// ends every fault of the line (drop, corrupt, delay, silent).
    ///
    /// # Errors
    /// An unknown option or a value it cannot take, saying which.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let name = name.trim().trim_start_matches("--");
        match name {
            "drop-replies" => self.drop_replies = chance(value)?,
            "corrupt-replies" => self.corrupt_replies = chance(value)?,
            "reply-delay" => {
                let (v, from) = at(value)?;
                let (i, ms) = v
                    .split_once('=')
                    .ok_or_else(|| format!("\"{v}\" is not ID=MS"))?;
                let ms: f64 = ms
                    .trim()
                    .parse()
                    .ok()
                    .filter(|m: &f64| m.is_finite() && *m >= 0.0)
                    .ok_or_else(|| format!("\"{ms}\" is not a delay in ms"))?;
                let d = Duration::from_secs_f64(ms / 1000.0);
                self.reply_delay.insert(id(i)?, (d, from));
            }
            "silent" => {
                let (v, from) = at(value)?;
                self.silent.insert(id(v)?, from);
            }
            "fault" => {
                let (v, from) = at(value)?;
                let (i, kind) = v
                    .split_once('=')
                    .ok_or_else(|| format!("\"{v}\" is not ID=FAULT"))?;
                self.servo.push((id(i)?, kind.trim().parse()?, from));
            }
            "clear" => {
                let servo = std::mem::take(&mut self.servo);
                *self = Faults {
                    servo,
                    ..Faults::default()
                };
            }
            other => {
                return Err(format!(
                    "\"{other}\" is not a fault option ({}, clear)",
                    OPTIONS.join(", ")
                ));
            }
        }
        Ok(())
    }

    /// Takes a line of a simulator's standard input: `NAME VALUE`.
    ///
    /// # Errors
    /// As [`Faults::set`].
    pub fn line(&mut self, line: &str) -> Result<(), String> {
        let line = line.trim();
        let (name, value) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
        self.set(name, value)
    }
}

/// What the line does with one reply from servo `id` at `t`.
#[derive(Debug, Clone, PartialEq)]
pub enum Fate {
    /// Sent, this much later than it would be.
    Sent(Duration),
    /// Sent with byte `at` changed (one bit flipped).
    Corrupted(usize),
    /// Not sent: dropped, or the servo silent.
    Dropped(&'static str),
}

/// A small, seeded generator (SplitMix64): a run's faults repeat.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// Seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// The next number in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.bits() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The next 64 bits.
    pub fn bits(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

impl Faults {
    /// The fate of a reply of `len` bytes from servo `id` at `t`.
    pub fn fate(&self, t: f64, id: Option<u8>, len: usize, rng: &mut Rng) -> Fate {
        if id
            .and_then(|i| self.silent.get(&i))
            .is_some_and(|&from| t >= from)
        {
            return Fate::Dropped("silent");
        }
        let drop = self.drop_replies;
        if drop.p > 0.0 && t >= drop.from && rng.unit() < drop.p {
            return Fate::Dropped("dropped");
        }
        let c = self.corrupt_replies;
        if c.p > 0.0 && t >= c.from && len > 0 && rng.unit() < c.p {
            return Fate::Corrupted((rng.bits() % len as u64) as usize);
        }
        let late = id
            .and_then(|i| self.reply_delay.get(&i))
            .filter(|(_, from)| t >= *from)
            .map_or(Duration::ZERO, |(d, _)| *d);
        Fate::Sent(late)
    }

    /// Takes the servo faults due by `t`.
    /// Called for every byte on the line: nothing is allocated unless a
    /// fault is due.
    pub fn due(&mut self, t: f64) -> Vec<(u8, Fault)> {
        if self.servo.iter().all(|f| f.2 > t) {
            return Vec::new();
        }
        let (due, later): (Vec<_>, Vec<_>) = self.servo.drain(..).partition(|f| f.2 <= t);
        self.servo = later;
        due.into_iter().map(|(id, f, _)| (id, f)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_read_as_the_cli_gives_them_and_bad_ones_say_why() {
        let mut f = Faults::default();
        f.set("--drop-replies", "0.25@3").unwrap();
        assert_eq!(f.drop_replies, Chance { p: 0.25, from: 3.0 });
        f.line("reply-delay 3=20").unwrap();
        assert_eq!(f.reply_delay[&3], (Duration::from_millis(20), 0.0));
        f.line("fault 2=overload@1.5").unwrap();
        assert_eq!(f.servo, [(2, Fault::Overload, 1.5)]);
        f.line("silent 4@2").unwrap();
        assert!(
            f.set("drop-replies", "1.5")
                .unwrap_err()
                .contains("probability")
        );
        assert!(
            f.line("fault 2=fire")
                .unwrap_err()
                .contains("overload, voltage, overheat")
        );
        assert!(f.line("melt 1").unwrap_err().contains("not a fault option"));
        f.line("clear").unwrap();
        assert_eq!(f.drop_replies, Chance::default());
        assert!(f.silent.is_empty());
        assert_eq!(f.servo.len(), 1, "servo faults stay set");
    }

    #[test]
    fn fates_follow_their_times_and_shares() {
        let mut f = Faults::default();
        f.line("silent 4@2").unwrap();
        f.line("drop-replies 0.5").unwrap();
        let mut rng = Rng::new(7);
        assert_eq!(f.fate(2.5, Some(4), 10, &mut rng), Fate::Dropped("silent"));
        let n = 20_000;
        let dropped = (0..n)
            .filter(|_| f.fate(1.0, Some(1), 10, &mut rng) == Fate::Dropped("dropped"))
            .count();
        // Binomial(20 000, 0.5): sd 71; 5 sd either side.
        assert!((dropped as f64 - 10_000.0).abs() < 355.0, "{dropped}");
        f.line("fault 1=voltage@3").unwrap();
        assert!(f.due(2.9).is_empty());
        assert_eq!(f.due(3.0), [(1, Fault::Voltage)]);
        assert!(f.due(9.0).is_empty(), "each once");
    }
}
