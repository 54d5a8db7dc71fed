// tprobe runtime: sample_many's 8 AVX2 lanes of the exact rule, the definition of
// Atlas::sample_lanes8 (declared in runtime_atlas.hpp, which includes this file at its end; it is
// not meant to be included on its own). Eight lookups side by side, each lane with the scalar
// rule's operations in its order (corner_weights, resolve_weights, blend_weights, finish_blend),
// compiled for AVX2 and F16C without FMA so that no product is fused into its sum: the bits are
// sample()'s (tests/test_atlas.cpp compares every lookup with the .nvdb and the SSE2 lanes).
#pragma once

#include "runtime_atlas.hpp"

namespace tprobe {
namespace rt {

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

// A cell's corners as (v.xyz, Y, Co, Cg, Z, 0), converted as add_texel converts them (F16C's
// conversion is exact, as half4_to_m128's; then times the exposure's inverse).
TPROBE_RT_TARGET_EXACT8 inline void convert_cell_x8(const unsigned char* first, const unsigned char* second, float inv_exposure,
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
} // namespace detail

// sample_lanes on 8 lanes (its contract; `lane_cells` holds 8 cells). The blend takes each
// corner's payload from the cell's converted copy (one multiply and add per corner and lane on
// all 8 channels, as add_texel's on its two halves), and the tz decode runs as irradiance_tz4 on
// each half of the lanes. Callers keep SH L1 (want_sh) on the SSE2 lanes.
TPROBE_RT_TARGET_EXACT8 inline unsigned Atlas::sample_lanes8(const float* pin, const float* nin, int lanes, float* rgb,
                                                             const SampleOptions& o, AtlasCell lane_cells[8]) const {
    using namespace detail;
    const float h = spacing_[0];
    alignas(32) float sx[8], sy[8], sz[8], nx[8], ny[8], nz[8];
    for (int l = 0; l < 8; ++l) {
        const int q = 3 * (l < lanes ? l : 0);
        sx[l] = pin[q], sy[l] = pin[q + 1], sz[l] = pin[q + 2], nx[l] = nin[q], ny[l] = nin[q + 1], nz[l] = nin[q + 2];
    }
    const __m256 Sx = _mm256_load_ps(sx), Sy = _mm256_load_ps(sy), Sz = _mm256_load_ps(sz);
    const __m256 Nx = _mm256_load_ps(nx), Ny = _mm256_load_ps(ny), Nz = _mm256_load_ps(nz);
    const __m256 S[3] = {Sx, Sy, Sz}, N[3] = {Nx, Ny, Nz};
    // sample_level: p = surface + n (bias h), g = p / h, its floor and fraction.
    const __m256 bias = _mm256_set1_ps(o.normal_bias * h), vh = _mm256_set1_ps(h);
    const __m256 P[3] = {_mm256_add_ps(Sx, _mm256_mul_ps(Nx, bias)), _mm256_add_ps(Sy, _mm256_mul_ps(Ny, bias)),
                         _mm256_add_ps(Sz, _mm256_mul_ps(Nz, bias))};
    const __m256 Gx = _mm256_div_ps(P[0], vh), Gy = _mm256_div_ps(P[1], vh), Gz = _mm256_div_ps(P[2], vh);
    const __m256 Fx = _mm256_floor_ps(Gx), Fy = _mm256_floor_ps(Gy), Fz = _mm256_floor_ps(Gz); // std::floor's bits (-0 stays -0)
    const __m256 limit = _mm256_set1_ps(0x1p29f), sign = _mm256_set1_ps(-0.0f);
    const unsigned in_range = unsigned(
        _mm256_movemask_ps(_mm256_and_ps(_mm256_and_ps(lt_x8(_mm256_andnot_ps(sign, Fx), limit), lt_x8(_mm256_andnot_ps(sign, Fy), limit)),
                                         lt_x8(_mm256_andnot_ps(sign, Fz), limit))));
    const __m256 Tx = _mm256_sub_ps(Gx, Fx), Ty = _mm256_sub_ps(Gy, Fy), Tz = _mm256_sub_ps(Gz, Fz);
    alignas(32) float tx[8], ty[8], tz[8];
    _mm256_store_ps(tx, Tx), _mm256_store_ps(ty, Ty), _mm256_store_ps(tz, Tz);
    // Integer bases (lanes out of range read as 0 and are dropped).
    alignas(32) std::int32_t bx[8], by[8], bz[8];
    const __m256 ok = lane_mask_x8(in_range);
    const __m256i Bx = _mm256_cvttps_epi32(_mm256_and_ps(ok, Fx)), By = _mm256_cvttps_epi32(_mm256_and_ps(ok, Fy)),
                  Bz = _mm256_cvttps_epi32(_mm256_and_ps(ok, Fz));
    _mm256_store_si256(reinterpret_cast<__m256i*>(bx), Bx);
    _mm256_store_si256(reinterpret_cast<__m256i*>(by), By);
    _mm256_store_si256(reinterpret_cast<__m256i*>(bz), Bz);
    // Each lane's cell: the previous lane's, any of the 8 held from earlier batches, or read into
    // one that no earlier lane of this batch uses (lane l's own first). Points in order meet the
    // same cells in different lanes from batch to batch.
    AtlasCell* cell[8];
    unsigned fast = 0, used = 0;
    for (int l = 0; l < lanes; ++l) {
        const std::int32_t base[3] = {bx[l], by[l], bz[l]};
        auto holds = [&](const AtlasCell& c) { return c.known && c.base[0] == base[0] && c.base[1] == base[1] && c.base[2] == base[2]; };
        cell[l] = l > 0 && holds(*cell[l - 1]) ? cell[l - 1] : nullptr;
        for (int k = 0; k < 8 && !cell[l]; ++k)
            if (holds(lane_cells[k])) cell[l] = &lane_cells[k], used |= 1u << k;
        if (!cell[l]) {
            int k = l;
            while (used >> k & 1u)
                k = (k + 1) & 7;
            read_cell(0, base, lane_cells[k]);
            cell[l] = &lane_cells[k], used |= 1u << k;
        }
        if (!(in_range >> l & 1) || cell[l]->empty) continue;
        const float presence = level_presence(tx[l], ty[l], tz[l], cell[l]->placed);
        if (presence > 0 && (levels_ == 1 || presence >= kLevelFullPresence)) fast |= 1u << l;
    }
    // The lanes apply the surface rule: points with less than a whole surface under them (open
    // air) go through the sampler.
    if (uses_surface_tools(o))
        for (int l = 0; l < lanes; ++l)
            if (fast >> l & 1u) {
                const Vec3f at{sx[l], sy[l], sz[l]};
                if (presence_in_cells(at, lane_cells, 8) < 1) fast &= ~(1u << l);
            }
    if (!fast) return 0;
    // Lanes not answered here compute on a fast lane's cell (their results are dropped).
    int first = 0;
    while (!(fast >> first & 1u))
        ++first;
    for (int l = 0; l < 8; ++l)
        if (!(fast >> l & 1u)) cell[l] = cell[first];
    // corner_weights (trilinear x backface, cut) per corner, the lanes side by side.
    const __m256 one = _mm256_set1_ps(1.0f), zero = _mm256_setzero_ps();
    const __m256 Wx[2] = {_mm256_sub_ps(one, Tx), Tx}, Wy[2] = {_mm256_sub_ps(one, Ty), Ty}, Wz[2] = {_mm256_sub_ps(one, Tz), Tz};
    __m256 wc[8], present[8], cut[8];
    __m256 w0 = zero;
    const __m256i valid8 = _mm256_setr_epi32(int(cell[0]->valid), int(cell[1]->valid), int(cell[2]->valid), int(cell[3]->valid),
                                             int(cell[4]->valid), int(cell[5]->valid), int(cell[6]->valid), int(cell[7]->valid));
    for (int c = 0; c < 8; ++c) {
        const int dx = c & 1, dy = c >> 1 & 1, dz = c >> 2 & 1;
        __m256 w = _mm256_mul_ps(_mm256_mul_ps(Wx[dx], Wy[dy]), Wz[dz]);
        cut[c] = zero;
        if (o.backface_weight) {
            const __m256 q[3] = {_mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(Bx, _mm256_set1_epi32(dx))), vh),
                                 _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(By, _mm256_set1_epi32(dy))), vh),
                                 _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(Bz, _mm256_set1_epi32(dz))), vh)};
            w = backface_x8(w, q, P, S, N, o.backface_floor, cut[c]);
        }
        wc[c] = w;
        const __m256i corner = _mm256_set1_epi32(1 << c);
        present[c] = _mm256_and_ps(gt_x8(w, zero), _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(valid8, corner), corner)));
        w0 = _mm256_add_ps(w0, _mm256_and_ps(present[c], w));
    }
    // resolve_weights: the visibility test of the present corners that are not cut, as seen from
    // the point lifted by visibility_start.
    __m256 wv[8], w1 = zero;
    if (o.visibility) {
        const __m256 lift = _mm256_set1_ps(o.visibility_start * h), inv_h = _mm256_set1_ps(1.0f / h);
        const __m256 Vx = _mm256_add_ps(Sx, _mm256_mul_ps(Nx, lift)), Vy = _mm256_add_ps(Sy, _mm256_mul_ps(Ny, lift)),
                     Vz = _mm256_add_ps(Sz, _mm256_mul_ps(Nz, lift));
        for (int c = 0; c < 8; ++c) {
            const __m256 tested = _mm256_andnot_ps(cut[c], present[c]);
            if (!_mm256_movemask_ps(tested)) {
                wv[c] = zero;
                continue;
            }
            alignas(32) float qx[8], qy[8], qz[8];
            const DecodedVisibility* entry[8];
            for (int l = 0; l < 8; ++l) {
                const ProbeView& v = cell[l]->views[c];
                qx[l] = v.position.x, qy[l] = v.position.y, qz[l] = v.position.z;
                entry[l] = cell[l]->decoded[c];
            }
            const __m256 Dx = _mm256_mul_ps(_mm256_sub_ps(Vx, _mm256_load_ps(qx)), inv_h),
                         Dy = _mm256_mul_ps(_mm256_sub_ps(Vy, _mm256_load_ps(qy)), inv_h),
                         Dz = _mm256_mul_ps(_mm256_sub_ps(Vz, _mm256_load_ps(qz)), inv_h);
            // visibility_weight's clear-octant shortcut, per lane.
            const unsigned ox = unsigned(_mm256_movemask_ps(lt_x8(Dx, zero))), oy = unsigned(_mm256_movemask_ps(lt_x8(Dy, zero))),
                           oz = unsigned(_mm256_movemask_ps(lt_x8(Dz, zero)));
            unsigned clear = 0;
            for (int l = 0; l < 8; ++l)
                clear |= (unsigned(cell[l]->views[c].clear) >> ((ox >> l & 1u) | (oy >> l & 1u) << 1 | (oz >> l & 1u) << 2) & 1u) << l;
            __m256 vis = one;
            if (clear != 0xFFu)
                vis = select_x8(lane_mask_x8(clear), one, visibility_x8(Dx, Dy, Dz, o.visibility_start, o.visibility_end, entry));
            wv[c] = _mm256_and_ps(tested, _mm256_mul_ps(wc[c], vis));
        }
    } else {
        for (int c = 0; c < 8; ++c)
            wv[c] = _mm256_and_ps(present[c], wc[c]);
    }
    for (int c = 0; c < 8; ++c)
        w1 = _mm256_add_ps(w1, wv[c]);
    const __m256 share = _mm256_div_ps(w1, select_x8(gt_x8(w0, zero), w0, one));
    __m256 answered = gt_x8(w0, zero);
    if (o.visibility) answered = _mm256_and_ps(answered, ge_x8(share, _mm256_set1_ps(kVisibleShareFallback)));
    fast &= unsigned(_mm256_movemask_ps(answered));
    if (!fast) return 0;
    const __m256 inv = _mm256_div_ps(one, select_x8(gt_x8(w1, zero), w1, one));
    // Each corner's weight in each lane, and whether it blends (w > 0): the blend adds +0 where it
    // does not, which leaves a sum that starts at +0 unchanged, as skipping the corner does.
    alignas(32) float weight[8][8];
    alignas(32) std::int32_t blends[8][8];
    for (int c = 0; c < 8; ++c) {
        _mm256_store_ps(weight[c], _mm256_mul_ps(wv[c], inv));
        _mm256_store_si256(reinterpret_cast<__m256i*>(blends[c]), _mm256_castps_si256(gt_x8(wv[c], zero)));
    }
    // blend_weights (level 0's share is 1, so w x 1 = w) and finish_blend, per lane.
    const DecodeMode mode = mode_of(o);
    const unsigned char* first_texture = irradiance_;
    const unsigned char* second_texture = irradiance_ + 8 * std::size_t(texels_);
    alignas(32) float blended[8][8]; // per lane: (v.xyz, Y, Co, Cg, Z, 0)
    for (int l = 0; l < 8; ++l) {
        __m256 acc = zero;
        if (fast >> l & 1u) {
            AtlasCell& at = *cell[l];
            if (!at.payload_known) convert_cell_x8(first_texture, second_texture, inv_exposure_, at);
            for (int c = 0; c < 8; ++c) {
                const __m256 w = _mm256_set1_ps(weight[c][l] * 1.0f);
                const __m256 blend = _mm256_castsi256_ps(_mm256_set1_epi32(blends[c][l]));
                acc = _mm256_add_ps(acc, _mm256_and_ps(blend, _mm256_mul_ps(_mm256_load_ps(at.payload[c]), w)));
            }
        }
        _mm256_store_ps(blended[l], acc);
    }
    if (mode.want_zonal) { // finish_blend's tz decode (remaining is 0: no renormalisation), four lanes at a time
        for (int half = 0; half < 2; ++half) {
            alignas(16) float col[7][4];
            for (int k = 0; k < 7; ++k)
                for (int l = 0; l < 4; ++l)
                    col[k][l] = blended[4 * half + l][k];
            const __m128 v[3] = {_mm_load_ps(col[0]), _mm_load_ps(col[1]), _mm_load_ps(col[2])};
            const __m128 n4[3] = {_mm_load_ps(nx + 4 * half), _mm_load_ps(ny + 4 * half), _mm_load_ps(nz + 4 * half)};
            __m128 e[3];
            const int rare = irradiance_tz4(v, _mm_load_ps(col[3]), _mm_load_ps(col[4]), _mm_load_ps(col[5]), _mm_load_ps(col[6]), n4, e);
            alignas(16) float out[3][4];
            for (int k = 0; k < 3; ++k)
                _mm_store_ps(out[k], e[k]);
            for (int j = 0; j < 4; ++j) {
                const int l = 4 * half + j;
                if (l >= lanes || !(fast >> l & 1u)) continue;
                const float* b = blended[l];
                if (rare >> j & 1) {
                    const Vec3f x =
                        irradiance_rgb(mode.decode, TVectorf{{b[0], b[1], b[2]}, b[3], b[4], b[5]}, b[6], Vec3f{nx[l], ny[l], nz[l]});
                    rgb[3 * l] = x.x, rgb[3 * l + 1] = x.y, rgb[3 * l + 2] = x.z;
                } else
                    for (int k = 0; k < 3; ++k)
                        rgb[3 * l + k] = out[k][j];
            }
        }
    } else {
        for (int l = 0; l < lanes; ++l) {
            if (!(fast >> l & 1u)) continue;
            const float* b = blended[l];
            finish_blend(TVectorf{{b[0], b[1], b[2]}, b[3], b[4], b[5]}, b[6], SHL1RGB<float>{}, 1.0f, 0.0f, Vec3f{nx[l], ny[l], nz[l]},
                         mode.decode, false, false, rgb + 3 * l);
        }
    }
    return fast;
}
#endif

} // namespace rt
} // namespace tprobe
