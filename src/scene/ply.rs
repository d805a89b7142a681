//! Stanford PLY (ASCII, binary little- and big-endian) through ply-rs-bw: the `vertex` element's
//! x, y, z (any numeric type) and the `face` element's index list (`vertex_indices` or
//! `vertex_index`), polygons fan-triangulated.

use super::Scene;
use crate::error::Error;
use anyhow::Result;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use std::path::Path;

fn number(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

/// The face's vertex indices, whatever integer type the list has; None for a negative index.
fn indices(p: &Property) -> Option<Vec<u32>> {
    fn all<T: Copy + TryInto<u32>>(v: &[T]) -> Option<Vec<u32>> {
        v.iter().map(|&x| x.try_into().ok()).collect()
    }
    match p {
        Property::ListChar(v) => all(v),
        Property::ListUChar(v) => all(v),
        Property::ListShort(v) => all(v),
        Property::ListUShort(v) => all(v),
        Property::ListInt(v) => all(v),
        Property::ListUInt(v) => all(v),
        _ => None,
    }
}

fn vertex(e: &DefaultElement, i: usize, path: &Path) -> Result<[f32; 3]> {
    let c = |k: &str| {
        e.get(k).and_then(number).ok_or_else(|| {
            Error::bad_file(path, format!("vertex {i} has no numeric '{k}' property"))
        })
    };
    Ok([c("x")? as f32, c("y")? as f32, c("z")? as f32])
}

/// A PLY scene from the file's bytes (already decompressed).
pub fn parse_ply(path: &Path, bytes: &[u8], name: String) -> Result<Scene> {
    let ply = Parser::<DefaultElement>::new()
        .read_ply(&mut std::io::Cursor::new(bytes))
        .map_err(|e| Error::bad_file(path, format!("not a valid PLY file ({e})")))?;
    let empty = Vec::new();
    let verts = ply.payload.get("vertex").unwrap_or(&empty);
    let faces = ply.payload.get("face").unwrap_or(&empty);
    let mut scene = Scene {
        name,
        ..Default::default()
    };
    scene.positions = verts
        .iter()
        .enumerate()
        .map(|(i, e)| vertex(e, i, path))
        .collect::<Result<_>>()?;
    for (f, e) in faces.iter().enumerate() {
        let list = e
            .get("vertex_indices")
            .or_else(|| e.get("vertex_index"))
            .ok_or_else(|| Error::bad_file(path, format!("face {f} has no vertex_indices list")))?;
        let idx = indices(list).ok_or_else(|| {
            Error::bad_file(
                path,
                format!("face {f}: vertex indices must be a list of non-negative integers"),
            )
        })?;
        for k in 1..idx.len().saturating_sub(1) {
            scene.indices.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    Ok(scene)
}
