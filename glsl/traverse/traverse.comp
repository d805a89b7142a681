#version 460
#define HAS_FP64 0
#include "traverse_body.glsl"
