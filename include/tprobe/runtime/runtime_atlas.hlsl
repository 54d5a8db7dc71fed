// tprobe runtime for HLSL: sample a baked probe volume from its brick atlas with
// runtime_atlas.glsl's lookups themselves (tprobe_atlas_sample, tprobe_atlas_sample_filtered and
// their options, as documented there). This file declares the atlas's resources in HLSL, maps
// the GLSL names runtime_atlas.glsl uses (runtime_glsl_names.hlsl; texelFetch as Load,
// textureLod as SampleLevel through tprobe_atlas_linear, textureSize as GetDimensions) and
// includes it. The resources and bindings
// are runtime_atlas.glsl's: from TPROBE_ATLAS_BINDING (default 0) in space TPROBE_ATLAS_SET
// (default 0), +0 the header as a constant buffer of 32 uint4, +1 +2 the irradiance arrays
// (Texture3D<float4>), +3 the probe texels (Texture3D<uint4>), +4 +5 the indirection and
// visibility sections (StructuredBuffer<uint>), with TPROBE_ATLAS_SH1 +6..+8 the SH L1 arrays,
// with TPROBE_ATLAS_TL2 +9 +10 the tl2 texels (Texture3D<uint4>), with TPROBE_ATLAS_LAYERS +11..+17
// the layers' arrays (runtime_atlas.glsl's contract). textureLod samples through
// tprobe_atlas_linear, a linear clamp-to-edge SamplerState the host binds; compiled with glslang's
// --auto-sampled-textures (as tests/test_vulkan_atlas.cpp does), the textures are combined image
// samplers at those bindings instead, exactly as runtime_atlas.glsl's.
// Note for callers: HLSL evaluates both arms of ?:, so call the lookups (which write an out
// parameter) from if / else, never from a conditional expression.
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
#ifdef TPROBE_ATLAS_LAYERS // the light-group layers' arrays, layer g at z offset g times the atlas's depth
[[vk::binding(TPROBE_ATLAS_BINDING + 11, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_layer_irradiance0;
[[vk::binding(TPROBE_ATLAS_BINDING + 12, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_layer_irradiance1;
#ifdef TPROBE_ATLAS_SH1
[[vk::binding(TPROBE_ATLAS_BINDING + 13, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_layer_sh0;
[[vk::binding(TPROBE_ATLAS_BINDING + 14, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_layer_sh1;
[[vk::binding(TPROBE_ATLAS_BINDING + 15, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_layer_sh2;
#endif
#ifdef TPROBE_ATLAS_TL2
[[vk::binding(TPROBE_ATLAS_BINDING + 16, TPROBE_ATLAS_SET)]] Texture3D<uint4> tprobe_atlas_layer_tl2a;
[[vk::binding(TPROBE_ATLAS_BINDING + 17, TPROBE_ATLAS_SET)]] Texture3D<uint4> tprobe_atlas_layer_tl2b;
#endif
#endif
SamplerState tprobe_atlas_linear;
#define TPROBE_ATLAS_RESOURCES_DECLARED

#define texelFetch(tex, texel, lod) (tex).Load(int4((texel), (lod)))
#define textureLod(tex, uvw, lod) (tex).SampleLevel(tprobe_atlas_linear, (uvw), (lod))
int3 tprobe_hlsl_texture_size(Texture3D<float4> tex, int lod) {
    uint w, h, d, levels;
    tex.GetDimensions(uint(lod), w, h, d, levels);
    return int3(int(w), int(h), int(d));
}
#define textureSize tprobe_hlsl_texture_size

#include "runtime_atlas.glsl"

#endif
