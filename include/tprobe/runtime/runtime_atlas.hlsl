// tprobe runtime for HLSL: sample a baked probe volume from its brick atlas with
// runtime_atlas.glsl's exact lookup itself (tprobe_atlas_sample and its options, as documented
// there). The hardware-filtered tprobe_atlas_sample_filtered is left out: through glslang's HLSL
// front end it does not yet give the C++ answers on lavapipe.
// This file declares the atlas's resources in HLSL, maps the GLSL names runtime_atlas.glsl uses
// (runtime_glsl_names.hlsl, and texelFetch as Load) and includes it. The resources and bindings
// are runtime_atlas.glsl's: from TPROBE_ATLAS_BINDING (default 0) in space TPROBE_ATLAS_SET
// (default 0), +0 the header as a constant buffer of 32 uint4, +1 +2 the irradiance arrays
// (Texture3D<float4>), +3 the probe texels (Texture3D<uint4>), +4 +5 the indirection and
// visibility sections (StructuredBuffer<uint>), with TPROBE_ATLAS_SH1 +6..+8 the SH L1 arrays,
// with TPROBE_ATLAS_TL2 +9 +10 the tl2 texels (Texture3D<uint4>). Compiled with glslang's
// --auto-sampled-textures (as tests/test_vulkan_atlas.cpp does), the textures are combined image
// samplers at those bindings, exactly as runtime_atlas.glsl's.
#ifndef TPROBE_RUNTIME_ATLAS_HLSL
#define TPROBE_RUNTIME_ATLAS_HLSL

#include "runtime_glsl_names.hlsl"

#ifndef TPROBE_ATLAS_SET
#define TPROBE_ATLAS_SET 0
#endif
#ifndef TPROBE_ATLAS_BINDING
#define TPROBE_ATLAS_BINDING 0
#endif

[[vk::binding(TPROBE_ATLAS_BINDING + 0, TPROBE_ATLAS_SET)]] cbuffer TprobeAtlasHeader { uint4 tprobe_atlas_header[32]; };
[[vk::binding(TPROBE_ATLAS_BINDING + 1, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_irradiance0; // (v.xyz, Y)
[[vk::binding(TPROBE_ATLAS_BINDING + 2, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_irradiance1; // (Co, Cg, Z, 0)
[[vk::binding(TPROBE_ATLAS_BINDING + 3, TPROBE_ATLAS_SET)]] Texture3D<uint4> tprobe_atlas_probes;
[[vk::binding(TPROBE_ATLAS_BINDING + 4, TPROBE_ATLAS_SET)]] StructuredBuffer<uint> tprobe_atlas_indirection;
[[vk::binding(TPROBE_ATLAS_BINDING + 5, TPROBE_ATLAS_SET)]] StructuredBuffer<uint> tprobe_atlas_visibility;
#ifdef TPROBE_ATLAS_SH1
[[vk::binding(TPROBE_ATLAS_BINDING + 6, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_sh0; // (c0.rgb, c1.r)
[[vk::binding(TPROBE_ATLAS_BINDING + 7, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_sh1; // (c1.gb, c2.rg)
[[vk::binding(TPROBE_ATLAS_BINDING + 8, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_sh2; // (c2.b, c3.rgb)
#endif
#ifdef TPROBE_ATLAS_TL2
[[vk::binding(TPROBE_ATLAS_BINDING + 9, TPROBE_ATLAS_SET)]] Texture3D<uint4> tprobe_atlas_tl2a;  // tl2 bytes 0-15
[[vk::binding(TPROBE_ATLAS_BINDING + 10, TPROBE_ATLAS_SET)]] Texture3D<uint4> tprobe_atlas_tl2b; // bytes 16-21, 0, 0
#endif
#define TPROBE_ATLAS_RESOURCES_DECLARED
#define TPROBE_ATLAS_NO_FILTERED

#define texelFetch(tex, texel, lod) (tex).Load(int4((texel), (lod)))

#include "runtime_atlas.glsl"

#endif
