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
#include <string>
#include <vector>

namespace tprobe {

template <typename Real> struct BasicTVector {
    BasicVec3<Real> v{};
    Real Y = 0, Co = 0, Cg = 0;

    template <typename Other> constexpr BasicTVector<Other> cast() const { return {BasicVec3<Other>(v), Other(Y), Other(Co), Other(Cg)}; }
};
using TVectorf = BasicTVector<float>;
using TVectord = BasicTVector<double>;

// Encode one radiance sample: rgb radiance arriving from unit direction dir, with MC weight w.
// (The proposal's irradiance_to_T, with the weight folded in and the missing `return` restored.)
template <typename Real> constexpr BasicTVector<Real> encode_sample(const BasicVec3<Real>& rgb, const BasicVec3<Real>& dir, Real weight) {
    const BasicYCoCg<Real> c = rgb_to_ycocg(rgb * weight);
    return {dir * c.Y, c.Y, c.Co, c.Cg};
}

// accum += b * s (the proposal's accumulate_T).
template <typename Real> constexpr void accumulate(BasicTVector<Real>& accum, const BasicTVector<Real>& b, Real s = Real(1)) {
    accum.v += b.v * s;
    accum.Y += b.Y * s;
    accum.Co += b.Co * s;
    accum.Cg += b.Cg * s;
}

template <typename Real> constexpr BasicTVector<Real> scale(const BasicTVector<Real>& a, Real s) {
    return {a.v * s, a.Y * s, a.Co * s, a.Cg * s};
}

// Linear interpolation a + (b - a) s (the proposal's mix_T).
template <typename Real> constexpr BasicTVector<Real> mix(const BasicTVector<Real>& a, const BasicTVector<Real>& b, Real s) {
    return {a.v + (b.v - a.v) * s, a.Y + (b.Y - a.Y) * s, a.Co + (b.Co - a.Co) * s, a.Cg + (b.Cg - a.Cg) * s};
}

// ---------------------------------------------------------------------------------------------
// The T-vector proposal's T operator on (v, ambient) pairs. A sample encoded as (I d, 0) has energy
// omega = |v| + ambient = I; T(V) = (sum v_i, sum omega_i - |sum v_i|). Our stored (v, Y) is the
// same information: ambient = Y - |v|, omega = Y. Kept as pure functions to test the proposal's claims.
template <typename Real> struct EnergyVector {
    BasicVec3<Real> v{};
    Real ambient = 0;
};
template <typename Real> inline Real omega(const EnergyVector<Real>& s) {
    return length(s.v) + s.ambient;
}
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
    ahd,          // max(v.N, 0) + (Y - |v|)/4: lobe along v plus cancelled energy spread uniformly
    literal,      // max(v.N, 0) + (Y - |v|):   the source shader read literally (4x too bright ambient)
    linear,       // max(Y/4 + v.N/2, 0):        luminance SH L1, linear reconstruction
    geomerics,    // Hazel's non-linear L1 on R0 = Y/4pi, R1 = v/4pi, times pi
    blend,        // (1 - b(r)) ahd + b(r) geomerics, b piecewise linear in r = |v|/Y, fitted (docs/tvector.md)
    hallucinated, // `tz` with the zonal term estimated from r alone (ZH3's "hallucinated" curve)
    tz,           // T-vector + zonal: SH L1 + the zonal L2 harmonic along v, clamped with its mean kept: needs the 7th scalar
    tl2,          // T-vector + SH L2 colour (tl2.hpp): SH L2 irradiance in Y, Co and Cg: needs the tl2 bytes
    sh2,          // SH L2 itself (the T-vector + 21 scalars, tl2.hpp): its linear irradiance in Y, Co and Cg: needs the sh2 scalars
};
constexpr int kDecodeCount = 9;
inline constexpr const char* kDecodeNames[kDecodeCount] = {"ahd",          "literal", "linear", "geomerics", "blend",
                                                           "hallucinated", "tz",      "tl2",    "sh2"};

// ---------------------------------------------------------------------------------------------
// The zonal term (docs/tvector.md, "T-vector + zonal"). A probe may store a seventh scalar,
//     Z = sum w_i Y_i P2(d_i . a),   P2(x) = (3x^2 - 1)/2,  a = v/|v|,
// the luma radiance's projection on the Legendre polynomial of degree 2 about v's own axis. With
// z = Z/Y and t = a.N, Funk-Hecke (band weights pi, 2pi/3, pi/4 on the orthonormal zonal harmonics
// sqrt((2l+1)/4pi) P_l) gives the irradiance of everything up to that term:
//     E/Y = g(t) = 1/4 + (r/2) t + (5/16) z P2(t),   r = |v|/Y,
// which is ZH3 (Roughton et al., i3D 2024) for the luma with the axis ZH3 itself uses.
// A non-negative radiance has E[t^2] >= E[t]^2 and E[t^2] <= 1, i.e. z in [(3r^2 - 1)/2, 1]; z is
// clamped there (noise and interpolation can leave it). g can still dip below 0 for very
// directional light; the decode is max(g, 0) rescaled so that its mean over the sphere stays 1/4:
//     E/Y = max(g(t), 0) * (1/2) / integral_{-1}^{1} max(g, 0) dt,
// the integral in closed form from g's roots. Where g >= 0 (almost everywhere) it is g exactly.
template <typename Real> inline Real zonal_clamp(Real r, Real z) {
    const Real lo = Real(0.5) * (Real(3) * r * r - Real(1));
    return z < lo ? lo : (z > Real(1) ? Real(1) : z);
}
template <typename Real> inline Real zonal_ratio(Real r, Real t, Real z) {
    z = zonal_clamp(r, z);
    // g = A t^2 + B t + C; its antiderivative G; integral of g over [-1, 1] is exactly 1/2.
    const Real A = Real(15.0 / 32.0) * z, B = Real(0.5) * r, C = Real(0.25) - Real(5.0 / 32.0) * z;
    const auto g = [&](Real x) { return (A * x + B) * x + C; };
    const auto G = [&](Real x) { return ((A * Real(1.0 / 3.0) * x + B * Real(0.5)) * x + C) * x; };
    Real cut[4] = {Real(-1), Real(1), Real(1), Real(1)};
    int n = 1;
    const Real disc = B * B - Real(4) * A * C;
    if (disc > Real(0)) { // the roots, without cancellation (q carries B's sign)
        const Real q = Real(-0.5) * (B + std::sqrt(disc));
        if (A != Real(0)) {
            const Real x = q / A;
            if (x > Real(-1) && x < Real(1)) cut[n++] = x;
        }
        if (q != Real(0)) {
            const Real x = C / q;
            if (x > Real(-1) && x < Real(1)) cut[n++] = x;
        }
    }
    cut[n++] = Real(1);
    if (n == 4 && cut[1] > cut[2]) {
        const Real s = cut[1];
        cut[1] = cut[2], cut[2] = s;
    }
    Real negative = 0; // integral of min(g, 0) over [-1, 1]
    for (int i = 0; i + 1 < n; ++i)
        if (g(Real(0.5) * (cut[i] + cut[i + 1])) < Real(0)) negative += G(cut[i + 1]) - G(cut[i]);
    const Real e = g(t);
    if (!(e > Real(0))) return Real(0);
    return negative < Real(0) ? e * (Real(0.5) / (Real(0.5) - negative)) : e;
}
// ZH3's hallucinated zonal coefficient (Roughton et al. 2024, curve-fitted there): in radiance SH,
// z_2 = c_0 k (0.08 + 0.6 k) with k = |c_1|/c_0. Here c_0 = Y/(2 sqrt(pi)), |c_1| = sqrt(3/4pi)|v|, so
// k = sqrt(3) r; and Z = z_2 / sqrt(5/4pi) gives Z/Y = k (0.08 + 0.6 k) / sqrt(5).
template <typename Real> inline Real hallucinated_zonal(Real r) {
    const Real k = Real(1.7320508075688772) * r;
    return k * (Real(0.08) + Real(0.6) * k) * Real(0.44721359549995794);
}

// The default decode of the six scalars, chosen on held-out data (docs/tvector.md, "Choosing the
// default"). With the seventh scalar stored, `tz` is the default instead.
constexpr Decode kDefaultDecode = Decode::hallucinated;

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

// E(N) / Y as a function of u = v/Y and, for Decode::tz, z = Z/Y (the stored seventh scalar; the
// overload without z decodes `tz` as `hallucinated`). Pure; |u| is clamped to 1.
template <typename Real>
inline Real decode_ratio(Decode d, BasicVec3<Real> u, const BasicVec3<Real>& N, Real z, const BlendKnots& knots = kBlendKnots) {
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
    case Decode::ahd:
        return (uN > Real(0) ? uN : Real(0)) + amb * Real(0.25);
    case Decode::literal:
        return (uN > Real(0) ? uN : Real(0)) + amb;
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
        return (Real(1) - b) * decode_ratio(Decode::ahd, u, N, z) + b * decode_ratio(Decode::geomerics, u, N, z);
    }
    // Without a direction (r = 0) the zonal axis is undefined: the light is taken as uniform.
    case Decode::hallucinated:
        return r > Real(0) ? zonal_ratio(r, uN / r, hallucinated_zonal(r)) : Real(0.25);
    case Decode::tz:
        return r > Real(0) ? zonal_ratio(r, uN / r, z) : Real(0.25);
    // tl2 and sh2 decode the 27 coefficients (tl2.hpp); from the T-vector alone they are read as `hallucinated`.
    case Decode::tl2:
    case Decode::sh2:
        return r > Real(0) ? zonal_ratio(r, uN / r, hallucinated_zonal(r)) : Real(0.25);
    }
    return Real(0);
}
template <typename Real>
inline Real decode_ratio(Decode d, const BasicVec3<Real>& u, const BasicVec3<Real>& N, const BlendKnots& knots = kBlendKnots) {
    const Real r = std::sqrt(dot(u, u));
    return decode_ratio(d == Decode::tz ? Decode::hallucinated : d, u, N, hallucinated_zonal(r <= Real(1) ? r : Real(1)), knots);
}

// Luma irradiance for a stored T-vector; Z is the zonal scalar (Decode::tz only; the overloads
// without it decode `tz` as `hallucinated`).
template <typename Real> inline Real irradiance_luma(Decode d, const BasicTVector<Real>& t, Real Z, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return Real(0);
    return t.Y * decode_ratio(d, t.v / t.Y, N, Z / t.Y);
}
template <typename Real> inline Real irradiance_luma(Decode d, const BasicTVector<Real>& t, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return Real(0);
    return t.Y * decode_ratio(d, t.v / t.Y, N);
}

// RGB irradiance: the luma decode times the probe's colour over its luma (shared chroma), with
// each channel clamped at 0 (interpolated chroma can make one channel slightly negative).
template <typename Real> inline BasicVec3<Real> irradiance_rgb_from_ratio(const BasicTVector<Real>& t, Real k) {
    const BasicVec3<Real> rgb = ycocg_to_rgb(BasicYCoCg<Real>{t.Y, t.Co, t.Cg});
    const BasicVec3<Real> e = rgb * k;
    return {e.x > Real(0) ? e.x : Real(0), e.y > Real(0) ? e.y : Real(0), e.z > Real(0) ? e.z : Real(0)};
}
template <typename Real> inline BasicVec3<Real> irradiance_rgb(Decode d, const BasicTVector<Real>& t, Real Z, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return {};
    return irradiance_rgb_from_ratio(t, decode_ratio(d, t.v / t.Y, N, Z / t.Y));
}
template <typename Real> inline BasicVec3<Real> irradiance_rgb(Decode d, const BasicTVector<Real>& t, const BasicVec3<Real>& N) {
    if (!(t.Y > Real(0)) || !std::isfinite(t.Y)) return {};
    return irradiance_rgb_from_ratio(t, decode_ratio(d, t.v / t.Y, N));
}

inline const char* decode_name(Decode d) {
    return int(d) >= 0 && int(d) < kDecodeCount ? kDecodeNames[int(d)] : "?";
}
// Every decode's name, comma-separated (for help texts and messages).
inline std::string decode_names() {
    std::string names;
    for (int k = 0; k < kDecodeCount; ++k)
        names += std::string(k ? ", " : "") + kDecodeNames[k];
    return names;
}
// The decode called `name`; false if there is none.
inline bool decode_from_name(const char* name, Decode& out) {
    for (int k = 0; k < kDecodeCount; ++k) {
        const char *a = name, *b = kDecodeNames[k];
        while (*a && *a == *b)
            ++a, ++b;
        if (*a == *b) {
            out = Decode(k);
            return true;
        }
    }
    return false;
}

} // namespace tprobe
