// tprobe: the T-vector, a 6-scalar probe irradiance representation (the T-vector
// proposal credited in docs/tvector.md, which derives everything here).
//
// A probe stores, from Monte Carlo samples of incident radiance L_i (RGB) in direction d_i with
// weight w_i (4*pi/n for n uniform sphere samples):
//     v  = sum w_i Y_i d_i      (the "directional" part; W m^-2, a vector)
//     Y  = sum w_i Y_i          (total incident luma; integral of L over the sphere, W m^-2)
//     Co = sum w_i Co_i,  Cg = sum w_i Cg_i   (chroma of the YCoCg-R lifting, color.hpp)
// Everything is linear in the samples, so accumulation, scaling and interpolation are plain sums;
// the proposal's non-linear T operator is applied only when decoding.
#pragma once

#include "color.hpp"
#include "vec3.hpp"

#include <cmath>
#include <vector>

namespace tprobe {

template <typename Real> struct BasicTVector {
    BasicVec3<Real> v{};
    Real Y = 0, Co = 0, Cg = 0;

    template <typename Other> constexpr BasicTVector<Other> cast() const {
        return {BasicVec3<Other>(v), Other(Y), Other(Co), Other(Cg)};
    }
};
using TVectorf = BasicTVector<float>;
using TVectord = BasicTVector<double>;

// Encode one radiance sample: rgb radiance arriving from unit direction dir, with MC weight w.
// (The proposal's irradiance_to_T, with the weight folded in and the missing `return` restored.)
template <typename Real>
constexpr BasicTVector<Real> encode_sample(const BasicVec3<Real>& rgb, const BasicVec3<Real>& dir,
                                           Real weight) {
    const BasicYCoCg<Real> c = rgb_to_ycocg(rgb * weight);
    return {dir * c.Y, c.Y, c.Co, c.Cg};
}

// accum += b * s (the proposal's accumulate_T).
template <typename Real>
constexpr void accumulate(BasicTVector<Real>& accum, const BasicTVector<Real>& b, Real s = Real(1)) {
    accum.v += b.v * s;
    accum.Y += b.Y * s;
    accum.Co += b.Co * s;
    accum.Cg += b.Cg * s;
}

template <typename Real> constexpr BasicTVector<Real> scale(const BasicTVector<Real>& a, Real s) {
    return {a.v * s, a.Y * s, a.Co * s, a.Cg * s};
}

// Linear interpolation a + (b - a) s (the proposal's mix_T).
template <typename Real>
constexpr BasicTVector<Real> mix(const BasicTVector<Real>& a, const BasicTVector<Real>& b, Real s) {
    return {a.v + (b.v - a.v) * s, a.Y + (b.Y - a.Y) * s, a.Co + (b.Co - a.Co) * s,
            a.Cg + (b.Cg - a.Cg) * s};
}

// ---------------------------------------------------------------------------------------------
// The T-vector proposal's T operator on (v, ambient) pairs. A sample encoded as (I d, 0) has energy
// omega = |v| + ambient = I; T(V) = (sum v_i, sum omega_i - |sum v_i|). Our stored (v, Y) is the
// same information: ambient = Y - |v|, omega = Y. Kept as pure functions to test the proposal's claims.
template <typename Real> struct EnergyVector {
    BasicVec3<Real> v{};
    Real ambient = 0;
};
template <typename Real> inline Real omega(const EnergyVector<Real>& s) { return length(s.v) + s.ambient; }
template <typename Real> inline EnergyVector<Real> t_operator(const std::vector<EnergyVector<Real>>& list) {
    BasicVec3<Real> sv{};
    Real so = 0;
    for (const auto& s : list) {
        sv += s.v;
        so += omega(s);
    }
    return {sv, so - length(sv)};
}
// The ambient part Y - |v|, clamped: rounding can make |v| exceed Y by an ulp or two.
template <typename Real> inline Real ambient(const BasicTVector<Real>& t) {
    const Real a = t.Y - length(t.v);
    return a > Real(0) ? a : Real(0);
}
template <typename Real> inline EnergyVector<Real> to_energy_form(const BasicTVector<Real>& t) {
    return {t.v, ambient(t)};
}

// ---------------------------------------------------------------------------------------------
// Decodes of irradiance E(N) = integral of L(w) max(w.N, 0) dw, all in W m^-2.
// Each is computed on u = v / Y (|u| <= 1), so the result E/Y is independent of the scene's
// brightness; the only guard is Y > 0 (not a scale-dependent `Y + 1e-3`).
// The one table of decodes: the library, the CLI, export, the runtime header (whose files store
// the value) and runtime.glsl (which repeats each formula) use these values and names.
enum class Decode : int {
    ahd,       // max(v.N, 0) + (Y - |v|)/4: lobe along v plus cancelled energy spread uniformly
    literal,   // max(v.N, 0) + (Y - |v|):   the source shader read literally (4x too bright ambient)
    linear,    // max(Y/4 + v.N/2, 0):        luminance SH L1, linear reconstruction
    geomerics, // Hazel's non-linear L1 on R0 = Y/4pi, R1 = v/4pi, times pi
    blend,     // (1 - b(r)) ahd + b(r) geomerics, b piecewise linear in r = |v|/Y, fitted (docs/tvector.md)
};
constexpr int kDecodeCount = 5;
inline constexpr const char* kDecodeNames[kDecodeCount] = {"ahd", "literal", "linear", "geomerics", "blend"};

// The blend decode's b at r = 0, 1/2, 1, fitted by bench/fit_decode on half of the environment
// maps and scenes (docs/tvector.md gives the command and the held-out result).
struct BlendKnots {
    float b0 = 0.55f, b_half = 0.30f, b1 = 1.00f;
};
constexpr BlendKnots kBlendKnots{};

template <typename Real> inline Real blend_weight(Real r, const BlendKnots& k) {
    const Real b = r < Real(0.5) ? Real(k.b0) + (Real(k.b_half) - Real(k.b0)) * (r * Real(2))
                                 : Real(k.b_half) + (Real(k.b1) - Real(k.b_half)) * ((r - Real(0.5)) * Real(2));
    return b < Real(0) ? Real(0) : (b > Real(1) ? Real(1) : b);
}

// E(N) / Y as a function of u = v/Y. Pure; |u| is clamped to 1.
template <typename Real>
inline Real decode_ratio(Decode d, BasicVec3<Real> u, const BasicVec3<Real>& N, const BlendKnots& knots = kBlendKnots) {
    // |u| <= 1 for consistent data, so the plain sqrt(u.u) cannot overflow; anything else (|u| > 1,
    // an overflowing u.u, NaN) takes the scaled, overflow-free length() and is treated as fully
    // directional along u. (The fast path matters: this runs once per runtime lookup.)
    Real r = std::sqrt(dot(u, u));
    if (!(r <= Real(1))) {
        const Real l = length(u);
        u = l > Real(0) && std::isfinite(l) ? u / l : BasicVec3<Real>{};
        r = length(u);
    }
    const Real uN = dot(u, N);
    const Real amb = Real(1) - r > Real(0) ? Real(1) - r : Real(0);
    switch (d) {
    case Decode::ahd: return (uN > Real(0) ? uN : Real(0)) + amb * Real(0.25);
    case Decode::literal: return (uN > Real(0) ? uN : Real(0)) + amb;
    case Decode::linear: {
        const Real e = Real(0.25) + Real(0.5) * uN;
        return e > Real(0) ? e : Real(0);
    }
    case Decode::geomerics: {
        // Hazel (Geomerics, 2010), on R0 = Y/4pi and R1 = v/4pi so that pi*R0 = Y/4 (the exact
        // mean irradiance). q = (1 + R1.N/|R1|)/2, p = 1 + 2|R1|/R0, a = (1 - |R1|/R0)/(1 + |R1|/R0),
        // E = pi R0 (a + (1 - a)(p + 1) q^p). Over the sphere the mean of (p+1) q^p is 1.
        const Real q = r > Real(0) ? Real(0.5) * (Real(1) + uN / r) : Real(0.5);
        const Real p = Real(1) + Real(2) * r;
        const Real a = (Real(1) - r) / (Real(1) + r);
        return Real(0.25) * (a + (Real(1) - a) * (p + Real(1)) * std::pow(q, p));
    }
    case Decode::blend: {
        // Both parts have the exact mean 1/4 over the sphere and are non-negative, so any
        // b in [0, 1] keeps the mean irradiance Y/4 and E >= 0.
        const Real b = blend_weight(r, knots);
        return (Real(1) - b) * decode_ratio(Decode::ahd, u, N) + b * decode_ratio(Decode::geomerics, u, N);
    }
    }
    return Real(0);
}

// Luma irradiance for a stored T-vector.
template <typename Real>
inline Real irradiance_luma(Decode d, const BasicTVector<Real>& t, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return Real(0);
    return t.Y * decode_ratio(d, t.v / t.Y, N);
}

// RGB irradiance: the luma decode times the probe's colour over its luma (shared chroma), with
// each channel clamped at 0 (interpolated chroma can make one channel slightly negative).
template <typename Real>
inline BasicVec3<Real> irradiance_rgb(Decode d, const BasicTVector<Real>& t, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return {};
    const Real k = decode_ratio(d, t.v / t.Y, N);
    const BasicVec3<Real> rgb = ycocg_to_rgb(BasicYCoCg<Real>{t.Y, t.Co, t.Cg});
    const BasicVec3<Real> e = rgb * k;
    return {e.x > Real(0) ? e.x : Real(0), e.y > Real(0) ? e.y : Real(0),
            e.z > Real(0) ? e.z : Real(0)};
}

inline const char* decode_name(Decode d) { return int(d) >= 0 && int(d) < kDecodeCount ? kDecodeNames[int(d)] : "?"; }
// The decode called `name`; false if there is none.
inline bool decode_from_name(const char* name, Decode& out) {
    for (int k = 0; k < kDecodeCount; ++k) {
        const char *a = name, *b = kDecodeNames[k];
        while (*a && *a == *b) ++a, ++b;
        if (*a == *b) {
            out = Decode(k);
            return true;
        }
    }
    return false;
}

} // namespace tprobe
