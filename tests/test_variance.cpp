#include <tprobe/core/accumulator.hpp>
#include <tprobe/core/color.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/core/variance.hpp>

#include <catch2/catch.hpp>

#include <random>

using namespace tprobe;

TEST_CASE("Welford matches the two-pass variance and merges exactly", "[variance]") {
    std::mt19937 g(1);
    std::lognormal_distribution<double> d(3, 2);
    std::vector<double> x(1000);
    for (auto& v : x)
        v = d(g) + 1e9; // a large offset breaks the naive sum-of-squares formula
    Welford all, a, b;
    double mean = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        all.add(x[i]);
        (i < 300 ? a : b).add(x[i]);
        mean += x[i];
    }
    mean /= double(x.size());
    double ss = 0;
    for (double v : x)
        ss += (v - mean) * (v - mean);
    CHECK(all.sample_variance() == Approx(ss / double(x.size() - 1)).epsilon(1e-9));
    a.merge(b);
    CHECK(a.n == all.n);
    CHECK(a.sample_variance() == Approx(all.sample_variance()).epsilon(1e-9));
    CHECK(all.variance_of_mean() == Approx(all.sample_variance() / 1000).epsilon(1e-12));
    Welford one;
    one.add(5);
    CHECK(one.sample_variance() == 0.0);
}

TEST_CASE("WelfordVec3: the trace variance of +-a samples is known, merges exactly", "[variance]") {
    // X_i = +-a e_x alternately (mean 0): sum |X_i - mean|^2 = n a^2, so the unbiased per-sample
    // trace variance is n a^2 / (n - 1) and the mean's is a^2 / (n - 1).
    const double a = 3.0;
    const int n = 10;
    WelfordVec3 all, lo, hi;
    for (int i = 0; i < n; ++i) {
        const Vec3d x{i % 2 ? -a : a, 0, 0};
        all.add(x);
        (i < 3 ? lo : hi).add(x);
    }
    CHECK(all.sample_variance() == Approx(n * a * a / (n - 1)).epsilon(1e-12));
    CHECK(all.variance_of_mean() == Approx(a * a / (n - 1)).epsilon(1e-12));
    lo.merge(hi);
    CHECK(lo.n == all.n);
    CHECK(lo.variance_of_mean() == Approx(all.variance_of_mean()).epsilon(1e-12));
    // Isotropic: the trace is the sum of the per-axis variances.
    std::mt19937 g(5);
    std::normal_distribution<double> nd(0, 1);
    WelfordVec3 iso;
    Welford ax[3];
    for (int i = 0; i < 20000; ++i) {
        const Vec3d x{2 * nd(g), 3 * nd(g) + 1e6, nd(g)};
        iso.add(x);
        for (int c = 0; c < 3; ++c)
            ax[c].add(x[c]);
    }
    CHECK(iso.sample_variance() == Approx(ax[0].sample_variance() + ax[1].sample_variance() + ax[2].sample_variance()).epsilon(1e-6));
    CHECK(iso.sample_variance() == Approx(14.0).epsilon(0.03));
    WelfordVec3 one;
    one.add({1, 2, 3});
    CHECK(one.variance_of_mean() == 0.0);
}

TEST_CASE("ProbeAccumulator: v's measured variance ignores a delta light, which the T-only bound counts", "[variance]") {
    // Every sample: a probe ray along +-z (alternately) carrying radiance r, plus a delta light of
    // irradiance E along +x, the same in every sample. X_i = +-4 pi r e_z + E e_x: the trace
    // variance of the mean is (4 pi r)^2 / (n - 1), whatever E is. The T-only bound grows with E.
    const int n = 16;
    const double r = 0.5;
    double tonly[2] = {0, 0};
    for (int withE = 0; withE < 2; ++withE) {
        const double E = withE ? 100.0 : 0.0;
        ProbeAccumulator acc;
        for (int i = 0; i < n; ++i) {
            const ProbeAccumulator::Term t[2] = {{Vec3d{r, r, r}, Vec3d{0, 0, i % 2 ? -1.0 : 1.0}, 4 * kPi},
                                                 {Vec3d{E, E, E}, Vec3d{1, 0, 0}, 1.0}};
            REQUIRE(acc.add_sample(t, 2));
        }
        const auto res = acc.finish();
        const double Y = luma(Vec3d{r, r, r}) * 4 * kPi;
        CHECK(res.v_variance_of_mean == Approx(Y * Y / (n - 1)).epsilon(1e-9));
        tonly[withE] = res.t_only_variance_of_mean;
        // Batches merge to the same estimate.
        ProbeAccumulator a, b;
        for (int i = 0; i < n; ++i) {
            const ProbeAccumulator::Term t[2] = {{Vec3d{r, r, r}, Vec3d{0, 0, i % 2 ? -1.0 : 1.0}, 4 * kPi},
                                                 {Vec3d{E, E, E}, Vec3d{1, 0, 0}, 1.0}};
            (i < 5 ? a : b).add_sample(t, 2);
        }
        a.merge(b);
        CHECK(a.finish().v_variance_of_mean == Approx(res.v_variance_of_mean).epsilon(1e-9));
    }
    CHECK(tonly[1] > 10 * tonly[0]);
}

TEST_CASE("T-only variance is a lower bound on the per-sample trace variance, tight for equal intensities", "[variance]") {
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
        for (auto& x : X)
            mean += x / double(n);
        double tv = 0;
        for (auto& x : X)
            tv += dot(x - mean, x - mean) / double(n);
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
