#version 460
// Two-level stage 2: each top cell's two candidate leaf blocks (grid/leaf.glsl): the fine one from
// its reference count and the extent of its content, and the coarse one of the cube rule over the
// whole cell. The leaf-choice stage keeps one of them.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 top_ranges;
    uvec2 lo;
    uvec2 hi;
    uvec2 blocks;
    uvec2 alt;
    uint cells;
} pc;
#define top_ranges RoU32s(pc.top_ranges).v

void main() {
    uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (c < pc.cells) {
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        vec3 umin = vec3(0.0), umax = vec3(0.0);
        if (refs > 0u) {
            load_extent(pc.lo, pc.hi, c, umin, umax);
        }
        LeafBlock fine = leaf_block(g, refs, l2.density.x, umin, umax);
        store_block(pc.blocks, c, fine);
        // The references of levels that would walk in their cell's frame (see cell_frames_on).
        if (refs > 0u && leaf_cell_frame(g, fine.res)) atomicAdd(l2.kept.y, refs);
        store_block(pc.alt, c, coarse_block(g, refs, l2.density.x, umin, umax));
    }
}
