#include <tprobe/core/accumulator.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/core/variance.hpp>

#include <catch2/catch.hpp>

#include <random>

using namespace tprobe;

TEST_CASE("Welford matches the two-pass variance and merges exactly", "[variance]") {
    std::mt19937 g(1);
    std::lognormal_distribution<double> d(3, 2);
    std::vector<double> x(1000);
    for (auto& v : x) v = d(g) + 1e9; // a large offset breaks the naive sum-of-squares formula
    Welford all, a, b;
    double mean = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        all.add(x[i]);
        (i < 300 ? a : b).add(x[i]);
        mean += x[i];
    }
    mean /= double(x.size());
    double ss = 0;
    for (double v : x) ss += (v - mean) * (v - mean);
    CHECK(all.sample_variance() == Approx(ss / double(x.size() - 1)).epsilon(1e-9));
    a.merge(b);
    CHECK(a.n == all.n);
    CHECK(a.sample_variance() == Approx(all.sample_variance()).epsilon(1e-9));
    CHECK(all.variance_of_mean() == Approx(all.sample_variance() / 1000).epsilon(1e-12));
    Welford one;
    one.add(5);
    CHECK(one.sample_variance() == 0.0);
}

TEST_CASE("T-only variance is a lower bound on the per-sample trace variance, tight for equal intensities",
          "[variance]") {
    std::mt19937 g(3);
    std::uniform_real_distribution<double> u(0, 1);
    for (int trial = 0; trial < 100; ++trial) {
        const bool equal = trial % 2 == 0;
        ProbeAccumulator acc;
        std::vector<Vec3d> X;
        const int n = 64;
        for (int i = 0; i < n; ++i) {
            const Vec3d d = uniform_sphere(u(g), u(g) * 0.3); // a clustered cone-ish set
            const double I = equal ? 1.0 : u(g) * 5;
            acc.add({I, I, I}, d, 4 * kPi);
            X.push_back(d * (4 * kPi * I));
        }
        const auto r = acc.finish();
        // Population trace variance of X (the bound is for E|X|^2 - |EX|^2 with E the sample mean).
        Vec3d mean{};
        for (auto& x : X) mean += x / double(n);
        double tv = 0;
        for (auto& x : X) tv += dot(x - mean, x - mean) / double(n);
        const double bound = t_only_variance_per_sample(r.t);
        REQUIRE(bound <= tv * (1 + 1e-9) + 1e-9);
        if (equal) REQUIRE(bound == Approx(tv).epsilon(1e-9));
        REQUIRE(r.t_only_variance_of_mean == Approx(bound / n));
    }
}

TEST_CASE("variances clamp at 0 and scale with lambda^2", "[variance]") {
    const TVectord t{{0, 0, 1.0 + 1e-15}, 1.0, 0, 0};
    CHECK(t_only_variance_per_sample(t) == 0.0);
    const TVectord a{{0.3, 0, 0}, 1.0, 0, 0};
    CHECK(t_only_variance_per_sample(scale(a, 7.0)) == Approx(49 * t_only_variance_per_sample(a)));
    // No overflow for a 1e30 probe.
    CHECK(std::isfinite(t_only_variance_per_sample(scale(a, 1e30))));
}
