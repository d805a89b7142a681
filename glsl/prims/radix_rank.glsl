// Shared parts of the ranked radix sort (radix_rank_hist.comp, radix_rank_scatter.comp): 8-bit
// digits, tiles of ITEMS keys per invocation. Subgroup s of a workgroup owns the contiguous chunk
// [s * ITEMS * gl_SubgroupSize, (s + 1) * ITEMS * gl_SubgroupSize) of its tile and walks it in ITEMS
// rounds of one key per lane, so that reads are coalesced and the chunk order (subgroup, round,
// lane) is the input order, which keeps the sort stable.
layout(constant_id = 4) const uint ITEMS = 8u;
// Most subgroups a workgroup can have (workgroup size / smallest subgroup size).
layout(constant_id = 5) const uint MAX_NSG = 8u;

// Index in the input of this lane's key in round `r`.
uint rank_key_index(uint tile_base, uint r) {
    return tile_base + (gl_SubgroupID * ITEMS + r) * gl_SubgroupSize + gl_SubgroupInvocationID;
}

uint pass_digit(uint key) {
    return (key >> pc.shift) & ((1u << pc.pass_bits) - 1u);
}

// The lanes of this subgroup whose key is valid and has the same digit as this lane's: one ballot
// per digit bit (the warp-level multisplit of Onesweep and of Ashkiani et al.). Called in uniform
// control flow by the whole subgroup.
uvec4 digit_peers_of(uint digit, bool valid, uint bits) {
    uvec4 peers = subgroupBallot(valid);
    for (uint b = 0u; b < bits; ++b) {
        bool set = ((digit >> b) & 1u) != 0u;
        uvec4 ones = subgroupBallot(set);
        peers &= set ? ones : ~ones;
    }
    return peers;
}

uvec4 digit_peers(uint digit, bool valid) {
    return digit_peers_of(digit, valid, pc.pass_bits);
}
