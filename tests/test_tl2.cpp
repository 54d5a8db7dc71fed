// tl2 (core/tl2.hpp): the T-vector's six coefficients are SH L2's, the 21 stored ones come back
// within half an 8-bit step of their scale, and the decode is SH L2's linear irradiance.
#include <tprobe/core/accumulator.hpp>
#include <tprobe/core/half.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/core/sh.hpp>
#include <tprobe/core/tl2.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

using namespace tprobe;

namespace {

// A probe from n random sample directions with random coloured radiance (some black): its
// T-vector and SH L2 as the bake accumulates them.
ProbeAccumulator::Result random_probe(std::mt19937& g, int n) {
    std::uniform_real_distribution<double> u(0, 1);
    ProbeAccumulator acc;
    for (int i = 0; i < n; ++i) {
        const double s = u(g) < 0.3 ? 0.0 : std::exp(6 * u(g) - 3);
        acc.add(Vec3d{s * u(g), s * u(g), s * u(g)}, uniform_sphere(u(g), u(g)), 4 * kPi);
    }
    return acc.finish();
}

SHL2RGB<float> as_float(const SHL2RGB<double>& s) {
    SHL2RGB<float> f;
    for (int i = 0; i < 9; ++i) f.c[i] = Vec3f(s.c[i]);
    return f;
}

} // namespace

TEST_CASE("tl2: the T-vector's six coefficients are the probe's SH L2 luma L0, L1 and chroma L0", "[tl2]") {
    std::mt19937 g(21);
    for (int trial = 0; trial < 200; ++trial) {
        const auto r = random_probe(g, 1 + trial % 50);
        double ycc[3][9];
        sh2_to_ycocg(r.sh, ycc);
        float from_t[3][9] = {};
        tl2_tvector_coefficients(r.t.cast<float>(), from_t);
        const double scale = std::fabs(ycc[0][0]) + 1e-30;
        for (const auto& [c, i] : {std::pair{0, 0}, {0, 1}, {0, 2}, {0, 3}, {1, 0}, {2, 0}})
            REQUIRE(from_t[c][i] == Approx(ycc[c][i]).margin(1e-6 * scale));
    }
}

TEST_CASE("tl2: encode then decode gives each coefficient within half a step of its scale", "[tl2]") {
    std::mt19937 g(22);
    for (int trial = 0; trial < 500; ++trial) {
        const auto r = random_probe(g, 1 + trial % 64);
        const TVectorf t = r.t.cast<float>();
        const SHL2RGB<float> sh = as_float(r.sh);
        unsigned char bytes[kTl2Bytes];
        encode_tl2(t, sh, bytes);
        float ycc[3][9];
        decode_tl2(t, bytes, ycc);
        float want[3][9];
        sh2_to_ycocg(sh, want);
        const float c_y0 = float(sh::kY0) * t.Y;
        const int el = (bytes[21] & 15) + kTl2MinExponent, ec = (bytes[21] >> 4) + kTl2MinExponent;
        // The ratios are bounded for non-negative radiance (tl2.hpp): every exponent is in range
        // and nothing saturates, so the error is the rounding's half step.
        REQUIRE(el < kTl2MinExponent + 15);
        REQUIRE(ec < kTl2MinExponent + 15);
        float luma_max = 0, chroma_max = 0;
        for (int k = 0; k < kTl2Quantised; ++k) {
            const auto [c, i] = kTl2Slots[k];
            const float step = std::ldexp(c_y0, tl2_luma_slot(k) ? el : ec) / 127.0f;
            REQUIRE(std::fabs(ycc[c][i] - want[c][i]) <= 0.5f * step * (1 + 1e-5f) + 1e-30f);
            (tl2_luma_slot(k) ? luma_max : chroma_max) = std::fmax(tl2_luma_slot(k) ? luma_max : chroma_max, std::fabs(want[c][i]) / c_y0);
        }
        // Each exponent is the smallest that holds its group's largest ratio.
        if (el > kTl2MinExponent) CHECK(std::ldexp(1.0f, el - 1) < luma_max);
        if (ec > kTl2MinExponent) CHECK(std::ldexp(1.0f, ec - 1) < chroma_max);
        CHECK(std::ldexp(1.0f, el) >= luma_max);
        CHECK(std::ldexp(1.0f, ec) >= chroma_max);
        // The six T-vector coefficients are the T-vector's.
        CHECK(ycc[0][0] == c_y0);
        CHECK(ycc[1][0] == float(sh::kY0) * t.Co);
    }
}

TEST_CASE("tl2: the decode is SH L2's linear irradiance, through YCoCg", "[tl2]") {
    std::mt19937 g(23);
    std::uniform_real_distribution<double> u(0, 1);
    for (int trial = 0; trial < 100; ++trial) {
        const auto r = random_probe(g, 64);
        const SHL2RGB<float> sh = as_float(r.sh);
        float ycc[3][9];
        sh2_to_ycocg(sh, ycc);
        for (int k = 0; k < 8; ++k) {
            const Vec3f n(uniform_sphere(u(g), u(g)));
            const Vec3f a = tl2_irradiance(ycc, n), b = sh_irradiance_linear(sh, n);
            const float top = std::fabs(sh.c[0].x) + std::fabs(sh.c[0].y) + std::fabs(sh.c[0].z);
            for (int c = 0; c < 3; ++c) REQUIRE(a[c] == Approx(b[c]).margin(1e-5f * top));
        }
    }
}

TEST_CASE("tl2: the encode is against the T-vector a reader sees (half precision)", "[tl2][half]") {
    std::mt19937 g(24);
    for (int trial = 0; trial < 200; ++trial) {
        const auto r = random_probe(g, 32);
        const TVectorf t = r.t.cast<float>();
        const float exposure = 0x1p-4f;
        auto h = [&](float x) { return half_bits_to_float(float_to_half_saturate(x * exposure)) / exposure; };
        const TVectorf stored{{h(t.v.x), h(t.v.y), h(t.v.z)}, h(t.Y), h(t.Co), h(t.Cg)};
        unsigned char bytes[kTl2Bytes];
        const SHL2RGB<float> sh = as_float(r.sh);
        encode_tl2(stored, sh, bytes);
        float ycc[3][9], want[3][9];
        decode_tl2(stored, bytes, ycc);
        sh2_to_ycocg(sh, want);
        const float c_y0 = float(sh::kY0) * stored.Y;
        const int el = (bytes[21] & 15) + kTl2MinExponent, ec = (bytes[21] >> 4) + kTl2MinExponent;
        for (int k = 0; k < kTl2Quantised; ++k) {
            const auto [c, i] = kTl2Slots[k];
            REQUIRE(std::fabs(ycc[c][i] - want[c][i]) <= 0.5f * std::ldexp(c_y0, tl2_luma_slot(k) ? el : ec) / 127.0f * (1 + 1e-5f) + 1e-30f);
        }
    }
}

TEST_CASE("tl2: black, non-finite and extreme probes encode to finite bytes and decode finite", "[tl2][stability]") {
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    SHL2RGB<float> bright;
    for (int i = 0; i < 9; ++i) bright.c[i] = Vec3f{1e30f, -1e30f, 3e38f};
    SHL2RGB<float> bad;
    bad.c[4] = Vec3f{nan, inf, -inf};
    const struct {
        TVectorf t;
        SHL2RGB<float> sh;
    } cases[] = {
        {TVectorf{}, SHL2RGB<float>{}},                      // black
        {TVectorf{}, bright},                                // luma 0 under non-zero coefficients
        {TVectorf{{0, 0, 0}, 1e-38f, 0, 0}, bright},         // ratios beyond any exponent: saturate
        {TVectorf{{0, 0, 1}, 1, 0, 0}, bad},                 // non-finite coefficients
        {TVectorf{{0, 0, 0}, inf, 0, 0}, bright},            // infinite luma
        {TVectorf{{0, 0, 0}, -1, 0, 0}, bright},             // negative luma (a bad filter output)
    };
    const Vec3f n{0, 0, 1};
    for (const auto& c : cases) {
        unsigned char bytes[kTl2Bytes];
        encode_tl2(c.t, c.sh, bytes);
        for (int k = 0; k < kTl2Quantised; ++k) REQUIRE(std::int8_t(bytes[k]) >= -127);
        float ycc[3][9];
        decode_tl2(TVectorf{{0, 0, 0.5f}, 1, 0.1f, 0.1f}, bytes, ycc); // any reader's T-vector
        const Vec3f e = tl2_irradiance(ycc, n);
        for (int ch = 0; ch < 3; ++ch) REQUIRE((std::isfinite(e[ch]) && e[ch] >= 0));
    }
}
