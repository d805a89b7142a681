// The leaf level of the two-level grid: how finely a top cell is subdivided and which of its leaf
// cells a triangle is inserted into. Host mirror: `grid::two_level::leaf` (same f32 operations in
// the same order; every operation here is an add, multiply or compare, which Vulkan rounds
// correctly, so host and device agree bit for bit).
#define MAX_LEAF_RES 65535u

// A top cell's leaf level: the resolution `res` the whole cell would have, and the block of those
// leaf cells, from `lmin` with `dims` cells per axis, that covers the cell's content (only that
// block exists). res.x == 0: the cell is empty and has no leaf level. Stored per top cell as two
// uvec4: (res, 0) and (lmin | dims << 16 per axis, 0).
struct LeafBlock {
    uvec3 res;
    uvec3 lmin;
    uvec3 dims;
};

LeafBlock unpack_block(uvec4 a, uvec4 b) {
    LeafBlock k;
    k.res = a.xyz;
    k.lmin = b.xyz & uvec3(0xffffu);
    k.dims = b.xyz >> 16;
    return k;
}

uvec4 block_word0(LeafBlock k) { return uvec4(k.res, 0u); }
uvec4 block_word1(LeafBlock k) { return uvec4(k.lmin | (k.dims << 16), 0u); }

// Per-axis resolution for R leaf cells along the cell's longest side: on each non-flat axis the
// largest k in [1, R] with k * longest <= R * side (so leaf cells stay near cubic), 1 on flat axes.
uvec3 axis_resolution(vec3 cell, uint R) {
    float cmax = max(cell.x, max(cell.y, cell.z));
    uvec3 res = uvec3(1u);
    for (int a = 0; a < 3; ++a) {
        if (cell[a] > 0.0) {
            precise float lim = float(R) * cell[a];
            uint k = uint(clamp(floor(lim / cmax), 1.0, float(R)));
            for (int i = 0; i < 4 && k > 1u && float(k) * cmax > lim; ++i) k -= 1u;
            for (int i = 0; i < 4 && k < R && float(k + 1u) * cmax <= lim; ++i) k += 1u;
            res[a] = k;
        }
    }
    return res;
}

// The block of leaf cells at resolution `res` that covers [umin, umax] (cell units).
void block_of(uvec3 res, vec3 umin, vec3 umax, out uvec3 lmin, out uvec3 dims) {
    vec3 top = vec3(res - 1u);
    precise vec3 a = umin * vec3(res);
    precise vec3 b = umax * vec3(res);
    uvec3 lo = uvec3(clamp(floor(a), vec3(0.0), top));
    uvec3 hi = uvec3(clamp(floor(b), vec3(0.0), top));
    lmin = lo;
    dims = max(hi, lo) - lo + 1u;
}

// dims.x * dims.y * dims.z <= t, in exact integer arithmetic: the product of two dims (each at
// most MAX_LEAF_RES) fits 32 bits, and its 64-bit product with the third is compared whole: the
// same answer as the host mirror's two divisions, without the GPU's long integer divisions in
// every step of the bisections.
bool block_fits(uvec3 dims, uint t) {
    uint hi, lo;
    umulExtended(dims.x * dims.y, dims.z, hi, lo);
    return hi == 0u && lo <= t;
}

// The leaf level of a top cell with `n` references whose padded boxes span [umin, umax] in cell
// units: the finest R (leaf cells along the longest side, at most MAX_LEAF_RES) whose block over the
// content has at most density * n cells, found by a fixed 16-step bisection so that host and device
// take the same steps. A cell whose triangles fill it gets about density * n leaves over all of it,
// as Kalojanov et al.'s rule gives; a small dense object in a large cell gets its leaves where the
// object is (the teapot in a stadium).
#define LEAF_STEPS 16u

// The leaf budget of a top cell with `n` references: at most density * n leaf cells, at least one.
uint leaf_target(uint n, float density) {
    precise float x = density * float(n);
    return uint(clamp(floor(x), 1.0, 4294967040.0));
}

// One step's test: whether R leaf cells along the longest side keep the block over the content
// within `t` cells.
bool res_fits(GridParams g, uint R, vec3 umin, vec3 umax, uint t) {
    uvec3 lmin, dims;
    block_of(axis_resolution(g.cell.xyz, R), umin, umax, lmin, dims);
    return block_fits(dims, t);
}

// One bisection step over [lo, hi] (the test is not monotone in R, so the steps themselves define
// the result: every search of it takes exactly these).
uint bisect_mid(uint lo, uint hi) { return (lo + hi + 1u) >> 1u; }
void bisect_step(bool fits, inout uint lo, inout uint hi) {
    uint mid = bisect_mid(lo, hi);
    if (fits) lo = mid; else hi = mid - 1u;
}

// The block at R leaf cells along the longest side; R == 0: the empty cell's (all zeros).
LeafBlock block_at(GridParams g, uint R, vec3 umin, vec3 umax) {
    LeafBlock k;
    k.res = uvec3(0u);
    k.lmin = uvec3(0u);
    k.dims = uvec3(0u);
    if (R == 0u) return k;
    k.res = axis_resolution(g.cell.xyz, R);
    block_of(k.res, umin, umax, k.lmin, k.dims);
    return k;
}

LeafBlock leaf_block(GridParams g, uint n, float density, vec3 umin, vec3 umax) {
    if (n == 0u) return block_at(g, 0u, umin, umax);
    uint t = leaf_target(n, density);
    uint lo = 1u;
    uint hi = MAX_LEAF_RES;
    for (uint i = 0u; i < LEAF_STEPS; ++i) {
        bisect_step(res_fits(g, bisect_mid(lo, hi), umin, umax, t), lo, hi);
    }
    return block_at(g, lo, umin, umax);
}

// The coarse alternative: the resolution the cube rule gives the whole cell (about density * n
// leaves over all of it, Kalojanov et al.'s rule), restricted to the block over the content.
LeafBlock coarse_block(GridParams g, uint n, float density, vec3 umin, vec3 umax) {
    LeafBlock k = leaf_block(g, n, density, vec3(0.0), vec3(1.0));
    if (n == 0u) return k;
    block_of(k.res, umin, umax, k.lmin, k.dims);
    return k;
}

// The probe's ladder of candidate blocks: step 0 is the fine block, step j halves its resolution j
// times (R >> j leaf cells along the longest side) over the same content. Where the fine leaves
// are small against the insertion pad (leaf_pad, a fixed share of the top cell's size) or the
// triangles, the candidate pairs multiply; a coarser step then keeps the leaves on the object
// instead of falling back to the cube rule over the whole cell, whose leaves can be larger than
// the object (the teapot in a stadium, while the pad was sized from the scene's coordinates:
// 14,626 triangles in one leaf cell).
// The ladder is climbed only where the coarse block uses at most 1/64 of the leaf budget over
// the content (it is much coarser than the content needs): on Conference, taking a ladder step
// instead of the coarse block in cells whose content fills them made primary rays from outside 23%
// slower on the H100.
#define LADDER 4u
uint longest(uvec3 r) { return max(r.x, max(r.y, r.z)); }
bool climbs_ladder(uint n, float density, LeafBlock coarse) {
    return block_fits(coarse.dims, leaf_target(n, density) / 64u);
}
LeafBlock ladder_block(GridParams g, LeafBlock fine, uint j, vec3 umin, vec3 umax) {
    if (j == 0u || fine.res.x == 0u) return fine;
    LeafBlock k;
    k.res = axis_resolution(g.cell.xyz, max(longest(fine.res) >> j, 1u));
    block_of(k.res, umin, umax, k.lmin, k.dims);
    return k;
}

// Whether the fine block is kept: its candidate pairs (every reference's leaf range in it) are at
// most CANDIDATE_FACTOR times max(density * n, n). Triangles much larger than the fine leaves (many
// overlapping big triangles in a small region) would multiply the references; then the coarse block
// is used. Integer arithmetic on the exact 64-bit candidate count, so host and device agree.
#define CANDIDATE_FACTOR 4u
bool keep_fine(uint n, float density, uvec2 candidates) {
    uint limit = max(leaf_target(n, density), n);
    if (candidates.y != 0u) return false;
    return limit > 0xffffffffu / CANDIDATE_FACTOR || candidates.x <= limit * CANDIDATE_FACTOR;
}

// A triangle's padded box in cell units ([0, 1] is the cell).
void cell_units_box(GridParams g, vec3 clo, vec3 tlo, vec3 thi, out vec3 ulo, out vec3 uhi) {
    precise vec3 a = (tlo - clo) * g.inv_cell.xyz - vec3(g.bmin.w);
    precise vec3 b = (thi - clo) * g.inv_cell.xyz + vec3(g.bmin.w);
    ulo = clamp(a, vec3(0.0), vec3(1.0));
    uhi = clamp(b, vec3(0.0), vec3(1.0));
}

// The insertion pad of a leaf level in leaf cells. It covers the rounding of the leaf walk, which
// runs either in the scene's frame, where its rounding is relative to the scene's largest
// coordinate (g.bmax.w), or in the top cell's frame (see BlockSpan in the traversal), where it is
// relative to the top cell's size wherever the cell lies and wherever the ray came from. The
// build's own rounding is relative to a vertex's distance from the cell's corner, which the box
// range rounds within either pad and the overlap test covers with its margin.
// - Scene's frame: a fixed 1e-4 cells plus 16 ulp of the scene's largest coordinate in leaf cells.
// - Cell's frame: 1e-4 cells plus 32 ulp of the top cell's (padded) size in leaf cells.
// A level would walk in its cell's frame where the first pad's coordinate term passes a hundredth
// of a leaf cell and the second is the smaller (leaf_cell_frame: leaves small against the scene's
// coordinates, as on the teapot in a stadium, where the first spanned several of the sphere's
// triangles and put 20 references in every leaf cell on it). A structure uses cell frames only
// where the top cells whose fine blocks would do so hold over half of its top-level references
// (cell_frames_on; the leaf-resolution stage sums them into l2.kept.y): the cell frame's state and
// arithmetic cost every ray of the structure (3-12% of primary rays on the H100 and the H200), its
// gain comes only where those levels are. The stadium's sphere cells hold 84-97% of its
// references, Conference's finest cells 21%, the other shared scenes none. A structure without
// cell frames is traced by a kernel built without them. `frames` below is that switch.
#define PAD_ULPS_SCENE 1.9073486e-6
#define PAD_ULPS_CELL 3.8146973e-6
#define CELL_FRAME_SHARE 0.5
float leaf_lmax(GridParams g, uvec3 res) {
    precise vec3 linv = vec3(res) * g.inv_cell.xyz;
    return max(linv.x, max(linv.y, linv.z));
}
float leaf_cell_magnitude(GridParams g) {
    float cmax = max(g.cell.x, max(g.cell.y, g.cell.z));
    precise float m = cmax * (1.0 + 2.0 * g.bmin.w);
    return m;
}
bool leaf_cell_frame(GridParams g, uvec3 res) {
    precise float scene_term = PAD_ULPS_SCENE * g.bmax.w * leaf_lmax(g, res);
    return scene_term > 0.01 && 2.0 * leaf_cell_magnitude(g) < g.bmax.w;
}
bool cell_frames_on(GridParams g, uint frame_refs) {
    precise float total = float(g.refs.x) + 4294967296.0 * float(g.refs.y);
    precise float share = CELL_FRAME_SHARE * total;
    return float(frame_refs) > share;
}
// The pad of a level whose finest cells per unit length are lmax, walked in its cell's frame or
// the scene's.
float level_pad(GridParams g, bool cell_frame, float lmax) {
    precise float p = cell_frame ? 1e-4 + PAD_ULPS_CELL * leaf_cell_magnitude(g) * lmax
                                 : 1e-4 + PAD_ULPS_SCENE * g.bmax.w * lmax;
    return p;
}
float leaf_pad(GridParams g, bool frames, uvec3 res) {
    return level_pad(g, frames && leaf_cell_frame(g, res), leaf_lmax(g, res));
}
// The insertion pad, in sub-cells, of an irregular cell's sub-grid of 2^l per axis in a leaf cell
// of resolution res: it walks in its leaf level's frame (decided at res), and its coordinate term
// grows with s as the sub-cells shrink, the same distance as the leaf level's.
float sub_pad(GridParams g, bool frames, uvec3 res, uint l) {
    precise float lmax = leaf_lmax(g, res) * float(1u << l);
    return level_pad(g, frames && leaf_cell_frame(g, res), lmax);
}

// Lower corner of top cell c.
vec3 top_cell_lo(GridParams g, uvec3 c) {
    precise vec3 lo = g.bmin.xyz + vec3(c) * g.cell.xyz;
    return lo;
}

// Top cell id -> its integer coordinate.
uvec3 top_cell_coord(GridParams g, uint id) {
    return uvec3(id % g.res.x, (id / g.res.x) % g.res.y, id / (g.res.x * g.res.y));
}

// The top cell's leaf space: x_leaf = (x - cell_lo) * r * inv_cell per axis, where leaf cell l is the
// unit box [l, l + 1]. Multiplications and subtractions only, so host and device agree bit for bit.
vec3 to_leaf_space(GridParams g, vec3 clo, uvec3 r, vec3 p) {
    precise vec3 linv = vec3(r) * g.inv_cell.xyz;
    precise vec3 q = (p - clo) * linv;
    return q;
}

// Separating-axis test of a triangle (in leaf space) against leaf cell l widened by the insertion
// pad: false only if an axis separates them by more than the pad plus a margin for the test's own
// rounding (4e-6 of the vertices' distance from the cell centre), so the test never drops a
// triangle that touches the cell. Axis-aligned scaling maps boxes to boxes and preserves
// overlap, so testing in leaf space is exact. Cross products are spelled out: the built-in's
// evaluation order is not specified, and the host mirror must round identically.
float sat_extent(vec3 axis, vec3 h) {
    precise float e = h.x * abs(axis.x) + h.y * abs(axis.y) + h.z * abs(axis.z);
    return e;
}
bool sat_separates(vec3 axis, vec3 v0, vec3 v1, vec3 v2, vec3 h) {
    precise float p0 = v0.x * axis.x + v0.y * axis.y + v0.z * axis.z;
    precise float p1 = v1.x * axis.x + v1.y * axis.y + v1.z * axis.z;
    precise float p2 = v2.x * axis.x + v2.y * axis.y + v2.z * axis.z;
    float r = sat_extent(axis, h);
    return min(p0, min(p1, p2)) > r || max(p0, max(p1, p2)) < -r;
}
vec3 cross_exact(vec3 a, vec3 b) {
    precise vec3 c = vec3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
    return c;
}
bool triangle_overlaps_cell(vec3 q0, vec3 q1, vec3 q2, ivec3 l, float pad) {
    precise vec3 centre = vec3(l) + vec3(0.5);
    precise vec3 v0 = q0 - centre;
    precise vec3 v1 = q1 - centre;
    precise vec3 v2 = q2 - centre;
    vec3 m = max(abs(v0), max(abs(v1), abs(v2)));
    precise float margin = 4e-6 * (max(m.x, max(m.y, m.z)) + 1.0);
    precise vec3 h = vec3(0.5) + vec3(pad) + vec3(margin);
    // The box's own axes: the triangle's box against the widened cell.
    if (any(greaterThan(min(v0, min(v1, v2)), h)) || any(lessThan(max(v0, max(v1, v2)), -h))) return false;
    precise vec3 e0 = v1 - v0;
    precise vec3 e1 = v2 - v1;
    precise vec3 e2 = v0 - v2;
    // The triangle's normal, then the nine edge-axis cross products.
    if (sat_separates(cross_exact(e0, e1), v0, v1, v2, h)) return false;
    for (int a = 0; a < 3; ++a) {
        vec3 u = vec3(0.0);
        u[a] = 1.0;
        if (sat_separates(cross_exact(u, e0), v0, v1, v2, h)) return false;
        if (sat_separates(cross_exact(u, e1), v0, v1, v2, h)) return false;
        if (sat_separates(cross_exact(u, e2), v0, v1, v2, h)) return false;
    }
    return true;
}

bool triangle_overlaps_leaf(GridParams g, bool frames, uvec3 r, vec3 q0, vec3 q1, vec3 q2, ivec3 l) {
    return triangle_overlaps_cell(q0, q1, q2, l, leaf_pad(g, frames, r));
}

// Sub-cells (leaf coordinates at resolution res << l) of the sub-grid in leaf cell lc of top cell
// c that a triangle with box [tlo, thi] goes into: the box widened by the sub-grid's pad, clamped
// to the leaf cell's sub-cells.
void sub_cell_range(GridParams g, bool frames, uvec3 c, uvec3 res, uint l, uvec3 lc, vec3 tlo, vec3 thi,
                    out ivec3 lo, out ivec3 hi) {
    vec3 clo = top_cell_lo(g, c);
    precise vec3 linv = vec3(res << l) * g.inv_cell.xyz;
    vec3 pad = vec3(sub_pad(g, frames, res, l));
    precise vec3 lo_f = (tlo - clo) * linv - pad;
    precise vec3 hi_f = (thi - clo) * linv + pad;
    vec3 first = vec3(lc << l);
    vec3 last = vec3((lc << l) + uvec3((1u << l) - 1u));
    lo = ivec3(clamp(floor(lo_f), first, last));
    hi = ivec3(clamp(floor(hi_f), first, last));
}

// Leaf cells of top cell c (leaf level k) that a triangle with box [tlo, thi] is inserted into: as
// at the top level, the box widened by the leaf level's insertion pad, and clamped to the cell's
// leaf block.
void leaf_cell_range(GridParams g, bool frames, uvec3 c, LeafBlock k, vec3 tlo, vec3 thi, out ivec3 lo, out ivec3 hi) {
    vec3 clo = top_cell_lo(g, c);
    precise vec3 linv = vec3(k.res) * g.inv_cell.xyz;
    vec3 pad = vec3(leaf_pad(g, frames, k.res));
    precise vec3 lo_f = (tlo - clo) * linv - pad;
    precise vec3 hi_f = (thi - clo) * linv + pad;
    vec3 first = vec3(k.lmin);
    vec3 last = vec3(k.lmin + k.dims - 1u);
    lo = ivec3(clamp(floor(lo_f), first, last));
    hi = ivec3(clamp(floor(hi_f), first, last));
}

// Id of leaf l (leaf-space coordinate) within its cell's block.
uint block_local_id(LeafBlock k, uvec3 l) {
    uvec3 d = l - k.lmin;
    return (d.z * k.dims.y + d.y) * k.dims.x + d.x;
}

// The leaf cell of block `k` at slot `local` (the inverse of block_local_id).
uvec3 block_leaf(LeafBlock k, uint local) {
    uvec3 d = k.dims;
    return k.lmin + uvec3(local % d.x, (local / d.x) % d.y, local / (d.x * d.y));
}

// A top cell's leaf block from the blocks array (8 uints per top cell) at device address `addr`.
#ifdef LEAF_BLOCKS_READABLE
LeafBlock load_block(uvec2 addr, uint cell) {
    RoU32s b = RoU32s(addr);
    uint o = 8u * cell;
    return unpack_block(uvec4(b.v[o], b.v[o + 1u], b.v[o + 2u], b.v[o + 3u]),
                        uvec4(b.v[o + 4u], b.v[o + 5u], b.v[o + 6u], b.v[o + 7u]));
}

// Top cell c's block as its 8 words in the blocks array at `dst`.
void store_block(uvec2 dst, uint c, LeafBlock k) {
    U32s words = U32s(dst);
    uvec4 w0 = block_word0(k);
    uvec4 w1 = block_word1(k);
    for (uint j = 0u; j < 4u; ++j) {
        words.v[8u * c + j] = w0[j];
        words.v[8u * c + 4u + j] = w1[j];
    }
}

// The extent of top cell c's content in cell units, from the leaf-bounds stage's order-preserving
// minima and maxima (3 words per cell at `lo` and `hi`).
void load_extent(uvec2 lo, uvec2 hi, uint c, out vec3 umin, out vec3 umax) {
    RoU32s l = RoU32s(lo);
    RoU32s h = RoU32s(hi);
    for (uint a = 0u; a < 3u; ++a) {
        umin[a] = ordered_to_float(l.v[3u * c + a]);
        umax[a] = ordered_to_float(h.v[3u * c + a]);
    }
}
#endif
