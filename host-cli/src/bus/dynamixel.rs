//! ROBOTIS Dynamixel, Protocol 2.0 (X series), after the e-Manual: ping
//! and broadcast ping, Read, Write, Reboot and Clear, the control table's
//! items by address.

use super::{Client, Found, Health, Port, bit_names, model_name};
use anyhow::{Result, anyhow, bail};
use servoease::proto::dynamixel::{self as codec, BROADCAST, Packet};
use std::time::Duration;

/// The Dynamixel client.
pub struct Dynamixel;

/// Model numbers (each model's e-Manual, Model Number at address 0).
const MODELS: &[(u16, &str)] = &[
    (1020, "XM430-W350"),
    (1060, "XL430-W250"),
    (1070, "XC430-W150"),
    (1120, "XM540-W270"),
    (1190, "XL330-M077"),
    (1200, "XL330-M288"),
];

/// The Baud Rate item's settings (address 8), 0 to 7.
const SETTINGS: [u32; 8] = [
    9600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
];

/// Fastest first.
const SCAN: [u32; 8] = [
    4_500_000, 4_000_000, 3_000_000, 2_000_000, 1_000_000, 115_200, 57_600, 9600,
];

/// Hardware Error Status (address 70), bit 0 first.
const HARDWARE_ERRORS: [&str; 6] = [
    "Input Voltage Error",
    "",
    "Overheating Error",
    "Motor Encoder Error",
    "Electrical Shock Error",
    "Overload Error",
];

/// A status packet's error numbers (its low 7 bits).
fn status_error(e: u8) -> String {
    match e & 0x7F {
        1 => "Result Fail".into(),
        2 => "Instruction Error".into(),
        3 => "CRC Error".into(),
        4 => "Data Range Error".into(),
        5 => "Data Length Error".into(),
        6 => "Data Limit Error".into(),
        7 => "Access Error".into(),
        n => format!("error {n}"),
    }
}

mod at {
    pub(super) const MODEL: u16 = 0;
    pub(super) const ID: u16 = 7;
    pub(super) const BAUD: u16 = 8;
    pub(super) const TORQUE_ENABLE: u16 = 64;
    pub(super) const HARDWARE_ERROR: u16 = 70;
    pub(super) const MOVING: u16 = 122;
}

impl Dynamixel {
    /// Sends `p` and returns the status packets that come within `window`
    /// (all of them when `many`, else the first from `p.id`).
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
            |s: &Packet| s.as_status().map(|_| s.id),
        )
    }

    /// Reads `len` bytes at `addr` of servo `id`: the data, and the status
    /// packet's error byte.
    fn read(&self, port: &mut Port, id: u8, addr: u16, len: u16) -> Result<(Vec<u8>, u8)> {
        let what = format!("a read of address {addr}");
        let (error, data) = self.status(port, &Packet::read(id, addr, len), &what)?;
        if data.len() != usize::from(len) {
            bail!("ID {id} answered {} bytes to a read of {len}", data.len());
        }
        Ok((data, error))
    }

    /// Writes `data` at `addr` of servo `id` and waits for its status.
    fn write(&self, port: &mut Port, id: u8, addr: u16, data: &[u8]) -> Result<()> {
        let p = Packet::write(id, addr, data).map_err(|e| anyhow!("encoding: {e}"))?;
        self.status(port, &p, &format!("a write of address {addr}"))
            .map(|_| ())
    }

    /// An instruction without parameters to read back (Reboot, Clear).
    fn instruction(
        &self,
        port: &mut Port,
        id: u8,
        inst: u8,
        params: &[u8],
        what: &str,
    ) -> Result<()> {
        let p = Packet::new(id, inst, params).map_err(|e| anyhow!("encoding: {e}"))?;
        self.status(port, &p, what).map(|_| ())
    }

    /// Sends `p` to its servo alone and takes its status: the error byte
    /// and the parameters, or an error naming `what` was refused.
    fn status(&self, port: &mut Port, p: &Packet, what: &str) -> Result<(u8, Vec<u8>)> {
        let got = self.ask(port, p, None, false)?;
        let (error, data) = got
            .first()
            .and_then(Packet::as_status)
            .ok_or_else(|| port.no_answer(p.id))?;
        if error & 0x7F != 0 {
            bail!("ID {} refused {what}: {}", p.id, status_error(error));
        }
        Ok((error, data.to_vec()))
    }
}

/// A ping's status parameters: model number (2 bytes) and firmware.
fn found(s: &Packet) -> Option<Found> {
    let (_, p) = s.as_status()?;
    let model = u16::from_le_bytes([*p.first()?, *p.get(1)?]);
    Some(Found {
        id: s.id,
        model: model_name(MODELS, model),
        model_number: Some(model),
        firmware: p.get(2).map(|f| format!("{f}")),
    })
}

impl Client for Dynamixel {
    fn protocol(&self) -> &'static str {
        "dynamixel"
    }

    fn bauds(&self) -> &'static [u32] {
        &SCAN
    }

    fn broadcasts(&self) -> bool {
        true
    }

    fn find(&mut self, port: &mut Port, ids: &[u8]) -> Result<Vec<Found>> {
        // Every servo answers in ID order; the window is the SDK's
        // broadcastPing's: 14-byte statuses from 252 IDs, 3 ms each, and
        // 16 ms.
        let window = port.bytes_time(14 * 252) + Duration::from_millis(3 * 252 + 16);
        let got = self.ask(port, &Packet::ping(BROADCAST), Some(window), true)?;
        let mut v: Vec<Found> = got
            .iter()
            .filter_map(found)
            .filter(|f| ids.contains(&f.id))
            .collect();
        v.sort_by_key(|f| f.id);
        v.dedup_by_key(|f| f.id);
        Ok(v)
    }

    fn ping(&mut self, port: &mut Port, id: u8) -> Result<Option<Found>> {
        let got = self.ask(port, &Packet::ping(id), None, false)?;
        Ok(got.first().and_then(found))
    }

    fn set_id(&mut self, port: &mut Port, id: u8, new: u8) -> Result<()> {
        if new > 252 {
            bail!("{new} is not a Dynamixel ID (0 to 252)");
        }
        // EEPROM items are written with torque off.
        self.write(port, id, at::TORQUE_ENABLE, &[0])?;
        // The status of an ID write may come from either ID: any will do,
        // the caller's ping at the new ID is the check.
        let p = Packet::write(id, at::ID, &[new]).map_err(|e| anyhow!("encoding: {e}"))?;
        self.ask(port, &p, None, true)?;
        Ok(())
    }

    fn set_baud(&mut self, port: &mut Port, id: u8, baud: u32) -> Result<()> {
        let Some(k) = SETTINGS.iter().position(|&b| b == baud) else {
            bail!(
                "a Dynamixel X runs at {}, not {baud} baud",
                SETTINGS.map(|b| b.to_string()).join(", ")
            );
        };
        self.write(port, id, at::TORQUE_ENABLE, &[0])?;
        self.write(port, id, at::BAUD, &[k as u8])
    }

    fn health(&mut self, port: &mut Port, id: u8) -> Result<Health> {
        let (torque, alert) = self.read(port, id, at::TORQUE_ENABLE, 1)?;
        let (hw, _) = self.read(port, id, at::HARDWARE_ERROR, 1)?;
        // Moving (122) to Present Temperature (146) in one read.
        let (d, _) = self.read(port, id, at::MOVING, 25)?;
        let u8_at = |a: usize| d.get(a - 122).copied().unwrap_or(0);
        let i16_at = |a: usize| i16::from_le_bytes([u8_at(a), u8_at(a + 1)]);
        let i32_at =
            |a: usize| i32::from_le_bytes([u8_at(a), u8_at(a + 1), u8_at(a + 2), u8_at(a + 3)]);
        let (model, _) = self.read(port, id, at::MODEL, 2)?;
        let model = u16::from_le_bytes([
            model.first().copied().unwrap_or(0),
            model.get(1).copied().unwrap_or(0),
        ]);
        let pos = i32_at(132);
        let mut h = Health {
            torque: torque.first().map(|&t| t == 1),
            ..Health::default()
        };
        let r = &mut h.readings;
        r.push((
            "Model".into(),
            format!("{} ({model})", model_name(MODELS, model)),
        ));
        r.push((
            "Present Position".into(),
            format!("{pos} ({:.1}°)", f64::from(pos) * 360.0 / 4096.0),
        ));
        r.push((
            "Present Velocity".into(),
            format!(
                "{} ({:.1} rpm)",
                i32_at(128),
                f64::from(i32_at(128)) * 0.229
            ),
        ));
        r.push((
            "Present Load".into(),
            format!("{} ({:.1} %)", i16_at(126), f64::from(i16_at(126)) * 0.1),
        ));
        r.push((
            "Present Input Voltage".into(),
            format!("{:.1} V", f64::from(i16_at(144)) * 0.1),
        ));
        r.push(("Present Temperature".into(), format!("{} °C", u8_at(146))));
        r.push((
            "Moving".into(),
            if u8_at(122) == 1 { "yes" } else { "no" }.into(),
        ));
        r.push((
            "Torque Enable".into(),
            if h.torque == Some(true) { "on" } else { "off" }.into(),
        ));
        let hw = hw.first().copied().unwrap_or(0);
        r.push(("Hardware Error Status".into(), format!("{hw:#04x}")));
        h.errors = bit_names(hw, &HARDWARE_ERRORS);
        if alert & 0x80 != 0 && h.errors.is_empty() {
            h.errors.push("Alert (status packet)".into());
        }
        Ok(h)
    }

    fn reboot(&mut self, port: &mut Port, id: u8) -> Result<()> {
        self.instruction(port, id, 0x08, &[], "Reboot")
    }

    fn clear(&mut self, port: &mut Port, id: u8) -> Result<()> {
        // Clear, option 0x01: the multi-turn position, then the fixed
        // bytes "DXL\"" the e-Manual gives.
        self.instruction(port, id, 0x10, &[0x01, 0x44, 0x58, 0x4C, 0x22], "Clear")
    }
}
