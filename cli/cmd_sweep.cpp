#include "command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/sweep.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/scene.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>

namespace tprobe::cli {
namespace {

struct SweepCommand {
    std::string scene_path, out = "sweep";
    SweepSettings s;
    std::vector<std::string> denoise{"off", "on"};
    bool quiet = false;
};

int run_sweep(const SweepCommand& c) {
    const std::string &scene_path = c.scene_path, &out = c.out;
    const bool quiet = c.quiet;
    SweepSettings s = c.s;
    const std::vector<std::string>& denoise = c.denoise;
    s.denoise.clear();
    for (const std::string& d : denoise)
        s.denoise.push_back(d == "on");
    const Scene scene = load_scene(scene_path);
    s.eval.bounces = scene.bake.bounces;
    check_eval_settings(s.eval);
    check_output_folder({out, "-o"});
    std::error_code ec;
    if (std::filesystem::is_directory(out, ec))
        check_output_paths(scene_inputs(scene_path, scene), {{out + "/sweep.csv", "-o's sweep.csv"},
                                                             {out + "/sweep.svg", "-o's sweep.svg"},
                                                             {out + "/sweep-centres.svg", "-o's sweep-centres.svg"}});
    const std::vector<SweepRow> rows = sweep(scene, s, [&](const std::string& line) {
        if (!quiet) std::fprintf(stderr, "sweep      %s\n", line.c_str());
    });
    const std::string name = scene_path.substr(scene_path.find_last_of('/') + 1);
    write_sweep_files(rows, out, name);
    if (quiet) return 0;
    std::printf("| rays | denoise | target | seconds |");
    const std::vector<Basis> shown{Basis::tvec_ahd,   Basis::tvec_geomerics,
                                   Basis::tvec_blend, Basis::tvec_hallucinated,
                                   Basis::tz,         Basis::tl2,
                                   Basis::sh1_linear, Basis::sh1_geomerics,
                                   Basis::zh3,        Basis::sh2};
    for (Basis b : shown)
        std::printf(" %s |", basis_name(b));
    std::printf("\n| --- | --- | --- | --- |");
    for (size_t i = 0; i < shown.size(); ++i)
        std::printf(" --- |");
    std::printf("\n");
    for (size_t i = 0; i < rows.size(); i += all_bases().size()) {
        const SweepRow& r = rows[i];
        std::printf("| %u | %s | %g | %.2f |", r.rays, r.denoised ? "on" : "off", r.target_error, r.seconds);
        for (Basis b : shown)
            for (size_t k = i; k < i + all_bases().size(); ++k)
                if (rows[k].basis == b) std::printf(" %.4f |", rows[k].error.rel_rmse);
        std::printf("\n");
    }
    std::printf("\ncheapest setting reaching a relative RMSE of 5%% and 2%% (overall; at probe centres):\n");
    auto describe = [](const SweepRow* r) {
        if (!r) return std::string("not reached");
        char b[96];
        std::snprintf(b, sizeof b, "%u rays%s%s, %.2fs", r->rays, r->denoised ? " denoised" : "",
                      r->target_error > 0 ? (" target " + std::to_string(r->target_error).substr(0, 5)).c_str() : "", r->seconds);
        return std::string(b);
    };
    for (Basis b : shown)
        std::printf("  %-14s 5%%: %s; %s   2%%: %s; %s\n", basis_name(b), describe(cheapest_reaching(rows, b, 0.05)).c_str(),
                    describe(cheapest_reaching(rows, b, 0.05, true)).c_str(), describe(cheapest_reaching(rows, b, 0.02)).c_str(),
                    describe(cheapest_reaching(rows, b, 0.02, true)).c_str());
    std::printf("wrote      %s/sweep.csv, %s/sweep.svg, %s/sweep-centres.svg\n", out.c_str(), out.c_str(), out.c_str());
    return 0;
}

} // namespace

Command add_sweep(CLI::App& app, Common& common) {
    auto c = std::make_shared<SweepCommand>();
    CLI::App* cmd = app.add_subcommand(
        "sweep", "bake at several settings, time each and measure every representation's error: the speed/accuracy trade");
    cmd->footer(R"(Bakes at every setting, times it (placement + tracing + denoising) and measures every
representation as compare does at one set of points; writes DIR/sweep.csv, DIR/sweep.svg and
DIR/sweep-centres.svg (relative RMSE against seconds, log-log) and prints the cheapest setting
reaching 5% and 2%.)");

    cmd->add_option("scene", c->scene_path, "scene file (.json)")->required();
    cmd->add_option("--rays", c->s.rays, "rays per probe, comma-separated (default 16,32,...,1024)")
        ->delimiter(',')
        ->check(whole_in(1, 1u << 24));
    cmd->add_option("--denoise", c->denoise, "off, on or off,on (default)")->delimiter(',')->check(CLI::IsMember({"off", "on"}));
    cmd->add_option("--linear-iterations", c->s.denoise_options.linear_iterations,
                    "denoised rows: a-trous iterations that fit a linear trend (default 2; 0: the weighted mean throughout)")
        ->check(whole_in(0, 8));
    cmd->add_option("--target-error", c->s.target_errors, "0 (uniform, default) and/or variance-driven targets, comma-separated")
        ->delimiter(',')
        ->check(number_in(0, 1));
    cmd->add_option("--spacing", c->s.spacing, "probe spacing (default: the scene's)")->check(number_in(0, limits::kMaxCoordinate));
    cmd->add_option("--points", c->s.eval.points, "evaluation points (default 1024)")->check(whole_in(1, 100000));
    cmd->add_option("--normals", c->s.eval.normals, "normals per point (default 6)")->check(whole_in(1, 1024));
    cmd->add_option("--ref-samples", c->s.eval.ref_samples, "reference samples per lookup (default 4096)")
        ->check(whole_in(1, std::uint64_t(1) << 30));
    cmd->add_option("-o,--out", c->out, "output folder for sweep.csv, sweep.svg, sweep-centres.svg (default ./sweep)");
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    return {cmd, [c] { return run_sweep(*c); }};
}

} // namespace tprobe::cli
