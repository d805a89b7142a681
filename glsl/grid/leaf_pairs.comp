#version 460
// Two-level stage 3: the (leaf cell id, triangle id) pairs, one invocation per pair as in the top
// level's write-pairs stage: invocation i finds its top-level reference by binary search over the
// scanned leaf counts, then decodes its leaf cell from its rank in the reference's leaf range,
// x fastest. Leaf cell ids are global: the top cell's first leaf cell plus the local id. A pair whose
// triangle does not touch its leaf cell (the triangle-box test, conservative) gets the key "no cell"
// (the leaf cell total), which sorts after every real cell and is dropped: the kept pairs are
// counted, and the host keeps only them.
#include "common.glsl"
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
    uint top_refs;
    uint refs;
} pc;
#include "scene.glsl"
#define top_keys RoU32s(pc.top_keys).v
#define top_vals RoU32s(pc.top_vals).v
#define offsets RoU32s(pc.offsets).v
#define leaf_begin RoU32s(l2.leaf_begin).v
#define keys U32s(pc.keys).v
#define vals U32s(pc.vals).v

#include "prims/wg_reduce.glsl"

// Writes pair i and says whether it was kept.
bool write_pair(uint i) {
    if (i >= pc.refs) return false;
    // A rebuild's slots past this build's candidate pairs (the buffers have an earlier build's
    // size) get the key ~0, which sorts after every leaf cell and after the dropped pairs.
    if (l2.totals.w != 0u || i >= l2.totals.z) {
        keys[i] = 0xffffffffu;
        vals[i] = 0xffffffffu;
        return false;
    }
    uint lo = 0u;
    uint hi = pc.top_refs;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) >> 1u;
        if (offsets[mid] <= i) lo = mid; else hi = mid;
    }
    uint j = lo;
    GridParams p = g;
    uint cell = top_keys[j];
    uint t = top_vals[j];
    vec3 a, b, c;
    load_triangle(t, a, b, c);
    LeafBlock k = load_block(pc.blocks, cell);
    uvec3 r = k.res;
    ivec3 cmin, cmax;
    bool frames = cell_frames_on(p, l2.kept.y);
    leaf_cell_range(p, frames, top_cell_coord(p, cell), k, min(a, min(b, c)), max(a, max(b, c)), cmin, cmax);
    uvec3 span = uvec3(cmax - cmin + 1);
    uint rank = i - offsets[j];
    uvec3 l = uvec3(cmin) + uvec3(rank % span.x, (rank / span.x) % span.y, rank / (span.x * span.y));
    vec3 clo = top_cell_lo(p, top_cell_coord(p, cell));
    bool touches = triangle_overlaps_leaf(p, frames, r, to_leaf_space(p, clo, r, a), to_leaf_space(p, clo, r, b),
                                          to_leaf_space(p, clo, r, c), ivec3(l));
    keys[i] = touches ? leaf_begin[cell] + block_local_id(k, l) : l2.totals.x;
    vals[i] = t;
    return touches;
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    // The kept pairs are counted with one atomic per reduction scope (a workgroup holds far
    // fewer than 2^32 pairs).
    uint kept = scope_add(write_pair(i) ? 1u : 0u);
    if (scope_leader() && kept > 0u) atomicAdd(l2.kept.x, kept);
}
