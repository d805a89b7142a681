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
#define WG_TOTAL add_total
#include "prims/wg_reduce.glsl"

// Adds the 64-bit value (lo, hi) to the candidate total at words w, w + 1.
void add_candidates(uint w, uint lo, uint hi) {
    U32s cand = U32s(pc.candidates);
    uint old = atomicAdd(cand.v[w], lo);
    uint carry = old + lo < old ? 1u : 0u;
    if (hi + carry > 0u) atomicAdd(cand.v[w + 1u], hi + carry);
}

// The probe: each reference's leaf-cell count in every step of its top cell's ladder, summed per
// top cell and step. The references are sorted by top cell, so a subgroup holds few cells: each
// cell's sum is formed in the subgroup and added with one atomic, instead of one per reference
// (Conference's fullest top cells hold tens of thousands of references, whose atomics on one
// address would queue behind each other). At most one round per distinct cell in the subgroup.
void probe(uint i) {
    GridParams p = g;
    bool valid = i < pc.refs && top_keys[i] < p.res.w;
    uint cell = valid ? top_keys[i] : 0xffffffffu;
    uint steps = 0u;
    LeafBlock k;
    vec3 umin, umax, tlo, thi;
    uvec3 coord;
    if (valid) {
        vec3 a, b, c;
        load_triangle(top_vals[i], a, b, c);
        tlo = min(a, min(b, c));
        thi = max(a, max(b, c));
        coord = top_cell_coord(p, cell);
        k = load_block(pc.blocks, cell);
        load_extent(pc.lo, pc.hi, cell, umin, umax);
        RoU32s ranges = RoU32s(pc.top_ranges);
        uint n_cell = ranges.v[2u * cell + 1u] - ranges.v[2u * cell];
        // Steps past the fine block only where the choice may take them.
        steps = climbs_ladder(n_cell, l2.density.x, load_block(pc.alt, cell)) ? LADDER : 1u;
    }
    for (uint j = 0u; j < LADDER; ++j) {
        uint m = 0u;
        if (j < steps) {
            ivec3 lo, hi;
            leaf_cell_range(p, cell_frames_on(p, l2.kept.y), coord, ladder_block(p, k, j, umin, umax), tlo, thi, lo, hi);
            uvec3 span = uvec3(hi - lo + 1);
            m = span.x * span.y * span.z;
        }
        bool pending = m > 0u;
        for (uint round = 0u; round < gl_SubgroupSize && subgroupAny(pending); ++round) {
            uint leader = subgroupMin(pending ? cell : 0xffffffffu);
            bool mine = pending && cell == leader;
            // The sum in 64 bits from two 16-bit halves, each of whose sums fits 32 bits.
            uint lo16 = subgroupAdd(mine ? m & 0xffffu : 0u);
            uint hi16 = subgroupAdd(mine ? m >> 16 : 0u);
            uint low = hi16 << 16;
            uint sum_lo = low + lo16;
            uint sum_hi = (hi16 >> 16) + (sum_lo < low ? 1u : 0u);
            if (subgroupElect()) add_candidates(2u * (LADDER * leader + j), sum_lo, sum_hi);
            pending = pending && !mine;
        }
    }
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (PROBE != 0u) {
        probe(i);
        return;
    }
    uint n = 0u;
    GridParams p = g;
    // Slots of a rebuild past this build's top references hold the key ~0: they count nothing.
    if (i < pc.refs && top_keys[i] >= p.res.w) {
        counts[i] = 0u;
    } else if (i < pc.refs) {
        uint cell = top_keys[i];
        vec3 a, b, c;
        load_triangle(top_vals[i], a, b, c);
        ivec3 lo, hi;
        vec3 tlo = min(a, min(b, c)), thi = max(a, max(b, c));
        uvec3 coord = top_cell_coord(p, cell);
        LeafBlock k = load_block(pc.blocks, cell);
        leaf_cell_range(p, cell_frames_on(p, l2.kept.y), coord, k, tlo, thi, lo, hi);
        uvec3 span = uvec3(hi - lo + 1);
        n = span.x * span.y * span.z;
        counts[i] = n;
    }
    scope_fold_total(n);
}
