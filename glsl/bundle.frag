#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, fragment stage, for devices without subgroup ballot in
// fragment shaders: one atomic on the pool's counter per fragment.
#include "bundle_fragment.glsl"
