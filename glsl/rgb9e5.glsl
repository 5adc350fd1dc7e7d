// Shared-exponent HDR colour (the EXT_texture_shared_exponent RGB9E5
// format): three 9-bit mantissas and one 5-bit exponent in 32 bits, as the
// 12-byte fragment node requires. Values are clamped to [0, 65408].

const float RGB9E5_MAX = 65408.0;

uint pack_rgb9e5(vec3 rgb) {
    vec3 c = clamp(rgb, vec3(0.0), vec3(RGB9E5_MAX));
    float max_c = max(c.r, max(c.g, c.b));
    if (max_c <= 0.0) {
        return 0u;
    }
    int exponent = max(-16, int(floor(log2(max_c)))) + 16;
    float scale = exp2(float(exponent - 24));
    if (floor(max_c / scale + 0.5) >= 512.0) {
        exponent += 1;
        scale *= 2.0;
    }
    uvec3 m = uvec3(min(floor(c / scale + 0.5), vec3(511.0)));
    return m.r | (m.g << 9) | (m.b << 18) | (uint(exponent) << 27);
}

vec3 unpack_rgb9e5(uint packed) {
    float scale = exp2(float(int(packed >> 27) - 24));
    return vec3(packed & 511u, (packed >> 9) & 511u, (packed >> 18) & 511u) * scale;
}
