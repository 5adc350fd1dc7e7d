#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, vertex stage: the bundle projection of projection.glsl.
// Vertices are pulled from a storage buffer so that the same buffers serve
// the gather and the tessellation stages.
#define GLSL_SIDE
#include "shared.glsl"
#include "projection.glsl"

layout(std430, set = 0, binding = BINDING_VERTICES) readonly buffer Vertices {
    BundleVertex vertices[];
};
layout(std430, set = 0, binding = BINDING_RADIANCE_CACHE) readonly buffer RadianceCache {
    vec4 radiance_cache[];
};

layout(location = 0) out float out_depth;
layout(location = 1) out vec2 out_lightmap_uv;
layout(location = 2) flat out uint out_radiance_source;
layout(location = 3) flat out uint out_flags;
layout(location = 4) out vec3 out_vertex_radiance;

void main() {
    BundleVertex v = vertices[gl_VertexIndex];
    vec3 view = bundle_view(v.position);
    // The whole virtual screen, for every tile: the render area selects
    // the tile, so each ray is rasterized the same in any tiling.
    if (bundle.mode == MODE_POINT_FACE) {
        // A 90-degree frustum from the light; depth is the view-axis
        // distance over the far distance, linear in world space, so its
        // perspective-correct interpolation is exact.
        float far_distance = bundle.center_radius.w;
        float near_distance = far_distance * 1e-5;
        float a = far_distance / (far_distance - near_distance);
        gl_Position = vec4(view.x, view.y, a * (view.z - near_distance), view.z);
        out_depth = point_face_depth(view.z);
    } else {
        float depth = ortho_depth(view.z);
        gl_Position = vec4(ortho_ndc(view), depth, 1.0);
        out_depth = depth;
    }
    out_lightmap_uv = v.lightmap_uv;
    out_radiance_source = v.radiance_source;
    out_flags = v.flags;
    out_vertex_radiance = (v.flags & VERTEX_FLAG_PER_VERTEX_RADIANCE) != 0u
        ? radiance_cache[v.radiance_source].rgb
        : vec3(0.0);
}
