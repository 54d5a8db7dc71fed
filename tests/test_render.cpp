// render: the reference's standard errors and what they add to --diff's mean relative error.
#include "cli_helpers.hpp"

#include <tprobe/eval/render.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace tprobe;
using tprobe_test::source_path;

TEST_CASE("render: error summary against a noisy reference, exact on constructed images", "[render]") {
    Image a, b, se;
    a.width = b.width = se.width = 3;
    a.height = b.height = se.height = 1;
    a.pixels = {{1, 1, 1}, {2, 2, 2}, {0, 0, 0}};
    b.pixels = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
    se.pixels = {{0.1f, 0.1f, 0.1f}, {0, 0, 0}, {0.5f, 0.5f, 0.5f}};
    ErrorSummary s;
    error_heatmap(a, b, s, &se);
    CHECK(s.mean_rel_error == Approx((0 + 1 + 1) / 3.0));
    CHECK(s.reference_noise == Approx(std::sqrt(2 / 3.14159265358979) * (0.1 + 0 + 0.5) / 3).epsilon(1e-6));
    error_heatmap(a, b, s);
    CHECK(std::isnan(s.reference_noise));
    se.width = 2;
    se.pixels.resize(2);
    CHECK_THROWS(error_heatmap(a, b, s, &se));
}

// Block means: a uniform 10% excess is 10% in every block; zero-mean noise within each block is
// 0 in the blocks and stays in the per-pixel figure; partial edge blocks count as blocks.
TEST_CASE("render: the block error of luma, exact on constructed images", "[render]") {
    Image b, a, noisy, se;
    b.width = a.width = noisy.width = se.width = 40; // 16-pixel blocks: 3 x 2, the last column and row partial
    b.height = a.height = noisy.height = se.height = 20;
    std::mt19937 g(5);
    std::uniform_real_distribution<float> u(1, 3);
    for (int y = 0; y < 20; ++y)
        for (int x = 0; x < 40; ++x) {
            const float v = u(g);
            b.pixels.push_back({v, v, v});
            a.pixels.push_back({1.1f * v, 1.1f * v, 1.1f * v});
            // +-0.5 alternating over pairs of columns: every block has an even number of columns.
            const float d = (x / 1) % 2 ? -0.5f : 0.5f;
            noisy.pixels.push_back({v + d, v + d, v + d});
            se.pixels.push_back({0.04f, 0.04f, 0.04f});
        }
    ErrorSummary s;
    block_error(a, b, 16, s);
    CHECK(s.block == 16);
    CHECK(s.block_rel_error == Approx(0.1).epsilon(1e-5));
    CHECK(std::isnan(s.block_reference_noise));
    error_heatmap(noisy, b, s, &se, 8);
    CHECK(s.block == 8);
    CHECK(s.mean_rel_error > 0.1);
    CHECK(s.block_rel_error == Approx(0).margin(1e-6));
    // A block of n pixels of standard error 0.04 has 0.04 / sqrt(n).
    block_error(b, b, 1, s, &se);
    double want = 0;
    for (const Vec3f& p : b.pixels)
        want += std::sqrt(2 / 3.14159265358979) * 0.04 / p.x;
    CHECK(s.block_reference_noise == Approx(want / 800).epsilon(1e-5));
    CHECK(s.block_rel_error == 0);
    CHECK_THROWS(block_error(a, b, 0, s));
}

TEST_CASE("render: the reference's standard errors fall as 1/sqrt(spp) and predict its self-difference", "[render]") {
    const Scene scene = load_scene(source_path("scenes/cornell-box/cornell-box.json"));
    Camera cam;
    bool found = false;
    for (const auto& c : scene.cameras)
        if (c.first == "front") cam = c.second, found = true;
    REQUIRE(found);
    RenderOptions o;
    o.width = o.height = 24;
    o.bounces = 2;
    Image se4, se64, se64b;
    o.reference_spp = 4;
    render_reference(scene, cam, o, &se4);
    o.reference_spp = 64;
    const Image r1 = render_reference(scene, cam, o, &se64);
    o.seed = 2;
    const Image r2 = render_reference(scene, cam, o, &se64b);
    double m4 = 0, m64 = 0;
    for (size_t i = 0; i < se4.pixels.size(); ++i)
        m4 += se4.pixels[i].x, m64 += se64.pixels[i].x;
    CHECK(m4 / m64 > 2.5); // sqrt(16) = 4, up to the 4-sample estimates' own spread
    CHECK(m4 / m64 < 6.0);
    // Two independent references differ by noise alone: each one's prediction is half of the
    // difference's variance, so the summary's noise term times sqrt 2 matches the measured mean.
    ErrorSummary s;
    error_heatmap(r2, r1, s, &se64);
    REQUIRE(s.reference_noise > 0);
    CHECK(s.mean_rel_error == Approx(std::sqrt(2.0) * s.reference_noise).epsilon(0.35));
}
