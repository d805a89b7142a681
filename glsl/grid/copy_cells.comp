#version 460
// Last irregular stage where traversal reads a copy of each leaf cell's cell (--cell-copies):
// slot i gets the five words of cell map[i] (its range, or its sub-grid, and its expanded box), so
// that a walk's step reads them in one round of loads, where through the map it takes two
// dependent rounds (the cell id, then the cell).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(push_constant) uniform Push {
    uvec2 map;       // per slot: its cell's id
    uvec2 cells;     // the compacted cells, five words each
    uvec2 out_cells; // per slot: its cell's five words (written)
    uint slots;
    uint cell_count;
} pc;

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.slots) return;
    uint id = RoU32s(pc.map).v[i];
    // A rebuild whose cells outgrew the earlier build's buffer is built again (the host sees the
    // larger total): a slot of a cell past the buffer is not copied.
    if (id >= pc.cell_count) return;
    U32s dst = U32s(pc.out_cells);
    for (uint k = 0u; k < 5u; ++k) dst.v[5u * i + k] = RoU32s(pc.cells).v[5u * id + k];
}
