#version 460
// Two-level stage 1: the extent of each top cell's content, in cell units: the union of its
// references' padded triangle boxes, clipped to the cell, folded with ordered-uint atomics.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 top_keys;
    uvec2 top_vals;
    uvec2 lo;       // 3 per top cell, cleared to the largest encoding
    uvec2 hi;       // 3 per top cell, cleared to 0
    uint refs;
} pc;
#include "scene.glsl"
#define top_keys RoU32s(pc.top_keys).v
#define top_vals RoU32s(pc.top_vals).v
#define lo_bits U32s(pc.lo).v
#define hi_bits U32s(pc.hi).v

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.refs) return;
    GridParams p = g;
    uint cell = top_keys[i];
    // A rebuild's slots past this build's top references (key ~0).
    if (cell >= p.res.w) return;
    vec3 a, b, c;
    load_triangle(top_vals[i], a, b, c);
    vec3 ulo, uhi;
    cell_units_box(p, top_cell_lo(p, top_cell_coord(p, cell)), min(a, min(b, c)), max(a, max(b, c)), ulo, uhi);
    for (int k = 0; k < 3; ++k) {
        atomicMin(lo_bits[3u * cell + uint(k)], float_to_ordered(ulo[k]));
        atomicMax(hi_bits[3u * cell + uint(k)], float_to_ordered(uhi[k]));
    }
}
