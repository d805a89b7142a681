//! Ray sets: primary rays of a camera and uniformly random rays through a box, from seeded
//! generators so every run traces the same rays.

use super::Ray;
use crate::scene::Camera;
use glam::Vec3;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

pub fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

/// A direction uniform over the sphere (rejection from the unit ball, never near zero length).
pub fn direction(r: &mut SmallRng) -> Vec3 {
    loop {
        let v = Vec3::new(r.gen::<f32>(), r.gen::<f32>(), r.gen::<f32>()) * 2.0 - Vec3::ONE;
        if v.length_squared() > 1e-4 && v.length_squared() <= 1.0 {
            return v;
        }
    }
}

/// A point uniform in the box [lo, hi] widened by `margin` of its extent on every side.
pub fn point_in(r: &mut SmallRng, lo: Vec3, hi: Vec3, margin: f32) -> Vec3 {
    let ext = hi - lo;
    lo - ext * margin + ext * (1.0 + 2.0 * margin) * Vec3::new(r.gen(), r.gen(), r.gen())
}

/// `n` rays from points uniform in the box (widened by `margin`) in uniform directions.
pub fn random_rays(lo: Vec3, hi: Vec3, n: usize, margin: f32, seed: u64) -> Vec<Ray> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            let o = point_in(&mut r, lo, hi, margin);
            let d = direction(&mut r);
            Ray {
                origin: o.to_array(),
                tmin: 0.0,
                dir: d.to_array(),
                tmax: f32::INFINITY,
            }
        })
        .collect()
}

/// One primary ray per pixel of a `w` x `h` image, in row order, exactly as the kernel builds them.
pub fn camera_rays(c: &Camera, w: u32, h: u32) -> Vec<Ray> {
    let b = c.basis(w, h);
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| b.ray(x, y))
        .collect()
}
