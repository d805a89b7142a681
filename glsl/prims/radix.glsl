// Shared definitions of the radix sort passes (stage 5). Each pass sorts by RADIX_BITS key bits
// starting at `shift`; a workgroup owns one tile of workgroup-size keys. The digit histogram is
// stored digit-major (hist[digit * num_blocks + block]) so one exclusive scan over it yields every
// tile's global output offset per digit, and the sort stays stable.
// Digit width: 4 (the default) or 8, chosen when the pipeline is created.
layout(constant_id = 3) const uint RADIX_BITS = 4u;
const uint RADIX = 1u << RADIX_BITS;
#include "addr.glsl"
layout(push_constant) uniform Push {
    uvec2 keys_in;  // RoU32s
    uvec2 vals_in;  // RoU32s (scatter only)
    uvec2 keys_out; // U32s (scatter only)
    uvec2 vals_out; // U32s (scatter only)
    uvec2 hist;     // U32s: digit-major tile histogram (hist), scanned into offsets (scatter)
    uint n;
    uint shift;
    uint num_blocks;
    uint pass_bits; // key bits this pass sorts by (ranked and one-sweep sorts; at most RADIX_BITS);
                    // the one-sweep histogram: the key's bits over all passes
    uint column_scanned; // 1: the histogram was scanned per digit column (ranked sort only)
    uint pass_index;     // which pass this is (one-sweep scatter only)
} pc;

uint digit_of(uint key) {
    return (key >> pc.shift) & (RADIX - 1u);
}
