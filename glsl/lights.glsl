// Point and spot lights as the gathers read them.

// As vec4 texels, LIGHT_BYTES / 16 per light: lavapipe fetches texels with
// vector gathers, where it reads a storage buffer lane by lane, one word
// at a time (BENCHMARKS round eight), even at an index every lane shares.
layout(set = 0, binding = BINDING_LIGHTS) uniform samplerBuffer light_texels;

LightParams light_params(uint light) {
    int t = int(light) * (LIGHT_BYTES / 16);
    return LightParams(texelFetch(light_texels, t), texelFetch(light_texels, t + 1), texelFetch(light_texels, t + 2),
                       texelFetch(light_texels, t + 3), texelFetch(light_texels, t + 4), texelFetch(light_texels, t + 5),
                       texelFetch(light_texels, t + 6), texelFetch(light_texels, t + 7));
}

// The face of the light's cube that the offset `rel` from it falls in
// (cube_face in its turned frame). Every face pass of the cube computes
// the same frame from the same words, so each point lies in one face.
uint light_cube_face(LightParams light, vec3 rel) {
    vec3 x = light.cube_x.xyz;
    vec3 y = light.cube_y.xyz;
    return cube_face(vec3(dot(rel, x), dot(rel, y), dot(rel, cross(x, y))));
}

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

// Lambert's term of the polygon edge a → b seen from the origin: the
// angle it subtends, along the normal of the plane through it.
vec3 edge_term(vec3 a, vec3 b) {
    a = normalize(a);
    b = normalize(b);
    vec3 c = cross(a, b);
    float len = length(c);
    return len > 1e-7 ? atan(len, dot(a, b)) * (c / len) : vec3(0.0);
}

// The edge a → b of a convex polygon clipped to the hemisphere of `n`: its
// part above the plane adds its term to `sum`; where it leaves (or enters)
// the hemisphere, the crossing is kept, for the edge along the plane that
// closes the clipped polygon.
void clipped_edge(vec3 a, vec3 b, vec3 n, inout vec3 sum, inout vec3 exit_point, inout vec3 entry_point) {
    float da = dot(a, n);
    float db = dot(b, n);
    bool above_a = da >= 0.0;
    bool above_b = db >= 0.0;
    vec3 crossing = a + (b - a) * (da / (da - db));
    exit_point = above_a && !above_b ? crossing : exit_point;
    entry_point = !above_a && above_b ? crossing : entry_point;
    vec3 term = edge_term(above_a ? a : crossing, above_b ? b : crossing);
    sum += above_a || above_b ? term : vec3(0.0);
}

// The irradiance vector Φ of a unit-radiance convex quad q0 q1 q2 q3 (a
// triangle where two corners coincide) seen from `x`, its part in the
// hemisphere of `n`: ∫ ω cos θ_e / r² dA, by Lambert's formula ½ Σ γ_k ĉ_k
// over the edges of the quad clipped to the hemisphere, exact however near;
// oriented so that n·Φ, the irradiance, is positive (as the sum over its
// triangles of `triangle_irradiance_vector` in src/bake/lights.rs). Written
// without branches or arrays indexed per lane: lavapipe runs both sides of
// a branch, and a loop over a triangle's clipped corners in an array made
// the Cornell box's light passes gather 30% slower (BENCHMARKS round twelve).
vec3 quad_irradiance_vector(vec3 x, vec3 n, vec3 q0, vec3 q1, vec3 q2, vec3 q3) {
    q0 -= x;
    q1 -= x;
    q2 -= x;
    q3 -= x;
    vec3 sum = vec3(0.0);
    // Unclipped, both stay at n and their edge adds nothing.
    vec3 exit_point = n;
    vec3 entry_point = n;
    clipped_edge(q0, q1, n, sum, exit_point, entry_point);
    clipped_edge(q1, q2, n, sum, exit_point, entry_point);
    clipped_edge(q2, q3, n, sum, exit_point, entry_point);
    clipped_edge(q3, q0, n, sum, exit_point, entry_point);
    sum += edge_term(exit_point, entry_point);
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
        // A parallelogram's fourth corner lies across c1–c2; a triangle's
        // quad repeats c2.
        vec3 c3 = light.emitter_corner.w > 0.0 ? c1 + c2 - c0 : c2;
        return weight * quad_irradiance_vector(x, n, c0, c1, c3, c2);
    }
    return -normalize(rel) * point_light_falloff(light, rel);
}
