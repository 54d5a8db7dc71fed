// tprobe runtime: the parts of a lookup that the .nvdb runtime (runtime.hpp) and the brick atlas
// (runtime_atlas.hpp) share, so that both apply one rule with the same operations in the same
// order: the sample options, the SSE2 half decoder and corner weights, and the blend of the levels
// with the final decode. Standard C++, tprobe's core headers and SSE2 intrinsics only.
#pragma once

#include "../core/half.hpp"
#include "../core/sh.hpp"
#include "../core/specular.hpp"
#include "../core/tl2.hpp"
#include "../core/tvector.hpp"
#include "../core/visibility.hpp"

#if defined(__SSE2__)
#include <emmintrin.h> // SSE2: part of every x86-64 compiler; other targets take the scalar path
#endif

#include <cmath>
#include <cstddef>
#include <cstdint>

namespace tprobe {
namespace rt {

constexpr int kMaxLayers = 8;       // light-group layers in a file (tprobe::kMaxLightGroups)
constexpr int kLayerNameBytes = 64; // a layer's name: 1-64 of [A-Za-z0-9_-], NUL-padded

// The head of a file's light-group layers, in the .nvdb after the records (runtime.hpp) and at the
// start of the atlas's layer section (runtime_atlas.hpp).
enum LayerTableFlags : std::uint32_t { kLayersComplete = 1u };
struct LayerTable {
    char magic[4];              // "TPLY"
    std::uint32_t layer_count;  // 1..kMaxLayers
    std::uint32_t layer_stride; // bytes per layer: of a layer record (.nvdb), of a layer's texel arrays (atlas)
    // kLayersComplete: the layers hold all of the stored light, and a weighted lookup blends the
    // layers alone. Without it some light is in no stored layer (export --layers kept a subset):
    // that rest, the record (or texel) minus its layers, keeps weight 1.
    std::uint32_t flags;
    char names[kMaxLayers][kLayerNameBytes]; // layer g's name in names[g], zero beyond layer_count
};
static_assert(sizeof(LayerTable) == 16 + kMaxLayers * kLayerNameBytes, "LayerTable layout");

// normal_bias, backface_weight, backface_floor, visibility (visibility.hpp's LookupOptions, the
// same rule `query` applies) and:
struct SampleOptions : LookupOptions {
    int decode = -1;      // -1: the volume's convention; else a tprobe::Decode value
    bool use_sh1 = false; // evaluate SH L1 (linear) instead of the T-vector, if present
    // Decode::tz reads the zonal channel, Decode::tl2 the tl2 bytes and Decode::sh2 the sh2 scalars;
    // on a volume without that part they decode as Decode::hallucinated.
    // Light-group weights for a volume exported with layers (Volume::layer_count()): layer g's
    // light counts layer_weights[g] times, blended before the decode (exact: the decode is the one
    // non-linear step). layer_weight_count 0: the stored lighting. Otherwise it must equal the
    // volume's layer count and every weight be finite, or the lookup answers false and black.
    const float* layer_weights = nullptr;
    int layer_weight_count = 0;
    // The glossy lookups' reconstruction (sample_specular): -1, the most accurate the volume
    // stores (SH L2 from the sh2 scalars, else tl2, else the T-vector + zonal, else the T-vector
    // with ZH3's predicted zonal term; SH L1 linear with use_sh1); else a specular::Method value,
    // which on a volume without its part reconstructs as specular::Method::hallucinated.
    int specular = -1;
};
namespace detail {

// A lookup needs a finite point and a finite, non-zero normal; any other input answers false and
// black, as a point with no probe around does (a zero normal has no side to light).
inline bool lookup_input_ok(const float p[3], const float n[3]) {
    const float nn = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) && nn > 0.0f && std::isfinite(nn);
}
// SampleOptions::layer_weights' contract against a volume with `layers` layers: none given, or
// one finite weight per layer.
inline bool layer_weights_ok(const SampleOptions& o, int layers) {
    if (o.layer_weight_count == 0) return true;
    if (o.layer_weight_count != layers || !o.layer_weights) return false;
    for (int g = 0; g < layers; ++g)
        if (!std::isfinite(o.layer_weights[g])) return false;
    return true;
}

// A layer table's fields: the magic, 1..kMaxLayers layers of `stride` bytes, known flags, and
// layer_count names of [A-Za-z0-9_-], NUL-padded, then empty names.
inline bool layer_table_ok(const LayerTable& t, std::uint32_t stride) {
    if (t.magic[0] != 'T' || t.magic[1] != 'P' || t.magic[2] != 'L' || t.magic[3] != 'Y' || t.layer_count < 1 ||
        t.layer_count > std::uint32_t(kMaxLayers) || t.layer_stride != stride || (t.flags & ~std::uint32_t(kLayersComplete)) != 0)
        return false;
    for (int l = 0; l < kMaxLayers; ++l) {
        const char* name = t.names[l];
        int len = 0;
        while (len < kLayerNameBytes && name[len] != 0) {
            const char c = name[len];
            if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-')) return false;
            ++len;
        }
        for (int k = len; k < kLayerNameBytes; ++k)
            if (name[k] != 0) return false;
        if ((len == 0) != (std::uint32_t(l) >= t.layer_count)) return false;
    }
    return true;
}

// A file's layer weights as a blend: the record (or texel) by `record`, layer g by layer[g]. A
// complete set of layers is the stored light: the layers alone, each by its weight. A subset leaves
// a rest (the record minus the layers) at weight 1: record + sum (w_g - 1) layer_g.
struct LayerBlend {
    float record = 1.0f;
    float layer[kMaxLayers] = {};
};
inline LayerBlend layer_blend(const SampleOptions& o, int layers, bool complete) {
    LayerBlend b;
    b.record = complete ? 0.0f : 1.0f;
    for (int g = 0; g < layers; ++g)
        b.layer[g] = o.layer_weights[g] - b.record;
    return b;
}

// What a lookup reads and decodes: SH L1 where asked for and stored; else the T-vector with
// o.decode (the volume's own when -1 or out of range), and the zonal channel, the tl2 bytes or
// the sh2 scalars where that decode is tz, tl2 or sh2 and the volume stores them.
struct DecodeMode {
    bool want_sh;
    Decode decode;
    bool want_zonal;
    bool want_tl2 = false; // Decode::tl2 on a file with the tl2 bytes: the 27 coefficients are blended
    bool want_sh2 = false; // Decode::sh2 on a file with the sh2 scalars: likewise
};
inline DecodeMode decode_mode(const SampleOptions& o, bool has_sh1, bool has_zonal, std::uint32_t own_decode, bool has_tl2 = false,
                              bool has_sh2 = false) {
    const bool want_sh = o.use_sh1 && has_sh1;
    const Decode decode = Decode(o.decode >= 0 && o.decode < kDecodeCount ? o.decode : int(own_decode));
    return {want_sh, decode, !want_sh && decode == Decode::tz && has_zonal, !want_sh && decode == Decode::tl2 && has_tl2,
            !want_sh && decode == Decode::sh2 && has_sh2};
}

#if defined(__SSE2__)
// Four halves to floats, times `scale`: half_bits_to_float's rescale by 2^112 on 4 lanes (exact
// for normals and subnormals; Inf/NaN keep the all-ones exponent), bit-identical to it (tested).
// `packed` holds the 4 halves in its low 64 bits.
inline __m128 half4_to_m128(__m128i packed, float scale) {
    const __m128i h = _mm_unpacklo_epi16(packed, _mm_setzero_si128());
    const __m128i em = _mm_slli_epi32(_mm_and_si128(h, _mm_set1_epi32(0x7fff)), 13);
    __m128 f = _mm_mul_ps(_mm_castsi128_ps(em), _mm_set1_ps(5.192296858534828e33f)); // 2^112
    const __m128i special = _mm_cmpeq_epi32(_mm_and_si128(h, _mm_set1_epi32(0x7c00)), _mm_set1_epi32(0x7c00));
    const __m128i infnan = _mm_or_si128(em, _mm_set1_epi32(0x7f800000));
    __m128i bits = _mm_or_si128(_mm_and_si128(special, infnan), _mm_andnot_si128(special, _mm_castps_si128(f)));
    bits = _mm_or_si128(bits, _mm_slli_epi32(_mm_and_si128(h, _mm_set1_epi32(0x8000)), 16));
    return _mm_mul_ps(_mm_castsi128_ps(bits), _mm_set1_ps(scale));
}
inline void half4_to_float_sse(__m128i packed, float scale, float* out) {
    _mm_storeu_ps(out, half4_to_m128(packed, scale));
}
inline void half4_to_float_sse(const std::uint16_t* in, float scale, float* out) {
    half4_to_float_sse(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(in)), scale, out);
}

// corner_weights' backface factor on 4 (probe q, lookup) pairs: w times ((dot(dir, n) + 1)/2)^2 +
// floor (dir from the biased point p towards q; 1 where q = p), times 1e-6 where q is behind the
// surface's tangent plane (`behind` returns those lanes), the same operations in the same order.
inline __m128 backface4(__m128 w, const __m128 q[3], const __m128 p[3], const __m128 surface[3], const __m128 n[3], float backface_floor,
                        __m128& behind) {
    const __m128 one = _mm_set1_ps(1.0f), zero = _mm_setzero_ps();
    auto pick = [](__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); };
    auto dot_n = [&](const __m128 d[3]) {
        return _mm_add_ps(_mm_add_ps(_mm_mul_ps(d[0], n[0]), _mm_mul_ps(d[1], n[1])), _mm_mul_ps(d[2], n[2]));
    };
    const __m128 to[3] = {_mm_sub_ps(q[0], p[0]), _mm_sub_ps(q[1], p[1]), _mm_sub_ps(q[2], p[2])};
    const __m128 d2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(to[0], to[0]), _mm_mul_ps(to[1], to[1])), _mm_mul_ps(to[2], to[2]));
    const __m128 pos = _mm_cmpgt_ps(d2, zero);
    // Lanes with d2 = 0 divide by 1 instead (their result is replaced by 1).
    const __m128 root = _mm_sqrt_ps(pick(pos, d2, one));
    const __m128 c01 = pick(pos, _mm_mul_ps(_mm_add_ps(_mm_div_ps(dot_n(to), root), one), _mm_set1_ps(0.5f)), one);
    const __m128 lowest = _mm_set1_ps(0.0001f);
    const __m128 cw = pick(_mm_cmpgt_ps(c01, lowest), c01, lowest);
    w = _mm_mul_ps(w, _mm_add_ps(_mm_mul_ps(cw, cw), _mm_set1_ps(backface_floor)));
    const __m128 from_surface[3] = {_mm_sub_ps(q[0], surface[0]), _mm_sub_ps(q[1], surface[1]), _mm_sub_ps(q[2], surface[2])};
    behind = _mm_cmplt_ps(dot_n(from_surface), zero);
    return _mm_mul_ps(w, pick(behind, _mm_set1_ps(1e-6f), one));
}

// visibility.hpp's corner_weights on 4 corners at a time, the same operations in the same order
// (sqrt and division are correctly rounded either way), so both give identical bits (tested); it
// exists because std::sqrt keeps errno semantics without -ffast-math and stays scalar.
inline void corner_weights_sse(const std::int32_t base[3], float h, const Vec3f& p, const Vec3f& surface, const Vec3f& n, float tx,
                               float ty, float tz, const SampleOptions& o, float w[8], std::uint8_t& cut) {
    cut = 0;
    const __m128 one = _mm_set1_ps(1.0f);
    const __m128 dxm = _mm_castsi128_ps(_mm_setr_epi32(0, -1, 0, -1)), dym = _mm_castsi128_ps(_mm_setr_epi32(0, 0, -1, -1));
    auto pick = [](__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); };
    const __m128 vtx = _mm_set1_ps(tx), vty = _mm_set1_ps(ty);
    const __m128 wx = pick(dxm, vtx, _mm_sub_ps(one, vtx)), wy = pick(dym, vty, _mm_sub_ps(one, vty));
    const __m128 wxy = _mm_mul_ps(wx, wy);
    const __m128i ix = _mm_add_epi32(_mm_set1_epi32(base[0]), _mm_setr_epi32(0, 1, 0, 1));
    const __m128i iy = _mm_add_epi32(_mm_set1_epi32(base[1]), _mm_setr_epi32(0, 0, 1, 1));
    const __m128 vh = _mm_set1_ps(h);
    const __m128 px = _mm_mul_ps(_mm_cvtepi32_ps(ix), vh), py = _mm_mul_ps(_mm_cvtepi32_ps(iy), vh);
    const __m128 vp[3] = {_mm_set1_ps(p.x), _mm_set1_ps(p.y), _mm_set1_ps(p.z)};
    const __m128 vs[3] = {_mm_set1_ps(surface.x), _mm_set1_ps(surface.y), _mm_set1_ps(surface.z)};
    const __m128 vn[3] = {_mm_set1_ps(n.x), _mm_set1_ps(n.y), _mm_set1_ps(n.z)};
    for (int half = 0; half < 2; ++half) {
        __m128 wc = _mm_mul_ps(wxy, _mm_set1_ps(half ? tz : 1 - tz));
        if (o.backface_weight) {
            const __m128 q[3] = {px, py, _mm_set1_ps(float(base[2] + half) * h)};
            __m128 behind;
            wc = backface4(wc, q, vp, vs, vn, o.backface_floor, behind);
            cut = std::uint8_t(cut | _mm_movemask_ps(behind) << (4 * half));
        }
        _mm_storeu_ps(w + 4 * half, wc);
    }
}

// irradiance_rgb(Decode::tz, t, Z, n) (tvector.hpp) on 4 lanes, SoA, with decode_ratio's and
// zonal_ratio's operations in their order: the roots of g become masks and sorted selects, the
// intervals g is negative on add +0 where they do not exist (an identity: the sum starts at +0 and
// never becomes -0), and sqrt and division are correctly rounded either way, so the bits are the
// same (tested). Returns the mask of lanes it leaves to the scalar decode: |v / Y| > 1 or NaN,
// which decode_ratio rescales first.
inline int irradiance_tz4(const __m128 v[3], __m128 Y, __m128 Co, __m128 Cg, __m128 Z, const __m128 n[3], __m128 rgb[3]) {
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f), half = _mm_set1_ps(0.5f);
    auto pick = [](__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); };
    const __m128 lit = _mm_and_ps(_mm_cmpgt_ps(Y, zero), _mm_cmple_ps(Y, _mm_set1_ps(3.402823466e38f))); // Y > 0, finite
    const __m128 y = pick(lit, Y, one);
    const __m128 ux = _mm_div_ps(v[0], y), uy = _mm_div_ps(v[1], y), uz = _mm_div_ps(v[2], y), z = _mm_div_ps(Z, y);
    const __m128 r = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(ux, ux), _mm_mul_ps(uy, uy)), _mm_mul_ps(uz, uz)));
    const int rare = _mm_movemask_ps(_mm_andnot_ps(_mm_cmple_ps(r, one), lit));
    const __m128 uN = _mm_add_ps(_mm_add_ps(_mm_mul_ps(ux, n[0]), _mm_mul_ps(uy, n[1])), _mm_mul_ps(uz, n[2]));
    const __m128 directional = _mm_cmpgt_ps(r, zero);
    const __m128 t = _mm_div_ps(uN, pick(directional, r, one));
    // zonal_clamp, then g = A x^2 + B x + C and its antiderivative G.
    const __m128 lo = _mm_mul_ps(half, _mm_sub_ps(_mm_mul_ps(_mm_mul_ps(_mm_set1_ps(3.0f), r), r), one));
    const __m128 zc = pick(_mm_cmplt_ps(z, lo), lo, pick(_mm_cmpgt_ps(z, one), one, z));
    const __m128 A = _mm_mul_ps(_mm_set1_ps(float(15.0 / 32.0)), zc), B = _mm_mul_ps(half, r);
    const __m128 C = _mm_sub_ps(_mm_set1_ps(0.25f), _mm_mul_ps(_mm_set1_ps(float(5.0 / 32.0)), zc));
    auto g = [&](__m128 x) { return _mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(A, x), B), x), C); };
    const __m128 A3 = _mm_mul_ps(A, _mm_set1_ps(float(1.0 / 3.0))), B2 = _mm_mul_ps(B, half);
    auto G = [&](__m128 x) { return _mm_mul_ps(_mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(A3, x), B2), x), C), x); };
    const __m128 disc = _mm_sub_ps(_mm_mul_ps(B, B), _mm_mul_ps(_mm_mul_ps(_mm_set1_ps(4.0f), A), C));
    const __m128 real = _mm_cmpgt_ps(disc, zero);
    const __m128 q = _mm_mul_ps(_mm_set1_ps(-0.5f), _mm_add_ps(B, _mm_sqrt_ps(_mm_and_ps(real, disc))));
    const __m128 minus1 = _mm_set1_ps(-1.0f);
    auto inside = [&](__m128 x) { return _mm_and_ps(_mm_cmpgt_ps(x, minus1), _mm_cmplt_ps(x, one)); };
    const __m128 x1 = _mm_div_ps(q, pick(_mm_cmpneq_ps(A, zero), A, one)), x2 = _mm_div_ps(C, pick(_mm_cmpneq_ps(q, zero), q, one));
    const __m128 m1 = _mm_and_ps(_mm_and_ps(real, _mm_cmpneq_ps(A, zero)), inside(x1));
    const __m128 m2 = _mm_and_ps(_mm_and_ps(real, _mm_cmpneq_ps(q, zero)), inside(x2));
    const __m128 both = _mm_and_ps(m1, m2), swap = _mm_cmpgt_ps(x1, x2);
    const __m128 c1 = pick(both, pick(swap, x2, x1), pick(m1, x1, pick(m2, x2, one)));
    const __m128 c2 = pick(both, pick(swap, x1, x2), one);
    // The integral of min(g, 0) over [-1, 1], interval by interval in zonal_ratio's order.
    auto below = [&](__m128 a, __m128 b, __m128 exists) {
        const __m128 neg = _mm_and_ps(exists, _mm_cmplt_ps(g(_mm_mul_ps(half, _mm_add_ps(a, b))), zero));
        return _mm_and_ps(neg, _mm_sub_ps(G(b), G(a)));
    };
    __m128 negative = _mm_add_ps(zero, below(minus1, c1, _mm_castsi128_ps(_mm_set1_epi32(-1))));
    negative = _mm_add_ps(negative, below(c1, c2, _mm_or_ps(m1, m2)));
    negative = _mm_add_ps(negative, below(c2, one, both));
    const __m128 e = g(t);
    const __m128 renormalised = _mm_mul_ps(e, _mm_div_ps(half, _mm_sub_ps(half, negative)));
    const __m128 ratio = _mm_and_ps(_mm_cmpgt_ps(e, zero), pick(_mm_cmplt_ps(negative, zero), renormalised, e));
    const __m128 k = pick(directional, ratio, _mm_set1_ps(0.25f));
    // ycocg_to_rgb, times the ratio, each channel clamped at 0.
    const __m128 tt = _mm_sub_ps(Y, _mm_mul_ps(Cg, half));
    const __m128 Gc = _mm_add_ps(Cg, tt), Bc = _mm_sub_ps(tt, _mm_mul_ps(Co, half)), Rc = _mm_add_ps(Bc, Co);
    const __m128 c[3] = {_mm_mul_ps(Rc, k), _mm_mul_ps(Gc, k), _mm_mul_ps(Bc, k)};
    for (int a = 0; a < 3; ++a)
        rgb[a] = _mm_and_ps(lit, _mm_and_ps(_mm_cmpgt_ps(c[a], zero), c[a]));
    return rare;
}
#endif

// A probe's visibility data decoded for lookups: per palette slot (g = 1/e, m.x, m.y, m.z) as
// occlusion_ratio decodes them (slot 5: zeros, for "no plane", which contributes 0 there too) and
// each direction's slot. The atlas decodes its shared entries once at load.
struct alignas(16) DecodedVisibility {
    float plane[kPalettePlanes + 1][4];
    std::uint8_t slot[kFreeDirections];
    std::uint8_t reserved[6];
};
static_assert(sizeof(DecodedVisibility) == 128, "two cache lines");
inline DecodedVisibility decode_visibility(const std::uint8_t data[kVisibilityDataBytes]) {
    DecodedVisibility d{};
    for (int q = 0; q < kPalettePlanes; ++q) {
        const Vec3f m = decode_octahedral(data[kPaletteNormals + 2 * q], data[kPaletteNormals + 2 * q + 1]);
        d.plane[q][0] = kPlaneInverse.g[data[q]], d.plane[q][1] = m.x, d.plane[q][2] = m.y, d.plane[q][3] = m.z;
    }
    for (int b = 0; b < kFreeDirections; ++b) {
        const int q = plane_index(data, b);
        d.slot[b] = std::uint8_t(q < kPalettePlanes ? q : kPalettePlanes);
    }
    return d;
}

// occlusion_ratio's cone of an offset d, as direction indices (face, edge, corner), from 6 bits:
// the signs of d (bits 0-2: x, y, z < 0) and the comparisons of its absolute components (bit 3:
// |x| >= |y|, bit 4: |x| >= |z|, bit 5: |y| >= |z|). The same integer steps as occlusion_ratio,
// tabulated at compile time.
struct ConeTable {
    std::uint8_t dir[64][3];
    constexpr ConeTable() : dir{} {
        for (int code = 0; code < 64; ++code) {
            const int sx = 1 - 2 * (code & 1), sy = 1 - 2 * (code >> 1 & 1), sz = 1 - 2 * (code >> 2 & 1);
            const int x_ge_y = code >> 3 & 1, x_ge_z = code >> 4 & 1, y_ge_z = code >> 5 & 1;
            const int bx = x_ge_y & x_ge_z, by = (1 - bx) & y_ge_z;
            const int big = bx + 3 * by + 9 * (1 - bx - by);
            const int lz = x_ge_z & y_ge_z & int(big != 9), ly = (1 - lz) & x_ge_y & int(big != 3);
            const int least = 9 * lz + 3 * ly + (1 - lz - ly);
            const int sign_big = big == 1 ? sx : big == 3 ? sy : sz, sign_least = least == 1 ? sx : least == 3 ? sy : sz;
            const int corner = 13 + sz * 9 + sy * 3 + sx, face = 13 + sign_big * big, edge = corner - sign_least * least;
            const int lin[3] = {face, edge, corner};
            for (int k = 0; k < 3; ++k)
                dir[code][k] = std::uint8_t(lin[k] - (lin[k] > 13));
        }
    }
};
inline constexpr ConeTable kConeTable{};

#if defined(__SSE2__)
// occlusion_ratio (visibility.hpp) of 4 offsets at once, the same operations in the same order
// (min/max select as its ternaries do), so the bits are the same (tested). d: 4 offsets
// (spacings), SoA; plane(lane, b) -> (g, m.x, m.y, m.z) of that lane's probe's plane along
// direction b (0 for no plane), asked only for the first `lanes` lanes (the others test no plane).
template <typename Plane> inline __m128 occlusion_ratio4(__m128 dx, __m128 dy, __m128 dz, int lanes, Plane&& plane) {
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    const __m128 sign = _mm_set1_ps(-0.0f);
    const __m128 ax = _mm_andnot_ps(sign, dx), ay = _mm_andnot_ps(sign, dy), az = _mm_andnot_ps(sign, dz);
    // occlusion_ratio's c1 >= c2 >= c3: _mm_max_ps(a, b) is a > b ? a : b, _mm_min_ps(a, b) a < b ? a : b.
    const __m128 hi_xy = _mm_max_ps(ay, ax), lo_xy = _mm_min_ps(ax, ay);
    const __m128 c1 = _mm_max_ps(az, hi_xy), c3 = _mm_min_ps(lo_xy, az);
    const __m128 mid = _mm_min_ps(hi_xy, az), c2 = _mm_max_ps(lo_xy, mid);
    // Each lane's 6-bit cone code (ConeTable), from the comparison masks.
    const __m128i bit = _mm_or_si128(_mm_or_si128(_mm_and_si128(_mm_castps_si128(_mm_cmplt_ps(dx, zero)), _mm_set1_epi32(1)),
                                                  _mm_and_si128(_mm_castps_si128(_mm_cmplt_ps(dy, zero)), _mm_set1_epi32(2))),
                                     _mm_or_si128(_mm_or_si128(_mm_and_si128(_mm_castps_si128(_mm_cmplt_ps(dz, zero)), _mm_set1_epi32(4)),
                                                               _mm_and_si128(_mm_castps_si128(_mm_cmpge_ps(ax, ay)), _mm_set1_epi32(8))),
                                                  _mm_or_si128(_mm_and_si128(_mm_castps_si128(_mm_cmpge_ps(ax, az)), _mm_set1_epi32(16)),
                                                               _mm_and_si128(_mm_castps_si128(_mm_cmpge_ps(ay, az)), _mm_set1_epi32(32)))));
    alignas(16) std::int32_t code[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(code), bit);
    const __m128 band = _mm_mul_ps(_mm_set1_ps(kPlaneFade), c1);
    const __m128 c1pos = _mm_cmpgt_ps(c1, zero);
    const __m128 inv_band = _mm_and_ps(c1pos, _mm_div_ps(one, _mm_or_ps(_mm_and_ps(c1pos, band), _mm_andnot_ps(c1pos, one))));
    const __m128 b[3] = {_mm_sub_ps(c1, c2), _mm_sub_ps(c2, c3), c3};
    const std::uint8_t* cone[4] = {kConeTable.dir[code[0]], kConeTable.dir[code[1]], kConeTable.dir[code[2]], kConeTable.dir[code[3]]};
    __m128 rho = zero;
    for (int k = 0; k < 3; ++k) {
        __m128 g = plane(0, cone[0][k]), mx = zero, my = zero, mz = zero;
        if (lanes > 1) mx = plane(1, cone[1][k]);
        if (lanes > 2) my = plane(2, cone[2][k]);
        if (lanes > 3) mz = plane(3, cone[3][k]);
        _MM_TRANSPOSE4_PS(g, mx, my, mz); // rows were lanes: now g, m.x, m.y, m.z across the lanes
        const __m128 fade = _mm_min_ps(_mm_mul_ps(b[k], inv_band), one);
        const __m128 dot = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, mx), _mm_mul_ps(dy, my)), _mm_mul_ps(dz, mz));
        const __m128 rk = _mm_mul_ps(_mm_mul_ps(g, fade), dot);
        rho = _mm_max_ps(rk, rho);
    }
    return rho;
}
// visibility_weight of 4 probes at once on occlusion_ratio4 (sqrt and division are correctly
// rounded either way), so the bits are the same (tested).
template <typename Plane>
inline __m128 visibility_weight4(__m128 dx, __m128 dy, __m128 dz, int lanes, float start, float end, Plane&& plane) {
    const __m128 one = _mm_set1_ps(1.0f);
    const __m128 rho = occlusion_ratio4(dx, dy, dz, lanes, plane);
    // visibility_weight: 1 unless rho > 1 and the gap beyond the surface exceeds `start`.
    const __m128 behind = _mm_cmpgt_ps(rho, one);
    const __m128 len = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)));
    const __m128 safe_rho = _mm_or_ps(_mm_and_ps(behind, rho), _mm_andnot_ps(behind, one));
    const __m128 gap = _mm_sub_ps(len, _mm_div_ps(len, safe_rho));
    const __m128 x = _mm_div_ps(_mm_sub_ps(gap, _mm_set1_ps(start)), _mm_set1_ps(end - start));
    const __m128 smooth = _mm_sub_ps(one, _mm_mul_ps(_mm_mul_ps(x, x), _mm_sub_ps(_mm_set1_ps(3.0f), _mm_mul_ps(_mm_set1_ps(2.0f), x))));
    const __m128 hidden = _mm_and_ps(behind, _mm_cmpgt_ps(gap, _mm_set1_ps(start))); // !(gap <= start)
    const __m128 gone = _mm_and_ps(hidden, _mm_cmpge_ps(gap, _mm_set1_ps(end)));
    const __m128 w = _mm_or_ps(_mm_and_ps(hidden, smooth), _mm_andnot_ps(hidden, one));
    return _mm_andnot_ps(gone, w);
}
#endif

#if defined(__SSE2__)
// surface_evidence_at (visibility.hpp) of 4 offsets at once, rho from occlusion_ratio4: the same
// operations in the same order, so the same bits.
template <typename Plane> inline __m128 surface_evidence4(__m128 dx, __m128 dy, __m128 dz, int lanes, Plane&& plane) {
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    const __m128 rho = occlusion_ratio4(dx, dy, dz, lanes, plane);
    const __m128 seen = _mm_cmpgt_ps(rho, zero);
    const __m128 len = _mm_sqrt_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz)));
    const __m128 safe_rho = _mm_or_ps(_mm_and_ps(seen, rho), _mm_andnot_ps(seen, one));
    const __m128 gap = _mm_andnot_ps(_mm_set1_ps(-0.0f), _mm_sub_ps(len, _mm_div_ps(len, safe_rho)));
    const __m128 ramp = _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(kSurfaceFar), gap), _mm_set1_ps(1.0f / (kSurfaceFar - kSurfaceNear)));
    const __m128 near = _mm_cmple_ps(gap, _mm_set1_ps(kSurfaceNear)), far = _mm_cmpge_ps(gap, _mm_set1_ps(kSurfaceFar));
    const __m128 e = _mm_or_ps(_mm_and_ps(near, one), _mm_andnot_ps(near, _mm_andnot_ps(far, ramp)));
    return _mm_and_ps(seen, e);
}
#endif
// visibility.hpp's surface_presence on a cell whose corners' planes `source` gives (VisibilityTest's
// Source), 4 corners at a time where SSE2 is there; corners whose octant towards the point is clear
// give 0 without a test, as corner_surface_evidence does.
template <typename Source>
inline float surface_presence_lanes(const Source& source, const Vec3f& surface, float h, float tx, float ty, float tz,
                                    const ProbeView corner[8], const bool present[8]) {
#if defined(__SSE2__)
    const float inv_h = 1.0f / h;
    float e[8];
    int pending[8], np = 0;
    Vec3f d[8];
    for (int c = 0; c < 8; ++c) {
        e[c] = 0.0f;
        if (!present[c]) continue;
        d[c] = (surface - corner[c].position) * inv_h;
        if (!(corner[c].clear >> octant_of(d[c].x, d[c].y, d[c].z) & 1u)) pending[np++] = c;
    }
    for (int i = 0; i < np; i += 4) {
        const int lanes = np - i < 4 ? np - i : 4;
        alignas(16) float x[4], y[4], z[4];
        decltype(source.lane(corner[0])) lane[4];
        for (int l = 0; l < 4; ++l) {
            const int c = pending[i + (l < lanes ? l : 0)];
            x[l] = d[c].x, y[l] = d[c].y, z[l] = d[c].z, lane[l] = source.lane(corner[c]);
        }
        alignas(16) float w[4];
        _mm_store_ps(w, surface_evidence4(_mm_load_ps(x), _mm_load_ps(y), _mm_load_ps(z), lanes,
                                          [&](int l, int b) { return source.plane(lane[l], b); }));
        for (int l = 0; l < lanes; ++l)
            e[pending[i + l]] = w[l];
    }
    return surface_presence_of(tx, ty, tz, e, present);
#else
    (void)source;
    return surface_presence(surface, h, tx, ty, tz, corner, present);
#endif
}

// visibility.hpp's ScalarVisibilityTest, 4 probes at a time where SSE2 is there. Source gives a
// probe's planes: lane(view) -> a handle to its data, plane(handle, b) -> (g, m.x, m.y, m.z) as an
// __m128, its plane along direction b.
template <typename Source> struct VisibilityTest {
    Source source;
    void operator()(const ProbeView* const views[], const Vec3f d[], int count, const LookupOptions& o, float vis[]) const {
#if defined(__SSE2__)
        // Probes whose octant towards the point is clear see it without a test; the rest go 4 at a time.
        int pending[27], np = 0;
        for (int k = 0; k < count; ++k) {
            if (views[k]->clear >> octant_of(d[k].x, d[k].y, d[k].z) & 1u)
                vis[k] = 1.0f;
            else
                pending[np++] = k;
        }
        for (int i = 0; i < np; i += 4) {
            const int lanes = np - i < 4 ? np - i : 4;
            alignas(16) float x[4], y[4], z[4];
            decltype(source.lane(*views[0])) lane[4];
            for (int l = 0; l < 4; ++l) {
                const int k = pending[i + (l < lanes ? l : 0)];
                x[l] = d[k].x, y[l] = d[k].y, z[l] = d[k].z, lane[l] = source.lane(*views[k]);
            }
            alignas(16) float w[4];
            _mm_store_ps(w, visibility_weight4(_mm_load_ps(x), _mm_load_ps(y), _mm_load_ps(z), lanes, o.visibility_start, o.visibility_end,
                                               [&](int l, int b) { return source.plane(lane[l], b); }));
            for (int l = 0; l < lanes; ++l)
                vis[pending[i + l]] = w[l];
        }
#else
        ScalarVisibilityTest{}(views, d, count, o, vis);
#endif
    }
};
#if defined(__SSE2__)
// The planes of a table of decoded entries, `stride` bytes apart in the table at `base` that the
// views' data point into.
struct PlanesFromTable {
    const std::uint8_t* base;
    std::size_t stride;
    const DecodedVisibility* decoded;
    const DecodedVisibility* lane(const ProbeView& v) const { return decoded + std::size_t(v.free - base) / stride; }
    __m128 plane(const DecodedVisibility* d, int b) const { return _mm_load_ps(d->plane[d->slot[b]]); }
};
#endif

// The corner weights of visibility.hpp's corner_weights, 4 corners at a time where SSE2 is there.
inline void lookup_corner_weights(const std::int32_t base[3], float h, const Vec3f& p, const Vec3f& surface, const Vec3f& n, float tx,
                                  float ty, float tz, const SampleOptions& o, float wc[8], std::uint8_t& cut) {
#if defined(__SSE2__)
    corner_weights_sse(base, h, p, surface, n, tx, ty, tz, o, wc, cut);
#else
    corner_weights(base, h, p, surface, n, tx, ty, tz, o, wc, cut);
#endif
}
// The levels' blend of one lookup (finest level first; each takes its share of what the finer ones
// left, the coarsest all that remains: visibility.hpp, level_share). level(L, lw) -> float: level
// L's presence at the point (0: no answer) and its weights; add(L, id, w) -> bool: adds probe `id`
// of level L's weights with weight w (false: not a probe to blend, a case the level's views
// exclude). Returns the total weight added; `remaining` is what the coarsest level left (> 0 only
// outside the probe bounds).
template <typename Level, typename Add> inline float blend_weights(int levels, Level&& level, Add&& add, float& remaining) {
    remaining = 1.0f;
    float total = 0.0f;
    for (int l = 0; l < levels && remaining > 0; ++l) {
        LookupWeights lw;
        const float presence = level(l, lw);
        if (!(presence > 0)) continue;
        const float share = l == levels - 1 ? remaining : remaining * level_share(presence);
        remaining -= share;
        for (int k = 0; k < lw.count; ++k) {
            const float w = lw.w[k] * share;
            if (add(l, lw.id[k], w)) total += w;
        }
    }
    return total;
}
// The end of a blend of total weight `total` (> 0): renormalised where the coarsest level left
// `remaining` > 0 (outside the probe bounds), then decoded: SH L1 (linear), T-vector + zonal, or
// the T-vector alone.
// A blend renormalised by its total weight where the coarsest level left `remaining` > 0.
inline void renormalise_blend(TVectorf& t, float& zonal, SHL1RGB<float>& sh, float total, float remaining) {
    if (!(remaining > 0)) return;
    const float inv = 1.0f / total;
    TVectorf u{};
    accumulate(u, t, inv);
    t = u;
    zonal *= inv;
    for (int c = 0; c < 4; ++c)
        sh.c[c] = sh.c[c] * inv;
}
inline void finish_blend(TVectorf t, float zonal, SHL1RGB<float> sh, float total, float remaining, const Vec3f& n, Decode decode,
                         bool want_sh, bool want_zonal, float rgb[3]) {
    renormalise_blend(t, zonal, sh, total, remaining);
    Vec3f e;
    if (want_sh)
        e = sh_irradiance_linear(sh, n);
    else if (want_zonal)
        e = irradiance_rgb(decode, t, zonal, n);
    else
        e = irradiance_rgb(decode, t, n);
    rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
}
#if defined(__SSE2__)
// finish_blend on a blend held in registers: (v, Y), (Co, Cg, Z, 0) and the SH's 12 floats.
inline void finish_blend_sse(const __m128 acc[5], float total, float remaining, const Vec3f& n, Decode decode, bool want_sh,
                             bool want_zonal, float rgb[3]) {
    alignas(16) float fa[4], fb[4], fs[12];
    _mm_store_ps(fa, acc[0]), _mm_store_ps(fb, acc[1]), _mm_store_ps(fs, acc[2]), _mm_store_ps(fs + 4, acc[3]),
        _mm_store_ps(fs + 8, acc[4]);
    SHL1RGB<float> sh;
    for (int c = 0; c < 4; ++c)
        sh.c[c] = Vec3f{fs[3 * c], fs[3 * c + 1], fs[3 * c + 2]};
    finish_blend(TVectorf{{fa[0], fa[1], fa[2]}, fa[3], fb[0], fb[1]}, fb[2], sh, total, remaining, n, decode, want_sh, want_zonal, rgb);
}
#endif
// The blend of the probes' T-vectors, zonal scalars and SH L1 with blend_weights' weights:
// read(L, id, t, sh, zonal) -> bool reads probe `id` of level L (sh, zonal null when not wanted).
// False where no probe was blended; else the sums, renormalised where the coarsest level left
// `remaining` > 0 (outside the probe bounds), as finish_blend does.
template <typename Level, typename Read>
inline bool blend_records(int levels, bool want_sh, bool want_zonal, Level&& level, Read&& read, TVectorf& t, float& zonal,
                          SHL1RGB<float>& sh, float& total, float& remaining) {
    t = TVectorf{};
    zonal = 0;
    sh = SHL1RGB<float>{};
    total = blend_weights(
        levels, level,
        [&](int l, std::uint32_t id, float w) {
            TVectorf pt;
            SHL1RGB<float> ps;
            float pz = 0;
            if (!read(l, id, pt, want_sh ? &ps : nullptr, want_zonal ? &pz : nullptr)) return false;
            accumulate(t, pt, w);
            zonal += pz * w;
            if (want_sh)
                for (int c = 0; c < 4; ++c)
                    sh.c[c] += ps.c[c] * w;
            return true;
        },
        remaining);
    return total > 0;
}
// blend_records decoded by finish_blend. `want_sh` and `want_zonal` must only be set where the
// data has them.
// blend_records, then finish(t, zonal, sh, total, remaining) on what it blended: the irradiance
// lookup and the glossy one differ only in that last step.
template <typename Level, typename Read, typename Finish>
inline bool blend_records_then(int levels, bool want_sh, bool want_zonal, Level&& level, Read&& read, Finish&& finish) {
    TVectorf t;
    float zonal, total, remaining;
    SHL1RGB<float> sh;
    if (!blend_records(levels, want_sh, want_zonal, level, read, t, zonal, sh, total, remaining)) return false;
    finish(t, zonal, sh, total, remaining);
    return true;
}
template <typename Level, typename Read>
inline bool blend_levels(int levels, const Vec3f& n, Decode decode, bool want_sh, bool want_zonal, Level&& level, Read&& read,
                         float rgb[3]) {
    return blend_records_then(levels, want_sh, want_zonal, level, read,
                              [&](const TVectorf& t, float zonal, const SHL1RGB<float>& sh, float total, float remaining) {
                                  finish_blend(t, zonal, sh, total, remaining, n, decode, want_sh, want_zonal, rgb);
                              });
}

// A glossy lookup's arguments: a finite, non-zero view; a finite roughness and F0, which are
// clamped to [0, 1].
inline bool specular_input_ok(const float view[3], float roughness, const float f0[3]) {
    const float vv = view[0] * view[0] + view[1] * view[1] + view[2] * view[2];
    return vv > 0.0f && std::isfinite(vv) && std::isfinite(roughness) && std::isfinite(f0[0]) && std::isfinite(f0[1]) &&
           std::isfinite(f0[2]);
}
inline float clamp01(float x) {
    return x < 0.0f ? 0.0f : (x > 1.0f ? 1.0f : x);
}
// Which reconstruction a glossy lookup applies (SampleOptions::specular).
inline specular::Method specular_method(const SampleOptions& o, bool has_sh1, bool has_zonal, bool has_tl2, bool has_sh2) {
    using specular::Method;
    if (o.specular < 0 || o.specular >= specular::kMethodCount) {
        if (o.use_sh1 && has_sh1) return Method::sh1_linear;
        return has_sh2 ? Method::sh2 : has_tl2 ? Method::tl2 : has_zonal ? Method::tz : Method::hallucinated;
    }
    const Method m = Method(o.specular);
    const bool stored = (m == Method::tz || m == Method::tz_split)               ? has_zonal
                        : m == Method::tl2                                       ? has_tl2
                        : m == Method::sh2                                       ? has_sh2
                        : (m == Method::sh1_dominant || m == Method::sh1_linear) ? has_sh1
                                                                                 : true;
    return stored ? m : Method::hallucinated;
}
// The glossy reconstruction of a blend_records() result (renormalised as finish_blend does) by a
// method that reads the T-vector, its zonal scalar or SH L1.
inline void shade_specular_records(specular::Method m, TVectorf t, float zonal, SHL1RGB<float> sh, float total, float remaining,
                                   const Vec3f& n, const Vec3f& wo, const specular::Lobe& lobe, float rgb[3]) {
    using specular::Method;
    renormalise_blend(t, zonal, sh, total, remaining);
    Vec3f e;
    if (m == Method::tvector)
        e = specular::shade_tvector(t, n, wo, lobe);
    else if (m == Method::tvector_linear)
        e = specular::shade_tvector_linear(t, nullptr, n, wo, lobe);
    else if (m == Method::sh1_dominant)
        e = specular::shade_sh1_dominant(sh, n, wo, lobe);
    else if (m == Method::sh1_linear)
        e = specular::shade_sh_linear(sh, n, wo, lobe);
    else if (m == Method::tz_split)
        e = specular::shade_tz_split(t, zonal, n, wo, lobe);
    else {
        const float z = m == Method::tz ? zonal : (t.Y > 0 ? t.Y * hallucinated_zonal(length(t.v) / t.Y) : 0.0f);
        e = specular::shade_tvector_linear(t, &z, n, wo, lobe);
    }
    rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
}

// The blend of 27 YCoCg SH L2 coefficients a probe (tl2 and sh2, tl2.hpp): read(L, id, ycc) ->
// bool gives probe `id`'s coefficients; they are blended into `ycc` with blend_weights' weights
// and renormalised as finish_blend does. False (and `ycc` zero) where no probe was blended.
template <typename Level, typename Read> inline bool blend_coefficients_ycc(int levels, Level&& level, Read&& read, float ycc[3][9]) {
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 9; ++i)
            ycc[c][i] = 0.0f;
    float remaining;
    const float total = blend_weights(
        levels, level,
        [&](int l, std::uint32_t id, float w) {
            float p[3][9];
            if (!read(l, id, p)) return false;
            for (int c = 0; c < 3; ++c)
                for (int i = 0; i < 9; ++i)
                    ycc[c][i] += p[c][i] * w;
            return true;
        },
        remaining);
    if (!(total > 0)) {
        for (int c = 0; c < 3; ++c)
            for (int i = 0; i < 9; ++i)
                ycc[c][i] = 0.0f;
        return false;
    }
    if (remaining > 0) {
        const float inv = 1.0f / total;
        for (int c = 0; c < 3; ++c)
            for (int i = 0; i < 9; ++i)
                ycc[c][i] *= inv;
    }
    return true;
}
// blend_coefficients_ycc, decoded by irradiance(ycc, n) -> Vec3f.
template <typename Level, typename Read, typename Irradiance>
inline bool blend_levels_ycc(int levels, const Vec3f& n, Level&& level, Read&& read, Irradiance&& irradiance, float rgb[3]) {
    float ycc[3][9];
    if (!blend_coefficients_ycc(levels, level, read, ycc)) return false;
    const Vec3f e = irradiance(static_cast<const float(*)[9]>(ycc), n);
    rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
    return true;
}
// The tl2 blend: the coefficients of each probe's tl2 bytes, decoded by tl2_irradiance. query.cpp's
// Blend::tl2 is the same sums in the same order.
template <typename Level, typename Read>
inline bool blend_levels_tl2(int levels, const Vec3f& n, Level&& level, Read&& read, float rgb[3]) {
    return blend_levels_ycc(
        levels, n, level, read, [](const float ycc[3][9], const Vec3f& m) { return tl2_irradiance(ycc, m); }, rgb);
}
// The sh2 blend: the coefficients of each probe's T-vector and sh2 scalars, decoded by SH L2's
// linear reconstruction (sh2_irradiance_ycocg), query.cpp's Basis::sh2 to float rounding.
template <typename Level, typename Read>
inline bool blend_levels_sh2(int levels, const Vec3f& n, Level&& level, Read&& read, float rgb[3]) {
    return blend_levels_ycc(
        levels, n, level, read, [](const float ycc[3][9], const Vec3f& m) { return sh2_irradiance_ycocg(ycc, m); }, rgb);
}

// A glossy lookup's blend and reconstruction by method m, on the .nvdb and the atlas alike: the
// 27 coefficients through read_ycc(L, id, ycc) for sh2 and tl2, else the records through
// read_record(L, id, t, sh, zonal) (blend_records). False where no probe was blended.
template <typename Level, typename ReadYcc, typename ReadRecord>
inline bool specular_lookup(int levels, specular::Method m, const Vec3f& n, const Vec3f& wo, const specular::Lobe& lobe, Level&& level,
                            ReadYcc&& read_ycc, ReadRecord&& read_record, float rgb[3]) {
    if (m == specular::Method::sh2 || m == specular::Method::tl2) {
        float ycc[3][9];
        if (!blend_coefficients_ycc(levels, level, read_ycc, ycc)) return false;
        const Vec3f e = specular::shade_ycc_linear(ycc, n, wo, lobe);
        rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
        return true;
    }
    const bool want_sh = m == specular::Method::sh1_dominant || m == specular::Method::sh1_linear,
               want_zonal = m == specular::Method::tz || m == specular::Method::tz_split;
    return blend_records_then(levels, want_sh, want_zonal, level, read_record,
                              [&](const TVectorf& t, float zonal, const SHL1RGB<float>& sh, float total, float remaining) {
                                  shade_specular_records(m, t, zonal, sh, total, remaining, n, wo, lobe, rgb);
                              });
}
// The arguments of a glossy lookup as the runtimes take them: n and wo normalised, roughness and
// F0 clamped to [0, 1].
inline specular::Lobe specular_lobe(float roughness, const float f0[3]) {
    return {clamp01(roughness), {clamp01(f0[0]), clamp01(f0[1]), clamp01(f0[2])}};
}

} // namespace detail
} // namespace rt
} // namespace tprobe
