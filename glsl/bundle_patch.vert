#version 450
#extension GL_EXT_buffer_reference : require
#extension GL_EXT_buffer_reference_uvec2 : require
// Bundle pass, vertex stage of tessellated meshes: it only hands each
// control point's vertex index on; the control and evaluation stages pull
// the vertices themselves.
#define GLSL_SIDE
#include "shared.glsl"

layout(location = 0) out uint out_vertex;

void main() {
    out_vertex = uint(gl_VertexIndex);
}
