//! Brute-force closest hit in float64 over every triangle: the ground truth for tests.

use super::Ray;
use crate::scene::Scene;
use glam::DVec3;

#[derive(Clone, Copy, Debug)]
pub struct RefHit {
    pub t: f64,
    pub id: u32,
}

/// Closest hit with t in [tmin, tmax] by testing every triangle in f64 (Moeller-Trumbore with
/// inclusive edges), or None.
pub fn brute_force_f64(scene: &Scene, r: &Ray) -> Option<RefHit> {
    let o = DVec3::from(r.origin.map(|x| x as f64));
    let d = DVec3::from(r.dir.map(|x| x as f64));
    let mut best: Option<RefHit> = None;
    for t in 0..scene.triangle_count() {
        let [a, b, c] = scene.indices[t].map(|i| DVec3::from(scene.positions[i as usize].map(|x| x as f64)));
        let e1 = b - a;
        let e2 = c - a;
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            continue;
        }
        let tv = o - a;
        let u = tv.dot(p) / det;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let q = tv.cross(e1);
        let v = d.dot(q) / det;
        if v < 0.0 || u + v > 1.0 {
            continue;
        }
        let th = e2.dot(q) / det;
        if th >= r.tmin as f64 && th <= r.tmax as f64 && best.map(|b| th < b.t).unwrap_or(true) {
            best = Some(RefHit { t: th, id: t as u32 });
        }
    }
    best
}
