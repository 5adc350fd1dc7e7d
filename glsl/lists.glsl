// Reading a bundle pass's linked lists, for every gather: the pass's
// overflow flag, the list of a virtual pixel in this pass's tile, the
// nearest-fragment walk, the radiance a ray meets, and the shadow tests of
// light passes, which keep one depth per pixel instead of a list.
// Include after projection.glsl.

layout(std430, set = 0, binding = BINDING_HEADS) readonly buffer Heads {
    uint heads[];
};
layout(std430, set = 0, binding = BINDING_FRAGMENT_COUNTER) readonly buffer FragmentCounter {
    uint fragment_count;
    uint apron_fragment_count;
};
// The pool's nodes as texels of three words (SPECIALIZATION_FRAGMENT_NODES):
// lavapipe fetches texels with vector gathers where it reads memory by
// device address lane by lane, one word at a time (the 0.34 M-texel
// hall's gather: a fifth less time). Bound in either case; read only when
// the device's texel buffers hold the whole pool.
layout(constant_id = SPECIALIZATION_FRAGMENT_NODES) const uint NODES_AS_TEXELS = 0u;
layout(set = 0, binding = BINDING_FRAGMENT_NODES) uniform usamplerBuffer fragment_node_texels;

FragmentNode fragment_node(uint index) {
    if (NODES_AS_TEXELS != 0u) {
        uvec3 node = texelFetch(fragment_node_texels, int(index)).xyz;
        return FragmentNode(node.x, node.y, node.z);
    }
    return FragmentPool(bundle.pool_address).nodes[index];
}

layout(std430, set = 0, binding = BINDING_SKY_RADIANCE) readonly buffer SkyRadiance {
    vec4 sky_radiance[]; // per direction: along +d, then along -d
};

// An overflowed pass dropped fragments, so its lists are incomplete and
// nobody gathers from it: the host redoes it as smaller tiles.
bool pass_overflowed() {
    return fragment_count > bundle.node_capacity;
}

// The list head of `virtual_pixel` in this pass's tile or its apron, or
// false beyond them: for a receiver the tile gathers, the rays around the
// one it takes (shared.glsl, MODE_FLAG_APRON_*).
bool raster_pixel(uvec2 virtual_pixel, out uint head) {
    uvec2 origin = raster_origin();
    uvec2 extent = raster_extent();
    if (any(lessThan(virtual_pixel, origin)) || any(greaterThanEqual(virtual_pixel, origin + extent))) {
        return false;
    }
    uvec2 pixel = virtual_pixel - origin;
    head = heads[pixel.y * extent.x + pixel.x];
    return true;
}

// The list head of `virtual_pixel` in this pass's tile, or false when the
// pixel belongs to another tile's pass.
bool tile_pixel(uvec2 virtual_pixel, out uint head) {
    return in_tile(virtual_pixel) && raster_pixel(virtual_pixel, head);
}

// The first surface a ray meets.
struct ListHit {
    bool found;
    uint key;
    uint radiance;
};

// Whether a fragment (its node's key) faces a ray along +axis_d (along_d)
// or against it, or is two-sided: what the ray meets of it is its front.
bool faces_ray(uint key, bool along_d) {
    bool back_facing_along_d = (key & NODE_BACK_FACING_BIT) != 0u;
    return (along_d ? !back_facing_along_d : back_facing_along_d) || (key & NODE_TWO_SIDED_BIT) != 0u;
}

// Whether `virtual_pixel` lies in this pass's tile or one pixel beside it:
// a receiver whose own pixel does not can take none of the 3 × 3 around
// it from this pass, and leaves before searching them (with tiles, most
// receivers of a pass are in another tile's).
bool near_tile(uvec2 virtual_pixel) {
    ivec2 pixel = ivec2(virtual_pixel) - ivec2(bundle.tile_origin);
    return all(greaterThanEqual(pixel, ivec2(-1))) && all(lessThanEqual(pixel, ivec2(bundle.tile_extent)));
}

// The nearest fragment of a list ahead of a ray origin. The ray runs along
// +axis_d (along_d) or against it; a fragment that faces the ray, or is
// two-sided (an occluder from either side), must lie beyond front_bound,
// one that faces away beyond back_bound (quantized depths). Lists are
// unsorted, so this is a full search; ties in depth are broken by the
// radiance word, so the result does not depend on the (non-deterministic)
// order in which fragments were appended.
ListHit nearest_fragment(uint head, bool along_d, uint front_bound, uint back_bound) {
    ListHit hit = ListHit(false, 0u, 0u);
    uint node_index = head;
    while (node_index != LIST_END) {
        FragmentNode node = fragment_node(node_index);
        node_index = node.next;
        uint node_depth = node.key >> NODE_DEPTH_SHIFT;
        uint bound = faces_ray(node.key, along_d) ? front_bound : back_bound;
        bool ahead = along_d ? node_depth > bound : node_depth < bound;
        if (!ahead) {
            continue;
        }
        bool better = !hit.found
            || (along_d ? node.key < hit.key : node.key > hit.key)
            || (node.key == hit.key && node.radiance < hit.radiance);
        if (better) {
            hit = ListHit(true, node.key, node.radiance);
        }
    }
    return hit;
}

// The fragment of a list facing a ray along +axis_d (along_d) or against
// it whose depth lies nearest `target`, within low..high (quantized
// depths), ties broken by the radiance word as in nearest_fragment; none
// where no fragment does.
ListHit fragment_at_depth(uint head, bool along_d, uint target, uint low, uint high) {
    ListHit found = ListHit(false, 0u, 0u);
    uint found_gap = 0xffffffffu;
    uint node_index = head;
    while (node_index != LIST_END) {
        FragmentNode node = fragment_node(node_index);
        node_index = node.next;
        uint node_depth = node.key >> NODE_DEPTH_SHIFT;
        if (!faces_ray(node.key, along_d) || node_depth < low || node_depth > high) {
            continue;
        }
        uint gap = node_depth > target ? node_depth - target : target - node_depth;
        if (gap < found_gap || (gap == found_gap && node.radiance < found.radiance)) {
            found_gap = gap;
            found = ListHit(true, node.key, node.radiance);
        }
    }
    return found;
}

// The radiance a ray meets: the sky of this direction if it escapes, the
// fragment's if it faces the ray (or is two-sided), and nothing from the
// back of a one-sided surface, which counts as a back-face hit.
vec3 hit_radiance(ListHit hit, bool along_d, inout float back_face_hits) {
    if (!hit.found) {
        return sky_radiance[2u * bundle.direction_index + (along_d ? 0u : 1u)].rgb;
    }
    if (faces_ray(hit.key, along_d)) {
        return unpack_rgb9e5(hit.radiance);
    }
    back_face_hits += 1.0;
    return vec3(0.0);
}

// The shadow tests of direct light. A light pass keeps no lists: each
// pixel's head holds the one depth these read (bundle_fragment.glsl,
// SURFACES_OCCLUDERS_ONLY), LIST_END where nothing was rasterized.
// Toward a sun: whether some fragment lies farther along axis_d than
// `depth` (the head holds the farthest's complement).
bool occluded_toward_sun(uint head, uint depth) {
    return ~head > depth;
}

// From a point light: whether some fragment lies nearer than `depth`, at a
// depth above 0 (the head holds the nearest such).
bool occluded_from_point(uint head, uint depth) {
    return head < depth;
}

// The depths those heads hold, where they are occluded: the farthest
// fragment's toward a sun, the nearest's from a point light.
float farthest_depth_toward_sun(uint head) {
    return dequantize_depth(~head);
}

float nearest_depth_from_point(uint head) {
    return dequantize_depth(head);
}
