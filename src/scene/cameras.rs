//! Cameras for the benchmark and default views: the three views the reference measurements use,
//! and the view a person would choose for each of the shared scenes.

use super::Scene;
use crate::scene::Camera;
use glam::Vec3;

/// Interiors: scenes whose interesting view is from inside (the paper's Sponza, Sibenik and
/// Conference figures look from inside).
const INTERIORS: [&str; 3] = ["sponza", "sibenik", "conference"];

/// At the centre of the scene box looking along +x.
pub fn inside(s: &Scene) -> Camera {
    let (lo, hi) = s.bounds();
    let c = (lo + hi) * 0.5;
    Camera {
        eye: c,
        target: c + Vec3::X,
        up: Vec3::Y,
        fov_y_deg: 60.0,
    }
}

/// From outside, looking at the centre of the scene box.
pub fn outside(s: &Scene) -> Camera {
    let (lo, hi) = s.bounds();
    Camera::framing(lo, hi)
}

/// The default view: the scene's own camera, else from inside for interiors (at the box centre,
/// looking along the longer horizontal axis), else from outside.
pub fn default_view(s: &Scene) -> Camera {
    if let Some(c) = s.camera {
        return c;
    }
    if INTERIORS.contains(&s.name.as_str()) {
        let (lo, hi) = s.bounds();
        let c = (lo + hi) * 0.5;
        let ext = hi - lo;
        let dir = if ext.x >= ext.z { Vec3::X } else { Vec3::Z };
        // Eye a quarter of the way along, at 40% of the height, looking down the length.
        let eye = Vec3::new(c.x, lo.y + 0.4 * ext.y, c.z) - dir * (dir.dot(ext) * 0.25);
        return Camera {
            eye,
            target: eye + dir,
            up: Vec3::Y,
            fov_y_deg: 60.0,
        };
    }
    outside(s)
}
