#version 460
// Two-level stage 2: for each top-level reference (top cell, triangle), the number of the top
// cell's leaf cells the triangle is inserted into; the exact 64-bit total goes to the parameters.
#include "common.glsl"
layout(local_size_x_id = 0) in;
// 1: the probe pass, which adds each reference's count to its top cell's candidate total (64 bits,
// 2 words per cell) instead of writing it.
layout(constant_id = 7) const uint PROBE = 0;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 top_keys;  // sorted top-level references: top cell ids ...
    uvec2 top_vals;  // ... and their triangles
    uvec2 blocks;
    uvec2 counts;
    uvec2 candidates;
    uint refs;
} pc;
#include "scene.glsl"
#define top_keys RoU32s(pc.top_keys).v
#define top_vals RoU32s(pc.top_vals).v
#define counts U32s(pc.counts).v

void add_total(uint v) {
    uint old = atomicAdd(l2.totals.z, v);
    if (old + v < old) atomicAdd(l2.totals.w, 1u);
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u;
    if (i < pc.refs) {
        GridParams p = g;
        uint cell = top_keys[i];
        vec3 a, b, c;
        load_triangle(top_vals[i], a, b, c);
        ivec3 lo, hi;
        leaf_cell_range(p, top_cell_coord(p, cell), load_block(pc.blocks, cell), min(a, min(b, c)), max(a, max(b, c)), lo, hi);
        uvec3 span = uvec3(hi - lo + 1);
        n = span.x * span.y * span.z;
        if (PROBE != 0u) {
            U32s cand = U32s(pc.candidates);
            uint old = atomicAdd(cand.v[2u * cell], n);
            if (old + n < old) atomicAdd(cand.v[2u * cell + 1u], 1u);
            return;
        }
        counts[i] = n;
    }
    // One atomic per subgroup when the subgroup's sum cannot wrap, else one per invocation.
    if (subgroupMax(n) <= 0xffffffffu / gl_SubgroupSize) {
        uint sum = subgroupAdd(n);
        if (subgroupElect() && sum > 0u) add_total(sum);
    } else if (n > 0u) {
        add_total(n);
    }
}
