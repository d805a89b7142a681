// Scene bindings shared by the stages that read triangles: tightly packed xyz positions and
// three vertex indices per triangle, exactly as loaded.
layout(std430, binding = 0) readonly buffer Verts { float verts[]; };
layout(std430, binding = 1) readonly buffer Indices { uint indices[]; };

vec3 load_vertex(uint i) {
    return vec3(verts[3u * i], verts[3u * i + 1u], verts[3u * i + 2u]);
}

void load_triangle(uint t, out vec3 a, out vec3 b, out vec3 c) {
    a = load_vertex(indices[3u * t]);
    b = load_vertex(indices[3u * t + 1u]);
    c = load_vertex(indices[3u * t + 2u]);
}
