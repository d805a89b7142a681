#version 460
// Two-level stage 4: each top cell takes the finest step of its ladder (grid/leaf.glsl) whose
// candidate pairs (counted by the probe pass) are within the limit of keep_fine and whose
// resolution is not below the coarse block's; failing that, the coarse block. Then its number of
// leaf cells (scanned afterwards into each top cell's first leaf
// cell). The total is accumulated exactly in 64 bits, so the host can size the leaf cells and
// refuse an overflowing build.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 top_ranges;
    uvec2 candidates; // 2 words per top cell and ladder step (low, high)
    uvec2 blocks;
    uvec2 alt;
    uvec2 counts;
    uvec2 lo; // content extents
    uvec2 hi;
    uint cells;
} pc;
#define top_ranges RoU32s(pc.top_ranges).v
#define candidates RoU32s(pc.candidates).v
#define counts U32s(pc.counts).v

void add_total(uint v) {
    uint old = atomicAdd(l2.totals.x, v);
    if (old + v < old) atomicAdd(l2.totals.y, 1u);
}
#define WG_TOTAL add_total
#include "prims/wg_reduce.glsl"

void main() {
    uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u;
    uvec3 dims = uvec3(0u);
    if (c < pc.cells) {
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        LeafBlock k = load_block(pc.blocks, c);
        if (refs > 0u) {
            LeafBlock coarse = load_block(pc.alt, c);
            vec3 umin, umax;
            load_extent(pc.lo, pc.hi, c, umin, umax);
            bool chosen = false;
            uint steps = climbs_ladder(refs, l2.density.x, coarse) ? LADDER : 1u;
            for (uint j = 0u; j < steps && !chosen; ++j) {
                LeafBlock s = ladder_block(g, k, j, umin, umax);
                if (longest(s.res) < longest(coarse.res)) break;
                uint w = 2u * (LADDER * c + j);
                if (keep_fine(refs, l2.density.x, uvec2(candidates[w], candidates[w + 1u]))) {
                    k = s;
                    chosen = true;
                }
            }
            if (!chosen) k = coarse;
            store_block(pc.blocks, c, k);
        }
        n = k.dims.x * k.dims.y * k.dims.z;
        counts[c] = n;
        dims = n > 0u ? k.dims : uvec3(0u);
    }
    // The largest block extent per axis (it sets the irregular grid's merge rounds).
    uvec3 m = scope_max(uvec4(dims, 0u)).xyz;
    if (scope_leader() && m.x > 0u) {
        atomicMax(l2.max_dims.x, m.x);
        atomicMax(l2.max_dims.y, m.y);
        atomicMax(l2.max_dims.z, m.z);
    }
    scope_fold_total(n);
}
