//! The host's own run of the MCU's executor, ticked to each status the
//! MCU sends: what every tick's duties must be, and the shortest change
//! of pace that keeps the MCU's motion within the limits.

use crate::motion::Motion;
use servoease::PwmServo;
use servoease::onboard::{Engine, Executor};
use servoease::proto::link::{Message, Numeric, Pace, Status};
use std::collections::VecDeque;

/// The host's run of the MCU's executor, ticked to each status.
pub(super) struct Mirror<E: Engine> {
    pub(super) ex: Box<Executor<E, 64, 6>>,
    pub(super) servos: [PwmServo<servoease::onboard::RecordingPwm>; 6],
    pub(super) trace: Option<Trace>,
    pub(super) peaks: Option<Peaks>,
}

/// The peak |velocity|, |acceleration| and |jerk| of each axis over the
/// ticks of the motion, from its positions: velocity over one tick,
/// acceleration and jerk over steps of 10 ms (at one tick an `f32`
/// position's rounding, a few millionths of a degree, would read as
/// 10 °/s² and 10⁴ °/s³): what `follow` reports of the MCU's tracker.
pub(super) struct Peaks {
    channels: Vec<u8>,
    numeric: Numeric,
    hz: f64,
    /// Ticks a step, and each axis's last `3·step + 1` positions.
    step: usize,
    last: Vec<VecDeque<f64>>,
    pub(super) peak: Vec<[f64; 3]>,
}

impl Peaks {
    pub(super) fn new(channels: &[u8], numeric: Numeric, hz: f64) -> Self {
        Peaks {
            channels: channels.to_vec(),
            numeric,
            hz,
            step: ((hz / 100.0).round() as usize).max(1),
            last: vec![VecDeque::new(); channels.len()],
            peak: vec![[0.0; 3]; channels.len()],
        }
    }

    fn add<E: Engine>(&mut self, ex: &Executor<E, 64, 6>) {
        let (hz, h) = (self.hz, self.step);
        let dt = h as f64 / hz;
        for ((&ch, last), peak) in self.channels.iter().zip(&mut self.last).zip(&mut self.peak) {
            let Some(x) = ex.position(usize::from(ch)).map(|w| self.numeric.value(w)) else {
                continue;
            };
            last.push_back(x);
            if last.len() > 3 * h + 1 {
                last.pop_front();
            }
            let at = |k: usize| last.get(last.len().wrapping_sub(1 + k * h)).copied();
            if let (Some(a), Some(b)) = (last.back(), last.get(last.len().wrapping_sub(2))) {
                peak[0] = peak[0].max((a - b).abs() * hz);
            }
            if let (Some(a), Some(b), Some(c)) = (at(0), at(1), at(2)) {
                peak[1] = peak[1].max((a - 2.0 * b + c).abs() / (dt * dt));
                if let Some(d) = at(3) {
                    peak[2] = peak[2].max((a - 3.0 * b + 3.0 * c - d).abs() / (dt * dt * dt));
                }
            }
        }
    }
}

/// `--trace`: a row for every tick of the motion the mirror runs
/// (`tick,t_s,AXIS,...`, positions in the axes' units), the tick counted
/// as the MCU counts `executed`.
pub(super) struct Trace {
    pub(super) w: csv::Writer<std::fs::File>,
    pub(super) channels: Vec<u8>,
    pub(super) numeric: Numeric,
    pub(super) hz: f64,
    /// Rows written.
    pub(super) rows: u32,
    /// The first write that failed.
    pub(super) failed: Option<csv::Error>,
}

impl Trace {
    fn row<E: Engine>(&mut self, ex: &Executor<E, 64, 6>) {
        if self.failed.is_some() {
            return;
        }
        let mut rec = vec![
            self.rows.to_string(),
            format!("{:.6}", f64::from(self.rows) / self.hz),
        ];
        for &ch in &self.channels {
            rec.push(
                ex.position(usize::from(ch))
                    .map_or(String::new(), |w| self.numeric.value(w).to_string()),
            );
        }
        if let Err(e) = self.w.write_record(&rec) {
            self.failed = Some(e);
        }
        self.rows += 1;
    }
}

impl<E: Engine + Clone> Mirror<E> {
    /// The shortest change of pace to `to` from wall tick `at` (to 2 %)
    /// whose ticks keep every axis of `motion` within its limits, by the
    /// differences of the plan's positions at the motion clock the MCU will
    /// show (the mirror's clone, ticked): velocity, acceleration and jerk.
    /// `base` is the motion tick of the plan's start; `in_flight` what was
    /// sent that the MCU is not known to have taken yet (taken as on
    /// time). `None` if none of up to 16 s fits.
    pub(super) fn pace_ramp<'a>(
        &self,
        motion: &Motion,
        base: u32,
        (at, to): (u32, u32),
        in_flight: impl Iterator<Item = &'a Message> + Clone,
    ) -> Option<u16> {
        let hz = f64::from(self.ex.identity().tick_hz);
        let limits = crate::stream::hold::limits_of(&motion.axes);
        let fits = |ticks: u16| -> bool {
            let mut ex = self.ex.clone();
            let mut servos = self.servos.clone();
            let mut frames: Vec<Vec<f64>> = Vec::new();
            let mut ignore = |_m: Message| {};
            for m in in_flight.clone() {
                ex.handle(m, &mut ignore);
            }
            let stop = at.saturating_add(u32::from(ticks)).saturating_add(4);
            let mut guard = 0u32;
            while ex.wall() < stop && guard < 1_000_000 {
                guard += 1;
                if ex.wall() == at {
                    ex.handle(&Message::Pace(Pace { at, ticks, to }), &mut ignore);
                }
                if ex.wall() + 3 >= at {
                    let (n, frac) = ex.motion();
                    let t = (f64::from(n.saturating_sub(base)) + f64::from(frac) / 65536.0) / hz;
                    frames.push(motion.plan.at(t));
                }
                let _ = ex.tick(&mut servos);
            }
            crate::stream::hold::within_limits(&limits, 1.0 / hz, &frames)
        };
        let mut lo = (0.05 * hz).ceil().clamp(2.0, 65535.0) as u16;
        if fits(lo) {
            return Some(lo);
        }
        let mut hi = lo.saturating_mul(2);
        while !fits(hi) {
            if f64::from(hi) > 16.0 * hz || hi == u16::MAX {
                return None;
            }
            lo = hi;
            hi = hi.saturating_mul(2);
        }
        while f64::from(hi - lo) > 0.02 * f64::from(hi) && hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// Takes `m` as the MCU took it: at once (it came in time, and when
    /// exactly makes no difference), or, where the MCU reported it late,
    /// at the wall tick the report names. The mirror is not past that
    /// tick: everything the MCU sent after it took `m` is still to be
    /// checked. Returns how late it came, in ticks (of the wall clock for
    /// a change of pace, of the motion clock for a segment).
    pub(super) fn take(&mut self, m: &Message, late_at: Option<u32>) -> u32 {
        let mut late = 0;
        if let Some(wall) = late_at {
            let mut guard = 0u32;
            while self.ex.wall() < wall && guard < 10_000_000 {
                self.step();
                guard += 1;
            }
            late = match m {
                Message::Pace(p) => wall.saturating_sub(p.at),
                Message::Segment(g) => self.ex.now().saturating_sub(g.start),
                Message::Track(t) => wall.saturating_sub(t.at),
                _ => 0,
            };
        }
        self.ex.handle(m, &mut |_m: Message| {});
        late
    }

    /// One tick, traced if it is one of the motion's.
    fn step(&mut self) {
        let _ = self.ex.tick(&mut self.servos);
        let executed = self.ex.status().executed;
        if let Some(t) = &mut self.trace
            && executed > t.rows
        {
            t.row(&self.ex);
        }
        if let Some(p) = &mut self.peaks
            && executed > 0
        {
            p.add(&self.ex);
        }
    }

    /// Ticks to `status.ticks`; whether the MCU's count and fold are its.
    pub(super) fn check(&mut self, status: &Status) -> bool {
        let mut guard = 0u32;
        // The motion clock stands still while held or at rest: once the
        // motion has begun, the count of ticks executed says how far the
        // MCU got (a mirror that left the MCU's clock must not chase it).
        let behind = |ex: &Executor<E, 64, 6>| {
            let executed = ex.status().executed;
            executed < status.executed || (status.executed == 0 && ex.now() < status.ticks)
        };
        while behind(&self.ex) && guard < 10_000_000 {
            self.step();
            guard += 1;
        }
        let mine = self.ex.status();
        mine.executed == status.executed && mine.fold == status.fold
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::link::outputs;
    use crate::stream::onboard::segments::{MAX_PIECE_S, segments};
    use servoease::onboard::F32Engine;
    use servoease::proto::link::Word;
    use servoease::proto::link::{Numeric, OutputConfig};
    use std::path::Path;

    /// A two-axis link motion: both axes at their limits on straight
    /// lines (trapezoids: one closed-form segment each move; S-curves
    /// would go as 50 ms linear pieces, whose corners no pace smooths).
    fn motion() -> Motion {
        let axis = |name: &str, ch: u8, v: f64, a: f64, extra: &str| {
            format!(
                "[[axis]]\nname = \"{name}\"\nchannel = {ch}\nmin = -90.0\nmax = 90.0\nout_min = 1000\nout_max = 2000\nhome = 0.0\nmax_velocity = {v}\nmax_acceleration = {a}\n{extra}"
            )
        };
        let text = format!(
            "rate_hz = 100\n[controller]\nprotocol = \"link\"\n{}{}[[move]]\nto = {{ a = 80.0, b = 60.0 }}\nsync = \"phase\"\n[[move]]\nto = {{ a = -80.0, b = -70.0 }}\nsync = \"phase\"\n",
            axis("a", 0, 180.0, 720.0, ""),
            axis("b", 1, 90.0, 360.0, ""),
        );
        crate::motion::parse(Path::new("t.toml"), &text).unwrap()
    }

    #[test]
    fn a_pace_ramp_keeps_the_mcu_s_own_positions_within_the_limits() {
        let m = motion();
        let hz = 1000.0;
        let base = 100;
        let pieces = m.plan.link_pieces(MAX_PIECE_S, hz);
        let segs = segments(&pieces, &[0, 1], base, hz, Numeric::F32).unwrap();
        let mut mirror = Mirror::<F32Engine> {
            ex: Box::new(Executor::new(1000)),
            servos: outputs(),
            trace: None,
            peaks: None,
        };
        let mut ignore = |_m: Message| {};
        for ch in 0..2u8 {
            let c = Message::Configure(OutputConfig {
                output: ch,
                user_min: Word::of_f32(-90.0),
                user_max: Word::of_f32(90.0),
                out_min: 1000,
                out_max: 2000,
                offset: 0,
                home: Word::ZERO,
                max_velocity: Word::ZERO,
                max_acceleration: Word::ZERO,
                max_jerk: Word::ZERO,
            });
            mirror.ex.handle(&c, &mut ignore);
        }
        for g in segs {
            mirror.ex.handle(&Message::Segment(g), &mut ignore);
        }
        let lim = [(180.0, 720.0), (90.0, 360.0)];
        // Holds asked for at moments along the motion: speeding up, at
        // speed, slowing down, in the second move.
        for asked in [300u32, 500, 700, 1100, 1500, 1900] {
            let mut ex = mirror.ex.clone();
            let mut servos = mirror.servos.clone();
            // As the stream does: where no ramp fits (an axis braking at
            // its limit), 50 ms later.
            let mut at = asked;
            let ticks = loop {
                while ex.wall() < at - 50 {
                    let _ = ex.tick(&mut servos);
                }
                let probe = Mirror::<F32Engine> {
                    ex: ex.clone(),
                    servos: servos.clone(),
                    trace: None,
                    peaks: None,
                };
                if let Some(t) = probe.pace_ramp(&m, base, (at, 0), [].iter()) {
                    break t;
                }
                at += 50;
                assert!(at < asked + 1000, "no ramp within a second of {asked}");
            };
            ex.handle(&Message::Pace(Pace { at, ticks, to: 0 }), &mut ignore);
            let mut pos: Vec<[f64; 2]> = Vec::new();
            while ex.wall() < at + u32::from(ticks) + 200 {
                let _ = ex.tick(&mut servos);
                let p = |o: usize| f64::from(ex.position(o).unwrap_or(Word::ZERO).to_f32());
                pos.push([p(0), p(1)]);
            }
            // At rest at the end, and on the way there within the limits
            // by the MCU's own f32 positions (a little slack for f32).
            let last = pos[pos.len() - 1];
            assert!(
                pos[pos.len() - 100..].iter().all(|p| *p == last),
                "hold at {at}"
            );
            let dt = 1.0 / hz;
            for (i, (v, a)) in lim.iter().enumerate() {
                for w in pos.windows(3) {
                    let vel = (w[2][i] - w[1][i]) / dt;
                    let acc = (w[2][i] - 2.0 * w[1][i] + w[0][i]) / (dt * dt);
                    assert!(
                        vel.abs() <= v * 1.001 + 0.05,
                        "hold at {at}, axis {i}: {vel}/s"
                    );
                    assert!(
                        acc.abs() <= a * 1.01 + 30.0,
                        "hold at {at}, axis {i}: {acc}/s²"
                    );
                }
            }
        }
    }
}
