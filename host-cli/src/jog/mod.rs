//! `servoease jog`: a full-screen terminal UI to move each axis of a motion
//! file by hand, find its ends and home, and save them into the file.
//!
//! Every change of target is a smooth move: the core's time-optimal
//! retarget from where the axis is and how fast it goes, under the axis's
//! limits (or, without them, the controller's range in two seconds). The
//! frames go out at the file's rate; a key held down only moves the
//! target, so nothing queues.

pub mod save;
pub mod state;
pub mod ui;

use crate::motion::Motion;
use crate::protocol::Protocol;
use crate::signals::Stops;
use crate::stream::OnStop;
use anyhow::{Context, Result, anyhow};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use servoease::{Limits, Profile, TimeOptimal};
use state::{Action, Jog, JogAxis, Key};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How often the screen is drawn at most: the frames go out at the
/// motion's rate whatever drawing takes.
const DRAW: Duration = Duration::from_millis(40);

/// Where the axes are.
#[derive(Debug, Clone)]
pub enum Target {
    /// A serial port.
    Port(String),
    /// A simulated controller (in this process or on a pseudo-terminal).
    Sim {
        /// Record what it decodes.
        record: Option<PathBuf>,
    },
}

/// The port failed or vanished (exit 1, as for `stream`), as opposed to a
/// file or setup jog cannot take.
#[derive(Debug)]
pub struct PortGone(pub String);

impl std::fmt::Display for PortGone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PortGone {}

/// The error for a port that failed after `frames` frames, worded as
/// `stream` words it.
fn gone(path: &str, frames: u64, e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(PortGone(format!(
        "{path} failed after {frames} frames: {e}; the port is gone or the controller stopped answering"
    )))
}

/// How a jog session ended.
#[derive(Debug)]
pub struct Ended {
    /// Frames sent.
    pub frames: u64,
    /// The file saved and its backup, if it was.
    pub saved: Option<PathBuf>,
    /// Left with the calibration changed and not saved.
    pub unsaved: bool,
    /// The on-stop action done.
    pub on_stop: OnStop,
    /// Ended by Ctrl-C, SIGTERM or SIGHUP rather than `q`.
    pub interrupted: bool,
    /// Ended because its terminal went away (end of input, or an error
    /// reading it): nobody is left to press a key.
    pub terminal_gone: bool,
    /// What the simulator took (commands decoded, frames rejected).
    pub simulator: Option<(u64, u64)>,
}

/// One axis's motion, in controller units.
struct Mover {
    t0: f64,
    mv: Option<TimeOptimal<f64>>,
    at: f64,
    limits: Option<Limits<f64>>,
}

impl Mover {
    fn eval(&self, t: f64) -> (f64, f64) {
        match &self.mv {
            Some(m) => {
                let s = m.eval(t - self.t0);
                (s.pos, s.vel)
            }
            None => (self.at, 0.0),
        }
    }

    fn done(&self, t: f64) -> bool {
        self.mv.as_ref().is_none_or(|m| t - self.t0 >= m.duration())
    }

    fn retarget(&mut self, t: f64, to: f64) {
        let (p, v) = self.eval(t);
        match self
            .limits
            .and_then(|l| TimeOptimal::retarget(p, v, to, l).ok())
        {
            Some(mv) => {
                self.mv = Some(mv);
                self.t0 = t;
            }
            None => {
                self.mv = None;
                self.at = to;
            }
        }
    }
}

/// Runs the UI on `motion` from `file` until `q`, Ctrl-C, SIGTERM, SIGHUP,
/// the terminal going away, or a failing port; `stops` counts the signals.
/// Every way out but a failed port sends the on-stop action first.
///
/// # Errors
/// A file jog cannot drive (several controllers, the link), a port that
/// cannot be opened, or one that fails: the message says which and after
/// how many frames, as `stream`'s does.
pub fn run(
    file: &Path,
    motion: &Motion,
    target: &Target,
    baud: Option<u32>,
    on_stop: OnStop,
    stops: &Stops,
) -> Result<Ended> {
    let [ctl] = motion.controllers.as_slice() else {
        return Err(anyhow!(
            "jog drives one controller; {} has {}",
            file.display(),
            motion.controllers.len()
        ));
    };
    let p = ctl.protocol.as_ref();
    if p.onboard() {
        return Err(anyhow!(
            "jog sends setpoints; protocol = \"link\" runs its motion on the MCU"
        ));
    }
    let baud = baud.unwrap_or(ctl.baud);
    let channels: Vec<u8> = motion.axes.iter().map(|a| a.channel).collect();
    let (sim, path) = match target {
        Target::Port(path) => (None, path.clone()),
        Target::Sim { record } => {
            let setup = crate::device::Setup {
                ids: channels.clone(),
                instant: false,
                // Servos at the rate the file streams at.
                baud: Some(baud),
                ..Default::default()
            };
            let s = crate::sim::Started::start(p, baud, &setup, record.as_deref())?;
            let place = format!("simulated {} {}", ctl.info().name, s.place());
            (Some(s), place)
        }
    };
    let mut port = match &sim {
        Some(s) => s.open(baud)?,
        // A port that cannot be opened is a port's failure (exit 1), as
        // for stream, not a usage error.
        None => crate::ports::open(&path, baud)
            .map_err(|e| anyhow::Error::new(PortGone(format!("{e:#}"))))?,
    };
    let limits = p.out_limits();
    let axes: Vec<JogAxis> = motion
        .axes
        .iter()
        .map(|a| JogAxis::new(a, limits))
        .collect();
    let mut jog = Jog::new(axes, p.off(&channels, &mut Vec::new()).is_some());
    let mut movers: Vec<Mover> = motion
        .axes
        .iter()
        .zip(&jog.axes)
        .map(|(a, j)| {
            // The axis's limits in controller units; without them, the
            // controller's range in about two seconds.
            let per = f64::from((j.out_max - j.out_min).abs()) / (j.max - j.min);
            let span = f64::from(limits.1 - limits.0);
            let v = a.max_velocity.map_or(span / 2.0, |v| v * per);
            let acc = a.max_acceleration.map_or(v * 4.0, |x| x * per);
            Mover {
                t0: 0.0,
                mv: None,
                at: f64::from(j.target),
                limits: Limits::new(v, acc).ok(),
            }
        })
        .collect();
    let rate = motion.rate_hz;
    let period = Duration::from_secs_f64(1.0 / rate);
    let tick_ms = (1000.0 / rate).round().clamp(1.0, 65535.0) as u16;
    let reads = p.query(&channels, &mut Vec::new()).is_some();
    let mut frames = 0u64;
    let mut buf = Vec::new();
    let send = |port: &mut Box<dyn serialport::SerialPort>, bytes: &[u8], frames: u64| {
        port.write_all(bytes).map_err(|e| gone(&path, frames, e))
    };
    // Torque on first, as stream does.
    p.preamble(&channels, &mut buf)?;
    if !buf.is_empty() {
        send(&mut port, &buf, frames)?;
    }
    let mut term = Screen::enter()?;
    let t0 = Instant::now();
    let mut next = t0;
    // The motion's own clock: one period a frame. A host that stalls
    // sends the next frame late rather than the motion it missed at once,
    // so no frame steps further than the axis's limits allow.
    let dt = 1.0 / rate;
    let mut clock = 0.0f64;
    let mut saved = None;
    let mut tick = 0u64;
    let mut interrupted = false;
    let mut terminal_gone = false;
    let keys = Keys::start();
    let mut last_draw = t0;
    let outcome: Result<()> = (|| {
        loop {
            let now = Instant::now();
            if now >= next {
                send_tick(p, &channels, &mut jog, &movers, clock, tick_ms, &mut buf)?;
                clock += dt;
                if jog.torque || !jog.can_switch_torque {
                    send(&mut port, &buf, frames)?;
                    frames += 1;
                }
                // Read back a few times a second where the protocol can.
                if reads && tick.is_multiple_of((rate / 5.0).ceil().max(1.0) as u64) {
                    let rb = crate::protocol::read_back(p, &channels, baud, port.as_mut())
                        .map_err(|e| gone(&path, frames, format!("{e:#}")))?;
                    let scale = p.scale();
                    for (a, v) in jog.axes.iter_mut().zip(rb.values) {
                        if let Some(v) = v {
                            a.read = Some(v / scale);
                        }
                    }
                }
                // The screen at 25 Hz at most: frames keep their rate.
                if last_draw.elapsed() >= DRAW {
                    if term.draw(&jog, &path).is_err() {
                        terminal_gone = true;
                        return Ok(());
                    }
                    last_draw = Instant::now();
                }
                tick += 1;
                next += period;
                if next < Instant::now() {
                    next = Instant::now() + period;
                }
            }
            if stops.asked() {
                interrupted = true;
                return Ok(());
            }
            let wait = next.saturating_duration_since(Instant::now());
            let Ok(event) = keys.next(wait) else {
                terminal_gone = true;
                return Ok(());
            };
            if let Some(event) = event {
                let Event::Key(k) = event else {
                    continue;
                };
                if k.kind == KeyEventKind::Release {
                    continue;
                }
                if k.modifiers.contains(KeyModifiers::CONTROL) && k.code == KeyCode::Char('c') {
                    stops.press();
                    interrupted = true;
                    return Ok(());
                }
                let coarse = k.modifiers.contains(KeyModifiers::SHIFT);
                let key = match k.code {
                    KeyCode::Up => Key::Up,
                    KeyCode::Down => Key::Down,
                    KeyCode::Left => Key::Left { coarse },
                    KeyCode::Right => Key::Right { coarse },
                    KeyCode::PageDown => Key::Left { coarse: true },
                    KeyCode::PageUp => Key::Right { coarse: true },
                    KeyCode::Enter => Key::Enter,
                    KeyCode::Backspace => Key::Backspace,
                    KeyCode::Esc => Key::Esc,
                    KeyCode::Tab => Key::Char('\t'),
                    KeyCode::Char(c) => Key::Char(c),
                    _ => continue,
                };
                let t = clock;
                match jog.key(key) {
                    Action::None => {}
                    Action::Retarget(k) => {
                        if let (Some(m), Some(a)) = (movers.get_mut(k), jog.axes.get(k)) {
                            m.retarget(t, f64::from(a.target));
                        }
                    }
                    Action::Torque(on) => {
                        buf.clear();
                        if on {
                            p.preamble(&channels, &mut buf)?;
                        } else if let Some(r) = p.off(&channels, &mut buf) {
                            r?;
                        }
                        if !buf.is_empty() {
                            send(&mut port, &buf, frames)?;
                        }
                    }
                    Action::Save => match jog.check() {
                        Err(why) => jog.message = format!("not saved: {why}"),
                        Ok(()) => match save::save(file, &jog.axes) {
                            Ok(backup) => {
                                jog.message = format!(
                                    "saved {} (the old one is {})",
                                    file.display(),
                                    backup.display()
                                );
                                jog.dirty = false;
                                saved = Some(file.to_path_buf());
                            }
                            Err(e) => jog.message = format!("not saved: {e:#}"),
                        },
                    },
                    Action::Quit => return Ok(()),
                }
                if term.draw(&jog, &path).is_err() {
                    terminal_gone = true;
                    return Ok(());
                }
                last_draw = Instant::now();
            }
        }
    })();
    // The on-stop action, as stream does it, unless the port is gone.
    let mut stopped = outcome.and_then(|()| {
        match on_stop {
            OnStop::Hold => {}
            OnStop::Off => {
                buf.clear();
                if let Some(r) = p.off(&channels, &mut buf) {
                    r?;
                    send(&mut port, &buf, frames)?;
                }
            }
            OnStop::Home => {
                let t = clock;
                for (m, a) in movers.iter_mut().zip(&mut jog.axes) {
                    a.target = a.controller(a.home).clamp(limits.0, limits.1);
                    m.retarget(t, f64::from(a.target));
                }
                let mut next = Instant::now();
                loop {
                    let t = clock;
                    send_tick(p, &channels, &mut jog, &movers, t, tick_ms, &mut buf)?;
                    clock += dt;
                    send(&mut port, &buf, frames)?;
                    frames += 1;
                    if movers.iter().all(|m| m.done(t)) {
                        break;
                    }
                    next += period;
                    std::thread::sleep(next.saturating_duration_since(Instant::now()));
                }
            }
        }
        port.flush().map_err(|e| gone(&path, frames, e))?;
        Ok(())
    });
    drop(term);
    drop(port);
    let simulator = sim.map(crate::sim::Started::stop).transpose();
    if let Err(e) = simulator.as_ref()
        && stopped.is_ok()
    {
        stopped = Err(anyhow!("the simulator failed: {e}"));
    }
    stopped?;
    Ok(Ended {
        frames,
        saved,
        unsaved: jog.dirty,
        on_stop,
        interrupted,
        terminal_gone,
        simulator: simulator.ok().flatten(),
    })
}

/// The terminal went away: end of input, or an error reading it.
struct TerminalGone;

/// Keys from the terminal, read on a thread of their own, so that the
/// frame loop never blocks on the terminal, and a terminal that hangs up
/// (its tmux pane or SSH session closed) is noticed by a look at the file
/// descriptor rather than by crossterm, whose reader spins on a hung-up
/// terminal instead of reporting it.
struct Keys {
    events: mpsc::Receiver<std::io::Result<Event>>,
}

impl Keys {
    fn start() -> Keys {
        let (tx, events) = mpsc::channel();
        std::thread::spawn(move || {
            loop {
                let e = event::read();
                let failed = e.is_err();
                if tx.send(e).is_err() || failed {
                    break;
                }
            }
        });
        Keys { events }
    }

    /// The next event within `wait`, `None` if none came.
    fn next(&self, wait: Duration) -> Result<Option<Event>, TerminalGone> {
        if hung_up() {
            return Err(TerminalGone);
        }
        match self.events.recv_timeout(wait) {
            Ok(Ok(e)) => Ok(Some(e)),
            Ok(Err(_)) | Err(mpsc::RecvTimeoutError::Disconnected) => Err(TerminalGone),
            Err(mpsc::RecvTimeoutError::Timeout) => Ok(None),
        }
    }
}

/// Whether the terminal on standard input has hung up (or is no longer a
/// file at all).
#[cfg(unix)]
fn hung_up() -> bool {
    use nix::poll::{PollFd, PollFlags, poll};
    use std::os::fd::AsRawFd;
    let mut fds = [PollFd::new(
        std::io::stdin().as_raw_fd(),
        PollFlags::empty(),
    )];
    match poll(&mut fds, 0) {
        Ok(_) => fds[0].revents().is_some_and(|r| {
            r.intersects(PollFlags::POLLHUP | PollFlags::POLLERR | PollFlags::POLLNVAL)
        }),
        Err(_) => true,
    }
}

/// Windows consoles do not hang up under a running program.
#[cfg(not(unix))]
fn hung_up() -> bool {
    false
}

/// One tick's frame into `buf`: each axis where its move is at `t`.
fn send_tick(
    p: &dyn Protocol,
    channels: &[u8],
    jog: &mut Jog,
    movers: &[Mover],
    t: f64,
    tick_ms: u16,
    buf: &mut Vec<u8>,
) -> Result<()> {
    let scale = p.scale();
    let values: Vec<i32> = movers
        .iter()
        .zip(&mut jog.axes)
        .map(|(m, a)| {
            let v = m.eval(t).0.round() as i32;
            a.sent = Some(v);
            v * scale
        })
        .collect();
    buf.clear();
    p.frame(channels, &values, tick_ms, buf)
}

/// The terminal in raw mode on the alternate screen while it lives.
struct Screen {
    term: Option<ratatui::Terminal<ratatui::backend::CrosstermBackend<std::io::Stdout>>>,
}

impl Screen {
    fn enter() -> Result<Self> {
        ratatui::crossterm::terminal::enable_raw_mode().context("the terminal")?;
        let mut out = std::io::stdout();
        ratatui::crossterm::execute!(out, ratatui::crossterm::terminal::EnterAlternateScreen)?;
        let term = ratatui::Terminal::new(ratatui::backend::CrosstermBackend::new(out))?;
        Ok(Screen { term: Some(term) })
    }

    /// Draws `jog`; an error means the terminal is gone.
    fn draw(&mut self, jog: &Jog, title: &str) -> std::io::Result<()> {
        if let Some(t) = &mut self.term {
            t.draw(|f| ui::draw(f, jog, title))?;
        }
        Ok(())
    }
}

impl Drop for Screen {
    /// Restores the terminal where it still can: on one that hung up,
    /// nothing is written (ratatui's own drop would report the failure on
    /// standard error, which may be gone too).
    fn drop(&mut self) {
        let Some(mut term) = self.term.take() else {
            return;
        };
        let left = ratatui::crossterm::execute!(
            term.backend_mut(),
            ratatui::crossterm::terminal::LeaveAlternateScreen
        );
        let _ = ratatui::crossterm::terminal::disable_raw_mode();
        if left.is_ok() && term.show_cursor().is_ok() {
            drop(term);
        } else {
            std::mem::forget(term);
        }
    }
}
