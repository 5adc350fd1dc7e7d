#version 450
// Preview shading: albedo × E/π + emission, E from the surface's lightmap
// (bilinear), exposure, the ACES filmic curve (Narkowicz's fit), sRGB.
#define GLSL_SIDE
#define PREVIEW_SIDE
#include "shared.glsl"

layout(std430, set = 0, binding = PREVIEW_BINDING_MATERIALS) readonly buffer Materials {
    PreviewMaterial materials[];
};
layout(std430, set = 0, binding = PREVIEW_BINDING_TEXTURES) readonly buffer Textures {
    vec4 texture_texels[];
};
layout(std430, set = 0, binding = PREVIEW_BINDING_LIGHTMAPS) readonly buffer Lightmaps {
    LightmapInfo lightmaps[];
};
layout(std430, set = 0, binding = PREVIEW_BINDING_IRRADIANCE) readonly buffer Irradiance {
    vec4 irradiance[];
};


layout(location = 0) in vec2 in_material_uv;
layout(location = 1) in vec2 in_lightmap_uv;
layout(location = 2) flat in uint in_material;
layout(location = 3) flat in uint in_lightmap;
layout(location = 4) in vec4 in_color;

layout(location = 0) out vec4 out_color;

vec3 lightmap_texel(LightmapInfo info, int x, int y) {
    x = clamp(x, 0, int(info.width) - 1);
    y = clamp(y, 0, int(info.height) - 1);
    return irradiance[info.cache_offset + uint(y) * info.width + uint(x)].rgb;
}

vec3 lightmap_irradiance(uint lightmap, vec2 uv) {
    LightmapInfo info = lightmaps[lightmap];
    vec2 p = uv * vec2(info.width, info.height) - 0.5;
    vec2 base = floor(p);
    vec2 f = p - base;
    int x = int(base.x);
    int y = int(base.y);
    vec3 top = mix(lightmap_texel(info, x, y), lightmap_texel(info, x + 1, y), f.x);
    vec3 bottom = mix(lightmap_texel(info, x, y + 1), lightmap_texel(info, x + 1, y + 1), f.x);
    return mix(top, bottom, f.y);
}

// Bilinear with repeat, texel centres at (i + 0.5) / size, of the texture
// whose first texel is `offset` in the texture buffer.
vec4 sample_texture(uint offset, uint width, uint height, vec2 uv) {
    vec2 p = uv * vec2(width, height) - 0.5;
    vec2 base = floor(p);
    vec2 f = p - base;
    ivec2 size = ivec2(width, height);
    ivec2 i0 = ivec2(base);
    vec4 t[4];
    for (int k = 0; k < 4; ++k) {
        ivec2 c = (i0 + ivec2(k & 1, k >> 1)) % size;
        c += size * ivec2(lessThan(c, ivec2(0)));
        t[k] = texture_texels[offset + uint(c.y * size.x + c.x)];
    }
    return mix(mix(t[0], t[1], f.x), mix(t[2], t[3], f.x), f.y);
}

vec3 aces(vec3 x) {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

vec3 srgb(vec3 linear) {
    return mix(linear * 12.92, 1.055 * pow(linear, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), linear));
}

void main() {
    PreviewMaterial m = materials[in_material];
    // Alpha-tested materials: holes as the bake cuts them (cut_outs.glsl).
    if (m.alpha_cutoff > 0.0) {
        float alpha = m.base_color.a;
        if (m.texture_offset != PREVIEW_NO_TEXTURE) {
            alpha *= sample_texture(m.texture_offset, m.texture_width, m.texture_height, in_material_uv).a;
        }
        if (alpha < m.alpha_cutoff) {
            discard;
        }
    }
    bool two_sided = m.emissive_two_sided.w > 0.5;
    vec3 e = in_lightmap != PREVIEW_NO_LIGHTMAP
        ? lightmap_irradiance(in_lightmap, in_lightmap_uv)
        : vec3(preview.fallback_irradiance);
    vec3 color;
    if (preview.mode == PREVIEW_MODE_TEXELS) {
        if (in_lightmap == PREVIEW_NO_LIGHTMAP) {
            color = vec3(0.15, 0.0, 0.15);
        } else {
            LightmapInfo info = lightmaps[in_lightmap];
            ivec2 texel = clamp(ivec2(floor(in_lightmap_uv * vec2(info.width, info.height))),
                                ivec2(0), ivec2(info.width, info.height) - 1);
            bool valid = irradiance[info.cache_offset + uint(texel.y) * info.width + uint(texel.x)].a > 0.5;
            color = !valid ? vec3(0.9, 0.1, 0.05)
                : ((texel.x + texel.y) & 1) == 0 ? vec3(0.9, 0.9, 0.9) : vec3(0.2, 0.4, 0.9);
        }
        out_color = vec4(color, 1.0);
        return;
    }
    if (preview.mode == PREVIEW_MODE_IRRADIANCE) {
        color = e;
    } else {
        vec4 base = m.base_color * in_color;
        if (m.texture_offset != PREVIEW_NO_TEXTURE) {
            base *= sample_texture(m.texture_offset, m.texture_width, m.texture_height, in_material_uv);
        }
        vec3 emission = m.emissive_two_sided.rgb;
        if (m.emissive_texture_offset != PREVIEW_NO_TEXTURE) {
            emission *= sample_texture(
                m.emissive_texture_offset, m.emissive_texture_width, m.emissive_texture_height, in_material_uv).rgb;
        }
        vec3 albedo = clamp(base.rgb * (1.0 - m.metallic), 0.0, 1.0);
        color = albedo * e / 3.14159265 + emission;
    }
    // The back of a one-sided surface carries no light (as in the bake).
    if (!gl_FrontFacing && !two_sided) {
        color = vec3(0.0);
    }
    out_color = vec4(srgb(aces(color * preview.exposure)), 1.0);
}
