#version 460
// Ranked radix sort, pass part 1: the digit histogram of one tile of ITEMS * workgroup-size keys,
// written digit-major (hist[digit * num_blocks + block]) for the digits of this pass only. Lanes
// with equal digits add once per subgroup, so the sorted runs of later passes (many equal digits)
// do not serialise on one shared counter.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "radix_rank.glsl"
#define hist U32s(pc.hist).v
#define keys RoU32s(pc.keys_in).v

shared uint counts[RADIX];

void main() {
    uint block = linear_group_id();
    // Surplus groups of a 2D launch's last row own no tile.
    if (block >= pc.num_blocks) return;
    uint radix = 1u << pc.pass_bits;
    for (uint d = gl_LocalInvocationIndex; d < radix; d += gl_WorkGroupSize.x) {
        counts[d] = 0u;
    }
    barrier();
    uint tile_base = block * gl_WorkGroupSize.x * ITEMS;
    for (uint r = 0u; r < ITEMS; ++r) {
        uint i = rank_key_index(tile_base, r);
        bool valid = i < pc.n;
        uint d = valid ? pass_digit(keys[i]) : 0u;
        uvec4 peers = digit_peers(d, valid);
        if (valid && subgroupBallotExclusiveBitCount(peers) == 0u) {
            atomicAdd(counts[d], subgroupBallotBitCount(peers));
        }
    }
    barrier();
    for (uint d = gl_LocalInvocationIndex; d < radix; d += gl_WorkGroupSize.x) {
        hist[d * pc.num_blocks + block] = counts[d];
    }
}
