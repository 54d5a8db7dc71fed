// tprobe: a triangle as seen from a point: its solid angle, the integral of the direction over it,
// and directions drawn uniformly in its solid angle. The bake samples emissive triangles from a
// probe this way: a constant-radiance emitter then gives every unoccluded sample the same luma,
// so an unshadowed probe's Y carries no sampling noise at all.
#pragma once

#include "vec3.hpp"

#include <cmath>

namespace tprobe {

// Solid angle of the triangle with vertices a, b, c (relative to the viewpoint, any lengths), by
// Van Oosterom & Strackee (1983): tan(omega / 2) = |a . (b x c)| /
// (|a||b||c| + (a . b)|c| + (a . c)|b| + (b . c)|a|). atan2 keeps it right past pi/2 (a
// triangle wrapping the viewpoint) and for triangles seen nearly edge-on.
inline double spherical_triangle_solid_angle(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const double la = length(a), lb = length(b), lc = length(c);
    const double num = std::fabs(dot(a, cross(b, c)));
    const double den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
    return 2.0 * std::atan2(num, den);
}

// The integral of the unit direction w over the triangle's solid angle (the vector irradiance of a
// unit-radiance polygon, Lambert; Arvo 1995, "Applications of irradiance tensors"): by Stokes'
// theorem, 1/2 sum over the edges of the edge's arc length times the unit normal of its great
// circle's plane, oriented towards the triangle. Vertices are relative to the viewpoint.
inline Vec3d spherical_triangle_direction_integral(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d u[3] = {normalize(a), normalize(b), normalize(c)};
    // Where u_0 . (u_1 x u_2) > 0, u_i x u_{i+1} points into the triangle; else the sign flips.
    const double orient = dot(u[0], cross(u[1], u[2])) < 0 ? -1.0 : 1.0;
    Vec3d sum{};
    for (int i = 0; i < 3; ++i) {
        const Vec3d& p = u[i];
        const Vec3d& q = u[(i + 1) % 3];
        const Vec3d n = cross(p, q);
        const double s = length(n);
        if (!(s > 0)) continue; // a degenerate edge adds nothing
        const double arc = std::atan2(s, dot(p, q));
        sum += n * (orient * 0.5 * arc / s);
    }
    return sum;
}

// The interior angle at vertex a of the spherical triangle of unit vectors a, b, c: the angle
// between the great circles a-b and a-c (atan2 of the planes' normals, exact near 0 and pi).
inline double spherical_angle_at(const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d nb = cross(a, b), nc = cross(a, c);
    return std::atan2(length(cross(nb, nc)), dot(nb, nc));
}

// Directions uniform in the solid angle of the spherical triangle of unit vectors a, b, c, from
// u1, u2 in [0, 1), by Arvo (1995), "Stratified sampling of spherical triangles": u1 picks the
// sub-triangle a-b-c' of area u1 * omega (c' on the arc a-c), u2 a point on the arc b-c' with
// the density that makes the map area-preserving. omega: the triangle's solid angle. The map is
// continuous, so stratified (u1, u2) give stratified directions. What does not depend on (u1, u2)
// is computed once, for the many draws of one triangle.
struct SphericalTriangleSampler {
    Vec3d a, b;
    double omega, alpha, sin_alpha, cos_alpha, cos_c;
    Vec3d c_perp; // the unit vector along c orthogonal to a (zero if c is along a)

    SphericalTriangleSampler(const Vec3d& a_, const Vec3d& b_, const Vec3d& c_, double omega_)
        : a(a_), b(b_), omega(omega_), alpha(spherical_angle_at(a_, b_, c_)), sin_alpha(std::sin(alpha)), cos_alpha(std::cos(alpha)),
          cos_c(dot(a_, b_)) {
        const Vec3d ca = c_ - a_ * dot(c_, a_);
        const double l = length(ca);
        c_perp = l > 0 ? ca / l : Vec3d{};
    }
    Vec3d operator()(double u1, double u2) const {
        const double area = u1 * omega;
        const double s = std::sin(area - alpha), t = std::cos(area - alpha);
        const double u = t - cos_alpha, v = s + sin_alpha * cos_c;
        const double den = (v * s + u * t) * sin_alpha;
        double q = den != 0 ? ((v * t - u * s) * cos_alpha - v) / den : 1.0;
        q = q > 1 ? 1.0 : q < -1 ? -1.0 : q;
        const Vec3d c1 = a * q + c_perp * std::sqrt(1 - q * q); // c' on the arc a-c
        // z uniform in [cos(arc b-c'), 1] along the arc from b.
        const double cos_bc1 = dot(c1, b);
        const double z = 1 - u2 * (1 - cos_bc1);
        const Vec3d cb = c1 - b * cos_bc1;
        const double lcb = length(cb);
        if (!(lcb > 0)) return b;
        const double h = 1 - z * z; // max(h, 0) with NaN to 0, as std::fmax but without its libm call
        return normalize(b * z + cb * (std::sqrt(h > 0 ? h : 0.0) / lcb));
    }
};

// One draw of SphericalTriangleSampler.
inline Vec3d sample_spherical_triangle(const Vec3d& a, const Vec3d& b, const Vec3d& c, double omega, double u1, double u2) {
    return SphericalTriangleSampler(a, b, c, omega)(u1, u2);
}

} // namespace tprobe
