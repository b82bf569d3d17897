//! `servoease ros`: the motion file's axes as a ROS 2 node on rmw_zenoh,
//! with no ROS install: plain Zenoh on the wire, in rmw_zenoh's key
//! expressions, liveliness tokens and attachments, CDR payloads.
//!
//! The node publishes `/joint_states` and takes `~/joint_trajectory`.
//! A trajectory is played as joint_trajectory_controller plays it
//! ([`trajectory`]), a tick at a time, as targets of the tracker the
//! axes follow (`follow`'s tick loop): what the servos get stays within
//! each axis's limits whatever the trajectory asks.

pub mod keys;
pub mod msgs;
pub mod trajectory;

use crate::follow::{self, Sent, input::Event, input::Line};
use crate::motion::Motion;
use crate::stream::{Outcome, StreamError};
use anyhow::{Context, Result, anyhow};
use keys::{Kind, NodeName};
use msgs::types;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait as _;

/// rmw_zenoh's router, where a session connects unless told otherwise.
pub const DEFAULT_ROUTER: &str = "tcp/localhost:7447";

/// How the node runs.
#[derive(Debug, Clone)]
pub struct Options {
    /// Node name.
    pub name: String,
    /// Node namespace (`/`, or `/arm`).
    pub namespace: String,
    /// ROS domain.
    pub domain: u32,
    /// Endpoints to connect to (none given: [`DEFAULT_ROUTER`]).
    pub connect: Vec<String>,
    /// Endpoints to listen on (none: no port opened).
    pub listen: Vec<String>,
    /// A Zenoh session config (JSON5), as rmw_zenoh's
    /// `ZENOH_SESSION_CONFIG_URI`.
    pub zenoh_config: Option<PathBuf>,
    /// `/joint_states` per second.
    pub state_rate: f64,
    /// The stream: where, servo rate, verify, log, on-stop, pacing.
    pub follow: follow::Options,
}

/// What the node saw, for the summary.
#[derive(Debug, Default)]
pub struct Counts {
    /// `/joint_states` published.
    pub states: AtomicU64,
    /// Trajectories taken.
    pub trajectories: AtomicU64,
    /// Messages dropped: not CDR of their type, or refused (NaN, unknown
    /// joints), each said on standard error.
    pub dropped: AtomicU64,
}

impl std::fmt::Display for Counts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ros: {} joint states published, {} trajectories taken, {} messages dropped",
            self.states.load(Ordering::Relaxed),
            self.trajectories.load(Ordering::Relaxed),
            self.dropped.load(Ordering::Relaxed)
        )
    }
}

/// The Zenoh session's config: the file's (or rmw_zenoh's defaults: peer
/// mode, no multicast scouting), then `--connect` and `--listen`.
///
/// # Errors
/// A config file that cannot be read, or an endpoint Zenoh refuses.
pub fn config(opts: &Options) -> Result<zenoh::Config> {
    let mut c = match &opts.zenoh_config {
        Some(p) => zenoh::Config::from_file(p)
            .map_err(|e| anyhow!("--zenoh-config {}: {e}", p.display()))?,
        None => {
            let mut c = zenoh::Config::default();
            set(&mut c, "mode", "\"peer\"")?;
            set(&mut c, "scouting/multicast/enabled", "false")?;
            c
        }
    };
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    if !opts.connect.is_empty() || opts.zenoh_config.is_none() {
        let connect = if opts.connect.is_empty() {
            vec![DEFAULT_ROUTER.to_string()]
        } else {
            opts.connect.clone()
        };
        set(&mut c, "connect/endpoints", &json(&connect))
            .with_context(|| format!("--connect {}", connect.join(" ")))?;
    }
    if !opts.listen.is_empty() || opts.zenoh_config.is_none() {
        set(&mut c, "listen/endpoints", &json(&opts.listen))
            .with_context(|| format!("--listen {}", opts.listen.join(" ")))?;
    }
    Ok(c)
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<()> {
    c.insert_json5(key, value).map_err(|e| anyhow!("{e}"))
}

/// A publisher with its attachment's sequence and GID.
struct Pub {
    publisher: zenoh::pubsub::Publisher<'static>,
    gid: [u8; 16],
    seq: i64,
}

impl Pub {
    fn put(&mut self, payload: Vec<u8>) -> Result<()> {
        self.seq += 1;
        let now = msgs::Time::now().as_nanos();
        self.publisher
            .put(payload)
            .attachment(keys::attachment(self.seq, now, &self.gid))
            .wait()
            .map_err(|e| anyhow!("publishing: {e}"))
    }
}

fn encode<T: serde::Serialize>(msg: &T) -> Result<Vec<u8>> {
    msgs::encode(msg).map_err(|e| anyhow!("CDR: {e}"))
}

use msgs::decode;

/// The node, its graph entries declared.
struct Node {
    session: zenoh::Session,
    name: NodeName,
    tokens: Vec<zenoh::liveliness::LivelinessToken>,
    next_id: u32,
}

impl Node {
    fn token(&mut self, key: String) -> Result<String> {
        let t = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| anyhow!("declaring the liveliness token {key}: {e}"))?;
        self.tokens.push(t);
        Ok(key)
    }

    fn entity(
        &mut self,
        kind: Kind,
        topic: &str,
        (ty, hash): (&str, &str),
        qos: &str,
    ) -> Result<String> {
        self.next_id += 1;
        let key = self
            .name
            .entity_token(self.next_id, kind, topic, ty, hash, qos);
        self.token(key)
    }

    fn publisher(&mut self, topic: &str, ty: (&str, &str)) -> Result<Pub> {
        let token = self.entity(Kind::Publisher, topic, ty, &keys::qos(false, 10))?;
        let key = keys::data_key(self.name.domain, topic, ty.0, ty.1);
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .wait()
            .map_err(|e| anyhow!("declaring the publisher {key}: {e}"))?;
        Ok(Pub {
            publisher,
            gid: keys::gid(&token),
            seq: 0,
        })
    }
}

/// Each axis's SI-to-axis factor, and its name.
fn axes(m: &Motion) -> (Vec<String>, Vec<f64>) {
    (
        m.axes.iter().map(|a| a.name.clone()).collect(),
        m.axes.iter().map(|a| a.unit.per_si()).collect(),
    )
}

/// Runs the node until `interrupts` (Ctrl-C): streams `m`'s axes as
/// `follow` does, taking the trajectories that come.
///
/// # Errors
/// Usage errors (the outer `Result`): a Zenoh config or endpoint refused,
/// a session that cannot open; the stream's own errors inside, with the
/// node's counts.
pub fn run(
    m: &Motion,
    opts: &Options,
    interrupts: &AtomicU32,
) -> Result<(Result<Outcome, StreamError>, Arc<Counts>)> {
    follow::limits(m)?;
    if m.controllers.iter().any(|c| c.protocol.onboard()) {
        return Err(anyhow!(
            "servoease ros streams setpoints; a controller with protocol = \"link\" is not supported here"
        ));
    }
    let config = config(opts)?;
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    let mut node = Node {
        name: NodeName {
            domain: opts.domain,
            zid: session.zid().to_string(),
            namespace: opts.namespace.clone(),
            name: opts.name.clone(),
        },
        session,
        tokens: Vec::new(),
        next_id: 0,
    };
    node.token(node.name.node_token())?;
    let counts = Arc::new(Counts::default());
    let (names, scale) = axes(m);

    // The tick loop's state, for the publishers and the player.
    let sent = Arc::new(Mutex::new(Sent {
        position: m.axes.iter().map(|a| a.home).collect(),
        velocity: vec![0.0; m.axes.len()],
        settled: true,
        ..Sent::default()
    }));
    let mut fopts = opts.follow.clone();
    let read_back = fopts
        .stream
        .verify
        .then(|| Arc::new(Mutex::new(vec![None; m.axes.len()])));
    fopts.stream.read_back = read_back.clone();

    // Trajectories: decoded in Zenoh's callback, played by a thread of
    // our own at the servo rate.
    let traj_topic = node.name.resolve("~/joint_trajectory");
    node.entity(
        Kind::Subscription,
        &traj_topic,
        types::JOINT_TRAJECTORY,
        &keys::qos(false, 10),
    )?;
    let (cmd_tx, cmd_rx) = std::sync::mpsc::channel::<Cmd>();
    let key = keys::data_key(
        opts.domain,
        &traj_topic,
        types::JOINT_TRAJECTORY.0,
        types::JOINT_TRAJECTORY.1,
    );
    let (c, tx_topic) = (Arc::clone(&counts), cmd_tx.clone());
    let _trajectories = node
        .session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            match decode::<msgs::JointTrajectory>(&bytes) {
                Ok(t) => {
                    let _ = tx_topic.send(Cmd::Topic(t));
                }
                Err(e) => {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                    crate::say!(
                        "servoease: ros: a message on {} is not a JointTrajectory ({e}); dropped",
                        sample.key_expr()
                    );
                }
            }
        })
        .wait()
        .map_err(|e| anyhow!("subscribing to {key}: {e}"))?;

    // The action: three services and two topics under `<name>/_action/`.
    let action = node.name.resolve("~/follow_joint_trajectory");
    let board = Arc::new(Mutex::new(Board::default()));
    let mut services = Vec::new();
    for (what, ty) in [
        ("send_goal", types::SEND_GOAL),
        ("cancel_goal", types::CANCEL_GOAL),
        ("get_result", types::GET_RESULT),
    ] {
        let name = format!("{action}/_action/{what}");
        node.entity(Kind::Service, &name, ty, &keys::qos(false, 10))?;
        let key = keys::data_key(opts.domain, &name, ty.0, ty.1);
        let (board, tx, c, what) = (
            Arc::clone(&board),
            cmd_tx.clone(),
            Arc::clone(&counts),
            what.to_string(),
        );
        let q = node
            .session
            .declare_queryable(key.clone())
            .callback(move |query| serve(&what, query, &board, &tx, &c))
            .wait()
            .map_err(|e| anyhow!("declaring the service {key}: {e}"))?;
        services.push(q);
    }
    drop(cmd_tx);
    let mut feedback = node.publisher(&format!("{action}/_action/feedback"), types::FEEDBACK)?;
    let mut status = {
        let topic = format!("{action}/_action/status");
        let token = node.entity(
            Kind::Publisher,
            &topic,
            types::GOAL_STATUS_ARRAY,
            &keys::qos(true, 1),
        )?;
        let key = keys::data_key(
            opts.domain,
            &topic,
            types::GOAL_STATUS_ARRAY.0,
            types::GOAL_STATUS_ARRAY.1,
        );
        Pub {
            publisher: node
                .session
                .declare_publisher(key.clone())
                .wait()
                .map_err(|e| anyhow!("declaring the publisher {key}: {e}"))?,
            gid: keys::gid(&token),
            seq: 0,
        }
    };

    let mut states = node.publisher("/joint_states", types::JOINT_STATE)?;
    let done = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel::<Event>();

    let player = {
        let (sent, counts, done, names, scale, read_back, board) = (
            Arc::clone(&sent),
            Arc::clone(&counts),
            Arc::clone(&done),
            names.clone(),
            scale.clone(),
            read_back.clone(),
            Arc::clone(&board),
        );
        let feed = Arc::clone(&fopts.stream.feed_hold);
        let rate = fopts.stream.rate_hz;
        let every = ((rate / opts.state_rate).round() as u64).max(1);
        std::thread::Builder::new()
            .name("servoease-ros-player".into())
            .spawn(move || {
                let mut p = Player {
                    board: &board,
                    status: &mut status,
                    feedback: &mut feedback,
                    counts: &counts,
                };
                play(
                    &cmd_rx,
                    &tx,
                    &sent,
                    read_back.as_ref(),
                    &feed,
                    &mut p,
                    &done,
                    &names,
                    &scale,
                    rate,
                    every,
                );
            })
            .context("starting the trajectory player")?
    };
    let publisher = {
        let (sent, counts, done, names, scale, read_back) = (
            Arc::clone(&sent),
            Arc::clone(&counts),
            Arc::clone(&done),
            names.clone(),
            scale.clone(),
            read_back.clone(),
        );
        let period = Duration::from_secs_f64(1.0 / opts.state_rate);
        std::thread::Builder::new()
            .name("servoease-ros-states".into())
            .spawn(move || {
                let mut next = Instant::now();
                while !done.load(Ordering::Relaxed) {
                    let msg = joint_state(&sent, read_back.as_ref(), &names, &scale);
                    match encode(&msg).and_then(|b| states.put(b)) {
                        Ok(()) => {
                            counts.states.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(e) => crate::say!("servoease: ros: /joint_states: {e}"),
                    }
                    next += period;
                    std::thread::sleep(next.saturating_duration_since(Instant::now()));
                }
            })
            .context("starting the joint state publisher")?
    };

    let outcome = follow::run_from(m, &fopts, rx, interrupts, Some(Arc::clone(&sent)));
    done.store(true, Ordering::Relaxed);
    let _ = player.join();
    let _ = publisher.join();
    drop(node);
    let (outcome, _report, _fatal) = outcome?;
    Ok((outcome, counts))
}

/// The joints now, in ROS units: read back where `--verify` has, else
/// commanded; velocities commanded.
fn joint_state(
    sent: &Mutex<Sent>,
    read_back: Option<&crate::stream::ReadBack>,
    names: &[String],
    scale: &[f64],
) -> msgs::JointState {
    let (mut position, velocity) = sent
        .lock()
        .map(|s| (s.position.clone(), s.velocity.clone()))
        .unwrap_or_default();
    if let Some(rb) = read_back.and_then(|r| r.lock().ok().map(|v| v.clone())) {
        for (p, r) in position.iter_mut().zip(rb) {
            if let Some(r) = r {
                *p = r;
            }
        }
    }
    msgs::JointState {
        header: msgs::Header {
            stamp: msgs::Time::now(),
            frame_id: String::new(),
        },
        name: names.to_vec(),
        position: position.iter().zip(scale).map(|(p, s)| p / s).collect(),
        velocity: velocity.iter().zip(scale).map(|(v, s)| v / s).collect(),
        effort: Vec::new(),
    }
}

/// What the player is told: a trajectory on the topic, a goal of the
/// action, a cancel.
enum Cmd {
    Topic(msgs::JointTrajectory),
    Goal(msgs::Uuid, Box<msgs::FjtGoal>),
    Cancel(Option<msgs::Uuid>),
}

/// A query of get_result waiting for its goal's end, with the
/// attachment's sequence and the client's GID.
type Waiting = (msgs::Uuid, zenoh::query::Query, i64, [u8; 16]);

/// The action's goals, shared by its services and the player.
#[derive(Default)]
struct Board {
    results: std::collections::HashMap<msgs::Uuid, msgs::GetResultResponse>,
    waiting: Vec<Waiting>,
    statuses: Vec<msgs::GoalStatus>,
    /// The goal accepted last, while it has not ended.
    current: Option<msgs::Uuid>,
    /// Every goal accepted that has not ended (a replaced one ends a
    /// moment after its successor is accepted).
    open: std::collections::HashSet<msgs::Uuid>,
}

fn reply<T: serde::Serialize>(query: &zenoh::query::Query, msg: &T, seq: i64, gid: &[u8; 16]) {
    let Ok(payload) = msgs::encode(msg) else {
        return;
    };
    let now = msgs::Time::now().as_nanos();
    if let Err(e) = query
        .reply(query.key_expr().clone(), payload)
        .attachment(keys::attachment(seq, now, gid))
        .wait()
    {
        crate::say!("servoease: ros: replying on {}: {e}", query.key_expr());
    }
}

/// A request's payload and attachment, or why not.
fn request<T: serde::de::DeserializeOwned>(
    query: &zenoh::query::Query,
) -> Result<(T, i64, [u8; 16]), String> {
    let payload = query
        .payload()
        .map(|p| p.to_bytes().to_vec())
        .unwrap_or_default();
    let msg = decode::<T>(&payload)?;
    let (seq, _, gid) = query
        .attachment()
        .and_then(|a| keys::parse_attachment(&a.to_bytes()))
        .unwrap_or((0, 0, [0; 16]));
    Ok((msg, seq, gid))
}

/// One request to one of the action's services.
fn serve(
    what: &str,
    query: zenoh::query::Query,
    board: &Mutex<Board>,
    tx: &Sender<Cmd>,
    counts: &Counts,
) {
    let bad = |e: String| {
        counts.dropped.fetch_add(1, Ordering::Relaxed);
        crate::say!(
            "servoease: ros: a {what} request on {} that is not one ({e}); dropped",
            query.key_expr()
        );
    };
    let lock = || {
        board
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    };
    match what {
        "send_goal" => match request::<msgs::SendGoalRequest>(&query) {
            Ok((req, seq, gid)) => {
                let mut b = lock();
                b.current = Some(req.goal_id);
                b.open.insert(req.goal_id);
                drop(b);
                reply(
                    &query,
                    &msgs::SendGoalResponse {
                        accepted: true,
                        stamp: msgs::Time::now(),
                    },
                    seq,
                    &gid,
                );
                let _ = tx.send(Cmd::Goal(req.goal_id, Box::new(req.goal)));
            }
            Err(e) => bad(e),
        },
        "cancel_goal" => match request::<msgs::CancelGoalRequest>(&query) {
            Ok((req, seq, gid)) => {
                let id = req.goal_info.goal_id;
                let b = lock();
                let all = id == [0; 16];
                let (code, canceling) = match b.current {
                    Some(c) if all || c == id => (
                        0,
                        vec![msgs::GoalInfo {
                            goal_id: c,
                            stamp: msgs::Time::now(),
                        }],
                    ),
                    _ if b.results.contains_key(&id) => (3, Vec::new()),
                    _ if all => (0, Vec::new()),
                    _ => (2, Vec::new()),
                };
                drop(b);
                if !canceling.is_empty() {
                    let _ = tx.send(Cmd::Cancel((!all).then_some(id)));
                }
                reply(
                    &query,
                    &msgs::CancelGoalResponse {
                        return_code: code,
                        goals_canceling: canceling,
                    },
                    seq,
                    &gid,
                );
            }
            Err(e) => bad(e),
        },
        _ => match request::<msgs::GetResultRequest>(&query) {
            Ok((req, seq, gid)) => {
                let mut b = lock();
                if let Some(r) = b.results.get(&req.goal_id).cloned() {
                    drop(b);
                    reply(&query, &r, seq, &gid);
                } else if b.open.contains(&req.goal_id) {
                    b.waiting.push((req.goal_id, query, seq, gid));
                } else {
                    drop(b);
                    // Unknown: STATUS_UNKNOWN, as rclcpp's action server.
                    reply(&query, &msgs::GetResultResponse::default(), seq, &gid);
                }
            }
            Err(e) => bad(e),
        },
    }
}

/// The goal being executed.
struct Running {
    id: msgs::Uuid,
    plan: trajectory::Plan,
    t0: Instant,
    names: Vec<String>,
    /// Per joint of the plan: path and goal tolerances, axis units.
    path: Vec<Option<f64>>,
    goal: Vec<Option<f64>>,
    goal_time: f64,
    canceling: bool,
}

/// Where the player's goals end.
struct Player<'a> {
    board: &'a Mutex<Board>,
    status: &'a mut Pub,
    feedback: &'a mut Pub,
    counts: &'a Counts,
}

impl Player<'_> {
    fn set_status(&mut self, id: msgs::Uuid, status: i8) {
        let msg = {
            let mut b = self
                .board
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            match b.statuses.iter_mut().find(|s| s.goal_info.goal_id == id) {
                Some(s) => s.status = status,
                None => b.statuses.push(msgs::GoalStatus {
                    goal_info: msgs::GoalInfo {
                        goal_id: id,
                        stamp: msgs::Time::now(),
                    },
                    status,
                }),
            }
            // The last 50 goals, as a status topic keeps a bounded list.
            let n = b.statuses.len();
            if n > 50 {
                b.statuses.drain(..n - 50);
            }
            msgs::GoalStatusArray {
                status_list: b.statuses.clone(),
            }
        };
        if let Err(e) = msgs::encode(&msg)
            .map_err(|e| anyhow!(e))
            .and_then(|p| self.status.put(p))
        {
            crate::say!("servoease: ros: status: {e}");
        }
    }

    fn finish(&mut self, id: msgs::Uuid, status: i8, code: i32, message: String) {
        if code != trajectory::code::SUCCESSFUL {
            crate::say!("servoease: ros: goal {}: {message}", hex(&id));
        }
        self.set_status(id, status);
        let result = msgs::GetResultResponse {
            status,
            result: msgs::FjtResult {
                error_code: code,
                error_string: message,
            },
        };
        let mut b = self
            .board
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if b.current == Some(id) {
            b.current = None;
        }
        b.open.remove(&id);
        let (now, later): (Vec<_>, Vec<_>) = std::mem::take(&mut b.waiting)
            .into_iter()
            .partition(|w| w.0 == id);
        b.waiting = later;
        for (_, q, seq, gid) in now {
            reply(&q, &result, seq, &gid);
        }
        b.results.insert(id, result);
    }
}

fn hex(id: &msgs::Uuid) -> String {
    id.iter().map(|b| format!("{b:02x}")).collect()
}

/// Per joint of `names`, its tolerance in `tols` (ROS units) in axis
/// units: `None` where unspecified (0), none (-1) or not given.
fn tolerances(
    tols: &[msgs::JointTolerance],
    names: &[String],
    axes: &[usize],
    scale: &[f64],
) -> Vec<Option<f64>> {
    names
        .iter()
        .zip(axes)
        .map(|(n, &k)| {
            tols.iter()
                .find(|t| &t.name == n)
                .filter(|t| t.position.is_finite() && t.position > 0.0)
                .map(|t| t.position * scale.get(k).copied().unwrap_or(1.0))
        })
        .collect()
}

/// A target for the tick loop, numbered as input lines are; `false` once
/// the loop has gone.
fn send(tx: &Sender<Event>, line: &mut u64, l: Line) -> bool {
    *line += 1;
    tx.send(Event::Line(*line, Instant::now(), Ok(l))).is_ok()
}

/// A target that keeps `plan`'s joints where they are now (`pos`, every
/// axis), at rest.
fn rest_at(plan: &trajectory::Plan, pos: &[f64]) -> Line {
    Line {
        to: plan
            .axes
            .iter()
            .map(|&k| (k, pos.get(k).copied().unwrap_or(0.0)))
            .collect(),
        velocity: Vec::new(),
        t: None,
    }
}

/// The player: takes trajectories and goals as they come (a new one
/// replaces the one being played, a replaced goal aborts) and sends each
/// tick's point of the one playing as the tracker's target; checks a
/// goal's tolerances, publishes its feedback and ends it.
#[allow(clippy::too_many_arguments)]
fn play(
    cmds: &Receiver<Cmd>,
    tx: &Sender<Event>,
    sent: &Mutex<Sent>,
    read_back: Option<&crate::stream::ReadBack>,
    feed: &AtomicU32,
    player: &mut Player<'_>,
    done: &AtomicBool,
    names: &[String],
    scale: &[f64],
    rate: f64,
    feedback_every: u64,
) {
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut playing: Option<(trajectory::Plan, Instant)> = None;
    let mut goal: Option<Running> = None;
    let mut line = 0u64;
    let mut tick = 0u64;
    let mut next = Instant::now();
    let now_state = || {
        let (mut p, v, settled) = sent
            .lock()
            .map(|s| (s.position.clone(), s.velocity.clone(), s.settled))
            .unwrap_or_default();
        if let Some(rb) = read_back.and_then(|r| r.lock().ok().map(|v| v.clone())) {
            for (p, r) in p.iter_mut().zip(rb) {
                if let Some(r) = r {
                    *p = r;
                }
            }
        }
        (p, v, settled)
    };
    while !done.load(Ordering::Relaxed) {
        tick += 1;
        while let Ok(cmd) = cmds.try_recv() {
            let (pos, vel, _) = now_state();
            let start = |k: usize| {
                (
                    pos.get(k).copied().unwrap_or(0.0),
                    vel.get(k).copied().unwrap_or(0.0),
                )
            };
            match cmd {
                Cmd::Topic(msg) => match trajectory::Plan::new(&msg, names, scale, &start) {
                    Ok(plan) => {
                        player.counts.trajectories.fetch_add(1, Ordering::Relaxed);
                        if let Some(g) = goal.take() {
                            player.finish(
                                g.id,
                                msgs::status::ABORTED,
                                trajectory::code::INVALID_GOAL,
                                "replaced by a trajectory on ~/joint_trajectory".into(),
                            );
                        }
                        playing = Some((plan, Instant::now()));
                    }
                    Err(r) => {
                        player.counts.dropped.fetch_add(1, Ordering::Relaxed);
                        crate::say!("servoease: ros: a trajectory refused: {}", r.message);
                    }
                },
                Cmd::Goal(id, g) => {
                    if let Some(old) = goal.take() {
                        player.finish(
                            old.id,
                            msgs::status::ABORTED,
                            trajectory::code::INVALID_GOAL,
                            "replaced by a new goal".into(),
                        );
                    }
                    playing = None;
                    player.set_status(id, msgs::status::ACCEPTED);
                    let plan = if g.multi_dof_trajectory.joint_names.is_empty() {
                        trajectory::Plan::new(&g.trajectory, names, scale, &start)
                    } else {
                        Err(trajectory::Refused {
                            code: trajectory::code::INVALID_JOINTS,
                            message: format!(
                                "multi-DOF joints ({}): this node has single-DOF joints only",
                                g.multi_dof_trajectory.joint_names.join(", ")
                            ),
                        })
                    };
                    let tol = |t: &trajectory::Plan| {
                        (
                            tolerances(
                                &g.path_tolerance,
                                &g.trajectory.joint_names,
                                &t.axes,
                                scale,
                            ),
                            tolerances(
                                &g.goal_tolerance,
                                &g.trajectory.joint_names,
                                &t.axes,
                                scale,
                            ),
                        )
                    };
                    match plan {
                        Ok(plan) => {
                            player.counts.trajectories.fetch_add(1, Ordering::Relaxed);
                            let (path, gtol) = tol(&plan);
                            player.set_status(id, msgs::status::EXECUTING);
                            goal = Some(Running {
                                id,
                                names: g.trajectory.joint_names.clone(),
                                path,
                                goal: gtol,
                                goal_time: msgs::seconds(&g.goal_time_tolerance).max(0.0),
                                plan,
                                t0: Instant::now(),
                                canceling: false,
                            });
                        }
                        Err(r) => {
                            player.counts.dropped.fetch_add(1, Ordering::Relaxed);
                            player.finish(id, msgs::status::ABORTED, r.code, r.message);
                        }
                    }
                }
                Cmd::Cancel(which) => {
                    if let Some(g) = goal
                        .as_mut()
                        .filter(|g| which.is_none_or(|w| w == g.id) && !g.canceling)
                    {
                        g.canceling = true;
                        player.set_status(g.id, msgs::status::CANCELING);
                        // The feed hold's ramp: to rest within the limits.
                        if feed.load(Ordering::Relaxed).is_multiple_of(2) {
                            feed.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            }
        }
        let mut target: Option<(&trajectory::Plan, f64)> = None;
        if let Some((plan, t0)) = &playing {
            target = Some((plan, t0.elapsed().as_secs_f64()));
        }
        let mut ended: Option<(i8, i32, String)> = None;
        if let Some(g) = &goal {
            let t = g.t0.elapsed().as_secs_f64();
            let (pos, _, settled) = now_state();
            if g.canceling {
                if settled {
                    // At rest: it stays where it stopped.
                    let _ = send(tx, &mut line, rest_at(&g.plan, &pos));
                    if !feed.load(Ordering::Relaxed).is_multiple_of(2) {
                        feed.fetch_add(1, Ordering::Relaxed);
                    }
                    ended = Some((
                        msgs::status::CANCELED,
                        trajectory::code::SUCCESSFUL,
                        "canceled: the joints were brought to rest".into(),
                    ));
                }
            } else {
                target = Some((&g.plan, t));
                let desired = g.plan.sample(t);
                let actual: Vec<f64> = g
                    .plan
                    .axes
                    .iter()
                    .map(|&k| pos.get(k).copied().unwrap_or(0.0))
                    .collect();
                let off = |tols: &[Option<f64>], want: &dyn Fn(usize) -> f64| {
                    tols.iter().enumerate().find_map(|(j, tol)| {
                        let tol = (*tol)?;
                        let e = (want(j) - actual.get(j).copied().unwrap_or(0.0)).abs();
                        (e > tol).then_some((j, e, tol))
                    })
                };
                let name = |j: usize| g.names.get(j).cloned().unwrap_or_default();
                let k = |j: usize| g.plan.axes.get(j).copied().unwrap_or(0);
                let ros = |j: usize, x: f64| x / scale.get(k(j)).copied().unwrap_or(1.0);
                if t <= g.plan.duration() {
                    if let Some((j, e, tol)) =
                        off(&g.path, &|j| desired.get(j).map_or(0.0, |d| d.0))
                    {
                        ended = Some((
                            msgs::status::ABORTED,
                            trajectory::code::PATH_TOLERANCE_VIOLATED,
                            format!(
                                "\"{}\" is {:.4} from the trajectory at {t:.3} s, past its path tolerance {:.4}",
                                name(j),
                                ros(j, e),
                                ros(j, tol)
                            ),
                        ));
                    }
                } else {
                    let end = g.plan.end();
                    let within = off(&g.goal, &|j| end.get(j).copied().unwrap_or(0.0));
                    let late = g.goal_time > 0.0 && t > g.plan.duration() + g.goal_time;
                    match within {
                        None if settled || g.goal.iter().all(Option::is_some) => {
                            ended = Some((
                                msgs::status::SUCCEEDED,
                                trajectory::code::SUCCESSFUL,
                                String::new(),
                            ));
                        }
                        Some((j, e, tol)) if late || (settled && g.goal_time == 0.0) => {
                            ended = Some((
                                msgs::status::ABORTED,
                                trajectory::code::GOAL_TOLERANCE_VIOLATED,
                                format!(
                                    "\"{}\" ended {:.4} from its goal, past its goal tolerance {:.4}",
                                    name(j),
                                    ros(j, e),
                                    ros(j, tol)
                                ),
                            ));
                        }
                        _ => {}
                    }
                }
                if tick.is_multiple_of(feedback_every) {
                    let point = |v: Vec<f64>| msgs::JointTrajectoryPoint {
                        positions: v,
                        time_from_start: msgs::Duration {
                            sec: t.trunc() as i32,
                            nanosec: (t.fract() * 1e9) as u32,
                        },
                        ..msgs::JointTrajectoryPoint::default()
                    };
                    let d: Vec<f64> = (0..desired.len()).map(|j| ros(j, desired[j].0)).collect();
                    let a: Vec<f64> = (0..actual.len()).map(|j| ros(j, actual[j])).collect();
                    let fb = msgs::FeedbackMessage {
                        goal_id: g.id,
                        feedback: msgs::FjtFeedback {
                            header: msgs::Header {
                                stamp: msgs::Time::now(),
                                frame_id: String::new(),
                            },
                            joint_names: g.names.clone(),
                            error: point(d.iter().zip(&a).map(|(d, a)| d - a).collect()),
                            desired: point(d),
                            actual: point(a),
                            index: i32::try_from(g.plan.index(t)).unwrap_or(i32::MAX),
                            ..msgs::FjtFeedback::default()
                        },
                    };
                    if let Err(e) = msgs::encode(&fb)
                        .map_err(|e| anyhow!(e))
                        .and_then(|p| player.feedback.put(p))
                    {
                        crate::say!("servoease: ros: feedback: {e}");
                    }
                }
            }
        }
        if let Some((plan, t)) = target {
            // The point the setpoint should be at when this target takes
            // effect: the tick loop takes it at its next tick, whose
            // setpoint is the first to move towards it.
            let points = plan.sample(t + 2.0 / rate);
            let l = Line {
                to: plan
                    .axes
                    .iter()
                    .zip(&points)
                    .map(|(&k, p)| (k, p.0))
                    .collect(),
                velocity: plan
                    .axes
                    .iter()
                    .zip(&points)
                    .map(|(&k, p)| (k, p.1))
                    .collect(),
                t: None,
            };
            if !send(tx, &mut line, l) {
                return;
            }
            if playing.as_ref().is_some_and(|(p, _)| t > p.duration()) {
                playing = None;
            }
        }
        if let Some((status, code, message)) = ended {
            if status == msgs::status::ABORTED && code == trajectory::code::PATH_TOLERANCE_VIOLATED
            {
                // Off its path: to rest where it is, within the limits.
                let (pos, _, _) = now_state();
                if let Some(g) = &goal {
                    let _ = send(tx, &mut line, rest_at(&g.plan, &pos));
                }
            }
            if let Some(g) = goal.take() {
                player.finish(g.id, status, code, message);
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
}
