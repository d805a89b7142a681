//! The traversal kernel written again in Rust with the same f32 operations: slab test, 3D-DDA with
//! exit distances recomputed from integer cells, Moeller-Trumbore, and the same acceptance rule.

use super::{Hit, Ray};
use crate::grid::Grid;
use crate::scene::Scene;
use glam::{IVec3, Vec3};

/// Moeller-Trumbore, two-sided; mirror of glsl/intersect.glsl. Returns (t, u, v).
pub fn intersect(o: Vec3, d: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let pv = d.cross(e2);
    let det = e1.dot(pv);
    if det == 0.0 || det.is_nan() {
        return None;
    }
    let inv_det = 1.0 / det;
    let tv = o - v0;
    let u = tv.dot(pv) * inv_det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = tv.cross(e1);
    let v = d.dot(qv) * inv_det;
    if !(v >= 0.0 && u + v <= 1.0) {
        return None;
    }
    Some((e2.dot(qv) * inv_det, u, v))
}

fn valid(r: &Ray) -> bool {
    let o = Vec3::from(r.origin);
    let d = Vec3::from(r.dir);
    o.is_finite() && d.is_finite() && !r.tmin.is_nan() && !r.tmax.is_nan() && d != Vec3::ZERO && r.tmin <= r.tmax
}

pub fn trace_cpu(scene: &Scene, grid: &Grid, r: &Ray) -> Hit {
    let mut h = Hit::NONE;
    if !valid(r) {
        return h;
    }
    let g = &grid.params;
    let o = Vec3::from(r.origin);
    let d = Vec3::from(r.dir);
    let (bmin, bmax) = (g.lo(), g.hi());
    let res = g.res().as_ivec3();
    let inv_d = Vec3::ONE / d;
    let (mut t0, mut t1) = (r.tmin, r.tmax);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < bmin[a] || o[a] > bmax[a] {
                return h;
            }
        } else {
            let ta = (bmin[a] - o[a]) * inv_d[a];
            let tb = (bmax[a] - o[a]) * inv_d[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    if !(t0 <= t1) {
        return h;
    }
    let p = o + t0 * d;
    let mut c = ((p - bmin) * g.inv_cell_size()).floor().as_ivec3().clamp(IVec3::ZERO, res - IVec3::ONE);
    let step = IVec3::new(
        (d.x > 0.0) as i32 - (d.x < 0.0) as i32,
        (d.y > 0.0) as i32 - (d.y < 0.0) as i32,
        (d.z > 0.0) as i32 - (d.z < 0.0) as i32,
    );
    let cell = g.cell_size();
    let plane_t = |a: usize, c: IVec3| -> f32 {
        let plane = bmin[a] + (c[a] + (step[a] > 0) as i32) as f32 * cell[a];
        (plane - o[a]) * inv_d[a]
    };
    let mut next = Vec3::splat(f32::INFINITY);
    for a in 0..3 {
        if step[a] != 0 {
            next[a] = plane_t(a, c);
        }
    }
    let max_steps = (res.x + res.y + res.z) as u32 + 2;
    for _ in 0..max_steps {
        let t_exit = next.x.min(next.y).min(next.z.min(t1));
        let id = g.cell_id(c) as usize;
        for &tri in grid.cell(id) {
            let [v0, v1, v2] = scene.triangle(tri as usize);
            if let Some((t, u, v)) = intersect(o, d, v0, v1, v2) {
                if t >= r.tmin && t <= r.tmax && (t < h.t || (t == h.t && tri < h.id)) {
                    h = Hit { t, id: tri, u, v };
                }
            }
        }
        if h.t <= t_exit || t_exit >= t1 {
            break;
        }
        let a = if next.x <= next.y {
            if next.x <= next.z { 0 } else { 2 }
        } else if next.y <= next.z {
            1
        } else {
            2
        };
        c[a] += step[a];
        if c[a] < 0 || c[a] >= res[a] {
            break;
        }
        next[a] = plane_t(a, c);
    }
    h
}

pub fn trace_cpu_all(scene: &Scene, grid: &Grid, rays: &[Ray]) -> Vec<Hit> {
    rays.iter().map(|r| trace_cpu(scene, grid, r)).collect()
}
