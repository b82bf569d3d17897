//! What goes on the wire each tick, per protocol: setpoint frames,
//! start-up and on-stop frames, and the position queries of `--verify`.

use crate::motion::{Axis, Controller, MaestroVariant, Protocol};
use anyhow::{Result, anyhow, bail};
use servoease::Mapped;
use servoease::proto::{dynamixel, feetech, lx16a, maestro, ssc32};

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

    /// The position query, and how many reply bytes to expect.
    pub fn query(&self, out: &mut Vec<u8>) -> Result<usize> {
        match self.ctl.protocol {
            Protocol::Maestro => {
                for a in &self.axes {
                    self.maestro(&maestro::Command::GetPosition { channel: a.channel }, out)?;
                }
                Ok(2 * self.axes.len())
            }
            Protocol::Ssc32 => {
                let chs = self.axes.iter().map(|a| a.channel).collect();
                let mut buf = [0u8; 200];
                let n = ssc32::encode(&ssc32::Command::QueryPulse(chs), &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                Ok(self.axes.len())
            }
            Protocol::Dynamixel => {
                let ids: Vec<u8> = self.axes.iter().map(|a| a.channel).collect();
                let p = dynamixel::Packet::sync_read(dynamixel::PRESENT_POSITION, 4, &ids)?;
                let mut buf = [0u8; 600];
                let n = dynamixel::encode(&p, &mut buf)?;
                out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                // Each status: header 4, id, len 2, inst, error, 4 data, crc 2 (no stuffing of small values assumed; read by decoder).
                Ok(15 * self.axes.len())
            }
            Protocol::Lx16a => {
                for a in &self.axes {
                    let mut buf = [0u8; 16];
                    let n = lx16a::encode(a.channel, &lx16a::Message::PosRead, &mut buf)?;
                    out.extend_from_slice(buf.get(..n).unwrap_or(&[]));
                }
                Ok(8 * self.axes.len())
            }
            Protocol::Feetech => bail!("--verify: reading Feetech positions back is not supported"),
        }
    }

    /// Controller-unit positions from a query's reply, in axis order.
    pub fn parse_reply(&self, reply: &[u8]) -> Result<Vec<i32>> {
        match self.ctl.protocol {
            Protocol::Maestro => Ok(reply
                .chunks_exact(2)
                .map(|c| {
                    i32::from(u16::from_le_bytes([
                        c.first().copied().unwrap_or(0),
                        c.get(1).copied().unwrap_or(0),
                    ]))
                })
                .collect()),
            Protocol::Ssc32 => Ok(reply
                .iter()
                .map(|&b| i32::from(ssc32::decode_pulse_reply(b)))
                .collect()),
            Protocol::Dynamixel => {
                let mut d = dynamixel::Decoder::new();
                let mut by_id = std::collections::HashMap::new();
                for &b in reply {
                    if let Some(Ok(p)) = d.push(b)
                        && let Some((_, data)) = p.as_status()
                        && let Ok(four) = <[u8; 4]>::try_from(data)
                    {
                        by_id.insert(p.id, i32::from_le_bytes(four));
                    }
                }
                self.axes
                    .iter()
                    .map(|a| {
                        by_id.get(&a.channel).copied().ok_or_else(|| {
                            anyhow!("no Present Position reply from ID {}", a.channel)
                        })
                    })
                    .collect()
            }
            Protocol::Lx16a => {
                let mut d = lx16a::Decoder::new();
                let mut by_id = std::collections::HashMap::new();
                for &b in reply {
                    if let Some(Ok((id, lx16a::Message::PosReply(v)))) = d.push(b) {
                        by_id.insert(id, i32::from(v));
                    }
                }
                self.axes
                    .iter()
                    .map(|a| {
                        by_id
                            .get(&a.channel)
                            .copied()
                            .ok_or_else(|| anyhow!("no position reply from servo {}", a.channel))
                    })
                    .collect()
            }
            Protocol::Feetech => bail!("not supported"),
        }
    }
}
