#version 460
// Irregular stage 3: each leaf cell's final cell id (the map traversal reads), and each live
// cell's expanded box (the rule of `grid::irregular::rules::expand`: face by face, one layer of
// leaf cells at a time while the layer is in the block and every leaf cell of it belongs to a cell
// whose triangles are all among this cell's), written with its reference range at its compacted
// position.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 cur;      // MCell per slot, after the last round
    uvec2 refs0;
    uvec2 cur_refs;
    uvec2 owner;
    uvec2 ids;      // per slot: exclusive scan of the live flags
    uvec2 begins;   // per slot: exclusive scan of the live cells' reference counts
    uvec2 map;      // per leaf cell: its cell's id (written)
    uvec2 cells;    // compacted cells, 5 words each (written)
    uint slots;
    uint expand;    // 0: boxes stay as merged
    uint cells_cap; // cells the cell buffer holds
    uint budget;    // IrregularOptions::expand_work
} pc;
#define REFS0 RoU32s(pc.refs0).v
#define REFSP RoU32s(pc.cur_refs).v
#include "irregular.glsl"
#define cur MCells(pc.cur).v
#define owner RoU32s(pc.owner).v
#define ids RoU32s(pc.ids).v
#define leaf_begin RoU32s(l2.leaf_begin).v

// How many owners the expansion loads at once: their latencies overlap instead of adding up.
#define OWNER_BATCH 4u

// One face of the expansion: layer after layer along axis `a` (downwards, or upwards with `up`)
// while every leaf cell of the layer fits. Each call passes constants for `a` and `up`, so once
// inlined the box's components are picked at compile time: indexed by a run-time axis they were
// kept in local memory.
//
// The box's cross-section does not change while it grows along `a`, so the leaf cells the face
// looks at form a fixed sequence (u fastest, then v, then the layer) until one does not fit or
// the budget runs out. Their owners are loaded OWNER_BATCH at a time (one look costs a load of
// its owner, and most looks cost nothing more), then taken one by one exactly as
// `grid::irregular::rules::expand` takes them, with the same work count.
void grow_face(uint a, bool up, MCell c, LeafBlock k, uint first, uvec3 end, inout uvec3 elo,
               inout uvec3 ehi, inout uint work, inout uint last_ok) {
    uint b = (a + 1u) % 3u, cc = (a + 2u) % 3u;
    // A face begun with the budget spent looks at nothing (its first look would end it).
    if (work >= pc.budget) return;
    uint layers = up ? end[a] - ehi[a] : elo[a] - k.lmin[a];
    if (layers == 0u) return;
    uint wb = ehi[b] - elo[b];
    uint area = wb * (ehi[cc] - elo[cc]);
    // Looks that can happen: every layer's, or up to the one that exceeds the budget.
    uint room = pc.budget - work;
    uint total = area > room ? room + 1u : min(layers, room / area + 1u) * area;
    uint from = up ? ehi[a] : elo[a] - 1u; // the first layer
    uint pu = 0u, pv = 0u, pl = 0u;        // where the loads are in the sequence
    uint done = 0u;                        // layers that fit
    uint seen = 0u;                        // looks taken in the current layer
    for (uint t0 = 0u; t0 < total; t0 += OWNER_BATCH) {
        uvec4 ow4 = uvec4(0u);
        [[unroll]] for (uint q = 0u; q < OWNER_BATCH; ++q) {
            if (t0 + q < total) {
                uvec3 l;
                l[a] = up ? from + pl : from - pl;
                l[b] = elo[b] + pu;
                l[cc] = elo[cc] + pv;
                ow4[q] = owner[first + block_local_id(k, l)];
                if (++pu == wb) {
                    pu = 0u;
                    if (++pv == ehi[cc] - elo[cc]) { pv = 0u; ++pl; }
                }
            }
        }
        // The owners are taken from ow4.x, rotating the vector after each, so that it is never
        // indexed at run time (this loop holds the subset walk and is not unrolled before the
        // driver sees it).
        bool go = true;
        for (uint q = 0u; q < OWNER_BATCH; ++q) {
            uint ow = ow4.x;
            ow4 = ow4.yzwx;
            if (go && t0 + q < total) {
                work += 1u;
                go = work <= pc.budget;
                uint id = ow & ~OWNER_EMPTY;
                // The cell is read only when it holds triangles and is not the one last found
                // to fit.
                if (go && id != last_ok) {
                    if ((ow & OWNER_EMPTY) != 0u) {
                        last_ok = id;
                    } else {
                        MCell o = cur[id];
                        uint cost = o.count + c.count;
                        if (cost > pc.budget - work || !subset_of(o, c)) {
                            // This layer does not fit: the box keeps the layers before it.
                            work += min(cost, pc.budget - work);
                            go = false;
                        } else {
                            work += cost;
                            last_ok = id;
                        }
                    }
                }
                if (go && ++seen == area) {
                    seen = 0u;
                    ++done;
                }
            }
        }
        if (!go) break;
    }
    if (up) ehi[a] += done; else elo[a] -= done;
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.slots) return;
    uint o = owner[i] & ~OWNER_EMPTY;
    U32s(pc.map).v[i] = ids[o];
    // A live cell is its own owner; only live cells are current in the last round's buffer.
    if (o != i) return;
    MCell c = cur[i];
    uvec3 elo = box_lo(c), ehi = box_hi(c);
    if (pc.expand != 0u) {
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
    out_cells.v[at] = begin;
    out_cells.v[at + 1u] = begin + c.count;
    uvec3 packed = elo | (ehi << 16);
    out_cells.v[at + 2u] = packed.x;
    out_cells.v[at + 3u] = packed.y;
    out_cells.v[at + 4u] = packed.z;
}
