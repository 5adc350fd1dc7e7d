// Alpha-tested (MASK) materials in the bundle pass: a fragment whose alpha,
// baseColorFactor.a × baseColorTexture.a (bilinear, as a runtime samples
// it), is below the material's alphaCutoff is no surface and is never
// appended. src/bake/cut_outs.rs is the host's port, which the texel stage
// and the texel-major tracer use.
#include "bilinear.glsl"

layout(std430, set = 0, binding = BINDING_CUT_OUTS) readonly buffer CutOuts {
    CutOutParams cut_outs[];
};
layout(std430, set = 0, binding = BINDING_CUT_OUT_TEXELS) readonly buffer CutOutTexels {
    float cut_out_alpha[];
};

bool is_cut_away(uint cut_out, vec2 material_uv) {
    CutOutParams c = cut_outs[cut_out];
    float alpha = c.alpha_factor;
    if (c.texture_offset != NO_CUT_OUT_TEXTURE) {
        BilinearTaps taps = bilinear_repeat_taps(uvec2(c.texture_width, c.texture_height), material_uv);
        uint offset = c.texture_offset;
        alpha *= bilinear_blend(taps,
            cut_out_alpha[offset + taps.texel00], cut_out_alpha[offset + taps.texel10],
            cut_out_alpha[offset + taps.texel01], cut_out_alpha[offset + taps.texel11]);
    }
    return alpha < c.alpha_cutoff;
}
