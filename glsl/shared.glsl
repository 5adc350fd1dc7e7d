// The one source of truth for what the GLSL stages and the Rust host share:
// binding numbers, layout sizes and bit fields. build.rs turns every
// `#define NAME NUMBER` line into a Rust constant (crate::gpu::shared), and a
// test checks the Rust struct sizes against the *_BYTES values here.
// Only plain `#define NAME NUMBER` lines are exported; keep them that way.

#define BINDING_VERTICES 0
#define BINDING_LIGHTMAPS 1
#define BINDING_RADIANCE_CACHE 2
#define BINDING_HEADS 3
#define BINDING_FRAGMENT_COUNTER 4
#define BINDING_TEXEL_SAMPLES 5
#define BINDING_ACCUMULATORS 6
#define BINDING_PROBE_POSITIONS 7
#define BINDING_PROBE_ACCUMULATORS 8
#define BINDING_DIRECT_ACCUMULATORS 9
#define BINDING_LIGHTS 10
#define BINDING_SKY_RADIANCE 11
#define BINDING_COSINE_WEIGHTS 12
#define BINDING_TESSELLATION 13
#define BINDING_DISPLACEMENT 14
#define BINDING_PATCH_QUERIES 15
#define BINDING_PATCH_POINTS 16
#define BINDING_CUT_OUTS 17
#define BINDING_CUT_OUT_TEXELS 18
#define BINDING_DIRECTIONAL_ACCUMULATORS 19
#define BINDING_DIRECT_DIRECTIONAL_ACCUMULATORS 20
#define BINDING_GLOSSY_RECEIVERS 21
#define BINDING_TRANSFER_ATLAS 22
#define BINDING_PASS_DIRECTIONS 23
#define BINDING_GLOSSY_HISTORY 24
#define BINDING_GATHER_GROUPS 25
#define BINDING_FRAGMENT_NODES 26
#define BINDING_OVERHANGS 27
#define BINDING_COUNT 28

#define BUNDLE_VERTEX_BYTES 64
#define TESSELLATION_PARAMS_BYTES 48
#define CUT_OUT_PARAMS_BYTES 32
#define PATCH_QUERY_BYTES 32
#define LIGHTMAP_INFO_BYTES 16
#define RADIANCE_ENTRY_BYTES 16
#define FRAGMENT_NODE_BYTES 12
#define TEXEL_SAMPLE_BYTES 64
#define ACCUMULATOR_BYTES 16
// With --directional sh1, four vec4 per receiver: the sums of L and of
// L·ωx, L·ωy, L·ωz over its hemisphere samples, rgb each (docs/directional.md).
#define DIRECTIONAL_ACCUMULATOR_BYTES 64
// The transfer atlas (transfer_atlas.glsl): per receiver its specular
// lobe; per radiance-cache entry, twice (read and written halves), a vec4.
#define GLOSSY_RECEIVER_BYTES 32
#define TRANSFER_ENTRY_BYTES 16
#define PASS_DIRECTION_BYTES 16
// Each glossy receiver keeps the radiance it met in its last this many
// directions (RGB9E5, and the direction + 1 it was met in, so that a slot
// of a direction it did not gather in is known), and reflects all of them
// toward the next one.
#define GLOSSY_HISTORY 64
#define GLOSSY_HISTORY_SLOT_BYTES 8
// GlossyReceiver.model
#define GLOSSY_NONE 0
#define GLOSSY_GGX 1
// Lambert's BRDF routed through the atlas, to check the atlas against the
// diffuse path.
#define GLOSSY_LAMBERT 2
// Per receiver, one float: the sum over a pass's samples of cos θ / C,
// C = ∫ of the clamped shading cosine over the geometric hemisphere.
#define COSINE_WEIGHT_BYTES 4
#define BUNDLE_PUSH_BYTES 128
#define PROBE_POSITION_BYTES 16
// Nine vec4 per probe: rgb = SH coefficient k of incident radiance; the
// first one's w counts back-face hits.
#define SH_COEFFICIENTS 9
#define PROBE_ACCUMULATOR_BYTES 144
#define LIGHT_BYTES 128
// An emitter sample that carries at most 1/this of its patch's light
// lights one footprint sample of each texel, in turn; others light all.
#define ROTATED_EMITTER_SAMPLES 4

// BundlePush.mode: what a pass computes (the bits under MODE_MASK), and
// MODE_FLAG_DIRECTIONAL when the receivers also gather the radiance's
// moments for directional lightmaps.
#define MODE_MASK 255
#define MODE_FLAG_DIRECTIONAL 256
// The pass reads and writes the transfer atlas (glossy interreflection).
#define MODE_FLAG_GLOSSY 512
// ... and its cache is the whole outgoing light, so direct light reflected
// by glossy surfaces belongs to it (not to passes of one more bounce).
#define MODE_FLAG_GLOSSY_DIRECT 1024
// A split bake traces each direction twice (src/bake/far_rays.rs): at the
// region's ray spacing over the window its receivers project into, where
// only receivers of RAY_CLASS_FINE gather, and coarser over the whole
// screen, where only those of RAY_CLASS_COARSE do.
#define MODE_FLAG_FINE_RAYS 2048
#define MODE_FLAG_COARSE_RAYS 4096
// The texel gather runs only the workgroups of receivers that may lie in
// the pass's tile, listed by the host (src/bake/texel_gather.rs): workgroup
// k of the dispatch gathers receiver group gather_groups[k].
#define MODE_FLAG_LISTED_GROUPS 8192
// A tile pass rasterizes its tile and, beside each of its edges that is not
// its window's, one ray more (MODE_FLAG_APRON_*): a receiver that the tile
// gathers may read the lists of the rays around the one it takes
// (limiting_surface_hit in gather.comp) as the untiled pass would, so that
// the result does not depend on the tiling. The heads cover the whole
// rectangle (raster_origin, raster_extent).
#define MODE_FLAG_APRON_LOW_X 16384
#define MODE_FLAG_APRON_HIGH_X 32768
#define MODE_FLAG_APRON_LOW_Y 65536
#define MODE_FLAG_APRON_HIGH_Y 131072
// The pass's workgroups hold no receiver with a surface near (no sample's
// edge clearance, TexelSample.edge.w, above 0): the gather is built
// without the code of junctions (src/bake/texel_gather.rs).
#define MODE_FLAG_NO_JUNCTIONS 262144
// Sample: a global direction; receivers gather radiance from both
// orientations of its lines (escaped rays see the sky buffer).
#define MODE_SAMPLE 0
// Directional light: axis_d points toward the light; receivers that see
// past every fragment get light_irradiance * cos.
#define MODE_DIRECTIONAL 1
// Point light, one cube face: a perspective bundle from the light at
// center_radius.xyz along axis_d; direction_index = light * 6 + face.
#define MODE_POINT_FACE 2
// The bits of BundlePush.mode a gather pipeline is built for (MODE_MASK,
// MODE_FLAG_DIRECTIONAL, MODE_FLAG_GLOSSY and MODE_FLAG_NO_JUNCTIONS): its
// specialization constant SPECIALIZATION_BUNDLE_MODE holds them, so that
// each pipeline keeps only its own mode's code (lavapipe runs both sides
// of a branch, masked, however uniform the condition: src/bake/texel_gather.rs).
#define SPECIALIZED_MODE_BITS 263167
#define SPECIALIZATION_BUNDLE_MODE 0
// The bundle pass's fragment stage is specialized, for the same reason, by
// what the bake's surfaces need (SPECIALIZATION_BUNDLE_SURFACES): alpha
// tests, the transfer atlas. Without specialization it keeps both.
#define SPECIALIZATION_BUNDLE_SURFACES 1
#define SURFACES_CUT_OUTS 1
#define SURFACES_GLOSSY 2
// A light pass's fragment stage: each pixel's head word keeps only the one
// depth its shadow test reads (bundle_fragment.glsl), and no node is
// appended.
#define SURFACES_OCCLUDERS_ONLY 4
// The gathers read the pool's nodes as texels of BINDING_FRAGMENT_NODES
// where the device's texel buffers can hold the whole pool (1), else by
// the pool's device address (0): src/bake/resources.rs.
#define SPECIALIZATION_FRAGMENT_NODES 2

// Which of a split bake's passes a receiver gathers from: with its
// own-surface rise R, TexelSample.position.w is R for RAY_CLASS_FINE and
// -1 - R for RAY_CLASS_COARSE (TexelSample::set_ray_class).
#define RAY_CLASS_FINE 0
#define RAY_CLASS_COARSE 1

// Each texel carries this many sample points spread over its footprint;
// direction k uses sample (k + texel) mod SAMPLES_PER_TEXEL, so the texel
// value averages its footprint over the directions.
#define SAMPLES_PER_TEXEL 4

// A texel sample's clearance (TexelSample.edge, src/bake/edge_clearance.rs)
// is measured in EDGE_DIRECTIONS directions along its tangent plane,
// evenly spread from the nearest (edge.xyz) toward cross(normal, edge.xyz).
// Direction j's is edge.w · 2^(level / EDGE_LEVELS_PER_OCTAVE), rounded
// down, its level in bits EDGE_LEVEL_BITS·j of TexelSample.shading_normal.w
// (an integer below 2^24, so exact as a float); EDGE_LEVEL_CLEAR: nothing
// within reach. Where the nearest surface lies nearer than the least
// clearance a sample gets (edge_clearance::MIN_CLEARANCE), edge.w is that
// floor, and shading_normal.w holds −1 − the levels: the sample lies
// nearer the surface than edge.w says (on a crease, often). Direction 0's
// level is 0 by construction (its surface is the nearest), so its bits
// carry instead the steepest bend of the surfaces bent up from the plane
// by 45° or less (which set no limit) that lie nearer than that floor, in
// steps of 45°/EDGE_SMOOTH_BEND_STEPS rounded up, 0 for none (a bevel
// between a floor and a wall, a moulding's facets; meets_a_neighbour_first).
#define EDGE_DIRECTIONS 8
#define EDGE_LEVEL_BITS 3
#define EDGE_LEVELS_PER_OCTAVE 2
#define EDGE_LEVEL_CLEAR 7
#define EDGE_SMOOTH_BEND_STEPS 7
// The light passes take a first fragment low over a sample for a lit
// neighbour bent up by β or less only with the light this much higher than
// β over the sample's plane (meets_a_neighbour_first in glsl/gather.comp).
#define NEIGHBOUR_LIGHT_MARGIN_DEGREES 10
// And only toward a light no surface stands before within a few texels:
// a sample with such a bend near is probed along the directions of that
// cone (src/bake/edge_clearance.rs, overhangs), in OVERHANG_RINGS rings of
// OVERHANG_AZIMUTHS each, from the cone's lowest elevation up in steps of
// 1/OVERHANG_RINGS of the way to the zenith, then the zenith: bit
// OVERHANG_AZIMUTHS·r + k of the sample's word in BINDING_OVERHANGS is set
// where the ray of ring r at azimuth (k + (r mod 2)/2)·360°/
// OVERHANG_AZIMUTHS met one (ring OVERHANG_RINGS, the zenith, has one
// ray), the azimuth turning from the direction of the surface that limits
// the sample (TexelSample.edge) toward normal × it.
#define OVERHANG_RINGS 3
#define OVERHANG_AZIMUTHS 10
// How far the surface that limits the clearance runs along its foot
// either way, in the levels of the clearance its level k stands for:
// 2^((k − 1) / EDGE_ASIDE_LEVELS_PER_OCTAVE) clearances (k ≥ 1), each
// side's below EDGE_ASIDE_LEVELS (src/bake/edge_clearance.rs).
#define EDGE_ASIDE_LEVELS_PER_OCTAVE 4
#define EDGE_ASIDE_LEVELS 64

#define GATHER_WORKGROUP_SIZE 64

// BundleVertex.flags
#define VERTEX_FLAG_PER_VERTEX_RADIANCE 1
#define VERTEX_FLAG_TWO_SIDED 2
// Its material may reflect through the transfer atlas: its fragments read it.
#define VERTEX_FLAG_GLOSSY 4

// TessellationParams.mode (see tessellation.glsl)
#define TESSELLATION_FLAT 0
#define TESSELLATION_PN 1
#define TESSELLATION_PHONG 2
// BundleVertex.tessellation of an untessellated material, and
// TessellationParams.displacement_texture_offset without a texture.
#define NO_TESSELLATION 0xffffffff
#define NO_DISPLACEMENT_TEXTURE 0xffffffff
// The bundle pass's patch lists: three control points, the base triangle.
#define PATCH_CONTROL_POINTS 3
// BundleVertex.cut_out of a material that is not alpha-tested, and
// CutOutParams.texture_offset without a base colour texture.
#define NO_CUT_OUT 0xffffffff
#define NO_CUT_OUT_TEXTURE 0xffffffff

// Fragment node key: depth in the high 30 bits, then the two-sided bit, then
// the facing bit (1 = back-facing as seen along +d), so one unsigned compare
// orders fragments by depth.
#define NODE_DEPTH_SHIFT 2
#define NODE_TWO_SIDED_BIT 2
#define NODE_BACK_FACING_BIT 1
#define NODE_DEPTH_MAX 0x3fffffff
#define LIST_END 0xffffffff

// The preview renderer's own descriptor set.
#define PREVIEW_BINDING_VERTICES 0
#define PREVIEW_BINDING_MATERIALS 1
#define PREVIEW_BINDING_TEXTURES 2
#define PREVIEW_BINDING_LIGHTMAPS 3
#define PREVIEW_BINDING_IRRADIANCE 4
#define PREVIEW_BINDING_TESSELLATION 5
#define PREVIEW_BINDING_DISPLACEMENT 6
#define PREVIEW_VERTEX_BYTES 80
#define PREVIEW_MATERIAL_BYTES 64
#define PREVIEW_PUSH_BYTES 96
#define PREVIEW_NO_LIGHTMAP 0xffffffff
#define PREVIEW_NO_TEXTURE 0xffffffff
// PreviewPush.mode
#define PREVIEW_MODE_SHADED 0
#define PREVIEW_MODE_IRRADIANCE 1
#define PREVIEW_MODE_TEXELS 2

#ifdef GLSL_SIDE

struct BundleVertex {
    vec3 position;        // world space
    uint radiance_source; // lightmap index, or radiance-cache entry for per-vertex radiance
    vec2 lightmap_uv;
    uint flags;
    uint tessellation;    // index into the TessellationParams, or NO_TESSELLATION
    uint normal;          // unit normal, octahedral, packSnorm2x16
    uint cut_out;         // index into the CutOutParams, or NO_CUT_OUT
    vec2 displacement_uv; // the displacement texture's UV set, its transform applied
    vec2 material_uv;     // the base colour texture's UV set, its transform applied
    uint padding0;
    uint padding1;
};

// An alpha-tested (MASK) material (cut_outs.glsl): one per such material
// of the scene.
struct CutOutParams {
    float alpha_factor;   // baseColorFactor.a
    float alpha_cutoff;
    uint texture_offset;  // first texel in the cut-out texels, or NO_CUT_OUT_TEXTURE
    uint texture_width;
    uint texture_height;
    uint padding0;
    uint padding1;
    uint padding2;
};

// One point of one patch for tessellation_check.comp: the patch's three
// vertex indices and the corners' weights.
struct PatchQuery {
    uvec4 vertices;    // xyz; w unused
    vec4 coordinates;  // xyz; w unused
};

// How a material tessellates (tessellation.glsl): one per tessellated
// material of the scene.
struct TessellationParams {
    uint mode;                  // TESSELLATION_FLAT, _PN or _PHONG
    float phong_alpha;          // Phong tessellation's shape factor
    float edge_length;          // target world-space edge length, metres
    float max_level;            // largest tessellation level
    float displacement_factor;  // metres per unit of the texture's red channel
    float displacement_offset;  // metres
    uint displacement_texture_offset; // first texel in the displacement texels, or NO_DISPLACEMENT_TEXTURE
    uint displacement_texture_width;
    uint displacement_texture_height;
    uint padding0;
    uint padding1;
    uint padding2;
};

// A receiver's specular lobe for the transfer atlas.
struct GlossyReceiver {
    vec4 f0_alpha;    // rgb: F0 (GGX) or the albedo (GLOSSY_LAMBERT); w: GGX alpha = roughness²
    uint model;       // GLOSSY_NONE, GLOSSY_GGX or GLOSSY_LAMBERT
    uint cache_entry; // its radiance-cache entry, where its transfer goes
    uint history;     // its first slot in the glossy history
    uint padding;
};

struct LightmapInfo {
    uint cache_offset; // first radiance-cache entry of this lightmap's texel grid
    uint width;
    uint height;
    uint padding;
};

struct FragmentNode {
    uint key;      // depth << 2 | two_sided << 1 | back_facing
    uint radiance; // RGB9E5 outgoing radiance
    uint next;     // next node of this pixel's list, or LIST_END
};

#ifndef PREVIEW_SIDE
// The fragment pool is reached through its device address, not a
// descriptor, so that it can be larger than maxStorageBufferRange.
layout(buffer_reference, std430, buffer_reference_align = 4) buffer FragmentPool {
    FragmentNode nodes[];
};

struct LightParams {
    vec4 position_range;      // xyz; w = range, 0 for none
    vec4 direction_cos_outer; // xyz travel direction; w = cos(outer cone), -2 for a point light
    vec4 intensity_cos_inner; // rgb candela (an emitter sample: radiance); w = cos(inner cone)
    // An emitter sample's patch: three corners; w = the share of it the
    // sample carries (0 for a punctual light), then that share's area,
    // then 1 for a parallelogram (the fourth corner across the first), 0
    // for a triangle.
    vec4 emitter_corner_weight;
    vec4 emitter_corner_area;
    vec4 emitter_corner;
    // The axes x and y of this cube of the light's passes (z = x × y),
    // turned (src/bake/lights.rs, LightCube); w unused.
    vec4 cube_x;
    vec4 cube_y;
};

struct TexelSample {
    vec4 position;          // xyz world position; w: ray class and own-surface rise (see RAY_CLASS_FINE)
    vec4 shading_normal;    // xyz; w: the edge clearance's levels (an integer; src/bake/edge_clearance.rs)
    vec4 geometric_normal;  // xyz; the hemisphere never goes below it; w: concavity (1/m, see concave_clearance)
    vec4 edge;              // xyz: unit direction along the tangent plane to the nearest other surface;
                            // w: its distance, the edge clearance (m, 0: none; src/bake/edge_clearance.rs)
};

// One pass of one bundle: a global direction's orthographic screen,
// perpendicular to axis_d and covering the scene's bounding sphere, is
// virtual_resolution rays on a side; this pass renders the tile of it at
// tile_origin, tile_extent rays wide, into lists of its own.
layout(push_constant) uniform BundlePush {
    vec4 axis_u;        // screen x; axis_u x axis_v = axis_d
    vec4 axis_v;        // screen y
    vec4 axis_d;        // viewing direction: depth grows along it
    vec4 center_radius; // bounding sphere
    vec4 light;         // rgb: lux (directional) or candela (point) times the pass weight; w: N/2pi for probes
    uint virtual_resolution;
    uint node_capacity;
    uint direction_index;
    uint texel_count;
    uvec2 pool_address; // device address of the FragmentPool
    uvec2 tile_origin;
    uvec2 tile_extent;
    uint probe_count;
    uint mode;
} bundle;

// The rays of apron a tile pass rasterizes before its tile (low) and after
// it (high), along screen x and y (MODE_FLAG_APRON_*).
uvec2 apron_low() {
    return uvec2((bundle.mode & MODE_FLAG_APRON_LOW_X) != 0u ? 1u : 0u,
                 (bundle.mode & MODE_FLAG_APRON_LOW_Y) != 0u ? 1u : 0u);
}

uvec2 apron_high() {
    return uvec2((bundle.mode & MODE_FLAG_APRON_HIGH_X) != 0u ? 1u : 0u,
                 (bundle.mode & MODE_FLAG_APRON_HIGH_Y) != 0u ? 1u : 0u);
}

// The rectangle of the virtual screen a tile pass rasterizes and keeps
// lists for: its tile with its apron.
uvec2 raster_origin() {
    return bundle.tile_origin - apron_low();
}

uvec2 raster_extent() {
    return bundle.tile_extent + apron_low() + apron_high();
}

// Whether `virtual_pixel` lies in this pass's tile (not its apron).
bool in_tile(uvec2 virtual_pixel) {
    return all(greaterThanEqual(virtual_pixel, bundle.tile_origin))
        && all(lessThan(virtual_pixel, bundle.tile_origin + bundle.tile_extent));
}

#ifdef SPECIALIZED_BUNDLE_MODE
layout(constant_id = SPECIALIZATION_BUNDLE_MODE) const uint BUNDLE_MODE_BITS = 0u;
uint bundle_mode_word() {
    return (bundle.mode & ~uint(SPECIALIZED_MODE_BITS)) | BUNDLE_MODE_BITS;
}
#else
uint bundle_mode_word() {
    return bundle.mode;
}
#endif

uint bundle_mode() {
    return bundle_mode_word() & MODE_MASK;
}
#endif

struct PreviewVertex {
    vec3 position;
    uint material;
    vec3 normal;
    uint lightmap;     // index into the lightmap infos, or PREVIEW_NO_LIGHTMAP
    vec2 material_uv;  // the texcoord set the base colour texture uses
    vec2 lightmap_uv;
    vec4 color;        // COLOR_0
    vec2 displacement_uv; // as BundleVertex's
    uint tessellation;    // as BundleVertex's
    uint padding;
};

struct PreviewMaterial {
    vec4 base_color;
    vec4 emissive_two_sided; // rgb emitted radiance; w = 1 for double-sided
    uint texture_offset;     // first texel in the texture buffer, or PREVIEW_NO_TEXTURE
    uint texture_width;
    uint texture_height;
    float metallic;
    // The emissive texture, sampled with the base colour's UV set.
    uint emissive_texture_offset; // or PREVIEW_NO_TEXTURE
    uint emissive_texture_width;
    uint emissive_texture_height;
    float alpha_cutoff;      // MASK's alphaCutoff; 0 for a material that is not alpha-tested
};

#ifdef PREVIEW_SIDE
layout(push_constant) uniform PreviewPush {
    mat4 view_projection;
    vec4 eye;
    float exposure;
    uint mode;
    float fallback_irradiance; // for surfaces without a lightmap
    uint padding;
} preview;
#endif

#endif
