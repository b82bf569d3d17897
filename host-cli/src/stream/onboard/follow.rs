//! `servoease follow` on the link: live targets go up as
//! [`Message::Track`], each a moment ahead of the MCU's clock, and the
//! MCU's own tracker moves the outputs at its tick rate (no host clock in
//! the loop). The host's run of the same executor takes each target at
//! the tick the MCU did and checks every tick's duties, as for segments.

use super::mirror::{Mirror, Peaks};
use super::segments::word;
use super::session::{Session, WINDOW};
use super::watch::{Takes, prepare, start_clock, tend};
use crate::follow::Report;
use crate::follow::input::{Event, Line};
use crate::motion::Motion;
use crate::stream::options::Options;
use crate::stream::summary::Summary;
use anyhow::{Result, anyhow};
use servoease::onboard::Engine;
use servoease::proto::link::{self, FaultCode, Identity, Message, Status, Track, TrackTarget};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// How far ahead of the MCU's clock a target is set: the line's round
/// trip and a block sent again fit in it, so that the MCU takes each at
/// its tick (later, at once, and says when).
pub(super) const TRACK_LEAD_S: f64 = 0.05;
/// Targets sent whose tick the MCU may not have reached, at most: fewer
/// than the eight it keeps waiting.
const WAITING: usize = 6;

/// The live targets for the MCU's tracker, and what became of them.
pub struct Targets<'a> {
    /// The input's lines.
    pub rx: Receiver<Event>,
    /// A bad line ends the run.
    pub strict: bool,
    /// Stops asked for (Ctrl-C, a fatal line).
    pub interrupts: &'a AtomicU32,
    /// What the targets did.
    pub report: Report,
    /// Why the run ended early, if it did.
    pub fatal: Option<String>,
}

impl Targets<'_> {
    /// A bad line: reported and skipped (with `--strict`, the end).
    fn bad(&mut self, n: u64, what: &str) {
        crate::follow::bad_line(n, what, self.strict, &mut self.report, &mut self.fatal);
        if self.fatal.is_some() {
            self.interrupts.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The id after `id` among targets' (never 0, never [`Status::IDLE`]).
fn next_id(id: u16) -> u16 {
    match id.wrapping_add(1) {
        0 | Status::IDLE => 1,
        n => n,
    }
}

/// Tracks `input`'s targets on the MCU until the input ends and every
/// axis is at rest at its last target (`Ok(false)`), or a stop
/// (`Ok(true)`): the axes brought to rest first, then the on-stop action.
#[allow(clippy::too_many_arguments)]
pub(super) fn follow<E: Engine + Clone>(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    s: &mut Session,
    channels: &[u8],
    id: &Identity,
    summary: &mut Summary,
    input: &mut Targets<'_>,
) -> Result<bool> {
    if id.capabilities & Identity::CAN_TRACK == 0 {
        return Err(anyhow!(
            "the MCU ({}) has no tracker: follow needs one that tracks targets (link capability CAN_TRACK)",
            s.report.mcu
        ));
    }
    let hz = f64::from(id.tick_hz);
    let (mut mirror, safe) = prepare::<E>(motion, opts, s, channels, id)?;
    mirror.peaks = Some(Peaks::new(channels, id.numeric, hz));
    let lost = s.on_lost.clone().unwrap_or_default();
    let mut clock = start_clock(s, hz)?;
    // Timed lines (`t`) take effect at their time from here.
    let base = clock.at(s.t0.elapsed().as_secs_f64()) + TRACK_LEAD_S * hz;
    let mut state = Follow {
        outbox: VecDeque::new(),
        sent_at: VecDeque::new(),
        takes: Takes::default(),
        id: 0,
        sent: 0,
        held: false,
        halting: false,
        wanted: Vec::new(),
    };
    let (mut last_sync, mut last_report) = (Instant::now(), Instant::now());
    let mut last_status: Option<Status> = None;
    let (mut ended, mut good, mut feed_seen) = (false, true, 0u32);
    loop {
        let now_ticks = clock.at(s.t0.elapsed().as_secs_f64());
        let lead = (now_ticks + TRACK_LEAD_S * hz).round() as u32;
        // A stop: every axis brought to rest where it can, then the
        // on-stop action; a second stop at once.
        let stops = interrupts.load(Ordering::Relaxed);
        if stops > 0 && !state.halting {
            state.halting = true;
            state.outbox.clear();
            state.send(s, lead, Vec::new())?;
        }
        let at_rest = state.at_rest(last_status.as_ref());
        if stops > 1 || (state.halting && at_rest && s.pending.is_empty()) {
            s.send(&[Message::Stop(safe)])?;
            let until = Instant::now() + Duration::from_secs(2);
            while !s.pending.is_empty() && Instant::now() < until {
                s.poll(Duration::from_millis(10))?;
            }
            finish(s, &mut mirror, opts, input)?;
            return Ok(true);
        }
        // Feed hold: to rest, and on resume the input's target again.
        let req = opts.feed_hold.load(Ordering::Relaxed);
        while feed_seen != req && !state.halting {
            feed_seen = feed_seen.wrapping_add(1);
            state.held = !state.held;
            if state.held {
                input.report.holds += 1;
                state.outbox.clear();
                state.send(s, lead, Vec::new())?;
            } else if !state.wanted.is_empty() {
                let all = state.wanted.clone();
                state.queue(lead, all);
            }
        }
        // The input's lines.
        while !ended && !state.halting && s.pending.len() < WINDOW {
            match input.rx.try_recv() {
                Ok(Event::Line(n, arrived, Ok(line))) => {
                    let at = match line.t {
                        Some(t) => (base + t * hz).round() as u32,
                        None => lead,
                    };
                    match targets(motion, channels, id, &line) {
                        Ok((targets, clamped)) => {
                            input.report.received += 1;
                            input.report.clamped += clamped;
                            state.want(&targets);
                            if line.t.is_none() {
                                // From its arrival to the tick it takes
                                // effect at.
                                let came = arrived.saturating_duration_since(s.t0).as_secs_f64();
                                let ticks = f64::from(at) - clock.at(came);
                                input.report.latency.add((ticks / hz).max(0.0));
                            }
                            if !state.held {
                                state.queue(at, targets);
                            }
                        }
                        Err(e) => input.bad(n, &e),
                    }
                }
                Ok(Event::Line(n, _, Err(e))) => input.bad(n, &e),
                Ok(Event::End) | Err(TryRecvError::Disconnected) => ended = true,
                Ok(Event::Failed(e)) => {
                    input.fatal = Some(e);
                    interrupts.fetch_add(1, Ordering::Relaxed);
                    ended = true;
                }
                Err(TryRecvError::Empty) => break,
            }
        }
        // Up to the MCU, each within its lead of its tick, and no more
        // than WAITING whose tick is past the last the MCU reported (more
        // than can be waiting there: a slow MCU's clock lags the host's
        // estimate of it): however the host's run of the MCU's queue
        // lags, the MCU never finds it full.
        let known = last_status.as_ref().map_or(0, |st| st.ticks);
        while let Some(&(at, _)) = state.outbox.front() {
            let due_soon = f64::from(at) <= now_ticks + (TRACK_LEAD_S + 0.02) * hz;
            let waiting = state.sent_at.iter().filter(|&&a| a > known).count();
            if !due_soon || waiting >= WAITING || s.pending.len() >= WINDOW {
                break;
            }
            if let Some((at, targets)) = state.outbox.pop_front() {
                state.send(s, at, targets)?;
            }
        }
        tend(
            s,
            &mut clock,
            (&mut last_sync, &mut last_report),
            Duration::from_millis(5),
        )?;
        while let Some((ack, m)) = s.inbox.pop_front() {
            if state.takes.heard(&mut mirror, ack, &m, &mut s.report) && s.report.unfollowed {
                good = false;
            }
            match m {
                Message::Status(st) => {
                    last_report = Instant::now();
                    if st.flags & Status::LOST != 0 {
                        return Err(anyhow!("{lost}"));
                    }
                    if good && mirror.check(&st) {
                        s.report.matched = st.executed;
                    } else {
                        good = false;
                    }
                    s.report.reported = st.executed;
                    last_status = Some(st);
                }
                Message::Fault(f) => match f.code {
                    FaultCode::LateSegment => {}
                    FaultCode::BadTarget => {
                        return Err(anyhow!(
                            "the MCU refused target {}: output {} cannot be tracked (configured without max_velocity and max_acceleration?)",
                            f.segment,
                            f.detail
                        ));
                    }
                    code => {
                        return Err(anyhow!(
                            "the MCU refused message {}: {code:?} (detail {})",
                            f.segment,
                            f.detail
                        ));
                    }
                },
                _ => {}
            }
        }
        s.report.ticks_per_s = clock.fit().1;
        s.report.measured_per_s = clock.measured();
        summary.frames = state.sent;
        s.report.targets = Some(state.sent);
        // (At rest by the last status, which came after every target sent.)
        if ended
            && !state.halting
            && !state.held
            && state.outbox.is_empty()
            && s.pending.is_empty()
            && state.at_rest(last_status.as_ref())
        {
            finish(s, &mut mirror, opts, input)?;
            return Ok(false);
        }
    }
}

/// The end of a run: the trace flushed, the peaks reported, and with
/// `--verify` telemetry that left the MCU's run fails it.
fn finish<E: Engine + Clone>(
    s: &mut Session,
    mirror: &mut Mirror<E>,
    opts: &Options,
    input: &mut Targets<'_>,
) -> Result<()> {
    if let Some(p) = &mirror.peaks {
        for (row, peak) in input.report.peaks.iter_mut().zip(&p.peak) {
            row.1 = *peak;
        }
    }
    if let (Some(t), Some(path)) = (&mut mirror.trace, &opts.trace) {
        s.report.trace = Some((path.display().to_string(), t.rows));
        let failed = match t.failed.take() {
            Some(e) => Some(e.to_string()),
            None => t.w.flush().err().map(|e| e.to_string()),
        };
        if let Some(e) = failed {
            return Err(anyhow!("--trace {}: {e}", path.display()));
        }
    }
    if opts.verify && s.report.matched != s.report.reported {
        return Err(anyhow!(
            "--verify: the MCU's duties left the host's run of its tracker after tick {} of {}",
            s.report.matched,
            s.report.reported
        ));
    }
    Ok(())
}

/// What the follow loop keeps: targets to send and the ticks of those
/// sent, what the MCU is to take ([`Takes`]), the last id, a feed hold or
/// stop under way, and the input's target for every axis it named (for a
/// resume).
struct Follow {
    /// Targets to send, each at its tick.
    outbox: VecDeque<(u32, Vec<TrackTarget>)>,
    /// The ticks of the last few sent.
    sent_at: VecDeque<u32>,
    takes: Takes,
    id: u16,
    /// Targets sent.
    sent: u64,
    held: bool,
    halting: bool,
    wanted: Vec<TrackTarget>,
}

impl Follow {
    /// At rest at the last target by `status`, every target sent taken
    /// before it (or none sent: nothing moved).
    fn at_rest(&self, status: Option<&Status>) -> bool {
        self.sent == 0
            || status.is_some_and(|st| {
                st.flags & Status::SETTLED != 0 && st.depth == 0 && self.takes.in_flight.is_empty()
            })
    }

    /// Queues `targets` to take effect at wall tick `at`: with the last
    /// queued, if that is not sent yet and due no later (a newer target
    /// of an output replaces its older one, which then never moves it).
    fn queue(&mut self, at: u32, targets: Vec<TrackTarget>) {
        if let Some((last_at, last)) = self.outbox.back_mut()
            && at <= *last_at
        {
            for t in targets {
                match last.iter_mut().find(|w| w.output == t.output) {
                    Some(w) => *w = t,
                    None => last.push(t),
                }
            }
            return;
        }
        self.outbox.push_back((at, targets));
    }

    /// Sends `targets` to take effect at wall tick `at` (none: to rest).
    fn send(&mut self, s: &mut Session, at: u32, targets: Vec<TrackTarget>) -> Result<()> {
        self.id = next_id(self.id);
        self.sent += 1;
        if self.sent_at.len() == 16 {
            self.sent_at.pop_front();
        }
        self.sent_at.push_back(at);
        let targets = targets.into_iter().collect();
        let m = Message::Track(Track {
            id: self.id,
            at,
            targets,
        });
        self.takes.send(s, m)
    }

    /// Remembers the input's latest target of each output.
    fn want(&mut self, targets: &[TrackTarget]) {
        for t in targets {
            match self.wanted.iter_mut().find(|w| w.output == t.output) {
                Some(w) => *w = *t,
                None => self.wanted.push(*t),
            }
        }
    }
}

/// A line's targets as the MCU takes them (positions within each axis's
/// range, counted where clamped), in its numeric type.
///
/// # Errors
/// A value the MCU's type cannot hold.
fn targets(
    motion: &Motion,
    channels: &[u8],
    id: &Identity,
    line: &Line,
) -> Result<(Vec<TrackTarget>, u32), String> {
    let mut out = Vec::new();
    let mut clamped = 0;
    for &(k, p) in &line.to {
        let (Some(axis), Some(&output)) = (motion.axes.get(k), channels.get(k)) else {
            continue;
        };
        let at = p.clamp(axis.min, axis.max);
        clamped += u32::from(at != p);
        let v = line
            .velocity
            .iter()
            .find(|(j, _)| *j == k)
            .map_or(0.0, |(_, v)| *v);
        let limit = axis.max_velocity.unwrap_or(f64::INFINITY);
        let vel = v.clamp(-limit, limit);
        clamped += u32::from(vel != v);
        let w = |x: f64| word(id.numeric, x).map_err(|e| format!("axis \"{}\": {e}", axis.name));
        out.push(TrackTarget {
            output,
            position: w(at)?,
            velocity: w(vel)?,
        });
    }
    if out.len() > link::MAX_OUTPUTS {
        return Err(format!("more than {} axes on the link", link::MAX_OUTPUTS));
    }
    Ok((out, clamped))
}
