#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Probe gather for the irradiance volume: one invocation per probe. A probe
// is a point in space with no hemisphere, so it uses each global line in
// both orientations: the nearest fragment ahead along +d and the nearest
// behind (ahead along -d). Their radiances are projected onto SH L2. Like
// the texel gather, a probe outside this pass's tile waits for its own,
// and an overflowed pass is not gathered at all.
#define GLSL_SIDE
#include "shared.glsl"
#include "rgb9e5.glsl"
#include "sh.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_FRAGMENT_COUNTER) readonly buffer FragmentCounter {
    uint fragment_count;
};
layout(std430, set = 0, binding = BINDING_PROBE_POSITIONS) readonly buffer ProbePositions {
    vec4 probe_positions[];
};
layout(std430, set = 0, binding = BINDING_PROBE_ACCUMULATORS) buffer ProbeAccumulators {
    vec4 probe_sh[];
};
layout(std430, set = 0, binding = BINDING_LIGHTS) readonly buffer Lights {
    LightParams lights[];
};
layout(std430, set = 0, binding = BINDING_SKY_RADIANCE) readonly buffer SkyRadiance {
    vec4 sky_radiance[]; // per direction: along +d, then along -d
};

#include "lists.glsl"

// The radiance a ray meets: the fragment's if it faces the ray (or is
// two-sided), nothing from the back of a one-sided surface.
vec3 hit_radiance(bool found, uint key, uint radiance, bool along_d, inout float back_face_hits) {
    if (!found) {
        return sky_radiance[2u * bundle.direction_index + (along_d ? 0u : 1u)].rgb;
    }
    bool back_facing_along_d = (key & NODE_BACK_FACING_BIT) != 0u;
    bool front_to_ray = along_d ? !back_facing_along_d : back_facing_along_d;
    if (front_to_ray || (key & NODE_TWO_SIDED_BIT) != 0u) {
        return unpack_rgb9e5(radiance);
    }
    back_face_hits += 1.0;
    return vec3(0.0);
}

// Adds light of irradiance `e` (on a surface facing it) arriving from
// unit direction `from`: a delta in incident radiance, so c_k += e·Y_k.
// The host's resolve weighs every accumulator by 2π/N; light.w undoes it.
void add_light(uint probe, vec3 from, vec3 e) {
    float y[9];
    sh_basis(from, y);
    uint base = probe * SH_COEFFICIENTS;
    for (uint k = 0u; k < 9u; ++k) {
        probe_sh[base + k].rgb += e * (y[k] * bundle.light.w);
    }
}

bool tile_head(vec2 screen, out uint head) {
    return tile_pixel(virtual_pixel_of(screen), head);
}

void gather_directional(uint probe) {
    vec3 d = bundle.axis_d.xyz;
    vec3 rel = probe_positions[probe].xyz - bundle.center_radius.xyz;
    float inv_radius = 1.0 / bundle.center_radius.w;
    uint head;
    if (!tile_head(vec2(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz)) * inv_radius * 0.5 + 0.5, head)) {
        return;
    }
    float depth = dot(rel, d) * inv_radius * 0.5 + 0.5;
    if (!any_between(head, quantize_depth(depth + DEPTH_EPSILON), uint(NODE_DEPTH_MAX) + 1u)) {
        add_light(probe, d, bundle.light.rgb);
    }
}

void gather_point_face(uint probe) {
    vec3 rel = probe_positions[probe].xyz - bundle.center_radius.xyz;
    if (cube_face(rel) != bundle.direction_index % 6u) {
        return;
    }
    vec3 view = vec3(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz), dot(rel, bundle.axis_d.xyz));
    uint head;
    if (!tile_head((view.xy / view.z) * 0.5 + 0.5, head)) {
        return;
    }
    float far_distance = bundle.center_radius.w;
    if (!any_between(head, 0u, quantize_depth(view.z / far_distance * (1.0 - 4.0 * DEPTH_EPSILON)))) {
        LightParams light = lights[bundle.direction_index / 6u];
        add_light(probe, -normalize(rel), light.intensity_cos_inner.rgb * bundle.light.rgb * point_light_falloff(light, rel));
    }
}

void main() {
    uint probe = gl_GlobalInvocationID.x;
    if (probe >= bundle.probe_count || fragment_count > bundle.node_capacity) {
        return;
    }
    if (bundle.mode == MODE_DIRECTIONAL) {
        gather_directional(probe);
        return;
    }
    if (bundle.mode == MODE_POINT_FACE) {
        gather_point_face(probe);
        return;
    }
    vec3 d = bundle.axis_d.xyz;
    float inv_radius = 1.0 / bundle.center_radius.w;
    vec3 rel = probe_positions[probe].xyz - bundle.center_radius.xyz;
    vec2 screen = vec2(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz)) * inv_radius * 0.5 + 0.5;
    uint node_index;
    if (!tile_head(screen, node_index)) {
        return;
    }
    float depth = dot(rel, d) * inv_radius * 0.5 + 0.5;
    uint ahead_bound = quantize_depth(depth + DEPTH_EPSILON);
    uint behind_bound = quantize_depth(depth - DEPTH_EPSILON);

    bool found_ahead = false, found_behind = false;
    uint ahead_key = 0u, ahead_radiance = 0u, behind_key = 0u, behind_radiance = 0u;
    FragmentPool pool = FragmentPool(bundle.pool_address);
    while (node_index != LIST_END) {
        FragmentNode node = pool.nodes[node_index];
        node_index = node.next;
        uint node_depth = node.key >> NODE_DEPTH_SHIFT;
        if (node_depth > ahead_bound) {
            if (!found_ahead || node.key < ahead_key || (node.key == ahead_key && node.radiance < ahead_radiance)) {
                found_ahead = true;
                ahead_key = node.key;
                ahead_radiance = node.radiance;
            }
        } else if (node_depth < behind_bound) {
            if (!found_behind || node.key > behind_key || (node.key == behind_key && node.radiance < behind_radiance)) {
                found_behind = true;
                behind_key = node.key;
                behind_radiance = node.radiance;
            }
        }
    }

    float back_face_hits = 0.0;
    vec3 along = hit_radiance(found_ahead, ahead_key, ahead_radiance, true, back_face_hits);
    vec3 against = hit_radiance(found_behind, behind_key, behind_radiance, false, back_face_hits);
    float y[9];
    sh_basis(d, y);
    // Y(-d) = Y(d) for l = 0, 2 and -Y(d) for l = 1.
    vec3 even = along + against;
    vec3 odd = along - against;
    uint base = probe * SH_COEFFICIENTS;
    probe_sh[base] += vec4(even * y[0], back_face_hits);
    for (uint k = 1u; k < 4u; ++k) {
        probe_sh[base + k].rgb += odd * y[k];
    }
    for (uint k = 4u; k < 9u; ++k) {
        probe_sh[base + k].rgb += even * y[k];
    }
}
