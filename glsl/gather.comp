#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Gather: one invocation per texel. The texel projects itself onto the
// bundle screen, walks its pixel's list (unsorted, so a full search), and
// adds the radiance of the first surface its ray meets, times the cosine,
// to its accumulator. Each global line serves both orientations: the texel
// takes the one in its geometric hemisphere, so N directions give every
// texel N hemisphere samples. A pass covers one tile of the bundle screen:
// texels that project outside it wait for the pass of their own tile. If
// the pass overflowed the pool its lists are incomplete, so nobody
// gathers from it; the host redoes the tile split in four.
#define GLSL_SIDE
#include "shared.glsl"
#include "rgb9e5.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_HEADS) readonly buffer Heads {
    uint heads[];
};
layout(std430, set = 0, binding = BINDING_FRAGMENT_COUNTER) readonly buffer FragmentCounter {
    uint fragment_count;
};
layout(std430, set = 0, binding = BINDING_TEXEL_SAMPLES) readonly buffer TexelSamples {
    TexelSample samples[];
};
layout(std430, set = 0, binding = BINDING_ACCUMULATORS) buffer Accumulators {
    vec4 accumulators[];
};

// Depths are quantized to 30 bits, interpolated in float32 (24-bit
// mantissa): a front-facing surface closer than this is the texel's own.
const float FRONT_EPSILON = 1.0 / 262144.0;

uint quantize_depth(float depth) {
    return min(uint(clamp(depth, 0.0, 1.0) * float(NODE_DEPTH_MAX)), uint(NODE_DEPTH_MAX));
}

void main() {
    uint texel = gl_GlobalInvocationID.x;
    if (texel >= bundle.texel_count || fragment_count > bundle.node_capacity) {
        return;
    }
    uint sample_index = texel * SAMPLES_PER_TEXEL
        + (bundle.direction_index + texel) % SAMPLES_PER_TEXEL;
    TexelSample s = samples[sample_index];
    vec3 d = bundle.axis_d.xyz;
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(d, ng);
    bool along_d = cos_geometric >= 0.0;
    vec3 ray = along_d ? d : -d;
    float cos_shading = max(dot(ray, s.shading_normal.xyz), 0.0);

    float inv_radius = 1.0 / bundle.center_radius.w;
    vec3 rel = s.position.xyz - bundle.center_radius.xyz;
    vec2 screen = vec2(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz)) * inv_radius * 0.5 + 0.5;
    float depth = dot(rel, d) * inv_radius * 0.5 + 0.5;
    uvec2 virtual_pixel = uvec2(clamp(screen * float(bundle.virtual_resolution), vec2(0.0),
                                      vec2(bundle.virtual_resolution - 1u)));
    if (any(lessThan(virtual_pixel, bundle.tile_origin))
        || any(greaterThanEqual(virtual_pixel, bundle.tile_origin + bundle.tile_extent))) {
        return;
    }
    uvec2 pixel = virtual_pixel - bundle.tile_origin;

    // The ray that this pixel's list holds runs through the pixel centre,
    // up to 0.71 ray spacings beside the texel. Its origin is where that
    // line crosses the texel's tangent plane: a point of the texel's own
    // surface, so the surface itself lies at the origin's depth, and any
    // layer behind it (the far side of a thin wall) stays behind.
    vec2 pixel_centre = ((vec2(virtual_pixel) + 0.5) / float(bundle.virtual_resolution)) * 2.0 - 1.0;
    vec2 lateral = pixel_centre * bundle.center_radius.w
        - vec2(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz));
    vec3 offset = lateral.x * bundle.axis_u.xyz + lateral.y * bundle.axis_v.xyz;
    float ray_spacing = 2.0 * bundle.center_radius.w / float(bundle.virtual_resolution);
    float along = -dot(offset, ng) / (abs(cos_geometric) > 1e-4 ? cos_geometric : 1e-4);
    along = clamp(along, -64.0 * ray_spacing, 64.0 * ray_spacing);
    float origin_depth = depth + along * inv_radius * 0.5;
    // Back faces within a quarter ray spacing are the texel's own surface
    // curving away from its tangent plane.
    float back_epsilon = FRONT_EPSILON + 0.25 / float(bundle.virtual_resolution);

    uint front_bound, back_bound;
    if (along_d) {
        front_bound = quantize_depth(origin_depth + FRONT_EPSILON);
        back_bound = quantize_depth(origin_depth + back_epsilon);
    } else {
        front_bound = quantize_depth(origin_depth - FRONT_EPSILON);
        back_bound = quantize_depth(origin_depth - back_epsilon);
    }

    bool found = false;
    uint best_key = 0u;
    uint best_radiance = 0u;
    FragmentPool pool = FragmentPool(bundle.pool_address);
    uint node_index = heads[pixel.y * bundle.tile_extent.x + pixel.x];
    while (node_index != LIST_END) {
        FragmentNode node = pool.nodes[node_index];
        node_index = node.next;
        uint node_depth = node.key >> NODE_DEPTH_SHIFT;
        bool back_facing_along_d = (node.key & NODE_BACK_FACING_BIT) != 0u;
        bool front_to_ray = along_d ? !back_facing_along_d : back_facing_along_d;
        uint bound = front_to_ray ? front_bound : back_bound;
        bool ahead = along_d ? node_depth > bound : node_depth < bound;
        if (!ahead) {
            continue;
        }
        // Ties in depth are broken by the radiance word, so the result does
        // not depend on the (non-deterministic) order of the list.
        bool better = !found
            || (along_d ? node.key < best_key : node.key > best_key)
            || (node.key == best_key && node.radiance < best_radiance);
        if (better) {
            found = true;
            best_key = node.key;
            best_radiance = node.radiance;
        }
    }

    vec3 radiance;
    float back_face_hits = 0.0;
    if (!found) {
        radiance = bundle.sky_radiance.rgb;
    } else {
        bool back_facing_along_d = (best_key & NODE_BACK_FACING_BIT) != 0u;
        bool front_to_ray = along_d ? !back_facing_along_d : back_facing_along_d;
        bool two_sided = (best_key & NODE_TWO_SIDED_BIT) != 0u;
        if (front_to_ray || two_sided) {
            radiance = unpack_rgb9e5(best_radiance);
        } else {
            radiance = vec3(0.0);
            back_face_hits = 1.0;
        }
    }
    accumulators[texel] += vec4(radiance * cos_shading, back_face_hits);
}
