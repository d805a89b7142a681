//! Wavefront OBJ through tobj: polygons fan-triangulated, objects concatenated in file order,
//! `.gz` files decompressed on the fly, materials from the .mtl when it is present, corner normals
//! from `vn` where every face gives them.

use super::Scene;
use crate::error::Error;
use anyhow::{anyhow, Context as _, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Largest decompressed size a gzip'd scene may have: 64 times its compressed size plus 256 MiB
/// (OBJ text compresses 3-6x; a gzip bomb compresses hundreds of times), unless
/// `GRIDRAY_MAX_SCENE_BYTES` allows more.
fn decompressed_limit(compressed: u64) -> u64 {
    std::env::var("GRIDRAY_MAX_SCENE_BYTES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(compressed.saturating_mul(64).saturating_add(256 << 20))
}

/// The file's bytes: gzip (recognised by its magic number, every member of a multi-member file,
/// as `cat a.gz b.gz` makes) decompressed up to `decompressed_limit`, a UTF-8 byte-order mark
/// dropped.
pub(super) fn read_text(path: &Path) -> Result<Vec<u8>> {
    let origin = path.display();
    let meta = std::fs::metadata(path).with_context(|| format!("{origin}: cannot open"))?;
    if meta.is_dir() {
        return Err(Error::bad_file(path, "is a directory, not a scene file").into());
    }
    let mut file =
        BufReader::new(File::open(path).with_context(|| format!("{origin}: cannot open"))?);
    let gz = file
        .fill_buf()
        .map(|b| b.starts_with(&[0x1f, 0x8b]))
        .unwrap_or(false);
    let mut text = Vec::new();
    if gz {
        let limit = decompressed_limit(meta.len());
        flate2::bufread::MultiGzDecoder::new(file)
            .take(limit + 1)
            .read_to_end(&mut text)
            .map_err(|e| Error::bad_file(path, format!("corrupt gzip data ({e})")))?;
        if text.len() as u64 > limit {
            return Err(Error::bad_file(
                path,
                format!("decompresses to more than {limit} bytes from {} (a gzip bomb?); set GRIDRAY_MAX_SCENE_BYTES to allow more", meta.len()),
            )
            .into());
        }
    } else {
        file.read_to_end(&mut text)
            .map_err(|e| Error::bad_file(path, format!("cannot read ({e})")))?;
    }
    if text.starts_with(&[0xef, 0xbb, 0xbf]) {
        text.drain(..3);
    }
    Ok(text)
}

pub fn load_obj(path: &Path) -> Result<Scene> {
    parse_obj(path, read_text(path)?)
}

/// An OBJ scene from the file's text (already decompressed); materials are read beside `path`.
/// The first face line whose vertex index resolves to no vertex of the file: positive indices
/// count from the file's first vertex (wherever the face stands), negative ones back from the last
/// vertex before the face.
fn unresolved_face(text: &[u8]) -> Option<(usize, i64, usize)> {
    let lines = || text.split(|&b| b == b'\n');
    let total = lines()
        .filter(|l| l.starts_with(b"v ") || l.starts_with(b"v\t"))
        .count();
    let mut before = 0usize;
    for (n, line) in lines().enumerate() {
        if line.starts_with(b"v ") || line.starts_with(b"v\t") {
            before += 1;
        } else if line.starts_with(b"f ") || line.starts_with(b"f\t") {
            let line = String::from_utf8_lossy(line);
            for tok in line.split_whitespace().skip(1) {
                let Some(Ok(i)) = tok.split('/').next().map(str::parse::<i64>) else {
                    continue; // malformed tokens are the parser's to report
                };
                let ok = (i > 0 && i as usize <= total)
                    || (i < 0 && i.unsigned_abs() as usize <= before);
                if !ok {
                    return Some((n + 1, i, if i < 0 { before } else { total }));
                }
            }
        }
    }
    None
}

pub(super) fn parse_obj(path: &Path, text: Vec<u8>) -> Result<Scene> {
    let origin = path.display().to_string();
    if let Some((line, index, count)) = unresolved_face(&text) {
        return Err(Error::bad_file(
            path,
            format!(
                "line {line}: face vertex {index} does not resolve ({count} vertices to refer to)"
            ),
        )
        .into());
    }
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = tobj::load_obj_buf(&mut text.as_slice(), &opts, |mtl| {
        let p = dir.join(mtl);
        let f = File::open(&p).map_err(|_| tobj::LoadError::OpenFileFailed)?;
        tobj::load_mtl_buf(&mut BufReader::new(f))
    })
    .map_err(|e| anyhow!("{origin}: not a valid OBJ file ({e})"))?;
    let (palette, have_materials) = match materials {
        Ok(m) if !m.is_empty() => (
            m.iter().map(|m| material(m, &dir)).collect::<Vec<_>>(),
            true,
        ),
        Ok(_) => (Vec::new(), false),
        Err(e) => {
            eprintln!("gridray: {origin}: materials not loaded ({e}); shading in grey");
            (Vec::new(), false)
        }
    };
    let mut scene = Scene {
        name: scene_name(path),
        materials: palette,
        ..Default::default()
    };
    let (mut normals_lost, mut uvs_lost) = (false, false);
    for m in &models {
        let mesh = &m.mesh;
        if mesh.positions.len() % 3 != 0 || mesh.indices.len() % 3 != 0 {
            return Err(anyhow!(
                "{origin}: object '{}' has malformed geometry",
                m.name
            ));
        }
        let base = scene.positions.len() as u32;
        scene
            .positions
            .extend(mesh.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
        let tris = mesh
            .indices
            .chunks_exact(3)
            .map(|t| [base + t[0], base + t[1], base + t[2]]);
        let count = mesh.indices.len() / 3;
        scene.indices.extend(tris);
        // Corner normals (`vn`) and texture coordinates (`vt`) where every face of every object
        // gives them; a file that gives them for some objects only keeps none.
        let before = scene.indices.len() - count;
        let attr = |what| {
            format!(
                "{origin}: object '{}' has a {what} index out of range",
                m.name
            )
        };
        corner_attr(
            &mut scene.normals,
            &mut normals_lost,
            &mesh.normal_indices,
            &mesh.normals,
            before,
            mesh.indices.len(),
        )
        .map_err(|_| anyhow!(attr("normal")))?;
        corner_attr(
            &mut scene.texcoords,
            &mut uvs_lost,
            &mesh.texcoord_indices,
            &mesh.texcoords,
            before,
            mesh.indices.len(),
        )
        .map_err(|_| anyhow!(attr("texture coordinate")))?;
        if have_materials {
            let id = mesh.material_id.map(|i| i as u32).unwrap_or(u32::MAX);
            scene.material.extend(std::iter::repeat_n(id, count));
        }
    }
    if normals_lost {
        scene.normals.clear();
    }
    if uvs_lost {
        scene.texcoords.clear();
    }
    scene.validate(&origin)?;
    Ok(scene)
}

/// Appends an object's per-corner attribute (`N` floats per value, `index` per corner into
/// `values`) to `dst`, which holds it for the `before` triangles so far; an object without it
/// (or a scene that already lost it) clears it and marks it lost. Err: an index out of range.
fn corner_attr<const N: usize>(
    dst: &mut Vec<[f32; N]>,
    lost: &mut bool,
    index: &[u32],
    values: &[f32],
    before: usize,
    corners: usize,
) -> Result<(), ()> {
    if *lost || index.len() != corners || values.is_empty() || dst.len() != 3 * before {
        dst.clear();
        *lost = true;
        return Ok(());
    }
    for &i in index {
        let k = N * i as usize;
        let v = values.get(k..k + N).ok_or(())?;
        dst.push(std::array::from_fn(|c| v[c]));
    }
    Ok(())
}

/// A material from its MTL entry; `map_Kd` is resolved beside the OBJ file.
fn material(m: &tobj::Material, dir: &Path) -> super::Material {
    let d = super::Material::default();
    let ke = m
        .emissive
        .or_else(|| {
            let v: Vec<f32> = m
                .unknown_param
                .get("Ke")?
                .split_whitespace()
                .filter_map(|t| t.parse().ok())
                .collect();
            (v.len() == 3).then(|| [v[0], v[1], v[2]])
        })
        .unwrap_or([0.0; 3]);
    super::Material {
        name: m.name.clone(),
        kd: m.diffuse.unwrap_or(d.kd),
        ks: m.specular.unwrap_or([0.0; 3]),
        ns: m.shininess.unwrap_or(0.0),
        ke,
        ior: m.optical_density.unwrap_or(1.5),
        dissolve: m.dissolve.unwrap_or(1.0),
        illum: m.illumination_model.map(u32::from).unwrap_or(2),
        map_kd: m
            .diffuse_texture
            .as_ref()
            .map(|t| dir.join(t.replace('\\', "/"))),
    }
}

pub(super) fn scene_name(path: &Path) -> String {
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let file = file.trim_end_matches(".gz");
    [".obj", ".ply", ".gltf", ".glb"]
        .iter()
        .fold(file, |f, e| f.trim_end_matches(e))
        .to_string()
}
