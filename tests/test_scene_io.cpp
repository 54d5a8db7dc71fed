// Scene inputs end to end: glTF and OBJ+MTL with textures, environment maps, spot lights.
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/error.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

using namespace tprobe;
using namespace tprobe_test;

namespace {

std::string base64(const std::string& in) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    std::uint32_t val = 0;
    int bits = -6;
    for (unsigned char c : in) {
        val = ((val << 8) | c) & 0xffffffu; // only the last 24 bits are ever needed
        bits += 8;
        while (bits >= 0) {
            out.push_back(t[(val >> bits) & 0x3f]);
            bits -= 6;
        }
    }
    if (bits > -6) out.push_back(t[((val << 8) >> (bits + 8)) & 0x3f]);
    while (out.size() % 4)
        out.push_back('=');
    return out;
}

// A 2x2 quad on y = 0 facing +y, two triangles, with a node translation of +1 in y.
std::string quad_gltf(bool double_sided) {
    const float pos[12] = {-1, 0, 1, 1, 0, 1, 1, 0, -1, -1, 0, -1};
    const std::uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
    std::string buf(reinterpret_cast<const char*>(pos), sizeof pos);
    buf.append(reinterpret_cast<const char*>(idx), sizeof idx);
    return std::string(R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
      "nodes": [{"mesh": 0, "translation": [0, 1, 0]}],
      "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
      "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.25, 0.5, 0.75, 1]}, "emissiveFactor": [1, 0.5, 0.25],
                     "doubleSided": )") +
           (double_sided ? "true" : "false") + R"(}],
      "buffers": [{"byteLength": 60, "uri": "data:application/octet-stream;base64,)" +
           base64(buf) + R"("}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, 0, -1], "max": [1, 0, 1]},
                    {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]})";
}

} // namespace

TEST_CASE("glTF: geometry, node transform, materials and facing", "[scene][gltf]") {
    const std::string dir = temp_dir("gltf");
    write_text(dir + "/quad.gltf", quad_gltf(true));
    const Scene s = load_scene((write_text(dir + "/s.json", R"({"objects": [{"type": "gltf", "file": "quad.gltf"}]})"), dir + "/s.json"));
    REQUIRE(s.triangle_count() == 2);
    for (const Vec3f& p : s.positions)
        CHECK(p.y == 1.0f);
    const Material& m = s.materials[s.tri_material[0]];
    CHECK(m.albedo == Vec3f{0.25f, 0.5f, 0.75f});
    CHECK(m.emission == Vec3f{1, 0.5f, 0.25f});
    CHECK(m.two_sided);
    // Counter-clockwise seen from +y: the front normal points up.
    const Vec3f a = s.positions[s.indices[0]], b = s.positions[s.indices[1]], c = s.positions[s.indices[2]];
    CHECK(cross(b - a, c - a).y > 0);
    // A broken buffer is an error naming the file.
    write_text(dir + "/bad.gltf", R"({"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}], "accessors": [{"bufferView": 7, "componentType": 5126, "count": 3, "type": "VEC3"}]})");
    write_text(dir + "/b.json", R"({"objects": [{"type": "gltf", "file": "bad.gltf"}]})");
    CHECK_THROWS_WITH(load_scene(dir + "/b.json"), Catch::Contains("bad.gltf"));
}

TEST_CASE("scene JSON: a textured material's albedo factor defaults to 1, an explicit one multiplies", "[scene]") {
    const std::string dir = temp_dir("albedo");
    Image tex;
    tex.width = tex.height = 1;
    tex.pixels.assign(1, Vec3f{0.5f, 0.5f, 0.5f});
    save_image(tex, dir + "/t.exr");
    const char* tri = R"("objects": [{"type": "quad", "corner": [0,0,0], "u": [1,0,0], "v": [0,0,-1], "material": "m"}])";
    write_text(dir + "/a.json", std::string(R"({"materials": {"m": {"albedo_texture": "t.exr"}}, )") + tri + "}");
    write_text(dir + "/b.json", std::string(R"({"materials": {"m": {"albedo_texture": "t.exr", "albedo": 0.5}}, )") + tri + "}");
    write_text(dir + "/c.json", std::string(R"({"materials": {"m": {}}, )") + tri + "}");
    CHECK(load_scene(dir + "/a.json").materials.back().albedo == Vec3f{1, 1, 1});
    CHECK(load_scene(dir + "/b.json").materials.back().albedo == Vec3f{0.5f, 0.5f, 0.5f});
    CHECK(load_scene(dir + "/c.json").materials.back().albedo == Vec3f{0.8f, 0.8f, 0.8f});
}

TEST_CASE("OBJ + MTL: Kd, Ke and map_Kd with an sRGB texture", "[scene][obj]") {
    const std::string dir = temp_dir("obj");
    Image tex;
    tex.width = 2;
    tex.height = 2;
    tex.pixels.assign(4, Vec3f{0.5f, 0.25f, 1.0f});
    save_image(tex, dir + "/tex.png");
    write_text(dir + "/m.mtl", "newmtl lit\nKd 0.5 0.5 0.5\nKe 2 2 2\nmap_Kd tex.png\n");
    write_text(dir + "/m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 -1\nvt 0 0\nvt 1 0\nvt 1 1\nusemtl lit\nf 1/1 2/2 3/3\n");
    write_text(dir + "/s.json", R"({"objects": [{"type": "obj", "file": "m.obj", "transform": {"scale": 2}}]})");
    const Scene s = load_scene(dir + "/s.json");
    REQUIRE(s.triangle_count() == 1);
    CHECK(s.positions[1].x == 2.0f);
    const Material& m = s.materials[s.tri_material[0]];
    CHECK(m.emission == Vec3f{2, 2, 2});
    REQUIRE(m.albedo_texture >= 0);
    const Vec3f t = s.textures[size_t(m.albedo_texture)].at(0, 0);
    CHECK(t.x == Approx(0.5).epsilon(0.02)); // 8-bit sRGB round trip
    CHECK(t.y == Approx(0.25).epsilon(0.03));
    write_text(dir + "/empty.obj", "# nothing\n");
    write_text(dir + "/e.json", R"({"objects": [{"type": "obj", "file": "empty.obj"}]})");
    CHECK_THROWS_WITH(load_scene(dir + "/e.json"), Catch::Contains("objects[0].file") && Catch::Contains("no faces"));
    write_text(dir + "/nan.obj", "v 0 0 0\nv 1e30 0 0\nv 1 0 1\nf 1 2 3\n");
    write_text(dir + "/n.json", R"({"objects": [{"type": "obj", "file": "nan.obj"}]})");
    CHECK_THROWS_WITH(load_scene(dir + "/n.json"), Catch::Contains("nan.obj") && Catch::Contains("beyond"));
}

TEST_CASE("environment map: plane under a bright upper hemisphere, importance sampled with MIS", "[scene][envmap][analytic]") {
    // An 8x4 lat-long EXR: radiance 1 in the upper two rows (y > 0), 0 below. Above a large plane of
    // albedo 0.5 at height 1: E(theta) = pi (1 + c)/2 + pi 0.5 (1 - c)/2 as for a uniform sky.
    const std::string dir = temp_dir("envmap");
    Image map;
    map.width = 8;
    map.height = 4;
    map.pixels.resize(32);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 8; ++x)
            map.at(x, y) = y < 2 ? Vec3f{1, 1, 1} : Vec3f{0, 0, 0};
    save_image(map, dir + "/sky.exr");
    write_text(dir + "/s.json", R"({"materials": {"m": {"albedo": 0.5}},
        "objects": [{"type": "quad", "corner": [-10000, 0, 10000], "u": [20000, 0, 0], "v": [0, 0, -20000], "material": "m"}],
        "environment": {"type": "map", "file": "sky.exr", "rotation_deg": 30},
        "probes": {"bounds": {"min": [-1, 0.5, -1], "max": [1, 1.5, 1]}, "spacing": 1, "band": 1.5}})");
    const Scene s = load_scene(dir + "/s.json");
    BakeOptions o;
    o.rays = 1024;
    o.bounces = 2;
    o = resolve_options(s, o);
    BakeStats st;
    const ProbeVolume v = bake(s, o, st);
    const long pi = v.find(0, 0, 1, 0);
    REQUIRE(pi >= 0);
    const ProbeRecord& p = v.probes[size_t(pi)];
    // 4 standard errors of the decoded value (luma noise on Y/4, directional noise on v.N) + 1%.
    const double sigma = std::sqrt(p.var_luma) / 4 + 1.25 * std::sqrt(p.var_t_only / 3);
    for (const Vec3d n : {Vec3d{0, 1, 0}, Vec3d{1, 0, 0}, Vec3d{0, -1, 0}, Vec3d{0.6, -0.8, 0}}) {
        const double c = n.y, exact = kPi * (1 + c) / 2 + kPi * 0.5 * (1 - c) / 2;
        const ReferenceResult r = reference_irradiance(s, {0, 1, 0}, n, 40000, 2, 9);
        CHECK(r.E.y == Approx(exact).margin(5 * r.std_error.y + 2e-3 * exact));
        CHECK(query_irradiance(v, {0, 1, 0}, n, Basis::sh1_linear, in_air_lookup()).y == Approx(exact).margin(4 * sigma + 0.01 * exact));
    }
}

TEST_CASE("spot light: inverse square inside the cone, smooth edge, dark outside", "[scene][lights][analytic]") {
    const Scene s = parse_scene(R"({"lights": [{"type": "spot", "position": [0, 2, 0], "direction": [0, -1, 0], "intensity": 8,
        "inner_angle_deg": 20, "outer_angle_deg": 30}],
        "probes": {"bounds": {"min": [0, 0, 0], "max": [2, 0, 0]}, "spacing": 1, "levels": 1}})",
                                "spot.json", "./");
    BakeOptions o;
    o.rays = 16;
    o.bounces = 1;
    o = resolve_options(s, o);
    BakeStats st;
    const ProbeVolume v = bake(s, o, st);
    REQUIRE(v.probes.size() == 3);
    // Probe under the light: E = 8 / 4 facing up.
    CHECK(query_irradiance(v, {0, 0, 0}, {0, 1, 0}, Basis::tvec_ahd, in_air_lookup()).x == Approx(2.0).margin(1e-5));
    // (1, 0, 0): 26.6 degrees off axis, inside the smoothstep band; (2, 0, 0): 45 degrees, outside.
    const double cosang = 2 / std::sqrt(5.0),
                 t = (cosang - std::cos(30 * kPi / 180)) / (std::cos(20 * kPi / 180) - std::cos(30 * kPi / 180));
    const double fall = t * t * (3 - 2 * t);
    CHECK(query_irradiance(v, {1, 0, 0}, {0, 1, 0}, Basis::tvec_ahd, in_air_lookup()).x == Approx(8 * fall / 5 * cosang).margin(1e-4));
    CHECK(query_irradiance(v, {2, 0, 0}, {0, 1, 0}, Basis::tvec_ahd, in_air_lookup()).x == 0.0f);
}

// Inputs that once broke the scene parser (found by fuzz/fuzz_scene.cpp): each must now give a
// tprobe::Error (or parse), never another exception type or a crash.
TEST_CASE("scene parser: fuzzer regressions fail with tprobe::Error", "[scene][robustness]") {
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(tprobe_test::source_path("fuzz/regressions/scene"))) {
        std::ifstream in(e.path(), std::ios::binary);
        const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        try {
            (void)tprobe::parse_scene(text, e.path().string(), e.path().parent_path().string());
        } catch (const tprobe::Error& err) {
            CHECK(std::string(err.what()).find(e.path().string()) != std::string::npos);
        }
        ++files;
    }
    CHECK(files >= 1);
}
