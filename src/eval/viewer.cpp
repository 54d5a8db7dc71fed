#include "tprobe/eval/viewer.hpp"

#include "io/output_file.hpp"
#include "trace/environment.hpp"

#include "tprobe/core/color.hpp"
#include "tprobe/error.hpp"
#include "tprobe/export.hpp"
#include "tprobe/scene_gltf.hpp"
#include "tprobe/version.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace tprobe {

namespace fs = std::filesystem;
using nlohmann::json;

const std::vector<std::string> kViewerThreeFiles = {"build/three.module.js",
                                                    "build/three.core.js",
                                                    "examples/jsm/controls/OrbitControls.js",
                                                    "examples/jsm/lighting/LightProbeGridWebGL.js",
                                                    "examples/jsm/lighting/LightProbeGridUtils.js",
                                                    "examples/jsm/loaders/KTX2Loader.js",
                                                    "examples/jsm/libs/ktx-parse.module.js",
                                                    "examples/jsm/libs/zstddec.module.js",
                                                    "examples/jsm/math/ColorSpaces.js",
                                                    "examples/jsm/utils/WorkerPool.js",
                                                    "examples/jsm/loaders/GLTFLoader.js",
                                                    "examples/jsm/utils/BufferGeometryUtils.js",
                                                    "examples/jsm/utils/SkeletonUtils.js"};

namespace {

// The page's own files (viewer/page), copied as they are.
const char* const kPageFiles[] = {"index.html",    "viewer.js",        "ktx2.js",   "zstd_worker.js", "probes.js",
                                  "three_grid.js", "atlas_webgl.glsl", "style.css", "shading.js"};

std::string read_asset(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    if (in) s << in.rdbuf();
    if (!in || in.bad())
        throw Error("view: cannot read the viewer's file " + path +
                    " (is the viewer installed? TPROBE_VIEWER_DIR names a folder with page/, three/ and runtime_atlas.glsl)");
    return s.str();
}

void put_f32(std::string& out, float x) {
    char b[4];
    std::memcpy(b, &x, 4);
    out.append(b, 4);
}
void put_u32(std::string& out, std::uint32_t x) {
    const char b[4] = {char(x & 255u), char((x >> 8) & 255u), char((x >> 16) & 255u), char(x >> 24)};
    out.append(b, 4);
}

// probes.bin: every probe's record (kViewerProbeStride bytes, layout in viewer.hpp).
std::string probe_records(const ProbeVolume& vol) {
    std::string out;
    out.reserve(vol.probes.size() * kViewerProbeStride);
    for (const ProbeRecord& p : vol.probes) {
        const Vec3f x = vol.lookup_position(p);
        for (float f : {x.x, x.y, x.z, p.t.v.x, p.t.v.y, p.t.v.z, p.t.Y, p.t.Co, p.t.Cg, p.var_luma})
            put_f32(out, std::isfinite(f) ? f : 0.0f);
        put_u32(out, p.samples);
        put_u32(out, std::uint32_t(p.valid) | std::uint32_t(p.relocated) << 1 | std::uint32_t(p.filled) << 2 |
                         std::uint32_t(p.refined) << 3 | std::uint32_t(p.level) << 8);
    }
    return out;
}

// environment.bin: the environment's radiance on a lat-long grid (texel centres), as the tracer
// evaluates it for a ray that escapes.
std::string environment_image(const Scene& scene) {
    const EnvironmentLight env(scene.env);
    std::string out;
    out.reserve(std::size_t(kViewerEnvironmentWidth) * kViewerEnvironmentHeight * 12);
    for (int y = 0; y < kViewerEnvironmentHeight; ++y)
        for (int x = 0; x < kViewerEnvironmentWidth; ++x) {
            // Inverse of Environment::map's u = 0.5 + atan2(dx, -dz) / 2pi, v = acos(dy) / pi.
            const double theta = kPi * (y + 0.5) / kViewerEnvironmentHeight, phi = 2 * kPi * ((x + 0.5) / kViewerEnvironmentWidth - 0.5);
            const Vec3f d{float(std::sin(theta) * std::sin(phi)), float(std::cos(theta)), float(-std::sin(theta) * std::cos(phi))};
            const Vec3f L = env.eval(d);
            for (int c = 0; c < 3; ++c)
                put_f32(out, std::isfinite(L[c]) ? L[c] : 0.0f);
        }
    return out;
}

json vec_json(const Vec3d& v) {
    return json::array({v.x, v.y, v.z});
}

json describe(const ProbeVolume& vol, const Scene& scene, const std::string& volume_name, float exposure, bool three_grid) {
    json cameras = json::array();
    for (const auto& [name, c] : scene.cameras)
        cameras.push_back(
            {{"name", name}, {"from", vec_json(c.from)}, {"at", vec_json(c.at)}, {"up", vec_json(c.up)}, {"fov_deg", c.fov_deg}});
    Vec3d lo, hi, plo, phi;
    scene.bounds(lo, hi);
    scene.probe_bounds(plo, phi);
    json levels = json::array();
    std::vector<std::uint64_t> per_level(std::size_t(vol.levels), 0), valid(std::size_t(vol.levels), 0);
    for (const ProbeRecord& p : vol.probes)
        if (p.level < vol.levels) ++per_level[p.level], valid[p.level] += p.valid;
    for (int l = 0; l < vol.levels; ++l)
        levels.push_back({{"spacing", vol.spacing_at(l)}, {"probes", per_level[std::size_t(l)]}, {"valid", valid[std::size_t(l)]}});
    json decodes = json::array();
    for (int d = 0; d < kDecodeCount; ++d)
        if (Decode(d) != Decode::sh2) decodes.push_back({{"name", kDecodeNames[d]}, {"index", d}});
    const char* env_kind[] = {"none", "constant", "map", "sky"};
    return {{"format", "tprobe-viewer"},
            {"version", kViewerDescriptorVersion},
            {"writer", std::string("tprobe ") + tool_version()},
            {"volume", volume_name},
            {"scene_file", scene.path},
            {"scene", "scene.glb"},
            {"probes_ktx2", "probes/volume.json"},
            {"records", {{"name", "probes.bin"}, {"count", vol.probes.size()}, {"stride", kViewerProbeStride}}},
            {"environment",
             {{"name", "environment.bin"},
              {"kind", env_kind[int(scene.env.kind)]},
              {"width", kViewerEnvironmentWidth},
              {"height", kViewerEnvironmentHeight}}},
            {"cameras", cameras},
            {"bounds", {{"min", vec_json(lo)}, {"max", vec_json(hi)}}},
            {"probe_bounds", {{"min", vec_json(plo)}, {"max", vec_json(phi)}}},
            {"spacing", vol.spacing},
            {"levels", levels},
            {"decodes", decodes},
            {"exposure", exposure},
            {"three_grid", three_grid ? json("three-grid/light_probe_grid.json") : json()}};
}

void check_destination(const std::string& dir) {
    check_new_or_empty_folder(dir, "view --out");
}

void write_into(const std::string& folder, const std::string& name, const std::string& bytes, ViewerStats& stats) {
    const fs::path p = fs::path(folder) / name;
    std::error_code ec;
    fs::create_directories(p.parent_path(), ec);
    if (ec) throw Error("view: cannot create the folder " + p.parent_path().string() + ": " + ec.message());
    write_file_atomically(p.string(), bytes);
    stats.bytes += bytes.size();
    ++stats.files;
}

void write_folder(const ProbeVolume& vol, const Scene& scene, const ViewerAssets& assets, const std::string& temp,
                  const std::string& volume_name, const EngineGridOptions* three_grid, ViewerStats& stats) {
    for (const char* f : kPageFiles)
        write_into(temp, f, read_asset((fs::path(assets.page) / f).string()), stats);
    write_into(temp, "shaders/runtime_atlas.glsl", read_asset(assets.runtime_glsl), stats);
    for (const std::string& f : kViewerThreeFiles)
        write_into(temp, "three/" + f, read_asset((fs::path(assets.three) / f).string()), stats);

    ExportOptions eo;
    eo.zonal = eo.sh1 = eo.tl2 = true; // every rung of the representation ladder the atlas holds
    eo.store_layers = false;           // the page shows the stored light: the light-group layers' sum
    Ktx2Stats ks;
    // Zstandard at its default level: a large volume's textures are mostly empty atlas slots and
    // aprons, and arrive about 15 times smaller (the page inflates them with three's zstddec).
    export_ktx2(vol, temp + "/probes", eo, false, ks, kViewerZstdLevel);
    stats.bytes += ks.bytes, stats.files += ks.files.size();

    GltfExportStats gs;
    export_scene_gltf(scene, temp + "/scene.glb", gs);
    stats.bytes += gs.bytes, ++stats.files, stats.triangles = gs.triangles;

    write_into(temp, "probes.bin", probe_records(vol), stats);
    write_into(temp, "environment.bin", environment_image(scene), stats);
    stats.probes = vol.probes.size();
    if (three_grid) {
        EngineGridStats ts;
        export_three_grid(vol, temp + "/three-grid", *three_grid, ts);
        stats.bytes += ts.bytes, stats.files += 2;
    }
    write_into(temp, "viewer.json", describe(vol, scene, volume_name, stats.exposure, three_grid != nullptr).dump(1) + "\n", stats);
}

} // namespace

float viewer_default_exposure(const ProbeVolume& vol, const Scene& scene) {
    std::vector<float> y;
    for (const ProbeRecord& p : vol.probes)
        if (p.valid && std::isfinite(p.t.Y) && p.t.Y > 0) y.push_back(p.t.Y);
    double albedo = 0;
    std::size_t n = 0;
    for (std::size_t t = 0; t < scene.tri_material.size(); ++t, ++n)
        albedo += luma(scene.materials[scene.tri_material[t]].albedo);
    const double mean_albedo = n ? albedo / double(n) : 0.5;
    if (y.empty() || !(mean_albedo > 0)) return 1.0f;
    const std::size_t k = y.size() * 99 / 100;
    std::nth_element(y.begin(), y.begin() + long(k), y.end());
    const double top = double(y[k]) / kPi * mean_albedo;
    const float e = float(1.0 / top);
    return std::isfinite(e) && e > 0 ? e : 1.0f;
}

void export_viewer(const ProbeVolume& vol, const Scene& scene, const ViewerAssets& assets, const std::string& dir,
                   const std::string& volume_name, ViewerStats& stats, const EngineGridOptions* three_grid) {
    stats = {};
    check_destination(dir);
    stats.exposure = viewer_default_exposure(vol, scene);
    write_folder_atomically(dir, "view --out",
                            [&](const std::string& staging) { write_folder(vol, scene, assets, staging, volume_name, three_grid, stats); });
}

} // namespace tprobe
