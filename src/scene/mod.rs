//! Triangle scenes: loaded from OBJ, PLY or glTF (OBJ and PLY plain or gzip'd), or generated in
//! code. The format is told by the file's content (PLY and glTF magic), then its extension.

mod builtin;
mod camera;
pub mod cameras;
mod gltf;
pub mod material;
pub mod normals;
mod obj;
mod ply;
pub mod procedural;

use crate::error::Error;
pub use builtin::{cornell_room, BUILTIN_NAME};
pub use camera::{Basis, Camera};
pub use material::{Kind, Material};
pub use obj::load_obj;
use obj::{parse_obj, read_text, scene_name};

use anyhow::Result;
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Indexed triangles, exactly as the GPU receives them, plus the per-triangle shading data the
/// renderer needs (materials and one material index per triangle, or nothing for uniform grey;
/// corner normals where the file gives them).
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub name: String,
    /// xyz positions, tightly packed.
    pub positions: Vec<[f32; 3]>,
    /// Three vertex indices per triangle; triangle ids are positions in this list.
    pub indices: Vec<[u32; 3]>,
    /// The materials referenced by `material`.
    pub materials: Vec<Material>,
    /// One index into `materials` per triangle, or empty when the scene has no materials.
    pub material: Vec<u32>,
    /// Shading normals, one per triangle corner (three per triangle), where the file gives them;
    /// empty otherwise (the renderer computes them, see `normals`).
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates, one per triangle corner, where the file gives them; empty otherwise.
    pub texcoords: Vec<[f32; 2]>,
    /// A camera chosen for this scene, if it has one.
    pub camera: Option<crate::scene::Camera>,
}

impl Scene {
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[t];
        [
            Vec3::from(self.positions[a as usize]),
            Vec3::from(self.positions[b as usize]),
            Vec3::from(self.positions[c as usize]),
        ]
    }

    /// Bounding box of the vertices that triangles use.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for tri in &self.indices {
            for &i in tri {
                let p = Vec3::from(self.positions[i as usize]);
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        (lo, hi)
    }

    /// The material of triangle `t` (the default grey where it has none).
    pub fn material_of(&self, t: usize) -> &Material {
        static GREY: std::sync::LazyLock<Material> = std::sync::LazyLock::new(Material::default);
        match self
            .material
            .get(t)
            .and_then(|&m| self.materials.get(m as usize))
        {
            Some(m) => m,
            None => &GREY,
        }
    }

    pub fn albedo(&self, t: usize) -> [f32; 3] {
        self.material_of(t).kd
    }

    /// Checks the invariants every consumer relies on; `origin` names the source in errors.
    pub fn validate(&self, origin: &str) -> Result<()> {
        if self.indices.is_empty() {
            return Err(Error::bad_file(origin, "the scene has no triangles").into());
        }
        if self.indices.len() > (u32::MAX / 4) as usize
            || self.positions.len() > (u32::MAX / 4) as usize
        {
            return Err(Error::bad_file(
                origin,
                format!(
                    "{} triangles / {} vertices is more than gridray supports",
                    self.indices.len(),
                    self.positions.len()
                ),
            )
            .into());
        }
        for (i, p) in self.positions.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(Error::bad_file(
                    origin,
                    format!("vertex {} has a non-finite coordinate {:?}", i + 1, p),
                )
                .into());
            }
        }
        let n = self.positions.len() as u32;
        for (t, tri) in self.indices.iter().enumerate() {
            if let Some(bad) = tri.iter().find(|&&i| i >= n) {
                return Err(Error::bad_file(
                    origin,
                    format!(
                        "triangle {t} refers to vertex {} but there are only {n}",
                        bad + 1
                    ),
                )
                .into());
            }
        }
        let (lo, hi) = self.bounds();
        let extent = hi - lo;
        if !extent.is_finite() {
            return Err(Error::bad_file(
                origin,
                format!("the scene's extent {extent:?} (from {lo:?} to {hi:?}) overflows float32; gridray cannot trace it"),
            )
            .into());
        }
        if !self.material.is_empty() && self.material.len() != self.indices.len() {
            return Err(Error::bad_file(
                origin,
                format!(
                    "{} material ids for {} triangles",
                    self.material.len(),
                    self.indices.len()
                ),
            )
            .into());
        }
        Ok(())
    }
}

/// The scene a command line names: nothing or `builtin` for the built-in room, `FAMILY:COUNT`
/// for a procedural scene (`stadium:100k`: a dense sphere in a large box), else a scene file.
pub fn load(spec: Option<&str>) -> Result<Scene> {
    match spec {
        None => Ok(cornell_room()),
        Some(s) if s == BUILTIN_NAME => Ok(cornell_room()),
        // A procedural family with a triangle count, unless a file has that name.
        Some(s) if !Path::new(s).exists() && procedural::from_spec(s).is_some() => {
            procedural::from_spec(s).expect("checked just above")
        }
        Some(s) => load_file(Path::new(s)),
    }
}

/// Where the shared scenes are: `--scene-dir`, `$GRIDRAY_SCENES`, `../shared/scenes` from the
/// working directory, or beside the checkout the binary was built in.
pub fn shared_scene_dir(asked: Option<&Path>) -> Option<PathBuf> {
    if let Some(d) = asked {
        return Some(d.to_path_buf());
    }
    if let Some(d) = std::env::var_os("GRIDRAY_SCENES") {
        return Some(d.into());
    }
    let from_exe = std::env::current_exe().ok().and_then(|exe| {
        exe.ancestors()
            .find(|d| d.join("Cargo.toml").exists())
            .map(|root| root.join("../shared/scenes"))
    });
    [Some(PathBuf::from("../shared/scenes")), from_exe]
        .into_iter()
        .flatten()
        .find(|d| d.is_dir())
}

/// A scene file: glTF (`.gltf`, `.glb`, or the binary glTF magic), PLY (its `ply` magic, plain or
/// gzip'd), else OBJ.
pub fn load_file(path: &Path) -> Result<Scene> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let origin = path.display().to_string();
    let text = read_text(path)?;
    let scene = if ext == "gltf" || ext == "glb" || text.starts_with(b"glTF") {
        gltf::parse_gltf(path, &text, scene_name(path))?
    } else if text.starts_with(b"ply") {
        ply::parse_ply(path, &text, scene_name(path))?
    } else {
        return parse_obj(path, text);
    };
    scene.validate(&origin)?;
    Ok(scene)
}
