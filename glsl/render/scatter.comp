#version 460
// Path tracer pass 5: the live paths (and their next rays) moved to their scanned positions in
// the other queue; the new queue length written for the next bounce's traversal.
#include "path.glsl"

void main() {
    uint i = item_id();
    RoU32s scan = RoU32s(f.scan);
    if (i == 0u) {
        uint n = scan.v[pc.capacity];
        U32s work = U32s(f.work);
        work.v[0] = 0u;
        work.v[1] = n;
        U32s(f.stats).v[2u + pc.bounce + 1u] += n;
    }
    if (i >= pc.capacity || scan.v[i + 1u] == scan.v[i]) return;
    uint j = scan.v[i];
    uint nxt = 1u - pc.cur;
    Paths(f.paths[nxt]).v[j] = Paths(f.paths[pc.cur]).v[i];
    Rays(f.rays[nxt]).v[j] = Rays(f.rays[pc.cur]).v[i];
}
