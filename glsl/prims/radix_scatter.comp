#version 460
// Radix sort, pass part 2: each tile sorts its keys by the current digit in shared memory with
// RADIX_BITS stable one-bit splits (the split primitive of Satish, Harris and Garland), then writes
// every element to its tile's scanned global offset for its digit plus its rank within the digit.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "wg_scan.glsl"
#define offsets RoU32s(pc.hist).v
#define keys_in RoU32s(pc.keys_in).v
#define vals_in RoU32s(pc.vals_in).v
#define keys_out U32s(pc.keys_out).v
#define vals_out U32s(pc.vals_out).v

shared uint s_key[MAX_WG];
shared uint s_val[MAX_WG];
shared uint digit_start[RADIX];

void main() {
    uint block = linear_group_id();
    // Surplus groups of a 2D launch's last row own no tile.
    if (block >= pc.num_blocks) return;
    uint rank = lane_rank();
    uint tile = block * gl_WorkGroupSize.x;
    uint i = tile + rank;
    uint count = min(gl_WorkGroupSize.x, pc.n - tile);
    bool valid = i < pc.n;
    // Elements past the end take the largest digit; being last in input order they stay last.
    uint key = valid ? keys_in[i] : 0xffffffffu;
    uint val = valid ? vals_in[i] : 0u;
    for (uint b = 0u; b < RADIX_BITS; ++b) {
        uint bit = (digit_of(key) >> b) & 1u;
        uint zeros;
        uint zeros_before = wg_exclusive_add(1u - bit, zeros);
        uint dst = bit == 0u ? zeros_before : zeros + (rank - zeros_before);
        s_key[dst] = key;
        s_val[dst] = val;
        barrier();
        key = s_key[rank];
        val = s_val[rank];
        barrier();
    }
    // After the splits the tile is ordered by digit (s_key still holds it): find where each
    // digit's run starts. Valid elements occupy ranks [0, count).
    uint d = digit_of(key);
    if (rank < count && (rank == 0u || digit_of(s_key[rank - 1u]) != d)) {
        digit_start[d] = rank;
    }
    barrier();
    if (rank < count) {
        uint dst = offsets[d * pc.num_blocks + block] + (rank - digit_start[d]);
        keys_out[dst] = key;
        vals_out[dst] = val;
    }
}
