#include "command.hpp"
#include "print.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/compare.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_compare(CLI::App& app, Common& common) {
    struct Settings {
        std::string scene, volume, denoised, format = "md";
        EvalSettings es;
        std::uint32_t rays = 0;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("compare", "accuracy of every representation and decode against tprobe reference");
    cmd->add_option("scene", c->scene, "scene file (.json)")->required();
    cmd->add_option("--volume", c->volume, "a baked volume (.vdb) of this scene; default: bake one");
    cmd->add_option("--denoised", c->denoised, "also measure this denoised volume (.vdb)");
    cmd->add_option("--rays", c->rays, "rays per probe when baking (default: the scene's)")->check(CLI::Range(1u, 1u << 24));
    cmd->add_option("--points", c->es.points, "evaluation points, half at probe centres (default 64)")->check(CLI::Range(std::size_t(1), std::size_t(100000)));
    cmd->add_option("--normals", c->es.normals, "spherical Fibonacci normals per point (default 6)")->check(CLI::Range(1, 1024));
    cmd->add_option("--ref-samples", c->es.ref_samples, "reference samples per lookup (default 4096)");
    cmd->add_option("--format", c->format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    add_threads_option(cmd, common.threads);
    return {cmd, [c] {
                const Scene sc = load_scene(c->scene);
                ProbeVolume vol;
                if (!c->volume.empty()) {
                    vol = read_volume(c->volume);
                } else {
                    BakeOptions bo;
                    bo.rays = c->rays;
                    BakeStats bs;
                    vol = bake(sc, bo, bs);
                }
                EvalSettings es = c->es;
                es.bounces = sc.bake.bounces;
                const std::vector<EvalPoint> pts = make_eval_points(sc, vol, es);
                std::vector<std::pair<std::string, const ProbeVolume*>> vols{{"raw", &vol}};
                ProbeVolume den;
                if (!c->denoised.empty()) {
                    den = read_volume(c->denoised);
                    vols.push_back({"denoised", &den});
                }
                if (c->format == "md")
                    std::printf("%zu lookups, reference %llu samples each (luma of RGB irradiance)\n\n", pts.size(), (unsigned long long)es.ref_samples);
                std::vector<TableRow> rows;
                for (const auto& v : vols)
                    for (Basis b : all_bases()) rows.push_back({v.first, b, measure_error(*v.second, b, pts)});
                print_table(rows, c->format, "volume", true);
                return 0;
            }};
}

} // namespace tprobe::cli
