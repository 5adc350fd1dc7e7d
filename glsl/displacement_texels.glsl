// The bake's displacement textures: the red channels of every tessellated
// material's displacement texture, one float per texel, back to back, and
// tessellation.glsl's texture lookup on them. Define DISPLACEMENT_BINDING
// (the binding in the includer's set) first.

layout(std430, set = 0, binding = DISPLACEMENT_BINDING) readonly buffer DisplacementTexels {
    float displacement_texels[];
};

// Bilinear, texel centres at (i + 0.5) / size, repeat wrapping: as
// Texture::sample on the host.
float tessellation_displacement_texel(TessellationParams t, vec2 uv) {
    ivec2 size = ivec2(t.displacement_texture_width, t.displacement_texture_height);
    vec2 p = fract(uv) * vec2(size) - 0.5;
    vec2 base = floor(p);
    vec2 f = p - base;
    // fract keeps p at -0.5 or more, so base is -1 at the least.
    ivec2 i0 = (ivec2(base) + size) % size;
    ivec2 i1 = (i0 + 1) % size;
    uint offset = t.displacement_texture_offset;
    float t00 = displacement_texels[offset + uint(i0.y * size.x + i0.x)];
    float t10 = displacement_texels[offset + uint(i0.y * size.x + i1.x)];
    float t01 = displacement_texels[offset + uint(i1.y * size.x + i0.x)];
    float t11 = displacement_texels[offset + uint(i1.y * size.x + i1.x)];
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}
