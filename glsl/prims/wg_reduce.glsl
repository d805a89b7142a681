// Sums and maxima over a reduction scope, for stages that fold per-invocation values into one
// counter: the caller makes one atomic per scope. Atomics on one address queue behind each other
// in a GPU's memory system, so a stage making one per subgroup on a large input spent much of
// its time in that queue: on GPUs the scope is the workgroup. On CPU devices (lavapipe) every
// barrier splits the shader and costs more than the atomics it saves, so there the scope is the
// subgroup, with no barrier (the host sets WG_REDUCE, see `grid::stages::reduce_scope`).
//
// Call in uniform control flow by every invocation of the workgroup: with WG_REDUCE each call
// holds two barriers. Partial subgroups are fine.
layout(constant_id = 20) const uint WG_REDUCE = 1;

shared uvec4 wg_reduce_slots[MAX_SUBGROUPS];

// The sum over the scope, in every invocation (wraps modulo 2^32: see scope_sum_fits).
uint scope_add(uint v) {
    uint s = subgroupAdd(v);
    if (WG_REDUCE == 0u) return s;
    if (subgroupElect()) wg_reduce_slots[gl_SubgroupID].x = s;
    barrier();
    uint total = 0u;
    for (uint k = 0u; k < gl_NumSubgroups; ++k) total += wg_reduce_slots[k].x;
    barrier();
    return total;
}

// The scope's fold of every subgroup's `s` (its subgroup sums, or with `maximum` its maxima).
uvec4 scope_fold4(uvec4 s, bool maximum) {
    if (WG_REDUCE == 0u) return s;
    if (subgroupElect()) wg_reduce_slots[gl_SubgroupID] = s;
    barrier();
    uvec4 r = uvec4(0u);
    for (uint k = 0u; k < gl_NumSubgroups; ++k) {
        r = maximum ? max(r, wg_reduce_slots[k]) : r + wg_reduce_slots[k];
    }
    barrier();
    return r;
}

// scope_add of four values at once (one pair of barriers for the four).
uvec4 scope_add4(uvec4 v) {
    return scope_fold4(uvec4(subgroupAdd(v.x), subgroupAdd(v.y), subgroupAdd(v.z), subgroupAdd(v.w)),
                       false);
}

// The component-wise maximum over the scope, in every invocation.
uvec4 scope_max(uvec4 v) {
    return scope_fold4(uvec4(subgroupMax(v.x), subgroupMax(v.y), subgroupMax(v.z), subgroupMax(v.w)),
                       true);
}

// The one invocation of the scope that makes its atomic.
bool scope_leader() {
    return WG_REDUCE == 0u ? subgroupElect() : gl_LocalInvocationIndex == 0u;
}

// Whether the scope's sum of values none of which exceeds `largest` fits 32 bits.
bool scope_sum_fits(uint largest) {
    uint n = WG_REDUCE == 0u ? gl_SubgroupSize : gl_WorkGroupSize.x * gl_WorkGroupSize.y * gl_WorkGroupSize.z;
    return largest <= 0xffffffffu / n;
}

#ifdef WG_TOTAL
// Adds every invocation's `v` to a 64-bit total through WG_TOTAL(uint), the including stage's
// carrying atomic add: once per scope where the scope's sum fits 32 bits, else once per
// invocation. Returns the scope's largest `v`.
uint scope_fold_total(uint v) {
    uint largest = scope_max(uvec4(v, 0u, 0u, 0u)).x;
    if (scope_sum_fits(largest)) {
        uint sum = scope_add(v);
        if (scope_leader() && sum > 0u) WG_TOTAL(sum);
    } else if (v > 0u) {
        WG_TOTAL(v);
    }
    return largest;
}
#endif
