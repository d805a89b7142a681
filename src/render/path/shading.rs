//! What shading reads beyond the triangles, uploaded only where the scene has it: corner normals
//! (unless every one is its face's own), materials and the material of each triangle (unless the
//! scene has none), and the emissive triangles with their cumulative power (unless it has none).

use crate::scene::normals::{all_flat, corner_normals, DEFAULT_CREASE_DEGREES};
use crate::scene::{Kind, Scene};
use crate::vk::{Buffer, Context};
use anyhow::Result;
use glam::Vec3;

/// `Material` in glsl/render/path.glsl.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GpuMaterial {
    kd_kind: [f32; 4],
    ks_ns: [f32; 4],
    ke_ior: [f32; 4],
    /// The diffuse texture: x 1 if there is one, y width, z height, w first texel.
    tex: [u32; 4],
}

pub struct ShadingData {
    pub normals: Option<Buffer>,
    /// Texture coordinates per corner, and the texels (RGBA8, sRGB) of every diffuse texture.
    pub texcoords: Option<Buffer>,
    pub texels: Option<Buffer>,
    pub mat_index: Option<Buffer>,
    pub materials: Option<Buffer>,
    pub lights: Option<Buffer>,
    pub light_cdf: Option<Buffer>,
    pub light_count: u32,
    pub total_power: f32,
    pub has_dielectric: bool,
}

/// Octahedral encoding of a unit vector in two 16-bit signed fractions.
pub fn oct_encode(n: Vec3) -> u32 {
    let n = n / (n.x.abs() + n.y.abs() + n.z.abs());
    let (mut x, mut y) = (n.x, n.y);
    if n.z < 0.0 {
        let (ox, oy) = (x, y);
        x = (1.0 - oy.abs()) * if ox >= 0.0 { 1.0 } else { -1.0 };
        y = (1.0 - ox.abs()) * if oy >= 0.0 { 1.0 } else { -1.0 };
    }
    let q = |v: f32| ((v.clamp(-1.0, 1.0) * 32767.0).round() as i32 as u32) & 0xffff;
    q(x) | (q(y) << 16)
}

/// The diffuse textures the scene's triangles use, decoded and packed one after another.
struct Textures {
    /// Per material: `GpuMaterial::tex`.
    slots: Vec<[u32; 4]>,
    texels: Vec<u32>,
}

impl Textures {
    /// Textures only where the scene has texture coordinates and a material used by some
    /// triangle names one; a texture that cannot be read is reported and left out.
    fn load(scene: &Scene, has_materials: bool) -> Self {
        let mut t = Textures {
            slots: vec![[0; 4]; scene.materials.len()],
            texels: Vec::new(),
        };
        if !has_materials || scene.texcoords.len() != 3 * scene.triangle_count() {
            return t;
        }
        let mut used = vec![false; scene.materials.len()];
        for &m in &scene.material {
            if let Some(u) = used.get_mut(m as usize) {
                *u = true;
            }
        }
        let mut loaded: Vec<(std::path::PathBuf, [u32; 4])> = Vec::new();
        for (i, m) in scene.materials.iter().enumerate() {
            let Some(path) = m.map_kd.as_ref().filter(|_| used[i]) else {
                continue;
            };
            if let Some((_, slot)) = loaded.iter().find(|(p, _)| p == path) {
                t.slots[i] = *slot;
                continue;
            }
            match image::open(path) {
                Ok(img) => {
                    let img = img.to_rgba8();
                    let slot = [1, img.width(), img.height(), t.texels.len() as u32];
                    t.texels
                        .extend(img.pixels().map(|p| u32::from_le_bytes(p.0)));
                    t.slots[i] = slot;
                    loaded.push((path.clone(), slot));
                }
                Err(e) => eprintln!(
                    "gridray: {}: texture of material '{}' not loaded ({e}); using its Kd",
                    path.display(),
                    m.name
                ),
            }
        }
        t
    }
}

fn luminance(c: [f32; 3]) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

impl ShadingData {
    pub fn upload(ctx: &Context, scene: &Scene) -> Result<Self> {
        let normals = corner_normals(scene, DEFAULT_CREASE_DEGREES);
        let normals = if all_flat(scene, &normals) {
            None
        } else {
            let packed: Vec<u32> = normals.iter().map(|n| oct_encode(Vec3::from(*n))).collect();
            Some(ctx.upload("corner normals", bytemuck::cast_slice(&packed))?)
        };
        let has_materials = !scene.material.is_empty() && !scene.materials.is_empty();
        let textures = Textures::load(scene, has_materials);
        let (texcoords, texels) = if textures.texels.is_empty() {
            (None, None)
        } else {
            (
                Some(ctx.upload(
                    "texture coordinates",
                    bytemuck::cast_slice(&scene.texcoords),
                )?),
                Some(ctx.upload("textures", bytemuck::cast_slice(&textures.texels))?),
            )
        };
        let (mat_index, materials) = if has_materials {
            let default = scene.materials.len() as u32;
            let index: Vec<u32> = scene
                .material
                .iter()
                .map(|&m| {
                    if (m as usize) < scene.materials.len() {
                        m
                    } else {
                        default
                    }
                })
                .collect();
            let mut table: Vec<GpuMaterial> = scene
                .materials
                .iter()
                .zip(&textures.slots)
                .map(|(m, tex)| {
                    let kind = match m.kind() {
                        Kind::Glossy => 0.0,
                        Kind::Mirror => 1.0,
                        Kind::Dielectric => 2.0,
                    };
                    GpuMaterial {
                        kd_kind: [m.kd[0], m.kd[1], m.kd[2], kind],
                        ks_ns: [m.ks[0], m.ks[1], m.ks[2], m.ns.max(0.0)],
                        ke_ior: [
                            m.ke[0],
                            m.ke[1],
                            m.ke[2],
                            if m.ior > 0.0 { m.ior } else { 1.5 },
                        ],
                        tex: *tex,
                    }
                })
                .collect();
            table.push(GpuMaterial {
                kd_kind: [0.75, 0.75, 0.75, 0.0],
                ks_ns: [0.0; 4],
                ke_ior: [0.0, 0.0, 0.0, 1.5],
                tex: [0; 4],
            });
            (
                Some(ctx.upload("triangle materials", bytemuck::cast_slice(&index))?),
                Some(ctx.upload("materials", bytemuck::cast_slice(&table))?),
            )
        } else {
            (None, None)
        };
        let has_dielectric = has_materials
            && scene.material.iter().any(|&m| {
                scene
                    .materials
                    .get(m as usize)
                    .is_some_and(|m| m.kind() == Kind::Dielectric)
            });
        // Emissive triangles, chosen for light sampling in proportion to their power.
        let mut ids = Vec::new();
        let mut cdf = Vec::new();
        let mut total = 0.0f64;
        if has_materials {
            for t in 0..scene.triangle_count() {
                let m = scene.material_of(t);
                if m.is_emissive() {
                    let [a, b, c] = scene.triangle(t);
                    let power = luminance(m.ke) as f64 * 0.5 * (b - a).cross(c - a).length() as f64;
                    if power > 0.0 {
                        total += power;
                        ids.push(t as u32);
                        cdf.push(total as f32);
                    }
                }
            }
        }
        let (lights, light_cdf) = if ids.is_empty() {
            (None, None)
        } else {
            (
                Some(ctx.upload("emissive triangles", bytemuck::cast_slice(&ids))?),
                Some(ctx.upload("emitted power (cumulative)", bytemuck::cast_slice(&cdf))?),
            )
        };
        Ok(ShadingData {
            normals,
            texcoords,
            texels,
            mat_index,
            materials,
            lights,
            light_cdf,
            light_count: ids.len() as u32,
            total_power: total as f32,
            has_dielectric,
        })
    }

    /// (name, bytes) of every buffer uploaded.
    pub fn buffers(&self) -> Vec<(&'static str, u64)> {
        [
            ("corner normals", &self.normals),
            ("texture coordinates", &self.texcoords),
            ("textures", &self.texels),
            ("triangle materials", &self.mat_index),
            ("materials", &self.materials),
            ("emissive triangles", &self.lights),
            ("emitted power", &self.light_cdf),
        ]
        .into_iter()
        .filter_map(|(n, b)| b.as_ref().map(|b| (n, b.size)))
        .collect()
    }
}
