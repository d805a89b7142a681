#version 460
// Stage 1: the scene's bounding box, reduced over all triangle vertices, then the grid resolution.
// Each workgroup reduces its triangles through subgroup and shared memory and writes its box to its
// slot of `partials`; the last workgroup to finish (one counter atomic per workgroup) reduces those
// boxes and derives the resolution, so the stage needs no host round trip. (Six min/max atomics
// per workgroup on the parameter block queued on its one cache line: 21 us of Conference's 0.21 ms
// uniform build on the H100.)
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "resolution.glsl"
layout(std430, binding = 0) coherent buffer Params { GridParams g; };
// Each workgroup's box: minimum and maximum (xyz) in the order-preserving encoding
// (float_to_ordered, which orders -0 before +0 as the CPU build does), two uvec4 per workgroup.
layout(std430, binding = 1) coherent buffer Partials { uvec4 partials[]; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uint tris;
    float density;
    uint max_cells;
    uint num_groups;
} pc;
#include "scene.glsl"

shared uvec3 sg_min[MAX_SUBGROUPS];
shared uvec3 sg_max[MAX_SUBGROUPS];
shared bool is_last;

// The workgroup's box from each invocation's; the result in invocation 0's lo, hi. Called in
// uniform control flow by the whole workgroup.
void reduce_box(inout uvec3 lo, inout uvec3 hi) {
    lo = subgroupMin(lo);
    hi = subgroupMax(hi);
    if (subgroupElect()) {
        sg_min[gl_SubgroupID] = lo;
        sg_max[gl_SubgroupID] = hi;
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u) {
        for (uint s = 0u; s < gl_NumSubgroups; ++s) {
            lo = min(lo, sg_min[s]);
            hi = max(hi, sg_max[s]);
        }
    }
    barrier();
}

void main() {
    uint group = linear_group_id();
    vec3 lo = vec3(uintBitsToFloat(0x7f800000u));
    vec3 hi = -lo;
    uint stride = pc.num_groups * gl_WorkGroupSize.x;
    for (uint t = group * gl_WorkGroupSize.x + gl_LocalInvocationIndex; t < pc.tris; t += stride) {
        vec3 a, b, c;
        load_triangle(t, a, b, c);
        lo = min(lo, min(a, min(b, c)));
        hi = max(hi, max(a, max(b, c)));
    }
    uvec3 lo_u = uvec3(float_to_ordered(lo.x), float_to_ordered(lo.y), float_to_ordered(lo.z));
    uvec3 hi_u = uvec3(float_to_ordered(hi.x), float_to_ordered(hi.y), float_to_ordered(hi.z));
    reduce_box(lo_u, hi_u);
    if (gl_LocalInvocationIndex == 0u) {
        partials[2u * group] = uvec4(lo_u, 0u);
        partials[2u * group + 1u] = uvec4(hi_u, 0u);
        memoryBarrierBuffer();
        is_last = atomicAdd(g.info.z, 1u) == pc.num_groups - 1u;
    }
    barrier();
    if (!is_last) {
        return;
    }
    // The last workgroup: every other workgroup's box is written.
    memoryBarrierBuffer();
    lo_u = uvec3(0xffffffffu);
    hi_u = uvec3(0u);
    for (uint k = gl_LocalInvocationIndex; k < pc.num_groups; k += gl_WorkGroupSize.x) {
        lo_u = min(lo_u, partials[2u * k].xyz);
        hi_u = max(hi_u, partials[2u * k + 1u].xyz);
    }
    reduce_box(lo_u, hi_u);
    if (gl_LocalInvocationIndex != 0u) {
        return;
    }
    g.bmin_bits = uvec4(lo_u, g.bmin_bits.w);
    g.bmax_bits = uvec4(hi_u, g.bmax_bits.w);
    vec3 bmin, bmax;
    for (int a = 0; a < 3; ++a) {
        bmin[a] = ordered_to_float(lo_u[a]);
        bmax[a] = ordered_to_float(hi_u[a]);
    }
    precise vec3 ext = bmax - bmin;
    bool clamped;
    uvec3 n = grid_resolution(ext, pc.tris, pc.density, pc.max_cells, clamped);
    vec3 nf = vec3(n);
    vec3 cell = vec3(0.0);
    vec3 inv = vec3(0.0);
    for (int a = 0; a < 3; ++a) {
        if (ext[a] > 0.0) {
            cell[a] = ext[a] / nf[a];
            inv[a] = nf[a] / ext[a];
        }
    }
    // Insertion pad in cell units: a fixed 1e-4 plus the float spacing of the largest coordinate
    // measured in cells, so it grows for scenes far from the origin.
    float mag = max(max(abs(bmin.x), abs(bmin.y)), max(max(abs(bmin.z), abs(bmax.x)), max(abs(bmax.y), abs(bmax.z))));
    float inv_max = max(inv.x, max(inv.y, inv.z));
    float pad = 1e-4 + 16.0 * 1.1920929e-7 * mag * inv_max;
    g.bmin = vec4(bmin, pad);
    g.bmax = vec4(bmax, mag);
    g.cell = vec4(cell, 0.0);
    g.inv_cell = vec4(inv, 0.0);
    g.res = uvec4(n, n.x * n.y * n.z);
    g.info.x = clamped ? 1u : 0u;
    g.info.y = pc.tris;
}
