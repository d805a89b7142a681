#version 460
// Path tracer pass 4 (with the scan and the scatter, the compaction): every unoccluded shadow
// ray adds its light to its pixel; slots past the queue get no live flag.
#include "path.glsl"

void main() {
    uint i = item_id();
    if (i > pc.capacity) return;
    uint queued = U32s(f.work).v[1];
    U32s scan = U32s(f.scan);
    if (i >= queued) {
        scan.v[i] = 0u;
        return;
    }
    vec4 c = Vec4s(f.shadow_rgb).v[i];
    if (c.w > 0.0) {
        uint id = Hits(f.shadow_hits).v[i].id;
        if (id == CUT_ID) atomicAdd(U32s(f.stats).v[0], 1u);
        if (id == NO_HIT) {
            uint px = Paths(f.paths[pc.cur]).v[i].pixel;
            Vec4s(f.sample_rgb).v[px] += vec4(c.rgb, 0.0);
        }
    }
}
