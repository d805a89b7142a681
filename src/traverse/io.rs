//! RAYS and HITS files.
//!
//! RAYS: little-endian float32, 8 per ray, no header: `ox oy oz tmin dx dy dz tmax`.
//! HITS: 16 bytes per ray in ray order: float32 t (+inf on a miss), uint32 triangle index
//! (0xFFFFFFFF on a miss), float32 u, v with p = (1-u-v) v0 + u v1 + v v2 (0 on a miss).

use super::{Hit, Ray};
use crate::error::Error;
use anyhow::{bail, Context as _, Result};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

pub const RAY_BYTES: u64 = 32;
pub const HIT_BYTES: u64 = 16;

/// Reads a RAYS file in batches after checking its size.
pub struct RayReader {
    reader: BufReader<File>,
    pub total: u64,
    pub read: u64,
    path: PathBuf,
}

impl RayReader {
    pub fn open(path: &Path) -> Result<RayReader> {
        let file = File::open(path)
            .with_context(|| format!("{}: cannot open the ray file", path.display()))?;
        let len = file
            .metadata()
            .with_context(|| format!("{}: cannot read its size", path.display()))?
            .len();
        if len == 0 {
            return Err(Error::bad_file(path, "the ray file is empty").into());
        }
        if len % RAY_BYTES != 0 {
            return Err(Error::bad_file(
                path,
                format!("{len} bytes is not a whole number of 32-byte rays (8 float32 each)"),
            )
            .into());
        }
        Ok(RayReader {
            reader: BufReader::new(file),
            total: len / RAY_BYTES,
            read: 0,
            path: path.to_path_buf(),
        })
    }

    /// Up to `max` further rays; empty at the end.
    pub fn next_batch(&mut self, max: usize) -> Result<Vec<Ray>> {
        let n = (self.total - self.read).min(max as u64) as usize;
        let mut bytes = vec![0u8; n * RAY_BYTES as usize];
        self.reader.read_exact(&mut bytes).with_context(|| {
            format!(
                "{}: read failed after {} rays",
                self.path.display(),
                self.read
            )
        })?;
        self.read += n as u64;
        // Stored little-endian; convert explicitly so big-endian hosts read the same rays.
        Ok(bytes
            .chunks_exact(32)
            .map(|c| {
                let f = |i: usize| {
                    f32::from_le_bytes([c[4 * i], c[4 * i + 1], c[4 * i + 2], c[4 * i + 3]])
                };
                Ray {
                    origin: [f(0), f(1), f(2)],
                    tmin: f(3),
                    dir: [f(4), f(5), f(6)],
                    tmax: f(7),
                }
            })
            .collect())
    }
}

pub fn write_rays(path: &Path, rays: &[Ray]) -> Result<()> {
    let mut w = crate::output::OutputFile::create(path)?;
    for r in rays {
        for v in [
            r.origin[0],
            r.origin[1],
            r.origin[2],
            r.tmin,
            r.dir[0],
            r.dir[1],
            r.dir[2],
            r.tmax,
        ] {
            w.write(&v.to_le_bytes())?;
        }
    }
    w.finish()
}

pub fn encode_hits(hits: &[Hit], out: &mut Vec<u8>) {
    for h in hits {
        out.extend_from_slice(&h.t.to_le_bytes());
        out.extend_from_slice(&h.id.to_le_bytes());
        out.extend_from_slice(&h.u.to_le_bytes());
        out.extend_from_slice(&h.v.to_le_bytes());
    }
}

pub fn read_hits(path: &Path) -> Result<Vec<Hit>> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if !(bytes.len() as u64).is_multiple_of(HIT_BYTES) {
        bail!("{}: not a whole number of 16-byte hits", path.display());
    }
    Ok(bytes
        .chunks_exact(16)
        .map(|c| {
            let w = |i: usize| [c[4 * i], c[4 * i + 1], c[4 * i + 2], c[4 * i + 3]];
            Hit {
                t: f32::from_le_bytes(w(0)),
                id: u32::from_le_bytes(w(1)),
                u: f32::from_le_bytes(w(2)),
                v: f32::from_le_bytes(w(3)),
            }
        })
        .collect())
}
