// tprobe: sample generation shared by the baker, the reference integrator and the tests.
#pragma once

#include "vec3.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace tprobe {

// splitmix64 finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix for counter-based seeds.
inline std::uint64_t mix64(std::uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}
inline std::uint64_t hash_combine(std::uint64_t h, std::uint64_t v) {
    return mix64(h ^ (v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2)));
}

// PCG32 (O'Neill 2014), seeded from a counter-based hash so a stream depends only on
// (seed, probe, sample), never on which thread runs it.
class Rng {
  public:
    explicit Rng(std::uint64_t seed, std::uint64_t stream = 0) : state_(0), inc_((mix64(stream) << 1) | 1u) {
        next_u32();
        state_ += mix64(seed);
        next_u32();
    }
    std::uint32_t next_u32() {
        const std::uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        const std::uint32_t xs = std::uint32_t(((old >> 18) ^ old) >> 27);
        const std::uint32_t rot = std::uint32_t(old >> 59);
        return (xs >> rot) | (xs << ((32u - rot) & 31u));
    }
    // Uniform in [0, 1): 24 random bits so the result is exact in float and never rounds to 1.
    float next_float() { return float(next_u32() >> 8) * 0x1p-24f; }
    double next_double() { return double(next_u32() >> 5) * 0x1p-27 + double(next_u32() >> 6) * 0x1p-53; }

  private:
    std::uint64_t state_, inc_;
};

// max(x, 0) with NaN mapped to 0, without std::fmax's libm call.
template <typename Real> inline Real clamp_non_negative(Real x) {
    return x > Real(0) ? x : Real(0);
}

// Veach's power heuristic (beta = 2) for combining two sampling techniques with densities a, b.
inline float power_heuristic(float a, float b) {
    const float a2 = a * a, b2 = b * b;
    return a2 + b2 > 0 ? a2 / (a2 + b2) : 0.0f;
}

// sin and cos of |x| <= pi/4 by their Taylor series to x^11 and x^12: truncation below 2e-11,
// under float's rounding, at a fraction of libm's cost (no range reduction needed).
template <typename Real> inline void sincos_quarter(Real x, Real& s, Real& c) {
    const Real x2 = x * x;
    s = x * (Real(1) -
             x2 / Real(6) * (Real(1) - x2 / Real(20) * (Real(1) - x2 / Real(42) * (Real(1) - x2 / Real(72) * (Real(1) - x2 / Real(110))))));
    c = Real(1) -
        x2 / Real(2) *
            (Real(1) - x2 / Real(12) *
                           (Real(1) - x2 / Real(30) * (Real(1) - x2 / Real(56) * (Real(1) - x2 / Real(90) * (Real(1) - x2 / Real(132))))));
}

// sin and cos of 2 pi t for t in [0, 1): the quadrant from 4t, then the quarter-range series
// about the quadrant's middle (sin, cos of pi/4 + a from those of a). Float only: within a few
// float ulps of libm; double keeps libm's accuracy.
template <typename Real> inline void sincos_turn(Real t, Real& s, Real& c) {
    if constexpr (std::is_same_v<Real, float>) {
        const float q4 = t * 4.0f;
        int q = int(q4);
        if (q > 3) q = 3;
        const float a = (q4 - float(q) - 0.5f) * float(kPi / 2);
        float sa, ca;
        sincos_quarter(a, sa, ca);
        const float k = float(0.70710678118654752440);
        const float sb = (sa + ca) * k, cb = (ca - sa) * k; // angle pi/4 + a, in [0, pi/2)
        switch (q) {
        case 0:
            s = sb, c = cb;
            break;
        case 1:
            s = cb, c = -sb;
            break;
        case 2:
            s = -sb, c = -cb;
            break;
        default:
            s = -cb, c = sb;
            break;
        }
    } else {
        const Real phi = Real(2 * kPi) * t;
        s = std::sin(phi);
        c = std::cos(phi);
    }
}

// Uniform direction on the sphere from (u1, u2) in [0,1)^2 (pdf 1/4pi).
template <typename Real> inline BasicVec3<Real> uniform_sphere(Real u1, Real u2) {
    const Real z = Real(1) - Real(2) * u1;
    const Real r = std::sqrt(clamp_non_negative(Real(1) - z * z));
    Real sp, cp;
    sincos_turn(u2, sp, cp);
    return {r * cp, r * sp, z};
}

// Spherical Fibonacci point i of n (Marques et al. 2013; Keinert et al. 2015): equal-area bands in
// z, golden-angle steps in phi. Well stratified for any n.
template <typename Real> inline BasicVec3<Real> spherical_fibonacci(std::uint32_t i, std::uint32_t n) {
    // The golden-ratio fraction in double (i * 0.618... needs more than float's 24 bits for
    // large i); the trigonometry in Real.
    const double golden = 0.61803398874989484820; // phi - 1
    double f = double(i) * golden;
    f -= std::floor(f);
    const Real z = Real(1) - Real(2.0 * double(i) + 1.0) / Real(n);
    const Real r = std::sqrt(clamp_non_negative(Real(1) - z * z));
    Real sp, cp;
    sincos_turn(Real(f), sp, cp);
    return {r * cp, r * sp, z};
}

// Point i of the n-point Fibonacci lattice of the unit square ((i + 1/2) / n, frac(i (phi - 1))),
// shifted by (su, sv) modulo 1 (a Cranley-Patterson rotation): every column i / n holds one point
// and the rows are golden-ratio stratified, for any n; a uniformly random shift makes each point
// uniform, so estimates stay unbiased.
inline void shifted_fibonacci_lattice(std::uint32_t i, std::uint32_t n, double su, double sv, double& u, double& v) {
    const double golden = 0.61803398874989484820; // phi - 1
    u = (double(i) + 0.5) / double(n) + su;
    v = double(i) * golden + sv;
    u -= std::floor(u);
    v -= std::floor(v);
}

// Cosine-weighted direction about +z (pdf cos/pi), Malley's method on a concentric disk
// (Shirley and Chiu 1997). The disk angle is pi/4 * t or pi/2 - pi/4 * t with |t| <= 1, so one
// quarter-range sincos serves both wedges (cos(pi/2 - a) = sin a).
// Both wedges' operands are selected rather than branched to: the wedge is a coin flip per sample,
// and a mispredicted branch costs more than the selects (the arithmetic is the same).
template <typename Real> inline BasicVec3<Real> cosine_hemisphere(Real u1, Real u2) {
    const Real a = Real(2) * u1 - Real(1), b = Real(2) * u2 - Real(1);
    const bool wide = std::fabs(a) > std::fabs(b); // the wedge about the x axis
    const Real num = wide ? b : a, den = wide ? a : b;
    Real s, c;
    sincos_quarter(Real(kPi / 4) * (num / den), s, c);
    const bool centre = a == 0 && b == 0; // then num / den is 0/0: the point is the disk's centre
    const Real x = centre ? Real(0) : den * (wide ? c : s), y = centre ? Real(0) : den * (wide ? s : c);
    return {x, y, std::sqrt(clamp_non_negative(Real(1) - x * x - y * y))};
}

// std::upper_bound(cdf, cdf + n, u) - cdf, by counting the leading entries u is not below: for the
// few entries of a scene's emitters no branch depends on u (a binary search over a random u
// mispredicts about half its steps). Longer tables are searched.
template <typename T> inline std::size_t upper_bound_index(const T* cdf, std::size_t n, T u) {
    if (n > 32) return std::size_t(std::upper_bound(cdf, cdf + n, u) - cdf);
    std::size_t i = 0;
    for (std::size_t k = 0; k < n; ++k)
        i += !(u < cdf[k]);
    return i;
}

// Orthonormal basis around unit n (Duff et al., "Building an Orthonormal Basis, Revisited", 2017).
template <typename Real> inline void orthonormal_basis(const BasicVec3<Real>& n, BasicVec3<Real>& t, BasicVec3<Real>& b) {
    const Real s = std::copysign(Real(1), n.z);
    const Real a = Real(-1) / (s + n.z);
    const Real c = n.x * n.y * a;
    t = {Real(1) + s * n.x * n.x * a, s * c, -s * n.x};
    b = {c, s + n.y * n.y * a, -n.y};
}
template <typename Real> inline BasicVec3<Real> to_world(const BasicVec3<Real>& local, const BasicVec3<Real>& n) {
    BasicVec3<Real> t, b;
    orthonormal_basis(n, t, b);
    return t * local.x + b * local.y + n * local.z;
}

// A uniformly random rotation (Shoemake's quaternion, 1992) as a 3x3 matrix, rows r0, r1, r2.
struct Rotation {
    Vec3d r0{1, 0, 0}, r1{0, 1, 0}, r2{0, 0, 1};
    template <typename Real> BasicVec3<Real> apply(const BasicVec3<Real>& v) const {
        const Vec3d d(v);
        return BasicVec3<Real>(Vec3d{dot(r0, d), dot(r1, d), dot(r2, d)});
    }
};
inline Rotation random_rotation(double u1, double u2, double u3) {
    const double s1 = std::sqrt(1 - u1), s2 = std::sqrt(u1);
    const double t1 = 2 * kPi * u2, t2 = 2 * kPi * u3;
    const double w = s2 * std::cos(t2), x = s1 * std::sin(t1), y = s1 * std::cos(t1), z = s2 * std::sin(t2);
    Rotation r;
    r.r0 = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)};
    r.r1 = {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)};
    r.r2 = {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)};
    return r;
}
// The same from a stream, drawing u1, u2, u3 in that order (arguments of one call would be drawn
// in an order the compiler chooses, so GCC and Clang builds would bake differently).
inline Rotation random_rotation(Rng& rng) {
    const double u1 = rng.next_double(), u2 = rng.next_double(), u3 = rng.next_double();
    return random_rotation(u1, u2, u3);
}

} // namespace tprobe
