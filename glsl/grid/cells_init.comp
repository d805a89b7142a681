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

// The first leaf cells of the top cells from the workgroup's first one on, one per invocation.
shared uint window[gl_WorkGroupSize.x];

// The top cell holding slot s, searched among tops [lo, hi]: the last one whose first leaf cell is
// at most s (an empty cell starts where the next one does, so the last such cell is the one
// containing s).
uint top_of(uint s, uint lo, uint hi) {
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        if (leaf_begin[mid] <= s) lo = mid; else hi = mid - 1u;
    }
    return lo;
}

void main() {
    uint wg = gl_WorkGroupSize.x;
    uint lid = gl_LocalInvocationIndex;
    uint s0 = linear_group_id() * wg;
    uint s = s0 + lid;
    // The workgroup's slots are consecutive, so their top cells are consecutive from the first
    // slot's. Every invocation runs the same search for it (the same loads, not one search per
    // slot with its own chain of loads), then the workgroup loads the window of top cells from
    // there, and each slot searches the window in shared memory. A slot past the window's last
    // start (the workgroup's slots span a run of empty top cells) searches the rest. On the H100
    // this took the Dragon's pass at fast-trace from 0.351 to 0.316 ms and Conference's from
    // 0.110 to 0.093; the room's and the teapot's, 0.008-0.009 ms, took 0.0007 ms longer.
    uint t0 = top_of(min(s0, pc.slots - 1u), 0u, pc.tops - 1u);
    uint t = t0 + lid;
    window[lid] = t < pc.tops ? leaf_begin[t] : 0xffffffffu;
    barrier();
    if (s >= pc.slots) return;
    uint lo = 0u, hi = wg - 1u;
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        if (window[mid] <= s) lo = mid; else hi = mid - 1u;
    }
    uint top = t0 + lo;
    uint first = window[lo];
    if (lo == wg - 1u && top < pc.tops - 1u) {
        top = top_of(s, top, pc.tops - 1u);
        first = leaf_begin[top];
    }
    LeafBlock k = load_block(l2.blocks, top);
    uint local = s - first;
    uvec3 l = block_leaf(k, local);
    MCells(pc.cells).v[s] = leaf_as_cell(l, top, RoUVec2s(l2.leaf_cells).v[s]);
    U32s(pc.links).v[s] = s | flat_axes(k.dims);
}
