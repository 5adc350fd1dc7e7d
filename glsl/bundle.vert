#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, vertex stage of untessellated meshes: the bundle projection
// of projection.glsl. Vertices are pulled from a storage buffer so that
// the same buffers serve the gather and the tessellation stages.
#define GLSL_SIDE
#include "shared.glsl"
#include "projection.glsl"
#include "transfer_atlas.glsl"

layout(std430, set = 0, binding = BINDING_VERTICES) readonly buffer Vertices {
    BundleVertex vertices[];
};
#include "radiance_cache.glsl"
#include "bundle_lightmaps.glsl"

layout(location = 0) out float out_depth;
layout(location = 1) out vec2 out_lightmap_uv;
layout(location = 2) flat out uvec3 out_lightmap;
layout(location = 3) flat out uint out_flags;
layout(location = 4) out vec3 out_vertex_radiance;
layout(location = 5) out vec2 out_material_uv;
layout(location = 6) flat out uint out_cut_out;

void main() {
    BundleVertex v = vertices[gl_VertexIndex];
    gl_Position = bundle_clip_position(v.position, out_depth);
    out_lightmap_uv = v.lightmap_uv;
    out_lightmap = lightmap_of(v);
    out_flags = v.flags;
    out_vertex_radiance = vec3(0.0);
    if ((v.flags & VERTEX_FLAG_PER_VERTEX_RADIANCE) != 0u) {
        out_vertex_radiance = cached_radiance(v.radiance_source);
        if (pass_uses_atlas() && (v.flags & VERTEX_FLAG_GLOSSY) != 0u) {
            out_vertex_radiance += atlas_transfer(v.radiance_source);
        }
    }
    out_material_uv = v.material_uv;
    out_cut_out = v.cut_out;
}
