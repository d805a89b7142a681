#version 460
// Irregular stage 3: each leaf cell's final cell id (the map traversal reads), and each live
// cell's expanded box (the rule of `grid::irregular::rules::expand`: face by face, one layer of
// leaf cells at a time while the layer is in the block and every leaf cell of it belongs to a cell
// whose triangles are all among this cell's), written with its reference range at its compacted
// position. A cell with a sub-grid keeps its box, which its sub-grid covers, and its words name
// the sub-grid instead of a range.
#include "common.glsl"
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_shuffle : require
#extension GL_KHR_shader_subgroup_shuffle_relative : require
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
// Below `rules::EXPAND_BY_GROUP_BELOW` live cells, MODE_GROUPS instead of MODE_CELLS: a
// subgroup per live cell, its lanes taking a layer's leaf cells side by side (grow_face_group).
// There the pass is as long as its longest walk: the room's takes up to 256 steps, each a chain
// of loads, in one lane.
// Set only in the pipeline that runs MODE_GROUPS, so that the other modes' pipeline holds none of
// its code (with it, the expansion took 48 registers instead of 32 on the H100, and its other
// modes ran up to 19% slower).
layout(constant_id = 24) const uint GROUPS = 0;
#define MODE_SLOTS 0u
#define MODE_LIST 1u
#define MODE_CELLS 2u
#define MODE_GROUPS 3u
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

// grow_face by a whole subgroup, every argument the same in every lane: the face's leaf cells in
// grow_face's order (layer after layer, each row after row), a subgroup's width at a time, a
// lane to each, so a thin face's next layers go side by side too. A leaf cell's work is 1, plus
// its cell's count and this cell's where it reads the cell; the exclusive scan of that gives the
// work each would start at. So the first leaf cell that passes the budget or does not fit ends
// the face as grow_face would: the box grows by the layers before it, with the same work and the
// same last cell found to fit, and the lanes past it only looked ahead. Each leaf cell costs at
// least 1, so no more than `budget` + 2 of them can be looked at before one passes the budget;
// `work` never passes the budget plus one, and the budget is at most `rules::MAX_CAP`, so no sum
// here wraps.
void grow_face_group(uint a, bool up, MCell c, LeafBlock k, uint first, uvec3 end,
                     inout uvec3 elo, inout uvec3 ehi, inout uint work, inout uint last_ok) {
    uint b = (a + 1u) % 3u, cc = (a + 2u) % 3u;
    uint nu = ehi[b] - elo[b];
    uint per_layer = nu * (ehi[cc] - elo[cc]);
    uint room = up ? end[a] - ehi[a] : elo[a] - k.lmin[a];
    uint layers = min(room, (pc.budget + 2u) / per_layer + 1u);
    uint n = layers * per_layer;
    uint lane = gl_SubgroupInvocationID;
    uint grown = layers;
    for (uint q0 = 0u; q0 < n; q0 += gl_SubgroupSize) {
        uint q = q0 + lane;
        bool here = q < n;
        uint id = 0xffffffffu;
        bool empty = true;
        if (here) {
            uint t = q / per_layer, r = q % per_layer;
            uvec3 l;
            l[a] = up ? ehi[a] + t : elo[a] - 1u - t;
            l[b] = elo[b] + r % nu;
            l[cc] = elo[cc] + r / nu;
            uint ow = owner[first + block_local_id(k, l)];
            id = ow & ~OWNER_EMPTY;
            empty = (ow & OWNER_EMPTY) != 0u;
        }
        // The last cell found to fit before this leaf cell, if all before it fit: the one before
        // it (empty, read or skipped, each leaves its own id).
        uint prev = subgroupShuffleUp(id, 1u);
        if (lane == 0u) prev = last_ok;
        bool reads = here && !empty && id != prev;
        MCell o;
        uint cost = 0u;
        if (reads) {
            o = cur[id];
            cost = o.count + c.count;
        }
        uint w = here ? 1u + (reads ? min(cost, pc.budget) : 0u) : 0u;
        uint before = work + subgroupExclusiveAdd(w);
        bool over = here && before + w > pc.budget;
        uvec4 overs = subgroupBallot(over);
        uint first_over = subgroupBallotBitCount(overs) > 0u ? subgroupBallotFindLSB(overs)
                                                            : gl_SubgroupSize;
        // Only the lists before the first leaf cell over the budget are compared.
        bool misfit = reads && lane < first_over && !subset_of(o, c);
        uvec4 fails = subgroupBallot(over || misfit);
        if (subgroupBallotBitCount(fails) > 0u) {
            uint f = subgroupBallotFindLSB(fails);
            uint f_before = subgroupShuffle(before, f);
            uint f_work = subgroupShuffle(w, f);
            uint f_prev = subgroupShuffle(id, f == 0u ? 0u : f - 1u);
            // Over the budget: at its first step (before + 1), or in its list (the budget).
            work = f == first_over ? max(f_before + 1u, pc.budget) : f_before + f_work;
            if (f > 0u) last_ok = f_prev;
            grown = (q0 + f) / per_layer;
            break;
        }
        work += subgroupAdd(w);
        last_ok = subgroupShuffle(id, min(n - q0, gl_SubgroupSize) - 1u);
    }
    if (up) ehi[a] += grown; else elo[a] -= grown;
}

// One face, by a lane or by the subgroup; `a` and `up` are constants at every call.
void grow(bool group, uint a, bool up, MCell c, LeafBlock k, uint first, uvec3 end,
          inout uvec3 elo, inout uvec3 ehi, inout uint work, inout uint last_ok) {
    if (GROUPS != 0u && group) grow_face_group(a, up, c, k, first, end, elo, ehi, work, last_ok);
    else grow_face(a, up, c, k, first, end, elo, ehi, work, last_ok);
}

// The live cells this build made (counted by the merge's owners pass), at most the cell buffer's.
uint live_cells() { return min(RoU32s(pc.counter).v[1], pc.cells_cap); }

// Live cell `i`'s expanded box and, where `writes`, its words at its compacted position; by its
// subgroup with `group` (every lane with the same `i`).
void expand_cell(uint i, bool group, bool writes) {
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
        grow(group, 0u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow(group, 0u, true, c, k, first, end, elo, ehi, work, last_ok);
        grow(group, 1u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow(group, 1u, true, c, k, first, end, elo, ehi, work, last_ok);
        grow(group, 2u, false, c, k, first, end, elo, ehi, work, last_ok);
        grow(group, 2u, true, c, k, first, end, elo, ehi, work, last_ok);
    }
    // A rebuild's cell buffer has an earlier build's size: a cell past it is not written (the
    // host sees the larger total and builds again).
    if (ids[i] >= pc.cells_cap || !writes) return;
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

void main() {
    uint item = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (GROUPS != 0u) {
        // Each subgroup takes cells a launch's subgroups apart (the host launches one per cell
        // at the device's subgroup size, so once). A subgroup with idle lanes walks the cell in
        // every lane alone, each the same walk; one lane writes it.
        bool full = subgroupBallotBitCount(subgroupBallot(true)) == gl_SubgroupSize;
        uint groups = gl_NumWorkGroups.x * gl_NumWorkGroups.y * gl_NumSubgroups;
        uint live = live_cells();
        for (uint g = linear_group_id() * gl_NumSubgroups + gl_SubgroupID; g < live; g += groups) {
            expand_cell(RoU32s(pc.live_slots).v[g], full, subgroupElect());
        }
        return;
    }
    uint i = item;
    if (pc.mode == MODE_CELLS) {
        if (item >= live_cells()) return;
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
    expand_cell(i, false, true);
}
