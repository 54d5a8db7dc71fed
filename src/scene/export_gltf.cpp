// The scene as binary glTF 2.0 (tprobe/scene_gltf.hpp): non-indexed triangles grouped by
// material, each carrying the tracer's flat normal, and the albedo textures as embedded PNGs.
#include "tprobe/scene_gltf.hpp"

#include "io/output_file.hpp"
#include "tprobe/error.hpp"
#include "tprobe/version.hpp"

#include <stb/stb_image_write.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>

namespace tprobe {

namespace {

// The tracer's normal (src/trace/tracer.cpp): the cross product in double, rounded once to float.
Vec3f geometric_normal(const Scene& s, std::size_t t) {
    const Vec3d a(s.positions[s.indices[3 * t]]), b(s.positions[s.indices[3 * t + 1]]), c(s.positions[s.indices[3 * t + 2]]);
    return Vec3f(normalize(cross(b - a, c - a)));
}

// save_image's .png encoding: clamped, sRGB, rounded to 8 bits.
unsigned char srgb8(float c) {
    c = std::clamp(c, 0.0f, 1.0f);
    const float s = c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
    return (unsigned char)std::lround(255.0f * s);
}

// A hand-built scene may break what load_scene guarantees; refuse it instead of reading past an end.
void check_scene(const Scene& s, const std::string& path) {
    auto fail = [&](const std::string& why) { throw Error(path + ": cannot export the scene as glTF: " + why); };
    if (s.indices.size() % 3 || s.tri_material.size() != s.triangle_count())
        fail("indices and tri_material disagree on the triangle count");
    for (const std::uint32_t i : s.indices)
        if (i >= s.positions.size()) fail("vertex index " + std::to_string(i) + " beyond the positions");
    for (const std::uint32_t m : s.tri_material)
        if (m >= s.materials.size()) fail("material index " + std::to_string(m) + " beyond the materials");
    for (const Material& m : s.materials) {
        if (m.albedo_texture < 0) continue;
        if (std::size_t(m.albedo_texture) >= s.textures.size()) fail("material '" + m.name + "' names a missing texture");
        const Image& img = s.textures[std::size_t(m.albedo_texture)];
        if (img.width <= 0 || img.height <= 0 || img.pixels.size() != std::size_t(img.width) * std::size_t(img.height))
            fail("material '" + m.name + "' has an empty or malformed texture");
        if (s.uvs.size() != 2 * s.positions.size()) fail("textured materials but not 2 uvs per vertex");
    }
}

// Appends bytes to the one buffer (4-byte aligned, as accessors need) as a new bufferView.
int add_view(tinygltf::Model& model, const void* data, std::size_t n, int target) {
    std::vector<unsigned char>& buf = model.buffers[0].data;
    buf.resize((buf.size() + 3) & ~std::size_t(3), 0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = buf.size();
    v.byteLength = n;
    v.target = target;
    buf.insert(buf.end(), static_cast<const unsigned char*>(data), static_cast<const unsigned char*>(data) + n);
    model.bufferViews.push_back(v);
    return int(model.bufferViews.size()) - 1;
}

int add_float_accessor(tinygltf::Model& model, const std::vector<float>& values, int type, int components) {
    tinygltf::Accessor a;
    a.bufferView = add_view(model, values.data(), values.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = type;
    a.count = values.size() / std::size_t(components);
    model.accessors.push_back(a);
    return int(model.accessors.size()) - 1;
}

// One primitive of the triangles `tris` (all of material `mat`), three vertices each.
tinygltf::Primitive make_primitive(tinygltf::Model& model, const Scene& s, int mat, const std::uint32_t* tris, std::size_t n,
                                   const std::string& path) {
    const bool textured = s.materials[std::size_t(mat)].albedo_texture >= 0;
    std::vector<float> pos, nrm, uv;
    pos.reserve(9 * n), nrm.reserve(9 * n), uv.reserve(textured ? 6 * n : 0);
    std::vector<double> lo(3, std::numeric_limits<double>::infinity()), hi(3, -std::numeric_limits<double>::infinity());
    for (std::size_t k = 0; k < n; ++k) {
        const std::uint32_t t = tris[k];
        const Vec3f ng = geometric_normal(s, t);
        if (!isfinite(ng) || !(dot(ng, ng) > 0))
            throw Error(path + ": triangle " + std::to_string(t) + " has zero area or a non-finite vertex (no normal)");
        for (int j = 0; j < 3; ++j) {
            const std::uint32_t v = s.indices[3 * std::size_t(t) + std::size_t(j)];
            for (int c = 0; c < 3; ++c) {
                pos.push_back(s.positions[v][c]);
                nrm.push_back(ng[c]);
                lo[std::size_t(c)] = std::min(lo[std::size_t(c)], double(s.positions[v][c]));
                hi[std::size_t(c)] = std::max(hi[std::size_t(c)], double(s.positions[v][c]));
            }
            if (textured) uv.insert(uv.end(), {s.uvs[2 * std::size_t(v)], s.uvs[2 * std::size_t(v) + 1]});
        }
    }
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.material = mat;
    prim.attributes["POSITION"] = add_float_accessor(model, pos, TINYGLTF_TYPE_VEC3, 3);
    model.accessors.back().minValues = lo, model.accessors.back().maxValues = hi;
    prim.attributes["NORMAL"] = add_float_accessor(model, nrm, TINYGLTF_TYPE_VEC3, 3);
    if (textured) prim.attributes["TEXCOORD_0"] = add_float_accessor(model, uv, TINYGLTF_TYPE_VEC2, 2);
    return prim;
}

// A scene texture as an embedded PNG and a glTF texture with the one sampler; returns its index.
int add_texture(tinygltf::Model& model, const Image& img, const std::string& path) {
    std::vector<unsigned char> px(img.pixels.size() * 3);
    for (std::size_t i = 0; i < img.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c)
            px[3 * i + std::size_t(c)] = srgb8(img.pixels[i][c]);
    std::vector<unsigned char> png;
    auto append = [](void* ctx, void* data, int n) {
        auto* out = static_cast<std::vector<unsigned char>*>(ctx);
        out->insert(out->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + n);
    };
    if (!stbi_write_png_to_func(append, &png, img.width, img.height, 3, px.data(), img.width * 3))
        throw Error(path + ": cannot encode a " + std::to_string(img.width) + " x " + std::to_string(img.height) + " texture as PNG");
    tinygltf::Image image;
    image.mimeType = "image/png";
    image.bufferView = add_view(model, png.data(), png.size(), 0);
    model.images.push_back(image);
    if (model.samplers.empty()) {
        tinygltf::Sampler sampler; // Image::sample_bilinear: bilinear, repeat, no mipmaps
        sampler.magFilter = sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
        sampler.wrapS = sampler.wrapT = TINYGLTF_TEXTURE_WRAP_REPEAT;
        model.samplers.push_back(sampler);
    }
    tinygltf::Texture tex;
    tex.source = int(model.images.size()) - 1;
    tex.sampler = 0;
    model.textures.push_back(tex);
    return int(model.textures.size()) - 1;
}

tinygltf::Value rgb_value(const Vec3f& v) {
    return tinygltf::Value(
        tinygltf::Value::Array{tinygltf::Value(double(v.x)), tinygltf::Value(double(v.y)), tinygltf::Value(double(v.z))});
}

// A material's f0 as KHR_materials_specular's specularColorFactor: the tint of the IOR 1.5
// dielectric's ((1.5 - 1) / (1.5 + 1))^2 = 0.04, computed as the loader (mesh_io.cpp) computes
// it so that the float f0 reads back bit for bit.
tinygltf::Value specular_extension(const Vec3f& f0) {
    const double r = (1.5 - 1) / (1.5 + 1), base = r * r;
    return tinygltf::Value(tinygltf::Value::Object{
        {"specularColorFactor",
         tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(double(f0.x) / base), tinygltf::Value(double(f0.y) / base),
                                                tinygltf::Value(double(f0.z) / base)})}});
}

tinygltf::Material make_material(const Material& m, int texture) {
    tinygltf::Material g;
    g.name = m.name;
    g.pbrMetallicRoughness.baseColorFactor = {m.albedo.x, m.albedo.y, m.albedo.z, 1.0};
    g.pbrMetallicRoughness.metallicFactor = m.specular ? double(m.metallic) : 0.0;
    g.pbrMetallicRoughness.roughnessFactor = m.specular ? double(m.roughness) : 1.0;
    g.pbrMetallicRoughness.baseColorTexture.index = texture;
    g.doubleSided = true; // one-sided surfaces are the viewer's to blacken: it needs their back faces drawn
    g.emissiveFactor = {std::clamp(double(m.emission.x), 0.0, 1.0), std::clamp(double(m.emission.y), 0.0, 1.0),
                        std::clamp(double(m.emission.z), 0.0, 1.0)};
    tinygltf::Value::Object extras{{"tprobe_albedo", rgb_value(m.albedo)},
                                   {"tprobe_emission", rgb_value(m.emission)},
                                   {"tprobe_two_sided", tinygltf::Value(m.two_sided)},
                                   {"tprobe_name", tinygltf::Value(m.name)}};
    if (m.specular) { // Lambertian materials write what they always have
        extras["tprobe_specular"] = tinygltf::Value(true);
        if (!(m.f0 == Material{}.f0)) g.extensions["KHR_materials_specular"] = specular_extension(m.f0);
    }
    g.extras = tinygltf::Value(std::move(extras));
    return g;
}

tinygltf::Model make_model(const Scene& s, const std::string& path, GltfExportStats& stats) {
    tinygltf::Model model;
    model.asset.version = "2.0";
    model.asset.generator = std::string("tprobe ") + tool_version();
    model.buffers.resize(1);

    std::vector<int> texture_of(s.textures.size(), -1); // scene texture -> glTF texture, each embedded once
    for (const Material& m : s.materials) {
        int tex = -1;
        if (m.albedo_texture >= 0) {
            int& t = texture_of[std::size_t(m.albedo_texture)];
            if (t < 0) t = add_texture(model, s.textures[std::size_t(m.albedo_texture)], path);
            tex = t;
        }
        model.materials.push_back(make_material(m, tex));
        if (model.materials.back().extensions.count("KHR_materials_specular") && model.extensionsUsed.empty())
            model.extensionsUsed.push_back("KHR_materials_specular");
    }
    stats.textures = model.textures.size();

    // Triangles by material, in scene order within one: a counting sort, linear in their number.
    std::vector<std::size_t> start(s.materials.size() + 1, 0);
    for (const std::uint32_t m : s.tri_material)
        ++start[m + 1];
    for (std::size_t m = 0; m < s.materials.size(); ++m)
        start[m + 1] += start[m];
    std::vector<std::uint32_t> order(s.triangle_count());
    std::vector<std::size_t> next(start.begin(), start.end() - 1);
    for (std::size_t t = 0; t < s.triangle_count(); ++t)
        order[next[s.tri_material[t]]++] = std::uint32_t(t);

    tinygltf::Mesh mesh;
    for (std::size_t m = 0; m < s.materials.size(); ++m)
        if (start[m + 1] > start[m])
            mesh.primitives.push_back(make_primitive(model, s, int(m), order.data() + start[m], start[m + 1] - start[m], path));
    tinygltf::Node node;
    if (!mesh.primitives.empty()) { // glTF requires a mesh to have a primitive
        model.meshes.push_back(mesh);
        node.mesh = 0;
    }
    model.nodes.push_back(node);
    model.scenes.push_back(tinygltf::Scene{});
    model.scenes[0].nodes = {0};
    model.defaultScene = 0;
    stats.triangles = s.triangle_count();
    stats.primitives = mesh.primitives.size();
    return model;
}

} // namespace

void export_scene_gltf(const Scene& scene, const std::string& path, GltfExportStats& stats) {
    stats = {};
    check_scene(scene, path);
    // .glb chunk lengths are 32-bit; refused before the buffers are built.
    const std::uint64_t vertex_bytes = std::uint64_t(scene.triangle_count()) * 3 * (3 + 3 + 2) * sizeof(float);
    if (vertex_bytes > 0xF0000000u)
        throw Error(path + ": " + std::to_string(scene.triangle_count()) + " triangles are beyond what one .glb holds (4 GiB)");
    const tinygltf::Model model = make_model(scene, path, stats);
    if (model.buffers[0].data.size() > 0xF0000000u)
        throw Error(path + ": the scene's vertices and textures are beyond what one .glb holds (4 GiB)");

    OutputFile out(path);
    std::ostream os(&out.stream_buffer());
    bool written = false;
    try {
        written = tinygltf::TinyGLTF().WriteGltfSceneToStream(&model, os, false, true);
    } catch (const std::exception& e) { // the JSON writer refuses e.g. a material name that is not UTF-8
        throw Error(path + ": cannot encode the glTF: " + e.what());
    }
    os.flush();
    out.check_stream();
    if (!written) throw Error(path + ": tinygltf could not write the glTF");
    out.commit();
    stats.bytes = out.size();
}

} // namespace tprobe
