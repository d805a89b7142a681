//! The traversal kernel written again in Rust with the same f32 operations: slab test, origin moved
//! to the grid entry, 3D-DDA with exit distances recomputed from integer cells, the same
//! intersectors and the same acceptance rule, over the uniform grid and over the two-level grid.
//! Multi-threaded over rays with rayon.

use super::intersect::{intersect, Intersector, RaySetup};
use super::{Hit, Ray};
use crate::grid::irregular::IrregularGrid;
use crate::grid::two_level::leaf::LeafBlock;
use crate::grid::two_level::{leaf, TwoLevelGrid};
use crate::grid::{Grid, GridParams};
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

fn exit_planes(g: &GridParams, o: Vec3, inv_d: Vec3, c: IVec3, step: IVec3) -> Vec3 {
    let up = up_of(step);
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

/// A ray moved to its entry into the grid box, with everything the walk needs.
struct Entry {
    o: Vec3,
    d: Vec3,
    inv_d: Vec3,
    setup: RaySetup,
    /// The query interval relative to `o`.
    lo: f32,
    hi: f32,
    t_start: f32,
    t_end: f32,
    /// What to add to a hit's t (the distance the origin moved).
    shift: f32,
}

/// Slab test, origin moved to the entry point and re-clipped, moved again while still far (see
/// `trace` in the shader).
fn enter(g: &GridParams, r: &Ray) -> Option<Entry> {
    if !r.is_valid() {
        return None;
    }
    let o_in = Vec3::from(r.origin);
    let d = Vec3::from(r.dir);
    let (bmin, bmax) = (g.lo(), g.hi());
    let inv_d = Vec3::ONE / d;
    let (t0, _) = clip(bmin, bmax, o_in, d, inv_d, (r.tmin, r.tmax))?;
    let mut shift = t0.max(0.0);
    let mut o = if shift > 0.0 {
        moved_origin(o_in, d, shift)
    } else {
        o_in
    };
    let (mut lo, mut hi) = (r.tmin - shift, r.tmax - shift);
    let (mut t_start, mut t_end) = clip(bmin, bmax, o, d, inv_d, (lo, hi))?;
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
        (t_start, t_end) = clip(bmin, bmax, o, d, inv_d, (lo, hi))?;
    }
    Some(Entry {
        o,
        d,
        inv_d,
        setup: RaySetup::new(d),
        lo,
        hi,
        t_start,
        t_end,
        shift,
    })
}

/// 1 on the axes the ray steps up along, else 0 (a cell's exit plane is at its coordinate plus this).
fn up_of(step: IVec3) -> IVec3 {
    IVec3::new(
        (step.x > 0) as i32,
        (step.y > 0) as i32,
        (step.z > 0) as i32,
    )
}

fn step_of(d: Vec3) -> IVec3 {
    IVec3::new(
        (d.x > 0.0) as i32 - (d.x < 0.0) as i32,
        (d.y > 0.0) as i32 - (d.y < 0.0) as i32,
        (d.z > 0.0) as i32 - (d.z < 0.0) as i32,
    )
}

/// The axis whose cell plane comes first (ties: x, then y, then z).
fn first_plane(next: Vec3) -> usize {
    if next.x <= next.y {
        if next.x <= next.z {
            0
        } else {
            2
        }
    } else if next.y <= next.z {
        1
    } else {
        2
    }
}

/// The work one ray's walk did: cells whose triangle lists it tested (every cell the walk visits,
/// empty ones included; for the two-level and irregular grids, leaf cells) and triangle tests. The
/// mirror walks exactly as the kernel, so this is the kernel's work per ray too.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Work {
    pub cells: u32,
    pub tests: u32,
    /// Top cells the walk visits (two-level and irregular grids; empty ones included).
    pub top_cells: u32,
}

thread_local! {
    /// The work of the ray this thread is tracing (reset by `trace_cpu_structure_work`).
    static WORK: std::cell::Cell<Work> = const { std::cell::Cell::new(Work { cells: 0, tests: 0, top_cells: 0 }) };
}

/// Adds to the work of the ray this thread is tracing.
fn count_work(add: impl FnOnce(&mut Work)) {
    WORK.with(|w| {
        let mut x = w.get();
        add(&mut x);
        w.set(x);
    });
}

/// Tests triangle `tri`, keeping it in `h` if it is the closest valid hit so far (ties at equal t
/// to the lower id, as the shader's `closer`).
fn test_triangle(scene: &Scene, tri: u32, e: &Entry, q: Query, h: &mut Hit) {
    let [v0, v1, v2] = scene.triangle(tri as usize);
    if let Some((t, u, v)) = intersect(q.intersector, e.o, e.d, &e.setup, v0, v1, v2) {
        if t.is_finite() && t >= e.lo && t <= e.hi && (t < h.t || (t == h.t && tri < h.id)) {
            *h = Hit { t, id: tri, u, v };
        }
    }
}

/// Tests a cell's triangles; whether the walk may stop (any hit, or a hit by `t_exit`).
fn test_cell(scene: &Scene, tris: &[u32], e: &Entry, q: Query, t_exit: f32, h: &mut Hit) -> bool {
    count_work(|w| {
        w.cells += 1;
        w.tests += tris.len() as u32;
    });
    for &tri in tris {
        test_triangle(scene, tri, e, q, h);
    }
    if q.any_hit {
        h.is_hit()
    } else {
        h.t <= t_exit
    }
}

/// What the walk learns from a top-level cell: whether the hit is final; for an empty cell of a
/// two-level grid, its box of empty cells (`LeafBlock::reach`, 0 for none) and the t by which
/// the hit so far is final (-inf for an occlusion query that has one).
struct Visit {
    found: bool,
    reach: [u32; 3],
    final_by: f32,
}

impl Visit {
    fn plain(found: bool) -> Visit {
        Visit {
            found,
            reach: [0; 3],
            final_by: f32::INFINITY,
        }
    }
}

/// The most top cells an empty box's step reaches past its cell on one axis (the walk packs the
/// three it needs into one 30-bit word, as the shader does).
const STEP_REACH_CAP: u32 = 1023;

/// How far the empty box `reach` extends from its cell in the ray's direction on each axis
/// (0 on axes the ray does not move along).
fn reach_ahead(reach: [u32; 3], step: IVec3) -> IVec3 {
    IVec3::from_array([0, 1, 2].map(|a| {
        let w = reach[a];
        let r = match step[a].signum() {
            1 => w >> 16,
            -1 => w & 0xffff,
            _ => 0,
        };
        r.min(STEP_REACH_CAP) as i32
    }))
}

/// The top-level 3D-DDA; `cell` handles one cell over [t_in, t_exit] (mirror of `walk` in the
/// shader, with its empty-box step: from an empty cell, the walk leaves the cell's box of empty
/// cells in one step).
fn walk(g: &GridParams, e: &Entry, mut cell: impl FnMut(IVec3, f32, f32) -> Visit) {
    let res = g.res().as_ivec3();
    let p = e.o + e.t_start * e.d;
    // Clamped as floats, as on the GPU.
    let mut c = ((p - g.lo()) * g.inv_cell_size())
        .floor()
        .clamp(Vec3::ZERO, (res - IVec3::ONE).as_vec3())
        .as_ivec3();
    let step = step_of(e.d);
    let mut next = exit_planes(g, e.o, e.inv_d, c, step);
    let max_steps = (res.x + res.y + res.z) as u32 + 2;
    let mut t_in = e.t_start;
    for _ in 0..max_steps {
        let t_exit = next.x.min(next.y).min(next.z.min(e.t_end));
        let v = cell(c, t_in, t_exit);
        let ahead = reach_ahead(v.reach, step);
        if !v.found && ahead != IVec3::ZERO {
            // The box as far as the ray can see it: ahead of the cell on each axis it moves along.
            let up = step.cmpgt(IVec3::ZERO);
            let down = step.cmplt(IVec3::ZERO);
            let blo = IVec3::select(down, c - ahead, c);
            let bhi = IVec3::select(up, c + ahead, c);
            let far = IVec3::select(up, bhi + IVec3::ONE, blo);
            let planes = g.lo() + far.as_vec3() * g.cell_size();
            let box_t = Vec3::select(is_zero(step), Vec3::INFINITY, (planes - e.o) * e.inv_d);
            let t_box = box_t.x.min(box_t.y).min(box_t.z);
            if v.final_by <= t_box || t_box >= e.t_end {
                break;
            }
            let a = first_plane(box_t);
            let p = e.o + t_box * e.d;
            let (lo_c, hi_c) = (blo.max(IVec3::ZERO), bhi.min(res - IVec3::ONE));
            let mut nc = ((p - g.lo()) * g.inv_cell_size())
                .floor()
                .clamp(lo_c.as_vec3(), hi_c.as_vec3())
                .as_ivec3();
            nc = IVec3::select(up, nc.max(c), nc);
            nc = IVec3::select(step.cmplt(IVec3::ZERO), nc.min(c), nc);
            nc = IVec3::select(is_zero(step), c, nc);
            nc[a] = far[a] - (step[a] < 0) as i32;
            if nc.cmplt(IVec3::ZERO).any() || nc.cmpge(res).any() {
                break;
            }
            c = nc;
            t_in = t_box;
            next = exit_planes(g, e.o, e.inv_d, c, step);
            continue;
        }
        let a = first_plane(next);
        let mut nc = c;
        nc[a] += step[a];
        let leaves = nc[a] < 0 || nc[a] >= res[a];
        if v.found || t_exit >= e.t_end || leaves {
            break;
        }
        c = nc;
        t_in = t_exit;
        next[a] = exit_planes(g, e.o, e.inv_d, c, step)[a];
    }
}

fn finish(mut h: Hit, e: &Entry) -> Hit {
    if h.is_hit() {
        h.t += e.shift;
    }
    h
}

pub fn trace_cpu(scene: &Scene, grid: &Grid, r: &Ray, q: Query) -> Hit {
    let g = &grid.params;
    let Some(e) = enter(g, r) else {
        return Hit::NONE;
    };
    let mut h = Hit::NONE;
    walk(g, &e, |c, _, t_exit| {
        Visit::plain(test_cell(
            scene,
            grid.cell(g.cell_id(c) as usize),
            &e,
            q,
            t_exit,
            &mut h,
        ))
    });
    finish(h, &e)
}

/// Whether the two-level walks take the empty-box step (`GRIDRAY_TOP_SKIP=0` turns it off, on the
/// GPU and in the mirror alike, to measure it).
pub fn top_skip() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("GRIDRAY_TOP_SKIP").map_or(true, |v| v != "0"))
}

/// A top cell's leaf block as the walks inside it see it (mirror of `BlockSpan`): the leaf walk
/// runs from `ol` (the ray's point at `s` relative to the cell's corner), with leaf-walk distances
/// t' counted from there; s = 0 unless the level walks in its cell's frame.
struct BlockSpan {
    first: IVec3,
    last: IVec3,
    ol: Vec3,
    linv: Vec3,
    lsize: Vec3,
    s: f32,
    tb: f32,
    /// The ray's entry into the block in t'.
    t_first: f32,
    /// The structure's `cell_frames`: without them `ol` holds the cell's corner and the walk runs
    /// in the ray's t from its origin, as the kernel built without `CELL_FRAMES` does.
    frames: bool,
}

/// Mirror of `local_origin`: (o - clo) + s d rounded once to f32.
fn local_origin(o: Vec3, d: Vec3, clo: Vec3, s: f32) -> Vec3 {
    let m = |a: usize| ((o[a] as f64 - clo[a] as f64) + s as f64 * d[a] as f64) as f32;
    Vec3::new(m(0), m(1), m(2))
}

/// Mirror of `enter_block`: the part of [t_in, t_out] inside top cell `c`'s block, widened by the
/// pad (outside it the cell holds nothing), in the cell's frame.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(a <= b)` is the test that NaN fails
fn enter_block(
    g: &GridParams,
    frames: bool,
    c: IVec3,
    k: &LeafBlock,
    e: &Entry,
    t_in: f32,
    t_out: f32,
) -> Option<BlockSpan> {
    let first = k.lmin.as_ivec3();
    let last = (k.lmin + k.dims).as_ivec3() - IVec3::ONE;
    let clo = leaf::top_cell_lo(g, c.as_uvec3());
    let rf = k.res.as_vec3();
    let linv = rf * g.inv_cell_size();
    let lsize = g.cell_size() / rf;
    let pad = Vec3::splat(g.pad()) * g.cell_size();
    let box_lo = clo + first.as_vec3() * lsize - pad;
    let box_hi = clo + (last + IVec3::ONE).as_vec3() * lsize + pad;
    let (mut ta, mut tb) = (t_in, t_out);
    for a in 0..3 {
        if e.d[a] != 0.0 {
            let t0 = (box_lo[a] - e.o[a]) * e.inv_d[a];
            let t1 = (box_hi[a] - e.o[a]) * e.inv_d[a];
            ta = ta.max(t0.min(t1));
            tb = tb.min(t0.max(t1));
        } else if e.o[a] < box_lo[a] || e.o[a] > box_hi[a] {
            return None;
        }
    }
    // A NaN bound misses too, as in the kernel's `!(t_first <= b.tb)`.
    if !(ta <= tb) {
        return None;
    }
    if !frames {
        return Some(BlockSpan {
            first,
            last,
            ol: clo,
            linv,
            lsize,
            s: 0.0,
            tb,
            t_first: ta,
            frames,
        });
    }
    let (s, ol) = if leaf::leaf_cell_frame(g, k.res) {
        (ta, local_origin(e.o, e.d, clo, ta))
    } else {
        (0.0, e.o - clo)
    };
    Some(BlockSpan {
        first,
        last,
        ol,
        linv,
        lsize,
        s,
        tb: tb - s,
        t_first: ta - s,
        frames,
    })
}

impl BlockSpan {
    /// Mirror of `leaf_at`: the leaf cell of the ray's point at t' (from `s`), clamped into
    /// [lo, hi].
    fn leaf_at(&self, e: &Entry, t: f32, lo: IVec3, hi: IVec3) -> IVec3 {
        self.leaf_point(e, t)
            .floor()
            .clamp(lo.as_vec3(), hi.as_vec3())
            .as_ivec3()
    }
    /// Mirror of `leaf_point`: the ray's point at t' in leaf coordinates.
    fn leaf_point(&self, e: &Entry, t: f32) -> Vec3 {
        if self.frames {
            (self.ol + t * e.d) * self.linv
        } else {
            (e.o + t * e.d - self.ol) * self.linv
        }
    }
    /// Mirror of `leaf_planes_t`: distances (t') to the leaf planes at leaf coordinates `k`.
    fn planes_t(&self, e: &Entry, k: Vec3) -> Vec3 {
        if self.frames {
            (k * self.lsize - self.ol) * e.inv_d
        } else {
            (self.ol + k * self.lsize - e.o) * e.inv_d
        }
    }
    /// Mirror of `ray_t`: a leaf-walk distance as the ray's t.
    fn ray_t(&self, te: f32) -> f32 {
        if self.frames {
            self.s + te
        } else {
            te
        }
    }
}

fn is_zero(step: IVec3) -> BVec3 {
    BVec3::new(step.x == 0, step.y == 0, step.z == 0)
}

/// A top cell's leaf block as the ray enters it: the block, the part of the ray inside it, its
/// first leaf cell, and the leaf cell at the entry point.
struct BlockEntry {
    k: LeafBlock,
    b: BlockSpan,
    begin: u32,
    lc: IVec3,
}

/// The top-level walk of a structure with leaf blocks (two-level and irregular), with `inner`
/// walking the block of every non-empty top cell the ray visits; `inner` says whether the hit is
/// final.
#[allow(clippy::too_many_arguments)]
fn trace_blocks(
    scene: &Scene,
    g: &GridParams,
    frames: bool,
    blocks: &[LeafBlock],
    leaf_begin: &[u32],
    spanning: &[u32],
    r: &Ray,
    q: Query,
    mut inner: impl FnMut(&Entry, BlockEntry, &mut Hit) -> bool,
) -> Hit {
    let Some(e) = enter(g, r) else {
        return Hit::NONE;
    };
    let mut h = Hit::NONE;
    // The spanning triangles first (`test_spanning` in the shader), counted as tests only.
    count_work(|w| w.tests += spanning.len() as u32);
    for &tri in spanning {
        test_triangle(scene, tri, &e, q, &mut h);
    }
    if q.any_hit && h.is_hit() {
        return finish(h, &e);
    }
    walk(g, &e, |c, t_in, t_exit| {
        count_work(|w| w.top_cells += 1);
        let cid = g.cell_id(c) as usize;
        let k = blocks[cid];
        let entered = if k.is_empty() {
            None
        } else {
            enter_block(g, frames, c, &k, &e, t_in, t_exit)
        };
        let found = entered.is_some_and(|b| {
            let lc = b.leaf_at(&e, b.t_first, b.first, b.last);
            let begin = leaf_begin[cid];
            inner(&e, BlockEntry { k, b, begin, lc }, &mut h)
        });
        let final_by = match (q.any_hit, h.is_hit()) {
            (true, true) => f32::NEG_INFINITY,
            (true, false) => f32::INFINITY,
            (false, _) => h.t,
        };
        let done = if q.any_hit { h.is_hit() } else { h.t <= t_exit };
        Visit {
            found: found || done,
            reach: if k.is_empty() && top_skip() {
                k.reach
            } else {
                [0; 3]
            },
            final_by,
        }
    });
    finish(h, &e)
}

/// Mirror of `walk_leaves` in the shader: the 3D-DDA through a top cell's leaf block.
fn walk_leaves(
    scene: &Scene,
    grid: &TwoLevelGrid,
    e: &Entry,
    q: Query,
    be: BlockEntry,
    h: &mut Hit,
) -> bool {
    let BlockEntry {
        k,
        b,
        begin,
        mut lc,
    } = be;
    let step = step_of(e.d);
    let up = up_of(step);
    let plane_t = |lc: IVec3| {
        let t = b.planes_t(e, (lc + up).as_vec3());
        Vec3::select(is_zero(step), Vec3::INFINITY, t)
    };
    let mut next = plane_t(lc);
    for _ in 0..(k.dims.x + k.dims.y + k.dims.z + 2) {
        let te = next.x.min(next.y).min(next.z.min(b.tb));
        let id = begin + k.local_id(lc.as_uvec3());
        if test_cell(scene, grid.leaf(id as usize), e, q, b.ray_t(te), h) {
            return true;
        }
        let a = first_plane(next);
        lc[a] += step[a];
        if te >= b.tb || lc[a] < b.first[a] || lc[a] > b.last[a] {
            break;
        }
        next[a] = plane_t(lc)[a];
    }
    false
}

/// Mirror of `walk_cells` in the shader: cell to cell through a top cell's irregular cells.
fn walk_cells(
    scene: &Scene,
    grid: &IrregularGrid,
    e: &Entry,
    q: Query,
    be: BlockEntry,
    h: &mut Hit,
) -> bool {
    let BlockEntry {
        k,
        b,
        begin,
        mut lc,
    } = be;
    let step = step_of(e.d);
    for _ in 0..(k.dims.x + k.dims.y + k.dims.z + 2) {
        let id = grid.map[(begin + k.local_id(lc.as_uvec3())) as usize] as usize;
        let cell = grid.cells[id];
        let (elo, ehi) = crate::grid::irregular::rules::unpack_box(cell.ebox);
        let (elo, ehi) = (elo.as_ivec3(), ehi.as_ivec3());
        let exit_plane = IVec3::select(BVec3::new(step.x > 0, step.y > 0, step.z > 0), ehi, elo);
        let t = b.planes_t(e, exit_plane.as_vec3());
        let next = Vec3::select(is_zero(step), Vec3::INFINITY, t);
        let te = next.x.min(next.y).min(next.z.min(b.tb));
        let found = match cell.sub() {
            Some((first, l)) => walk_sub(scene, grid, e, q, &b, lc, (first, l), h),
            None => test_cell(scene, grid.cell_refs(id), e, q, b.ray_t(te), h),
        };
        if found {
            return true;
        }
        if te >= b.tb {
            break;
        }
        let a = first_plane(next);
        let mut nl = b.leaf_at(e, te, elo, ehi - IVec3::ONE);
        for i in 0..3 {
            nl[i] = match step[i] {
                1 => nl[i].max(lc[i]),
                -1 => nl[i].min(lc[i]),
                _ => lc[i],
            };
        }
        nl[a] = if step[a] > 0 { ehi[a] } else { elo[a] - 1 };
        lc = nl;
        if lc.cmplt(b.first).any() || lc.cmpgt(b.last).any() {
            break;
        }
    }
    false
}

/// Mirror of `sub_step` in the shader: the 3D-DDA through the sub-grid of leaf cell `lc` (first
/// sub-cell and log2 resolution `sub`), from the ray's point where its line enters the cell's
/// box until a step leaves the sub-grid or passes the block's exit. The sub-cells are the leaf
/// cells at 2^l times the block's resolution: their planes are the leaf planes at coordinates
/// k / 2^l, exactly.
#[allow(clippy::too_many_arguments)]
fn walk_sub(
    scene: &Scene,
    grid: &IrregularGrid,
    e: &Entry,
    q: Query,
    b: &BlockSpan,
    lc: IVec3,
    (base, l): (u32, u32),
    h: &mut Hit,
) -> bool {
    let s = 1i32 << l;
    let scale = s as f32;
    let step = step_of(e.d);
    let up = up_of(step);
    let entry = b.planes_t(e, (lc + IVec3::ONE - up).as_vec3());
    let entry = Vec3::select(is_zero(step), Vec3::NEG_INFINITY, entry);
    let t_in = entry.x.max(entry.y).max(entry.z);
    let first = lc * s;
    let last = first + IVec3::splat(s - 1);
    let mut sc = (b.leaf_point(e, t_in) * scale)
        .floor()
        .clamp(first.as_vec3(), last.as_vec3())
        .as_ivec3();
    let plane_t = |sc: IVec3| {
        let t = b.planes_t(e, (sc + up).as_vec3() / scale);
        Vec3::select(is_zero(step), Vec3::INFINITY, t)
    };
    let mut next = plane_t(sc);
    for _ in 0..3 * s {
        let ts = next.x.min(next.y).min(next.z.min(b.tb));
        let d = sc - first;
        let range = grid.sub_ranges[(base as i32 + (d.z * s + d.y) * s + d.x) as usize];
        if test_cell(scene, grid.range_refs(range), e, q, b.ray_t(ts), h) {
            return true;
        }
        let a = first_plane(next);
        sc[a] += step[a];
        // As the shader's `ts < tb`: a NaN ends the walk too.
        let before_end = ts.partial_cmp(&b.tb) == Some(std::cmp::Ordering::Less);
        if !before_end || sc[a] < first[a] || sc[a] > last[a] {
            break;
        }
        next[a] = plane_t(sc)[a];
    }
    false
}

/// The irregular traversal: the top-level walk with a cell-to-cell walk in every non-empty cell.
pub fn trace_cpu_irregular(scene: &Scene, grid: &IrregularGrid, r: &Ray, q: Query) -> Hit {
    trace_blocks(
        scene,
        &grid.params,
        grid.cell_frames,
        &grid.blocks,
        &grid.leaf_begin,
        &grid.spanning,
        r,
        q,
        |e, be, h| walk_cells(scene, grid, e, q, be, h),
    )
}

/// The two-level traversal: the top-level walk with a leaf-level walk in every non-empty cell.
pub fn trace_cpu_two_level(scene: &Scene, grid: &TwoLevelGrid, r: &Ray, q: Query) -> Hit {
    trace_blocks(
        scene,
        &grid.params,
        grid.cell_frames,
        &grid.blocks,
        &grid.leaf_begin,
        &grid.spanning,
        r,
        q,
        |e, be, h| walk_leaves(scene, grid, e, q, be, h),
    )
}

/// Any of gridray's CPU structures.
#[derive(Clone, Copy)]
pub enum CpuStructure<'a> {
    Uniform(&'a Grid),
    TwoLevel(&'a TwoLevelGrid),
    Irregular(&'a IrregularGrid),
}

pub fn trace_cpu_structure(scene: &Scene, s: CpuStructure, r: &Ray, q: Query) -> Hit {
    match s {
        CpuStructure::Uniform(g) => trace_cpu(scene, g, r, q),
        CpuStructure::TwoLevel(g) => trace_cpu_two_level(scene, g, r, q),
        CpuStructure::Irregular(g) => trace_cpu_irregular(scene, g, r, q),
    }
}

/// `trace_cpu_structure` and the work the walk did.
pub fn trace_cpu_structure_work(scene: &Scene, s: CpuStructure, r: &Ray, q: Query) -> (Hit, Work) {
    WORK.with(|w| w.set(Work::default()));
    let h = trace_cpu_structure(scene, s, r, q);
    (h, WORK.with(|w| w.get()))
}

pub fn trace_cpu_all(scene: &Scene, grid: &Grid, rays: &[Ray], q: Query) -> Vec<Hit> {
    trace_cpu_structure_all(scene, CpuStructure::Uniform(grid), rays, q)
}

pub fn trace_cpu_structure_all(scene: &Scene, s: CpuStructure, rays: &[Ray], q: Query) -> Vec<Hit> {
    let mut hits = vec![Hit::NONE; rays.len()];
    trace_cpu_structure_into(scene, s, rays, q, &mut hits);
    hits
}

/// `trace_cpu_structure_all` into memory the caller provides (and may have timed apart).
pub fn trace_cpu_structure_into(
    scene: &Scene,
    s: CpuStructure,
    rays: &[Ray],
    q: Query,
    hits: &mut [Hit],
) {
    hits.par_iter_mut()
        .zip(rays.par_iter())
        .for_each(|(h, r)| *h = trace_cpu_structure(scene, s, r, q));
}
