// tprobe runtime for GLSL: sample a baked probe volume from its brick atlas (.tpatlas, layout
// version 4 in runtime_atlas.hpp) uploaded as 3D textures. Dependency-free (no PNanoVDB, no other
// include); Vulkan GLSL 4.50.
//
//     #define TPROBE_ATLAS_SET 0       // optional: descriptor set (default 0)
//     #define TPROBE_ATLAS_BINDING 0   // optional: first of its bindings (default 0)
//     #define TPROBE_ATLAS_SH1         // optional: declare the SH L1 arrays, honour use_sh1
//     #define TPROBE_ATLAS_TL2         // optional: declare the tl2 arrays, decode tl2 from them
//     #define TPROBE_ATLAS_STACKED     // optional: the bricks stacked along z (below)
//     #define TPROBE_ATLAS_LAYERS      // optional: declare the light-group layers' arrays (below)
//     #include "tprobe/runtime/runtime_atlas.glsl"
//     TprobeAtlasOptions o = tprobe_atlas_options();              // rt::SampleOptions' defaults
//     vec3 rgb;
//     bool lit = tprobe_atlas_sample(pos, normal, o, rgb);        // = rt::Atlas::sample
//     vec3 fog = tprobe_atlas_sample_filtered(pos, normal, o);    // one filtered fetch per array
//     float w[TPROBE_ATLAS_MAX_LAYERS] = ...;                     // light-group weights
//     lit = tprobe_atlas_sample_layered(pos, normal, o, w, count, rgb);   // SampleOptions::layer_weights
//
// Contract
// - The host validated the file with rt::Atlas::load() and binds, from TPROBE_ATLAS_BINDING on:
//   +0 uniform block: the file's first 512 bytes (AtlasHeader) verbatim;
//   +1, +2 sampler3D: the two irradiance arrays (v.xyz, Y) and (Co, Cg, Z, 0), RGBA16F;
//   +3 usampler3D: the probe texels, RGBA32UI (a nearest sampler: integer formats do not filter);
//   +4 storage buffer: the indirection section as uint[] (all levels, from entry 0);
//   +5 storage buffer: the visibility section as uint[] (28-byte entries = 7 words);
//   +6, +7, +8 sampler3D (with TPROBE_ATLAS_SH1 only): the three SH L1 arrays, RGBA16F;
//   +9, +10 usampler3D (with TPROBE_ATLAS_TL2 only): the tl2 arrays, RGBA32UI and RG32UI (nearest).
//   +11, +12 sampler3D (with TPROBE_ATLAS_LAYERS only): the layers' two irradiance arrays, RGBA16F;
//   +13, +14, +15 sampler3D (with TPROBE_ATLAS_LAYERS and TPROBE_ATLAS_SH1): their SH L1 arrays;
//   +16, +17 usampler3D (with TPROBE_ATLAS_LAYERS and TPROBE_ATLAS_TL2): their tl2 arrays (nearest).
//   Each layer texture holds every layer of the file's layer section, layer g's array in the layout
//   of the atlas's own array at z offset g times that texture's depth (textureSize's z).
//   Without TPROBE_ATLAS_TL2 the tl2 decode reads the T-vector alone, as `hallucinated`.
//   Each texel array is one 3D texture of one mip level. Default layout: the atlas itself,
//   (B+1) atlas_bricks texels per axis, brick s copied to (B+1)(bx,by,bz) by one VkBufferImageCopy
//   (bufferOffset s (B+1)^3 texel bytes, extent (B+1)^3). With TPROBE_ATLAS_STACKED: the arrays as
//   they are, (B+1) x (B+1) x (B+1) brick_count texels (one copy; brick s starts at z = (B+1) s),
//   where that fits the device's maxImageDimension3D. The RGBA16F samplers should filter linearly
//   with clamp-to-edge for tprobe_atlas_sample_filtered; tprobe_atlas_sample uses texelFetch only.
// - tprobe_atlas_sample is the C++ rt::Atlas::sample (and so rt::Volume::sample on the half .nvdb):
//   the same rule (trilinear over the 8 probes of the cell, normal bias, backface weight, the
//   visibility test with the 27-probe fallback, the levels' presence and hand-over, every decode,
//   SH L1) with the same float operations in the same order, `precise` so that the driver fuses
//   no a * b + c. It differs by the driver's rounding only: pow (the geomerics and blend decodes)
//   and, on some drivers, sqrt and division are not correctly rounded. On lavapipe SH L1 and
//   every other decode agree bit for bit, those two within 7 ulps (tests/test_vulkan_atlas.cpp).
//   Returns false, and black, where no valid probe surrounds the point.
// - tprobe_atlas_sample_filtered: one hardware-trilinear textureLod per RGBA16F array it reads, in
//   the finest level whose indirection has a brick at the point's (biased) cell. No backface
//   weight, no visibility test, no level hand-over: light leaks through walls thinner than a
//   spacing and shows seams where levels meet; missing or invalid corners blend in as zero (the
//   colour and the decode's direction stay, the light darkens). For fog, particles and other uses
//   where leaks are acceptable. It applies the normal bias in full (tprobe_atlas_sample in
//   proportion to the presence of a surface under the point): with no bias, its answer equals
//   tprobe_atlas_sample's with backface_weight and
//   visibility off exactly where that finest level holds all 8 corners of the cell, placed and
//   valid (then the exact path takes that level alone with the trilinear weights), up to the
//   texture unit's filtering precision (weights of 8 bits on many GPUs).
// - tprobe_atlas_sample_layered and tprobe_atlas_sample_filtered_layered take light-group weights
//   (rt::SampleOptions::layer_weights): count 0 is the stored lighting; otherwise count must equal
//   the file's layer count (header word TPROBE_ATLAS_H_LAYER_COUNT), every weight be finite and
//   TPROBE_ATLAS_LAYERS defined, or the lookup answers false and black. Each corner texel's layers
//   are blended as rt::Atlas does (a complete set alone, else the texel plus (w - 1) each layer),
//   then the rule runs as above; the filtered variant blends the layers' filtered fetches.
#ifndef TPROBE_RUNTIME_ATLAS_GLSL
#define TPROBE_RUNTIME_ATLAS_GLSL

#ifndef TPROBE_ATLAS_SET
#define TPROBE_ATLAS_SET 0
#endif
#ifndef TPROBE_ATLAS_BINDING
#define TPROBE_ATLAS_BINDING 0
#endif

// The resources (runtime_atlas.hlsl declares its own, then defines TPROBE_ATLAS_RESOURCES_DECLARED).
#ifndef TPROBE_ATLAS_RESOURCES_DECLARED
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 0, std140) uniform TprobeAtlasHeader { uvec4 tprobe_atlas_header[32]; };
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 1) uniform sampler3D tprobe_atlas_irradiance0; // (v.xyz, Y)
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 2) uniform sampler3D tprobe_atlas_irradiance1; // (Co, Cg, Z, 0)
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 3) uniform usampler3D tprobe_atlas_probes;
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 4, std430) readonly buffer TprobeAtlasIndirection { uint tprobe_atlas_indirection[]; };
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 5, std430) readonly buffer TprobeAtlasVisibility { uint tprobe_atlas_visibility[]; };
#ifdef TPROBE_ATLAS_SH1
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 6) uniform sampler3D tprobe_atlas_sh0; // (c0.rgb, c1.r)
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 7) uniform sampler3D tprobe_atlas_sh1; // (c1.gb, c2.rg)
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 8) uniform sampler3D tprobe_atlas_sh2; // (c2.b, c3.rgb)
#endif
#ifdef TPROBE_ATLAS_TL2
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 9) uniform usampler3D tprobe_atlas_tl2a;  // tl2 bytes 0-15
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 10) uniform usampler3D tprobe_atlas_tl2b; // bytes 16-21, 0, 0
#endif
#ifdef TPROBE_ATLAS_LAYERS
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 11) uniform sampler3D tprobe_atlas_layer_irradiance0;
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 12) uniform sampler3D tprobe_atlas_layer_irradiance1;
#ifdef TPROBE_ATLAS_SH1
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 13) uniform sampler3D tprobe_atlas_layer_sh0;
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 14) uniform sampler3D tprobe_atlas_layer_sh1;
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 15) uniform sampler3D tprobe_atlas_layer_sh2;
#endif
#ifdef TPROBE_ATLAS_TL2
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 16) uniform usampler3D tprobe_atlas_layer_tl2a;
layout(set = TPROBE_ATLAS_SET, binding = TPROBE_ATLAS_BINDING + 17) uniform usampler3D tprobe_atlas_layer_tl2b;
#endif
#endif
#endif
// The indirection and visibility words. A host without storage buffers (WebGL2: viewer/shaders/)
// declares its own resources and defines these two readers over textures.
#ifndef TPROBE_ATLAS_INDIRECTION
#define TPROBE_ATLAS_INDIRECTION(i) tprobe_atlas_indirection[i]
#endif
#ifndef TPROBE_ATLAS_VISIBILITY
#define TPROBE_ATLAS_VISIBILITY(i) tprobe_atlas_visibility[i]
#endif

// AtlasHeader fields as 32-bit word indices (tests/test_glsl.cpp checks them against the struct).
#define TPROBE_ATLAS_H_CHANNELS 8u
#define TPROBE_ATLAS_H_DECODE 9u
#define TPROBE_ATLAS_H_EXPOSURE 10u
#define TPROBE_ATLAS_H_SPACING 11u
#define TPROBE_ATLAS_H_LEVELS 12u
#define TPROBE_ATLAS_H_LEVEL_RATIO 13u
#define TPROBE_ATLAS_H_BRICK_SIZE 14u
#define TPROBE_ATLAS_H_ATLAS_BRICKS 16u
#define TPROBE_ATLAS_H_LEVEL 42u      // AtlasLevel[8], 8 words each:
#define TPROBE_ATLAS_H_LEVEL_WORDS 8u // origin[3], bricks[3], indirection_first, reserved
#define TPROBE_ATLAS_H_LAYER_COUNT 114u
#define TPROBE_ATLAS_H_LAYER_FLAGS 115u // bit 0: kLayersComplete
#define TPROBE_ATLAS_MAX_LAYERS 8       // rt::kMaxLayers
#define TPROBE_ATLAS_MAX_LEVELS 8
#define TPROBE_ATLAS_VISIBILITY_WORDS 7u // kAtlasVisibilityStride / 4
#define TPROBE_ATLAS_PLACED 0x10000u     // kAtlasPlaced, kAtlasValid: the probe texel's y word
#define TPROBE_ATLAS_VALID 0x20000u
#define TPROBE_ATLAS_CHANNEL_SH1 2u      // kAtlasSH1, kAtlasZonal
#define TPROBE_ATLAS_CHANNEL_ZONAL 8u
#define TPROBE_ATLAS_CHANNEL_TL2 16u     // kAtlasTl2
#define TPROBE_ATLAS_TL2_LUMA_SCALE_BASE -5 // tl2.hpp's kTl2ScaleBase: luma L2, Co, Cg
#define TPROBE_ATLAS_TL2_CO_SCALE_BASE -10
#define TPROBE_ATLAS_TL2_CG_SCALE_BASE -9
#define TPROBE_ATLAS_DECODE_COUNT 9      // tvector.hpp's kDecodeCount

// rt::SampleOptions (runtime_common.hpp, visibility.hpp's LookupOptions).
struct TprobeAtlasOptions {
    float normal_bias;      // spacings along the normal
    bool backface_weight;   // DDGI's backface weight and the cut behind the tangent plane
    float backface_floor;
    bool visibility;        // visibility.hpp's test (and its fallback)
    float visibility_start; // spacings behind a probe's surface
    float visibility_end;
    int decode;             // -1: the file's; else a tprobe::Decode value
    bool use_sh1;           // SH L1 (linear) instead of the T-vector, where the file stores it
};
// Member by member rather than a struct constructor, so that runtime_atlas.hlsl compiles it too.
TprobeAtlasOptions tprobe_atlas_options() {
    TprobeAtlasOptions o;
    o.normal_bias = 0.25, o.backface_weight = true, o.backface_floor = 0.2, o.visibility = true;
    o.visibility_start = 0.02, o.visibility_end = 0.06, o.decode = -1, o.use_sh1 = false;
    return o;
}

uint tprobe_atlas_word(uint w) { return tprobe_atlas_header[w >> 2u][w & 3u]; }

// Level L's spacing: level_spacing's double product rounded once equals the float product of h0
// and ratio^L, an integer of at most 4^7 (exact in float), so one float multiply gives its bits.
float tprobe_atlas_spacing(uint level) {
    uint ratio = tprobe_atlas_word(TPROBE_ATLAS_H_LEVEL_RATIO), k = 1u;
    for (uint l = 0u; l < level; ++l) k *= ratio;
    precise float h = uintBitsToFloat(tprobe_atlas_word(TPROBE_ATLAS_H_SPACING)) * float(k);
    return h;
}

// Runtime_atlas.hpp's texel_of: the atlas texel (texture coordinates) of lattice point ijk of
// `level`, in the brick that starts at or below it; false where the level has no brick there.
bool tprobe_atlas_texel_of(uint level, ivec3 ijk, out ivec3 texel) {
    texel = ivec3(0);
    uint lw = TPROBE_ATLAS_H_LEVEL + TPROBE_ATLAS_H_LEVEL_WORDS * level;
    ivec3 origin = ivec3(int(tprobe_atlas_word(lw)), int(tprobe_atlas_word(lw + 1u)), int(tprobe_atlas_word(lw + 2u)));
    uvec3 bricks = uvec3(tprobe_atlas_word(lw + 3u), tprobe_atlas_word(lw + 4u), tprobe_atlas_word(lw + 5u));
    uint bs = tprobe_atlas_word(TPROBE_ATLAS_H_BRICK_SIZE);
    int shift = bs == 2u ? 1 : bs == 4u ? 2 : 3;
    ivec3 r = ijk - origin; // |ijk|, |origin| < 2^29: no overflow
    if (any(lessThan(r, ivec3(0)))) return false;
    uvec3 b = uvec3(r >> shift), t = uvec3(r) & (bs - 1u);
    if (any(greaterThanEqual(b, bricks))) return false;
    uint e = TPROBE_ATLAS_INDIRECTION(tprobe_atlas_word(lw + 6u) + (b.z * bricks.y + b.y) * bricks.x + b.x);
    if (e == 0u) return false;
    uvec3 at = uvec3(e & 1023u, (e >> 10u) & 1023u, (e >> 20u) & 1023u);
#ifdef TPROBE_ATLAS_STACKED
    uint slot = (at.z * tprobe_atlas_word(TPROBE_ATLAS_H_ATLAS_BRICKS + 1u) + at.y) * tprobe_atlas_word(TPROBE_ATLAS_H_ATLAS_BRICKS) + at.x;
    texel = ivec3(t.xy, (bs + 1u) * slot + t.z);
#else
    texel = ivec3(at * (bs + 1u) + t);
#endif
    return true;
}

// ---------------------------------------------------------------------------------------------
// visibility.hpp, on one 28-byte visibility entry.

uint tprobe_atlas_vis_byte(uint entry, uint b) {
    return (TPROBE_ATLAS_VISIBILITY(TPROBE_ATLAS_VISIBILITY_WORDS * entry + (b >> 2u)) >> (8u * (b & 3u))) & 255u;
}
uint tprobe_atlas_plane_index(uint entry, uint b) { // direction b's palette index (7: no hit)
    uint bit = 3u * b, at = 15u + (bit >> 3u);      // kPlaneIndices
    uint two = tprobe_atlas_vis_byte(entry, at) | (tprobe_atlas_vis_byte(entry, at + 1u) << 8u);
    return (two >> (bit & 7u)) & 7u;
}
float tprobe_atlas_plane_inverse(uint code) { // kPlaneInverse.g
    if (code == 255u) return 0.0;
    precise float c = code == 0u ? 0.5 : float(code);
    precise float g = 16129.0 / (c * c);
    return g;
}
vec3 tprobe_atlas_decode_octahedral(uint lo, uint hi) { // not normalised
    precise float u = float(lo) * 0.00784313772 - 1.0, v = float(hi) * 0.00784313772 - 1.0; // 2.0f / 255.0f
    precise float au = abs(u), av = abs(v);
    precise float z = 1.0 - au - av;
    precise float fu = u < 0.0 ? -(1.0 - av) : 1.0 - av, fv = v < 0.0 ? -(1.0 - au) : 1.0 - au; // copysign: u, v are never 0
    return vec3(z < 0.0 ? fu : u, z < 0.0 ? fv : v, z);
}
// occlusion_ratio: rho(d), d in spacings from the probe.
float tprobe_atlas_occlusion_ratio(uint entry, vec3 d) {
    float ax = abs(d.x), ay = abs(d.y), az = abs(d.z);
    int sx = 1 - 2 * int(d.x < 0.0), sy = 1 - 2 * int(d.y < 0.0), sz = 1 - 2 * int(d.z < 0.0);
    float hi_xy = ax < ay ? ay : ax, lo_xy = ax < ay ? ax : ay;
    float c1 = hi_xy < az ? az : hi_xy, c3 = lo_xy < az ? lo_xy : az;
    float mid = hi_xy < az ? hi_xy : az, c2 = lo_xy > mid ? lo_xy : mid;
    int bx = int(ax >= ay) & int(ax >= az), by = (1 - bx) & int(ay >= az);
    int big = bx + 3 * by + 9 * (1 - bx - by);
    int lz = int(az <= ax) & int(az <= ay) & int(big != 9), ly = (1 - lz) & int(ay <= ax) & int(big != 3);
    int least = 9 * lz + 3 * ly + (1 - lz - ly);
    int sign_big = big == 1 ? sx : big == 3 ? sy : sz, sign_least = least == 1 ? sx : least == 3 ? sy : sz;
    int corner = 13 + sz * 9 + sy * 3 + sx, face = 13 + sign_big * big, edge = corner - sign_least * least;
    // Element by element: GLSL ES 3.00 has neither initializer lists nor HLSL array constructors.
    int lin[3];
    lin[0] = face, lin[1] = edge, lin[2] = corner;
    precise float b[3];
    b[0] = c1 - c2, b[1] = c2 - c3, b[2] = c3;
    precise float inv_band = c1 > 0.0 ? 1.0 / (0.0500000007 * c1) : 0.0; // kPlaneFade
    precise float rho = 0.0;
    for (int k = 0; k < 3; ++k) {
        uint q = tprobe_atlas_plane_index(entry, uint(lin[k] - int(lin[k] > 13)));
        uint slot = q < 5u ? q : 0u; // kPalettePlanes
        float g = q < 5u ? tprobe_atlas_plane_inverse(tprobe_atlas_vis_byte(entry, slot)) : 0.0;
        vec3 m = tprobe_atlas_decode_octahedral(tprobe_atlas_vis_byte(entry, 5u + 2u * slot), tprobe_atlas_vis_byte(entry, 6u + 2u * slot));
        precise float bi = b[k] * inv_band;
        precise float fade = bi < 1.0 ? bi : 1.0;
        precise float rk = g * fade * (d.x * m.x + d.y * m.y + d.z * m.z);
        rho = rk > rho ? rk : rho;
    }
    return rho;
}
// visibility_weight(ProbeView, d, o): 1 in a clear octant, else the smooth cut-off of the gap.
float tprobe_atlas_visibility_weight(uint entry, uint clear, vec3 d, TprobeAtlasOptions o) {
    uint octant = (d.x < 0.0 ? 1u : 0u) | (d.y < 0.0 ? 2u : 0u) | (d.z < 0.0 ? 4u : 0u);
    if (((clear >> octant) & 1u) != 0u) return 1.0;
    float rho = tprobe_atlas_occlusion_ratio(entry, d);
    if (!(rho > 1.0)) return 1.0;
    precise float len = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    precise float gap = len - len / rho;
    if (gap <= o.visibility_start) return 1.0;
    if (gap >= o.visibility_end) return 0.0;
    precise float x = (gap - o.visibility_start) / (o.visibility_end - o.visibility_start);
    precise float w = 1.0 - x * x * (3.0 - 2.0 * x);
    return w;
}

// A probe as a lookup sees it (visibility.hpp's ProbeView): final position, visibility entry,
// clear octants; and its texel flags.
struct TprobeAtlasView {
    vec3 position;
    uint entry;
    uint clear;
    uint flags;
};
TprobeAtlasView tprobe_atlas_view(ivec3 texel, ivec3 ijk, float h) {
    uvec4 w = texelFetch(tprobe_atlas_probes, texel, 0);
    ivec3 off = ivec3(int(w.x << 16u) >> 16, int(w.x) >> 16, int(w.y << 16u) >> 16); // int16 offsets
    precise float u = h * 0.000244140625; // kOffsetUnit = 1/4096
    precise vec3 position = vec3(float(ijk.x) * h + float(off.x) * u, float(ijk.y) * h + float(off.y) * u, float(ijk.z) * h + float(off.z) * u);
    TprobeAtlasView v;
    v.position = position, v.entry = w.z, v.clear = (w.y >> 24u) & 255u, v.flags = w.y;
    return v;
}

// ---------------------------------------------------------------------------------------------
// The blend (runtime_common.hpp's blend_levels) and the decodes (tvector.hpp, sh.hpp).

// The running sums of a lookup: T-vector (v, Y, Co, Cg), zonal scalar, SH L1 RGB, total weight;
// with want_tl2, the 27 YCoCg SH L2 coefficients of tl2 (channel-major: Y, Co, Cg).
// The light-group weights a lookup blends each texel's layers with (rt::Atlas's
// read_texel_blend): the texel's own arrays by `record`, layer g's by layer[g]; count 0: the
// texel as stored.
struct TprobeAtlasBlend {
    int count;
    float record;
    float layer[TPROBE_ATLAS_MAX_LAYERS];
};
TprobeAtlasBlend tprobe_atlas_no_blend() {
    TprobeAtlasBlend b;
    b.count = 0, b.record = 1.0;
    for (int g = 0; g < TPROBE_ATLAS_MAX_LAYERS; ++g) b.layer[g] = 0.0;
    return b;
}

struct TprobeAtlasSum {
    vec3 v;
    float Y, Co, Cg, zonal;
    vec3 sh[4];
    float total;
#ifdef TPROBE_ATLAS_TL2
    bool want_tl2;
    float ycc[27];
#endif
    TprobeAtlasBlend blend;
};
TprobeAtlasSum tprobe_atlas_sum(vec3 v, float Y, float Co, float Cg, float zonal, float total) {
    TprobeAtlasSum s;
    s.v = v, s.Y = Y, s.Co = Co, s.Cg = Cg, s.zonal = zonal, s.total = total;
    for (int c = 0; c < 4; ++c) s.sh[c] = vec3(0.0);
#ifdef TPROBE_ATLAS_TL2
    s.want_tl2 = false;
    for (int i = 0; i < 27; ++i) s.ycc[i] = 0.0;
#endif
    s.blend = tprobe_atlas_no_blend();
    return s;
}

// Light array `which` (0, 1: irradiance; 2-4: SH L1) at `texel`: the atlas's own (layer -1) or
// layer g's, times 1 / exposure.
vec4 tprobe_atlas_fetch(uint which, int layer, ivec3 texel, float inv_exposure) {
    precise vec4 x = vec4(0.0);
    if (layer < 0) {
        if (which == 0u) x = texelFetch(tprobe_atlas_irradiance0, texel, 0) * inv_exposure;
        if (which == 1u) x = texelFetch(tprobe_atlas_irradiance1, texel, 0) * inv_exposure;
#ifdef TPROBE_ATLAS_SH1
        if (which == 2u) x = texelFetch(tprobe_atlas_sh0, texel, 0) * inv_exposure;
        if (which == 3u) x = texelFetch(tprobe_atlas_sh1, texel, 0) * inv_exposure;
        if (which == 4u) x = texelFetch(tprobe_atlas_sh2, texel, 0) * inv_exposure;
#endif
    }
#ifdef TPROBE_ATLAS_LAYERS
    else {
        ivec3 at = texel + ivec3(0, 0, layer * textureSize(tprobe_atlas_irradiance0, 0).z);
        if (which == 0u) x = texelFetch(tprobe_atlas_layer_irradiance0, at, 0) * inv_exposure;
        if (which == 1u) x = texelFetch(tprobe_atlas_layer_irradiance1, at, 0) * inv_exposure;
#ifdef TPROBE_ATLAS_SH1
        if (which == 2u) x = texelFetch(tprobe_atlas_layer_sh0, at, 0) * inv_exposure;
        if (which == 3u) x = texelFetch(tprobe_atlas_layer_sh1, at, 0) * inv_exposure;
        if (which == 4u) x = texelFetch(tprobe_atlas_layer_sh2, at, 0) * inv_exposure;
#endif
    }
#endif
    return x;
}

// Light array `which` at `texel` as the lookup reads it: the texel's, or with weights the blend
// of its layers (rt::Atlas::read_texel_blend: from zero, the texel's part, then each layer's).
vec4 tprobe_atlas_light(uint which, ivec3 texel, float inv_exposure, TprobeAtlasBlend b) {
    vec4 own = tprobe_atlas_fetch(which, -1, texel, inv_exposure);
    if (b.count == 0) return own;
    precise vec4 sum = vec4(0.0);
    if (b.record != 0.0) {
        precise vec4 x = sum + own * b.record;
        sum = x;
    }
    for (int g = 0; g < b.count && g < TPROBE_ATLAS_MAX_LAYERS; ++g) {
        precise vec4 x = sum + tprobe_atlas_fetch(which, g, texel, inv_exposure) * b.layer[g];
        sum = x;
    }
    return sum;
}

#ifdef TPROBE_ATLAS_TL2
// Atlas::read_tl2 (tl2.hpp's decode_tl2): the texel's 27 coefficients from its T-vector (a, b as
// read, times 1 / exposure) and its 22 bytes. kTl2Slots: Co1-3, Cg1-3, Y4-8, Co4-8, Cg4-8.
void tprobe_atlas_tl2_words(uvec4 wa, uvec2 wb, vec4 a, vec4 b, out float q[27]) {
    precise float c_y0 = 0.282094806 * a.w; // float(kY0), float(kY1)
    precise float y1 = 0.488602519 * a.y, y2 = 0.488602519 * a.z, y3 = 0.488602519 * a.x;
    precise float co0 = 0.282094806 * b.x, cg0 = 0.282094806 * b.y;
    q[0] = c_y0, q[1] = y1, q[2] = y2, q[3] = y3, q[9] = co0, q[18] = cg0;
    uint scales = (wb.y >> 8u) & 255u; // byte 21: luma L2 in bits 0-2, Co in 3-5, Cg in 6-7
    precise float luma_step = ldexp(c_y0, TPROBE_ATLAS_TL2_LUMA_SCALE_BASE + int(scales & 7u)) * 0.00787401572; // 1.0f / 127.0f
    precise float co_step = ldexp(c_y0, TPROBE_ATLAS_TL2_CO_SCALE_BASE + 2 * int((scales >> 3u) & 7u)) * 0.00787401572;
    precise float cg_step = ldexp(c_y0, TPROBE_ATLAS_TL2_CG_SCALE_BASE + 4 * int(scales >> 6u)) * 0.00787401572;
    for (uint k = 0u; k < 21u; ++k) {
        uint word = k < 16u ? wa[k >> 2u] : wb[(k - 16u) >> 2u];
        uint byte = (word >> (8u * (k & 3u))) & 255u;
        float x = float(int(byte) - (byte >= 128u ? 256 : 0));
        int at = k < 3u ? 10 + int(k) : k < 6u ? 19 + int(k - 3u) : k < 11u ? 4 + int(k - 6u) : k < 16u ? 13 + int(k - 11u) : 22 + int(k - 16u);
        float step = k >= 6u && k <= 10u ? luma_step : (k < 3u || (k >= 11u && k <= 15u) ? co_step : cg_step);
        precise float value = x * step;
        q[at] = value;
    }
}
void tprobe_atlas_tl2_texel(ivec3 texel, vec4 a, vec4 b, out float q[27]) {
    tprobe_atlas_tl2_words(texelFetch(tprobe_atlas_tl2a, texel, 0), texelFetch(tprobe_atlas_tl2b, texel, 0).xy, a, b, q);
}
// The texel's 27 coefficients as the lookup reads them: its own, or with weights the blend of its
// layers' (rt::Atlas::read_tl2_blend: each part decoded against its own T-vector, then weighted).
void tprobe_atlas_tl2_light(ivec3 texel, float inv_exposure, TprobeAtlasBlend b, out float q[27]) {
    vec4 a = tprobe_atlas_fetch(0u, -1, texel, inv_exposure), c = tprobe_atlas_fetch(1u, -1, texel, inv_exposure);
    if (b.count == 0) {
        tprobe_atlas_tl2_texel(texel, a, c, q);
        return;
    }
    for (int i = 0; i < 27; ++i) q[i] = 0.0;
    float p[27];
    if (b.record != 0.0) {
        tprobe_atlas_tl2_texel(texel, a, c, p);
        for (int i = 0; i < 27; ++i) {
            precise float x = q[i] + p[i] * b.record;
            q[i] = x;
        }
    }
#ifdef TPROBE_ATLAS_LAYERS
    int depth = textureSize(tprobe_atlas_irradiance0, 0).z;
    for (int g = 0; g < b.count && g < TPROBE_ATLAS_MAX_LAYERS; ++g) {
        ivec3 at = texel + ivec3(0, 0, g * depth);
        tprobe_atlas_tl2_words(texelFetch(tprobe_atlas_layer_tl2a, at, 0), texelFetch(tprobe_atlas_layer_tl2b, at, 0).xy,
                               tprobe_atlas_fetch(0u, g, texel, inv_exposure), tprobe_atlas_fetch(1u, g, texel, inv_exposure), p);
        for (int i = 0; i < 27; ++i) {
            precise float x = q[i] + p[i] * b.layer[g];
            q[i] = x;
        }
    }
#endif
}
#endif

// accumulate() of the payload at `texel` with weight w (and zonal += Z w, sh += c w).
void tprobe_atlas_add(ivec3 texel, float w, float inv_exposure, bool want_sh, bool want_zonal, inout TprobeAtlasSum s) {
    vec4 a = tprobe_atlas_light(0u, texel, inv_exposure, s.blend);
    vec4 b = tprobe_atlas_light(1u, texel, inv_exposure, s.blend);
    precise vec3 v = s.v + a.xyz * w;
    precise float Y = s.Y + a.w * w, Co = s.Co + b.x * w, Cg = s.Cg + b.y * w;
    precise float zonal = s.zonal + (want_zonal ? b.z : 0.0) * w;
    s.v = v, s.Y = Y, s.Co = Co, s.Cg = Cg, s.zonal = zonal;
#ifdef TPROBE_ATLAS_TL2
    if (s.want_tl2) { // blend_levels_tl2: each corner's coefficients times w
        float q[27];
        tprobe_atlas_tl2_light(texel, inv_exposure, s.blend, q);
        for (int i = 0; i < 27; ++i) {
            precise float x = s.ycc[i] + q[i] * w;
            s.ycc[i] = x;
        }
    }
#endif
#ifdef TPROBE_ATLAS_SH1
    if (want_sh) {
        vec4 k0 = tprobe_atlas_light(2u, texel, inv_exposure, s.blend);
        vec4 k1 = tprobe_atlas_light(3u, texel, inv_exposure, s.blend);
        vec4 k2 = tprobe_atlas_light(4u, texel, inv_exposure, s.blend);
        precise vec3 c0 = s.sh[0] + k0.xyz * w, c1 = s.sh[1] + vec3(k0.w, k1.xy) * w;
        precise vec3 c2 = s.sh[2] + vec3(k1.zw, k2.x) * w, c3 = s.sh[3] + k2.yzw * w;
        s.sh[0] = c0, s.sh[1] = c1, s.sh[2] = c2, s.sh[3] = c3;
    }
#endif
    precise float total = s.total + w;
    s.total = total;
}

// visibility.hpp's corner_surface_evidence and surface_presence: how near the point is to the plane
// a valid corner of its own (unbiased) cell sees in its direction, averaged by the trilinear
// weights; 1 where no corner is valid.
float tprobe_atlas_corner_evidence(TprobeAtlasView v, vec3 surface, float inv_h) {
    precise vec3 d = (surface - v.position) * inv_h;
    uint octant = (d.x < 0.0 ? 1u : 0u) | (d.y < 0.0 ? 2u : 0u) | (d.z < 0.0 ? 4u : 0u);
    if (((v.clear >> octant) & 1u) != 0u) return 0.0;
    float rho = tprobe_atlas_occlusion_ratio(v.entry, d);
    if (!(rho > 0.0)) return 0.0;
    precise float len = sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    precise float gap = abs(len - len / rho);
    if (gap <= 0.100000001) return 1.0; // kSurfaceNear
    if (gap >= 0.300000012) return 0.0; // kSurfaceFar
    precise float e = (0.300000012 - gap) * 4.99999952; // 1.0f / (kSurfaceFar - kSurfaceNear)
    return e;
}
float tprobe_atlas_surface_presence(uint level, vec3 surface, float h) {
    precise vec3 g = surface / h;
    vec3 f = floor(g);
    if (!(abs(f.x) < 536870912.0 && abs(f.y) < 536870912.0 && abs(f.z) < 536870912.0)) return 1.0;
    ivec3 base = ivec3(f);
    ivec3 t0;
    if (!tprobe_atlas_texel_of(level, base, t0)) return 1.0;
    precise vec3 t = g - f;
    precise float inv_h = 1.0 / h;
    precise float sw = 0.0, se = 0.0;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        TprobeAtlasView v = tprobe_atlas_view(t0 + d, base + d, h);
        if ((v.flags & TPROBE_ATLAS_VALID) == 0u) continue;
        precise float w = ((c & 1) != 0 ? t.x : 1.0 - t.x) * ((c & 2) != 0 ? t.y : 1.0 - t.y) * ((c & 4) != 0 ? t.z : 1.0 - t.z);
        float e = tprobe_atlas_corner_evidence(v, surface, inv_h);
        sw = sw + w;
        se = se + w * e;
    }
    precise float sigma = se / sw;
    return sw > 0.0 ? sigma : 1.0;
}

// visibility.hpp's level_presence and level_share.
float tprobe_atlas_presence(vec3 t, uint placed) {
    if (placed == 255u) return 1.0;
    precise float a = 0.0;
    for (int c = 0; c < 8; ++c)
        if (((placed >> uint(c)) & 1u) != 0u) {
            precise float w = ((c & 1) != 0 ? t.x : 1.0 - t.x) * ((c & 2) != 0 ? t.y : 1.0 - t.y) * ((c & 4) != 0 ? t.z : 1.0 - t.z);
            a += w;
        }
    return a;
}
float tprobe_atlas_level_share(float presence) {
    precise float s = presence * 1.33333337; // 1.0f / kLevelFullPresence
    return presence >= 0.75 ? 1.0 : s;
}

// One level's part of a lookup (Atlas::sample_level, resolve_weights, then blend_levels' loop body):
// adds the level's probes to `s` with their share of `remaining` and takes that share from it.
void tprobe_atlas_level(uint level, uint levels, vec3 surface, vec3 n, TprobeAtlasOptions o, float inv_exposure, bool want_sh,
                        bool want_zonal, inout float remaining, inout TprobeAtlasSum s) {
    float h = tprobe_atlas_spacing(level);
    // The surface tools in proportion to the presence of a surface under the point (visibility.hpp).
    float sigma = o.backface_weight || o.normal_bias != 0.0 ? tprobe_atlas_surface_presence(level, surface, h) : 1.0;
    precise float bias = sigma < 1.0 ? o.normal_bias * sigma : o.normal_bias;
    precise vec3 p = surface + n * (bias * h);
    precise vec3 g = p / h;
    vec3 f = floor(g);
    if (!(abs(f.x) < 536870912.0 && abs(f.y) < 536870912.0 && abs(f.z) < 536870912.0)) return; // 2^29, also NaN
    ivec3 base = ivec3(f);
    ivec3 t0;
    if (!tprobe_atlas_texel_of(level, base, t0)) return; // no brick: nothing placed here
    TprobeAtlasView views[8];
    uint placed = 0u, valid = 0u;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        views[c] = tprobe_atlas_view(t0 + d, base + d, h);
        placed |= uint((views[c].flags & TPROBE_ATLAS_PLACED) != 0u) << uint(c);
        valid |= uint((views[c].flags & TPROBE_ATLAS_VALID) != 0u) << uint(c);
    }
    precise vec3 t = g - f;
    float presence = tprobe_atlas_presence(t, placed);
    if (!(presence > 0.0)) return;

    // corner_weights: trilinear x backface, and the corners cut behind the tangent plane.
    float w[8];
    uint cut = 0u;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        precise float wx = d.x != 0 ? t.x : 1.0 - t.x, wy = d.y != 0 ? t.y : 1.0 - t.y, wz = d.z != 0 ? t.z : 1.0 - t.z;
        precise float wc = wx * wy * wz;
        precise float wt = wc;
        if (o.backface_weight) {
            precise vec3 probe = vec3(base + d) * h;
            precise vec3 to = probe - p;
            precise float d2 = to.x * to.x + to.y * to.y + to.z * to.z;
            precise float on = to.x * n.x + to.y * n.y + to.z * n.z;
            precise float c01 = d2 > 0.0 ? (on / sqrt(d2) + 1.0) * 0.5 : 1.0;
            precise float cw = c01 > 0.0001 ? c01 : 0.0001;
            wc = wc * (cw * cw + o.backface_floor);
            precise vec3 ps = probe - surface;
            precise float sn = ps.x * n.x + ps.y * n.y + ps.z * n.z;
            if (sn < 0.0) {
                wc = wc * 1e-6;
                if (sigma >= 1.0) cut |= 1u << uint(c);
            }
        }
        precise float blended = (1.0 - sigma) * wt + sigma * wc; // presence_corner_weights
        w[c] = sigma < 1.0 ? blended : wc;
    }
    // resolve_weights: the visible corners, and the 3^3 fallback where they carry too little.
    bool present[8];
    precise float w0 = 0.0;
    for (int c = 0; c < 8; ++c) {
        present[c] = w[c] > 0.0 && ((valid >> uint(c)) & 1u) != 0u;
        if (present[c]) w0 += w[c];
    }
    if (!(w0 > 0.0)) return;
    precise float inv_h = 1.0 / h;
    precise vec3 seen = surface + n * (o.visibility_start * h); // visibility_point
    float wv[8];
    precise float w1 = 0.0;
    for (int c = 0; c < 8; ++c) {
        wv[c] = 0.0;
        if (!present[c]) continue;
        float vis = 1.0;
        if (o.visibility) {
            precise vec3 dv = (seen - views[c].position) * inv_h;
            vis = ((cut >> uint(c)) & 1u) != 0u ? 0.0 : tprobe_atlas_visibility_weight(views[c].entry, views[c].clear, dv, o);
        }
        precise float x = w[c] * vis;
        wv[c] = x;
        w1 += x;
    }
    precise float share_visible = w1 / w0;
    // The corners' scale (their weights are wv, or w where nothing sees the point) and the
    // fallback's probes with theirs.
    float corner_scale;
    bool use_w = false;
    ivec3 fb_texel[27];
    float fb_w[27];
    int m = 0;
    float fb_scale = 0.0;
    if (!o.visibility || share_visible >= 0.05) { // kVisibleShareFallback
        precise float inv = 1.0 / w1;
        corner_scale = inv;
    } else {
        precise vec3 gs = seen * inv_h;
        float sx = floor(gs.x + 0.5), sy = floor(gs.y + 0.5), sz = floor(gs.z + 0.5);
        bool in_range = abs(sx) < 2e9 && abs(sy) < 2e9 && abs(sz) < 2e9;
        ivec3 sb = in_range ? ivec3(int(sx), int(sy), int(sz)) : ivec3(0);
        precise float wfs = 0.0;
        for (int z = -1; z <= 1 && in_range; ++z)
            for (int y = -1; y <= 1; ++y)
                for (int x = -1; x <= 1; ++x) {
                    ivec3 ijk = sb + ivec3(x, y, z), tex;
                    if (!tprobe_atlas_texel_of(level, ijk, tex)) continue;
                    TprobeAtlasView v = tprobe_atlas_view(tex, ijk, h);
                    if ((v.flags & TPROBE_ATLAS_VALID) == 0u) continue;
                    precise vec3 d = (seen - v.position) * inv_h;
                    precise float r2 = d.x * d.x + d.y * d.y + d.z * d.z;
                    if (!(r2 < 2.25)) continue; // kFallbackRadius2
                    precise float fall = (1.0 - r2 / 2.25) * (1.0 - r2 / 2.25);
                    precise float fw = fall * tprobe_atlas_visibility_weight(v.entry, v.clear, d, o);
                    if (!(fw > 0.0)) continue;
                    fb_texel[m] = tex;
                    fb_w[m] = fw;
                    wfs += fw;
                    ++m;
                }
        if (!(wfs > 0.0)) {
            m = 0;
            if (w1 > 0.0) { // only the few visible corners
                precise float inv = 1.0 / w1;
                corner_scale = inv;
            } else { // nothing nearby sees the point: the blend without visibility
                precise float inv = 1.0 / w0;
                corner_scale = inv;
                use_w = true;
            }
        } else {
            precise float alpha = share_visible / 0.05;
            precise float inv = alpha / w1; // used only where w1 > 0 (some wv > 0)
            corner_scale = inv;
            precise float inv_f = (1.0 - alpha) / wfs;
            fb_scale = inv_f;
        }
    }
    // blend_levels: this level's share of what the finer ones left.
    precise float share = level == levels - 1u ? remaining : remaining * tprobe_atlas_level_share(presence);
    precise float left = remaining - share;
    remaining = left;
    for (int c = 0; c < 8; ++c) {
        float x = use_w ? (present[c] ? w[c] : 0.0) : wv[c];
        if (!(x > 0.0)) continue;
        precise float lw = x * corner_scale;
        precise float wk = lw * share;
        tprobe_atlas_add(t0 + ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1), wk, inv_exposure, want_sh, want_zonal, s);
    }
    for (int k = 0; k < m; ++k) {
        precise float lw = fb_w[k] * fb_scale;
        precise float wk = lw * share;
        tprobe_atlas_add(fb_texel[k], wk, inv_exposure, want_sh, want_zonal, s);
    }
}

vec3 tprobe_atlas_ycocg_to_rgb(float Y, float Co, float Cg) { // color.hpp
    precise float t = Y - Cg * 0.5;
    precise float G = Cg + t;
    precise float B = t - Co * 0.5;
    precise float R = B + Co;
    return vec3(R, G, B);
}
#ifdef TPROBE_ATLAS_TL2
// tl2.hpp's tl2_channel_irradiance, operation for operation (c: one RGB channel's 9 coefficients,
// a: the band factors times the basis at n).
float tprobe_atlas_tl2_channel(float c[9], float a[9], vec3 n) {
    precise float e = 0.0;
    for (int i = 0; i < 9; ++i) e = e + c[i] * a[i];
    precise float lx = c[3] * 2.04665351, ly = c[1] * 2.04665351, lz = c[2] * 2.04665351; // float(1 / Y1)
    precise float len = sqrt(lx * lx + ly * ly + lz * lz);
    if (!(len > 0.0)) return e;
    precise float dx = lx / len, dy = ly / len, dz = lz / len;
    // float(Y2a), float(Y2b), float(Y2c); float(4 pi / 5)
    precise float zonal = (c[4] * ((1.09254849 * dx) * dy) + c[5] * ((1.09254849 * dy) * dz) + c[6] * (0.31539157 * ((3.0 * dz) * dz - 1.0)) +
                           c[7] * ((1.09254849 * dx) * dz) + c[8] * (0.546274245 * (dx * dx - dy * dy))) * 2.51327419;
    precise float single = len * 0.980000019; // kTl2SingleLight
    precise float ratio = zonal < single ? zonal / single : 1.0;
    if (!(ratio > 0.0)) return e;
    precise float l0 = c[0] * 3.54490781; // float(1 / Y0)
    precise float power = len / sqrt(ratio);
    if (power > l0) power = l0;
    precise float r2 = ratio * ratio;
    precise float missing = power * ((r2 * r2) * ratio);
    precise float mu = n.x * dx + n.y * dy + n.z * dz;
    precise float clamped = mu > 0.0 ? mu : 0.0;
    precise float truncated = 0.25 + 0.5 * mu + 0.15625 * ((3.0 * mu) * mu - 1.0);
    precise float result = e + missing * (clamped - truncated);
    return result;
}
// tl2.hpp's tl2_irradiance: back to RGB coefficients (sh.hpp's basis values and band factors
// rounded as there), each channel decoded alone, clamped at 0.
vec3 tprobe_atlas_tl2_irradiance(float ycc[27], vec3 n) {
    precise float a0 = 0.886227012; // float(pi) * float(Y0)
    // float products commute exactly: (Y1 n) A1 is sh.hpp's A1 (Y1 n).
    precise float a1 = (0.488602519 * n.y) * 2.09439516, a2 = (0.488602519 * n.z) * 2.09439516, a3 = (0.488602519 * n.x) * 2.09439516;
    precise float a4 = 0.785398185 * ((1.09254849 * n.x) * n.y), a5 = 0.785398185 * ((1.09254849 * n.y) * n.z);
    precise float a6 = 0.785398185 * (0.31539157 * ((3.0 * n.z) * n.z - 1.0));
    precise float a7 = 0.785398185 * ((1.09254849 * n.x) * n.z), a8 = 0.785398185 * (0.546274245 * (n.x * n.x - n.y * n.y));
    float a[9];
    a[0] = a0, a[1] = a1, a[2] = a2, a[3] = a3, a[4] = a4, a[5] = a5, a[6] = a6, a[7] = a7, a[8] = a8;
    float r[9], g[9], b[9];
    for (int i = 0; i < 9; ++i) {
        precise vec3 rgb = tprobe_atlas_ycocg_to_rgb(ycc[i], ycc[9 + i], ycc[18 + i]);
        r[i] = rgb.x, g[i] = rgb.y, b[i] = rgb.z;
    }
    float er = tprobe_atlas_tl2_channel(r, a, n), eg = tprobe_atlas_tl2_channel(g, a, n), eb = tprobe_atlas_tl2_channel(b, a, n);
    return vec3(er > 0.0 ? er : 0.0, eg > 0.0 ? eg : 0.0, eb > 0.0 ? eb : 0.0);
}
#endif
float tprobe_atlas_geomerics(float r, float uN) {
    precise float q = r > 0.0 ? 0.5 * (1.0 + uN / r) : 0.5;
    precise float p = 1.0 + 2.0 * r;
    precise float a = (1.0 - r) / (1.0 + r);
    precise float e = 0.25 * (a + (1.0 - a) * (p + 1.0) * pow(q, p));
    return e;
}
// tvector.hpp's zonal_ratio: g(t) = 1/4 + (r/2) t + (5/16) z P2(t), z clamped to what a
// non-negative radiance allows, then max(g, 0) rescaled to keep the mean 1/4.
float tprobe_atlas_zonal_ratio(float r, float t, float z_in) {
    precise float lo = 0.5 * (3.0 * r * r - 1.0);
    float z = z_in < lo ? lo : (z_in > 1.0 ? 1.0 : z_in);
    precise float A = 0.46875 * z, B = 0.5 * r, C = 0.25 - 0.15625 * z; // 15/32, 5/32
    float cut[4];
    cut[0] = -1.0, cut[1] = 1.0, cut[2] = 1.0, cut[3] = 1.0;
    int n = 1;
    precise float disc = B * B - 4.0 * A * C;
    if (disc > 0.0) {
        precise float q = -0.5 * (B + sqrt(disc));
        if (A != 0.0) {
            precise float x = q / A;
            if (x > -1.0 && x < 1.0) cut[n++] = x;
        }
        if (q != 0.0) {
            precise float x = C / q;
            if (x > -1.0 && x < 1.0) cut[n++] = x;
        }
    }
    cut[n++] = 1.0;
    if (n == 4 && cut[1] > cut[2]) {
        float sw = cut[1];
        cut[1] = cut[2];
        cut[2] = sw;
    }
    precise float negative = 0.0;
    for (int i = 0; i + 1 < n; ++i) {
        precise float mid = 0.5 * (cut[i] + cut[i + 1]);
        precise float gm = (A * mid + B) * mid + C;
        if (gm < 0.0) {
            float x1 = cut[i + 1], x0 = cut[i];
            precise float G1 = ((A * 0.333333343 * x1 + B * 0.5) * x1 + C) * x1; // Real(1.0 / 3.0)
            precise float G0 = ((A * 0.333333343 * x0 + B * 0.5) * x0 + C) * x0;
            negative += G1 - G0;
        }
    }
    precise float e = (A * t + B) * t + C;
    if (!(e > 0.0)) return 0.0;
    precise float scaled = e * (0.5 / (0.5 - negative));
    return negative < 0.0 ? scaled : e;
}
float tprobe_atlas_hallucinated_zonal(float r) {
    precise float k = 1.73205078 * r;
    precise float z = k * (0.0799999982 + 0.600000024 * k) * 0.44721359; // 0.08f, 0.6f, 1/sqrt(5)
    return z;
}
float tprobe_atlas_length(vec3 a) { // vec3.hpp's length(): scaled where the squares under- or overflow
    precise float d2 = a.x * a.x + a.y * a.y + a.z * a.z;
    if (d2 >= 1.9721523e-31 && d2 <= 3.40282347e38) return sqrt(d2); // FLT_MIN / FLT_EPSILON, FLT_MAX
    float mx = max(abs(a.x), max(abs(a.y), abs(a.z)));
    if (!(mx > 0.0) || isinf(mx)) return mx;
    precise vec3 sc = a / mx;
    precise float l = mx * sqrt(sc.x * sc.x + sc.y * sc.y + sc.z * sc.z);
    return l;
}
// decode_ratio: E(N)/Y from u = v/Y and z = Z/Y. 0 ahd, 1 literal, 2 linear, 3 geomerics, 4 blend,
// 5 hallucinated, 6 tz (7, tl2, is read as 5 by the callers).
float tprobe_atlas_decode_ratio(uint decode, vec3 u_in, vec3 N, float z) {
    vec3 u = u_in;
    precise float r = sqrt(u.x * u.x + u.y * u.y + u.z * u.z);
    if (!(r <= 1.0)) { // |u| > 1, infinite or NaN: fully directional along u
        float l = tprobe_atlas_length(u);
        precise vec3 un = u / l;
        u = l > 0.0 && !isinf(l) && !isnan(l) ? un : vec3(0.0);
        r = tprobe_atlas_length(u);
    }
    precise float uN = u.x * N.x + u.y * N.y + u.z * N.z;
    precise float amb = 1.0 - r > 0.0 ? 1.0 - r : 0.0;
    precise float ahd = (uN > 0.0 ? uN : 0.0) + amb * 0.25;
    if (decode == 0u) return ahd;
    if (decode == 1u) {
        precise float e = (uN > 0.0 ? uN : 0.0) + amb;
        return e;
    }
    if (decode == 2u) {
        precise float e = 0.25 + 0.5 * uN;
        return e > 0.0 ? e : 0.0;
    }
    if (decode == 3u) return tprobe_atlas_geomerics(r, uN);
    if (decode == 4u) { // blend_weight with kBlendKnots (0.55, 0.30, 1.00)
        precise float b = r < 0.5 ? 0.550000012 + -0.25 * (r * 2.0) : 0.300000012 + 0.699999988 * ((r - 0.5) * 2.0);
        b = b < 0.0 ? 0.0 : (b > 1.0 ? 1.0 : b);
        precise float e = (1.0 - b) * ahd + b * tprobe_atlas_geomerics(r, uN);
        return e;
    }
    if (decode == 5u || decode == 6u) {
        if (!(r > 0.0)) return 0.25; // no direction: uniform light
        precise float t = uN / r;
        return tprobe_atlas_zonal_ratio(r, t, decode == 5u ? tprobe_atlas_hallucinated_zonal(r) : z);
    }
    return 0.0;
}

// The lookup's result from its sums (blend_levels' end): renormalised where the coarsest level had
// nothing, then SH L1 (sh_irradiance_linear), or the T-vector's decode (irradiance_rgb).
vec3 tprobe_atlas_finish(TprobeAtlasSum s, float remaining, vec3 n, uint decode, bool want_sh, bool want_zonal) {
    if (remaining > 0.0) {
        precise float inv = 1.0 / s.total;
        precise vec3 v = s.v * inv;
        precise float Y = s.Y * inv, Co = s.Co * inv, Cg = s.Cg * inv, zonal = s.zonal * inv;
        precise vec3 c0 = s.sh[0] * inv, c1 = s.sh[1] * inv, c2 = s.sh[2] * inv, c3 = s.sh[3] * inv;
        s.v = v, s.Y = Y, s.Co = Co, s.Cg = Cg, s.zonal = zonal;
        s.sh[0] = c0, s.sh[1] = c1, s.sh[2] = c2, s.sh[3] = c3;
#ifdef TPROBE_ATLAS_TL2
        for (int i = 0; i < 27; ++i) {
            precise float x = s.ycc[i] * inv;
            s.ycc[i] = x;
        }
#endif
    }
#ifdef TPROBE_ATLAS_TL2
    if (s.want_tl2) return tprobe_atlas_tl2_irradiance(s.ycc, n);
#endif
    if (want_sh) { // A0 Y0 c0 + A1 Y1 (c1 n.y + c2 n.z + c3 n.x), each basis value rounded as sh.hpp's
        precise float y1 = 2.09439516 * (0.488602519 * n.y), y2 = 2.09439516 * (0.488602519 * n.z), y3 = 2.09439516 * (0.488602519 * n.x);
        precise vec3 e = s.sh[0] * 0.886227012; // float(pi) * float(Y0)
        e = e + s.sh[1] * y1;
        e = e + s.sh[2] * y2;
        e = e + s.sh[3] * y3;
        return vec3(e.x > 0.0 ? e.x : 0.0, e.y > 0.0 ? e.y : 0.0, e.z > 0.0 ? e.z : 0.0);
    }
    if (!(s.Y > 0.0) || isinf(s.Y) || isnan(s.Y)) return vec3(0.0);
    precise vec3 u = s.v / s.Y;
    precise float z = s.zonal / s.Y;
    // tz without the zonal scalar, tl2 here (without the tl2 arrays) and sh2 (the atlas holds no sh2
    // scalars) decode as hallucinated.
    float k = tprobe_atlas_decode_ratio((want_zonal || decode != 6u) && decode != 7u && decode != 8u ? decode : 5u, u, n, z);
    precise vec3 e = tprobe_atlas_ycocg_to_rgb(s.Y, s.Co, s.Cg) * k;
    return vec3(e.x > 0.0 ? e.x : 0.0, e.y > 0.0 ? e.y : 0.0, e.z > 0.0 ? e.z : 0.0);
}

#ifdef TPROBE_ATLAS_TL2
// decode_mode's want_tl2: the tl2 decode on an atlas with the tl2 arrays.
bool tprobe_atlas_want_tl2(uint decode, bool want_sh) {
    return !want_sh && decode == 7u && (tprobe_atlas_word(TPROBE_ATLAS_H_CHANNELS) & TPROBE_ATLAS_CHANNEL_TL2) != 0u;
}
#endif
// The decode a lookup applies and which channels it reads (Atlas::sample_cells).
void tprobe_atlas_mode(TprobeAtlasOptions o, out uint decode, out bool want_sh, out bool want_zonal) {
    uint channels = tprobe_atlas_word(TPROBE_ATLAS_H_CHANNELS);
    decode = o.decode >= 0 && o.decode < TPROBE_ATLAS_DECODE_COUNT ? uint(o.decode) : tprobe_atlas_word(TPROBE_ATLAS_H_DECODE);
#ifdef TPROBE_ATLAS_SH1
    want_sh = o.use_sh1 && (channels & TPROBE_ATLAS_CHANNEL_SH1) != 0u;
#else
    want_sh = false;
#endif
    want_zonal = !want_sh && decode == 6u && (channels & TPROBE_ATLAS_CHANNEL_ZONAL) != 0u;
}

// RGB irradiance (W m^-2) at world position pos for unit normal n, as rt::Atlas::sample: false
// (and black) where no valid probe surrounds the point.
bool tprobe_atlas_sample_blend(vec3 pos, vec3 n, TprobeAtlasOptions o, TprobeAtlasBlend blend, out vec3 rgb) {
    rgb = vec3(0.0);
    uint decode;
    bool want_sh, want_zonal;
    tprobe_atlas_mode(o, decode, want_sh, want_zonal);
    precise float inv_exposure = 1.0 / uintBitsToFloat(tprobe_atlas_word(TPROBE_ATLAS_H_EXPOSURE));
    uint levels = tprobe_atlas_word(TPROBE_ATLAS_H_LEVELS);
    TprobeAtlasSum s = tprobe_atlas_sum(vec3(0.0), 0.0, 0.0, 0.0, 0.0, 0.0);
    s.blend = blend;
#ifdef TPROBE_ATLAS_TL2
    s.want_tl2 = tprobe_atlas_want_tl2(decode, want_sh);
#endif
    float remaining = 1.0;
    for (uint l = 0u; l < levels && l < uint(TPROBE_ATLAS_MAX_LEVELS) && remaining > 0.0; ++l)
        tprobe_atlas_level(l, levels, pos, n, o, inv_exposure, want_sh, want_zonal, remaining, s);
    if (!(s.total > 0.0)) return false;
    rgb = tprobe_atlas_finish(s, remaining, n, decode, want_sh, want_zonal);
    return true;
}
bool tprobe_atlas_sample(vec3 pos, vec3 n, TprobeAtlasOptions o, out vec3 rgb) {
    return tprobe_atlas_sample_blend(pos, n, o, tprobe_atlas_no_blend(), rgb);
}

// SampleOptions::layer_weights as a blend (rt::Atlas::blend_of): false where the weights do not
// fit the file (the count, a weight not finite, or the layers' arrays not declared).
bool tprobe_atlas_layer_blend(float weights[TPROBE_ATLAS_MAX_LAYERS], int count, out TprobeAtlasBlend b) {
    b = tprobe_atlas_no_blend();
    if (count == 0) return true;
#ifndef TPROBE_ATLAS_LAYERS
    return false;
#else
    if (count < 0 || count > TPROBE_ATLAS_MAX_LAYERS || uint(count) != tprobe_atlas_word(TPROBE_ATLAS_H_LAYER_COUNT)) return false;
    b.count = count;
    b.record = (tprobe_atlas_word(TPROBE_ATLAS_H_LAYER_FLAGS) & 1u) != 0u ? 0.0 : 1.0;
    for (int g = 0; g < count; ++g) {
        if (isnan(weights[g]) || isinf(weights[g])) return false;
        precise float w = weights[g] - b.record;
        b.layer[g] = w;
    }
    return true;
#endif
}
bool tprobe_atlas_sample_layered(vec3 pos, vec3 n, TprobeAtlasOptions o, float weights[TPROBE_ATLAS_MAX_LAYERS], int count, out vec3 rgb) {
    rgb = vec3(0.0);
    TprobeAtlasBlend b;
    if (!tprobe_atlas_layer_blend(weights, count, b)) return false;
    return tprobe_atlas_sample_blend(pos, n, o, b, rgb);
}

// The hardware-filtered lookup (the contract at the top: no backface weight, no visibility, the
// finest level with a brick at the cell alone; o.backface_weight, o.visibility and the visibility
// band are ignored). False, and black, where no level has a brick at the point.
// Light array `which` filtered at uvw (the atlas's own texture coordinates), blended as
// tprobe_atlas_light blends a texel: the filter is linear, so this is the filtered blend.
vec4 tprobe_atlas_filtered_light(uint which, vec3 uvw, float inv_exposure, TprobeAtlasBlend b) {
    precise vec4 own = vec4(0.0);
    if (which == 0u) own = textureLod(tprobe_atlas_irradiance0, uvw, 0.0) * inv_exposure;
    if (which == 1u) own = textureLod(tprobe_atlas_irradiance1, uvw, 0.0) * inv_exposure;
#ifdef TPROBE_ATLAS_SH1
    if (which == 2u) own = textureLod(tprobe_atlas_sh0, uvw, 0.0) * inv_exposure;
    if (which == 3u) own = textureLod(tprobe_atlas_sh1, uvw, 0.0) * inv_exposure;
    if (which == 4u) own = textureLod(tprobe_atlas_sh2, uvw, 0.0) * inv_exposure;
#endif
    if (b.count == 0) return own;
    precise vec4 sum = b.record != 0.0 ? own * b.record : vec4(0.0);
#ifdef TPROBE_ATLAS_LAYERS
    // Layer g's slab: z from g / count to (g + 1) / count of the layer texture.
    float slabs = float(textureSize(tprobe_atlas_layer_irradiance0, 0).z) / float(textureSize(tprobe_atlas_irradiance0, 0).z);
    for (int g = 0; g < b.count && g < TPROBE_ATLAS_MAX_LAYERS; ++g) {
        vec3 at = vec3(uvw.xy, (uvw.z + float(g)) / slabs);
        precise vec4 x = vec4(0.0);
        if (which == 0u) x = textureLod(tprobe_atlas_layer_irradiance0, at, 0.0) * inv_exposure;
        if (which == 1u) x = textureLod(tprobe_atlas_layer_irradiance1, at, 0.0) * inv_exposure;
#ifdef TPROBE_ATLAS_SH1
        if (which == 2u) x = textureLod(tprobe_atlas_layer_sh0, at, 0.0) * inv_exposure;
        if (which == 3u) x = textureLod(tprobe_atlas_layer_sh1, at, 0.0) * inv_exposure;
        if (which == 4u) x = textureLod(tprobe_atlas_layer_sh2, at, 0.0) * inv_exposure;
#endif
        precise vec4 y = sum + x * b.layer[g];
        sum = y;
    }
#endif
    return sum;
}

bool tprobe_atlas_sample_filtered_blend(vec3 pos, vec3 n, TprobeAtlasOptions o, TprobeAtlasBlend blend, out vec3 rgb) {
    rgb = vec3(0.0);
    uint decode;
    bool want_sh, want_zonal;
    tprobe_atlas_mode(o, decode, want_sh, want_zonal);
    uint levels = tprobe_atlas_word(TPROBE_ATLAS_H_LEVELS);
    for (uint l = 0u; l < levels && l < uint(TPROBE_ATLAS_MAX_LEVELS); ++l) {
        float h = tprobe_atlas_spacing(l);
        precise vec3 p = pos + n * (o.normal_bias * h);
        precise vec3 g = p / h;
        vec3 f = floor(g);
        if (!(abs(f.x) < 536870912.0 && abs(f.y) < 536870912.0 && abs(f.z) < 536870912.0)) continue; // as the exact path
        ivec3 t0;
        if (!tprobe_atlas_texel_of(l, ivec3(f), t0)) continue;
        // Texel t0's centre is at t0 + 0.5: the filter weighs t0 and t0 + 1 (in the same brick) by g - f.
        vec3 uvw = (vec3(t0) + 0.5 + (g - f)) / vec3(textureSize(tprobe_atlas_irradiance0, 0));
        float inv_exposure = 1.0 / uintBitsToFloat(tprobe_atlas_word(TPROBE_ATLAS_H_EXPOSURE));
        vec4 a = tprobe_atlas_filtered_light(0u, uvw, inv_exposure, blend);
        vec4 b = tprobe_atlas_filtered_light(1u, uvw, inv_exposure, blend);
        TprobeAtlasSum s = tprobe_atlas_sum(a.xyz, a.w, b.x, b.y, b.z, 1.0);
#ifdef TPROBE_ATLAS_TL2
        if (tprobe_atlas_want_tl2(decode, want_sh)) { // integer texels: the 8 corners, blended here (Atlas::sample_filtered)
            s.want_tl2 = true;
            precise vec3 t = g - f;
            for (int c = 0; c < 8; ++c) {
                precise float w = ((c & 1) != 0 ? t.x : 1.0 - t.x) * ((c & 2) != 0 ? t.y : 1.0 - t.y) * ((c & 4) != 0 ? t.z : 1.0 - t.z);
                ivec3 texel = t0 + ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
                float q[27];
                tprobe_atlas_tl2_light(texel, inv_exposure, blend, q);
                for (int i = 0; i < 27; ++i) {
                    precise float x = s.ycc[i] + q[i] * w;
                    s.ycc[i] = x;
                }
            }
            rgb = tprobe_atlas_tl2_irradiance(s.ycc, n);
            return true;
        }
#endif
#ifdef TPROBE_ATLAS_SH1
        if (want_sh) {
            vec4 k0 = tprobe_atlas_filtered_light(2u, uvw, inv_exposure, blend);
            vec4 k1 = tprobe_atlas_filtered_light(3u, uvw, inv_exposure, blend);
            vec4 k2 = tprobe_atlas_filtered_light(4u, uvw, inv_exposure, blend);
            s.sh[0] = k0.xyz, s.sh[1] = vec3(k0.w, k1.xy), s.sh[2] = vec3(k1.zw, k2.x), s.sh[3] = k2.yzw;
        }
#endif
        rgb = tprobe_atlas_finish(s, 0.0, n, decode, want_sh, want_zonal);
        return true;
    }
    return false;
}
bool tprobe_atlas_sample_filtered(vec3 pos, vec3 n, TprobeAtlasOptions o, out vec3 rgb) {
    return tprobe_atlas_sample_filtered_blend(pos, n, o, tprobe_atlas_no_blend(), rgb);
}
vec3 tprobe_atlas_sample_filtered(vec3 pos, vec3 n, TprobeAtlasOptions o) {
    vec3 rgb;
    tprobe_atlas_sample_filtered(pos, n, o, rgb);
    return rgb;
}
bool tprobe_atlas_sample_filtered_layered(vec3 pos, vec3 n, TprobeAtlasOptions o, float weights[TPROBE_ATLAS_MAX_LAYERS], int count,
                                          out vec3 rgb) {
    rgb = vec3(0.0);
    TprobeAtlasBlend b;
    if (!tprobe_atlas_layer_blend(weights, count, b)) return false;
    return tprobe_atlas_sample_filtered_blend(pos, n, o, b, rgb);
}

#endif
