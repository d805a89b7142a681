//! glTF 2.0 (`.gltf` with its buffers, or `.glb`) through the gltf crate: the default scene's node
//! tree (every scene when none is marked default) with node transforms applied, every triangle
//! primitive flattened into one mesh (strips and fans unrolled), and each material's base colour
//! and emission kept as a material for the renderer.

use super::Scene;
use crate::error::Error;
use anyhow::Result;
use glam::{Mat4, Vec3};
use gltf::mesh::Mode;
use std::path::Path;

struct Builder<'a> {
    buffers: &'a [gltf::buffer::Data],
    scene: Scene,
    /// Palette entry of each glTF material (and one for primitives without a material).
    materials: Vec<u32>,
    default_material: u32,
}

impl Builder<'_> {
    fn node(&mut self, node: gltf::Node<'_>, parent: Mat4, path: &Path) -> Result<()> {
        let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                self.primitive(&prim, m, path)?;
            }
        }
        for child in node.children() {
            self.node(child, m, path)?;
        }
        Ok(())
    }

    fn primitive(&mut self, prim: &gltf::Primitive<'_>, m: Mat4, path: &Path) -> Result<()> {
        let reader = prim.reader(|b| self.buffers.get(b.index()).map(|d| &d.0[..]));
        let Some(positions) = reader.read_positions() else {
            return Ok(()); // a primitive without positions has no geometry
        };
        let base = self.scene.positions.len() as u32;
        self.scene
            .positions
            .extend(positions.map(|p| m.transform_point3(Vec3::from(p)).to_array()));
        let n = self.scene.positions.len() as u32 - base;
        let idx: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n).collect(),
        };
        if let Some(&bad) = idx.iter().find(|&&i| i >= n) {
            return Err(Error::bad_file(
                path,
                format!("a primitive's index {bad} is beyond its {n} vertices"),
            )
            .into());
        }
        let tris: Vec<[u32; 3]> = match prim.mode() {
            Mode::Triangles => idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
            Mode::TriangleStrip => (2..idx.len())
                .map(|k| {
                    if k % 2 == 0 {
                        [idx[k - 2], idx[k - 1], idx[k]]
                    } else {
                        [idx[k - 1], idx[k - 2], idx[k]]
                    }
                })
                .collect(),
            Mode::TriangleFan => (2..idx.len())
                .map(|k| [idx[0], idx[k - 1], idx[k]])
                .collect(),
            _ => Vec::new(), // points and lines are not surfaces
        };
        let material = prim
            .material()
            .index()
            .map(|i| self.materials[i])
            .unwrap_or(self.default_material);
        // A negative determinant mirrors the node: keep the winding outward.
        let flip = m.determinant() < 0.0;
        for t in tris {
            let t = if flip { [t[0], t[2], t[1]] } else { t };
            self.scene.indices.push(t.map(|i| base + i));
            self.scene.material.push(material);
        }
        Ok(())
    }
}

/// A glTF scene from the file at `path` (its bytes in `bytes`).
pub fn parse_gltf(path: &Path, bytes: &[u8], name: String) -> Result<Scene> {
    let g = gltf::Gltf::from_slice(bytes)
        .map_err(|e| Error::bad_file(path, format!("not a valid glTF file ({e})")))?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let buffers = gltf::import_buffers(&g.document, Some(dir), g.blob.clone())
        .map_err(|e| Error::bad_file(path, format!("cannot load its buffers ({e})")))?;
    let mut scene = Scene {
        name,
        ..Default::default()
    };
    let mut materials = Vec::new();
    for m in g.document.materials() {
        let c = m.pbr_metallic_roughness().base_color_factor();
        let mut mat = super::Material::diffuse([c[0], c[1], c[2]]);
        mat.ke = m.emissive_factor();
        scene.materials.push(mat);
        materials.push(materials.len() as u32);
    }
    scene.materials.push(super::Material::default());
    let default_material = scene.materials.len() as u32 - 1;
    let mut b = Builder {
        buffers: &buffers,
        scene,
        materials,
        default_material,
    };
    let roots: Vec<gltf::Scene<'_>> = match g.document.default_scene() {
        Some(s) => vec![s],
        None => g.document.scenes().collect(),
    };
    for s in roots {
        for node in s.nodes() {
            b.node(node, Mat4::IDENTITY, path)?;
        }
    }
    Ok(b.scene)
}
