//! The upload and watch loop: segments sent a lookahead ahead of the
//! MCU's clock, statuses checked against the mirror, feed hold as a
//! change of pace, Ctrl-C as `Stop`, the MCU's silence as its loss.

use super::MAX_PIECE_S;
use super::clock::Clock;
use super::mirror::{Mirror, Trace};
use super::report::OnboardReport;
use super::segments::{dwell, segments, word};
use super::session::{Session, WINDOW};
use crate::motion::Motion;
use crate::protocol::link::outputs;
use crate::stream::hold::FeedReport;
use crate::stream::options::{OnStop, Options};
use crate::stream::summary::Summary;
use anyhow::{Context, Result, anyhow};
use servoease::onboard::{Engine, Executor};
use servoease::proto::link::{
    self, FaultCode, Guard, Identity, LateTake, Message, OutputConfig, Pace, Status, Word,
};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// How far ahead of the MCU's clock segments go up.
pub(super) const LOOKAHEAD_S: f64 = 1.0;
/// How far ahead of the MCU's clock the motion starts.
pub(super) const LEAD_S: f64 = 0.5;
/// How far ahead of the MCU's clock a change of pace (feed hold) is set.
pub(super) const PACE_LEAD_S: f64 = 0.1;
/// The lead's dwell's segment id (the plan's count up from 1).
const LEAD_ID: u16 = Status::IDLE - 1;

#[allow(clippy::too_many_arguments)]
pub(super) fn watch<E: Engine + Clone>(
    motion: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
    s: &mut Session,
    channels: &[u8],
    id: &Identity,
    summary: &mut Summary,
) -> Result<bool> {
    let hz = f64::from(id.tick_hz);
    let (mut mirror, safe) = prepare::<E>(motion, opts, s, channels, id)?;
    let lost = s.on_lost.clone().unwrap_or_default();
    let mut clock = start_clock(s, hz)?;
    // The lead: a dwell where the motion starts, timed at the MCU's
    // present tick or just before, so that it runs from when it arrives
    // (taken late, its start is set to then: the MCU says when); the motion
    // follows it a lead time later. However long the line takes to carry
    // the first blocks, the motion starts a lead after the first is in.
    let lead_start = (clock.at(s.t0.elapsed().as_secs_f64()).floor() as u32).saturating_sub(1);
    let base = lead_start + (LEAD_S * hz).round() as u32;
    let pieces = motion.plan.link_pieces(MAX_PIECE_S, hz);
    let mut segs = segments(&pieces, channels, base, hz, id.numeric)?;
    s.report.curves = motion.plan.curves_on_the_link();
    s.report.steps = crate::plan::hermite_steps(&pieces).map(|(k, a)| {
        let name = motion
            .axes
            .get(k)
            .map_or_else(|| k.to_string(), |x| x.name.clone());
        (name, a)
    });
    if let Some(first) = segs.first() {
        let lead = dwell(first, LEAD_ID, (lead_start, base - lead_start), true);
        segs.insert(0, lead);
    }
    s.report.segments = segs.len();
    let end = segs.last().map_or(base, |g| g.start + g.duration);
    let queue_room = usize::from(id.queue).saturating_sub(2).max(1);
    // Progress in MCU ticks of the motion.
    let bar = opts.progress.then(|| {
        let pb = indicatif::ProgressBar::new(u64::from(end - base));
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} MCU ticks  {elapsed_precise} elapsed, {eta_precise} left",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    let (mut next, mut last_sync) = (0usize, Instant::now());
    let mut last_status: Option<Status> = None;
    let mut last_report = Instant::now();
    let mut good = true;
    // Feed hold: requests seen, the pace asked of the MCU, and until which
    // wall tick its change runs.
    // The counter starts at 0 with the process: a request made while the
    // MCU was still being reached counts too.
    let mut feed_seen = 0u32;
    let (mut want_held, mut pace_to, mut pace_until) = (false, Pace::FULL, 0u32);
    let mut feed = FeedReport::default();
    let mut pace_retry = Instant::now();
    let mut takes = Takes::default();
    (s.report.nominal_hz, s.report.bounds) = (hz, super::clock::BOUND);
    loop {
        let req = opts.feed_hold.load(Ordering::Relaxed);
        while feed_seen != req {
            feed_seen = feed_seen.wrapping_add(1);
            want_held = !want_held;
            if want_held {
                feed.holds += 1;
                s.log("hold", 0, &[])?;
            } else {
                feed.resumes += 1;
                s.log("resume", 0, &[])?;
            }
            summary.feed = Some(feed);
        }
        let target = if want_held { 0 } else { Pace::FULL };
        let wall_now = clock.at(s.t0.elapsed().as_secs_f64());
        if target != pace_to && f64::from(pace_until) <= wall_now && Instant::now() >= pace_retry {
            let at = (wall_now + PACE_LEAD_S * hz).round() as u32;
            // No ramp fits from here (an axis at a limit): look again a
            // little later rather than every pass.
            pace_retry = Instant::now() + Duration::from_millis(50);
            let sent = takes.in_flight.iter().map(|(_, m)| m);
            if let Some(ticks) = mirror.pace_ramp(motion, base, (at, target), sent) {
                let m = Message::Pace(Pace {
                    at,
                    ticks,
                    to: target,
                });
                takes.send(s, m)?;
                if pace_to == 0 {
                    // At rest from the end of the hold's change to this one.
                    feed.held_s += f64::from(at.saturating_sub(pace_until)) / hz;
                    summary.feed = Some(feed);
                }
                pace_to = target;
                pace_until = at.saturating_add(u32::from(ticks));
            }
        }
        if interrupts.load(Ordering::Relaxed) > 0 {
            s.send(&[Message::Stop(safe)])?;
            let until = Instant::now() + Duration::from_secs(2);
            while !s.pending.is_empty() && Instant::now() < until {
                s.poll(Duration::from_millis(10))?;
            }
            return Ok(true);
        }
        let now_ticks = clock.at(s.t0.elapsed().as_secs_f64());
        // Segments the MCU is still to finish, by its last status.
        // Segments run back to back on the MCU's clock: those ended by its
        // last status are done.
        let done = last_status.as_ref().map_or(0, |st| {
            segs[..next].partition_point(|g| g.start + g.duration <= st.ticks)
        });
        while let Some(g) = segs.get(next) {
            let due = f64::from(g.start) <= now_ticks + LOOKAHEAD_S * hz;
            if !due || s.pending.len() >= WINDOW || next - done >= queue_room {
                break;
            }
            // A segment longer than a block goes as parts, the MCU
            // queueing it as its last arrives.
            for part in g.parts(0) {
                takes.send(s, Message::Segment(part))?;
            }
            next += 1;
            s.report.sent = next;
        }
        tend(
            s,
            &mut clock,
            (&mut last_sync, &mut last_report),
            Duration::from_millis(10),
        )?;
        while let Some((ack, m)) = s.inbox.pop_front() {
            if takes.heard(&mut mirror, ack, &m, &mut s.report) && s.report.unfollowed {
                good = false;
                if opts.verify {
                    return Err(anyhow!(
                        "--verify: the MCU took segments late whose reports were all lost on the line; the host cannot follow its clock from there (telemetry equal for {} ticks)",
                        s.report.matched
                    ));
                }
            }
            match m {
                Message::Status(st) => {
                    last_report = Instant::now();
                    // The MCU gave up on this tool (it was stalled past the
                    // deadline, or the line was silent that long): its
                    // motion is at rest or getting there, then in the safe
                    // state; what was planned cannot go on.
                    let stopped_alone = st.flags & Status::STOPPED != 0
                        && mirror.ex.status().flags & Status::STOPPED == 0
                        && next > 0;
                    if st.flags & Status::LOST != 0 || stopped_alone {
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
                    // Late, or taken in an underrun: told above.
                    FaultCode::LateSegment => {}
                    code => {
                        return Err(anyhow!(
                            "the MCU refused segment {}: {code:?} (detail {})",
                            f.segment,
                            f.detail
                        ));
                    }
                },
                _ => {}
            }
        }
        if let (Some(t), Some(path)) = (&mirror.trace, &opts.trace) {
            s.report.trace = Some((path.display().to_string(), t.rows));
        }
        let shifts = mirror.ex.shifts();
        s.report.underruns = shifts.underruns;
        s.report.at_rest_s = f64::from(shifts.at_rest) / hz;
        s.report.set_back_s = f64::from(shifts.late.saturating_sub(s.report.lead_set_back)) / hz;
        if s.report.finished_late_s.is_none()
            && mirror.ex.now() >= end
            && mirror.ex.status().depth == 0
        {
            s.report.finished_late_s = Some((f64::from(mirror.ex.wall()) - f64::from(end)) / hz);
        }
        s.report.ticks_per_s = clock.fit().1;
        s.report.measured_per_s = clock.measured();
        summary.frames = next as u64;
        if let (Some(pb), Some(st)) = (&bar, &last_status) {
            pb.set_position(u64::from(st.ticks.saturating_sub(base).min(end - base)));
        }
        let finished = next == segs.len()
            && s.pending.is_empty()
            && last_status
                .as_ref()
                .is_some_and(|st| st.ticks > end && st.depth == 0);
        if finished {
            if let Some(pb) = &bar {
                pb.finish_and_clear();
            }
            if let (Some(t), Some(path)) = (&mut mirror.trace, &opts.trace) {
                let failed = match t.failed.take() {
                    Some(e) => Some(e.to_string()),
                    None => t.w.flush().err().map(|e| e.to_string()),
                };
                if let Some(e) = failed {
                    return Err(anyhow!("--trace {}: {e}", path.display()));
                }
            }
            // With --verify, telemetry that left the plan fails the stream.
            if opts.verify && s.report.matched != s.report.reported {
                return Err(anyhow!(
                    "--verify: the MCU's duties left the plan after tick {} of {}",
                    s.report.matched,
                    s.report.reported
                ));
            }
            return Ok(false);
        }
    }
}

/// The mirror (with `--trace`), every axis configured on the MCU and in
/// the mirror, and the MCU's guard set: what it does if this tool goes
/// quiet (`s.on_lost` says it). Returns the mirror and the safe action.
pub(super) fn prepare<E: Engine + Clone>(
    motion: &Motion,
    opts: &Options,
    s: &mut Session,
    channels: &[u8],
    id: &Identity,
) -> Result<(Mirror<E>, link::OnStop)> {
    let hz = f64::from(id.tick_hz);
    let trace = match &opts.trace {
        Some(path) => {
            let mut w = csv::Writer::from_path(path)
                .with_context(|| format!("--trace: creating {}", path.display()))?;
            let mut head = vec!["tick".to_string(), "t_s".to_string()];
            head.extend(motion.axes.iter().map(|a| a.name.clone()));
            w.write_record(&head)?;
            Some(Trace {
                w,
                channels: channels.to_vec(),
                numeric: id.numeric,
                hz,
                rows: 0,
                failed: None,
            })
        }
        None => None,
    };
    let mut mirror = Mirror::<E> {
        ex: Box::new(Executor::new(id.tick_hz)),
        servos: outputs(),
        trace,
        peaks: None,
    };
    // Deciding by as long a queue as the MCU's: when it speeds up again
    // after an underrun depends on it.
    mirror.ex.limit_queue(usize::from(id.queue));
    let mut ignore = |_m: Message| {};
    // Every axis calibrated on the MCU and in the mirror.
    for (a, &ch) in motion.axes.iter().zip(channels) {
        let (lo, hi) = a.calibration.user_range();
        let (o0, o1) = a.calibration.out_range();
        // An axis's limits, 0 where the file gives none.
        let limit = |x: Option<f64>| x.map_or(Ok(Word::ZERO), |x| word(id.numeric, x.min(32767.0)));
        let fit16 = |v: i32| {
            u16::try_from(v).map_err(|_| {
                anyhow!(
                    "axis \"{}\": {v} µs is not a pulse the link carries",
                    a.name
                )
            })
        };
        let c = Message::Configure(OutputConfig {
            output: ch,
            user_min: word(id.numeric, lo)?,
            user_max: word(id.numeric, hi)?,
            out_min: fit16(o0)?,
            out_max: fit16(o1)?,
            offset: i16::try_from(a.calibration.offset())
                .map_err(|_| anyhow!("axis \"{}\": offset too large", a.name))?,
            home: word(id.numeric, a.home)?,
            max_velocity: limit(a.max_velocity)?,
            max_acceleration: limit(a.max_acceleration)?,
            max_jerk: limit(a.max_jerk)?,
        });
        mirror.ex.handle(&c, &mut ignore);
        s.send(&[c])?;
    }
    // What the MCU does if this tool goes quiet: the mirror is not told
    // (it runs only what the MCU is heard to take; an MCU that acted on
    // its own shows as telemetry that left the plan, and as LOST).
    let safe = match opts.on_stop {
        OnStop::Hold => link::OnStop::Hold,
        OnStop::Off => link::OnStop::Off,
        OnStop::Home => link::OnStop::Home,
    };
    let deadline_ms = opts.deadline_ms.unwrap_or(Guard::DEFAULT_MS);
    s.send(&[Message::Guard(Guard { deadline_ms, safe })])?;
    s.keepalive = deadline_ms > 0;
    let lost = format!(
        "the MCU heard nothing from this tool for over {deadline_ms} ms (--deadline) and brought the motion to rest, then to its safe state ({}); the stream ends here",
        format!("{:?}", opts.on_stop).to_lowercase()
    );
    s.on_lost = Some(lost);
    Ok((mirror, safe))
}

/// The MCU's clock from a few round trips.
pub(super) fn start_clock(s: &mut Session, hz: f64) -> Result<Clock> {
    let mut clock = Clock {
        samples: VecDeque::new(),
        hz,
    };
    for _ in 0..40 {
        if clock.samples.len() >= 4 {
            break;
        }
        if !sync(s, &mut clock, Duration::from_secs(5))? {
            return Err(anyhow!("no answer from the MCU within 5.0 s"));
        }
    }
    if clock.samples.is_empty() {
        return Err(anyhow!(
            "no clock round trip of the MCU came back within 50 ms"
        ));
    }
    Ok(clock)
}

/// One clock round trip: whether an answer came within `within`. A
/// sample from a slow round trip (a stalled line, or an answer to an
/// earlier copy of the query) says little about when the MCU read its
/// clock: kept only within 50 ms.
pub(super) fn sync(s: &mut Session, clock: &mut Clock, within: Duration) -> Result<bool> {
    let Some((m, sent)) = s.ask(Message::GetClock, within, |m| {
        matches!(m, Message::Clock(_))
    })?
    else {
        return Ok(false);
    };
    let back = s.t0.elapsed().as_secs_f64();
    if let Message::Clock(t) = m
        && back - sent < 0.05
    {
        clock.add((sent + back) / 2.0, t);
    }
    Ok(true)
}

/// What the host knows of the messages it sent for the MCU to take
/// (segments, changes of pace, targets): those not known taken, with their
/// blocks' numbers (the mirror takes each when it hears that the MCU has,
/// as the MCU did: on time, or late at the tick the MCU names), the late
/// takes faults told of (not yet matched to what was sent, and the last
/// few settled), and how many late takes it has heard of.
#[derive(Default)]
pub(super) struct Takes {
    pub(super) in_flight: VecDeque<(u64, Message)>,
    told: Vec<(u16, u32)>,
    settled: VecDeque<(u16, u32)>,
    late_seen: u16,
}

impl Takes {
    /// Sends `m` in a block of its own, in flight until the MCU is heard
    /// to have taken it.
    pub(super) fn send(&mut self, s: &mut Session, m: Message) -> Result<()> {
        let seq = s.send_seq;
        s.send(std::slice::from_ref(&m))?;
        self.in_flight.push_back((seq, m));
        Ok(())
    }

    /// `m` heard from the MCU with `ack`: a late take a fault tells of is
    /// remembered; a status that acks what is in flight has the mirror
    /// take it ([`Takes::take_acked`]). Whether a status did (then
    /// `report.unfollowed` says whether the mirror can still follow).
    pub(super) fn heard<E: Engine + Clone>(
        &mut self,
        mirror: &mut Mirror<E>,
        ack: u64,
        m: &Message,
        report: &mut OnboardReport,
    ) -> bool {
        if let Message::Fault(f) = m
            && f.code == FaultCode::LateSegment
        {
            self.told.push((f.segment, f.detail));
            self.late_seen = self.late_seen.wrapping_add(1);
        }
        // The MCU had taken every block below `ack` when it sent this
        // status, and its record of the last late take says whether one
        // went untold: only a status settles when they were taken.
        match m {
            Message::Status(st) if self.in_flight.front().is_some_and(|(seq, _)| *seq < ack) => {
                self.take_acked(mirror, (ack, [st.before, st.late]), report);
                true
            }
            _ => false,
        }
    }

    /// The mirror takes what the MCU had taken when it sent a status
    /// acking `ack`, each as the MCU did: on time, or late at the wall tick
    /// a fault named (by segment) or, where that fault was lost on the
    /// line, the status's records of the last two late takes (`late`: the
    /// one before, the last). A take is on time only once a status sent
    /// after it says no late take went untold; more untold than the records
    /// hold, or a record the mirror is already past, cannot be followed
    /// (`report.unfollowed`).
    fn take_acked<E: Engine + Clone>(
        &mut self,
        mirror: &mut Mirror<E>,
        (ack, late): (u64, [Option<LateTake>; 2]),
        report: &mut OnboardReport,
    ) {
        // How many late takes no fault told of, and those the records hold:
        // neither told nor settled before.
        let missing = late[1].map_or(0, |l| l.count.wrapping_sub(self.late_seen));
        let mut untold: Vec<LateTake> = late
            .iter()
            .flatten()
            .filter(|l| {
                !self.told.contains(&(l.segment, l.wall))
                    && !self.settled.contains(&(l.segment, l.wall))
            })
            .copied()
            .collect();
        if usize::from(missing) != untold.len() {
            report.unfollowed = true;
        }
        while let Some((_, sent)) = self.in_flight.front().filter(|(seq, _)| *seq < ack) {
            let id = sent_id(sent);
            let from_fault = self
                .told
                .iter()
                .position(|&(segment, _)| Some(segment) == id)
                .map(|i| {
                    let t = self.told.remove(i);
                    remember(&mut self.settled, t);
                    t.1
                });
            let from_record = match from_fault {
                Some(_) => None,
                None => untold
                    .iter()
                    .position(|l| Some(l.segment) == id)
                    .map(|i| untold.remove(i))
                    .map(|l| {
                        remember(&mut self.settled, (l.segment, l.wall));
                        l.wall
                    }),
            };
            if let Some(wall) = from_record {
                self.late_seen = self.late_seen.wrapping_add(1);
                if wall < mirror.ex.wall() {
                    report.unfollowed = true;
                }
            }
            let at = from_fault.or(from_record);
            let late = mirror.take(sent, at);
            if id == Some(LEAD_ID) {
                // The lead is meant to be late: it starts on arrival.
                report.lead_set_back = late;
            } else if at.is_some() && late > 0 {
                // (Told of, and not late: taken in an underrun.)
                report.late += 1;
                report.late_ticks = report.late_ticks.max(late);
            }
            self.in_flight.pop_front();
        }
        // A record's take, or a fault's, not among what this status acked:
        // the mirror took it already, as on time.
        if !untold.is_empty()
            || self
                .told
                .iter()
                .any(|&(g, _)| !self.in_flight.iter().any(|(_, m)| sent_id(m) == Some(g)))
        {
            report.unfollowed = true;
        }
    }
}

/// Between a loop's sends: a clock round trip twice a second (under way,
/// one that does not come back soon costs only its sample: the fit keeps
/// the others); else a status asked for where none came for 60 ms (the
/// firmware reports by itself; a quiet MCU, the simulated one, answers
/// only what it is sent; the session keeps every MCU hearing from the
/// tool besides), and what came in within `poll`.
pub(super) fn tend(
    s: &mut Session,
    clock: &mut Clock,
    (last_sync, last_report): (&mut Instant, &mut Instant),
    poll: Duration,
) -> Result<()> {
    if last_sync.elapsed() > Duration::from_millis(500) && s.pending.len() < WINDOW {
        sync(s, clock, Duration::from_millis(250))?;
        *last_sync = Instant::now();
        return Ok(());
    }
    if last_report.elapsed() > Duration::from_millis(60) && s.pending.len() < WINDOW {
        s.send(&[Message::GetStatus])?;
        *last_report = Instant::now();
    }
    s.poll(poll)
}

/// Keeps the last 8 settled late takes (the statuses repeat two).
fn remember(settled: &mut VecDeque<(u16, u32)>, take: (u16, u32)) {
    if settled.len() == 8 {
        settled.pop_front();
    }
    settled.push_back(take);
}

/// The id a take is told of by: a segment's, 0 for a change of pace.
fn sent_id(m: &Message) -> Option<u16> {
    match m {
        // Only a segment's last part is taken, and told of.
        Message::Segment(g) if !g.more => Some(g.id),
        Message::Segment(_) => None,
        Message::Pace(_) => Some(0),
        Message::Track(t) => Some(t.id),
        _ => None,
    }
}
