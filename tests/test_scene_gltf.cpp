// The scene as binary glTF (tprobe/scene_gltf.hpp), read back with tinygltf: the triangles, flat
// normals, materials and textures a viewer needs to draw what `tprobe render` sees.
#include "cli_helpers.hpp"
#include "trace/tracer.hpp"

#include <tprobe/error.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/scene_gltf.hpp>
#include <tprobe/version.hpp>

#include <catch2/catch.hpp>
#include <stb/stb_image_write.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

using namespace tprobe;
using namespace tprobe_test;

namespace {

tinygltf::Model read_glb(const std::string& path) {
    tinygltf::Model model;
    std::string err, warn;
    const bool ok = tinygltf::TinyGLTF().LoadBinaryFromFile(&model, &err, &warn, path);
    INFO(path << ": " << err << warn);
    REQUIRE(ok);
    return model;
}

// An accessor's floats (tightly packed, as the exporter writes them).
const float* floats(const tinygltf::Model& m, int accessor, int components, std::size_t count) {
    const tinygltf::Accessor& a = m.accessors.at(std::size_t(accessor));
    const tinygltf::BufferView& v = m.bufferViews.at(std::size_t(a.bufferView));
    REQUIRE(a.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT);
    REQUIRE(a.count == count);
    REQUIRE((v.byteStride == 0 || v.byteStride == std::size_t(4 * components)));
    REQUIRE(v.byteOffset + a.byteOffset + 4 * std::size_t(components) * count <= m.buffers.at(std::size_t(v.buffer)).data.size());
    return reinterpret_cast<const float*>(m.buffers[std::size_t(v.buffer)].data.data() + v.byteOffset + a.byteOffset);
}

bool same_bits(const float* a, const float* b, std::size_t n) {
    return std::memcmp(a, b, n * sizeof(float)) == 0;
}

Vec3f rgb_extra(const tinygltf::Value& extras, const char* key) {
    const tinygltf::Value& v = extras.Get(key);
    REQUIRE(v.IsArray());
    REQUIRE(v.ArrayLen() == 3);
    return {float(v.Get(0).GetNumberAsDouble()), float(v.Get(1).GetNumberAsDouble()), float(v.Get(2).GetNumberAsDouble())};
}

// One primitive against the scene triangles `tris` (in scene order) of its material.
void check_primitive(const tinygltf::Model& m, const tinygltf::Primitive& p, const Scene& s, const Tracer& tracer,
                     const std::vector<std::uint32_t>& tris) {
    const std::size_t n = 3 * tris.size();
    const bool textured = s.materials[std::size_t(p.material)].albedo_texture >= 0;
    CHECK(p.indices == -1);
    CHECK((p.mode == TINYGLTF_MODE_TRIANGLES || p.mode == -1));
    REQUIRE(p.attributes.count("POSITION") == 1);
    REQUIRE(p.attributes.count("NORMAL") == 1);
    REQUIRE(p.attributes.count("TEXCOORD_0") == (textured ? 1u : 0u));
    const float* pos = floats(m, p.attributes.at("POSITION"), 3, n);
    const float* nrm = floats(m, p.attributes.at("NORMAL"), 3, n);
    const float* uv = textured ? floats(m, p.attributes.at("TEXCOORD_0"), 2, n) : nullptr;
    std::size_t wrong_pos = 0, wrong_normal = 0, wrong_uv = 0;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (std::size_t k = 0; k < tris.size(); ++k) {
        const Vec3f& ng = tracer.normal(tris[k]);
        for (std::size_t j = 0; j < 3; ++j) {
            const std::size_t vi = s.indices[3 * tris[k] + j], e = 3 * k + j;
            const Vec3f& sp = s.positions[vi];
            wrong_pos += !same_bits(pos + 3 * e, &sp.x, 3);
            wrong_normal += !same_bits(nrm + 3 * e, &ng.x, 3);
            if (uv) wrong_uv += !same_bits(uv + 2 * e, &s.uvs[2 * vi], 2);
            for (int c = 0; c < 3; ++c)
                lo[c] = std::min(lo[c], double(sp[c])), hi[c] = std::max(hi[c], double(sp[c]));
        }
    }
    CHECK(wrong_pos == 0);
    CHECK(wrong_normal == 0);
    CHECK(wrong_uv == 0);
    const tinygltf::Accessor& a = m.accessors[std::size_t(p.attributes.at("POSITION"))];
    CHECK(a.minValues == std::vector<double>(lo, lo + 3));
    CHECK(a.maxValues == std::vector<double>(hi, hi + 3));
}

void check_material(const tinygltf::Material& g, const Material& m) {
    INFO("material " << m.name);
    const auto& pbr = g.pbrMetallicRoughness;
    CHECK(pbr.baseColorFactor == std::vector<double>{m.albedo.x, m.albedo.y, m.albedo.z, 1.0});
    CHECK(pbr.metallicFactor == 0);
    CHECK(pbr.roughnessFactor == 1);
    CHECK((pbr.baseColorTexture.index >= 0) == (m.albedo_texture >= 0));
    CHECK(g.doubleSided);
    for (int c = 0; c < 3; ++c)
        CHECK(g.emissiveFactor[std::size_t(c)] == std::min(1.0, double(m.emission[c])));
    CHECK(rgb_extra(g.extras, "tprobe_albedo") == m.albedo);
    CHECK(rgb_extra(g.extras, "tprobe_emission") == m.emission);
    CHECK(g.extras.Get("tprobe_two_sided").Get<bool>() == m.two_sided);
    CHECK(g.extras.Get("tprobe_name").Get<std::string>() == m.name);
}

// Exports `s`, reads it back and checks every triangle, normal and material against the scene and
// its tracer; returns the model read back.
tinygltf::Model check_round_trip(const Scene& s, const std::string& path) {
    GltfExportStats stats;
    export_scene_gltf(s, path, stats);
    const tinygltf::Model m = read_glb(path);
    CHECK(stats.triangles == s.triangle_count());
    CHECK(stats.bytes == std::filesystem::file_size(path));
    CHECK(m.asset.version == "2.0");
    CHECK(m.asset.generator == std::string("tprobe ") + tool_version());
    REQUIRE(m.nodes.size() == 1);
    REQUIRE(m.meshes.size() == 1);
    CHECK(m.nodes[0].mesh == 0);

    std::vector<std::vector<std::uint32_t>> by_material(s.materials.size());
    for (std::size_t t = 0; t < s.triangle_count(); ++t)
        by_material[s.tri_material[t]].push_back(std::uint32_t(t));
    const Tracer tracer(s);
    const auto& prims = m.meshes[0].primitives;
    CHECK(stats.primitives == prims.size());
    std::size_t next = 0, triangles = 0;
    for (std::size_t mat = 0; mat < s.materials.size(); ++mat) {
        if (by_material[mat].empty()) continue;
        INFO("material " << mat << " " << s.materials[mat].name);
        REQUIRE(next < prims.size());
        REQUIRE(prims[next].material == int(mat));
        check_primitive(m, prims[next++], s, tracer, by_material[mat]);
        triangles += by_material[mat].size();
    }
    CHECK(next == prims.size());
    CHECK(triangles == s.triangle_count());
    REQUIRE(m.materials.size() == s.materials.size());
    for (std::size_t mat = 0; mat < s.materials.size(); ++mat)
        check_material(m.materials[mat], s.materials[mat]);
    return m;
}

float srgb_to_linear(float c) { // load_image's PNG decoding
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// glTF's texture lookup: uv (0, 0) at the image's top-left corner, texel centres at
// ((x + 0.5) / w, (y + 0.5) / h), bilinear between them in linear colour, repeat wrapping.
Vec3f sample_gltf(const tinygltf::Image& img, float u, float v) {
    auto texel = [&](long x, long y) {
        x = ((x % img.width) + img.width) % img.width, y = ((y % img.height) + img.height) % img.height;
        const unsigned char* p = &img.image[std::size_t((y * img.width + x) * img.component)];
        return Vec3f{srgb_to_linear(p[0] / 255.0f), srgb_to_linear(p[1] / 255.0f), srgb_to_linear(p[2] / 255.0f)};
    };
    const float fx = u * float(img.width) - 0.5f, fy = v * float(img.height) - 0.5f;
    const long x = long(std::floor(fx)), y = long(std::floor(fy));
    const float tx = fx - std::floor(fx), ty = fy - std::floor(fy);
    return (texel(x, y) * (1 - tx) + texel(x + 1, y) * tx) * (1 - ty) + (texel(x, y + 1) * (1 - tx) + texel(x + 1, y + 1) * tx) * ty;
}

} // namespace

TEST_CASE("glTF export: the shipped scenes round-trip bit for bit with the tracer's normals", "[gltf]") {
    const std::string dir = temp_dir("scene-gltf");
    for (const char* name : {"cornell-box/cornell-box.json", "two-rooms/two-rooms.json"}) {
        INFO(name);
        const Scene s = load_scene(source_path("scenes/") + name);
        REQUIRE(s.triangle_count() > 0);
        const tinygltf::Model m = check_round_trip(s, dir + "/out.glb");
        CHECK(m.images.empty());
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("glTF export: an sRGB PNG texture round-trips its texels and uvs sample them as Image::sample_bilinear", "[gltf]") {
    const std::string dir = temp_dir("scene-gltf-tex");
    // A 4 x 2 texture of distinct 8-bit sRGB values, loaded as the scene loader loads it.
    const int w = 4, h = 2;
    unsigned char codes[w * h * 3];
    for (int i = 0; i < w * h * 3; ++i)
        codes[i] = (unsigned char)(17 + 29 * i);
    REQUIRE(stbi_write_png((dir + "/t.png").c_str(), w, h, 3, codes, w * 3));
    Scene s;
    s.textures.push_back(load_image(dir + "/t.png"));
    s.materials.resize(3);
    s.materials[0].name = "textured";
    s.materials[0].albedo = {1, 0.5f, 0.25f};
    s.materials[0].albedo_texture = 0;
    s.materials[1].name = "unused"; // no triangles: a material, no primitive
    s.materials[2].name = "lamp";
    s.materials[2].emission = {3, 0.5f, 0};
    s.materials[2].two_sided = true;
    // One triangle facing +y with uvs past 1 (repeat wrapping), one lamp triangle facing -y.
    s.positions = {{0, 0, 0}, {1, 0, 0}, {0, 0, -1}, {0, 1, 0}, {0, 1, -1}, {1, 1, 0}};
    s.uvs = {0, 0, 2, 0, 0, 2, 0, 0, 0, 0, 0, 0};
    s.indices = {0, 1, 2, 3, 4, 5};
    s.tri_material = {0, 2};
    const tinygltf::Model m = check_round_trip(s, dir + "/tex.glb");
    CHECK(m.meshes[0].primitives.size() == 2);

    REQUIRE(m.images.size() == 1);
    const tinygltf::Image& img = m.images[0];
    CHECK(img.mimeType == "image/png");
    REQUIRE(img.bufferView >= 0);
    const tinygltf::BufferView& view = m.bufferViews[std::size_t(img.bufferView)];
    CHECK(std::memcmp(m.buffers[0].data.data() + view.byteOffset, "\x89PNG\r\n\x1a\n", 8) == 0);
    REQUIRE(img.width == w);
    REQUIRE(img.height == h);
    REQUIRE(img.component >= 3);
    REQUIRE(img.bits == 8);
    for (int i = 0; i < w * h; ++i)
        for (int c = 0; c < 3; ++c)
            CHECK(int(img.image[std::size_t(i * img.component + c)]) == int(codes[3 * i + c]));
    REQUIRE(m.textures.size() == 1);
    CHECK(m.materials[0].pbrMetallicRoughness.baseColorTexture.index == 0);
    CHECK(m.materials[0].pbrMetallicRoughness.baseColorTexture.texCoord == 0);
    const tinygltf::Sampler& sampler = m.samplers.at(std::size_t(m.textures[0].sampler));
    CHECK(sampler.wrapS == TINYGLTF_TEXTURE_WRAP_REPEAT);
    CHECK(sampler.wrapT == TINYGLTF_TEXTURE_WRAP_REPEAT);
    CHECK(sampler.magFilter == TINYGLTF_TEXTURE_FILTER_LINEAR);
    CHECK(sampler.minFilter == TINYGLTF_TEXTURE_FILTER_LINEAR);

    // Points of the textured triangle, uvs interpolated from the exported vertices as a
    // rasteriser does: at every texel centre (and one repeat further in u where it fits) the glTF
    // lookup gives that texel exactly, and between centres what the renderer's lookup gives.
    const Image& tex = s.textures[0];
    const tinygltf::Primitive& p = m.meshes[0].primitives[0];
    const float* uv = floats(m, p.attributes.at("TEXCOORD_0"), 2, 3);
    auto at = [&](float b1, float b2, float& u, float& v) {
        u = uv[0] * (1 - b1 - b2) + uv[2] * b1 + uv[4] * b2;
        v = uv[1] * (1 - b1 - b2) + uv[3] * b1 + uv[5] * b2;
    };
    int centres = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < 2 * w; ++x) {
            const float cu = (float(x) + 0.5f) / w, cv = (float(y) + 0.5f) / h; // exact in binary
            if (cu + cv > 2) continue;                                          // outside the triangle
            float u, v;
            at(cu / 2, cv / 2, u, v);
            REQUIRE(u == cu);
            REQUIRE(v == cv);
            CHECK(sample_gltf(img, u, v) == tex.at(x % w, y));
            CHECK(tex.sample_bilinear(u, v) == tex.at(x % w, y));
            ++centres;
        }
    CHECK(centres > w * h);
    for (const auto& [b1, b2] : std::vector<std::pair<float, float>>{{0.1f, 0.2f}, {0.37f, 0.05f}, {0.6f, 0.3f}, {0.02f, 0.9f}}) {
        float u, v;
        at(b1, b2, u, v);
        const Vec3f g = sample_gltf(img, u, v), r = tex.sample_bilinear(u, v);
        for (int c = 0; c < 3; ++c)
            CHECK(g[c] == Approx(r[c]).margin(1e-6));
    }
    std::filesystem::remove_all(dir);
}

TEST_CASE("glTF export: a failure throws naming the path and leaves no file", "[gltf]") {
    const std::string dir = temp_dir("scene-gltf-bad");
    const Scene s = load_scene(source_path("scenes/cornell-box/cornell-box.json"));
    GltfExportStats stats;
    const std::string missing = dir + "/no-such-folder/out.glb";
    CHECK_THROWS_AS(export_scene_gltf(s, missing, stats), Error);
    CHECK_THROWS_WITH(export_scene_gltf(s, missing, stats), Catch::Contains(missing));
    CHECK(!std::filesystem::exists(dir + "/no-such-folder"));
    CHECK(std::filesystem::is_empty(dir));

    // A scene the export refuses (a zero-area triangle has no normal) leaves the file that was
    // there as it was, and no temporary beside it.
    const std::string path = dir + "/kept.glb";
    write_text(path, "before");
    Scene flat = s;
    flat.positions[flat.indices[1]] = flat.positions[flat.indices[0]];
    flat.positions[flat.indices[2]] = flat.positions[flat.indices[0]];
    CHECK_THROWS_WITH(export_scene_gltf(flat, path, stats), Catch::Contains(path) && Catch::Contains("zero area"));
    CHECK(read_bytes(path) == "before");
    Scene latin1 = s; // a name from an MTL file need not be UTF-8, which JSON requires
    latin1.materials[0].name = "caf\xe9";
    CHECK_THROWS_WITH(export_scene_gltf(latin1, path, stats), Catch::Contains(path));
    CHECK(read_bytes(path) == "before");
    CHECK(std::distance(std::filesystem::directory_iterator(dir), std::filesystem::directory_iterator()) == 1);
    std::filesystem::remove_all(dir);
}
