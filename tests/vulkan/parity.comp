#version 450
// Parity shader for tests/test_vulkan.cpp: runs include/tprobe/runtime/runtime.glsl on a Vulkan
// device (Mesa lavapipe in CI), one invocation per query, each with its own lookup options, so that
// the host can compare every result with tprobe::rt::Volume::sample (runtime.hpp).
#extension GL_GOOGLE_include_directive : require

// One dispatch per (decode, use_sh1): its results go to results[out_offset + i].
layout(push_constant) uniform Options {
    uint count;
    uint out_offset;
    int decode;   // -1: the volume's own, else a tprobe::Decode value
    uint use_sh1; // 0 or 1
    uint mutant;  // 0; k selects mutation k in a mutated copy of runtime.glsl (test_vulkan.cpp)
    int layer_count; // 0: the stored lighting; else the light-group weights in layer_weights
    uint pad0, pad1;
    vec4 layer_weights[2];
} pc;
// Used only by the mutated copies: TPROBE_MUTANT(k, wrong, right) is `wrong` in mutant k's dispatches.
#define TPROBE_MUTANT(k, wrong, right) (pc.mutant == (k) ? (wrong) : (right))

#define PNANOVDB_GLSL
layout(std430, binding = 0) readonly buffer TprobeGrid { uint pnanovdb_buf_data[]; }; // the file from FileHeader::grid_offset
#include "PNanoVDB.h"
#include "tprobe/runtime/runtime.glsl"

layout(local_size_x = 64) in;

// Mirrors test_vulkan.cpp's GpuQuery (std430, 64 bytes).
struct Query {
    vec4 p;  // xyz world position
    vec4 n;  // xyz unit normal (the host normalises it; used as given, as the C++ runtime does)
    vec4 o;  // normal_bias, backface_floor, visibility_start, visibility_end
    uvec4 f; // backface_weight, visibility (0 or 1)
};
layout(std430, binding = 1) readonly buffer Queries { Query queries[]; };
layout(std430, binding = 2) writeonly buffer Results { vec4 results[]; };

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    pnanovdb_buf_t buf;
    float w[TPROBE_MAX_LAYERS];
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) w[g] = pc.layer_weights[g / 4][g % 4];
    vec3 e = tprobe_sample_layered(buf, q.p.xyz, q.n.xyz, q.o.x, q.f.x != 0u, q.o.y, q.f.y != 0u, q.o.z, q.o.w, pc.decode, pc.use_sh1 != 0u,
                                   w, pc.layer_count);
    results[pc.out_offset + i] = vec4(e, 1.0);
}
