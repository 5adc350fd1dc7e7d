#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Texel gather: one invocation per receiver (lightmap texel or vertex).
//
// MODE_SAMPLE: the receiver projects itself onto the bundle screen, takes
// the pixel nearby whose ray crosses its tangent plane nearest to it clear
// of other surfaces (a ray that starts far along the plane may start past
// the edge of the surface, beyond a junction, and see outside; see
// nearest_crossing_pixel), walks that pixel's list, and adds the radiance of the first surface its ray
// meets, times the cosine, to its accumulator, and the cosine over its
// hemisphere integral to its cosine weight: the host divides the one by
// the other, so that the direction set's own error in integrating the
// cosine cancels. Each global line serves both orientations: the receiver
// takes the one in its geometric hemisphere, so N directions give it N
// hemisphere samples.
//
// MODE_DIRECTIONAL and MODE_POINT_FACE: the receiver checks, for each of
// its footprint samples, whether anything lies between it and the light,
// and adds the light's exact irradiance where nothing does.
//
// With MODE_FLAG_DIRECTIONAL every receiver also sums the radiance it
// meets and that radiance times its direction (for light passes: the
// light's irradiance vector), the L0 and L1 moments of
// docs/directional.md, normalized by the host as the irradiance is.
//
// With MODE_FLAG_GLOSSY every glossy receiver also writes the transfer
// atlas for the next direction of the pass (transfer_atlas.glsl): the
// radiance it met, reflected by its specular lobe toward the next
// direction's line on its side, over the pdf 1/2π of the hemisphere
// sample; with MODE_FLAG_GLOSSY_DIRECT also its direct light so
// reflected, from the light passes' moments (their combined irradiance
// from their combined direction: exact for one light).
//
// A pass covers one tile of the bundle screen: receivers that project
// outside it wait for the pass of their own tile. In a split bake's fine
// and coarse passes (MODE_FLAG_FINE_RAYS, MODE_FLAG_COARSE_RAYS) only the
// receivers of that ray class gather.
#define GLSL_SIDE
#define SPECIALIZED_BUNDLE_MODE
#include "shared.glsl"
#include "rgb9e5.glsl"
#include "projection.glsl"
#include "lists.glsl"
#include "lights.glsl"
#include "brdf.glsl"
#define TRANSFER_ATLAS_WRITE
#include "transfer_atlas.glsl"

layout(local_size_x = GATHER_WORKGROUP_SIZE) in;

// How far a light must stand over a sample's plane beyond the bend of the
// surface beside it for meets_a_neighbour_first.
const float NEIGHBOUR_LIGHT_MARGIN = radians(float(NEIGHBOUR_LIGHT_MARGIN_DEGREES));

// The least cosine between a ray and the limiting surface's normal for
// limiting_surface_hit: nearer grazing, the lines meet the plane too far
// apart to stand for each other.
const float LIMITING_PLANE_MIN_COS = 0.05;

// The receivers' footprint samples, four vec4 texels each (TexelSample's
// members in order): lavapipe fetches a texel buffer's texels with vector
// gathers, where it reads a storage buffer lane by lane, one component at
// a time (on the Cornell box the direction gather took a fifth less time).
layout(set = 0, binding = BINDING_TEXEL_SAMPLES) uniform samplerBuffer sample_texels;
// Per sample, the directions over it where something stands near
// (shared.glsl, OVERHANG_RINGS; meets_a_neighbour_first).
layout(std430, set = 0, binding = BINDING_OVERHANGS) readonly buffer Overhangs {
    uint overhangs[];
};
layout(std430, set = 0, binding = BINDING_GATHER_GROUPS) readonly buffer GatherGroups {
    uint gather_groups[];
};
layout(std430, set = 0, binding = BINDING_ACCUMULATORS) buffer Accumulators {
    vec4 accumulators[];
};
layout(std430, set = 0, binding = BINDING_COSINE_WEIGHTS) buffer CosineWeights {
    float cosine_weights[];
};
layout(std430, set = 0, binding = BINDING_DIRECT_ACCUMULATORS) buffer DirectAccumulators {
    vec4 direct_accumulators[];
};
layout(std430, set = 0, binding = BINDING_DIRECTIONAL_ACCUMULATORS) buffer DirectionalAccumulators {
    vec4 directional_accumulators[];
};
layout(std430, set = 0, binding = BINDING_DIRECT_DIRECTIONAL_ACCUMULATORS) buffer DirectDirectionalAccumulators {
    vec4 direct_directional_accumulators[];
};

layout(std430, set = 0, binding = BINDING_GLOSSY_RECEIVERS) readonly buffer GlossyReceivers {
    GlossyReceiver glossy_receivers[];
};
// The pass's directions in order, then one of w = 0; texels, as the
// samples: a glossy receiver reads the directions of its whole history for
// each direction (read as a storage buffer, that was a seventh of the
// Cornell box's gather).
layout(set = 0, binding = BINDING_PASS_DIRECTIONS) uniform samplerBuffer pass_directions;
// Per glossy receiver, GLOSSY_HISTORY slots: the radiance it met along
// direction k is in slot k mod GLOSSY_HISTORY, tagged k + 1.
// A storage texel buffer, for the same reason as the directions: each
// glossy receiver reads its whole history for every direction.
layout(set = 0, binding = BINDING_GLOSSY_HISTORY, rg32ui) uniform uimageBuffer glossy_history;

const int TEXELS_PER_SAMPLE = TEXEL_SAMPLE_BYTES / 16;

TexelSample texel_sample(uint index) {
    int first = int(index) * TEXELS_PER_SAMPLE;
    return TexelSample(texelFetch(sample_texels, first), texelFetch(sample_texels, first + 1),
                       texelFetch(sample_texels, first + 2), texelFetch(sample_texels, first + 3));
}

// Whether the pass's workgroups may hold a receiver with a surface near
// (MODE_FLAG_NO_JUNCTIONS): without, the pipeline keeps no junction code.
bool gathers_junctions() {
    return (bundle_mode_word() & MODE_FLAG_NO_JUNCTIONS) == 0u;
}

bool gathers_directional() {
    return (bundle_mode_word() & MODE_FLAG_DIRECTIONAL) != 0u;
}

// The radiance moments of one sample: total (∫L dω) and vector (∫L ω dω).
struct Moments {
    vec3 total;
    vec3 x;
    vec3 y;
    vec3 z;
};

Moments no_moments() {
    return Moments(vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0));
}

// Light `rgb` from the unit direction `w` (or an irradiance vector of
// that direction and of the length it scales `rgb` by).
Moments moments_of(vec3 rgb, vec3 w) {
    return Moments(rgb * length(w), rgb * w.x, rgb * w.y, rgb * w.z);
}

// Every component of `m` times `k`.
Moments scaled_moments(Moments m, vec3 k) {
    return Moments(m.total * k, m.x * k, m.y * k, m.z * k);
}

void add_moments(inout Moments sum, Moments m) {
    sum.total += m.total;
    sum.x += m.x;
    sum.y += m.y;
    sum.z += m.z;
}

float luminance(vec3 rgb) {
    return dot(rgb, vec3(0.2126, 0.7152, 0.0722));
}

// How high the sample's own smooth surface rises over its tangent plane
// around it, the cap on its concavity's lift (TexelSample::set_ray_class).
float own_surface_rise(TexelSample s) {
    return s.position.w < 0.0 ? -1.0 - s.position.w : s.position.w;
}

// Whether the receiver of sample `s` gathers from this pass: every
// receiver does but in a split bake's passes, which serve one ray class
// each. Every sample of a receiver carries its class, so this needs no
// fetch of its own (one was a fifth of the samples' fetches).
bool serves(TexelSample s) {
    bool coarse = s.position.w < 0.0;
    if ((bundle_mode_word() & MODE_FLAG_FINE_RAYS) != 0u) {
        return !coarse;
    }
    if ((bundle_mode_word() & MODE_FLAG_COARSE_RAYS) != 0u) {
        return coarse;
    }
    return true;
}

// The transfer of a glossy receiver toward the next direction: the
// radiance its sample `s` met along this direction (`radiance`) and the
// last GLOSSY_HISTORY - 1 ones, each one uniform hemisphere sample,
// reflected by its lobe, averaged. One sample alone would leave the lobe
// to a single random pair of directions.
void write_transfer(uint texel, TexelSample s, vec3 radiance) {
    GlossyReceiver g = glossy_receivers[texel];
    if (g.model == GLOSSY_NONE) {
        return;
    }
    uint k = bundle.direction_index;
    imageStore(glossy_history, int(g.history + k % uint(GLOSSY_HISTORY)), uvec4(pack_rgb9e5(radiance), k + 1u, 0u, 0u));
    vec4 next_direction = texelFetch(pass_directions, int(k + 1u));
    if (next_direction.w == 0.0) {
        return;
    }
    vec3 ng = s.geometric_normal.xyz;
    vec3 ns = s.shading_normal.xyz;
    vec3 wo = dot(next_direction.xyz, ng) >= 0.0 ? next_direction.xyz : -next_direction.xyz;
    uint first = k + 1u >= uint(GLOSSY_HISTORY) ? k + 1u - uint(GLOSSY_HISTORY) : 0u;
    vec3 reflected = vec3(0.0);
    float samples = 0.0;
    for (uint j = first; j <= k; ++j) {
        uvec2 slot = imageLoad(glossy_history, int(g.history + j % uint(GLOSSY_HISTORY))).xy;
        if (slot.y != j + 1u) {
            continue;
        }
        vec3 d = texelFetch(pass_directions, int(j)).xyz;
        vec3 wi = dot(d, ng) >= 0.0 ? d : -d;
        reflected += glossy_brdf(g, ns, wi, wo) * unpack_rgb9e5(slot.x) * max(dot(ns, wi), 0.0);
        samples += 1.0;
    }
    vec3 transfer = reflected * (2.0 * BRDF_PI / max(samples, 1.0));
    if ((bundle_mode_word() & MODE_FLAG_GLOSSY_DIRECT) != 0u) {
        uint m = texel * 4u;
        vec3 vector = vec3(luminance(direct_directional_accumulators[m + 1u].rgb),
                           luminance(direct_directional_accumulators[m + 2u].rgb),
                           luminance(direct_directional_accumulators[m + 3u].rgb));
        if (dot(vector, vector) > 0.0) {
            vec3 l = normalize(vector);
            vec3 irradiance = direct_directional_accumulators[m].rgb * max(dot(ns, l), 0.0);
            transfer += glossy_brdf(g, ns, l, wo) * irradiance;
        }
    }
    write_atlas_transfer(g.cache_entry, k + 1u, transfer);
}

// A ray that meets the surface that limits its sample's clearance, where
// that surface is known to stand, started from a crossing on the sample's
// plane clear of it (nearest_crossing_pixel): mostly further from the
// surface's foot than the sample, so that it meets the surface displaced
// from where the sample's own ray would, away from the foot by the
// cotangent (a wall's lowest texels see the floor beyond the contact
// shadow at its foot). Its occlusion stands; the light of the surface is
// read instead from the line, of the 3 × 3 around the ray's, that meets
// the surface's plane nearest where the sample's own ray does: its
// fragment at the plane's depth, facing the ray. The lines meet the plane
// a ray spacing apart across the ray, over the cosine along it, all round
// that point; their lists lie in this tile pass or its apron.
ListHit limiting_surface_hit(ListHit hit, vec3 view, uvec2 hit_pixel, vec3 ng, vec3 ray, bool along_d, vec4 edge) {
    LimitingPlane plane = limiting_plane(edge, ng);
    float into = dot(ray, plane.normal);
    if (plane.extent <= 0.0 || into > -LIMITING_PLANE_MIN_COS) {
        return hit;
    }
    float reach = plane.in_front / -into;
    if (!on_limiting_surface(plane, reach * ray)) {
        return hit;
    }
    // Depth along the ray per world unit, and where each line meets the
    // plane: along the ray from its offset beside the sample.
    float depth_scale = (along_d ? 0.5 : -0.5) / bundle.center_radius.w;
    float sample_depth = ortho_depth(view.z);
    float tolerance = (0.5 * ortho_ray_spacing() + 0.25 * reach) * abs(depth_scale);
    // The hit is the surface's only where it lies at the plane's depth.
    vec2 hit_lateral = pixel_centre_ndc(hit_pixel) * bundle.center_radius.w - view.xy;
    vec3 hit_offset = hit_lateral.x * bundle.axis_u.xyz + hit_lateral.y * bundle.axis_v.xyz;
    float hit_along = reach + dot(hit_offset, plane.normal) / -into;
    float hit_depth = dequantize_depth(hit.key >> NODE_DEPTH_SHIFT);
    if (abs(hit_depth - (sample_depth + hit_along * depth_scale)) > tolerance) {
        return hit;
    }
    // Each line meets the plane displaced from the sample's own ray's
    // meeting by its offset carried along the ray onto the plane: linear
    // in the offset, so across the 3 × 3 by two steps of one ray spacing.
    vec3 carry = ray / -into;
    vec3 step_u = (bundle.axis_u.xyz + carry * dot(bundle.axis_u.xyz, plane.normal)) * ortho_ray_spacing();
    vec3 step_v = (bundle.axis_v.xyz + carry * dot(bundle.axis_v.xyz, plane.normal)) * ortho_ray_spacing();
    vec3 hit_met = hit_offset + (hit_along - reach) * ray;
    uvec2 best = hit_pixel;
    vec3 best_met = hit_met;
    float best_distance = 1e30;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            vec3 met = hit_met + float(dx) * step_u + float(dy) * step_v;
            float distance = dot(met, met);
            if (distance < best_distance && on_limiting_surface(plane, reach * ray + met)) {
                best_distance = distance;
                best = uvec2(ivec2(hit_pixel) + ivec2(dx, dy));
                best_met = met;
            }
        }
    }
    float best_along = reach + dot(best_met, ray);
    uint head;
    if (best == hit_pixel || !raster_pixel(best, head)) {
        return hit;
    }
    float expected = sample_depth + best_along * depth_scale;
    ListHit found = fragment_at_depth(head, along_d, quantize_depth(expected), quantize_depth(expected - tolerance),
                                      quantize_depth(expected + tolerance));
    return found.found ? found : hit;
}

void gather_sample(uint texel) {
    uint sample_index = texel * SAMPLES_PER_TEXEL
        + (bundle.direction_index + texel) % SAMPLES_PER_TEXEL;
    TexelSample s = texel_sample(sample_index);
    if (!serves(s)) {
        return;
    }
    vec3 d = bundle.axis_d.xyz;
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(d, ng);
    bool along_d = cos_geometric >= 0.0;
    vec3 ray = along_d ? d : -d;
    float cos_shading = max(dot(ray, s.shading_normal.xyz), 0.0);

    vec3 view = bundle_view(s.position.xyz);
    uvec2 own_pixel = virtual_pixel_of(ortho_screen(view));
    if (!near_tile(own_pixel)) {
        return;
    }
    // Where no ray of the 3 × 3 crosses the tangent plane clear of the
    // surfaces near the sample (a grazing direction toward a wall), this
    // direction is skipped for it, cosine weight and all, so that its
    // estimate stays normalized (src/bake/edge_clearance.rs).
    bool clear, nearest_clear;
    uvec2 virtual_pixel =
        nearest_crossing_pixel(view, own_pixel, ng, cos_geometric, s.edge, s.shading_normal.w, gathers_junctions(), false,
                               clear, nearest_clear);
    vec3 crossing;
    float origin_depth = tangent_plane_depth(view, virtual_pixel, ng, cos_geometric, crossing);
    if (!nearest_clear) {
        // The nearest crossing lies past a surface near the sample, so a
        // neighbour's crossing, further out on the sample's side, stands
        // in: a start moved away from the junction, into the light a
        // corner's neighbours shade less (the junctions' texels read
        // bright). Where the sample's own ray passes above its surface
        // and clear of the others beside it, that ray is started level
        // with the sample instead (at most 0.71 ray spacings beside it),
        // rising away from its surface, so it cannot meet it.
        vec3 offset;
        crossing_along(view, own_pixel, ng, cos_geometric, offset);
        float height = dot(offset, ng);
        if (height > 0.0 && clear_crossing(offset - height * ng, ng, s.edge, s.shading_normal.w)) {
            virtual_pixel = own_pixel;
            origin_depth = ortho_depth(view.z);
            crossing = vec3(0.0);
            clear = true;
        }
    }
    uint head;
    if (!clear || !tile_pixel(virtual_pixel, head)) {
        return;
    }
    // Back faces so near are the texel's own surface.
    float back_epsilon = DEPTH_EPSILON + own_surface_back_reach(crossing, cos_geometric);
    float side = along_d ? 1.0 : -1.0;
    float clearance = concave_clearance(view, virtual_pixel, ng, cos_geometric, s.geometric_normal.w, own_surface_rise(s));
    uint front_bound = quantize_depth(origin_depth + side * (DEPTH_EPSILON + clearance));
    uint back_bound = quantize_depth(origin_depth + side * (back_epsilon + clearance));

    ListHit hit = nearest_fragment(head, along_d, front_bound, back_bound);
    if (gathers_junctions() && s.edge.w > 0.0 && hit.found) {
        hit = limiting_surface_hit(hit, view, virtual_pixel, ng, ray, along_d, s.edge);
    }
    float back_face_hits = 0.0;
    vec3 radiance = hit_radiance(hit, along_d, back_face_hits);
    accumulators[texel] += vec4(radiance * cos_shading, back_face_hits);
    if (pass_uses_atlas()) {
        write_transfer(texel, s, radiance);
    }
    if (gathers_directional()) {
        uint m = texel * 4u;
        directional_accumulators[m] += vec4(radiance, 0.0);
        directional_accumulators[m + 1u] += vec4(radiance * ray.x, 0.0);
        directional_accumulators[m + 2u] += vec4(radiance * ray.y, 0.0);
        directional_accumulators[m + 3u] += vec4(radiance * ray.z, 0.0);
    }
    // The cosine this sample integrates over its geometric hemisphere: π
    // for matching normals, π(1 + cos α)/2 for a shading normal tilted by α.
    float cosine_integral = 3.14159265 * 0.5 * (1.0 + dot(s.shading_normal.xyz, ng));
    cosine_weights[texel] += cos_shading / cosine_integral;
}

// Whether the light along `l` (unit) from a sample, `elevation` (radians)
// over its plane, lies among the directions over it where the edge
// clearance's rays met something near (`word`, its overhangs; shared.glsl,
// OVERHANG_RINGS): whether the ray nearest it did, of the ring nearest its
// elevation, at the azimuth nearest its own. `lowest`: the elevation of
// the rays' lowest ring. (With any of the four rays about it, a ring below
// and above, two azimuths in each, 40 of Sponza's sunlit texels read dark
// that the texel-major baker sees lit; with the nearest, 10.)
bool overhang_toward(uint word, vec3 l, float elevation, vec3 ng, vec4 edge, float lowest) {
    if (word == 0u) {
        return false;
    }
    vec3 toward = normalize(edge.xyz - dot(edge.xyz, ng) * ng);
    float step = (1.57079633 - lowest) / float(OVERHANG_RINGS);
    float ring = clamp((elevation - lowest) / step, 0.0, float(OVERHANG_RINGS));
    uint r = uint(round(ring));
    if (r == uint(OVERHANG_RINGS)) {
        return (word & (1u << uint(OVERHANG_AZIMUTHS * OVERHANG_RINGS))) != 0u;
    }
    float azimuth = atan(dot(l, cross(ng, toward)), dot(l, toward)) / (6.28318531 / float(OVERHANG_AZIMUTHS));
    int k = int(round(azimuth - 0.5 * float(r % 2u)));
    uint turn = uint((k % OVERHANG_AZIMUTHS + OVERHANG_AZIMUTHS) % OVERHANG_AZIMUTHS);
    return (word & (1u << (uint(OVERHANG_AZIMUTHS) * r + turn))) != 0u;
}

// Whether a light pass's ray that reads shadowed met only a lit surface
// beside its sample. The edge clearance takes a surface that bends up from
// the sample's plane by 45° or less for a facet of a curved surface and
// sets no limit toward it (SMOOTH_BEND_COS in src/bake/edge_clearance.rs),
// so the ray's crossing (up to about a ray spacing beside the sample) can
// lie under it, and the ray meets it first. On a bevel narrower than a
// ray spacing between a floor and a wall (Sponza's bases and steps) every
// crossing lay under the floor or behind the wall, and the bevel read
// shadowed where the texel-major baker's shadow rays see the light. A
// surface bent up by β shadows no point of the plane from a light higher
// than β over it, and a point on it rises over the plane by less than β
// seen from the sample. So, where such a surface lies nearer the sample
// than the floored clearance (smooth_bend_near gives the steepest β,
// rounded up), with the light at least NEIGHBOUR_LIGHT_MARGIN higher than
// β over the plane (cos_geometric is the sine of its elevation), a first
// fragment rising no more than β over the plane, seen from the sample, is
// taken for such a neighbour, lit, and the sample for lit. Only beside
// such a surface: a slab 1 cm over a floor is as low a first fragment for
// the floor under it wherever the crossing lies more than 1.4 cm beside
// the sample, and read so for every sample the whole shadow under it was
// lit; a shelf 1 cm over a floor at a wall's foot the same for the floor's
// samples on that crease (tests/lights.rs). Nor toward a light where the
// edge clearance's rays over the sample met something near: a shelf a few
// millimetres over a bevel read so (overhang_toward; overhangs in
// src/bake/edge_clearance.rs). Not where the light lies behind the surface
// that limits the sample (a step's riser), which may shadow it; a sample
// with a smooth bend near has a limiting surface (the levels exist only
// with one). `hit`: the first fragment from the light, from the sample;
// `to_light`: a sun's direction, or (`point`) the light's offset from the
// sample; `sample_index`: the sample's, for its overhangs.
bool meets_a_neighbour_first(vec3 hit, vec3 to_light, bool point, vec3 ng, float cos_geometric, vec4 edge,
                             float levels, uint sample_index) {
    float bend = smooth_bend_near(levels);
    if (bend <= 0.0) {
        return false;
    }
    LimitingPlane plane = limiting_plane(edge, ng);
    if (dot(point ? to_light - plane.foot : to_light, plane.normal) < 0.0) {
        return false;
    }
    float elevation = asin(clamp(cos_geometric, 0.0, 1.0));
    float lowest = bend + NEIGHBOUR_LIGHT_MARGIN;
    if (elevation < lowest || overhang_toward(overhangs[sample_index], normalize(to_light), elevation, ng, edge, lowest)) {
        return false;
    }
    float rise = dot(hit, ng);
    return atan(rise, length(hit - rise * ng)) <= bend;
}

// Directional light: axis_d points toward the light. Light reaches a
// sample if no fragment lies ahead of where the pixel's line crosses the
// sample's tangent plane, or the first is a lit surface beside the sample
// (meets_a_neighbour_first). Negative: the sample is in another tile's pass.
// `trusted` is false where no ray of the 3 × 3 crosses the tangent plane
// clear of the surfaces near the sample (nearest_crossing_pixel), as for
// the directions in gather_sample: the crossing may then lie beyond a
// junction, where the light of the other side of a wall leaks in.
vec3 directional_sample(TexelSample s, uint sample_index, out Moments moments, out bool trusted) {
    moments = no_moments();
    trusted = true;
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(bundle.axis_d.xyz, ng);
    float cos_shading = dot(bundle.axis_d.xyz, s.shading_normal.xyz);
    if (cos_geometric <= 0.0 || cos_shading <= 0.0) {
        return vec3(0.0);
    }
    vec3 view = bundle_view(s.position.xyz);
    uvec2 own_pixel = virtual_pixel_of(ortho_screen(view));
    if (!near_tile(own_pixel)) {
        return vec3(-1.0);
    }
    bool nearest_trusted;
    uvec2 virtual_pixel =
        nearest_crossing_pixel(view, own_pixel, ng, cos_geometric, s.edge, s.shading_normal.w, gathers_junctions(), true,
                               trusted, nearest_trusted);
    uint head;
    if (!tile_pixel(virtual_pixel, head)) {
        return vec3(-1.0);
    }
    if (limiting_surface_shadows(bundle.axis_d.xyz, false, ng, s.edge)) {
        trusted = true;
        return vec3(0.0);
    }
    vec3 crossing;
    float origin_depth = tangent_plane_depth(view, virtual_pixel, ng, cos_geometric, crossing);
    float clearance = concave_clearance(view, virtual_pixel, ng, cos_geometric, s.geometric_normal.w, own_surface_rise(s));
    if (occluded_toward_sun(head, quantize_depth(origin_depth + (DEPTH_EPSILON + clearance)))) {
        float first = farthest_depth_toward_sun(head);
        vec3 hit = crossing + (first - origin_depth) * (2.0 * bundle.center_radius.w) * bundle.axis_d.xyz;
        if (!meets_a_neighbour_first(hit, bundle.axis_d.xyz, false, ng, cos_geometric, s.edge, s.shading_normal.w,
                                     sample_index)) {
            return vec3(0.0);
        }
    }
    moments = moments_of(bundle.light.rgb, bundle.axis_d.xyz);
    return bundle.light.rgb * cos_shading;
}

// One cube face of a point light at center_radius.xyz: anything closer to
// the light than where the pixel's ray crosses the sample's tangent plane
// casts a shadow, unless it is a lit surface beside the sample
// (meets_a_neighbour_first). Negative: the sample is in another face's or
// tile's pass.
vec3 point_face_sample(TexelSample s, uint sample_index, LightParams light, uint face, out Moments moments) {
    moments = no_moments();
    vec3 rel = s.position.xyz - bundle.center_radius.xyz;
    if (light_cube_face(light, rel) != face) {
        return vec3(-1.0);
    }
    vec3 to_light = -normalize(rel);
    vec3 ng = s.geometric_normal.xyz;
    float cos_geometric = dot(to_light, ng);
    float cos_shading = dot(to_light, s.shading_normal.xyz);
    // An emitter sample only probes the visibility of its patch, which
    // may lie in the shading hemisphere where the sample itself does not.
    bool emitter = light.emitter_corner_weight.w > 0.0;
    if (cos_geometric <= 0.0 || (cos_shading <= 0.0 && !emitter)) {
        return vec3(0.0);
    }
    vec3 view = bundle_view(s.position.xyz);
    uvec2 own_pixel = virtual_pixel_of(point_face_screen(view));
    if (!near_tile(own_pixel)) {
        return vec3(-1.0);
    }
    float lateral;
    uvec2 virtual_pixel = point_face_nearest_crossing_pixel(rel, view.z, own_pixel, ng, s.edge, s.shading_normal.w, lateral);
    uint head;
    if (!tile_pixel(virtual_pixel, head)) {
        return vec3(-1.0);
    }
    if (limiting_surface_shadows(-rel, true, ng, s.edge)) {
        return vec3(0.0);
    }
    float z = point_face_tangent_distance(rel, view.z, virtual_pixel, ng);
    // As concave_clearance: the rise of a curved surface over the tangent
    // plane where the ray crosses it, along the ray, at most `lateral`.
    float rise = concave_rise(s.geometric_normal.w, own_surface_rise(s), lateral);
    float clearance = min(rise / max(cos_geometric, 1e-4), lateral);
    // The sample's own surface is rasterized at the pixel as its plane
    // is, to within a fraction of a pixel across: along the ray, a
    // fraction of the pixel's width (at most 2·z·|ray|/resolution at the
    // crossing) times the tangent of the ray's angle to the plane's
    // normal, steep where the light grazes the plane. Half of that, at
    // most half the crossing's offset from the sample, keeps the surface
    // from shadowing itself (the Cornell box's ceiling around its lamp).
    // Half the offset whatever the angle also passed an occluder low over
    // the sample: a shelf 4 mm over a bevel, under a point light 68° or
    // more over it, read 0.25 to 1 of the lit E where the texel-major
    // baker reads 0.
    vec3 ray = point_face_ray(virtual_pixel);
    float cos_ray = max(abs(dot(normalize(ray), ng)), 1e-4);
    float width = 2.0 * z * length(ray) / float(bundle.virtual_resolution);
    float slope = width * sqrt(max(1.0 - cos_ray * cos_ray, 0.0)) / cos_ray;
    float tolerance = min(0.5 * slope, 0.5 * lateral);
    if (occluded_from_point(head, quantize_depth(point_face_depth(z - tolerance - clearance) * (1.0 - 4.0 * DEPTH_EPSILON)))) {
        // The nearest fragment from the light, at head's depth along the
        // pixel's ray.
        vec3 hit = ray * (nearest_depth_from_point(head) * bundle.center_radius.w) - rel;
        if (!meets_a_neighbour_first(hit, -rel, true, ng, cos_geometric, s.edge, s.shading_normal.w, sample_index)) {
            return vec3(0.0);
        }
    }
    vec3 irradiance_vector = light_irradiance_vector(light, s.position.xyz, s.shading_normal.xyz, rel);
    moments = moments_of(light.intensity_cos_inner.rgb, irradiance_vector);
    return light.intensity_cos_inner.rgb * max(dot(irradiance_vector, s.shading_normal.xyz), 0.0);
}

void gather_light(uint texel) {
    // An emitter patch with four samples or more: each footprint sample
    // of a texel sees every fourth of them, in turn, as the direction
    // gather takes them. A patch with fewer lights all four, or the
    // turns would print its samples' pattern along it.
    LightParams light = light_params(bundle.direction_index / 6u);
    float share = light.emitter_corner_weight.w;
    bool rotated = bundle_mode() == MODE_POINT_FACE && share > 0.0
        && share * float(ROTATED_EMITTER_SAMPLES) <= 1.0;
    uint first = rotated ? (bundle.direction_index / 6u + texel) % SAMPLES_PER_TEXEL : 0u;
    uint count = rotated ? 1u : SAMPLES_PER_TEXEL;
    // The texel's light is the mean over its samples; a sun's, over those
    // of this pass's tile whose test it can trust where any is
    // (directional_sample), standing for all of the tile's.
    vec3 sum = vec3(0.0);
    vec3 trusted_sum = vec3(0.0);
    Moments moments = no_moments();
    Moments trusted_moments = no_moments();
    uint in_tile = 0u;
    uint trusted_count = 0u;
    for (uint k = first; k < first + count; ++k) {
        uint sample_index = texel * SAMPLES_PER_TEXEL + k;
        TexelSample s = texel_sample(sample_index);
        if (!serves(s)) {
            return;
        }
        vec3 e;
        Moments m;
        bool trusted = false;
        if (bundle_mode() == MODE_DIRECTIONAL) {
            e = directional_sample(s, sample_index, m, trusted);
        } else {
            e = point_face_sample(s, sample_index, light, bundle.direction_index % 6u, m);
            e.rgb *= bundle.light.rgb;
            m = scaled_moments(m, bundle.light.rgb);
        }
        if (e.x >= 0.0) {
            in_tile += 1u;
            sum += e;
            add_moments(moments, m);
            if (trusted) {
                trusted_sum += e;
                add_moments(trusted_moments, m);
                trusted_count += 1u;
            }
        }
    }
    if (trusted_count > 0u && trusted_count < in_tile) {
        float scale = float(in_tile) / float(trusted_count);
        sum = trusted_sum * scale;
        moments = scaled_moments(trusted_moments, vec3(scale));
    }
    if (in_tile > 0u) {
        direct_accumulators[texel] += vec4(sum / float(count), 0.0);
        if (gathers_directional()) {
            uint m = texel * 4u;
            float share = 1.0 / float(count);
            direct_directional_accumulators[m] += vec4(moments.total * share, 0.0);
            direct_directional_accumulators[m + 1u] += vec4(moments.x * share, 0.0);
            direct_directional_accumulators[m + 2u] += vec4(moments.y * share, 0.0);
            direct_directional_accumulators[m + 3u] += vec4(moments.z * share, 0.0);
        }
    }
}

void main() {
    bool listed = (bundle_mode_word() & MODE_FLAG_LISTED_GROUPS) != 0u;
    uint group = listed ? gather_groups[gl_WorkGroupID.x] : gl_WorkGroupID.x;
    uint texel = group * GATHER_WORKGROUP_SIZE + gl_LocalInvocationID.x;
    if (texel >= bundle.texel_count || pass_overflowed()) {
        return;
    }
    if (bundle_mode() == MODE_SAMPLE) {
        gather_sample(texel);
    } else {
        gather_light(texel);
    }
}
