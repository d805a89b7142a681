#version 460
// Stage 4: for each triangle, one (cell id, triangle id) pair per overlapped cell, written at the
// triangle's offset from the prefix sum into buffers sized exactly to the total.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "scene.glsl"
#include "cells.glsl"
layout(std430, binding = 2) readonly buffer Params { GridParams g; };
layout(std430, binding = 3) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 4) writeonly buffer Keys { uint keys[]; };
layout(std430, binding = 5) writeonly buffer Vals { uint vals[]; };
layout(push_constant) uniform Push { uint tris; } pc;

void main() {
    uint t = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (t >= pc.tris) {
        return;
    }
    GridParams p = g;
    vec3 a, b, c;
    load_triangle(t, a, b, c);
    if (degenerate_triangle(a, b, c)) {
        return;
    }
    ivec3 lo, hi;
    triangle_cell_range(p, a, b, c, lo, hi);
    uint out_i = offsets[t];
    for (int z = lo.z; z <= hi.z; ++z) {
        for (int y = lo.y; y <= hi.y; ++y) {
            uint row = (uint(z) * p.res.y + uint(y)) * p.res.x;
            for (int x = lo.x; x <= hi.x; ++x) {
                keys[out_i] = row + uint(x);
                vals[out_i] = t;
                out_i++;
            }
        }
    }
}
