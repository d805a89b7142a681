#version 460
// Prefix sum, last pass: adds each block's scanned offset to its elements.
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 2) const uint ITEMS = 4;
#include "addr.glsl"
layout(std430, binding = 0) readonly buffer BlockSums { uint block_offsets[]; };
layout(push_constant) uniform Push { uvec2 data; uint n; } pc;
#define data U32s(pc.data).v

void main() {
    uint block = linear_group_id();
    if (block * gl_WorkGroupSize.x * ITEMS >= pc.n) return;
    uint off = block_offsets[block];
    uint base = block * gl_WorkGroupSize.x * ITEMS;
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
        if (idx < pc.n) {
            data[idx] += off;
        }
    }
}
