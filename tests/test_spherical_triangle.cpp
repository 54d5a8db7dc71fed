#include <tprobe/core/sampling.hpp>
#include <tprobe/core/spherical_triangle.hpp>

#include <catch2/catch.hpp>

#include <cmath>

using namespace tprobe;

namespace {
constexpr double kPiD = 3.14159265358979323846;
const Vec3d X{1, 0, 0}, Y{0, 1, 0}, Z{0, 0, 1};

// Brute force: the solid angle and direction integral of a triangle by uniform sphere sampling on
// a fine spherical-Fibonacci set (inside test: the ray from the origin meets the triangle).
bool ray_hits_triangle(const Vec3d& d, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d e1 = b - a, e2 = c - a, pv = cross(d, e2);
    const double det = dot(e1, pv);
    if (std::fabs(det) < 1e-300) return false;
    const Vec3d tv = -a;
    const double u = dot(tv, pv) / det;
    if (u < 0 || u > 1) return false;
    const Vec3d qv = cross(tv, e1);
    const double v = dot(d, qv) / det;
    if (v < 0 || u + v > 1) return false;
    return dot(e2, qv) / det > 0;
}
void brute_force(const Vec3d& a, const Vec3d& b, const Vec3d& c, double& omega, Vec3d& integral) {
    const std::uint32_t n = 1u << 20;
    omega = 0, integral = {};
    for (std::uint32_t i = 0; i < n; ++i) {
        const Vec3d d = spherical_fibonacci<double>(i, n);
        if (!ray_hits_triangle(d, a, b, c)) continue;
        omega += 4 * kPiD / n;
        integral += d * (4 * kPiD / n);
    }
}
} // namespace

TEST_CASE("spherical triangle: the octant's solid angle and direction integral are exact", "[spherical_triangle]") {
    // The octant x, y, z > 0 covers an eighth of the sphere; the integral of x over it is a quarter
    // of the hemisphere's pi.
    CHECK(spherical_triangle_solid_angle(X, Y, Z) == Approx(kPiD / 2).epsilon(1e-14));
    CHECK(spherical_triangle_solid_angle(X * 3.0, Y * 0.5, Z * 7.0) == Approx(kPiD / 2).epsilon(1e-14)); // any lengths
    const Vec3d v = spherical_triangle_direction_integral(X, Y, Z);
    for (double c : {v.x, v.y, v.z})
        CHECK(c == Approx(kPiD / 4).epsilon(1e-14));
    // Either winding gives the same (positive) answers.
    CHECK(spherical_triangle_solid_angle(X, Z, Y) == Approx(kPiD / 2).epsilon(1e-14));
    const Vec3d w = spherical_triangle_direction_integral(X, Z, Y);
    CHECK(length(w - v) < 1e-14);
    // The interior angles of the octant are right angles.
    CHECK(spherical_angle_at(X, Y, Z) == Approx(kPiD / 2).epsilon(1e-14));
}

TEST_CASE("spherical triangle: the eight octants tile the sphere", "[spherical_triangle]") {
    double total = 0;
    Vec3d sum{};
    for (int sx : {-1, 1})
        for (int sy : {-1, 1})
            for (int sz : {-1, 1}) {
                const Vec3d a = X * double(sx), b = Y * double(sy), c = Z * double(sz);
                total += spherical_triangle_solid_angle(a, b, c);
                sum += spherical_triangle_direction_integral(a, b, c);
            }
    CHECK(total == Approx(4 * kPiD).epsilon(1e-14));
    CHECK(length(sum) < 1e-14);
}

TEST_CASE("spherical triangle: solid angle and direction integral match brute force on general triangles", "[spherical_triangle]") {
    // Near and large (wrapping more than a hemisphere's worth of one side), far and small, edge-on.
    const Vec3d tris[][3] = {
        {{-0.3, 0.05, -0.2}, {0.4, 0.05, -0.25}, {0.1, 0.05, 0.35}},
        {{1.0, 2.0, 3.0}, {1.5, 2.2, 3.1}, {1.2, 2.9, 2.7}},
        {{-2.0, -1.0, 0.5}, {3.0, -1.0, 0.4}, {0.5, 4.0, 0.45}},
    };
    for (const auto& t : tris) {
        double omega;
        Vec3d integral;
        brute_force(t[0], t[1], t[2], omega, integral);
        const double o = spherical_triangle_solid_angle(t[0], t[1], t[2]);
        const Vec3d v = spherical_triangle_direction_integral(t[0], t[1], t[2]);
        // The brute force's error: about one direction's share (4 pi / 2^20) per boundary cell,
        // 0.3% of the smallest triangle's (about 900 directions inside it).
        CHECK(o == Approx(omega).epsilon(5e-3));
        CHECK(length(v - integral) < 5e-3 * length(v));
        // |integral of w| <= omega, equal only for a point.
        CHECK(length(v) <= o);
    }
}

TEST_CASE("spherical triangle: Arvo's samples are inside, uniform, and average to the direction integral", "[spherical_triangle]") {
    const Vec3d a0{-0.3, 0.05, -0.2}, b0{0.4, 0.05, -0.25}, c0{0.1, 0.05, 0.35};
    const Vec3d a = normalize(a0), b = normalize(b0), c = normalize(c0);
    const double omega = spherical_triangle_solid_angle(a, b, c);
    const Vec3d exact = spherical_triangle_direction_integral(a, b, c);
    // A stratified 256 x 256 grid: the map is area-preserving, so the cells' mean direction is the
    // midpoint rule for the integral of w / omega.
    const int k = 256;
    Vec3d mean{};
    int outside = 0;
    for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) {
            const Vec3d d = sample_spherical_triangle(a, b, c, omega, (i + 0.5) / k, (j + 0.5) / k);
            CHECK(std::fabs(length(d) - 1) < 1e-12);
            outside += !ray_hits_triangle(d, a0, b0, c0);
            mean += d / double(k * k);
        }
    CHECK(outside == 0);
    CHECK(length(mean * omega - exact) < 1e-4 * length(exact));
    // u1 = 1/2 splits the triangle into two halves of equal solid angle: the sub-triangle a-b-c'
    // with c' at u1 = 1/2 (the samples with u2 -> 1 end at c').
    const Vec3d c_half = sample_spherical_triangle(a, b, c, omega, 0.5, 1.0 - 1e-15);
    CHECK(spherical_triangle_solid_angle(a, b, c_half) == Approx(omega / 2).epsilon(1e-6));
    // The corners of the unit square map to the triangle's vertices (to the square root of the
    // rounding where a sine is taken of a cosine near 1).
    CHECK(length(sample_spherical_triangle(a, b, c, omega, 0.0, 0.0) - b) < 1e-9);
    CHECK(length(sample_spherical_triangle(a, b, c, omega, 1.0, 1.0) - c) < 1e-6);
    CHECK(length(sample_spherical_triangle(a, b, c, omega, 0.0, 1.0) - a) < 1e-7);
}

TEST_CASE("spherical triangle: a tiny far triangle still samples inside it", "[spherical_triangle]") {
    // 1 mm seen from 100 m: omega about 5e-11 sr.
    const Vec3d a0{100, 0, 0}, b0{100, 0.001, 0}, c0{100, 0, 0.001};
    const Vec3d a = normalize(a0), b = normalize(b0), c = normalize(c0);
    const double omega = spherical_triangle_solid_angle(a0, b0, c0);
    CHECK(omega == Approx(0.5e-6 / 1e4).epsilon(1e-6));
    Rng rng(7);
    for (int i = 0; i < 1000; ++i) {
        const Vec3d d = sample_spherical_triangle(a, b, c, omega, rng.next_double(), rng.next_double());
        REQUIRE(std::isfinite(d.x));
        // Inside up to rounding: within a thousandth of the triangle's size of it.
        const Vec3d p = d * (100.0 / d.x);
        CHECK(p.y >= -1e-6);
        CHECK(p.z >= -1e-6);
        CHECK(p.y + p.z <= 0.001 + 1e-6);
    }
}
