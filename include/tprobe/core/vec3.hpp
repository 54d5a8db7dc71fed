// tprobe: a tiny 3-vector for the header-only math core.
// The runtime header includes this, so it depends on the standard library only (no GLM).
#pragma once

#include <cmath>
#include <limits>

namespace tprobe {

constexpr double kPi = 3.14159265358979323846;

template <typename Real> struct BasicVec3 {
    Real x = 0, y = 0, z = 0;

    constexpr BasicVec3() = default;
    constexpr BasicVec3(Real x_, Real y_, Real z_) : x(x_), y(y_), z(z_) {}
    template <typename Other> constexpr explicit BasicVec3(const BasicVec3<Other>& o) : x(Real(o.x)), y(Real(o.y)), z(Real(o.z)) {}

    constexpr Real& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr Real operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }

    constexpr BasicVec3 operator+(const BasicVec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr BasicVec3 operator-(const BasicVec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr BasicVec3 operator-() const { return {-x, -y, -z}; }
    constexpr BasicVec3 operator*(Real s) const { return {x * s, y * s, z * s}; }
    constexpr BasicVec3 operator/(Real s) const { return {x / s, y / s, z / s}; }
    constexpr BasicVec3 operator*(const BasicVec3& o) const { return {x * o.x, y * o.y, z * o.z}; }
    constexpr BasicVec3& operator+=(const BasicVec3& o) {
        x += o.x, y += o.y, z += o.z;
        return *this;
    }
    constexpr BasicVec3& operator-=(const BasicVec3& o) {
        x -= o.x, y -= o.y, z -= o.z;
        return *this;
    }
    constexpr BasicVec3& operator*=(Real s) {
        x *= s, y *= s, z *= s;
        return *this;
    }
    constexpr bool operator==(const BasicVec3& o) const { return x == o.x && y == o.y && z == o.z; }
    constexpr bool operator!=(const BasicVec3& o) const { return !(*this == o); }
};

template <typename Real> constexpr BasicVec3<Real> operator*(Real s, const BasicVec3<Real>& v) {
    return v * s;
}
template <typename Real> constexpr Real dot(const BasicVec3<Real>& a, const BasicVec3<Real>& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <typename Real> constexpr BasicVec3<Real> cross(const BasicVec3<Real>& a, const BasicVec3<Real>& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
// Length without overflow or underflow for |components| near the float limits (1e30 squared
// overflows float): scale by the largest component first. The plain sqrt(dot) is taken when the
// squared length is finite and at least min/epsilon, where no square that matters can have lost
// bits to underflow (the common case; std::fmax is a libm call without -ffast-math).
template <typename Real> inline Real length(const BasicVec3<Real>& a) {
    const Real d2 = dot(a, a);
    if (d2 >= std::numeric_limits<Real>::min() / std::numeric_limits<Real>::epsilon() && d2 <= std::numeric_limits<Real>::max())
        return std::sqrt(d2);
    const Real m = std::fmax(std::fabs(a.x), std::fmax(std::fabs(a.y), std::fabs(a.z)));
    if (!(m > Real(0)) || !std::isfinite(m)) return m; // 0, NaN or Inf pass through
    const BasicVec3<Real> s = a / m;
    return m * std::sqrt(dot(s, s));
}
template <typename Real> inline BasicVec3<Real> normalize(const BasicVec3<Real>& a) {
    const Real l = length(a);
    if (!(l > Real(0))) return BasicVec3<Real>{};
    // One division (a reciprocal) instead of three; for l beyond 1/max the reciprocal would be
    // denormal or zero, so divide then.
    if (l < std::numeric_limits<Real>::max() / Real(4)) {
        const Real r = Real(1) / l;
        return {a.x * r, a.y * r, a.z * r};
    }
    return a / l;
}
template <typename Real> inline bool isfinite(const BasicVec3<Real>& a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
template <typename Real> constexpr BasicVec3<Real> min(const BasicVec3<Real>& a, const BasicVec3<Real>& b) {
    return {a.x < b.x ? a.x : b.x, a.y < b.y ? a.y : b.y, a.z < b.z ? a.z : b.z};
}
template <typename Real> constexpr BasicVec3<Real> max(const BasicVec3<Real>& a, const BasicVec3<Real>& b) {
    return {a.x > b.x ? a.x : b.x, a.y > b.y ? a.y : b.y, a.z > b.z ? a.z : b.z};
}

using Vec3f = BasicVec3<float>;
using Vec3d = BasicVec3<double>;

} // namespace tprobe
