// Two-level stage "top skip": for every empty top cell, a box of empty top cells around it, into
// words 1 to 3 of its leaf block (per axis: cells reached below | cells reached above << 16). A
// walk in an empty cell leaves that box in one step. Passes 0 to 2 build a summed-volume table of
// the cells with content (inclusive prefix sums along x from the occupancy, then along y and z),
// so that whether a slab of cells is empty is eight reads; pass 3 grows each empty cell's box
// from the largest empty cube centred on it (found by bisection), face by face in turn, each
// face's step doubling after a success and halving after a failure until a one-cell step fails,
// the grid ends or GROW_ROUNDS pass. Integer arithmetic only. Host mirror:
// `grid::two_level::skip` (the same rounds in the same order).
// This is the body of top_skip.comp (a dispatch per pass) and top_skip_fused.comp (FUSED: one
// dispatch for a grid of at most FUSED_CELLS top cells, as many as the device's shared memory
// holds words, each workgroup first building the whole
// table in shared memory, the same sums in the same layout, then growing its own cells' boxes:
// a small grid's three prefix passes cost a dispatch each, far more than their sums).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 blocks; // 8 words per top cell; pass 0 reads word 0 (the resolution, 0 when empty), pass 3 writes words 1-3 of empty cells
    uvec2 src;    // the previous pass's sums (passes 1 to 3)
    uvec2 dst;    // this pass's sums (passes 0 to 2)
    uint axis;    // 0, 1, 2: the prefix pass along that axis; 3: the boxes
    uint cells;   // top cells the buffers hold (a rebuild's may be more than the grid has)
} pc;
const uint GROW_ROUNDS = 64u;
const int REACH_CAP = 65535;
#ifdef FUSED
// The table's cells: the host sets the words the device's shared memory holds
// (`stages::TopSkip::fused_cells`).
layout(constant_id = 2) const uint FUSED_CELLS = 4096u;
shared uint table[FUSED_CELLS];
#endif

// The table's entry at p (0 where a coordinate is below the grid).
uint table_at(ivec3 p) {
    if (any(lessThan(p, ivec3(0)))) return 0u;
    uvec3 u = uvec3(p);
    uint at = (u.z * g.res.y + u.y) * g.res.x + u.x;
#ifdef FUSED
    return table[at];
#else
    return RoU32s(pc.src).v[at];
#endif
}

// Cells with content in the box [lo, hi] (inclusive, inside the grid); sums wrap mod 2^32 and
// the result is exact.
uint content_in(ivec3 lo, ivec3 hi) {
    ivec3 a = lo - 1, b = hi;
    return table_at(b) - table_at(ivec3(a.x, b.y, b.z)) - table_at(ivec3(b.x, a.y, b.z))
           - table_at(ivec3(b.x, b.y, a.z)) + table_at(ivec3(a.x, a.y, b.z))
           + table_at(ivec3(a.x, b.y, a.z)) + table_at(ivec3(b.x, a.y, a.z)) - table_at(a);
}

// The largest empty cube of cells within m of empty cell c (clipped to the grid), by bisection
// over m (an empty cube's smaller cubes are empty).
int empty_cube(ivec3 c, ivec3 r) {
    uint lo = 0u, hi = uint(max(r.x, max(r.y, r.z)));
    while (lo < hi) {
        uint mid = (lo + hi + 1u) >> 1u;
        ivec3 m = ivec3(int(mid));
        if (content_in(max(c - m, ivec3(0)), min(c + m, r - 1)) == 0u) lo = mid; else hi = mid - 1u;
    }
    return int(lo);
}

void grow(uint i, uvec3 cu) {
    ivec3 r = ivec3(g.res.xyz);
    ivec3 c = ivec3(cu);
    // From the largest empty cube around the cell, so that the box holds it: growing from the
    // cell alone, a face whose doubled step fails may find its slab taken by the others' growth.
    ivec3 m = ivec3(min(empty_cube(c, r), REACH_CAP));
    ivec3 lo = max(c - m, ivec3(0)), hi = min(c + m, r - 1);
    int step[6] = int[6](1, 1, 1, 1, 1, 1);
    uint done = 0u;
    for (uint round = 0u; round < GROW_ROUNDS && done != 0x3fu; ++round) {
        for (int f = 0; f < 6; ++f) {
            if ((done & (1u << f)) != 0u) continue;
            int a = f >> 1;
            bool above = (f & 1) != 0;
            int reach = above ? hi[a] - c[a] : c[a] - lo[a];
            int room = min(above ? r[a] - 1 - hi[a] : lo[a], REACH_CAP - reach);
            int k = min(step[f], room);
            if (k == 0) {
                done |= 1u << f;
                continue;
            }
            ivec3 slo = lo, shi = hi;
            if (above) {
                slo[a] = hi[a] + 1;
                shi[a] = hi[a] + k;
            } else {
                slo[a] = lo[a] - k;
                shi[a] = lo[a] - 1;
            }
            if (content_in(slo, shi) == 0u) {
                if (above) hi[a] += k; else lo[a] -= k;
                step[f] = k * 2;
            } else if (k > 1) {
                step[f] = k / 2;
            } else {
                done |= 1u << f;
            }
        }
    }
    uvec3 below = uvec3(c - lo), ahead = uvec3(hi - c);
    for (int a = 0; a < 3; ++a) {
        U32s(pc.blocks).v[8u * i + 1u + uint(a)] = below[a] | (ahead[a] << 16);
    }
}

#ifdef FUSED
void main() {
    uvec3 res = g.res.xyz;
    uint n = res.x * res.y * res.z;
    uint lid = gl_LocalInvocationIndex, wg = gl_WorkGroupSize.x;
    // The host keeps the grid within FUSED_CELLS (and its buffers' cells); this keeps a wrong
    // one from reaching past the table (every workgroup returns, so no barrier waits).
    if (n > FUSED_CELLS || n > pc.cells) return;
    // The occupancy, then the inclusive prefix sums along x, y and z, each line summed by one
    // invocation in place: the integer sums of the three prefix passes.
    // Read through the writable reference: other workgroups write words 1-3 of the blocks.
    for (uint i = lid; i < n; i += wg) table[i] = uint(U32s(pc.blocks).v[8u * i] != 0u);
    memoryBarrierShared();
    barrier();
    for (uint a = 0u; a < 3u; ++a) {
        uint len = res[a], stride = a == 0u ? 1u : (a == 1u ? res.x : res.x * res.y);
        uint lines = n / max(len, 1u);
        for (uint l = lid; l < lines; l += wg) {
            // Line l's first cell: the l-th cell with coordinate 0 along a.
            uint first = a == 0u ? l * res.x : (a == 1u ? (l / res.x) * res.x * res.y + l % res.x : l);
            uint sum = 0u;
            for (uint j = 0u; j < len; ++j) {
                sum += table[first + j * stride];
                table[first + j * stride] = sum;
            }
        }
        memoryBarrierShared();
        barrier();
    }
    uint i = linear_group_id() * wg + lid;
    if (i >= n) return;
    uvec3 c = uvec3(i % res.x, (i / res.x) % res.y, i / (res.x * res.y));
    if (U32s(pc.blocks).v[8u * i] == 0u) grow(i, c);
}
#else
void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    uvec3 res = g.res.xyz;
    if (i >= pc.cells || i >= res.x * res.y * res.z) {
        return;
    }
    uvec3 c = uvec3(i % res.x, (i / res.x) % res.y, i / (res.x * res.y));
    uint a = pc.axis;
    if (a == 3u) {
        // Read through the writable reference: this pass writes the same buffer.
        if (U32s(pc.blocks).v[8u * i] == 0u) grow(i, c);
        return;
    }
    uint stride = a == 0u ? 1u : (a == 1u ? res.x : res.x * res.y);
    uint first = i - c[a] * stride;
    uint sum = 0u;
    for (uint j = 0u; j <= c[a]; ++j) {
        uint at = first + j * stride;
        sum += a == 0u ? uint(RoU32s(pc.blocks).v[8u * at] != 0u) : RoU32s(pc.src).v[at];
    }
    U32s(pc.dst).v[i] = sum;
}
#endif
