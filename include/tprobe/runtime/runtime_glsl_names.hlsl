// tprobe runtime for HLSL: the GLSL names runtime.glsl and runtime_atlas.glsl use, defined by
// their HLSL equivalents, so that runtime.hlsl and runtime_atlas.hlsl compile those files as
// they are. Included by both; not meant to be included alone.
#ifndef TPROBE_RUNTIME_GLSL_NAMES_HLSL
#define TPROBE_RUNTIME_GLSL_NAMES_HLSL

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
bool3 lessThan(int3 a, int3 b) {
    return a < b;
}
bool3 greaterThanEqual(int3 a, int3 b) {
    return a >= b;
}

#endif
