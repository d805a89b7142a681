#version 460
// Prefix sum, last pass: adds each block's offset to its elements. SUM_BLOCKS = 0: the offset is
// the block's entry of the scanned block sums. SUM_BLOCKS = 1 (inputs of few blocks): the block
// sums are not scanned; each workgroup adds up the sums of the blocks before its own, which saves
// the dispatch (and barrier) of scanning them.
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 2) const uint ITEMS = 4;
layout(constant_id = 3) const uint SUM_BLOCKS = 0;
#include "wg_scan.glsl"
#include "addr.glsl"
layout(std430, binding = 0) readonly buffer BlockSums { uint block_offsets[]; };
layout(push_constant) uniform Push { uvec2 data; uint n; } pc;
#define data U32s(pc.data).v

void main() {
    uint block = linear_group_id();
    if (block * gl_WorkGroupSize.x * ITEMS >= pc.n) return;
    uint off;
    if (SUM_BLOCKS != 0u) {
        uint sum = 0u;
        for (uint b = gl_LocalInvocationIndex; b < block; b += gl_WorkGroupSize.x) {
            sum += block_offsets[b];
        }
        uint total;
        wg_exclusive_add(sum, total);
        off = total;
    } else {
        off = block_offsets[block];
    }
    uint base = block * gl_WorkGroupSize.x * ITEMS;
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
        if (idx < pc.n) {
            data[idx] += off;
        }
    }
}
