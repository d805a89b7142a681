// Workgroup-wide exclusive prefix sum in lane_rank() order. Must be called in uniform control flow
// by every invocation of the workgroup; requires full subgroups.
shared uint wg_scan_partials[MAX_SUBGROUPS];

uint wg_exclusive_add(uint v, out uint total) {
    uint incl = subgroupInclusiveAdd(v);
    if (gl_SubgroupInvocationID == subgroupMax(gl_SubgroupInvocationID)) {
        wg_scan_partials[gl_SubgroupID] = incl;
    }
    barrier();
    uint idx = gl_LocalInvocationIndex;
    // Hillis-Steele over the per-subgroup totals (there are at most a few hundred).
    for (uint off = 1u; off < gl_NumSubgroups; off <<= 1u) {
        uint add = 0u;
        if (idx < gl_NumSubgroups && idx >= off) {
            add = wg_scan_partials[idx - off];
        }
        barrier();
        if (idx < gl_NumSubgroups) {
            wg_scan_partials[idx] += add;
        }
        barrier();
    }
    total = wg_scan_partials[gl_NumSubgroups - 1u];
    uint prefix = gl_SubgroupID > 0u ? wg_scan_partials[gl_SubgroupID - 1u] : 0u;
    barrier();
    return prefix + incl - v;
}
