// Bilinear lookup with repeat wrapping, texel centres at (i + 0.5) / size,
// as Texture::sample on the host (src/bake/bilinear.rs is its port): the
// four texels to blend, row-major from the texture's first, and the
// blend's fractions.
#ifndef BILINEAR_GLSL
#define BILINEAR_GLSL

struct BilinearTaps {
    uint texel00;
    uint texel10;
    uint texel01;
    uint texel11;
    vec2 f;
};

BilinearTaps bilinear_repeat_taps(uvec2 extent, vec2 uv) {
    ivec2 size = ivec2(extent);
    vec2 p = fract(uv) * vec2(size) - 0.5;
    vec2 base = floor(p);
    // fract keeps p at -0.5 or more, so base is -1 at the least.
    ivec2 i0 = (ivec2(base) + size) % size;
    ivec2 i1 = (i0 + 1) % size;
    BilinearTaps taps;
    taps.texel00 = uint(i0.y * size.x + i0.x);
    taps.texel10 = uint(i0.y * size.x + i1.x);
    taps.texel01 = uint(i1.y * size.x + i0.x);
    taps.texel11 = uint(i1.y * size.x + i1.x);
    taps.f = p - base;
    return taps;
}

float bilinear_blend(BilinearTaps taps, float t00, float t10, float t01, float t11) {
    return mix(mix(t00, t10, taps.f.x), mix(t01, t11, taps.f.x), taps.f.y);
}

#endif
