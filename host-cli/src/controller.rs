//! What goes on the wire each tick, per protocol: setpoint frames,
//! start-up and on-stop frames, and the position queries of `--verify`.

use crate::motion::{Axis, Controller, MaestroVariant, Protocol};
use anyhow::{Result, anyhow, bail};
use servoease::Mapped;
use servoease::proto::{dynamixel, feetech, lx16a, maestro, ssc32};
use std::time::{Duration, Instant};

/// Builds frames for one motion's controller and axes.
pub struct Wire {
    ctl: Controller,
    axes: Vec<Axis>,
    tick_ms: u16,
}

/// What to do when a stream is stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnStop {
    /// Keep the last setpoint (send nothing more).
    Hold,
    /// Switch the outputs off (servos go limp).
    Off,
    /// Move every axis to its home position.
    Home,
}

fn fit<T: TryFrom<i32>>(v: i32, what: &str) -> Result<T> {
    T::try_from(v).map_err(|_| anyhow!("{what} {v} does not fit the protocol"))
}

impl Wire {
    /// Frames for `ctl` and `axes` at `rate_hz`.
    pub fn new(ctl: &Controller, axes: &[Axis], rate_hz: f64) -> Self {
        let tick = (1000.0 / rate_hz).round().clamp(1.0, 30_000.0);
        Wire {
            ctl: ctl.clone(),
            axes: axes.to_vec(),
            tick_ms: tick as u16,
        }
    }

    /// The baud rate the frames go out at.
    pub fn baud(&self) -> u32 {
        self.ctl.baud
    }

    /// The protocol.
    pub fn protocol(&self) -> Protocol {
        self.ctl.protocol
    }

    /// Maps user-unit positions to controller units, per axis.
    pub fn map(&self, positions: &[f64]) -> Vec<Mapped> {
        self.axes
            .iter()
            .zip(positions)
            .map(|(a, &p)| a.calibration.map(p))
            .collect()
    }

    fn maestro(&self, cmd: &maestro::Command, out: &mut Vec<u8>) -> Result<()> {
        let framing = match self.ctl.maestro_variant {
            MaestroVariant::Compact => maestro::Framing::Compact,
            MaestroVariant::Pololu(device) => maestro::Framing::Pololu { device },
        };
        let mut buf = [0u8; 64];
        let n = if self.ctl.maestro_crc {
            maestro::encode_with_crc(cmd, framing, &mut buf)?
        } else {
            maestro::encode(cmd, framing, &mut buf)?
        };
        out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
        Ok(())
    }

    /// Bytes to send once before the first setpoint: Dynamixel and Feetech
    /// servos need their torque enabled.
    pub fn preamble(&self, out: &mut Vec<u8>) -> Result<()> {
        match self.ctl.protocol {
            Protocol::Dynamixel => self.dynamixel_torque(true, out),
            Protocol::Feetech => self.feetech_torque(true, out),
            _ => Ok(()),
        }
    }

    fn dynamixel_torque(&self, on: bool, out: &mut Vec<u8>) -> Result<()> {
        let v = [u8::from(on)];
        let blocks: Vec<(u8, &[u8])> = self.axes.iter().map(|a| (a.channel, &v[..])).collect();
        let p = dynamixel::Packet::sync_write(dynamixel::TORQUE_ENABLE, 1, &blocks)?;
        let mut buf = [0u8; 600];
        let n = dynamixel::encode(&p, &mut buf)?;
        out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
        Ok(())
    }

    fn feetech_torque(&self, on: bool, out: &mut Vec<u8>) -> Result<()> {
        // Torque Enable is address 40 (0x28), one byte; a Sync Write of it.
        let mut params: servoease::heapless::Vec<u8, { feetech::MAX_PARAMS }> =
            servoease::heapless::Vec::new();
        params
            .extend_from_slice(&[0x28, 1])
            .map_err(|_| anyhow!("too many axes"))?;
        for a in &self.axes {
            params
                .extend_from_slice(&[a.channel, u8::from(on)])
                .map_err(|_| anyhow!("too many axes"))?;
        }
        let p = feetech::Packet {
            id: feetech::BROADCAST,
            instruction: feetech::SYNC_WRITE,
            params,
        };
        let mut buf = [0u8; 300];
        let n = feetech::encode(&p, &mut buf)?;
        out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
        Ok(())
    }

    /// One tick's frame for controller-unit values (one per axis).
    pub fn frame(&self, values: &[i32], out: &mut Vec<u8>) -> Result<()> {
        match self.ctl.protocol {
            Protocol::Maestro if self.ctl.maestro_multiple => {
                // One Set Multiple Targets per run of consecutive channels.
                let mut pairs: Vec<(u8, u16)> = Vec::new();
                for (a, &v) in self.axes.iter().zip(values) {
                    pairs.push((a.channel, fit(v, "target")?));
                }
                pairs.sort_by_key(|p| p.0);
                let mut k = 0;
                while k < pairs.len() {
                    let first = pairs.get(k).map_or(0, |p| p.0);
                    let mut targets: servoease::heapless::Vec<u16, { maestro::MAX_TARGETS }> =
                        servoease::heapless::Vec::new();
                    while let Some(&(ch, t)) = pairs.get(k) {
                        if usize::from(ch) != usize::from(first) + targets.len()
                            || targets.is_full()
                        {
                            break;
                        }
                        let _ = targets.push(t);
                        k += 1;
                    }
                    self.maestro(
                        &maestro::Command::SetMultipleTargets { first, targets },
                        out,
                    )?;
                }
                Ok(())
            }
            Protocol::Maestro => {
                for (a, &v) in self.axes.iter().zip(values) {
                    self.maestro(
                        &maestro::Command::SetTarget {
                            channel: a.channel,
                            target: fit(v, "target")?,
                        },
                        out,
                    )?;
                }
                Ok(())
            }
            Protocol::Ssc32 => {
                let mut servos = servoease::heapless::Vec::new();
                for (a, &v) in self.axes.iter().zip(values) {
                    servos
                        .push(ssc32::ServoMove {
                            channel: a.channel,
                            pulse_us: fit(v, "pulse")?,
                            speed: None,
                        })
                        .map_err(|_| anyhow!("more than 32 axes"))?;
                }
                let mut buf = [0u8; 600];
                let n = ssc32::encode(
                    &ssc32::Command::Move {
                        servos,
                        time_ms: Some(self.tick_ms),
                    },
                    &mut buf,
                )?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                Ok(())
            }
            Protocol::Dynamixel => {
                let data: Vec<[u8; 4]> = values
                    .iter()
                    .map(|&v| (v.max(0) as u32).to_le_bytes())
                    .collect();
                let blocks: Vec<(u8, &[u8])> = self
                    .axes
                    .iter()
                    .zip(&data)
                    .map(|(a, d)| (a.channel, &d[..]))
                    .collect();
                let mut buf = [0u8; 600];
                let n =
                    dynamixel::encode_sync_write(dynamixel::GOAL_POSITION, 4, &blocks, &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                Ok(())
            }
            Protocol::Lx16a => {
                for (a, &v) in self.axes.iter().zip(values) {
                    let m = lx16a::Message::MoveTimeWrite {
                        position: fit(v, "position")?,
                        time_ms: self.tick_ms,
                    };
                    let mut buf = [0u8; 16];
                    let n = lx16a::encode(a.channel, &m, &mut buf)?;
                    out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                }
                Ok(())
            }
            Protocol::Feetech => {
                let series = if self.ctl.feetech_scs {
                    feetech::Series::Scs
                } else {
                    feetech::Series::Sts
                };
                let mut t = Vec::new();
                for (a, &v) in self.axes.iter().zip(values) {
                    t.push((a.channel, fit::<u16>(v, "position")?));
                }
                let p = feetech::Packet::sync_write_goal(&t, series)?;
                let mut buf = [0u8; 300];
                let n = feetech::encode(&p, &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                Ok(())
            }
        }
    }

    /// Whether the protocol can switch outputs off.
    pub fn can_switch_off(&self) -> bool {
        self.ctl.protocol != Protocol::Ssc32
    }

    /// The frame that switches every output off.
    pub fn off(&self, out: &mut Vec<u8>) -> Result<()> {
        match self.ctl.protocol {
            // Target 0: "the Maestro stops sending pulses to the servo".
            Protocol::Maestro => {
                for a in &self.axes {
                    self.maestro(
                        &maestro::Command::SetTarget {
                            channel: a.channel,
                            target: 0,
                        },
                        out,
                    )?;
                }
                Ok(())
            }
            Protocol::Dynamixel => self.dynamixel_torque(false, out),
            Protocol::Feetech => self.feetech_torque(false, out),
            Protocol::Lx16a => {
                for a in &self.axes {
                    let mut buf = [0u8; 16];
                    let n =
                        lx16a::encode(a.channel, &lx16a::Message::LoadOrUnload(false), &mut buf)?;
                    out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                }
                Ok(())
            }
            Protocol::Ssc32 => bail!(
                "the SSC-32 protocol has no command that switches outputs off; use --on-stop hold or home"
            ),
        }
    }

    /// Whether `--verify` can read positions back.
    pub fn can_verify(&self) -> bool {
        self.ctl.protocol != Protocol::Feetech
    }

    /// The position query for `channels`, and how many reply bytes to
    /// expect. LX-16A servos are asked one at a time (a half-duplex bus:
    /// the next query would collide with the reply), so for them this is
    /// the query of one servo.
    fn query(&self, channels: &[u8], out: &mut Vec<u8>) -> Result<usize> {
        match self.ctl.protocol {
            Protocol::Maestro => {
                for &channel in channels {
                    self.maestro(&maestro::Command::GetPosition { channel }, out)?;
                }
                Ok(2 * channels.len())
            }
            Protocol::Ssc32 => {
                let chs = channels.iter().copied().collect();
                let mut buf = [0u8; 200];
                let n = ssc32::encode(&ssc32::Command::QueryPulse(chs), &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                Ok(channels.len())
            }
            Protocol::Dynamixel => {
                let p = dynamixel::Packet::sync_read(dynamixel::PRESENT_POSITION, 4, channels)?;
                let mut buf = [0u8; 600];
                let n = dynamixel::encode(&p, &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                // Each status: header 4, ID, length 2, instruction, error,
                // 4 data, CRC 2 (a position needs no byte stuffing).
                Ok(15 * channels.len())
            }
            Protocol::Lx16a => {
                for &id in channels {
                    let mut buf = [0u8; 16];
                    let n = lx16a::encode(id, &lx16a::Message::PosRead, &mut buf)?;
                    out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                }
                Ok(8 * channels.len())
            }
            Protocol::Feetech => bail!("--verify: reading Feetech positions back is not supported"),
        }
    }

    /// Bytes on the line per tick: the setpoint frame at its longest, and
    /// with `verify` the position queries and their replies.
    ///
    /// # Errors
    /// If a frame cannot be encoded.
    pub fn tick_bytes(&self, verify: bool) -> Result<LineUse> {
        // The longest frame: every axis at the end of its range with the
        // most digits (only SSC-32's ASCII frames vary in length).
        let widest: Vec<i32> = self
            .axes
            .iter()
            .map(|a| {
                let (lo, hi) = a.calibration.out_range();
                lo.max(hi)
            })
            .collect();
        let mut frame = Vec::new();
        self.frame(&widest, &mut frame)?;
        let mut use_ = LineUse {
            sent: frame.len(),
            received: 0,
            replies: 0,
        };
        if verify {
            let chs: Vec<u8> = self.axes.iter().map(|a| a.channel).collect();
            let mut q = Vec::new();
            use_.received = self.query(&chs, &mut q)?;
            use_.sent += q.len();
            use_.replies = match self.ctl.protocol {
                Protocol::Maestro | Protocol::Ssc32 => 1,
                _ => chs.len(),
            };
        }
        Ok(use_)
    }

    /// Reads every axis's position back: the query, then its replies within
    /// a timeout fitted to the baud rate; what is missing is asked for once
    /// more. Lost and corrupted replies are counted, not fatal.
    ///
    /// # Errors
    /// Only I/O errors other than a timeout (the port failed or vanished).
    pub fn read_back(&self, port: &mut dyn serialport::SerialPort) -> Result<ReadBack> {
        let mut rb = ReadBack {
            values: vec![None; self.axes.len()],
            bad_checksums: 0,
            retried: 0,
            lost: 0,
        };
        // A reply that came too late to the last query must not be taken
        // for this one.
        let _ = port.clear(serialport::ClearBuffer::Input);
        for attempt in 0..2 {
            let missing: Vec<usize> = (0..self.axes.len())
                .filter(|&k| rb.values.get(k).is_some_and(Option::is_none))
                .collect();
            if missing.is_empty() {
                break;
            }
            if attempt > 0 {
                rb.retried = missing.len() as u32;
            }
            if self.ctl.protocol == Protocol::Lx16a {
                for k in missing {
                    self.ask(port, &[k], &mut rb)?;
                }
            } else {
                self.ask(port, &missing, &mut rb)?;
            }
        }
        rb.lost = rb.values.iter().filter(|v| v.is_none()).count() as u32;
        Ok(rb)
    }

    /// One query for the axes `which` (indices), filling `rb`.
    fn ask(
        &self,
        port: &mut dyn serialport::SerialPort,
        which: &[usize],
        rb: &mut ReadBack,
    ) -> Result<()> {
        let chs: Vec<u8> = which
            .iter()
            .filter_map(|&k| self.axes.get(k).map(|a| a.channel))
            .collect();
        let mut q = Vec::new();
        let want = self.query(&chs, &mut q)?;
        port.write_all(&q)?;
        let deadline = Instant::now() + self.reply_timeout(q.len() + want, chs.len());
        let slot = |rb: &mut ReadBack, id: u8, v: i32| {
            if let Some(k) = which
                .iter()
                .copied()
                .find(|&k| self.axes.get(k).is_some_and(|a| a.channel == id))
                && let Some(s) = rb.values.get_mut(k)
            {
                *s = Some(v);
            }
        };
        match self.ctl.protocol {
            // Raw bytes without framing or checksum: all or nothing.
            Protocol::Maestro | Protocol::Ssc32 => {
                let mut got = Vec::with_capacity(want);
                read_until(port, deadline, |b| {
                    got.push(b);
                    got.len() >= want
                })?;
                if got.len() == want {
                    let per = want / chs.len().max(1);
                    for (&id, c) in chs.iter().zip(got.chunks_exact(per.max(1))) {
                        let v = match (c, self.ctl.protocol) {
                            ([lo, hi], Protocol::Maestro) => {
                                i32::from(maestro::decode_position([*lo, *hi]))
                            }
                            ([b], _) => i32::from(ssc32::decode_pulse_reply(*b)),
                            _ => continue,
                        };
                        slot(rb, id, v);
                    }
                }
            }
            Protocol::Dynamixel => {
                let mut d = dynamixel::Decoder::new();
                let mut left = chs.len();
                read_until(port, deadline, |b| {
                    match d.push(b) {
                        Some(Ok(p)) => {
                            if let Some((_, data)) = p.as_status()
                                && let Ok(four) = <[u8; 4]>::try_from(data)
                            {
                                slot(rb, p.id, i32::from_le_bytes(four));
                                left = left.saturating_sub(1);
                            }
                        }
                        Some(Err(servoease::proto::Error::Checksum)) => rb.bad_checksums += 1,
                        _ => {}
                    }
                    left == 0
                })?;
            }
            Protocol::Lx16a => {
                let mut d = lx16a::Decoder::new();
                read_until(port, deadline, |b| match d.push(b) {
                    Some(Ok((id, lx16a::Message::PosReply(v)))) => {
                        slot(rb, id, i32::from(v));
                        true
                    }
                    Some(Err(servoease::proto::Error::Checksum)) => {
                        rb.bad_checksums += 1;
                        false
                    }
                    _ => false,
                })?;
            }
            Protocol::Feetech => bail!("--verify: reading Feetech positions back is not supported"),
        }
        Ok(())
    }

    /// How long to wait for `replies` replies after `bytes` bytes on the
    /// line: twice what the baud rate and the device's reply delay take,
    /// plus 20 ms for the host's own scheduling.
    fn reply_timeout(&self, bytes: usize, replies: usize) -> Duration {
        let line = bytes as f64 * 10.0 / f64::from(self.ctl.baud);
        let delay = self.ctl.protocol.reply_delay().as_secs_f64() * replies as f64;
        Duration::from_secs_f64(2.0 * (line + delay)) + Duration::from_millis(20)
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
    /// Seconds the tick occupies the line at `baud` (10 bits a byte: start,
    /// 8 data, stop), the device answering after `delay` each time. The
    /// stream waits for each reply before going on, so the parts add up
    /// on full-duplex lines too.
    pub fn seconds(&self, baud: u32, delay: Duration) -> f64 {
        (self.sent + self.received) as f64 * 10.0 / f64::from(baud)
            + self.replies as f64 * delay.as_secs_f64()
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

/// Feeds bytes from `port` to `f` until it returns `true` or `deadline`
/// passes.
fn read_until(
    port: &mut dyn serialport::SerialPort,
    deadline: Instant,
    mut f: impl FnMut(u8) -> bool,
) -> Result<()> {
    let mut buf = [0u8; 256];
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Ok(());
        }
        port.set_timeout(deadline - now)?;
        match port.read(&mut buf) {
            Ok(0) => return Err(anyhow!("the port closed")),
            Ok(n) => {
                for &b in buf.get(..n).unwrap_or(&[]) {
                    if f(b) {
                        return Ok(());
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
}
