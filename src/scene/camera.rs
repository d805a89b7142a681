//! Pinhole camera. The traversal kernel builds primary rays from `Basis` exactly as `Basis::ray` does.

use crate::ray::Ray;
use anyhow::{bail, Context as _, Result};
use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub fov_y_deg: f32,
}

/// Per-image ray generation: direction = corner + (x + 0.5) du + (y + 0.5) dv, y downwards.
#[derive(Clone, Copy, Debug)]
pub struct Basis {
    pub eye: Vec3,
    pub corner: Vec3,
    pub du: Vec3,
    pub dv: Vec3,
}

impl Basis {
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        let d = self.corner + (x as f32 + 0.5) * self.du + (y as f32 + 0.5) * self.dv;
        Ray {
            origin: self.eye.to_array(),
            tmin: 0.0,
            dir: d.to_array(),
            tmax: f32::INFINITY,
        }
    }
}

impl Camera {
    /// Looks at the centre of the box from the +z side, far enough back that the box's bounding
    /// sphere fills the vertical field of view.
    pub fn framing(lo: Vec3, hi: Vec3) -> Camera {
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        let fov = 45.0f32;
        let dist = radius / (fov.to_radians() * 0.5).sin();
        let dir = Vec3::new(0.35, 0.3, 1.0).normalize();
        Camera {
            eye: centre + dir * dist,
            target: centre,
            up: Vec3::Y,
            fov_y_deg: fov,
        }
    }

    /// Parses `ex,ey,ez:tx,ty,tz[:ux,uy,uz[:fov]]`.
    pub fn parse(s: &str) -> Result<Camera> {
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() < 2 || parts.len() > 4 {
            bail!("--camera '{s}': expected EYE:TARGET[:UP[:FOV]] with each point as x,y,z");
        }
        let vec = |p: &str| -> Result<Vec3> {
            let v: Vec<f32> = p
                .split(',')
                .map(|c| c.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--camera '{s}': '{p}' is not x,y,z"))?;
            if v.len() != 3 || v.iter().any(|c| !c.is_finite()) {
                bail!("--camera '{s}': '{p}' is not three finite numbers");
            }
            Ok(Vec3::new(v[0], v[1], v[2]))
        };
        let eye = vec(parts[0])?;
        let target = vec(parts[1])?;
        let up = if parts.len() > 2 {
            vec(parts[2])?
        } else {
            Vec3::Y
        };
        let fov_y_deg = if parts.len() > 3 {
            parts[3]
                .trim()
                .parse::<f32>()
                .with_context(|| format!("--camera '{s}': bad field of view"))?
        } else {
            45.0
        };
        let cam = Camera {
            eye,
            target,
            up,
            fov_y_deg,
        };
        cam.check()?;
        Ok(cam)
    }

    pub fn check(&self) -> Result<()> {
        let fwd = self.target - self.eye;
        if fwd.length_squared() == 0.0 {
            bail!("camera eye and target coincide");
        }
        if fwd.cross(self.up).length_squared() == 0.0 {
            bail!("camera up vector is parallel to the view direction");
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            bail!(
                "camera field of view {} is not between 0 and 180 degrees",
                self.fov_y_deg
            );
        }
        Ok(())
    }

    pub fn basis(&self, width: u32, height: u32) -> Basis {
        let fwd = (self.target - self.eye).normalize();
        let right = fwd.cross(self.up).normalize();
        let up = right.cross(fwd);
        let half_h = (self.fov_y_deg.to_radians() * 0.5).tan();
        let half_w = half_h * width as f32 / height as f32;
        let du = right * (2.0 * half_w / width as f32);
        let dv = -up * (2.0 * half_h / height as f32);
        let corner = fwd - right * half_w + up * half_h;
        Basis {
            eye: self.eye,
            corner,
            du,
            dv,
        }
    }
}
