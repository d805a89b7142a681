#version 460
// The top skip of a small top grid in one dispatch (top_skip.glsl).
#define FUSED 1
#include "top_skip.glsl"
