// Tessellation as the bake applies it, and as a runtime must apply it to
// light its surfaces with the bake: the bundle pass's control and
// evaluation stages and the preview include this file, and
// src/bake/tessellation.rs is its line-for-line port for the receivers.
//
// A patch is one base triangle: three corners with world positions, unit
// normals, lightmap UVs and displacement UVs. Include after shared.glsl
// (for TessellationParams and the mode constants), and define
//
//     float tessellation_displacement_texel(TessellationParams t, vec2 uv);
//
// returning the red channel of the material's displacement texture at uv
// (bilinear, repeat): the bake reads it from a storage buffer, a runtime
// from its sampler.
//
// Levels: each edge's level comes from its world length alone,
// ceil(length / edge_length) clamped to [1, max_level], so the two
// triangles that share an edge agree on it (no cracks) in every bundle
// direction and at run time alike; the inner level is the largest outer
// level. Spacing is equal_spacing: integer levels.
//
// Domain: the evaluation stage declares `triangles, equal_spacing, cw` and
// weighs the corners by patch_coordinates(gl_TessCoord). With these, a
// patch of level 1 comes out as its base triangle, its vertices in their
// own order and winding (glTF's counter-clockwise fronts kept), so flat
// tessellation at level 1 rasterizes bit for bit as the base mesh does.
//
// Surface: flat (the base triangle), PN triangles (Vlachos et al. 2001:
// a cubic Bézier patch from the corners' positions and normals) or Phong
// tessellation (Boubekeur and Alexa 2008: the barycentric point blended by
// alpha with its projections onto the corners' tangent planes). The
// displacement, offset + factor × texture (the factor alone without a
// texture: KHR_materials_displacement, glTF issue #948), moves the point
// along the surface's interpolated normal (flat, Phong) or PN's quadratic
// normal. The normal of the result is that of the displaced surface
// itself, by central differences.

float tessellation_displacement_texel(TessellationParams t, vec2 uv);

struct PatchCorners {
    vec3 position[3];
    vec3 normal[3];
    vec2 lightmap_uv[3];
    vec2 displacement_uv[3];
};

// What evaluating a patch gives at one barycentric point.
struct PatchPoint {
    vec3 position;
    vec3 normal;
    vec2 lightmap_uv;
    float displacement;
};

float tessellation_edge_level(vec3 a, vec3 b, TessellationParams t) {
    return clamp(ceil(length(a - b) / t.edge_length), 1.0, t.max_level);
}

// The weights of corners 0, 1 and 2 at a tessellation coordinate.
vec3 patch_coordinates(vec3 tess_coord) {
    return tess_coord.yzx;
}

// xyz: gl_TessLevelOuter[0..2], the levels of the edges where the
// tessellation coordinate's x, y and z are 0, which patch_coordinates
// makes the edges from corner 0 to 1, 1 to 2 and 2 to 0; w: the inner
// level.
vec4 tessellation_levels(PatchCorners c, TessellationParams t) {
    float l01 = tessellation_edge_level(c.position[0], c.position[1], t);
    float l12 = tessellation_edge_level(c.position[1], c.position[2], t);
    float l20 = tessellation_edge_level(c.position[2], c.position[0], t);
    return vec4(l01, l12, l20, max(l01, max(l12, l20)));
}

// A PN triangle's edge control point next to corner i toward corner j.
vec3 pn_edge_point(PatchCorners c, int i, int j) {
    vec3 pi = c.position[i];
    vec3 pj = c.position[j];
    return (2.0 * pi + pj - dot(pj - pi, c.normal[i]) * c.normal[i]) / 3.0;
}

vec3 pn_position(PatchCorners c, vec3 b) {
    vec3 b210 = pn_edge_point(c, 0, 1);
    vec3 b120 = pn_edge_point(c, 1, 0);
    vec3 b021 = pn_edge_point(c, 1, 2);
    vec3 b012 = pn_edge_point(c, 2, 1);
    vec3 b102 = pn_edge_point(c, 2, 0);
    vec3 b201 = pn_edge_point(c, 0, 2);
    vec3 e = (b210 + b120 + b021 + b012 + b102 + b201) / 6.0;
    vec3 v = (c.position[0] + c.position[1] + c.position[2]) / 3.0;
    vec3 b111 = e + (e - v) * 0.5;
    float u = b.x;
    float w = b.y;
    float s = b.z;
    return c.position[0] * (u * u * u) + c.position[1] * (w * w * w) + c.position[2] * (s * s * s)
        + b210 * (3.0 * u * u * w) + b120 * (3.0 * u * w * w) + b201 * (3.0 * u * u * s)
        + b021 * (3.0 * w * w * s) + b102 * (3.0 * u * s * s) + b012 * (3.0 * w * s * s)
        + b111 * (6.0 * u * w * s);
}

// PN's quadratic normal control point between corners i and j.
vec3 pn_edge_normal(PatchCorners c, int i, int j) {
    vec3 edge = c.position[j] - c.position[i];
    float v = 2.0 * dot(edge, c.normal[i] + c.normal[j]) / max(dot(edge, edge), 1e-30);
    return normalize(c.normal[i] + c.normal[j] - v * edge);
}

// The direction displacement moves a point along.
vec3 patch_base_normal(PatchCorners c, uint mode, vec3 b) {
    if (mode == TESSELLATION_PN) {
        vec3 n = c.normal[0] * (b.x * b.x) + c.normal[1] * (b.y * b.y) + c.normal[2] * (b.z * b.z)
            + pn_edge_normal(c, 0, 1) * (b.x * b.y) + pn_edge_normal(c, 1, 2) * (b.y * b.z)
            + pn_edge_normal(c, 2, 0) * (b.z * b.x);
        return normalize(n);
    }
    return normalize(c.normal[0] * b.x + c.normal[1] * b.y + c.normal[2] * b.z);
}

// The undisplaced surface.
vec3 patch_surface(PatchCorners c, TessellationParams t, vec3 b) {
    vec3 flat_point = c.position[0] * b.x + c.position[1] * b.y + c.position[2] * b.z;
    if (t.mode == TESSELLATION_PN) {
        return pn_position(c, b);
    }
    if (t.mode == TESSELLATION_PHONG) {
        vec3 phong = vec3(0.0);
        for (int i = 0; i < 3; ++i) {
            vec3 projected = flat_point - dot(flat_point - c.position[i], c.normal[i]) * c.normal[i];
            phong += projected * b[i];
        }
        return mix(flat_point, phong, t.phong_alpha);
    }
    return flat_point;
}

float patch_displacement(PatchCorners c, TessellationParams t, vec3 b) {
    float value = 1.0;
    if (t.displacement_texture_offset != NO_DISPLACEMENT_TEXTURE) {
        vec2 uv = c.displacement_uv[0] * b.x + c.displacement_uv[1] * b.y + c.displacement_uv[2] * b.z;
        value = tessellation_displacement_texel(t, uv);
    }
    return t.displacement_offset + t.displacement_factor * value;
}

// The tessellated surface's point: what the bundle pass rasterizes.
vec3 patch_position(PatchCorners c, TessellationParams t, vec3 b) {
    vec3 p = patch_surface(c, t, b);
    float d = patch_displacement(c, t, b);
    return d == 0.0 ? p : p + d * patch_base_normal(c, t.mode, b);
}

// The unit normal of the tessellated surface, on the side of the base
// triangle's front face. Differences are taken around the corners'
// centroid so that they keep their precision far from the origin.
vec3 patch_normal(PatchCorners c, TessellationParams t, vec3 b) {
    vec3 centre = (c.position[0] + c.position[1] + c.position[2]) / 3.0;
    PatchCorners r = c;
    for (int i = 0; i < 3; ++i) {
        r.position[i] -= centre;
    }
    const float h = 1.0 / 256.0;
    vec3 du = patch_position(r, t, b + vec3(h, 0.0, -h)) - patch_position(r, t, b - vec3(h, 0.0, -h));
    vec3 dv = patch_position(r, t, b + vec3(0.0, h, -h)) - patch_position(r, t, b - vec3(0.0, h, -h));
    vec3 n = cross(du, dv);
    vec3 face = cross(r.position[1] - r.position[0], r.position[2] - r.position[0]);
    if (dot(n, n) <= 0.0) {
        n = face;
    }
    return normalize(dot(n, face) < 0.0 ? -n : n);
}

PatchPoint evaluate_patch(PatchCorners c, TessellationParams t, vec3 b) {
    PatchPoint point;
    point.position = patch_position(c, t, b);
    point.normal = patch_normal(c, t, b);
    point.lightmap_uv = c.lightmap_uv[0] * b.x + c.lightmap_uv[1] * b.y + c.lightmap_uv[2] * b.z;
    point.displacement = patch_displacement(c, t, b);
    return point;
}

// A normal packed as octahedral snorm16 × 2 (BundleVertex.normal).
vec3 unpack_octahedral_normal(uint packed) {
    vec2 p = unpackSnorm2x16(packed);
    vec3 n = vec3(p, 1.0 - abs(p.x) - abs(p.y));
    float t = max(-n.z, 0.0);
    n.x += n.x >= 0.0 ? -t : t;
    n.y += n.y >= 0.0 ? -t : t;
    return normalize(n);
}

