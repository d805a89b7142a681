#version 460
#extension GL_EXT_ray_tracing : require
#extension GL_GOOGLE_include_directive : require
// The closest (or, for occlusion, the first accepted) hit: distance, triangle and barycentrics,
// which the driver reports in the same convention as gridray, p = (1-u-v) v0 + u v1 + v v2.
#include "khr_rt.glsl"

layout(location = 0) rayPayloadInEXT RtHit payload;
hitAttributeEXT vec2 bary;

void main() {
    payload = RtHit(gl_HitTEXT, uint(gl_PrimitiveID), bary.x, bary.y);
}
