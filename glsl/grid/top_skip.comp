#version 460
// Two-level stage "top skip": every top cell's L-infinity distance, in top cells, to the nearest
// top cell with content (0 for such a cell itself), into word 3 of its leaf block. Three
// separable passes: along x from the occupancy, then along y and along z, each the minimum over
// its axis of max(the previous pass's distance, the offset). A walk in an empty top cell at
// distance d leaves the box of cells within d - 1 of it in one step: they are all empty. Host
// mirror: `grid::two_level::skip`.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 blocks; // 8 words per top cell; pass 0 reads word 0 (the resolution, 0 when empty), pass 2 writes word 3
    uvec2 src;    // the previous pass's distances (passes 1 and 2)
    uvec2 dst;    // this pass's distances (passes 0 and 1)
    uint axis;
    uint cells;   // top cells the buffers hold (a rebuild's may be more than the grid has)
} pc;
// The distance of a grid without content, and the most any distance is.
const uint SKIP_CAP = 65535u;

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uvec3 res = g.res.xyz;
    if (i >= pc.cells || i >= res.x * res.y * res.z) {
        return;
    }
    uvec3 c = uvec3(i % res.x, (i / res.x) % res.y, i / (res.x * res.y));
    uint a = pc.axis;
    uint stride = a == 0u ? 1u : (a == 1u ? res.x : res.x * res.y);
    uint first = i - c[a] * stride;
    uint best = SKIP_CAP;
    for (uint j = 0u; j < res[a]; ++j) {
        uint at = first + j * stride;
        uint v = a == 0u ? (RoU32s(pc.blocks).v[8u * at] != 0u ? 0u : SKIP_CAP) : RoU32s(pc.src).v[at];
        uint off = j > c[a] ? j - c[a] : c[a] - j;
        best = min(best, max(v, off));
    }
    if (a == 2u) {
        U32s(pc.blocks).v[8u * i + 3u] = best;
    } else {
        U32s(pc.dst).v[i] = best;
    }
}
