//! Host mirror of glsl/grid/leaf.glsl: a top cell's leaf resolution and the leaf cells a triangle
//! is inserted into, with the same f32 operations in the same order (adds, multiplies and
//! compares only, which both sides round correctly), so the CPU build equals the GPU's bit for bit.

use crate::grid::GridParams;
use glam::{IVec3, UVec3, Vec3};

/// Largest leaf resolution per axis (packed into 16 bits).
pub const MAX_LEAF_RES: u32 = 65535;

/// A top cell's leaf level (mirror of `LeafBlock` in glsl/grid/leaf.glsl): the resolution the
/// whole cell would have, and the block of those leaf cells, from `lmin` with `dims` per axis,
/// that covers the cell's content; only the block exists. `res.x == 0`: an empty cell.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LeafBlock {
    pub res: UVec3,
    pub lmin: UVec3,
    pub dims: UVec3,
    /// An empty cell's box of empty top cells (stage "top skip"): per axis, how many top cells it
    /// reaches below the cell (low 16 bits) and above it (high 16 bits); 0 for a cell with
    /// content. It takes an empty block's words 1 to 3, where a block with content has its
    /// resolution.
    pub reach: [u32; 3],
}

impl LeafBlock {
    pub fn is_empty(&self) -> bool {
        self.res.x == 0
    }
    pub fn cells(&self) -> u64 {
        self.dims.x as u64 * self.dims.y as u64 * self.dims.z as u64
    }
    /// The two uvec4 the GPU stores.
    pub fn words(&self) -> [u32; 8] {
        let w = |a: usize| self.lmin[a] | (self.dims[a] << 16);
        let [a, b, c] = if self.is_empty() {
            self.reach
        } else {
            [self.res.y, self.res.z, 0]
        };
        [self.res.x, a, b, c, w(0), w(1), w(2), 0]
    }
    pub fn from_words(w: &[u32]) -> Self {
        let empty = w[0] == 0;
        LeafBlock {
            res: if empty {
                UVec3::ZERO
            } else {
                UVec3::new(w[0], w[1], w[2])
            },
            lmin: UVec3::new(w[4] & 0xffff, w[5] & 0xffff, w[6] & 0xffff),
            dims: UVec3::new(w[4] >> 16, w[5] >> 16, w[6] >> 16),
            reach: if empty { [w[1], w[2], w[3]] } else { [0; 3] },
        }
    }
    /// Id of leaf `l` within the block.
    pub fn local_id(&self, l: UVec3) -> u32 {
        let d = l - self.lmin;
        (d.z * self.dims.y + d.y) * self.dims.x + d.x
    }
}

/// Mirror of `axis_resolution`: R leaf cells along the longest side, each non-flat axis the
/// largest k in [1, R] with k * longest <= R * side.
pub fn axis_resolution(cell: Vec3, r: u32) -> UVec3 {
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

/// Mirror of `block_of`: the block of leaf cells at `res` covering [umin, umax] (cell units).
pub fn block_of(res: UVec3, umin: Vec3, umax: Vec3) -> (UVec3, UVec3) {
    let top = (res - UVec3::ONE).as_vec3();
    let lo = (umin * res.as_vec3())
        .floor()
        .clamp(Vec3::ZERO, top)
        .as_uvec3();
    let hi = (umax * res.as_vec3())
        .floor()
        .clamp(Vec3::ZERO, top)
        .as_uvec3();
    (lo, hi.max(lo) - lo + UVec3::ONE)
}

/// Mirror of `leaf_block`: the finest R up to `MAX_LEAF_RES` whose block over the content has at
/// most density * n cells, by the same fixed 16-step bisection as the GPU.
pub fn leaf_block(g: &GridParams, n: u32, density: f32, umin: Vec3, umax: Vec3) -> LeafBlock {
    if n == 0 {
        return LeafBlock::default();
    }
    let x = density * n as f32;
    let t = x.floor().clamp(1.0, 4294967040.0) as u32;
    let fits = |d: UVec3| d.x <= (t / d.z) / d.y;
    let (mut lo, mut hi) = (1u32, MAX_LEAF_RES);
    for _ in 0..16 {
        let mid = (lo + hi + 1) >> 1;
        let (_, dims) = block_of(axis_resolution(g.cell_size(), mid), umin, umax);
        if fits(dims) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    let res = axis_resolution(g.cell_size(), lo);
    let (lmin, dims) = block_of(res, umin, umax);
    LeafBlock {
        res,
        lmin,
        dims,
        reach: [0; 3],
    }
}

/// Mirror of `coarse_block`: the cube rule's resolution for the whole cell, restricted to the
/// block over the content.
pub fn coarse_block(g: &GridParams, n: u32, density: f32, umin: Vec3, umax: Vec3) -> LeafBlock {
    let mut k = leaf_block(g, n, density, Vec3::ZERO, Vec3::ONE);
    if n > 0 {
        (k.lmin, k.dims) = block_of(k.res, umin, umax);
    }
    k
}

/// Steps of the probe's ladder (mirror of `LADDER` in glsl/grid/leaf.glsl): the fine block, then
/// its resolution halved up to three times over the same content.
pub const LADDER: u32 = 4;

/// Mirror of `climbs_ladder`: whether steps past the fine block are tried, i.e. the coarse block
/// uses at most 1/64 of the leaf budget over the content.
pub fn climbs_ladder(n: u32, density: f32, coarse: &LeafBlock) -> bool {
    let x = density * n as f32;
    let t = x.floor().clamp(1.0, 4294967040.0) as u32;
    let d = coarse.dims;
    d.z != 0 && d.y != 0 && d.x <= ((t / 64) / d.z) / d.y
}

/// Mirror of `ladder_block`: step `j` of the ladder that starts at the fine block.
pub fn ladder_block(g: &GridParams, fine: &LeafBlock, j: u32, umin: Vec3, umax: Vec3) -> LeafBlock {
    if j == 0 || fine.res.x == 0 {
        return *fine;
    }
    let res = axis_resolution(g.cell_size(), (fine.res.max_element() >> j).max(1));
    let (lmin, dims) = block_of(res, umin, umax);
    LeafBlock {
        res,
        lmin,
        dims,
        reach: [0; 3],
    }
}

/// Most candidate pairs per reference-or-leaf-cell the fine block may cost (see `keep_fine`).
pub const CANDIDATE_FACTOR: u64 = 4;

/// Mirror of `keep_fine`: the fine block is kept while its candidate pairs are at most
/// `CANDIDATE_FACTOR` times max(density * n, n).
pub fn keep_fine(n: u32, density: f32, candidates: u64) -> bool {
    let x = density * n as f32;
    let t = x.floor().clamp(1.0, 4294967040.0) as u32;
    let limit = t.max(n) as u64;
    candidates <= u32::MAX as u64 && candidates <= limit * CANDIDATE_FACTOR
}

/// Mirror of `cell_units_box`: a triangle's padded box in cell units, clipped to the cell.
pub fn cell_units_box(g: &GridParams, clo: Vec3, tlo: Vec3, thi: Vec3) -> (Vec3, Vec3) {
    let inv = g.inv_cell_size();
    let pad = Vec3::splat(g.pad());
    let a = (tlo - clo) * inv - pad;
    let b = (thi - clo) * inv + pad;
    (
        a.clamp(Vec3::ZERO, Vec3::ONE),
        b.clamp(Vec3::ZERO, Vec3::ONE),
    )
}

/// Lower corner of top cell `c`.
pub fn top_cell_lo(g: &GridParams, c: UVec3) -> Vec3 {
    g.lo() + c.as_vec3() * g.cell_size()
}

pub fn top_cell_coord(g: &GridParams, id: u32) -> UVec3 {
    grid_coord(g.res(), id)
}

/// Coordinates of cell `id` of a grid of `res` cells (x fastest, then y, then z).
pub fn grid_coord(res: UVec3, id: u32) -> UVec3 {
    UVec3::new(id % res.x, (id / res.x) % res.y, id / (res.x * res.y))
}

const PAD_ULPS_SCENE: f32 = 1.907_348_6e-6;
const PAD_ULPS_CELL: f32 = 3.814_697_3e-6;
/// Share of the top-level references that levels which would walk in their cell's frame must pass
/// for a structure to use cell frames (mirror of `CELL_FRAME_SHARE`).
const CELL_FRAME_SHARE: f32 = 0.5;

fn leaf_lmax(g: &GridParams, res: UVec3) -> f32 {
    let linv = res.as_vec3() * g.inv_cell_size();
    linv.x.max(linv.y.max(linv.z))
}

fn leaf_cell_magnitude(g: &GridParams) -> f32 {
    g.cell_size().max_element() * (1.0 + 2.0 * g.pad())
}

/// Mirror of `leaf_cell_frame`: whether a leaf level of resolution `res` would walk in its top
/// cell's frame (its leaves are small against the scene's coordinates).
pub fn leaf_cell_frame(g: &GridParams, res: UVec3) -> bool {
    let scene_term = PAD_ULPS_SCENE * g.magnitude() * leaf_lmax(g, res);
    scene_term > 0.01 && 2.0 * leaf_cell_magnitude(g) < g.magnitude()
}

/// Mirror of `cell_frames_on`: whether a structure whose cell-frame levels hold `frame_refs` of
/// the top level's references uses cell frames.
pub fn cell_frames_on(g: &GridParams, frame_refs: u32) -> bool {
    let total = g.refs[0] as f32 + 4_294_967_296.0 * g.refs[1] as f32;
    frame_refs as f32 > CELL_FRAME_SHARE * total
}

/// Mirror of `leaf_pad`: the leaf level's insertion pad in leaf cells, 1e-4 plus 16 ulp of the
/// scene's largest coordinate (scene's frame) or 32 ulp of the top cell's padded size (cell's
/// frame), measured in leaf cells.
pub fn leaf_pad(g: &GridParams, frames: bool, res: UVec3) -> f32 {
    level_pad(g, frames && leaf_cell_frame(g, res), leaf_lmax(g, res))
}

/// Mirror of `level_pad`: the pad of a level whose finest cells per unit length are `lmax`,
/// walked in its cell's frame or the scene's.
fn level_pad(g: &GridParams, cell_frame: bool, lmax: f32) -> f32 {
    if cell_frame {
        1e-4 + PAD_ULPS_CELL * leaf_cell_magnitude(g) * lmax
    } else {
        1e-4 + PAD_ULPS_SCENE * g.magnitude() * lmax
    }
}

/// Mirror of `sub_pad`: the insertion pad, in sub-cells, of a sub-grid of 2^`l` per axis in a leaf
/// cell of resolution `res`. It walks in its leaf level's frame (decided at `res`), and the
/// coordinate term grows with s as the sub-cells shrink: the same distance as the leaf level's.
pub fn sub_pad(g: &GridParams, frames: bool, res: UVec3, l: u32) -> f32 {
    let lmax = leaf_lmax(g, res) * (1u32 << l) as f32;
    level_pad(g, frames && leaf_cell_frame(g, res), lmax)
}

/// Mirror of `sub_cell_range`: the sub-cells (at leaf coordinates of resolution `res << l`) of
/// the sub-grid in leaf cell `lc` of top cell `c` that a triangle with box [`tlo`, `thi`] goes
/// into: the box widened by the sub-grid's pad and clamped to the leaf cell's sub-cells.
#[allow(clippy::too_many_arguments)]
pub fn sub_cell_range(
    g: &GridParams,
    frames: bool,
    c: UVec3,
    res: UVec3,
    l: u32,
    lc: UVec3,
    tlo: Vec3,
    thi: Vec3,
) -> (IVec3, IVec3) {
    let clo = top_cell_lo(g, c);
    let linv = (res << l).as_vec3() * g.inv_cell_size();
    let pad = Vec3::splat(sub_pad(g, frames, res, l));
    let lo_f = (tlo - clo) * linv - pad;
    let hi_f = (thi - clo) * linv + pad;
    let first = (lc << l).as_vec3();
    let last = ((lc << l) + UVec3::splat((1u32 << l) - 1)).as_vec3();
    (
        lo_f.floor().clamp(first, last).as_ivec3(),
        hi_f.floor().clamp(first, last).as_ivec3(),
    )
}

/// Mirror of `leaf_cell_range`: leaf cells of top cell `c` (leaf level `k`) a triangle with box
/// [`tlo`, `thi`] goes into: the box widened by the top level's pad in world units and clamped to
/// the cell's leaf block.
pub fn leaf_cell_range(
    g: &GridParams,
    frames: bool,
    c: UVec3,
    k: &LeafBlock,
    tlo: Vec3,
    thi: Vec3,
) -> (IVec3, IVec3) {
    let clo = top_cell_lo(g, c);
    let rf = k.res.as_vec3();
    let linv = rf * g.inv_cell_size();
    let pad = Vec3::splat(leaf_pad(g, frames, k.res));
    let lo_f = (tlo - clo) * linv - pad;
    let hi_f = (thi - clo) * linv + pad;
    let first = k.lmin.as_vec3();
    let last = (k.lmin + k.dims - UVec3::ONE).as_vec3();
    (
        lo_f.floor().clamp(first, last).as_ivec3(),
        hi_f.floor().clamp(first, last).as_ivec3(),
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
pub fn triangle_overlaps_leaf(
    g: &GridParams,
    frames: bool,
    r: UVec3,
    q: [Vec3; 3],
    l: IVec3,
) -> bool {
    triangle_overlaps_cell(q, l, leaf_pad(g, frames, r))
}

/// Mirror of `triangle_overlaps_cell`: the same test against unit cell `l` widened by `pad`.
pub fn triangle_overlaps_cell(q: [Vec3; 3], l: IVec3, pad: f32) -> bool {
    let centre = l.as_vec3() + Vec3::splat(0.5);
    let v = q.map(|x| x - centre);
    let m = v[0].abs().max(v[1].abs().max(v[2].abs()));
    let margin = 4e-6 * (m.x.max(m.y.max(m.z)) + 1.0);
    let h = Vec3::splat(0.5) + Vec3::splat(pad) + Vec3::splat(margin);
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
