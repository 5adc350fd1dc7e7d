// The bundle projection, the one place that maps world points to a bundle
// pass's screen and depth: used by the raster (bundle.vert) and by every
// gather, so that a receiver finds the very pixel and depth its surface was
// rasterized at. Needs the `bundle` push constants.
//
// Orthographic bundles (global directions and directional lights) cover
// the scene's bounding sphere (center_radius): screen x along axis_u,
// screen y along axis_v, depth along axis_d, all in [0, 1]. Point-light
// faces are 90-degree frusta from the light at center_radius.xyz, with
// depth the view-axis distance over the far distance center_radius.w.

// Depths are quantized to 30 bits, interpolated in float32 (24-bit
// mantissa): a surface closer than this is at the same depth.
const float DEPTH_EPSILON = 1.0 / 262144.0;

uint quantize_depth(float depth) {
    return min(uint(clamp(depth, 0.0, 1.0) * float(NODE_DEPTH_MAX)), uint(NODE_DEPTH_MAX));
}

// The depth a quantized depth stands for: quantize_depth's inverse, to
// within one step.
float dequantize_depth(uint depth) {
    return float(depth) / float(NODE_DEPTH_MAX);
}

// A world point in the pass's view frame: (screen x, screen y, depth axis)
// relative to the sphere centre, or to the light for a point-light face.
vec3 bundle_view(vec3 position) {
    vec3 rel = position - bundle.center_radius.xyz;
    return vec3(dot(rel, bundle.axis_u.xyz), dot(rel, bundle.axis_v.xyz), dot(rel, bundle.axis_d.xyz));
}

// Orthographic: normalized device coordinates, [0, 1] screen position and
// [0, 1] depth of a view-frame point.
vec2 ortho_ndc(vec3 view) {
    return view.xy * (1.0 / bundle.center_radius.w);
}

vec2 ortho_screen(vec3 view) {
    return view.xy * (1.0 / bundle.center_radius.w) * 0.5 + 0.5;
}

float ortho_depth(float view_z) {
    return view_z * (1.0 / bundle.center_radius.w) * 0.5 + 0.5;
}

// Point-light face: [0, 1] screen position of a view-frame point in front
// of the light, and its depth.
vec2 point_face_screen(vec3 view) {
    return (view.xy / view.z) * 0.5 + 0.5;
}

float point_face_depth(float view_z) {
    return view_z / bundle.center_radius.w;
}

// Where the bundle raster puts a world point: its clip position, over the
// whole virtual screen (the render area selects the tile, so each ray is
// rasterized the same in any tiling), and the depth its fragment stores.
// A point-light face is a 90-degree frustum from the light whose depth is
// the view-axis distance over the far distance: linear in world space, so
// its perspective-correct interpolation is exact.
vec4 bundle_clip_position(vec3 position, out float depth) {
    vec3 view = bundle_view(position);
    if (bundle_mode() == MODE_POINT_FACE) {
        float far_distance = bundle.center_radius.w;
        float near_distance = far_distance * 1e-5;
        float a = far_distance / (far_distance - near_distance);
        depth = point_face_depth(view.z);
        return vec4(view.x, view.y, a * (view.z - near_distance), view.z);
    }
    depth = ortho_depth(view.z);
    return vec4(ortho_ndc(view), depth, 1.0);
}

// The ray of the whole virtual screen that a [0, 1] screen position falls
// on (tiles included).
uvec2 virtual_pixel_of(vec2 screen) {
    return uvec2(clamp(screen * float(bundle.virtual_resolution), vec2(0.0), vec2(bundle.virtual_resolution - 1u)));
}

// Orthographic: the distance between neighbouring rays, world units.
float ortho_ray_spacing() {
    return 2.0 * bundle.center_radius.w / float(bundle.virtual_resolution);
}

// The centre of a virtual pixel, in normalized device coordinates.
vec2 pixel_centre_ndc(uvec2 virtual_pixel) {
    return ((vec2(virtual_pixel) + 0.5) / float(bundle.virtual_resolution)) * 2.0 - 1.0;
}

// Orthographic: where the ray of `virtual_pixel` crosses the tangent plane
// through view-frame point `view` with geometric normal `ng`
// (cos_geometric = dot(axis_d, ng)): `offset` is the ray's lateral offset
// from the point (world), and the result how far along axis_d from the
// point's depth it crosses, clamped to 64 ray spacings at grazing angles.
float crossing_along(vec3 view, uvec2 virtual_pixel, vec3 ng, float cos_geometric, out vec3 offset) {
    vec2 lateral = pixel_centre_ndc(virtual_pixel) * bundle.center_radius.w - view.xy;
    offset = lateral.x * bundle.axis_u.xyz + lateral.y * bundle.axis_v.xyz;
    float ray_spacing = ortho_ray_spacing();
    float along = -dot(offset, ng) / (abs(cos_geometric) > 1e-4 ? cos_geometric : 1e-4);
    return clamp(along, -64.0 * ray_spacing, 64.0 * ray_spacing);
}

// Orthographic: the depth at which the ray of `virtual_pixel` crosses the
// tangent plane through `view`. The pixel's ray runs through the pixel
// centre, up to 0.71 ray spacings beside the point; starting it on the
// point's own plane puts the surface itself at the origin's depth, so any
// layer behind it (the far side of a thin wall) stays behind. `crossing`:
// where it crosses, from the point (world).
float tangent_plane_depth(vec3 view, uvec2 virtual_pixel, vec3 ng, float cos_geometric, out vec3 crossing) {
    vec3 offset;
    float along = crossing_along(view, virtual_pixel, ng, cos_geometric, offset);
    crossing = offset + along * bundle.axis_d.xyz;
    return ortho_depth(view.z) + along * (1.0 / bundle.center_radius.w) * 0.5;
}

// How far along the ray, in depth units, the back faces met after a ray
// starts at `crossing` from the sample (tangent_plane_depth; zero for a
// ray started level with the sample, above its surface) are its own surface
// rising over the crossing rather than an occluder's back: those whose
// point lies no higher above the tangent plane than the crossing lies from
// the sample, a surface rising at up to 45° between the two. The edge
// clearance lets a crossing lie past facets bending up by less than that
// (src/bake/edge_clearance.rs, SMOOTH_BEND_COS), so the ray may start
// under them and leave them through their backs: on the Cornell box's
// Suzanne such back faces ended 5% of her texels' directions with no
// light. At least a quarter ray spacing (a surface curving away from its
// plane), at most 64 (the crossing's own bound). Only one-sided back
// faces: a front face or a two-sided one so near is an occluder that the
// ray meets as it leaves the crossing.
float own_surface_back_reach(vec3 crossing, float cos_geometric) {
    float ray_spacing = ortho_ray_spacing();
    float rise = length(crossing) / max(abs(cos_geometric), 1e-4);
    return clamp(rise, 0.25 * ray_spacing, 64.0 * ray_spacing) * (0.5 / bundle.center_radius.w);
}

// How high a surface of concavity κ rises over its tangent plane at s from
// the point: ½·κ·s², at most `highest`, how high it rises around the
// point at all (src/bake/facet_concavity.rs).
float concave_rise(float concavity, float highest, float s) {
    return min(0.5 * concavity * s * s, highest);
}

// A curved surface (with concavity κ > 0, TexelSample's
// geometric_normal.w: a tessellated patch's, or the rise of a low-poly
// mesh's next facets, src/bake/facet_concavity.rs) rises above its tangent
// plane by ½·κ·s² at s from the point, so a ray that starts on the plane s
// away may start under it and shadow the point by its own surface. The
// distance along the ray, in depth units, that clears that rise: ½·κ·s²,
// at most `highest` (how high the surface around the point rises at all),
// over the ray's cosine to the normal, at most two ray spacings. Zero for
// κ = 0.
float concave_clearance(vec3 view, uvec2 virtual_pixel, vec3 ng, float cos_geometric, float concavity, float highest) {
    if (concavity <= 0.0) {
        return 0.0;
    }
    vec2 lateral = pixel_centre_ndc(virtual_pixel) * bundle.center_radius.w - view.xy;
    vec3 offset = lateral.x * bundle.axis_u.xyz + lateral.y * bundle.axis_v.xyz;
    float cosine = max(abs(cos_geometric), 1e-4);
    float ray_spacing = ortho_ray_spacing();
    float along = clamp(-dot(offset, ng) / (cos_geometric >= 0.0 ? cosine : -cosine), -64.0 * ray_spacing, 64.0 * ray_spacing);
    float s = length(offset + along * bundle.axis_d.xyz);
    float distance = min(concave_rise(concavity, highest, s) / cosine, 2.0 * ray_spacing);
    return distance * (0.5 / bundle.center_radius.w);
}

// The edge clearance's levels as an integer (`levels`:
// TexelSample.shading_normal.w, whose sign says floored_clearance),
// direction 0's bits the smooth bend near (smooth_bend_near).
uint edge_level_code(float levels) {
    return uint(levels < 0.0 ? -1.0 - levels : levels);
}

// The steepest bend (radians, rounded up to a step of
// EDGE_SMOOTH_BEND_STEPS) of the surfaces bent up from a sample's plane by
// 45° or less that lie nearer the sample than the floored clearance; 0 for
// none.
float smooth_bend_near(float levels) {
    uint steps = edge_level_code(levels) & ((1u << uint(EDGE_LEVEL_BITS)) - 1u);
    return float(steps) * (0.78539816 / float(EDGE_SMOOTH_BEND_STEPS));
}

// How far the tangent plane of a sample runs clear of other surfaces
// toward `crossing`, a vector along it from the sample: the lesser of its
// clearances in the two measured directions either side
// (src/bake/edge_clearance.rs). `edge` is TexelSample.edge, `levels`
// TexelSample.shading_normal.w. Between two directions 45° apart a plane
// wall comes nearer than both by at most 8%.
float clearance_toward(vec3 crossing, vec3 ng, vec4 edge, float levels) {
    // The eighth of the turn from edge.xyz toward cross(ng, edge.xyz) that
    // the crossing lies in, by comparisons rather than atan.
    float x = dot(crossing, edge.xyz);
    float y = dot(crossing, cross(ng, edge.xyz));
    uint k;
    if (y >= 0.0) {
        k = x >= 0.0 ? (y < x ? 0u : 1u) : (y > -x ? 2u : 3u);
    } else {
        k = x < 0.0 ? (-y < -x ? 4u : 5u) : (-y > x ? 6u : 7u);
    }
    uint mask = (1u << uint(EDGE_LEVEL_BITS)) - 1u;
    uint code = edge_level_code(levels) & ~mask;
    uint level = min((code >> (uint(EDGE_LEVEL_BITS) * k)) & mask,
                     (code >> (uint(EDGE_LEVEL_BITS) * ((k + 1u) % uint(EDGE_DIRECTIONS)))) & mask);
    return level == uint(EDGE_LEVEL_CLEAR) ? 1e30 : edge.w * exp2(float(level) / float(EDGE_LEVELS_PER_OCTAVE));
}

// The unit direction along a sample's tangent plane toward the surface
// that limits its clearance (`edge`: TexelSample.edge, edge.w > 0, at
// geometric normal `ng`): edge.xyz less its part along ng, which is that
// surface's tilt (src/bake/edge_clearance.rs, with_limiting_surface).
vec3 limit_direction(vec4 edge, vec3 ng) {
    vec3 along = edge.xyz - dot(edge.xyz, ng) * ng;
    return along / max(length(along), 1e-30);
}

// The surface that limits a sample's clearance, as a plane through its
// foot (where the clearance ray met it, edge.w along limit_direction) at
// its tilt, square to that direction, and how far it is known to run up
// from the foot and along it either way (LimitingSurface in
// src/bake/edge_clearance.rs, with_limiting_surface; `edge`:
// TexelSample.edge, edge.w > 0, at geometric normal `ng`).
struct LimitingPlane {
    vec3 normal;     // toward the sample
    vec3 up;         // along it, away from the sample's plane
    vec3 foot;       // from the sample
    float in_front;  // the sample's distance from it
    float extent;    // up from the foot; 0 where not measured
    vec2 aside;      // along the foot, toward cross(normal, up) and away; < 0: none
};

LimitingPlane limiting_plane(vec4 edge, vec3 ng) {
    // edge.xyz's part along ng is the tilt plus twice the levels of its
    // runs aside.
    float normal_part = dot(edge.xyz, ng);
    float levels = round(0.5 * normal_part);
    float tilt = normal_part - 2.0 * levels;
    float other_level = floor(levels / float(EDGE_ASIDE_LEVELS));
    vec2 aside_levels = vec2(levels - float(EDGE_ASIDE_LEVELS) * other_level, other_level);
    vec3 along = edge.xyz - normal_part * ng;
    float scale = length(along);
    vec3 toward = along / max(scale, 1e-30);
    float across = sqrt(max(1.0 - tilt * tilt, 0.0));
    LimitingPlane plane;
    plane.normal = tilt * ng - across * toward;
    plane.up = tilt * toward + across * ng;
    plane.foot = edge.w * toward;
    plane.in_front = edge.w * across;
    plane.extent = (scale - 1.0) * edge.w;
    for (int k = 0; k < 2; ++k) {
        plane.aside[k] = aside_levels[k] < 1.0
            ? -1.0 : edge.w * exp2((aside_levels[k] - 1.0) / float(EDGE_ASIDE_LEVELS_PER_OCTAVE));
    }
    return plane;
}

// Whether a point on the plane, `from_sample` from the sample, lies where
// the limiting surface is known to stand.
bool on_limiting_surface(LimitingPlane plane, vec3 from_sample) {
    vec3 from_foot = from_sample - plane.foot;
    float up_it = dot(from_foot, plane.up);
    float aside = dot(from_foot, cross(plane.normal, plane.up));
    float aside_extent = aside >= 0.0 ? plane.aside.x : plane.aside.y;
    return up_it >= 0.0 && up_it <= plane.extent && abs(aside) <= aside_extent;
}

// Whether the surface that limits a sample's clearance shadows it from a
// light along `to_light`: a point light's offset from the sample
// (`point` true), or a sun's direction. The surface is taken as the plane
// through its foot (where the clearance ray met it, edge.w along
// limit_direction) at its tilt, square to that direction
// (LimitingSurface in src/bake/edge_clearance.rs). The light lies behind
// it where the line to it crosses that plane before reaching it; the
// surface shadows the sample where that crossing lies no further up it
// and aside than it is known to run. The light passes ask this first: of
// a sample near a junction, the nearest crossing may lie past it, and the
// neighbour's crossing that stands in lies further out, where its line to
// the light may pass the surface's top edge (the Cornell box's bloc,
// whose bevelled foot hangs 2 cm over the floor, left a bright rim on it).
bool limiting_surface_shadows(vec3 to_light, bool point, vec3 ng, vec4 edge) {
    if (edge.w <= 0.0) {
        return false;
    }
    LimitingPlane plane = limiting_plane(edge, ng);
    if (plane.extent <= 0.0) {
        return false;
    }
    // The sample lies `in_front` of the plane, the light behind it where
    // its offset's part along the normal takes it past; the line to it
    // crosses the plane `reach` of the way. Not a point light crossed in
    // the last tenth of the way: a lit surface's sample on that very
    // surface lies on its plane, and lights the sample, as its patch does.
    float approach = dot(to_light, plane.normal);
    if (approach >= 0.0) {
        return false;
    }
    float reach = plane.in_front / -approach;
    if (point && reach > 0.9) {
        return false;
    }
    return on_limiting_surface(plane, reach * to_light);
}

// Whether a ray that starts at `crossing` from a sample (along its tangent
// plane) starts on the sample's side of every surface near it: within 3/4
// of the clearance that way (with the whole of it, a ray that starts right
// at a crease sees past it). A sample with no surface near is always.
bool clear_crossing(vec3 crossing, vec3 ng, vec4 edge, float levels) {
    return edge.w <= 0.0 || length(crossing) <= 0.75 * clearance_toward(crossing, ng, edge, levels);
}

// Whether a sample lies nearer the surface that limits it than its
// clearance edge.w, the floor (`levels`: TexelSample.shading_normal.w).
// Only a sample with such a surface is floored: then edge.w > 0.
bool floored_clearance(float levels) {
    return levels < 0.0;
}

// As clear_crossing, for the light passes, whose one test per texel
// sample decides its light, where a direction's is one of many: of a
// sample nearer its limiting surface than the floor, only crossings that
// lie no way toward that surface. Within 3/4 of the floor, a crossing
// toward it started past the other surface, under or behind it: a
// sample on a crease, where a chart ends at a wall or a step, read
// shadowed (Sponza's sunlit chart borders, with the suns' bundles at three
// times the directions' rays).
bool clear_light_crossing(vec3 crossing, vec3 ng, vec4 edge, float levels) {
    return clear_crossing(crossing, ng, edge, levels)
        && (!floored_clearance(levels) || dot(crossing, limit_direction(edge, ng)) <= 0.0);
}

// The crossing test of a light pass (`light`: clear_light_crossing) or of a
// direction pass (clear_crossing).
bool clear_pass_crossing(vec3 crossing, vec3 ng, vec4 edge, float levels, bool light) {
    return light ? clear_light_crossing(crossing, ng, edge, levels) : clear_crossing(crossing, ng, edge, levels);
}

// Orthographic: where the ray of the pixel `dx`, `dy` from `virtual_pixel`
// crosses the tangent plane through view-frame point `view`, as a vector
// from it, and that pixel.
vec3 ortho_crossing(vec3 view, uvec2 virtual_pixel, int dx, int dy, vec3 ng, float divisor, out uvec2 pixel) {
    ivec2 q = clamp(ivec2(virtual_pixel) + ivec2(dx, dy), ivec2(0), ivec2(bundle.virtual_resolution - 1u));
    pixel = uvec2(q);
    vec2 lateral = pixel_centre_ndc(pixel) * bundle.center_radius.w - view.xy;
    vec3 offset = lateral.x * bundle.axis_u.xyz + lateral.y * bundle.axis_v.xyz;
    return offset - (dot(offset, ng) / divisor) * bundle.axis_d.xyz;
}

// Of the 3 × 3 pixels around `virtual_pixel`, the one whose ray crosses the
// tangent plane through view-frame point `view` nearest to it, of those
// that cross it clear of other surfaces (`clear_crossing`) if any: at a
// crease the nearest crossing may lie beyond the other surface, a
// neighbour's on the sample's side. `clear` says whether it does,
// `nearest_clear` whether the nearest one does. The nearest is tested
// first: most samples have no surface near, or are clear at the nearest
// crossing, and search no further (testing all nine, with atan, made the
// Cornell box's gather 15% slower on lavapipe; this way it is within the
// noise). `junctions` false (a pipeline for workgroups whose samples have
// no surface near, gather.comp's gathers_junctions): every crossing is
// clear, and the search is compiled out. `light`: a light pass's test,
// whose crossings must be clear as clear_pass_crossing says.
uvec2 nearest_crossing_pixel(vec3 view, uvec2 virtual_pixel, vec3 ng, float cos_geometric, vec4 edge, float levels,
                             bool junctions, bool light, out bool clear, out bool nearest_clear) {
    float divisor = abs(cos_geometric) > 1e-4 ? cos_geometric : 1e-4;
    uvec2 best = virtual_pixel;
    vec3 best_crossing = vec3(0.0);
    float best_distance = 1e30;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            uvec2 q;
            vec3 crossing = ortho_crossing(view, virtual_pixel, dx, dy, ng, divisor, q);
            float distance = length(crossing);
            if (distance < best_distance) {
                best_distance = distance;
                best = q;
                best_crossing = crossing;
            }
        }
    }
    clear = !junctions || clear_pass_crossing(best_crossing, ng, edge, levels, light);
    nearest_clear = clear;
    if (clear) {
        return best;
    }
    // A neighbour's ray that heads into the surface that limits the
    // sample meets it displaced from where the sample's own ray would, by
    // its crossing's offset carried along the ray onto that surface's
    // plane: the clear crossing displaced least there stands in. Nearest
    // along the sample's own plane, it lay further up a wall than a sample
    // at the wall's foot, and its ray met the floor further out by the
    // cotangent (tests/junctions.rs, a_wall_s_lowest_texels_see_the_floor_
    // at_its_foot: 0.846 -> 0.884 of the texel-major baker; the gather then
    // reads the surface's light nearer still, limiting_surface_hit). The
    // choice is among clear crossings only, so a plane taken up to 22.5°
    // from the surface's own changes which, not whether, a ray starts clear
    // of it.
    vec3 ray = cos_geometric >= 0.0 ? bundle.axis_d.xyz : -bundle.axis_d.xyz;
    vec3 limiting_normal = limiting_plane(edge, ng).normal;
    float into = min(dot(ray, limiting_normal), 0.0);
    best_distance = 1e30;
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            uvec2 q;
            vec3 crossing = ortho_crossing(view, virtual_pixel, dx, dy, ng, divisor, q);
            vec3 displacement = into < 0.0 ? crossing - ray * (dot(crossing, limiting_normal) / min(into, -1e-3)) : crossing;
            float distance = length(displacement);
            if (distance < best_distance && clear_pass_crossing(crossing, ng, edge, levels, light)) {
                best_distance = distance;
                best = q;
                clear = true;
            }
        }
    }
    return best;
}

// The ray of a point-light face's pixel `virtual_pixel` from the light,
// scaled to 1 along the face's axis: the point at view-axis distance z
// lies z times it from the light.
vec3 point_face_ray(uvec2 virtual_pixel) {
    vec2 centre = pixel_centre_ndc(virtual_pixel);
    return centre.x * bundle.axis_u.xyz + centre.y * bundle.axis_v.xyz + bundle.axis_d.xyz;
}

// Point-light face: the view-axis distance at which the ray from the light
// through `virtual_pixel` crosses the tangent plane through the point at
// `rel` from the light (view-axis distance view_z), at least half the
// point's own: where the shadow test along it ends. Where it crosses
// beyond twice the point's distance, or never (light grazing the plane,
// within a pixel's angle of it), the ray stays on the light's side of the
// plane past the point, and the test ends at the point's own distance:
// what lies beyond is behind the point. Such a ray used to count as
// crossing at twice the distance, so of the 3 × 3 pixels a ray that met
// the plane well short of the point (clamped to half the distance)
// looked nearer, was taken, and the point's own surface shadowed it: the
// ceiling beside the Cornell lamp's 1 cm sides, lit from a degree below
// its plane.
float point_face_tangent_distance(vec3 rel, float view_z, uvec2 virtual_pixel, vec3 ng) {
    vec3 ray = point_face_ray(virtual_pixel);
    float toward = dot(ray, ng);
    float t = toward < 0.0 ? dot(rel, ng) / toward : 1e30;
    return t > 2.0 * view_z ? view_z : max(t, 0.5 * view_z);
}

// Of the 3 × 3 pixels around `virtual_pixel` of a point-light face, the
// one whose ray from the light crosses the tangent plane through the point
// at `rel` nearest to it: as for `nearest_crossing_pixel`, a ray that
// crosses far along the plane may cross past a crease, and be shadowed by
// the surface beyond it. Where the sample knows its nearest other surface
// (`edge`: TexelSample.edge), the nearest of the crossings that lie at
// most a quarter of its distance toward it, if any: at a crease the
// nearest crossing may lie beyond the wall, while a neighbour's lies on
// the sample's side (the Cornell box's lamp on its chart borders: 0.906
// of the texel-major bake with the nearest, 0.984 with half, 0.999 with a
// quarter, 1.003 with none); of a sample nearer that surface than its
// floored clearance (`levels`: TexelSample.shading_normal.w), those that lie
// no way toward it (clear_light_crossing). `lateral` is how far from the
// point it crosses.
uvec2 point_face_nearest_crossing_pixel(vec3 rel, float view_z, uvec2 virtual_pixel, vec3 ng, vec4 edge, float levels,
                                        out float lateral) {
    uvec2 best = virtual_pixel;
    float best_distance = 1e30;
    bool best_clear = false;
    vec3 toward_edge = limit_direction(edge, ng);
    for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
            uvec2 q = uvec2(clamp(ivec2(virtual_pixel) + ivec2(dx, dy), ivec2(0), ivec2(bundle.virtual_resolution - 1u)));
            vec3 offset = point_face_ray(q) * point_face_tangent_distance(rel, view_z, q, ng) - rel;
            float distance = length(offset);
            bool clear = edge.w <= 0.0 || dot(offset, toward_edge) <= (floored_clearance(levels) ? 0.0 : 0.25 * edge.w);
            if ((clear && !best_clear) || (clear == best_clear && distance < best_distance)) {
                best_distance = distance;
                best = q;
                best_clear = clear;
            }
        }
    }
    lateral = best_distance;
    return best;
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
