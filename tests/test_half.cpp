#include <tprobe/core/half.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace tprobe;

TEST_CASE("half conversion: golden bit patterns", "[half]") {
    CHECK(float_to_half_bits(1.0f) == 0x3c00);
    CHECK(float_to_half_bits(-2.0f) == 0xc000);
    CHECK(float_to_half_bits(65504.0f) == 0x7bff);
    CHECK(float_to_half_bits(0x1p-24f) == 0x0001);
    CHECK(float_to_half_bits(0x1p-14f) == 0x0400);
    CHECK(float_to_half_bits(0.1f) == 0x2e66);
    CHECK(float_to_half_bits(0.0f) == 0x0000);
    CHECK(float_to_half_bits(-0.0f) == 0x8000);
    CHECK(float_to_half_bits(INFINITY) == 0x7c00);
    CHECK(float_to_half_bits(65520.0f) == 0x7c00);
    CHECK(float_to_half_bits(65519.0f) == 0x7bff);
    CHECK((float_to_half_bits(NAN) & 0x7c00) == 0x7c00);
    // Round to nearest, ties to even.
    CHECK(float_to_half_bits(1.0f + 0x1p-11f) == 0x3c00);
    CHECK(float_to_half_bits(1.0f + 3 * 0x1p-11f) == 0x3c02);
    CHECK(float_to_half_bits(0x1p-25f) == 0x0000);
    CHECK(float_to_half_bits(0x1.8p-25f) == 0x0001);
    CHECK(float_to_half_bits(0x1p-26f) == 0x0000);
}

TEST_CASE("half round trip is exact for all 63488 finite halves", "[half]") {
    for (uint32_t h = 0; h < 0x10000; ++h) {
        if ((h & 0x7c00) == 0x7c00) continue;
        const float f = half_bits_to_float(uint16_t(h));
        REQUIRE(float_to_half_bits(f) == h);
    }
}

TEST_CASE("half storage saturates, never Inf or NaN", "[half]") {
    CHECK(float_to_half_saturate(1e5f) == 0x7bff);
    CHECK(float_to_half_saturate(-1e30f) == 0xfbff);
    CHECK(float_to_half_saturate(NAN) == 0);
}

TEST_CASE("exposure scale keeps half's relative precision at any brightness", "[half]") {
    std::mt19937 g(5);
    for (float top : {1e-6f, 1e-3f, 1.0f, 3e4f, 1e5f, 1e30f}) {
        const float s = choose_half_exposure(top);
        REQUIRE(top * s >= 16384.0f);
        REQUIRE(top * s < 32768.0f);
        std::uniform_real_distribution<float> u(1e-3f, 1.0f);
        for (int i = 0; i < 1000; ++i) {
            const float x = top * u(g);
            const float back = half_bits_to_float(float_to_half_saturate(x * s)) / s;
            REQUIRE(std::fabs(back - x) <= x * 0x1p-11f);
        }
    }
    CHECK(choose_half_exposure(0.0f) == 1.0f);
    CHECK(choose_half_exposure(NAN) == 1.0f);
}
