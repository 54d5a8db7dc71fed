// tprobe: real spherical-harmonic baselines (SH L1, SH L2, ZH3), RGB.
//
// Basis and sign convention (documented once, used everywhere): real SH without the Condon-Shortley
// phase, index i = l*l + l + m, evaluated on a unit direction (x, y, z) in world axes:
//   Y0  =  1/(2 sqrt(pi))
//   Y1  =  sqrt(3/(4pi)) y      Y2 = sqrt(3/(4pi)) z        Y3 = sqrt(3/(4pi)) x
//   Y4  =  sqrt(15/pi)/2 xy     Y5 = sqrt(15/pi)/2 yz       Y6 = sqrt(5/pi)/4 (3z^2 - 1)
//   Y7  =  sqrt(15/pi)/2 xz     Y8 = sqrt(15/pi)/4 (x^2 - y^2)
// Projection: c_i = integral L(w) Y_i(w) dw, estimated as sum over samples of L Y_i(d) / pdf / n.
// Irradiance (Ramamoorthi & Hanrahan 2001, Funk-Hecke with the clamped cosine):
//   E(N) = sum_l A_l sum_m c_lm Y_lm(N),  A0 = pi, A1 = 2pi/3, A2 = pi/4.
#pragma once

#include "color.hpp"
#include "tvector.hpp"
#include "vec3.hpp"

#include <cmath>

namespace tprobe {
namespace sh {

using tprobe::kPi;
constexpr double kY0 = 0.28209479177387814347;  // 1/(2 sqrt(pi))
constexpr double kY1 = 0.48860251190291992159;  // sqrt(3/(4pi))
constexpr double kY2a = 1.09254843059207907054; // sqrt(15/pi)/2
constexpr double kY2b = 0.31539156525252000603; // sqrt(5/pi)/4
constexpr double kY2c = 0.54627421529603953527; // sqrt(15/pi)/4
constexpr double kA0 = kPi;
constexpr double kA1 = 2.0 * kPi / 3.0;
constexpr double kA2 = kPi / 4.0;

template <typename Real> inline void eval_basis9(const BasicVec3<Real>& d, Real out[9]) {
    const Real x = d.x, y = d.y, z = d.z;
    out[0] = Real(kY0);
    out[1] = Real(kY1) * y;
    out[2] = Real(kY1) * z;
    out[3] = Real(kY1) * x;
    out[4] = Real(kY2a) * x * y;
    out[5] = Real(kY2a) * y * z;
    out[6] = Real(kY2b) * (Real(3) * z * z - Real(1));
    out[7] = Real(kY2a) * x * z;
    out[8] = Real(kY2c) * (x * x - y * y);
}
inline constexpr int band_of(int i) {
    return i < 1 ? 0 : (i < 4 ? 1 : 2);
}
inline constexpr double band_A(int l) {
    return l == 0 ? kA0 : (l == 1 ? kA1 : kA2);
}

} // namespace sh

// N coefficients (4 for L1, 9 for L2) of RGB radiance.
template <typename Real, int N> struct SHRGB {
    static_assert(N == 4 || N == 9, "SH L1 (4) or L2 (9)");
    BasicVec3<Real> c[N]{};

    constexpr SHRGB& operator+=(const SHRGB& o) {
        for (int i = 0; i < N; ++i)
            c[i] += o.c[i];
        return *this;
    }
    constexpr SHRGB operator*(Real s) const {
        SHRGB r;
        for (int i = 0; i < N; ++i)
            r.c[i] = c[i] * s;
        return r;
    }
    template <typename Other> SHRGB<Other, N> cast() const {
        SHRGB<Other, N> r;
        for (int i = 0; i < N; ++i)
            r.c[i] = BasicVec3<Other>(c[i]);
        return r;
    }
};
template <typename Real> using SHL1RGB = SHRGB<Real, 4>;
template <typename Real> using SHL2RGB = SHRGB<Real, 9>;

// Adds one sample of rgb radiance with weight w from the direction whose basis values are y
// (sh::eval_basis9): for a caller that adds the same direction to several sums.
template <typename Real, int N> inline void sh_add_basis(SHRGB<Real, N>& s, const BasicVec3<Real>& rgb, const Real y[9], Real w) {
    for (int i = 0; i < N; ++i)
        s.c[i] += rgb * (w * y[i]);
}

// Adds one sample of rgb radiance from unit direction dir with weight w (= 1/(pdf n)).
template <typename Real, int N>
inline void sh_project_add(SHRGB<Real, N>& s, const BasicVec3<Real>& rgb, const BasicVec3<Real>& dir, Real w) {
    Real y[9];
    sh::eval_basis9(dir, y);
    sh_add_basis(s, rgb, y, w);
}

template <typename Real> inline SHL1RGB<Real> truncate_l1(const SHL2RGB<Real>& s) {
    SHL1RGB<Real> r;
    for (int i = 0; i < 4; ++i)
        r.c[i] = s.c[i];
    return r;
}

// Linear reconstruction E(N) = sum A_l c_lm Y_lm(N), each channel clamped at 0.
template <typename Real, int N> inline BasicVec3<Real> sh_irradiance_linear(const SHRGB<Real, N>& s, const BasicVec3<Real>& n) {
    Real y[9];
    sh::eval_basis9(n, y);
    BasicVec3<Real> e{};
    for (int i = 0; i < N; ++i)
        e += s.c[i] * (Real(sh::band_A(sh::band_of(i))) * y[i]);
    return {e.x > 0 ? e.x : Real(0), e.y > 0 ? e.y : Real(0), e.z > 0 ? e.z : Real(0)};
}

// One channel's L1 as the T-vector quantities (Y = integral of L, v = integral of L w):
// c0 = Y Y0 and c_{1m} = kY1 v_m, so Y = c0 / Y0 and v = (c3, c1, c2) / kY1.
template <typename Real> inline void sh_l1_channel_to_yv(const SHL1RGB<Real>& s, int ch, Real& Y, BasicVec3<Real>& v) {
    Y = s.c[0][ch] / Real(sh::kY0);
    v = BasicVec3<Real>{s.c[3][ch], s.c[1][ch], s.c[2][ch]} / Real(sh::kY1);
}

// SH L1 with Hazel's non-linear reconstruction applied per channel, in the same units as the
// T-vector decode (mean over normals = Y/4, not the 1.13x-too-bright raw-coefficient version).
template <typename Real> inline BasicVec3<Real> sh_l1_irradiance_geomerics(const SHL1RGB<Real>& s, const BasicVec3<Real>& n) {
    BasicVec3<Real> e{};
    for (int ch = 0; ch < 3; ++ch) {
        Real Y;
        BasicVec3<Real> v;
        sh_l1_channel_to_yv(s, ch, Y, v);
        e[ch] = (Y > Real(0) && std::isfinite(Y)) ? Y * decode_ratio(Decode::geomerics, v / Y, n) : Real(0);
    }
    return e;
}

// ZH3 (Roughton, Pouilly, Heitz et al., "ZH3: Quadratic Zonal Harmonics", i3D 2024): L1 plus one
// zonal L2 coefficient per channel around the luminance L1 axis a. The zonal harmonic of degree 2
// around a is Z(w) = sqrt(5/(4pi)) P2(a.w); by the addition theorem its coefficient is
// z = sqrt(4pi/5) sum_m c_2m Y_2m(a), so ZH3 is computed exactly from the L2 projection.
template <typename Real> struct ZH3RGB {
    SHL1RGB<Real> l1{};
    BasicVec3<Real> zonal{};
};

template <typename Real> inline BasicVec3<Real> zh3_axis(const SHL1RGB<Real>& l1) {
    const BasicVec3<Real> a{luma(l1.c[3]), luma(l1.c[1]), luma(l1.c[2])};
    const Real len = length(a);
    return len > Real(0) ? a / len : BasicVec3<Real>{0, 0, 1};
}

// The zonal coefficient around a given unit axis a: z = sqrt(4pi/5) sum_m c_2m Y_2m(a), linear in
// the coefficients, so the zonal part of a sum of radiances around one axis is the sum of theirs.
template <typename Real> inline BasicVec3<Real> zh3_zonal_along(const SHL2RGB<Real>& s, const BasicVec3<Real>& a) {
    Real y[9];
    sh::eval_basis9(a, y);
    const Real k = Real(std::sqrt(4.0 * sh::kPi / 5.0));
    BasicVec3<Real> zonal{};
    for (int i = 4; i < 9; ++i)
        zonal += s.c[i] * (k * y[i]);
    return zonal;
}

// The SH L2 of the exact part of a probe's payload (ProbeRecord::delta), rebuilt from its T-vector
// d: RGB light ycocg_to_rgb(d.Y, d.Co, d.Cg) spread uniformly over a cap about d.v with the part's
// mean cosine (below). One delta light reaching the probe gives d = (E_Y dir, E_Y, E_Co, E_Cg), a
// cap of zero size, so this is its own projection (to rounding); an area light's direct part or
// several lights give a model, which the denoiser subtracts and adds back alike, so the model
// only decides what the filter sees. Zero where d.v = 0.
template <typename Real> inline SHL2RGB<Real> delta_light_sh(const BasicTVector<Real>& d) {
    SHL2RGB<Real> s{};
    const Real len = length(d.v);
    if (!(len > Real(0))) return s;
    sh_project_add(s, ycocg_to_rgb(BasicYCoCg<Real>{d.Y, d.Co, d.Cg}), d.v / len, Real(1));
    // With |v| < Y (an area light, or lights from several directions) the model is a uniform cap
    // about v with the same mean cosine r = |v| / Y: cos(half-angle) c = 2r - 1, and a cap's zonal
    // coefficients relative to a point's are 1, r and c (1 + c) / 2 = r (2r - 1) for l = 0, 1, 2
    // (2 pi times the integral of P_l over [c, 1], over the cap's solid angle 2 pi (1 - c)). So
    // L0 and L1 are exact for any part, L2 exact for one direction (r = 1).
    const Real r = d.Y > Real(0) ? std::min(Real(1), len / d.Y) : Real(1);
    if (r < Real(1)) {
        const Real f2 = r * (Real(2) * r - Real(1));
        for (int c = 1; c < 4; ++c)
            s.c[c] = s.c[c] * r;
        for (int c = 4; c < 9; ++c)
            s.c[c] = s.c[c] * f2;
    }
    return s;
}

template <typename Real> inline ZH3RGB<Real> zh3_from_l2(const SHL2RGB<Real>& s) {
    ZH3RGB<Real> z;
    z.l1 = truncate_l1(s);
    z.zonal = zh3_zonal_along(s, zh3_axis(z.l1));
    return z;
}

// The T-vector's zonal scalar Z = integral of luma(L) P2(a.w) (tvector.hpp) from ZH3's zonal
// coefficients: the axes agree (v is the luma L1 direction), z_2 = sqrt(5/4pi) Z per channel, and
// luma is linear, so Z = sqrt(4pi/5) luma(zonal).
template <typename Real> inline Real tvector_zonal_from_zh3(const BasicVec3<Real>& zonal) {
    return Real(1.5853309190424044) * luma(zonal);
}

template <typename Real> inline BasicVec3<Real> zh3_irradiance(const ZH3RGB<Real>& z, const BasicVec3<Real>& n) {
    Real y[9];
    sh::eval_basis9(n, y);
    BasicVec3<Real> e{};
    for (int i = 0; i < 4; ++i)
        e += z.l1.c[i] * (Real(sh::band_A(sh::band_of(i))) * y[i]);
    const Real t = dot(zh3_axis(z.l1), n);
    const Real zb = Real(std::sqrt(5.0 / (4.0 * sh::kPi))) * Real(0.5) * (Real(3) * t * t - Real(1));
    e += z.zonal * (Real(sh::kA2) * zb);
    return {e.x > 0 ? e.x : Real(0), e.y > 0 ? e.y : Real(0), e.z > 0 ? e.z : Real(0)};
}

} // namespace tprobe
