// Materials' specular lobe (Material::specular, docs/scene-format.md) from every scene format: the
// JSON keys, MTL's Pr/Pm and Ks/Ns, glTF's metallic-roughness factors with KHR_materials_ior and
// KHR_materials_specular, the glTF export read back, and the scene hash; Lambertian materials stay
// as they were in each.
#include "cli_helpers.hpp"

#include <tprobe/error.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/scene_gltf.hpp>

#include <catch2/catch.hpp>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>

using namespace tprobe;
using namespace tprobe_test;

namespace {

const char* kQuad = R"({"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "m"})";

// A scene of one quad of material "m" given as JSON (its object's keys).
std::string quad_scene(const std::string& material) {
    return std::string(R"({"materials": {"m": )") + material + R"(}, "objects": [)" + kQuad + "]}";
}

Scene load_text(const std::string& dir, const std::string& json) {
    write_text(dir + "/s.json", json);
    return load_scene(dir + "/s.json");
}

const Material& named(const Scene& s, const std::string& name) {
    for (const Material& m : s.materials)
        if (m.name == name) return m;
    FAIL("no material named " << name);
    return s.materials.at(0);
}

bool same_bits(float a, float b) {
    return std::memcmp(&a, &b, sizeof a) == 0;
}

void check_lambertian(const Material& m) {
    INFO("material " << m.name);
    CHECK(!m.specular);
    const Material d;
    CHECK(same_bits(m.roughness, d.roughness));
    CHECK(same_bits(m.metallic, d.metallic));
    CHECK(m.f0 == d.f0);
}

// One triangle per material of `mtl` (named in order), an OBJ beside it and a scene naming the OBJ.
Scene load_obj(const std::string& dir, const std::string& mtl, std::initializer_list<const char*> names) {
    write_text(dir + "/m.mtl", mtl);
    std::string obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 0 -1\n";
    for (const char* n : names)
        obj += std::string("usemtl ") + n + "\nf 1 2 3\n";
    write_text(dir + "/m.obj", obj);
    return load_text(dir, R"({"objects": [{"type": "obj", "file": "m.obj"}]})");
}

std::string base64(const std::string& in) {
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (std::size_t i = 0; i < in.size(); i += 3) {
        std::uint32_t v = std::uint32_t((unsigned char)in[i]) << 16;
        if (i + 1 < in.size()) v |= std::uint32_t((unsigned char)in[i + 1]) << 8;
        if (i + 2 < in.size()) v |= std::uint32_t((unsigned char)in[i + 2]);
        out.push_back(t[(v >> 18) & 63]);
        out.push_back(t[(v >> 12) & 63]);
        out.push_back(i + 1 < in.size() ? t[(v >> 6) & 63] : '=');
        out.push_back(i + 2 < in.size() ? t[v & 63] : '=');
    }
    return out;
}

// A .gltf with the given materials (a JSON array's text) and one triangle (facing +y) per material.
std::string gltf_with_materials(const std::string& materials, int count) {
    const float pos[9] = {0, 0, 0, 1, 0, 0, 1, 0, -1};
    const std::string buf(reinterpret_cast<const char*>(pos), sizeof pos);
    std::string prims;
    for (int i = 0; i < count; ++i)
        prims += std::string(i ? ", " : "") + R"({"attributes": {"POSITION": 0}, "material": )" + std::to_string(i) + "}";
    return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
      "meshes": [{"primitives": [)" +
           prims + R"(]}], "materials": )" + materials + R"(,
      "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,)" +
           base64(buf) + R"("}],
      "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, -1], "max": [1, 0, 0]}]})";
}

Scene load_gltf(const std::string& dir, const std::string& materials, int count) {
    write_text(dir + "/m.gltf", gltf_with_materials(materials, count));
    return load_text(dir, R"({"objects": [{"type": "gltf", "file": "m.gltf"}]})");
}

// The scene hash as parse_scene has always computed it: FNV-1a over the scene text, then each file
// it pulled in, its name and its bytes.
std::uint64_t fnv1a(std::uint64_t h, const std::string& bytes) {
    for (unsigned char c : bytes)
        h = (h ^ c) * 0x100000001b3ull;
    return h;
}
constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ull;

} // namespace

TEST_CASE("material specular: JSON roughness, metallic and f0 add the lobe, without them it is Lambertian", "[material][scene]") {
    const std::string dir = temp_dir("material-json");
    const Scene all = load_text(dir, quad_scene(R"({"albedo": 0.5, "roughness": 0.25, "metallic": 0.75, "f0": [0.1, 0.2, 0.3]})"));
    const Material& m = named(all, "m");
    CHECK(m.specular);
    CHECK(m.roughness == 0.25f);
    CHECK(m.metallic == 0.75f);
    CHECK(m.f0 == Vec3f{0.1f, 0.2f, 0.3f});
    CHECK(m.albedo == Vec3f{0.5f, 0.5f, 0.5f});

    // Any one key adds the lobe; the others keep their defaults.
    const Material d;
    const Material r = named(load_text(dir, quad_scene(R"({"roughness": 0})")), "m");
    CHECK(r.specular);
    CHECK(r.roughness == 0.0f);
    CHECK(r.metallic == d.metallic);
    CHECK(r.f0 == d.f0);
    const Material mt = named(load_text(dir, quad_scene(R"({"metallic": 1})")), "m");
    CHECK(mt.specular);
    CHECK(mt.metallic == 1.0f);
    CHECK(mt.roughness == d.roughness);
    const Material f = named(load_text(dir, quad_scene(R"({"f0": 0.5})")), "m");
    CHECK(f.specular);
    CHECK(f.f0 == Vec3f{0.5f, 0.5f, 0.5f});
    CHECK(f.roughness == d.roughness);

    check_lambertian(named(load_text(dir, quad_scene(R"({"albedo": [0.2, 0.3, 0.4], "two_sided": true})")), "m"));
    const Scene no_material = load_text(dir, R"({"objects": [{"type": "box", "min": [0, 0, 0], "max": [1, 1, 1]}]})");
    for (const Material& x : no_material.materials)
        check_lambertian(x);
}

TEST_CASE("material specular: bad JSON values are refused naming the file, the material and the key", "[material][scene][errors]") {
    const std::string dir = temp_dir("material-json-bad");
    const std::string file = dir + "/s.json";
    struct Case {
        const char* material;
        const char* key_path;
        const char* expected;
    };
    for (const Case& c : {Case{R"({"roughness": 1.5})", "materials.m.roughness", "expected a number in [0, 1], got 1.5"},
                          Case{R"({"roughness": -0.25})", "materials.m.roughness", "expected a number in [0, 1]"},
                          Case{R"({"roughness": "smooth"})", "materials.m.roughness", "expected a number, got string"},
                          Case{R"({"metallic": 2})", "materials.m.metallic", "expected a number in [0, 1], got 2"},
                          Case{R"({"metallic": true})", "materials.m.metallic", "expected a number"},
                          Case{R"({"f0": [0.5, 1.5, 0.5]})", "materials.m.f0[1]", "expected a number in [0, 1], got 1.5"},
                          Case{R"({"f0": -0.1})", "materials.m.f0", "expected a number in [0, 1]"},
                          Case{R"({"f0": [0.5, 0.5]})", "materials.m.f0", "expected a number or an array [r, g, b]"},
                          Case{R"({"f0": "white"})", "materials.m.f0", "expected a number or an array [r, g, b]"}}) {
        INFO(c.material);
        write_text(file, quad_scene(c.material));
        CHECK_THROWS_AS(load_scene(file), Error);
        CHECK_THROWS_WITH(load_scene(file), Catch::Contains(file) && Catch::Contains(c.key_path) && Catch::Contains(c.expected));
    }
    write_text(file, quad_scene(R"({"specular": true})")); // the lobe comes from its values, not a switch
    CHECK_THROWS_WITH(load_scene(file), Catch::Contains("materials.m.specular") && Catch::Contains("roughness, metallic, f0"));
}

TEST_CASE("material specular: MTL Pr and Pm add the lobe, a written 0 too", "[material][scene][obj]") {
    const std::string dir = temp_dir("material-mtl-pbr");
    const Scene s = load_obj(dir,
                             "newmtl both\nKd 0.5 0.5 0.5\nPr 0.3\nPm 0.7\n"
                             "newmtl zero_roughness\nKd 0.5 0.5 0.5\nPr 0\n"
                             "newmtl zero_metallic\n  Pm 0.0   \n"
                             "newmtl over_ks\nKs 0.2 0.3 0.4\nNs 100\nPr 0.6\nPm 0.1\n"
                             "newmtl plain\nKd 0.5 0.5 0.5\nKs 0 0 0\nNs 10\n",
                             {"both", "zero_roughness", "zero_metallic", "over_ks", "plain"});
    const Material d;
    const Material& both = named(s, "both");
    CHECK(both.specular);
    CHECK(both.roughness == 0.3f);
    CHECK(both.metallic == 0.7f);
    CHECK(both.f0 == d.f0); // no Ks: the dielectric's 0.04
    const Material& zr = named(s, "zero_roughness");
    CHECK(zr.specular);
    CHECK(zr.roughness == 0.0f);
    CHECK(zr.metallic == 0.0f);
    const Material& zm = named(s, "zero_metallic");
    CHECK(zm.specular);
    CHECK(zm.metallic == 0.0f);
    CHECK(zm.roughness == d.roughness);
    // Pr and Pm win over Ks/Ns for roughness and metallic; Ks still gives f0.
    const Material& ks = named(s, "over_ks");
    CHECK(ks.specular);
    CHECK(ks.roughness == 0.6f);
    CHECK(ks.metallic == 0.1f);
    CHECK(ks.f0 == Vec3f{0.2f, 0.3f, 0.4f});
    check_lambertian(named(s, "plain"));

    // Windows and old Mac line endings: a written "Pr 0" is still seen.
    const Scene crlf = load_obj(dir, "newmtl a\r\nKd 1 1 1\r\nPr 0\r\nnewmtl b\r\nKd 1 1 1\r\nnewmtl c\rPm 0\r", {"a", "b", "c"});
    CHECK(named(crlf, "a").specular);
    check_lambertian(named(crlf, "b"));
    CHECK(named(crlf, "c").specular);
}

TEST_CASE("material specular: MTL Ks and Ns give f0 and the Blinn-Phong exponent's GGX roughness, Ks 0 stays Lambertian",
          "[material][scene][obj]") {
    const std::string dir = temp_dir("material-mtl-ks");
    const Scene s = load_obj(dir,
                             "newmtl ns10\nKd 0.5 0.5 0.5\nKs 0.04 0.05 0.06\nNs 10\n"
                             "newmtl ns30\nKs 1 1 1\nNs 30\n"
                             "newmtl ns510\nKs 0.5 0.5 0.5\nNs 510\n"
                             "newmtl ns0\nKs 0.1 0 0\nNs 0\n"
                             "newmtl no_ns\nKs 0.25 0.25 0.25\n"
                             "newmtl metal_ks\nKs 0.9 0.8 0.7\nNs 1000\nPm 1\n"
                             "newmtl black\nKd 0.7 0.7 0.7\nKs 0 0 0\nNs 10\nillum 2\n"
                             "newmtl none\nKd 0.7 0.7 0.7\n",
                             {"ns10", "ns30", "ns510", "ns0", "no_ns", "metal_ks", "black", "none"});
    // roughness = sqrt(alpha), alpha^2 = 2 / (Ns + 2) (Walter et al. 2007): (2 / (Ns + 2))^(1/4).
    const Material& a = named(s, "ns10");
    CHECK(a.specular);
    CHECK(a.roughness == float(std::pow(2.0 / 12.0, 0.25)));
    CHECK(a.metallic == 0.0f);
    CHECK(a.f0 == Vec3f{0.04f, 0.05f, 0.06f});
    CHECK(a.albedo == Vec3f{0.5f, 0.5f, 0.5f});
    CHECK(named(s, "ns30").roughness == 0.5f);   // 2 / 32 = 1/16
    CHECK(named(s, "ns510").roughness == 0.25f); // 2 / 512 = 1/256
    CHECK(named(s, "ns0").roughness == 1.0f);
    CHECK(named(s, "ns0").f0 == Vec3f{0.1f, 0, 0});
    CHECK(named(s, "no_ns").roughness == float(std::pow(2.0 / 3.0, 0.25))); // tinyobjloader's Ns default, 1
    const Material& metal = named(s, "metal_ks");
    CHECK(metal.metallic == 1.0f);
    CHECK(metal.roughness == float(std::pow(2.0 / 1002.0, 0.25)));
    CHECK(metal.f0 == Vec3f{0.9f, 0.8f, 0.7f});
    check_lambertian(named(s, "black"));
    check_lambertian(named(s, "none"));
}

TEST_CASE("material specular: the shipped McGuire Cornell box MTL (Ks 0 0 0, Ns 10) stays Lambertian", "[material][scene][obj][data]") {
    const std::string obj = source_path("../shared/data/cornell-box/mcguire/CornellBox-Original.obj");
    if (!std::filesystem::exists(obj)) {
        WARN("SKIPPED: " << obj << " not found (../shared/data is absent in this clone)");
        return;
    }
    const Scene s = parse_scene(R"({"objects": [{"type": "obj", "file": ")" + obj + R"("}]})", "data-test.json", "./");
    REQUIRE(s.materials.size() > 5);
    for (const Material& m : s.materials)
        check_lambertian(m);
}

TEST_CASE("material specular: bad MTL values are refused naming the file, the material and the key", "[material][scene][obj][errors]") {
    const std::string dir = temp_dir("material-mtl-bad");
    struct Case {
        const char* mtl;
        const char* expected;
    };
    for (const Case& c :
         {Case{"Pr 1.5\n", "Pr (roughness) is 1.5, expected a number in [0, 1]"},
          Case{"Pr -0.5\n", "Pr (roughness) is -0.5, expected a number in [0, 1]"},
          Case{"Pm 2\n", "Pm (metallic) is 2, expected a number in [0, 1]"},
          Case{"Pr smooth\n", "Pr (roughness) is " /* the MTL file and line */}, Case{"Pm nan\n", "'Pm nan', expected a number in [0, 1]"},
          Case{"Ks 1.5 0.5 0.5\n", "Ks is 1.5 0.5 0.5, expected 3 numbers r g b in [0, 1]"},
          Case{"Ks 0.5 -0.5 0.5\n", "Ks is 0.5 -0.5 0.5, expected 3 numbers r g b in [0, 1]"},
          Case{"Ks 0.5\n", "'Ks 0.5', expected 3 numbers r g b in [0, 1]"},
          Case{"Ks 0.5 0.5 0.5\nNs -4\n", "Ns is -4, expected a number >= 0"},
          Case{"Ks 0.5 0.5 0.5\nNs shiny\n", "'Ns shiny', expected a number >= 0"}}) {
        INFO(c.mtl);
        CHECK_THROWS_WITH(load_obj(dir, std::string("newmtl bad\nKd 0.5 0.5 0.5\n") + c.mtl, {"bad"}),
                          Catch::Contains(dir + "/s.json") && Catch::Contains(dir + "/m.obj") && Catch::Contains("material 'bad'") &&
                              Catch::Contains(c.expected));
    }
    CHECK_THROWS_WITH(load_obj(dir, "newmtl bad\nPr smooth\n", {"bad"}), Catch::Contains(dir + "/m.mtl line 2: 'Pr smooth'"));
    // What gives no lobe is not read: garbage that tinyobjloader reads as Ks 0 0 0 stays Lambertian.
    check_lambertian(named(load_obj(dir, "newmtl ok\nKs spectral x.rfl\nNs -4\n", {"ok"}), "ok"));
}

TEST_CASE("material specular: glTF factors written in pbrMetallicRoughness add the lobe, with KHR_materials_ior/specular's f0",
          "[material][scene][gltf]") {
    const std::string dir = temp_dir("material-gltf");
    const Scene s = load_gltf(dir, R"([
        {"name": "both", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0.25, "roughnessFactor": 0.5}},
        {"name": "rough_only", "pbrMetallicRoughness": {"roughnessFactor": 0.125}},
        {"name": "metal_only", "pbrMetallicRoughness": {"metallicFactor": 0}},
        {"name": "ior", "pbrMetallicRoughness": {"metallicFactor": 0}, "extensions": {"KHR_materials_ior": {"ior": 2}}},
        {"name": "tinted", "pbrMetallicRoughness": {"roughnessFactor": 1},
         "extensions": {"KHR_materials_ior": {"ior": 2}, "KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.5, 100]}}},
        {"name": "no_factors", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1]}},
        {"name": "no_pbr", "doubleSided": true},
        {"name": "extensions_only", "extensions": {"KHR_materials_ior": {"ior": 1.4}, "KHR_materials_specular": {"specularFactor": 0.5}}}
    ])",
                              8);
    const Material d;
    const Material& both = named(s, "both");
    CHECK(both.specular);
    CHECK(both.metallic == 0.25f);
    CHECK(both.roughness == 0.5f);
    CHECK(both.f0 == d.f0);
    CHECK(both.albedo == Vec3f{0.5f, 0.5f, 0.5f});
    // A factor left out takes glTF's default, 1.
    CHECK(named(s, "rough_only").specular);
    CHECK(named(s, "rough_only").roughness == 0.125f);
    CHECK(named(s, "rough_only").metallic == 1.0f);
    CHECK(named(s, "metal_only").specular);
    CHECK(named(s, "metal_only").metallic == 0.0f);
    CHECK(named(s, "metal_only").roughness == 1.0f);
    // f0 = min(((ior - 1) / (ior + 1))^2 specularColorFactor, 1) specularFactor.
    const double ninth = (1.0 / 3.0) * (1.0 / 3.0);
    CHECK(named(s, "ior").f0 == Vec3f{float(ninth), float(ninth), float(ninth)});
    CHECK(named(s, "tinted").f0 == Vec3f{float(ninth * 0.5), float(ninth * 0.5 * 0.5), 0.5f});
    check_lambertian(named(s, "no_factors"));
    check_lambertian(named(s, "no_pbr"));
    check_lambertian(named(s, "extensions_only"));
    CHECK(named(s, "no_pbr").two_sided);
}

TEST_CASE("material specular: bad glTF factors are refused naming the file, the material and the key", "[material][scene][gltf][errors]") {
    const std::string dir = temp_dir("material-gltf-bad");
    struct Case {
        const char* material;
        const char* expected;
    };
    for (
        const Case& c :
        {Case{R"({"name": "bad", "pbrMetallicRoughness": {"metallicFactor": 1.5}})",
              "pbrMetallicRoughness.metallicFactor is 1.5, expected a number in [0, 1]"},
         Case{R"({"name": "bad", "pbrMetallicRoughness": {"roughnessFactor": -1}})",
              "pbrMetallicRoughness.roughnessFactor is -1, expected a number in [0, 1]"},
         Case{R"({"name": "bad", "pbrMetallicRoughness": {"roughnessFactor": "x"}})",
              "pbrMetallicRoughness.roughnessFactor is not a number"},
         Case{R"({"name": "bad", "pbrMetallicRoughness": {"metallicFactor": 0}, "extensions": {"KHR_materials_ior": {"ior": 0.5}}})",
              "KHR_materials_ior.ior is 0.5, expected a finite number >= 1"},
         Case{
             R"({"name": "bad", "pbrMetallicRoughness": {"metallicFactor": 0}, "extensions": {"KHR_materials_specular": {"specularFactor": 2}}})",
             "KHR_materials_specular.specularFactor is 2, expected a number in [0, 1]"},
         Case{
             R"({"name": "bad", "pbrMetallicRoughness": {"metallicFactor": 0}, "extensions": {"KHR_materials_specular": {"specularColorFactor": [1, -1, 1]}}})",
             "KHR_materials_specular.specularColorFactor: expected 3 finite numbers >= 0"}}) {
        INFO(c.material);
        CHECK_THROWS_WITH(load_gltf(dir, std::string("[") + c.material + "]", 1),
                          Catch::Contains(dir + "/s.json") && Catch::Contains(dir + "/m.gltf") && Catch::Contains("material 'bad'") &&
                              Catch::Contains(c.expected));
    }
    // An unnamed material is named by its index.
    CHECK_THROWS_WITH(load_gltf(dir, R"([{"name": "ok"}, {"pbrMetallicRoughness": {"metallicFactor": 3}}])", 2),
                      Catch::Contains("m.gltf: materials[1]: pbrMetallicRoughness.metallicFactor is 3"));
}

TEST_CASE("material specular: the glTF export writes the lobe and loads back as it was, Lambertian materials as before",
          "[material][scene][gltf]") {
    const std::string dir = temp_dir("material-gltf-export");
    write_text(dir + "/s.json", R"({"materials": {
        "lambert": {"albedo": [0.5, 0.25, 0.125], "two_sided": true},
        "plastic": {"albedo": 0.5, "roughness": 0.3},
        "rough_metal": {"albedo": [0.9, 0.6, 0.2], "roughness": 1, "metallic": 1},
        "coloured": {"albedo": 0.2, "roughness": 0.05, "metallic": 0.5, "f0": [0.02, 0.3, 1]},
        "black_f0": {"f0": 0}},
      "objects": [
        {"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "lambert"},
        {"type": "quad", "corner": [2, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "plastic"},
        {"type": "quad", "corner": [4, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "rough_metal"},
        {"type": "quad", "corner": [6, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "coloured"},
        {"type": "quad", "corner": [8, 0, 0], "u": [1, 0, 0], "v": [0, 0, -1], "material": "black_f0"}]})");
    const Scene s = load_scene(dir + "/s.json");
    GltfExportStats stats;
    export_scene_gltf(s, dir + "/out.glb", stats);

    // What the file says: the factors, the extras' flag, f0 as KHR_materials_specular's tint.
    tinygltf::Model model;
    std::string err, warn;
    REQUIRE(tinygltf::TinyGLTF().LoadBinaryFromFile(&model, &err, &warn, dir + "/out.glb"));
    REQUIRE(model.materials.size() == s.materials.size());
    CHECK(model.extensionsUsed == std::vector<std::string>{"KHR_materials_specular"});
    for (std::size_t i = 0; i < s.materials.size(); ++i) {
        const Material& m = s.materials[i];
        const tinygltf::Material& g = model.materials[i];
        INFO(m.name);
        CHECK(g.pbrMetallicRoughness.metallicFactor == (m.specular ? double(m.metallic) : 0.0));
        CHECK(g.pbrMetallicRoughness.roughnessFactor == (m.specular ? double(m.roughness) : 1.0));
        CHECK(g.extras.Has("tprobe_specular") == m.specular);
        CHECK(g.extensions.count("KHR_materials_specular") == (m.specular && !(m.f0 == Material{}.f0) ? 1u : 0u));
    }

    // Read back as a scene: every material as it was, bit for bit.
    write_text(dir + "/back.json", R"({"objects": [{"type": "gltf", "file": "out.glb"}]})");
    const Scene back = load_scene(dir + "/back.json");
    for (const Material& m : s.materials) {
        INFO(m.name);
        const Material& b = named(back, m.name);
        CHECK(b.specular == m.specular);
        CHECK(same_bits(b.roughness, m.roughness));
        CHECK(same_bits(b.metallic, m.metallic));
        CHECK(b.f0 == m.f0);
        CHECK(b.albedo == m.albedo);
    }
    check_lambertian(named(back, "lambert"));
    CHECK(named(back, "rough_metal").specular); // both factors 1, which glTF leaves out: the extras keep the lobe
    CHECK(named(back, "black_f0").f0 == Vec3f{0, 0, 0});
}

TEST_CASE("material specular: a glossy material changes the scene hash, Lambertian scenes hash as they always have", "[material][scene]") {
    const std::string dir = temp_dir("material-hash");
    // A scene file without other files: its hash is FNV-1a over its text, as before the lobe.
    const std::string lambert = quad_scene(R"({"albedo": 0.5})");
    CHECK(load_text(dir, lambert).hash == fnv1a(kFnvOffset, lambert));
    const std::string cornell = source_path("scenes/cornell-box/cornell-box.json");
    CHECK(load_scene(cornell).hash == fnv1a(kFnvOffset, read_bytes(cornell)));
    // A glossy one hashes its lobe on top of its text.
    const std::string glossy = quad_scene(R"({"albedo": 0.5, "roughness": 0.5})");
    const std::uint64_t glossy_hash = load_text(dir, glossy).hash;
    CHECK(glossy_hash != fnv1a(kFnvOffset, glossy));
    CHECK(glossy_hash != load_text(dir, quad_scene(R"({"albedo": 0.5, "roughness": 0.75})")).hash);

    // OBJ + MTL: the MTL file is not in the hash, its lobes are. Lambertian: the scene text, then
    // the OBJ's name and bytes, as before.
    const std::string scene_text = R"({"objects": [{"type": "obj", "file": "m.obj"}]})";
    const Scene plain = load_obj(dir, "newmtl a\nKd 0.5 0.5 0.5\nKs 0 0 0\nNs 10\n", {"a"});
    const std::uint64_t before = fnv1a(fnv1a(fnv1a(kFnvOffset, scene_text), "m.obj"), read_bytes(dir + "/m.obj"));
    CHECK(plain.hash == before);
    const Scene shiny = load_obj(dir, "newmtl a\nKd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 10\n", {"a"});
    const Scene rougher = load_obj(dir, "newmtl a\nKd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 20\n", {"a"});
    const Scene metal = load_obj(dir, "newmtl a\nKd 0.5 0.5 0.5\nPm 1\n", {"a"});
    CHECK(shiny.hash != before);
    CHECK(rougher.hash != before);
    CHECK(rougher.hash != shiny.hash);
    CHECK(metal.hash != before);
    CHECK(metal.hash != shiny.hash);
    // The same glossy scene twice hashes the same.
    CHECK(load_obj(dir, "newmtl a\nKd 0.5 0.5 0.5\nKs 0.5 0.5 0.5\nNs 10\n", {"a"}).hash == shiny.hash);
}
