// The preview vertices as its tessellation stages read them: a patch's
// corners from three vertex indices, as bundle_vertices.glsl reads the
// bake's. Include after tessellation.glsl.

layout(std430, set = 0, binding = PREVIEW_BINDING_VERTICES) readonly buffer Vertices {
    PreviewVertex vertices[];
};
layout(std430, set = 0, binding = PREVIEW_BINDING_TESSELLATION) readonly buffer Tessellation {
    TessellationParams tessellation_params[];
};

PatchCorners preview_patch_corners(uint v0, uint v1, uint v2) {
    uint indices[3] = uint[3](v0, v1, v2);
    PatchCorners c;
    for (int i = 0; i < 3; ++i) {
        PreviewVertex v = vertices[indices[i]];
        c.position[i] = v.position;
        c.normal[i] = v.normal;
        c.lightmap_uv[i] = v.lightmap_uv;
        c.displacement_uv[i] = v.displacement_uv;
    }
    return c;
}
