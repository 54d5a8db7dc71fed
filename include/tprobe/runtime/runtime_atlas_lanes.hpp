// tprobe runtime: sample_many's lanes of the exact rule, Atlas::sample_lanes4 (SSE2) and
// Atlas::sample_lanes8 (AVX2 and F16C), declared in runtime_atlas.hpp, which includes this file at
// its end (it is not meant to be included on its own). Both are one body,
// runtime_atlas_lanes_body.hpp, compiled once per lane width over that width's operations
// (detail::Lanes4, detail::Lanes8). Each lane applies the scalar rule's operations in its order
// (corner_weights, resolve_weights, blend_weights, finish_blend), and the 8 lanes are compiled
// without FMA so that no product is fused into its sum: the bits are sample()'s at either width
// (tests/test_atlas.cpp compares every lookup of both with the .nvdb). The body is included, not
// a template, because GCC and Clang give every instantiation of a template the same target: the
// 4-lane one must run on CPUs without AVX2, and the 8-lane one must inline AVX2 intrinsics.
#pragma once

#include "runtime_atlas.hpp"

namespace tprobe {
namespace rt {

#if defined(__SSE2__)
namespace detail {
// std::floor on 4 lanes with the same bits (SSE2 has no rounding instruction): truncation, one
// less where that rounded up, and x itself where x is integral (which keeps -0) or too large to
// have a fraction (|x| >= 2^23, Inf, NaN).
inline __m128 floor4(__m128 x) {
    const __m128 t = _mm_cvtepi32_ps(_mm_cvttps_epi32(x));
    const __m128 small = _mm_cmplt_ps(_mm_andnot_ps(_mm_set1_ps(-0.0f), x), _mm_set1_ps(8388608.0f));
    const __m128 below = _mm_sub_ps(t, _mm_and_ps(_mm_cmpgt_ps(t, x), _mm_set1_ps(1.0f)));
    const __m128 keep = _mm_or_ps(_mm_cmpeq_ps(t, x), _mm_cmpunord_ps(x, x));
    const __m128 f = _mm_or_ps(_mm_and_ps(keep, x), _mm_andnot_ps(keep, below));
    return _mm_or_ps(_mm_and_ps(small, f), _mm_andnot_ps(small, x));
}
inline __m128 select4(__m128 mask, __m128 a, __m128 b) {
    return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b));
}
inline __m128 lane_mask4(unsigned bits) {
    return _mm_castsi128_ps(_mm_setr_epi32(-int(bits & 1u), -int(bits >> 1 & 1u), -int(bits >> 2 & 1u), -int(bits >> 3 & 1u)));
}

// The operations runtime_atlas_lanes_body.hpp is written in, on 4 lanes of SSE2 registers.
// Comparisons are ordered: false where either side is NaN.
struct Lanes4 {
    using F = __m128;
    using I = __m128i;
    static constexpr int width = 4;
    static F load(const float* p) { return _mm_load_ps(p); }
    static void store(float* p, F x) { _mm_store_ps(p, x); }
    static void store(std::int32_t* p, I x) { _mm_store_si128(reinterpret_cast<__m128i*>(p), x); }
    static void store_mask(std::int32_t* p, F mask) { _mm_store_si128(reinterpret_cast<__m128i*>(p), _mm_castps_si128(mask)); }
    static F set1(float x) { return _mm_set1_ps(x); }
    static F zero() { return _mm_setzero_ps(); }
    static F add(F a, F b) { return _mm_add_ps(a, b); }
    static F sub(F a, F b) { return _mm_sub_ps(a, b); }
    static F mul(F a, F b) { return _mm_mul_ps(a, b); }
    static F div(F a, F b) { return _mm_div_ps(a, b); }
    static F bit_and(F a, F b) { return _mm_and_ps(a, b); }
    static F and_not(F a, F b) { return _mm_andnot_ps(a, b); } // ~a & b
    static F lt(F a, F b) { return _mm_cmplt_ps(a, b); }
    static F gt(F a, F b) { return _mm_cmpgt_ps(a, b); }
    static F ge(F a, F b) { return _mm_cmpge_ps(a, b); }
    static unsigned bits(F mask) { return unsigned(_mm_movemask_ps(mask)); }
    static F select(F mask, F a, F b) { return select4(mask, a, b); }
    static F lanes(unsigned bits) { return lane_mask4(bits); }
    static F all_or_none(std::int32_t mask) { return _mm_castsi128_ps(_mm_set1_epi32(mask)); }
    static F floor(F x) { return floor4(x); }
    static I truncate(F x) { return _mm_cvttps_epi32(x); }
    // (base + d) h: a corner's coordinate along one axis.
    static F corner(I base, int d, F h) { return _mm_mul_ps(_mm_cvtepi32_ps(_mm_add_epi32(base, _mm_set1_epi32(d))), h); }
    static F backface(F w, const F q[3], const F p[3], const F surface[3], const F n[3], float backface_floor, F& behind) {
        return backface4(w, q, p, surface, n, backface_floor, behind);
    }
    static F visibility(F dx, F dy, F dz, float start, float end, const DecodedVisibility* const entry[4]) {
        return visibility_weight4(dx, dy, dz, 4, start, end, [&](int l, int b) { return _mm_load_ps(entry[l]->plane[entry[l]->slot[b]]); });
    }
    // A cell's corners as (v.xyz, Y, Co, Cg, Z, 0), converted as add_texel converts them.
    static void convert_cell(const unsigned char* first, const unsigned char* second, float inv_exposure, AtlasCell& cell) {
        for (int c = 0; c < 8; ++c) {
            const std::size_t at = 8 * std::size_t(cell.texel[c]);
            _mm_store_ps(cell.payload[c], half4_to_m128(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(first + at)), inv_exposure));
            _mm_store_ps(cell.payload[c] + 4, half4_to_m128(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(second + at)), inv_exposure));
        }
        cell.payload_known = true;
    }
};
} // namespace detail
#endif

#if defined(TPROBE_RT_AVX2)
namespace detail {
// Helpers of the exact lanes (lambdas would not inherit the target). Comparisons are ordered, as
// SSE2's cmplt/cmpgt/cmpge are: false where either side is NaN.
TPROBE_RT_TARGET_EXACT8 inline __m256 select_x8(__m256 mask, __m256 a, __m256 b) {
    return _mm256_blendv_ps(b, a, mask);
}
TPROBE_RT_TARGET_EXACT8 inline __m256 lt_x8(__m256 a, __m256 b) {
    return _mm256_cmp_ps(a, b, _CMP_LT_OQ);
}
TPROBE_RT_TARGET_EXACT8 inline __m256 gt_x8(__m256 a, __m256 b) {
    return _mm256_cmp_ps(a, b, _CMP_GT_OQ);
}
TPROBE_RT_TARGET_EXACT8 inline __m256 ge_x8(__m256 a, __m256 b) {
    return _mm256_cmp_ps(a, b, _CMP_GE_OQ);
}
// (d0 n0 + d1 n1) + d2 n2, each product rounded.
TPROBE_RT_TARGET_EXACT8 inline __m256 dot_x8(const __m256 d[3], const __m256 n[3]) {
    return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(d[0], n[0]), _mm256_mul_ps(d[1], n[1])), _mm256_mul_ps(d[2], n[2]));
}
// `value` in the lanes where `mask` is set, else 0.
TPROBE_RT_TARGET_EXACT8 inline __m256i bit_x8(__m256 mask, int value) {
    return _mm256_and_si256(_mm256_castps_si256(mask), _mm256_set1_epi32(value));
}
TPROBE_RT_TARGET_EXACT8 inline __m256 lane_mask_x8(unsigned bits) {
    const __m256i lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(int(bits)), lane), lane));
}

// backface4 on 8 (probe, lookup) pairs: the same operations in the same order.
TPROBE_RT_TARGET_EXACT8 inline __m256 backface_x8(__m256 w, const __m256 q[3], const __m256 p[3], const __m256 surface[3],
                                                  const __m256 n[3], float backface_floor, __m256& behind) {
    const __m256 one = _mm256_set1_ps(1.0f), zero = _mm256_setzero_ps();
    const __m256 to[3] = {_mm256_sub_ps(q[0], p[0]), _mm256_sub_ps(q[1], p[1]), _mm256_sub_ps(q[2], p[2])};
    const __m256 d2 = dot_x8(to, to);
    const __m256 pos = gt_x8(d2, zero);
    const __m256 root = _mm256_sqrt_ps(select_x8(pos, d2, one));
    const __m256 c01 = select_x8(pos, _mm256_mul_ps(_mm256_add_ps(_mm256_div_ps(dot_x8(to, n), root), one), _mm256_set1_ps(0.5f)), one);
    const __m256 lowest = _mm256_set1_ps(0.0001f);
    const __m256 cw = select_x8(gt_x8(c01, lowest), c01, lowest);
    w = _mm256_mul_ps(w, _mm256_add_ps(_mm256_mul_ps(cw, cw), _mm256_set1_ps(backface_floor)));
    const __m256 from_surface[3] = {_mm256_sub_ps(q[0], surface[0]), _mm256_sub_ps(q[1], surface[1]), _mm256_sub_ps(q[2], surface[2])};
    behind = lt_x8(dot_x8(from_surface, n), zero);
    return _mm256_mul_ps(w, select_x8(behind, _mm256_set1_ps(1e-6f), one));
}

// visibility_weight4 on 8 probes (one per lane, its decoded entry): the same operations in the
// same order.
TPROBE_RT_TARGET_EXACT8 inline __m256 visibility_x8(__m256 dx, __m256 dy, __m256 dz, float start, float end,
                                                    const DecodedVisibility* const entry[8]) {
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), sign = _mm256_set1_ps(-0.0f);
    const __m256 ax = _mm256_andnot_ps(sign, dx), ay = _mm256_andnot_ps(sign, dy), az = _mm256_andnot_ps(sign, dz);
    const __m256 hi_xy = _mm256_max_ps(ay, ax), lo_xy = _mm256_min_ps(ax, ay);
    const __m256 c1 = _mm256_max_ps(az, hi_xy), c3 = _mm256_min_ps(lo_xy, az);
    const __m256 mid = _mm256_min_ps(hi_xy, az), c2 = _mm256_max_ps(lo_xy, mid);
    // Each lane's 6-bit cone code (ConeTable), from the comparison masks.
    const __m256i code8 = _mm256_or_si256(_mm256_or_si256(_mm256_or_si256(bit_x8(lt_x8(dx, zero), 1), bit_x8(lt_x8(dy, zero), 2)),
                                                          _mm256_or_si256(bit_x8(lt_x8(dz, zero), 4), bit_x8(ge_x8(ax, ay), 8))),
                                          _mm256_or_si256(bit_x8(ge_x8(ax, az), 16), bit_x8(ge_x8(ay, az), 32)));
    alignas(32) std::int32_t code[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(code), code8);
    const std::uint8_t* cone[8];
    for (int l = 0; l < 8; ++l)
        cone[l] = kConeTable.dir[code[l]];
    const __m256 band = _mm256_mul_ps(_mm256_set1_ps(kPlaneFade), c1);
    const __m256 c1pos = gt_x8(c1, zero);
    const __m256 inv_band = _mm256_and_ps(c1pos, _mm256_div_ps(one, select_x8(c1pos, band, one)));
    const __m256 b[3] = {_mm256_sub_ps(c1, c2), _mm256_sub_ps(c2, c3), c3};
    __m256 rho = zero;
    for (int k = 0; k < 3; ++k) {
        __m128 lo[4], hi[4]; // rows: lanes' (g, m.x, m.y, m.z); transposed to columns
        for (int l = 0; l < 4; ++l) {
            lo[l] = _mm_load_ps(entry[l]->plane[entry[l]->slot[cone[l][k]]]);
            hi[l] = _mm_load_ps(entry[4 + l]->plane[entry[4 + l]->slot[cone[4 + l][k]]]);
        }
        _MM_TRANSPOSE4_PS(lo[0], lo[1], lo[2], lo[3]);
        _MM_TRANSPOSE4_PS(hi[0], hi[1], hi[2], hi[3]);
        const __m256 g = _mm256_set_m128(hi[0], lo[0]), mx = _mm256_set_m128(hi[1], lo[1]), my = _mm256_set_m128(hi[2], lo[2]),
                     mz = _mm256_set_m128(hi[3], lo[3]);
        const __m256 fade = _mm256_min_ps(_mm256_mul_ps(b[k], inv_band), one);
        const __m256 dot = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, mx), _mm256_mul_ps(dy, my)), _mm256_mul_ps(dz, mz));
        rho = _mm256_max_ps(_mm256_mul_ps(_mm256_mul_ps(g, fade), dot), rho);
    }
    const __m256 behind = gt_x8(rho, one);
    const __m256 len = _mm256_sqrt_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz)));
    const __m256 safe_rho = select_x8(behind, rho, one);
    const __m256 gap = _mm256_sub_ps(len, _mm256_div_ps(len, safe_rho));
    const __m256 x = _mm256_div_ps(_mm256_sub_ps(gap, _mm256_set1_ps(start)), _mm256_set1_ps(end - start));
    const __m256 smooth =
        _mm256_sub_ps(one, _mm256_mul_ps(_mm256_mul_ps(x, x), _mm256_sub_ps(_mm256_set1_ps(3.0f), _mm256_mul_ps(_mm256_set1_ps(2.0f), x))));
    const __m256 hidden = _mm256_and_ps(behind, gt_x8(gap, _mm256_set1_ps(start)));
    const __m256 gone = _mm256_and_ps(hidden, ge_x8(gap, _mm256_set1_ps(end)));
    return _mm256_andnot_ps(gone, select_x8(hidden, smooth, one));
}

// The operations runtime_atlas_lanes_body.hpp is written in, on 8 lanes of AVX2 registers (every
// one compiled for AVX2 and F16C without FMA). Comparisons are ordered, as Lanes4's.
struct Lanes8 {
    using F = __m256;
    using I = __m256i;
    static constexpr int width = 8;
    TPROBE_RT_TARGET_EXACT8 static F load(const float* p) { return _mm256_load_ps(p); }
    TPROBE_RT_TARGET_EXACT8 static void store(float* p, F x) { _mm256_store_ps(p, x); }
    TPROBE_RT_TARGET_EXACT8 static void store(std::int32_t* p, I x) { _mm256_store_si256(reinterpret_cast<__m256i*>(p), x); }
    TPROBE_RT_TARGET_EXACT8 static void store_mask(std::int32_t* p, F mask) {
        _mm256_store_si256(reinterpret_cast<__m256i*>(p), _mm256_castps_si256(mask));
    }
    TPROBE_RT_TARGET_EXACT8 static F set1(float x) { return _mm256_set1_ps(x); }
    TPROBE_RT_TARGET_EXACT8 static F zero() { return _mm256_setzero_ps(); }
    TPROBE_RT_TARGET_EXACT8 static F add(F a, F b) { return _mm256_add_ps(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F sub(F a, F b) { return _mm256_sub_ps(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F mul(F a, F b) { return _mm256_mul_ps(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F div(F a, F b) { return _mm256_div_ps(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F bit_and(F a, F b) { return _mm256_and_ps(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F and_not(F a, F b) { return _mm256_andnot_ps(a, b); } // ~a & b
    TPROBE_RT_TARGET_EXACT8 static F lt(F a, F b) { return lt_x8(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F gt(F a, F b) { return gt_x8(a, b); }
    TPROBE_RT_TARGET_EXACT8 static F ge(F a, F b) { return ge_x8(a, b); }
    TPROBE_RT_TARGET_EXACT8 static unsigned bits(F mask) { return unsigned(_mm256_movemask_ps(mask)); }
    TPROBE_RT_TARGET_EXACT8 static F select(F mask, F a, F b) { return select_x8(mask, a, b); }
    TPROBE_RT_TARGET_EXACT8 static F lanes(unsigned bits) { return lane_mask_x8(bits); }
    TPROBE_RT_TARGET_EXACT8 static F all_or_none(std::int32_t mask) { return _mm256_castsi256_ps(_mm256_set1_epi32(mask)); }
    TPROBE_RT_TARGET_EXACT8 static F floor(F x) { return _mm256_floor_ps(x); } // std::floor's bits (-0 stays -0)
    TPROBE_RT_TARGET_EXACT8 static I truncate(F x) { return _mm256_cvttps_epi32(x); }
    TPROBE_RT_TARGET_EXACT8 static F corner(I base, int d, F h) {
        return _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(base, _mm256_set1_epi32(d))), h);
    }
    TPROBE_RT_TARGET_EXACT8 static F backface(F w, const F q[3], const F p[3], const F surface[3], const F n[3], float backface_floor,
                                              F& behind) {
        return backface_x8(w, q, p, surface, n, backface_floor, behind);
    }
    TPROBE_RT_TARGET_EXACT8 static F visibility(F dx, F dy, F dz, float start, float end, const DecodedVisibility* const entry[8]) {
        return visibility_x8(dx, dy, dz, start, end, entry);
    }
    // Lanes4::convert_cell's floats, by F16C (its conversion is exact, as half4_to_m128's).
    TPROBE_RT_TARGET_EXACT8 static void convert_cell(const unsigned char* first, const unsigned char* second, float inv_exposure,
                                                     AtlasCell& cell) {
        const __m256 scale = _mm256_set1_ps(inv_exposure);
        for (int c = 0; c < 8; ++c) {
            const std::size_t at = 8 * std::size_t(cell.texel[c]);
            const __m128i a = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(first + at));
            const __m128i b = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(second + at));
            _mm256_store_ps(cell.payload[c], _mm256_mul_ps(_mm256_cvtph_ps(_mm_unpacklo_epi64(a, b)), scale));
        }
        cell.payload_known = true;
    }
};
} // namespace detail
#endif

#if defined(__SSE2__)
#define TPROBE_RT_LANES_FUNCTION sample_lanes4
#define TPROBE_RT_LANES_OPS detail::Lanes4
#define TPROBE_RT_LANES_TARGET
#include "runtime_atlas_lanes_body.hpp"
#undef TPROBE_RT_LANES_FUNCTION
#undef TPROBE_RT_LANES_OPS
#undef TPROBE_RT_LANES_TARGET
#endif

#if defined(TPROBE_RT_AVX2)
#define TPROBE_RT_LANES_FUNCTION sample_lanes8
#define TPROBE_RT_LANES_OPS detail::Lanes8
#define TPROBE_RT_LANES_TARGET TPROBE_RT_TARGET_EXACT8
#include "runtime_atlas_lanes_body.hpp"
#undef TPROBE_RT_LANES_FUNCTION
#undef TPROBE_RT_LANES_OPS
#undef TPROBE_RT_LANES_TARGET
#endif

} // namespace rt
} // namespace tprobe
