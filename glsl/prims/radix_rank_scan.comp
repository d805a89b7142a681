#version 460
// Ranked radix sort, pass part 2 of 3: each subgroup scans one digit's column of the digit-major
// tile histogram (hist[d * num_blocks + block], contiguous), exclusively and in place, and writes
// the digit's total after the histogram (hist[RADIX * num_blocks + d]). The scatter adds each
// digit's base (the totals of the smaller digits) itself. No subgroup waits for another, and the
// scan is one dispatch of radix / 8 workgroups where a scan over the whole histogram takes three.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#define hist U32s(pc.hist).v
const uint PER = 4u;

void main() {
    // The host launches one workgroup per (workgroup size / largest subgroup size) digits; where
    // subgroups are smaller a workgroup has more of them, and the surplus digits are past the end.
    uint d = linear_group_id() * gl_NumSubgroups + gl_SubgroupID;
    if (d >= (1u << pc.pass_bits)) {
        return;
    }
    uint base = d * pc.num_blocks;
    uint chunk = gl_SubgroupSize * PER;
    uint carry = 0u;
    for (uint start = 0u; start < pc.num_blocks; start += chunk) {
        uint first = start + gl_SubgroupInvocationID * PER;
        uint v[PER];
        uint sum = 0u;
        for (uint k = 0u; k < PER; ++k) {
            uint i = first + k;
            v[k] = i < pc.num_blocks ? hist[base + i] : 0u;
            sum += v[k];
        }
        uint prefix = carry + subgroupExclusiveAdd(sum);
        for (uint k = 0u; k < PER; ++k) {
            uint i = first + k;
            if (i < pc.num_blocks) hist[base + i] = prefix;
            prefix += v[k];
        }
        carry += subgroupAdd(sum);
    }
    if (subgroupElect()) {
        hist[RADIX * pc.num_blocks + d] = carry;
    }
}
