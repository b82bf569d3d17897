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
    let (traj_tx, traj_rx) = std::sync::mpsc::channel::<msgs::JointTrajectory>();
    let key = keys::data_key(
        opts.domain,
        &traj_topic,
        types::JOINT_TRAJECTORY.0,
        types::JOINT_TRAJECTORY.1,
    );
    let c = Arc::clone(&counts);
    let _trajectories = node
        .session
        .declare_subscriber(key.clone())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            match decode::<msgs::JointTrajectory>(&bytes) {
                Ok(t) => {
                    let _ = traj_tx.send(t);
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

    let mut states = node.publisher("/joint_states", types::JOINT_STATE)?;
    let done = Arc::new(AtomicBool::new(false));
    let (tx, rx) = std::sync::mpsc::channel::<Event>();

    let player = {
        let (sent, counts, done, names, scale) = (
            Arc::clone(&sent),
            Arc::clone(&counts),
            Arc::clone(&done),
            names.clone(),
            scale.clone(),
        );
        let rate = fopts.stream.rate_hz;
        std::thread::Builder::new()
            .name("servoease-ros-player".into())
            .spawn(move || play(&traj_rx, &tx, &sent, &counts, &done, &names, &scale, rate))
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

/// The player: takes trajectories as they come (a new one replaces the
/// one being played) and sends each tick's point of the one playing as
/// the tracker's target.
#[allow(clippy::too_many_arguments)]
fn play(
    trajectories: &Receiver<msgs::JointTrajectory>,
    tx: &Sender<Event>,
    sent: &Mutex<Sent>,
    counts: &Counts,
    done: &AtomicBool,
    names: &[String],
    scale: &[f64],
    rate: f64,
) {
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut playing: Option<(trajectory::Plan, Instant)> = None;
    let mut line = 0u64;
    let mut next = Instant::now();
    while !done.load(Ordering::Relaxed) {
        while let Ok(msg) = trajectories.try_recv() {
            let now = sent
                .lock()
                .map(|s| (s.position.clone(), s.velocity.clone()))
                .unwrap_or_default();
            let start = |k: usize| {
                (
                    now.0.get(k).copied().unwrap_or(0.0),
                    now.1.get(k).copied().unwrap_or(0.0),
                )
            };
            match trajectory::Plan::new(&msg, names, scale, &start) {
                Ok(plan) => {
                    counts.trajectories.fetch_add(1, Ordering::Relaxed);
                    playing = Some((plan, Instant::now()));
                }
                Err(r) => {
                    counts.dropped.fetch_add(1, Ordering::Relaxed);
                    crate::say!("servoease: ros: a trajectory refused: {}", r.message);
                }
            }
        }
        if let Some((plan, t0)) = &playing {
            // The point the setpoint should be at when this target takes
            // effect: the tick loop takes it at its next tick, whose
            // setpoint is the first to move towards it.
            let t = t0.elapsed().as_secs_f64() + 2.0 / rate;
            let points = plan.sample(t);
            line += 1;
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
            if tx.send(Event::Line(line, Instant::now(), Ok(l))).is_err() {
                return;
            }
            if t > plan.duration() {
                playing = None;
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
}
