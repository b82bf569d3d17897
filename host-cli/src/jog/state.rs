//! What `servoease jog` knows and what a key does to it, apart from any
//! terminal or port: the axes with the calibration being found, the one
//! selected, what is being typed.

use crate::axis::Axis;

/// A key, as the UI reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// Select the axis above.
    Up,
    /// Select the axis below.
    Down,
    /// Nudge down (fine), or with `coarse` ten times as far.
    Left {
        /// Ten times the step.
        coarse: bool,
    },
    /// Nudge up.
    Right {
        /// Ten times the step.
        coarse: bool,
    },
    /// A character key.
    Char(char),
    /// Enter.
    Enter,
    /// Backspace.
    Backspace,
    /// Escape.
    Esc,
}

/// What the loop around the state has to do after a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing beyond drawing the state again.
    None,
    /// Move axis `k` toward its new target (a smooth, limited move).
    Retarget(usize),
    /// Switch every output's torque on or off.
    Torque(bool),
    /// Write the calibration back into the motion file.
    Save,
    /// Leave, with the on-stop action.
    Quit,
}

/// One axis being calibrated. Controller values are in the motion file's
/// controller units (Maestro: µs).
#[derive(Debug, Clone, PartialEq)]
pub struct JogAxis {
    /// Its name.
    pub name: String,
    /// Its channel or ID.
    pub channel: u8,
    /// User-unit range, from the file (not changed here).
    pub min: f64,
    /// User-unit range.
    pub max: f64,
    /// Controller value at `min`: what `[` sets.
    pub out_min: i32,
    /// Controller value at `max`: what `]` sets.
    pub out_max: i32,
    /// Home, user units: what `h` sets.
    pub home: f64,
    /// The file's `offset`, added to every value sent (controller units).
    pub offset: i32,
    /// The controller's own range (the protocol's).
    pub limits: (i32, i32),
    /// Where it is being moved to.
    pub target: i32,
    /// The last value sent, if any.
    pub sent: Option<i32>,
    /// The last position read back, if the protocol reads back.
    pub read: Option<i32>,
}

impl JogAxis {
    /// The axis as the motion file sets it up, aimed at its home.
    pub fn new(a: &Axis, limits: (i32, i32)) -> Self {
        let mut j = JogAxis {
            name: a.name.clone(),
            channel: a.channel,
            min: a.min,
            max: a.max,
            out_min: a.out_min,
            out_max: a.out_max,
            home: a.home,
            offset: a.offset,
            limits,
            target: 0,
            sent: None,
            read: None,
        };
        j.target = j.controller(a.home);
        j
    }

    /// The controller value sent for user value `u` under the calibration
    /// (the offset included).
    pub fn controller(&self, u: f64) -> i32 {
        let f = (u - self.min) / (self.max - self.min);
        let c = f64::from(self.out_min) + f * f64::from(self.out_max - self.out_min);
        c.round() as i32 + self.offset
    }

    /// The user value of sent controller value `c` under the calibration.
    pub fn user(&self, c: i32) -> f64 {
        let f = f64::from(c - self.offset - self.out_min) / f64::from(self.out_max - self.out_min);
        self.min + f * (self.max - self.min)
    }

    /// One fine step: half a percent of the controller's range, at least
    /// one unit.
    pub fn step(&self) -> i32 {
        ((self.limits.1 - self.limits.0) / 200).max(1)
    }
}

/// Everything the UI shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Jog {
    /// The axes, in file order.
    pub axes: Vec<JogAxis>,
    /// The selected axis.
    pub selected: usize,
    /// A value being typed for the selected axis (after `=`).
    pub typing: Option<String>,
    /// Torque on (where the protocol can switch it).
    pub torque: bool,
    /// Whether the protocol can switch torque off.
    pub can_switch_torque: bool,
    /// The calibration differs from the file's.
    pub dirty: bool,
    /// The last thing said to the user.
    pub message: String,
    /// `q` was pressed with changes not saved: a second `q` quits.
    pub quit_asked: bool,
}

impl Jog {
    /// The axes, torque on, nothing changed yet.
    pub fn new(axes: Vec<JogAxis>, can_switch_torque: bool) -> Self {
        Jog {
            axes,
            selected: 0,
            typing: None,
            torque: true,
            can_switch_torque,
            dirty: false,
            quit_asked: false,
            message:
                "←/→ nudge (Shift: ×10), = type a target (controller units), [ ] h set min/max/home, s save, q quit"
                    .into(),
        }
    }

    fn axis(&mut self) -> Option<&mut JogAxis> {
        self.axes.get_mut(self.selected)
    }

    /// Aims the selected axis at `c`, if the controller takes it.
    fn aim(&mut self, c: i32) -> Action {
        let k = self.selected;
        let Some(a) = self.axis() else {
            return Action::None;
        };
        let (lo, hi) = a.limits;
        if !(lo..=hi).contains(&c) {
            self.message = format!("{c} is outside the controller's range {lo}..{hi}");
            return Action::None;
        }
        if a.target == c {
            return Action::None;
        }
        a.target = c;
        Action::Retarget(k)
    }

    /// What key `k` does.
    pub fn key(&mut self, k: Key) -> Action {
        if let Some(text) = self.typing.as_mut() {
            match k {
                Key::Char(c) if c.is_ascii_digit() || (c == '-' && text.is_empty()) => {
                    text.push(c);
                }
                Key::Backspace => {
                    text.pop();
                }
                Key::Esc => self.typing = None,
                Key::Enter => {
                    let text = self.typing.take().unwrap_or_default();
                    return match text.parse::<i32>() {
                        Ok(c) => self.aim(c),
                        Err(_) => {
                            self.message = format!("\"{text}\" is not a whole number");
                            Action::None
                        }
                    };
                }
                _ => {}
            }
            return Action::None;
        }
        let n = self.axes.len();
        // Unsaved changes: the first `q` asks, a second one quits.
        let quit = matches!(k, Key::Char('q') | Key::Esc);
        if quit && self.dirty && !self.quit_asked {
            self.quit_asked = true;
            self.message =
                "the calibration has changed and is not saved: s saves it, q again quits without saving".into();
            return Action::None;
        }
        if !quit {
            self.quit_asked = false;
        }
        match k {
            Key::Up => self.selected = (self.selected + n - 1) % n.max(1),
            Key::Down | Key::Char('\t') => self.selected = (self.selected + 1) % n.max(1),
            Key::Left { coarse } | Key::Right { coarse } => {
                let Some(a) = self.axes.get(self.selected) else {
                    return Action::None;
                };
                let step = a.step() * if coarse { 10 } else { 1 };
                let dir = if matches!(k, Key::Left { .. }) { -1 } else { 1 };
                let (lo, hi) = a.limits;
                let c = (a.target + dir * step).clamp(lo, hi);
                return self.aim(c);
            }
            Key::Char('=') => self.typing = Some(String::new()),
            Key::Char('[') | Key::Char(']') => return self.set_end(k == Key::Char('[')),
            Key::Char('h') => self.set_home(),
            Key::Char('r') => self.reverse(),
            Key::Char('t') if self.can_switch_torque => {
                self.torque = !self.torque;
                self.message = format!("torque {}", if self.torque { "on" } else { "off" });
                return Action::Torque(self.torque);
            }
            Key::Char('t') => self.message = "this controller cannot switch torque off".into(),
            Key::Char('s') => return Action::Save,
            Key::Char('q') | Key::Esc => return Action::Quit,
            _ => {}
        }
        Action::None
    }

    /// `[` or `]`: the target becomes the controller value at `min` (or
    /// `max`); home keeps its place on the servo.
    fn set_end(&mut self, low: bool) -> Action {
        let Some(a) = self.axis() else {
            return Action::None;
        };
        let c = a.target - a.offset;
        let other = if low { a.out_max } else { a.out_min };
        if c == other {
            self.message = format!(
                "{c} is already {}: min and max must differ",
                if low { "max" } else { "min" }
            );
            return Action::None;
        }
        let home_at = a.controller(a.home);
        if low {
            a.out_min = c;
        } else {
            a.out_max = c;
        }
        a.home = a.user(home_at).clamp(a.min, a.max);
        self.message = format!(
            "{}: {} = {c}",
            a.name,
            if low { "out_min" } else { "out_max" }
        );
        self.dirty = true;
        Action::None
    }

    /// `h`: home is where the axis is aimed.
    fn set_home(&mut self) {
        let Some(a) = self.axis() else {
            return;
        };
        let u = a.user(a.target);
        if !(a.min..=a.max).contains(&u) {
            self.message = format!(
                "{} is outside {}..{}: set min or max first",
                a.target, a.out_min, a.out_max
            );
            return;
        }
        a.home = u;
        self.message = format!("{}: home = {}", a.name, crate::error::plain_number(u));
        self.dirty = true;
    }

    /// `r`: positive the other way (out_min and out_max trade places);
    /// home keeps its place on the servo.
    fn reverse(&mut self) {
        let Some(a) = self.axis() else {
            return;
        };
        std::mem::swap(&mut a.out_min, &mut a.out_max);
        a.home = a.min + a.max - a.home;
        self.message = format!("{}: reversed", a.name);
        self.dirty = true;
    }

    /// Why the calibration cannot be saved, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        for a in &self.axes {
            let (lo, hi) = a.limits;
            for (what, v) in [("out_min", a.out_min), ("out_max", a.out_max)] {
                if !(lo..=hi).contains(&v) {
                    return Err(format!(
                        "{}: {what} = {v} is outside the controller's range {lo}..{hi}",
                        a.name
                    ));
                }
            }
            if a.out_min == a.out_max {
                return Err(format!(
                    "{}: out_min and out_max are both {}",
                    a.name, a.out_min
                ));
            }
        }
        Ok(())
    }
}

/// A Maestro-like axis for tests: -90..90° on 1000..2000 µs, home 0°,
/// aimed at 1500, the controller taking 500..2500 µs.
#[cfg(test)]
pub(crate) fn test_axis(name: &str) -> JogAxis {
    JogAxis {
        name: name.into(),
        channel: 0,
        min: -90.0,
        max: 90.0,
        out_min: 1000,
        out_max: 2000,
        home: 0.0,
        offset: 0,
        limits: (500, 2500),
        target: 1500,
        sent: None,
        read: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(name: &str) -> JogAxis {
        test_axis(name)
    }

    fn jog() -> Jog {
        Jog::new(vec![axis("pan"), axis("tilt")], true)
    }

    #[test]
    fn arrows_select_and_nudge_within_the_controllers_range() {
        let mut j = jog();
        assert_eq!(j.key(Key::Down), Action::None);
        assert_eq!(j.selected, 1);
        assert_eq!(j.key(Key::Down), Action::None);
        assert_eq!(j.selected, 0);
        assert_eq!(j.key(Key::Up), Action::None);
        assert_eq!(j.selected, 1);
        // A fine step is 0.5 % of 2000 µs: 10 µs; coarse, 100 µs.
        assert_eq!(j.key(Key::Right { coarse: false }), Action::Retarget(1));
        assert_eq!(j.axes[1].target, 1510);
        assert_eq!(j.key(Key::Left { coarse: true }), Action::Retarget(1));
        assert_eq!(j.axes[1].target, 1410);
        // Held down, it stops at the range's end: no move past it.
        for _ in 0..20 {
            j.key(Key::Right { coarse: true });
        }
        assert_eq!(j.axes[1].target, 2500);
        assert_eq!(j.key(Key::Right { coarse: true }), Action::None);
        assert_eq!(j.axes[0].target, 1500);
    }

    #[test]
    fn a_typed_value_is_aimed_at_or_refused() {
        let mut j = jog();
        for k in [
            Key::Char('='),
            Key::Char('1'),
            Key::Char('2'),
            Key::Char('3'),
        ] {
            assert_eq!(j.key(k), Action::None);
        }
        assert_eq!(j.typing.as_deref(), Some("123"));
        j.key(Key::Backspace);
        for k in [Key::Char('0'), Key::Char('0')] {
            j.key(k);
        }
        assert_eq!(j.key(Key::Enter), Action::Retarget(0));
        assert_eq!(j.axes[0].target, 1200);
        // Outside 500..2500: refused, said, target unchanged.
        for k in [
            Key::Char('='),
            Key::Char('9'),
            Key::Char('9'),
            Key::Char('9'),
            Key::Char('9'),
        ] {
            j.key(k);
        }
        assert_eq!(j.key(Key::Enter), Action::None);
        assert_eq!(j.axes[0].target, 1200);
        assert!(
            j.message
                .contains("outside the controller's range 500..2500")
        );
        // Typing takes the keys: `q` does not quit then; Esc cancels.
        j.key(Key::Char('='));
        assert_eq!(j.key(Key::Char('q')), Action::None);
        j.key(Key::Esc);
        assert_eq!(j.typing, None);
        assert_eq!(j.key(Key::Char('q')), Action::Quit);
    }

    #[test]
    fn q_with_unsaved_changes_asks_first_and_a_second_q_quits() {
        // Issue 30: `q` quit at once and warned after.
        let mut j = jog();
        j.key(Key::Char('h'));
        assert!(j.dirty);
        assert_eq!(j.key(Key::Char('q')), Action::None);
        assert!(
            j.message.contains("not saved: s saves it, q again quits"),
            "{}",
            j.message
        );
        // Another key in between: asked again.
        j.key(Key::Down);
        assert_eq!(j.key(Key::Char('q')), Action::None);
        assert_eq!(j.key(Key::Char('q')), Action::Quit);
        // Nothing changed: `q` quits at once.
        let mut j = jog();
        assert_eq!(j.key(Key::Char('q')), Action::Quit);
    }

    #[test]
    fn min_max_and_home_are_set_where_the_axis_is_and_home_stays_put() {
        let mut j = jog();
        // Home at 0° is 1500 µs. Aim at 1100 and call it min (-90°).
        j.axes[0].target = 1100;
        assert_eq!(j.key(Key::Char('[')), Action::None);
        assert_eq!(j.axes[0].out_min, 1100);
        // Home keeps its 1500 µs: now (1500-1100)/900 of the way, in user
        // units -90 + 180·4/9 = -10°.
        assert!((j.axes[0].home - (-10.0)).abs() < 1e-9);
        assert_eq!(j.axes[0].controller(j.axes[0].home), 1500);
        j.axes[0].target = 1900;
        j.key(Key::Char(']'));
        assert_eq!(j.axes[0].out_max, 1900);
        j.axes[0].target = 1600;
        j.key(Key::Char('h'));
        assert!((j.axes[0].user(1600) - j.axes[0].home).abs() < 1e-9);
        assert!(j.dirty);
        // min and max may not meet.
        j.axes[0].target = 1900;
        j.key(Key::Char('['));
        assert_eq!(j.axes[0].out_min, 1100);
        assert!(j.message.contains("min and max must differ"));
        // Home outside min..max is refused.
        j.axes[0].target = 2400;
        j.key(Key::Char('h'));
        assert!(j.message.contains("set min or max first"), "{}", j.message);
    }

    #[test]
    fn reverse_swaps_the_ends_and_keeps_home_on_the_servo() {
        let mut j = jog();
        j.axes[0].home = 45.0; // 1750 µs
        j.key(Key::Char('r'));
        assert_eq!((j.axes[0].out_min, j.axes[0].out_max), (2000, 1000));
        assert_eq!(j.axes[0].controller(j.axes[0].home), 1750);
        assert_eq!(j.axes[0].home, -45.0);
    }

    #[test]
    fn torque_save_and_the_check_before_saving() {
        let mut j = jog();
        assert_eq!(j.key(Key::Char('t')), Action::Torque(false));
        assert_eq!(j.key(Key::Char('t')), Action::Torque(true));
        let mut ssc = Jog::new(vec![axis("a")], false);
        assert_eq!(ssc.key(Key::Char('t')), Action::None);
        assert!(ssc.message.contains("cannot switch torque"));
        assert_eq!(j.key(Key::Char('s')), Action::Save);
        assert_eq!(j.check(), Ok(()));
        j.axes[1].out_max = 3000;
        assert_eq!(
            j.check(),
            Err("tilt: out_max = 3000 is outside the controller's range 500..2500".into())
        );
    }
}
