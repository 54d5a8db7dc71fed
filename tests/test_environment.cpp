// Environment importance sampling: the density sample() reports is the one it samples with, and
// the one pdf() and eval(d, pdf) report for the same direction.
#include "trace/environment.hpp"
#include <tprobe/core/sampling.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <memory>

using namespace tprobe;

namespace {

// A map of w x h pixels, every pixel a distinct radiance (so eval tells pixels apart), with one
// pixel 1000x brighter than the rest, as a sun would be.
Environment test_map(int w, int h, float rotation) {
    Environment env;
    env.kind = Environment::Kind::map;
    env.map = std::make_shared<Image>();
    env.map->width = w;
    env.map->height = h;
    env.map->pixels.resize(size_t(w) * size_t(h));
    Rng rng(7, 1);
    for (auto& p : env.map->pixels)
        p = Vec3f{0.1f + rng.next_float(), 0.2f + rng.next_float(), 0.05f + rng.next_float()};
    env.map->at(w / 3, h / 4) = Vec3f{1500, 1200, 900};
    env.scale = 2.0f;
    env.rotation = rotation;
    return env;
}

float max3(const Vec3f& v) {
    return std::max(v.x, std::max(v.y, v.z));
}

// The exact normaliser of the sampling density: sum over pixels of max channel x solid angle.
double weight_total(const Environment& env) {
    const Image& m = *env.map;
    double total = 0;
    for (int y = 0; y < m.height; ++y) {
        const double omega = 2 * kPi / m.width * (std::cos(kPi * y / m.height) - std::cos(kPi * (y + 1) / m.height));
        for (int x = 0; x < m.width; ++x)
            total += double(max3(m.at(x, y) * env.scale)) * omega;
    }
    return total;
}

// Draws 20 000 samples, checking each; returns how many fall outside their pixel by eval's and
// pdf()'s reading (float rounding at a pixel edge).
int sampling_mismatches(const Environment& env) {
    const EnvironmentLight light(env);
    REQUIRE(light.importance_sampled());
    const double total = weight_total(env);
    Rng rng(3, 5);
    const int n = 20000;
    int mismatched = 0;
    for (int i = 0; i < n; ++i) {
        const float u1 = rng.next_float(), u2 = rng.next_float(), u3 = rng.next_float(), u4 = rng.next_float();
        float pdf = 0;
        Vec3f Le;
        const Vec3f d = light.sample(u1, u2, u3, u4, pdf, Le);
        REQUIRE(std::fabs(length(d) - 1.0f) < 1e-6f);
        REQUIRE(pdf > 0);
        // The density is max channel / total inside each pixel: each sample's estimate of the
        // normaliser is exact (zero-variance for the max channel).
        REQUIRE(double(max3(Le)) / double(pdf) == Approx(total).epsilon(1e-5));
        // The three steps give the same bits as the one call.
        EnvironmentLight::Pick pk;
        light.pick(u1, u2, u3, u4, pk);
        light.resolve(pk);
        float pdf2 = 0;
        Vec3f Le2;
        const Vec3f d2 = light.sample(pk, pdf2, Le2);
        REQUIRE((d2.x == d.x && d2.y == d.y && d2.z == d.z && pdf2 == pdf && Le2.x == Le.x));
        // The direction lies in the pixel it was drawn from: eval and pdf agree with the sample,
        // except within float rounding of a pixel edge.
        float pdf3 = 0;
        const Vec3f L3 = light.eval(d, pdf3);
        if (!(L3.x == Le.x && L3.y == Le.y && L3.z == Le.z && pdf3 == pdf && light.pdf(d) == pdf)) ++mismatched;
    }
    return mismatched;
}

} // namespace

TEST_CASE("environment map sampling: exact density, in the sampled pixel, pick/resolve identical", "[environment]") {
    // At most 1 in 1000 samples on a pixel edge by rounding.
    SECTION("64 x 32, rotated (series azimuth)") {
        CHECK(sampling_mismatches(test_map(64, 32, 0.7f)) <= 20);
    }
    SECTION("1024 x 512") {
        CHECK(sampling_mismatches(test_map(1024, 512, -0.1f)) <= 20);
    }
    SECTION("8 x 4: pixels pi/4 wide, the series' limit") {
        CHECK(sampling_mismatches(test_map(8, 4, 2.5f)) <= 20);
    }
    SECTION("4 x 2: wide pixels (libm azimuth)") {
        CHECK(sampling_mismatches(test_map(4, 2, 2.5f)) <= 20);
    }
    SECTION("50 x 25: partial tiles at the right and bottom edges") {
        CHECK(sampling_mismatches(test_map(50, 25, 1.0f)) <= 20);
    }
    SECTION("1 x 1") {
        CHECK(sampling_mismatches(test_map(1, 1, 0.0f)) <= 20);
    }
}

TEST_CASE("environment sampling density integrates to one over the sphere", "[environment]") {
    Environment sky;
    sky.kind = Environment::Kind::sky;
    struct Case {
        Environment env;
        int w, h; // the sampling table's size
    };
    for (const Case& c : {Case{test_map(64, 32, 0.3f), 64, 32}, Case{test_map(50, 25, 0.2f), 50, 25}, Case{sky, 256, 128}}) {
        const EnvironmentLight light(c.env);
        // The density is constant per table pixel, so a midpoint rule aligned with the pixels
        // (k x k points per pixel, uniform in cos theta and phi) integrates it exactly.
        const int k = 3;
        double sum = 0;
        for (int y = 0; y < c.h; ++y) {
            const double z0 = std::cos(kPi * y / c.h), z1 = std::cos(kPi * (y + 1) / c.h);
            for (int a = 0; a < k; ++a) {
                const double z = z0 + (z1 - z0) * (a + 0.5) / k, v = std::acos(z) / kPi;
                for (int x = 0; x < c.w * k; ++x) {
                    const Vec3f d = EnvironmentLight::uv_to_dir(float((x + 0.5) / (c.w * k)), float(v), c.env.rotation);
                    sum += double(light.pdf(d)) * (z0 - z1) / k * (2 * kPi / (c.w * k));
                }
            }
        }
        CHECK(sum == Approx(1.0).epsilon(1e-5));
    }
}

TEST_CASE("sky sampling: radiance is the analytic sky, estimator unbiased", "[environment]") {
    Environment env;
    env.kind = Environment::Kind::sky;
    const EnvironmentLight light(env);
    Rng rng(11, 2);
    // Irradiance on an upward normal: the sampled estimate against a fine quadrature.
    double est = 0, quad = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
        const float u1 = rng.next_float(), u2 = rng.next_float(), u3 = rng.next_float(), u4 = rng.next_float();
        float pdf = 0;
        Vec3f Le;
        const Vec3f d = light.sample(u1, u2, u3, u4, pdf, Le);
        const Vec3f e = light.eval(d);
        REQUIRE((Le.x == e.x && Le.y == e.y && Le.z == e.z));
        if (d.y > 0) est += double(Le.y) * d.y / pdf / n;
    }
    const int nz = 4096;
    for (int i = 0; i < nz; ++i) {
        const double z = (i + 0.5) / nz;
        quad += double(light.eval(Vec3f(Vec3d{std::sqrt(1 - z * z), z, 0})).y) * z * 2 * kPi / nz;
    }
    CHECK(est == Approx(quad).epsilon(0.01));
}
