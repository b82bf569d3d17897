//! Feetech STS and SCS servos, after their memory tables: ping and
//! broadcast ping, Read and Write, the ID and baud rate behind Lock.

use super::{Client, Found, Health, Port, bit_names, model_name};
use anyhow::{Result, anyhow, bail};
use servoease::heapless;
use servoease::proto::feetech::{self as codec, BROADCAST, Packet};
use std::time::Duration;

/// The Feetech client. The series (byte order) of each servo is told by
/// its model number.
#[derive(Default)]
pub struct Feetech;

/// Model numbers (address 3). The STS models keep words little-endian,
/// the SCS big-endian.
const STS: &[(u16, &str)] = &[(777, "STS3215"), (2825, "STS3250")];
const SCS: &[(u16, &str)] = &[(1284, "SCS0009")];

/// The Baud Rate item's settings (address 6), 0 to 7, fastest first.
const SETTINGS: [u32; 8] = [
    1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400,
];

/// The status byte and Status item (65), bit 0 first.
const STATUS: [&str; 6] = [
    "Input Voltage Error",
    "Angle Sensor Error",
    "Overheat Error",
    "Overcurrent Error",
    "",
    "Overload Error",
];

mod at {
    pub(super) const FIRMWARE: u8 = 0;
    pub(super) const MODEL: u8 = 3;
    pub(super) const ID: u8 = 5;
    pub(super) const BAUD: u8 = 6;
    pub(super) const TORQUE_ENABLE: u8 = 40;
    pub(super) const STS_LOCK: u8 = 55;
    pub(super) const SCS_LOCK: u8 = 48;
    pub(super) const PRESENT_POSITION: u8 = 56;
}

/// Whether the words are big-endian (SCS), and the model's name.
fn series(raw: [u8; 2]) -> (bool, u16, String) {
    let le = u16::from_le_bytes(raw);
    let be = u16::from_be_bytes(raw);
    if SCS.iter().any(|m| m.0 == be) && !STS.iter().any(|m| m.0 == le) {
        (true, be, model_name(SCS, be))
    } else {
        (false, le, model_name(STS, le))
    }
}

/// A sign-and-magnitude value, the sign in bit `bit`.
fn signed(v: u16, bit: u8) -> i32 {
    let m = i32::from(v & ((1 << bit) - 1));
    if v & (1 << bit) != 0 { -m } else { m }
}

impl Feetech {
    /// Sends `p`; the status packets within `window` (all when `many`,
    /// else the first from `p.id`).
    fn ask(
        &self,
        port: &mut Port,
        p: &Packet,
        window: Option<Duration>,
        many: bool,
    ) -> Result<Vec<Packet>> {
        let mut buf = [0u8; 300];
        let n = codec::encode(p, &mut buf).map_err(|e| anyhow!("encoding: {e}"))?;
        let request = buf.get(..n).unwrap_or(&[]);
        port.ask_replies(
            request,
            (window, many),
            codec::Decoder::new(),
            p.id,
            |s: &Packet| Some(s.id),
        )
    }

    /// `len` bytes at `addr` of servo `id`, and its status byte.
    fn read(&self, port: &mut Port, id: u8, addr: u8, len: u8) -> Result<(Vec<u8>, u8)> {
        let got = self.ask(port, &Packet::read(id, addr, len), None, false)?;
        let s = got.first().ok_or_else(|| port.no_answer(id))?;
        if s.params.len() != usize::from(len) {
            bail!(
                "ID {id} answered {} bytes to a read of {len}",
                s.params.len()
            );
        }
        Ok((s.params.to_vec(), s.instruction))
    }

    /// Writes `data` at `addr` of servo `id` and waits for its status.
    fn write(&self, port: &mut Port, id: u8, addr: u8, data: &[u8]) -> Result<()> {
        let mut params = heapless::Vec::new();
        params
            .push(addr)
            .and_then(|()| params.extend_from_slice(data).map_err(|_| 0))
            .map_err(|_| anyhow!("{} bytes are too many for one write", data.len()))?;
        let p = Packet {
            id,
            instruction: codec::WRITE,
            params,
        };
        let got = self.ask(port, &p, None, false)?;
        got.first().map(|_| ()).ok_or_else(|| port.no_answer(id))
    }

    /// Lock's address for servo `id` (by its series).
    fn lock(&self, port: &mut Port, id: u8) -> Result<u8> {
        let (raw, _) = self.read(port, id, at::MODEL, 2)?;
        let raw = [
            raw.first().copied().unwrap_or(0),
            raw.get(1).copied().unwrap_or(0),
        ];
        Ok(if series(raw).0 {
            at::SCS_LOCK
        } else {
            at::STS_LOCK
        })
    }

    /// Writes an EEPROM item of servo `id`: torque off, Lock 0, the item.
    /// The caller locks it again where it then answers (a new ID, a new
    /// rate). Returns Lock's address.
    fn eeprom(&self, port: &mut Port, id: u8, addr: u8, value: u8) -> Result<u8> {
        let lock = self.lock(port, id)?;
        self.write(port, id, at::TORQUE_ENABLE, &[0])?;
        self.write(port, id, lock, &[0])?;
        self.write(port, id, addr, &[value])?;
        Ok(lock)
    }
}

impl Client for Feetech {
    fn protocol(&self) -> &'static str {
        "feetech"
    }

    fn bauds(&self) -> &'static [u32] {
        &SETTINGS
    }

    fn broadcasts(&self) -> bool {
        true
    }

    fn find(&mut self, port: &mut Port, ids: &[u8]) -> Result<Vec<Found>> {
        // LeRobot's broadcast ping's window: 6-byte statuses from 253 IDs,
        // 3 ms each, and 16 ms.
        let ping = Packet {
            id: BROADCAST,
            instruction: codec::PING,
            params: heapless::Vec::new(),
        };
        let window = port.bytes_time(6 * 253) + Duration::from_millis(3 * 253 + 16);
        let got = self.ask(port, &ping, Some(window), true)?;
        let mut answered: Vec<u8> = got
            .iter()
            .map(|p| p.id)
            .filter(|id| ids.contains(id))
            .collect();
        answered.sort_unstable();
        answered.dedup();
        let mut v = Vec::new();
        for id in answered {
            if let Some(f) = self.ping(port, id)? {
                v.push(f);
            }
        }
        Ok(v)
    }

    fn ping(&mut self, port: &mut Port, id: u8) -> Result<Option<Found>> {
        let ping = Packet {
            id,
            instruction: codec::PING,
            params: heapless::Vec::new(),
        };
        if self.ask(port, &ping, None, false)?.is_empty() {
            return Ok(None);
        }
        let (raw, _) = self.read(port, id, at::MODEL, 2)?;
        let (fw, _) = self.read(port, id, at::FIRMWARE, 2)?;
        let raw = [
            raw.first().copied().unwrap_or(0),
            raw.get(1).copied().unwrap_or(0),
        ];
        let (_, number, name) = series(raw);
        Ok(Some(Found {
            id,
            model: name,
            model_number: Some(number),
            firmware: Some(format!(
                "{}.{}",
                fw.first().copied().unwrap_or(0),
                fw.get(1).copied().unwrap_or(0)
            )),
        }))
    }

    fn set_id(&mut self, port: &mut Port, id: u8, new: u8) -> Result<()> {
        if new > 253 {
            bail!("{new} is not a Feetech ID (0 to 253)");
        }
        let lock = self.lock(port, id)?;
        self.write(port, id, at::TORQUE_ENABLE, &[0])?;
        self.write(port, id, lock, &[0])?;
        // The status of an ID write may come from either ID: any will do,
        // the lock written at the new ID is the check.
        let mut params = heapless::Vec::new();
        params
            .extend_from_slice(&[at::ID, new])
            .map_err(|_| anyhow!("encoding the ID write"))?;
        let p = Packet {
            id,
            instruction: codec::WRITE,
            params,
        };
        self.ask(port, &p, None, true)?;
        self.write(port, new, lock, &[1])
    }

    fn set_baud(&mut self, port: &mut Port, id: u8, baud: u32) -> Result<()> {
        let Some(k) = SETTINGS.iter().position(|&b| b == baud) else {
            bail!(
                "a Feetech servo runs at {}, not {baud} baud",
                SETTINGS.map(|b| b.to_string()).join(", ")
            );
        };
        let lock = self.eeprom(port, id, at::BAUD, k as u8)?;
        // Locked again at the new rate, where it now answers.
        let old = port.baud;
        port.set_baud(baud)?;
        let relocked = self.write(port, id, lock, &[1]);
        port.set_baud(old)?;
        relocked
    }

    fn health(&mut self, port: &mut Port, id: u8) -> Result<Health> {
        let (raw, _) = self.read(port, id, at::MODEL, 2)?;
        let raw = [
            raw.first().copied().unwrap_or(0),
            raw.get(1).copied().unwrap_or(0),
        ];
        let (big, number, name) = series(raw);
        let word = |d: &[u8], i: usize| {
            let b = [
                d.get(i).copied().unwrap_or(0),
                d.get(i + 1).copied().unwrap_or(0),
            ];
            if big {
                u16::from_be_bytes(b)
            } else {
                u16::from_le_bytes(b)
            }
        };
        let (torque, _) = self.read(port, id, at::TORQUE_ENABLE, 1)?;
        // Present Position (56) to Moving (66).
        let (d, status_byte) = self.read(port, id, at::PRESENT_POSITION, 11)?;
        let top = if big { 1024.0 } else { 4096.0 };
        let pos = signed(word(&d, 0), 15);
        let status = d.get(9).copied().unwrap_or(0);
        let mut h = Health {
            torque: torque.first().map(|&t| t != 0),
            ..Health::default()
        };
        let r = &mut h.readings;
        r.push(("Model".into(), format!("{name} ({number})")));
        r.push((
            "Present Position".into(),
            format!("{pos} ({:.1}°)", f64::from(pos) * 360.0 / top),
        ));
        r.push((
            "Present Speed".into(),
            format!("{}", signed(word(&d, 2), 15)),
        ));
        let load = signed(word(&d, 4), 10);
        r.push((
            "Present Load".into(),
            format!("{load} ({:.1} %)", f64::from(load) * 0.1),
        ));
        r.push((
            "Present Voltage".into(),
            format!("{:.1} V", f64::from(d.get(6).copied().unwrap_or(0)) * 0.1),
        ));
        r.push((
            "Present Temperature".into(),
            format!("{} °C", d.get(7).copied().unwrap_or(0)),
        ));
        r.push((
            "Moving".into(),
            if d.get(10).copied().unwrap_or(0) != 0 {
                "yes"
            } else {
                "no"
            }
            .into(),
        ));
        r.push((
            "Torque Enable".into(),
            if h.torque == Some(true) { "on" } else { "off" }.into(),
        ));
        r.push(("Status".into(), format!("{status:#04x}")));
        h.errors = bit_names(status | status_byte, &STATUS);
        Ok(h)
    }

    fn reboot(&mut self, _port: &mut Port, _id: u8) -> Result<()> {
        bail!("Feetech servos have no Reboot instruction (power-cycle the servo)")
    }

    fn clear(&mut self, _port: &mut Port, _id: u8) -> Result<()> {
        bail!("Feetech servos have no Clear instruction")
    }
}
