#version 460
// Prefix sum, first pass: each workgroup scans its block of ITEMS * workgroup-size elements in place
// (exclusive) and writes the block's total to `block_sums`. The host scans `block_sums` recursively
// the same way and adds the results back with add_offsets.comp (reduce-then-scan over several
// dispatches: no workgroup ever waits on another).
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 2) const uint ITEMS = 4;
#include "wg_scan.glsl"
#include "addr.glsl"
layout(std430, binding = 0) writeonly buffer BlockSums { uint block_sums[]; };
layout(push_constant) uniform Push { uvec2 data; uint n; } pc;
#define data U32s(pc.data).v

void main() {
    uint block = linear_group_id();
    // Surplus groups of a 2D launch's last row own no block (and no block sum to write).
    if (block * gl_WorkGroupSize.x * ITEMS >= pc.n) return;
    uint base = (block * gl_WorkGroupSize.x + lane_rank()) * ITEMS;
    uint vals[ITEMS];
    uint sum = 0u;
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i;
        vals[i] = idx < pc.n ? data[idx] : 0u;
        sum += vals[i];
    }
    uint total;
    uint prefix = wg_exclusive_add(sum, total);
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i;
        if (idx < pc.n) {
            data[idx] = prefix;
        }
        prefix += vals[i];
    }
    if (gl_LocalInvocationIndex == 0u) {
        block_sums[block] = total;
    }
}
