// Reading a bundle pass's linked lists, shared by the texel gather and the
// probe gather: the tile a point falls in, its list, depth quantization,
// and the helpers both use for direct light.

layout(std430, set = 0, binding = BINDING_HEADS) readonly buffer Heads {
    uint heads[];
};

// Depths are quantized to 30 bits, interpolated in float32 (24-bit
// mantissa): a surface closer than this is at the same depth.
const float DEPTH_EPSILON = 1.0 / 262144.0;

uint quantize_depth(float depth) {
    return min(uint(clamp(depth, 0.0, 1.0) * float(NODE_DEPTH_MAX)), uint(NODE_DEPTH_MAX));
}

uvec2 virtual_pixel_of(vec2 screen) {
    return uvec2(clamp(screen * float(bundle.virtual_resolution), vec2(0.0), vec2(bundle.virtual_resolution - 1u)));
}

// The list head of `virtual_pixel` in this pass's tile, or false when the
// pixel belongs to another tile's pass.
bool tile_pixel(uvec2 virtual_pixel, out uint head) {
    if (any(lessThan(virtual_pixel, bundle.tile_origin))
        || any(greaterThanEqual(virtual_pixel, bundle.tile_origin + bundle.tile_extent))) {
        return false;
    }
    uvec2 pixel = virtual_pixel - bundle.tile_origin;
    head = heads[pixel.y * bundle.tile_extent.x + pixel.x];
    return true;
}

// Whether any fragment of the list lies at a quantized depth in (lo, hi).
bool any_between(uint head, uint lo, uint hi) {
    FragmentPool pool = FragmentPool(bundle.pool_address);
    uint node_index = head;
    while (node_index != LIST_END) {
        FragmentNode node = pool.nodes[node_index];
        node_index = node.next;
        uint node_depth = node.key >> NODE_DEPTH_SHIFT;
        if (node_depth > lo && node_depth < hi) {
            return true;
        }
    }
    return false;
}

// Which cube face (+X, -X, +Y, -Y, +Z, -Z) a direction from a point light
// falls in: one face each, ties broken the same way everywhere.
uint cube_face(vec3 rel) {
    vec3 a = abs(rel);
    if (a.x >= a.y && a.x >= a.z) {
        return rel.x >= 0.0 ? 0u : 1u;
    }
    if (a.y >= a.z) {
        return rel.y >= 0.0 ? 2u : 3u;
    }
    return rel.z >= 0.0 ? 4u : 5u;
}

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
