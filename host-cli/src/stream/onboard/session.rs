//! The host's end of the link over a serial port (Klipper's
//! `serialqueue.c`): blocks numbered and framed, a window of at most
//! [`WINDOW`] in flight, retransmission on a timeout from the measured
//! round trips (RFC 6298) or at once on a nak, and the decoding of what
//! comes back.

use super::report::OnboardReport;
use anyhow::{Result, anyhow};
use servoease::proto::Decoder as _;
use servoease::proto::link::{self, BlockDecoder, Message, SEQ_MASK};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// Blocks in flight at most (Klipper's `MAX_PENDING_BLOCKS`).
pub(super) const WINDOW: usize = 12;
/// Retransmission timeout bounds: Klipper's `MIN_RTO`; its `MAX_RTO` is
/// 5 s, but here a second without a copy is a second of motion not sent
/// (on a line losing one byte in a hundred, two backed-off rounds of 5 s
/// left an M4F without a new block for 10 s).
const MIN_RTO: f64 = 0.025;
const MAX_RTO: f64 = 1.0;
/// The longest the tool stays silent towards an MCU once it has a
/// deadline ([`Session::keepalive`]). A 300 ms stall of the line leaves
/// 200 ms of the default 500 for a block to get through whole: at 1 % of
/// the bytes flipped, dropped and doubled each way, two 100 ms keepalives
/// both lost cost a run in 60 (measured); eight 5-byte blocks cannot all
/// be lost but one in millions. 200 bytes a second each way.
const KEEPALIVE: Duration = Duration::from_millis(25);
/// The longest block that counts as a keepalive: an empty one (5 bytes)
/// and little more. After a stall the copies of long blocks go out
/// back to back, and a 53-byte copy gets through whole one time in five
/// at 3 % of the bytes damaged: those copies, counted as keepalives, kept
/// the short block from going out until the MCU's deadline passed (the
/// M0's seed 4 of the fault matrix, once in CI and once here).
const KEEPALIVE_BYTES: usize = 8;
/// Silence after which the MCU is taken for gone.
pub(super) const GONE_S: f64 = 1.0;
/// Time without an ack that advances, blocks waiting, after which the
/// link is taken for broken though the MCU still reports.
pub(super) const STUCK_S: f64 = 10.0;

/// A block waiting for its ack.
pub(super) struct Pending {
    pub(super) seq: u64,
    pub(super) bytes: Vec<u8>,
    pub(super) sent: Instant,
    pub(super) again: bool,
}

/// The host's end of the link over a serial port.
pub(super) struct Session {
    pub(super) port: Box<dyn serialport::SerialPort>,
    pub(super) dec: BlockDecoder,
    /// Next sequence number to send, and the MCU's last ack (both
    /// unwrapped).
    pub(super) send_seq: u64,
    pub(super) acked: u64,
    pub(super) pending: VecDeque<Pending>,
    pub(super) srtt: f64,
    pub(super) rttvar: f64,
    pub(super) rto: f64,
    pub(super) last_heard: Instant,
    pub(super) log: Option<csv::Writer<std::fs::File>>,
    pub(super) t0: Instant,
    pub(super) report: OnboardReport,
    /// Messages heard, each with its block's ack: the host blocks the MCU
    /// had taken when it sent it are those numbered below.
    pub(super) inbox: VecDeque<(u64, Message)>,
    /// The sequence field of the last block heard.
    pub(super) heard_seq: Option<u8>,
    /// When blocks were last sent again.
    pub(super) last_retransmit: Option<Instant>,
    /// When the last poll ended: the MCU's silence counts only while the
    /// host listens.
    listened: Instant,
    /// When the last byte written will have left at the line's baud rate
    /// (Klipper's `idle_time`): a block's timer starts then, not when it
    /// was handed to the port.
    line_free: Instant,
    /// One byte's time on the line.
    byte_time: Duration,
    /// When a block was last written (the MCU's deadline for the tool's
    /// silence counts from its arrival).
    pub(super) last_sent: Instant,
    /// When a short block ([`KEEPALIVE_BYTES`]) was last written: the
    /// keepalive's clock.
    last_short: Instant,
    /// Keep the MCU hearing from the tool ([`KEEPALIVE`]): set once its
    /// `Guard` is sent.
    pub(super) keepalive: bool,
    /// What ends the stream once a status says the MCU lost this tool
    /// (`Status::LOST`), and whether one has.
    pub(super) on_lost: Option<String>,
    lost_seen: bool,
    /// When an ack last advanced, or blocks began to wait for one.
    progress: Instant,
}

impl Session {
    pub(super) fn new(
        port: Box<dyn serialport::SerialPort>,
        log: Option<csv::Writer<std::fs::File>>,
    ) -> Self {
        let now = Instant::now();
        let baud = port.baud_rate().unwrap_or(115_200).max(1);
        Session {
            port,
            dec: BlockDecoder::new(),
            send_seq: 0,
            acked: 0,
            pending: VecDeque::new(),
            srtt: 0.0,
            rttvar: 0.0,
            rto: 0.5,
            last_heard: now,
            log,
            t0: now,
            report: OnboardReport::default(),
            inbox: VecDeque::new(),
            heard_seq: None,
            last_retransmit: None,
            listened: now,
            line_free: now,
            byte_time: Duration::from_secs_f64(10.0 / f64::from(baud)),
            last_sent: now,
            last_short: now,
            keepalive: false,
            on_lost: None,
            lost_seen: false,
            progress: now,
        }
    }

    pub(super) fn log(&mut self, what: &str, seq: u64, bytes: &[u8]) -> Result<()> {
        let t = self.t0.elapsed().as_secs_f64();
        if let Some(w) = &mut self.log {
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            w.write_record([format!("{t:.6}"), what.to_string(), seq.to_string(), hex])?;
            w.flush()?;
        }
        Ok(())
    }

    /// Sends `messages` in one new block, once fewer than [`WINDOW`]
    /// blocks are in flight (reading meanwhile). Never more: sequence
    /// numbers are 4 bits, and a block 16 ahead of the MCU's next would be
    /// taken for that one (a query asked again and again while a lost
    /// segment was being sent again once did exactly that, and the segment
    /// never ran).
    pub(super) fn send(&mut self, messages: &[Message]) -> Result<()> {
        while self.send_seq - self.acked >= WINDOW as u64 {
            self.poll(Duration::from_millis(5))?;
        }
        self.send_now(messages)
    }

    /// [`Session::send`] without waiting for room: for the keepalive
    /// alone, which may take the sequence numbers between [`WINDOW`] and
    /// 15 (never 16: [`Session::send`] says why).
    fn send_now(&mut self, messages: &[Message]) -> Result<()> {
        if self.pending.is_empty() {
            self.progress = Instant::now();
        }
        let mut payload = [0u8; link::MAX_PAYLOAD];
        let n = link::encode_messages(messages, &mut payload).map_err(|e| anyhow!("{e}"))?;
        let mut buf = [0u8; link::MAX_BLOCK];
        let seq = self.send_seq;
        let len = link::encode_block((seq & u64::from(SEQ_MASK)) as u8, &payload[..n], &mut buf)
            .map_err(|e| anyhow!("{e}"))?;
        let bytes = buf[..len].to_vec();
        self.write(&bytes)?;
        self.log("sent", seq, &bytes)?;
        let sent = self.on_the_line(bytes.len());
        self.pending.push_back(Pending {
            seq,
            bytes,
            sent,
            again: false,
        });
        self.send_seq += 1;
        self.report.blocks += 1;
        Ok(())
    }

    /// Writes all of `bytes`, waiting up to a second for a slow line (a
    /// second of the host's own time: a stall of the host, stopped or
    /// starved, in the middle does not count, nor towards the MCU's
    /// silence).
    pub(super) fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let mut until = Instant::now() + Duration::from_secs(1);
        let mut rest = bytes;
        while !rest.is_empty() {
            let writing = Instant::now();
            let wrote = self.port.write(rest);
            let stall = writing
                .elapsed()
                .saturating_sub(self.port.timeout() + Duration::from_millis(100));
            if !stall.is_zero() {
                until += stall;
                self.away(stall);
            }
            match wrote {
                Ok(n) => rest = rest.get(n..).unwrap_or(&[]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) && Instant::now() < until => {}
                Err(e) => return Err(anyhow!("the MCU's line is gone ({e})")),
            }
        }
        self.port
            .flush()
            .map_err(|e| anyhow!("the MCU's line is gone ({e})"))
    }

    /// When `n` bytes written now will have left at the line's rate.
    fn on_the_line(&mut self, n: usize) -> Instant {
        let start = self.line_free.max(Instant::now());
        self.last_sent = Instant::now();
        if n <= KEEPALIVE_BYTES {
            self.last_short = self.last_sent;
        }
        self.line_free = start + self.byte_time * u32::try_from(n).unwrap_or(u32::MAX);
        self.line_free
    }

    /// Sends every unacked block again; each one's timer starts when its
    /// copy has left.
    pub(super) fn retransmit(&mut self) -> Result<()> {
        let blocks: Vec<(u64, Vec<u8>)> = self
            .pending
            .iter()
            .map(|p| (p.seq, p.bytes.clone()))
            .collect();
        let mut left = Vec::with_capacity(blocks.len());
        for (seq, bytes) in blocks {
            left.push(self.send_again(seq, &bytes)?);
        }
        for (p, at) in self.pending.iter_mut().zip(left) {
            p.sent = at;
            p.again = true;
        }
        self.last_retransmit = Some(self.line_free);
        Ok(())
    }

    /// Sends the shortest unacked block again (its timer as it was).
    fn resend_shortest(&mut self) -> Result<()> {
        let Some(p) = self.pending.iter_mut().min_by_key(|p| p.bytes.len()) else {
            return Ok(());
        };
        p.again = true;
        let (seq, bytes) = (p.seq, p.bytes.clone());
        self.send_again(seq, &bytes).map(|_| ())
    }

    /// Writes a copy of block `seq`, logged and counted; returns when it
    /// will have left.
    fn send_again(&mut self, seq: u64, bytes: &[u8]) -> Result<Instant> {
        self.write(bytes)?;
        self.log("sent again", seq, bytes)?;
        self.report.retransmits += 1;
        Ok(self.on_the_line(bytes.len()))
    }

    /// Reads for up to `wait`, handling acks; messages go to the inbox.
    pub(super) fn poll(&mut self, wait: Duration) -> Result<()> {
        // A host that was not listening (stopped, or starved of the CPU)
        // heard nothing: that time is not the MCU's silence.
        let away = self.listened.elapsed();
        self.away(away);
        let until = Instant::now() + wait;
        let mut buf = [0u8; 512];
        loop {
            let left = until
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(1));
            let timeout = left.min(Duration::from_millis(20));
            self.port.set_timeout(timeout)?;
            let reading = Instant::now();
            let read = self.port.read(&mut buf);
            self.away(reading.elapsed().saturating_sub(timeout));
            let heard = Instant::now();
            match read {
                Ok(0) => {}
                Ok(n) => {
                    let mut blocks = Vec::new();
                    self.dec.feed(&buf[..n], |r| blocks.push(r));
                    for b in blocks.into_iter().flatten() {
                        self.block(&b)?;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                // A hang-up reads as a broken pipe: said in words, so that
                // it is not taken for stdout closing.
                Err(e) => return Err(anyhow!("the MCU's line is gone ({e})")),
            }
            // The MCU acts on this tool's silence after its deadline
            // (`Guard`): however full the window and however backed off
            // the timer, a short block goes out every `KEEPALIVE`: an
            // empty one, the shortest there is, taken and acked like any
            // (in order, it is heard; out of order, a block before it
            // lost, its nak brings the copies sooner).
            if self.keepalive && self.last_short.elapsed() > KEEPALIVE {
                if self.send_seq - self.acked < u64::from(SEQ_MASK) {
                    self.send_now(&[])?;
                } else {
                    // No sequence number left: the shortest block in
                    // flight once more (a repeat is heard too), long or
                    // not: the keepalive's clock starts again either way.
                    self.resend_shortest()?;
                    self.last_short = Instant::now();
                }
            }
            // The MCU gave up on this tool: nothing sent now is taken
            // for the plan, and a caller waiting for room must not wait.
            if self.lost_seen
                && let Some(why) = &self.on_lost
            {
                return Err(anyhow!("{why}"));
            }
            // The oldest block's timer.
            if let Some(p) = self.pending.front()
                && p.sent.elapsed().as_secs_f64() > self.rto
            {
                self.rto = (self.rto * 2.0).min(MAX_RTO);
                self.retransmit()?;
            }
            // A stall since the read (the host stopped while it handled
            // what it read, or sent) is not the MCU's silence either.
            self.away(heard.elapsed());
            // It reports at 50 Hz and answers every block: a second of
            // silence is a gone MCU (the first answer may take longer).
            let quiet = self.last_heard.elapsed().as_secs_f64();
            if quiet > GONE_S.max(self.rto * 2.0) && (self.heard_seq.is_some() || quiet > 10.0) {
                return Err(anyhow!(
                    "the MCU stopped answering ({quiet:.1} s without a word, {} blocks unacknowledged)",
                    self.pending.len()
                ));
            }
            // It reports, but takes nothing: its receive side is stuck,
            // or nothing gets through the line towards it.
            let waiting = self.progress.elapsed().as_secs_f64();
            if !self.pending.is_empty() && waiting > STUCK_S {
                return Err(anyhow!(
                    "the MCU has taken none of the blocks sent to it for {waiting:.1} s, though it still reports ({} blocks unacknowledged, {} sent again in all): its receive side is stuck, or the line towards it loses everything",
                    self.pending.len(),
                    self.report.retransmits
                ));
            }
            if Instant::now() >= until {
                self.listened = Instant::now();
                return Ok(());
            }
        }
    }

    /// Takes `gap` (time the host was not scheduled) out of the MCU's
    /// silence, if it is long enough to be a stall rather than jitter.
    /// Blocks in flight are timed from now: their round trips were not
    /// being listened for either.
    fn away(&mut self, gap: Duration) {
        if gap > Duration::from_millis(100) {
            let now = Instant::now();
            self.last_heard = (self.last_heard + gap).min(now);
            self.progress = (self.progress + gap).min(now);
            for p in &mut self.pending {
                p.sent = (p.sent + gap).min(now);
            }
        }
    }

    pub(super) fn block(&mut self, b: &link::Block) -> Result<()> {
        self.last_heard = Instant::now();
        self.heard_seq = Some(b.seq);
        let seq = self.acked + u64::from(b.seq.wrapping_sub((self.acked & 15) as u8) & SEQ_MASK);
        if seq != self.acked && seq <= self.send_seq {
            // Acks every block below seq; a round trip from one sent once.
            while let Some(p) = self.pending.front() {
                if p.seq >= seq {
                    break;
                }
                if !p.again {
                    let rtt = p.sent.elapsed().as_secs_f64();
                    if self.srtt == 0.0 {
                        (self.srtt, self.rttvar) = (rtt, rtt / 2.0);
                    } else {
                        self.rttvar = 0.75 * self.rttvar + 0.25 * (self.srtt - rtt).abs();
                        self.srtt = 0.875 * self.srtt + 0.125 * rtt;
                    }
                    self.rto = (self.srtt + (4.0 * self.rttvar).max(0.001)).clamp(MIN_RTO, MAX_RTO);
                }
                self.pending.pop_front();
            }
            self.acked = seq;
            self.progress = Instant::now();
            // New ground: the backed-off timeout returns to the measured
            // one (a lossy line would otherwise double it to 5 s).
            if self.srtt > 0.0 {
                self.rto = (self.srtt + (4.0 * self.rttvar).max(0.001)).clamp(MIN_RTO, MAX_RTO);
            }
        } else if seq == self.acked && b.payload.is_empty() && !self.pending.is_empty() {
            // A repeated ack is a nak: the MCU lost a block. Sent again at
            // once, unless blocks were sent again less than two round trips
            // ago: their copies are still on their way, and each one the
            // MCU took out of order would draw a nak of its own (Klipper's
            // ignore_nak_seq, by time: on a lossy line a copy is lost too,
            // and its nak must count).
            self.report.naks += 1;
            let settled = self
                .last_retransmit
                .is_none_or(|t| t.elapsed().as_secs_f64() > (2.0 * self.srtt).max(0.02));
            if settled {
                self.retransmit()?;
            }
        }
        if !b.payload.is_empty() {
            self.log("received", seq, &b.payload)?;
        }
        for m in link::messages(&b.payload).flatten() {
            if let Message::Status(st) = &m
                && st.flags & link::Status::LOST != 0
            {
                self.lost_seen = true;
            }
            self.inbox.push_back((self.acked, m));
        }
        Ok(())
    }

    /// Sends the query `msg` until its answer (`want`) arrives, for up to
    /// `within`: the MCU does not send an answer twice, so a lost one is
    /// asked for again (queries are idempotent). Returns the answer and
    /// when the query it answers was sent (host seconds); `None` if none
    /// came within `within`.
    pub(super) fn ask(
        &mut self,
        msg: Message,
        within: Duration,
        want: impl Fn(&Message) -> bool,
    ) -> Result<Option<(Message, f64)>> {
        let start = Instant::now();
        let again = Duration::from_secs_f64((4.0 * self.srtt).clamp(0.05, 0.5));
        loop {
            let sent = self.t0.elapsed().as_secs_f64();
            self.send(std::slice::from_ref(&msg))?;
            let asked = Instant::now();
            while asked.elapsed() < again {
                self.poll(Duration::from_millis(5))?;
                if let Some(i) = self.inbox.iter().position(|(_, m)| want(m))
                    && let Some((_, m)) = self.inbox.remove(i)
                {
                    return Ok(Some((m, sent)));
                }
            }
            if start.elapsed() > within {
                return Ok(None);
            }
        }
    }
}
