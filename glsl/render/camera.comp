#version 460
// Path tracer pass 1, once per sample: one camera ray per pixel through a stratified jittered
// point of the pixel (sample s takes stratum s mod m^2 of an m x m grid, m = ceil(sqrt(spp))),
// a fresh path, and the queue's count; an image larger than one queue goes in tiles of pixels.
#include "path.glsl"

void main() {
    uint slot = item_id();
    if (slot == 0u) {
        U32s(f.work).v[0] = 0u;
        U32s(f.work).v[1] = pc.count;
        U32s(f.stats).v[2] += pc.count;
    }
    if (slot >= pc.count) return;
    uint i = pc.offset + slot;
    uint w = f.size.x;
    uint m = uint(ceil(sqrt(float(f.size.w))));
    uint s = pc.sample_index % (m * m);
    float jx = (float(s % m) + rand(i, 0u)) / float(m);
    float jy = (float(s / m) + rand(i, 1u)) / float(m);
    vec3 d = f.corner.xyz + (float(i % w) + jx) * f.du.xyz + (float(i / w) + jy) * f.dv.xyz;
    Rays(f.rays[0]).v[slot] = Ray(vec4(f.eye.xyz, 0.0), vec4(normalize(d), uintBitsToFloat(0x7f800000u)));
    Paths(f.paths[0]).v[slot] = Path(vec4(1.0, 1.0, 1.0, 0.0), i, 0u, 0u, 0u);
}
