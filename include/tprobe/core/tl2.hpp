// tprobe: `tl2`, the T-vector extended to SH L2 colour: 22 bytes beside the T-vector's 12 (half).
//
// A probe's SH L2 radiance in YCoCg (color.hpp) has 27 coefficients. Six of them are the T-vector:
// luma L0 and L1 are (Y, v) and chroma L0 is (Co, Cg), up to the basis constants (sh.hpp):
//     c_Y0 = Y0 Y,  (c_Y1, c_Y2, c_Y3) = Y1 (v.y, v.z, v.x),  c_Co0 = Y0 Co,  c_Cg0 = Y0 Cg.
// `tl2` keeps those six as the record's T-vector and stores the other 21 (chroma L1, 3 + 3, and the
// L2 band of luma and both chromas, 5 + 5 + 5) in 8 bits each, as ratios to c_Y0 with two
// power-of-two scales per probe, one for luma L2 and one for the 16 chroma terms: 34 bytes a probe
// with a half T-vector. Engines store SH L1 the same way (8-bit ratios beside a half L0, as Unity's
// adaptive probe volumes do). The ratios are bounded for non-negative radiance: per channel
// |c_lm| <= (max |Y_lm| / Y0) c_00, so |c_Y2m / c_Y0| <= sqrt(5) (max |Y_2m| = 2 sqrt(5/16pi)), and
// since |Co| <= 4 Y and |Cg| <= 2 Y the chroma ratios stay below 4 sqrt(5); a scale 2^e with e in
// [kTl2MinExponent, kTl2MinExponent + 15] covers both.
//
//   bytes 0-20   int8 q[21] in kTl2Slots order: q = round(127 x / (2^e c_Y0)), -127..127
//   byte 21      e_luma - kTl2MinExponent in bits 0-3 (c_Y4..8), e_chroma - kTl2MinExponent in bits 4-7
//
// The ratios are taken against c_Y0 of the T-vector as a reader sees it (after the file's precision
// and exposure), so that each decoded coefficient is the 8-bit value nearest to the baked one.
// Irradiance is SH L2's linear reconstruction in each of Y, Co and Cg (tl2_irradiance): the rung
// keeps colour that changes with direction and SH L2's luma. A lookup decodes each probe to its
// 27 coefficients before blending them, so the blend stays linear (a texture unit filtering the
// 8-bit ratios themselves would not be).
#pragma once

#include "color.hpp"
#include "sh.hpp"
#include "tvector.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

constexpr int kTl2Bytes = 22;        // beside the T-vector
constexpr int kTl2Quantised = 21;
constexpr int kTl2MinExponent = -11; // 4 bits: 2^-11 .. 2^4

// The 21 quantised coefficients in storage order: (channel 0 Y, 1 Co, 2 Cg; SH index).
struct Tl2Slot {
    int channel, index;
};
inline constexpr Tl2Slot kTl2Slots[kTl2Quantised] = {{1, 1}, {1, 2}, {1, 3}, {2, 1}, {2, 2}, {2, 3}, {0, 4}, {0, 5}, {0, 6}, {0, 7}, {0, 8},
                                                    {1, 4}, {1, 5}, {1, 6}, {1, 7}, {1, 8}, {2, 4}, {2, 5}, {2, 6}, {2, 7}, {2, 8}};
// Slots 6..10 (c_Y4..8) take the luma scale; the others the chroma scale.
constexpr bool tl2_luma_slot(int k) { return k >= 6 && k <= 10; }

// SH L2 radiance in YCoCg: for each of the 9 coefficients, (Y, Co, Cg) of its RGB triple (linear).
template <typename Real> inline void sh2_to_ycocg(const SHL2RGB<Real>& s, Real out[3][9]) {
    for (int i = 0; i < 9; ++i) {
        const BasicYCoCg<Real> c = rgb_to_ycocg(s.c[i]);
        out[0][i] = c.Y, out[1][i] = c.Co, out[2][i] = c.Cg;
    }
}

// The T-vector's six coefficients (the header's first paragraph).
inline void tl2_tvector_coefficients(const TVectorf& t, float ycc[3][9]) {
    const float y0 = float(sh::kY0), y1 = float(sh::kY1);
    ycc[0][0] = y0 * t.Y;
    ycc[0][1] = y1 * t.v.y, ycc[0][2] = y1 * t.v.z, ycc[0][3] = y1 * t.v.x;
    ycc[1][0] = y0 * t.Co;
    ycc[2][0] = y0 * t.Cg;
}

// The smallest exponent in range with 2^e >= m (m >= 0; NaN takes the largest).
inline int tl2_exponent(float m) {
    int e = kTl2MinExponent;
    while (e < kTl2MinExponent + 15 && !(std::ldexp(1.0f, e) >= m)) ++e;
    return e;
}

// Encodes a probe's SH L2 RGB radiance `sh` against `stored`, its T-vector as a reader sees it.
inline void encode_tl2(const TVectorf& stored, const SHL2RGB<float>& sh, unsigned char out[kTl2Bytes]) {
    const float c_y0 = float(sh::kY0) * stored.Y;
    float ycc[3][9];
    sh2_to_ycocg(sh, ycc);
    float luma_max = 0, chroma_max = 0;
    for (int k = 0; k < kTl2Quantised; ++k) {
        const float a = c_y0 > 0 ? std::fabs(ycc[kTl2Slots[k].channel][kTl2Slots[k].index]) / c_y0 : 0.0f;
        if (tl2_luma_slot(k)) luma_max = std::fmax(luma_max, a);
        else chroma_max = std::fmax(chroma_max, a);
    }
    const int el = tl2_exponent(luma_max), ec = tl2_exponent(chroma_max);
    for (int k = 0; k < kTl2Quantised; ++k) {
        const float scale = std::ldexp(1.0f, tl2_luma_slot(k) ? el : ec) * c_y0;
        float x = scale > 0 ? ycc[kTl2Slots[k].channel][kTl2Slots[k].index] / scale * 127.0f : 0.0f;
        x = std::isfinite(x) ? std::nearbyint(x > 127.0f ? 127.0f : (x < -127.0f ? -127.0f : x)) : 0.0f;
        out[k] = static_cast<unsigned char>(static_cast<std::int8_t>(x));
    }
    out[21] = static_cast<unsigned char>((el - kTl2MinExponent) | ((ec - kTl2MinExponent) << 4));
}

// The 27 coefficients (YCoCg, SH L2) of a probe: its T-vector `t` and its stored bytes.
inline void decode_tl2(const TVectorf& t, const unsigned char in[kTl2Bytes], float ycc[3][9]) {
    tl2_tvector_coefficients(t, ycc);
    const int el = (in[21] & 15) + kTl2MinExponent, ec = (in[21] >> 4) + kTl2MinExponent;
    const float luma_step = std::ldexp(ycc[0][0], el) * (1.0f / 127.0f), chroma_step = std::ldexp(ycc[0][0], ec) * (1.0f / 127.0f);
    for (int k = 0; k < kTl2Quantised; ++k)
        ycc[kTl2Slots[k].channel][kTl2Slots[k].index] =
            float(static_cast<std::int8_t>(in[k])) * (tl2_luma_slot(k) ? luma_step : chroma_step);
}

// RGB irradiance from (blended) YCoCg SH L2 coefficients: SH L2's linear reconstruction in each of
// Y, Co and Cg (Ramamoorthi and Hanrahan 2001; sh.hpp), back to RGB, each channel clamped at 0.
template <typename Real> inline BasicVec3<Real> tl2_irradiance(const Real ycc[3][9], const BasicVec3<Real>& n) {
    Real y[9];
    sh::eval_basis9(n, y);
    Real e[3] = {0, 0, 0};
    for (int i = 0; i < 9; ++i) {
        const Real a = Real(sh::band_A(sh::band_of(i))) * y[i];
        for (int c = 0; c < 3; ++c) e[c] += ycc[c][i] * a;
    }
    const BasicVec3<Real> rgb = ycocg_to_rgb(BasicYCoCg<Real>{e[0], e[1], e[2]});
    return {rgb.x > Real(0) ? rgb.x : Real(0), rgb.y > Real(0) ? rgb.y : Real(0), rgb.z > Real(0) ? rgb.z : Real(0)};
}

} // namespace tprobe
