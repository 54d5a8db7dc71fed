// tprobe runtime: the brick atlas's filtered lookup, the definitions of Atlas::sample_filtered and
// Atlas::sample_many_filtered (declared, with their contracts, in runtime_atlas.hpp, which includes
// this file at its end; it is not meant to be included on its own). The portable rule is
// sample_filtered; the batches take 8 points at a time in AVX2 lanes (FMA and F16C) where the CPU
// has them: the cells found with the portable rule's bits, the trilinear blend as fused lerps on a
// whole texel, the tz decode on 8 lanes.
#pragma once

#include "runtime_atlas.hpp"

namespace tprobe {
namespace rt {

// The filtered lookup's cell: the finest level with a brick at the biased point's cell, corner 0's
// texel and the point's fraction of the cell.
inline bool Atlas::filtered_cell(const float p[3], const float n[3], float normal_bias, std::uint32_t& t0, float t[3]) const {
    const Vec3f surface{p[0], p[1], p[2]}, nn{n[0], n[1], n[2]};
    for (int l = 0; l < levels_; ++l) {
        const float h = spacing_[l];
        const Vec3f g = (surface + nn * (normal_bias * h)) / h;
        const float f[3] = {std::floor(g.x), std::floor(g.y), std::floor(g.z)};
        if (!(std::fabs(f[0]) < 0x1p29f && std::fabs(f[1]) < 0x1p29f && std::fabs(f[2]) < 0x1p29f)) continue; // also NaN
        if (!texel_of(l, std::int64_t(f[0]), std::int64_t(f[1]), std::int64_t(f[2]), t0)) continue;
        t[0] = g.x - f[0], t[1] = g.y - f[1], t[2] = g.z - f[2];
        return true;
    }
    return false;
}

inline bool Atlas::sample_filtered(const float p[3], const float n[3], float rgb[3], const SampleOptions& o) const {
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    std::uint32_t t0;
    float t[3];
    if (!loaded_ || !detail::layer_weights_ok(o, layer_count()) || !filtered_cell(p, n, o.normal_bias, t0, t)) return false;
    detail::LayerBlend storage;
    const detail::LayerBlend* blend = blend_of(o, storage);
    const detail::DecodeMode mode = mode_of(o);
    const bool want_sh = mode.want_sh, want_zonal = mode.want_zonal;
    const Decode decode = mode.decode;
    auto corner = [&](int c, float& w) {
        w = ((c & 1) ? t[0] : 1 - t[0]) * ((c & 2) ? t[1] : 1 - t[1]) * ((c & 4) ? t[2] : 1 - t[2]);
        return t0 + ((c & 1) ? texel_stride_[0] : 0) + ((c & 2) ? texel_stride_[1] : 0) + ((c & 4) ? texel_stride_[2] : 0);
    };
    if (mode.want_tl2) { // the corners' 27 coefficients, blended, then SH L2 (blend_levels_tl2's end)
        float ycc[3][9] = {};
        for (int c = 0; c < 8; ++c) {
            float w, pc[3][9];
            read_tl2_blend(corner(c, w), blend, pc);
            for (int ch = 0; ch < 3; ++ch)
                for (int i = 0; i < 9; ++i)
                    ycc[ch][i] += pc[ch][i] * w;
        }
        const Vec3f e = tl2_irradiance(ycc, Vec3f{n[0], n[1], n[2]});
        rgb[0] = e.x, rgb[1] = e.y, rgb[2] = e.z;
        return true;
    }
    TVectorf sum{};
    float zonal = 0;
    SHL1RGB<float> sh{};
    for (int c = 0; c < 8; ++c) {
        float w;
        const std::uint32_t texel = corner(c, w);
        TVectorf pt;
        SHL1RGB<float> ps;
        float pz = 0;
        read_texel_blend(texel, blend, pt, want_sh ? &ps : nullptr, want_zonal ? &pz : nullptr);
        accumulate(sum, pt, w);
        zonal += pz * w;
        if (want_sh)
            for (int k = 0; k < 4; ++k)
                sh.c[k] += ps.c[k] * w;
    }
    detail::finish_blend(sum, zonal, sh, 1.0f, 0.0f, Vec3f{n[0], n[1], n[2]}, decode, want_sh, want_zonal, rgb);
    return true;
}

#if defined(TPROBE_RT_AVX2)
namespace detail {
// Helpers of irradiance_tz8 (lambdas would not inherit the AVX2 target); select_x8, lt_x8 and
// gt_x8 are runtime_atlas_lanes.hpp's.
TPROBE_RT_TARGET_AVX2 inline __m256 inside8(__m256 x) {
    return _mm256_and_ps(gt_x8(x, _mm256_set1_ps(-1.0f)), lt_x8(x, _mm256_set1_ps(1.0f)));
}
// zonal_ratio's g = (A x + B) x + C, and its antiderivative (((A/3) x + B/2) x + C) x.
TPROBE_RT_TARGET_AVX2 inline __m256 quadratic8(__m256 A, __m256 B, __m256 C, __m256 x) {
    return _mm256_fmadd_ps(_mm256_fmadd_ps(A, x, B), x, C);
}
// The integral of g over [a, b] where g is negative at the interval's midpoint and it exists.
TPROBE_RT_TARGET_AVX2 inline __m256 negative_part8(__m256 A, __m256 B, __m256 C, __m256 A3, __m256 B2, __m256 a, __m256 b, __m256 exists) {
    const __m256 mid = _mm256_mul_ps(_mm256_set1_ps(0.5f), _mm256_add_ps(a, b));
    const __m256 neg = _mm256_and_ps(exists, lt_x8(quadratic8(A, B, C, mid), _mm256_setzero_ps()));
    return _mm256_and_ps(neg, _mm256_sub_ps(_mm256_mul_ps(quadratic8(A3, B2, C, b), b), _mm256_mul_ps(quadratic8(A3, B2, C, a), a)));
}
// irradiance_tz4 on 8 lanes: the same formulas (fused multiply-adds round differently, so the
// answer equals the scalar decode's within float rounding). Returns the mask of lanes it leaves to
// the scalar decode (|v / Y| > 1 or NaN, which decode_ratio rescales first).
TPROBE_RT_TARGET_AVX2 inline int irradiance_tz8(const __m256 v[3], __m256 Y, __m256 Co, __m256 Cg, __m256 Z, const __m256 n[3],
                                                __m256 rgb[3]) {
    const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), half = _mm256_set1_ps(0.5f);
    const __m256 lit = _mm256_and_ps(gt_x8(Y, zero), _mm256_cmp_ps(Y, _mm256_set1_ps(3.402823466e38f), _CMP_LE_OQ)); // Y > 0, finite
    const __m256 inv_y = _mm256_div_ps(one, select_x8(lit, Y, one));
    const __m256 ux = _mm256_mul_ps(v[0], inv_y), uy = _mm256_mul_ps(v[1], inv_y), uz = _mm256_mul_ps(v[2], inv_y),
                 z = _mm256_mul_ps(Z, inv_y);
    const __m256 r = _mm256_sqrt_ps(_mm256_fmadd_ps(ux, ux, _mm256_fmadd_ps(uy, uy, _mm256_mul_ps(uz, uz))));
    const int rare = _mm256_movemask_ps(_mm256_andnot_ps(_mm256_cmp_ps(r, one, _CMP_LE_OQ), lit));
    const __m256 uN = _mm256_fmadd_ps(ux, n[0], _mm256_fmadd_ps(uy, n[1], _mm256_mul_ps(uz, n[2])));
    const __m256 directional = gt_x8(r, zero);
    const __m256 t = _mm256_div_ps(uN, select_x8(directional, r, one));
    // zonal_clamp, then g's coefficients.
    const __m256 lo = _mm256_mul_ps(half, _mm256_fmsub_ps(_mm256_mul_ps(_mm256_set1_ps(3.0f), r), r, one));
    const __m256 zc = select_x8(lt_x8(z, lo), lo, select_x8(gt_x8(z, one), one, z));
    const __m256 A = _mm256_mul_ps(_mm256_set1_ps(float(15.0 / 32.0)), zc), B = _mm256_mul_ps(half, r);
    const __m256 C = _mm256_fnmadd_ps(_mm256_set1_ps(float(5.0 / 32.0)), zc, _mm256_set1_ps(0.25f));
    const __m256 A3 = _mm256_mul_ps(A, _mm256_set1_ps(float(1.0 / 3.0))), B2 = _mm256_mul_ps(B, half);
    // g's roots inside (-1, 1), sorted, as zonal_ratio finds them.
    const __m256 disc = _mm256_fmsub_ps(B, B, _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(4.0f), A), C));
    const __m256 real = gt_x8(disc, zero);
    const __m256 q = _mm256_mul_ps(_mm256_set1_ps(-0.5f), _mm256_add_ps(B, _mm256_sqrt_ps(_mm256_and_ps(real, disc))));
    const __m256 a_nonzero = _mm256_cmp_ps(A, zero, _CMP_NEQ_UQ), q_nonzero = _mm256_cmp_ps(q, zero, _CMP_NEQ_UQ);
    const __m256 x1 = _mm256_div_ps(q, select_x8(a_nonzero, A, one)), x2 = _mm256_div_ps(C, select_x8(q_nonzero, q, one));
    const __m256 m1 = _mm256_and_ps(_mm256_and_ps(real, a_nonzero), inside8(x1));
    const __m256 m2 = _mm256_and_ps(_mm256_and_ps(real, q_nonzero), inside8(x2));
    const __m256 both = _mm256_and_ps(m1, m2), swap = gt_x8(x1, x2);
    const __m256 c1 = select_x8(both, select_x8(swap, x2, x1), select_x8(m1, x1, select_x8(m2, x2, one)));
    const __m256 c2 = select_x8(both, select_x8(swap, x1, x2), one);
    const __m256 minus1 = _mm256_set1_ps(-1.0f), all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    __m256 negative = negative_part8(A, B, C, A3, B2, minus1, c1, all);
    negative = _mm256_add_ps(negative, negative_part8(A, B, C, A3, B2, c1, c2, _mm256_or_ps(m1, m2)));
    negative = _mm256_add_ps(negative, negative_part8(A, B, C, A3, B2, c2, one, both));
    const __m256 e = quadratic8(A, B, C, t);
    const __m256 renormalised = _mm256_mul_ps(e, _mm256_div_ps(half, _mm256_sub_ps(half, negative)));
    const __m256 ratio = _mm256_and_ps(gt_x8(e, zero), select_x8(lt_x8(negative, zero), renormalised, e));
    const __m256 k = select_x8(directional, ratio, _mm256_set1_ps(0.25f));
    // ycocg_to_rgb, times the ratio, each channel clamped at 0.
    const __m256 tt = _mm256_fnmadd_ps(Cg, half, Y);
    const __m256 Gc = _mm256_add_ps(Cg, tt), Bc = _mm256_fnmadd_ps(Co, half, tt), Rc = _mm256_add_ps(Bc, Co);
    const __m256 c[3] = {_mm256_mul_ps(Rc, k), _mm256_mul_ps(Gc, k), _mm256_mul_ps(Bc, k)};
    for (int a = 0; a < 3; ++a)
        rgb[a] = _mm256_and_ps(lit, _mm256_and_ps(gt_x8(c[a], zero), c[a]));
    return rare;
}

// a (1 - t) + b t, fused: t b + (a - t a).
TPROBE_RT_TARGET_AVX2 inline __m256 lerp8(__m256 a, __m256 b, __m256 t) {
    return _mm256_fmadd_ps(t, b, _mm256_fnmadd_ps(t, a, a));
}

// The 8 x 8 transpose: rows r[k] (lookup k's 8 channels) to columns (channel k of the 8 lookups).
TPROBE_RT_TARGET_AVX2 inline void transpose8(__m256 r[8]) {
    const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]), t2 = _mm256_unpacklo_ps(r[2], r[3]),
                 t3 = _mm256_unpackhi_ps(r[2], r[3]), t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]),
                 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
    const __m256 s0 = _mm256_shuffle_ps(t0, t2, 0x44), s1 = _mm256_shuffle_ps(t0, t2, 0xEE), s2 = _mm256_shuffle_ps(t1, t3, 0x44),
                 s3 = _mm256_shuffle_ps(t1, t3, 0xEE), s4 = _mm256_shuffle_ps(t4, t6, 0x44), s5 = _mm256_shuffle_ps(t4, t6, 0xEE),
                 s6 = _mm256_shuffle_ps(t5, t7, 0x44), s7 = _mm256_shuffle_ps(t5, t7, 0xEE);
    r[0] = _mm256_permute2f128_ps(s0, s4, 0x20), r[1] = _mm256_permute2f128_ps(s1, s5, 0x20), r[2] = _mm256_permute2f128_ps(s2, s6, 0x20),
    r[3] = _mm256_permute2f128_ps(s3, s7, 0x20), r[4] = _mm256_permute2f128_ps(s0, s4, 0x31), r[5] = _mm256_permute2f128_ps(s1, s5, 0x31),
    r[6] = _mm256_permute2f128_ps(s2, s6, 0x31), r[7] = _mm256_permute2f128_ps(s3, s7, 0x31);
}
} // namespace detail

namespace detail {
// sample_many_filtered's batches: up to 8 points' cells (filtered_cell's rule), and what the
// locating carries from one point to the next.
struct FilteredBatch {
    std::uint32_t t0[8] = {};          // corner 0's texel
    alignas(16) float frac[8][4] = {}; // the point's fraction of its cell
    unsigned found = 0;                // bit k: point k has a cell
};
struct FilteredCursor {
    bool level0_known = false; // the last level-0 cell with a brick, and its corner 0's texel
    std::int32_t level0_cell[3] = {0, 0, 0};
    std::uint32_t level0_t0 = 0;
    std::uint32_t prefetched = 0xffffffffu; // the last cell whose texels were prefetched
};
} // namespace detail

// Finds the cells of points [first, first + lanes) by filtered_cell's rule with the same bits, and
// prefetches each new cell's cache lines, so that a batch's misses overlap while the previous
// batch is blended.
inline void Atlas::filtered_locate8(const float* positions, const float* normals, std::size_t first, int lanes, float normal_bias,
                                    detail::FilteredBatch& batch, detail::FilteredCursor& cursor) const {
    const std::uint32_t e1 = texel_stride_[1], e2 = texel_stride_[2];
    const std::uint32_t rows[4] = {0, e1, e2, e2 + e1}; // corners 2j and 2j + 1: neighbours in a row
    batch.found = 0;
    for (int k = 0; k < lanes; ++k) {
        const float* p = positions + 3 * (first + std::size_t(k));
        const float* n = normals + 3 * (first + std::size_t(k));
        const __m128 P = _mm_setr_ps(p[0], p[1], p[2], 0.0f), N = _mm_setr_ps(n[0], n[1], n[2], 0.0f);
        for (int l = 0; l < levels_; ++l) {
            const float h = spacing_[l];
            // filtered_cell's (surface + n (bias h)) / h and std::floor, on 4 lanes.
            // The product is rounded before the sum, as the scalar rule's: inlined into the FMA
            // caller, a compiler would fuse them (-ffp-contract=fast is GCC's default), and a
            // point on a cell face would take the next cell or another fraction.
            __m128 offset = _mm_mul_ps(N, _mm_set1_ps(normal_bias * h));
            __asm__("" : "+x"(offset));
            const __m128 G = _mm_div_ps(_mm_add_ps(P, offset), _mm_set1_ps(h));
            const __m128 F = detail::floor4(G);
            const __m128 small = _mm_cmplt_ps(_mm_andnot_ps(_mm_set1_ps(-0.0f), F), _mm_set1_ps(0x1p29f));
            if ((_mm_movemask_ps(small) & 7) != 7) continue; // also NaN
            alignas(16) std::int32_t c[4];
            _mm_store_si128(reinterpret_cast<__m128i*>(c), _mm_cvttps_epi32(F));
            std::uint32_t t0;
            if (l == 0 && cursor.level0_known && c[0] == cursor.level0_cell[0] && c[1] == cursor.level0_cell[1] &&
                c[2] == cursor.level0_cell[2]) {
                t0 = cursor.level0_t0; // the previous point's level-0 cell
            } else {
                if (!texel_of(l, c[0], c[1], c[2], t0)) continue;
                if (l == 0) {
                    cursor.level0_known = true, cursor.level0_t0 = t0;
                    std::memcpy(cursor.level0_cell, c, sizeof cursor.level0_cell);
                }
            }
            batch.t0[k] = t0;
            _mm_store_ps(batch.frac[k], _mm_sub_ps(G, F));
            batch.found |= 1u << k;
            if (t0 != cursor.prefetched) {
                cursor.prefetched = t0;
                // A row's two texels share a cache line but where the first ends one (1 in 8):
                // that line is left to the load.
                for (std::uint32_t off : rows) {
                    _mm_prefetch(reinterpret_cast<const char*>(irradiance_ + 8 * std::size_t(t0 + off)), _MM_HINT_T0);
                    _mm_prefetch(reinterpret_cast<const char*>(irradiance_ + 8 * (std::size_t(texels_) + t0 + off)), _MM_HINT_T0);
                }
            }
            break;
        }
    }
}

// 8 lookups at a time: the next batch's cells are found (and their texels prefetched) before this
// one blends its 8 texels as (v, Y, Co, Cg, Z, 0) in one register each; with the tz decode the 8
// blends are decoded together. The last cell's texels stay converted, so points in order reuse them.
TPROBE_RT_TARGET_AVX2 inline std::size_t Atlas::filtered_many_avx2(const float* positions, const float* normals, std::size_t count,
                                                                   float* rgb, float normal_bias, Decode decode, bool want_zonal) const {
    const std::uint32_t e1 = texel_stride_[1], e2 = texel_stride_[2];
    const std::uint32_t corner[8] = {0, 1, e1, e1 + 1, e2, e2 + 1, e2 + e1, e2 + e1 + 1};
    const unsigned char* plane_a = irradiance_;
    const unsigned char* plane_b = irradiance_ + 8 * std::size_t(texels_);
    const __m256 inv_exposure = _mm256_set1_ps(inv_exposure_);
    std::uint32_t cached_t0 = 0xffffffffu; // corner 0's texel of the cell in `texel` (none yet)
    __m256 texel[8];                       // that cell's 8 texels, converted
    for (__m256& t : texel)
        t = _mm256_setzero_ps();
    detail::FilteredBatch batches[2];
    detail::FilteredCursor cursor;
    if (count) filtered_locate8(positions, normals, 0, count < 8 ? int(count) : 8, normal_bias, batches[0], cursor);
    std::size_t answered = 0;
    for (std::size_t i = 0, b = 0; i < count; i += 8, b ^= 1u) {
        const int lanes = count - i < 8 ? int(count - i) : 8;
        if (i + 8 < count)
            filtered_locate8(positions, normals, i + 8, count - i - 8 < 8 ? int(count - i - 8) : 8, normal_bias, batches[b ^ 1], cursor);
        const detail::FilteredBatch& batch = batches[b];
        const unsigned found = batch.found;
        const std::uint32_t* t0 = batch.t0;
        const auto& frac = batch.frac;
        answered += std::size_t(__builtin_popcount(found));
        __m256 row[8];
        for (int k = 0; k < 8; ++k) {
            row[k] = _mm256_setzero_ps();
            if (!(found >> k & 1u)) continue;
            if (t0[k] != cached_t0) {
                cached_t0 = t0[k];
                for (int c = 0; c < 8; ++c) {
                    const std::size_t at = 8 * std::size_t(t0[k] + corner[c]);
                    const __m128i first = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(plane_a + at));
                    const __m128i second = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(plane_b + at));
                    texel[c] = _mm256_cvtph_ps(_mm_unpacklo_epi64(first, second)); // (v.xyz, Y, Co, Cg, Z, 0)
                }
            }
            // The lerps as weights, a (1 - t) + b t: a dim corner beside a bright one keeps its own
            // precision (a + t (b - a) would carry the bright one's rounding into it).
            const __m256 tx = _mm256_set1_ps(frac[k][0]), ty = _mm256_set1_ps(frac[k][1]), tz = _mm256_set1_ps(frac[k][2]);
            const __m256 x0 = detail::lerp8(texel[0], texel[1], tx), x1 = detail::lerp8(texel[2], texel[3], tx);
            const __m256 x2 = detail::lerp8(texel[4], texel[5], tx), x3 = detail::lerp8(texel[6], texel[7], tx);
            const __m256 y0 = detail::lerp8(x0, x1, ty), y1 = detail::lerp8(x2, x3, ty);
            row[k] = _mm256_mul_ps(detail::lerp8(y0, y1, tz), inv_exposure);
        }
        if (!found) {
            std::memset(rgb + 3 * i, 0, sizeof(float) * 3 * std::size_t(lanes));
            continue;
        }
        alignas(32) float out[3][8];
        int rare = 0xff;
        if (want_zonal) {
            alignas(32) float nrm[3][8] = {};
            for (int k = 0; k < lanes; ++k)
                for (int a = 0; a < 3; ++a)
                    nrm[a][k] = normals[3 * (i + std::size_t(k)) + std::size_t(a)];
            __m256 col[8] = {row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7]};
            detail::transpose8(col);
            const __m256 N8[3] = {_mm256_load_ps(nrm[0]), _mm256_load_ps(nrm[1]), _mm256_load_ps(nrm[2])};
            __m256 e[3];
            rare = detail::irradiance_tz8(col, col[3], col[4], col[5], col[6], N8, e);
            for (int a = 0; a < 3; ++a)
                _mm256_store_ps(out[a], e[a]);
        }
        for (int k = 0; k < lanes; ++k) {
            float* o = rgb + 3 * (i + std::size_t(k));
            if (!(found >> k & 1u)) {
                o[0] = o[1] = o[2] = 0.0f;
            } else if (rare >> k & 1) { // other decodes, and the tz lanes decode_ratio rescales
                alignas(32) float x[8];
                _mm256_store_ps(x, row[k]);
                const float* n = normals + 3 * (i + std::size_t(k));
                detail::finish_blend(TVectorf{{x[0], x[1], x[2]}, x[3], x[4], x[5]}, x[6], SHL1RGB<float>{}, 1.0f, 0.0f,
                                     Vec3f{n[0], n[1], n[2]}, decode, false, want_zonal, o);
            } else
                for (int a = 0; a < 3; ++a)
                    o[a] = out[a][k];
        }
    }
    return answered;
}
#endif

inline std::size_t Atlas::sample_many_filtered(const float* positions, const float* normals, std::size_t count, float* rgb,
                                               const SampleOptions& o, AtlasPath path) const {
#if defined(TPROBE_RT_AVX2)
    const detail::DecodeMode mode = mode_of(o);
    if (loaded_ && simd_ && path == AtlasPath::best && !mode.want_sh && !mode.want_tl2 && o.layer_weight_count == 0)
        return filtered_many_avx2(positions, normals, count, rgb, o.normal_bias, mode.decode, mode.want_zonal);
#endif
    (void)path;
    std::size_t answered = 0;
    for (std::size_t i = 0; i < count; ++i)
        answered += sample_filtered(positions + 3 * i, normals + 3 * i, rgb + 3 * i, o);
    return answered;
}

} // namespace rt
} // namespace tprobe
