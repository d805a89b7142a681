#version 460
// Irregular stage 4: the live cells' references copied, in cell order, into a buffer of exactly
// their size; one invocation per reference, which finds its cell by binary search over the
// scanned reference counts (the last slot whose first reference is at most this one: cells that
// do not live hold none, so they start where the next one does).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
#include "leaf.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 cur;
    uvec2 refs0;
    uvec2 arena0;
    uvec2 arena1;
    uvec2 begins;
    uvec2 out_refs;
    uvec2 counter;  // the merge counters; word 2: this build's live references
    uint slots;
    uint total;     // slots of the output (a rebuild's: an earlier build's total)
    uint arena_word; // the counters' word naming the final arena (0: no rounds ran)
} pc;
#define REFS0 RoU32s(pc.refs0).v
// The arena the last round left current (its state word, see glsl/grid/merge.comp).
uvec2 cur_arena_addr;
#define REFSP RoU32s(cur_arena_addr).v
#include "irregular.glsl"
#define begins RoU32s(pc.begins).v

void main() {
    uint r = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (r >= min(pc.total, RoU32s(pc.counter).v[2])) return;
    cur_arena_addr = final_arena(pc.counter, pc.arena_word, pc.arena0, pc.arena1);
    uint lo = 0u, hi = pc.slots - 1u;
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        if (begins[mid] <= r) lo = mid; else hi = mid - 1u;
    }
    MCell c = MCells(pc.cur).v[lo];
    U32s(pc.out_refs).v[r] = cell_ref(c, r - begins[lo]);
}
