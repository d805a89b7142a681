#version 460
// The top skip, a dispatch per pass (top_skip.glsl).
#include "top_skip.glsl"
