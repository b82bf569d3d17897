//! Reading positions back for `--verify`: the replies to a query (raw or
//! framed), the retry, and what a tick puts on the line.

use super::*;

/// Reads the replies to one position query.
pub trait Replies {
    /// Bytes the replies take when all come.
    fn expected(&self) -> usize;
    /// Feeds one byte; `true` once every reply is in.
    fn push(&mut self, byte: u8) -> bool;
    /// What came: `(channel, value)` pairs, and replies with a bad checksum.
    fn finish(self: Box<Self>) -> Answer;
}

/// Positions read back by one query.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Answer {
    /// `(channel, value)` for each good reply.
    pub positions: Vec<(u8, i32)>,
    /// Replies rejected for a bad checksum.
    pub bad_checksums: u32,
}

/// Replies of a fixed number of bytes per channel without framing or
/// checksum (Maestro, SSC-32): all or nothing, as a lost byte would shift
/// every value after it.
pub struct RawReplies {
    pub(crate) channels: Vec<u8>,
    pub(crate) per: usize,
    pub(crate) got: Vec<u8>,
    pub(crate) decode: fn(&[u8]) -> i32,
}

impl RawReplies {
    /// `per` bytes a channel, decoded by `decode`.
    pub fn new(channels: &[u8], per: usize, decode: fn(&[u8]) -> i32) -> Self {
        RawReplies {
            channels: channels.to_vec(),
            per,
            got: Vec::with_capacity(per * channels.len()),
            decode,
        }
    }
}

impl Replies for RawReplies {
    fn expected(&self) -> usize {
        self.per * self.channels.len()
    }

    fn push(&mut self, byte: u8) -> bool {
        self.got.push(byte);
        self.got.len() >= self.expected()
    }

    fn finish(self: Box<Self>) -> Answer {
        let mut a = Answer::default();
        if self.got.len() == self.expected() && self.per > 0 {
            for (&ch, c) in self.channels.iter().zip(self.got.chunks_exact(self.per)) {
                a.positions.push((ch, (self.decode)(c)));
            }
        }
        a
    }
}

/// Replies in frames with a checksum (the bus servos'): fed through the
/// protocol's decoder, each good frame giving `position(frame)`, each bad
/// checksum counted, done when every channel has answered.
pub struct FramedReplies<D: servoease::proto::Decoder> {
    pub(crate) dec: D,
    pub(crate) left: usize,
    pub(crate) expected: usize,
    pub(crate) answer: Answer,
    pub(crate) position: fn(&D::Frame) -> Option<(u8, i32)>,
}

impl<D: servoease::proto::Decoder> FramedReplies<D> {
    /// Replies of `per` bytes from each of `n` channels, read by `dec`.
    pub fn new(dec: D, n: usize, per: usize, position: fn(&D::Frame) -> Option<(u8, i32)>) -> Self {
        FramedReplies {
            dec,
            left: n,
            expected: per * n,
            answer: Answer::default(),
            position,
        }
    }
}

impl<D: servoease::proto::Decoder> Replies for FramedReplies<D> {
    fn expected(&self) -> usize {
        self.expected
    }

    fn push(&mut self, byte: u8) -> bool {
        match self.dec.push(byte) {
            Some(Ok(frame)) => {
                if let Some(p) = (self.position)(&frame) {
                    self.answer.positions.push(p);
                    self.left = self.left.saturating_sub(1);
                }
            }
            Some(Err(servoease::proto::CodecError::Checksum)) => {
                // A reply came, corrupted: not one to wait for any longer.
                self.answer.bad_checksums += 1;
                self.left = self.left.saturating_sub(1);
            }
            _ => {}
        }
        self.left == 0
    }

    fn finish(self: Box<Self>) -> Answer {
        self.answer
    }
}

/// Positions read back in one tick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadBack {
    /// Controller units per axis, `None` where no good reply came.
    pub values: Vec<Option<i32>>,
    /// Replies rejected for a bad checksum (retries included).
    pub bad_checksums: u32,
    /// Axes asked again after no good reply to the first query.
    pub retried: u32,
    /// Axes with no good reply after the retry.
    pub lost: u32,
}

impl ReadBack {
    /// Nothing read back for `n` axes.
    pub fn nothing(n: usize) -> Self {
        ReadBack {
            values: vec![None; n],
            bad_checksums: 0,
            retried: 0,
            lost: n as u32,
        }
    }
}

/// Reads the positions of `channels` back through `p` on `port`: the
/// query, then its replies within a timeout fitted to `baud` and the
/// device's reply delay; what is missing is asked for once more. Lost and
/// corrupted replies are counted, not fatal. Waits for all of it, and for
/// the line to go quiet after a lost reply ([`Reader`] does the same a
/// tick's time at a time).
///
/// # Errors
/// Only I/O errors other than a timeout (the port failed or vanished), or a
/// protocol that cannot read positions back.
pub fn read_back(
    p: &dyn Protocol,
    channels: &[u8],
    baud: u32,
    port: &mut dyn serialport::SerialPort,
) -> Result<ReadBack> {
    let mut r = Reader::default();
    let until = Instant::now() + Duration::from_secs(3600);
    loop {
        if let Some((rb, _)) = r.poll(p, channels, baud, port, until, &[])? {
            // After a lost reply, the line quiet before the next query.
            r.settle(port, until)?;
            return Ok(rb);
        }
    }
}

/// Positions read back across ticks, so that a reply never holds up the
/// stream's clock: [`Reader::poll`] works on the read-back until the time
/// it is given (the next frame's) and goes on at the next call where it
/// left off. A round asks every channel (each alone where the protocol
/// wants that), waits for each reply up to twice what the line and the
/// reply delays take plus 250 ms, asks once more for what is missing
/// (after the line has gone quiet, so that a late reply is not taken for
/// the new query's) and ends with the line quiet again if a reply was
/// lost.
#[derive(Default)]
pub struct Reader {
    round: Option<Round>,
    state: State,
}

/// One round of queries.
struct Round {
    values: Vec<Option<i32>>,
    bad_checksums: u32,
    retried: u32,
    /// 0 for the first queries, 1 for the ones asked again.
    attempt: u8,
    /// Queries of this attempt still to send (indices into the channels).
    groups: std::collections::VecDeque<Vec<usize>>,
    /// The line time of the last query and its replies.
    line: Duration,
    /// What was sent in the frame before the first query.
    sent: Vec<i32>,
}

#[derive(Default)]
enum State {
    /// Nothing on the line: the next query may go.
    #[default]
    Idle,
    /// A query's replies awaited until `deadline`.
    Asking {
        replies: Box<dyn Replies>,
        group: Vec<usize>,
        deadline: Instant,
    },
    /// Dropping what arrives until the line has been quiet for `quiet`
    /// (since `since`), or until `give_up`.
    Settling {
        quiet: Duration,
        since: Instant,
        give_up: Instant,
    },
}

/// The queries of one attempt at `which` channels: one, or one a servo.
fn groups(p: &dyn Protocol, which: Vec<usize>) -> std::collections::VecDeque<Vec<usize>> {
    if p.one_query_per_servo() {
        which.into_iter().map(|k| vec![k]).collect()
    } else {
        std::iter::once(which).collect()
    }
}

impl State {
    /// Quiet for twice `line` plus 20 ms, giving up after half a second.
    fn settling(line: Duration) -> State {
        let now = Instant::now();
        State::Settling {
            quiet: 2 * line + Duration::from_millis(20),
            since: now,
            give_up: now + Duration::from_millis(500),
        }
    }
}

impl Reader {
    /// Works on reading `channels` back until `until`: `Some` once a
    /// round has ended (what it read, and `sent`, the values of the frame
    /// it began after), `None` while one is under way. A round begins at
    /// the first call after the last ended.
    ///
    /// # Errors
    /// As [`read_back`].
    pub fn poll(
        &mut self,
        p: &dyn Protocol,
        channels: &[u8],
        baud: u32,
        port: &mut dyn serialport::SerialPort,
        until: Instant,
        sent: &[i32],
    ) -> Result<Option<(ReadBack, Vec<i32>)>> {
        let mut buf = [0u8; 256];
        loop {
            let now = Instant::now();
            match &mut self.state {
                State::Settling { .. } => {
                    if !self.settle(port, until)? {
                        return Ok(None);
                    }
                }
                State::Asking {
                    replies,
                    deadline,
                    group,
                } => {
                    let done = if now >= *deadline {
                        true
                    } else if now >= until {
                        return Ok(None);
                    } else {
                        let wait = (*deadline).min(until) - now;
                        match read_some(port, wait, &mut buf)? {
                            Some(bytes) => bytes.iter().any(|&b| replies.push(b)),
                            None => Instant::now() >= *deadline,
                        }
                    };
                    if done {
                        let group = std::mem::take(group);
                        let State::Asking { replies, .. } =
                            std::mem::replace(&mut self.state, State::Idle)
                        else {
                            continue;
                        };
                        if let Some(round) = self.round.as_mut() {
                            round.take(replies.finish(), &group, channels);
                        }
                    }
                }
                State::Idle => {
                    let round = match self.round.as_mut() {
                        Some(r) => r,
                        None => {
                            // A reply that came too late to the last
                            // round must not be taken for this one's.
                            let _ = port.clear(serialport::ClearBuffer::Input);
                            self.round.insert(Round {
                                values: vec![None; channels.len()],
                                bad_checksums: 0,
                                retried: 0,
                                attempt: 0,
                                groups: groups(p, (0..channels.len()).collect()),
                                line: Duration::ZERO,
                                sent: sent.to_vec(),
                            })
                        }
                    };
                    if let Some(group) = round.groups.pop_front() {
                        let chs: Vec<u8> = group
                            .iter()
                            .filter_map(|&k| channels.get(k).copied())
                            .collect();
                        let mut q = Vec::new();
                        let replies = p.query(&chs, &mut q).ok_or_else(|| {
                            anyhow!("{} positions cannot be read back", p.info().name)
                        })??;
                        port.write_all(&q)?;
                        // Twice what the line and the reply delays take,
                        // plus LATE: a reply is late rather than lost when
                        // the host was not scheduled or a USB adapter held
                        // it. Only a reply that never comes costs the wait
                        // (a corrupted one ends it), and the stream's frames
                        // go on meanwhile.
                        let line = reply_time(p, q.len(), replies.expected(), chs.len(), baud);
                        round.line = line;
                        self.state = State::Asking {
                            replies,
                            group,
                            deadline: Instant::now() + 2 * line + LATE,
                        };
                        continue;
                    }
                    let missing: Vec<usize> = (0..channels.len())
                        .filter(|&k| round.values.get(k).is_some_and(Option::is_none))
                        .collect();
                    if !missing.is_empty() && round.attempt == 0 {
                        // Asked once more, once the first replies can no
                        // longer be on their way.
                        round.attempt = 1;
                        round.retried = missing.len() as u32;
                        round.groups = groups(p, missing);
                        self.state = State::settling(round.line);
                        continue;
                    }
                    let Some(round) = self.round.take() else {
                        continue;
                    };
                    let lost = round.values.iter().filter(|v| v.is_none()).count() as u32;
                    if lost > 0 {
                        // Likewise before the next round's query.
                        self.state = State::settling(round.line);
                    }
                    let rb = ReadBack {
                        values: round.values,
                        bad_checksums: round.bad_checksums,
                        retried: round.retried,
                        lost,
                    };
                    return Ok(Some((rb, round.sent)));
                }
            }
        }
    }

    /// Lets the line go quiet (dropping what arrives) until `until`, if
    /// the state says to: whether it has (the state is then `Idle`).
    fn settle(&mut self, port: &mut dyn serialport::SerialPort, until: Instant) -> Result<bool> {
        let mut buf = [0u8; 256];
        while let State::Settling {
            quiet,
            since,
            give_up,
        } = &mut self.state
        {
            let now = Instant::now();
            let quiet_until = *since + *quiet;
            if now >= quiet_until || now >= *give_up {
                let _ = port.clear(serialport::ClearBuffer::Input);
                self.state = State::Idle;
                break;
            }
            if now >= until {
                return Ok(false);
            }
            let wait = quiet_until.min(*give_up).min(until) - now;
            if read_some(port, wait, &mut buf)?.is_some() {
                *since = Instant::now();
            }
        }
        Ok(true)
    }
}

impl Round {
    /// The answer to the query for `group`.
    fn take(&mut self, answer: Answer, group: &[usize], channels: &[u8]) {
        self.bad_checksums += answer.bad_checksums;
        for (ch, v) in answer.positions {
            if let Some(k) = group
                .iter()
                .copied()
                .find(|&k| channels.get(k) == Some(&ch))
                && let Some(slot) = self.values.get_mut(k)
            {
                *slot = Some(v);
            }
        }
    }
}

/// How much later than the line's own time a reply may come before it is
/// taken for lost.
const LATE: Duration = Duration::from_millis(250);

/// The time the replies of `n` channels take on the line at `baud`, with
/// the device's reply delays.
fn reply_time(p: &dyn Protocol, query: usize, expected: usize, n: usize, baud: u32) -> Duration {
    let line = (query + expected) as f64 * 10.0 / f64::from(baud.max(1));
    let delay = p.info().reply_delay.as_secs_f64() * n as f64;
    Duration::from_secs_f64(line + delay)
}

/// The bytes that arrive within `timeout` (`None` if none do), reading
/// again after a signal.
///
/// # Errors
/// The port closed or failed.
fn read_some<'b>(
    port: &mut dyn serialport::SerialPort,
    timeout: Duration,
    buf: &'b mut [u8],
) -> Result<Option<&'b [u8]>> {
    port.set_timeout(timeout)?;
    loop {
        match port.read(buf) {
            Ok(0) => return Err(anyhow!("the port closed")),
            Ok(n) => return Ok(buf.get(..n)),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(None),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
}

/// What one tick puts on the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineUse {
    /// Bytes the host sends.
    pub sent: usize,
    /// Bytes the device sends back.
    pub received: usize,
    /// Replies, each after the device's reply delay.
    pub replies: usize,
}

impl LineUse {
    /// The longest frame of `p` for `channels` whose calibrated values reach
    /// up to `widest` (only SSC-32's ASCII frames vary in length), and with
    /// `verify` the position queries and their replies.
    ///
    /// # Errors
    /// If a frame cannot be encoded.
    pub fn of(
        p: &dyn Protocol,
        channels: &[u8],
        widest: &[i32],
        tick_ms: u16,
        verify: bool,
    ) -> Result<Self> {
        let mut frame = Vec::new();
        p.frame(channels, widest, tick_ms, &mut frame)?;
        let mut u = LineUse {
            sent: frame.len(),
            received: 0,
            replies: 0,
        };
        if verify {
            let mut q = Vec::new();
            if let Some(r) = p.query(channels, &mut q) {
                u.received = r?.expected();
                u.sent += q.len();
                u.replies = if p.info().half_duplex {
                    channels.len()
                } else {
                    1
                };
            }
        }
        Ok(u)
    }

    /// Seconds the tick occupies the line at `baud` (10 bits a byte: start,
    /// 8 data, stop), the device answering after `delay` each time. The
    /// stream waits for each reply before going on, so the parts add up on
    /// full-duplex lines too.
    pub fn seconds(&self, baud: u32, delay: Duration) -> f64 {
        (self.sent + self.received) as f64 * 10.0 / f64::from(baud.max(1))
            + self.replies as f64 * delay.as_secs_f64()
    }
}
