#version 460
#extension GL_ARB_gpu_shader_fp64 : require
#define HAS_FP64 1
#define TWO_LEVEL 1
#define IRREGULAR 1
#include "traverse_body.glsl"
