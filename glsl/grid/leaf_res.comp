#version 460
// Two-level stage 1: each top cell's leaf resolution from its reference count, and its number of
// leaf cells (scanned afterwards into each top cell's first leaf cell). The total is accumulated
// exactly in 64 bits, so the host can size the leaf cells and refuse an overflowing build.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "leaf.glsl"
#include "addr.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push { uvec2 top_ranges; uvec2 leaf_res; uvec2 counts; uint cells; } pc;
#define top_ranges RoU32s(pc.top_ranges).v
#define leaf_res U32s(pc.leaf_res).v
#define counts U32s(pc.counts).v

void add_total(uint v) {
    uint old = atomicAdd(l2.totals.x, v);
    if (old + v < old) atomicAdd(l2.totals.y, 1u);
}

void main() {
    uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u;
    if (c < pc.cells) {
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        uint packed = leaf_resolution(g, refs, l2.density.x);
        uvec3 r = unpack_leaf_res(packed);
        n = r.x * r.y * r.z;
        leaf_res[c] = packed;
        counts[c] = n;
    }
    // Each top cell has at most 255^3 < 2^24 leaf cells, so a subgroup's sum cannot wrap.
    uint sum = subgroupAdd(n);
    if (subgroupElect() && sum > 0u) add_total(sum);
}
