#version 460
// Two-level stage 2: for each top-level reference (top cell, triangle), the number of the top
// cell's leaf cells the triangle is inserted into; the exact 64-bit total goes to the parameters.
#include "common.glsl"
layout(local_size_x_id = 0) in;
// 1: the probe pass, which adds each reference's count in each block of the ladder (leaf.glsl) to
// its top cell's candidate totals (64 bits, 2 words per cell and step) instead of writing it.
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
    uvec2 lo; // content extents (probe only)
    uvec2 hi;
    uvec2 alt;        // coarse blocks (probe only)
    uvec2 top_ranges; // top cells' reference ranges (probe only)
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
    GridParams p = g;
    // Slots of a rebuild past this build's top references hold the key ~0: they count nothing.
    if (i < pc.refs && top_keys[i] >= p.res.w) {
        if (PROBE == 0u) counts[i] = 0u;
    } else if (i < pc.refs) {
        uint cell = top_keys[i];
        vec3 a, b, c;
        load_triangle(top_vals[i], a, b, c);
        ivec3 lo, hi;
        vec3 tlo = min(a, min(b, c)), thi = max(a, max(b, c));
        uvec3 coord = top_cell_coord(p, cell);
        LeafBlock k = load_block(pc.blocks, cell);
        if (PROBE != 0u) {
            vec3 umin, umax;
            load_extent(pc.lo, pc.hi, cell, umin, umax);
            U32s cand = U32s(pc.candidates);
            RoU32s ranges = RoU32s(pc.top_ranges);
            uint n_cell = ranges.v[2u * cell + 1u] - ranges.v[2u * cell];
            // Steps past the fine block only where the choice may take them.
            uint steps = climbs_ladder(n_cell, l2.density.x, load_block(pc.alt, cell)) ? LADDER : 1u;
            for (uint j = 0u; j < steps; ++j) {
                leaf_cell_range(p, coord, ladder_block(p, k, j, umin, umax), tlo, thi, lo, hi);
                uvec3 span = uvec3(hi - lo + 1);
                uint m = span.x * span.y * span.z;
                uint w = 2u * (LADDER * cell + j);
                uint old = atomicAdd(cand.v[w], m);
                if (old + m < old) atomicAdd(cand.v[w + 1u], 1u);
            }
            return;
        }
        leaf_cell_range(p, coord, k, tlo, thi, lo, hi);
        uvec3 span = uvec3(hi - lo + 1);
        n = span.x * span.y * span.z;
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
