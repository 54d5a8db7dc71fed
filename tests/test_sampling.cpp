#include <tprobe/core/sampling.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

using namespace tprobe;

TEST_CASE("spherical Fibonacci points are unit, balanced and equal-area", "[sampling]") {
    const uint32_t n = 1024;
    Vec3d mean{};
    int upper = 0;
    for (uint32_t i = 0; i < n; ++i) {
        const Vec3d d = spherical_fibonacci<double>(i, n);
        REQUIRE(length(d) == Approx(1.0).epsilon(1e-12));
        mean += d / double(n);
        upper += d.z > 0;
    }
    CHECK(length(mean) < 2e-3);
    CHECK(upper == int(n / 2));
}

TEST_CASE("counter-based RNG is a pure function of (seed, stream)", "[sampling]") {
    Rng a(42, 7), b(42, 7), c(42, 8), d(43, 7);
    bool diff_c = false, diff_d = false;
    for (int i = 0; i < 100; ++i) {
        const uint32_t x = a.next_u32();
        REQUIRE(x == b.next_u32());
        diff_c |= x != c.next_u32();
        diff_d |= x != d.next_u32();
    }
    CHECK(diff_c);
    CHECK(diff_d);
    Rng r(1);
    for (int i = 0; i < 10000; ++i) {
        const float f = r.next_float();
        REQUIRE((f >= 0.0f && f < 1.0f));
    }
}

TEST_CASE("cosine hemisphere and basis helpers", "[sampling]") {
    Rng r(3);
    double mean_z = 0;
    for (int i = 0; i < 20000; ++i) {
        const Vec3d d = cosine_hemisphere<double>(r.next_double(), r.next_double());
        REQUIRE(d.z >= 0.0);
        REQUIRE(length(d) == Approx(1.0).epsilon(1e-9));
        mean_z += d.z / 20000;
    }
    CHECK(mean_z == Approx(2.0 / 3.0).epsilon(0.01)); // E[cos] under cos/pi is 2/3
    const Vec3d n = normalize(Vec3d{-0.3, 0.9, -0.2});
    Vec3d t, b;
    orthonormal_basis(n, t, b);
    CHECK(dot(t, n) == Approx(0).margin(1e-12));
    CHECK(dot(b, n) == Approx(0).margin(1e-12));
    CHECK(dot(t, b) == Approx(0).margin(1e-12));
    const Rotation R = random_rotation(0.3, 0.6, 0.9);
    const Vec3d x = R.apply(n);
    CHECK(length(x) == Approx(1.0).epsilon(1e-12));
}

TEST_CASE("quarter-range sincos matches libm, and the cosine hemisphere maps the disk exactly", "[sampling]") {
    double worst_f = 0, worst_d = 0;
    for (int i = -10000; i <= 10000; ++i) {
        const double x = kPi / 4 * i / 10000.0;
        float sf, cf;
        sincos_quarter(float(x), sf, cf);
        worst_f = std::max({worst_f, std::fabs(sf - std::sin(double(float(x)))), std::fabs(cf - std::cos(double(float(x))))});
        double sd, cd;
        sincos_quarter(x, sd, cd);
        worst_d = std::max({worst_d, std::fabs(sd - std::sin(x)), std::fabs(cd - std::cos(x))});
    }
    CHECK(worst_f < 2e-7);  // a few float ulps
    CHECK(worst_d < 3e-11); // the series' truncation
    // Against the concentric map written with libm's sin and cos (Shirley and Chiu 1997).
    Rng r(9);
    for (int i = 0; i < 20000; ++i) {
        const double u1 = r.next_double(), u2 = r.next_double();
        const double a = 2 * u1 - 1, b = 2 * u2 - 1;
        double rad, phi;
        if (std::fabs(a) > std::fabs(b))
            rad = a, phi = kPi / 4 * (b / a);
        else
            rad = b, phi = kPi / 2 - kPi / 4 * (a / b);
        const Vec3d d = cosine_hemisphere<double>(u1, u2);
        REQUIRE(d.x == Approx(rad * std::cos(phi)).margin(1e-10));
        REQUIRE(d.y == Approx(rad * std::sin(phi)).margin(1e-10));
    }
    CHECK(cosine_hemisphere<float>(0.5f, 0.5f).z == 1.0f);
}

TEST_CASE("cosine hemisphere: the selects give the branching form's bits", "[sampling]") {
    // Malley's map with the wedge chosen by branches, as in Shirley and Chiu: the reference.
    auto branching = [](float u1, float u2) {
        const float a = 2.0f * u1 - 1.0f, b = 2.0f * u2 - 1.0f;
        float x = 0, y = 0;
        if (a != 0 || b != 0) {
            float s, c;
            if (std::fabs(a) > std::fabs(b)) {
                sincos_quarter(float(kPi / 4) * (b / a), s, c);
                x = a * c, y = a * s;
            } else {
                sincos_quarter(float(kPi / 4) * (a / b), s, c);
                x = b * s, y = b * c;
            }
        }
        return Vec3f{x, y, std::sqrt(clamp_non_negative(1.0f - x * x - y * y))};
    };
    Rng r(3, 4);
    std::vector<std::pair<float, float>> us = {{0.5f, 0.5f},   {0.5f, 0.0f}, {0.0f, 0.5f}, {0.25f, 0.25f},
                                               {0.25f, 0.75f}, {0.0f, 0.0f}, {0.75f, 0.5f}};
    for (int i = 0; i < 200000; ++i)
        us.emplace_back(r.next_float(), r.next_float());
    for (const auto& [u1, u2] : us) {
        const Vec3f a = cosine_hemisphere<float>(u1, u2), b = branching(u1, u2);
        REQUIRE(std::memcmp(&a, &b, sizeof a) == 0);
    }
}

TEST_CASE("upper_bound_index is std::upper_bound's index", "[sampling]") {
    Rng r(8, 1);
    for (std::size_t n :
         {std::size_t(0), std::size_t(1), std::size_t(2), std::size_t(5), std::size_t(32), std::size_t(33), std::size_t(100)}) {
        std::vector<float> cdf(n);
        for (float& c : cdf)
            c = float(int(r.next_float() * 8)) / 8; // repeated values, as zero-weight entries give
        std::sort(cdf.begin(), cdf.end());
        for (int k = 0; k < 2000; ++k) {
            const float u = k < 9 ? float(k) / 8 : r.next_float();
            REQUIRE(upper_bound_index(cdf.data(), n, u) == std::size_t(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin()));
        }
    }
}

TEST_CASE("full-turn sincos matches libm in float, exactly libm in double", "[sampling]") {
    double worst = 0;
    for (int i = 0; i < 100000; ++i) {
        const float t = float(i) / 100000.0f;
        float s, c;
        sincos_turn(t, s, c);
        const double phi = 2 * kPi * double(t);
        worst = std::max({worst, std::fabs(s - std::sin(phi)), std::fabs(c - std::cos(phi))});
    }
    float s, c;
    sincos_turn(0.9999999f, s, c); // the last quadrant's end
    CHECK(worst < 3e-7);
    CHECK(c == Approx(1.0f).margin(1e-6));
    double sd, cd;
    sincos_turn(0.3, sd, cd);
    CHECK(sd == std::sin(2 * kPi * 0.3));
    CHECK(cd == std::cos(2 * kPi * 0.3));
}
