#version 460
// Stage 2: for each triangle, the number of cells it overlaps (its padded bounding box in cells).
// The total is accumulated exactly in 64 bits from 32-bit atomics, so the host can refuse a scene
// whose reference count would overflow instead of building a corrupt grid. Where the build keeps
// spanning triangles (g.span.x, their list's capacity, is not 0), each triangle that spans is also
// appended to that list; the spanning pass then takes them out of the cells (grid/spanning.comp).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "cells.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; };
layout(push_constant) uniform Push { uvec2 verts; uvec2 indices; uvec2 counts; uvec2 spanning; uint tris; } pc;
#include "scene.glsl"
#define counts U32s(pc.counts).v

void add_total(uint v) {
    uint old = atomicAdd(g.refs.x, v);
    if (old + v < old) {
        atomicAdd(g.refs.y, 1u);
    }
}
#define WG_TOTAL add_total
#include "prims/wg_reduce.glsl"

void main() {
    uint t = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u;
    if (t < pc.tris) {
        GridParams p = g;
        vec3 a, b, c;
        load_triangle(t, a, b, c);
        ivec3 lo, hi;
        triangle_cell_range(p, a, b, c, lo, hi);
        uvec3 span = uvec3(hi - lo + 1);
        n = degenerate_triangle(a, b, c) ? 0u : span.x * span.y * span.z;
        counts[t] = n;
        if (p.span.x != 0u && n >= spanning_cut(p.res.xyz)) {
            uint k = atomicAdd(g.span.y, 1u);
            if (k < p.span.x) U32s(pc.spanning).v[k] = t;
        }
    }
    uint largest = scope_fold_total(n);
    if (scope_leader() && largest > 0u) atomicMax(g.refs.z, largest);
}
