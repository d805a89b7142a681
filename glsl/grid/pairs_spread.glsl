// The pairs passes that drop pairs by the triangle-box test (grid/leaf_pairs.comp,
// grid/sub_pairs.comp): one invocation per reference, whose subgroup spreads its references' pairs
// over its lanes. Each lane sets up its reference once (the triangle in the level's cell space,
// its cell range, its key base), and the subgroup then walks its references' pairs a subgroup's
// width at a time, each lane finding the reference of its pair among the lanes (a search over the
// lanes' first pairs) and reading what it needs from that lane. A reference's pairs are spread
// over lanes however many there are, as when each pair had an invocation of its own, but without
// that invocation's search over every reference's scanned counts (tens of dependent loads on large
// scenes) and without repeating the reference's loads and set-up for every one of its pairs.
//
// Pair k of a reference whose range starts at cell `lo` with `span` cells along x and y is cell
// lo + (k % span.x, k / span.x % span.y, k / (span.x * span.y)), and goes to slot `first` + k. A
// kept pair's key is key_base + z * dims.y + y * dims.x + x (modulo 2^32), a dropped pair's ~0;
// the kept pairs are counted per tile (grid/pair_tiles.glsl) for grid/compact_pairs.comp.
// Needs GL_KHR_shader_subgroup_shuffle, full subgroups, and invocations in lane_rank() order.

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

// Writes the pairs of the subgroup's references (this lane's: `n` of them, set up in `r`) to the
// first `cap` slots of `keys` and `vals`; returns how many of this lane's writes were kept. Call
// in subgroup-uniform control flow.
uint spread_pairs(RefSetup r, uint n, uvec2 keys, uvec2 vals, uint cap, uvec2 tiles) {
    uint kept = 0u;
    uint starts = subgroupExclusiveAdd(n);
    uint pairs = subgroupAdd(n);
    for (uint base = 0u; base < pairs; base += gl_SubgroupSize) {
        uint item = base + gl_SubgroupInvocationID;
        uint o = owner_lane(starts, item);
        uint rank = item - subgroupShuffle(starts, o);
        vec3 q0 = subgroupShuffle(r.q0, o);
        vec3 q1 = subgroupShuffle(r.q1, o);
        vec3 q2 = subgroupShuffle(r.q2, o);
        float pad = subgroupShuffle(r.pad, o);
        ivec3 lo = subgroupShuffle(r.lo, o);
        uvec2 span = subgroupShuffle(r.span, o);
        uint key_base = subgroupShuffle(r.key_base, o);
        uvec2 dims = subgroupShuffle(r.dims, o);
        uint t = subgroupShuffle(r.t, o);
        uint i = subgroupShuffle(r.first, o) + rank;
        bool touches = false;
        if (item < pairs && i < cap) {
            ivec3 l = lo + ivec3(rank % span.x, (rank / span.x) % span.y, rank / (span.x * span.y));
            touches = triangle_overlaps_cell(q0, q1, q2, l, pad);
            uvec3 u = uvec3(l);
            U32s(keys).v[i] = touches ? key_base + u.z * dims.y + u.y * dims.x + u.x : 0xffffffffu;
            U32s(vals).v[i] = t;
            kept += touches ? 1u : 0u;
        }
        count_tiles(tiles, touches, i);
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
