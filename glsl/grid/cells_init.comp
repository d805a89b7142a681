#version 460
// Irregular stage 1: every leaf cell of the two-level grid becomes a cell of its own (box one leaf
// cell, its triangles where the two-level grid keeps them), linked to itself in the first cell
// buffer and stuck along the axes where its block is one leaf cell across.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 cells;  // MCell per leaf cell (written)
    uvec2 links;  // per leaf cell: its own slot (written)
    uint slots;   // leaf cells
    uint tops;    // top cells
} pc;
// No references are read here (cell_ref is unused); the macros only complete the include.
#define REFS0 RoU32s(pc.cells).v
#define REFSP RoU32s(pc.cells).v
#include "irregular.glsl"
layout(buffer_reference, std430, buffer_reference_align = 8) readonly restrict buffer RoUVec2s { uvec2 v[]; };
#define leaf_begin RoU32s(l2.leaf_begin).v

void main() {
    uint s = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (s >= pc.slots) return;
    // The top cell holding slot s: the last one whose first leaf cell is at most s (an empty
    // cell starts where the next one does, so the last such cell is the one containing s).
    uint lo = 0u, hi = pc.tops - 1u;
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        if (leaf_begin[mid] <= s) lo = mid; else hi = mid - 1u;
    }
    LeafBlock k = load_block(l2.blocks, lo);
    uint local = s - leaf_begin[lo];
    uvec3 d = k.dims;
    uvec3 l = k.lmin + uvec3(local % d.x, (local / d.x) % d.y, local / (d.x * d.y));
    uvec2 r = RoUVec2s(l2.leaf_cells).v[s];
    MCell c;
    for (int a = 0; a < 3; ++a) c.box[a] = l[a] | ((l[a] + 1u) << 16);
    c.top = lo;
    c.begin = r.x;
    c.count = r.y - r.x;
    c.arena = 0u;
    c.pad = 0u;
    MCells(pc.cells).v[s] = c;
    U32s(pc.links).v[s] = s | flat_axes(d);
}
