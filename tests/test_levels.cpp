// Probe levels: fine near surfaces, coarser in open space (probe_grid.hpp), blended by presence
// (visibility.hpp, level_presence and level_share) in query and the runtime alike.
#include "bake_helpers.hpp"

#include "trace/tracer.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/core/visibility.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace tprobe;

namespace {

struct Baked {
    Scene scene;
    ProbeVolume vol;
    BakeStats stats;
};

Baked bake_with_levels(const std::string& scene_rel, int levels, std::uint32_t rays, double spacing = 0, std::uint32_t bounces = ~0u) {
    Baked b{load_scene(tprobe_test::source_path(scene_rel)), {}, {}};
    b.scene.probes.levels = levels;
    BakeOptions o;
    o.rays = rays;
    o.spacing = spacing;
    o.bounces = bounces;
    b.vol = bake(b.scene, resolve_options(b.scene, o), b.stats);
    return b;
}

struct Runtime {
    std::string bytes;
    rt::AlignedBytes data;
    rt::Volume vol;
    explicit Runtime(const ProbeVolume& v) {
        ExportOptions eo;
        eo.half = false; // float: the runtime's answers are query's to float rounding
        ExportStats es;
        bytes = export_nanovdb_bytes(v, eo, es);
        data.assign(bytes.data(), bytes.size());
        REQUIRE(vol.load(data.data(), data.size()) == rt::Status::ok);
    }
};

float luma(const Vec3f& c) {
    return 0.25f * c.x + 0.5f * c.y + 0.25f * c.z;
}

} // namespace

TEST_CASE("levels: presence is the trilinear weight of the placed corners", "[levels]") {
    std::mt19937 g(7);
    std::uniform_real_distribution<float> u(0, 1);
    for (int n = 0; n < 2000; ++n) {
        const float tx = u(g), ty = u(g), tz = u(g);
        const unsigned mask = unsigned(g()) & 0xFFu;
        double want = 0;
        for (int c = 0; c < 8; ++c)
            if (mask >> c & 1u) want += double((c & 1) ? tx : 1 - tx) * double((c & 2) ? ty : 1 - ty) * double((c & 4) ? tz : 1 - tz);
        CHECK(level_presence(tx, ty, tz, mask) == Approx(want).margin(1e-6));
        // A mask and its complement share the cell.
        CHECK(level_presence(tx, ty, tz, mask) + level_presence(tx, ty, tz, ~mask & 0xFFu) == Approx(1.0).margin(1e-6));
    }
    CHECK(level_presence(0.3f, 0.6f, 0.9f, 0xFFu) == 1.0f); // exactly: a full cell ends the chain
    CHECK(level_presence(0.3f, 0.6f, 0.9f, 0u) == 0.0f);
    // On a face whose corners are all placed the presence is 1, whatever is missing beyond it.
    CHECK(level_presence(0.0f, 0.4f, 0.7f, 0x55u) == Approx(1.0f)); // corners with x = 0
    CHECK(level_spacing(0.5f, 3, 2) == 4.5f);
    // The share a level takes: min(1, a / (3/4)), exactly 0 and 1 at the ends, continuous and
    // monotone between.
    CHECK(level_share(0.0f) == 0.0f);
    CHECK(level_share(kLevelFullPresence) == 1.0f);
    CHECK(level_share(0.8f) == 1.0f);
    CHECK(level_share(1.0f) == 1.0f);
    CHECK(level_share(0.375f) == Approx(0.5f).margin(1e-7));
    float last = 0;
    for (int k = 1; k <= 1000; ++k) {
        const float a = float(k) / 1000.0f, s = level_share(a);
        CHECK(s == Approx(std::min(1.0f, a / 0.75f)).margin(1e-6));
        CHECK(s >= last);
        CHECK(s - last <= 0.00134f); // slope 4/3 per unit presence
        last = s;
    }
    CHECK(level_spacing(0.1f, 3, 0) == 0.1f);
}

TEST_CASE("levels: every point of the courtyard's bounds outside geometry gets an answer, the same from query and runtime", "[levels]") {
    const Baked b = bake_with_levels("scenes/sky-courtyard/sky-courtyard.json", 0, 8);
    REQUIRE(b.vol.levels >= 2);
    const Runtime rt_vol(b.vol);
    CHECK(rt_vol.vol.levels() == b.vol.levels);
    const Tracer tracer(b.scene);
    Vec3d lo, hi;
    b.scene.probe_bounds(lo, hi);
    std::mt19937 g(11);
    std::uniform_real_distribution<double> ux(lo.x, hi.x), uy(lo.y, hi.y), uz(lo.z, hi.z);
    int tested = 0, coarse = 0;
    for (int n = 0; n < 3000; ++n) {
        const Vec3d p{ux(g), uy(g), uz(g)};
        if (inside_geometry(tracer, Vec3f(p))) continue;
        ++tested;
        const Vec3d up{0, 1, 0};
        INFO("point " << p.x << ", " << p.y << ", " << p.z);
        Blend bl;
        REQUIRE_NOTHROW(bl = blend_at(b.vol, p, up, LookupOptions{}));
        coarse += (bl.levels & ~1u) != 0;
        const Vec3f q = query_irradiance(b.vol, p, up, Basis::tvec_ahd, LookupOptions{});
        const float pf[3] = {float(p.x), float(p.y), float(p.z)}, nf[3] = {0, 1, 0};
        float rgb[3];
        rt::SampleOptions so;
        so.decode = int(Decode::ahd);
        REQUIRE(rt_vol.vol.sample(pf, nf, rgb, so));
        CHECK(rgb[0] == Approx(q.x).epsilon(1e-5).margin(1e-6));
        CHECK(rgb[1] == Approx(q.y).epsilon(1e-5).margin(1e-6));
        CHECK(rgb[2] == Approx(q.z).epsilon(1e-5).margin(1e-6));
        // Looked up where it is (no normal bias), the point is covered whole: no renormalising.
        CHECK(blend_at(b.vol, p, up, in_air_lookup()).coverage == Approx(1.0f).margin(1e-5));
    }
    CHECK(tested > 2000);
    CHECK(coarse > tested / 4); // most of the courtyard's air is beyond level 0's band
}

// No geometry: level 0 is the dense grid of the lattice points in the bounds, and a cell the
// bounds' upper x face cuts has presence 1 - t there. Cut at t = 0.2 it answers alone (presence
// 0.8 >= 3/4): no coarser level is placed. Cut at t = 0.5 it does not (0.5): a coarser level
// covers it, and every point of the bounds is covered whole.
TEST_CASE("levels: a cell the bounds cut needs a coarser level only where its presence falls below 3/4", "[levels]") {
    auto bake_box = [](double x_max) {
        const std::string json = R"({"lights": [{"type": "point", "position": [1, 5, 1], "intensity": 10}],
            "probes": {"bounds": {"min": [0, 0, 0], "max": [)" +
                                 std::to_string(x_max) + R"(, 2, 2]}, "spacing": 1, "levels": "auto", "refine": 0}})";
        const Scene s = parse_scene(json, "cut.json", "./");
        BakeOptions o;
        o.rays = 4;
        o.bounces = 0;
        BakeStats st;
        return bake(s, resolve_options(s, o), st);
    };
    const ProbeVolume alone = bake_box(2.2);
    CHECK(alone.levels == 1);
    CHECK(alone.probes.size() == 27);
    const ProbeVolume helped = bake_box(2.5);
    REQUIRE(helped.levels >= 2);
    CHECK(helped.level_size(0) == 27);
    std::mt19937 g(3);
    std::uniform_real_distribution<double> ux(0, 2.5), u2(0, 2);
    for (int n = 0; n < 500; ++n) {
        const Vec3d p{ux(g), u2(g), u2(g)};
        INFO("point " << p.x << ", " << p.y << ", " << p.z);
        const Blend bl = blend_at(helped, p, {0, 1, 0}, in_air_lookup());
        CHECK(bl.coverage == Approx(1.0f).margin(1e-5));
        CHECK(((bl.levels & ~1u) != 0) == (p.x > 2 + 0.25)); // level 0 alone up to presence 3/4
    }
}

// Lighting-driven refinement adds the next finer level only in open space, where coarse corners
// disagree: every added probe lies 1.3 of its spacings from every surface, lookups on surfaces
// give bit-identical answers with and without it, and every point of the bounds is still covered.
TEST_CASE("levels: refinement adds finer probes in open space only and leaves surface lookups unchanged", "[levels][refine]") {
    Scene plain = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    plain.probes.refine = 0;
    Scene refined = plain;
    refined.probes.refine = 0.3;
    BakeOptions o;
    o.rays = 64;
    BakeStats sp, sr;
    const ProbeVolume a = bake(plain, resolve_options(plain, o), sp), b = bake(refined, resolve_options(refined, o), sr);
    REQUIRE(a.levels == b.levels);
    CHECK(sp.placement.refined == 0);
    REQUIRE(sr.placement.refined > 100);
    CHECK(b.probes.size() == a.probes.size() + sr.placement.refined);
    const Tracer tracer(refined);
    size_t added = 0;
    for (const ProbeRecord& p : b.probes) {
        if (a.find(p.level, p.i, p.j, p.k) >= 0) continue;
        ++added;
        const float h = float(b.spacing_at(p.level));
        const Vec3f at(Vec3d{double(p.i), double(p.j), double(p.k)} * double(h));
        for (int k = 0; k < 6; ++k) { // the courtyard's surfaces are axis-aligned: the axis rays see the nearest
            Vec3f d{};
            d[k / 2] = k % 2 ? -1.0f : 1.0f;
            INFO("added probe " << p.i << ", " << p.j << ", " << p.k << " at level " << int(p.level));
            CHECK(!tracer.intersect(at, d, 0.0f, 1.29f * h).hit);
        }
    }
    CHECK(added == sr.placement.refined);
    // Surface lookups: the courtyard's surfaces lie on lattice planes, so its surface cells are
    // complete anyway; the Cornell box's back wall (z = 559.2 at 50 mm) and ceiling (548.8) are
    // not, and refinement there (the light makes coarse corners disagree) must not touch them.
    Scene cb_plain = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    cb_plain.probes.refine = 0;
    Scene cb_refined = cb_plain;
    cb_refined.probes.refine = 0.3;
    BakeStats cp, cr;
    const ProbeVolume ca = bake(cb_plain, resolve_options(cb_plain, o), cp), cb = bake(cb_refined, resolve_options(cb_refined, o), cr);
    REQUIRE(cr.placement.refined > 0);
    std::mt19937 g(21);
    std::uniform_real_distribution<double> u(20, 530);
    int surface = 0;
    for (int n = 0; n < 400; ++n) {
        const Vec3d pts[3][2] = {{{u(g), 0, u(g)}, {0, 1, 0}}, {{u(g), u(g), 559.2}, {0, 0, -1}}, {{u(g), 548.8, u(g)}, {0, -1, 0}}};
        for (const auto& pn : pts) {
            INFO("surface point " << pn[0].x << ", " << pn[0].y << ", " << pn[0].z);
            const Vec3f ea = query_irradiance(ca, pn[0], pn[1], Basis::tvec_ahd, LookupOptions{});
            const Vec3f eb = query_irradiance(cb, pn[0], pn[1], Basis::tvec_ahd, LookupOptions{});
            CHECK(ea.x == eb.x);
            CHECK(ea.y == eb.y);
            CHECK(ea.z == eb.z);
            ++surface;
        }
    }
    CHECK(surface == 1200);
    // Still covered everywhere in the bounds.
    Vec3d lo, hi;
    refined.probe_bounds(lo, hi);
    std::uniform_real_distribution<double> ux(lo.x, hi.x), uy(lo.y, hi.y), uz(lo.z, hi.z);
    for (int n = 0; n < 1000; ++n) {
        const Vec3d p{ux(g), uy(g), uz(g)};
        if (inside_geometry(tracer, Vec3f(p))) continue;
        CHECK(blend_at(b, p, {0, 1, 0}, in_air_lookup()).coverage == Approx(1.0f).margin(1e-5));
    }
}

// At 4 m, the spacing of the scale figures (docs/measurements.md): level 0 is two layers there
// (one under the one-sided ground), at the scene's 8 m one, against two for any coarser level.
TEST_CASE("levels: every point of sparse-world's bounds outside geometry gets an answer, and coarse levels add under 15% of the probes",
          "[levels]") {
    const Baked b = bake_with_levels("scenes/sparse-world/sparse-world.json", 0, 1, 4.0, 0);
    REQUIRE(b.vol.levels >= 3);
    const auto& lc = b.stats.placement.level_candidates;
    std::uint64_t coarse = 0;
    for (size_t l = 1; l < lc.size(); ++l)
        coarse += lc[l];
    INFO("level 0 " << lc[0] << " probes, coarser levels " << coarse);
    CHECK(double(coarse) <= 0.15 * double(lc[0]));
    const Runtime rt_vol(b.vol);
    const Tracer tracer(b.scene);
    Vec3d lo, hi;
    b.scene.probe_bounds(lo, hi);
    std::mt19937 g(12);
    std::uniform_real_distribution<double> ux(lo.x, hi.x), uy(lo.y, hi.y), uz(lo.z, hi.z);
    int tested = 0;
    for (int n = 0; n < 3000; ++n) {
        const Vec3d p{ux(g), uy(g), uz(g)};
        if (inside_geometry(tracer, Vec3f(p))) continue;
        ++tested;
        INFO("point " << p.x << ", " << p.y << ", " << p.z);
        const float pf[3] = {float(p.x), float(p.y), float(p.z)}, nf[3] = {0, 1, 0};
        float rgb[3];
        CHECK(rt_vol.vol.sample(pf, nf, rgb));
        CHECK_NOTHROW(query_irradiance(b.vol, p, {0, 1, 0}, Basis::tvec_ahd, LookupOptions{}));
        CHECK(blend_at(b.vol, p, {0, 1, 0}, in_air_lookup()).coverage == Approx(1.0f).margin(1e-5));
    }
    CHECK(tested > 2000);
}

// Vertical lines through the courtyard's air, lookups 1 mm apart: a pair whose blend changes its
// levels must step no more than the largest step between pairs inside one level.
TEST_CASE("levels: no seam where levels meet: steps at 1 mm across a level edge are no larger than inside a level",
          "[levels][continuity]") {
    const Baked b = bake_with_levels("scenes/sky-courtyard/sky-courtyard.json", 0, 64);
    double within = 0, across = 0;
    int crossings = 0;
    for (const Vec3d& foot : {Vec3d{-3.3, 0, 4.1}, Vec3d{4.6, 0, -5.2}, Vec3d{0.4, 0, 0.7}, Vec3d{-6.1, 0, -2.9}, Vec3d{9.7, 0, 9.3}}) {
        float prev = 0;
        unsigned prev_levels = 0;
        for (int mm = 100; mm <= 4900; ++mm) {
            const Vec3d p = foot + Vec3d{0, mm * 1e-3, 0};
            const Blend bl = blend_at(b.vol, p, {0, 1, 0}, in_air_lookup());
            const float y = luma(evaluate(bl, Basis::tvec_ahd, {0, 1, 0}));
            if (mm > 100) {
                const double step = std::fabs(double(y) - prev) / std::max(1e-6, double(std::max(y, prev)));
                if (bl.levels != prev_levels || (bl.levels & (bl.levels - 1)) != 0) {
                    across = std::max(across, step);
                    crossings += bl.levels != prev_levels;
                } else {
                    within = std::max(within, step);
                }
            }
            prev = y;
            prev_levels = bl.levels;
        }
    }
    WARN("largest 1 mm step inside one level " << within << ", where levels blend or change " << across << " (" << crossings
                                               << " changes)");
    CHECK(crossings >= 5);
    CHECK(within > 0);
    CHECK(across <= within);
}

TEST_CASE("levels: a multi-level volume survives .vdb and .nvdb round trips, with per-level grids", "[levels]") {
    const Baked b = bake_with_levels("scenes/two-rooms/two-rooms.json", 0, 8);
    REQUIRE(b.vol.levels >= 2);
    const std::string path = tprobe_test::temp_dir("levels") + "/v.vdb";
    write_volume(b.vol, path);
    const ProbeVolume r = read_volume(path);
    REQUIRE(r.levels == b.vol.levels);
    CHECK(r.level_ratio == b.vol.level_ratio);
    REQUIRE(r.probes.size() == b.vol.probes.size());
    for (int l = 0; l < r.levels; ++l)
        CHECK(r.level_size(l) == b.vol.level_size(l));
    for (size_t n = 0; n < r.probes.size(); ++n) {
        CHECK(r.probes[n].level == b.vol.probes[n].level);
        CHECK(r.probes[n].t.Y == b.vol.probes[n].t.Y);
    }
    const auto out = tprobe_test::run_cli("info " + path);
    CHECK(out.output.find("level 1") != std::string::npos);
}
