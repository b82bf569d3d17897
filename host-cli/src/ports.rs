//! `servoease ports`: the serial ports there are.

use anyhow::{Context, Result};
use std::io::Write;

/// Writes one line per port: path and type (USB vendor/product where known).
///
/// # Errors
/// If the ports cannot be listed or written.
pub fn list(out: &mut dyn Write) -> Result<usize> {
    let ports = serialport::available_ports().context("listing serial ports")?;
    if ports.is_empty() {
        writeln!(
            out,
            "no serial ports found (try servoease sim, or stream --sim)"
        )?;
    }
    for p in &ports {
        let kind = match &p.port_type {
            serialport::SerialPortType::UsbPort(u) => {
                let mut s = format!("USB {:04x}:{:04x}", u.vid, u.pid);
                if let Some(m) = &u.manufacturer {
                    s.push_str(&format!(" {m}"));
                }
                if let Some(m) = &u.product {
                    s.push_str(&format!(" {m}"));
                }
                if let Some(m) = &u.serial_number {
                    s.push_str(&format!(" (serial {m})"));
                }
                s
            }
            serialport::SerialPortType::PciPort => "PCI".into(),
            serialport::SerialPortType::BluetoothPort => "Bluetooth".into(),
            serialport::SerialPortType::Unknown => "unknown".into(),
        };
        writeln!(out, "{}\t{kind}", p.port_name)?;
    }
    Ok(ports.len())
}
