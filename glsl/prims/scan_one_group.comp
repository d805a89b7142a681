#version 460
// Prefix sum of a short input (at most ITEMS elements per invocation) in one workgroup and one
// dispatch: each invocation scans a run of consecutive elements, runs in lane_rank() order. Where
// the input spans a few blocks of scan_local.comp, this saves the second dispatch (add_offsets
// after a barrier), which for such inputs costs more than the sums.
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 2) const uint ITEMS = 16;
#include "wg_scan.glsl"
#include "addr.glsl"
layout(push_constant) uniform Push { uvec2 data; uint n; } pc;
#define data U32s(pc.data).v

void main() {
    // The host launches one workgroup, for n of at most ITEMS per invocation.
    uint run = (pc.n + gl_WorkGroupSize.x - 1u) / gl_WorkGroupSize.x;
    uint base = lane_rank() * run;
    uint vals[ITEMS];
    uint sum = 0u;
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i;
        vals[i] = i < run && idx < pc.n ? data[idx] : 0u;
        sum += vals[i];
    }
    uint total;
    uint prefix = wg_exclusive_add(sum, total);
    for (uint i = 0u; i < ITEMS; ++i) {
        uint idx = base + i;
        if (i < run && idx < pc.n) data[idx] = prefix;
        prefix += vals[i];
    }
}
