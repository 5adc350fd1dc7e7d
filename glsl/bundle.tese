#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, tessellation evaluation: each generated vertex is the
// tessellated surface's point (tessellation.glsl), projected as bundle.vert
// projects base vertices, with the same outputs for bundle.frag. The
// lightmap UV, base colour UV and per-vertex radiance interpolate the
// corners'.
#define GLSL_SIDE
#include "shared.glsl"
#include "projection.glsl"
#include "tessellation.glsl"
#include "bundle_vertices.glsl"
#define DISPLACEMENT_BINDING BINDING_DISPLACEMENT
#include "displacement_texels.glsl"
#include "transfer_atlas.glsl"

layout(triangles, equal_spacing, cw) in;

#include "radiance_cache.glsl"
#include "bundle_lightmaps.glsl"

layout(location = 0) in uint in_vertex[];

layout(location = 0) out float out_depth;
layout(location = 1) out vec2 out_lightmap_uv;
layout(location = 2) flat out uvec3 out_lightmap;
layout(location = 3) flat out uint out_flags;
layout(location = 4) out vec3 out_vertex_radiance;
layout(location = 5) out vec2 out_material_uv;
layout(location = 6) flat out uint out_cut_out;

void main() {
    vec3 b = patch_coordinates(gl_TessCoord);
    PatchCorners c = bundle_patch_corners(in_vertex[0], in_vertex[1], in_vertex[2]);
    BundleVertex first = vertices[in_vertex[0]];
    vec3 position = patch_position(c, tessellation_params[first.tessellation], b);
    gl_Position = bundle_clip_position(position, out_depth);
    out_lightmap_uv = c.lightmap_uv[0] * b.x + c.lightmap_uv[1] * b.y + c.lightmap_uv[2] * b.z;
    out_material_uv = vertices[in_vertex[0]].material_uv * b.x + vertices[in_vertex[1]].material_uv * b.y
        + vertices[in_vertex[2]].material_uv * b.z;
    out_cut_out = first.cut_out;
    out_lightmap = lightmap_of(first);
    out_flags = first.flags;
    out_vertex_radiance = vec3(0.0);
    if ((first.flags & VERTEX_FLAG_PER_VERTEX_RADIANCE) != 0u) {
        bool glossy = pass_uses_atlas() && (first.flags & VERTEX_FLAG_GLOSSY) != 0u;
        for (int i = 0; i < 3; ++i) {
            uint entry = vertices[in_vertex[i]].radiance_source;
            vec3 transfer = glossy ? atlas_transfer(entry) : vec3(0.0);
            out_vertex_radiance += (cached_radiance(entry) + transfer) * b[i];
        }
    }
}
