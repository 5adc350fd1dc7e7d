// Bundle pass, vertex stages (bundle.vert, bundle.tese): what the fragment
// stage needs of a vertex's lightmap, passed on as a flat output so that
// the lightmap's info is read once per vertex rather than per fragment.

layout(std430, set = 0, binding = BINDING_LIGHTMAPS) readonly buffer Lightmaps {
    LightmapInfo lightmaps[];
};

// The lightmap's first radiance-cache entry, width and height; zero for a
// vertex of a mesh without a lightmap, whose radiance_source is its own
// cache entry.
uvec3 lightmap_of(BundleVertex v) {
    uvec3 lightmap = uvec3(0u);
    if ((v.flags & VERTEX_FLAG_PER_VERTEX_RADIANCE) == 0u) {
        LightmapInfo info = lightmaps[v.radiance_source];
        lightmap = uvec3(info.cache_offset, info.width, info.height);
    }
    return lightmap;
}
