#include "quadrature.hpp"

#include <tprobe/core/accumulator.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/core/sh.hpp>
#include <tprobe/core/tvector.hpp>
#include <tprobe/eval/query.hpp>

#include <catch2/catch.hpp>

#include <functional>

#include <limits>
#include <random>
#include <string>

using namespace tprobe;

namespace {
// Every decode; tz, tl2 and sh2 through the 6-scalar overloads decode as hallucinated (their own tests elsewhere).
const Decode kAll[] = {Decode::ahd,          Decode::literal, Decode::linear, Decode::geomerics, Decode::blend,
                       Decode::hallucinated, Decode::tz,      Decode::tl2,    Decode::sh2};
static_assert(sizeof kAll / sizeof kAll[0] == kDecodeCount, "every decode");

Vec3d random_dir(std::mt19937& g) {
    std::uniform_real_distribution<double> u(0, 1);
    return uniform_sphere(u(g), u(g));
}

// Mean of the luma decode over all normals, by a fine quadrature.
double mean_over_normals(Decode d, const TVectord& t) {
    static const auto q = tprobe_test::sphere_quadrature(400, 800);
    double s = 0;
    for (const auto& p : q)
        s += p.w * irradiance_luma(d, t, p.d);
    return s / (4 * kPi);
}
} // namespace

TEST_CASE("T operator: energy conservation, associativity, linearity", "[tvector]") {
    std::mt19937 g(11);
    std::uniform_real_distribution<double> u(0, 10);
    for (int trial = 0; trial < 200; ++trial) {
        std::vector<EnergyVector<double>> V;
        const int n = 1 + trial % 17;
        double sum_omega = 0;
        for (int i = 0; i < n; ++i) {
            V.push_back({random_dir(g) * u(g), u(g)});
            sum_omega += omega(V.back());
        }
        const auto T = t_operator(V);
        // 1. Energy conservation: w(T(V)) = sum w(V_i).
        REQUIRE(omega(T) == Approx(sum_omega).epsilon(1e-12));
        // 2. Associativity: T({x, V}) = T({x, T(V)}).
        const EnergyVector<double> x{random_dir(g) * u(g), u(g)};
        auto xV = V;
        xV.insert(xV.begin(), x);
        const auto lhs = t_operator(xV), rhs = t_operator(std::vector<EnergyVector<double>>{x, T});
        REQUIRE(length(lhs.v - rhs.v) < 1e-12 * (1 + length(lhs.v)));
        REQUIRE(lhs.ambient == Approx(rhs.ambient).epsilon(1e-12).margin(1e-12));
        // 3. Linearity: T({x, ..., x}) = n x.
        const auto Tn = t_operator(std::vector<EnergyVector<double>>(size_t(n), x));
        REQUIRE(length(Tn.v - x.v * double(n)) < 1e-12 * (1 + length(Tn.v)));
        REQUIRE(Tn.ambient == Approx(n * x.ambient).epsilon(1e-11).margin(1e-11));
    }
}

TEST_CASE("stored (v, Y) sums are the proposal's T operator on samples encoded (I d, 0)", "[tvector]") {
    std::mt19937 g(5);
    std::uniform_real_distribution<double> u(0, 3);
    std::vector<EnergyVector<double>> V;
    TVectord acc{};
    for (int i = 0; i < 50; ++i) {
        const Vec3d d = random_dir(g);
        const Vec3d rgb{u(g), u(g), u(g)};
        const auto s = encode_sample(rgb, d, 1.0);
        accumulate(acc, s);
        V.push_back({d * s.Y, 0.0});
    }
    const auto T = t_operator(V);
    const auto ours = to_energy_form(acc);
    CHECK(length(ours.v - T.v) < 1e-12);
    CHECK(ours.ambient == Approx(T.ambient).epsilon(1e-12));
    CHECK(omega(ours) == Approx(acc.Y).epsilon(1e-12)); // energy = Y
}

TEST_CASE("T-vector operations: scale, mix, accumulate", "[tvector]") {
    const TVectord a{{1, 2, 3}, 10, 0.5, -0.25}, b{{-1, 0, 1}, 4, 0.1, 0.2};
    const auto m = mix(a, b, 0.25);
    CHECK(m.Y == Approx(10 + (4 - 10) * 0.25));
    CHECK(m.v.z == Approx(3 + (1 - 3) * 0.25));
    CHECK(m.Cg == Approx(-0.25 + 0.45 * 0.25));
    const auto s = scale(a, 3.0);
    CHECK(s.v.y == 6.0);
    CHECK(s.Co == 1.5);
    TVectord acc = a;
    accumulate(acc, b, 2.0);
    CHECK(acc.Y == 18.0);
    CHECK(acc.v.x == -1.0);
}

TEST_CASE("ahd and literal decodes are exact for one directional light", "[tvector][decode]") {
    std::mt19937 g(3);
    for (int trial = 0; trial < 100; ++trial) {
        const Vec3d d = random_dir(g);
        const Vec3d E0{2.0, 1.5, 0.5};                // irradiance at normal incidence, RGB
        const TVectord t = encode_sample(E0, d, 1.0); // a delta light: one sample, weight 1
        for (int k = 0; k < 20; ++k) {
            const Vec3d N = random_dir(g);
            const double c = std::max(dot(d, N), 0.0);
            for (Decode dec : {Decode::ahd, Decode::literal}) {
                const Vec3d e = irradiance_rgb(dec, t, N);
                for (int ch = 0; ch < 3; ++ch)
                    REQUIRE(e[ch] == Approx(E0[ch] * c).margin(1e-12));
            }
        }
    }
}

TEST_CASE("ahd, linear, geomerics and blend are exact for a uniform sky", "[tvector][decode]") {
    // Exact T for radiance L everywhere: v = 0, Y = 4 pi luma(L).
    const Vec3d L{0.7, 1.0, 1.3};
    const auto c = rgb_to_ycocg(L * (4 * kPi));
    const TVectord t{{0, 0, 0}, c.Y, c.Co, c.Cg};
    std::mt19937 g(1);
    for (int k = 0; k < 50; ++k) {
        const Vec3d N = random_dir(g);
        for (Decode dec : {Decode::ahd, Decode::linear, Decode::geomerics, Decode::blend}) {
            const Vec3d e = irradiance_rgb(dec, t, N);
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(e[ch] == Approx(kPi * L[ch]).epsilon(1e-12));
        }
        // The proposal's literal decode adds the ambient undivided: 4x too bright.
        CHECK(irradiance_luma(Decode::literal, t, N) == Approx(4 * kPi * luma(L)).epsilon(1e-12));
    }
    // Estimated from 4096 spherical Fibonacci samples instead: |v| is tiny, error small.
    ProbeAccumulator acc;
    for (uint32_t i = 0; i < 4096; ++i)
        acc.add(L, spherical_fibonacci<double>(i, 4096), 4 * kPi);
    const auto r = acc.finish();
    const Vec3d e = irradiance_rgb(Decode::ahd, r.t, Vec3d{0, 0, 1});
    for (int ch = 0; ch < 3; ++ch)
        CHECK(e[ch] == Approx(kPi * L[ch]).epsilon(1e-3));
}

TEST_CASE("mean irradiance over all normals is Y/4 for every energy-consistent decode", "[tvector][decode]") {
    std::mt19937 g(9);
    for (double r : {0.0, 0.1, 0.3, 0.5, 0.8, 1.0}) {
        const double Y = 2.5;
        const TVectord t{random_dir(g) * (r * Y), Y, 0, 0};
        CHECK(mean_over_normals(Decode::ahd, t) == Approx(Y / 4).epsilon(2e-5));
        CHECK(mean_over_normals(Decode::geomerics, t) == Approx(Y / 4).epsilon(2e-5));
        CHECK(mean_over_normals(Decode::blend, t) == Approx(Y / 4).epsilon(2e-5));
        CHECK(mean_over_normals(Decode::hallucinated, t) == Approx(Y / 4).epsilon(2e-5));
        // ... for any blend weights, not only the fitted ones.
        for (const BlendKnots k : {BlendKnots{0, 0, 0}, BlendKnots{1, 1, 1}, BlendKnots{0.9f, 0.2f, 0.0f}, BlendKnots{0.1f, 0.7f, 1.0f}}) {
            double sum = 0;
            const int n = 20000;
            for (int i = 0; i < n; ++i)
                sum += Y * decode_ratio(Decode::blend, t.v / t.Y, spherical_fibonacci<double>(uint32_t(i), uint32_t(n)), k);
            CHECK(sum / n == Approx(Y / 4).epsilon(2e-5));
        }
        // Linear SH L1 is energy-consistent until its clamp at 0 bites (|v| > Y/2).
        if (r <= 0.5)
            CHECK(mean_over_normals(Decode::linear, t) == Approx(Y / 4).epsilon(2e-5));
        else
            CHECK(mean_over_normals(Decode::linear, t) > Y / 4);
        // The proposal's literal reading: |v|/4 + (Y - |v|), only right for a single direction.
        CHECK(mean_over_normals(Decode::literal, t) == Approx(r * Y / 4 + (Y - r * Y)).epsilon(2e-5));
    }
}

TEST_CASE("decodes are brightness-independent: no Y + 1e-3 style guard", "[tvector][decode][stability]") {
    const TVectorf base{{0.3f, -0.2f, 0.5f}, 1.0f, 0.1f, -0.05f};
    const Vec3f N = normalize(Vec3f{0.2f, 0.1f, 1.0f});
    for (Decode dec : kAll) {
        const Vec3f e1 = irradiance_rgb(dec, base, N);
        for (float s : {1e-6f, 1e6f, 1e-30f, 1e30f}) {
            const Vec3f es = irradiance_rgb(dec, scale(base, s), N);
            for (int ch = 0; ch < 3; ++ch) {
                REQUIRE(std::isfinite(es[ch]));
                REQUIRE(es[ch] == Approx(e1[ch] * s).epsilon(1e-5));
            }
        }
    }
}

TEST_CASE("decodes stay finite and non-negative at the extremes", "[tvector][stability]") {
    const Vec3f N{0, 0, 1};
    const float denorm = std::numeric_limits<float>::denorm_min() * 64;
    const TVectorf cases[] = {
        {{0, 0, 0}, 0, 0, 0},             // black
        {{0, 0, denorm}, denorm, 0, 0},   // denormal
        {{0, 0, 1e-30f}, 2e-30f, 0, 0},   // tiny
        {{1e30f, 0, 0}, 1e30f, 1e29f, 0}, // huge, all one direction
        {{0, 0, 1.0000001f}, 1.0f, 0, 0}, // |v| > Y by rounding
        {{3e38f, 3e38f, 0}, 3e38f, 0, 0}, // |v| overflows a naive length
        {{0, 0, 0}, -1.0f, 0.5f, 0.2f},   // negative luma (bad filter output)
        {{0, 0, 0}, std::numeric_limits<float>::infinity(), 0, 0},
    };
    for (const auto& t : cases) {
        CHECK(ambient(t) >= 0.0f);
        for (Decode dec : kAll) {
            const Vec3f e = irradiance_rgb(dec, t, N);
            for (int ch = 0; ch < 3; ++ch) {
                REQUIRE(std::isfinite(e[ch]));
                REQUIRE(e[ch] >= 0.0f);
            }
        }
    }
    // |v| > Y by rounding: the ambient term clamps at exactly 0.
    CHECK(ambient(TVectorf{{0, 0, 1.0000001f}, 1.0f, 0, 0}) == 0.0f);
}

TEST_CASE("all samples from one direction and antipodal cancellation", "[tvector][stability]") {
    ProbeAccumulator one;
    const Vec3d d = normalize(Vec3d{1, 2, 3});
    for (int i = 0; i < 1000; ++i)
        one.add({1, 1, 1}, d, 4 * kPi);
    const auto r1 = one.finish();
    CHECK(ambient(r1.t) < 1e-12 * r1.t.Y);
    CHECK(irradiance_luma(Decode::ahd, r1.t, d) == Approx(r1.t.Y).epsilon(1e-12));
    CHECK(irradiance_luma(Decode::ahd, r1.t, -d) == Approx(0).margin(1e-9));

    ProbeAccumulator two;
    for (int i = 0; i < 500; ++i) {
        two.add({1, 1, 1}, d, 4 * kPi);
        two.add({1, 1, 1}, -d, 4 * kPi);
    }
    const auto r2 = two.finish();
    CHECK(length(r2.t.v) < 1e-12 * r2.t.Y);
    CHECK(ambient(r2.t) == Approx(r2.t.Y));
    for (Decode dec : {Decode::ahd, Decode::linear, Decode::geomerics, Decode::blend})
        CHECK(irradiance_luma(dec, r2.t, d) == Approx(r2.t.Y / 4).epsilon(1e-9));
}

TEST_CASE("NaN, Inf and negative samples are rejected and counted, never stored", "[tvector][stability]") {
    ProbeAccumulator acc;
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    CHECK(acc.add({1, 1, 1}, {0, 0, 1}, 4 * kPi));
    CHECK_FALSE(acc.add({nan, 1, 1}, {0, 0, 1}, 4 * kPi));
    CHECK_FALSE(acc.add({1, inf, 1}, {0, 0, 1}, 4 * kPi));
    CHECK_FALSE(acc.add({1, 1, -1}, {0, 0, 1}, 4 * kPi));
    CHECK_FALSE(acc.add({1, 1, 1}, {0, 0, 1}, inf));
    CHECK(acc.add({1, 1, 1}, {0, 0, -1}, 4 * kPi));
    const auto r = acc.finish();
    CHECK(r.samples == 2);
    CHECK(r.rejected == 4);
    CHECK(std::isfinite(r.t.Y));
    CHECK(r.t.Y == Approx(4 * kPi));
}

TEST_CASE("property: every decode is finite and non-negative on random sample sets", "[tvector][property]") {
    std::mt19937 g(2024);
    std::uniform_real_distribution<double> u(0, 1);
    std::lognormal_distribution<double> bright(0.0, 4.0);
    for (int trial = 0; trial < 300; ++trial) {
        ProbeAccumulator acc;
        const int n = 1 + int(u(g) * 64);
        for (int i = 0; i < n; ++i)
            acc.add(Vec3d{bright(g), bright(g), bright(g)} * (u(g) < 0.3 ? 0.0 : 1.0), random_dir(g), 4 * kPi);
        const TVectorf t = acc.finish().t.cast<float>();
        for (int k = 0; k < 16; ++k) {
            const Vec3f N(random_dir(g));
            for (Decode dec : kAll) {
                const Vec3f e = irradiance_rgb(dec, t, N);
                for (int ch = 0; ch < 3; ++ch)
                    REQUIRE((std::isfinite(e[ch]) && e[ch] >= 0.0f));
            }
        }
    }
}

TEST_CASE("decodes: one table of names, each parsed back to itself, unknown names refused", "[tvector][decode]") {
    for (int k = 0; k < kDecodeCount; ++k) {
        Decode d = Decode::ahd;
        REQUIRE(decode_from_name(kDecodeNames[k], d));
        CHECK(int(d) == k);
        CHECK(std::string(decode_name(d)) == kDecodeNames[k]);
        CHECK(std::string(basis_name(parse_basis(kDecodeNames[k]))) == kDecodeNames[k]);
    }
    Decode d = Decode::blend;
    CHECK_FALSE(decode_from_name("seed", d));
    CHECK_FALSE(decode_from_name("ahdx", d));
    CHECK_FALSE(decode_from_name("", d));
    CHECK(d == Decode::blend);
    CHECK(std::string(decode_name(Decode(kDecodeCount))) == "?");
}

// ------------------------------------------------------------------------------------------------
// T-vector + zonal (tz) and the hallucinated decode (docs/tvector.md).

namespace {
double P2(double x) {
    return 0.5 * (3 * x * x - 1);
}
// The quadratic before clamping: 1/4 + (r/2) t + (5/16) z P2(t).
double zonal_quadratic(double r, double t, double z) {
    return 0.25 + 0.5 * r * t + 5.0 / 16.0 * z * P2(t);
}
// Mean over t in [-1, 1] (uniform on the sphere) by Gauss-Legendre: exact for polynomials, and the
// clamped curve is smooth but for two kinks, so 4000 nodes leave < 1e-9.
double mean_over_t(const std::function<double(double)>& f) {
    static std::vector<double> x, w;
    if (x.empty()) tprobe_test::gauss_legendre(4000, x, w);
    double s = 0;
    for (size_t i = 0; i < x.size(); ++i)
        s += w[i] * f(x[i]);
    return s / 2;
}
} // namespace

TEST_CASE("tz: the zonal decode keeps the mean 1/4, is never negative, and is the exact quadratic where that is non-negative",
          "[tvector][decode][tz]") {
    int exact = 0, clamped = 0;
    for (double r : {0.0, 1e-7, 0.1, 0.3, 0.5, 0.7, 0.8660254, 0.95, 1.0})
        for (double z : {-3.0, -0.5, -0.2, 0.0, 0.3, 0.6, 0.9, 1.0, 2.0, 0.5 * (3 * r * r - 1)}) {
            INFO("r " << r << " z " << z);
            const double zc = zonal_clamp(r, z);
            CHECK(zc >= 0.5 * (3 * r * r - 1) - 1e-15);
            CHECK(zc <= 1.0);
            // (1e-7: the quadrature's own error at the clamp's two kinks)
            CHECK(mean_over_t([&](double t) { return zonal_ratio(r, t, z); }) == Approx(0.25).epsilon(1e-7));
            double qmin = 1e300;
            for (int k = 0; k <= 2000; ++k)
                qmin = std::min(qmin, zonal_quadratic(r, -1 + k / 1000.0, zc));
            for (int k = 0; k <= 200; ++k) {
                const double t = -1 + k / 100.0, e = zonal_ratio(r, t, z);
                REQUIRE(std::isfinite(e));
                REQUIRE(e >= 0);
                if (qmin >= 0) REQUIRE(e == Approx(zonal_quadratic(r, t, zc)).margin(1e-15));
            }
            ++(qmin >= 0 ? exact : clamped);
        }
    CHECK(exact > 40);   // most of the grid: the quadratic is non-negative
    CHECK(clamped > 10); // very directional light with a small zonal term
    // In float, as the runtime evaluates it.
    for (float r : {0.0f, 0.5f, 0.99f, 1.0f})
        for (float z : {-0.5f, 0.0f, 1.0f}) {
            double m = 0;
            const int n = 20000;
            for (int i = 0; i < n; ++i)
                m += double(zonal_ratio(r, -1.0f + 2.0f * (float(i) + 0.5f) / float(n), z)) / n;
            CHECK(m == Approx(0.25).epsilon(1e-4));
        }
}

TEST_CASE("tz: exact for grey lighting that is quadratic and zonal about its own L1 axis (as ZH3, from 7 scalars)",
          "[tvector][decode][tz]") {
    std::mt19937 g(21);
    for (int trial = 0; trial < 10; ++trial) {
        const Vec3d a = random_dir(g);
        // L(w) = c0 + c1 t + c2 P2(t), t = a.w: non-negative, and its irradiance too.
        const double c0 = 2, c1 = 0.4 + 0.1 * trial, c2 = trial % 2 ? 0.4 : -0.3;
        auto L = [&](const Vec3d& w) { return c0 + c1 * dot(a, w) + c2 * P2(dot(a, w)); };
        ProbeAccumulator acc;
        for (const auto& p : tprobe_test::sphere_quadrature(8, 16))
            acc.add(Vec3d{1, 1, 1} * L(p.d), p.d, p.w * double(16 * 8));
        const auto res = acc.finish();
        const double Z = tvector_zonal_from_zh3(zh3_from_l2(res.sh).zonal);
        // The zonal scalar is the integral of luma(L) P2(a.w): 4pi c2 / 5 for this lighting.
        CHECK(Z == Approx(4 * kPi * c2 / 5).epsilon(1e-10));
        for (int k = 0; k < 10; ++k) {
            const Vec3d N = random_dir(g);
            // Exact irradiance: Funk-Hecke on the three zonal bands.
            const double t = dot(a, N), exact = kPi * c0 + (2 * kPi / 3) * c1 * t + (kPi / 4) * c2 * P2(t);
            REQUIRE(irradiance_luma(Decode::tz, res.t, Z, N) == Approx(exact).epsilon(1e-10));
            REQUIRE(irradiance_luma(Decode::tz, res.t, Z, N) == Approx(luma(zh3_irradiance(zh3_from_l2(res.sh), N))).epsilon(1e-10));
        }
    }
}

TEST_CASE("tz: one directional light, a uniform sky, and the limits between", "[tvector][decode][tz][stability]") {
    const Vec3d d = normalize(Vec3d{0.3, -0.4, 0.8});
    // A delta light (|v| = Y, Z = Y): the smooth zonal lobe keeps Y/4 on average and stays within
    // 0.1 Y of the exact max(d.N, 0) Y.
    const TVectord delta{d * 2.0, 2.0, 0, 0};
    CHECK(mean_over_normals(Decode::tz, delta) == Approx(0.5).epsilon(2e-5));
    std::mt19937 g(3);
    for (int k = 0; k < 200; ++k) {
        const Vec3d N = random_dir(g);
        const double e = irradiance_luma(Decode::tz, delta, 2.0, N);
        REQUIRE(e >= 0);
        REQUIRE(std::fabs(e - 2.0 * std::max(0.0, dot(d, N))) < 0.1 * 2.0);
    }
    // A uniform sky (v = 0, Z = 0) is exact, and so are the limits of almost-uniform light, for any Z.
    for (double Z : {0.0, -1.0, 2.0})
        CHECK(irradiance_luma(Decode::tz, TVectord{{0, 0, 0}, 4.0, 0, 0}, Z, d) == Approx(1.0).epsilon(1e-15));
    CHECK(irradiance_luma(Decode::tz, TVectord{d * 1e-12, 4.0, 0, 0}, 0.0, -d) == Approx(1.0).epsilon(1e-9));
    // |v| > Y by rounding is taken as fully directional; a non-finite Z gives black or a finite value.
    const TVectorf over{{0, 0, 1.0000001f}, 1.0f, 0, 0};
    for (float Z :
         {1.0f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()})
        for (const Vec3f N : {Vec3f{0, 0, 1}, Vec3f{0, 0, -1}, Vec3f{1, 0, 0}}) {
            const Vec3f e = irradiance_rgb(Decode::tz, over, Z, N);
            for (int ch = 0; ch < 3; ++ch) {
                REQUIRE(std::isfinite(e[ch]));
                REQUIRE(e[ch] >= 0.0f);
            }
        }
    // Brightness-independent, as every decode: E(sT, sZ) = s E(T, Z).
    const TVectorf base{{0.3f, -0.2f, 0.5f}, 1.0f, 0.1f, -0.05f};
    const Vec3f N = normalize(Vec3f{0.2f, 0.1f, -1.0f});
    const Vec3f e1 = irradiance_rgb(Decode::tz, base, 0.4f, N);
    for (float s : {1e-6f, 1e6f, 1e-30f, 1e30f}) {
        const Vec3f es = irradiance_rgb(Decode::tz, scale(base, s), 0.4f * s, N);
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(es[ch] == Approx(e1[ch] * s).epsilon(1e-5));
    }
}

TEST_CASE("hallucinated: ZH3's curve in T-vector units, decoded as tz with that zonal term", "[tvector][decode][tz]") {
    for (double r : {0.0, 0.2, 0.5, 0.8, 1.0}) {
        // The paper's formula on radiance SH: c0 = Y / (2 sqrt(pi)), |c1| = sqrt(3/4pi) |v|,
        // z2 = c0 k (0.08 + 0.6 k), k = |c1| / c0; and Z = z2 / sqrt(5/4pi).
        const double Y = 3.0, c0 = Y * sh::kY0, c1 = sh::kY1 * r * Y, k = c1 / c0;
        const double z2 = c0 * k * (0.08 + 0.6 * k);
        CHECK(hallucinated_zonal(r) * Y == Approx(z2 / std::sqrt(5 / (4 * kPi))).epsilon(1e-12).margin(1e-15));
        const Vec3d d = normalize(Vec3d{1, 2, -0.5});
        const TVectord t{d * (r * Y), Y, 0, 0};
        for (const Vec3d N : {d, -d, normalize(Vec3d{0.1, 1, 0.3})})
            CHECK(irradiance_luma(Decode::hallucinated, t, N) ==
                  Approx(irradiance_luma(Decode::tz, t, hallucinated_zonal(r) * Y, N)).epsilon(1e-14));
    }
}
