#version 460
// Irregular stages for the sub-grids, one invocation per item, the leaf level's count / pairs
// pipeline one level down (grid/leaf_count.comp, grid/leaf_pairs.comp):
// PAIRS 0 (sub count): per reference of a cell with a sub-grid (found by binary search over the
// scanned per-slot sub-grid references), the sub-cells its triangle's padded box covers.
// PAIRS 1 (sub pairs): per candidate pair (the pairs of a reference from its scanned count on, its
// sub-cell by its rank, x fastest), the key of the sub-cell where the triangle-box test keeps it,
// else ~0 (dropped); the kept pairs are counted in all and per tile for grid/compact_pairs.comp.
// Each subgroup writes a fixed run of slots, setting up each reference there once
// (grid/pairs_spread.glsl). The sub-cells of top cell c's leaf cell lc at log2 resolution l are
// the leaf cells of c at resolution res << l inside lc: the insertion uses the leaf level's
// functions there, with the sub-grid's pad.
#include "common.glsl"
#extension GL_KHR_shader_subgroup_shuffle : require
layout(local_size_x_id = 0) in;
layout(constant_id = 7) const uint PAIRS = 0;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 cur;       // MCell per slot (the first cell buffer)
    uvec2 refs0;
    uvec2 arena0;
    uvec2 arena1;
    uvec2 counter;   // merge counters: word 0, this build's sub-grid references; word 3, its sub-cells
    uvec2 sub_refs;  // per slot: exclusive scan of its sub-grid's references
    uvec2 sub_bases; // per slot: exclusive scan of its sub-grid's sub-cells
    uvec2 counts;    // per sub-grid reference: its candidates (PAIRS 0, written), their exclusive scan (1);
                     // from refs_cap on, per sub-grid reference its cell's slot (PAIRS 0, written)
    uvec2 keys;      // PAIRS 1: the pairs (written)
    uvec2 vals;
    uvec2 totals;    // words 0, 2 += candidates (PAIRS 0; low, high), word 1 += kept pairs (PAIRS 1)
    uvec2 tiles;     // PAIRS 1: kept pairs per tile (zeroed before the pass)
    uint slots;
    uint items;      // the counts' slots (0) or the pairs' (1), a rebuild's earlier sizes
    uint refs_cap;   // sub-grid references `counts` holds
    uint arena_word; // the merge counters' word naming the final arena (0: no rounds ran)
} pc;
#include "scene.glsl"
#define REFS0 RoU32s(pc.refs0).v
uvec2 cur_arena_addr;
#define REFSP RoU32s(cur_arena_addr).v
#include "irregular.glsl"
#include "prims/wg_reduce.glsl"
#include "pairs_spread.glsl"
#define counters RoU32s(pc.counter).v

// The last slot whose scanned value at `scan` is at most j (slots of no items start where the
// next one does).
uint slot_of(uvec2 scan, uint n, uint j) {
    RoU32s v = RoU32s(scan);
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        if (v.v[mid] <= j) lo = mid; else hi = mid - 1u;
    }
    return lo;
}

// Sub-grid reference j: its cell (at `slot`), the sub-grid's first sub-cell and log2 resolution,
// the top cell's leaf resolution and coordinate, whether the structure uses cell frames, the
// triangle and its sub-cell range.
struct SubRef { MCell c; uint first; uint l; uvec3 res; uvec3 coord; bool frames; uint t; vec3 a; vec3 b;
                vec3 v; ivec3 lo; ivec3 hi; };

SubRef sub_ref(uint j, uint slot) {
    SubRef r;
    r.c = MCells(pc.cur).v[slot];
    r.first = RoU32s(pc.sub_bases).v[slot];
    uint end = slot + 1u < pc.slots ? RoU32s(pc.sub_bases).v[slot + 1u] : counters[3];
    r.l = uint(findMSB(end - r.first)) / 3u;
    r.res = load_block(l2.blocks, r.c.top).res;
    r.coord = top_cell_coord(g, r.c.top);
    r.frames = cell_frames_on(g, l2.kept.y);
    r.t = cell_ref(r.c, j - RoU32s(pc.sub_refs).v[slot]);
    load_triangle(r.t, r.a, r.b, r.v);
    sub_cell_range(g, r.frames, r.coord, r.res, r.l, box_lo(r.c), min(r.a, min(r.b, r.v)),
                   max(r.a, max(r.b, r.v)), r.lo, r.hi);
    return r;
}

void count_refs(uint j) {
    uint n = 0u;
    if (j < pc.items) {
        if (j < counters[0]) {
            uint slot = slot_of(pc.sub_refs, pc.slots, j);
            SubRef r = sub_ref(j, slot);
            uvec3 span = uvec3(r.hi - r.lo + 1);
            n = span.x * span.y * span.z;
            // The pairs pass finds the reference by one search and reads its slot here.
            U32s(pc.counts).v[pc.refs_cap + j] = slot;
        }
        U32s(pc.counts).v[j] = n;
    }
    // The total in 64 bits (word 2 the high word): a scope's sum fits 32 bits (at most 2^12
    // sub-cells per reference), the whole need not.
    uint sum = scope_add(n);
    if (scope_leader() && sum > 0u) {
        uint old = atomicAdd(U32s(pc.totals).v[0], sum);
        if (old + sum < old) atomicAdd(U32s(pc.totals).v[2], 1u);
    }
}

uint pair_refs() { return min(pc.refs_cap, counters[0]); }
uint pair_offset(uint j) { return RoU32s(pc.counts).v[j]; }

// Sub-grid reference j's pair set-up and its pair count (0 for the slots past this build's
// sub-grid references).
uint setup_ref(uint j, out RefSetup p) {
    p = no_ref();
    if (j >= min(pc.refs_cap, counters[0])) return 0u;
    SubRef r = sub_ref(j, RoU32s(pc.counts).v[pc.refs_cap + j]);
    uvec3 span = uvec3(r.hi - r.lo + 1);
    uvec3 res = r.res << r.l;
    vec3 clo = top_cell_lo(g, r.coord);
    p.q0 = to_leaf_space(g, clo, res, r.a);
    p.q1 = to_leaf_space(g, clo, res, r.b);
    p.q2 = to_leaf_space(g, clo, res, r.v);
    p.pad = sub_pad(g, r.frames, r.res, r.l);
    p.lo = r.lo;
    p.span = span.xy;
    // The sub-grid's sub-cells from r.first, s per axis from the cell's corner, x fastest.
    uint s = 1u << r.l;
    p.dims = uvec2(s, s * s);
    uvec3 corner = box_lo(r.c) << r.l;
    p.key_base = r.first - (corner.z * p.dims.y + corner.y * s + corner.x);
    p.t = r.t;
    p.first = RoU32s(pc.counts).v[j];
    return span.x * span.y * span.z;
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    cur_arena_addr = final_arena(pc.counter, pc.arena_word, pc.arena0, pc.arena1);
    if (PAIRS == 0u) {
        count_refs(i);
        return;
    }
    uint total = RoU32s(pc.totals).v[0];
    uint kept = spread_pairs(total, pc.keys, pc.vals, pc.items, pc.tiles);
    mark_unused(pc.keys, pc.vals, total, pc.items, linear_group_id() * gl_WorkGroupSize.x + lane_rank());
    kept = scope_add(kept);
    if (scope_leader() && kept > 0u) atomicAdd(U32s(pc.totals).v[1], kept);
}
