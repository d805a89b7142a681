#version 460
// Irregular stage 2, one dispatch per merge round along `axis` (MODE 0), then once to find the
// owners (MODE 1). A cell absorbed in a round links to its absorber, and keeps that link: so each
// leaf cell's owner is the end of its chain of links, at most one link per round.
// MODE 0: a live cell and its partner of the round (grid/irregular.glsl) both decide, from the
// same inputs (the previous round's cells and links), whether they merge; the lower keeps the
// union of their triangles (written to the next arena), the upper links to it. Liveness is kept
// apart from the cells, in the links: only live cells are written to the next round's cells, so
// a cell absorbed in an earlier round costs a round a 4-byte read and write of its link (copied,
// as the next round reads the other buffer) instead of a 32-byte cell. A kept cell whose
// triangles sit in the current arena is copied to the next one; cells in the two-level grid's
// references stay there.
// MODE 1: each leaf cell's owner (the end of its chain, marked if empty), and each live cell's
// flag and reference count, for the scans that number the cells, and their totals.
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
    uvec2 links;     // per slot, the last round's: itself while its cell lives, else its absorber
    uvec2 next_links; // this round's (MODE 0)
    uvec2 counter;   // words 1, 2: live cells and their references (MODE 1); 4 + round: that round's arena fill
    uint slots;
    uint axis;
    uint mode;
    uint merge_cap; // IrregularOptions::merge_cap
    uint rounds;    // MODE 1: the merge rounds run, which bound every chain of links
    uint round;     // MODE 0: this round's index
} pc;
#define REFS0 RoU32s(pc.refs0).v
#define REFSP RoU32s(pc.cur_refs).v
#include "irregular.glsl"
#define cur MCells(pc.cur).v
#define links RoU32s(pc.links).v
#define leaf_begin RoU32s(l2.leaf_begin).v

#include "prims/wg_reduce.glsl"
layout(constant_id = 21) const uint AXIS_COPIES = 1;

// MODE 1. Its live cells are counted with one atomic per reduction scope (prims/wg_reduce.glsl),
// so every invocation runs to the reductions, the slots past the end doing nothing.
void owners(uint i) {
    bool slot = i < pc.slots;
    bool live = false;
    uint count = 0u;
    if (slot) {
        uint o = links[i];
        live = o == i;
        if (live) count = cur[i].count;
        // Following the chain here, once, rather than moving every owner one link in every
        // round: the rounds then read and write no owners at all.
        for (uint k = 0u; k < pc.rounds && links[o] != o; ++k) o = links[o];
        uint owner_count = live ? count : cur[o].count;
        U32s(pc.owner).v[i] = o | (owner_count == 0u ? OWNER_EMPTY : 0u);
        U32s(pc.next).v[i] = live ? 1u : 0u;
        U32s(pc.next_refs).v[i] = count;
    }
    // The references of any set of cells number fewer than 2^32 (their buffer's index).
    uint sum_cells = scope_add(live ? 1u : 0u);
    uint sum_refs = scope_add(count);
    if (scope_leader()) {
        if (sum_cells > 0u) atomicAdd(U32s(pc.counter).v[1], sum_cells);
        if (sum_refs > 0u) atomicAdd(U32s(pc.counter).v[2], sum_refs);
    }
}

// A round (MODE 0) takes arena space with one atomic per subgroup (by the later rounds most cells
// copy their lists, and an atomic per cell on one counter would queue), never per workgroup: its
// invocations walk lists of very different lengths, and a workgroup barrier made every subgroup
// wait for the longest walk of the workgroup (on the H100 the merge took 12-18% longer).
//
// With AXIS_COPIES (GPUs; the host sets it) `axis` is a constant at each call (main picks one of
// three), so once inlined the boxes' components along it are picked at compile time: indexed by
// the push constant they were kept in local memory. CPU devices take the one body with the axis
// from the push constants, which they run faster.
void merge_live(uint axis, uint i) {
    U32s next_links = U32s(pc.next_links);
    MCell c = cur[i];
    MCells next = MCells(pc.next);
    LeafBlock k = load_block(l2.blocks, c.top);
    uvec3 p;
    bool lower;
    bool merged = false;
    MCell a, b;
    uint nu = 0u;
    uint j = 0u;
    bool absorbed = false;
    bool rejected = false;
    uint stamp = pc.round + 1u;
    if (partner(k, box_lo(c), box_hi(c), axis, p, lower)) {
        j = leaf_begin[c.top] + block_local_id(k, p);
        if (links[j] == j) {
            MCell o = cur[j];
            a = lower ? c : o;
            b = lower ? o : c;
            uvec3 alo = box_lo(a), ahi = box_hi(a), blo = box_lo(b), bhi = box_hi(b);
            uint s = ahi[axis] - alo[axis];
            uvec3 want_lo = alo, want_hi = ahi;
            want_lo[axis] = ahi[axis];
            want_hi[axis] += s;
            // Lists over the cap never merge: decided before the union is counted, so no
            // invocation walks two long lists for nothing.
            bool fits = all(equal(blo, want_lo)) && all(equal(bhi, want_hi)) && a.count + b.count <= pc.merge_cap;
            // A pair that failed the cost test on this axis, both cells unchanged since, fails it
            // again: its union is not counted. Both cells of the pair see the same stamps.
            uint failed = memo_failed(c, axis);
            if (fits && !(failed != 0u && memo_born(o) < failed)) {
                nu = union_of(a, b, false, U32s(pc.next_refs), 0u);
                vec3 f = area_factors(g, k.res);
                merged = merges(f, ahi - alo, bhi - blo, bhi - alo, a.count, b.count, nu, pc.merge_cap);
                absorbed = merged && !lower;
                rejected = !merged;
            }
        }
    }
    // Space in the next arena: the lower cell of a merged pair writes the union, a kept cell whose
    // triangles sit in the current arena copies them.
    bool writes_union = merged && lower;
    bool copies = !merged && c.arena == 1u;
    uint need = writes_union ? nu : (copies ? c.count : 0u);
    uint total = subgroupAdd(need);
    uint base = 0u;
    if (subgroupElect() && total > 0u) base = atomicAdd(U32s(pc.counter).v[4u + pc.round], total);
    uint at = subgroupBroadcastFirst(base) + subgroupExclusiveAdd(need);
    if (writes_union) {
        union_of(a, b, true, U32s(pc.next_refs), at);
        uvec3 alo = box_lo(a), bhi = box_hi(b);
        uvec3 packed = alo | (bhi << 16);
        c.box[0] = packed.x;
        c.box[1] = packed.y;
        c.box[2] = packed.z;
        c.begin = at;
        c.count = nu;
        c.arena = 1u;
        c.memo = stamp;
    } else if (copies) {
        U32s out_refs = U32s(pc.next_refs);
        for (uint r = 0u; r < c.count; ++r) out_refs.v[at + r] = REFSP[c.begin + r];
        c.begin = at;
    }
    if (rejected) c.memo = memo_fail(c, axis, stamp);
    next_links.v[i] = absorbed ? j : i;
    if (!absorbed) next.v[i] = c;
}

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (pc.mode == 1u) {
        owners(i);
        return;
    }
    if (i >= pc.slots) return;
    uint link = links[i];
    if (link != i) {
        U32s(pc.next_links).v[i] = link;
        return;
    }
    if (AXIS_COPIES == 0u) merge_live(pc.axis, i);
    else if (pc.axis == 0u) merge_live(0u, i);
    else if (pc.axis == 1u) merge_live(1u, i);
    else merge_live(2u, i);
}
