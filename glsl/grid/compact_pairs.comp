#version 460
// The kept pairs moved ahead of the sort: a pairs pass keeps a pair by giving it a real key and
// drops it with the key ~0, and counts its kept pairs per tile (grid/pair_tiles.glsl) into
// `tiles`, scanned before this pass into each tile's first output slot. One workgroup per tile
// copies the tile's kept pairs, in their order, to the output from that slot: the sort then moves
// only kept pairs (a third to two thirds of the candidates on the shared scenes), and its result is
// still the stable sort of all of them. The output's slots past the kept total (a rebuild's
// buffers have an earlier build's size) get the key ~0, which sorts after every real key.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#include "pair_tiles.glsl"
layout(push_constant) uniform Push {
    uvec2 keys;
    uvec2 vals;
    uvec2 out_keys;
    uvec2 out_vals;
    uvec2 tiles;     // per tile: its first output slot
    uvec2 kept;      // the word holding the kept total
    uint n;          // input slots
    uint cap;        // output slots
} pc;
#include "prims/wg_scan.glsl"

// Per round and subgroup, its kept pairs, then their exclusive sums in slot order (rounds, then
// subgroups): one workgroup scan for the whole tile instead of one per round.
shared uint round_counts[PAIR_TILE_ROUNDS * MAX_SUBGROUPS];

void main() {
    uint wg = gl_WorkGroupSize.x;
    uint tile = linear_group_id();
    RoU32s keys = RoU32s(pc.keys);
    uint k[PAIR_TILE_ROUNDS];
    uvec4 kept[PAIR_TILE_ROUNDS];
    for (uint round = 0u; round < PAIR_TILE_ROUNDS; ++round) {
        uint i = (tile * PAIR_TILE_ROUNDS + round) * wg + lane_rank();
        k[round] = i < pc.n ? keys.v[i] : 0xffffffffu;
        kept[round] = subgroupBallot(k[round] != 0xffffffffu);
        if (subgroupElect()) round_counts[round * gl_NumSubgroups + gl_SubgroupID] = subgroupBallotBitCount(kept[round]);
    }
    barrier();
    uint entries = PAIR_TILE_ROUNDS * gl_NumSubgroups;
    uint carry = 0u;
    for (uint first = 0u; first < entries; first += wg) {
        uint e = first + lane_rank();
        uint total;
        uint before = wg_exclusive_add(e < entries ? round_counts[e] : 0u, total);
        if (e < entries) round_counts[e] = carry + before;
        carry += total;
    }
    barrier();
    uint out_at = RoU32s(pc.tiles).v[tile];
    RoU32s vals = RoU32s(pc.vals);
    U32s out_keys = U32s(pc.out_keys);
    U32s out_vals = U32s(pc.out_vals);
    for (uint round = 0u; round < PAIR_TILE_ROUNDS; ++round) {
        if (k[round] == 0xffffffffu) continue;
        uint i = (tile * PAIR_TILE_ROUNDS + round) * wg + lane_rank();
        uint o = out_at + round_counts[round * gl_NumSubgroups + gl_SubgroupID] + subgroupBallotExclusiveBitCount(kept[round]);
        if (o < pc.cap) {
            out_keys.v[o] = k[round];
            out_vals.v[o] = vals.v[i];
        }
    }
    uint stride = gl_NumWorkGroups.x * gl_NumWorkGroups.y * wg;
    for (uint o = RoU32s(pc.kept).v[0] + tile * wg + gl_LocalInvocationIndex; o < pc.cap; o += stride) {
        out_keys.v[o] = 0xffffffffu;
        out_vals.v[o] = 0xffffffffu;
    }
}
