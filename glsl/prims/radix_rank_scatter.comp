#version 460
// Ranked radix sort, pass part 3: rank the tile (radix_rank_tile.glsl) and write it out in digit
// order, each key to its tile's scanned global offset for its digit plus its place within the
// digit: writes of one digit are contiguous. After a per-digit column scan
// (radix_rank_scan.comp) the global offset is the tile's place in its digit's column plus the
// digit's base, the exclusive scan of the digit totals, which every tile computes for itself;
// after a whole-histogram scan the offsets are global already.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "radix_rank.glsl"
#include "wg_scan.glsl"
#include "radix_rank_tile.glsl"
#define offsets RoU32s(pc.hist).v
#define keys_out U32s(pc.keys_out).v
#define vals_out U32s(pc.vals_out).v

void main() {
    uint block = linear_group_id();
    if (block >= pc.num_blocks) return;
    uint wg = gl_WorkGroupSize.x;
    uint nsg = gl_NumSubgroups;
    uint count = rank_tile(block * wg * ITEMS, RoU32s(pc.keys_in), RoU32s(pc.vals_in));
    // The branch is uniform.
    if (pc.column_scanned != 0u) {
        scan_digit_totals(RoU32s(pc.hist), RADIX * pc.num_blocks);
        barrier();
    }
    for (uint r = 0u; r < ITEMS; ++r) {
        uint pos = r * wg + gl_LocalInvocationIndex;
        if (pos < count) {
            uint k = s_key[pos];
            uint d = pass_digit(k);
            uint base_d = pc.column_scanned != 0u ? digit_base[d] : 0u;
            uint dst = base_d + offsets[d * pc.num_blocks + block] + (pos - runs[d * nsg]);
            keys_out[dst] = k;
            vals_out[dst] = s_val[pos];
        }
    }
}
