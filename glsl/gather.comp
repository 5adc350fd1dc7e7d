#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Gather: one invocation per receiver (lightmap texel or vertex).
//
// MODE_SAMPLE: the receiver projects itself onto the bundle screen, walks
// its pixel's list (unsorted, so a full search), and adds the radiance of
// the first surface its ray meets, times the cosine, to its accumulator.
// Each global line serves both orientations: the receiver takes the one in
// its geometric hemisphere, so N directions give it N hemisphere samples.
//
// MODE_DIRECTIONAL and MODE_POINT_FACE: the receiver checks, for each of
// its footprint samples, whether anything lies between it and the light,
// and adds the light's exact irradiance where nothing does.
//
// A pass covers one tile of the bundle screen: receivers that project
// outside it wait for the pass of their own tile. If the pass overflowed
// the pool its lists are incomplete, so nobody gathers from it; the host
// redoes the tile split smaller.
#define GLSL_SIDE
#include "shared.glsl"
#include "rgb9e5.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

layout(std430, set = 0, binding = BINDING_FRAGMENT_COUNTER) readonly buffer FragmentCounter {
    uint fragment_count;
};
layout(std430, set = 0, binding = BINDING_TEXEL_SAMPLES) readonly buffer TexelSamples {
    TexelSample samples[];
};
layout(std430, set = 0, binding = BINDING_ACCUMULATORS) buffer Accumulators {
    vec4 accumulators[];
};
layout(std430, set = 0, binding = BINDING_DIRECT_ACCUMULATORS) buffer DirectAccumulators {
    vec4 direct_accumulators[];
};
layout(std430, set = 0, binding = BINDING_LIGHTS) readonly buffer Lights {
    LightParams lights[];
};
layout(std430, set = 0, binding = BINDING_SKY_RADIANCE) readonly buffer SkyRadiance {
    vec4 sky_radiance[]; // per direction: along +d, then along -d
};

#include "lists.glsl"

void gather_sample(uint texel) {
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
    uvec2 virtual_pixel = virtual_pixel_of(screen);
    uint node_index;
    if (!tile_pixel(virtual_pixel, node_index)) {
        return;
    }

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
    float back_epsilon = DEPTH_EPSILON + 0.25 / float(bundle.virtual_resolution);

    uint front_bound, back_bound;
    if (along_d) {
        front_bound = quantize_depth(origin_depth + DEPTH_EPSILON);
        back_bound = quantize_depth(origin_depth + back_epsilon);
    } else {
        front_bound = quantize_depth(origin_depth - DEPTH_EPSILON);
        back_bound = quantize_depth(origin_depth - back_epsilon);
    }

    bool found = false;
    uint best_key = 0u;
    uint best_radiance = 0u;
    FragmentPool pool = FragmentPool(bundle.pool_address);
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
        radiance = sky_radiance[2u * bundle.direction_index + (along_d ? 0u : 1u)].rgb;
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

// Directional light: axis_d points toward the light. Light reaches a
// sample if no fragment lies ahead of where the pixel's line crosses the
// sample's tangent plane.
vec3 directional_sample(TexelSample s) {
    vec3 d = bundle.axis_d.xyz;
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(d, ng);
    float cos_shading = dot(d, s.shading_normal.xyz);
    if (cos_geometric <= 0.0 || cos_shading <= 0.0) {
        return vec3(0.0);
    }
    float inv_radius = 1.0 / bundle.center_radius.w;
    vec3 rel = s.position.xyz - bundle.center_radius.xyz;
    vec2 lateral_texel = vec2(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz));
    vec2 screen = lateral_texel * inv_radius * 0.5 + 0.5;
    uvec2 virtual_pixel = virtual_pixel_of(screen);
    uint head;
    if (!tile_pixel(virtual_pixel, head)) {
        return vec3(-1.0);
    }
    vec2 pixel_centre = ((vec2(virtual_pixel) + 0.5) / float(bundle.virtual_resolution)) * 2.0 - 1.0;
    vec2 lateral = pixel_centre * bundle.center_radius.w - lateral_texel;
    vec3 offset = lateral.x * bundle.axis_u.xyz + lateral.y * bundle.axis_v.xyz;
    float ray_spacing = 2.0 * bundle.center_radius.w / float(bundle.virtual_resolution);
    float along = clamp(-dot(offset, ng) / max(cos_geometric, 1e-4), -64.0 * ray_spacing, 64.0 * ray_spacing);
    float origin_depth = (dot(rel, d) + along) * inv_radius * 0.5 + 0.5;
    bool shadowed = any_between(head, quantize_depth(origin_depth + DEPTH_EPSILON), uint(NODE_DEPTH_MAX) + 1u);
    return shadowed ? vec3(0.0) : bundle.light.rgb * cos_shading;
}

vec3 point_face_sample(TexelSample s, LightParams light, uint face) {
    vec3 light_position = bundle.center_radius.xyz;
    vec3 rel = s.position.xyz - light_position;
    if (cube_face(rel) != face) {
        return vec3(-1.0);
    }
    vec3 to_light = -normalize(rel);
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(to_light, ng);
    float cos_shading = dot(to_light, s.shading_normal.xyz);
    if (cos_geometric <= 0.0 || cos_shading <= 0.0) {
        return vec3(0.0);
    }
    vec3 view = vec3(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz), dot(rel, bundle.axis_d.xyz));
    vec2 screen = (view.xy / view.z) * 0.5 + 0.5;
    uvec2 virtual_pixel = virtual_pixel_of(screen);
    uint head;
    if (!tile_pixel(virtual_pixel, head)) {
        return vec3(-1.0);
    }
    // The pixel's ray from the light crosses the sample's tangent plane at
    // the view-axis depth `z`; anything closer to the light casts a shadow.
    vec2 centre = ((vec2(virtual_pixel) + 0.5) / float(bundle.virtual_resolution)) * 2.0 - 1.0;
    vec3 ray = centre.x * bundle.axis_u.xyz + centre.y * bundle.axis_v.xyz + bundle.axis_d.xyz;
    float t = dot(rel, ng) / min(dot(ray, ng), -1e-6);
    float z = clamp(t, 0.5 * view.z, 2.0 * view.z);
    float far_distance = bundle.center_radius.w;
    bool shadowed = any_between(head, 0u, quantize_depth(z / far_distance * (1.0 - 4.0 * DEPTH_EPSILON)));
    return shadowed ? vec3(0.0) : light.intensity_cos_inner.rgb * (cos_shading * point_light_falloff(light, rel));
}

void gather_light(uint texel) {
    vec3 sum = vec3(0.0);
    bool in_pass = false;
    for (uint k = 0u; k < SAMPLES_PER_TEXEL; ++k) {
        TexelSample s = samples[texel * SAMPLES_PER_TEXEL + k];
        vec3 e;
        if (bundle.mode == MODE_DIRECTIONAL) {
            e = directional_sample(s);
        } else {
            uint light = bundle.direction_index / 6u;
            e = point_face_sample(s, lights[light], bundle.direction_index % 6u);
            e.rgb *= bundle.light.rgb;
        }
        if (e.x >= 0.0) {
            in_pass = true;
            sum += e;
        }
    }
    if (in_pass) {
        direct_accumulators[texel] += vec4(sum / float(SAMPLES_PER_TEXEL), 0.0);
    }
}

void main() {
    uint texel = gl_GlobalInvocationID.x;
    if (texel >= bundle.texel_count || fragment_count > bundle.node_capacity) {
        return;
    }
    if (bundle.mode == MODE_SAMPLE) {
        gather_sample(texel);
    } else {
        gather_light(texel);
    }
}
