#version 450
// Compile test for include/tprobe/runtime/runtime.glsl (tests/test_glsl.cpp runs glslangValidator on it):
// one invocation per query point writes the sampled irradiance.
#extension GL_GOOGLE_include_directive : require
#define PNANOVDB_GLSL
layout(std430, binding = 0) readonly buffer TprobeGrid { uint pnanovdb_buf_data[]; };
#include "PNanoVDB.h"
#include "tprobe/runtime/runtime.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 1) readonly buffer Queries { vec4 queries[]; };   // xyz position, then xyz normal
layout(std430, binding = 2) writeonly buffer Results { vec4 results[]; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    vec3 p = queries[2u * i].xyz, n = normalize(queries[2u * i + 1u].xyz);
    pnanovdb_buf_t buf;
    results[i] = vec4(tprobe_sample(buf, p, n, 0.25, true, 0.2, true, 0.02, 0.06), 1.0);
}
