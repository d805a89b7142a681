#version 460
#define HAS_FP64 0
#define TWO_LEVEL 1
#define IRREGULAR 1
#include "traverse_body.glsl"
