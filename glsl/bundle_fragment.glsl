// Bundle pass, fragment stage, included by bundle.frag and
// bundle_subgroup_append.frag, which differ only in how a fragment reserves
// its node (reserve_node). Every fragment of every layer is appended to
// its pixel's linked list (Yang et al. 2010), with the outgoing radiance of
// the surface point read from the radiance cache (its lightmap, or its
// vertices for meshes without one). No depth test, no culling, no
// attachments. A light pass keeps no lists: its pixels' heads hold the
// one occluder depth the shadow test needs (SURFACES_OCCLUDERS_ONLY).
// Fragments in the holes of alpha-tested materials are no surface and are
// discarded (cut_outs.glsl). A fragment past the pool's
// capacity is dropped, but still counted, so the host sees the overflow
// and never accepts it silently.
#define GLSL_SIDE
#include "shared.glsl"
#include "rgb9e5.glsl"
#include "projection.glsl"
#include "cut_outs.glsl"
#include "transfer_atlas.glsl"

#include "radiance_cache.glsl"
layout(std430, set = 0, binding = BINDING_HEADS) buffer Heads {
    uint heads[];
};
layout(std430, set = 0, binding = BINDING_FRAGMENT_COUNTER) buffer FragmentCounter {
    uint fragment_count;
    uint apron_fragment_count; // of them, those beside the tile (MODE_FLAG_APRON_*)
};

layout(constant_id = SPECIALIZATION_BUNDLE_SURFACES) const uint BUNDLE_SURFACES = SURFACES_CUT_OUTS | SURFACES_GLOSSY;

layout(location = 0) in float in_depth;
layout(location = 1) in vec2 in_lightmap_uv;
// The fragment's lightmap: first radiance-cache entry, width, height.
layout(location = 2) flat in uvec3 in_lightmap;
layout(location = 3) flat in uint in_flags;
layout(location = 4) in vec3 in_vertex_radiance;
layout(location = 5) in vec2 in_material_uv;
layout(location = 6) flat in uint in_cut_out;

// The cache entry of the lightmap's texel (x, y), clamped to its edges.
uint lightmap_entry(uvec3 lightmap, int x, int y) {
    x = clamp(x, 0, int(lightmap.y) - 1);
    y = clamp(y, 0, int(lightmap.z) - 1);
    return lightmap.x + uint(y) * lightmap.y + uint(x);
}

vec3 cache_texel(uvec3 lightmap, int x, int y) {
    return cached_radiance(lightmap_entry(lightmap, x, y));
}

// The transfer atlas's texel (x, y), weighted: w = 1 where it holds this
// direction's transfer, 0 outside the charts and where it is stale.
vec4 atlas_texel(uvec3 lightmap, int x, int y) {
    return atlas_weighted_transfer(lightmap_entry(lightmap, x, y));
}

// Bilinear, texel centres at (i + 0.5) / size, clamped at the edges: the
// host dilates each lightmap so that texels outside the charts hold their
// neighbours' values instead of black. The atlas is not dilated: its taps
// are blended over those that hold a transfer.
vec3 lightmap_radiance(uvec3 lightmap, vec2 uv, bool glossy) {
    vec2 p = uv * vec2(lightmap.yz) - 0.5;
    vec2 base = floor(p);
    vec2 f = p - base;
    int x = int(base.x);
    int y = int(base.y);
    vec3 top = mix(cache_texel(lightmap, x, y), cache_texel(lightmap, x + 1, y), f.x);
    vec3 bottom = mix(cache_texel(lightmap, x, y + 1), cache_texel(lightmap, x + 1, y + 1), f.x);
    vec3 radiance = mix(top, bottom, f.y);
    if (glossy) {
        vec4 t = mix(mix(atlas_texel(lightmap, x, y), atlas_texel(lightmap, x + 1, y), f.x),
                     mix(atlas_texel(lightmap, x, y + 1), atlas_texel(lightmap, x + 1, y + 1), f.x), f.y);
        radiance += t.w > 0.0 ? t.rgb / t.w : vec3(0.0);
    }
    return radiance;
}

// The pool index of this fragment's node. With subgroup operations, one
// atomic per subgroup reserves a run of nodes for all its appending
// invocations, which take them in lane order: the counter sees a subgroup's
// worth of fragments per atomic instead of one. Helper invocations have
// returned before (their atomics would not happen, so a helper elected to
// reserve would reserve nothing). A run that straddles the pool's end still
// counts every fragment, so overflow is detected as before; the lists do
// not depend on the order of appends (lists.glsl), so neither do results.
#ifdef SUBGROUP_APPEND
uint reserve_node() {
    uvec4 appending = subgroupBallot(true);
    uint leader = subgroupBallotFindLSB(appending);
    uint first = 0u;
    if (gl_SubgroupInvocationID == leader) {
        first = atomicAdd(fragment_count, subgroupBallotBitCount(appending));
    }
    return subgroupShuffle(first, leader) + subgroupBallotExclusiveBitCount(appending);
}
#else
uint reserve_node() {
    return atomicAdd(fragment_count, 1u);
}
#endif

void main() {
    // Helper invocations exist only for derivatives, which this stage
    // does not take.
    if (gl_HelperInvocation) {
        return;
    }
    bool cut_outs = (BUNDLE_SURFACES & SURFACES_CUT_OUTS) != 0u;
    if (cut_outs && in_cut_out != NO_CUT_OUT && is_cut_away(in_cut_out, in_material_uv)) {
        discard;
    }
    uvec2 pixel = uvec2(gl_FragCoord.xy) - raster_origin();
    uint head = pixel.y * raster_extent().x + pixel.x;
    if ((BUNDLE_SURFACES & SURFACES_OCCLUDERS_ONLY) != 0u) {
        // The shadow test of a light pass asks only whether some fragment
        // lies beyond a depth toward a sun (the farthest along axis_d
        // answers, kept as its complement) or before one from a point
        // light (the nearest above depth 0): lists.glsl.
        uint depth = quantize_depth(in_depth);
        bool toward_sun = (bundle.mode & MODE_MASK) == MODE_DIRECTIONAL;
        atomicMin(heads[head], toward_sun ? ~depth : (depth == 0u ? LIST_END : depth));
        return;
    }
    // Both sides of a fragment take the atlas's transfer: receivers meet
    // the front of a surface along either orientation of a line.
    bool glossy = (BUNDLE_SURFACES & SURFACES_GLOSSY) != 0u && pass_uses_atlas() && (in_flags & VERTEX_FLAG_GLOSSY) != 0u;
    vec3 radiance = (in_flags & VERTEX_FLAG_PER_VERTEX_RADIANCE) != 0u
        ? in_vertex_radiance
        : lightmap_radiance(in_lightmap, in_lightmap_uv, glossy);
    uint key = (quantize_depth(in_depth) << NODE_DEPTH_SHIFT)
        | ((in_flags & VERTEX_FLAG_TWO_SIDED) != 0u ? NODE_TWO_SIDED_BIT : 0u)
        | (gl_FrontFacing ? 0u : NODE_BACK_FACING_BIT);

    uint index = reserve_node();
    if (!in_tile(uvec2(gl_FragCoord.xy))) {
        atomicAdd(apron_fragment_count, 1u);
    }
    if (index >= bundle.node_capacity) {
        return;
    }
    FragmentPool pool = FragmentPool(bundle.pool_address);
    pool.nodes[index].key = key;
    pool.nodes[index].radiance = pack_rgb9e5(radiance);
    pool.nodes[index].next = atomicExchange(heads[head], index);
}
