#include "command.hpp"
#include "print.hpp"
#include "relight.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/engine_grids.hpp>
#include <tprobe/export.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>

namespace tprobe::cli {

namespace {

// --three-grid and --apv-grid, and the options that shape their grid.
struct EngineGridSettings {
    std::string three, apv, min, max, fit = "lookup", scene;
    double spacing = 0;
};

void add_engine_grid_options(CLI::App* cmd, EngineGridSettings& g) {
    cmd->add_option("--three-grid", g.three,
                    "also (or only) write a dense SH L2 grid for three.js's LightProbeGrid (light_probe_grid.ktx2 and .json) into this "
                    "new or empty folder (docs/engines.md)");
    cmd->add_option("--apv-grid", g.apv,
                    "also (or only) write the dense grid in Unity APV's SH L1 encoding (L0_L1Rx, L1G_L1Ry, L1B_L1Rz .ktx2 and "
                    "apv_l1_grid.json) into this new or empty folder (docs/engines.md)");
    cmd->add_option("--grid-spacing", g.spacing,
                    "--three-grid, --apv-grid: world units between probes (default: the volume's level-0 spacing)")
        ->check(number_in(0, 1e9, true));
    CLI::Option* lo = cmd->add_option("--grid-min", g.min, "--three-grid, --apv-grid: the box's minimum corner X,Y,Z (with --grid-max)");
    CLI::Option* hi = cmd->add_option("--grid-max", g.max, "--three-grid, --apv-grid: the box's maximum corner X,Y,Z (with --grid-min)");
    lo->needs(hi);
    hi->needs(lo);
    cmd->add_option("--grid-fit", g.fit,
                    "--three-grid, --apv-grid: lookup (default: fitted so that three's lookup gives the runtime's on the scene's "
                    "surfaces), lookup-no-visibility (the same, against the runtime without its visibility test) or points (the blend "
                    "at each grid point, no scene needed)")
        ->check(CLI::IsMember({"lookup", "lookup-no-visibility", "points"}));
    cmd->add_option("--scene", g.scene, "--grid-fit's scene (.json; default: the one the bake recorded)");
}

void print_grid(const char* what, const EngineGridStats& ts, const EngineGridOptions& o, const std::string& extra,
                const std::string& json) {
    std::printf("%-10s %d x %d x %d probes every %g (%llu answered by the volume, %llu filled from neighbours), %llu bytes%s\n", what,
                ts.resolution[0], ts.resolution[1], ts.resolution[2], ts.spacing, (unsigned long long)ts.answered,
                (unsigned long long)ts.filled, (unsigned long long)ts.bytes, extra.c_str());
    if (o.fit != EngineGridFit::points)
        std::printf("grid fit   %s: %llu surface points, %d iterations, relative RMS residual %.4f (%.4f unfitted)\n",
                    engine_grid_fit_name(o.fit), (unsigned long long)ts.fit_samples, ts.fit_iterations, ts.fit_residual,
                    ts.unfitted_residual);
    std::printf("wrote      %s\n", json.c_str());
}

void export_engine_grids(const std::string& path, const ProbeVolume& vol, const EngineGridSettings& g, bool half, int zstd_level,
                         bool quiet) {
    if (g.three.empty() && g.apv.empty()) return;
    EngineGridOptions o;
    o.spacing = g.spacing;
    o.zstd_level = zstd_level;
    o.float32 = !half;
    if (!g.min.empty()) {
        o.has_region = true;
        o.region_min = parse_point(g.min, "--grid-min");
        o.region_max = parse_point(g.max, "--grid-max");
    }
    o.fit = parse_engine_grid_fit(g.fit);
    Scene scene;
    if (o.fit != EngineGridFit::points) {
        scene = load_volume_scene(path, vol, g.scene);
        check_volume_scene(volume_scene_hash(vol), path, scene, false); // throws on another scene
        o.fit_scene = &scene;
    }
    EngineGridStats ts;
    if (!g.three.empty()) {
        export_three_grid(vol, g.three, o, ts);
        char extra[96];
        std::snprintf(extra, sizeof extra, ", %s, intensity %g", half ? "RGBA16F" : "RGBA32F", double(ts.intensity));
        if (!quiet) print_grid("three grid", ts, o, extra, g.three + "/light_probe_grid.json");
    }
    if (!g.apv.empty()) {
        export_apv_l1_grid(vol, g.apv, o, ts);
        const std::string extra = ", " + std::to_string(ts.clamped) + " L1 components clamped to APV's range";
        if (!quiet) print_grid("apv grid", ts, o, extra, g.apv + "/apv_l1_grid.json");
    }
}

// "A,B,C" as names, each non-empty and given once.
std::vector<std::string> split_names(const std::string& text, const std::string& what) {
    std::vector<std::string> names;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        const std::string name = text.substr(at, comma - at);
        if (name.empty()) throw Error(what + " '" + text + "': expected all, none or NAME,NAME,... without empty names");
        if (std::find(names.begin(), names.end(), name) != names.end()) throw Error(what + ": layer " + name + " is named twice");
        names.push_back(name);
        at = comma + 1;
    }
    return names;
}

} // namespace

Command add_export(CLI::App& app, Common&) {
    struct Settings {
        std::string in, out, atlas, ktx2, precision = "half", basis = "tl2", decode, layers = "all";
        RelightSettings relit;
        EngineGridSettings grids;
        int brick = 4, zstd = 0;
        bool quiet = false;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("export", "export a volume to the runtime's NanoVDB format (.nvdb) and its brick atlas (.tpatlas)");
    cmd->footer(R"(The .nvdb: a NanoVDB UInt32 index grid per level plus one payload block (layout:
include/tprobe/runtime/runtime.hpp), read by the runtime header and runtime.glsl. The atlas: the
same probes, channels, decode and exposure in half precision as 3D-texture-ready bricks with an
indirection table per level (layout: include/tprobe/runtime/runtime_atlas.hpp); rt::Atlas gives
the half .nvdb's answers. The atlas does not carry the sh2 scalars: with --basis all it is written
without them (a note says so), and with the decode sh2 (--basis sh2) it is refused. --ktx2 DIR
writes the atlas as KTX 2.0 textures and a volume.json descriptor into a new (or empty) folder
(docs/ktx2.md; RGBA16F as stored, or RGBA32F with --precision float; Zstandard-supercompressed
with --zstd LEVEL). --three-grid DIR writes a
dense grid of SH L2 probes for three.js's LightProbeGrid, --apv-grid DIR the same grid in Unity
APV's SH L1 encoding (docs/engines.md): the lattice points of --grid-spacing (default: level
0's) in the box --grid-min..--grid-max (default: the valid
probes' box), each with the SH L2 the runtime blends there without the visibility test. At least
one of -o, --atlas, --ktx2, --three-grid and --apv-grid, each on its own path.)");

    cmd->add_option("volume", c->in, "input volume (.vdb)")->required();
    cmd->add_option("-o,--output", c->out, "output (.nvdb)");
    cmd->add_option("--atlas", c->atlas, "also (or only) write the brick atlas (.tpatlas, half precision, layout in runtime_atlas.hpp)");
    cmd->add_option("--ktx2", c->ktx2,
                    "also (or only) write the atlas as KTX2 3D textures plus volume.json into this new or empty folder (docs/ktx2.md)");
    add_engine_grid_options(cmd, c->grids);
    cmd->add_option("--zstd", c->zstd,
                    "--ktx2, --three-grid, --apv-grid: Zstandard-supercompress every KTX2 file at this level, 1 (fastest) to 22 "
                    "(smallest; 3 is Zstandard's default); 0 (default): uncompressed")
        ->check(CLI::Range(0, 22));
    cmd->add_option("--brick", c->brick, "atlas brick size in probes per edge: 2, 4 (default) or 8")->check(CLI::IsMember({2, 4, 8}));
    cmd->add_option("--precision", c->precision, "half (default: IEEE half with a power-of-two exposure) or float")
        ->check(CLI::IsMember({"float", "half"}));
    cmd->add_option("--basis", c->basis,
                    "tl2 (default: T-vector + SH L2 colour, 6 scalars and 22 quantised bytes, 34 bytes a probe in half), tz "
                    "(T-vector + zonal, 7 scalars), tvec (the 6 T-vector scalars), sh1 (T-vector plus SH L1), sh2 (SH L2 itself: "
                    "T-vector + the 21 other SH L2 coefficients, 27 scalars, 54 bytes a probe in half; decode sh2; not in the atlas) "
                    "or all (T-vector, zonal, tl2, SH L1 and sh2; decode tl2); docs/representations.md compares them")
        ->check(CLI::IsMember({"tz", "tl2", "tvec", "sh1", "sh2", "all"}));
    add_relight_options(cmd, c->relit);
    cmd->add_option("--layers", c->layers,
                    "the light-group layers the .nvdb and the atlas store for runtime relighting (SampleOptions::layer_weights): all "
                    "(default), none, or NAME,NAME,... (the others' light stays in the sum); KTX2 holds the sum alone");
    cmd->add_option("--decode", c->decode,
                    "the decode the runtime applies by default: " + decode_names() +
                        " (default: tl2 with the tl2 bytes, else sh2 with the sh2 scalars, else tz with the zonal scalar, else " +
                        decode_name(kDefaultDecode) + ")");
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    return {
        cmd, [c] {
            ExportOptions eo;
            eo.half = c->precision == "half";
            eo.sh1 = c->basis == "sh1" || c->basis == "all";
            eo.zonal = c->basis == "tz" || c->basis == "all";
            eo.tl2 = c->basis == "tl2" || c->basis == "all";
            eo.sh2 = c->basis == "sh2" || c->basis == "all";
            eo.decode = c->decode;
            eo.brick = c->brick;
            const EngineGridSettings& g = c->grids;
            if (c->out.empty() && c->atlas.empty() && c->ktx2.empty() && g.three.empty() && g.apv.empty())
                throw Error("export: nothing to write: give -o FILE.nvdb, --atlas FILE.tpatlas, --ktx2 FOLDER, --three-grid FOLDER, "
                            "--apv-grid FOLDER or several");
            if (g.three.empty() && g.apv.empty() && (g.spacing > 0 || !g.min.empty() || !g.scene.empty()))
                throw Error("export: --grid-spacing, --grid-min, --grid-max and --scene shape --three-grid and --apv-grid, neither of "
                            "which is given");
            std::vector<NamedPath> outputs;
            if (!c->out.empty()) outputs.push_back({c->out, "--output"});
            if (!c->atlas.empty()) outputs.push_back({c->atlas, "--atlas"});
            check_output_paths({{c->in, "the volume"}}, outputs);
            if (!c->ktx2.empty() && (c->ktx2 == c->in || c->ktx2 == c->out || c->ktx2 == c->atlas))
                throw Error("export --ktx2 " + c->ktx2 + ": is also another input or output; expected a folder of its own");
            for (const auto& [dir, flag] : {std::pair{g.three, "--three-grid"}, std::pair{g.apv, "--apv-grid"}})
                if (!dir.empty() &&
                    (dir == c->in || dir == c->out || dir == c->atlas || dir == c->ktx2 || (dir == g.three && dir == g.apv)))
                    throw Error(std::string("export ") + flag + " " + dir +
                                ": is also another input or output; expected a folder of its own");
            eo.store_layers = c->layers != "none";
            if (eo.store_layers && c->layers != "all") eo.layers = split_names(c->layers, "export --layers");
            ProbeVolume vol = read_volume(c->in);
            if (vol.layer_names.empty() && c->layers != "all" && c->layers != "none")
                throw Error("export --layers " + c->layers + ": " + c->in + " has no light-group layers (bake it with --layers)");
            if (!vol.layer_names.empty() && (!c->ktx2.empty() || !g.three.empty() || !g.apv.empty()) && !c->quiet)
                std::printf("note       KTX2 and the engine grids hold the sum of the volume's %zu light-group layers; the .nvdb (-o) "
                            "and the atlas store the layers themselves\n",
                            vol.layer_names.size());
            if (relights(c->relit)) vol = relight(vol, c->relit, true); // the stored layers relit too
            export_engine_grids(c->in, vol, g, eo.half, c->zstd, c->quiet);
            if (!c->ktx2.empty()) {
                Ktx2Stats ks;
                export_ktx2(vol, c->ktx2, eo, !eo.half, ks, c->zstd);
                if (!c->quiet)
                    std::printf("ktx2       %zu files, %llu bytes%s: the atlas's %llu probes as %s 3D textures, decode %s, exposure "
                                "%g\nwrote      %s/volume.json\n",
                                ks.files.size(), (unsigned long long)ks.bytes, c->zstd ? " (Zstandard)" : "",
                                (unsigned long long)ks.atlas.probes, eo.half ? "RGBA16F" : "RGBA32F", decode_name(ks.atlas.decode),
                                eo.half ? ks.atlas.exposure : 1.0f, c->ktx2.c_str());
            }
            if (!c->atlas.empty()) {
                AtlasStats as;
                export_atlas(vol, c->atlas, eo, as);
                if (eo.sh2 && !c->quiet) std::printf("note       the atlas does not carry the sh2 scalars: written without them\n");
                if (!c->quiet)
                    std::printf(
                        "atlas      %llu probes in %llu bricks of %d^3 (%llu texels), %llu bytes (%.1f bytes per probe), %llu visibility "
                        "entries, %s, half, decode %s, exposure %g\nwrote      %s\n",
                        (unsigned long long)as.probes, (unsigned long long)as.bricks, eo.brick, (unsigned long long)as.texels,
                        (unsigned long long)as.bytes, double(as.bytes) / double(as.probes), (unsigned long long)as.visibility_entries,
                        c->basis.c_str(), decode_name(as.decode), as.exposure, c->atlas.c_str());
                if (as.layers && !c->quiet)
                    std::printf("layers     %llu stored in the atlas, %.1f bytes per probe\n", (unsigned long long)as.layers,
                                double(as.layer_bytes) / double(as.probes));
            }
            if (c->out.empty()) return 0;
            ExportStats xs;
            export_nanovdb(vol, c->out, eo, xs);
            if (!c->quiet) {
                std::printf("exported   %llu probes, %llu bytes (%.1f bytes per probe; payload %.1f), %s, %s, decode %s, exposure %g\n",
                            (unsigned long long)xs.probes, (unsigned long long)xs.bytes, double(xs.bytes) / double(xs.probes),
                            double(xs.payload_bytes) / double(xs.probes), c->basis.c_str(), eo.half ? "half" : "float",
                            decode_name(xs.decode), xs.exposure);
                if (xs.layers)
                    std::printf("layers     %llu stored, %.1f bytes per probe of the payload\n", (unsigned long long)xs.layers,
                                double(xs.layer_bytes) / double(xs.probes));
                if (xs.sky_bytes)
                    std::printf("sky        visibility stored for the runtime's relight_sky (runtime_sky.hpp), %.1f bytes per probe\n",
                                double(xs.sky_bytes) / double(xs.probes));
                std::printf("wrote      %s\n", c->out.c_str());
            }
            return 0;
        }};
}

} // namespace tprobe::cli
