#include "command.hpp"
#include "http_server.hpp"
#include "options.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/viewer.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

namespace tprobe::cli {
namespace {

namespace fs = std::filesystem;

struct ViewCommand {
    std::string volume, scene, out;
    int port = 8765;
    std::string three_grid; // the fit's name; empty: no three.js grid
    bool quiet = false, any_scene = false;
};

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) {
    g_stop = true;
}

// The page's files: TPROBE_VIEWER_DIR, else share/tprobe/viewer beside the installed binary, else
// the source tree this binary was built from (viewer/page, the runtime's GLSL, viewer's three).
ViewerAssets find_viewer_assets() {
    auto installed = [](const fs::path& d) {
        return ViewerAssets{(d / "page").string(), (d / "runtime_atlas.glsl").string(), (d / "three").string()};
    };
    if (const char* env = std::getenv("TPROBE_VIEWER_DIR"); env && *env) return installed(env);
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        const fs::path share = exe.parent_path().parent_path() / "share" / "tprobe" / "viewer";
        if (fs::exists(share / "page" / "index.html", ec)) return installed(share);
    }
    const fs::path src = TPROBE_VIEWER_SOURCE_DIR;
    return {(src / "viewer" / "page").string(), (src / "include" / "tprobe" / "runtime" / "runtime_atlas.glsl").string(),
            (src / "viewer" / "node_modules" / "three").string()};
}

int run_view(const ViewCommand& c) {
    const ProbeVolume vol = read_volume(c.volume);
    const Scene scene = load_volume_scene(c.volume, vol, c.scene);
    const std::string other = check_volume_scene(volume_scene_hash(vol), c.volume, scene, c.any_scene);
    if (!other.empty()) std::fprintf(stderr, "warning: %s\n", other.c_str());
    const ViewerAssets assets = find_viewer_assets();
    const std::string name = fs::path(c.volume).filename().string();
    ViewerStats st;
    EngineGridOptions three_options; // the valid probes' box at level 0's spacing
    three_options.fit = parse_engine_grid_fit(c.three_grid.empty() ? "lookup" : c.three_grid);
    three_options.fit_scene = &scene;
    const EngineGridOptions* three = c.three_grid.empty() ? nullptr : &three_options;
    if (!c.out.empty()) {
        export_viewer(vol, scene, assets, c.out, name, st, three);
        if (!c.quiet)
            std::printf(
                "wrote      %s: %llu files, %llu bytes (%llu probes, %llu triangles); serve it with any web server and open index.html\n",
                c.out.c_str(), (unsigned long long)st.files, (unsigned long long)st.bytes, (unsigned long long)st.probes,
                (unsigned long long)st.triangles);
        return 0;
    }
    // A folder of our own under the temporary directory, removed when the server stops.
    const fs::path tmp = fs::temp_directory_path();
    std::string made = (tmp / "tprobe-view-XXXXXX").string();
    if (!::mkdtemp(made.data())) throw Error("view: cannot create a folder under " + tmp.string());
    const std::string dir = made + "/site";
    struct Cleanup {
        std::string path;
        ~Cleanup() {
            std::error_code ec;
            fs::remove_all(path, ec);
        }
    } cleanup{made};
    export_viewer(vol, scene, assets, dir, name, st, three);
    StaticServer server(dir, c.port);
    std::signal(SIGINT, on_stop_signal);
    std::signal(SIGTERM, on_stop_signal);
    std::printf("serving    http://127.0.0.1:%d/  (%llu probes, %llu triangles; Ctrl-C stops)\n", server.port(),
                (unsigned long long)st.probes, (unsigned long long)st.triangles);
    std::fflush(stdout);
    server.serve(g_stop);
    if (!c.quiet) std::printf("stopped\n");
    return 0;
}

} // namespace

Command add_view(CLI::App& app, Common& /*common*/) {
    auto c = std::make_shared<ViewCommand>();
    CLI::App* cmd =
        app.add_subcommand("view", "open a baked volume in the browser viewer: the scene lit by its probes, the probes as spheres");
    cmd->footer(R"(Writes what the page needs (the scene as glTF, the probes as the KTX2 export, their records,
the environment, the page and its three.js modules: docs/viewer.md) and serves it on
127.0.0.1 until Ctrl-C; open the printed URL. --out DIR writes the folder instead, for any static
web server (the page needs http://, not file://). The volume must come from the scene (its scene
hash), unless --any-scene.)");
    cmd->add_option("volume", c->volume, "baked volume (.vdb)")->required();
    cmd->add_option("--scene", c->scene, "scene file (.json; default: the one the bake recorded)");
    cmd->add_option("--port", c->port, "port on 127.0.0.1 (default 8765; 0: any free port)")->check(whole_in(0, 65535));
    cmd->add_option("--out", c->out, "write the viewer's folder here (new or empty) and exit, instead of serving it");
    cmd->add_option(
           "--three-grid", c->three_grid,
           "also export the volume as three.js's LightProbeGrid (dense SH L2 at level 0's spacing over the valid probes' box), "
           "fitted as --three-fit says (lookup, lookup-no-visibility or points; docs/engines.md), for the page's three.js lighting")
        ->check(CLI::IsMember({"lookup", "lookup-no-visibility", "points"}));
    cmd->add_flag("--any-scene", c->any_scene, "view a volume baked from another scene (or another version of it), with a warning");
    cmd->add_flag("-q,--quiet", c->quiet, "print only the URL");
    return {cmd, [c] { return run_view(*c); }};
}

} // namespace tprobe::cli
