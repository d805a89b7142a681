#version 460
// The spanning pass, between the count stage and the scan (one invocation: the list holds a few
// dozen triangles at most). Where the count stage found no more spanning triangles than the list
// holds, it takes them out of the cells (their counts become 0 and the reference total drops by
// what they would have added) and sorts the list by triangle index, so that the structure does
// not depend on the order in which the count stage's atomics landed. Where it found more, it
// keeps none (z = 0) and they stay in their cells: the same choice whatever that order.
// Host mirror: `grid::cpu::take_spanning`.
#include "common.glsl"
layout(local_size_x = 1) in;
#include "addr.glsl"
layout(std430, binding = 0) buffer Params { GridParams g; };
layout(push_constant) uniform Push { uvec2 counts; uvec2 spanning; } pc;
#define counts U32s(pc.counts).v
#define list U32s(pc.spanning).v

void main() {
    uint found = g.span.y;
    if (found == 0u || found > g.span.x) {
        g.span.z = 0u;
        return;
    }
    for (uint i = 1u; i < found; ++i) {
        uint t = list[i];
        uint j = i;
        while (j > 0u && list[j - 1u] > t) {
            list[j] = list[j - 1u];
            --j;
        }
        list[j] = t;
    }
    // The total is 64 bits as two words (the count stage's add_total): subtract with the borrow.
    uint lo = g.refs.x;
    uint hi = g.refs.y;
    for (uint i = 0u; i < found; ++i) {
        uint t = list[i];
        uint n = counts[t];
        counts[t] = 0u;
        if (n > lo) hi -= 1u;
        lo -= n;
    }
    g.refs.x = lo;
    g.refs.y = hi;
    g.span.z = found;
}
