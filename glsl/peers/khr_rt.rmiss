#version 460
#extension GL_EXT_ray_tracing : require
#extension GL_GOOGLE_include_directive : require
#include "khr_rt.glsl"

layout(location = 0) rayPayloadInEXT RtHit payload;

void main() {
    payload = RtHit(1.0 / 0.0, 0xffffffffu, 0.0, 0.0);
}
