#version 460
// Stage 6: [start, end) of every cell's run in the sorted pairs. The cell buffer is cleared to
// empty ranges before this runs; only cells with at least one reference are written.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(std430, binding = 0) buffer Cells { uvec2 cells[]; };
layout(push_constant) uniform Push { uvec2 keys; uint n; uint cells; } pc;
#define keys RoU32s(pc.keys).v

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.n) {
        return;
    }
    uint key = keys[i];
    // Keys at or past the cell count mark dropped pairs (sorted after every real cell).
    if (key >= pc.cells) {
        return;
    }
    if (i == 0u || keys[i - 1u] != key) {
        cells[key].x = i;
    }
    if (i == pc.n - 1u || keys[i + 1u] != key) {
        cells[key].y = i + 1u;
    }
}
