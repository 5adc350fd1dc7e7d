#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, tessellation control: the levels of tessellation.glsl, from
// world edge lengths only, so they are the same in every bundle direction
// and on both sides of every edge. A patch's material is its first
// vertex's (an imported vertex belongs to one primitive).
#define GLSL_SIDE
#include "shared.glsl"
#include "tessellation.glsl"
#include "bundle_vertices.glsl"

layout(vertices = PATCH_CONTROL_POINTS) out;

layout(location = 0) in uint in_vertex[];
layout(location = 0) out uint out_vertex[];

void main() {
    out_vertex[gl_InvocationID] = in_vertex[gl_InvocationID];
    if (gl_InvocationID == 0) {
        PatchCorners c = bundle_patch_corners(in_vertex[0], in_vertex[1], in_vertex[2]);
        vec4 levels = tessellation_levels(c, tessellation_params[vertices[in_vertex[0]].tessellation]);
        gl_TessLevelOuter[0] = levels.x;
        gl_TessLevelOuter[1] = levels.y;
        gl_TessLevelOuter[2] = levels.z;
        gl_TessLevelInner[0] = levels.w;
    }
}
