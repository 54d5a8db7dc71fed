// render: the reference's standard errors and what they add to --diff's mean relative error.
#include "cli_helpers.hpp"

#include <tprobe/render.hpp>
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
    for (size_t i = 0; i < se4.pixels.size(); ++i) m4 += se4.pixels[i].x, m64 += se64.pixels[i].x;
    CHECK(m4 / m64 > 2.5); // sqrt(16) = 4, up to the 4-sample estimates' own spread
    CHECK(m4 / m64 < 6.0);
    // Two independent references differ by noise alone: each one's prediction is half of the
    // difference's variance, so the summary's noise term times sqrt 2 matches the measured mean.
    ErrorSummary s;
    error_heatmap(r2, r1, s, &se64);
    REQUIRE(s.reference_noise > 0);
    CHECK(s.mean_rel_error == Approx(std::sqrt(2.0) * s.reference_noise).epsilon(0.35));
}
