#version 460
// Two-level stage 3: the (leaf cell id, triangle id) pairs. Pair i of top-level reference j sits
// at offsets[j] + its rank in the reference's leaf range, x fastest; leaf cell ids are global (the
// top cell's first leaf cell plus the local id). A pair whose triangle does not touch its leaf
// cell (the triangle-box test, conservative) gets the key ~0 and is dropped: the kept pairs are
// counted in all (the host keeps exactly them) and per tile of `tile` slots, for the compaction
// that moves them ahead of the sort (grid/compact_pairs.comp).
//
// One invocation per reference, and the subgroup spreads its references' pairs over its lanes:
// each lane sets up its reference once (the triangle in leaf space, its range, its key base), and
// then the subgroup walks its references' pairs a subgroup's width at a time, each lane finding
// the reference of its pair among the lanes (a search over the lanes' first pairs) and reading
// what it needs from that lane. A reference's pairs are still spread over lanes however many
// there are, as when every pair had its own invocation; but the search over all references' scanned
// counts (tens of dependent loads per pair on large scenes) and the reference's loads and set-up,
// repeated for every one of its pairs, are gone.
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
    uint tile;
    uint pad;
} pc;
#include "scene.glsl"
#define top_keys RoU32s(pc.top_keys).v
#define top_vals RoU32s(pc.top_vals).v
#define offsets RoU32s(pc.offsets).v
#define leaf_begin RoU32s(l2.leaf_begin).v
#define keys U32s(pc.keys).v
#define vals U32s(pc.vals).v

#include "prims/wg_reduce.glsl"

// Adds the kept pairs of one round to their tiles' counts: a round's slots are consecutive, so
// they lie in one tile or two, and each takes one atomic.
void count_tiles(bool kept, uint i) {
    uint ti = i / pc.tile;
    bool pending = kept;
    while (subgroupAny(pending)) {
        uint t = subgroupMin(pending ? ti : 0xffffffffu);
        bool mine = pending && ti == t;
        uint c = subgroupAdd(mine ? 1u : 0u);
        if (subgroupElect()) atomicAdd(U32s(pc.tiles).v[t], c);
        pending = pending && !mine;
    }
}

// What a lane's pairs need of their reference.
struct RefSetup {
    vec3 q0, q1, q2; // the triangle in leaf space
    float pad;
    ivec3 lo;        // the first leaf cell of its range
    uvec2 span;      // the range's cells along x and y
    uint key_base;   // the key of leaf cell (0, 0, 0): the top cell's first leaf cell minus its
                     // block's origin, modulo 2^32
    uvec2 dims;      // the block's cells along x, and in one layer
    uint t;
    uint first;      // the reference's first pair
};

// Reference j's set-up and its pair count (0 for the slots past this build's references).
uint setup_ref(uint j, out RefSetup r) {
    r.q0 = r.q1 = r.q2 = vec3(0.0);
    r.pad = 0.0;
    r.lo = ivec3(0);
    r.span = uvec2(1u);
    r.key_base = 0u;
    r.dims = uvec2(1u);
    r.t = 0u;
    r.first = 0u;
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

// The largest lane whose first pair (`starts`, exclusive sums over the lanes) is at most `item`:
// a search over the lanes, every lane taking the same number of steps.
uint owner_lane(uint starts, uint item) {
    uint lo = 0u;
    for (uint w = gl_SubgroupSize >> 1u; w > 0u; w >>= 1u) {
        uint s = subgroupShuffle(starts, lo + w);
        if (s <= item) lo += w;
    }
    return lo;
}

void main() {
    uint j = linear_group_id() * gl_WorkGroupSize.x + lane_rank();
    uint kept = 0u;
    // A candidate total past 32 bits cannot fit any capacity: the host sees it and builds again.
    uint total = l2.totals.w != 0u ? 0u : l2.totals.z;
    if (total > 0u) {
        RefSetup r;
        uint n = setup_ref(j, r);
        uint starts = subgroupExclusiveAdd(n);
        uint pairs = subgroupAdd(n);
        for (uint base = 0u; base < pairs; base += gl_SubgroupSize) {
            uint item = base + gl_SubgroupInvocationID;
            uint o = owner_lane(starts, item);
            uint rank = item - subgroupShuffle(starts, o);
            vec3 q0 = subgroupShuffle(r.q0, o);
            vec3 q1 = subgroupShuffle(r.q1, o);
            vec3 q2 = subgroupShuffle(r.q2, o);
            float pad = subgroupShuffle(r.pad, o);
            ivec3 lo = subgroupShuffle(r.lo, o);
            uvec2 span = subgroupShuffle(r.span, o);
            uint key_base = subgroupShuffle(r.key_base, o);
            uvec2 dims = subgroupShuffle(r.dims, o);
            uint t = subgroupShuffle(r.t, o);
            uint i = subgroupShuffle(r.first, o) + rank;
            bool touches = false;
            if (item < pairs && i < pc.refs) {
                ivec3 l = lo + ivec3(rank % span.x, (rank / span.x) % span.y, rank / (span.x * span.y));
                touches = triangle_overlaps_cell(q0, q1, q2, l, pad);
                uvec3 u = uvec3(l);
                keys[i] = touches ? key_base + u.z * dims.y + u.y * dims.x + u.x : 0xffffffffu;
                vals[i] = t;
                kept += touches ? 1u : 0u;
            }
            count_tiles(touches, i);
        }
    }
    // A rebuild's slots past this build's candidate pairs (the buffers have an earlier build's
    // size) get the key ~0 too.
    uint stride = gl_NumWorkGroups.x * gl_NumWorkGroups.y * gl_WorkGroupSize.x;
    for (uint i = total + j; i < pc.refs; i += stride) {
        keys[i] = 0xffffffffu;
        vals[i] = 0xffffffffu;
    }
    // The kept pairs are counted with one atomic per reduction scope (a workgroup holds far
    // fewer than 2^32 pairs).
    kept = scope_add(kept);
    if (scope_leader() && kept > 0u) atomicAdd(l2.kept.x, kept);
}
