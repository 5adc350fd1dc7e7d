#version 450
// Preview, vertex stage of tessellated meshes: it only hands each control
// point's vertex index on; the tessellation stages pull the vertices.
#define GLSL_SIDE
#define PREVIEW_SIDE
#include "shared.glsl"

layout(location = 0) out uint out_vertex;

void main() {
    out_vertex = uint(gl_VertexIndex);
}
