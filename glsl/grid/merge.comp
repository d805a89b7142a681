#version 460
// The merge rounds, one dispatch each, and the owners pass (merge.glsl).
#include "merge.glsl"
