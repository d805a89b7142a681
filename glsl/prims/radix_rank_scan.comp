#version 460
// Ranked radix sort, pass part 2 of 3: the exclusive scan of each digit's column of the digit-major
// tile histogram (hist[d * num_blocks + block], contiguous), in place, with the digit's total
// written after the histogram (hist[RADIX * num_blocks + d]). The scatter adds each digit's base
// (the totals of the smaller digits) itself. No workgroup waits for another, and the scan is one
// dispatch where a scan over the whole histogram takes three.
//   WHOLE_GROUP = 0: one subgroup per digit (columns of a few subgroup widths: few, small groups);
//   WHOLE_GROUP = 1: one workgroup per digit (long columns: every digit's column in parallel, in
//   chunks of PER entries per invocation).
#include "common.glsl"
layout(local_size_x_id = 0) in;
layout(constant_id = 6) const uint WHOLE_GROUP = 0u;
#include "radix.glsl"
#include "wg_scan.glsl"
#define hist U32s(pc.hist).v
const uint PER = 8u;

// This invocation's PER entries of the column `base` from `first`, summed.
uint load_chunk(uint base, uint first, out uint v[PER]) {
    uint sum = 0u;
    for (uint k = 0u; k < PER; ++k) {
        uint i = first + k;
        v[k] = i < pc.num_blocks ? hist[base + i] : 0u;
        sum += v[k];
    }
    return sum;
}

void store_chunk(uint base, uint first, uint prefix, uint v[PER]) {
    for (uint k = 0u; k < PER; ++k) {
        uint i = first + k;
        if (i < pc.num_blocks) hist[base + i] = prefix;
        prefix += v[k];
    }
}

void main() {
    uint v[PER];
    uint carry = 0u;
    if (WHOLE_GROUP != 0u) {
        uint d = linear_group_id();
        uint base = d * pc.num_blocks;
        for (uint start = 0u; start < pc.num_blocks; start += gl_WorkGroupSize.x * PER) {
            uint first = start + lane_rank() * PER;
            uint sum = load_chunk(base, first, v);
            uint total;
            uint prefix = carry + wg_exclusive_add(sum, total);
            store_chunk(base, first, prefix, v);
            carry += total;
        }
        if (gl_LocalInvocationIndex == 0u) hist[RADIX * pc.num_blocks + d] = carry;
        return;
    }
    // The host launches one workgroup per (workgroup size / largest subgroup size) digits; where
    // subgroups are smaller a workgroup has more of them, and the surplus digits are past the end.
    uint d = linear_group_id() * gl_NumSubgroups + gl_SubgroupID;
    if (d >= (1u << pc.pass_bits)) return;
    uint base = d * pc.num_blocks;
    for (uint start = 0u; start < pc.num_blocks; start += gl_SubgroupSize * PER) {
        uint first = start + gl_SubgroupInvocationID * PER;
        uint sum = load_chunk(base, first, v);
        store_chunk(base, first, carry + subgroupExclusiveAdd(sum), v);
        carry += subgroupAdd(sum);
    }
    if (subgroupElect()) hist[RADIX * pc.num_blocks + d] = carry;
}
