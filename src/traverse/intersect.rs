//! CPU mirrors of glsl/intersect.glsl: the watertight test (with its exact double-precision
//! fallback) and Moeller-Trumbore. Same f32 operations in the same order.

use glam::Vec3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Intersector {
    /// Woop, Benthin and Wald 2013: no ray passes between triangles sharing an edge.
    #[default]
    Watertight,
    /// Moeller-Trumbore: faster to set up, not watertight.
    Mt,
}

impl Intersector {
    pub fn spec_value(self) -> u32 {
        match self {
            Intersector::Watertight => 0,
            Intersector::Mt => 1,
        }
    }
}

/// Per-ray constants of the watertight test.
#[derive(Clone, Copy, Debug)]
pub struct RaySetup {
    k: [usize; 3],
    s: [f32; 3],
}

impl RaySetup {
    pub fn new(d: Vec3) -> RaySetup {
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
        let mut kx = if kz == 2 { 0 } else { kz + 1 };
        let mut ky = if kx == 2 { 0 } else { kx + 1 };
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let sz = 1.0 / d[kz];
        RaySetup {
            k: [kx, ky, kz],
            s: [d[kx] * sz, d[ky] * sz, sz],
        }
    }
}

/// Returns (t, u, v) with p = (1-u-v) v0 + u v1 + v v2.
pub fn intersect_watertight(
    o: Vec3,
    r: &RaySetup,
    v0: Vec3,
    v1: Vec3,
    v2: Vec3,
) -> Option<(f32, f32, f32)> {
    let (a, b, c) = (v0 - o, v1 - o, v2 - o);
    let [kx, ky, kz] = r.k;
    let [sx, sy, sz] = r.s;
    let ax = a[kx] - sx * a[kz];
    let ay = a[ky] - sy * a[kz];
    let bx = b[kx] - sx * b[kz];
    let by = b[ky] - sy * b[kz];
    let cx = c[kx] - sx * c[kz];
    let cy = c[ky] - sy * c[kz];
    let mut eu = cx * by - cy * bx;
    let mut ev = ax * cy - ay * cx;
    let mut ew = bx * ay - by * ax;
    if eu == 0.0 || ev == 0.0 || ew == 0.0 {
        let d = |p: f32, q: f32, r: f32, s: f32| (p as f64 * q as f64 - r as f64 * s as f64) as f32;
        eu = d(cx, by, cy, bx);
        ev = d(ax, cy, ay, cx);
        ew = d(bx, ay, by, ax);
    }
    if (eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0) {
        return None;
    }
    let det = eu + ev + ew;
    let (az, bz, cz) = (sz * a[kz], sz * b[kz], sz * c[kz]);
    let tt = eu * az + ev * bz + ew * cz;
    // Outside a safe range (products of coordinates overflow near 1e13 or sink into denormals),
    // everything after the shear again in f64, rounded once (as the shader does with doubles).
    if !(det.abs() >= 1e-30 && det.abs() <= 1e30 && tt.abs() <= 1e30) {
        let f = |x: f32| x as f64;
        let du = f(cx) * f(by) - f(cy) * f(bx);
        let dv = f(ax) * f(cy) - f(ay) * f(cx);
        let dw = f(bx) * f(ay) - f(by) * f(ax);
        if (du < 0.0 || dv < 0.0 || dw < 0.0) && (du > 0.0 || dv > 0.0 || dw > 0.0) {
            return None;
        }
        let ddet = du + dv + dw;
        if ddet == 0.0 {
            return None;
        }
        let s = f(sz);
        let dt = du * (s * f(a[kz])) + dv * (s * f(b[kz])) + dw * (s * f(c[kz]));
        let t = (dt / ddet) as f32;
        return (!t.is_nan()).then_some((t, (dv / ddet) as f32, (dw / ddet) as f32));
    }
    if det == 0.0 || det.is_nan() {
        return None;
    }
    let inv_det = 1.0 / det;
    let t = tt * inv_det;
    if t.is_nan() {
        return None;
    }
    Some((t, ev * inv_det, ew * inv_det))
}

/// Moeller-Trumbore, two-sided.
pub fn intersect_mt(o: Vec3, d: Vec3, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<(f32, f32, f32)> {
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

pub fn intersect(
    which: Intersector,
    o: Vec3,
    d: Vec3,
    setup: &RaySetup,
    v0: Vec3,
    v1: Vec3,
    v2: Vec3,
) -> Option<(f32, f32, f32)> {
    match which {
        Intersector::Watertight => intersect_watertight(o, setup, v0, v1, v2),
        Intersector::Mt => intersect_mt(o, d, v0, v1, v2),
    }
}
