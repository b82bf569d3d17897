//! The [`Executor`]: the queue of segments on the motion clock, the
//! outputs, the pace, and what each message does to them.

use embedded_hal::pwm::SetDutyCycle;
use heapless::{Deque, Vec};

use super::engine::{Engine, OnboardTracker};
use crate::proto::link::{
    Fault, FaultCode, Identity, LateTake, MAX_OUTPUTS, Message, OnStop, OutputConfig, Pace,
    Segment, Shape, Status, Target, Track, VERSION, Word, fold_tick,
};
use crate::servo::PwmServo;

/// A queued segment: its words, the compact form (each output's
/// evaluator is built when the segment comes to the front).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub(super) struct Queued<const O: usize> {
    pub(super) id: u16,
    pub(super) start: u32,
    pub(super) duration: u32,
    /// Its outputs, a dwell's `from` set to its `to`.
    pub(super) targets: Vec<Target, O>,
    /// A piece of a path (its outputs linear or Hermite pieces): the
    /// executor takes its speeds as its chord's.
    pub(super) linear: bool,
    /// It ends moving (a piece that moves): a queue that ends with it
    /// must not run dry at full pace.
    pub(super) coasts: bool,
}

impl<const O: usize> Queued<O> {
    fn end_tick(&self) -> u32 {
        self.start.saturating_add(self.duration)
    }
}

/// The segment under way, its outputs' evaluators built.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub(super) struct Front<E: Engine, const O: usize> {
    pub(super) clock: Option<E::Clock>,
    pub(super) plans: Vec<E::Plan, O>,
    /// For each plan, whether the output before it moves along the same
    /// shape (not a Hermite piece's, which is its own): its progress is
    /// this one's.
    pub(super) same: [bool; O],
    /// The segment's outputs are 0, 1, 2, … in order: each is driven as
    /// its position is worked out.
    pub(super) in_order: bool,
}

/// One output's state.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub(super) struct Output<E: Engine> {
    pub(super) cal: Option<E::Cal>,
    pub(super) home: Word,
    /// The last position word set; `None` while not driven (duty 0).
    pub(super) pos: Option<Word>,
    /// Ticks a change of pace from full speed to rest takes within its
    /// limits ([`ramp_ticks`]; 0: none given).
    pub(super) ramp: u32,
    /// Its greatest speed ([`OutputConfig::max_velocity`]) in the units
    /// of [`Glide`]; [`FREE`] if none given.
    pub(super) vmax: u64,
    /// Its greatest acceleration ([`OutputConfig::max_acceleration`]), in
    /// 1/2³² of its unit a tick a tick; [`FREE`] if none given.
    pub(super) amax: u64,
    /// Its limits for the tracker (none given, or none on this path).
    pub(super) limits: Option<E::Limits>,
}

/// ⌊√n⌋, digit by digit: a few instructions a bit and no table (core's
/// `isqrt` brings one of 512 bytes into the firmware).
pub(super) fn isqrt(n: u64) -> u64 {
    let (mut rest, mut root) = (n, 0u64);
    let mut bit = 1u64 << 62;
    while bit > n {
        bit >>= 2;
    }
    while bit != 0 {
        if rest >= root + bit {
            rest -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    root
}

/// `S(k/ticks)` in 1/65536ths, `S(x) = 3x² − 2x³`, in integers (the
/// same on every MCU and host).
fn smooth(k: u32, ticks: u32) -> u64 {
    smoothstep((u64::from(k.min(ticks)) << 16) / u64::from(ticks.max(1)))
}

/// `S(x)` for `x` in 1/65536ths (at most 65536).
fn smoothstep(x: u64) -> u64 {
    (x * x * (3 * 65536 - 2 * x)) >> 32
}

/// A [`Glide`]'s tick, in its own steps: a glide may go slower than one
/// tick a tick ([`Executor::glide_step`]).
const STEP: u32 = 256;

/// No bound on an output's speed ([`Glide`]).
pub(super) const FREE: u64 = u64::MAX;

/// An output's speed, in 1/2²⁴ of its unit a tick, along `len` (in
/// 1/65536ths) over `ticks`.
fn speed(len: u64, ticks: u32) -> u64 {
    len.saturating_mul(256) / u64::from(ticks.max(1))
}

/// Each output's velocity along linear segment `q` ([`speed`]'s units,
/// signed); 0 for the others and for every other shape (which start and
/// end at rest).
fn velocities<E: Engine, const O: usize>(q: &Queued<O>) -> [i64; O] {
    let mut v = [0i64; O];
    if q.linear {
        for t in &q.targets {
            if let Some(x) = v.get_mut(usize::from(t.output)) {
                let d = E::q16_position(t.to) - E::q16_position(t.from);
                *x = d.saturating_mul(256) / i64::from(q.duration.max(1));
            }
        }
    }
    v
}

/// The acceleration of a change of velocity from `a` to `b` ([`speed`]'s
/// units) between linear pieces of `ta` and `tb` ticks, spread over the
/// half of each beside it (the scale at which a plan of linear pieces has
/// an acceleration), in 1/2³² of the unit a tick a tick, and bounded.
fn bend(a: i64, b: i64, ta: u32, tb: u32) -> i64 {
    const MOST: i64 = 1 << 40;
    let ticks = (i64::from(ta) + i64::from(tb)).max(1);
    (b.saturating_sub(a).saturating_mul(512) / ticks).clamp(-MOST, MOST)
}

/// Whether `d` goes along the line of `r` (either way): every cross
/// product `d_o·r_m − r_o·d_m` against `r`'s largest part `m` within a
/// 128th of `d_m·r_m` and a few units of rounding.
fn parallel<const O: usize>(r: &[i64; O], d: &[i64; O]) -> bool {
    let Some((rm, dm)) = r
        .iter()
        .zip(d)
        .max_by_key(|(a, _)| a.unsigned_abs())
        .map(|(&a, &b)| (i128::from(a), i128::from(b)))
    else {
        return true;
    };
    let slack = (rm * dm).abs() / 128 + 4 * (rm.abs() + dm.abs());
    r.iter()
        .zip(d)
        .all(|(&ro, &dd)| (i128::from(dd) * rm - i128::from(ro) * dm).abs() <= slack)
}

/// `a·b/65536`, saturating.
fn scale(a: u64, b: u64) -> u64 {
    a.saturating_mul(b) >> 16
}

/// The MCU's own change of speed: an underrun's slowing to rest, a lost
/// host's, a speeding up again. Each output's speed (1/2²⁴ of its unit a
/// tick) is bounded by a smoothstep from `from` to `to` over `len` ticks
/// ([`FREE`]: not bounded), and on a linear segment the pace is the
/// greatest at which no moving output exceeds its bound: each output's
/// own speed, not the pace, follows the smoothstep, so that the plan's own
/// changes of speed from piece to piece do not add to it. Where the
/// outputs move out of proportion (`by_speed` false), or none moves at
/// constant speed (other shapes start and end at rest, a gap, a piece
/// that moves nothing), the pace itself follows the smoothstep, from
/// `pace` to rest or to the host's pace; on a linear piece it goes more
/// slowly along it where the plan's own acceleration leaves less room
/// ([`Executor::glide_step`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Glide<const O: usize> {
    /// How far it is, in 1/[`STEP`]ths of its `len` ticks.
    pub(super) k: u32,
    pub(super) len: u32,
    pub(super) from: [u64; O],
    pub(super) to: [u64; O],
    pub(super) pace: u32,
    /// Speeding up (to the host's pace), not slowing to rest.
    pub(super) up: bool,
    /// By each output's speed on linear pieces (the queue's outputs move
    /// in proportion); else by the pace alone everywhere.
    pub(super) by_speed: bool,
    /// The end of the queue when it began: what it may look ahead to (a
    /// segment taken after, perhaps sooner by the host's run of the
    /// executor, must not change it), and where a slowing must end by.
    pub(super) horizon: u32,
}

impl<const O: usize> Glide<O> {
    fn done(&self) -> bool {
        self.k >= self.len * STEP
    }

    /// How far along it is, in 1/65536ths.
    fn x(&self) -> u64 {
        ((u64::from(self.k) << 8) / u64::from(self.len.max(1))).min(65536)
    }

    /// Output `o`'s bound now.
    fn bound(&self, o: usize) -> u64 {
        let (Some(&a), Some(&b)) = (self.from.get(o), self.to.get(o)) else {
            return FREE;
        };
        if a == FREE || b == FREE {
            return FREE;
        }
        let x = smoothstep(self.x());
        if b >= a {
            a + scale(b - a, x)
        } else {
            a - scale(a - b, x)
        }
    }

    /// The pace alone along the smoothstep, to rest or to `base`.
    fn pace(&self, base: u32) -> u64 {
        let (p, x) = (i64::from(self.pace), smoothstep(self.x()) as i64);
        let to = if self.up { i64::from(base) } else { 0 };
        (p + (((to - p) * x) >> 16)).max(0) as u64
    }
}

/// What the motion clock lost to the line, tick by tick
/// ([`Executor::shifts`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Shifts {
    /// Times the MCU slowed for want of segments (an underrun).
    pub underruns: u32,
    /// Ticks it then stood at rest.
    pub at_rest: u32,
    /// Ticks the motion clock was set back to run late segments whole.
    pub late: u32,
}

/// Ticks a smoothstep change of pace from full speed to rest (or back)
/// takes so that an output moving at up to `max_velocity` stays within its
/// acceleration and jerk limits: the pace's steepest slope is 1.5/T and its
/// sharpest bend 6/T², so T = max(1.5·v/a, √(6·v/j)) seconds. 0 if the
/// output gives no velocity or neither other limit; at most 65535.
pub(super) fn ramp_ticks<E: Engine>(c: &OutputConfig, tick_hz: u32) -> u32 {
    let Some(v) = E::q16(c.max_velocity) else {
        return 0;
    };
    let hz = u64::from(tick_hz);
    let mut t = 0u64;
    if let Some(a) = E::q16(c.max_acceleration) {
        t = t.max(v.saturating_mul(3 * hz).div_ceil(2 * a));
    }
    if let Some(j) = E::q16(c.max_jerk) {
        let n = v.saturating_mul(6).saturating_mul(hz * hz).div_ceil(j);
        let r = isqrt(n);
        t = t.max(if r * r < n { r + 1 } else { r });
    }
    t.min(u64::from(u16::MAX)) as u32
}

/// A change of pace under way ([`Message::Pace`]).
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct PaceRamp {
    pub(super) at: u32,
    pub(super) ticks: u32,
    pub(super) from: u32,
    pub(super) to: u32,
    /// Ticks of it done.
    pub(super) k: u32,
}

impl PaceRamp {
    /// The pace after `k` of its ticks: `from + (to − from)·S(k/ticks)`,
    /// `S(x) = 3x² − 2x³`, in integers (the same on every MCU and host).
    fn pace(&self) -> u32 {
        let s = smooth(self.k, self.ticks);
        let (from, to) = (i64::from(self.from), i64::from(self.to));
        (from + (((to - from) * s as i64) >> 16)) as u32
    }
}

/// [`Executor::zone`] for a slowing of `len` ticks: those, and a few
/// more for the integer steps.
const fn zone(len: u32) -> u64 {
    (len as u64 + 8) << 16
}

/// Whether `part` continues the segment staged as `q`.
fn continues<const O: usize>(q: &Queued<O>, part: &Segment) -> bool {
    part.continued && (q.id, q.start, q.duration) == (part.id, part.start, part.duration)
}

/// Builds the evaluators of `q`'s outputs into `front` (checked when it
/// was queued: none fails then; one that did would leave its output
/// holding), in place: a front is most of a kilobyte on a small MCU.
fn build<E: Engine, const O: usize>(front: &mut Front<E, O>, q: &Queued<O>, tick_hz: u32) {
    front.clock = E::clock(q.duration, tick_hz).ok();
    front.plans.clear();
    front.same = [false; O];
    front.in_order = q
        .targets
        .iter()
        .enumerate()
        .all(|(k, t)| usize::from(t.output) == k);
    for ((same, t), before) in front
        .same
        .iter_mut()
        .skip(1)
        .zip(q.targets.iter().skip(1))
        .zip(&q.targets)
    {
        *same = t.shape == before.shape && !matches!(t.shape, Shape::Hermite { .. });
    }
    let Some(clock) = &front.clock else {
        return;
    };
    for (t, &same) in q.targets.iter().zip(&front.same) {
        let like = front.plans.last().filter(|_| same);
        let plan = match like {
            Some(like) => E::reuse(like, t, clock),
            None => E::plan(t, clock),
        };
        let pushed = plan.map(|p| front.plans.push(p).is_ok());
        if pushed != Ok(true) {
            break;
        }
    }
}

/// How long a move home takes on [`OnStop::Home`]: one second.
const HOME_SECONDS: u32 = 1;

/// The executor: `Q` segments queued at most, `O` outputs (at most
/// [`MAX_OUTPUTS`]).
///
/// # RAM
///
/// Its size, `core::mem::size_of` on a Cortex-M (`thumbv6m-none-eabi` and
/// `thumbv7em-none-eabihf` alike). A queued segment keeps its link words
/// (24 bytes an output: its shape, parameters and ends), sized by `O`;
/// only the segment under way has its outputs' evaluators built (a
/// fixed-point ease's constants are some 100 bytes). The `f32` path also
/// holds the online tracker ([`Message::Track`]) and eight targets
/// waiting for their tick (1 640 B for two outputs, 3 132 B for six);
/// [`F32Untracked`](super::F32Untracked) and the fixed-point path have
/// none:
///
/// | engine | 16 segments × 2 outputs | 16 × 8 |
/// |---|---|---|
/// | [`F32Engine`](super::F32Engine) | 3 272 B | 8 968 B |
/// | `FixedEngine` | 1 816 B | 5 768 B |
///
/// [`Executor::new`] is `const`: place it in a `static` rather than on a
/// small MCU's stack.
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[derive(Debug, Clone)]
pub struct Executor<E: Engine, const Q: usize, const O: usize> {
    pub(super) tick_hz: u32,
    pub(super) now: u32,
    /// The motion clock's fraction of a tick, in 1/65536ths.
    pub(super) frac: u32,
    /// Its pace, in 1/65536ths of full speed: the host's (`base`, and its
    /// change under way), or less while the MCU changes speed by itself.
    pub(super) pace: u32,
    pub(super) base: u32,
    pub(super) ramp: Option<PaceRamp>,
    pub(super) glide: Option<Glide<O>>,
    /// The host's change of pace, until its tick comes.
    pub(super) pending: Option<Pace>,
    /// Every tick counted ([`Message::Clock`]).
    pub(super) wall: u32,
    pub(super) queue: Deque<Queued<O>, Q>,
    /// The front's evaluators, once built.
    pub(super) front: Option<Front<E, O>>,
    /// A segment's parts so far, until its last comes.
    pub(super) staged: Option<Queued<O>>,
    /// Tracking targets, instead of running segments.
    pub(super) tracking: Option<E::Tracker<O>>,
    pub(super) outputs: [Output<E>; O],
    pub(super) held: bool,
    pub(super) stopped: bool,
    pub(super) started: bool,
    pub(super) executed: u32,
    pub(super) fold: u32,
    pub(super) active: u16,
    pub(super) duties: [u16; O],
    /// The last message taken late ([`Status::late`]), and the one before
    /// ([`Status::before`]).
    pub(super) late: Option<LateTake>,
    pub(super) before: Option<LateTake>,
    /// The front segment's speed per output (linear only; [`Glide`]'s
    /// units), and whether it is the present front's.
    pub(super) speeds: [u64; O],
    pub(super) speeds_known: bool,
    /// The plan's own acceleration along each output's motion on the
    /// front, least and greatest over its two ends ([`bend`]; 0 for an
    /// output it does not move), for a glide by the pace
    /// ([`Executor::glide_step`]).
    pub(super) least: [i64; O],
    pub(super) most: [i64; O],
    /// The last segment to leave the queue: its velocities, ticks and end
    /// tick (`prev_end` 0: none yet).
    pub(super) prev: [i64; O],
    pub(super) prev_len: u32,
    pub(super) prev_end: u32,
    /// Slowing to rest, or at rest, for want of segments; whether a take
    /// since has been told of, and whether the rest was checked for a
    /// queue long enough to go on.
    pub(super) starved: bool,
    pub(super) told: bool,
    pub(super) rest_checked: bool,
    /// Slowing to rest for want of the host, then the safe state.
    pub(super) lost: bool,
    /// The guard: ticks of silence allowed (0: any), what to do after,
    /// the wall tick the host was last heard, and whether that silence
    /// counts (not again once it has fired, until the host is heard).
    pub(super) deadline: u32,
    pub(super) safe: OnStop,
    pub(super) heard: u32,
    pub(super) armed: bool,
    pub(super) shifts: Shifts,
    /// [`Executor::ramp_len`], and the queue's length (1/65536 ticks)
    /// beyond which no slowing need start yet, whatever the speeds: a
    /// slowing moves the clock by at most its length.
    pub(super) brake: u32,
    pub(super) zone: u64,
    /// The queue's length it decides by: `Q`, or fewer
    /// ([`Executor::limit_queue`]).
    pub(super) capacity: usize,
    /// Ticks between the statuses an endpoint sends by itself
    /// ([`Message::Report`]; 0: none).
    pub(super) report_every: u32,
}

impl<E: Engine, const Q: usize, const O: usize> Executor<E, Q, O> {
    /// An output not driven yet.
    const UNDRIVEN: Output<E> = Output {
        cal: None,
        home: Word::ZERO,
        pos: None,
        ramp: 0,
        vmax: FREE,
        amax: FREE,
        limits: None,
    };

    /// An executor ticking `tick_hz` times a second, its outputs not
    /// driven until configured ([`Message::Configure`]).
    ///
    /// `const`: a firmware can place it in a `static` (a
    /// `static_cell::StaticCell`, a `critical_section::Mutex`, or
    /// `cortex_m::singleton!`) instead of `main`'s stack, where an
    /// executor, often most of a small MCU's RAM, is copied about.
    ///
    /// ```
    /// use servoease::onboard::{Executor, F32Engine};
    /// static EXECUTOR: Executor<F32Engine, 16, 2> = Executor::new(1000);
    /// assert_eq!(EXECUTOR.status().ticks, 0);
    /// ```
    pub const fn new(tick_hz: u32) -> Self {
        const { assert!(O <= MAX_OUTPUTS, "at most MAX_OUTPUTS outputs") };
        let tick_hz = if tick_hz == 0 { 1 } else { tick_hz };
        let brake = tick_hz / 4;
        let brake = if brake < 1 {
            1
        } else if brake > u16::MAX as u32 {
            u16::MAX as u32
        } else {
            brake
        };
        Executor {
            tick_hz,
            now: 0,
            frac: 0,
            pace: Pace::FULL,
            base: Pace::FULL,
            ramp: None,
            glide: None,
            pending: None,
            wall: 0,
            queue: Deque::new(),
            front: None,
            staged: None,
            tracking: None,
            outputs: [Self::UNDRIVEN; O],
            held: false,
            stopped: false,
            started: false,
            executed: 0,
            fold: 0,
            active: Status::IDLE,
            duties: [0; O],
            late: None,
            before: None,
            speeds: [0; O],
            speeds_known: false,
            least: [0; O],
            most: [0; O],
            prev: [0; O],
            prev_len: 0,
            prev_end: 0,
            starved: false,
            told: false,
            rest_checked: false,
            lost: false,
            deadline: 0,
            safe: OnStop::Hold,
            heard: 0,
            armed: false,
            shifts: Shifts {
                underruns: 0,
                at_rest: 0,
                late: 0,
            },
            brake,
            zone: zone(brake),
            capacity: Q,
            report_every: if tick_hz / 50 == 0 { 1 } else { tick_hz / 50 },
        }
    }

    /// Ticks between the statuses an [`Endpoint`](super::Endpoint) sends
    /// by itself ([`Message::Report`]: a fiftieth of a second unless the
    /// host says; 0: only when asked).
    pub fn report_every(&self) -> u32 {
        self.report_every
    }

    /// Decides as an executor of `n` segments (at most `Q`) does: the
    /// host's run of an MCU's executor with a shorter queue than its own
    /// speeds up again after an underrun when that MCU's queue is as full
    /// as it gets, and says `n` in its identity. It still takes up to `Q`
    /// (lagging behind the MCU, it may hold more at once; the MCU's own
    /// refusals are the MCU's to report).
    pub fn limit_queue(&mut self, n: usize) {
        self.capacity = n.clamp(1, Q);
    }

    /// What the motion clock lost to the line so far: underruns, the ticks
    /// at rest in them, the ticks it was set back for late segments.
    pub fn shifts(&self) -> Shifts {
        self.shifts
    }

    /// Ticks the MCU's own changes of pace take (an underrun's, a lost
    /// host's): the longest any configured output needs
    /// ([`OutputConfig::max_velocity`]), a quarter second if none says.
    pub fn ramp_len(&self) -> u32 {
        self.brake
    }

    /// [`Executor::ramp_len`] from the outputs, and the zone it makes:
    /// kept, so that a tick checks one number.
    fn configured(&mut self) {
        let need = self
            .outputs
            .iter()
            .filter(|o| o.cal.is_some())
            .map(|o| o.ramp)
            .max()
            .unwrap_or(0);
        let len = if need == 0 { self.tick_hz / 4 } else { need };
        self.brake = len.clamp(1, u32::from(u16::MAX));
        self.zone = zone(self.brake);
    }

    /// The host was heard from (a good block arrived): the guard's
    /// deadline starts again.
    pub fn heard(&mut self) {
        self.heard = self.wall;
        self.armed = true;
    }

    /// What it says of itself.
    pub fn identity(&self) -> Identity {
        Identity {
            version: VERSION,
            capabilities: Identity::CAN_HOME
                | Identity::CAN_OFF
                | if E::TRACKS { Identity::CAN_TRACK } else { 0 },
            tick_hz: self.tick_hz,
            queue: u16::try_from(self.capacity).unwrap_or(u16::MAX),
            outputs: O as u8,
            numeric: E::NUMERIC,
        }
    }

    /// The motion clock, ticks.
    pub fn now(&self) -> u32 {
        self.now
    }

    /// Every tick counted, held or slowed or not ([`Message::Clock`]).
    pub fn wall(&self) -> u32 {
        self.wall
    }

    /// The motion clock with its fraction: ticks and 1/65536ths of one.
    pub fn motion(&self) -> (u32, u16) {
        (self.now, self.frac as u16)
    }

    /// The motion clock's pace, in 1/65536ths of full speed.
    pub fn pace(&self) -> u32 {
        self.pace
    }

    /// The position word output `output` was last set to (`None` while
    /// not driven).
    pub fn position(&self, output: usize) -> Option<Word> {
        self.outputs.get(output).and_then(|o| o.pos)
    }

    /// The motion clock one tick on, at its pace (which a change under way
    /// moves first).
    fn advance(&mut self) {
        // The host's change starts at its wall-clock tick, from its pace
        // then (the MCU's own change of speed bounds it).
        if let Some(p) = self.pending.filter(|p| self.wall >= p.at) {
            self.pending = None;
            self.ramp = Some(PaceRamp {
                at: p.at,
                ticks: u32::from(p.ticks),
                from: self.base,
                to: p.to,
                k: 0,
            });
        }
        if let Some(r) = self.ramp.as_mut()
            && self.wall >= r.at
        {
            r.k += 1;
            self.base = r.pace();
            if r.k >= r.ticks {
                self.ramp = None;
            }
        }
        let step = self.glide_step();
        let up_done = self.glide.as_mut().is_some_and(|g| {
            g.k = (g.k + step).min(g.len * STEP);
            g.up && g.done()
        });
        if up_done {
            self.sped_up();
        }
        self.pace = self.glided();
        let step = self.frac + self.pace;
        self.now = self.now.wrapping_add(step >> 16);
        self.frac = step & 0xFFFF;
    }

    /// Its state, as [`Message::Status`] reports it.
    pub fn status(&self) -> Status {
        let mut flags = 0;
        if self.held {
            flags |= Status::HELD;
        }
        if self.stopped {
            flags |= Status::STOPPED;
        }
        if self.pace < Pace::FULL {
            flags |= Status::SLOWED;
        }
        if self.starved {
            flags |= Status::STARVED;
        }
        if self.lost {
            flags |= Status::LOST;
        }
        let mut depth = self.queue.len();
        if let Some(t) = &self.tracking {
            flags |= Status::TRACKING;
            if t.settled() {
                flags |= Status::SETTLED;
            }
            depth = t.waiting();
        }
        Status {
            ticks: self.now,
            active: self.active,
            depth: u8::try_from(depth).unwrap_or(u8::MAX),
            flags,
            executed: self.executed,
            fold: self.fold,
            duties: self.duties.iter().copied().collect(),
            late: self.late,
            before: self.before,
        }
    }

    /// Carries out one host message; replies and faults go to `reply`.
    pub fn handle(&mut self, msg: &Message, reply: &mut impl FnMut(Message)) {
        let fault = |code, segment, detail| {
            Message::Fault(Fault {
                code,
                segment,
                detail,
            })
        };
        self.heard();
        match msg {
            Message::Identify => reply(Message::Identity(self.identity())),
            Message::GetClock => reply(Message::Clock(self.wall)),
            Message::GetStatus => reply(Message::Status(self.status())),
            Message::Configure(c) => {
                let out = self.outputs.get_mut(usize::from(c.output));
                match (out, E::calibration(c)) {
                    (Some(o), Ok(cal)) => {
                        o.cal = Some(cal);
                        o.home = c.home;
                        o.ramp = ramp_ticks::<E>(c, self.tick_hz);
                        o.vmax = E::q16(c.max_velocity).map_or(FREE, |v| speed(v, self.tick_hz));
                        let hz = u64::from(self.tick_hz);
                        o.amax = E::q16(c.max_acceleration)
                            .map_or(FREE, |a| a.saturating_mul(65536) / (hz * hz).max(1));
                        o.limits = E::limits(c);
                        // Driven to its home from the next tick rather
                        // than left limp until the first segment; one
                        // already driven stays where it is.
                        if o.pos.is_none() {
                            o.pos = Some(c.home);
                        }
                        self.configured();
                    }
                    _ => reply(fault(FaultCode::BadSegment, 0, u32::from(c.output))),
                }
            }
            Message::Track(t) => match self.take_track(t) {
                Ok(false) => {}
                Ok(true) => {
                    self.took_late(t.id);
                    reply(fault(FaultCode::LateSegment, t.id, self.wall));
                }
                Err((code, detail)) => reply(fault(code, t.id, detail)),
            },
            Message::Segment(_) if self.tracking.is_some() => {
                // Tracking: segments wait for a Stop.
                if let Message::Segment(part) = msg {
                    reply(fault(FaultCode::BadSegment, part.id, 0));
                }
            }
            Message::Segment(part) => {
                // A segment interrupted by another is refused whole.
                if let Some(q) = self.staged.take_if(|q| !continues(q, part)) {
                    reply(fault(FaultCode::BadSegment, q.id, 0));
                }
                let s = match self.assemble(part) {
                    Ok(Some(s)) => s,
                    // More of it to come.
                    Ok(None) => return,
                    Err(code) => {
                        reply(fault(code, part.id, 0));
                        return;
                    }
                };
                let (start, id) = (s.start, s.id);
                let coasted = self.queue.back().is_some_and(|q| q.coasts);
                if let Err(code) = self.queue_segment(s) {
                    let detail = if code == FaultCode::QueueFull {
                        Q as u32
                    } else {
                        0
                    };
                    reply(fault(code, id, detail));
                } else if start < self.now {
                    // Run whole from its start: the motion clock goes back
                    // to it. The outputs hold where the last segment left
                    // them, which is where this one starts.
                    self.shifts.late = self.shifts.late.saturating_add(self.now - start);
                    self.now = start;
                    self.frac = 0;
                    if !self.lost {
                        self.starved = false;
                        self.glide = None;
                        if self.queue.back().is_some_and(|q| q.linear) {
                            // It starts moving: from rest, each output
                            // along a smoothstep. (Every other shape
                            // starts at rest.)
                            self.pace = 0;
                            self.speed_up();
                        }
                    }
                    self.took_late(id);
                    reply(fault(FaultCode::LateSegment, id, self.wall));
                } else if self.starved {
                    // Taken in an underrun. The host hears when of the
                    // first (the host's run of the executor, which may
                    // have taken it before the slowing began, must not)
                    // and of the one that starts the speeding up again,
                    // which only a take at rest does: when one taken
                    // while slowing came makes no difference.
                    let rest = self.glide.is_some_and(|g| !g.up && g.done());
                    let resumes = rest && self.can_resume();
                    if resumes {
                        self.starved = false;
                        self.speed_up();
                    }
                    if resumes || !self.told {
                        self.told = true;
                        self.took_late(id);
                        reply(fault(FaultCode::LateSegment, id, self.wall));
                    }
                } else if !coasted
                    && self.queue.back().is_some_and(|q| q.coasts)
                    && self.queued_left() <= self.zone
                {
                    // It makes the queue end moving, already within a
                    // slowing's reach: the slowing starts at the next
                    // tick, so when it came matters too. (Taken after one
                    // that did, or with the end further off, it does not.)
                    self.took_late(id);
                    reply(fault(FaultCode::LateSegment, id, self.wall));
                }
            }
            Message::Hold => self.held = true,
            Message::Resume => self.held = false,
            Message::Pace(p) => {
                if p.ticks == 0 || p.to > Pace::FULL {
                    reply(fault(FaultCode::BadMessage, 0, p.to));
                } else {
                    if p.at < self.wall {
                        // Late: it starts now, and the host hears when.
                        self.took_late(0);
                        reply(fault(FaultCode::LateSegment, 0, self.wall));
                    }
                    // Begun at its tick, so that when it came before then
                    // makes no difference.
                    self.pending = Some(*p);
                }
            }
            Message::Stop(action) => self.stop(*action),
            Message::Guard(g) => {
                self.deadline = u32::from(g.deadline_ms).saturating_mul(self.tick_hz) / 1000;
                self.safe = g.safe;
            }
            Message::Report(ms) => {
                let ticks = u32::from(*ms).saturating_mul(self.tick_hz) / 1000;
                // At most one a tick; none for 0.
                self.report_every = if *ms == 0 { 0 } else { ticks.max(1) };
            }
            // The MCU's own messages mean nothing to it.
            Message::Identity(_) | Message::Clock(_) | Message::Status(_) | Message::Fault(_) => {
                reply(fault(FaultCode::BadMessage, 0, 0));
            }
        }
    }

    /// Takes a target: to wait for its tick (starting the tracking from
    /// where the outputs are), or at once if that has passed (`Ok(true)`).
    fn take_track(&mut self, t: &Track) -> Result<bool, (FaultCode, u32)> {
        let no = (FaultCode::BadTarget, 255);
        if !self.queue.is_empty() || t.id == 0 {
            return Err(no);
        }
        let tracking = match &mut self.tracking {
            Some(tr) => tr,
            none => {
                let outputs: [Option<Option<E::Limits>>; O] = core::array::from_fn(|o| {
                    let x = self.outputs.get(o)?;
                    x.cal.as_ref().map(|_| x.limits)
                });
                let at: [Word; O] = core::array::from_fn(|o| {
                    self.outputs
                        .get(o)
                        .map_or(Word::ZERO, |x| x.pos.unwrap_or(x.home))
                });
                let tr = E::Tracker::<O>::start(&outputs, self.tick_hz, &at)
                    .map_err(|o| (FaultCode::BadTarget, u32::from(o)))?;
                self.stopped = false;
                none.insert(tr)
            }
        };
        tracking.take(t, self.wall)
    }

    /// Remembers a message taken late, for every status to repeat.
    fn took_late(&mut self, segment: u16) {
        let count = self.late.map_or(1, |l| l.count.wrapping_add(1));
        self.before = self.late;
        self.late = Some(LateTake {
            count,
            segment,
            wall: self.wall,
        });
    }

    /// A segment's part taken: the whole segment once its last part has
    /// come (`None` until then). A part that continues none staged is
    /// refused.
    fn assemble(&mut self, part: &Segment) -> Result<Option<Queued<O>>, FaultCode> {
        let mut q = match self.staged.take() {
            Some(q) => q,
            None if part.continued => return Err(FaultCode::BadSegment),
            None => Queued {
                id: part.id,
                start: part.start,
                duration: part.duration,
                targets: Vec::new(),
                linear: false,
                coasts: false,
            },
        };
        for t in &part.targets {
            let mut t = *t;
            if t.shape == Shape::Dwell {
                t.from = t.to;
            }
            q.targets.push(t).map_err(|_| FaultCode::BadSegment)?;
        }
        if part.more {
            self.staged = Some(q);
            return Ok(None);
        }
        Ok(Some(q))
    }

    /// Queues `q` after checking it whole: every output calibrated and
    /// moved once, every shape one the engine executes, and the outputs
    /// all path pieces (linear or Hermite) or none (a dwell is either).
    fn queue_segment(&mut self, mut q: Queued<O>) -> Result<(), FaultCode> {
        if q.duration == 0 || q.targets.is_empty() {
            return Err(FaultCode::BadSegment);
        }
        // After the last queued one, and only outputs that are calibrated.
        if self.queue.back().is_some_and(|b| q.start < b.end_tick()) {
            return Err(FaultCode::BadSegment);
        }
        let clock = E::clock(q.duration, self.tick_hz)?;
        let (mut pieces, mut shaped) = (0, 0);
        // A shape is built once for the outputs after each other along it.
        let mut last: Option<(Shape, E::Plan)> = None;
        for t in &q.targets {
            let ok = self
                .outputs
                .get(usize::from(t.output))
                .is_some_and(|o| o.cal.is_some());
            if !ok || q.targets.iter().filter(|u| u.output == t.output).count() > 1 {
                return Err(FaultCode::BadSegment);
            }
            match &last {
                Some((shape, p)) if *shape == t.shape => E::fits(p, t, &clock)?,
                _ => {
                    let p = E::plan(t, &clock)?;
                    E::fits(&p, t, &clock)?;
                    last = Some((t.shape, p));
                }
            }
            match t.shape {
                Shape::Dwell => {}
                Shape::Linear | Shape::Hermite { .. } => pieces += 1,
                _ => shaped += 1,
            }
        }
        if pieces > 0 && shaped > 0 {
            return Err(FaultCode::BadSegment);
        }
        if self.queue.is_full() {
            return Err(FaultCode::QueueFull);
        }
        q.linear = pieces > 0;
        q.coasts = q.linear
            && q.targets.iter().any(|t| match t.shape {
                Shape::Hermite { end, .. } => E::q16_position(end) != 0,
                _ => t.from != t.to,
            });
        self.stopped = false;
        if self.queue.is_empty() {
            self.speeds_known = false;
            self.front = None;
        }
        self.queue.push_back(q).map_err(|_| FaultCode::QueueFull)
    }

    fn stop(&mut self, action: OnStop) {
        self.queue.clear();
        self.front = None;
        self.staged = None;
        self.tracking = None;
        self.speeds_known = false;
        self.prev_end = 0;
        self.held = false;
        self.pace = Pace::FULL;
        self.base = Pace::FULL;
        self.glide = None;
        self.ramp = None;
        self.pending = None;
        self.frac = 0;
        self.starved = false;
        self.lost = false;
        self.stopped = true;
        self.active = Status::IDLE;
        match action {
            OnStop::Hold => {}
            OnStop::Off => self.outputs.iter_mut().for_each(|o| o.pos = None),
            OnStop::Home => {
                let targets: Vec<Target, O> = self
                    .outputs
                    .iter()
                    .enumerate()
                    .filter_map(|(i, o)| {
                        o.pos.map(|p| Target {
                            output: i as u8,
                            shape: Shape::Sine,
                            from: p,
                            to: o.home,
                        })
                    })
                    .collect();
                if targets.is_empty() {
                    return;
                }
                let home = Queued {
                    id: Status::IDLE,
                    start: self.now,
                    duration: self.tick_hz.saturating_mul(HOME_SECONDS),
                    targets,
                    linear: false,
                    coasts: false,
                };
                // It cannot fail for outputs already driven but a home
                // outside their range; those then hold.
                let _ = self.queue_segment(home);
                self.stopped = true;
            }
        }
    }

    /// One servo tick: every output set for the motion clock's present
    /// tick, then the clock advanced (unless held). The duties set come
    /// back. `servos` are the `O` outputs' servos, in order: exactly as
    /// many as the executor has outputs (a slice of fewer once left an
    /// output undriven without a word).
    ///
    /// ```
    /// use servoease::PwmServo;
    /// use servoease::onboard::{Executor, F32Engine, RecordingPwm};
    /// let mut ex = Executor::<F32Engine, 8, 2>::new(1000);
    /// let servo = || PwmServo::new(RecordingPwm(0), 500, 2500);
    /// let mut servos = [servo()?, servo()?];
    /// // Nothing configured yet: both outputs undriven, duty 0.
    /// assert_eq!(ex.tick(&mut servos), Ok([0, 0]));
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// ```compile_fail
    /// # use servoease::PwmServo;
    /// # use servoease::onboard::{Executor, F32Engine, RecordingPwm};
    /// let mut ex = Executor::<F32Engine, 8, 2>::new(1000);
    /// let mut one = [PwmServo::new(RecordingPwm(0), 500, 2500)?];
    /// let _ = ex.tick(&mut one); // two outputs, one servo: does not compile
    /// # Ok::<(), servoease::Error>(())
    /// ```
    ///
    /// # Errors
    /// The first PWM error; the tick is then not counted.
    pub fn tick<P: SetDutyCycle>(
        &mut self,
        servos: &mut [PwmServo<P>; O],
    ) -> Result<[u16; O], P::Error> {
        let now = self.now;
        // Segments that have ended leave their end positions.
        let mut popped = false;
        while let Some(q) = self.queue.front() {
            if now < q.end_tick() {
                break;
            }
            for t in &q.targets {
                if let Some(out) = self.outputs.get_mut(usize::from(t.output)) {
                    out.pos = Some(t.to);
                }
            }
            // What a glide by the pace looks back to (one evaluation a
            // linear segment).
            self.prev = velocities::<E, O>(q);
            self.prev_len = q.duration;
            self.prev_end = q.end_tick();
            self.started = true;
            self.queue.pop_front();
            self.front = None;
            popped = true;
        }
        if popped {
            self.speeds_known = false;
        }
        self.active = Status::IDLE;
        let mut duties = [0u16; O];
        // Outputs 0 to `done` driven already (a front in output order).
        let mut done = 0;
        if let Some(q) = self.queue.front()
            && now >= q.start
        {
            let front = match &mut self.front {
                Some(f) => f,
                none => {
                    let f = none.insert(Front {
                        clock: None,
                        plans: Vec::new(),
                        same: [false; O],
                        in_order: false,
                    });
                    build(f, q, self.tick_hz);
                    f
                }
            };
            if let Some(clock) = &front.clock {
                let t = E::time(clock, now - q.start, self.frac as u16);
                // Each shape evaluated once: an output along the same
                // shape as the one before it takes its progress.
                let mut last = None;
                if front.in_order {
                    // Output k is the front's k-th: each driven as its
                    // position is worked out, in one pass.
                    let each = front.plans.iter().zip(&front.same);
                    let outs = self.outputs.iter_mut().zip(servos.iter_mut());
                    for (((plan, &same), (out, servo)), d) in each.zip(outs).zip(&mut duties) {
                        let s = match last {
                            Some(s) if same => s,
                            _ => E::progress(plan, t),
                        };
                        last = Some(s);
                        let p = E::place(plan, s);
                        out.pos = Some(p);
                        match &out.cal {
                            Some(cal) => *d = servo.drive_us(E::pulse(cal, p))?,
                            None => servo.off()?,
                        }
                        done += 1;
                    }
                } else {
                    let each = q.targets.iter().zip(&front.plans).zip(&front.same);
                    for ((tg, plan), &same) in each {
                        let s = match last {
                            Some(s) if same => s,
                            _ => E::progress(plan, t),
                        };
                        last = Some(s);
                        if let Some(out) = self.outputs.get_mut(usize::from(tg.output)) {
                            out.pos = Some(E::place(plan, s));
                        }
                    }
                }
            }
            self.active = q.id;
            self.started = true;
        }
        if self.tracking.is_some() {
            self.track_tick();
        }
        let (d_rest, o_rest, s_rest) = (
            duties.get_mut(done..).unwrap_or_default(),
            self.outputs.get(done..).unwrap_or_default(),
            servos.get_mut(done..).unwrap_or_default(),
        );
        for ((d, out), servo) in d_rest.iter_mut().zip(o_rest).zip(s_rest) {
            match (&out.cal, out.pos) {
                (Some(cal), Some(p)) => *d = servo.drive_us(E::pulse(cal, p))?,
                _ => servo.off()?,
            }
        }
        self.duties = duties;
        if self.started {
            self.executed = self.executed.wrapping_add(1);
            self.fold = fold_tick(self.fold, &duties);
        }
        self.wall = self.wall.wrapping_add(1);
        self.guard();
        if !self.held {
            if self.starved && self.pace == 0 {
                self.shifts.at_rest = self.shifts.at_rest.saturating_add(1);
            }
            self.advance();
        }
        Ok(duties)
    }

    /// A tick of tracking: the targets whose tick has come, then one step
    /// of the tracker. Not inlined: a replan's temporaries (some KiB) stay
    /// out of every tick's frame.
    #[inline(never)]
    fn track_tick(&mut self) {
        let Some(tr) = self.tracking.as_mut() else {
            return;
        };
        tr.due(self.wall);
        let pos = tr.step();
        for (out, &p) in self.outputs.iter_mut().zip(&pos) {
            if out.cal.is_some() && out.limits.is_some() {
                out.pos = Some(p);
            }
        }
        self.active = tr.applied();
        self.started |= self.active != Status::IDLE;
    }

    /// Whether the front segment is a linear one under way (its outputs
    /// move at [`Executor::speeds`] times the pace).
    fn linear_front(&self) -> bool {
        self.queue
            .front()
            .is_some_and(|q| q.linear && self.now >= q.start)
    }

    /// [`Executor::speeds`] of the present front, and its ends'
    /// accelerations ([`Executor::least`]), worked out once. An end counts
    /// where its neighbour is known the same way to the host's run of the
    /// executor: the segment before, the one after if the glide's
    /// [`Glide::horizon`] includes it.
    fn front_speeds(&mut self) {
        if self.speeds_known {
            return;
        }
        self.speeds = [0; O];
        self.least = [0; O];
        self.most = [0; O];
        self.speeds_known = true;
        let Some(q) = self.queue.front() else {
            return;
        };
        if !q.linear {
            return;
        }
        let v = velocities::<E, O>(q);
        let horizon = self.glide.map_or(0, |g| g.horizon);
        let before = (self.prev_end != 0 && self.prev_end == q.start).then_some(self.prev);
        let after = self
            .queue
            .get(1)
            .filter(|n| n.start == q.end_tick() && n.end_tick() <= horizon)
            .map(|n| (velocities::<E, O>(n), n.duration));
        for (o, &vo) in v.iter().enumerate() {
            let sign = vo.signum();
            let start = before
                .as_ref()
                .and_then(|b| b.get(o))
                .map(|&b| sign * bend(b, vo, self.prev_len, q.duration));
            let end = after
                .as_ref()
                .and_then(|(w, d)| w.get(o).map(|&w| sign * bend(vo, w, q.duration, *d)));
            let (lo, hi) = match (start, end) {
                (Some(a), Some(b)) => (a.min(b), a.max(b)),
                (Some(a), None) | (None, Some(a)) => (a, a),
                (None, None) => (0, 0),
            };
            if let (Some(s), Some(l), Some(m)) = (
                self.speeds.get_mut(o),
                self.least.get_mut(o),
                self.most.get_mut(o),
            ) {
                *s = vo.unsigned_abs();
                *l = lo;
                *m = hi;
            }
        }
    }

    /// How far the glide goes this tick, in its steps ([`STEP`] a tick at
    /// most, a 64th of that at least). A glide by the pace on a linear
    /// front changes every output's velocity by its velocity times the
    /// pace's change, on top of the plan's own acceleration at the pace:
    /// it goes no faster than keeps each output within its
    /// `max_acceleration` against the front's ends ([`Executor::least`]),
    /// so that it waits while the plan itself brakes (or, speeding up
    /// again, speeds up) at its limit. A slowing that could then no longer
    /// come to rest within its [`Glide::horizon`] goes at its full rate.
    fn glide_step(&mut self) -> u32 {
        let Some(g) = self.glide else {
            return STEP;
        };
        if g.done() || !self.linear_front() {
            return STEP;
        }
        self.front_speeds();
        if g.by_speed {
            return STEP;
        }
        let to = if g.up { self.base } else { 0 };
        let x = g.x();
        // The pace's change a tick at full rate, times 65536·len.
        let slope = (u64::from(g.pace.abs_diff(to)) * 6 * x * (65536 - x)) >> 16;
        if slope == 0 || (!g.up && self.must_go(&g)) {
            return STEP;
        }
        let pace = i64::from(self.pace);
        let mut allowed = u64::MAX;
        let each = self.speeds.iter().zip(&self.least).zip(&self.most);
        for (((&v, &lo), &hi), out) in each.zip(&self.outputs) {
            if v == 0 || out.amax == FREE {
                continue;
            }
            // a·65536 ± (the plan's own)·pace, against 256·v a unit of
            // pace a tick.
            let own = if g.up { -hi } else { lo };
            let a = out.amax.min(1 << 40) as i64;
            let room = (a * 65536 + own * pace).max(0).unsigned_abs();
            allowed = allowed.min(room / v.saturating_mul(256));
        }
        let step = allowed.saturating_mul(u64::from(STEP) * 65536 * u64::from(g.len)) / slope;
        step.clamp(u64::from(STEP / 64), u64::from(STEP)) as u32
    }

    /// Whether slowing `g` on at its full rate only just comes to rest
    /// (4 ticks) short of its horizon: the pace `P·(1 − S(x))` moves the
    /// motion clock `len·P·(1/2 − x + x³ − x⁴/2)` ticks more.
    fn must_go(&self, g: &Glide<O>) -> bool {
        let x = g.x() as i64;
        let x3 = (((x * x) >> 16) * x) >> 16;
        let x4 = (x3 * x) >> 16;
        let f = (32768 - x + x3 - x4 / 2).max(0).unsigned_abs();
        let more = (u64::from(g.len) * u64::from(g.pace) * f) >> 16;
        let clock = (u64::from(self.now) << 16) | u64::from(self.frac);
        clock + more + (4 << 16) >= u64::from(g.horizon) << 16
    }

    /// The greatest speed each output has in a linear segment of the
    /// queue (the front's included), at full pace; and whether every
    /// linear segment that moves moves the outputs in the same proportion
    /// (one straight line, forwards or back: a single output, a straight
    /// path, a phase-synchronized move), to a 128th and a few 1/65536ths.
    fn scan(&mut self) -> ([u64; O], bool) {
        self.front_speeds();
        let mut last: [i64; O] = core::array::from_fn(|o| {
            self.outputs
                .get(o)
                .and_then(|x| x.pos)
                .map_or(0, E::q16_position)
        });
        // The front's own start, for its direction.
        if let Some(q) = self.queue.front() {
            for t in &q.targets {
                if let Some(l) = last.get_mut(usize::from(t.output)) {
                    *l = E::q16_position(t.from);
                }
            }
        }
        let (mut fastest, mut along) = (self.speeds, true);
        let mut line: Option<[i64; O]> = None;
        for (k, q) in self.queue.iter().enumerate() {
            let mut d = [0i64; O];
            for (o, e) in q.targets.iter().map(|t| (usize::from(t.output), t.to)) {
                let (Some(l), Some(f), Some(x)) =
                    (last.get_mut(o), fastest.get_mut(o), d.get_mut(o))
                else {
                    continue;
                };
                let e = E::q16_position(e);
                *x = e - *l;
                if k > 0 && q.linear {
                    *f = (*f).max(speed(l.abs_diff(e), q.duration));
                }
                *l = e;
            }
            if !q.linear || d.iter().all(|&x| x == 0) {
                continue;
            }
            match &line {
                None => line = Some(d),
                Some(r) => along &= parallel(r, &d),
            }
        }
        (fastest, along)
    }

    /// Output `o`'s speed now: its own on a linear segment under way,
    /// else its bound, else its greatest.
    fn speed_now(&self, o: usize) -> u64 {
        let own = self.speeds.get(o).copied().unwrap_or(0);
        if own > 0 && self.linear_front() {
            return scale(own, u64::from(self.pace));
        }
        match self.glide.map_or(FREE, |g| g.bound(o)) {
            FREE => self.outputs.get(o).map_or(FREE, |x| x.vmax),
            b => b,
        }
    }

    /// The pace for this tick: the host's, or less along the glide.
    fn glided(&mut self) -> u32 {
        let Some(g) = self.glide else {
            return self.base;
        };
        self.front_speeds();
        let mut s = FREE;
        if g.by_speed && self.linear_front() {
            for (o, &v) in self.speeds.iter().enumerate() {
                let b = g.bound(o);
                if v > 0 && b != FREE {
                    s = s.min(b.saturating_mul(65536) / v);
                }
            }
        }
        if s == FREE {
            s = g.pace(self.base);
        }
        s.min(u64::from(self.base)) as u32
    }

    /// Slowing to rest: each output from the fastest it goes, now or in
    /// the queue at the pace now (an output slow now, along a plan that
    /// speeds up, must not hold the others to its speed); by each
    /// output's speed where the queue moves them in proportion, else by
    /// the pace alone (outputs out of proportion, as on a curve, cannot
    /// all follow their own smoothstep on one clock: by their speeds, the
    /// pace would rise and fall with their changing ratio), waiting while
    /// the plan itself brakes at its limit ([`Executor::glide_step`]).
    fn slow_down(&mut self) {
        let (fastest, by_speed) = self.scan();
        let pace = u64::from(self.pace);
        let from = core::array::from_fn(|o| {
            let now = self.speed_now(o);
            match fastest.get(o) {
                Some(&f) if now != FREE => now.max(scale(f, pace)),
                _ => now,
            }
        });
        self.glide = Some(Glide {
            k: 0,
            len: self.brake,
            from,
            to: [0; O],
            pace: self.pace,
            up: false,
            by_speed,
            horizon: self.queue_end(),
        });
        self.speeds_known = false;
    }

    /// The speed each output of a linear front under way has at the
    /// host's pace; [`FREE`] for the others (they start from rest, as the
    /// plan has them, or are not bounded).
    fn front_targets(&mut self) -> [u64; O] {
        self.front_speeds();
        let (base, linear) = (u64::from(self.base), self.linear_front());
        core::array::from_fn(|o| match self.speeds.get(o) {
            Some(&v) if linear && v > 0 => scale(v, base),
            _ => FREE,
        })
    }

    /// Speeding up to the host's pace: each output from its bound (rest
    /// if none) to its speed on the front at that pace (on to faster
    /// pieces after, [`Executor::sped_up`]). Only what is under way counts,
    /// not what else is queued: when the rest came must not matter.
    /// The glide's way (by speed or by pace) is the slowing's before it,
    /// decided where the queue was the same for the host's run of the
    /// executor (a segment taken late, which the host hears of, decides
    /// its own).
    fn speed_up(&mut self) {
        let from: [u64; O] = core::array::from_fn(|o| self.glide.map_or(0, |g| g.bound(o)));
        let by_speed = match self.glide {
            Some(g) => g.by_speed,
            None => self.scan().1,
        };
        let to = self.front_targets();
        self.glide = Some(Glide {
            k: 0,
            len: self.brake,
            from,
            to,
            pace: self.pace,
            up: true,
            by_speed,
            // The front's end: what else is queued at the rest must not
            // matter.
            horizon: self.queue.front().map_or(self.now, Queued::end_tick),
        });
        self.speeds_known = false;
    }

    /// A speeding up at its end: done, unless the front now moves an
    /// output faster than it went to; then on to that, from there.
    fn sped_up(&mut self) {
        let Some(g) = self.glide else {
            return;
        };
        let now = self.front_targets();
        let to: [u64; O] = core::array::from_fn(|o| match (g.to.get(o), now.get(o)) {
            (Some(&t), Some(&v)) if t != FREE && v != FREE => t.max(v),
            (Some(&t), _) => t,
            _ => FREE,
        });
        self.glide = (g.by_speed && to != g.to).then_some(Glide {
            k: 0,
            len: self.brake,
            from: g.to,
            to,
            pace: self.pace,
            up: true,
            by_speed: true,
            horizon: g.horizon,
        });
    }

    /// The tick the queue ends at (the motion clock if empty).
    fn queue_end(&self) -> u32 {
        self.queue.back().map_or(self.now, Queued::end_tick)
    }

    /// 1/65536ths of a tick from the motion clock to the end of the queue
    /// (0 if none is queued).
    fn queued_left(&self) -> u64 {
        let Some(back) = self.queue.back() else {
            return 0;
        };
        let end = u64::from(back.end_tick()) << 16;
        end.saturating_sub((u64::from(self.now) << 16) | u64::from(self.frac))
    }

    /// Whether a queue that ends moving is long enough to speed up (which
    /// moves the motion clock some `(len + 1)/2` ticks at a constant
    /// speed) before it must slow down again ([`Executor::zone`]), or as
    /// full as it gets (the tool keeps two places free): nothing more can
    /// come before it moves on.
    fn can_resume(&self) -> bool {
        let up = (u64::from(self.brake) + 1) << 15;
        !self.queue.back().is_some_and(|q| q.coasts)
            || self.queued_left() > self.zone + up
            || self.queue.len() + 2 >= self.capacity
    }

    /// The MCU's own changes of speed, each tick: once the host has been
    /// silent past the guard's deadline with motion queued, a slowing to
    /// rest, then the safe state; and, when the queued motion ends moving
    /// and its end is no further than a slowing can move the motion clock
    /// ([`Executor::zone`]: at most one tick a tick over
    /// [`Executor::ramp_len`]), that slowing (an underrun), so that it
    /// comes to rest within the limits short of the end instead of
    /// stopping dead there. (Only the queue's length decides: the host's
    /// run of the executor, which may have taken a segment sooner than the
    /// MCU, slows at the same tick.)
    fn guard(&mut self) {
        if let Some(tr) = self.tracking.as_mut() {
            // Tracking: a lost host brings every output to rest (as a
            // target would), then the safe state.
            if self.lost {
                if tr.settled() {
                    self.stop(self.safe);
                }
                return;
            }
            let silent = self.wall.wrapping_sub(self.heard);
            if self.armed && self.deadline > 0 && silent > self.deadline {
                self.lost = true;
                self.armed = false;
                tr.halt();
            }
            return;
        }
        if self.lost {
            let rest = self.pace == 0 && self.glide.is_some_and(|g| !g.up && g.done());
            if self.held || rest || self.queue.is_empty() {
                self.stop(self.safe);
            }
            return;
        }
        let silent = self.wall.wrapping_sub(self.heard);
        if self.armed && self.deadline > 0 && silent > self.deadline && !self.queue.is_empty() {
            self.lost = true;
            self.armed = false;
            if self.glide.is_none_or(|g| g.up) {
                self.slow_down();
            }
            self.starved = false;
            return;
        }
        if self.starved {
            // At rest: once, whether what came while slowing is enough to
            // go on (then a take at rest decides).
            if !self.rest_checked && self.glide.is_some_and(|g| !g.up && g.done()) {
                self.rest_checked = true;
                if self.can_resume() {
                    self.starved = false;
                    self.speed_up();
                }
            }
            return;
        }
        // The common cases: a queue that ends at rest, one comparison.
        if self.held
            || !self.queue.back().is_some_and(|q| q.coasts)
            || self.queued_left() > self.zone
        {
            return;
        }
        self.starved = true;
        self.told = false;
        self.rest_checked = false;
        self.shifts.underruns = self.shifts.underruns.saturating_add(1);
        self.slow_down();
    }
}

// The RAM table in [`Executor`]'s docs, held to the truth wherever the
// core is built for a Cortex-M (both firmwares, in the test command).
#[cfg(all(target_arch = "arm", target_os = "none"))]
const fn as_documented(size: usize, table: usize) {
    assert!(
        size == table,
        "the RAM table in Executor's docs is out of date"
    );
}
#[cfg(all(target_arch = "arm", target_os = "none"))]
const _: () = {
    use super::F32Engine;
    use core::mem::size_of;
    as_documented(size_of::<Executor<F32Engine, 16, 2>>(), 3272);
    as_documented(size_of::<Executor<F32Engine, 16, 8>>(), 8968);
};
#[cfg(all(target_arch = "arm", target_os = "none", feature = "fixed"))]
const _: () = {
    use super::FixedEngine;
    use core::mem::size_of;
    as_documented(size_of::<Executor<FixedEngine, 16, 2>>(), 1816);
    as_documented(size_of::<Executor<FixedEngine, 16, 8>>(), 5768);
};
