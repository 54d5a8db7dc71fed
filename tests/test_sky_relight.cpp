// A sky swapped after the bake (layers.hpp's relight_sky): the courtyard baked under one of the
// shared HDR maps and relit to another, against a fresh bake under the second map.
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/image.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_sky.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

std::string shared_data(const std::string& rel) {
    return std::string(TPROBE_SOURCE_DIR) + "/../shared/data/" + rel;
}

// The courtyard under map `file`, scaled so that its mean radiance's luma is the procedural sky's
// (the courtyard's own, which the map stands in for), its sun kept.
Scene courtyard_under(const std::string& file) {
    Scene s = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    auto mean_luma = [](const Environment& e) { // the mean radiance's luma: band 0 of the whole sky
        double c0 = 0;
        for (const SHL2RGB<float>& cell : sky_cells(e))
            c0 += 0.25 * cell.c[0].x + 0.5 * cell.c[0].y + 0.25 * cell.c[0].z;
        return c0 / sh::kY0 / (4 * 3.14159265358979323846);
    };
    const double sky_mean = mean_luma(s.env);
    Environment e;
    e.kind = Environment::Kind::map;
    e.map = std::make_shared<Image>(load_image(file));
    e.scale = 1.0f;
    const double map_mean = mean_luma(e);
    e.scale = float(sky_mean / map_mean);
    s.env = e;
    assign_light_groups(s);
    return s;
}

ProbeVolume bake_layered(const Scene& s, std::uint32_t rays, std::uint64_t seed) {
    BakeOptions o;
    o.rays = rays;
    o.seed = seed;
    o.layers = true;
    o.sky_visibility = true;
    Scene same_probes = s;
    same_probes.probes.refine = 0; // refinement follows the light: off, so every bake places the same probes
    return tprobe_test::bake_resolved(same_probes, o);
}

// Luma relative RMSE of a against b: sqrt(mean (Y_a - Y_b)^2) / mean Y_b over the valid probes'
// irradiance for the six axis normals (query's default representation, in-air lookups at each
// probe's own position).
double luma_rel_rmse(const ProbeVolume& a, const ProbeVolume& b) {
    const Vec3d normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    double se = 0, sum = 0;
    std::size_t n = 0;
    for (const ProbeRecord& p : b.probes) {
        if (!p.valid) continue;
        const Vec3d at = b.position(p);
        for (const Vec3d& nn : normals) {
            auto luma = [](const Vec3f& e) { return 0.25 * e.x + 0.5 * e.y + 0.25 * e.z; };
            const double ya = luma(query_irradiance(a, at, nn, kDefaultBasis, in_air_lookup()));
            const double yb = luma(query_irradiance(b, at, nn, kDefaultBasis, in_air_lookup()));
            se += (ya - yb) * (ya - yb), sum += yb, ++n;
        }
    }
    REQUIRE(n > 0);
    return std::sqrt(se / double(n)) / (sum / double(n));
}

// The same through the runtime: the files a and b (exported alike), looked up at v's valid probes.
double luma_rel_rmse(const rt::Volume& a, const rt::Volume& b, const ProbeVolume& v) {
    const float normals[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    rt::SampleOptions o;
    static_cast<LookupOptions&>(o) = in_air_lookup();
    double se = 0, sum = 0;
    std::size_t n = 0;
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid) continue;
        const Vec3f at(v.position(p));
        const float pos[3] = {at.x, at.y, at.z};
        for (const auto& nn : normals) {
            float ea[3], eb[3];
            a.sample(pos, nn, ea, o), b.sample(pos, nn, eb, o);
            const double ya = 0.25 * ea[0] + 0.5 * ea[1] + 0.25 * ea[2], yb = 0.25 * eb[0] + 0.5 * eb[1] + 0.25 * eb[2];
            se += (ya - yb) * (ya - yb), sum += yb, ++n;
        }
    }
    REQUIRE(n > 0);
    return std::sqrt(se / double(n)) / (sum / double(n));
}

struct Loaded {
    rt::AlignedBytes bytes;
    rt::Volume vol;
    explicit Loaded(const void* b, std::size_t n) : bytes(b, n) { REQUIRE(vol.load(bytes.data(), bytes.size()) == rt::Status::ok); }
};

// The volume's sky layer alone (the others weighted 0).
ProbeVolume sky_alone(const ProbeVolume& v) {
    std::vector<double> w(v.layer_names.size(), 0.0);
    for (std::size_t g = 0; g < w.size(); ++g)
        w[g] = v.layer_names[g] == v.sky_group ? 1.0 : 0.0;
    return relight_layers(v, w);
}

} // namespace

TEST_CASE("sky relight: the courtyard baked under one shared map and relit to each other is within 10% of a fresh bake",
          "[groups][sky][data]") {
    const char* maps[] = {"venice_sunset_1k.hdr", "potsdamer_platz_1k.hdr", "studio_small_03_1k.hdr", "museum.exr"};
    for (const char* m : maps)
        if (!std::filesystem::exists(shared_data(std::string("envmaps/") + m))) {
            WARN("SKIPPED: " << shared_data(std::string("envmaps/") + m) << " not found (../shared/data is absent in this clone)");
            return;
        }
    const std::uint32_t rays = std::getenv("TPROBE_SKY_RAYS") ? std::uint32_t(std::atoi(std::getenv("TPROBE_SKY_RAYS"))) : 256;
    std::vector<Scene> scenes;
    std::vector<ProbeVolume> bakes;
    for (const char* m : maps) {
        scenes.push_back(courtyard_under(shared_data(std::string("envmaps/") + m)));
        REQUIRE(scenes.back().light_groups == std::vector<std::string>{"sun", "environment"});
        bakes.push_back(bake_layered(scenes.back(), rays, 1));
        REQUIRE(bakes.back().sky_group == "environment");
        REQUIRE(bakes.back().sky_pool.size() >= bakes.back().probes.size() / 2);
    }
    // The bakes' own noise: the first map's at 4x the rays.
    const ProbeVolume finer = bake_layered(scenes[0], 4 * rays, 1);
    std::printf("sky relight, the courtyard (its sun kept) at %u rays, luma relative RMSE against a fresh bake under the new map "
                "(noise: %.4f, the sky's layer %.4f against 4x the rays):\n  %-24s %-24s %8s %10s %8s %10s\n",
                rays, luma_rel_rmse(bakes[0], finer), luma_rel_rmse(sky_alone(bakes[0]), sky_alone(finer)), "baked under", "relit to",
                "total", "not relit", "sky", "not relit");
    std::printf("  (runtime: runtime_sky.hpp's relight_sky on the default .nvdb export, against the fresh bake's export)\n");
    std::vector<std::string> files;
    for (const ProbeVolume& b : bakes) {
        ExportStats es;
        files.push_back(export_nanovdb_bytes(b, ExportOptions{}, es));
    }
    double worst = 0, worst_runtime = 0;
    for (std::size_t a = 0; a < bakes.size(); ++a)
        for (std::size_t b = 0; b < bakes.size(); ++b) {
            if (a == b) continue;
            INFO(maps[a] << " -> " << maps[b]);
            const ProbeVolume relit = relight_sky(bakes[a], sky_cells(scenes[b].env));
            REQUIRE(relit.probes.size() == bakes[b].probes.size());
            const double total = luma_rel_rmse(relit, bakes[b]), unchanged = luma_rel_rmse(bakes[a], bakes[b]);
            std::printf("  %-24s %-24s %8.4f %10.4f %8.4f %10.4f\n", maps[a], maps[b], total, unchanged,
                        luma_rel_rmse(sky_alone(relit), sky_alone(bakes[b])), luma_rel_rmse(sky_alone(bakes[a]), sky_alone(bakes[b])));
            CHECK(total <= 0.10);
            CHECK(total < unchanged);
            worst = std::max(worst, total);
            // The runtime's own swap, from the file and the map's pixels alone.
            const Environment& e = scenes[b].env;
            auto sky = std::make_unique<rt::SkyProjection>();
            REQUIRE(rt::sky_projection_from_equirect(&e.map->pixels[0].x, e.map->width, e.map->height, e.scale, e.rotation, *sky));
            std::vector<unsigned char> relit_file;
            rt::SkyRelightStats st;
            REQUIRE(rt::relight_sky(files[a].data(), files[a].size(), *sky, relit_file, st) == rt::SkyRelight::ok);
            const Loaded runtime(relit_file.data(), relit_file.size()), fresh(files[b].data(), files[b].size());
            const double runtime_total = luma_rel_rmse(runtime.vol, fresh.vol, bakes[b]);
            std::printf("  %-24s %-24s %8.4f (runtime)\n", "", "", runtime_total);
            CHECK(runtime_total <= 0.10);
            worst_runtime = std::max(worst_runtime, runtime_total);
        }
    std::printf("  worst total %.4f, through the runtime %.4f\n", worst, worst_runtime);
    // The same sky back: the layers' sum, to float rounding.
    const ProbeVolume same = relight_sky(bakes[0], bakes[0].sky_cells);
    CHECK(luma_rel_rmse(same, bakes[0]) < 1e-5);
}

TEST_CASE("sky relight: refused without sky visibility, or for a sky of another cell count", "[groups][sky]") {
    Scene s = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    const ProbeVolume plain = tprobe_test::bake_shipped("scenes/sky-courtyard/sky-courtyard.json", 4);
    CHECK_THROWS_WITH(relight_sky(plain, sky_cells(s.env)), Catch::Contains("no sky visibility"));
    BakeOptions layers_only;
    layers_only.rays = 4;
    layers_only.layers = true; // layers without the sky visibility
    CHECK(tprobe_test::bake_resolved(s, layers_only).sky_group.empty());
    const ProbeVolume layered = bake_layered(s, 4, 1);
    REQUIRE(layered.sky_group == "environment");
    CHECK_THROWS_WITH(relight_sky(layered, SkyCells(7)), Catch::Contains("a sky of 7 cells"));
    // No environment: layers, but no sky to relight.
    s.env = Environment{};
    assign_light_groups(s);
    CHECK(bake_layered(s, 4, 1).sky_group.empty());
}

TEST_CASE("sky relight: the sky visibility and the baked sky survive the .vdb bit for bit, and relight as before", "[groups][sky][io]") {
    const ProbeVolume v = bake_layered(load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json")), 8, 1);
    REQUIRE(v.sky_group == "environment");
    const std::string path = tprobe_test::temp_dir("sky-io") + "/court.vdb";
    write_volume(v, path);
    const ProbeVolume r = read_volume(path);
    CHECK(r.sky_group == v.sky_group);
    REQUIRE(r.sky_cells.size() == v.sky_cells.size());
    CHECK(std::memcmp(r.sky_cells.data(), v.sky_cells.data(), v.sky_cells.size() * sizeof(SHL2RGB<float>)) == 0);
    REQUIRE(r.probes.size() == v.probes.size());
    std::size_t open = 0;
    for (std::size_t n = 0; n < v.probes.size(); ++n) {
        const SkyVisibility *a = v.sky_of(v.probes[n]), *b = r.sky_of(r.probes[n]);
        REQUIRE((a == nullptr) == (b == nullptr));
        if (!a) continue;
        REQUIRE(std::memcmp(a->bits, b->bits, sizeof a->bits) == 0);
        for (int c = 0; c < kSkyCells; ++c)
            open += a->open(c);
    }
    CHECK(open > 0);
    // Relit from the file as from memory: the same bits.
    Environment e;
    e.kind = Environment::Kind::constant;
    e.radiance = Vec3f{1, 2, 3};
    const ProbeVolume x = relight_sky(v, sky_cells(e)), y = relight_sky(r, sky_cells(e));
    for (std::size_t n = 0; n < x.probes.size(); ++n)
        REQUIRE(std::memcmp(&x.probes[n].t, &y.probes[n].t, sizeof x.probes[n].t) == 0);
    std::filesystem::remove_all(tprobe_test::temp_dir("sky-io"));
}
