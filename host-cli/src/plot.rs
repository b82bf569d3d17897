//! Fonts for plots: plotters lays text out with a font registered at run
//! time (no fontconfig); the first of the usual system fonts found is used.

use anyhow::{Result, anyhow};
use std::sync::OnceLock;

const CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();

/// Registers a system font as "sans-serif", once.
///
/// # Errors
/// If no font is found.
pub fn register_font() -> Result<()> {
    FONT.get_or_init(|| {
        for path in CANDIDATES {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(
                    "sans-serif",
                    plotters::style::FontStyle::Normal,
                    bytes,
                )
                .is_ok()
                {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no font to label the plot with (looked for {} and others); install fonts-dejavu-core",
            CANDIDATES.first().unwrap_or(&"")
        ))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}
