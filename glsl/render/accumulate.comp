#version 460
// Path tracer pass 6, once per sample: each pixel's radiance of this sample added to the sum.
#include "path.glsl"

void main() {
    uint i = item_id();
    if (i >= f.size.z) return;
    Vec4s acc = Vec4s(f.accum);
    Vec4s s = Vec4s(f.sample_rgb);
    acc.v[i] += s.v[i];
    s.v[i] = vec4(0.0);
}
