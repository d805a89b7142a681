//! Surface materials, as the renderer reads them: the MTL model (diffuse `Kd`, specular `Ks` with
//! exponent `Ns`, emission `Ke`, index of refraction `Ni`, dissolve `d`, illumination model
//! `illum`, diffuse texture `map_Kd`), also filled from glTF and the built-in scene.

use std::path::PathBuf;

#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub kd: [f32; 3],
    pub ks: [f32; 3],
    pub ns: f32,
    pub ke: [f32; 3],
    pub ior: f32,
    pub dissolve: f32,
    pub illum: u32,
    pub map_kd: Option<PathBuf>,
}

impl Default for Material {
    fn default() -> Self {
        Material::diffuse([0.75; 3])
    }
}

/// How the renderer treats a material (`Material::kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Diffuse `Kd` with an optional glossy `Ks` lobe of exponent `Ns`.
    Glossy,
    /// A perfect mirror of colour `Ks` (`Ns` at or above `MIRROR_NS`, or `illum` 3 or 5 with `Ks`).
    Mirror,
    /// Glass of index `Ni` (`illum` 4, 6 or 7, or `d` below 1).
    Dielectric,
}

/// Phong exponents at or above this are treated as a perfect mirror.
pub const MIRROR_NS: f32 = 1000.0;

impl Material {
    pub fn diffuse(kd: [f32; 3]) -> Self {
        Material {
            name: String::new(),
            kd,
            ks: [0.0; 3],
            ns: 0.0,
            ke: [0.0; 3],
            ior: 1.5,
            dissolve: 1.0,
            illum: 2,
            map_kd: None,
        }
    }

    pub fn kind(&self) -> Kind {
        let has_ks = self.ks.iter().any(|&c| c > 0.0);
        if matches!(self.illum, 4 | 6 | 7) || self.dissolve < 1.0 {
            Kind::Dielectric
        } else if has_ks && (self.ns >= MIRROR_NS || matches!(self.illum, 3 | 5)) {
            Kind::Mirror
        } else {
            Kind::Glossy
        }
    }

    pub fn is_emissive(&self) -> bool {
        self.ke.iter().any(|&c| c > 0.0)
    }
}
