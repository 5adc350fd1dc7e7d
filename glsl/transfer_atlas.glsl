// The transfer atlas (Hermes et al. 2010): per radiance-cache entry, the
// radiance its surface reflects glossily toward the next bundle direction,
// f_r(ω_k → ω_k+1)·L(ω_k)·cos θ / pdf plus the direct light's share,
// written by the gather of direction k and read by the raster of
// direction k+1. Two halves, by the parity of the direction it is for, so
// that the tiles of one direction all read what the last direction wrote.
// Each entry is tagged with that direction (+1): an entry written for
// another direction (an overflowed pass redone late) reads as nothing.

// The gather defines TRANSFER_ATLAS_WRITE; the raster stages only read.
#ifdef TRANSFER_ATLAS_WRITE
layout(std430, set = 0, binding = BINDING_TRANSFER_ATLAS) buffer TransferAtlas {
    vec4 transfer_atlas[];
};
#else
layout(std430, set = 0, binding = BINDING_TRANSFER_ATLAS) readonly buffer TransferAtlas {
    vec4 transfer_atlas[];
};
#endif

bool pass_uses_atlas() {
    return (bundle_mode_word() & MODE_FLAG_GLOSSY) != 0u && bundle_mode() == MODE_SAMPLE;
}

uint atlas_half(uint direction) {
    return (direction % 2u) * (uint(transfer_atlas.length()) / 2u);
}

// The glossy radiance entry `entry` sends along this pass's direction,
// with weight 1, or weight 0 where it holds none for it.
vec4 atlas_weighted_transfer(uint entry) {
    vec4 t = transfer_atlas[atlas_half(bundle.direction_index) + entry];
    return floatBitsToUint(t.w) == bundle.direction_index + 1u ? vec4(t.rgb, 1.0) : vec4(0.0);
}

vec3 atlas_transfer(uint entry) {
    return atlas_weighted_transfer(entry).rgb;
}

#ifdef TRANSFER_ATLAS_WRITE
void write_atlas_transfer(uint entry, uint direction, vec3 radiance) {
    transfer_atlas[atlas_half(direction) + entry] = vec4(radiance, uintBitsToFloat(direction + 1u));
}
#endif
