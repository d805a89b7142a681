#version 460
// Irregular stage 2, one dispatch per merge round along `axis` (with the flags LISTS_NEXT and
// ON_LIST). A cell absorbed in a round links to its absorber, and keeps that link: so each leaf
// cell's owner is the end of its chain of links, at most one link per round, which the owners
// pass finds (glsl/grid/merge_owners.comp).
// A round: a live cell and its partner of the round (grid/irregular.glsl) both decide, from the
// same inputs (the previous round's cells and links), whether they merge; the lower keeps the
// union of their triangles (appended to the arena), the upper links to it. A round writes only
// what changes:
// - Links are double buffered (each round reads one and writes the other), and a live slot's link
//   is itself with bit 31 (LOC) saying which of the two cell buffers holds its cell, and bits
//   28-30 (STUCK) the axes along which its cell can never merge again (below). A cell that
//   changes is written to the buffer its current version is not in, which no invocation reads in
//   that round (only the cell and its partner read it, from the current one); a cell that does
//   not change is not written at all, and its slot copies its link.
// - A cell is stuck along an axis when no partner of its size can ever be there: it has no
//   partner position, the leaf cell there belongs to a cell that starts elsewhere or reaches
//   beyond the partner's box, the two are partners and do not merge (while both are unchanged
//   they decide the same, and a partner that changes grows beyond the box), or the cell there is
//   smaller and stuck along every axis on which it is (it never fills the box). Cells only grow,
//   so this lasts until the cell itself changes. A round along a stuck axis reads nothing
//   of the cell but its link: by the late rounds that is almost every cell, as almost none merge.
// - Merged lists are appended to the current arena, and kept lists stay where they are, while
//   the arena can take a whole round's worth more (no round's unions hold more entries than the
//   two-level grid's references, as a union is never longer than its two lists). A
//   round that could overflow compacts instead: it writes the unions and copies every kept
//   arena list into the other arena from its start. Which arena is current and how full it is
//   follow from the previous round's state words and fill (round_state), the same for every
//   invocation; the round's first invocation stores them for the next.
// - Work lists (flags LISTS_NEXT, ON_LIST): once every axis has had a round, a round lists for
//   the next one the slots whose cell is live and not stuck along every axis, and those whose
//   link changed in it (an absorbed slot, a cell that just became stuck along its last axis), and
//   the next round runs over that list alone, through an indirect dispatch the listing round
//   sizes. Every other slot's link is the same in both link buffers, as the round that last ran
//   it copied it unchanged; so a round that does not run a slot still reads its link right in
//   either buffer, and a slot drops from the lists one round after its link last changed. A round that compacts
//   runs over every slot instead (its kept lists move): the listing round sizes its dispatch for
//   that when its arena fill crosses the point where the next round cannot append.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec2 cells0;    // MCell per slot, the two buffers (see LOC)
    uvec2 cells1;
    uvec2 refs0;     // the two-level grid's references
    uvec2 arena0;    // the two merge arenas (arena_cap words)
    uvec2 arena1;
    uvec2 links;     // per slot, the last round's: itself (| LOC) while its cell lives, else its absorber
    uvec2 next_links; // this round's
    uvec2 counter;   // words 1, 2: live cells and their references (the owners pass); 4 + round:
                     // that round's arena fill; 4 + rounds + 2 round: its state words
                     // (round_state); then the work lists' dispatches (dispatch_word) and the
                     // slots run (runs_word)
    uvec2 lists;     // with WORK_LISTS: two lists of slots (`slots` words each)
    uint slots;
    uint axis;
    uint mode;      // the flags LISTS_NEXT and ON_LIST
    uint merge_cap; // IrregularOptions::merge_cap
    uint rounds;    // the merge rounds run
    uint round;     // this round's index (its arena fill and state words)
    uvec2 arena_cap; // words in arena 0 and arena 1; arena 1's is the bound (see round_state)
} pc;
#define REFS0 RoU32s(pc.refs0).v
// The current arena (round_state sets it; the owners pass reads no lists).
uvec2 cur_arena_addr;
#define REFSP RoU32s(cur_arena_addr).v
#include "irregular.glsl"
#define links RoU32s(pc.links).v
#define counters U32s(pc.counter).v
#define leaf_begin RoU32s(l2.leaf_begin).v

layout(constant_id = 21) const uint AXIS_COPIES = 1;
// The device's most workgroups along x: a work list's dispatch spreads over y beyond it, as the
// host's linear grid does.
layout(constant_id = 22) const uint MAX_GROUPS_X = 65535;
// 0 for the rounds that neither list nor run on a list, so that their pipeline holds none of the
// lists' code (with it, every round over every slot ran 3-15% slower on the H200).
layout(constant_id = 23) const uint WORK_LISTS = 1;

MCell cell_at(uint loc, uint i) {
    return MCells(loc == 0u ? pc.cells0 : pc.cells1).v[i];
}

// The round's state words: which arena is current after the round, and the fill it continues
// from (0 after a compaction).
uint state_word(uint round) { return 4u + pc.rounds + 2u * round; }

// Whether a round that starts with arena `arena` current and `base` words of it used appends:
// where the arena can take a round's worth more (the bound: arena 1's size); else it compacts.
bool appends_at(uint arena, uint base) {
    uint cap = arena == 0u ? pc.arena_cap.x : pc.arena_cap.y;
    return base <= cap && cap - base >= pc.arena_cap.y;
}

// The arenas at the start of this round, the same for every invocation: which is current
// (`arena`) and how full (`base`), from the previous round's state words and fill (final: that
// round has ended). Round 0 starts with empty arenas. Returns whether the round appends.
bool round_state(out uint arena, out uint base) {
    arena = 0u;
    base = 0u;
    if (pc.round > 0u) {
        uint w = state_word(pc.round - 1u);
        arena = counters[w];
        base = counters[w + 1u] + counters[4u + pc.round - 1u];
    }
    return appends_at(arena, base);
}

// Work lists: round r's dispatch (x, y, z) and length in the counters after the state words,
// its list in half r % 2 of `lists`.
uint dispatch_word(uint round) { return 4u + 3u * pc.rounds + 4u * round; }
uint list_word(uint round) { return (round & 1u) * pc.slots; }
// The slots round r ran (reported with the build).
uint runs_word(uint round) { return 4u + 7u * pc.rounds + round; }
#define lists U32s(pc.lists).v
// A round's flags: it lists the next round's slots; it runs over the list of the round before.
#define LISTS_NEXT 2u
#define ON_LIST 4u

// Raises round `round`'s dispatch to cover `items` invocations (atomics: every grower only
// raises it, so the last one leaves the largest).
void cover(uint round, uint items) {
    uint groups = (items + gl_WorkGroupSize.x - 1u) / gl_WorkGroupSize.x;
    atomicMax(counters[dispatch_word(round)], min(groups, MAX_GROUPS_X));
    atomicMax(counters[dispatch_word(round) + 1u], (groups + MAX_GROUPS_X - 1u) / MAX_GROUPS_X);
}

// A round takes arena space with one atomic per subgroup (an atomic per merged or moved
// list on one counter would queue), never per workgroup: its invocations walk lists of very
// different lengths, and a workgroup barrier made every subgroup wait for the longest walk of the
// workgroup (on the H100 the merge took 12-18% longer).
//
// With AXIS_COPIES (GPUs; the host sets it) `axis` is a constant at each call (main picks one of
// three), so once inlined the boxes' components along it are picked at compile time: indexed by
// the push constant they were kept in local memory. CPU devices take the one body with the axis
// from the push constants, which they run faster. Returns the slot's next link.
uint merge_live(uint axis, uint i, uint li, uint arena, uint base, bool append) {
    uint loc = li >> 31;
    MCell c = cell_at(loc, i);
    LeafBlock k = load_block(l2.blocks, c.top);
    uvec3 p;
    bool lower;
    bool merged = false;
    MCell a, b;
    uint nu = 0u;
    uint j = 0u;
    // Until shown otherwise below: no partner position, or a partner slot absorbed into a cell
    // that starts elsewhere.
    bool stuck = true;
    // A cell stuck along this axis comes here only in a round that compacts, to move its list:
    // it cannot merge (that is what stuck means), and a block merged in shared memory
    // (glsl/grid/merge_blocks.comp) leaves its cells stuck along every axis, at their final
    // state, which this round's rule must not see.
    bool was_stuck = (li & stuck_bit(axis)) != 0u;
    if (!was_stuck && partner(k, box_lo(c), box_hi(c), axis, p, lower)) {
        j = leaf_begin[c.top] + block_local_id(k, p);
        uint lj = links[j];
        if ((lj & SLOT_MASK) == j) {
            MCell o = cell_at(lj >> 31, j);
            // The partner's cell starts at p. Within the box of this cell's size there it may
            // still grow to fill it (not stuck); beyond it, it never fits again.
            uvec3 reach = box_hi(c);
            reach[axis] = lower ? reach[axis] + (reach[axis] - box_lo(c)[axis]) : box_lo(c)[axis];
            bool within = all(lessThanEqual(box_hi(o), reach));
            bool exact = all(equal(box_hi(o), reach));
            a = lower ? c : o;
            b = lower ? o : c;
            uvec3 alo = box_lo(a), ahi = box_hi(a), blo = box_lo(b), bhi = box_hi(b);
            // Lists over the cap never merge: decided before the union is counted, so no
            // invocation walks two long lists for nothing.
            if (exact && a.count + b.count <= pc.merge_cap) {
                nu = union_of(a, b, false, U32s(pc.arena0), 0u);
                vec3 f = area_factors(g, k.res);
                merged = merges(f, ahi - alo, bhi - blo, bhi - alo, a.count, b.count, nu, pc.merge_cap);
            }
            // A pair of partners that does not merge never will while this cell is unchanged:
            // an unchanged partner decides the same (and is stuck too), a changed one is larger.
            // A smaller partner cell that is stuck along every axis on which it falls short of
            // this cell's size never fills it: it can grow only where it reaches already, past
            // the box, or be absorbed into a cell that starts elsewhere.
            bvec3 short_of = lessThan(box_hi(o), reach);
            bool grows = (short_of.x && (lj & stuck_bit(0u)) == 0u)
                || (short_of.y && (lj & stuck_bit(1u)) == 0u)
                || (short_of.z && (lj & stuck_bit(2u)) == 0u);
            stuck = !within || (exact && !merged) || (!exact && !grows);
        }
    }
    bool absorbed = merged && !lower;
    // Space in the arena: the lower cell of a merged pair writes the union; in a compacting
    // round, a kept cell whose triangles sit in the current arena copies them to the other.
    bool writes_union = merged && lower;
    bool copies = !append && !merged && c.arena == 1u;
    uint need = writes_union ? nu : (copies ? c.count : 0u);
    uint total = subgroupAdd(need);
    uint got = 0u;
    if (subgroupElect() && total > 0u) {
        got = atomicAdd(counters[4u + pc.round], total);
        // Once the fill so far means the next round compacts, it runs over every slot. The fill
        // only grows, so the round's last fill decides the same (round_state, next round).
        uint next_base = (append ? base : 0u) + got + total;
        if (WORK_LISTS != 0u && (pc.mode & LISTS_NEXT) != 0u
                && !appends_at(append ? arena : 1u - arena, next_base)) {
            cover(pc.round + 1u, pc.slots);
        }
    }
    uint at = (append ? base : 0u) + subgroupBroadcastFirst(got) + subgroupExclusiveAdd(need);
    U32s out_refs = U32s((append ? arena : 1u - arena) == 0u ? pc.arena0 : pc.arena1);
    if (writes_union) {
        union_of(a, b, true, out_refs, at);
        uvec3 alo = box_lo(a), bhi = box_hi(b);
        uvec3 packed = alo | (bhi << 16);
        c.box[0] = packed.x;
        c.box[1] = packed.y;
        c.box[2] = packed.z;
        c.begin = at;
        c.count = nu;
        c.arena = 1u;
    } else if (copies) {
        for (uint r = 0u; r < c.count; ++r) out_refs.v[at + r] = REFSP[c.begin + r];
        c.begin = at;
    }
    if (writes_union || copies) {
        // To the buffer its current version is not in (read by no one this round).
        loc = 1u - loc;
        MCells(loc == 0u ? pc.cells0 : pc.cells1).v[i] = c;
    }
    // A union is a new box, stuck only where its block is flat; a kept cell adds this axis if it
    // is stuck along it.
    uint flags = writes_union ? flat_axes(k.dims) : (li & STUCK_ALL) | (stuck ? stuck_bit(axis) : 0u);
    return absorbed ? j : (i | flags | (loc << 31));
}

void main() {
    uint at = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    bool lists_next = WORK_LISTS != 0u && (pc.mode & LISTS_NEXT) != 0u;
    bool on_list = WORK_LISTS != 0u && (pc.mode & ON_LIST) != 0u;
    // The round's state and the slot's link are loaded before anything is stored, so that both
    // are in flight at once. A round over every slot loads its link at once; a round on a list
    // loads the list's length and entry with the state (the list holds `slots` words), and runs
    // over the list unless it compacts. Loading the link only after the state (a chain of two
    // more loads) made every round 5-18% slower on the H200.
    uint list_len = on_list ? counters[dispatch_word(pc.round) + 3u] : 0u;
    uint entry = on_list && at < pc.slots ? lists[list_word(pc.round) + at] : at;
    uint arena, base;
    bool append = round_state(arena, base);
    bool listed = on_list && append;
    bool runs = at < (listed ? list_len : pc.slots);
    uint i = listed ? entry : at;
    uint li = runs ? links[i] : 0u;
    bool listed_next = false;
    if (runs) {
        cur_arena_addr = arena == 0u ? pc.arena0 : pc.arena1;
        uint next;
        // An absorbed slot keeps its link, and so does a cell stuck along this round's axis
        // unless the round compacts (its list may have to move).
        if ((li & SLOT_MASK) != i || (append && (li & stuck_bit(pc.axis)) != 0u)) {
            next = li;
        } else if (AXIS_COPIES == 0u) {
            next = merge_live(pc.axis, i, li, arena, base, append);
        } else if (pc.axis == 0u) {
            next = merge_live(0u, i, li, arena, base, append);
        } else if (pc.axis == 1u) {
            next = merge_live(1u, i, li, arena, base, append);
        } else {
            next = merge_live(2u, i, li, arena, base, append);
        }
        U32s(pc.next_links).v[i] = next;
        bool live = (next & SLOT_MASK) == i;
        listed_next = next != li || (live && (next & STUCK_ALL) != STUCK_ALL);
    }
    if (lists_next) {
        // The next round's list: one atomic per subgroup, over the lanes running here. Atomics on
        // one word queue (on the H200, three per subgroup over every slot took the Dragon's merge
        // from 1.7 to 3.0 ms), so only a subgroup whose entries reach into a new workgroup's
        // range raises the dispatch.
        uint n = subgroupAdd(listed_next ? 1u : 0u);
        uint rank = subgroupExclusiveAdd(listed_next ? 1u : 0u);
        uint first = 0u;
        if (subgroupElect() && n > 0u) {
            first = atomicAdd(counters[dispatch_word(pc.round + 1u) + 3u], n);
            uint wg = gl_WorkGroupSize.x;
            if ((first + n + wg - 1u) / wg > (first + wg - 1u) / wg) cover(pc.round + 1u, first + n);
        }
        first = subgroupBroadcastFirst(first);
        if (listed_next) lists[list_word(pc.round + 1u) + first + rank] = i;
        if (at == 0u) {
            // At least one workgroup, whose first invocation stores the next round's state.
            cover(pc.round + 1u, 1u);
            counters[dispatch_word(pc.round + 1u) + 2u] = 1u;
        }
    }
    if (at == 0u) {
        counters[runs_word(pc.round)] = listed ? list_len : pc.slots;
        // Read by the next round only.
        counters[state_word(pc.round)] = append ? arena : 1u - arena;
        counters[state_word(pc.round) + 1u] = append ? base : 0u;
    }
}
