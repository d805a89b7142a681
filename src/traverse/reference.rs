//! Brute-force float64 reference: every triangle tested with the watertight algorithm carried out
//! in double precision. The ground truth the tests and `accuracy` compare against.

use super::Ray;
use crate::scene::Scene;
use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefHit {
    pub t: f64,
    pub id: u32,
}

/// Watertight ray-triangle test in f64; t along the given (unnormalised) direction.
pub fn intersect_f64(o: DVec3, d: DVec3, v0: DVec3, v1: DVec3, v2: DVec3) -> Option<f64> {
    let ad = d.abs();
    let kz = if ad.x >= ad.y {
        if ad.x >= ad.z {
            0
        } else {
            2
        }
    } else if ad.y >= ad.z {
        1
    } else {
        2
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let (sx, sy, sz) = (d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
    let (a, b, c) = (v0 - o, v1 - o, v2 - o);
    let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
    let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
    let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t = (u * sz * a[kz] + v * sz * b[kz] + w * sz * c[kz]) / det;
    t.is_finite().then_some(t)
}

fn ray64(r: &Ray) -> (DVec3, DVec3) {
    (
        DVec3::from(r.origin.map(|x| x as f64)),
        DVec3::from(r.dir.map(|x| x as f64)),
    )
}

fn tri64(scene: &Scene, t: usize) -> [DVec3; 3] {
    scene.indices[t].map(|i| DVec3::from(scene.positions[i as usize].map(|x| x as f64)))
}

/// Every hit with t in [tmin, tmax], sorted by t (then triangle id).
// `!(tmin <= tmax)` is meant: it is also true when either is NaN.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn all_hits_f64(scene: &Scene, r: &Ray) -> Vec<RefHit> {
    let (o, d) = ray64(r);
    if !(o.is_finite() && d.is_finite()) || d == DVec3::ZERO || !(r.tmin <= r.tmax) {
        return Vec::new();
    }
    // Degenerate triangles are never hit (the same predicate the grid build uses to leave them out).
    let mut out: Vec<RefHit> = (0..scene.triangle_count())
        .filter(|&t| !crate::grid::degenerate(&scene.triangle(t)))
        .filter_map(|t| {
            let [a, b, c] = tri64(scene, t);
            intersect_f64(o, d, a, b, c)
                .filter(|&th| th >= r.tmin as f64 && th <= r.tmax as f64)
                .map(|th| RefHit {
                    t: th,
                    id: t as u32,
                })
        })
        .collect();
    out.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.id.cmp(&b.id)));
    out
}

/// Closest hit with t in [tmin, tmax], or None.
pub fn brute_force_f64(scene: &Scene, r: &Ray) -> Option<RefHit> {
    all_hits_f64(scene, r).into_iter().next()
}

/// Where a ray meets a triangle's plane, computed in f64: how far inside the triangle (smallest
/// barycentric coordinate, negative outside) and how well conditioned (incidence cosine, triangle
/// height, magnitude of the coordinates involved).
#[derive(Clone, Copy, Debug)]
pub struct PlaneCrossing {
    pub t: f64,
    pub min_bary: f64,
    /// |cos| of the angle between the ray and the triangle's normal.
    pub cos: f64,
    /// Twice the area over the longest edge.
    pub height: f64,
    /// Largest absolute coordinate of the origin and the vertices.
    pub magnitude: f64,
    pub dir_len: f64,
}

/// The ray's crossing with triangle `tri`'s plane, or None when the ray is parallel to it or the
/// triangle has no area.
pub fn plane_crossing_f64(scene: &Scene, tri: u32, r: &Ray) -> Option<PlaneCrossing> {
    let [a, b, c] = tri64(scene, tri as usize);
    let (o, d) = ray64(r);
    let (e1, e2) = (b - a, c - a);
    let n = e1.cross(e2);
    let (nn, nd) = (n.dot(n), n.dot(d));
    if nn == 0.0 || nd == 0.0 {
        return None;
    }
    let t = n.dot(a - o) / nd;
    let p = o + d * t - a;
    let u = p.cross(e2).dot(n) / nn;
    let v = e1.cross(p).dot(n) / nn;
    let longest = e1.length().max(e2.length()).max((c - b).length());
    Some(PlaneCrossing {
        t,
        min_bary: (1.0 - u - v).min(u).min(v),
        cos: nd.abs() / (nn.sqrt() * d.length()),
        height: nn.sqrt() / longest,
        magnitude: [o, a, b, c]
            .iter()
            .map(|q| q.abs().max_element())
            .fold(0.0, f64::max),
        dir_len: d.length(),
    })
}
