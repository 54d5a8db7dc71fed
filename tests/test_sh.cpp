#include "quadrature.hpp"

#include <tprobe/core/sh.hpp>

#include <catch2/catch.hpp>

#include <random>

using namespace tprobe;

namespace {
Vec3d random_dir(std::mt19937& g) {
    std::uniform_real_distribution<double> u(0, 1);
    return uniform_sphere(u(g), u(g));
}
SHL2RGB<double> project(const std::function<Vec3d(const Vec3d&)>& L) {
    SHL2RGB<double> s;
    for (const auto& p : tprobe_test::sphere_quadrature(8, 16))
        sh_project_add(s, L(p.d), p.d, p.w);
    return s;
}
Vec3d exact_irradiance(const std::function<Vec3d(const Vec3d&)>& L, const Vec3d& N) {
    Vec3d e{};
    for (const auto& p : tprobe_test::cosine_hemisphere_quadrature(N, 8, 16))
        e += L(p.d) * p.w;
    return e;
}
} // namespace

TEST_CASE("SH basis is orthonormal (exact quadrature)", "[sh]") {
    const auto q = tprobe_test::sphere_quadrature(8, 16);
    for (int i = 0; i < 9; ++i)
        for (int j = 0; j < 9; ++j) {
            double s = 0;
            for (const auto& p : q) {
                double y[9];
                sh::eval_basis9(p.d, y);
                s += p.w * y[i] * y[j];
            }
            REQUIRE(s == Approx(i == j ? 1.0 : 0.0).margin(1e-12));
        }
}

TEST_CASE("SH L2 reproduces band-2-limited lighting and its irradiance exactly", "[sh][property]") {
    std::mt19937 g(77);
    std::normal_distribution<double> n(0, 1);
    for (int trial = 0; trial < 20; ++trial) {
        SHL2RGB<double> a;
        for (auto& c : a.c)
            c = {n(g), n(g), n(g)};
        auto L = [&](const Vec3d& d) {
            double y[9];
            sh::eval_basis9(d, y);
            Vec3d r{};
            for (int i = 0; i < 9; ++i)
                r += a.c[i] * y[i];
            return r;
        };
        const auto s = project(L);
        for (int i = 0; i < 9; ++i)
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(s.c[i][ch] == Approx(a.c[i][ch]).margin(1e-12));
        // Irradiance against a direct hemisphere integral; make the lighting positive enough that
        // the clamp at 0 does not apply, by checking the unclamped sum.
        for (int k = 0; k < 10; ++k) {
            const Vec3d N = random_dir(g);
            const Vec3d ex = exact_irradiance(L, N);
            double y[9];
            sh::eval_basis9(N, y);
            Vec3d e{};
            for (int i = 0; i < 9; ++i)
                e += s.c[i] * (sh::band_A(sh::band_of(i)) * y[i]);
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(e[ch] == Approx(ex[ch]).margin(1e-11));
        }
    }
}

TEST_CASE("SH baselines give pi L for a uniform sky", "[sh]") {
    const Vec3d L{0.2, 0.5, 0.9};
    const auto s = project([&](const Vec3d&) { return L; });
    std::mt19937 g(4);
    for (int k = 0; k < 30; ++k) {
        const Vec3d N = random_dir(g);
        const Vec3d e1 = sh_irradiance_linear(truncate_l1(s), N), e2 = sh_irradiance_linear(s, N);
        const Vec3d eg = sh_l1_irradiance_geomerics(truncate_l1(s), N), ez = zh3_irradiance(zh3_from_l2(s), N);
        for (int ch = 0; ch < 3; ++ch) {
            REQUIRE(e1[ch] == Approx(kPi * L[ch]).epsilon(1e-12));
            REQUIRE(e2[ch] == Approx(kPi * L[ch]).epsilon(1e-12));
            REQUIRE(eg[ch] == Approx(kPi * L[ch]).epsilon(1e-12));
            REQUIRE(ez[ch] == Approx(kPi * L[ch]).epsilon(1e-12));
        }
    }
}

TEST_CASE("SH L1 linear on a directional light has the known analytic error", "[sh]") {
    // A delta light of irradiance E0 from d: c0 = E0 Y0, c1m = E0 Y1m(d), so
    // E(N) = E0 (1/4 + cos/2) against the exact E0 max(cos, 0).
    const Vec3d d = normalize(Vec3d{0.3, -0.5, 0.8});
    SHL1RGB<double> s;
    sh_project_add(s, Vec3d{2, 2, 2}, d, 1.0);
    std::mt19937 g(8);
    for (int k = 0; k < 30; ++k) {
        const Vec3d N = random_dir(g);
        const double c = dot(d, N);
        REQUIRE(sh_irradiance_linear(s, N).x == Approx(std::max(0.0, 2 * (0.25 + 0.5 * c))).margin(1e-12));
    }
}

TEST_CASE("T-vector is the luminance SH L1 with shared chroma", "[sh][tvector]") {
    std::mt19937 g(21);
    std::uniform_real_distribution<double> u(0, 1);
    TVectord t{};
    SHL1RGB<double> s;
    for (int i = 0; i < 100; ++i) {
        const Vec3d d = random_dir(g);
        const double I = u(g);
        accumulate(t, encode_sample(Vec3d{I, I, I}, d, 0.1));
        sh_project_add(s, Vec3d{I, I, I}, d, 0.1);
    }
    // c0 = Y Y0 and c1 = Y1 v (x <- m=+1, y <- m=-1, z <- m=0) for grey light.
    CHECK(s.c[0].y == Approx(t.Y * sh::kY0));
    CHECK(s.c[3].y == Approx(t.v.x * sh::kY1));
    CHECK(s.c[1].y == Approx(t.v.y * sh::kY1));
    CHECK(s.c[2].y == Approx(t.v.z * sh::kY1));
    for (int k = 0; k < 30; ++k) {
        const Vec3d N = random_dir(g);
        CHECK(irradiance_rgb(Decode::linear, t, N).y == Approx(sh_irradiance_linear(s, N).y).margin(1e-12));
        CHECK(irradiance_rgb(Decode::geomerics, t, N).y == Approx(sh_l1_irradiance_geomerics(s, N).y).margin(1e-12));
    }
}

TEST_CASE("ZH3 reproduces zonal quadratic lighting around the luminance axis exactly", "[sh][zh3]") {
    std::mt19937 g(13);
    for (int trial = 0; trial < 10; ++trial) {
        const Vec3d a = random_dir(g);
        // L(w) = c0 + c1 t + c2 (3t^2 - 1)/2 with t = a.w, positive-leaning so the L1 axis is +a.
        const Vec3d c0{2, 1.5, 1}, c1{1, 0.8, 0.6}, c2{0.5, 0.3, -0.2};
        auto L = [&](const Vec3d& w) {
            const double t = dot(a, w);
            return c0 + c1 * t + c2 * (0.5 * (3 * t * t - 1));
        };
        const auto s = project(L);
        const auto z = zh3_from_l2(s);
        CHECK(length(zh3_axis(z.l1) - a) < 1e-12);
        for (int k = 0; k < 10; ++k) {
            const Vec3d N = random_dir(g);
            const Vec3d ez = zh3_irradiance(z, N), e2 = sh_irradiance_linear(s, N);
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(ez[ch] == Approx(e2[ch]).margin(1e-12));
        }
    }
}

TEST_CASE("zh3_zonal_along: the addition theorem for one direction, linear, and zh3_from_l2's zonal", "[sh]") {
    std::mt19937 g(11);
    for (int trial = 0; trial < 50; ++trial) {
        const Vec3d d = random_dir(g), a = random_dir(g), L{0.7, 1.3, 2.1};
        const double w = 3.5;
        SHL2RGB<double> one{};
        sh_project_add(one, L, d, w);
        // sum_m Y_2m(d) Y_2m(a) = (5 / 4pi) P2(a.d), so z = sqrt(4pi/5) w L (5/4pi) P2 = w L sqrt(5/4pi) P2(a.d).
        const double c = dot(a, d), p2 = 0.5 * (3 * c * c - 1), k = std::sqrt(5.0 / (4.0 * sh::kPi));
        const Vec3d z = zh3_zonal_along(one, a);
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(z[ch] == Approx(w * L[ch] * k * p2).margin(1e-12));
        SHL2RGB<double> two{};
        sh_project_add(two, Vec3d{2.0, 0.1, 0.4}, random_dir(g), 1.7);
        SHL2RGB<double> both = one;
        both += two;
        const Vec3d zs = zh3_zonal_along(both, a), z2 = zh3_zonal_along(two, a);
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(zs[ch] == Approx(z[ch] + z2[ch]).margin(1e-12));
        const ZH3RGB<double> zh = zh3_from_l2(both);
        const Vec3d along = zh3_zonal_along(both, zh3_axis(zh.l1));
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(along[ch] == zh.zonal[ch]);
    }
}

TEST_CASE("delta_light_sh: a uniform cap with the part's mean cosine, exact in L0 and L1", "[sh]") {
    // A grey part with |v| / Y = 0.7 about a tilted axis: the model is the SH of a uniform cap of
    // cos(half-angle) 2 r - 1 holding the same Y, summed here over 2^20 spherical-Fibonacci directions.
    const Vec3d axis = normalize(Vec3d{0.3, -0.5, 0.81});
    const double Y = 2.0, r = 0.7, c = 2 * r - 1;
    const TVectord d{axis * (r * Y), Y, 0, 0};
    const SHL2RGB<double> model = delta_light_sh(d);
    const std::uint32_t n = 1u << 20;
    const double L = Y / (2 * kPi * (1 - c));
    SHL2RGB<double> cap{};
    for (std::uint32_t i = 0; i < n; ++i) {
        const Vec3d w = spherical_fibonacci<double>(i, n);
        if (dot(w, axis) >= c) sh_project_add(cap, Vec3d{L, L, L}, w, 4 * kPi / n);
    }
    for (int k = 0; k < 9; ++k)
        CHECK(model.c[k].x == Approx(cap.c[k].x).margin(2e-3 * Y));
    // L0 and L1 exactly: Y / (2 sqrt(pi)) and sqrt(3 / 4 pi) v.
    CHECK(model.c[0].x == Approx(Y * sh::kY0).epsilon(1e-12));
    CHECK(model.c[1].x == Approx(sh::kY1 * d.v.y).epsilon(1e-12));
    CHECK(model.c[3].x == Approx(sh::kY1 * d.v.x).epsilon(1e-12));
    // One direction (r = 1): the point's own projection.
    const TVectord point{axis * Y, Y, 0, 0};
    SHL2RGB<double> own{};
    sh_project_add(own, Vec3d{Y, Y, Y}, axis, 1.0);
    const SHL2RGB<double> rebuilt = delta_light_sh(point);
    for (int k = 0; k < 9; ++k)
        CHECK(rebuilt.c[k].x == Approx(own.c[k].x).epsilon(1e-12));
}
