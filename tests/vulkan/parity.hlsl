// Parity shader for tests/test_vulkan.cpp in HLSL: parity.comp's work through
// include/tprobe/runtime/runtime.hlsl, compiled by glslang's HLSL front end (glslangValidator -D)
// and run on the same Vulkan device with the same bindings, push constants and query layout.
#define PNANOVDB_HLSL
#include "PNanoVDB.h"
#include "tprobe/runtime/runtime.hlsl"

struct Options {
    uint count;
    uint out_offset;
    int decode;   // -1: the volume's own, else a tprobe::Decode value
    uint use_sh1; // 0 or 1
    uint mutant;  // unused here: mutated copies of runtime.hlsl are compiled apart
    int layer_count; // 0: the stored lighting; else the light-group weights in layer_weights
    uint pad0, pad1;
    float4 layer_weights[2];
};
[[vk::push_constant]] ConstantBuffer<Options> pc;

// Mirrors test_vulkan.cpp's GpuQuery (std430, 64 bytes).
struct Query {
    float4 p; // xyz world position
    float4 n; // xyz unit normal
    float4 o; // normal_bias, backface_floor, visibility_start, visibility_end
    uint4 f;  // backface_weight, visibility (0 or 1)
};
[[vk::binding(0)]] StructuredBuffer<uint> grid; // the file from FileHeader::grid_offset
[[vk::binding(1)]] StructuredBuffer<Query> queries;
[[vk::binding(2)]] RWStructuredBuffer<float4> results;

[numthreads(64, 1, 1)] void main(uint3 id : SV_DispatchThreadID) {
    uint i = id.x;
    if (i >= pc.count) return;
    Query q = queries[i];
    float w[TPROBE_MAX_LAYERS];
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) w[g] = pc.layer_weights[g / 4][g % 4];
    float3 e = tprobe_sample_layered(grid, q.p.xyz, q.n.xyz, q.o.x, q.f.x != 0u, q.o.y, q.f.y != 0u, q.o.z, q.o.w, pc.decode,
                                     pc.use_sh1 != 0u, w, pc.layer_count);
    results[pc.out_offset + i] = float4(e, 1.0);
}
