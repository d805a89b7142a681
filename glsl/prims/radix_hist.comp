#version 460
// Radix sort, pass part 1: per-tile digit histogram.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#define hist U32s(pc.hist).v
#define keys RoU32s(pc.keys_in).v

shared uint counts[RADIX];

void main() {
    uint block = linear_group_id();
    // A 2D launch (more tiles than one dispatch row holds) has surplus groups in its last row;
    // they must not write past this pass's histogram (into the next digit's counts).
    if (block >= pc.num_blocks) return;
    // RADIX counters, whatever the workgroup size.
    for (uint d = gl_LocalInvocationIndex; d < RADIX; d += gl_WorkGroupSize.x) {
        counts[d] = 0u;
    }
    barrier();
    uint i = block * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i < pc.n) {
        atomicAdd(counts[digit_of(keys[i])], 1u);
    }
    barrier();
    for (uint d = gl_LocalInvocationIndex; d < RADIX; d += gl_WorkGroupSize.x) {
        hist[d * pc.num_blocks + block] = counts[d];
    }
}
