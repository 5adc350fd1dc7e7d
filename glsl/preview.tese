#version 450
// Preview, tessellation evaluation: the tessellated surface of the bake
// (tessellation.glsl), with preview.vert's outputs interpolated from the
// corners.
#define GLSL_SIDE
#define PREVIEW_SIDE
#include "shared.glsl"
#include "tessellation.glsl"
#include "preview_vertices.glsl"
#define DISPLACEMENT_BINDING PREVIEW_BINDING_DISPLACEMENT
#include "displacement_texels.glsl"

layout(triangles, equal_spacing, cw) in;

layout(location = 0) in uint in_vertex[];

layout(location = 0) out vec2 out_material_uv;
layout(location = 1) out vec2 out_lightmap_uv;
layout(location = 2) flat out uint out_material;
layout(location = 3) flat out uint out_lightmap;
layout(location = 4) out vec4 out_color;

void main() {
    vec3 b = patch_coordinates(gl_TessCoord);
    PatchCorners c = preview_patch_corners(in_vertex[0], in_vertex[1], in_vertex[2]);
    PreviewVertex v[3] = PreviewVertex[3](vertices[in_vertex[0]], vertices[in_vertex[1]], vertices[in_vertex[2]]);
    vec3 position = patch_position(c, tessellation_params[v[0].tessellation], b);
    gl_Position = preview.view_projection * vec4(position, 1.0);
    out_material_uv = v[0].material_uv * b.x + v[1].material_uv * b.y + v[2].material_uv * b.z;
    out_lightmap_uv = c.lightmap_uv[0] * b.x + c.lightmap_uv[1] * b.y + c.lightmap_uv[2] * b.z;
    out_material = v[0].material;
    out_lightmap = v[0].lightmap;
    out_color = v[0].color * b.x + v[1].color * b.y + v[2].color * b.z;
}
