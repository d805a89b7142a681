#version 460
// Irregular stage 3: each leaf cell's final cell id (the map traversal reads), and each live
// cell's expanded box (the rule of `grid::irregular::rules::expand`: face by face, one layer of
// leaf cells at a time while the layer is in the block and every leaf cell of it belongs to a cell
// whose triangles are all among this cell's), written with its reference range at its compacted
// position. A cell with a sub-grid keeps its box, which its sub-grid covers, and its words name
// the sub-grid instead of a range.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 cur;      // MCell per slot, after the last round
    uvec2 refs0;
    uvec2 arena0;
    uvec2 arena1;
    uvec2 counter;  // the merge counters
    uvec2 owner;
    uvec2 ids;      // per slot: exclusive scan of the live flags
    uvec2 begins;   // per slot: exclusive scan of the live cells' reference counts
    uvec2 map;      // per leaf cell: its cell's id (written)
    uvec2 cells;    // compacted cells, 5 words each (written)
    uvec2 sub_bases; // per slot: exclusive scan of its sub-grid's sub-cells
    uvec2 live_slots; // per cell id: its slot (MODE_LIST writes, MODE_CELLS reads)
    uint slots;
    uint expand;    // 0: boxes stay as merged
    uint cells_cap; // cells the cell buffer holds
    uint budget;    // IrregularOptions::expand_work
    uint arena_word; // the merge counters' word naming the final arena (0: no rounds ran)
    uint sub_min;   // IrregularOptions::sub_min
    float sub_density;
    uint mode;      // MODE_SLOTS, MODE_LIST or MODE_CELLS (below)
} pc;
// MODE_SLOTS: one invocation per slot writes the slot's map entry and, for a live cell, expands
// it (a live cell's slot is 29% of the Dragon's at fast-trace, 15-40% elsewhere: most lanes wait).
// From `rules::EXPAND_BY_CELL_FROM` leaf cells, two dispatches instead: MODE_LIST per slot writes
// the map and each live cell's slot by its id, and MODE_CELLS per live cell expands it, every
// lane at work.
#define MODE_SLOTS 0u
#define MODE_LIST 1u
#define MODE_CELLS 2u
#define REFS0 RoU32s(pc.refs0).v
// The arena the last round left current (its state word, see glsl/grid/merge.comp).
uvec2 cur_arena_addr;
#define REFSP RoU32s(cur_arena_addr).v
#include "irregular.glsl"
#define cur MCells(pc.cur).v
#define owner RoU32s(pc.owner).v
#define ids RoU32s(pc.ids).v
#define leaf_begin RoU32s(l2.leaf_begin).v

// One face of the expansion: layer after layer along axis `a` (downwards, or upwards with `up`)
// while every leaf cell of the layer fits. Each call passes constants for `a` and `up`, so once
// inlined the box's components are picked at compile time: indexed by a run-time axis they were
// kept in local memory.
void grow_face(uint a, bool up, MCell c, LeafBlock k, uint first, uvec3 end, inout uvec3 elo,
               inout uvec3 ehi, inout uint work, inout uint last_ok) {
    uint b = (a + 1u) % 3u, cc = (a + 2u) % 3u;
    while (true) {
        if ((up && ehi[a] >= end[a]) || (!up && elo[a] <= k.lmin[a])) return;
        uint layer = up ? ehi[a] : elo[a] - 1u;
        for (uint v = elo[cc]; v < ehi[cc]; ++v) {
            for (uint u = elo[b]; u < ehi[b]; ++u) {
                work += 1u;
                if (work > pc.budget) return;
                uvec3 l;
                l[a] = layer;
                l[b] = u;
                l[cc] = v;
                uint ow = owner[first + block_local_id(k, l)];
                uint id = ow & ~OWNER_EMPTY;
                // The cell is read only when it holds triangles and is not the one last found
                // to fit.
                if (id == last_ok) continue;
                if ((ow & OWNER_EMPTY) != 0u) { last_ok = id; continue; }
                MCell o = cur[id];
                uint cost = o.count + c.count;
                if (cost > pc.budget - work || !subset_of(o, c)) {
                    work += min(cost, pc.budget - work);
                    return;
                }
                work += cost;
                last_ok = id;
            }
        }
        if (up) ehi[a] += 1u; else elo[a] -= 1u;
    }
}

void main() {
    uint item = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uint i = item;
    if (pc.mode == MODE_CELLS) {
        // The live cells this build made (counted by the merge's owners pass), at most the cell
        // buffer's.
        if (item >= min(RoU32s(pc.counter).v[1], pc.cells_cap)) return;
        i = RoU32s(pc.live_slots).v[item];
    } else {
        if (i >= pc.slots) return;
        uint o = owner[i] & ~OWNER_EMPTY;
        U32s(pc.map).v[i] = ids[o];
        // A live cell is its own owner; only live cells are current in the last round's buffer.
        if (o != i) return;
        if (pc.mode == MODE_LIST) {
            if (ids[i] < pc.cells_cap) U32s(pc.live_slots).v[ids[i]] = i;
            return;
        }
    }
    cur_arena_addr = final_arena(pc.counter, pc.arena_word, pc.arena0, pc.arena1);
    MCell c = cur[i];
    uvec3 elo = box_lo(c), ehi = box_hi(c);
    uint sub = sub_log2(elo, ehi, c.count, pc.sub_min, pc.sub_density);
    if (pc.expand != 0u && sub == 0u) {
        LeafBlock k = load_block(l2.blocks, c.top);
        uint first = leaf_begin[c.top];
        uvec3 end = k.lmin + k.dims;
        uint work = 0u;
        uint last_ok = 0xffffffffu;
        // Faces -x, +x, -y, +y, -z, +z, as `grid::irregular::rules::expand` takes them.
        grow_face(0u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow_face(0u, true, c, k, first, end, elo, ehi, work, last_ok);
        grow_face(1u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow_face(1u, true, c, k, first, end, elo, ehi, work, last_ok);
        grow_face(2u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow_face(2u, true, c, k, first, end, elo, ehi, work, last_ok);
    }
    // A rebuild's cell buffer has an earlier build's size: a cell past it is not written (the
    // host sees the larger total and builds again).
    if (ids[i] >= pc.cells_cap) return;
    uint at = 5u * ids[i];
    U32s out_cells = U32s(pc.cells);
    uint begin = RoU32s(pc.begins).v[i];
    out_cells.v[at] = sub > 0u ? SUB_FLAG | RoU32s(pc.sub_bases).v[i] : begin;
    out_cells.v[at + 1u] = sub > 0u ? sub : begin + c.count;
    uvec3 packed = elo | (ehi << 16);
    out_cells.v[at + 2u] = packed.x;
    out_cells.v[at + 3u] = packed.y;
    out_cells.v[at + 4u] = packed.z;
}
