// tprobe: `tl2`, the T-vector extended to SH L2 colour: 22 bytes beside the T-vector's 12 (half).
//
// A probe's SH L2 radiance in YCoCg (color.hpp) has 27 coefficients. Six of them are the T-vector:
// luma L0 and L1 are (Y, v) and chroma L0 is (Co, Cg), up to the basis constants (sh.hpp):
//     c_Y0 = Y0 Y,  (c_Y1, c_Y2, c_Y3) = Y1 (v.y, v.z, v.x),  c_Co0 = Y0 Co,  c_Cg0 = Y0 Cg.
// `tl2` keeps those six as the record's T-vector and stores the other 21 (chroma L1, 3 + 3, and the
// L2 band of luma and both chromas, 5 + 5 + 5) in 8 bits each, as ratios to c_Y0 with one
// power-of-two scale per channel (luma L2, Co, Cg): 34 bytes a probe with a half T-vector. Engines
// store SH L1 the same way (8-bit ratios beside a half L0, as Unity's adaptive probe volumes do).
// Each channel has its own scale because the chromas differ by orders of magnitude (a bluish
// studio: |Co| ratios to 0.37, |Cg| below 0.014), and one shared scale quantises the smaller to
// noise. The ratios are bounded for non-negative radiance: per channel |c_lm| <= (max |Y_lm| /
// Y0) c_00, so |c_Y2m / c_Y0| <= sqrt(5) (max |Y_2m| = 2 sqrt(5/16pi)), and since |Co| <= 4 Y and
// |Cg| <= 2 Y the chroma ratios stay below 4 sqrt(5) and 2 sqrt(5); the largest scales hold them.
//
//   bytes 0-20   int8 q[21] in kTl2Slots order: q = round(127 x / (2^e c_Y0)), -127..127
//   byte 21      scale codes k: luma L2 in bits 0-2 (e = -5 + k), Co in bits 3-5 (e = -10 + 2k),
//                Cg in bits 6-7 (e = -9 + 4k)
//
// The runtime's `sh2` channel stores the same 21 coefficients unquantised, as plain scalars in the
// file's precision (sh2_scalars, sh2_coefficients): SH L2 itself beside the T-vector, decoded by
// SH L2's linear reconstruction (sh2_irradiance_ycocg).
//
// The ratios are taken against c_Y0 of the T-vector as a reader sees it (after the file's precision
// and exposure), so that each decoded coefficient is the 8-bit value nearest to the baked one.
// A lookup decodes each probe to its 27 coefficients before blending them, so the blend stays
// linear (a texture unit filtering the 8-bit ratios themselves would not be). Irradiance
// (tl2_irradiance) is SH L2's reconstruction per RGB channel with the channel's dominant light
// shaded exactly: SH L2's luma and colour where light is broad, exact for a single light.
#pragma once

#include "color.hpp"
#include "sh.hpp"
#include "tvector.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

constexpr int kTl2Bytes = 22; // beside the T-vector
constexpr int kTl2Quantised = 21;

// The 21 quantised coefficients in storage order: (channel 0 Y, 1 Co, 2 Cg; SH index).
struct Tl2Slot {
    int channel, index;
};
inline constexpr Tl2Slot kTl2Slots[kTl2Quantised] = {{1, 1}, {1, 2}, {1, 3}, {2, 1}, {2, 2}, {2, 3}, {0, 4}, {0, 5}, {0, 6}, {0, 7}, {0, 8},
                                                     {1, 4}, {1, 5}, {1, 6}, {1, 7}, {1, 8}, {2, 4}, {2, 5}, {2, 6}, {2, 7}, {2, 8}};

// Each channel's quantised coefficients share one scale 2^e (the channel is kTl2Slots' channel):
// luma L2 in bits 0-2 of byte 21 (e = -5 + code), Co in bits 3-5 (e = -10 + 2 code), Cg in bits
// 6-7 (e = -9 + 4 code). Luma's ratios stay below sqrt(5), Co's below 4 sqrt(5) and Cg's below
// 2 sqrt(5), so the largest scales (4, 16 and 8) hold them.
inline constexpr int kTl2ScaleBase[3] = {-5, -10, -9};
inline constexpr int kTl2ScaleStep[3] = {1, 2, 4};
inline constexpr int kTl2ScaleCodes[3] = {8, 8, 4};
inline constexpr int kTl2ScaleShift[3] = {0, 3, 6};
constexpr int tl2_scale_exponent(int channel, int code) {
    return kTl2ScaleBase[channel] + kTl2ScaleStep[channel] * code;
}
constexpr int tl2_scale_code(unsigned char scales, int channel) {
    return (scales >> kTl2ScaleShift[channel]) & (kTl2ScaleCodes[channel] - 1);
}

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

// The T-vector of an RGB SH radiance's bands 0 and 1, luma-weighted as a probe's own: per channel
// Y = c_0 / Y0 and v = (c_3, c_1, c_2) / Y1 (sh.hpp's order y, z, x), then v's luma and (Y, Co,
// Cg) from the channels' Y. The inverse of tl2_tvector_coefficients on a grey radiance.
template <typename Real, int N> inline BasicTVector<Real> tvector_of_sh(const SHRGB<Real, N>& s) {
    static_assert(N >= 4, "bands 0 and 1");
    BasicVec3<Real> Y{}, v[3];
    for (int ch = 0; ch < 3; ++ch) {
        Y[ch] = s.c[0][ch] / Real(sh::kY0);
        v[ch] = BasicVec3<Real>{s.c[3][ch], s.c[1][ch], s.c[2][ch]} / Real(sh::kY1);
    }
    const BasicYCoCg<Real> ycc = rgb_to_ycocg(Y);
    return BasicTVector<Real>{v[0] * Real(0.25) + v[1] * Real(0.5) + v[2] * Real(0.25), ycc.Y, ycc.Co, ycc.Cg};
}

// The 21 coefficients beside the T-vector's six, in kTl2Slots order, from YCoCg SH L2 (the sh2
// channel's scalars).
template <typename Real> inline void sh2_scalars(const Real ycc[3][9], Real out[kTl2Quantised]) {
    for (int k = 0; k < kTl2Quantised; ++k)
        out[k] = ycc[kTl2Slots[k].channel][kTl2Slots[k].index];
}
// The 27 coefficients (YCoCg, SH L2) of a probe: its T-vector `t` and its 21 sh2 scalars.
inline void sh2_coefficients(const TVectorf& t, const float s[kTl2Quantised], float ycc[3][9]) {
    tl2_tvector_coefficients(t, ycc);
    for (int k = 0; k < kTl2Quantised; ++k)
        ycc[kTl2Slots[k].channel][kTl2Slots[k].index] = s[k];
}
// RGB irradiance from YCoCg SH L2 coefficients by SH L2's linear reconstruction (Ramamoorthi and
// Hanrahan 2001, sh.hpp's sh_irradiance_linear): the coefficients back to RGB (the conversion is
// linear), E = sum_l A_l sum_m c_lm Y_lm(n) per channel, each clamped at 0.
template <typename Real> inline BasicVec3<Real> sh2_irradiance_ycocg(const Real ycc[3][9], const BasicVec3<Real>& n) {
    SHL2RGB<Real> s;
    for (int i = 0; i < 9; ++i)
        s.c[i] = ycocg_to_rgb(BasicYCoCg<Real>{ycc[0][i], ycc[1][i], ycc[2][i]});
    return sh_irradiance_linear(s, n);
}

// The smallest code of `channel` whose scale 2^e >= m (m >= 0; NaN takes the largest).
inline int tl2_scale_code_for(int channel, float m) {
    int k = 0;
    while (k < kTl2ScaleCodes[channel] - 1 && !(std::ldexp(1.0f, tl2_scale_exponent(channel, k)) >= m))
        ++k;
    return k;
}

// Encodes a probe's SH L2 RGB radiance `sh` against `stored`, its T-vector as a reader sees it.
inline void encode_tl2(const TVectorf& stored, const SHL2RGB<float>& sh, unsigned char out[kTl2Bytes]) {
    const float c_y0 = float(sh::kY0) * stored.Y;
    float ycc[3][9];
    sh2_to_ycocg(sh, ycc);
    float largest[3] = {0, 0, 0};
    for (int k = 0; k < kTl2Quantised; ++k) {
        const Tl2Slot s = kTl2Slots[k];
        const float a = c_y0 > 0 ? std::fabs(ycc[s.channel][s.index]) / c_y0 : 0.0f;
        largest[s.channel] = std::fmax(largest[s.channel], a);
    }
    int code[3];
    for (int c = 0; c < 3; ++c)
        code[c] = tl2_scale_code_for(c, largest[c]);
    for (int k = 0; k < kTl2Quantised; ++k) {
        const Tl2Slot s = kTl2Slots[k];
        const float scale = std::ldexp(1.0f, tl2_scale_exponent(s.channel, code[s.channel])) * c_y0;
        float x = scale > 0 ? ycc[s.channel][s.index] / scale * 127.0f : 0.0f;
        x = std::isfinite(x) ? std::nearbyint(x > 127.0f ? 127.0f : (x < -127.0f ? -127.0f : x)) : 0.0f;
        out[k] = static_cast<unsigned char>(static_cast<std::int8_t>(x));
    }
    out[21] = static_cast<unsigned char>(code[0] << kTl2ScaleShift[0] | code[1] << kTl2ScaleShift[1] | code[2] << kTl2ScaleShift[2]);
}

// The 27 coefficients (YCoCg, SH L2) of a probe: its T-vector `t` and its stored bytes.
inline void decode_tl2(const TVectorf& t, const unsigned char in[kTl2Bytes], float ycc[3][9]) {
    tl2_tvector_coefficients(t, ycc);
    float step[3];
    for (int c = 0; c < 3; ++c)
        step[c] = std::ldexp(ycc[0][0], tl2_scale_exponent(c, tl2_scale_code(in[21], c))) * (1.0f / 127.0f);
    for (int k = 0; k < kTl2Quantised; ++k)
        ycc[kTl2Slots[k].channel][kTl2Slots[k].index] = float(static_cast<std::int8_t>(in[k])) * step[kTl2Slots[k].channel];
}

// One channel's irradiance from its SH L2 coefficients c (yn: the basis at the normal n).
//
// SH L2's linear reconstruction (Ramamoorthi and Hanrahan 2001) truncates the clamped cosine after
// band 2, so it is wrong for concentrated light: a single light at grazing incidence comes out
// 1.7x too bright and the far side rings. The decode takes the channel's dominant light back out.
// With a lobe of power P along d (the L1 direction) over an ambient, the lobe's Legendre moments
// a_l = int L P_l(w . d) / P give L1 = P a_1 and zonal L2 along d = P a_2; a von Mises-Fisher lobe
// has a_l ~ a_1^(l(l+1)/2), so ratio = a_2 / a_1 = a_1^2, P = |L1| / sqrt(ratio) (at most L0), and
// the first band the truncation drops, l = 4, carries a_4 = a_1^10 = ratio^5. The lobe's missing
// bands are added as P ratio^5 times a single light's (its exact clamped cosine minus its SH L2
// reconstruction, 1/4 + mu/2 + 5/32 (3 mu^2 - 1) at mu = n . d): exact for one light over any
// ambient (ratio 1), nothing for a broad lobe (ratio near 0, where SH L2 is already right).
// A single light's ratio read back from 8-bit L2 is 1 within about 2%: ratios from 0.98 up count as
// one light (the ratio is divided by 0.98), so a single light stays exact after quantisation.
constexpr float kTl2SingleLight = 0.98f;
template <typename Real> inline Real tl2_channel_irradiance(const Real c[9], const Real yn[9], const BasicVec3<Real>& n) {
    Real e = 0;
    for (int i = 0; i < 9; ++i)
        e += c[i] * (Real(sh::band_A(sh::band_of(i))) * yn[i]);
    const Real inv_y1 = Real(1 / sh::kY1);
    const BasicVec3<Real> l1{c[3] * inv_y1, c[1] * inv_y1, c[2] * inv_y1}; // sum of I d (tvector.hpp's v)
    const Real len = std::sqrt(l1.x * l1.x + l1.y * l1.y + l1.z * l1.z);
    if (!(len > Real(0))) return e;
    const BasicVec3<Real> d{l1.x / len, l1.y / len, l1.z / len};
    Real yd[9];
    sh::eval_basis9(d, yd);
    // int L P_2(w . d) = (4 pi / 5) sum_m c_2m Y_2m(d) (the addition theorem).
    const Real zonal = (c[4] * yd[4] + c[5] * yd[5] + c[6] * yd[6] + c[7] * yd[7] + c[8] * yd[8]) * Real(4 * 3.14159265358979323846 / 5);
    const Real single = len * Real(kTl2SingleLight);
    const Real ratio = zonal < single ? zonal / single : Real(1);
    if (!(ratio > Real(0))) return e;
    const Real l0 = c[0] * Real(1 / sh::kY0);
    Real power = len / std::sqrt(ratio);
    if (power > l0) power = l0;
    const Real r2 = ratio * ratio;
    const Real missing = power * (r2 * r2 * ratio);
    const Real mu = n.x * d.x + n.y * d.y + n.z * d.z;
    const Real clamped = mu > Real(0) ? mu : Real(0);
    const Real truncated = Real(0.25) + Real(0.5) * mu + Real(0.15625) * (Real(3) * mu * mu - Real(1));
    return e + missing * (clamped - truncated);
}

// RGB irradiance from (blended) YCoCg SH L2 coefficients: back to RGB coefficients (linear), each
// channel decoded alone (tl2_channel_irradiance) and clamped at 0.
template <typename Real> inline BasicVec3<Real> tl2_irradiance(const Real ycc[3][9], const BasicVec3<Real>& n) {
    Real yn[9];
    sh::eval_basis9(n, yn);
    Real rgb[3][9];
    for (int i = 0; i < 9; ++i) {
        const BasicVec3<Real> c = ycocg_to_rgb(BasicYCoCg<Real>{ycc[0][i], ycc[1][i], ycc[2][i]});
        rgb[0][i] = c.x, rgb[1][i] = c.y, rgb[2][i] = c.z;
    }
    Real e[3];
    for (int c = 0; c < 3; ++c) {
        e[c] = tl2_channel_irradiance(rgb[c], yn, n);
        if (!(e[c] > Real(0))) e[c] = 0;
    }
    return {e[0], e[1], e[2]};
}

} // namespace tprobe
