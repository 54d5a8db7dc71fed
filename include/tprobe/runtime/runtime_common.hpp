// tprobe runtime: the parts of a lookup that the .nvdb runtime (runtime.hpp) and the brick atlas
// (runtime_atlas.hpp) share, so that both apply one rule with the same operations in the same
// order: the sample options, the SSE2 half decoder and corner weights, and the blend of the levels
// with the final decode. Standard C++, tprobe's core headers and SSE2 intrinsics only.
#pragma once

#include "../core/half.hpp"
#include "../core/sh.hpp"
#include "../core/tvector.hpp"
#include "../core/visibility.hpp"

#if defined(__SSE2__)
#include <emmintrin.h> // SSE2: part of every x86-64 compiler; other targets take the scalar path
#endif

#include <cstdint>

namespace tprobe {
namespace rt {

// normal_bias, backface_weight, backface_floor, visibility (visibility.hpp's LookupOptions, the
// same rule `query` applies) and:
struct SampleOptions : LookupOptions {
    int decode = -1;            // -1: the volume's convention; else a tprobe::Decode value
    bool use_sh1 = false;       // evaluate SH L1 (linear) instead of the T-vector, if present
    // Decode::tz reads the zonal channel; on a volume without one it decodes as Decode::hallucinated.
};
namespace detail {

#if defined(__SSE2__)
// Four halves to floats, times `scale`: half_bits_to_float's rescale by 2^112 on 4 lanes (exact
// for normals and subnormals; Inf/NaN keep the all-ones exponent), bit-identical to it (tested).
// `packed` holds the 4 halves in its low 64 bits.
inline void half4_to_float_sse(__m128i packed, float scale, float* out) {
    const __m128i h = _mm_unpacklo_epi16(packed, _mm_setzero_si128());
    const __m128i em = _mm_slli_epi32(_mm_and_si128(h, _mm_set1_epi32(0x7fff)), 13);
    __m128 f = _mm_mul_ps(_mm_castsi128_ps(em), _mm_set1_ps(5.192296858534828e33f)); // 2^112
    const __m128i special = _mm_cmpeq_epi32(_mm_and_si128(h, _mm_set1_epi32(0x7c00)), _mm_set1_epi32(0x7c00));
    const __m128i infnan = _mm_or_si128(em, _mm_set1_epi32(0x7f800000));
    __m128i bits = _mm_or_si128(_mm_and_si128(special, infnan), _mm_andnot_si128(special, _mm_castps_si128(f)));
    bits = _mm_or_si128(bits, _mm_slli_epi32(_mm_and_si128(h, _mm_set1_epi32(0x8000)), 16));
    f = _mm_mul_ps(_mm_castsi128_ps(bits), _mm_set1_ps(scale));
    _mm_storeu_ps(out, f);
}
inline void half4_to_float_sse(const std::uint16_t* in, float scale, float* out) {
    half4_to_float_sse(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(in)), scale, out);
}

// visibility.hpp's corner_weights on 4 corners at a time, the same operations in the same order
// (sqrt and division are correctly rounded either way), so both give identical bits (tested); it
// exists because std::sqrt keeps errno semantics without -ffast-math and stays scalar.
inline void corner_weights_sse(const std::int32_t base[3], float h, const Vec3f& p, const Vec3f& surface, const Vec3f& n, float tx,
                               float ty, float tz, const SampleOptions& o, float w[8], std::uint8_t& cut) {
    cut = 0;
    const __m128 one = _mm_set1_ps(1.0f), zero = _mm_setzero_ps();
    const __m128 dxm = _mm_castsi128_ps(_mm_setr_epi32(0, -1, 0, -1)), dym = _mm_castsi128_ps(_mm_setr_epi32(0, 0, -1, -1));
    auto pick = [](__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); };
    const __m128 vtx = _mm_set1_ps(tx), vty = _mm_set1_ps(ty);
    const __m128 wx = pick(dxm, vtx, _mm_sub_ps(one, vtx)), wy = pick(dym, vty, _mm_sub_ps(one, vty));
    const __m128 wxy = _mm_mul_ps(wx, wy);
    const __m128i ix = _mm_add_epi32(_mm_set1_epi32(base[0]), _mm_setr_epi32(0, 1, 0, 1));
    const __m128i iy = _mm_add_epi32(_mm_set1_epi32(base[1]), _mm_setr_epi32(0, 0, 1, 1));
    const __m128 vh = _mm_set1_ps(h);
    const __m128 px = _mm_mul_ps(_mm_cvtepi32_ps(ix), vh), py = _mm_mul_ps(_mm_cvtepi32_ps(iy), vh);
    for (int half = 0; half < 2; ++half) {
        __m128 wc = _mm_mul_ps(wxy, _mm_set1_ps(half ? tz : 1 - tz));
        if (o.backface_weight) {
            const __m128 pz = _mm_set1_ps(float(base[2] + half) * h);
            const __m128 tox = _mm_sub_ps(px, _mm_set1_ps(p.x)), toy = _mm_sub_ps(py, _mm_set1_ps(p.y)), toz = _mm_sub_ps(pz, _mm_set1_ps(p.z));
            const __m128 d2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(tox, tox), _mm_mul_ps(toy, toy)), _mm_mul_ps(toz, toz));
            const __m128 on = _mm_add_ps(_mm_add_ps(_mm_mul_ps(tox, _mm_set1_ps(n.x)), _mm_mul_ps(toy, _mm_set1_ps(n.y))),
                                         _mm_mul_ps(toz, _mm_set1_ps(n.z)));
            const __m128 pos = _mm_cmpgt_ps(d2, zero);
            // Lanes with d2 = 0 divide by 1 instead (their result is replaced by 1 below).
            const __m128 root = _mm_sqrt_ps(pick(pos, d2, one));
            const __m128 c01 = pick(pos, _mm_mul_ps(_mm_add_ps(_mm_div_ps(on, root), one), _mm_set1_ps(0.5f)), one);
            const __m128 floor4 = _mm_set1_ps(0.0001f);
            const __m128 cw = pick(_mm_cmpgt_ps(c01, floor4), c01, floor4);
            wc = _mm_mul_ps(wc, _mm_add_ps(_mm_mul_ps(cw, cw), _mm_set1_ps(o.backface_floor)));
            const __m128 sx = _mm_sub_ps(px, _mm_set1_ps(surface.x)), sy = _mm_sub_ps(py, _mm_set1_ps(surface.y)),
                         sz = _mm_sub_ps(pz, _mm_set1_ps(surface.z));
            const __m128 sn = _mm_add_ps(_mm_add_ps(_mm_mul_ps(sx, _mm_set1_ps(n.x)), _mm_mul_ps(sy, _mm_set1_ps(n.y))),
                                         _mm_mul_ps(sz, _mm_set1_ps(n.z)));
            const __m128 behind = _mm_cmplt_ps(sn, zero);
            wc = _mm_mul_ps(wc, pick(behind, _mm_set1_ps(1e-6f), one));
            cut = std::uint8_t(cut | _mm_movemask_ps(behind) << (4 * half));
        }
        _mm_storeu_ps(w + 4 * half, wc);
    }
}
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
// left, the coarsest all that remains: visibility.hpp, level_share), then the decode.
// level(L, lw) -> float: level L's presence at the point (0: no answer) and its weights;
// read(L, id, t, sh, zonal) -> bool: the payload of probe `id` of level L's weights (sh, zonal
// null when not wanted). `want_sh` and `want_zonal` must only be set where the data has them.
template <typename Level, typename Read>
inline bool blend_levels(int levels, const Vec3f& n, Decode decode, bool want_sh, bool want_zonal, Level&& level, Read&& read, float rgb[3]) {
    TVectorf t{};
    float zonal = 0;
    SHL1RGB<float> sh{};
    float remaining = 1.0f, total = 0.0f;
    for (int l = 0; l < levels && remaining > 0; ++l) {
        LookupWeights lw;
        const float presence = level(l, lw);
        if (!(presence > 0)) continue;
        const float share = l == levels - 1 ? remaining : remaining * level_share(presence);
        remaining -= share;
        for (int k = 0; k < lw.count; ++k) {
            TVectorf pt;
            SHL1RGB<float> ps;
            float pz = 0;
            if (!read(l, lw.id[k], pt, want_sh ? &ps : nullptr, want_zonal ? &pz : nullptr)) continue; // a probe the level's views checked
            const float w = lw.w[k] * share;
            accumulate(t, pt, w);
            zonal += pz * w;
            if (want_sh)
                for (int c = 0; c < 4; ++c) sh.c[c] += ps.c[c] * w;
            total += w;
        }
    }
    if (!(total > 0)) return false;
    if (remaining > 0) { // the coarsest level had nothing here (outside the probe bounds): renormalise
        const float inv = 1.0f / total;
        TVectorf u{};
        accumulate(u, t, inv);
        t = u;
        zonal *= inv;
        for (int c = 0; c < 4; ++c) sh.c[c] = sh.c[c] * inv;
    }
    Vec3f e;
    if (want_sh) e = sh_irradiance_linear(sh, n);
    else if (want_zonal) e = irradiance_rgb(decode, t, zonal, n);
    else e = irradiance_rgb(decode, t, n);
    rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
    return true;
}

} // namespace detail
} // namespace rt
} // namespace tprobe
