// A triangle in reference order (glsl/grid/gather_tris.comp): std430 puts each vec3 at a 16-byte
// boundary with the uint after it, 48 bytes in all.
struct GatheredTri {
    vec3 v0;
    uint id;
    vec3 v1;
    uint pad1;
    vec3 v2;
    uint pad2;
};
