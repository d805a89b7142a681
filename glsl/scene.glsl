// The scene as the stages that read triangles see it: tightly packed xyz positions and three
// vertex indices per triangle, exactly as loaded, reached through their device addresses. Include
// after a push-constant block `pc` with `uvec2 verts` and `uvec2 indices`, or define SCENE_VERTS
// and SCENE_INDICES as the addresses first.
#include "addr.glsl"
#ifndef SCENE_VERTS
#define SCENE_VERTS pc.verts
#define SCENE_INDICES pc.indices
#endif

vec3 load_vertex(uint i) {
    RoF32s verts = RoF32s(SCENE_VERTS);
    return vec3(verts.v[3u * i], verts.v[3u * i + 1u], verts.v[3u * i + 2u]);
}

void load_triangle(uint t, out vec3 a, out vec3 b, out vec3 c) {
    RoU32s indices = RoU32s(SCENE_INDICES);
    a = load_vertex(indices.v[3u * t]);
    b = load_vertex(indices.v[3u * t + 1u]);
    c = load_vertex(indices.v[3u * t + 2u]);
}
