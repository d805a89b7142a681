//! Host mirror of glsl/grid/irregular.glsl: the merge pass's cost model and pairing rule, and the
//! expansion pass's rule, with the same integer steps and f32 operations in the same order
//! (multiplies, adds and compares only), so the CPU build equals the GPU's bit for bit.

use crate::grid::two_level::leaf::LeafBlock;
use crate::grid::GridParams;
use glam::UVec3;

/// Cost of one traversal step (find the cell, compute its exit) in the merge's cost model.
pub const COST_STEP: f32 = 1.0;
/// Cost of one ray-triangle test in the merge's cost model.
pub const COST_TEST: f32 = 1.0;
/// Two cells merge only if their reference lists together hold at most this many entries (the
/// default of `IrregularOptions::merge_cap`). It bounds every loop of the merge kernel (llvmpipe
/// ends loops after 65,535 iterations), and it is checked before the union is counted. The
/// longest list walk sets a merge round's time on the GPU: on the H100, Conference's merge took
/// 15.6 ms at 8192, 3.22 ms at 512 and 1.96 ms at 64, and its rays ran as fast at 64 as at 512
/// (docs/results.md §16): merging cells of many triangles saves steps that cost little beside
/// their tests.
pub const MERGE_LIST_CAP: u32 = 64;
/// Work (layer voxels looked at plus list entries compared) one cell's expansion may spend (the
/// default of `IrregularOptions::expand_work`). As with the merge cap, the largest expansion sets
/// the pass's time: Conference's took 2.52 ms at 4096 and 0.33 ms at 256 on the H100, with the
/// same rays per second.
pub const EXPAND_WORK: u32 = 256;
/// Leaf cells from which the merge rounds after the first level run over work lists on GPUs (the
/// default of `IrregularOptions::merge_lists_from` there; glsl/grid/merge.comp). On the H200
/// (docs/results.md §36, against the same build over every slot) the lists took the merge from
/// 2.16 to 1.35 ms on the Dragon at the fast-trace preset (6.2M leaf cells), from 0.79 to 0.64 ms
/// at fast-build (2.3M) and from 0.71 to 0.61 ms on Conference at fast-trace (1.8M). Between 0.5M
/// and 1M leaf cells they were within 3% either way, and 6% slower on Conference at fast-build
/// (692k): there an indirect dispatch's barrier and the lists' atomics cost about what the
/// skipped slots save. CPU devices run every invocation, so there skipping slots pays at any
/// size: lavapipe's merge took a third less time on the builtin room and the teapot with the
/// lists, and 65% less on Conference (§36).
pub const MERGE_LISTS_FROM: u32 = 1 << 20;
/// Leaf cells from which the expansion runs one invocation per live cell on GPUs
/// (`super::ExpandLayout::for_build`; glsl/grid/expand.comp). On the H100 (docs/results.md
/// §38) that took the Dragon's expansion from 1.90 to 1.22 ms at fast-trace
/// (6.2M leaf cells) and from 0.55 to 0.45 ms at fast-build (2.3M), but Conference's from 0.47 to
/// 0.63 ms at fast-trace (1.8M) and from 0.21 to 0.53 at fast-build; the bunny and the stadium at
/// fast-trace (0.5M, 1.0M) gained 14-16%, and every smaller set lost 12-60%. Where it loses, the
/// likely cause is that the expanding lanes are then fewer subgroups, too few to hide their loads;
/// not measured. CPU devices, which run every invocation, always take the cells' list: on
/// lavapipe Conference's expansion at fast-trace took 906-914 -> 598-702 ms, Sponza's at
/// fast-build 131-135 -> 103-112 ms.
pub const EXPAND_BY_CELL_FROM: u32 = 1 << 21;
/// Cells below which the expansion runs a subgroup per live cell on GPUs, below
/// `EXPAND_BY_CELL_FROM` leaf cells (`super::ExpandLayout::for_build`; glsl/grid/expand.comp).
/// A small build's pass is as long as its longest walk, up to `EXPAND_WORK` steps in one lane;
/// with a subgroup per cell, its lanes take the walk's leaf cells side by side. On the H100
/// (docs/results.md §39) the expansion took 0.077 -> 0.026 ms on the room (2,508 cells), 0.061 ->
/// 0.042 on the teapot (10,704) and 0.302 -> 0.151 on the stadium (38,262) at fast-build, and
/// 0.465 -> 0.269 on the stadium at fast-trace (65,543); Sponza (80,940) went from 0.140 to
/// 0.212, the bunny (96,830) from 0.060 to 0.240 and Conference (99,454) from 0.210 to 0.256.
/// The bound lies between the largest set measured to gain and the smallest to lose; what decides
/// it beside the count (how long the cells' walks are) was not measured.
pub const EXPAND_BY_GROUP_BELOW: u32 = 70_000;
/// Largest merge cap and expansion budget accepted: every loop of the two kernels stays far below
/// llvmpipe's 65,535 iterations.
pub const MAX_CAP: u32 = 16384;

/// A cell of the irregular grid while it is built: a box of leaf cells `[lo, hi)` in its top
/// cell's leaf space, and its sorted triangle ids.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MergeCell {
    pub top: u32,
    pub lo: UVec3,
    pub hi: UVec3,
    pub refs: Vec<u32>,
}

/// The box packed as the GPU stores it: per axis `lo | hi << 16`.
pub fn pack_box(lo: UVec3, hi: UVec3) -> [u32; 3] {
    [
        lo.x | (hi.x << 16),
        lo.y | (hi.y << 16),
        lo.z | (hi.z << 16),
    ]
}

pub fn unpack_box(b: [u32; 3]) -> (UVec3, UVec3) {
    (
        UVec3::new(b[0] & 0xffff, b[1] & 0xffff, b[2] & 0xffff),
        UVec3::new(b[0] >> 16, b[1] >> 16, b[2] >> 16),
    )
}

/// Surface-area factors of a top cell's leaf cells: the cost of a box of `w` leaf cells is
/// `(w.x w.y f.z + w.y w.z f.x + w.z w.x f.y) (COST_STEP + COST_TEST n)`, its surface area times
/// the product of the resolutions (so no division is needed), where `f.z = cx cy rz` etc.
pub fn area_factors(g: &GridParams, res: UVec3) -> [f32; 3] {
    let c = g.cell_size();
    let r = res.as_vec3();
    [c.y * c.z * r.x, c.z * c.x * r.y, c.x * c.y * r.z]
}

fn cost(f: [f32; 3], w: UVec3, n: u32) -> f32 {
    let (x, y, z) = (w.x as f32, w.y as f32, w.z as f32);
    let area = x * y * f[2] + y * z * f[0] + z * x * f[1];
    area * (COST_STEP + COST_TEST * n as f32)
}

/// Whether cells `a` (the lower) and `b` (its neighbour above along the round's axis, of the same
/// cross-section) merge: the merged cell's expected cost, area times the work of one visit, is at
/// most the two cells' together. Empty cells and cells of the same triangles always merge.
#[allow(clippy::too_many_arguments)]
pub fn merges(
    f: [f32; 3],
    a: UVec3,
    b: UVec3,
    union: UVec3,
    na: u32,
    nb: u32,
    nu: u32,
    cap: u32,
) -> bool {
    if na + nb > cap {
        return false;
    }
    let split = cost(f, a, na) + cost(f, b, nb);
    cost(f, union, nu) <= split
}

/// Walks the sorted union of two sorted lists, calling `emit` with each distinct id in order;
/// returns how many there are (the same steps as `union_of` in glsl/grid/irregular.glsl).
fn walk_union(a: &[u32], b: &[u32], mut emit: impl FnMut(u32)) -> u32 {
    let (mut i, mut j, mut n) = (0, 0, 0u32);
    while i < a.len() || j < b.len() {
        if j == b.len() || (i < a.len() && a[i] < b[j]) {
            emit(a[i]);
            i += 1;
        } else if i == a.len() || b[j] < a[i] {
            emit(b[j]);
            j += 1;
        } else {
            emit(a[i]);
            i += 1;
            j += 1;
        }
        n += 1;
    }
    n
}

/// Number of distinct ids in two sorted lists.
pub fn union_len(a: &[u32], b: &[u32]) -> u32 {
    walk_union(a, b, |_| {})
}

pub fn union(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    walk_union(a, b, |x| out.push(x));
    out
}

/// Whether sorted `small` is a subset of sorted `big` (both lists of distinct ids).
pub fn subset(small: &[u32], big: &[u32]) -> bool {
    // Distinct ids: a longer list cannot fit (on the Dragon, 47% of the list entries the
    // expansion would compare belong to such pairs).
    if small.len() > big.len() {
        return false;
    }
    let mut j = 0;
    for &x in small {
        while j < big.len() && big[j] < x {
            j += 1;
        }
        if j == big.len() || big[j] != x {
            return false;
        }
        j += 1;
    }
    true
}

/// Merge rounds for blocks up to `max_dims` leaf cells per axis: level by level (cell sizes 1, 2,
/// 4, ...), each level along x, then y, then z, while a block can still hold two cells of that
/// size along the axis.
pub fn rounds(max_dims: UVec3) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for level in 0..16u32 {
        for axis in 0..3u32 {
            if (1u64 << level) < max_dims[axis as usize] as u64 {
                out.push((axis, level));
            }
        }
    }
    out
}

/// The partner of a cell in a round along `axis`: a cell whose offset from the block's start is
/// a multiple of twice its size there proposes to the cell right above it, which must have the
/// same size and cross-section. Returns the lower and the upper cell's boxes' first leaf cells
/// (`lower`, `upper`) if this cell is one of such a pair, and whether it is the lower one.
pub fn partner(k: &LeafBlock, lo: UVec3, hi: UVec3, axis: usize) -> Option<(UVec3, bool)> {
    let s = hi[axis] - lo[axis];
    let rel = lo[axis] - k.lmin[axis];
    let end = k.lmin[axis] + k.dims[axis];
    let mut p = lo;
    if rel.is_multiple_of(2 * s) {
        if hi[axis] + s > end {
            return None;
        }
        p[axis] = hi[axis];
        Some((p, true))
    } else if rel % (2 * s) == s {
        p[axis] = lo[axis] - s;
        Some((p, false))
    } else {
        None
    }
}

/// The expansion of cell `[lo, hi)` with triangles `refs`: face by face (-x, +x, -y, +y, -z,
/// +z), the box grows by one layer of leaf cells at a time while the layer lies in the block and
/// every leaf cell of it belongs to a cell whose triangles are all among `refs` (an empty cell,
/// or one of a subset). A ray in the grown box then meets no triangle the cell does not list, so
/// its exit can be the grown box's. `owner(l)` is the cell holding leaf cell `l`: its id and its
/// triangles. The work is capped by `budget`, counted the same way on both sides.
pub fn expand<'a>(
    budget: u32,
    k: &LeafBlock,
    lo: UVec3,
    hi: UVec3,
    refs: &[u32],
    mut owner: impl FnMut(UVec3) -> (u32, &'a [u32]),
) -> (UVec3, UVec3) {
    let (mut elo, mut ehi) = (lo, hi);
    let end = k.lmin + k.dims;
    let mut work = 0u32;
    let mut last_ok = u32::MAX;
    for face in 0..6usize {
        let a = face / 2;
        let up = face % 2 == 1;
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        'grow: loop {
            if (up && ehi[a] >= end[a]) || (!up && elo[a] <= k.lmin[a]) {
                break;
            }
            let layer = if up { ehi[a] } else { elo[a] - 1 };
            for v in elo[c]..ehi[c] {
                for u in elo[b]..ehi[b] {
                    work += 1;
                    if work > budget {
                        break 'grow;
                    }
                    let mut l = UVec3::ZERO;
                    l[a] = layer;
                    l[b] = u;
                    l[c] = v;
                    let (id, tris) = owner(l);
                    if id == last_ok || tris.is_empty() {
                        last_ok = id;
                        continue;
                    }
                    let cost = tris.len() as u32 + refs.len() as u32;
                    if cost > budget - work || !subset(tris, refs) {
                        work += cost.min(budget - work);
                        break 'grow;
                    }
                    work += cost;
                    last_ok = id;
                }
            }
            if up {
                ehi[a] += 1;
            } else {
                elo[a] -= 1;
            }
        }
    }
    (elo, ehi)
}

/// A cell whose box is one leaf cell and whose list holds at least this many references gets a
/// sub-grid (the default of `IrregularOptions::sub_min`; 0 turns sub-grids off): a uniform grid of
/// s x s x s sub-cells over its box, walked by 3D-DDA inside the cell instead of testing its whole
/// list. Where triangles crowd into a few leaf cells (Conference's chair bases put up to 2,575
/// references into one), rays through them otherwise test every one (docs/results.md §24). On
/// the H100 (§25) 64 kept every scene's rays within 3% of no sub-grids or faster but for the
/// stadium's random rays (-8%), and took Conference's outside rays from 2,652 to 6,084 Mrays/s;
/// 32 was faster still there (6,462) but cost the builtin room's outside rays 17% and Sponza's 8%.
pub const SUB_MIN: u32 = 64;
/// Sub-cells per reference of the cell (the default of `IrregularOptions::sub_density`): s is the
/// largest power of two up to `1 << SUB_MAX_LOG2` with s^3 at most this times the cell's count.
pub const SUB_DENSITY: f32 = 2.0;
/// Largest log2 of a sub-grid's resolution: at most 16^3 sub-cells per cell, and a walk of at most
/// 46 sub-cells through one.
pub const SUB_MAX_LOG2: u32 = 4;
/// Candidate (sub-cell, triangle) pairs the sub-grids may cost per reference of the two-level
/// grid. Past this (a crowd of triangles much larger than the sub-cells, each a candidate in
/// every sub-cell) the grid is built again with an eighth of the sub-grid density (every sub-grid
/// one level coarser), up to `SUB_LOWERINGS` times, and then without sub-grids: such pairs cost
/// memory and build time for lists that sub-dividing does not shorten.
pub const SUB_PAIR_FACTOR: u64 = 8;
/// How many times a build lowers the sub-grid density before it leaves sub-grids out.
pub const SUB_LOWERINGS: u32 = 3;

/// The options of the next attempt after sub-grids passed their budget at `o`'s density (the
/// `lowering`-th, from 1): an eighth of the density, or no sub-grids past `SUB_LOWERINGS`.
pub fn lower_sub_density(o: &mut super::IrregularOptions, lowering: u32) {
    if lowering > SUB_LOWERINGS {
        o.sub_min = 0;
    } else {
        o.sub_density /= 8.0;
    }
}
/// Whether sub-grids of `pairs` candidate pairs over a two-level grid of `leaf_refs` references
/// pass their budget (or a 32-bit pair index).
pub fn sub_pairs_too_many(pairs: u64, leaf_refs: u64) -> bool {
    pairs > SUB_PAIR_FACTOR * leaf_refs || pairs >= u32::MAX as u64
}
/// Bit 31 of a compacted cell's first word: the cell has a sub-grid. The word's other bits are
/// then its first sub-cell's index in the sub-cell ranges and the second word is log2 s.
pub const SUB_FLAG: u32 = 1 << 31;

/// log2 of the sub-grid resolution of a cell with box `[lo, hi)` and `count` references (0: no
/// sub-grid; mirror of `sub_log2` in glsl/grid/irregular.glsl). Powers of two keep the sub-grid's
/// float arithmetic an exact scaling of its leaf cell's, so the sub-cells are exactly the leaf
/// cells of the top cell at s times its leaf resolution.
pub fn sub_log2(lo: UVec3, hi: UVec3, count: u32, sub_min: u32, density: f32) -> u32 {
    if sub_min == 0 || count < sub_min || hi - lo != UVec3::ONE {
        return 0;
    }
    let x = density * count as f32;
    let mut l = 0;
    while l < SUB_MAX_LOG2 && ((1u32 << (3 * (l + 1))) as f32) <= x {
        l += 1;
    }
    l
}
