#version 450
// Busy work that keeps every SM occupied: a dependent multiply-add chain per invocation. Used only
// to bring a GPU out of its idle clocks before a timed measurement; its result is never used
// (the store is unreachable in practice but keeps the loop from being removed).
layout(local_size_x_id = 0, local_size_y_id = 1) in;
layout(std430, binding = 0) buffer Sink { float sink[]; };
layout(push_constant) uniform Push { uint iters; } pc;

void main() {
    float x = float(gl_GlobalInvocationID.x) * 1e-7;
    for (uint i = 0u; i < pc.iters; i++) {
        x = x * 0.9999999 + 1e-7;
    }
    if (x == 12345.678) sink[0] = x;
}
