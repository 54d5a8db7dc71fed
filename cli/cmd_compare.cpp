#include "command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/error.hpp>
#include <tprobe/eval/compare.hpp>
#include <tprobe/eval/compare_env.hpp>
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
        bool any_scene = false;
        std::vector<float> specular, f0;
        SpecularEvalSettings spec;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("compare", "accuracy of every representation and decode against tprobe reference");
    cmd->footer(R"(Evaluates every representation and decode at --points positions x --normals directions against
tprobe reference: RMSE, relative RMSE with its 95% bootstrap interval, sMAPE, max error and bias
on luma, RGB relative RMSE, colour error (the mean angle between RGB vectors), and the error at
probe centres and between them. The positions are a stratified random sample (--seed) of every
valid surface-band probe centre and every midpoint between visible neighbours: the brightest
quarter taken whole, the rest drawn from 8 strata by brightness, so the figures estimate the whole
population's and vary little with the seed. Volumes must
come from this scene (their scene hash), unless --any-scene. With --specular ROUGHNESS... each lookup is
instead a virtual GGX surface (F0 --f0) seen from a random direction over its normal's hemisphere:
its outgoing radiance, by every glossy reconstruction (docs/specular.md), against a path-traced
reference that draws the lobe's visible normals (--ref-samples per lookup and roughness).)");

    cmd->add_option("scene", c->scene, "scene file (.json)")->required();
    cmd->add_option("--volume", c->volume, "a baked volume (.vdb) of this scene; default: bake one");
    cmd->add_option("--denoised", c->denoised, "also measure this denoised volume (.vdb) of this scene");
    cmd->add_flag("--any-scene", c->any_scene, "measure volumes baked from another scene (or another version of it) too, with a warning");
    cmd->add_option("--rays", c->rays, "rays per probe when baking (default: the scene's)")->check(whole_in(1, 1u << 24));
    cmd->add_option("--points", c->es.points,
                    "evaluation points drawn at random, half at probe centres, half between visible neighbours (default 1024)")
        ->check(whole_in(1, 100000));
    cmd->add_option("--normals", c->es.normals, "spherical Fibonacci normals per point (default 6)")->check(whole_in(1, 1024));
    cmd->add_option("--ref-samples", c->es.ref_samples, "reference samples per lookup (default 4096)")
        ->check(whole_in(1, std::uint64_t(1) << 30));
    cmd->add_option("--seed", c->es.seed, "random seed of the point set and the reference (default 1)")->check(whole_in(0, kMaxSeed));
    cmd->add_option("--specular", c->specular, "roughness values: judge the GGX lobe's outgoing radiance instead of irradiance")
        ->check(CLI::Range(0.0f, 1.0f))
        ->expected(1, 16);
    cmd->add_option("--f0", c->f0, "the lobe's F0 for --specular: one value or R G B, each in [0, 1] (default 1: a white metal)")
        ->check(CLI::Range(0.0f, 1.0f))
        ->expected(1, 3);
    cmd->add_option("--format", c->format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    add_threads_option(cmd, common.threads);
    return {cmd, [c] {
                const Scene sc = load_scene(c->scene);
                EvalSettings es = c->es;
                es.bounces = sc.bake.bounces;
                const bool glossy = !c->specular.empty();
                SpecularEvalSettings spec = c->spec;
                if (c->f0.size() == 2) throw Error("compare: --f0 takes one value or three (R G B), not two");
                if (!c->f0.empty()) spec.f0 = c->f0.size() == 1 ? Vec3f{c->f0[0], c->f0[0], c->f0[0]} : Vec3f{c->f0[0], c->f0[1], c->f0[2]};
                if (glossy) spec.roughness = c->specular, spec.ref_samples = es.ref_samples;
                es.irradiance_reference = !glossy;
                check_eval_settings(es); // before any bake or read
                std::vector<std::string> warnings;
                auto read_checked = [&](const std::string& path) {
                    ProbeVolume v = read_volume(path);
                    const std::string w = check_volume_scene(volume_scene_hash(v), path, sc, c->any_scene);
                    if (!w.empty()) warnings.push_back(w);
                    return v;
                };
                ProbeVolume vol;
                if (!c->volume.empty()) {
                    vol = read_checked(c->volume);
                } else {
                    BakeOptions bo;
                    bo.rays = c->rays;
                    BakeStats bs;
                    vol = bake(sc, bo, bs);
                }
                ProbeVolume den;
                if (!c->denoised.empty()) den = read_checked(c->denoised);
                std::vector<EvalPoint> pts;
                {
                    ProgressBar bar("reference", c->format != "md");
                    es.progress = bar.callback();
                    pts = make_eval_points(sc, vol, es);
                }
                std::vector<SpecularEvalPoint> spts;
                if (glossy) {
                    ProgressBar bar("reference", c->format != "md");
                    spts = make_specular_points(sc, pts, spec, es.bounces, es.seed, bar.callback());
                }
                std::vector<std::pair<std::string, const ProbeVolume*>> vols{{"raw", &vol}};
                if (!c->denoised.empty()) vols.push_back({"denoised", &den});
                for (const std::string& w : warnings)
                    std::fprintf(stderr, "warning: %s\n", w.c_str());
                if (glossy) {
                    if (c->format == "md")
                        std::printf(
                            "%zu lookups (%zu points drawn with seed %llu x %d normals, one view each), reference %llu samples each "
                            "(luma of the lobe's RGB outgoing radiance); [lo, hi]: the relative RMSE's 95%% bootstrap interval over "
                            "the points\n\n",
                            spts.size(), pts.empty() ? std::size_t(0) : std::size_t(pts.back().position + 1), (unsigned long long)es.seed,
                            es.normals, (unsigned long long)spec.ref_samples);
                    std::vector<SpecularTableRow> rows;
                    for (const auto& v : vols)
                        for (const SpecularRow& r : measure_specular(*v.second, spts, spec))
                            rows.push_back({v.first, r.roughness, r.method, specular_method_basis(r.method), r.figures});
                    print_specular_table(rows, c->format, "volume");
                    return 0;
                }
                if (c->format == "md") {
                    const std::size_t positions = pts.empty() ? 0 : pts.back().position + 1;
                    std::printf("%zu lookups (%zu points drawn with seed %llu x %d normals), reference %llu samples each (luma of RGB "
                                "irradiance); [lo, hi]: the relative RMSE's 95%% bootstrap interval over the points\n\n",
                                pts.size(), positions, (unsigned long long)es.seed, es.normals, (unsigned long long)es.ref_samples);
                }
                std::vector<TableRow> rows;
                for (const auto& v : vols)
                    for (Basis b : all_bases())
                        rows.push_back({v.first, b, measure_error(*v.second, b, pts)});
                print_table(rows, c->format, "volume", true);
                return 0;
            }};
}

} // namespace tprobe::cli
