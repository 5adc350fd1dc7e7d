// The radiance cache (src/bake/resources.rs): per lightmap texel, then per
// vertex of meshes without a lightmap, the outgoing radiance the bundles
// rasterize. A uniform texel buffer: lavapipe fetches texels with vector
// gathers, where it reads a storage buffer lane by lane, one component at
// a time (on the Cornell box the bundle raster took 40% less time).
layout(set = 0, binding = BINDING_RADIANCE_CACHE) uniform samplerBuffer radiance_cache_texels;

vec3 cached_radiance(uint entry) {
    return texelFetch(radiance_cache_texels, int(entry)).rgb;
}
