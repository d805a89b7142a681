#version 460
// Irregular stage 2, first part: every merge round of one top cell's leaf block in one workgroup,
// in shared memory. Cells merge only with a partner in their own block (grid/irregular.glsl,
// `partner`), so a block's rounds need nothing from any other block. The rounds over the whole
// grid (glsl/grid/merge.comp) take one dispatch each, and each round's time there is its chain of
// dependent loads from memory (link, cell, block, the partner's link and cell, the two lists);
// here the block's cells, links and lists are loaded once, every round reads and writes shared
// memory, and the result is stored once.
//
// A block takes this path when its state fits the workgroup's shared memory (BLOCK_WORDS words:
// 7 per leaf cell and twice its references). The host runs one kernel per size class (BLOCK_WORDS
// and the workgroup set per class), each taking the blocks larger than the class below (`lower`);
// the largest counts the blocks that fit none and starts their cells for the rounds over the grid,
// as glsl/grid/cells_init.comp would (this pass replaces it where it runs: the smallest class
// starts the blocks of one leaf cell too). A block merged here leaves its cells as those rounds
// would have: each live cell at its slot of the first cell buffer with its sorted list, its link
// itself and stuck along every axis (so the grid's rounds pass over it), an absorbed slot linked
// straight to its owner, in both link buffers. Its lists are stored over its own range of the
// two-level grid's references (the live cells' lists together are never longer: a union is no
// longer than its two lists), read by no other block and by no later stage except through the
// cells.
//
// Each round has two phases, between workgroup barriers. Decide: the lower cell of each pair
// decides for both (the same inputs and rule as the rounds over the grid, so the same outcome),
// writing its decision and its partner's; a cell whose pair does not merge, or that has no
// partner, is stuck along the axis until it changes, and walks no lists in later rounds along it.
// Apply: the lower cell of a merged pair appends the union after the lists in use and takes the
// union's box; the upper links to it. Only where a round's unions would not fit the half of the
// list buffer in use does every live list move to the other half, the unions with them. A round
// along an axis on which the block is one leaf cell across changes nothing and is skipped, and
// once a round along each of the block's other axes has passed with no change, every later round
// would decide as those did: the block stops.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#define LEAF_BLOCKS_READABLE
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; Level2 l2; };
layout(push_constant) uniform Push {
    uvec4 axes;      // round r's axis in bits 2 (r % 16) of word r / 16
    uvec2 cells0;    // MCell per slot (written for this path's blocks)
    uvec2 links0;    // both link buffers (written for this path's blocks)
    uvec2 links1;
    uvec2 refs0;     // the two-level grid's references (read; overwritten in this path's ranges)
    uvec2 counter;   // word `blocks_word`: blocks merged here; the next: blocks left to the rounds
    uint rounds;
    uint tops;
    uint merge_cap;
    uint blocks_word;
    uint budget;     // shared words a block may take here, at most BLOCK_WORDS (tests use less)
    uint lower;      // blocks of at most this many words are a smaller class's
    uint counts_left; // 1: the largest class, which counts the blocks that fit no class
} pc;
// The lists are read from shared memory here, not through cell_ref; the macros only complete the
// include.
#define REFS0 RoU32s(pc.refs0).v
#define REFSP RoU32s(pc.refs0).v
#include "irregular.glsl"
layout(buffer_reference, std430, buffer_reference_align = 8) readonly restrict buffer RoUVec2s { uvec2 v[]; };
#define leaf_begin RoU32s(l2.leaf_begin).v

// Shared words for one block (the host sets it from the device's shared memory; id 1 is the
// workgroup's y size).
layout(constant_id = 2) const uint BLOCK_WORDS = 4096;
shared uint sh[BLOCK_WORDS];
// Per round parity: the list buffer's fill, and whether anything changed.
shared uint fill[2];
shared uint changed[2];
// Per round parity: the words the round's unions take.
shared uint want[2];
// The block's first and last reference (past it).
shared uint range_lo, range_hi;

// A slot's decision in a round: none (0), the lower cell of a merged pair (MERGE_LOWER | union's
// length), the upper one (ABSORBED | the lower's slot), or a cell that cannot merge along this
// axis until it changes (STUCK).
#define MERGE_LOWER 0x80000000u
#define ABSORBED 0x40000000u
#define STUCK 0x20000000u
#define DECISION_MASK 0x1fffffffu

// Shared layout for a block of n slots and r references: links (a live cell's is its slot with
// the axes along which it is stuck in bits 28-30, as in the rounds over the grid; an absorbed
// slot's is its absorber's slot), boxes (3 words: lo | hi << 16 per axis, as an MCell's),
// counts, list starts (shared word indices), decisions, then the list buffer's two halves.
uint o_box, o_count, o_begin, o_dec;

uvec3 sbox_lo(uint s) {
    return uvec3(sh[o_box + 3u * s], sh[o_box + 3u * s + 1u], sh[o_box + 3u * s + 2u]) & uvec3(0xffffu);
}
uvec3 sbox_hi(uint s) {
    return uvec3(sh[o_box + 3u * s], sh[o_box + 3u * s + 1u], sh[o_box + 3u * s + 2u]) >> 16;
}

// Distinct ids in the sorted lists at shared words [a, a + na) and [b, b + nb); with `write`, the
// sorted union is also stored from shared word `dst` (the same walk as irregular.glsl's union_of).
uint shared_union(uint a, uint na, uint b, uint nb, bool write, uint dst) {
    uint i = 0u, j = 0u, n = 0u;
    while (i < na || j < nb) {
        uint x = i < na ? sh[a + i] : 0xffffffffu;
        uint y = j < nb ? sh[b + j] : 0xffffffffu;
        uint id;
        if (j == nb || (i < na && x < y)) {
            id = x;
            ++i;
        } else if (i == na || y < x) {
            id = y;
            ++j;
        } else {
            id = x;
            ++i;
            ++j;
        }
        if (write) sh[dst + n] = id;
        ++n;
    }
    return n;
}

// Slots [from, n) of block t (first slot `first`) in steps of `step` as the rounds over the grid
// start from them (what glsl/grid/cells_init.comp writes for every slot, which this pass replaces
// where it runs): each leaf cell a cell of its own at its slot of the first cell buffer, its
// triangles where the two-level grid keeps them, linked to itself (in both link buffers) and
// stuck along the axes where its block is one leaf cell across.
void init_cells(LeafBlock k, uint t, uint first, uint n, uint from, uint step) {
    for (uint s = from; s < n; s += step) {
        MCells(pc.cells0).v[first + s] =
            leaf_as_cell(block_leaf(k, s), t, RoUVec2s(l2.leaf_cells).v[first + s]);
        uint link = (first + s) | flat_axes(k.dims);
        U32s(pc.links0).v[first + s] = link;
        U32s(pc.links1).v[first + s] = link;
    }
}

// A block this class cannot hold: the largest class counts it and starts its cells, for the
// rounds over the grid.
void leave_to_grid_rounds(LeafBlock k, uint t, uint first, uint n, uint lid) {
    if (pc.counts_left == 0u) return;
    if (lid == 0u) atomicAdd(U32s(pc.counter).v[pc.blocks_word + 1u], 1u);
    init_cells(k, t, first, n, lid, gl_WorkGroupSize.x);
}

void main() {
    uint t = linear_group_id();
    uint lid = gl_LocalInvocationIndex;
    uint wg = gl_WorkGroupSize.x;
    // Every branch before the rounds is the same for the whole workgroup.
    if (t >= pc.tops) return;
    LeafBlock k = load_block(l2.blocks, t);
    uint n = k.res.x == 0u ? 0u : k.dims.x * k.dims.y * k.dims.z;
    uint first = n == 0u ? 0u : leaf_begin[t];
    // One leaf cell or none: nothing can merge. The smallest class starts a single cell, stuck
    // along every axis.
    if (n <= 1u) {
        if (n == 1u && pc.lower == 0u && lid == 0u) init_cells(k, t, first, 1u, 0u, 1u);
        return;
    }
    uint room = min(pc.budget, BLOCK_WORDS);
    // Too many leaf cells for this class whatever its references.
    if (n > room / 7u) {
        leave_to_grid_rounds(k, t, first, n, lid);
        return;
    }
    // The block's references: its leaf cells' lists lie end to end (sorted by slot), but an empty
    // leaf cell's range is [0, 0), so the range is found over the cells that hold some.
    if (lid == 0u) {
        range_lo = 0xffffffffu;
        range_hi = 0u;
    }
    barrier();
    for (uint s = lid; s < n; s += wg) {
        uvec2 range = RoUVec2s(l2.leaf_cells).v[first + s];
        if (range.y > range.x) {
            atomicMin(range_lo, range.x);
            atomicMax(range_hi, range.y);
        }
    }
    barrier();
    uint base = range_hi == 0u ? 0u : range_lo;
    uint r = range_hi - base;
    // 7 n + 2 r words, compared without overflow (n < 2^28, 7 n <= room).
    bool smaller = n <= pc.lower / 7u && r <= (pc.lower - 7u * n) / 2u;
    if (smaller) return;
    if (r > (room - 7u * n) / 2u) {
        leave_to_grid_rounds(k, t, first, n, lid);
        return;
    }
    o_box = n;
    o_count = 4u * n;
    o_begin = 5u * n;
    o_dec = 6u * n;
    uint half_words = (room - 7u * n) / 2u;
    uint halves[2] = uint[2](7u * n, 7u * n + half_words);
    uvec3 d = k.dims;
    for (uint s = lid; s < n; s += wg) {
        uvec2 range = RoUVec2s(l2.leaf_cells).v[first + s];
        uvec3 l = block_leaf(k, s);
        sh[s] = s;
        for (uint a = 0u; a < 3u; ++a) sh[o_box + 3u * s + a] = l[a] | ((l[a] + 1u) << 16);
        sh[o_count + s] = range.y - range.x;
        sh[o_begin + s] = halves[0] + (range.y > range.x ? range.x - base : 0u);
        sh[o_dec + s] = 0u;
    }
    for (uint i = lid; i < r; i += wg) sh[halves[0] + i] = RoU32s(pc.refs0).v[base + i];
    if (lid == 0u) {
        for (uint q = 0u; q < 2u; ++q) {
            fill[q] = 0u;
            changed[q] = 0u;
            want[q] = 0u;
        }
    }
    barrier();

    vec3 f = area_factors(g, k.res);
    // The block's axes with more than one leaf cell, and those whose last round changed nothing
    // with no change since.
    uint open_axes = (d.x > 1u ? 1u : 0u) | (d.y > 1u ? 2u : 0u) | (d.z > 1u ? 4u : 0u);
    uint quiet = 0u;
    // The current half of the list buffer and its words in use.
    uint cur = 0u;
    uint used = r;
    uint parity = 0u;
    for (uint round = 0u; round < pc.rounds && quiet != open_axes; ++round) {
        uint axis = (pc.axes[round >> 4] >> (2u * (round & 15u))) & 3u;
        if ((open_axes & (1u << axis)) == 0u) continue;
        // Decide. This parity's words were last read (two rounds ago) before the previous
        // round's decide barrier, and are next written after this round's: free to clear.
        if (lid == 0u) {
            fill[parity] = 0u;
            changed[parity] = 0u;
            want[parity] = 0u;
        }
        for (uint s = lid; s < n; s += wg) {
            uint link = sh[s];
            if ((link & SLOT_MASK) != s || (link & stuck_bit(axis)) != 0u) continue;
            uvec3 lo = sbox_lo(s), hi = sbox_hi(s);
            uvec3 p;
            bool lower;
            // No partner position, or the upper of a pair (its lower decides): the first lasts
            // until this cell changes, the second costs nothing.
            if (!partner(k, lo, hi, axis, p, lower)) {
                sh[o_dec + s] = STUCK;
                continue;
            }
            if (!lower) continue;
            uint j = block_local_id(k, p);
            // An absorbed slot stays absorbed.
            if ((sh[j] & SLOT_MASK) != j) {
                sh[o_dec + s] = STUCK;
                continue;
            }
            // The partner starts at p (a live cell sits at its first leaf cell's slot); it pairs
            // with this cell only if it is this cell's box moved up by its size.
            uvec3 reach = hi;
            reach[axis] += hi[axis] - lo[axis];
            uvec3 ohi = sbox_hi(j);
            if (any(notEqual(ohi, reach))) continue;
            uint na = sh[o_count + s], nb = sh[o_count + j];
            bool merged = false;
            uint nu = 0u;
            if (na + nb <= pc.merge_cap) {
                nu = shared_union(sh[o_begin + s], na, sh[o_begin + j], nb, false, 0u);
                merged = merges(f, hi - lo, ohi - p, ohi - lo, na, nb, nu, pc.merge_cap);
            }
            if (merged) {
                sh[o_dec + s] = MERGE_LOWER | nu;
                sh[o_dec + j] = ABSORBED | s;
                atomicAdd(want[parity], nu);
            } else {
                // Partners that do not merge never will while this cell is unchanged: the
                // partner decides nothing, and if it changes it grows past this cell's box.
                sh[o_dec + s] = STUCK;
            }
        }
        barrier();
        // Apply. The unions are appended after the lists in use while the half holds them;
        // otherwise every live list moves to the other half, the unions with them. Only a
        // merging lower cell reads another slot (its partner, which writes nothing here but its
        // link and decision).
        bool appends = used <= half_words && want[parity] <= half_words - used;
        uint dst = appends ? halves[cur] + used : halves[1u - cur];
        for (uint s = lid; s < n; s += wg) {
            uint link = sh[s];
            if ((link & SLOT_MASK) != s) continue;
            uint dec = sh[o_dec + s];
            sh[o_dec + s] = 0u;
            if ((dec & ABSORBED) != 0u) {
                sh[s] = dec & DECISION_MASK;
                changed[parity] = 1u;
                continue;
            }
            uint na = sh[o_count + s];
            if ((dec & MERGE_LOWER) != 0u) {
                uint nu = dec & DECISION_MASK;
                uvec3 lo = sbox_lo(s), hi = sbox_hi(s);
                uvec3 p = lo;
                p[axis] = hi[axis];
                uint j = block_local_id(k, p);
                uvec3 ohi = sbox_hi(j);
                uint at = dst + atomicAdd(fill[parity], nu);
                shared_union(sh[o_begin + s], na, sh[o_begin + j], sh[o_count + j], true, at);
                for (uint a = 0u; a < 3u; ++a) sh[o_box + 3u * s + a] = lo[a] | (ohi[a] << 16);
                sh[o_count + s] = nu;
                sh[o_begin + s] = at;
                // A new box: no longer stuck along any axis.
                sh[s] = s;
                changed[parity] = 1u;
                continue;
            }
            if ((dec & STUCK) != 0u) sh[s] = link | stuck_bit(axis);
            if (!appends) {
                uint at = dst + atomicAdd(fill[parity], na);
                uint from = sh[o_begin + s];
                for (uint i = 0u; i < na; ++i) sh[at + i] = sh[from + i];
                sh[o_begin + s] = at;
            }
        }
        barrier();
        // Read by every invocation after the barrier, cleared only after the next one.
        if (appends) {
            used += fill[parity];
        } else {
            used = fill[parity];
            cur = 1u - cur;
        }
        quiet = changed[parity] != 0u ? 0u : quiet | (1u << axis);
        parity = 1u - parity;
    }

    // Store: live cells at their slots with their lists packed over the block's range, absorbed
    // slots linked to their owners (the end of their chain: one link per round at most).
    if (lid == 0u) fill[parity] = 0u;
    barrier();
    for (uint s = lid; s < n; s += wg) {
        uint link;
        if ((sh[s] & SLOT_MASK) == s) {
            uint na = sh[o_count + s];
            uint at = atomicAdd(fill[parity], na);
            uint from = sh[o_begin + s];
            for (uint i = 0u; i < na; ++i) U32s(pc.refs0).v[base + at + i] = sh[from + i];
            MCell c;
            for (uint a = 0u; a < 3u; ++a) c.box[a] = sh[o_box + 3u * s + a];
            c.top = t;
            c.begin = base + at;
            c.count = na;
            c.arena = 0u;
            c.pad = 0u;
            MCells(pc.cells0).v[first + s] = c;
            link = (first + s) | STUCK_ALL;
        } else {
            uint o = sh[s];
            for (uint i = 0u; i < pc.rounds && (sh[o] & SLOT_MASK) != o; ++i) o = sh[o];
            link = first + o;
        }
        U32s(pc.links0).v[first + s] = link;
        U32s(pc.links1).v[first + s] = link;
    }
    if (lid == 0u) atomicAdd(U32s(pc.counter).v[pc.blocks_word], 1u);
}
