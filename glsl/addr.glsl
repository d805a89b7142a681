#ifndef ADDR_GLSL
#define ADDR_GLSL
// Buffer references: the arrays that grow with the scene (vertices, indices, per-triangle counts,
// cell/triangle pairs, sorted references) are reached through device addresses passed in push
// constants as uvec2, so no storage-binding limit caps the scene; small fixed-size buffers
// (parameters, cells, histograms) stay bound.
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
layout(buffer_reference, std430, buffer_reference_align = 4) buffer U32s { uint v[]; };
layout(buffer_reference, std430, buffer_reference_align = 4) readonly restrict buffer RoU32s { uint v[]; };
layout(buffer_reference, std430, buffer_reference_align = 4) readonly restrict buffer RoF32s { float v[]; };
#endif
