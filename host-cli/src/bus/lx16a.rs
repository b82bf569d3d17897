//! HiWonder LX-16A, after the "Bus Servo Communication Protocol": each
//! `_READ` command answered by the servo addressed, `_WRITE`s unanswered.
//! There is no broadcast ping (a read to ID 254 is answered by a lone
//! servo only: several would answer at once), so a scan asks each ID; no
//! model number, firmware version, fault register or baud rate setting
//! (115 200 only).

use super::{Client, Found, Health, Port};
use anyhow::{Result, anyhow, bail};
use servoease::proto::lx16a::{Decoder, Frame};

/// The LX-16A client.
pub struct Lx16a;

mod cmd {
    pub(super) const ID_WRITE: u8 = 13;
    pub(super) const ID_READ: u8 = 14;
    pub(super) const TEMP_MAX_LIMIT_READ: u8 = 25;
    pub(super) const TEMP_READ: u8 = 26;
    pub(super) const VIN_READ: u8 = 27;
    pub(super) const POS_READ: u8 = 28;
    pub(super) const VIN_LIMIT_READ: u8 = 23;
    pub(super) const LOAD_OR_UNLOAD_READ: u8 = 32;
    pub(super) const LED_ERROR_READ: u8 = 36;
}

/// Its one rate.
const BAUDS: [u32; 1] = [115_200];

impl Lx16a {
    /// Sends `command` to `id` and returns the `len` parameter bytes of its
    /// answer, if one comes.
    fn read(&self, port: &mut Port, id: u8, command: u8, len: usize) -> Result<Option<Vec<u8>>> {
        let f = Frame::new(id, command, &[]).map_err(|e| anyhow!("encoding: {e}"))?;
        let mut buf = [0u8; 16];
        let n = f.encode(&mut buf).map_err(|e| anyhow!("encoding: {e}"))?;
        let mut dec = Decoder::new();
        let mut got = None;
        let wait = port.answer;
        port.ask(buf.get(..n).unwrap_or(&[]), wait, |b| {
            if let Some(Ok(r)) = dec.push_frame(b)
                && r.command == command
                && r.params().len() == len
                && (id == servoease::proto::lx16a::BROADCAST || r.id == id)
            {
                got = Some(r.params().to_vec());
                return true;
            }
            false
        })?;
        Ok(got)
    }

    fn must(&self, port: &mut Port, id: u8, command: u8, len: usize) -> Result<Vec<u8>> {
        self.read(port, id, command, len)?.ok_or_else(|| {
            anyhow!(
                "no answer from ID {id} on {} at {} baud",
                port.path,
                port.baud
            )
        })
    }
}

fn word(d: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([
        d.get(i).copied().unwrap_or(0),
        d.get(i + 1).copied().unwrap_or(0),
    ])
}

impl Client for Lx16a {
    fn protocol(&self) -> &'static str {
        "lx16a"
    }

    fn bauds(&self) -> &'static [u32] {
        &BAUDS
    }

    fn broadcasts(&self) -> bool {
        false
    }

    fn find(&mut self, port: &mut Port, ids: &[u8]) -> Result<Vec<Found>> {
        let mut v = Vec::new();
        for &id in ids
            .iter()
            .filter(|&&id| id < servoease::proto::lx16a::BROADCAST)
        {
            if let Some(f) = self.ping(port, id)? {
                v.push(f);
            }
        }
        Ok(v)
    }

    fn ping(&mut self, port: &mut Port, id: u8) -> Result<Option<Found>> {
        Ok(self.read(port, id, cmd::ID_READ, 1)?.map(|_| Found {
            id,
            model: "LX-16A".into(),
            model_number: None,
            firmware: None,
        }))
    }

    fn set_id(&mut self, port: &mut Port, id: u8, new: u8) -> Result<()> {
        if new > 253 {
            bail!("{new} is not an LX-16A ID (0 to 253)");
        }
        let f = Frame::new(id, cmd::ID_WRITE, &[new]).map_err(|e| anyhow!("encoding: {e}"))?;
        let mut buf = [0u8; 16];
        let n = f.encode(&mut buf).map_err(|e| anyhow!("encoding: {e}"))?;
        // No answer to a write: the check is the caller's ping at `new`.
        port.send(buf.get(..n).unwrap_or(&[]))
    }

    fn set_baud(&mut self, _port: &mut Port, _id: u8, baud: u32) -> Result<()> {
        if baud == 115_200 {
            return Ok(());
        }
        bail!("an LX-16A runs at 115200 baud only, not {baud}")
    }

    fn health(&mut self, port: &mut Port, id: u8) -> Result<Health> {
        let pos = word(&self.must(port, id, cmd::POS_READ, 2)?, 0) as i16;
        let mv = word(&self.must(port, id, cmd::VIN_READ, 2)?, 0);
        let temp = self.must(port, id, cmd::TEMP_READ, 1)?;
        let temp = temp.first().copied().unwrap_or(0);
        let limit = self.must(port, id, cmd::TEMP_MAX_LIMIT_READ, 1)?;
        let limit = limit.first().copied().unwrap_or(0);
        let vin = self.must(port, id, cmd::VIN_LIMIT_READ, 4)?;
        let (vlo, vhi) = (word(&vin, 0), word(&vin, 2));
        let load = self.must(port, id, cmd::LOAD_OR_UNLOAD_READ, 1)?;
        let alarm = self.must(port, id, cmd::LED_ERROR_READ, 1)?;
        let mut h = Health {
            torque: load.first().map(|&l| l == 1),
            ..Health::default()
        };
        let r = &mut h.readings;
        r.push(("Model".into(), "LX-16A".into()));
        r.push((
            "Position".into(),
            format!("{pos} ({:.1}°)", f64::from(pos) * 0.24),
        ));
        r.push((
            "Input Voltage".into(),
            format!("{:.2} V", f64::from(mv) / 1000.0),
        ));
        r.push(("Temperature".into(), format!("{temp} °C (limit {limit})")));
        r.push((
            "Load".into(),
            if h.torque == Some(true) {
                "loaded (torque on)"
            } else {
                "unloaded (torque off)"
            }
            .into(),
        ));
        r.push((
            "LED Alarm".into(),
            super::bit_names(
                alarm.first().copied().unwrap_or(0),
                &["over temperature", "over voltage", "locked rotor"],
            )
            .join(", "),
        ));
        // The servo has no fault register: its faults are its readings
        // past their limits.
        if temp >= limit {
            h.errors
                .push(format!("over temperature ({temp} °C, limit {limit} °C)"));
        }
        if mv < vlo || mv > vhi {
            h.errors
                .push(format!("input voltage {mv} mV outside {vlo}–{vhi} mV"));
        }
        Ok(h)
    }

    fn reboot(&mut self, _port: &mut Port, _id: u8) -> Result<()> {
        bail!("an LX-16A has no reboot command (power-cycle the servo)")
    }

    fn clear(&mut self, _port: &mut Port, _id: u8) -> Result<()> {
        bail!("an LX-16A has no clear command")
    }
}
