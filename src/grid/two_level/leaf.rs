//! Host mirror of glsl/grid/leaf.glsl: a top cell's leaf resolution and the leaf cells a triangle
//! is inserted into, with the same f32 operations in the same order (adds, multiplies and
//! compares only, which both sides round correctly), so the CPU build equals the GPU's bit for bit.

use crate::grid::GridParams;
use glam::{IVec3, UVec3, Vec3};

/// Largest leaf resolution per axis (it is packed into 8 bits).
pub const MAX_LEAF_RES: u32 = 255;

/// `r^m` for the small exponents the rule uses.
fn power(r: u32, m: u32) -> u32 {
    r.pow(m)
}

/// Leaf resolution of a top cell with `n` references (zero for an empty cell): the largest r up
/// to `MAX_LEAF_RES` with r^m <= density * n over the cell's m non-flat axes, each axis then
/// scaled to its share of the longest side (largest k <= r with k * longest <= r * side).
pub fn leaf_resolution(g: &GridParams, n: u32, density: f32) -> UVec3 {
    if n == 0 {
        return UVec3::ZERO;
    }
    let cell = g.cell_size();
    let m = (0..3).filter(|&a| cell[a] > 0.0).count() as u32;
    if m == 0 {
        return UVec3::ONE;
    }
    let x = density * n as f32;
    // An estimate, then exact corrections (the definition above is the answer, however the
    // estimate rounds).
    let mut r = (x.max(1.0).powf(1.0 / m as f32).floor() as u32).clamp(1, MAX_LEAF_RES);
    while r > 1 && power(r, m) as f32 > x {
        r -= 1;
    }
    while r < MAX_LEAF_RES && power(r + 1, m) as f32 <= x {
        r += 1;
    }
    let cmax = cell.max_element();
    let mut res = UVec3::ONE;
    for a in 0..3 {
        if cell[a] > 0.0 {
            let lim = r as f32 * cell[a];
            let mut k = ((lim / cmax).floor() as u32).clamp(1, r);
            while k > 1 && k as f32 * cmax > lim {
                k -= 1;
            }
            while k < r && (k + 1) as f32 * cmax <= lim {
                k += 1;
            }
            res[a] = k;
        }
    }
    res
}

pub fn pack(r: UVec3) -> u32 {
    r.x | (r.y << 8) | (r.z << 16)
}

pub fn unpack(p: u32) -> UVec3 {
    UVec3::new(p & 0xff, (p >> 8) & 0xff, (p >> 16) & 0xff)
}

/// Lower corner of top cell `c`.
pub fn top_cell_lo(g: &GridParams, c: UVec3) -> Vec3 {
    g.lo() + c.as_vec3() * g.cell_size()
}

pub fn top_cell_coord(g: &GridParams, id: u32) -> UVec3 {
    UVec3::new(
        id % g.res[0],
        (id / g.res[0]) % g.res[1],
        id / (g.res[0] * g.res[1]),
    )
}

/// Leaf cells of top cell `c` (resolution `r`) a triangle with box [`tlo`, `thi`] goes into: the
/// box widened by the top level's pad in world units and clamped to the cell's leaves.
pub fn leaf_cell_range(g: &GridParams, c: UVec3, r: UVec3, tlo: Vec3, thi: Vec3) -> (IVec3, IVec3) {
    let clo = top_cell_lo(g, c);
    let rf = r.as_vec3();
    let linv = rf * g.inv_cell_size();
    let pad = Vec3::splat(g.pad()) * rf;
    let lo_f = (tlo - clo) * linv - pad;
    let hi_f = (thi - clo) * linv + pad;
    let top = (r.as_ivec3() - IVec3::ONE).as_vec3();
    (
        lo_f.floor().clamp(Vec3::ZERO, top).as_ivec3(),
        hi_f.floor().clamp(Vec3::ZERO, top).as_ivec3(),
    )
}

/// Mirror of `to_leaf_space`: leaf cell l of top cell `clo` (resolution `r`) is [l, l + 1].
pub fn to_leaf_space(g: &GridParams, clo: Vec3, r: UVec3, p: Vec3) -> Vec3 {
    (p - clo) * (r.as_vec3() * g.inv_cell_size())
}

fn sat_separates(axis: Vec3, v: [Vec3; 3], h: Vec3) -> bool {
    let p = v.map(|x| x.x * axis.x + x.y * axis.y + x.z * axis.z);
    let r = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
    p[0].min(p[1].min(p[2])) > r || p[0].max(p[1].max(p[2])) < -r
}

fn cross_exact(a: Vec3, b: Vec3) -> Vec3 {
    Vec3::new(
        a.y * b.z - a.z * b.y,
        a.z * b.x - a.x * b.z,
        a.x * b.y - a.y * b.x,
    )
}

/// Mirror of `triangle_overlaps_leaf`: the conservative separating-axis test of a triangle in leaf
/// space (`q`) against leaf cell `l` widened by the insertion pad and a rounding margin.
pub fn triangle_overlaps_leaf(g: &GridParams, r: UVec3, q: [Vec3; 3], l: IVec3) -> bool {
    let centre = l.as_vec3() + Vec3::splat(0.5);
    let v = q.map(|x| x - centre);
    let m = v[0].abs().max(v[1].abs().max(v[2].abs()));
    let margin = 4e-6 * (m.x.max(m.y.max(m.z)) + 1.0);
    let h = Vec3::splat(0.5) + Vec3::splat(g.pad()) * r.as_vec3() + Vec3::splat(margin);
    let lo = v[0].min(v[1].min(v[2]));
    let hi = v[0].max(v[1].max(v[2]));
    if lo.cmpgt(h).any() || hi.cmplt(-h).any() {
        return false;
    }
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    if sat_separates(cross_exact(e[0], e[1]), v, h) {
        return false;
    }
    for u in [Vec3::X, Vec3::Y, Vec3::Z] {
        for edge in e {
            if sat_separates(cross_exact(u, edge), v, h) {
                return false;
            }
        }
    }
    true
}
