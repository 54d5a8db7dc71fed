#include <tprobe/core/color.hpp>

#include <catch2/catch.hpp>

#include <random>

using namespace tprobe;

TEST_CASE("YCoCg-R lifting: Y is R/4 + G/2 + B/4 and chroma is zero for grey", "[color]") {
    const auto c = rgb_to_ycocg(Vec3d{0.8, 0.4, 0.2});
    CHECK(c.Y == Approx(0.8 / 4 + 0.4 / 2 + 0.2 / 4).epsilon(1e-15));
    CHECK(c.Co == Approx(0.6).epsilon(1e-15));
    CHECK(c.Cg == Approx(0.4 - 0.5).epsilon(1e-15));
    const auto g = rgb_to_ycocg(Vec3f{3.f, 3.f, 3.f});
    CHECK(g.Y == 3.f);
    CHECK(g.Co == 0.f);
    CHECK(g.Cg == 0.f);
}

TEST_CASE("YCoCg-R lifting is exactly invertible", "[color]") {
    // Dyadic inputs: every lifting step is exact, so the round trip must be bit-exact.
    std::mt19937 gen(7);
    std::uniform_int_distribution<int> q(0, 4096);
    for (int i = 0; i < 10000; ++i) {
        const Vec3f rgb{q(gen) / 64.f, q(gen) / 64.f, q(gen) / 64.f};
        const Vec3f back = ycocg_to_rgb(rgb_to_ycocg(rgb));
        REQUIRE(back == rgb);
    }
    // Arbitrary floats: within a few ulps.
    std::uniform_real_distribution<double> u(0.0, 1e4);
    for (int i = 0; i < 10000; ++i) {
        const Vec3d rgb{u(gen), u(gen), u(gen)};
        const Vec3d back = ycocg_to_rgb(rgb_to_ycocg(rgb));
        for (int k = 0; k < 3; ++k)
            REQUIRE(back[k] == Approx(rgb[k]).epsilon(1e-12).margin(1e-10));
    }
}

TEST_CASE("YCoCg-R lifting is linear", "[color]") {
    const Vec3d a{1, 2, 3}, b{0.5, 0.25, 4};
    const auto ca = rgb_to_ycocg(a), cb = rgb_to_ycocg(b), cs = rgb_to_ycocg(a * 2.0 + b);
    CHECK(cs.Y == Approx(2 * ca.Y + cb.Y));
    CHECK(cs.Co == Approx(2 * ca.Co + cb.Co));
    CHECK(cs.Cg == Approx(2 * ca.Cg + cb.Cg));
}
