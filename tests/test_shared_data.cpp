// Tests on the real data in ../shared/data (relative to the project root). A clone without it
// skips these visibly: each prints "SKIPPED" with the path it looked for.
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/error.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <filesystem>

using namespace tprobe;

namespace {
std::string shared_data(const std::string& rel) {
    return std::string(TPROBE_SOURCE_DIR) + "/../shared/data/" + rel;
}
bool have(const std::string& path) {
    if (std::filesystem::exists(path)) return true;
    WARN("SKIPPED: " << path << " not found (../shared/data is absent in this clone)");
    SUCCEED("skipped");
    return false;
}
} // namespace

TEST_CASE("shared data: McGuire's Cornell box OBJ+MTL loads with its materials and bakes", "[data]") {
    const std::string obj = shared_data("cornell-box/mcguire/CornellBox-Original.obj");
    if (!have(obj)) return;
    const std::string json = R"({"objects": [{"type": "obj", "file": ")" + obj + R"("}],
        "probes": {"spacing": 0.25}, "bake": {"rays": 16, "bounces": 2}})";
    const Scene s = parse_scene(json, "data-test.json", "./");
    CHECK(s.triangle_count() >= 30);
    bool light = false, red = false;
    for (const Material& m : s.materials) {
        light |= m.emission == Vec3f{17, 12, 4};
        red |= m.albedo == Vec3f{0.63f, 0.065f, 0.05f};
    }
    CHECK(light);
    CHECK(red);
    BakeOptions o = resolve_options(s, BakeOptions{});
    BakeStats st;
    const ProbeVolume v = bake(s, o, st);
    CHECK(st.placement.valid > 100);
    CHECK(st.placement.invalid > 0); // probes outside the walls see their backs
    for (const auto& p : v.probes)
        REQUIRE(std::isfinite(p.t.Y));
}

TEST_CASE("shared data: OpenEXR (half, PIZ) and Radiance HDR environment maps load", "[data]") {
    const std::string exr = shared_data("envmaps/museum.exr"), hdr = shared_data("envmaps/venice_sunset_1k.hdr");
    if (!have(exr) || !have(hdr)) return;
    const Image a = load_image(exr);
    CHECK(a.width == 512);
    CHECK(a.height == 256);
    const Image b = load_image(hdr);
    CHECK(b.width == 1024);
    CHECK(b.height == 512);
    double sum = 0;
    for (const Vec3f& p : b.pixels) {
        REQUIRE((isfinite(p) && p.x >= 0 && p.y >= 0 && p.z >= 0));
        sum += p.y;
    }
    CHECK(sum > 0);
    // A truncated copy is rejected with the file's name.
    const std::string dir = tprobe_test::temp_dir("truncated");
    const std::string bytes = tprobe_test::read_bytes(hdr);
    tprobe_test::write_text(dir + "/cut.hdr", bytes.substr(0, bytes.size() / 3));
    tprobe_test::write_text(dir + "/cut.exr", tprobe_test::read_bytes(exr).substr(0, 2000));
    CHECK_THROWS_WITH(load_image(dir + "/cut.exr"), Catch::Contains("cut.exr"));
    CHECK_THROWS_WITH(load_image(dir + "/cut.hdr"), Catch::Contains("cut.hdr") && Catch::Contains("truncated"));
}
