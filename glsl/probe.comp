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
#include "projection.glsl"
#include "lists.glsl"
#include "lights.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_PROBE_POSITIONS) readonly buffer ProbePositions {
    vec4 probe_positions[];
};
layout(std430, set = 0, binding = BINDING_PROBE_ACCUMULATORS) buffer ProbeAccumulators {
    vec4 probe_sh[];
};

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

void gather_directional(uint probe, vec3 view) {
    uint head;
    if (!tile_pixel(virtual_pixel_of(ortho_screen(view)), head)) {
        return;
    }
    if (!occluded_toward_sun(head, quantize_depth(ortho_depth(view.z) + DEPTH_EPSILON))) {
        add_light(probe, bundle.axis_d.xyz, bundle.light.rgb);
    }
}

void gather_point_face(uint probe, vec3 view) {
    vec3 rel = probe_positions[probe].xyz - bundle.center_radius.xyz;
    LightParams light = light_params(bundle.direction_index / 6u);
    if (light_cube_face(light, rel) != bundle.direction_index % 6u) {
        return;
    }
    uint head;
    if (!tile_pixel(virtual_pixel_of(point_face_screen(view)), head)) {
        return;
    }
    if (!occluded_from_point(head, quantize_depth(point_face_depth(view.z) * (1.0 - 4.0 * DEPTH_EPSILON)))) {
        add_light(probe, -normalize(rel), light.intensity_cos_inner.rgb * bundle.light.rgb * point_light_falloff(light, rel));
    }
}

void gather_sample(uint probe, vec3 view) {
    uint head;
    if (!tile_pixel(virtual_pixel_of(ortho_screen(view)), head)) {
        return;
    }
    float depth = ortho_depth(view.z);
    uint ahead_bound = quantize_depth(depth + DEPTH_EPSILON);
    uint behind_bound = quantize_depth(depth - DEPTH_EPSILON);
    float back_face_hits = 0.0;
    vec3 along = hit_radiance(nearest_fragment(head, true, ahead_bound, ahead_bound), true, back_face_hits);
    vec3 against = hit_radiance(nearest_fragment(head, false, behind_bound, behind_bound), false, back_face_hits);
    float y[9];
    sh_basis(bundle.axis_d.xyz, y);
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

void main() {
    uint probe = gl_GlobalInvocationID.x;
    if (probe >= bundle.probe_count || pass_overflowed()) {
        return;
    }
    vec3 view = bundle_view(probe_positions[probe].xyz);
    if (bundle_mode() == MODE_DIRECTIONAL) {
        gather_directional(probe, view);
    } else if (bundle_mode() == MODE_POINT_FACE) {
        gather_point_face(probe, view);
    } else {
        gather_sample(probe, view);
    }
}
