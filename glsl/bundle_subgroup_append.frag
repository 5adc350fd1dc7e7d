#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_shuffle : require
// Bundle pass, fragment stage: one atomic on the pool's counter per
// subgroup (bundle_fragment.glsl). Chosen where the device offers ballot
// and shuffle in fragment shaders.
#define SUBGROUP_APPEND
#include "bundle_fragment.glsl"
