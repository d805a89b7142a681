//! The traversal kernel written again in Rust with the same f32 operations: slab test, origin moved
//! to the grid entry, 3D-DDA with exit distances recomputed from integer cells, the same
//! intersectors and the same acceptance rule. Multi-threaded over rays with rayon.

use super::intersect::{intersect, Intersector, RaySetup};
use super::{Hit, Ray};
use crate::grid::Grid;
use crate::scene::Scene;
use glam::{BVec3, IVec3, Vec3};
use rayon::prelude::*;

/// What a query asks for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Query {
    pub intersector: Intersector,
    /// Occlusion: any hit in [tmin, tmax] rather than the closest.
    pub any_hit: bool,
}

fn exit_planes(g: &crate::grid::GridParams, o: Vec3, inv_d: Vec3, c: IVec3, step: IVec3) -> Vec3 {
    let up = IVec3::new(
        (step.x > 0) as i32,
        (step.y > 0) as i32,
        (step.z > 0) as i32,
    );
    let planes = g.lo() + (c + up).as_vec3() * g.cell_size();
    let t = (planes - o) * inv_d;
    Vec3::select(
        BVec3::new(step.x == 0, step.y == 0, step.z == 0),
        Vec3::INFINITY,
        t,
    )
}

/// Slab test of `o + t d` against the box, narrowing [t0, t1]; zero components handled without
/// forming 0 * inf (mirror of `clip_to_box`).
fn clip(
    bmin: Vec3,
    bmax: Vec3,
    o: Vec3,
    d: Vec3,
    inv_d: Vec3,
    t: (f32, f32),
) -> Option<(f32, f32)> {
    let (mut t0, mut t1) = t;
    let mut inside = true;
    for a in 0..3 {
        if d[a] == 0.0 {
            inside = inside && o[a] >= bmin[a] && o[a] <= bmax[a];
        } else {
            let ta = (bmin[a] - o[a]) * inv_d[a];
            let tb = (bmax[a] - o[a]) * inv_d[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (inside && t0 <= t1).then_some((t0, t1))
}

/// `o + s d` rounded once to f32 (mirror of `moved_origin` on devices with doubles).
fn moved_origin(o: Vec3, d: Vec3, s: f32) -> Vec3 {
    let m = |a: usize| (o[a] as f64 + s as f64 * d[a] as f64) as f32;
    Vec3::new(m(0), m(1), m(2))
}

pub fn trace_cpu(scene: &Scene, grid: &Grid, r: &Ray, q: Query) -> Hit {
    let mut h = Hit::NONE;
    let g = &grid.params;
    if !r.is_valid() {
        return h;
    }
    let o_in = Vec3::from(r.origin);
    let d = Vec3::from(r.dir);
    let (bmin, bmax) = (g.lo(), g.hi());
    let inv_d = Vec3::ONE / d;
    let Some((t0, _)) = clip(bmin, bmax, o_in, d, inv_d, (r.tmin, r.tmax)) else {
        return h;
    };
    let shift = t0.max(0.0);
    let o = if shift > 0.0 {
        moved_origin(o_in, d, shift)
    } else {
        o_in
    };
    let (mut lo, mut hi) = (r.tmin - shift, r.tmax - shift);
    // Clipped again from the moved origin, and moved again while still far (see the shader).
    let Some((mut t_start, mut t_end)) = clip(bmin, bmax, o, d, inv_d, (lo, hi)) else {
        return h;
    };
    let mut o = o;
    let mut shift = shift;
    let extent = (bmax - bmin).max_element();
    let dmax = d.abs().max_element();
    for _ in 0..6 {
        if t_start.abs() * dmax <= extent {
            break;
        }
        o = moved_origin(o, d, t_start);
        shift += t_start;
        lo -= t_start;
        hi -= t_start;
        let Some(t) = clip(bmin, bmax, o, d, inv_d, (lo, hi)) else {
            return h;
        };
        (t_start, t_end) = t;
    }
    let setup = RaySetup::new(d);
    let res = g.res().as_ivec3();
    let p = o + t_start * d;
    // Clamped as floats, as on the GPU.
    let mut c = ((p - bmin) * g.inv_cell_size())
        .floor()
        .clamp(Vec3::ZERO, (res - IVec3::ONE).as_vec3())
        .as_ivec3();
    let step = IVec3::new(
        (d.x > 0.0) as i32 - (d.x < 0.0) as i32,
        (d.y > 0.0) as i32 - (d.y < 0.0) as i32,
        (d.z > 0.0) as i32 - (d.z < 0.0) as i32,
    );
    let mut next = exit_planes(g, o, inv_d, c, step);
    let max_steps = (res.x + res.y + res.z) as u32 + 2;
    for _ in 0..max_steps {
        let t_exit = next.x.min(next.y).min(next.z.min(t_end));
        for &tri in grid.cell(g.cell_id(c) as usize) {
            let [v0, v1, v2] = scene.triangle(tri as usize);
            if let Some((t, u, v)) = intersect(q.intersector, o, d, &setup, v0, v1, v2) {
                if t.is_finite() && t >= lo && t <= hi && (t < h.t || (t == h.t && tri < h.id)) {
                    h = Hit { t, id: tri, u, v };
                }
            }
        }
        let a = if next.x <= next.y {
            if next.x <= next.z {
                0
            } else {
                2
            }
        } else if next.y <= next.z {
            1
        } else {
            2
        };
        let mut nc = c;
        nc[a] += step[a];
        let leaves = nc[a] < 0 || nc[a] >= res[a];
        let found = if q.any_hit { h.is_hit() } else { h.t <= t_exit };
        if found || t_exit >= t_end || leaves {
            break;
        }
        c = nc;
        next[a] = exit_planes(g, o, inv_d, c, step)[a];
    }
    if h.is_hit() {
        h.t += shift;
    }
    h
}

pub fn trace_cpu_all(scene: &Scene, grid: &Grid, rays: &[Ray], q: Query) -> Vec<Hit> {
    rays.par_iter()
        .map(|r| trace_cpu(scene, grid, r, q))
        .collect()
}
