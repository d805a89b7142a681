#version 460
// One-sweep radix sort, part 1: one read of the keys counts every pass's digits at once (the
// digits of an LSD sort's passes do not depend on the order the earlier passes leave), into the
// digit totals of the state buffer (radix_sweep.glsl). pc.pass_bits is the key's width over all
// passes here. Lanes with equal digits add once per subgroup, and each workgroup adds its tile's
// counts to the totals once per digit.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "radix_rank.glsl"
#include "radix_sweep.glsl"
#define keys RoU32s(pc.keys_in).v
#define state U32s(pc.hist).v

shared uint counts[SWEEP_MAX_PASSES * RADIX];

void main() {
    uint block = linear_group_id();
    // Surplus groups of a 2D launch's last row own no tile.
    if (block >= pc.num_blocks) return;
    uint bits = pc.pass_bits;
    uint passes = (bits + RADIX_BITS - 1u) / RADIX_BITS;
    for (uint e = gl_LocalInvocationIndex; e < passes * RADIX; e += gl_WorkGroupSize.x) {
        counts[e] = 0u;
    }
    barrier();
    uint tile_base = block * gl_WorkGroupSize.x * ITEMS;
    for (uint r = 0u; r < ITEMS; ++r) {
        uint i = rank_key_index(tile_base, r);
        bool valid = i < pc.n;
        uint key = valid ? keys[i] : 0u;
        for (uint p = 0u; p < passes; ++p) {
            uint width = min(RADIX_BITS, bits - p * RADIX_BITS);
            uint d = (key >> (p * RADIX_BITS)) & ((1u << width) - 1u);
            uvec4 peers = digit_peers_of(d, valid, width);
            if (valid && subgroupBallotExclusiveBitCount(peers) == 0u) {
                atomicAdd(counts[p * RADIX + d], subgroupBallotBitCount(peers));
            }
        }
    }
    barrier();
    for (uint e = gl_LocalInvocationIndex; e < passes * RADIX; e += gl_WorkGroupSize.x) {
        if (counts[e] != 0u) {
            atomicAdd(state[SWEEP_TOTALS + e], counts[e]);
        }
    }
}
