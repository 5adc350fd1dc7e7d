// The specular lobe of glTF's metallic-roughness model (glTF 2.0,
// Appendix B): GGX distribution, Smith visibility, Schlick Fresnel, and
// Lambert's BRDF for the atlas check. src/bake/glossy.rs is its port.
#ifndef BRDF_GLSL
#define BRDF_GLSL

const float BRDF_PI = 3.14159265;

// f_r for light arriving from `wi` and leaving toward `wo` (unit vectors
// away from the surface) at a surface of normal `n`, without the cosine.
vec3 glossy_brdf(GlossyReceiver g, vec3 n, vec3 wi, vec3 wo) {
    float n_l = dot(n, wi);
    float n_v = dot(n, wo);
    if (n_l <= 0.0 || n_v <= 0.0) {
        return vec3(0.0);
    }
    if (g.model == GLOSSY_LAMBERT) {
        return g.f0_alpha.rgb / BRDF_PI;
    }
    float a2 = g.f0_alpha.w * g.f0_alpha.w;
    vec3 h = normalize(wi + wo);
    float n_h = max(dot(n, h), 0.0);
    float v_h = max(dot(wo, h), 0.0);
    float q = n_h * n_h * (a2 - 1.0) + 1.0;
    float distribution = a2 / (BRDF_PI * q * q);
    float visibility = 1.0
        / ((n_l + sqrt(a2 + (1.0 - a2) * n_l * n_l)) * (n_v + sqrt(a2 + (1.0 - a2) * n_v * n_v)));
    // Clamped: pow of a negative base (v_h rounded past 1) is undefined.
    vec3 fresnel = g.f0_alpha.rgb + (1.0 - g.f0_alpha.rgb) * pow(clamp(1.0 - v_h, 0.0, 1.0), 5.0);
    return fresnel * (distribution * visibility);
}

#endif
