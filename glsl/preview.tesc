#version 450
// Preview, tessellation control: the bake's levels (tessellation.glsl).
#define GLSL_SIDE
#define PREVIEW_SIDE
#include "shared.glsl"
#include "tessellation.glsl"
#include "preview_vertices.glsl"

layout(vertices = PATCH_CONTROL_POINTS) out;

layout(location = 0) in uint in_vertex[];
layout(location = 0) out uint out_vertex[];

void main() {
    out_vertex[gl_InvocationID] = in_vertex[gl_InvocationID];
    if (gl_InvocationID == 0) {
        PatchCorners c = preview_patch_corners(in_vertex[0], in_vertex[1], in_vertex[2]);
        vec4 levels = tessellation_levels(c, tessellation_params[vertices[in_vertex[0]].tessellation]);
        gl_TessLevelOuter[0] = levels.x;
        gl_TessLevelOuter[1] = levels.y;
        gl_TessLevelOuter[2] = levels.z;
        gl_TessLevelInner[0] = levels.w;
    }
}
