// Mesh files: Wavefront OBJ (+MTL) through tinyobjloader, glTF 2.0 through tinygltf.
#include "scene/scene_build.hpp"

#include "io/input_file.hpp"
#include "tprobe/error.hpp"

#include <tiny_gltf.h>
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

namespace tprobe {

namespace {

std::string dir_of(const std::string& path) {
    const auto s = path.find_last_of('/');
    return s == std::string::npos ? std::string("./") : path.substr(0, s + 1);
}

int add_texture(Scene& scene, const std::string& path, std::vector<std::string>& files_read, std::map<std::string, int>& cache) {
    auto it = cache.find(path);
    if (it != cache.end()) return it->second;
    scene.textures.push_back(load_image(path));
    files_read.push_back(path);
    const int id = int(scene.textures.size()) - 1;
    cache[path] = id;
    return id;
}

} // namespace

// tinyobjloader reads "nan", "inf" and garbage coordinates as 0 without a word, so vertex lines
// are checked first: every "v" line needs three finite numbers (an optional fourth, w or colour,
// is allowed), and the error names the line. Returns the MTL files the mtllib lines name that
// exist.
std::vector<std::string> check_obj_vertices(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(path + ": cannot open OBJ file");
    std::vector<std::string> mtls;
    std::string line;
    for (std::size_t n = 1; std::getline(in, line); ++n) {
        if (line.compare(0, 7, "mtllib ") == 0) { // tinyobjloader opens these itself: no devices or pipes
            std::istringstream names(line.substr(7));
            for (std::string name; names >> name;) {
                const std::string mtl = dir_of(path) + name;
                std::error_code ec;
                if (std::filesystem::exists(mtl, ec)) {
                    require_regular_file(mtl, "MTL file (named on line " + std::to_string(n) + " of " + path + ")");
                    mtls.push_back(mtl);
                }
            }
            continue;
        }
        if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
        const char* c = line.c_str() + 2;
        for (int k = 0; k < 3; ++k) {
            while (*c == ' ' || *c == '\t')
                ++c;
            char* end = nullptr;
            const double v = std::strtod(c, &end);
            const bool ok = end != c && (*end == ' ' || *end == '\t' || *end == '\r' || *end == 0) && std::isfinite(v);
            if (!ok) {
                std::string tok(c, std::size_t(std::strcspn(c, " \t\r")));
                throw Error(path + ":" + std::to_string(n) + ": vertex coordinate " + std::to_string(k + 1) + " is '" + tok +
                            "', expected a finite number");
            }
            c = end;
        }
    }
    return mtls;
}

namespace {

// What an MTL file writes for one of the keys that give a material its specular lobe.
struct MtlKey {
    bool written = false;
    std::string bad; // where the value is not the finite numbers the key takes: "file line n: 'text'"
};
struct MtlSpecularKeys {
    MtlKey pr, pm, ks, ns;
};

bool mtl_blank(char c) { // tinyobjloader's IS_SPACE
    return c == ' ' || c == '\t';
}

// Whether `text` starts with `count` finite numbers, each followed by a blank or the end.
bool finite_numbers(const char* text, int count) {
    for (int k = 0; k < count; ++k) {
        while (mtl_blank(*text))
            ++text;
        char* end = nullptr;
        const double v = std::strtod(text, &end);
        if (end == text || !(mtl_blank(*end) || *end == 0) || !std::isfinite(v)) return false;
        text = end;
    }
    return true;
}

// tinyobjloader reads an absent Pr or Pm as 0, and a value that is not a number as 0 too: which
// materials write the specular keys, and whether as numbers, is read from the MTL text itself, by
// material name, line by line as tinyobjloader reads it (lines end at \n, \r\n or \r; blanks
// before and after are dropped; a key is its first two characters and a blank; a material's name
// is what follows "newmtl" and one blank).
void scan_mtl_specular_keys(const std::string& mtl, std::map<std::string, MtlSpecularKeys>& keys) {
    std::ifstream in(mtl, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    const std::string all = text.str();
    MtlSpecularKeys* current = nullptr;
    std::size_t line_no = 0;
    for (std::size_t at = 0; at < all.size();) {
        std::size_t end = at;
        while (end < all.size() && all[end] != '\n' && all[end] != '\r')
            ++end;
        std::string line = all.substr(at, end - at);
        at = end + (end < all.size() && all[end] == '\r' && end + 1 < all.size() && all[end + 1] == '\n' ? 2 : 1);
        ++line_no;
        while (!line.empty() && mtl_blank(line.back()))
            line.pop_back();
        const char* t = line.c_str();
        while (mtl_blank(*t))
            ++t;
        if (std::strncmp(t, "newmtl", 6) == 0 && mtl_blank(t[6])) {
            current = &keys[std::string(t + 7)];
            continue;
        }
        if (!current || t[0] == 0 || t[1] == 0 || !mtl_blank(t[2])) continue;
        MtlKey* key = nullptr;
        int numbers = 1;
        if (t[0] == 'P' && t[1] == 'r')
            key = &current->pr;
        else if (t[0] == 'P' && t[1] == 'm')
            key = &current->pm;
        else if (t[0] == 'K' && t[1] == 's')
            key = &current->ks, numbers = 3;
        else if (t[0] == 'N' && t[1] == 's')
            key = &current->ns;
        if (!key) continue;
        key->written = true;
        if (key->bad.empty() && !finite_numbers(t + 3, numbers))
            key->bad = mtl + " line " + std::to_string(line_no) + ": '" + line.substr(std::size_t(t - line.c_str())) + "'";
    }
}

std::string number_text(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
}

// The specular lobe of an MTL material (docs/scene-format.md): Pr (roughness) and Pm (metallic),
// the PBR extension's keys, add it when written; so does a non-zero Ks, the Phong model's specular
// colour, which gives f0 and, without Pr, the roughness of its Blinn-Phong exponent Ns. Ks 0 0 0
// (or none) with neither Pr nor Pm leaves the material Lambertian.
void set_mtl_specular(Material& m, const tinyobj::material_t& mt, const MtlSpecularKeys& keys, const std::string& path) {
    const std::string what = path + ": material '" + m.name + "': ";
    auto check_text = [&](const MtlKey& k, const char* key, const char* expected) {
        if (!k.bad.empty()) throw Error(what + key + " is " + k.bad + ", expected " + expected);
    };
    auto unit = [&](double v, const char* key) {
        if (!(v >= 0 && v <= 1)) throw Error(what + key + " is " + number_text(v) + ", expected a number in [0, 1]");
        return float(v);
    };
    const bool pr = keys.pr.written || mt.roughness != 0, pm = keys.pm.written || mt.metallic != 0;
    const bool ks = mt.specular[0] != 0 || mt.specular[1] != 0 || mt.specular[2] != 0;
    if (!pr && !pm && !ks) return;
    m.specular = true;
    if (pr) {
        check_text(keys.pr, "Pr (roughness)", "a number in [0, 1]");
        m.roughness = unit(mt.roughness, "Pr (roughness)");
    }
    if (pm) {
        check_text(keys.pm, "Pm (metallic)", "a number in [0, 1]");
        m.metallic = unit(mt.metallic, "Pm (metallic)");
    }
    if (ks) {
        check_text(keys.ks, "Ks", "3 numbers r g b in [0, 1]");
        for (int c = 0; c < 3; ++c)
            if (!(mt.specular[c] >= 0 && mt.specular[c] <= 1))
                throw Error(what + "Ks is " + number_text(mt.specular[0]) + " " + number_text(mt.specular[1]) + " " +
                            number_text(mt.specular[2]) + ", expected 3 numbers r g b in [0, 1]");
        m.f0 = {mt.specular[0], mt.specular[1], mt.specular[2]};
        if (!pr) {
            // Walter et al. 2007 (and Karis 2013): the Blinn-Phong lobe of exponent Ns matches the
            // GGX lobe of alpha^2 = 2 / (Ns + 2); roughness = sqrt(alpha) = (2 / (Ns + 2))^(1/4).
            check_text(keys.ns, "Ns", "a number >= 0");
            const double ns = mt.shininess;
            if (!(ns >= 0 && std::isfinite(ns))) throw Error(what + "Ns is " + number_text(ns) + ", expected a number >= 0");
            m.roughness = float(std::sqrt(std::sqrt(2.0 / (ns + 2.0))));
        }
    }
}

} // namespace

void append_obj(GeometryBuilder& g, const std::string& path, const Mat4& xf, int material_override, std::vector<std::string>& files_read) {
    tinyobj::ObjReaderConfig cfg;
    cfg.triangulate = true;
    cfg.mtl_search_path = dir_of(path);
    require_regular_file(path, "OBJ file");
    const std::vector<std::string> mtls = check_obj_vertices(path);
    tinyobj::ObjReader reader;
    if (!reader.ParseFromFile(path, cfg)) {
        const std::string err = reader.Error();
        throw Error(path + ": cannot read OBJ: " + (err.empty() ? "unknown error" : err));
    }
    // A material library the file names but that is not there would leave every face grey: refused.
    const std::string& warning = reader.Warning();
    const auto missing = warning.find("Material file [");
    if (missing != std::string::npos && warning.find("not found", missing) != std::string::npos) {
        const auto open = warning.find('[', missing) + 1, close = warning.find(']', open);
        std::string name = warning.substr(open, close == std::string::npos ? std::string::npos : close - open);
        while (!name.empty() && name.front() == ' ')
            name.erase(name.begin());
        while (!name.empty() && name.back() == ' ')
            name.pop_back();
        throw Error(path + ": mtllib '" + name + "': no such file beside the OBJ (" + dir_of(path) +
                    "); give the file or remove the mtllib line");
    }
    files_read.push_back(path);
    const auto& attrib = reader.GetAttrib();
    const auto& shapes = reader.GetShapes();
    const auto& mats = reader.GetMaterials();
    Scene& scene = g.scene;
    std::map<std::string, int> tex_cache;
    std::vector<std::uint32_t> mat_ids(mats.size());
    if (material_override < 0) {
        std::map<std::string, MtlSpecularKeys> specular_keys;
        for (const std::string& mtl : mtls)
            scan_mtl_specular_keys(mtl, specular_keys);
        for (size_t i = 0; i < mats.size(); ++i) {
            Material m;
            m.name = mats[i].name;
            m.albedo = {mats[i].diffuse[0], mats[i].diffuse[1], mats[i].diffuse[2]};
            m.emission = {mats[i].emission[0], mats[i].emission[1], mats[i].emission[2]};
            if (!isfinite(m.albedo) || !isfinite(m.emission) || m.albedo.x < 0 || m.albedo.y < 0 || m.albedo.z < 0 || m.emission.x < 0 ||
                m.emission.y < 0 || m.emission.z < 0)
                throw Error(path + ": material '" + m.name + "' has a negative or non-finite Kd or Ke");
            if (std::max(m.emission.x, std::max(m.emission.y, m.emission.z)) > limits::kMaxRadiance)
                throw Error(path + ": material '" + m.name + "' Ke is beyond the largest radiance a probe stores (1e12 W m^-2 sr^-1)");
            const auto keys = specular_keys.find(m.name);
            set_mtl_specular(m, mats[i], keys == specular_keys.end() ? MtlSpecularKeys{} : keys->second, path);
            if (!mats[i].diffuse_texname.empty()) {
                try {
                    m.albedo_texture = add_texture(scene, dir_of(path) + mats[i].diffuse_texname, files_read, tex_cache);
                } catch (const Error& e) {
                    throw Error(path + ": material '" + m.name + "' map_Kd: " + e.what());
                }
            }
            scene.materials.push_back(m);
            mat_ids[i] = std::uint32_t(scene.materials.size() - 1);
        }
    }
    std::uint32_t default_mat = 0;
    if (material_override >= 0)
        default_mat = std::uint32_t(material_override);
    else {
        scene.materials.push_back(Material{"obj-default", {0.8f, 0.8f, 0.8f}, -1, {0, 0, 0}, false, "", 0});
        default_mat = std::uint32_t(scene.materials.size() - 1);
    }
    const bool flip = determinant3(xf) < 0;
    size_t tris = 0;
    const size_t nv = attrib.vertices.size() / 3, nt = attrib.texcoords.size() / 2;
    for (const auto& shape : shapes) {
        g.next_part();
        const auto& idx = shape.mesh.indices;
        for (size_t f = 0; f + 2 < idx.size(); f += 3) {
            Vec3d p[3];
            float uv[3][2];
            bool has_uv = true;
            for (int k = 0; k < 3; ++k) {
                const auto& ix = idx[f + size_t(k)];
                if (ix.vertex_index < 0 || size_t(ix.vertex_index) >= nv)
                    throw Error(path + ": face in '" + shape.name + "' refers to a missing vertex");
                const float* v = &attrib.vertices[3 * size_t(ix.vertex_index)];
                p[k] = transform_point(xf, Vec3d{v[0], v[1], v[2]});
                if (ix.texcoord_index >= 0 && size_t(ix.texcoord_index) < nt) {
                    uv[k][0] = attrib.texcoords[2 * size_t(ix.texcoord_index)];
                    uv[k][1] = 1.0f - attrib.texcoords[2 * size_t(ix.texcoord_index) + 1]; // OBJ v is up
                } else
                    has_uv = false;
            }
            const int mid = shape.mesh.material_ids.empty() ? -1 : shape.mesh.material_ids[f / 3];
            const std::uint32_t m =
                material_override >= 0 ? default_mat : (mid >= 0 && size_t(mid) < mat_ids.size() ? mat_ids[size_t(mid)] : default_mat);
            if (flip)
                g.triangle(p[0], p[2], p[1], m, has_uv ? uv[0] : nullptr, has_uv ? uv[2] : nullptr, has_uv ? uv[1] : nullptr);
            else
                g.triangle(p[0], p[1], p[2], m, has_uv ? uv[0] : nullptr, has_uv ? uv[1] : nullptr, has_uv ? uv[2] : nullptr);
            ++tris;
        }
    }
    if (tris == 0) throw Error(path + ": OBJ file has no faces");
}

namespace {

Mat4 node_matrix(const tinygltf::Node& n) {
    if (n.matrix.size() == 16) { // glTF stores column-major
        Mat4 m;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c)
                m[size_t(4 * r + c)] = n.matrix[size_t(4 * c + r)];
        return m;
    }
    Mat4 t = kIdentity, r = kIdentity, s = kIdentity;
    if (n.translation.size() == 3) t[3] = n.translation[0], t[7] = n.translation[1], t[11] = n.translation[2];
    if (n.rotation.size() == 4) {
        const double x = n.rotation[0], y = n.rotation[1], z = n.rotation[2], w = n.rotation[3];
        r = {1 - 2 * (y * y + z * z),
             2 * (x * y - w * z),
             2 * (x * z + w * y),
             0,
             2 * (x * y + w * z),
             1 - 2 * (x * x + z * z),
             2 * (y * z - w * x),
             0,
             2 * (x * z - w * y),
             2 * (y * z + w * x),
             1 - 2 * (x * x + y * y),
             0,
             0,
             0,
             0,
             1};
    }
    if (n.scale.size() == 3) s[0] = n.scale[0], s[5] = n.scale[1], s[10] = n.scale[2];
    return multiply(t, multiply(r, s));
}

// Reads accessor element i as up to 4 floats (float or normalised integer components).
void read_accessor(const tinygltf::Model& model, const tinygltf::Accessor& acc, size_t i, int comps, float* out, const std::string& path) {
    if (acc.bufferView < 0 || size_t(acc.bufferView) >= model.bufferViews.size()) throw Error(path + ": accessor without a buffer view");
    const auto& view = model.bufferViews[size_t(acc.bufferView)];
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size()) throw Error(path + ": buffer view without a buffer");
    const auto& buf = model.buffers[size_t(view.buffer)].data;
    const int csize = tinygltf::GetComponentSizeInBytes(std::uint32_t(acc.componentType));
    const size_t stride = view.byteStride ? view.byteStride : size_t(csize * comps);
    const size_t off = view.byteOffset + acc.byteOffset + i * stride;
    if (csize <= 0 || off + size_t(csize * comps) > buf.size()) throw Error(path + ": accessor reads past the end of its buffer");
    for (int c = 0; c < comps; ++c) {
        const unsigned char* p = buf.data() + off + size_t(c * csize);
        switch (acc.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
            std::memcpy(&out[c], p, 4);
            break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
            out[c] = float(*p) / 255.0f;
            break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t v;
            std::memcpy(&v, p, 2);
            out[c] = float(v) / 65535.0f;
            break;
        }
        default:
            throw Error(path + ": unsupported accessor component type");
        }
    }
}

std::uint32_t read_index(const tinygltf::Model& model, const tinygltf::Accessor& acc, size_t i, const std::string& path) {
    if (acc.bufferView < 0 || size_t(acc.bufferView) >= model.bufferViews.size())
        throw Error(path + ": index accessor without a buffer view");
    const auto& view = model.bufferViews[size_t(acc.bufferView)];
    const auto& buf = model.buffers.at(size_t(view.buffer)).data;
    const int csize = tinygltf::GetComponentSizeInBytes(std::uint32_t(acc.componentType));
    const size_t stride = view.byteStride ? view.byteStride : size_t(csize);
    const size_t off = view.byteOffset + acc.byteOffset + i * stride;
    if (csize <= 0 || off + size_t(csize) > buf.size()) throw Error(path + ": index accessor reads past the end of its buffer");
    const unsigned char* p = buf.data() + off;
    switch (acc.componentType) {
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return *p;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        std::uint16_t v;
        std::memcpy(&v, p, 2);
        return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        std::uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
    }
    default:
        throw Error(path + ": unsupported index component type");
    }
}

// The specular lobe of a glTF material (docs/scene-format.md). glTF's metallic-roughness model
// always has one, but its factors default to 1 (a rough metal), which files that mean a diffuse
// surface rely on: the lobe is read only where pbrMetallicRoughness writes metallicFactor or
// roughnessFactor (tinygltf keeps what the file wrote in Material::values). tprobe's own export
// writes both factors for every material and says in its extras whether the lobe is there. f0 is
// KHR_materials_ior's ((ior - 1) / (ior + 1))^2 tinted by KHR_materials_specular:
// min(f0 specularColorFactor, 1) specularFactor. The textures are not sampled.
void set_gltf_specular(Material& m, const tinygltf::Material& gm, const std::string& what) {
    const tinygltf::Value& extras = gm.extras;
    if (extras.IsObject() && extras.Has("tprobe_albedo")) { // written by export_scene_gltf
        const tinygltf::Value& flag = extras.Get("tprobe_specular");
        m.specular = flag.IsBool() && flag.Get<bool>();
    } else {
        m.specular = gm.values.count("metallicFactor") || gm.values.count("roughnessFactor");
    }
    if (!m.specular) return;
    auto unit = [&](const char* key, double v) {
        if (!(v >= 0 && v <= 1)) throw Error(what + key + " is " + number_text(v) + ", expected a number in [0, 1]");
        return v;
    };
    for (const char* key : {"metallicFactor", "roughnessFactor"}) {
        const auto it = gm.values.find(key);
        if (it != gm.values.end() && !it->second.has_number_value)
            throw Error(what + "pbrMetallicRoughness." + key + " is not a number, expected a number in [0, 1]");
    }
    m.metallic = float(unit("pbrMetallicRoughness.metallicFactor", gm.pbrMetallicRoughness.metallicFactor));
    m.roughness = float(unit("pbrMetallicRoughness.roughnessFactor", gm.pbrMetallicRoughness.roughnessFactor));

    auto number = [&](const tinygltf::Value& v, const std::string& key, double fallback) {
        if (!v.IsObject() || !v.Has(key)) return fallback;
        const tinygltf::Value& n = v.Get(key);
        if (!n.IsNumber()) throw Error(what + key + " is not a number");
        return n.GetNumberAsDouble();
    };
    const auto ior_ext = gm.extensions.find("KHR_materials_ior");
    const auto spec_ext = gm.extensions.find("KHR_materials_specular");
    if (ior_ext == gm.extensions.end() && spec_ext == gm.extensions.end()) return; // f0 keeps its 0.04 (IOR 1.5)
    double ior = 1.5, strength = 1.0, tint[3] = {1, 1, 1};
    if (ior_ext != gm.extensions.end()) {
        ior = number(ior_ext->second, "ior", 1.5);
        if (!(ior >= 1 && std::isfinite(ior)))
            throw Error(what + "KHR_materials_ior.ior is " + number_text(ior) + ", expected a finite number >= 1");
    }
    if (spec_ext != gm.extensions.end()) {
        const tinygltf::Value& e = spec_ext->second;
        strength = unit("KHR_materials_specular.specularFactor", number(e, "specularFactor", 1.0));
        if (e.IsObject() && e.Has("specularColorFactor")) {
            const tinygltf::Value& c = e.Get("specularColorFactor");
            bool ok = c.IsArray() && c.ArrayLen() == 3;
            for (int k = 0; ok && k < 3; ++k) {
                ok = c.Get(k).IsNumber() && c.Get(k).GetNumberAsDouble() >= 0 && std::isfinite(c.Get(k).GetNumberAsDouble());
                if (ok) tint[k] = c.Get(k).GetNumberAsDouble();
            }
            if (!ok) throw Error(what + "KHR_materials_specular.specularColorFactor: expected 3 finite numbers >= 0");
        }
    }
    const double r = (ior - 1) / (ior + 1), base = r * r;
    m.f0 = {float(std::min(base * tint[0], 1.0) * strength), float(std::min(base * tint[1], 1.0) * strength),
            float(std::min(base * tint[2], 1.0) * strength)};
}

} // namespace

void append_gltf(GeometryBuilder& g, const std::string& path, const Mat4& xf, int material_override, std::vector<std::string>& files_read) {
    require_regular_file(path, "glTF file");
    tinygltf::TinyGLTF loader;
    tinygltf::Model model;
    std::string err, warn;
    const bool binary = path.size() >= 4 && path.compare(path.size() - 4, 4, ".glb") == 0;
    const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path) : loader.LoadASCIIFromFile(&model, &err, &warn, path);
    if (!ok) throw Error(path + ": cannot read glTF: " + (err.empty() ? "unknown error" : err));
    files_read.push_back(path);
    Scene& scene = g.scene;
    std::vector<std::uint32_t> mat_ids;
    if (material_override < 0) {
        for (const auto& gm : model.materials) {
            Material m;
            m.name = gm.name;
            const auto& f = gm.pbrMetallicRoughness.baseColorFactor;
            m.albedo = {float(f[0]), float(f[1]), float(f[2])};
            double strength = 1.0;
            auto ext = gm.extensions.find("KHR_materials_emissive_strength");
            if (ext != gm.extensions.end() && ext->second.Has("emissiveStrength"))
                strength = ext->second.Get("emissiveStrength").GetNumberAsDouble();
            m.emission = {float(gm.emissiveFactor[0] * strength), float(gm.emissiveFactor[1] * strength),
                          float(gm.emissiveFactor[2] * strength)};
            if (!isfinite(m.emission) || !(std::max(m.emission.x, std::max(m.emission.y, m.emission.z)) <= limits::kMaxRadiance) ||
                std::min(m.emission.x, std::min(m.emission.y, m.emission.z)) < 0)
                throw Error(path + ": material '" + m.name +
                            "': emissiveFactor x emissiveStrength is negative, non-finite or beyond the "
                            "largest radiance a probe stores (1e12 W m^-2 sr^-1)");
            m.two_sided = gm.doubleSided;
            const std::size_t index = std::size_t(&gm - model.materials.data());
            set_gltf_specular(
                m, gm, path + ": " + (m.name.empty() ? "materials[" + std::to_string(index) + "]" : "material '" + m.name + "'") + ": ");
            const int ti = gm.pbrMetallicRoughness.baseColorTexture.index;
            if (ti >= 0 && size_t(ti) < model.textures.size()) {
                const int src = model.textures[size_t(ti)].source;
                if (src >= 0 && size_t(src) < model.images.size()) {
                    const auto& im = model.images[size_t(src)];
                    if (im.width > 0 && im.height > 0 && im.component >= 3 && im.bits == 8) {
                        Image t;
                        t.width = im.width;
                        t.height = im.height;
                        t.pixels.resize(size_t(im.width) * size_t(im.height));
                        for (size_t p = 0; p < t.pixels.size(); ++p)
                            for (int c = 0; c < 3; ++c) {
                                const float s = im.image[p * size_t(im.component) + size_t(c)] / 255.0f;
                                t.pixels[p][c] = s <= 0.04045f ? s / 12.92f : std::pow((s + 0.055f) / 1.055f, 2.4f);
                            }
                        scene.textures.push_back(std::move(t));
                        m.albedo_texture = int(scene.textures.size()) - 1;
                    }
                }
            }
            scene.materials.push_back(m);
            mat_ids.push_back(std::uint32_t(scene.materials.size() - 1));
        }
    }
    scene.materials.push_back(Material{"gltf-default", {1, 1, 1}, -1, {0, 0, 0}, false, "", 0});
    const std::uint32_t fallback = material_override >= 0 ? std::uint32_t(material_override) : std::uint32_t(scene.materials.size() - 1);
    size_t tris = 0;
    std::function<void(int, const Mat4&, int)> visit = [&](int node, const Mat4& parent, int depth) {
        if (node < 0 || size_t(node) >= model.nodes.size() || depth > 64) throw Error(path + ": bad node hierarchy");
        const auto& n = model.nodes[size_t(node)];
        const Mat4 m = multiply(parent, node_matrix(n));
        if (n.mesh >= 0 && size_t(n.mesh) < model.meshes.size()) {
            const bool flip = determinant3(m) < 0;
            for (const auto& prim : model.meshes[size_t(n.mesh)].primitives) {
                if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;
                auto pos = prim.attributes.find("POSITION");
                if (pos == prim.attributes.end()) continue;
                g.next_part();
                const auto& pacc = model.accessors.at(size_t(pos->second));
                const tinygltf::Accessor* uvacc = nullptr;
                auto uvit = prim.attributes.find("TEXCOORD_0");
                if (uvit != prim.attributes.end()) uvacc = &model.accessors.at(size_t(uvit->second));
                const size_t count = prim.indices >= 0 ? model.accessors.at(size_t(prim.indices)).count : pacc.count;
                const std::uint32_t mat =
                    material_override >= 0
                        ? fallback
                        : (prim.material >= 0 && size_t(prim.material) < mat_ids.size() ? mat_ids[size_t(prim.material)] : fallback);
                for (size_t t = 0; t + 2 < count + 0 && t + 2 < count; t += 3) {
                    Vec3d p[3];
                    float uv[3][2];
                    for (int k = 0; k < 3; ++k) {
                        const std::uint32_t vi = prim.indices >= 0
                                                     ? read_index(model, model.accessors[size_t(prim.indices)], t + size_t(k), path)
                                                     : std::uint32_t(t + size_t(k));
                        if (vi >= pacc.count) throw Error(path + ": index beyond the POSITION accessor");
                        float v[4];
                        read_accessor(model, pacc, vi, 3, v, path);
                        p[k] = transform_point(xf, transform_point(m, Vec3d{v[0], v[1], v[2]}));
                        if (uvacc && vi < uvacc->count)
                            read_accessor(model, *uvacc, vi, 2, uv[k], path);
                        else
                            uv[k][0] = uv[k][1] = 0;
                    }
                    if (flip != (determinant3(xf) < 0))
                        g.triangle(p[0], p[2], p[1], mat, uv[0], uv[2], uv[1]);
                    else
                        g.triangle(p[0], p[1], p[2], mat, uv[0], uv[1], uv[2]);
                    ++tris;
                }
            }
        }
        for (int c : n.children)
            visit(c, m, depth + 1);
    };
    if (!model.scenes.empty()) {
        const auto& sc = model.scenes[size_t(model.defaultScene >= 0 ? model.defaultScene : 0)];
        for (int n : sc.nodes)
            visit(n, kIdentity, 0);
    } else {
        for (size_t n = 0; n < model.nodes.size(); ++n)
            visit(int(n), kIdentity, 0);
    }
    if (tris == 0) throw Error(path + ": glTF file has no triangles");
}

} // namespace tprobe
