#version 460
// Two-level stage 4: each top cell keeps its fine leaf block unless its candidate pairs (counted by
// the probe pass) exceed the limit of grid/leaf.glsl's keep_fine, in which case the coarse block
// replaces it; then its number of leaf cells (scanned afterwards into each top cell's first leaf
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
    uvec2 candidates; // 2 words per top cell (low, high)
    uvec2 blocks;
    uvec2 alt;
    uvec2 counts;
    uint cells;
} pc;
#define top_ranges RoU32s(pc.top_ranges).v
#define candidates RoU32s(pc.candidates).v
#define block_words U32s(pc.blocks).v
#define alt RoU32s(pc.alt).v
#define counts U32s(pc.counts).v

void add_total(uint v) {
    uint old = atomicAdd(l2.totals.x, v);
    if (old + v < old) atomicAdd(l2.totals.y, 1u);
}

void main() {
    uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u;
    uvec3 dims = uvec3(0u);
    if (c < pc.cells) {
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        if (!keep_fine(refs, l2.density.x, uvec2(candidates[2u * c], candidates[2u * c + 1u]))) {
            for (uint j = 0u; j < 8u; ++j) block_words[8u * c + j] = alt[8u * c + j];
        }
        LeafBlock k = load_block(pc.blocks, c);
        n = k.dims.x * k.dims.y * k.dims.z;
        counts[c] = n;
        dims = n > 0u ? k.dims : uvec3(0u);
    }
    // The largest block extent per axis (it sets the irregular grid's merge rounds).
    uvec3 m = uvec3(subgroupMax(dims.x), subgroupMax(dims.y), subgroupMax(dims.z));
    if (subgroupElect() && m.x > 0u) {
        atomicMax(l2.max_dims.x, m.x);
        atomicMax(l2.max_dims.y, m.y);
        atomicMax(l2.max_dims.z, m.z);
    }
    // One atomic per subgroup when the subgroup's sum cannot wrap, else one per invocation.
    if (subgroupMax(n) <= 0xffffffffu / gl_SubgroupSize) {
        uint sum = subgroupAdd(n);
        if (subgroupElect() && sum > 0u) add_total(sum);
    } else if (n > 0u) {
        add_total(n);
    }
}
