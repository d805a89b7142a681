#version 460
// Two-level stage 2: each top cell's two candidate leaf blocks (grid/leaf.glsl): the fine one from
// its reference count and the extent of its content, and the coarse one of the cube rule over the
// whole cell. The leaf-choice stage keeps one of them.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "leaf.glsl"
#include "addr.glsl"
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
#define lo_bits RoU32s(pc.lo).v
#define hi_bits RoU32s(pc.hi).v
// Top cell c's block as its 8 words in the blocks array at `dst`.
void store(uvec2 dst, uint c, LeafBlock k) {
    U32s words = U32s(dst);
    uvec4 w0 = block_word0(k);
    uvec4 w1 = block_word1(k);
    for (uint j = 0u; j < 4u; ++j) {
        words.v[8u * c + j] = w0[j];
        words.v[8u * c + 4u + j] = w1[j];
    }
}

void main() {
    uint c = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (c < pc.cells) {
        uint refs = top_ranges[2u * c + 1u] - top_ranges[2u * c];
        vec3 umin = vec3(0.0), umax = vec3(0.0);
        if (refs > 0u) {
            for (int a = 0; a < 3; ++a) {
                umin[a] = ordered_to_float(lo_bits[3u * c + uint(a)]);
                umax[a] = ordered_to_float(hi_bits[3u * c + uint(a)]);
            }
        }
        store(pc.blocks, c, leaf_block(g, refs, l2.density.x, umin, umax));
        store(pc.alt, c, coarse_block(g, refs, l2.density.x, umin, umax));
    }
}
