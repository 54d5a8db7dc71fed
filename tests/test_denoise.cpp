// The spatial denoiser: exact identities on synthetic volumes and the leak test on two-rooms.
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/eval/render.hpp>
#include <tprobe/export.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <tbb/global_control.h>

#include <algorithm>
#include <cstring>
#include <random>

using namespace tprobe;

namespace {

ProbeRecord make_probe(int i, int j, int k, float Y, float var) {
    ProbeRecord p;
    p.i = i, p.j = j, p.k = k;
    p.valid = true;
    p.samples = 64;
    p.t = TVectorf{{0.2f * Y, 0.1f * Y, 0}, Y, 0.1f * Y, -0.05f * Y};
    for (int c = 0; c < 9; ++c)
        p.sh.c[c] = Vec3f{Y, Y, Y} * (0.1f * float(c + 1));
    p.zh3_zonal = {0.3f * Y, 0.3f * Y, 0.3f * Y};
    p.var_luma = var;
    p.var_t_only = var;
    return p;
}

// An n^3 block of probes, all mutually visible.
ProbeVolume block(int n, float Y, float var) {
    ProbeVolume v;
    v.spacing = 1;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                v.probes.push_back(make_probe(i, j, k, Y, var));
    v.sort();
    for (auto& p : v.probes)
        p.visibility = (1u << 26) - 1;
    return v;
}

// An 8^3 block, Y = 1 for i <= 3 and 2 beyond, standard error 2 (noisy enough that the luma
// weight alone would blend), and a wall between i = 3 and i = 4: every neighbour bit that crosses
// it is cleared.
ProbeVolume step_behind_wall() {
    ProbeVolume v = block(8, 1.0f, 4.0f);
    static const NeighbourOffsets nb;
    for (auto& p : v.probes) {
        if (p.i >= 4)
            p = [&] {
                ProbeRecord q = make_probe(p.i, p.j, p.k, 2.0f, 4.0f);
                q.visibility = p.visibility;
                return q;
            }();
        for (int b = 0; b < 26; ++b)
            if ((p.i <= 3) != (p.i + nb.d[b][0] <= 3)) p.visibility &= ~(1u << b);
    }
    return v;
}

double mean_var(const ProbeVolume& v) {
    double s = 0;
    for (const auto& p : v.probes)
        s += p.var_luma;
    return s / double(v.probes.size());
}

} // namespace

TEST_CASE("denoise: a constant field stays constant", "[denoise]") {
    const ProbeVolume in = block(6, 3.0f, 0.5f);
    DenoiseStats st;
    const ProbeVolume out = denoise(in, DenoiseOptions{}, st);
    for (size_t i = 0; i < in.probes.size(); ++i) {
        REQUIRE(out.probes[i].t.Y == Approx(in.probes[i].t.Y).epsilon(1e-6));
        REQUIRE(out.probes[i].t.v.x == Approx(in.probes[i].t.v.x).epsilon(1e-6));
        REQUIRE(out.probes[i].sh.c[7].z == Approx(in.probes[i].sh.c[7].z).epsilon(1e-6));
        REQUIRE(out.probes[i].zh3_zonal.x == Approx(in.probes[i].zh3_zonal.x).epsilon(1e-6));
    }
}

TEST_CASE("denoise: noise on a constant field shrinks toward it, variance falls each iteration", "[denoise]") {
    ProbeVolume in = block(8, 10.0f, 1.0f); // standard error 1 on Y = 10
    std::mt19937 g(3);
    std::normal_distribution<float> noise(0, 1);
    double err_before = 0;
    for (auto& p : in.probes) {
        const float e = noise(g);
        p.t.Y += e;
        p.t.v.x += 0.1f * noise(g);
        err_before += double(e) * e;
    }
    double prev_var = mean_var(in);
    for (int it = 1; it <= 3; ++it) {
        DenoiseOptions o;
        o.iterations = it;
        DenoiseStats st;
        const ProbeVolume out = denoise(in, o, st);
        double err = 0;
        for (const auto& p : out.probes)
            err += double(p.t.Y - 10) * (p.t.Y - 10);
        CHECK(err < err_before * 0.5);
        const double var = mean_var(out);
        CHECK(var < prev_var);
        prev_var = var;
        CHECK(st.mean_rel_std_after < st.mean_rel_std_before);
    }
}

TEST_CASE("denoise: the Gaussian range kernel keeps a six-standard-error step", "[denoise]") {
    // No wall: Y = 1 for i <= 3 and 2.5 beyond, standard error 0.25 everywhere, no noise. A step
    // of six standard errors is not noise, so its probes should keep their values: the Gaussian
    // exp(-z^2/2) gives the far side weight exp(-6.2) at sigma_l 1.7 (SVGF's Laplacian exp(-z),
    // since removed, gave it exp(-3) at sigma_l 2 and an error of 0.012).
    ProbeVolume v = block(8, 1.0f, 0.0625f);
    for (auto& p : v.probes)
        if (p.i >= 4)
            p = [&] {
                ProbeRecord q = make_probe(p.i, p.j, p.k, 2.5f, 0.0625f);
                q.visibility = p.visibility;
                return q;
            }();
    DenoiseOptions gauss;
    gauss.research.guide_passes = 0; // the guides average across the step by design; this tests the kernel alone
    DenoiseStats st;
    const ProbeVolume out = denoise(v, gauss, st);
    double worst = 0;
    for (const auto& p : out.probes)
        worst = std::max(worst, std::fabs(double(p.t.Y) - (p.i <= 3 ? 1.0 : 2.5)));
    INFO("largest error at the step: " << worst);
    CHECK(worst < 0.002); // measured 0.0013 (the linear fits taken whole lean a little on the far side's tiny weight)
}

TEST_CASE("denoise: a step across an occluding wall survives exactly", "[denoise]") {
    const ProbeVolume v = step_behind_wall();
    DenoiseStats st;
    const ProbeVolume out = denoise(v, DenoiseOptions{}, st);
    for (const auto& p : out.probes)
        REQUIRE(p.t.Y == Approx(p.i <= 3 ? 1.0f : 2.0f).epsilon(1e-6));
    // Without the visibility test the step blurs: what the test above guards against.
    DenoiseOptions leaky;
    leaky.research.respect_visibility = false;
    const ProbeVolume blurred = denoise(v, leaky, st);
    CHECK(blurred.probes[size_t(blurred.find(0, 3, 4, 4))].t.Y > 1.01f);
}

TEST_CASE("denoise: the geometry term keeps a step between probes above a block's top and beside it", "[denoise]") {
    // An 8^3 block, all mutually visible, standard error 2 (the luma terms alone blend a step of
    // 1): probes with i <= 3 stand 0.3 spacings above a floor (the 9 downward steps hit its plane),
    // the others see nothing, and their light differs, Y = 1 against 2.
    ProbeVolume v = block(8, 1.0f, 4.0f);
    PlaneCode planes[kFreeDirections];
    for (int z = -1; z <= 1; ++z)
        for (int x = -1; x <= 1; ++x)
            planes[free_direction(x, -1, z)] = plane_code(Vec3f{0, -0.3f, 0}, Vec3f{0, -1, 0});
    const VisibilityData floor_below = encode_visibility(planes);
    for (auto& p : v.probes) {
        if (p.i >= 4)
            p = [&] {
                ProbeRecord q = make_probe(p.i, p.j, p.k, 2.0f, 4.0f);
                q.visibility = p.visibility;
                return q;
            }();
        else
            p.free = floor_below;
    }
    DenoiseStats st;
    auto step_error = [&](const DenoiseOptions& o) { // mean |Y - truth| on both sides of the step
        const ProbeVolume out = denoise(v, o, st);
        double e = 0;
        int n = 0;
        for (const auto& p : out.probes)
            if (p.i == 3 || p.i == 4) e += std::fabs(p.t.Y - (p.i <= 3 ? 1.0 : 2.0)), ++n;
        return e / n;
    };
    DenoiseOptions without;
    without.sigma_g = 0;
    const double blurred = step_error(without), kept = step_error(DenoiseOptions{});
    CHECK(blurred > 0.15);
    CHECK(kept < 0.25 * blurred);
    // Probes with the same surroundings are not held apart (their geometry factor is 1): a
    // constant field with the floor under every probe stays constant.
    ProbeVolume same = block(6, 1.0f, 4.0f);
    for (auto& p : same.probes)
        p.free = floor_below;
    const ProbeVolume out = denoise(same, DenoiseOptions{}, st);
    for (const auto& p : out.probes)
        REQUIRE(p.t.Y == Approx(1.0f).epsilon(1e-6));
    WARN("step error beside the block: " << blurred << " without the geometry term, " << kept << " with it");
}

TEST_CASE("denoise: the delta lights' exact part stays out of the filter, so its step survives", "[denoise]") {
    // A constant noisy sampled part everywhere; for i >= 4 a point light's exact term on top (a hard
    // shadow edge between i = 3 and 4, no wall: the probes see each other).
    ProbeVolume v = block(8, 1.0f, 4.0f);
    const Vec3f dir = normalize(Vec3f{0.6f, 0.3f, -0.2f});
    const TVectorf light = encode_sample(Vec3f{1.2f, 1.0f, 0.7f}, dir, 1.0f); // one light's exact term
    const SHL2RGB<float> light_sh = delta_light_sh(light);
    for (ProbeRecord& p : v.probes) {
        if (p.i < 4) continue;
        p.delta = light;
        accumulate(p.t, light);
        for (int c = 0; c < 9; ++c)
            p.sh.c[c] += light_sh.c[c];
        p.zh3_zonal += zh3_zonal_along(light_sh, zh3_axis(truncate_l1(p.sh))); // around the total's axis, as a bake's
    }
    DenoiseStats st;
    const ProbeVolume out = denoise(v, DenoiseOptions{}, st);
    for (size_t n = 0; n < v.probes.size(); ++n) {
        const ProbeRecord &p = out.probes[n], &in = v.probes[n];
        INFO("probe " << p.i << " " << p.j << " " << p.k);
        REQUIRE(p.t.Y == Approx(in.t.Y).epsilon(1e-5));
        REQUIRE(p.t.v.x == Approx(in.t.v.x).epsilon(1e-5));
        REQUIRE(p.t.Co == Approx(in.t.Co).epsilon(1e-5));
        REQUIRE(p.sh.c[4].x == Approx(in.sh.c[4].x).epsilon(1e-5));
        REQUIRE(p.zh3_zonal.y == Approx(in.zh3_zonal.y).epsilon(1e-5));
        REQUIRE(std::memcmp(&p.delta, &in.delta, sizeof p.delta) == 0); // the delta part itself is kept
    }
    CHECK(out.meta.at("denoise").find("delta lights kept exact") != std::string::npos);
    // Filtering the whole payload blurs the edge: what the split prevents.
    DenoiseOptions whole;
    whole.research.exact_delta_lights = false;
    const ProbeVolume blurred = denoise(v, whole, st);
    CHECK(blurred.probes[size_t(blurred.find(0, 3, 4, 4))].t.Y > 1.05f);
    CHECK(blurred.probes[size_t(blurred.find(0, 4, 4, 4))].t.Y < 1.95f);
}

TEST_CASE("denoise: the prefiltered guide blends noise that single probes refuse, and still stops at a wall", "[denoise]") {
    // Noise far above the edge-stopping widths: compared probe by probe, most taps are refused.
    ProbeVolume v = block(8, 10.0f, 1.0f);
    std::mt19937 g(5);
    std::normal_distribution<float> noise(0, 4);
    for (auto& p : v.probes)
        p.t.Y += noise(g), p.t.Y = std::max(p.t.Y, 0.5f);
    auto error = [&](const ProbeVolume& out) {
        double e = 0;
        for (const auto& p : out.probes)
            e += double(p.t.Y - 10) * (p.t.Y - 10);
        return e;
    };
    DenoiseOptions single, guided;
    single.research.guide_passes = 0;
    DenoiseStats st;
    const double e_single = error(denoise(v, single, st)), e_guided = error(denoise(v, guided, st));
    CHECK(e_guided < 0.8 * e_single);
    CHECK(denoise(v, guided, st).meta.at("denoise").find("guides in the first 1 passes") != std::string::npos);
    // A wall between i = 3 and 4 with a step across it: the guides are taken over open steps only.
    const ProbeVolume w = step_behind_wall();
    for (int passes : {1, 3})
        for (GuideNoise gn : {GuideNoise::probe, GuideNoise::guide}) {
            DenoiseOptions o;
            o.research.guide_passes = passes;
            o.research.guide_noise = gn;
            for (const auto& p : denoise(w, o, st).probes)
                REQUIRE(p.t.Y == Approx(p.i <= 3 ? 1.0f : 2.0f).epsilon(1e-6));
        }
    DenoiseOptions bad;
    bad.research.guide_passes = 9;
    CHECK_THROWS_WITH(denoise(w, bad, st), Catch::Contains("research.guide_passes"));
    DenoiseOptions bad_width;
    bad_width.research.guide_width = 0;
    CHECK_THROWS_WITH(denoise(w, bad_width, st), Catch::Contains("research.guide_width"));
    CHECK(parse_guide_noise(guide_noise_name(GuideNoise::guide)) == GuideNoise::guide);
    CHECK_THROWS_WITH(parse_guide_noise("own"), Catch::Contains("'probe' or 'guide'"));
}

TEST_CASE("denoise: guides judged against the probe's noise blend a smooth noisy field more than against the guide's", "[denoise]") {
    // Y = 10 + a gentle ramp, noise of the standard error 1 the records state: the guides'
    // differences are small against a probe's noise but not against the guide's quarter of it.
    ProbeVolume v = block(8, 10.0f, 1.0f);
    std::mt19937 g(7);
    std::normal_distribution<float> noise(0, 1);
    for (auto& p : v.probes)
        p.t.Y += 0.05f * float(p.i) + noise(g);
    auto error = [&](const ProbeVolume& out) {
        double e = 0;
        for (const auto& p : out.probes)
            e += double(p.t.Y - 10 - 0.05f * float(p.i)) * (p.t.Y - 10 - 0.05f * float(p.i));
        return e;
    };
    DenoiseOptions probe, guide;
    guide.research.guide_noise = GuideNoise::guide;
    guide.research.guide_width = 1.0f;
    DenoiseStats st;
    CHECK(error(denoise(v, probe, st)) < error(denoise(v, guide, st)));
    CHECK(denoise(v, probe, st).meta.at("denoise").find("against the probe's noise") != std::string::npos);
}

TEST_CASE("denoise: invalid probes are filled from valid neighbours and stay invalid", "[denoise]") {
    ProbeVolume v = block(5, 4.0f, 0.1f);
    const long c = v.find(0, 2, 2, 2);
    v.probes[size_t(c)].valid = false;
    v.probes[size_t(c)].t = TVectorf{};
    v.probes[size_t(c)].visibility = 0;
    DenoiseStats st;
    const ProbeVolume out = denoise(v, DenoiseOptions{}, st);
    const ProbeRecord& p = out.probes[size_t(c)];
    CHECK_FALSE(p.valid);
    CHECK(p.filled);
    CHECK(p.t.Y == Approx(4.0f).epsilon(1e-6));
    CHECK(st.filled == 1);
    // The invalid probe contributed nothing to its neighbours.
    CHECK(out.probes[size_t(out.find(0, 2, 2, 1))].t.Y == Approx(4.0f).epsilon(1e-6));
}

TEST_CASE("denoise: bit-identical for 1 and 2 threads", "[denoise][determinism]") {
    ProbeVolume in = block(10, 5.0f, 1.0f);
    std::mt19937 g(9);
    std::normal_distribution<float> noise(0, 1);
    for (auto& p : in.probes)
        p.t.Y += noise(g);
    DenoiseStats st;
    ProbeVolume a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = denoise(in, DenoiseOptions{}, st);
    }
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        b = denoise(in, DenoiseOptions{}, st);
    }
    for (size_t i = 0; i < a.probes.size(); ++i) {
        REQUIRE(std::memcmp(&a.probes[i].t, &b.probes[i].t, sizeof(TVectorf)) == 0);
        REQUIRE(std::memcmp(&a.probes[i].sh, &b.probes[i].sh, sizeof(a.probes[i].sh)) == 0);
    }
}

TEST_CASE("denoise: no leak through the shared wall of two-rooms, less noise elsewhere", "[denoise][leak]") {
    const ProbeVolume raw = tprobe_test::bake_shipped("scenes/two-rooms/two-rooms.json", 32);
    const ProbeVolume converged = tprobe_test::bake_shipped("scenes/two-rooms/two-rooms.json", 2048, 77);
    DenoiseStats ds;
    const ProbeVolume den = denoise(raw, DenoiseOptions{}, ds);
    // A filter without edge-stopping or visibility does leak here, so the test can tell.
    DenoiseOptions wide;
    wide.sigma_l = wide.sigma_v = 1e4f;
    wide.research.respect_visibility = false;
    const ProbeVolume leaky = denoise(raw, wide, ds);
    // Dark room B (x > 4.1), within two spacings of the wall, at least a spacing from the doorway
    // (z in [2.8, 3.6]), where light arrives legitimately.
    double sum_raw = 0, sum_den = 0, sum_leaky = 0, var = 0;
    int n = 0, leaky_outside = 0;
    double err_raw = 0, err_den = 0;
    for (size_t i = 0; i < raw.probes.size(); ++i) {
        const ProbeRecord &p = raw.probes[i], &d = den.probes[i];
        if (!p.valid) continue;
        const Vec3d pos = raw.position(p);
        if (pos.x > 4.1 && pos.x < 4.1 + 2 * raw.spacing && pos.z < 2.3) {
            // A probe may brighten within its own noise, or towards the converged light where its
            // own variance was too small to say (every sample missed the door; the pooled variance
            // lets such probes blend with room B's others); a leak brightens it far beyond both
            // (the leaky filter: 17-39 times the converged light here).
            const long c = converged.find(p.level, p.i, p.j, p.k);
            const float conv = c >= 0 && converged.probes[size_t(c)].valid ? converged.probes[size_t(c)].t.Y : 0.0f;
            const auto within = [&](float y) { return y <= p.t.Y + 4 * std::sqrt(p.var_luma) + 1e-6f || y <= 1.5f * conv + 1e-6f; };
            CHECK(within(d.t.Y));
            leaky_outside += !within(leaky.probes[i].t.Y);
            sum_raw += p.t.Y, sum_den += d.t.Y, sum_leaky += leaky.probes[i].t.Y;
            var += p.var_luma, ++n;
        }
        if (pos.x < 3.5) { // room A, away from the wall: error against the converged bake
            const long c = converged.find(p.level, p.i, p.j, p.k);
            if (c < 0 || !converged.probes[size_t(c)].valid) continue;
            const double ref = converged.probes[size_t(c)].t.Y;
            err_raw += (p.t.Y - ref) * (p.t.Y - ref);
            err_den += (d.t.Y - ref) * (d.t.Y - ref);
        }
    }
    REQUIRE(n > 10);
    CHECK(sum_den <= sum_raw + 3 * std::sqrt(var));
    CHECK(sum_leaky > 1.5 * sum_raw); // ignoring visibility does brighten the dark side
    CHECK(leaky_outside > n / 2);     // and the per-probe bound tells
    CHECK(err_den < err_raw);
}

TEST_CASE("denoise: pooled variance and the linear fit take nothing from across a wall", "[denoise][leak]") {
    // Left (i <= 3): Y = 1, variance 0 (as when no sample found the light). Right: Y = 50, variance
    // 100, behind a wall that clears every neighbour bit crossing it.
    static const NeighbourOffsets nb;
    ProbeVolume v = block(8, 1.0f, 0.0f);
    for (auto& p : v.probes) {
        if (p.i >= 4)
            p = [&] {
                ProbeRecord q = make_probe(p.i, p.j, p.k, 50.0f, 100.0f);
                q.visibility = p.visibility;
                return q;
            }();
        for (int b = 0; b < 26; ++b)
            if ((p.i <= 3) != (p.i + nb.d[b][0] <= 3)) p.visibility &= ~(1u << b);
    }
    for (VariancePooling pool : {VariancePooling::pooled, VariancePooling::max}) {
        DenoiseOptions o;
        o.research.pooling = pool;
        DenoiseStats st;
        const ProbeVolume out = denoise(v, o, st);
        for (const auto& p : out.probes) {
            // The left side pools only its own zeros and keeps exactly 1; the right keeps 50.
            REQUIRE(p.t.Y == Approx(p.i <= 3 ? 1.0f : 50.0f).epsilon(1e-6));
            if (p.i <= 3)
                REQUIRE(p.var_luma == 0.0f);
            else
                REQUIRE(p.var_luma > 0.0f);
        }
        // Ignoring visibility, the right side's variance does reach the left: the test can tell.
        DenoiseOptions leaky = o;
        leaky.research.respect_visibility = false;
        const ProbeVolume through = denoise(v, leaky, st);
        CHECK(through.probes[size_t(through.find(0, 3, 4, 4))].var_luma > 0.0f);
    }
}

TEST_CASE("denoise: variance pooling averages per-sample variances over visible neighbours", "[denoise]") {
    // A 3^3 block, all mutually visible, every Y at least 1000 from every other (so with a tiny
    // sigma_l no tap but the centre blends and the carried variance is the pooled one); only the
    // middle probe has a variance of its mean (2), all have 64 samples.
    ProbeVolume v = block(3, 1.0f, 0.0f);
    for (auto& p : v.probes) {
        const auto vis = p.visibility;
        p = make_probe(p.i, p.j, p.k, 1.0f + 1000.0f * float(p.i + 3 * p.j + 9 * p.k), 0.0f);
        p.visibility = vis;
    }
    const size_t mid = size_t(v.find(0, 1, 1, 1)), corner = size_t(v.find(0, 0, 0, 0));
    v.probes[mid].var_luma = 2.0f;
    DenoiseOptions o;
    o.iterations = 1;
    o.sigma_l = 1e-6f;
    DenoiseStats st;
    // Kernel (1/4, 1/2, 1/4) per axis. The middle probe: own weight 1/8 of a total 1, so 2/8. A
    // corner: own 1/8, 3 faces 1/16, 3 edges 1/32, the middle (its body diagonal) 1/64, total 27/64.
    o.research.pooling = VariancePooling::pooled;
    ProbeVolume out = denoise(v, o, st);
    CHECK(out.probes[mid].var_luma == Approx(0.25f).epsilon(1e-5));
    CHECK(out.probes[corner].var_luma == Approx(2.0f / 27.0f).epsilon(1e-5));
    o.research.pooling = VariancePooling::max;
    out = denoise(v, o, st);
    CHECK(out.probes[mid].var_luma == Approx(2.0f).epsilon(1e-5));
    CHECK(out.probes[corner].var_luma == Approx(2.0f / 27.0f).epsilon(1e-5));
    // The values are untouched: nothing blended.
    for (size_t i = 0; i < v.probes.size(); ++i)
        REQUIRE(out.probes[i].t.Y == v.probes[i].t.Y);
}

TEST_CASE("denoise: the linear fit keeps a linear ramp exactly, the weighted mean bends it at the edge", "[denoise]") {
    // Y = 10 + 2 i over an 8^3 block, standard error 0.1: the trend stands far out of the noise.
    // Wide sigmas, so every reachable tap blends and only the kernel's shape decides.
    ProbeVolume v = block(8, 1.0f, 0.01f);
    for (auto& p : v.probes) {
        const auto vis = p.visibility;
        p = make_probe(p.i, p.j, p.k, 10.0f + 2.0f * float(p.i), 0.01f);
        p.visibility = vis;
    }
    DenoiseOptions wide;
    wide.sigma_l = wide.sigma_v = 1e4f;
    DenoiseOptions lin = wide;
    lin.linear_iterations = lin.iterations;
    lin.research.ridge = 0;         // the undamped fit is exact on a linear field
    lin.research.linear_select = 0; // and taken alone
    DenoiseStats st;
    const ProbeVolume out = denoise(v, lin, st);
    for (const auto& p : out.probes)
        REQUIRE(p.t.Y == Approx(10.0f + 2.0f * float(p.i)).epsilon(1e-4));
    DenoiseOptions mean = wide;
    mean.linear_iterations = 0;
    const ProbeVolume bent = denoise(v, mean, st);
    const float edge_mean = bent.probes[size_t(bent.find(0, 0, 4, 4))].t.Y;
    CHECK(edge_mean > 10.5f); // the one-sided mean pulls the edge up
    // The default (the selected fit in the fine iterations, the mean in the last) bends it less.
    const ProbeVolume dflt = denoise(v, wide, st);
    const float edge_default = dflt.probes[size_t(dflt.find(0, 0, 4, 4))].t.Y;
    CHECK(edge_default > 10.0f);
    CHECK(edge_default < edge_mean - 0.25f);
    // Where the same ramp is buried in noise (standard error 100), the research selection
    // (linear_select > 0) keeps the mean's kernel almost entirely: more than 90% of the mean's bend.
    for (auto& p : v.probes)
        p.var_luma = 1e4f;
    DenoiseOptions select = wide;
    select.research.linear_select = 0.25f;
    const float noisy_mean = denoise(v, mean, st).probes[size_t(bent.find(0, 0, 4, 4))].t.Y;
    const float noisy_select = denoise(v, select, st).probes[size_t(bent.find(0, 0, 4, 4))].t.Y;
    CHECK(noisy_mean > 10.5f);
    CHECK(noisy_select - 10.0f > 0.9f * (noisy_mean - 10.0f));
    // The fit taken whole (the default's rule) keeps the ramp there too.
    CHECK(denoise(v, lin, st).probes[size_t(bent.find(0, 0, 4, 4))].t.Y == Approx(10.0f).epsilon(1e-4));
}

TEST_CASE("denoise: the direction term reads the measured var_v, the T-only bound where it is absent", "[denoise]") {
    // Y is the same everywhere and v flips across i = 3.5; standard error of Y 0.1. The T-only
    // bound is large (100), so with it the flip blends away; the measured variance of v (0.01)
    // keeps it.
    ProbeVolume v = block(8, 10.0f, 0.01f);
    for (auto& p : v.probes) {
        p.t.v = Vec3f{p.i < 4 ? 5.0f : -5.0f, 0, 0};
        p.var_t_only = 100.0f;
        p.var_v = 0.01f;
    }
    DenoiseOptions opt;
    opt.linear_iterations = 0;
    opt.research.guide_passes = 0; // the probes' own variances in every pass
    opt.research.direction_variance = VarianceSource::measured;
    DenoiseStats st;
    const ProbeVolume measured = denoise(v, opt, st);
    const float edge = measured.probes[size_t(measured.find(0, 3, 4, 4))].t.v.x;
    CHECK(edge == Approx(5.0f).margin(1e-3));
    DenoiseOptions tonly = opt;
    tonly.research.direction_variance = VarianceSource::t_only;
    const ProbeVolume blended = denoise(v, tonly, st);
    CHECK(blended.probes[size_t(blended.find(0, 3, 4, 4))].t.v.x < 4.0f);
    // Records without the measurement (var_v < 0, as read from an older volume) take the T-only
    // bound: the same bits as asking for it.
    ProbeVolume old = v;
    for (auto& p : old.probes)
        p.var_v = -1;
    const ProbeVolume from_old = denoise(old, opt, st);
    for (size_t i = 0; i < from_old.probes.size(); ++i) {
        REQUIRE(std::memcmp(&from_old.probes[i].t, &blended.probes[i].t, sizeof(TVectorf)) == 0);
        REQUIRE(from_old.probes[i].var_v < 0); // still unmeasured: the bound was filtered in its place
    }
    // The filtered var_v is carried through and falls.
    double before = 0, after = 0;
    for (size_t i = 0; i < v.probes.size(); ++i)
        before += v.probes[i].var_v, after += measured.probes[i].var_v;
    CHECK(after < before);
}

TEST_CASE("denoise: the default direction variance is the larger of the measured one and the T-only bound", "[denoise]") {
    // v flips across i = 3.5 by 10 while Y is the same everywhere (standard error of Y 0.1).
    // Where the bound is large (100) and the measured var_v small (0.01), `larger` reads the bound
    // and blends the flip away like t_only; where they are swapped (one bright sample: the bound
    // collapses to 0.01, the measured spread is 100) it reads the measured one and again blends,
    // where t_only alone keeps the flip. The result is bit-identical to the source it picked.
    CHECK(DenoiseOptions{}.research.direction_variance == VarianceSource::larger);
    DenoiseOptions opt;
    opt.linear_iterations = 0;
    opt.research.guide_passes = 0;
    DenoiseStats st;
    const auto edge_x = [](const ProbeVolume& d) { return d.probes[size_t(d.find(0, 3, 4, 4))].t.v.x; };
    const auto same_t = [](const ProbeVolume& a, const ProbeVolume& b) {
        for (size_t i = 0; i < a.probes.size(); ++i)
            if (std::memcmp(&a.probes[i].t, &b.probes[i].t, sizeof(TVectorf)) != 0) return false;
        return true;
    };
    for (const bool bound_larger : {true, false}) {
        ProbeVolume v = block(8, 10.0f, 0.01f);
        for (auto& p : v.probes) {
            p.t.v = Vec3f{p.i < 4 ? 5.0f : -5.0f, 0, 0};
            p.var_t_only = bound_larger ? 100.0f : 0.01f;
            p.var_v = bound_larger ? 0.01f : 100.0f;
        }
        DenoiseOptions larger = opt, tonly = opt, measured = opt;
        larger.research.direction_variance = VarianceSource::larger;
        tonly.research.direction_variance = VarianceSource::t_only;
        measured.research.direction_variance = VarianceSource::measured;
        const ProbeVolume l = denoise(v, larger, st), t = denoise(v, tonly, st), m = denoise(v, measured, st);
        CHECK(edge_x(l) < 4.0f);
        CHECK(same_t(l, bound_larger ? t : m));
        CHECK(edge_x(bound_larger ? m : t) == Approx(5.0f).margin(1e-3));
        // The filtered variance read back in the later passes is the picked one's: both fields hold it.
        for (const auto& p : l.probes) {
            REQUIRE(p.var_v == p.var_t_only);
            REQUIRE(p.var_v < 100.0f);
        }
    }
    // Records without the measurement take the bound.
    ProbeVolume old = block(8, 10.0f, 0.01f);
    for (auto& p : old.probes)
        p.t.v = Vec3f{p.i < 4 ? 5.0f : -5.0f, 0, 0}, p.var_t_only = 0.01f, p.var_v = -1;
    DenoiseOptions tonly = opt;
    tonly.research.direction_variance = VarianceSource::t_only;
    CHECK(same_t(denoise(old, opt, st), denoise(old, tonly, st)));
}

TEST_CASE("denoise: a probe in penumbra reads its unshadowed neighbours' emitter light, and they take nothing from it", "[denoise]") {
    // Total light Y = 13 everywhere, 2 of it a point light's (exact at every probe). Unshadowed
    // probes keep the emitters' 10 in their exact part too and sample 1; the probe at the centre
    // saw the emitters in penumbra, so its sampled part is their direct light and the indirect,
    // 11, here a noisy 13 (standard error 2).
    ProbeVolume v = block(8, 13.0f, 0.01f);
    const long centre = v.find(0, 4, 4, 4);
    for (auto& p : v.probes) {
        p.t = TVectorf{{0, 7, 0}, 13, 0, 0};
        p.delta = TVectorf{{0, 6, 0}, 12, 0, 0};
        p.delta_emitters = TVectorf{{0, 5, 0}, 10, 0, 0};
    }
    ProbeRecord& c = v.probes[size_t(centre)];
    c.t = TVectorf{{0, 8, 0}, 15, 0, 0};
    c.delta = TVectorf{{0, 1, 0}, 2, 0, 0};
    c.delta_emitters = TVectorf{};
    c.var_luma = c.var_t_only = 4.0f;
    c.emitters_sampled = true;
    DenoiseStats st;
    const ProbeVolume d = denoise(v, DenoiseOptions{}, st);
    // The centre blends towards its neighbours' light, 13: most of its error is gone.
    CHECK(std::fabs(d.probes[size_t(centre)].t.Y - 13.0f) < 0.5f);
    // The unshadowed probes take no tap from it: their constant field comes out as it went in.
    for (size_t i = 0; i < d.probes.size(); ++i)
        if (long(i) != centre) REQUIRE(d.probes[i].t.Y == Approx(13.0f).epsilon(1e-5));
    // Without the flag (or with DenoiseOptions::penumbra_totals off) the centre compares its 13
    // with the neighbours' sampled 1 (their indirect light alone) and is pulled far below its
    // light, so the test can tell.
    ProbeVolume unflagged = v;
    unflagged.probes[size_t(centre)].emitters_sampled = false;
    CHECK(std::fabs(denoise(unflagged, DenoiseOptions{}, st).probes[size_t(centre)].t.Y - 13.0f) > 4.0f);
    DenoiseOptions off;
    off.research.penumbra_totals = false;
    CHECK(std::fabs(denoise(v, off, st).probes[size_t(centre)].t.Y - 13.0f) > 4.0f);
}

TEST_CASE("denoise: the second-order fit keeps a quadratic bowl exactly, the linear fit bends it at the edge", "[denoise]") {
    // Y = 10 + (i - 3.5)^2 + 0.5 (j - 3.5)^2 + 0.25 (i - 3.5)(k - 3.5) over an 8^3 block, standard
    // error 0.1, wide sigmas: only the fit's order decides.
    ProbeVolume v = block(8, 1.0f, 0.01f);
    auto bowl = [](const ProbeRecord& p) {
        const float x = float(p.i) - 3.5f, y = float(p.j) - 3.5f, z = float(p.k) - 3.5f;
        return 10.0f + x * x + 0.5f * y * y + 0.25f * x * z;
    };
    for (auto& p : v.probes) {
        const auto vis = p.visibility;
        p = make_probe(p.i, p.j, p.k, bowl(p), 0.01f);
        p.visibility = vis;
    }
    DenoiseOptions quad;
    quad.sigma_l = quad.sigma_v = 1e4f;
    quad.iterations = quad.linear_iterations = quad.research.quadratic_iterations = 2; // steps 1 and 2: 27 taps even at a corner
    quad.research.ridge = 0;
    quad.research.quadratic_select = 0; // the second-order fit taken whole
    DenoiseStats st;
    const ProbeVolume out = denoise(v, quad, st);
    for (const auto& p : out.probes)
        REQUIRE(p.t.Y == Approx(bowl(p)).epsilon(1e-4));
    DenoiseOptions lin = quad;
    lin.research.quadratic_iterations = 0;
    const ProbeVolume bent = denoise(v, lin, st);
    const ProbeRecord& corner = bent.probes[size_t(bent.find(0, 0, 0, 0))];
    CHECK(std::fabs(corner.t.Y - bowl(corner)) > 0.5f);
    // The default takes it in the first iteration only, against the linear fit, in proportion to
    // the curvature that stands out of the noise.
    CHECK(DenoiseOptions{}.research.quadratic_iterations == 1);
    DenoiseOptions bad;
    bad.research.quadratic_iterations = 9;
    CHECK_THROWS_WITH(denoise(v, bad, st), Catch::Contains("research.quadratic_iterations"));
}

TEST_CASE("denoise: a light's peak keeps its level", "[denoise]") {
    // A peak 20 times the background, 1.5 spacings wide, centred on a face of a 10^3 block (light
    // coming in there): Y = 2 + 40 exp(-r^2 / (2 1.5^2)), r in spacings from (0, 5, 5), noise-free,
    // with the standard errors of a 32-ray bake (30% of Y): what the filter does is its bias alone.
    // The mean and the linear fit flatten it (the one-sided linear fit at the face more than the
    // mean), the second-order fit, taken where its curvature stands out of the noise, keeps it.
    ProbeVolume v = block(10, 1.0f, 1.0f);
    auto light = [](const ProbeRecord& p) {
        const float r2 = float(p.i * p.i) + float((p.j - 5) * (p.j - 5)) + float((p.k - 5) * (p.k - 5));
        return 2.0f + 40.0f * std::exp(-r2 / (2 * 1.5f * 1.5f));
    };
    for (auto& p : v.probes) {
        const auto vis = p.visibility;
        const float Y = light(p);
        p = make_probe(p.i, p.j, p.k, Y, 0.09f * Y * Y);
        p.visibility = vis;
    }
    auto near_peak = [](const ProbeVolume& vol) { // the light within 3 spacings of the peak
        double s = 0;
        for (const auto& p : vol.probes)
            if (p.i * p.i + (p.j - 5) * (p.j - 5) + (p.k - 5) * (p.k - 5) <= 9) s += p.t.Y;
        return s;
    };
    DenoiseStats st;
    const double before = near_peak(v);
    const double kept = near_peak(denoise(v, DenoiseOptions{}, st)) / before;
    DenoiseOptions linear;
    linear.research.quadratic_iterations = 0;
    DenoiseOptions mean;
    mean.linear_iterations = 0;
    const double kept_linear = near_peak(denoise(v, linear, st)) / before, kept_mean = near_peak(denoise(v, mean, st)) / before;
    WARN("light kept near the peak: " << kept << " by default, " << kept_linear << " with linear fits only, " << kept_mean
                                      << " with the mean");
    CHECK(std::fabs(kept - 1) < 0.02);
    CHECK(kept_linear < 0.9);
    CHECK(kept_mean < 0.97);
}

TEST_CASE("denoise: room B of two-rooms, lit through the door, keeps its light in the render", "[denoise][render]") {
    // Room B (x > 4.1) gets its light through the doorway; at 64 rays the light near the door is
    // noisy and changes faster than the probes' noise can show per probe. The probe-lit render from
    // the scene's room-b camera, denoised, against the same bake raw (paired: the seed's own noise
    // cancels), over two seeds. With the fits chosen per probe against the mean (k 0.25, ridge
    // 0.001) the room loses 2.4% (1.6-3.3%) of its light at 64 rays over eight seeds; the default
    // loses 1.3% (0.7-1.9%) (docs/measurements.md). Measured here: 0.987 by default, 0.977 with the
    // linear fit chosen per probe.
    const Scene scene = load_scene(tprobe_test::source_path("scenes/two-rooms/two-rooms.json"));
    const Camera* cam = nullptr;
    for (const auto& named : scene.cameras)
        if (named.first == "room-b") cam = &named.second;
    REQUIRE(cam);
    auto mean_luma = [&](const ProbeVolume& vol) {
        ExportStats es;
        const std::string bytes = export_nanovdb_bytes(vol, ExportOptions{}, es);
        const rt::AlignedBytes aligned(bytes.data(), bytes.size());
        rt::Volume rv;
        REQUIRE(rv.load(aligned.data(), aligned.size()) == rt::Status::ok);
        RenderOptions ro;
        ro.width = ro.height = 96;
        const Image img = render_probe_lit(scene, rv, *cam, ro);
        double s = 0;
        for (const auto& px : img.pixels)
            s += luma(px);
        return s;
    };
    DenoiseOptions select;
    select.research.linear_select = 0.25f;
    double kept = 0, kept_select = 0;
    for (std::uint64_t seed = 1; seed <= 2; ++seed) {
        const ProbeVolume raw = tprobe_test::bake_shipped("scenes/two-rooms/two-rooms.json", 64, seed);
        DenoiseStats st;
        const double l_raw = mean_luma(raw);
        kept += mean_luma(denoise(raw, DenoiseOptions{}, st)) / l_raw / 2;
        kept_select += mean_luma(denoise(raw, select, st)) / l_raw / 2;
    }
    WARN("room B's light kept in the render: " << kept << " by default, " << kept_select << " with the per-probe choice of the linear fit");
    CHECK(kept > 0.98);
    CHECK(kept < 1.02);
    CHECK(kept_select < kept - 0.005);
}
