// tprobe runtime for HLSL: sample a probe volume (.nvdb) through NanoVDB's PNanoVDB.h in its HLSL
// mode, with runtime.glsl's lookup itself: this file maps the few GLSL names runtime.glsl uses
// onto HLSL's and includes it, so the two shaders cannot drift apart. Contract: as runtime.glsl's,
// with the grid bytes (the file from FileHeader::grid_offset on) in a StructuredBuffer<uint>
// (PNanoVDB's pnanovdb_buf_t in HLSL) passed as `buf`. Include after:
//     #define PNANOVDB_HLSL
//     #include "PNanoVDB.h"
// and call, e.g. in a compute or pixel shader:
//     StructuredBuffer<uint> grid;
//     float3 e = tprobe_sample(grid, position, normal, 0.25, true, 0.2, true, 0.02, 0.06);
//     float3 e2 = tprobe_sample_with(grid, position, normal, ..., decode, use_sh1); // SampleOptions' decode
// The arguments are runtime.glsl's (docs/runtime.md). DXC compiles it as it is; glslang's HLSL
// front end (which tests/test_vulkan.cpp runs on lavapipe) needs PNanoVDB.h without its 64-bit
// PNANOVDB_MAGIC_NUMBER macro, which glslang's HLSL preprocessor cannot scan (the runtime never
// uses it).
#ifndef TPROBE_RUNTIME_HLSL
#define TPROBE_RUNTIME_HLSL

// GLSL's vector types and built-ins by their HLSL names. Each has the same IEEE semantics:
// uintBitsToFloat / intBitsToFloat reinterpret bits (asfloat), mix(a, b, t) = a + t (b - a) is
// lerp, inversesqrt is rsqrt, and unpackHalf2x16 is f16tof32 of each 16-bit half. GLSL's
// ldexp(x, int e) is x times 2^e built from its bits (HLSL's ldexp takes a float exponent, and
// glslang's HLSL front end lowers it to an instruction that needs an integer one): exact, as
// ldexp is, for the exponents the runtime uses (|e| <= 126).
#define vec2 float2
#define vec3 float3
#define vec4 float4
#define ivec2 int2
#define ivec3 int3
#define ivec4 int4
#define uvec2 uint2
#define uvec3 uint3
#define uvec4 uint4
#define uintBitsToFloat asfloat
#define intBitsToFloat asfloat
#define mix lerp
#define inversesqrt rsqrt
float2 unpackHalf2x16(uint packed) {
    return float2(f16tof32(packed & 0xffffu), f16tof32(packed >> 16));
}
float tprobe_hlsl_ldexp(float x, int e) {
    return x * asfloat(uint(e + 127) << 23);
}
#define ldexp tprobe_hlsl_ldexp
bool3 lessThan(float3 a, float3 b) {
    return a < b;
}

#include "runtime.glsl"

#endif
