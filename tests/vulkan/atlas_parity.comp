#version 450
// Parity shader for tests/test_vulkan_atlas.cpp: runs include/tprobe/runtime/runtime_atlas.glsl on
// a Vulkan device (Mesa lavapipe in CI), one invocation per query with its own lookup options, so
// that the host can compare every result with tprobe::rt::Atlas::sample (runtime_atlas.hpp).
// Compiled twice: the atlas as one 3D texture (bricks copied to their atlas boxes) and, with
// TPROBE_ATLAS_STACKED, the bricks stacked along z.
#extension GL_GOOGLE_include_directive : require

// One dispatch per (decode, use_sh1, path): its results go to results[out_offset + i].
layout(push_constant) uniform Options {
    uint count;
    uint out_offset;
    int decode;    // -1: the file's own, else a tprobe::Decode value
    uint use_sh1;  // 0 or 1
    uint filtered; // 1: tprobe_atlas_sample_filtered, else tprobe_atlas_sample
    uint mutant;   // 0; k selects mutation k in a mutated copy of runtime_atlas.glsl (test_vulkan_atlas.cpp)
    int layer_count; // light-group weights: 0 none, else w_lo, w_hi hold them
    uint pad;
    vec4 w_lo, w_hi;
} pc;
// Used only by the mutated copies: TPROBE_MUTANT(k, wrong, right) is `wrong` in mutant k's dispatches.
#define TPROBE_MUTANT(k, wrong, right) (pc.mutant == (k) ? (wrong) : (right))

#define TPROBE_ATLAS_SET 0
#define TPROBE_ATLAS_BINDING 0
#define TPROBE_ATLAS_SH1
#define TPROBE_ATLAS_TL2
#define TPROBE_ATLAS_LAYERS
#include "tprobe/runtime/runtime_atlas.glsl"

layout(local_size_x = 64) in;

// Mirrors test_vulkan_atlas.cpp's GpuQuery (std430, 64 bytes).
struct Query {
    vec4 p;  // xyz world position
    vec4 n;  // xyz unit normal
    vec4 o;  // normal_bias, backface_floor, visibility_start, visibility_end
    uvec4 f; // backface_weight, visibility (0 or 1)
};
layout(std430, binding = 18) readonly buffer Queries { Query queries[]; };
layout(std430, binding = 19) writeonly buffer Results { vec4 results[]; }; // rgb, answered (0 or 1)

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    TprobeAtlasOptions o = TprobeAtlasOptions(q.o.x, q.f.x != 0u, q.o.y, q.f.y != 0u, q.o.z, q.o.w, pc.decode, pc.use_sh1 != 0u);
    vec3 rgb;
    float w[TPROBE_ATLAS_MAX_LAYERS] = float[](pc.w_lo.x, pc.w_lo.y, pc.w_lo.z, pc.w_lo.w, pc.w_hi.x, pc.w_hi.y, pc.w_hi.z, pc.w_hi.w);
    bool lit;
    if (pc.layer_count == 0)
        lit = pc.filtered != 0u ? tprobe_atlas_sample_filtered(q.p.xyz, q.n.xyz, o, rgb) : tprobe_atlas_sample(q.p.xyz, q.n.xyz, o, rgb);
    else if (pc.filtered != 0u)
        lit = tprobe_atlas_sample_filtered_layered(q.p.xyz, q.n.xyz, o, w, pc.layer_count, rgb);
    else
        lit = tprobe_atlas_sample_layered(q.p.xyz, q.n.xyz, o, w, pc.layer_count, rgb);
    results[pc.out_offset + i] = vec4(rgb, lit ? 1.0 : 0.0);
}
