// The tile ranking shared by the ranked scatter (radix_rank_scatter.comp) and the one-sweep scatter
// (radix_sweep_scatter.comp). Each subgroup ranks its chunk's keys by digit with ballots
// (digit_peers) and a running count per (digit, subgroup) in shared memory; one workgroup scan over
// those counts, digit-major, gives every key its place in the tile sorted by digit, and the tile is
// reordered in shared memory. Needs full subgroups; shared memory: 8 bytes per tile key +
// 4 * RADIX * MAX_NSG bytes. Included after radix.glsl, radix_rank.glsl and wg_scan.glsl.

// Tile keys and values in digit order. Sized by the spec constants (an array size may be one).
shared uint s_key[gl_WorkGroupSize.x * ITEMS];
shared uint s_val[gl_WorkGroupSize.x * ITEMS];
// Keys of each (digit, subgroup) ranked so far, then (after the scan) where each run starts in the
// tile: index digit * gl_NumSubgroups + subgroup. So runs[d * nsg] is where digit d starts.
shared uint runs[RADIX * MAX_NSG];

// This invocation's keys, values, and each key's rank among its subgroup's keys of the same digit.
// The loops over them are unrolled (ITEMS is fixed once the pipeline is specialized), so that
// they stay in registers: indexed at run time they were kept in local memory.
uint tile_key[ITEMS];
uint tile_val[ITEMS];
uint tile_place[ITEMS];

// Ranks the tile at `tile_base` and leaves it in s_key / s_val in digit order (stable); returns
// the tile's valid key count. Called in uniform control flow by the whole workgroup.
uint rank_tile(uint tile_base, RoU32s keys_in, RoU32s vals_in) {
    uint wg = gl_WorkGroupSize.x;
    uint nsg = gl_NumSubgroups;
    uint entries = RADIX * nsg;
    for (uint e = gl_LocalInvocationIndex; e < entries; e += wg) {
        runs[e] = 0u;
    }
    barrier();
    [[unroll]] for (uint r = 0u; r < ITEMS; ++r) {
        uint i = rank_key_index(tile_base, r);
        bool valid = i < pc.n;
        tile_key[r] = valid ? keys_in.v[i] : 0u;
        tile_val[r] = valid ? vals_in.v[i] : 0u;
        uint d = pass_digit(tile_key[r]);
        uvec4 peers = digit_peers(d, valid);
        uint slot = d * nsg + gl_SubgroupID;
        // Every lane reads the run's count before its first lane adds to it.
        uint before = valid ? runs[slot] : 0u;
        subgroupBarrier();
        tile_place[r] = before + subgroupBallotExclusiveBitCount(peers);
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
    [[unroll]] for (uint r = 0u; r < ITEMS; ++r) {
        if (rank_key_index(tile_base, r) < pc.n) {
            uint pos = runs[pass_digit(tile_key[r]) * nsg + gl_SubgroupID] + tile_place[r];
            s_key[pos] = tile_key[r];
            s_val[pos] = tile_val[r];
        }
    }
    barrier();
    return total;
}

// Keys of digit d in the ranked tile of `count` keys.
uint tile_digit_count(uint d, uint count) {
    uint nsg = gl_NumSubgroups;
    uint end = d + 1u < RADIX ? runs[(d + 1u) * nsg] : count;
    return end - runs[d * nsg];
}

// Where each digit's keys start in the output.
shared uint digit_base[RADIX];

// Digit bases of this pass into digit_base: the exclusive scan of the pass's digit totals
// totals.v[at + d] (digits past the pass's read as zero), in lane_rank order. Called in uniform
// control flow by the whole workgroup; digit_base is read after a barrier.
void scan_digit_totals(RoU32s totals, uint at) {
    uint radix = 1u << pc.pass_bits;
    uint per_d = (RADIX + gl_WorkGroupSize.x - 1u) / gl_WorkGroupSize.x;
    uint first_d = lane_rank() * per_d;
    uint dsum = 0u;
    for (uint k = 0u; k < per_d; ++k) {
        uint e = first_d + k;
        dsum += e < radix ? totals.v[at + e] : 0u;
    }
    uint all_keys;
    uint dprefix = wg_exclusive_add(dsum, all_keys);
    for (uint k = 0u; k < per_d; ++k) {
        uint e = first_d + k;
        if (e < RADIX) {
            digit_base[e] = dprefix;
            dprefix += e < radix ? totals.v[at + e] : 0u;
        }
    }
}
