// Point and spot lights as the gathers read them.

layout(std430, set = 0, binding = BINDING_LIGHTS) readonly buffer Lights {
    LightParams lights[];
};

// The glTF KHR_lights_punctual falloff at `to_point` from the light:
// inverse square, the range window, and the spot cone. The probes see an
// emitter sample of area a as a disc of that area, a·cos θ_e / (d² + a/π),
// which stays finite at the surface.
float point_light_falloff(LightParams light, vec3 to_point) {
    float distance_squared = dot(to_point, to_point);
    float area = light.emitter_corner_area.w;
    if (area > 0.0) {
        float cos_emitter = dot(light.direction_cos_outer.xyz, to_point) * inversesqrt(distance_squared);
        return max(cos_emitter, 0.0) * area / (distance_squared + area * 0.31830989);
    }
    float range = light.position_range.w;
    float window = 1.0;
    if (range > 0.0) {
        float ratio = distance_squared / (range * range);
        window = clamp(1.0 - ratio * ratio, 0.0, 1.0);
    }
    float cone = 1.0;
    float cos_outer = light.direction_cos_outer.w;
    if (cos_outer > -1.5) {
        float cos_inner = light.intensity_cos_inner.w;
        float cd = dot(light.direction_cos_outer.xyz, to_point * inversesqrt(distance_squared));
        float t = clamp((cd - cos_outer) / max(cos_inner - cos_outer, 1e-3), 0.0, 1.0);
        cone = t * t;
    }
    return window * cone / distance_squared;
}

// The irradiance vector Φ of a unit-radiance triangle seen from `x`, its
// part in the hemisphere of `n`: ∫ ω cos θ_e / r² dA, by Lambert's formula
// ½ Σ γ_k ĉ_k over the edges of the triangle clipped to the hemisphere,
// exact however near; oriented so that n·Φ, the irradiance, is positive
// (as `triangle_irradiance_vector` in src/bake/lights.rs).
vec3 triangle_irradiance_vector(vec3 x, vec3 n, vec3 c0, vec3 c1, vec3 c2) {
    vec3 corners[3] = vec3[3](c0 - x, c1 - x, c2 - x);
    vec3 clipped[4];
    uint count = 0u;
    for (uint k = 0u; k < 3u; ++k) {
        vec3 a = corners[k];
        vec3 b = corners[(k + 1u) % 3u];
        float da = dot(a, n);
        float db = dot(b, n);
        if (da >= 0.0) {
            clipped[count++] = a;
        }
        if ((da >= 0.0) != (db >= 0.0)) {
            clipped[count++] = a + (b - a) * (da / (da - db));
        }
    }
    vec3 sum = vec3(0.0);
    for (uint k = 0u; k < count; ++k) {
        vec3 a = normalize(clipped[k]);
        vec3 b = normalize(clipped[(k + 1u) % count]);
        vec3 c = cross(a, b);
        float len = length(c);
        if (len > 1e-7) {
            sum += atan(len, dot(a, b)) * c / len;
        }
    }
    return dot(sum, n) < 0.0 ? -0.5 * sum : 0.5 * sum;
}

// The irradiance vector per unit intensity a light gives, unshadowed, at
// `x` whose hemisphere is that of `n`, `rel` = x minus the light's
// position: the falloff toward the light for a punctual light; for an
// emitter sample its share of its patch's Φ, on the side it emits to
// (as `light_irradiance_vector` in src/bake/lights.rs). The irradiance is
// its dot product with the normal.
vec3 light_irradiance_vector(LightParams light, vec3 x, vec3 n, vec3 rel) {
    float weight = light.emitter_corner_weight.w;
    if (weight > 0.0) {
        // In front of the sample, which sits just off its patch's plane: a
        // receiver on that plane (the emitter's own texels) gets nothing.
        if (dot(light.direction_cos_outer.xyz, rel) <= 0.0) {
            return vec3(0.0);
        }
        vec3 c0 = light.emitter_corner_weight.xyz;
        vec3 c1 = light.emitter_corner_area.xyz;
        vec3 c2 = light.emitter_corner.xyz;
        vec3 phi = triangle_irradiance_vector(x, n, c0, c1, c2);
        if (light.emitter_corner.w > 0.0) {
            // A parallelogram: its second triangle lies across c1–c2.
            phi += triangle_irradiance_vector(x, n, c1, c1 + c2 - c0, c2);
        }
        return weight * phi;
    }
    return -normalize(rel) * point_light_falloff(light, rel);
}
