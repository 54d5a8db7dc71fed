#version 450
// Parity shader for tests/test_vulkan_specular.cpp: runs include/tprobe/runtime/runtime_specular.glsl
// (over runtime.glsl's blend) on a Vulkan device, one invocation per query, each with its own
// lookup options, so that the host can compare every result with rt::Volume::sample_specular.
#extension GL_GOOGLE_include_directive : require

// One dispatch per (method, use_sh1): its results go to results[out_offset + i].
layout(push_constant) uniform Options {
    uint count;
    uint out_offset;
    int method;      // -1: the best the file stores, else a specular::Method value
    uint use_sh1;    // 0 or 1
    uint mutant;     // 0; k selects mutation k in a mutated copy of runtime_specular.glsl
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

// Mirrors test_vulkan_specular.cpp's GpuSpecularQuery (std430, 96 bytes).
struct Query {
    vec4 p;  // xyz world position
    vec4 n;  // xyz normal (not necessarily unit)
    vec4 v;  // xyz view (not necessarily unit), w roughness
    vec4 f0; // xyz F0
    vec4 o;  // normal_bias, backface_floor, visibility_start, visibility_end
    uvec4 f; // backface_weight, visibility (0 or 1)
};
// specular::specular_table() flattened (runtime_specular.glsl's contract), then the queries.
layout(std430, binding = 1) readonly buffer Queries {
    float lobe_table[32 * 32 * 14]; // runtime_specular.glsl's TPROBE_SPECULAR_TABLE_FLOATS
    Query queries[];
};
layout(std430, binding = 2) writeonly buffer Results { vec4 results[]; };

float tprobe_specular_table(uint i) { return lobe_table[i]; }
#include "tprobe/runtime/runtime_specular.glsl"

layout(local_size_x = 64) in;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    pnanovdb_buf_t buf;
    float w[TPROBE_MAX_LAYERS];
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) w[g] = pc.layer_weights[g / 4][g % 4];
    vec3 e = tprobe_sample_specular_layered(buf, q.p.xyz, q.n.xyz, q.v.xyz, q.v.w, q.f0.xyz, q.o.x, q.f.x != 0u, q.o.y, q.f.y != 0u, q.o.z,
                                            q.o.w, pc.method, pc.use_sh1 != 0u, w, pc.layer_count);
    results[pc.out_offset + i] = vec4(e, 1.0);
}
