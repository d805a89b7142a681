#version 460
// Irregular stage 2, one dispatch per merge round along `axis` (MODE 0), then once to finish the
// owners (MODE 1). Every invocation first moves its leaf cell's owner to the cell that absorbed it
// in the previous round (links never chain: owners always name cells that lived a round ago).
// MODE 0: a live cell and its partner of the round (grid/irregular.glsl) both decide, from the
// same inputs, whether they merge; the lower keeps the union of their triangles (written to the
// next arena), the upper links to it. A kept cell whose triangles sit in the current arena is
// copied to the next one; cells in the two-level grid's references stay there.
// MODE 1: each live cell's flag and reference count, for the scans that number the cells, and
// their totals.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 cur;       // MCell per slot, the previous round's
    uvec2 next;      // MCell per slot, this round's (MODE 1: per slot live flag)
    uvec2 refs0;     // the two-level grid's references
    uvec2 cur_refs;  // the current arena
    uvec2 next_refs; // the next arena (MODE 1: per slot reference count)
    uvec2 owner;
    uvec2 counter;   // x: next arena's fill; y, z: live cells and their references (MODE 1)
    uint slots;
    uint axis;
    uint mode;
    uint merge_cap; // IrregularOptions::merge_cap
} pc;
#define REFS0 RoU32s(pc.refs0).v
#define REFSP RoU32s(pc.cur_refs).v
#include "irregular.glsl"
#define cur MCells(pc.cur).v
#define leaf_begin RoU32s(l2.leaf_begin).v

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.slots) return;
    U32s owner = U32s(pc.owner);
    owner.v[i] = cur[owner.v[i]].link;
    MCell c = cur[i];
    bool live = c.link == i;
    if (pc.mode == 1u) {
        U32s(pc.next).v[i] = live ? 1u : 0u;
        U32s(pc.next_refs).v[i] = live ? c.count : 0u;
        uint n = live ? 1u : 0u;
        uint sum_cells = subgroupAdd(n);
        uint sum_refs = subgroupAdd(live ? c.count : 0u);
        if (subgroupElect()) {
            atomicAdd(U32s(pc.counter).v[1], sum_cells);
            atomicAdd(U32s(pc.counter).v[2], sum_refs);
        }
        return;
    }
    MCells next = MCells(pc.next);
    if (!live) {
        next.v[i] = c;
        return;
    }
    uint axis = pc.axis;
    LeafBlock k = load_block(l2.blocks, c.top);
    uvec3 lo = box_lo(c), hi = box_hi(c);
    uvec3 p;
    bool lower;
    bool merged = false;
    MCell a, b;
    uint nu = 0u;
    if (partner(k, lo, hi, axis, p, lower)) {
        uint j = leaf_begin[c.top] + block_local_id(k, p);
        MCell o = cur[j];
        if (o.link == j) {
            a = lower ? c : o;
            b = lower ? o : c;
            uvec3 alo = box_lo(a), ahi = box_hi(a), blo = box_lo(b), bhi = box_hi(b);
            uint s = ahi[axis] - alo[axis];
            uvec3 want_lo = alo, want_hi = ahi;
            want_lo[axis] = ahi[axis];
            want_hi[axis] += s;
            // Lists over the cap never merge: decided before the union is counted, so no
            // invocation walks two long lists for nothing.
            if (all(equal(blo, want_lo)) && all(equal(bhi, want_hi)) && a.count + b.count <= pc.merge_cap) {
                nu = union_of(a, b, false, U32s(pc.next_refs), 0u);
                vec3 f = area_factors(g, k.res);
                merged = merges(f, ahi - alo, bhi - blo, bhi - alo, a.count, b.count, nu, pc.merge_cap);
                if (merged && !lower) c.link = j;
            }
        }
    }
    // Space in the next arena: the lower cell of a merged pair writes the union, a kept cell whose
    // triangles sit in the current arena copies them. One atomic per subgroup, not per cell: the
    // kept cells of earlier rounds copy every round, and a million atomics on one counter would
    // queue behind each other.
    bool writes_union = merged && lower;
    uint need = writes_union ? nu : (!merged && c.arena == 1u ? c.count : 0u);
    uint sum = subgroupAdd(need);
    uint base = 0u;
    if (subgroupElect() && sum > 0u) base = atomicAdd(U32s(pc.counter).v[0], sum);
    uint at = subgroupBroadcastFirst(base) + subgroupExclusiveAdd(need);
    if (writes_union) {
        union_of(a, b, true, U32s(pc.next_refs), at);
        uvec3 alo = box_lo(a), bhi = box_hi(b);
        for (int e = 0; e < 3; ++e) c.box[e] = alo[e] | (bhi[e] << 16);
        c.begin = at;
        c.count = nu;
        c.arena = 1u;
    } else if (!merged && c.arena == 1u) {
        U32s out_refs = U32s(pc.next_refs);
        for (uint r = 0u; r < c.count; ++r) out_refs.v[at + r] = REFSP[c.begin + r];
        c.begin = at;
    }
    next.v[i] = c;
}
