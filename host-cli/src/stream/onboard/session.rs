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
/// Retransmission timeout bounds (Klipper's `MIN_RTO`, `MAX_RTO`).
const MIN_RTO: f64 = 0.025;
const MAX_RTO: f64 = 5.0;
/// Silence after which the MCU is taken for gone.
pub(super) const GONE_S: f64 = 1.0;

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
    pub(super) inbox: VecDeque<Message>,
    /// The sequence field of the last block heard.
    pub(super) heard_seq: Option<u8>,
    /// When blocks were last sent again.
    pub(super) last_retransmit: Option<Instant>,
}

impl Session {
    pub(super) fn new(
        port: Box<dyn serialport::SerialPort>,
        log: Option<csv::Writer<std::fs::File>>,
    ) -> Self {
        let now = Instant::now();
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

    /// Sends `messages` in one new block.
    pub(super) fn send(&mut self, messages: &[Message]) -> Result<()> {
        let mut payload = [0u8; link::MAX_PAYLOAD];
        let n = link::encode_messages(messages, &mut payload).map_err(|e| anyhow!("{e}"))?;
        let mut buf = [0u8; link::MAX_BLOCK];
        let seq = self.send_seq;
        let len = link::encode_block((seq & u64::from(SEQ_MASK)) as u8, &payload[..n], &mut buf)
            .map_err(|e| anyhow!("{e}"))?;
        let bytes = buf[..len].to_vec();
        self.write(&bytes)?;
        self.log("sent", seq, &bytes)?;
        self.pending.push_back(Pending {
            seq,
            bytes,
            sent: Instant::now(),
            again: false,
        });
        self.send_seq += 1;
        self.report.blocks += 1;
        Ok(())
    }

    /// Writes all of `bytes`, waiting up to a second for a slow line.
    pub(super) fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let until = Instant::now() + Duration::from_secs(1);
        let mut rest = bytes;
        while !rest.is_empty() {
            match self.port.write(rest) {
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

    /// Sends every unacked block again.
    pub(super) fn retransmit(&mut self) -> Result<()> {
        self.last_retransmit = Some(Instant::now());
        let blocks: Vec<(u64, Vec<u8>)> = self
            .pending
            .iter()
            .map(|p| (p.seq, p.bytes.clone()))
            .collect();
        let now = Instant::now();
        for (seq, bytes) in blocks {
            self.write(&bytes)?;
            self.log("sent again", seq, &bytes)?;
            self.report.retransmits += 1;
        }
        for p in &mut self.pending {
            p.sent = now;
            p.again = true;
        }
        Ok(())
    }

    /// Reads for up to `wait`, handling acks; messages go to the inbox.
    pub(super) fn poll(&mut self, wait: Duration) -> Result<()> {
        let until = Instant::now() + wait;
        let mut buf = [0u8; 512];
        loop {
            let left = until
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(1));
            self.port.set_timeout(left.min(Duration::from_millis(20)))?;
            match self.port.read(&mut buf) {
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
            // The oldest block's timer.
            if let Some(p) = self.pending.front()
                && p.sent.elapsed().as_secs_f64() > self.rto
            {
                self.rto = (self.rto * 2.0).min(MAX_RTO);
                self.retransmit()?;
            }
            // It reports at 50 Hz and answers every block: a second of
            // silence is a gone MCU (the first answer may take longer).
            let quiet = self.last_heard.elapsed().as_secs_f64();
            if quiet > GONE_S.max(self.rto * 2.0) && (self.heard_seq.is_some() || quiet > 10.0) {
                return Err(anyhow!(
                    "the MCU stopped answering ({quiet:.1} s without a word, {} blocks unacknowledged)",
                    self.pending.len()
                ));
            }
            if Instant::now() >= until {
                return Ok(());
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
            self.inbox.push_back(m);
        }
        Ok(())
    }

    /// Sends `msg` until its answer (`want`) arrives, for up to `within`.
    /// Sends the query `msg` until its answer (`want`) arrives, for up to
    /// `within`: the MCU does not send an answer twice, so a lost one is
    /// asked for again (queries are idempotent). Returns the answer and
    /// when the query it answers was sent (host seconds).
    pub(super) fn ask(
        &mut self,
        msg: Message,
        within: Duration,
        want: impl Fn(&Message) -> bool,
    ) -> Result<(Message, f64)> {
        let start = Instant::now();
        let again = Duration::from_secs_f64((4.0 * self.srtt).clamp(0.05, 0.5));
        loop {
            let sent = self.t0.elapsed().as_secs_f64();
            self.send(std::slice::from_ref(&msg))?;
            let asked = Instant::now();
            while asked.elapsed() < again {
                self.poll(Duration::from_millis(5))?;
                if let Some(i) = self.inbox.iter().position(&want)
                    && let Some(m) = self.inbox.remove(i)
                {
                    return Ok((m, sent));
                }
            }
            if start.elapsed() > within {
                return Err(anyhow!(
                    "no answer from the MCU within {:.1} s",
                    within.as_secs_f64()
                ));
            }
        }
    }
}
