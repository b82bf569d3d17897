//! Serial ports: the ones there are (`servoease ports`), and opening one
//! by path for the stream, the simulator's clients and jog.

use anyhow::{Context, Result, anyhow};
use std::io::Write;
use std::time::Duration;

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

/// Opens a port by path, listing the ports there are if it does not exist.
///
/// # Errors
/// A missing port (with the list), or the open failing.
pub fn open(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>> {
    // A Unix port is a file; a Windows one (COM3) is a name the system
    // lists.
    let ports = || serialport::available_ports().unwrap_or_default();
    let exists = if cfg!(unix) {
        std::path::Path::new(path).exists()
    } else {
        let bare = path.trim_start_matches(r"\\.\");
        ports()
            .iter()
            .any(|p| p.port_name.eq_ignore_ascii_case(bare))
    };
    if !exists {
        let names: Vec<String> = ports().into_iter().map(|p| p.port_name).collect();
        let avail = if names.is_empty() {
            "none found".to_string()
        } else {
            names.join(", ")
        };
        return Err(anyhow!("no such port {path} (available: {avail})"));
    }
    serialport::new(path, baud)
        .timeout(Duration::from_millis(100))
        .open()
        .with_context(|| format!("opening {path} at {baud} baud"))
}
