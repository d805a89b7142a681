#version 460
// Stage 4: the (cell id, triangle id) pairs, written into buffers sized exactly to the total, or
// in a rebuild to the earlier build's total (`pc.refs`): slots past this build's total (read from
// the parameter block, which the count stage wrote) get the key ~0, which sorts after every cell
// and which the cell ranges skip.
//
// One invocation per pair rather than per triangle: a triangle spanning thousands of cells (a floor,
// a wall) would otherwise keep one invocation busy while its neighbours idle. Invocation i finds its
// triangle by binary search over the scanned counts (the last triangle whose offset is <= i; empty
// triangles share their successor's offset and are skipped by the search), then decodes its cell from
// its rank within the triangle's range, x fastest, then y, then z. Writes are coalesced and the output
// equals the per-triangle loop's.
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "cells.glsl"
layout(std430, binding = 0) readonly buffer Params { GridParams g; };
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 offsets;
    uvec2 keys;
    uvec2 vals;
    uint tris;
    uint refs;
    uint cells; // cells the cell buffer holds
} pc;
#include "scene.glsl"
#define offsets RoU32s(pc.offsets).v
#define keys U32s(pc.keys).v
#define vals U32s(pc.vals).v

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.refs) {
        return;
    }
    GridParams p = g;
    // A total past 32 bits cannot fit any capacity: the host sees it and builds again.
    uint total = p.refs.y != 0u ? 0xffffffffu : p.refs.x;
    if (i >= total) {
        keys[i] = 0xffffffffu;
        vals[i] = 0xffffffffu;
        return;
    }
    // Largest t with offsets[t] <= i.
    uint lo = 0u;
    uint hi = pc.tris; // offsets[hi] is taken as +infinity
    while (hi - lo > 1u) {
        uint mid = (lo + hi) >> 1u;
        if (offsets[mid] <= i) lo = mid; else hi = mid;
    }
    uint t = lo;
    vec3 a, b, c;
    load_triangle(t, a, b, c);
    ivec3 cmin, cmax;
    triangle_cell_range(p, a, b, c, cmin, cmax);
    uvec3 span = uvec3(cmax - cmin + 1);
    uint rank = i - offsets[t];
    uint x = rank % span.x;
    uint y = (rank / span.x) % span.y;
    uint z = rank / (span.x * span.y);
    uvec3 cell = uvec3(cmin) + uvec3(x, y, z);
    uint key = (cell.z * p.res.y + cell.y) * p.res.x + cell.x;
    // Only where a rebuild's cell buffer is too small (the host then builds again): the key ~0
    // keeps every later stage inside its buffers.
    keys[i] = key < pc.cells ? key : 0xffffffffu;
    vals[i] = t;
}
