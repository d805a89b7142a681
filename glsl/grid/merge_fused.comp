#version 460
// Every merge round of a small build in one dispatch, a workgroup per top cell (merge.glsl).
#define FUSED 1
#include "merge.glsl"
