#version 450
// Preview: a conventional perspective render of the baked scene.
#define GLSL_SIDE
#define PREVIEW_SIDE
#include "shared.glsl"

layout(std430, set = 0, binding = PREVIEW_BINDING_VERTICES) readonly buffer Vertices {
    PreviewVertex vertices[];
};


layout(location = 0) out vec2 out_material_uv;
layout(location = 1) out vec2 out_lightmap_uv;
layout(location = 2) flat out uint out_material;
layout(location = 3) flat out uint out_lightmap;
layout(location = 4) out vec4 out_color;

void main() {
    PreviewVertex v = vertices[gl_VertexIndex];
    gl_Position = preview.view_projection * vec4(v.position, 1.0);
    out_material_uv = v.material_uv;
    out_lightmap_uv = v.lightmap_uv;
    out_material = v.material;
    out_lightmap = v.lightmap;
    out_color = v.color;
}
