// tl2 (core/tl2.hpp): the T-vector's six coefficients are SH L2's, the 21 stored ones come back
// within half an 8-bit step of their channel's scale, and the decode is SH L2's linear irradiance
// plus the dominant light's missing bands: exact for one light over an ambient, SH L2's where the
// light is broad, closer than SH L2 for a sharp lobe.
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
    for (int i = 0; i < 9; ++i)
        f.c[i] = Vec3f(s.c[i]);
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

TEST_CASE("tl2: encode then decode gives each coefficient within half a step of its channel's scale", "[tl2]") {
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
        int code[3], e[3];
        for (int c = 0; c < 3; ++c)
            code[c] = tl2_scale_code(bytes[21], c), e[c] = tl2_scale_exponent(c, code[c]);
        // The ratios are bounded for non-negative radiance (tl2.hpp): nothing saturates, so the
        // error is the rounding's half step.
        float largest[3] = {0, 0, 0};
        for (int k = 0; k < kTl2Quantised; ++k) {
            const auto [c, i] = kTl2Slots[k];
            const float step = std::ldexp(c_y0, e[c]) / 127.0f;
            REQUIRE(std::fabs(ycc[c][i] - want[c][i]) <= 0.5f * step * (1 + 1e-5f) + 1e-30f);
            largest[c] = std::fmax(largest[c], std::fabs(want[c][i]) / c_y0);
        }
        for (int c = 0; c < 3; ++c) {
            INFO("channel " << c);
            // Each channel's scale is the smallest of its codes that holds its largest ratio.
            CHECK(std::ldexp(1.0f, e[c]) >= largest[c]);
            if (code[c] > 0) CHECK(std::ldexp(1.0f, tl2_scale_exponent(c, code[c] - 1)) < largest[c]);
        }
        // The six T-vector coefficients are the T-vector's.
        CHECK(ycc[0][0] == c_y0);
        CHECK(ycc[1][0] == float(sh::kY0) * t.Co);
    }
    // The largest scales hold the bounds: sqrt(5) for luma L2, 4 sqrt(5) for Co, 2 sqrt(5) for Cg.
    CHECK(std::ldexp(1.0, tl2_scale_exponent(0, kTl2ScaleCodes[0] - 1)) >= std::sqrt(5.0));
    CHECK(std::ldexp(1.0, tl2_scale_exponent(1, kTl2ScaleCodes[1] - 1)) >= 4 * std::sqrt(5.0));
    CHECK(std::ldexp(1.0, tl2_scale_exponent(2, kTl2ScaleCodes[2] - 1)) >= 2 * std::sqrt(5.0));
    // The codes fill byte 21 without overlap.
    CHECK(((kTl2ScaleCodes[0] - 1) << kTl2ScaleShift[0]) == 0x07);
    CHECK(((kTl2ScaleCodes[1] - 1) << kTl2ScaleShift[1]) == 0x38);
    CHECK(((kTl2ScaleCodes[2] - 1) << kTl2ScaleShift[2]) == 0xc0);
}

TEST_CASE("tl2: a nearly grey probe keeps its small chroma: each chroma has its own scale", "[tl2]") {
    // Co ratios to 0.37 and Cg ratios below 0.014 (a bluish studio map): Cg's step is Cg's own.
    const float co[9] = {-0.26f, -0.22f, -0.007f, 0.19f, 0.37f, -0.056f, 0.24f, 0.13f, -0.10f};
    const float cg[9] = {0.0009f, -0.0058f, -0.0056f, 0.0139f, 0.0088f, -0.0017f, 0.0025f, -0.0059f, 0.0061f};
    const float y[9] = {1, 0.8f, -0.03f, -0.59f, -1.3f, 0.2f, -0.9f, -0.58f, 0.46f};
    SHL2RGB<float> sh;
    for (int i = 0; i < 9; ++i)
        sh.c[i] = ycocg_to_rgb(BasicYCoCg<float>{y[i], co[i], cg[i]});
    const float inv_y1 = float(1 / sh::kY1), inv_y0 = float(1 / sh::kY0);
    const TVectorf t{{y[3] * inv_y1, y[1] * inv_y1, y[2] * inv_y1}, y[0] * inv_y0, co[0] * inv_y0, cg[0] * inv_y0};
    unsigned char bytes[kTl2Bytes];
    encode_tl2(t, sh, bytes);
    float ycc[3][9];
    decode_tl2(t, bytes, ycc);
    CHECK(tl2_scale_exponent(2, tl2_scale_code(bytes[21], 2)) == -5);
    for (int i = 1; i < 9; ++i) {
        INFO("coefficient " << i);
        CHECK(ycc[2][i] == Approx(cg[i]).margin(0.5 * 0x1p-5 / 127 * 1.001)); // half of Cg's step, 2^-5 / 127
    }
}

namespace {
// The SH L2 RGB coefficients of radiance `L` (RGB per direction) over a spherical Fibonacci set,
// and its irradiance at n over the same set.
template <typename Radiance> SHL2RGB<double> project(Radiance&& L, int count) {
    SHL2RGB<double> s;
    for (int i = 0; i < count; ++i) {
        const Vec3d d = spherical_fibonacci<double>(std::uint32_t(i), std::uint32_t(count));
        double y[9];
        sh::eval_basis9(d, y);
        const Vec3d l = L(d) * (4 * kPi / count);
        for (int k = 0; k < 9; ++k)
            s.c[k] += l * y[k];
    }
    return s;
}
template <typename Radiance> Vec3d exact_irradiance(Radiance&& L, const Vec3d& n, int count) {
    Vec3d e{};
    for (int i = 0; i < count; ++i) {
        const Vec3d d = spherical_fibonacci<double>(std::uint32_t(i), std::uint32_t(count));
        const double c = dot(n, d);
        if (c > 0) e += L(d) * (c * 4 * kPi / count);
    }
    return e;
}
Vec3f decode(const SHL2RGB<double>& s, const Vec3d& n) {
    float ycc[3][9];
    sh2_to_ycocg(as_float(s), ycc);
    return tl2_irradiance(ycc, Vec3f(n));
}
} // namespace

TEST_CASE("tl2: the decode is exact for one light over a uniform ambient, at every normal", "[tl2]") {
    // A light of power P (RGB) along d over ambient radiance A: SH L2 of P delta(d) + A, exact
    // irradiance P max(0, n . d) + pi A. SH L2 alone gives 1/4 + mu/2 + 5/32 (3 mu^2 - 1) of P.
    std::mt19937 g(23);
    std::uniform_real_distribution<double> u(0, 1);
    for (int trial = 0; trial < 100; ++trial) {
        const double a = u(g), b = u(g);
        const Vec3d d = uniform_sphere(a, b);
        const double p0 = u(g), p1 = u(g), p2 = u(g);
        const Vec3d P{0.1 + 10 * p0, 0.1 + 10 * p1, 0.1 + 10 * p2};
        const double a0 = u(g), a1 = u(g), a2 = u(g);
        const Vec3d A = Vec3d{a0, a1, a2} * (trial % 2 ? 1.0 : 0.0);
        SHL2RGB<double> s;
        double yd[9];
        sh::eval_basis9(d, yd);
        for (int k = 0; k < 9; ++k)
            s.c[k] = P * yd[k];
        s.c[0] += A * (4 * kPi * sh::kY0);
        for (int k = 0; k < 16; ++k) {
            const double na = u(g), nb = u(g);
            const Vec3d n = uniform_sphere(na, nb);
            const Vec3f e = decode(s, n);
            for (int c = 0; c < 3; ++c) {
                const double want = P[c] * std::max(0.0, dot(n, d)) + kPi * A[c];
                REQUIRE(e[c] == Approx(want).margin(1e-5 * (P[c] + A[c])));
            }
        }
    }
}

TEST_CASE("tl2: where the light is broad the decode is SH L2's linear irradiance", "[tl2]") {
    // A uniform hemisphere (its zonal L2 along L1 is 0) and a band-2 signal with no L1: nothing
    // is taken out, and SH L2 is exact for the hemisphere.
    auto hemisphere = [](const Vec3d& w) { return w.z > 0 ? Vec3d{1, 0.5, 0.25} : Vec3d{}; };
    const int count = 200000;
    const SHL2RGB<double> s = project(hemisphere, count);
    std::mt19937 g(25);
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 64; ++k) {
        const double na = u(g), nb = u(g);
        const Vec3d n = uniform_sphere(na, nb);
        const Vec3f a = decode(s, n), b = sh_irradiance_linear(as_float(s), Vec3f(n));
        const Vec3d e = exact_irradiance(hemisphere, n, count);
        for (int c = 0; c < 3; ++c) {
            REQUIRE(a[c] == Approx(b[c]).margin(1e-3)); // the projection's own error in zonal L2
            REQUIRE(a[c] == Approx(e[c]).margin(1e-2));
        }
    }
    SHL2RGB<double> band2;
    band2.c[0] = Vec3d{1, 1, 1};
    band2.c[6] = Vec3d{0.3, -0.2, 0.1};
    band2.c[8] = Vec3d{-0.1, 0.2, 0.05};
    for (int k = 0; k < 64; ++k) {
        const double na = u(g), nb = u(g);
        const Vec3d n = uniform_sphere(na, nb);
        const Vec3f a = decode(band2, n), b = sh_irradiance_linear(as_float(band2), Vec3f(n));
        for (int c = 0; c < 3; ++c)
            REQUIRE(a[c] == Approx(std::max(0.0f, b[c])).margin(1e-6));
    }
}

TEST_CASE("tl2: for a sharp lobe the decode is closer to the exact irradiance than SH L2", "[tl2]") {
    // von Mises-Fisher lobes of sharpness kappa over a dim ambient: the RMS error over normals
    // falls below SH L2's at every sharpness, and to a few percent of it for the sharpest.
    std::mt19937 g(26);
    std::uniform_real_distribution<double> u(0, 1);
    for (double kappa : {20.0, 50.0, 200.0, 1000.0}) {
        const double a = u(g), b = u(g);
        const Vec3d d = uniform_sphere(a, b);
        auto lobe = [&](const Vec3d& w) {
            return Vec3d{1, 0.8, 0.6} * (std::exp(kappa * (dot(w, d) - 1)) * kappa / (2 * kPi)) + Vec3d{0.01, 0.01, 0.01};
        };
        const int count = 400000;
        const SHL2RGB<double> s = project(lobe, count);
        double se_tl2 = 0, se_sh2 = 0;
        for (int k = 0; k < 128; ++k) {
            const Vec3d n = spherical_fibonacci<double>(std::uint32_t(k), 128);
            const double e = exact_irradiance(lobe, n, count).x;
            const double x = decode(s, n).x, y = std::max(0.0f, sh_irradiance_linear(as_float(s), Vec3f(n)).x);
            se_tl2 += (x - e) * (x - e), se_sh2 += (y - e) * (y - e);
        }
        INFO("kappa " << kappa << ": RMS " << std::sqrt(se_tl2 / 128) << " against SH L2's " << std::sqrt(se_sh2 / 128));
        CHECK(se_tl2 < se_sh2);
        if (kappa >= 1000) CHECK(se_tl2 < 0.05 * se_sh2);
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
        for (int k = 0; k < kTl2Quantised; ++k) {
            const auto [c, i] = kTl2Slots[k];
            const int e = tl2_scale_exponent(c, tl2_scale_code(bytes[21], c));
            REQUIRE(std::fabs(ycc[c][i] - want[c][i]) <= 0.5f * std::ldexp(c_y0, e) / 127.0f * (1 + 1e-5f) + 1e-30f);
        }
    }
}

TEST_CASE("tl2: black, non-finite and extreme probes encode to finite bytes and decode finite", "[tl2][stability]") {
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    SHL2RGB<float> bright;
    for (int i = 0; i < 9; ++i)
        bright.c[i] = Vec3f{1e30f, -1e30f, 3e38f};
    SHL2RGB<float> bad;
    bad.c[4] = Vec3f{nan, inf, -inf};
    const struct {
        TVectorf t;
        SHL2RGB<float> sh;
    } cases[] = {
        {TVectorf{}, SHL2RGB<float>{}},              // black
        {TVectorf{}, bright},                        // luma 0 under non-zero coefficients
        {TVectorf{{0, 0, 0}, 1e-38f, 0, 0}, bright}, // ratios beyond any exponent: saturate
        {TVectorf{{0, 0, 1}, 1, 0, 0}, bad},         // non-finite coefficients
        {TVectorf{{0, 0, 0}, inf, 0, 0}, bright},    // infinite luma
        {TVectorf{{0, 0, 0}, -1, 0, 0}, bright},     // negative luma (a bad filter output)
    };
    const Vec3f n{0, 0, 1};
    for (const auto& c : cases) {
        unsigned char bytes[kTl2Bytes];
        encode_tl2(c.t, c.sh, bytes);
        for (int k = 0; k < kTl2Quantised; ++k)
            REQUIRE(std::int8_t(bytes[k]) >= -127);
        float ycc[3][9];
        decode_tl2(TVectorf{{0, 0, 0.5f}, 1, 0.1f, 0.1f}, bytes, ycc); // any reader's T-vector
        const Vec3f e = tl2_irradiance(ycc, n);
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE((std::isfinite(e[ch]) && e[ch] >= 0));
    }
}

TEST_CASE("sh2: the YCoCg decode is SH L2's linear irradiance on the RGB coefficients", "[tl2][sh2]") {
    std::mt19937 g(31);
    std::uniform_real_distribution<float> u(0, 1);
    for (int trial = 0; trial < 300; ++trial) {
        const SHL2RGB<float> sh = as_float(random_probe(g, 1 + trial % 40).sh);
        float ycc[3][9];
        sh2_to_ycocg(sh, ycc);
        // The 21 scalars and the T-vector's six give the 27 coefficients back.
        float s[kTl2Quantised], back[3][9];
        sh2_scalars(ycc, s);
        const TVectorf t{{ycc[0][3] / float(sh::kY1), ycc[0][1] / float(sh::kY1), ycc[0][2] / float(sh::kY1)},
                         ycc[0][0] / float(sh::kY0),
                         ycc[1][0] / float(sh::kY0),
                         ycc[2][0] / float(sh::kY0)};
        sh2_coefficients(t, s, back);
        float scale = 0;
        for (int i = 0; i < 9; ++i)
            scale = std::fmax(scale, std::fabs(sh.c[i].x) + std::fabs(sh.c[i].y) + std::fabs(sh.c[i].z));
        for (int c = 0; c < 3; ++c)
            for (int i = 0; i < 9; ++i)
                REQUIRE(back[c][i] == Approx(ycc[c][i]).margin(1e-6 * scale));
        for (int k = 0; k < 20; ++k) {
            const Vec3f n = Vec3f(uniform_sphere(double(u(g)), double(u(g))));
            const Vec3f a = sh2_irradiance_ycocg(ycc, n), b = sh_irradiance_linear(sh, n);
            for (int c = 0; c < 3; ++c)
                REQUIRE(a[c] == Approx(b[c]).margin(1e-5 * scale));
        }
    }
    // Clamped at 0 as sh_irradiance_linear: a strong L1 along +z over a dim L0, seen from -z.
    SHL2RGB<float> lobe{};
    lobe.c[0] = Vec3f{0.1f, 0.2f, 0.1f};
    lobe.c[2] = Vec3f{1, 1.5f, 2};
    float ycc[3][9];
    sh2_to_ycocg(lobe, ycc);
    const Vec3f below = sh2_irradiance_ycocg(ycc, Vec3f{0, 0, -1});
    CHECK(below.x == 0.0f);
    CHECK(below.y == 0.0f);
    CHECK(below.z == 0.0f);
}
