// The bake's displacement textures: the red channels of every tessellated
// material's displacement texture, one float per texel, back to back, and
// tessellation.glsl's texture lookup on them. Define DISPLACEMENT_BINDING
// (the binding in the includer's set) first.
#include "bilinear.glsl"

layout(std430, set = 0, binding = DISPLACEMENT_BINDING) readonly buffer DisplacementTexels {
    float displacement_texels[];
};

float tessellation_displacement_texel(TessellationParams t, vec2 uv) {
    BilinearTaps taps = bilinear_repeat_taps(uvec2(t.displacement_texture_width, t.displacement_texture_height), uv);
    uint offset = t.displacement_texture_offset;
    return bilinear_blend(taps,
        displacement_texels[offset + taps.texel00], displacement_texels[offset + taps.texel10],
        displacement_texels[offset + taps.texel01], displacement_texels[offset + taps.texel11]);
}
