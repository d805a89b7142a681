//! The ray sets measurements trace, all from seeded generators so a run can be repeated exactly:
//! `accuracy`'s primary, random and vertex/edge-aimed rays, and `bench`'s inside, outside and
//! random sets.

use crate::ray::Ray;
use crate::scene::{cameras, Camera, Scene};
use crate::traverse::raygen::{self, camera_rays, random_rays};
use glam::Vec3;
use rand::Rng;

/// The seed every generated ray set uses unless one is given (`--seed`). Each set mixes it with
/// a constant of its own, so sets of one run differ and seed 0 gives the sets of earlier releases.
pub const DEFAULT_SEED: u64 = 0;

/// A named ray set.
pub struct RaySet {
    pub name: &'static str,
    pub rays: Vec<Ray>,
}

/// `bench`'s sets: `w` x `h` primary rays from the box centre looking along +x ("inside") and from
/// outside ("outside"), and as many uniformly random rays from points in the box ("random").
pub fn bench_sets(scene: &Scene, w: u32, h: u32, seed: u64) -> Vec<RaySet> {
    let (lo, hi) = scene.bounds();
    vec![
        RaySet {
            name: "inside",
            rays: camera_rays(&cameras::inside(scene), w, h),
        },
        RaySet {
            name: "outside",
            rays: camera_rays(&cameras::outside(scene), w, h),
        },
        RaySet {
            name: "random",
            rays: random_rays(lo, hi, (w * h) as usize, 0.0, seed ^ 0x1234_5678),
        },
    ]
}

/// The default ray set of `accuracy`: primary rays of the scene's camera, uniformly random rays
/// through the scene box, and rays from random points in the box aimed exactly at vertices and
/// edge midpoints (where a test that is not watertight lets rays through). Returns the rays and the
/// index ranges of the three kinds.
pub fn generate_rays(
    scene: &Scene,
    camera: &Camera,
    side: u32,
    per_kind: usize,
    seed: u64,
) -> (Vec<Ray>, [std::ops::Range<usize>; 3]) {
    let mut rays = camera_rays(camera, side, side);
    let primary = 0..rays.len();
    let (lo, hi) = scene.bounds();
    rays.extend(random_rays(lo, hi, per_kind, 0.1, seed ^ 0x5EED));
    let random = primary.end..rays.len();
    let mut m = raygen::rng(seed ^ 0xA1_3ED);
    for k in 0..per_kind {
        let o = raygen::point_in(&mut m, lo, hi, 0.0);
        let tri = scene.indices[m.gen_range(0..scene.indices.len())];
        let p = Vec3::from(scene.positions[tri[k % 3] as usize]);
        let target = if k % 2 == 0 {
            p
        } else {
            (p + Vec3::from(scene.positions[tri[(k + 1) % 3] as usize])) * 0.5
        };
        let d = target - o;
        if d == Vec3::ZERO {
            continue;
        }
        rays.push(Ray {
            origin: o.to_array(),
            tmin: 0.0,
            dir: d.to_array(),
            tmax: f32::INFINITY,
        });
    }
    let aimed = random.end..rays.len();
    (rays, [primary, random, aimed])
}
