// The JSON scene format (docs/scene-format.md): strict parsing and validation.
#include "scene/json_reader.hpp"
#include "scene/scene_build.hpp"

#include "io/input_file.hpp"
#include "tprobe/core/guiding.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/error.hpp"
#include "tprobe/limits.hpp"
#include "tprobe/probe_volume.hpp"
#include "tprobe/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

namespace tprobe {

namespace {

constexpr double kDeg = kPi / 180.0;

std::string read_file(const std::string& path) {
    require_regular_file(path, "scene file");
    std::ifstream f(path, std::ios::binary);
    if (!f) throw Error(path + ": cannot open scene file");
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

std::uint64_t fnv1a(std::uint64_t h, const std::string& bytes) {
    for (unsigned char c : bytes)
        h = (h ^ c) * 0x100000001b3ull;
    return h;
}

std::string resolve(const std::string& base_dir, const std::string& p) {
    if (!p.empty() && p[0] == '/') return p;
    return base_dir + p;
}

// Runs f, prefixing any error from a referenced file with the scene file and key that named it.
template <typename F> auto in_context(const JsonNode& n, F&& f) -> decltype(f()) {
    try {
        return f();
    } catch (const Error& e) {
        n.fail(e.what());
    }
}

Mat4 parse_transform(const JsonNode& n) {
    n.expect_object({"matrix", "translate", "rotate_deg", "scale"});
    if (n.has("matrix")) {
        if (n.has("translate") || n.has("rotate_deg") || n.has("scale"))
            n.fail("give either 'matrix' or translate/rotate_deg/scale, not both");
        const JsonNode m = n.at("matrix");
        if (m.array_size() != 16) m.fail("expected 16 numbers (row-major 4x4)");
        Mat4 r;
        for (size_t i = 0; i < 16; ++i)
            r[i] = m.index(i).number();
        if (r[12] != 0 || r[13] != 0 || r[14] != 0 || r[15] != 1) m.fail("the last row must be [0, 0, 0, 1] (affine)");
        if (!(std::fabs(determinant3(r)) > 0)) m.fail("matrix is singular");
        return r;
    }
    Mat4 s = kIdentity, r = kIdentity, t = kIdentity;
    if (n.has("scale")) {
        const JsonNode sc = n.at("scale");
        Vec3d v;
        if (sc.raw().is_number()) {
            const double k = sc.number(0, 1e300, true);
            v = {k, k, k};
        } else {
            v = sc.vec3();
            for (int i = 0; i < 3; ++i)
                if (!(v[i] != 0)) sc.fail("scale components must be non-zero");
        }
        s[0] = v.x, s[5] = v.y, s[10] = v.z;
    }
    if (n.has("rotate_deg")) { // about x, then y, then z
        const Vec3d a = n.at("rotate_deg").angles_deg() * kDeg;
        const double cx = std::cos(a.x), sx = std::sin(a.x), cy = std::cos(a.y), sy = std::sin(a.y), cz = std::cos(a.z), sz = std::sin(a.z);
        const Mat4 rx{1, 0, 0, 0, 0, cx, -sx, 0, 0, sx, cx, 0, 0, 0, 0, 1};
        const Mat4 ry{cy, 0, sy, 0, 0, 1, 0, 0, -sy, 0, cy, 0, 0, 0, 0, 1};
        const Mat4 rz{cz, -sz, 0, 0, sz, cz, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
        r = multiply(rz, multiply(ry, rx));
    }
    if (n.has("translate")) {
        const Vec3d v = n.at("translate").position();
        t[3] = v.x, t[7] = v.y, t[11] = v.z;
    }
    return multiply(t, multiply(r, s));
}

// A light group's name (valid_light_group_name: it names a bake's layer in files and on command
// lines).
std::string group_name(const JsonNode& n) {
    const std::string g = n.string();
    if (!valid_light_group_name(g)) n.fail("expected a light group's name: 1 to 64 letters, digits, '_' or '-', got \"" + g + "\"");
    return g;
}

Material parse_material(const JsonNode& n, const std::string& name, Scene& scene, const std::string& base_dir,
                        std::vector<std::string>& files) {
    n.expect_object({"albedo", "albedo_texture", "emission", "two_sided", "group", "roughness", "metallic", "f0"});
    Material m;
    m.name = name;
    if (n.has("albedo"))
        m.albedo = Vec3f(n.at("albedo").color(1.0));
    else if (n.has("albedo_texture"))
        m.albedo = Vec3f{1, 1, 1}; // the texture is the colour, as glTF's base colour factor
    if (n.has("albedo_texture")) {
        const std::string p = resolve(base_dir, n.at("albedo_texture").string());
        scene.textures.push_back(in_context(n.at("albedo_texture"), [&] { return load_image(p); }));
        files.push_back(p);
        m.albedo_texture = int(scene.textures.size()) - 1;
    }
    if (n.has("emission")) m.emission = Vec3f(n.at("emission").color());
    if (n.has("two_sided")) m.two_sided = n.at("two_sided").boolean();
    if (n.has("group")) m.group = group_name(n.at("group"));
    // The specular lobe (Material::specular): any of its keys adds it, the others keep their defaults.
    if (n.has("roughness")) m.roughness = float(n.at("roughness").number(0, 1));
    if (n.has("metallic")) m.metallic = float(n.at("metallic").number(0, 1));
    if (n.has("f0")) m.f0 = Vec3f(n.at("f0").color(1.0));
    m.specular = n.has("roughness") || n.has("metallic") || n.has("f0");
    return m;
}

Light parse_light(const JsonNode& n) {
    n.expect_object(
        {"type", "direction", "irradiance", "angular_radius_deg", "position", "intensity", "inner_angle_deg", "outer_angle_deg", "group"});
    const std::string type = n.at("type").string();
    Light l;
    if (n.has("group")) l.group = group_name(n.at("group"));
    auto forbid = [&](std::initializer_list<const char*> keys) {
        for (const char* k : keys)
            if (n.has(k)) n.at(k).fail("not a property of a " + type + " light");
    };
    if (type == "directional") {
        forbid({"position", "intensity", "inner_angle_deg", "outer_angle_deg"});
        l.type = LightType::directional;
        l.direction = Vec3f(n.at("direction").direction());
        l.color = Vec3f(n.at("irradiance").color());
        if (n.has("angular_radius_deg")) l.cos_radius = float(std::cos(n.at("angular_radius_deg").number(0, 10) * kDeg));
    } else if (type == "point" || type == "spot") {
        forbid({"irradiance", "angular_radius_deg"});
        l.type = type == "point" ? LightType::point : LightType::spot;
        l.position = Vec3f(n.at("position").position());
        l.color = Vec3f(n.at("intensity").color());
        if (l.type == LightType::spot) {
            l.direction = Vec3f(n.at("direction").direction());
            const double outer = n.at("outer_angle_deg").number(0, 90, true);
            const double inner = n.has("inner_angle_deg") ? n.at("inner_angle_deg").number(0, outer) : outer;
            l.cos_inner = float(std::cos(inner * kDeg));
            l.cos_outer = float(std::cos(outer * kDeg));
        } else {
            forbid({"direction", "inner_angle_deg", "outer_angle_deg"});
        }
    } else {
        n.at("type").fail("expected \"directional\", \"point\" or \"spot\", got \"" + type + "\"");
    }
    return l;
}

// The largest radiance channel an environment holds before its scale (a map's brightest pixel).
float environment_peak(const Environment& e) {
    auto peak = [](const Vec3f& c) { return std::max(c.x, std::max(c.y, c.z)); };
    switch (e.kind) {
    case Environment::Kind::constant:
        return peak(e.radiance);
    case Environment::Kind::sky:
        return std::max(peak(e.sky.zenith), std::max(peak(e.sky.horizon), peak(e.sky.ground)));
    case Environment::Kind::map: {
        float m = 0;
        for (const Vec3f& p : e.map->pixels)
            m = std::max(m, peak(p));
        return m;
    }
    case Environment::Kind::none:
        break;
    }
    return 0;
}

Environment parse_environment(const JsonNode& n, const std::string& base_dir, std::vector<std::string>& files) {
    n.expect_object({"type", "radiance", "file", "scale", "rotation_deg", "zenith", "horizon", "ground", "group"});
    const std::string type = n.at("type").string();
    Environment e;
    if (n.has("group")) e.group = group_name(n.at("group"));
    if (type == "constant") {
        e.kind = Environment::Kind::constant;
        e.radiance = Vec3f(n.at("radiance").color());
    } else if (type == "map") {
        e.kind = Environment::Kind::map;
        const std::string p = resolve(base_dir, n.at("file").string());
        e.map = std::make_shared<Image>(in_context(n.at("file"), [&] { return load_image(p); }));
        files.push_back(p);
        if (e.map->width < 2 || e.map->height < 1) n.at("file").fail("environment map is too small");
    } else if (type == "sky") {
        e.kind = Environment::Kind::sky;
        if (n.has("zenith")) e.sky.zenith = Vec3f(n.at("zenith").color());
        if (n.has("horizon")) e.sky.horizon = Vec3f(n.at("horizon").color());
        if (n.has("ground")) e.sky.ground = Vec3f(n.at("ground").color());
    } else if (type == "none") {
        e.kind = Environment::Kind::none;
    } else {
        n.at("type").fail("expected \"constant\", \"map\", \"sky\" or \"none\", got \"" + type + "\"");
    }
    if (n.has("scale")) e.scale = float(n.at("scale").number(0, limits::kMaxRadiance));
    // The radiance the bake sees is the scaled one: it must stay within what a probe stores.
    const double brightest = double(environment_peak(e)) * double(e.scale);
    if (!(brightest <= limits::kMaxRadiance))
        (n.has("scale") ? n.at("scale") : n)
            .fail("the environment's brightest radiance times its scale is " + std::to_string(brightest) +
                  ", beyond the largest radiance a probe stores (1e12 W m^-2 sr^-1); lower 'scale'");
    if (n.has("rotation_deg")) e.rotation = float(n.at("rotation_deg").angle_deg() * kDeg);
    return e;
}

} // namespace

void Scene::bounds(Vec3d& lo, Vec3d& hi) const {
    lo = {1e300, 1e300, 1e300};
    hi = {-1e300, -1e300, -1e300};
    for (const Vec3f& p : positions) {
        lo = min(lo, Vec3d(p));
        hi = max(hi, Vec3d(p));
    }
}

void Scene::probe_bounds(Vec3d& lo, Vec3d& hi) const {
    if (probes.auto_bounds)
        bounds(lo, hi);
    else
        lo = probes.bounds_min, hi = probes.bounds_max;
}

Scene parse_scene(const std::string& text, const std::string& file, const std::string& base_dir) {
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text);
    } catch (const nlohmann::json::parse_error& e) {
        throw Error(file + ": malformed JSON at byte " + std::to_string(e.byte) + ": " + e.what());
    } catch (const nlohmann::json::exception& e) { // e.g. out_of_range 406: a number beyond double (found by fuzz_scene)
        throw Error(file + ": malformed JSON: " + e.what());
    }
    Scene scene;
    scene.path = file;
    std::vector<std::string> files;
    const JsonNode root(doc, "", file);
    root.expect_object({"version", "materials", "objects", "lights", "environment", "probes", "bake", "description", "cameras"});
    if (root.has("cameras")) {
        const JsonNode cs = root.at("cameras");
        if (!cs.raw().is_object()) cs.fail("expected an object mapping names to cameras");
        for (auto it = cs.raw().begin(); it != cs.raw().end(); ++it) {
            const JsonNode c(it.value(), "cameras." + it.key(), file);
            c.expect_object({"from", "at", "up", "fov_deg"});
            Camera cam;
            cam.from = c.at("from").position();
            cam.at = c.at("at").position();
            if (c.has("up")) cam.up = c.at("up").direction();
            if (c.has("fov_deg")) cam.fov_deg = c.at("fov_deg").number(1, 170);
            if (!(length(cam.at - cam.from) > 0)) c.fail("'from' and 'at' must differ");
            scene.cameras.push_back({it.key(), cam});
        }
    }
    if (root.has("version") && root.at("version").integer(1, 1000) != 1)
        root.at("version").fail("this tprobe reads scene format version 1");
    if (root.has("description")) root.at("description").string();

    std::map<std::string, std::uint32_t> mat_by_name;
    if (root.has("materials")) {
        const JsonNode ms = root.at("materials");
        if (!ms.raw().is_object()) ms.fail("expected an object mapping names to materials");
        for (auto it = ms.raw().begin(); it != ms.raw().end(); ++it) {
            const JsonNode mn(it.value(), "materials." + it.key(), file);
            scene.materials.push_back(parse_material(mn, it.key(), scene, base_dir, files));
            mat_by_name[it.key()] = std::uint32_t(scene.materials.size() - 1);
        }
    }
    auto material_ref = [&](const JsonNode& n) -> std::uint32_t {
        const std::string name = n.string();
        auto it = mat_by_name.find(name);
        if (it == mat_by_name.end()) n.fail("no material named '" + name + "' in 'materials'");
        return it->second;
    };
    std::uint32_t default_material = 0;
    bool have_default = false;
    auto shape_material = [&](const JsonNode& o) -> std::uint32_t {
        if (o.has("material")) return material_ref(o.at("material"));
        if (!have_default) {
            scene.materials.push_back(Material{"default", {0.8f, 0.8f, 0.8f}, -1, {0, 0, 0}, false, "", 0});
            default_material = std::uint32_t(scene.materials.size() - 1);
            have_default = true;
        }
        return default_material;
    };

    if (root.has("objects")) {
        const JsonNode objs = root.at("objects");
        for (size_t i = 0; i < objs.array_size(); ++i) {
            const JsonNode o = objs.index(i);
            if (!o.raw().is_object()) o.fail("expected an object");
            const std::string type = o.at("type").string();
            const Mat4 xf = o.has("transform") ? parse_transform(o.at("transform")) : kIdentity;
            GeometryBuilder g{scene, file + ": " + o.path(), 0};
            const std::size_t tris_before = scene.triangle_count();
            if (type == "obj" || type == "gltf") {
                o.expect_object({"type", "file", "transform", "material", "name"});
                const std::string p = resolve(base_dir, o.at("file").string());
                g.file = p;
                const int over = o.has("material") ? int(material_ref(o.at("material"))) : -1;
                in_context(o.at("file"), [&] {
                    if (type == "obj")
                        append_obj(g, p, xf, over, files);
                    else
                        append_gltf(g, p, xf, over, files);
                });
            } else if (type == "quad") {
                o.expect_object({"type", "corner", "u", "v", "transform", "material", "name"});
                const Vec3d c = o.at("corner").position(), u = o.at("u").position(), v = o.at("v").position();
                if (!(length(cross(u, v)) > 0)) o.fail("quad edges 'u' and 'v' are parallel or zero");
                g.polygon({c, c + u, c + u + v, c + v}, shape_material(o), xf);
            } else if (type == "polygon") {
                o.expect_object({"type", "vertices", "transform", "material", "name"});
                const JsonNode vs = o.at("vertices");
                std::vector<Vec3d> pts;
                for (size_t k = 0; k < vs.array_size(); ++k)
                    pts.push_back(vs.index(k).position());
                if (pts.size() < 3) vs.fail("a polygon needs at least 3 vertices");
                g.polygon(pts, shape_material(o), xf);
            } else if (type == "box") {
                o.expect_object({"type", "min", "max", "inside", "transform", "material", "name"});
                const Vec3d lo = o.at("min").position(), hi = o.at("max").position();
                if (!(hi.x > lo.x && hi.y > lo.y && hi.z > lo.z)) o.fail("box 'max' must exceed 'min' on every axis");
                const bool inside = o.has("inside") && o.at("inside").boolean();
                g.box(lo, hi, inside, shape_material(o), xf);
            } else if (type == "sphere") {
                o.expect_object({"type", "center", "radius", "inside", "subdivisions", "transform", "material", "name"});
                const Vec3d c = o.at("center").position();
                const double r = o.at("radius").number(0, limits::kMaxCoordinate, true);
                const int sub = o.has("subdivisions") ? int(o.at("subdivisions").integer(3, 512)) : 32;
                const bool inside = o.has("inside") && o.at("inside").boolean();
                g.sphere(c, r, sub, inside, shape_material(o), xf);
            } else {
                o.at("type").fail("expected \"obj\", \"gltf\", \"quad\", \"polygon\", \"box\" or \"sphere\", got \"" + type + "\"");
            }
            if (o.has("name")) o.at("name").string();
            scene.degenerate_triangles += g.degenerate_dropped;
            if (scene.triangle_count() == tris_before)
                o.fail((type == "obj" || type == "gltf" ? g.file + ": " : std::string()) + "every one of its " +
                       std::to_string(g.degenerate_dropped) + " triangles has zero area (degenerate); nothing to trace");
        }
    }
    if (root.has("lights")) {
        const JsonNode ls = root.at("lights");
        for (size_t i = 0; i < ls.array_size(); ++i)
            scene.lights.push_back(parse_light(ls.index(i)));
    }
    if (root.has("environment")) scene.env = parse_environment(root.at("environment"), base_dir, files);

    if (root.has("probes")) {
        const JsonNode p = root.at("probes");
        p.expect_object(
            {"bounds", "spacing", "band", "levels", "level_ratio", "refine", "backface_threshold", "max_offset", "min_clearance"});
        auto& ps = scene.probes;
        if (p.has("bounds")) {
            const JsonNode b = p.at("bounds");
            if (b.raw().is_string()) {
                if (b.string() != "auto") b.fail("expected \"auto\" or {\"min\": [...], \"max\": [...]}");
            } else {
                b.expect_object({"min", "max"});
                ps.auto_bounds = false;
                ps.bounds_min = b.at("min").position();
                ps.bounds_max = b.at("max").position();
                if (!(ps.bounds_max.x >= ps.bounds_min.x && ps.bounds_max.y >= ps.bounds_min.y && ps.bounds_max.z >= ps.bounds_min.z))
                    b.fail("'max' must be >= 'min' on every axis");
            }
        }
        if (p.has("spacing")) ps.spacing = p.at("spacing").number(0, limits::kMaxCoordinate, true);
        if (p.has("band")) ps.band = p.at("band").number(0.25, 16);
        if (p.has("levels")) {
            const JsonNode l = p.at("levels");
            if (l.raw().is_string()) {
                if (l.string() != "auto") l.fail("expected \"auto\" or a level count from 1 to " + std::to_string(kMaxLevels));
                ps.levels = 0;
            } else {
                ps.levels = int(l.integer(1, kMaxLevels));
            }
        }
        if (p.has("level_ratio")) ps.level_ratio = int(p.at("level_ratio").integer(2, 4));
        if (p.has("refine")) ps.refine = p.at("refine").number(0, 1);
        if (p.has("backface_threshold")) ps.backface_threshold = p.at("backface_threshold").number(0, 1);
        if (p.has("max_offset")) ps.max_offset = p.at("max_offset").number(0, 1);
        if (p.has("min_clearance")) ps.min_clearance = p.at("min_clearance").number(0, 0.5);
    }
    if (root.has("bake")) {
        const JsonNode b = root.at("bake");
        b.expect_object({"rays", "bounces", "seed", "guiding"});
        if (b.has("rays")) scene.bake.rays = std::uint32_t(b.at("rays").integer(1, 1u << 24));
        if (b.has("bounces")) scene.bake.bounces = std::uint32_t(b.at("bounces").integer(0, 1000));
        if (b.has("seed")) scene.bake.seed = b.at("seed").integer(0, ~0ull);
        if (b.has("guiding")) scene.bake.guiding = b.at("guiding").number(0, kMaxGuiding);
    }

    // Hash the scene text and every file it pulled in, so a volume names exactly what it came from.
    std::uint64_t h = fnv1a(0xcbf29ce484222325ull, text);
    for (const auto& f : files) {
        std::ifstream in(f, std::ios::binary);
        std::ostringstream s;
        s << in.rdbuf();
        h = fnv1a(h, f.substr(f.find_last_of('/') + 1));
        h = fnv1a(h, s.str());
    }
    // And the specular lobes, which an MTL file (not hashed: tinyobjloader reads it) may give:
    // only the materials that have one, so that a scene without any hashes as it always has.
    for (std::size_t i = 0; i < scene.materials.size(); ++i) {
        const Material& m = scene.materials[i];
        if (!m.specular) continue;
        std::string bytes; // the material's index and the fields' bits, little-endian
        auto word = [&](std::uint32_t w) {
            for (int b = 0; b < 4; ++b)
                bytes.push_back(char((w >> (8 * b)) & 0xff));
        };
        word(std::uint32_t(i));
        for (const float f : {m.roughness, m.metallic, m.f0.x, m.f0.y, m.f0.z}) {
            std::uint32_t w;
            std::memcpy(&w, &f, sizeof w);
            word(w);
        }
        h = fnv1a(h, bytes);
    }
    scene.hash = h;
    scene.files = files;
    in_context(root, [&] {
        assign_light_groups(scene);
        return 0;
    });
    return scene;
}

void assign_light_groups(Scene& scene) {
    scene.light_groups.clear();
    auto index_of = [&](const std::string& name) {
        for (std::size_t g = 0; g < scene.light_groups.size(); ++g)
            if (scene.light_groups[g] == name) return std::uint8_t(g);
        if (int(scene.light_groups.size()) == kMaxLightGroups)
            throw Error("light group \"" + name + "\": more than " + std::to_string(kMaxLightGroups) +
                        " light groups (lights[].group, materials' group, environment.group)");
        scene.light_groups.push_back(name);
        return std::uint8_t(scene.light_groups.size() - 1);
    };
    for (Light& l : scene.lights)
        l.group_index = index_of(!l.group.empty() ? l.group : l.type == LightType::directional ? "sun" : "default");
    for (Material& m : scene.materials)
        if (m.emission.x > 0 || m.emission.y > 0 || m.emission.z > 0) m.group_index = index_of(m.group.empty() ? "default" : m.group);
    if (scene.env.kind != Environment::Kind::none)
        scene.env.group_index = index_of(scene.env.group.empty() ? "environment" : scene.env.group);
}

void scale_light_groups(Scene& scene, const std::vector<double>& weights) {
    if (weights.size() != scene.light_groups.size())
        throw Error("light groups: " + std::to_string(weights.size()) + " weights for the scene's " +
                    std::to_string(scene.light_groups.size()) + " light groups");
    for (double w : weights)
        if (!std::isfinite(w) || w < 0) throw Error("light groups: a weight is not a finite number of at least 0");
    for (Light& l : scene.lights)
        l.color = l.color * float(weights[l.group_index]);
    for (Material& m : scene.materials)
        if (m.emission.x > 0 || m.emission.y > 0 || m.emission.z > 0) m.emission = m.emission * float(weights[m.group_index]);
    if (scene.env.kind != Environment::Kind::none) scene.env.scale *= float(weights[scene.env.group_index]);
}

Scene load_scene(const std::string& path) {
    const std::string text = read_file(path);
    const auto slash = path.find_last_of('/');
    const std::string base = slash == std::string::npos ? std::string("./") : path.substr(0, slash + 1);
    return parse_scene(text, path, base);
}

} // namespace tprobe
