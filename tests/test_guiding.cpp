// Guided sampling of probe rays (include/tprobe/core/guiding.hpp): the vMF lobe's density, its
// sampling and fit, the mixture, the batch sampler, and guided bakes of analytic scenes.
#include <tprobe/bake.hpp>
#include <tprobe/core/guiding.hpp>
#include <tprobe/error.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/threads.hpp>

#include "bake_helpers.hpp"
#include "cli_helpers.hpp"
#include "quadrature.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

using namespace tprobe;
using tprobe_test::sphere_quadrature;

namespace {

const Vec3d kAxis = normalize(Vec3d{0.3, -0.5, 0.81});

// Quadrature of f over the sphere in a frame whose pole is `axis` (so a narrow lobe is resolved).
template <class F> double integrate(const Vec3d& axis, int n, int m, F&& f) {
    double s = 0;
    for (const auto& q : sphere_quadrature(n, m))
        s += f(to_world(q.d, axis)) * q.w;
    return s;
}

Scene scene_from(const std::string& json) {
    return parse_scene(json, "test.json", "./");
}

ProbeVolume bake_with(const Scene& s, std::uint32_t rays, std::uint32_t bounces, double guiding, std::uint64_t seed = 7) {
    BakeOptions o;
    o.rays = rays;
    o.bounces = bounces;
    o.seed = seed;
    o.guiding = guiding;
    return tprobe_test::bake_resolved(s, o);
}

// Every probe's Y within 4.5 standard errors of `exact` (plus a relative floor for the scene's
// deterministic error), and the mean over the probes of (Y - exact) within 4.5 standard errors
// of that mean: a bias of a fraction of one probe's noise would show there.
void check_unbiased(const ProbeVolume& v, double exact, double floor_rel) {
    double sum = 0, var = 0;
    int n = 0;
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid) continue;
        const double se = std::sqrt(double(p.var_luma));
        CHECK(double(p.t.Y) == Approx(exact).margin(4.5 * se + floor_rel * exact));
        sum += double(p.t.Y) - exact;
        var += double(p.var_luma);
        ++n;
    }
    REQUIRE(n > 0);
    CHECK(std::fabs(sum / n) <= 4.5 * std::sqrt(var) / n + floor_rel * exact);
}

} // namespace

TEST_CASE("vMF lobe: the density integrates to 1 and has the mean cosine coth k - 1/k", "[guiding]") {
    for (double kappa : {1e-4, 0.01, 0.5, 3.0, 20.0, 100.0}) {
        INFO("kappa " << kappa);
        const double total = integrate(kAxis, 400, 16, [&](const Vec3d& d) { return vmf_pdf(kAxis, kappa, d); });
        CHECK(total == Approx(1).epsilon(1e-9));
        const double mean_cos = integrate(kAxis, 400, 16, [&](const Vec3d& d) { return dot(kAxis, d) * vmf_pdf(kAxis, kappa, d); });
        CHECK(mean_cos == Approx(vmf_mean_cosine(kappa)).epsilon(1e-7).margin(1e-12));
        // The fit inverts the mean cosine.
        if (kappa >= 1e-3) CHECK(vmf_kappa_from_mean_cosine(vmf_mean_cosine(kappa)) == Approx(kappa).epsilon(1e-7));
    }
    // Off the lobe's own frame too (a 200 x 400 product rule about +z).
    double total = 0;
    for (const auto& q : sphere_quadrature(200, 400))
        total += vmf_pdf(kAxis, 5.0, q.d) * q.w;
    CHECK(total == Approx(1).epsilon(1e-9));
    // The Langevin function's limits and the fit's edge cases.
    CHECK(vmf_mean_cosine(1e-6) == Approx(1e-6 / 3).epsilon(1e-9));
    CHECK(vmf_mean_cosine(1e3) == Approx(1 - 1e-3).epsilon(1e-12));
    CHECK(vmf_kappa_from_mean_cosine(0) == 0);
    CHECK(vmf_kappa_from_mean_cosine(-0.5) == 0);
}

TEST_CASE("vMF lobe: inverse-CDF sampling follows the density", "[guiding]") {
    // The cosine t = mu.d: u = 0 gives t = 1, and the CDF of the sampled t matches the density's.
    for (double kappa : {0.2, 4.0, 60.0}) {
        INFO("kappa " << kappa);
        CHECK(vmf_sample_cos(kappa, 0.0) == 1.0);
        if (kappa < 10) CHECK(vmf_sample_cos(kappa, std::nextafter(1.0, 0.0)) == Approx(-1).margin(1e-6));
        // F(t) = (e^{k(t-1)} - e^-2k) / (1 - e^-2k) = 1 - u at t = sample(u).
        for (double u : {0.01, 0.3, 0.5, 0.9, 0.999}) {
            const double t = vmf_sample_cos(kappa, u);
            const double F = (std::exp(kappa * (t - 1)) - std::exp(-2 * kappa)) / -std::expm1(-2 * kappa);
            CHECK(F == Approx(1 - u).margin(1e-12));
        }
        // Histogram of t in 16 equal-probability bins, and the first two moments of d.
        const int N = 100000, bins = 16;
        std::vector<int> hist(bins, 0);
        Rng rng(42, std::uint64_t(kappa * 1000));
        double m1 = 0, m2 = 0;
        Vec3d perp{};
        for (int i = 0; i < N; ++i) {
            const double u1 = rng.next_double(), u2 = rng.next_double();
            const Vec3d d = vmf_sample(kAxis, kappa, u1, u2);
            REQUIRE(length(d) == Approx(1).epsilon(1e-12));
            const double t = dot(kAxis, d);
            m1 += t, m2 += t * t;
            perp += d - kAxis * t;
            const double F = (std::exp(kappa * (t - 1)) - std::exp(-2 * kappa)) / -std::expm1(-2 * kappa);
            hist[std::min(bins - 1, int(F * bins))] += 1;
        }
        const double expect = double(N) / bins, sd = std::sqrt(expect * (1 - 1.0 / bins));
        for (int b = 0; b < bins; ++b)
            CHECK(std::fabs(hist[b] - expect) < 5 * sd);
        // E[t] = coth k - 1/k; E[t^2] = 1 - 2 E[t] / k (integration by parts of t^2 e^{kt}).
        const double A = vmf_mean_cosine(kappa), t2 = 1 - 2 * A / kappa;
        CHECK(m1 / N == Approx(A).margin(5 * std::sqrt((t2 - A * A) / N)));
        CHECK(m2 / N == Approx(t2).margin(5 * std::sqrt(1.0 / N)));
        CHECK(length(perp) / N < 5 * std::sqrt(1.0 / N)); // the azimuth is uniform
    }
}

TEST_CASE("defensive mixture: density identities", "[guiding]") {
    const double kappa = 8;
    for (double alpha : {0.1, 0.5, 1.0}) {
        const double total = integrate(kAxis, 300, 16, [&](const Vec3d& d) { return mixture_pdf(alpha, vmf_pdf(kAxis, kappa, d)); });
        CHECK(total == Approx(1).epsilon(1e-9));
        const double opposite = mixture_pdf(alpha, vmf_pdf(kAxis, kappa, -kAxis));
        CHECK(opposite >= alpha / (4 * kPi));
        CHECK(opposite == alpha / (4 * kPi) + (1 - alpha) * vmf_pdf_cos(kappa, -1));
    }
    CHECK(mixture_pdf(1, 123.0) == 1 / (4 * kPi));
    CHECK(mixture_pdf(0, 123.0) == 123.0);
}

TEST_CASE("lobe fit from a T-vector", "[guiding]") {
    // A vMF's own (v, Y) from very many samples (sum y^2 -> 0): v = A(k) mu, Y = 1 gives back mu and k.
    const GuidingLobe l = fit_guiding_lobe(kAxis * vmf_mean_cosine(7.5), 1.0, 1e-15);
    REQUIRE(l.valid());
    CHECK(l.kappa == Approx(7.5).epsilon(1e-6));
    CHECK(dot(l.axis, kAxis) == Approx(1).epsilon(1e-12));
    CHECK(fit_guiding_lobe(kAxis * 2.0, 2.0, 1e-9).kappa == 50);    // all light from one direction: the cap
    CHECK_FALSE(fit_guiding_lobe(kAxis * 0.01, 1.0, 1e-9).valid()); // nearly isotropic: no lobe
    CHECK_FALSE(fit_guiding_lobe(kAxis, 0.0, 1e-9).valid());
    CHECK_FALSE(fit_guiding_lobe(Vec3d{}, 1.0, 1e-9).valid());
    CHECK_FALSE(fit_guiding_lobe(kAxis * std::nan(""), 1.0, 1e-9).valid());
    // The noise correction: n_eff = 16 equal samples whose mean resultant is 1/4, what isotropic
    // light gives on average (E R^2 = 1/n_eff), fit no lobe; with R^2 = 0.5 they fit the lobe of
    // rho^2 = (16 * 0.5 - 1) / 15.
    CHECK_FALSE(fit_guiding_lobe(kAxis * 0.25, 1.0, 1.0 / 16).valid());
    const GuidingLobe c = fit_guiding_lobe(kAxis * std::sqrt(0.5), 1.0, 1.0 / 16);
    REQUIRE(c.valid());
    CHECK(vmf_mean_cosine(c.kappa) == Approx(std::sqrt(7.0 / 15)).epsilon(1e-9));
    CHECK_FALSE(fit_guiding_lobe(kAxis, 1.0, 1.0).valid()); // one sample says nothing
}

TEST_CASE("batch direction sampler: uniform batches are the unguided Fibonacci directions", "[guiding]") {
    Rng rng(5, 9);
    const Rotation R = random_rotation(rng);
    const std::uint32_t n = 37;
    const ProbeDirectionSampler plain(R, n);
    // A share of 0 or no lobe leaves the batch uniform: the same directions, density and weight.
    const ProbeDirectionSampler off(R, n, GuidingLobe{}, 0.5, 0.3, 0.7), zero(R, n, fit_guiding_lobe(kAxis, 1.0, 1e-9), 0.0, 0.3, 0.7);
    for (const ProbeDirectionSampler* s : {&plain, &off, &zero}) {
        REQUIRE_FALSE(s->guided());
        for (std::uint32_t k = 0; k < n; ++k) {
            Vec3f d;
            float pdf;
            double w;
            s->sample(k, d, pdf, w);
            const Vec3f expect = R.apply(spherical_fibonacci<float>(k, n));
            CHECK(std::memcmp(&d, &expect, sizeof d) == 0);
            CHECK(pdf == float(1.0 / (4 * kPi)));
            CHECK(w == 4 * kPi);
            CHECK(s->pdf(d) == pdf);
        }
    }
    // The defensive floor holds for any share and batch size: a batch of 1 stays uniform, and at
    // least a tenth of a guided batch is uniform.
    const GuidingLobe lobe = fit_guiding_lobe(kAxis, 1.0, 1e-9);
    CHECK_FALSE(ProbeDirectionSampler(R, 1, lobe, 0.9, 0.3, 0.7).guided());
    for (std::uint32_t count : {2u, 7u, 10u, 64u})
        for (double share : {0.5, 0.9, 1.0}) {
            const ProbeDirectionSampler s(R, count, lobe, share, 0.3, 0.7);
            CHECK(s.guided());
            CHECK(s.alpha() >= 0.1);
        }
}

TEST_CASE("batch direction sampler: precomputed uniform points give the same bits", "[guiding]") {
    Rng rng(6, 2);
    const Rotation R = random_rotation(rng);
    const GuidingLobe lobe = fit_guiding_lobe(kAxis * 0.7, 1.0, 1e-9);
    REQUIRE(lobe.valid());
    for (std::uint32_t n : {1u, 16u, 37u, 256u})
        for (double share : {0.0, 0.5}) {
            INFO("count " << n << ", share " << share);
            const ProbeDirectionSampler s(R, n, lobe, share, 0.3, 0.7);
            std::vector<Vec3f> uniform(s.uniform_count());
            for (std::uint32_t j = 0; j < s.uniform_count(); ++j)
                uniform[j] = spherical_fibonacci<float>(j, s.uniform_count());
            for (std::uint32_t k = 0; k < n; ++k) {
                Vec3f d0, d1;
                float p0, p1;
                double w0, w1;
                s.sample(k, d0, p0, w0);
                s.sample(k, uniform.data(), d1, p1, w1);
                REQUIRE(std::memcmp(&d0, &d1, sizeof d0) == 0);
                REQUIRE(std::memcmp(&p0, &p1, sizeof p0) == 0);
                REQUIRE(std::memcmp(&w0, &w1, sizeof w0) == 0);
            }
        }
}

TEST_CASE("batch direction sampler: guided batches estimate integrals without bias", "[guiding]") {
    // f(d) = exp(3 a.d) + 0.2 over the sphere: 4 pi sinh(3)/3 + 0.8 pi. The lobe deliberately off
    // the function's peak; every batch under a new rotation and shift; the mean over batches of
    // the batch estimate sum f w / n must match within a few standard errors.
    const Vec3d a = normalize(Vec3d{1, 0.2, -0.3});
    const double exact = 4 * kPi * std::sinh(3.0) / 3 + 0.2 * 4 * kPi;
    const GuidingLobe lobe = fit_guiding_lobe(normalize(a + Vec3d{0, 0.5, 0}) * 0.6, 1.0, 1e-9);
    REQUIRE(lobe.valid());
    for (double share : {0.25, 0.5, 0.9}) {
        INFO("share " << share);
        const std::uint32_t n = 24, batches = 4000;
        double sum = 0, sum2 = 0;
        for (std::uint32_t b = 0; b < batches; ++b) {
            Rng rng(11, b);
            const Rotation R = random_rotation(rng);
            const double s1 = rng.next_double(), s2 = rng.next_double();
            const ProbeDirectionSampler dirs(R, n, lobe, share, s1, s2);
            REQUIRE(dirs.guided());
            CHECK(dirs.alpha() == Approx(double(dirs.uniform_count()) / n));
            double est = 0;
            for (std::uint32_t k = 0; k < n; ++k) {
                Vec3f d;
                float pdf;
                double w;
                dirs.sample(k, d, pdf, w);
                REQUIRE(std::fabs(length(d) - 1.0f) < 1e-6f);
                REQUIRE(w == Approx(1 / dirs.pdf_d(d)));
                REQUIRE(pdf == dirs.pdf(d));
                est += (std::exp(3 * dot(a, Vec3d(d))) + 0.2) * w;
            }
            est /= n;
            sum += est, sum2 += est * est;
        }
        const double mean = sum / batches, se = std::sqrt(std::max(0.0, sum2 / batches - mean * mean) / batches);
        CHECK(mean == Approx(exact).margin(4 * se));
        CHECK(se < 0.01 * exact);
    }
}

TEST_CASE("guided bake: probe above a diffuse plane under a uniform sky is unbiased", "[guiding][bake]") {
    // Y = 2 pi L (the sky) + 2 pi rho L (the plane, lit by the sky alone); the plane is 2e4 across
    // at height >= 0.5, which leaves about 1e-4 of the sky's half uncovered.
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.5}},
        "objects": [{"type": "quad", "corner": [-10000, 0, 10000], "u": [20000, 0, 0], "v": [0, 0, -20000], "material": "m"}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"bounds": {"min": [-1, 0.5, -1], "max": [1, 1.5, 1]}, "spacing": 0.5, "band": 1.5, "levels": 1, "refine": 0}})");
    const double exact = 2 * kPi * (1 + 0.5);
    for (double g : {0.5, 0.9}) {
        INFO("guiding " << g);
        check_unbiased(bake_with(s, 128, 2, g), exact, 1e-3);
    }
}

TEST_CASE("guided bake: a single emissive quad seen from free space is unbiased", "[guiding][bake]") {
    // A 1 x 1 quad of radiance 10 at height 2 above the probes, facing down, nothing else: Y = Le
    // times its solid angle. For a point on the axis of a 2a x 2b rectangle at distance d,
    // Omega = 4 asin(ab / sqrt((a^2 + d^2)(b^2 + d^2))); off the axis, sums and differences of
    // such corner rectangles (Omega of the rectangle [x0, x1] x [z0, z1] from the origin corner).
    const Scene s = scene_from(R"({"materials": {"lamp": {"albedo": 0, "emission": 10}},
        "objects": [{"type": "quad", "corner": [-0.5, 2, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"}],
        "probes": {"bounds": {"min": [-0.5, 0, -0.5], "max": [0.5, 1, 0.5]}, "spacing": 0.5, "band": 5, "levels": 1, "refine": 0}})");
    // Solid angle of the rectangle [0, x] x [0, z] at height h seen from its corner's foot:
    // asin(x z / sqrt((x^2 + h^2)(z^2 + h^2))) (the on-axis formula's quarter).
    const auto corner = [](double x, double z, double h) {
        const double sx = x < 0 ? -1 : 1, sz = z < 0 ? -1 : 1;
        x = std::fabs(x), z = std::fabs(z);
        return sx * sz * std::asin(x * z / std::sqrt((x * x + h * h) * (z * z + h * h)));
    };
    for (double g : {0.5, 0.9}) {
        INFO("guiding " << g);
        const ProbeVolume v = bake_with(s, 64, 1, g);
        int n = 0;
        for (const ProbeRecord& p : v.probes) {
            if (!p.valid) continue;
            const Vec3d q(v.position(p));
            const double h = 2 - q.y;
            const double omega = corner(0.5 - q.x, 0.5 - q.z, h) - corner(-0.5 - q.x, 0.5 - q.z, h) - corner(0.5 - q.x, -0.5 - q.z, h) +
                                 corner(-0.5 - q.x, -0.5 - q.z, h);
            const double exact = 10 * omega;
            CHECK(double(p.t.Y) == Approx(exact).margin(4.5 * std::sqrt(double(p.var_luma)) + 1e-4 * exact));
            ++n;
        }
        CHECK(n == 27);
        INFO(v.probes.size());
    }
}

TEST_CASE("guided bake: furnace inside a closed emissive sphere is unbiased", "[guiding][bake]") {
    // Y = 4 pi Le / (1 - rho) (every bounce adds rho times the last; rho^40 is negligible).
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.5, "emission": 0.25}},
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 4, "inside": true, "subdivisions": 24, "material": "m"}],
        "probes": {"bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]}, "spacing": 1, "band": 1.0, "levels": 1, "refine": 0}})");
    check_unbiased(bake_with(s, 64, 40, 0.9), 4 * kPi * 0.25 / 0.5, 0.005);
}

TEST_CASE("guided bake: adaptive batches and thread counts give the same bits", "[guiding][bake]") {
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.6}},
        "objects": [{"type": "box", "min": [0, 0, 0], "max": [2, 1, 1], "inside": true, "material": "m"}],
        "lights": [{"type": "point", "position": [0.4, 0.6, 0.5], "intensity": 1.0}],
        "probes": {"spacing": 0.25, "band": 1.0, "levels": 1, "refine": 0}})");
    BakeOptions o;
    o.rays = 96;
    o.bounces = 2;
    o.seed = 3;
    o.guiding = 0.5;
    o.target_error = 0.02;
    o = resolve_options(s, o);
    BakeStats st;
    const ProbeVolume a = bake(s, o, st);
    ProbeVolume b;
    {
        ThreadLimit one(1);
        b = bake(s, o, st);
    }
    REQUIRE(a.probes.size() == b.probes.size());
    bool any_more = false;
    for (size_t n = 0; n < a.probes.size(); ++n) {
        CHECK(std::memcmp(&a.probes[n].t, &b.probes[n].t, sizeof a.probes[n].t) == 0);
        CHECK(a.probes[n].samples == b.probes[n].samples);
        any_more |= a.probes[n].samples > 16;
    }
    CHECK(any_more); // some probes took guided batches
    CHECK(a.meta.at("bake_guiding") == "0.5");
}

TEST_CASE("guiding 0 is the unguided estimator", "[guiding][bake]") {
    // Off, the estimator takes the unguided path: one stratified batch of all the rays, weights
    // 4 pi, MIS against 1/4pi for the environment (the lamp's two triangles are sampled in their
    // solid angle). Its bits are fixed here: an FNV-1a digest of the probes' T-vectors, SH,
    // variances and counts, recorded with the unguided estimator alone, so that guiding cannot
    // change them.
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.6}, "lamp": {"albedo": 0, "emission": 4}},
        "objects": [{"type": "box", "min": [0, 0, 0], "max": [2, 1, 1], "inside": true, "material": "m"},
                    {"type": "quad", "corner": [0.8, 0.99, 0.4], "u": [0.3, 0, 0], "v": [0, 0, 0.3], "material": "lamp"}],
        "environment": {"type": "constant", "radiance": 0.1},
        "lights": [{"type": "point", "position": [1.4, 0.6, 0.5], "intensity": 1.0}],
        "probes": {"spacing": 0.5, "band": 1.0, "levels": 1, "refine": 0}})");
    const ProbeVolume v = bake_with(s, 48, 2, 0.0);
    std::uint64_t h = 0xcbf29ce484222325ull;
    auto mix = [&](const void* p, size_t n) {
        for (size_t i = 0; i < n; ++i)
            h = (h ^ static_cast<const unsigned char*>(p)[i]) * 0x100000001b3ull;
    };
    for (const ProbeRecord& p : v.probes) {
        mix(&p.t, sizeof p.t);
        mix(&p.sh, sizeof p.sh);
        mix(&p.var_luma, sizeof p.var_luma);
        mix(&p.var_t_only, sizeof p.var_t_only);
        mix(&p.samples, sizeof p.samples);
    }
    INFO("digest " << std::hex << h);
    CHECK(h == 0x191552eb260d9c9aull);
    CHECK(v.meta.count("bake_guiding") == 0);
}

TEST_CASE("guiding settings: scene JSON, range and checkpoint key", "[guiding]") {
    const std::string base = R"({"probes": {"bounds": {"min": [0, 0, 0], "max": [1, 1, 1]}, "spacing": 1}, "bake": {"guiding": )";
    CHECK(scene_from(base + "0.25}}").bake.guiding == 0.25);
    CHECK(scene_from(base + "0}}").bake.guiding == 0);
    for (const char* bad : {"1.5", "-0.1", "\"lots\""}) {
        INFO(bad);
        try {
            scene_from(base + bad + "}}");
            FAIL("accepted");
        } catch (const Error& e) {
            CHECK(std::string(e.what()).find("guiding") != std::string::npos);
        }
    }
    const Scene s = scene_from(base + "0.25}}");
    BakeOptions o;
    CHECK(resolve_options(s, o).guiding == 0.25);
    o.guiding = 0;
    CHECK(resolve_options(s, o).guiding == 0);
    o.guiding = 0.95;
    CHECK_THROWS_WITH(resolve_options(s, o), Catch::Contains("guiding") && Catch::Contains("0.9"));
    // A checkpoint of a guided bake is not one of the unguided bake (nor of another share); the
    // unguided key does not mention guiding.
    o.guiding = 0;
    BakeStats st;
    const std::string off = TiledBake(s, resolve_options(s, o), st).key();
    o.guiding = 0.25;
    const std::string quarter = TiledBake(s, resolve_options(s, o), st).key();
    o.guiding = 0.5;
    const std::string half = TiledBake(s, resolve_options(s, o), st).key();
    CHECK(off.find("guiding") == std::string::npos);
    CHECK(quarter.find("guiding 0.25") != std::string::npos);
    CHECK(off != quarter);
    CHECK(quarter != half);
}

TEST_CASE("guided bake: shards merged and the CLI give the single-process volume byte for byte", "[guiding][shard]") {
    const std::string dir = tprobe_test::temp_dir("guided-shards");
    const std::string scene = tprobe_test::source_path("scenes/cornell-box/cornell-box.json");
    const std::string settings = " --rays 64 --guiding 0.5 --spacing 100 --quiet";
    REQUIRE(tprobe_test::run_cli("bake " + scene + " -o " + dir + "/whole.vdb" + settings).status == 0);
    std::string parts;
    for (int s = 0; s < 2; ++s) {
        const std::string part = dir + "/part" + std::to_string(s) + ".tpart";
        const auto r =
            tprobe_test::run_cli("bake " + scene + " -o " + part + settings + " --tile-probes 32 --shard " + std::to_string(s) + "/2");
        INFO(r.output);
        REQUIRE(r.status == 0);
        parts = part + " " + parts;
    }
    const auto m = tprobe_test::run_cli("merge " + parts + "-o " + dir + "/merged.vdb --quiet");
    INFO(m.output);
    REQUIRE(m.status == 0);
    const std::string a = tprobe_test::read_bytes(dir + "/whole.vdb"), b = tprobe_test::read_bytes(dir + "/merged.vdb");
    CHECK(!a.empty());
    CHECK(a == b);
    // The unguided bake is another volume, and a bad --guiding is refused naming the option.
    REQUIRE(tprobe_test::run_cli("bake " + scene + " -o " + dir + "/off.vdb --rays 64 --spacing 100 --quiet").status == 0);
    CHECK(tprobe_test::read_bytes(dir + "/off.vdb") != a);
    const auto bad = tprobe_test::run_cli("bake " + scene + " -o " + dir + "/bad.vdb --rays 64 --guiding 1.5");
    CHECK(bad.status != 0);
    CHECK(bad.output.find("--guiding") != std::string::npos);
}
