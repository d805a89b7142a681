#version 460
// Irregular stage: which live cells get a sub-grid (sub_log2 in grid/irregular.glsl), after the
// owners pass and before the scans that place the cells' references. A cell with a sub-grid
// keeps no list of its own: its reference count goes to the sub-grid's (the scan of which numbers
// the sub-grid stages' work), and its sub-cells are counted for the scan that numbers them.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 cells;     // MCell per slot (the first cell buffer, after the owners pass)
    uvec2 live;      // per slot: 1 for a live cell
    uvec2 counts;    // per slot: its live cell's reference count (set to 0 for a sub-grid's cell)
    uvec2 sub_cells; // per slot: its sub-grid's sub-cells (written)
    uvec2 sub_refs;  // per slot: its sub-grid's references (written)
    uvec2 counter;   // merge counters: word 0 += sub-grid references, word 2 -= them, word 3 += sub-cells
    uint slots;
    uint sub_min;
    float sub_density;
    uint pad;
} pc;
// This stage reads no lists.
#define REFS0 RoU32s(pc.cells).v
#define REFSP RoU32s(pc.cells).v
#include "irregular.glsl"
#include "prims/wg_reduce.glsl"

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint n = 0u, cells = 0u;
    if (i < pc.slots) {
        if (RoU32s(pc.live).v[i] != 0u) {
            MCell c = MCells(pc.cells).v[i];
            uint l = sub_log2(box_lo(c), box_hi(c), c.count, pc.sub_min, pc.sub_density);
            if (l > 0u) {
                n = c.count;
                cells = 1u << (3u * l);
                U32s(pc.counts).v[i] = 0u;
            }
        }
        U32s(pc.sub_cells).v[i] = cells;
        U32s(pc.sub_refs).v[i] = n;
    }
    // One atomic per reduction scope; a scope's sums fit 32 bits (at most 2^12 sub-cells a cell).
    uint sum_refs = scope_add(n);
    uint sum_cells = scope_add(cells);
    if (scope_leader()) {
        U32s counters = U32s(pc.counter);
        if (sum_refs > 0u) {
            atomicAdd(counters.v[0], sum_refs);
            atomicAdd(counters.v[2], 0u - sum_refs);
        }
        if (sum_cells > 0u) atomicAdd(counters.v[3], sum_cells);
    }
}
