// Traversal kernel body, included by traverse.comp and traverse_fp64.comp (which differ only in
// HAS_FP64, the double-precision fallback of the watertight test) over the uniform grid, and by
// traverse_two_level.comp and traverse_two_level_fp64.comp (TWO_LEVEL = 1) over the two-level grid,
// whose top-level walk runs a leaf-level walk of the same kind in every non-empty top cell, and by
// traverse_irregular[_fp64].comp (IRREGULAR = 1), whose walk inside a top cell goes cell to cell.
#ifndef TWO_LEVEL
#define TWO_LEVEL 0
#endif
#ifndef IRREGULAR
#define IRREGULAR 0
#endif
//
// Traversal: slab test against the grid box, then a 3D-DDA walk through the cells, testing every
// triangle of each cell. A hit is final once the walk has passed its t (t <= the current cell's exit):
// every triangle with a hit at or before that point lies in a cell already visited, so the closest
// hit is known. This is the paper's in-cell correction check, stated in ray parameter space, and it
// keeps hits found beyond the cell instead of testing their triangles again later.
//
// PERSISTENT = 0: one invocation per ray over a 2D dispatch (the paper's launch).
// PERSISTENT = 1: a fixed set of workgroups; each subgroup takes subgroup-size rays at a time with a
//                 single atomic, so work is balanced between subgroups without a kernel per batch.
#include "common.glsl"
// Shared tests fetch a list's ray from its lane (shared_test).
#extension GL_KHR_shader_subgroup_shuffle : require
#extension GL_KHR_shader_subgroup_shuffle_relative : require
layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(constant_id = 2) const uint RAY_SOURCE = 0; // 0: pinhole camera, 1: ray buffer
layout(constant_id = 3) const uint PERSISTENT = 0;
layout(constant_id = 4) const uint INTERSECT = 0;  // INTERSECT_WATERTIGHT or INTERSECT_MT
layout(constant_id = 5) const uint ANY_HIT = 0;    // 1: occlusion query, stop at the first hit
// Loop iterations an invocation may run (0: no limit). llvmpipe ends a shader's loops after 65,535
// iterations, silently; there every loop iteration is counted, as the SIMD batch (the subgroup)
// runs it, and a ray that would pass the budget stops and is returned as CUT_ID, for the host to
// finish on the CPU mirror. No answer is ever cut short unnoticed.
layout(constant_id = 6) const uint LOOP_BUDGET = 0;
// 1: the ray count is the Work buffer's `queued` (written on the device, e.g. by the renderer's
// compaction), not the push constant.
layout(constant_id = 7) const uint COUNT_FROM_WORK = 0;
// 1: pc.refs is the structure's triangles in reference order (grid/gather_tris.comp), read instead
// of the reference, its indices and its vertices. 2: pc.verts is the triangles in triangle order,
// read at the reference's triangle instead of its indices and its vertices.
layout(constant_id = 8) const uint GATHERED = 0;
// 1: the top-level walk of the two-level and irregular grids leaves the box of empty top cells
// around an empty cell in one step (its distance to content, word 3 of its leaf block).
layout(constant_id = 9) const uint TOP_SKIP = 1;
// 1: the two-level and irregular walks run both levels in one loop (see walk); 0: a leaf walk
// nested in the top-level walk. (Repeating leaf steps while the whole subgroup is inside blocks,
// to keep the nested walk's tight loop for coherent rays, was 11-21% slower than the one loop on the H100:
// docs/results.md §16.)
layout(constant_id = 10) const uint FLAT_WALK = 1;
// Two-level and irregular grids, one loop: 0 tests a leaf cell's whole list in the iteration that
// enters it; k > 0 tests at most k of its triangles per iteration and the rest in the next ones, so
// a lane with a long list does not hold up its subgroup's steps elsewhere (the same tests and hits).
layout(constant_id = 11) const uint TEST_CHUNK = 0;
// 1: the device's float division rounds correctly (CPU devices: llvmpipe's is IEEE division); 0
// (GPUs): it may be off by the 2.5 ulp SPIR-V allows, as the H100's is, and the walk's quotients
// are corrected with fused multiply-adds (div_rn), so that the GPU takes the cells and the
// triangles at ties its CPU mirror takes. (div_rn needs a fused fma(); llvmpipe may split it.)
layout(constant_id = 12) const uint EXACT_DIV = 0;
// Measurement only (GRIDRAY_PROBE=1): every ray stops after its start (validity, box clip, origin
// move, shear setup) and comes back a miss, so bench times the per-ray cost outside the walk.
layout(constant_id = 13) const uint PROBE = 0;
// 1: the structure's leaf levels may walk in their top cell's frame (its cell_frames_on; see
// BlockSpan); 0: every level walks in the scene's frame, and the kernel is built without the cell
// frame's state and arithmetic.
layout(constant_id = 14) const uint CELL_FRAMES = 0;
// Two-level and irregular grids, one loop with whole lists (TEST_CHUNK = 0): k > 0 lets the lanes
// of a subgroup share their triangle tests where the longest list is at least k times the rounds
// of one test per lane that sharing them all takes (see shared_test); 1 shares whenever it can.
// The same tests and hits as each lane testing its own list.
layout(constant_id = 15) const uint SHARED_TESTS = 0;
// 1: the irregular grid has sub-grids (a kernel for one without them leaves their walk out, and
// its state with it).
layout(constant_id = 16) const uint SUB_GRIDS = 0;
// 1: the irregular grid has a copy of each leaf cell's cell at the leaf cell's slot
// (l2.slot_cells): a step reads it in one round of loads, not the map and then the cell.
layout(constant_id = 17) const uint SLOT_CELLS = 0;
// 1: a list's tests load the next reference while the current one is tested (layouts that read
// the reference, GATHERED 0 and 2), so that a list costs one round of loads per test, not two.
layout(constant_id = 18) const uint PREFETCH_REFS = 0;
float quot(float a, float b) { return EXACT_DIV != 0u ? a / b : div_rn(a, b); }
vec3 quot(vec3 a, vec3 b) { return EXACT_DIV != 0u ? a / b : div_rn(a, b); }
#define CUT_ID 0xfffffffdu
#include "intersect.glsl"
#if TWO_LEVEL
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "../grid/leaf.glsl"
// The structure's parameters as a uniform buffer (std140 lays these structs out as std430 does):
// the driver can read them from its constant cache in every step rather than hold them in the
// walk's registers.
layout(std140, binding = 0) uniform Params { GridParams g; Level2 l2; };
// Each top cell's first leaf cell (its leaf block is read through l2.blocks).
layout(std430, binding = 1) readonly buffer TopCells { uint top_begin[]; };
#else
layout(std140, binding = 0) uniform Params { GridParams g; };
layout(std430, binding = 1) readonly buffer Cells { uvec2 cells[]; };
#endif
struct Ray { vec4 o_tmin; vec4 d_tmax; };
layout(std430, binding = 2) readonly buffer Rays { Ray rays[]; };
struct Hit { float t; uint id; float u; float v; };
layout(std430, binding = 3) writeonly buffer Hits { Hit hits[]; };
layout(std430, binding = 4) buffer Work { uint next_ray; uint queued; };

layout(push_constant) uniform Push {
    vec4 eye;
    vec4 corner; // direction through the top-left corner of the image
    vec4 du;     // direction step per pixel to the right
    vec4 dv;     // direction step per pixel downwards
    uint width;
    uint height;
    uint ray_count;
    uint row_pitch; // rays per dispatch row in the 2D launch over a ray buffer
    uint rounds;    // persistent launch: work fetches per subgroup at most
    float cam_tmin; // interval of camera rays
    float cam_tmax;
    uint pad0;
    uvec2 verts;    // device addresses of the scene and the sorted references
    uvec2 indices;
    uvec2 refs;
} pc;

uint buffer_ray_count() {
    return COUNT_FROM_WORK != 0u ? queued : pc.ray_count;
}
#include "scene.glsl"
#include "gathered.glsl"
layout(buffer_reference, std430, buffer_reference_align = 16) readonly restrict buffer RoGathered { GatheredTri v[]; };
GatheredTri gathered_at(uint r) { return RoGathered(pc.refs).v[r]; }
#define refs RoU32s(pc.refs).v
#if TWO_LEVEL
layout(buffer_reference, std430, buffer_reference_align = 8) readonly restrict buffer RoUVec2s { uvec2 v[]; };
// The leaf blocks as two uvec4 per top cell (32-byte records): the first holds the resolution
// (0: empty) or an empty cell's box of empty cells, so an empty cell costs one 16-byte load.
layout(buffer_reference, std430, buffer_reference_align = 16) readonly restrict buffer RoUVec4s { uvec4 v[]; };
#if IRREGULAR
// The irregular grid: each leaf cell's cell id, and per cell [begin, end) and its expanded box.
#define cell_map RoU32s(l2.leaf_cells).v
#define icells RoU32s(l2.cells).v
// Per sub-cell of the cells' sub-grids, [begin, end) in refs.
#define sub_ranges RoUVec2s(l2.subs).v
// The first of the five words of the cell holding leaf cell `slot`, and where they are read.
uint cell_words_at(uint slot) { return 5u * (SLOT_CELLS != 0u ? slot : cell_map[slot]); }
#define cell_word(i) (SLOT_CELLS != 0u ? RoU32s(l2.slot_cells).v[i] : icells[i])
// A cell whose first word has this bit has a sub-grid (grid/irregular.glsl).
#define SUB_FLAG 0x80000000u
#define SUB_ACTIVE 0x80000000u
#else
#define leaf_cells RoUVec2s(l2.leaf_cells).v
#endif
#endif

#define INF uintBitsToFloat(0x7f800000u)

// Loop iterations this invocation's SIMD batch has run, as far as the budget counts them.
uint loop_iters = 0u;

// Counts `n` more iterations for the active lanes (a vector loop runs as often as its busiest active
// lane needs, so the largest count among them is the batch's); false once the budget is spent.
// Uniform over the active lanes, so they stop together.
bool spend(uint n) {
    if (LOOP_BUDGET == 0u) return true;
    loop_iters = subgroupMax(loop_iters) + n;
    return loop_iters < LOOP_BUDGET;
}

// Slab test against the grid box. A zero direction component (+0 or -0) is handled explicitly:
// the ray either lies between that axis' planes for all t or misses, and no 0 * inf is formed.
bool clip_to_box(vec3 o, vec3 d, vec3 inv_d, inout float t0, inout float t1) {
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            inside = inside && o[a] >= g.bmin[a] && o[a] <= g.bmax[a];
        } else {
            precise float ta = (g.bmin[a] - o[a]) * inv_d[a];
            precise float tb = (g.bmax[a] - o[a]) * inv_d[a];
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
        }
    }
    return inside && t0 <= t1;
}

// Distance along the ray to the exit plane of cell coordinate c on each axis, recomputed from the
// integer coordinate (never accumulated); +inf on axes the ray does not move along.
vec3 exit_planes(vec3 o, vec3 inv_d, ivec3 c, ivec3 step_dir) {
    precise vec3 planes = g.bmin.xyz + vec3(c + ivec3(greaterThan(step_dir, ivec3(0)))) * g.cell.xyz;
    precise vec3 t = (planes - o) * inv_d;
    return mix(t, vec3(INF), equal(step_dir, ivec3(0)));
}

bool intersect(vec3 o, vec3 d, RaySetup rs, vec3 v0, vec3 v1, vec3 v2, out float t, out float u, out float v) {
    if (INTERSECT == INTERSECT_MT) return intersect_mt(o, d, v0, v1, v2, t, u, v);
    return intersect_watertight(o, rs, v0, v1, v2, t, u, v);
}

// Whether triangle `tri` with vertices v0, v1, v2 has a valid hit in [lo, hi] (as `c`): a t that
// overflowed is no hit.
bool vertices_hit(uint tri, vec3 v0, vec3 v1, vec3 v2, vec3 o, vec3 d, RaySetup rs, float lo, float hi,
                  out Hit c) {
    float t, u, v;
    bool hit = intersect(o, d, rs, v0, v1, v2, t, u, v) && !isinf(t) && t >= lo && t <= hi;
    c = Hit(t, tri, u, v);
    return hit;
}

// Whether triangle `tri` has a valid hit in [lo, hi] (as `c`), its vertices read where the
// layout keeps them for a reference (GATHERED 0 or 2).
bool triangle_hit(uint tri, vec3 o, vec3 d, RaySetup rs, float lo, float hi, out Hit c) {
    vec3 v0, v1, v2;
    if (GATHERED == 2u) {
        GatheredTri g3 = RoGathered(pc.verts).v[tri];
        v0 = g3.v0;
        v1 = g3.v1;
        v2 = g3.v2;
    } else {
        load_triangle(tri, v0, v1, v2);
    }
    return vertices_hit(tri, v0, v1, v2, o, d, rs, lo, hi, c);
}

// Whether the triangle of sorted reference r has a valid hit in [lo, hi] (as `c`).
bool reference_hit(uint r, vec3 o, vec3 d, RaySetup rs, float lo, float hi, out Hit c) {
    if (GATHERED != 1u) return triangle_hit(refs[r], o, d, rs, lo, hi, c);
    GatheredTri g3 = gathered_at(r);
    return vertices_hit(g3.id, g3.v0, g3.v1, g3.v2, o, d, rs, lo, hi, c);
}

// Whether hit c is closer than h: ties at equal t go to the lower triangle id, so every launch
// shape and every order of the tests gives the same answer.
bool closer(Hit c, Hit h) {
    return c.t < h.t || (c.t == h.t && c.id < h.id);
}

// Tests the triangle of sorted reference r and keeps it in h if it is the closest valid hit so
// far.
void test_reference(uint r, vec3 o, vec3 d, RaySetup rs, float lo, float hi, inout Hit h) {
    Hit c;
    if (reference_hit(r, o, d, rs, lo, hi, c) && closer(c, h)) h = c;
}

// Error-free float transformations: the rounding error of s = a + b (Knuth's sum) and of
// p = a * b (Dekker's product, with no fused multiply-add), each exact.
float two_sum_err(float a, float b, float s) {
    precise float bv = s - a;
    precise float e = (a - (s - bv)) + (b - bv);
    return e;
}
float dekker_product_err(float a, float b, float p) {
    precise float c1 = 4097.0 * a, ah = c1 - (c1 - a), al = a - ah;
    precise float c2 = 4097.0 * b, bh = c2 - (c2 - b), bl = b - bh;
    precise float e = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
    return e;
}

// o + s d rounded once to float: in double precision where the device has it (the product of two
// floats is exact there), otherwise from error-free float transformations. The CPU mirror computes
// the same double expression.
vec3 moved_origin(vec3 o, vec3 d, float s) {
#if HAS_FP64
    precise dvec3 m = dvec3(o) + double(s) * dvec3(d);
    return vec3(m);
#else
    precise vec3 r;
    for (int a = 0; a < 3; ++a) {
        // p + pe = s d[a], q + qe = o[a] + p, both exact.
        precise float p = s * d[a];
        float pe = dekker_product_err(s, d[a], p);
        precise float q = o[a] + p;
        float qe = two_sum_err(o[a], p, q);
        r[a] = q + (qe + pe);
    }
    return r;
#endif
}

// Which way the ray steps along each axis: from the comparison with zero, never from the sign
// bit, so -0.0 does not step.
ivec3 step_of(vec3 d) {
    return ivec3(greaterThan(d, vec3(0.0))) - ivec3(lessThan(d, vec3(0.0)));
}

// The axis whose cell plane comes first (ties: x, then y, then z).
bvec3 first_plane(vec3 next_t) {
    return next_t.x <= next_t.y
        ? (next_t.x <= next_t.z ? bvec3(true, false, false) : bvec3(false, false, true))
        : (next_t.y <= next_t.z ? bvec3(false, true, false) : bvec3(false, false, true));
}

// Whether the walk may stop once it has passed t: any hit for an occlusion query, else a hit at or
// before t (every triangle that could be closer lies in a cell already visited).
bool hit_final(Hit h, float t) {
    return ANY_HIT != 0u ? h.id != 0xffffffffu : h.t <= t;
}

// Tests references [range.x, range.y) and says whether the walk may stop: any hit for an
// occlusion query, else a hit at or before `t_exit`, where the walk leaves the current cell.
// False in `ok` if the loop budget ran out first.
bool test_cell(uvec2 range, vec3 o, vec3 d, RaySetup rs, float lo, float hi, float t_exit, inout Hit h, out bool ok) {
    ok = LOOP_BUDGET == 0u || spend(1u + subgroupMax(range.y - range.x));
    if (!ok) return true;
    if (PREFETCH_REFS != 0u && GATHERED != 1u) {
        // The next reference's load is issued before this triangle's test, so that its latency
        // overlaps the test instead of following it.
        uint next = range.x < range.y ? refs[range.x] : 0u;
        for (uint r = range.x; r < range.y; ++r) {
            uint tri = next;
            if (r + 1u < range.y) next = refs[r + 1u];
            Hit c;
            if (triangle_hit(tri, o, d, rs, lo, hi, c) && closer(c, h)) h = c;
        }
        return hit_final(h, t_exit);
    }
    for (uint r = range.x; r < range.y; ++r) {
        test_reference(r, o, d, rs, lo, hi, h);
    }
    return hit_final(h, t_exit);
}

#if TWO_LEVEL
// A top cell's leaf block as the walks inside it see it. The leaf walk runs from `ol`, the ray's
// point at `s` (in the ray's t) relative to the top cell's corner, and counts leaf-walk distances
// t' from there (a hit's t is s + t'). Where the leaves are small against the scene's coordinates
// (leaf_cell_frame), s is where the ray enters the block and ol is rounded once from exact terms
// (local_origin): the walk's rounding then scales with the top cell's size, not with the scene's
// coordinates or the distance the ray came, and the level's insertion pad (leaf_pad) with it, so a
// small dense object in a large scene keeps short lists. Elsewhere s = 0 and ol = o - clo. A
// kernel for a structure without cell frames (CELL_FRAMES = 0) walks every level in the ray's own
// t from o, and ol holds the cell's corner, as before cell frames existed. Also
// the block's leaf coordinate range, leaf cells per unit length and leaf cell size, and `tb`, the
// block's exit in t' (widened by the insertion pad: outside it the cell holds nothing).
struct BlockSpan { ivec3 first; ivec3 last; vec3 ol; vec3 linv; vec3 lsize; float s; float tb; };

// (o - clo) + s d rounded to float: its error is about half an ulp of the result, which lies
// within the block's box, however far o is from the cell. On GPUs (EXACT_DIV = 0, whose fma() is
// fused) from error-free float transformations, Knuth's sum u + ue = o - clo and the product
// p + pe = s d with its error from one fma, added smallest last; doubles there cost registers the
// walk spills (48 bytes per invocation on the H100). On CPU devices, whose fma() may be split, in
// double where the device has it (the product of two floats is exact, and so is the difference
// unless the two are 2^29 apart in magnitude), else with Dekker's product. The CPU mirror rounds
// the double expression; the float forms agree with it but within a hair of a rounding midpoint.
vec3 local_origin(vec3 o, vec3 d, vec3 clo, float s) {
#if HAS_FP64
    if (EXACT_DIV != 0u) {
        precise dvec3 m = (dvec3(o) - dvec3(clo)) + double(s) * dvec3(d);
        return vec3(m);
    }
#endif
    precise vec3 r;
    for (int a = 0; a < 3; ++a) {
        precise float u = o[a] - clo[a];
        float ue = two_sum_err(o[a], -clo[a], u);
        precise float p = s * d[a];
        float pe = EXACT_DIV == 0u ? fma(s, d[a], -p) : dekker_product_err(s, d[a], p);
        precise float q = u + p;
        float qe = two_sum_err(u, p, q);
        r[a] = q + (qe + (ue + pe));
    }
    return r;
}

// Also `t_first`, the ray's entry into the block in t'.
bool enter_block(uvec3 c, LeafBlock k, vec3 o, vec3 d, vec3 inv_d, float t_in, float t_out, out BlockSpan b,
                 out float t_first) {
    b.first = ivec3(k.lmin);
    b.last = ivec3(k.lmin + k.dims) - 1;
    // The scene's frame first (all a kernel without cell frames does): `ol` holds the cell's
    // corner and the span is in the ray's t. Every field is written before the slab loop, as
    // the walk's state lives on in registers: a path that left fields unwritten cost the H100's
    // compiler spills.
    b.ol = top_cell_lo(g, c);
    precise vec3 linv = vec3(k.res) * g.inv_cell.xyz;
    precise vec3 lsize = quot(g.cell.xyz, vec3(k.res));
    b.linv = linv;
    b.lsize = lsize;
    b.s = 0.0;
    precise vec3 pad = vec3(g.bmin.w) * g.cell.xyz;
    precise vec3 box_lo = b.ol + vec3(b.first) * lsize - pad;
    precise vec3 box_hi = b.ol + vec3(b.last + 1) * lsize + pad;
    t_first = t_in;
    b.tb = t_out;
    for (int a = 0; a < 3; ++a) {
        if (d[a] != 0.0) {
            precise float t0 = (box_lo[a] - o[a]) * inv_d[a];
            precise float t1 = (box_hi[a] - o[a]) * inv_d[a];
            t_first = max(t_first, min(t0, t1));
            b.tb = min(b.tb, max(t0, t1));
        } else if (o[a] < box_lo[a] || o[a] > box_hi[a]) {
            return false;
        }
    }
    if (CELL_FRAMES == 0u || !(t_first <= b.tb)) return t_first <= b.tb;
    float ta = t_first;
    vec3 clo = b.ol;
    if (leaf_cell_frame(g, k.res)) {
        b.s = ta;
        b.ol = local_origin(o, d, clo, ta);
    } else {
        // The scene's frame with the cell frame's arithmetic: t' is the ray's t, and the origin
        // relative to the corner carries the rounding of the scene's coordinates, which this
        // level's pad covers.
        precise vec3 rel = o - clo;
        b.ol = rel;
    }
    // The exit in t'. Its rounding (relative to the ray's t) can end the walk that much early or
    // late: early only by a sliver inside the box's pad beyond the leaves (the top level's pad is
    // at least 16 ulp of the scene's largest coordinate), or at the top cell's face, where the
    // next cell's block lists the same triangles; late, the walk only tests cells past the end.
    precise float rest = b.tb - b.s;
    b.tb = rest;
    precise float first = ta - b.s;
    t_first = first;
    return true;
}

// The ray's point at t' (counted from the block's s) in leaf coordinates.
vec3 leaf_point(BlockSpan b, vec3 o, vec3 d, float t) {
    precise vec3 lp;
    if (CELL_FRAMES == 0u) {
        precise vec3 p = o + t * d;
        lp = (p - b.ol) * b.linv;
    } else {
        precise vec3 p = b.ol + t * d;
        lp = p * b.linv;
    }
    return lp;
}

// The leaf cell holding the ray's point at t', clamped into [lo, hi].
ivec3 leaf_at(BlockSpan b, vec3 o, vec3 d, float t, ivec3 lo, ivec3 hi) {
    return ivec3(clamp(floor(leaf_point(b, o, d, t)), vec3(lo), vec3(hi)));
}

// Distances (t') to the leaf planes at leaf coordinates `k` of the block (+inf handling is the
// caller's).
vec3 leaf_planes_t(BlockSpan b, vec3 o, vec3 inv_d, vec3 k) {
    precise vec3 t;
    if (CELL_FRAMES == 0u) {
        precise vec3 p = b.ol + k * b.lsize;
        t = (p - o) * inv_d;
    } else {
        precise vec3 p = k * b.lsize;
        t = (p - b.ol) * inv_d;
    }
    return t;
}

// A leaf-walk distance t' as the ray's t.
float ray_t(BlockSpan b, float te) {
    if (CELL_FRAMES == 0u) return te;
    precise float t = b.s + te;
    return t;
}

// A walk inside one top cell's leaf block, as state that lives from one step to the next (the flat
// walk interleaves its steps with the top level's, so this is kept small: the block's extent is
// b.first..b.last, nothing more of the LeafBlock): the block, its first leaf cell, the current
// leaf cell, its exit planes in t' (leaf grid only) and the steps left of its bound
// dims.x + dims.y + dims.z + 2.
// In the irregular grid (which leaves next_t unused), also the walk through the sub-grid of the
// current cell, if it has one (bit SUB_ACTIVE of sub_pos): the current sub-cell as local
// coordinates of 5 bits each with log2 of the sub-grid's resolution in bits 15-17. One word: the
// state lives in registers through the whole walk, so each step reads the sub-grid's first
// sub-cell from its cell again and computes its sub-cell's exit planes again rather than keeping
// them (on the H100, keeping them took the kernel past 128 registers).
struct LeafWalk { BlockSpan b; uint begin; ivec3 lc; vec3 next_t; uint steps_left;
#if IRREGULAR
                  uint sub_pos;
#endif
};

// The leaf cell's index in its block (block_local_id from the span).
uint span_local_id(BlockSpan b, ivec3 l) {
    uvec3 d = uvec3(l - b.first);
    uvec3 dims = uvec3(b.last - b.first) + 1u;
    return (d.z * dims.y + d.y) * dims.x + d.x;
}

// Starts the walk of top cell `c`'s block over [t_in, t_out]; false if the ray misses the block.
bool start_leaves(uvec3 c, uint begin, LeafBlock k, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir,
                  float t_in, float t_out, out LeafWalk w) {
    float t_first;
    if (!enter_block(c, k, o, d, inv_d, t_in, t_out, w.b, t_first)) return false;
    w.begin = begin;
    w.lc = leaf_at(w.b, o, d, t_first, w.b.first, w.b.last);
    w.steps_left = k.dims.x + k.dims.y + k.dims.z + 2u;
#if IRREGULAR
    w.next_t = vec3(INF); // each step takes its planes from its cell's box
    w.sub_pos = 0u;
#else
    ivec3 up = ivec3(greaterThan(step_dir, ivec3(0)));
    vec3 tp = leaf_planes_t(w.b, o, inv_d, vec3(w.lc + up));
    w.next_t = mix(tp, vec3(INF), equal(step_dir, ivec3(0)));
#endif
    return true;
}

#define LEAF_GO_ON 0u
#define LEAF_FINAL 1u
#define LEAF_CUT 2u
#define LEAF_DONE 3u

#if IRREGULAR
// The exit planes (t') of a box of leaf cells [elo, ehi) of the block, +inf on axes the ray does
// not step along.
vec3 box_exit_planes(BlockSpan b, vec3 o, vec3 inv_d, ivec3 step_dir, ivec3 elo, ivec3 ehi) {
    vec3 tp = leaf_planes_t(b, o, inv_d, vec3(mix(elo, ehi, greaterThan(step_dir, ivec3(0)))));
    return mix(tp, vec3(INF), equal(step_dir, ivec3(0)));
}

// The walk moved on past the current cell, box [elo, ehi) with exit planes next_t and exit te, to
// the leaf cell just past that exit (on the exit axis the box's next layer; on the others the exit
// point's leaf cell, clamped into the box's cross-section and never behind the previous one, so
// every step moves forward along the exit axis and never back along the others: the walk ends
// within the block's extent sum). Returns LEAF_DONE if the block ends with this cell.
uint cell_move(inout LeafWalk w, vec3 o, vec3 d, ivec3 step_dir, ivec3 elo, ivec3 ehi, vec3 next_t, float te) {
    if (te >= w.b.tb) return LEAF_DONE;
    bvec3 up = greaterThan(step_dir, ivec3(0));
    bvec3 pick = first_plane(next_t);
    ivec3 nl = leaf_at(w.b, o, d, te, elo, ehi - 1);
    nl = mix(nl, max(nl, w.lc), up);
    nl = mix(nl, min(nl, w.lc), lessThan(step_dir, ivec3(0)));
    nl = mix(nl, w.lc, equal(step_dir, ivec3(0)));
    w.lc = mix(nl, mix(elo - 1, ehi, up), pick);
    if (any(lessThan(w.lc, w.b.first)) || any(greaterThan(w.lc, w.b.last))) return LEAF_DONE;
    return --w.steps_left > 0u ? LEAF_GO_ON : LEAF_DONE;
}

// The exit planes (t') of local sub-cell sc of the sub-grid of 2^l per axis in leaf cell w.lc.
// Its sub-cells are the leaf cells at 2^l times the block's resolution, whose planes are the leaf
// planes at coordinates k / 2^l: an exact scaling, so the sub-grid walk rounds as a leaf grid of
// that resolution would, and the sub-grid's pad (grid/leaf.glsl) covers it.
vec3 sub_exit_planes(LeafWalk w, vec3 o, vec3 inv_d, ivec3 step_dir, ivec3 sc, uint l) {
    ivec3 k = (w.lc << l) + sc + ivec3(greaterThan(step_dir, ivec3(0)));
    vec3 tp = leaf_planes_t(w.b, o, inv_d, ldexp(vec3(k), ivec3(-int(l))));
    return mix(tp, vec3(INF), equal(step_dir, ivec3(0)));
}

uint pack_sub(ivec3 sc, uint l) {
    uvec3 u = uvec3(sc);
    return u.x | (u.y << 5) | (u.z << 10) | (l << 15);
}

// One step of the 3D-DDA through the current cell's sub-grid: the current sub-cell's list in
// `range`, its exit in `t_exit`, and the walk moved on to the next sub-cell, or past the cell
// where the sub-grid ends (it takes at most 3 * 2^l - 2 steps: each moves forward along one axis,
// never back). A sub-cell's exit plane is never past its cell's on the same axis, and the last
// layer's is the cell's exactly (the same leaf coordinate), so the walk needs no cell exit of its
// own: it ends where a step leaves the sub-grid or passes the block's exit. Returns LEAF_GO_ON
// while the walk goes on in the block.
uint sub_step(inout LeafWalk w, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, out uvec2 range, out float t_exit) {
    uint l = (w.sub_pos >> 15) & 7u;
    int s = 1 << l;
    ivec3 sc = ivec3(uvec3(w.sub_pos, w.sub_pos >> 5, w.sub_pos >> 10) & uvec3(31u));
    vec3 next_t = sub_exit_planes(w, o, inv_d, step_dir, sc, l);
    float ts = min(min(next_t.x, next_t.y), min(next_t.z, w.b.tb));
    t_exit = ray_t(w.b, ts);
    uint first = cell_word(cell_words_at(w.begin + span_local_id(w.b, w.lc))) & ~SUB_FLAG;
    range = sub_ranges[first + uint((sc.z * s + sc.y) * s + sc.x)];
    sc += ivec3(first_plane(next_t)) * step_dir;
    if (ts < w.b.tb && all(greaterThanEqual(sc, ivec3(0))) && all(lessThan(sc, ivec3(s)))) {
        w.sub_pos = pack_sub(sc, l) | SUB_ACTIVE;
        return LEAF_GO_ON;
    }
    // The sub-grid is done: on past its cell (one leaf cell, unexpanded) as past any other.
    w.sub_pos = 0u;
    next_t = box_exit_planes(w.b, o, inv_d, step_dir, w.lc, w.lc + 1);
    float te = min(min(next_t.x, next_t.y), min(next_t.z, w.b.tb));
    return cell_move(w, o, d, step_dir, w.lc, w.lc + 1, next_t, te);
}

// Enters the current leaf cell of the walk through the cells of a block: its list in `range`,
// the exit of its expanded box in `t_exit`, and the walk moved on past it (cell_move). A cell
// with a sub-grid is walked sub-cell by sub-cell instead, each step entering one sub-cell, from
// the sub-cell of the point where the ray's line enters the cell's box. Returns LEAF_DONE if the
// block ends with this (sub-)cell, else LEAF_GO_ON. The move does not depend on the cell's tests,
// which the caller runs (all at once, or in chunks, see TEST_CHUNK). The box is read and its exit
// computed before the sub-grid flag is tested: reading them only for cells without a sub-grid
// made every set on the H100 up to 2% slower (docs/results.md §25).
uint leaf_enter(inout LeafWalk w, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, out uvec2 range, out float t_exit) {
    if (SUB_GRIDS == 0u || w.sub_pos < SUB_ACTIVE) {
        uint at = cell_words_at(w.begin + span_local_id(w.b, w.lc));
        uvec2 words = uvec2(cell_word(at), cell_word(at + 1u));
        uvec3 packed = uvec3(cell_word(at + 2u), cell_word(at + 3u), cell_word(at + 4u));
        ivec3 elo = ivec3(packed & uvec3(0xffffu));
        ivec3 ehi = ivec3(packed >> 16);
        vec3 next_t = box_exit_planes(w.b, o, inv_d, step_dir, elo, ehi);
        float te = min(min(next_t.x, next_t.y), min(next_t.z, w.b.tb));
        if (SUB_GRIDS == 0u || words.x < SUB_FLAG) {
            range = words;
            t_exit = ray_t(w.b, te);
            return cell_move(w, o, d, step_dir, elo, ehi, next_t, te);
        }
        // The sub-grid walk starts at the sub-cell of the ray's point where its line enters the
        // cell's box (the last entry plane; before the ray's start if it starts in the cell,
        // which only adds steps), clamped into the sub-grid. Starting at the ray's own start
        // where that is later made the H100's path tracer 2% slower (docs/results.md §26).
        uint l = words.y;
        vec3 tp = leaf_planes_t(w.b, o, inv_d, vec3(mix(w.lc + 1, w.lc, greaterThan(step_dir, ivec3(0)))));
        vec3 en = mix(tp, vec3(-INF), equal(step_dir, ivec3(0)));
        float t_in = max(max(en.x, en.y), en.z);
        ivec3 first = w.lc << l;
        vec3 sp = floor(ldexp(leaf_point(w.b, o, d, t_in), ivec3(int(l))));
        ivec3 sc = ivec3(clamp(sp, vec3(first), vec3(first + (1 << l) - 1))) - first;
        w.sub_pos = pack_sub(sc, l) | SUB_ACTIVE;
    }
    return sub_step(w, o, d, inv_d, step_dir, range, t_exit);
}
#else
// Enters the current leaf cell of the 3D-DDA through a leaf block, the same walk as the top
// level's (leaf planes recomputed from integer leaf coordinates, the entry point's leaf clamped
// into the block): its list in `range`, its exit in `t_exit`, and the walk moved on to the next
// leaf cell. Returns LEAF_DONE if the block ends with this cell, else LEAF_GO_ON.
uint leaf_enter(inout LeafWalk w, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, out uvec2 range, out float t_exit) {
    float te = min(min(w.next_t.x, w.next_t.y), min(w.next_t.z, w.b.tb));
    t_exit = ray_t(w.b, te);
    range = leaf_cells[w.begin + span_local_id(w.b, w.lc)];
    bvec3 pick = first_plane(w.next_t);
    w.lc += ivec3(pick) * step_dir;
    if (te >= w.b.tb || any(lessThan(w.lc, w.b.first)) || any(greaterThan(w.lc, w.b.last))) return LEAF_DONE;
    vec3 nt = leaf_planes_t(w.b, o, inv_d, vec3(w.lc + ivec3(greaterThan(step_dir, ivec3(0)))));
    w.next_t = mix(w.next_t, nt, pick);
    return --w.steps_left > 0u ? LEAF_GO_ON : LEAF_DONE;
}
#endif

// One step of the walk inside a block: enter the current leaf cell, test its whole list up to
// the cell's exit, and say whether the walk goes on in the block, is over (a final hit) or ran
// out of its loop budget.
uint leaf_step(inout LeafWalk w, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, RaySetup rs,
               float lo, float hi, inout Hit h) {
    uvec2 range;
    float t_exit;
    uint next = leaf_enter(w, o, d, inv_d, step_dir, range, t_exit);
    bool ok;
    bool found = test_cell(range, o, d, rs, lo, hi, t_exit, h, ok);
    if (!ok) return LEAF_CUT;
    if (found) return LEAF_FINAL;
    return next;
}
#endif

// The top level's walk position: the current cell, its exit planes and the t it was entered at.
struct TopWalk { ivec3 c; vec3 next_t; float t_in; };

// The most top cells an empty box's step reaches past its cell on one axis: the three the ray
// needs are packed into one word, 10 bits each (host mirror: STEP_REACH_CAP).
const uint STEP_REACH_CAP = 1023u;

// An empty cell's box (words 1-3 of its block: cells reached below | above << 16 per axis) as
// far as it reaches ahead of the cell in the ray's direction, packed 10 bits per axis (0 on axes
// the ray does not move along).
uint reach_ahead(uvec3 reach, ivec3 step_dir) {
    uvec3 r = min(mix(reach & 0xffffu, reach >> 16, greaterThan(step_dir, ivec3(0))), uvec3(STEP_REACH_CAP));
    r = mix(r, uvec3(0u), equal(step_dir, ivec3(0)));
    return r.x | (r.y << 10) | (r.z << 20);
}

// Moves the top-level walk past cell w.c, which the ray leaves at t_exit. An empty cell's box
// (`ahead` != 0, see reach_ahead), all empty, is left in one step: to the cell just past its exit
// face on the exit axis, and on the others the exit point's cell, clamped into the box and the
// grid and never behind c (every step moves at least one cell forward on one axis and never back,
// so the top level's step bound holds). False when the walk is over: a final hit (`found`, or one
// before the box's exit), or the ray leaves [.., t_end] or the grid.
bool top_advance(inout TopWalk w, bool found, uint ahead, float t_exit, vec3 o, vec3 d, vec3 inv_d,
                 ivec3 step_dir, float t_end, Hit h) {
    ivec3 res = ivec3(g.res.xyz);
    if (!found && ahead != 0u) {
        ivec3 r = ivec3(uvec3(ahead, ahead >> 10, ahead >> 20) & uvec3(STEP_REACH_CAP));
        bvec3 up = greaterThan(step_dir, ivec3(0));
        ivec3 blo = mix(w.c, w.c - r, lessThan(step_dir, ivec3(0)));
        ivec3 bhi = mix(w.c, w.c + r, up);
        ivec3 far = mix(blo, bhi + 1, up);
        precise vec3 planes = g.bmin.xyz + vec3(far) * g.cell.xyz;
        precise vec3 tp = (planes - o) * inv_d;
        vec3 box_t = mix(tp, vec3(INF), equal(step_dir, ivec3(0)));
        float t_box = min(min(box_t.x, box_t.y), box_t.z);
        if (hit_final(h, t_box) || t_box >= t_end) return false;
        bvec3 pick = first_plane(box_t);
        precise vec3 p = o + t_box * d;
        precise vec3 q = (p - g.bmin.xyz) * g.inv_cell.xyz;
        ivec3 nc = ivec3(clamp(floor(q), vec3(max(blo, ivec3(0))), vec3(min(bhi, res - 1))));
        nc = mix(nc, max(nc, w.c), up);
        nc = mix(nc, min(nc, w.c), lessThan(step_dir, ivec3(0)));
        nc = mix(nc, w.c, equal(step_dir, ivec3(0)));
        nc = mix(nc, far - ivec3(lessThan(step_dir, ivec3(0))), pick);
        if (any(lessThan(nc, ivec3(0))) || any(greaterThanEqual(nc, res))) return false;
        w.c = nc;
        w.t_in = t_box;
        w.next_t = exit_planes(o, inv_d, nc, step_dir);
        return true;
    }
    bvec3 pick = first_plane(w.next_t);
    ivec3 nc = w.c + ivec3(pick) * step_dir;
    bool leaves = any(lessThan(nc, ivec3(0))) || any(greaterThanEqual(nc, res));
    if (found || t_exit >= t_end || leaves) return false;
    w.c = nc;
    w.t_in = t_exit;
    w.next_t = mix(w.next_t, exit_planes(o, inv_d, nc, step_dir), pick);
    return true;
}

float top_exit(TopWalk w, float t_end) {
    return min(min(w.next_t.x, w.next_t.y), min(w.next_t.z, t_end));
}

uint top_cell_id(ivec3 c) {
    return (uint(c.z) * g.res.y + uint(c.y)) * g.res.x + uint(c.x);
}

#if TWO_LEVEL
// Reads top cell w.c and starts the walk of its leaf block over [w.t_in, t_exit]; false when the
// cell is empty or the ray misses its block. `skip` is the empty cell's box ahead of it
// (reach_ahead; 0 for a cell with content, or with the skip off). The block's two words and the
// cell's first leaf cell are loaded together, before the cell is known to have content: one round
// of loads (the second word shares the first's 32-byte sector), where loading them once the first
// word showed content took three for a cell with content. On the H100 every bench set moved by
// -0.4% to +1.8%, 22 of 24 faster (docs/results.md §30).
bool enter_top_cell(TopWalk w, float t_exit, vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, out uint skip,
                    out LeafWalk lw) {
    uint cid = top_cell_id(w.c);
    uvec4 w0 = RoUVec4s(l2.blocks).v[2u * cid];
    uvec4 w1 = RoUVec4s(l2.blocks).v[2u * cid + 1u];
    uint begin = top_begin[cid];
    bool empty = w0.x == 0u;
    skip = TOP_SKIP != 0u && empty ? reach_ahead(w0.yzw, step_dir) : 0u;
    if (empty) return false;
    return start_leaves(uvec3(w.c), begin, unpack_block(w0, w1), o, d, inv_d, step_dir, w.t_in, t_exit, lw);
}
#endif

// The top-level walk's start: the cell holding the ray's point at t_start.
TopWalk top_start(vec3 o, vec3 d, vec3 inv_d, ivec3 step_dir, float t_start) {
    precise vec3 p = o + t_start * d;
    precise vec3 pc_f = (p - g.bmin.xyz) * g.inv_cell.xyz;
    TopWalk w;
    // Clamped as floats: a coordinate beyond the int range must not wrap before the clamp.
    w.c = ivec3(clamp(floor(pc_f), vec3(0.0), vec3(ivec3(g.res.xyz) - 1)));
    w.next_t = exit_planes(o, inv_d, w.c, step_dir);
    w.t_in = t_start;
    return w;
}

// Top steps a walk may take: every top step advances at least one cell along one axis and never
// back.
uint top_step_bound() {
    return g.res.x + g.res.y + g.res.z + 2u;
}

// A ray as the walk sees it: moved to its entry point into the grid (see trace), its interval
// relative to the moved origin ([lo, hi] for hits, [t_start, t_end] inside the grid), and the
// shift to add back to a hit's t.
struct RayJob { vec3 o; vec3 d; vec3 inv_d; RaySetup rs; float lo; float hi; float t_start; float t_end; float shift; };

#define WALK_ON 0u
#define WALK_DONE 1u
#define WALK_CUT 2u

#if TWO_LEVEL
// The one loop's state between iterations (see walk): the top-level walk, the leaf walk of the
// block the ray is in (if in_block), the top cell's exit and distance to content, the top steps
// taken, and with TEST_CHUNK > 0 the rest of the current leaf cell's list, its exit and what
// follows it.
struct FlatWalk { TopWalk w; LeafWalk lw; bool in_block; float t_exit; uint skip; uint s;
                  uvec2 pend; float cell_exit; uint after; };

FlatWalk flat_begin(RayJob j, ivec3 step_dir) {
    FlatWalk f;
    f.w = top_start(j.o, j.d, j.inv_d, step_dir, j.t_start);
    f.in_block = false;
    f.t_exit = j.t_start;
    f.skip = 0u;
    f.s = 0u;
    f.pend = uvec2(0u);
    f.cell_exit = 0.0;
    f.after = LEAF_DONE;
    return f;
}

// A top step's first half: the exit of the top cell the walk is at, and the walk of its block if
// the ray meets one (f.in_block). False once the walk has taken its bound of top steps.
bool enter_top(inout FlatWalk f, RayJob j, ivec3 step_dir, uint max_steps) {
    if (f.s == max_steps) return false;
    ++f.s;
    f.t_exit = top_exit(f.w, j.t_end);
    f.in_block = enter_top_cell(f.w, f.t_exit, j.o, j.d, j.inv_d, step_dir, f.skip, f.lw);
    return true;
}

// A top step's second half, once the walk is done with the top cell: WALK_DONE at a final hit or
// where the ray leaves the grid or its interval.
uint leave_top_cell(inout FlatWalk f, RayJob j, ivec3 step_dir, Hit h) {
    bool found = hit_final(h, f.t_exit);
    if (LOOP_BUDGET != 0u && !spend(1u)) return WALK_CUT;
    if (!top_advance(f.w, found, f.skip, f.t_exit, j.o, j.d, j.inv_d, step_dir, j.t_end, h)) return WALK_DONE;
    return WALK_ON;
}

// One iteration of the one loop: a leaf step where the ray is inside a block, and a top step
// where it is not (or has just left one). WALK_DONE when the walk is over (a final hit, or the
// ray leaves the grid or its interval), WALK_CUT when the loop budget ran out.
uint flat_step(inout FlatWalk f, RayJob j, ivec3 step_dir, uint max_steps, inout Hit h) {
    bool advance = false;
    if (!f.in_block) {
        if (!enter_top(f, j, step_dir, max_steps)) return WALK_DONE;
        advance = !f.in_block;
    }
    if (f.in_block && TEST_CHUNK == 0u) {
        uint st = leaf_step(f.lw, j.o, j.d, j.inv_d, step_dir, j.rs, j.lo, j.hi, h);
        if (st == LEAF_CUT) return WALK_CUT;
        if (st == LEAF_FINAL) return WALK_DONE;
        f.in_block = st == LEAF_GO_ON;
        advance = !f.in_block;
    } else if (f.in_block) {
        // The cell's list in chunks: enter the next leaf cell once the last one's list is done
        // (`pend` is empty between cells), test up to TEST_CHUNK of its triangles, and decide
        // once the list is done, as leaf_step does.
        if (f.pend.x == f.pend.y) {
            f.after = leaf_enter(f.lw, j.o, j.d, j.inv_d, step_dir, f.pend, f.cell_exit);
        }
        uint e = f.pend.x + min(f.pend.y - f.pend.x, TEST_CHUNK);
        if (LOOP_BUDGET != 0u && !spend(1u + subgroupMax(e - f.pend.x))) return WALK_CUT;
        for (uint r = f.pend.x; r < e; ++r) {
            test_reference(r, j.o, j.d, j.rs, j.lo, j.hi, h);
        }
        f.pend.x = e;
        if (e == f.pend.y) {
            if (hit_final(h, f.cell_exit)) return WALK_DONE;
            f.in_block = f.after == LEAF_GO_ON;
            advance = !f.in_block;
        }
    }
    return advance ? leave_top_cell(f, j, step_dir, h) : WALK_ON;
}

// Shared tests (SHARED_TESTS > 0): the one loop in three parts, so that the lanes of a subgroup
// can split their triangle tests between them. A lane's part before the tests: a top step's entry
// where the ray is not in a block, then entering the next leaf cell (its list in f.pend).
uint shared_enter(inout FlatWalk f, RayJob j, ivec3 step_dir, uint max_steps, out bool advance) {
    advance = false;
    if (!f.in_block) {
        if (!enter_top(f, j, step_dir, max_steps)) return WALK_DONE;
        advance = !f.in_block;
    }
    if (f.in_block) f.after = leaf_enter(f.lw, j.o, j.d, j.inv_d, step_dir, f.pend, f.cell_exit);
    return WALK_ON;
}

// A lane's part after the cell's tests: stop at a final hit, else go on in the block or take the
// top step, as flat_step does.
uint shared_finish(inout FlatWalk f, RayJob j, ivec3 step_dir, bool advance, Hit h) {
    if (f.in_block) {
        if (hit_final(h, f.cell_exit)) return WALK_DONE;
        f.in_block = f.after == LEAF_GO_ON;
        advance = !f.in_block;
    }
    return advance ? leave_top_cell(f, j, step_dir, h) : WALK_ON;
}

// The position of the j-th (from 0) set bit of m, which has more than j.
uint nth_set_bit(uint m, uint j) {
    uint pos = 0u;
    for (uint w = 16u; w > 0u; w >>= 1u) {
        uint c = bitCount((m >> pos) & ((1u << w) - 1u));
        if (j >= c) {
            j -= c;
            pos += w;
        }
    }
    return pos;
}

// A hit's t as an unsigned key in the same order (+0 and -0 alike, as the comparison of floats
// has them).
uint t_key(float t) {
    uint b = floatBitsToUint(t);
    return t == 0.0 ? 0x80000000u : ((b & 0x80000000u) != 0u ? ~b : b | 0x80000000u);
}

// One round of shared tests: the subgroup's pending tests [base, base + width).
void shared_round(uint base, uint width, uint total, uint n, uint first, uvec2 range, RayJob j, uint kpack,
                  inout Hit h) {
    uint lane = gl_SubgroupInvocationID;
    // Where this lane's list starts among the round's tests [base, base + width).
    bool in_round = n > 0u && first < base + width && first + n > base;
    uint seg = max(first, base) - base;
    uint starts = subgroupOr(in_round ? 1u << seg : 0u);
    uint owners = subgroupBallot(in_round).x;
    uint item = base + lane;
    bool valid = item < total;
    // The list this lane tests: the last one starting at or before it (2u << 31 is 0).
    uint owner = nth_set_bit(owners, bitCount(starts & ((2u << lane) - 1u)) - 1u);
    // The test's reference: its list's first reference plus its place in the list (mod 2^32).
    uint r = subgroupShuffle(range.x - first, owner) + item;
    vec3 o = subgroupShuffle(j.o, owner);
    float lo = subgroupShuffle(j.lo, owner);
    float hi = subgroupShuffle(j.hi, owner);
    vec3 d = vec3(0.0);
    RaySetup rs;
    if (INTERSECT == INTERSECT_MT) {
        d = subgroupShuffle(j.d, owner);
    } else {
        uint kp = subgroupShuffle(kpack, owner);
        rs.k = ivec3(kp & 3u, (kp >> 2) & 3u, kp >> 4);
        rs.s = subgroupShuffle(j.rs.s, owner);
    }
    Hit c;
    bool hit = valid && reference_hit(r, o, d, rs, lo, hi, c);
    if (!subgroupAny(hit)) return;
    uint key = hit ? t_key(c.t) : 0xffffffffu;
    uint id = hit ? c.id : 0xffffffffu;
    uint win = lane;
    uint seg_end = min(subgroupShuffle(first + n, owner) - base, width);
    for (uint off = 1u; off < width; off <<= 1u) {
        uint k2 = subgroupShuffleDown(key, off);
        uint i2 = subgroupShuffleDown(id, off);
        uint w2 = subgroupShuffleDown(win, off);
        if (lane + off < seg_end && (k2 < key || (k2 == key && i2 < id))) {
            key = k2;
            id = i2;
            win = w2;
        }
    }
    // Each list's lane reads its round's minimum from the first lane that tested its list.
    uint src = in_round ? seg : lane;
    uint best = subgroupShuffle(key, src);
    uint bw = subgroupShuffle(win, src);
    Hit b = Hit(subgroupShuffle(c.t, bw), subgroupShuffle(id, src), subgroupShuffle(c.u, bw),
                subgroupShuffle(c.v, bw));
    if (in_round && best != 0xffffffffu && closer(b, h)) h = b;
}

// Tests every lane's list `range` (the subgroup's lanes all run this, those without a list too).
// Where the longest list is at least SHARED_TESTS times the rounds the lanes would need to share
// them all, they share them: in each round lane k takes the subgroup's k-th pending test (the lists
// laid end to end in lane order), runs it on the ray of the list's lane (its origin and shear
// fetched with shuffles), and each list's lane keeps the closest of its round's hits, a minimum
// over the lanes that tested its list (their tests are adjacent: a segmented reduction). The
// closest hit is the minimum under one order (t, then triangle id), so the hits are those of
// testing each list in order. Otherwise, or where some lanes of the subgroup are not here, each
// lane tests its own list. False if the loop budget ran out.
bool shared_test(uvec2 range, RayJob j, inout Hit h) {
    uint n = range.y - range.x;
    uint nmax = subgroupMax(n);
    if (nmax == 0u) return true;
    uint total = subgroupAdd(n);
    uint width = gl_SubgroupSize;
    uint rounds = (total + width - 1u) / width;
    bool share = width <= 32u && subgroupBallotBitCount(subgroupBallot(true)) == width
                 && nmax >= SHARED_TESTS * rounds;
    if (LOOP_BUDGET != 0u && !spend(1u + (share ? rounds : nmax))) return false;
    if (!share) {
        for (uint r = range.x; r < range.y; ++r) {
            test_reference(r, j.o, j.d, j.rs, j.lo, j.hi, h);
        }
        return true;
    }
    uint first = subgroupExclusiveAdd(n);
    uint kpack = uint(j.rs.k.x) | (uint(j.rs.k.y) << 2) | (uint(j.rs.k.z) << 4);
    for (uint base = 0u; base < total; base += width) {
        shared_round(base, width, total, n, first, range, j, kpack, h);
    }
    return true;
}

// The one loop with shared tests. Every lane of the subgroup runs it until the last walk is over,
// those whose ray needs no walk (`live` false) or whose walk is over as helpers in the tests.
uint walk_shared(RayJob j, bool live, inout Hit h) {
    ivec3 step_dir = step_of(j.d);
    uint max_steps = top_step_bound();
    FlatWalk f = flat_begin(j, step_dir);
    uint st = live ? WALK_ON : WALK_DONE;
    do {
        bool advance = false;
        if (st == WALK_ON) st = shared_enter(f, j, step_dir, max_steps, advance);
        bool testing = st == WALK_ON && f.in_block;
        if (!shared_test(testing ? f.pend : uvec2(0u), j, h) && st == WALK_ON) st = WALK_CUT;
        if (st == WALK_ON) st = shared_finish(f, j, step_dir, advance, h);
    } while (subgroupAny(st == WALK_ON));
    return st;
}
#endif

// The 3D-DDA over the top-level cells from t_start to t_end (o already moved to the grid). Each
// top step advances at least one cell along one axis and never back, so a walk can never take more
// top steps than the bound, nor more leaf steps in one block than that block's bound.
// Returns false if the loop budget cut the ray.
bool walk(RayJob j, inout Hit h) {
    ivec3 step_dir = step_of(j.d);
    uint max_steps = top_step_bound();
#if TWO_LEVEL
    if (FLAT_WALK != 0u) {
        // One loop for both levels: each iteration takes one leaf step where the ray is inside a
        // block, and one top step where it is not (or has just left one), so the lanes of a
        // subgroup step together whichever level each is at, instead of a lane in empty space
        // waiting for its neighbours' whole leaf walks. The same cells, tests and hits as the
        // nested loops below. Bounded by the two step bounds: every iteration takes a leaf step
        // (at most the block's bound per block) or a top step (at most max_steps).
        FlatWalk f = flat_begin(j, step_dir);
        uint st;
        do {
            st = flat_step(f, j, step_dir, max_steps, h);
        } while (st == WALK_ON);
        return st == WALK_DONE;
    }
#endif
    vec3 o = j.o, d = j.d, inv_d = j.inv_d;
    TopWalk w = top_start(o, d, inv_d, step_dir, j.t_start);
    for (uint s = 0u; s < max_steps; ++s) {
        float t_exit = top_exit(w, j.t_end);
#if TWO_LEVEL
        uint skip;
        LeafWalk lw;
        if (enter_top_cell(w, t_exit, o, d, inv_d, step_dir, skip, lw)) {
            uint st;
            do {
                st = leaf_step(lw, o, d, inv_d, step_dir, j.rs, j.lo, j.hi, h);
            } while (st == LEAF_GO_ON);
            if (st == LEAF_CUT) return false;
            if (st == LEAF_FINAL) return true;
        }
        bool found = hit_final(h, t_exit);
        if (LOOP_BUDGET != 0u && !spend(1u)) return false;
#else
        uint skip = 0u;
        bool ok;
        bool found = test_cell(cells[top_cell_id(w.c)], o, d, j.rs, j.lo, j.hi, t_exit, h, ok);
        if (!ok) return false;
#endif
        if (!top_advance(w, found, skip, t_exit, o, d, inv_d, step_dir, j.t_end, h)) break;
    }
    return true;
}

#define MISS Hit(INF, 0xffffffffu, 0.0, 0.0)
#define CUT Hit(INF, CUT_ID, 0.0, 0.0)

// The start of a closest-hit (or, with ANY_HIT, any-hit) query with t in [tmin, tmax]: WALK_ON
// with the ray in `j` where it needs a walk, WALK_DONE where it misses the grid (or is invalid),
// WALK_CUT where the loop budget ran out.
//
// The walk and the triangle tests use the ray moved to its entry point into the
// grid, o' = o + t0 d (rounded once, see moved_origin), and add t0 back: for an origin far outside
// the scene every later rounding error is relative to the scene's coordinates, which the insertion
// pad covers, rather than to the origin's. Because t0 itself rounded at the origin's magnitude, the
// moved ray is clipped to the box again before the walk starts: its answer does not depend on
// where along its line the origin sits.
uint ray_begin(vec3 o_in, vec3 d, float tmin, float tmax, out RayJob j) {
    // The box clips and the origin's move loop over the axes.
    if (!spend(9u)) return WALK_CUT;
    bool valid = !(any(isnan(o_in)) || any(isinf(o_in)) || any(isnan(d)) || any(isinf(d)) || isnan(tmin)
                   || isnan(tmax) || all(equal(d, vec3(0.0))) || !(tmin <= tmax));
    precise vec3 inv_d = quot(vec3(1.0), d);
    j.d = d;
    j.inv_d = inv_d;
    float t0 = tmin;
    float t1 = tmax;
    if (!valid || !clip_to_box(o_in, d, inv_d, t0, t1)) return WALK_DONE;
    // Move the origin to the entry point; each move rounds t0 at the current origin's
    // magnitude (2^-24 of it), so moves repeat until the origin lies within a box extent of
    // the box: from 1e38 away that takes at most six.
    float shift = max(t0, 0.0);
    vec3 o = shift > 0.0 ? moved_origin(o_in, d, shift) : o_in;
    float lo = tmin - shift;          // the query interval relative to o
    float hi = tmax - shift;
    float t_start = lo;
    float t_end = hi;
    if (!clip_to_box(o, d, inv_d, t_start, t_end)) return WALK_DONE;
    // Max norms: exact, so the CPU mirror decides alike.
    precise vec3 ext3 = g.bmax.xyz - g.bmin.xyz;
    float extent = max(ext3.x, max(ext3.y, ext3.z));
    float dmax = max(abs(d.x), max(abs(d.y), abs(d.z)));
    for (int k = 0; k < 6 && abs(t_start) * dmax > extent && spend(1u); ++k) {
        o = moved_origin(o, d, t_start);
        shift += t_start;
        lo -= t_start;
        hi -= t_start;
        t_end = hi;
        t_start = lo;
        if (!clip_to_box(o, d, inv_d, t_start, t_end)) return WALK_DONE;
    }
    j.o = o;
    j.rs = ray_setup(d);
    j.lo = lo;
    j.hi = hi;
    j.t_start = t_start;
    j.t_end = t_end;
    j.shift = shift;
    return WALK_ON;
}

#if TWO_LEVEL
// The structure's spanning triangles (grid/spanning.comp), which no cell lists: every ray that
// enters the grid tests them before its walk, in the same order in every lane, so a subgroup's
// lanes read the same triangle together. Their closest hit bounds the walk as a hit in a cell
// does: the walk ends at the first cell that lies past it. Returns false where the loop budget
// ran out.
bool test_spanning(RayJob j, inout Hit h) {
    uint n = g.span.z;
    if (n == 0u) return true;
    if (!spend(n)) return false;
    for (uint i = 0u; i < n; ++i) {
        Hit c;
        if (triangle_hit(RoU32s(l2.spanning).v[i], j.o, j.d, j.rs, j.lo, j.hi, c) && closer(c, h)) h = c;
    }
    return true;
}
#endif

// Closest hit (or, with ANY_HIT, any hit) with t in [tmin, tmax] (see ray_begin), its t back in
// the caller's ray parameter.
Hit trace(vec3 o_in, vec3 d, float tmin, float tmax) {
    RayJob j;
    uint st = ray_begin(o_in, d, tmin, tmax, j);
#if TWO_LEVEL
    if (SHARED_TESTS != 0u && FLAT_WALK != 0u && TEST_CHUNK == 0u && PROBE == 0u) {
        // Every lane joins the walk's loop, those whose ray needs no walk as helpers.
        Hit h = MISS;
        if (st == WALK_ON && !test_spanning(j, h)) st = WALK_CUT;
        bool live = st == WALK_ON && !(ANY_HIT != 0u && h.id != 0xffffffffu);
        uint ws = walk_shared(j, live, h);
        if (st == WALK_CUT || ws == WALK_CUT) return CUT;
        if (st == WALK_DONE) return MISS;
        if (h.id != 0xffffffffu) h.t += j.shift;
        return h;
    }
#endif
    if (st == WALK_CUT) return CUT;
    if (st == WALK_DONE) return MISS;
    // The start's results stay live in the miss's unused fields.
    if (PROBE != 0u) return Hit(INF, 0xffffffffu, j.t_start + j.o.x, j.rs.s.x + j.inv_d.y);
    Hit h = MISS;
    // An occlusion query a spanning triangle answers needs no walk.
    bool answered = false;
#if TWO_LEVEL
    if (!test_spanning(j, h)) return CUT;
    answered = ANY_HIT != 0u && h.id != 0xffffffffu;
#endif
    if (!answered && !walk(j, h)) return CUT;
    if (h.id != 0xffffffffu) h.t += j.shift;
    return h;
}

// Pixel of a linear ray slot in the persistent launch: slots run through 8x8 tiles in row order of
// tiles, so the rays a subgroup takes together are neighbours (other tile shapes, 16x16, 32x8 and
// 4x8, traced every set of the H100 within 2%, docs/results.md §26). Returns false outside the
// image.
bool slot_pixel(uint slot, out uvec2 px) {
    uint tiles_x = (pc.width + 7u) / 8u;
    uint tile = slot / 64u;
    uint in_tile = slot % 64u;
    px = uvec2((tile % tiles_x) * 8u + in_tile % 8u, (tile / tiles_x) * 8u + in_tile / 8u);
    return px.x < pc.width && px.y < pc.height;
}

void camera_ray(uvec2 px, out vec3 o, out vec3 d) {
    o = pc.eye.xyz;
    precise vec3 dir = pc.corner.xyz + (float(px.x) + 0.5) * pc.du.xyz + (float(px.y) + 0.5) * pc.dv.xyz;
    d = dir;
}

void trace_slot(uint slot, bool is_pixel_slot, uvec2 px) {
    if (RAY_SOURCE == 0u) {
        if (!is_pixel_slot) return;
        vec3 o, d;
        camera_ray(px, o, d);
        hits[px.y * pc.width + px.x] = trace(o, d, pc.cam_tmin, pc.cam_tmax);
    } else {
        if (slot >= buffer_ray_count()) return;
        Ray r = rays[slot];
        hits[slot] = trace(r.o_tmin.xyz, r.d_tmax.xyz, r.o_tmin.w, r.d_tmax.w);
    }
}

void main() {
    if (PERSISTENT == 0u) {
        uvec2 px = gl_GlobalInvocationID.xy;
        uint slot = px.y * pc.row_pitch + px.x;
        trace_slot(slot, px.x < pc.width && px.y < pc.height, px);
        return;
    }
    uint total = RAY_SOURCE == 0u ? ((pc.width + 7u) / 8u) * ((pc.height + 7u) / 8u) * 64u : buffer_ray_count();
    // At most pc.rounds fetches per subgroup; the host launches enough workgroups that all slots are
    // taken. The bound keeps llvmpipe, which cuts any loop after 65535 iterations per invocation
    // and runs workgroups one after another, from handing all rays to the first workgroup.
    for (uint round = 0u; round < pc.rounds; ++round) {
        spend(1u);
        uint base = 0u;
        if (subgroupElect()) {
            base = atomicAdd(next_ray, gl_SubgroupSize);
        }
        base = subgroupBroadcastFirst(base);
        if (base >= total) break;
        uint slot = base + gl_SubgroupInvocationID;
        uvec2 px = uvec2(0u);
        bool ok = slot < total && (RAY_SOURCE != 0u || slot_pixel(slot, px));
        if (ok) trace_slot(slot, true, px);
    }
}
