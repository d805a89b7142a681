#version 460
// Two-level stage 3: the (leaf cell id, triangle id) pairs. Pair i of top-level reference j sits
// at offsets[j] + its rank in the reference's leaf range, x fastest; leaf cell ids are global (the
// top cell's first leaf cell plus the local id). A pair whose triangle does not touch its leaf
// cell (the triangle-box test, conservative) gets the key ~0 and is dropped: the kept pairs are
// counted in all (the host keeps exactly them) and per tile, for the compaction
// that moves them ahead of the sort (grid/compact_pairs.comp).
//
// Each subgroup writes a fixed run of slots, setting up each reference there once
// (grid/pairs_spread.glsl).
#include "common.glsl"
#extension GL_KHR_shader_subgroup_shuffle : require
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 top_keys;
    uvec2 top_vals;
    uvec2 blocks;
    uvec2 offsets;   // scanned leaf counts, per top-level reference
    uvec2 keys;
    uvec2 vals;
    uvec2 tiles;     // kept pairs per tile (zeroed before this pass)
    uint top_refs;
    uint refs;       // slots of the pair buffers (a rebuild's: its earlier build's candidates)
} pc;
#include "scene.glsl"
#define top_keys RoU32s(pc.top_keys).v
#define top_vals RoU32s(pc.top_vals).v
#define offsets RoU32s(pc.offsets).v
#define leaf_begin RoU32s(l2.leaf_begin).v

#include "prims/wg_reduce.glsl"
#include "pairs_spread.glsl"

uint pair_refs() { return pc.top_refs; }
uint pair_offset(uint j) { return offsets[j]; }

// Reference j's set-up and its pair count (0 for the slots past this build's references).
uint setup_ref(uint j, out RefSetup r) {
    r = no_ref();
    GridParams p = g;
    if (j >= pc.top_refs || top_keys[j] >= p.res.w) return 0u;
    uint cell = top_keys[j];
    r.t = top_vals[j];
    r.first = offsets[j];
    vec3 a, b, c;
    load_triangle(r.t, a, b, c);
    LeafBlock k = load_block(pc.blocks, cell);
    bool frames = cell_frames_on(p, l2.kept.y);
    uvec3 coord = top_cell_coord(p, cell);
    ivec3 hi;
    leaf_cell_range(p, frames, coord, k, min(a, min(b, c)), max(a, max(b, c)), r.lo, hi);
    uvec3 span = uvec3(hi - r.lo + 1);
    r.span = span.xy;
    vec3 clo = top_cell_lo(p, coord);
    r.q0 = to_leaf_space(p, clo, k.res, a);
    r.q1 = to_leaf_space(p, clo, k.res, b);
    r.q2 = to_leaf_space(p, clo, k.res, c);
    r.pad = leaf_pad(p, frames, k.res);
    r.dims = uvec2(k.dims.x, k.dims.x * k.dims.y);
    // block_local_id(k, l) = l.z * dims.y + l.y * dims.x + l.x - (the same at lmin), mod 2^32.
    r.key_base = leaf_begin[cell] - (k.lmin.z * r.dims.y + k.lmin.y * r.dims.x + k.lmin.x);
    return span.x * span.y * span.z;
}

void main() {
    uint kept = 0u;
    // A candidate total past 32 bits cannot fit any capacity: the host sees it and builds again.
    uint total = l2.totals.w != 0u ? 0u : l2.totals.z;
    kept = spread_pairs(total, pc.keys, pc.vals, pc.refs, pc.tiles);
    mark_unused(pc.keys, pc.vals, total, pc.refs, linear_group_id() * gl_WorkGroupSize.x + lane_rank());
    // The kept pairs are counted with one atomic per reduction scope (a workgroup holds far
    // fewer than 2^32 pairs).
    kept = scope_add(kept);
    if (scope_leader() && kept > 0u) atomicAdd(l2.kept.x, kept);
}
