// Parity shader for tests/test_vulkan_atlas.cpp in HLSL: atlas_parity.comp's work through
// include/tprobe/runtime/runtime_atlas.hlsl, compiled by glslang's HLSL front end
// (glslangValidator -D --auto-sampled-textures) and run with the same bindings, push constants
// and query layout. Compiled twice, as the GLSL one: the atlas as one 3D texture and, with
// TPROBE_ATLAS_STACKED, the bricks stacked along z.
struct Options {
    uint count;
    uint out_offset;
    int decode;    // -1: the file's own, else a tprobe::Decode value
    uint use_sh1;  // 0 or 1
    uint filtered; // 1: tprobe_atlas_sample_filtered, else tprobe_atlas_sample
    uint mutant;   // unused here: mutated copies are compiled apart
    int layer_count; // light-group weights: 0 none, else w_lo, w_hi hold them
    uint pad;
    float4 w_lo, w_hi;
};
[[vk::push_constant]] ConstantBuffer<Options> pc;

#define TPROBE_ATLAS_SET 0
#define TPROBE_ATLAS_BINDING 0
#define TPROBE_ATLAS_SH1
#define TPROBE_ATLAS_TL2
#define TPROBE_ATLAS_LAYERS
#include "tprobe/runtime/runtime_atlas.hlsl"

// Mirrors test_vulkan_atlas.cpp's GpuQuery (std430, 64 bytes).
struct Query {
    float4 p; // xyz world position
    float4 n; // xyz unit normal
    float4 o; // normal_bias, backface_floor, visibility_start, visibility_end
    uint4 f;  // backface_weight, visibility (0 or 1)
};
[[vk::binding(18)]] StructuredBuffer<Query> queries;
[[vk::binding(19)]] RWStructuredBuffer<float4> results; // rgb, answered (0 or 1)

[numthreads(64, 1, 1)] void main(uint3 id : SV_DispatchThreadID) {
    uint i = id.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    TprobeAtlasOptions o;
    o.normal_bias = q.o.x, o.backface_weight = q.f.x != 0u, o.backface_floor = q.o.y, o.visibility = q.f.y != 0u;
    o.visibility_start = q.o.z, o.visibility_end = q.o.w, o.decode = pc.decode, o.use_sh1 = pc.use_sh1 != 0u;
    float3 rgb;
    // if / else, not ?: (HLSL evaluates both arms, and both write rgb).
    bool lit;
    float w[TPROBE_ATLAS_MAX_LAYERS] = {pc.w_lo.x, pc.w_lo.y, pc.w_lo.z, pc.w_lo.w, pc.w_hi.x, pc.w_hi.y, pc.w_hi.z, pc.w_hi.w};
    if (pc.layer_count == 0) {
        if (pc.filtered != 0u)
            lit = tprobe_atlas_sample_filtered(q.p.xyz, q.n.xyz, o, rgb);
        else
            lit = tprobe_atlas_sample(q.p.xyz, q.n.xyz, o, rgb);
    } else if (pc.filtered != 0u)
        lit = tprobe_atlas_sample_filtered_layered(q.p.xyz, q.n.xyz, o, w, pc.layer_count, rgb);
    else
        lit = tprobe_atlas_sample_layered(q.p.xyz, q.n.xyz, o, w, pc.layer_count, rgb);
    results[pc.out_offset + i] = float4(rgb, lit ? 1.0 : 0.0);
}
