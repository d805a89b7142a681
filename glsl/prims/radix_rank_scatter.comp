#version 460
// Ranked radix sort, pass part 2. Each subgroup ranks its chunk's keys by digit with ballots
// (digit_peers) and a running count per (digit, subgroup) in shared memory; one workgroup scan over
// those counts, digit-major, gives every key its place in the tile sorted by digit. The tile is
// reordered in shared memory and written out in order, each key to its tile's scanned global offset
// for its digit plus its place within the digit: writes of one digit are contiguous. The global
// offset is the tile's place in its digit's column (scanned by radix_rank_scan.comp) plus the
// digit's base, the exclusive scan of the digit totals, which every tile computes for itself.
// Needs full subgroups; shared memory: 8 bytes per tile key + 4 * RADIX * MAX_NSG bytes.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "radix_rank.glsl"
#include "wg_scan.glsl"
#define offsets RoU32s(pc.hist).v
#define keys_in RoU32s(pc.keys_in).v
#define vals_in RoU32s(pc.vals_in).v
#define keys_out U32s(pc.keys_out).v
#define vals_out U32s(pc.vals_out).v

// Tile keys and values in digit order. Sized by the spec constants (an array size may be one).
shared uint s_key[gl_WorkGroupSize.x * ITEMS];
shared uint s_val[gl_WorkGroupSize.x * ITEMS];
// Keys of each (digit, subgroup) ranked so far, then (after the scan) where each run starts in the
// tile: index digit * gl_NumSubgroups + subgroup.
shared uint runs[RADIX * MAX_NSG];
// Where each digit's keys start in the output.
shared uint digit_base[RADIX];

void main() {
    uint block = linear_group_id();
    if (block >= pc.num_blocks) return;
    uint wg = gl_WorkGroupSize.x;
    uint nsg = gl_NumSubgroups;
    uint entries = RADIX * nsg;
    for (uint e = gl_LocalInvocationIndex; e < entries; e += wg) {
        runs[e] = 0u;
    }
    barrier();
    uint tile_base = block * wg * ITEMS;
    uint key[ITEMS];
    uint val[ITEMS];
    uint place[ITEMS]; // rank among this subgroup's keys of the same digit
    for (uint r = 0u; r < ITEMS; ++r) {
        uint i = rank_key_index(tile_base, r);
        bool valid = i < pc.n;
        key[r] = valid ? keys_in[i] : 0u;
        val[r] = valid ? vals_in[i] : 0u;
        uint d = pass_digit(key[r]);
        uvec4 peers = digit_peers(d, valid);
        uint slot = d * nsg + gl_SubgroupID;
        // Every lane reads the run's count before its first lane adds to it.
        uint before = valid ? runs[slot] : 0u;
        subgroupBarrier();
        place[r] = before + subgroupBallotExclusiveBitCount(peers);
        if (valid && subgroupBallotExclusiveBitCount(peers) == 0u) {
            runs[slot] = before + subgroupBallotBitCount(peers);
        }
        subgroupMemoryBarrierShared();
        subgroupBarrier();
    }
    barrier();
    // Exclusive scan of the run counts, digit-major: each invocation takes `per` consecutive
    // entries in lane_rank order (entries = RADIX * nsg, a multiple of the workgroup size because
    // RADIX is a multiple of the subgroup size).
    uint per = entries / wg;
    uint first = lane_rank() * per;
    uint sum = 0u;
    for (uint k = 0u; k < per; ++k) {
        sum += runs[first + k];
    }
    uint total;
    uint prefix = wg_exclusive_add(sum, total);
    for (uint k = 0u; k < per; ++k) {
        uint c = runs[first + k];
        runs[first + k] = prefix;
        prefix += c;
    }
    barrier();
    uint count = total; // valid keys in this tile
    // Digit bases: the digit totals after the histogram, scanned in lane_rank order, where the
    // histogram was scanned per digit column (the branch is uniform; after a whole-histogram scan
    // the offsets are global already).
    if (pc.column_scanned != 0u) {
        uint radix = 1u << pc.pass_bits;
        uint per_d = (RADIX + wg - 1u) / wg;
        uint first_d = lane_rank() * per_d;
        uint totals_at = RADIX * pc.num_blocks;
        uint dsum = 0u;
        for (uint k = 0u; k < per_d; ++k) {
            uint e = first_d + k;
            dsum += e < radix ? offsets[totals_at + e] : 0u;
        }
        uint all_keys;
        uint dprefix = wg_exclusive_add(dsum, all_keys);
        for (uint k = 0u; k < per_d; ++k) {
            uint e = first_d + k;
            if (e < RADIX) {
                digit_base[e] = dprefix;
                dprefix += e < radix ? offsets[totals_at + e] : 0u;
            }
        }
    }
    for (uint r = 0u; r < ITEMS; ++r) {
        if (rank_key_index(tile_base, r) < pc.n) {
            uint pos = runs[pass_digit(key[r]) * nsg + gl_SubgroupID] + place[r];
            s_key[pos] = key[r];
            s_val[pos] = val[r];
        }
    }
    barrier();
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
