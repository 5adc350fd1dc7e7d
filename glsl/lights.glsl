// Point and spot lights as the gathers read them.

layout(std430, set = 0, binding = BINDING_LIGHTS) readonly buffer Lights {
    LightParams lights[];
};

// The glTF KHR_lights_punctual falloff at `to_point` from the light:
// inverse square, the range window, and the spot cone.
float point_light_falloff(LightParams light, vec3 to_point) {
    float distance_squared = dot(to_point, to_point);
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
