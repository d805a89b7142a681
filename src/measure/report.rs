//! The one report schema every command's `--json` writes:
//!
//! ```json
//! { "header": { "gridray": "0.1.0", "command": ["gridray", "bench", ...], "date": "2026-...Z",
//!               "device": { "name": ..., "kind": "cpu", "driver": ..., "driver_info": ...,
//!                           "vulkan": "1.3.230" },
//!               "scenes": ["builtin", ...] },
//!   "result": { ...the command's own numbers... } }
//! ```
//!
//! `device` is null for commands that open none. Stage times are `{name, median_ms, min_ms,
//! max_ms}` wherever they appear; enum values are spelled as on the command line. `--json FILE`
//! writes the file (atomically), `--json -` or a bare `--json` writes stdout.

use crate::vk::{DeviceInfo, DeviceKind};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize, Clone, Debug)]
pub struct DeviceHeader {
    pub name: String,
    pub kind: DeviceKind,
    pub driver: String,
    pub driver_info: String,
    pub vulkan: String,
}

impl From<&DeviceInfo> for DeviceHeader {
    fn from(d: &DeviceInfo) -> Self {
        DeviceHeader {
            name: d.name.clone(),
            kind: d.kind,
            driver: format!("{} {}", d.driver_name, d.driver_version),
            driver_info: d.driver_info.clone(),
            vulkan: d.api_version.clone(),
        }
    }
}

#[derive(Serialize, Clone, Debug)]
pub struct Header {
    /// gridray's version.
    pub gridray: &'static str,
    /// The command line, as given.
    pub command: Vec<String>,
    /// When the report was made (RFC 3339, UTC).
    pub date: String,
    pub device: Option<DeviceHeader>,
    pub scenes: Vec<String>,
}

impl Header {
    pub fn new(device: Option<&DeviceInfo>, scenes: Vec<String>) -> Header {
        Header {
            gridray: env!("CARGO_PKG_VERSION"),
            command: std::env::args().collect(),
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            device: device.map(DeviceHeader::from),
            scenes,
        }
    }
}

#[derive(Serialize)]
struct Document<'a, T: Serialize> {
    header: &'a Header,
    result: &'a T,
}

/// The report as JSON text.
pub fn to_json<T: Serialize>(header: &Header, result: &T) -> Result<String> {
    Ok(serde_json::to_string_pretty(&Document { header, result })?)
}

/// Writes `text` to `dest`: `-` is stdout; a file is written to a temporary and moved into place.
pub fn write_text(dest: &Path, text: &str) -> Result<()> {
    // On stdout the text ends a line, so that a shell prompt does not follow it on the same one.
    let newline = dest == Path::new("-") && !text.ends_with('\n');
    let mut out = crate::output::OutputFile::create(dest)?;
    out.write(text.as_bytes())?;
    if newline {
        out.write(b"\n")?;
    }
    out.finish()
}

/// Writes the report to `dest` (see [`write_text`]).
pub fn write_json<T: Serialize>(dest: &Path, header: &Header, result: &T) -> Result<()> {
    write_text(dest, &to_json(header, result)?)
}
