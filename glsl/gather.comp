#version 450
// Gather: one invocation per texel. The texel projects itself onto the
// bundle screen, walks its pixel's list (unsorted, so a full search), and
// adds the radiance of the first surface its ray meets, times the cosine,
// to its accumulator. Each global line serves both orientations: the texel
// takes the one in its geometric hemisphere, so N directions give every
// texel N hemisphere samples.
#define GLSL_SIDE
#include "shared.glsl"
#include "rgb9e5.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_HEADS) readonly buffer Heads {
    uint heads[];
};
layout(std430, set = 0, binding = BINDING_NODES) readonly buffer Nodes {
    FragmentNode nodes[];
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
    if (texel >= bundle.texel_count) {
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
    uvec2 pixel = uvec2(clamp(screen * float(bundle.resolution), vec2(0.0), vec2(bundle.resolution - 1u)));

    // The texel's own surface, seen from the ray, is back-facing; at the
    // pixel centre (up to half a pixel diagonal away) it lies within
    // 0.71 pixel * tan(theta) in depth. Back faces closer than that are
    // the texel's own surface, not an occluder.
    float abs_cos = max(abs(cos_geometric), 1e-4);
    float tan_theta = sqrt(max(1.0 - abs_cos * abs_cos, 0.0)) / abs_cos;
    float back_epsilon = FRONT_EPSILON + (0.7072 * tan_theta + 0.25) / float(bundle.resolution);

    uint front_bound, back_bound;
    if (along_d) {
        front_bound = quantize_depth(depth + FRONT_EPSILON);
        back_bound = quantize_depth(depth + back_epsilon);
    } else {
        front_bound = quantize_depth(depth - FRONT_EPSILON);
        back_bound = quantize_depth(depth - back_epsilon);
    }

    bool found = false;
    uint best_key = 0u;
    uint best_radiance = 0u;
    uint node_index = heads[pixel.y * bundle.resolution + pixel.x];
    while (node_index != LIST_END) {
        FragmentNode node = nodes[node_index];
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
