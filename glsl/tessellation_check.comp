#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// The device's tessellated surface at chosen points, by the very function
// the bundle pass's evaluation stage calls, for the host to compare with
// its port (src/bake/tessellation_check.rs). BundlePush::texel_count is
// the number of queries.
#define GLSL_SIDE
#include "shared.glsl"
#include "tessellation.glsl"
#include "bundle_vertices.glsl"
#define DISPLACEMENT_BINDING BINDING_DISPLACEMENT
#include "displacement_texels.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_PATCH_QUERIES) readonly buffer PatchQueries {
    PatchQuery queries[];
};
layout(std430, set = 0, binding = BINDING_PATCH_POINTS) writeonly buffer PatchPoints {
    vec4 points[];
};

void main() {
    uint index = gl_GlobalInvocationID.x;
    if (index >= bundle.texel_count) {
        return;
    }
    PatchQuery q = queries[index];
    PatchCorners c = bundle_patch_corners(q.vertices.x, q.vertices.y, q.vertices.z);
    TessellationParams t = tessellation_params[vertices[q.vertices.x].tessellation];
    points[index] = vec4(patch_position(c, t, q.coordinates.xyz), 0.0);
}
