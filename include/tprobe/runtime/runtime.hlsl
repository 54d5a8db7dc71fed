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

#include "runtime_glsl_names.hlsl"
#include "runtime.glsl"

#endif
