// The pairs passes that drop pairs by the triangle-box test (grid/leaf_pairs.comp,
// grid/sub_pairs.comp). Each subgroup writes a fixed run of consecutive pair slots (its width, or
// PAIR_SPREAD_ROUNDS times that from PAIR_LONG_RUNS_FROM slots): one search over the references'
// scanned counts finds the reference holding the run's first slot, then the subgroup takes the
// references from there a window of its width at a time, each lane setting up one that starts in
// the run (the triangle in the level's cell space, its cell range, its key base), and walks the
// run's slots in the window, each lane finding the reference of
// its slot among the lanes (a search over the lanes' first slots) and reading what it needs from
// that lane. Every subgroup has the same work however the pairs fall to references (a floor
// triangle over thousands of leaf cells is spread over many subgroups), without one search per
// pair (tens of dependent loads on large scenes) and without repeating a reference's loads and
// set-up for each of its pairs.
//
// Pair k of a reference whose range starts at cell `lo` with `span` cells along x and y is cell
// lo + (k % span.x, k / span.x % span.y, k / (span.x * span.y)), and goes to slot `first` + k. A
// kept pair's key is key_base + z * dims.y + y * dims.x + x (modulo 2^32), a dropped pair's ~0;
// where the pass is given tiles (its pairs are compacted: address nonzero), the kept pairs are
// counted per tile (grid/pair_tiles.glsl) for grid/compact_pairs.comp.
// Needs GL_KHR_shader_subgroup_shuffle, full subgroups, and invocations in lane_rank() order.
// The including shader defines the three functions declared below.

#include "pair_tiles.glsl"

struct RefSetup {
    vec3 q0, q1, q2; // the triangle in the level's cell space
    float pad;       // the insertion pad there
    ivec3 lo;
    uvec2 span;
    uint key_base;
    uvec2 dims;
    uint t;
    uint first;
};

// Whether subgroups take runs of slots (1) or their width of references (0), and from how many
// slots a run is PAIR_SPREAD_ROUNDS subgroup widths long (the host's `PairLayout`). Below, runs of
// one width: on small inputs longer runs leave too few subgroups to hide their chains of loads
// (with runs of eight widths the room's leaf pairs took 2.7x as long as one invocation per pair
// had, on the H100).
layout(constant_id = 8) const uint PAIR_RUNS = 1;
layout(constant_id = 9) const uint PAIR_LONG_RUNS_FROM = 1048576;
#define PAIR_SPREAD_ROUNDS 8u

// The references' count, reference j's first slot (its scanned count), and reference j's set-up
// with its pair count (0 for j past the references), with r.first its first slot.
uint pair_refs();
uint pair_offset(uint j);
uint setup_ref(uint j, out RefSetup r);

RefSetup no_ref() {
    RefSetup r;
    r.q0 = r.q1 = r.q2 = vec3(0.0);
    r.pad = 0.0;
    r.lo = ivec3(0);
    r.span = uvec2(1u);
    r.key_base = 0u;
    r.dims = uvec2(1u);
    r.t = 0u;
    r.first = 0u;
    return r;
}

// The largest lane whose first pair (`starts`, exclusive sums over the lanes) is at most `item`:
// a search over the lanes, every lane taking the same number of steps.
uint owner_lane(uint starts, uint item) {
    uint lo = 0u;
    for (uint w = gl_SubgroupSize >> 1u; w > 0u; w >>= 1u) {
        uint s = subgroupShuffle(starts, lo + w);
        if (s <= item) lo += w;
    }
    return lo;
}

// Adds the kept pairs of one round to their tiles' counts: a round's slots are consecutive, so
// they lie in one tile or two, and each takes one atomic.
void count_tiles(uvec2 tiles, bool kept, uint i) {
    uint ti = i / pair_tile();
    bool pending = kept;
    while (subgroupAny(pending)) {
        uint t = subgroupMin(pending ? ti : 0xffffffffu);
        bool mine = pending && ti == t;
        uint c = subgroupAdd(mine ? 1u : 0u);
        if (subgroupElect()) atomicAdd(U32s(tiles).v[t], c);
        pending = pending && !mine;
    }
}

// The window of references j to j + the subgroup's width - 1 (each lane setting up one): writes
// their slots from `slot` to `end`, adds this lane's kept writes to `kept`, and returns the slot
// after the window's last (at most `end`; at most `slot` where the window holds no reference).
uint spread_window(uint j, uint slot, uint end, uvec2 keys, uvec2 vals, uvec2 tiles, inout uint kept) {
    uint lane = gl_SubgroupInvocationID;
    uint width = gl_SubgroupSize;
    RefSetup r = no_ref();
    // Only the references that start before `end` are set up (a window can reach far past it).
    uint n = j + lane < pair_refs() && pair_offset(j + lane) < end ? setup_ref(j + lane, r) : 0u;
    // Lanes past the references start after every slot, so no slot finds them.
    uint first = n > 0u ? r.first : 0xffffffffu;
    uint stop = min(subgroupMax(n > 0u ? r.first + n : 0u), end);
    for (uint base = slot; base < stop; base += width) {
        uint i = base + lane;
        uint o = owner_lane(first, i);
        uint rank = i - subgroupShuffle(first, o);
        vec3 q0 = subgroupShuffle(r.q0, o);
        vec3 q1 = subgroupShuffle(r.q1, o);
        vec3 q2 = subgroupShuffle(r.q2, o);
        float pad = subgroupShuffle(r.pad, o);
        ivec3 lo = subgroupShuffle(r.lo, o);
        uvec2 span = subgroupShuffle(r.span, o);
        uint key_base = subgroupShuffle(r.key_base, o);
        uvec2 dims = subgroupShuffle(r.dims, o);
        uint t = subgroupShuffle(r.t, o);
        bool touches = false;
        if (i < stop) {
            ivec3 l = lo + ivec3(rank % span.x, (rank / span.x) % span.y, rank / (span.x * span.y));
            touches = triangle_overlaps_cell(q0, q1, q2, l, pad);
            uvec3 u = uvec3(l);
            U32s(keys).v[i] = touches ? key_base + u.z * dims.y + u.y * dims.x + u.x : 0xffffffffu;
            U32s(vals).v[i] = t;
            kept += touches ? 1u : 0u;
        }
        if (tiles != uvec2(0u)) count_tiles(tiles, touches, i);
    }
    return stop;
}

// Writes this subgroup's pair slots, those before `total` (the candidates) and `cap` (the
// buffers' slots), to `keys` and `vals`; returns how many of this lane's writes were kept. Call in
// subgroup-uniform control flow. PAIR_RUNS 1: a run of one or PAIR_SPREAD_ROUNDS widths of slots;
// 0: the slots of the subgroup's width of references (one window; on CPU devices the run's search
// and the windows' repeated set-ups cost more than the balance gains).
uint spread_pairs(uint total, uvec2 keys, uvec2 vals, uint cap, uvec2 tiles) {
    uint width = gl_SubgroupSize;
    uint group = linear_group_id() * gl_NumSubgroups + gl_SubgroupID;
    uint end = min(total, cap);
    uint kept = 0u;
    if (PAIR_RUNS == 0u) {
        uint j = group * width;
        if (j < pair_refs()) spread_window(j, pair_offset(j), end, keys, vals, tiles, kept);
        return kept;
    }
    uint rounds = cap >= PAIR_LONG_RUNS_FROM ? PAIR_SPREAD_ROUNDS : 1u;
    uint begin = group * width * rounds;
    end = min(begin + width * rounds, end);
    if (begin >= end) return 0u;
    // The last reference whose first slot is at most `begin`.
    uint at = 0u, past = pair_refs();
    while (past - at > 1u) {
        uint mid = (at + past) >> 1u;
        if (pair_offset(mid) <= begin) at = mid; else past = mid;
    }
    // Each window ends at least one reference further (each has a slot or more), and a run has at
    // most its width x `rounds` slots: the loop is bounded by that.
    uint slot = begin;
    for (uint j = at; slot < end; j += width) {
        uint stop = spread_window(j, slot, end, keys, vals, tiles, kept);
        if (stop <= slot) break;
        slot = stop;
    }
    return kept;
}

// A rebuild's slots from this build's candidate total to the buffers' `cap` (an earlier build's)
// get the key ~0 too: invocation j of the dispatch marks every stride-th from `from` + j.
void mark_unused(uvec2 keys, uvec2 vals, uint from, uint cap, uint j) {
    uint stride = gl_NumWorkGroups.x * gl_NumWorkGroups.y * gl_WorkGroupSize.x;
    for (uint i = from + j; i < cap; i += stride) {
        U32s(keys).v[i] = 0xffffffffu;
        U32s(vals).v[i] = 0xffffffffu;
    }
}
