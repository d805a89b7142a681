#version 460
// Last build stage of every structure: each reference's triangle copied into reference order, 48
// bytes per reference (the three vertices, the triangle id beside the first), so that traversal
// reads a cell's triangles from consecutive memory with one load per vertex, instead of the
// reference, then three indices, then three scattered vertices (three dependent loads).
#include "common.glsl"
layout(local_size_x_id = 0) in;
#include "addr.glsl"
layout(push_constant) uniform Push {
    uvec2 verts;
    uvec2 indices;
    uvec2 refs;
    uvec2 tris;
    uint n;
    uint triangles;
} pc;
#include "scene.glsl"
#include "../traverse/gathered.glsl"
layout(buffer_reference, std430, buffer_reference_align = 16) writeonly restrict buffer Gathered { GatheredTri v[]; };

void main() {
    uint i = linear_group_id() * gl_WorkGroupSize.x + gl_LocalInvocationIndex;
    if (i >= pc.n) return;
    // Without references (a zero address) the copy is per triangle, in triangle order.
    uint tri = pc.refs == uvec2(0u) ? i : RoU32s(pc.refs).v[i];
    // Slots past a rebuild's reference total (its buffers have an earlier build's size) hold ~0.
    if (tri >= pc.triangles) {
        Gathered(pc.tris).v[i] = GatheredTri(vec3(0.0), tri, vec3(0.0), 0u, vec3(0.0), 0u);
        return;
    }
    vec3 a, b, c;
    load_triangle(tri, a, b, c);
    Gathered(pc.tris).v[i] = GatheredTri(a, tri, b, 0u, c, 0u);
}
