#version 460
// Ranked radix sort, pass part 2 of 3: workgroup d scans digit d's column of the digit-major tile
// histogram (hist[d * num_blocks + block], contiguous), exclusively and in place, and writes the
// digit's total after the histogram (hist[RADIX * num_blocks + d]). The scatter adds each digit's
// base (the totals of the smaller digits) itself. No workgroup waits for another, and a pass takes
// three dispatches where a scan over the whole histogram took three of its own (five per pass).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "radix.glsl"
#include "wg_scan.glsl"
#define hist U32s(pc.hist).v
const uint PER = 4u;

void main() {
    uint d = linear_group_id();
    uint base = d * pc.num_blocks;
    uint chunk = gl_WorkGroupSize.x * PER;
    uint carry = 0u;
    for (uint start = 0u; start < pc.num_blocks; start += chunk) {
        uint first = start + lane_rank() * PER;
        uint v[PER];
        uint sum = 0u;
        for (uint k = 0u; k < PER; ++k) {
            uint i = first + k;
            v[k] = i < pc.num_blocks ? hist[base + i] : 0u;
            sum += v[k];
        }
        uint total;
        uint prefix = carry + wg_exclusive_add(sum, total);
        for (uint k = 0u; k < PER; ++k) {
            uint i = first + k;
            if (i < pc.num_blocks) hist[base + i] = prefix;
            prefix += v[k];
        }
        carry += total;
    }
    if (gl_LocalInvocationIndex == 0u) {
        hist[RADIX * pc.num_blocks + d] = carry;
    }
}
