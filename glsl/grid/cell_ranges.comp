#version 460
// Stage 6: [start, end) of every cell's run in the sorted pairs. The cell buffer is cleared to
// empty ranges before this runs; only cells with at least one reference are written.
// Where `copy` is set (the two-level grid's leaf level), the first `copy` sorted values, the kept
// references, are also copied into the structure's reference buffer, which is sized exactly: one
// pass over the sorted pairs instead of a second one for the copy.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(std430, binding = 0) buffer Cells { uvec2 cells[]; };
layout(push_constant) uniform Push {
    uvec2 keys;
    uvec2 vals;
    uvec2 dst;
    uint n;
    uint cells;
    uint copy;
    uint pad;
    uvec2 base; // zero, or the address of a word added to every range and copy position (a level
                // whose references follow others' in one buffer, as many as the device counted)
} pc;
#define keys RoU32s(pc.keys).v

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.n) {
        return;
    }
    uint base = all(equal(pc.base, uvec2(0u))) ? 0u : RoU32s(pc.base).v[0];
    if (i < pc.copy) {
        U32s(pc.dst).v[base + i] = RoU32s(pc.vals).v[i];
    }
    uint key = keys[i];
    // Keys at or past the cell count mark dropped pairs (sorted after every real cell).
    if (key >= pc.cells) {
        return;
    }
    if (i == 0u || keys[i - 1u] != key) {
        cells[key].x = base + i;
    }
    if (i == pc.n - 1u || keys[i + 1u] != key) {
        cells[key].y = base + i + 1u;
    }
}
