//! Wavefront OBJ through tobj: polygons fan-triangulated, objects concatenated in file order,
//! `.gz` files decompressed on the fly, diffuse colours from the .mtl when it is present.

use super::Scene;
use anyhow::{anyhow, Context as _, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

fn open(path: &Path) -> Result<Box<dyn BufRead>> {
    let file = File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let gz = path
        .extension()
        .map(|e| e.eq_ignore_ascii_case("gz"))
        .unwrap_or(false);
    Ok(if gz {
        Box::new(BufReader::new(flate2::read::GzDecoder::new(file)))
    } else {
        Box::new(BufReader::new(file))
    })
}

pub fn load_obj(path: &Path) -> Result<Scene> {
    let origin = path.display().to_string();
    let mut text = Vec::new();
    open(path)?
        .read_to_end(&mut text)
        .with_context(|| format!("{origin}: cannot read (corrupt gzip?)"))?;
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
            m.iter()
                .map(|m| m.diffuse.unwrap_or([0.75; 3]))
                .collect::<Vec<_>>(),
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
        palette,
        ..Default::default()
    };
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
        if have_materials {
            let id = mesh.material_id.map(|i| i as u32).unwrap_or(u32::MAX);
            scene.material.extend(std::iter::repeat_n(id, count));
        }
    }
    scene.validate(&origin)?;
    Ok(scene)
}

fn scene_name(path: &Path) -> String {
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    file.trim_end_matches(".gz")
        .trim_end_matches(".obj")
        .to_string()
}
