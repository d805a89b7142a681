#version 460
// Irregular stage "merge owners", after the merge rounds (glsl/grid/merge.comp): each leaf
// cell's owner (the end of its chain of links, marked if empty), each live cell's flag and
// reference count for the scans that number the cells, which live cells get a sub-grid
// (sub_log2 in grid/irregular.glsl) with their sub-cells and references, and the totals. A cell
// with a sub-grid keeps no list of its own: its reference count goes to the sub-grid's (the
// scan of which numbers the sub-grid stages' work). Live cells held in the second cell buffer
// are copied to the first, where the later stages read them. The sub-grid choice was a stage
// of its own, reading back each live cell this pass had just copied, behind a barrier.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 cells0;    // MCell per slot, the two buffers (see LOC)
    uvec2 cells1;
    uvec2 links;     // per slot, the last round's: itself (| LOC) while its cell lives, else its absorber
    uvec2 owner;     // per slot: its owner (written)
    uvec2 counter;   // merge counters: word 0 += sub-grid references, 1 += live cells, 2 += their
                     // listed references, 3 += sub-cells
    uvec2 live;      // per slot: 1 for a live cell (written)
    uvec2 counts;    // per slot: its live cell's listed reference count, 0 with a sub-grid (written)
    uvec2 sub_cells; // per slot: its sub-grid's sub-cells (written)
    uvec2 sub_refs;  // per slot: its sub-grid's references (written)
    uint slots;
    uint rounds;     // the merge rounds run: they bound every chain of links
    uint sub_min;    // IrregularOptions::sub_min
    float sub_density;
} pc;
// This stage reads no lists.
#define REFS0 RoU32s(pc.cells0).v
#define REFSP RoU32s(pc.cells0).v
#include "irregular.glsl"
#include "prims/wg_reduce.glsl"
#define links RoU32s(pc.links).v

MCell cell_at(uint loc, uint i) {
    return MCells(loc == 0u ? pc.cells0 : pc.cells1).v[i];
}

// The totals are made with one atomic per reduction scope (prims/wg_reduce.glsl), so every
// invocation runs to the reduction, the slots past the end doing nothing.
void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    bool live = false;
    uint count = 0u, sub_n = 0u, sub_cells = 0u;
    if (i < pc.slots) {
        uint li = links[i];
        live = (li & SLOT_MASK) == i;
        if (live) {
            MCell c = cell_at(li >> 31, i);
            count = c.count;
            // Only this invocation writes slot i of the first buffer, and no one reads it here:
            // the owner's readers below take a live cell from where its link says it is.
            if (li >= LOC) MCells(pc.cells0).v[i] = c;
            uint l = sub_log2(box_lo(c), box_hi(c), c.count, pc.sub_min, pc.sub_density);
            if (l > 0u) {
                sub_n = c.count;
                sub_cells = 1u << (3u * l);
            }
        }
        // Following the chain here, once, rather than moving every owner one link in every
        // round: the rounds then read and write no owners at all. An absorbed slot's link has
        // no LOC bit.
        uint o = i, lo = li;
        for (uint k = 0u; k < pc.rounds && (lo & SLOT_MASK) != o; ++k) {
            o = lo;
            lo = links[o];
        }
        uint owner_count = live ? count : cell_at(lo >> 31, o).count;
        U32s(pc.owner).v[i] = o | (owner_count == 0u ? OWNER_EMPTY : 0u);
        U32s(pc.live).v[i] = live ? 1u : 0u;
        U32s(pc.counts).v[i] = count - sub_n;
        U32s(pc.sub_cells).v[i] = sub_cells;
        U32s(pc.sub_refs).v[i] = sub_n;
    }
    // The references of any set of cells number fewer than 2^32 (their buffer's index), and a
    // scope's sub-cells too (at most 2^12 a cell).
    uvec4 sums = scope_add4(uvec4(sub_n, live ? 1u : 0u, count - sub_n, sub_cells));
    if (scope_leader()) {
        U32s counters = U32s(pc.counter);
        for (uint w = 0u; w < 4u; ++w) {
            if (sums[w] > 0u) atomicAdd(counters.v[w], sums[w]);
        }
    }
}
