#include "command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/scene.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_reference(CLI::App& app, Common& common) {
    struct Settings {
        std::string scene, at, normal = "0,1,0";
        std::uint64_t samples = 65536, seed = 1;
        std::uint32_t bounces = ~0u;
        bool json = false;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("reference", "brute-force irradiance at a point (the ground truth)");
    cmd->footer(R"(Cosine-weighted hemisphere samples through the bake's transport plus the analytic lights exactly,
with the standard error of the mean. A point on a surface is lifted off it on the normal's side.
Memory does not grow with --samples; a progress bar shows on a terminal.)");

    cmd->add_option("scene", c->scene, "scene file (.json)")->required();
    cmd->add_option("--at", c->at, "point X,Y,Z")->required();
    cmd->add_option("--normal", c->normal, "surface normal X,Y,Z (default 0,1,0)");
    cmd->add_option("--samples", c->samples, "cosine-weighted samples (default 65536)")->check(whole_in(1, limits::kMaxReferenceSamples));
    cmd->add_option("--bounces", c->bounces, "diffuse bounces (default: the scene's bake.bounces)")->check(whole_in(0, 1000));
    cmd->add_option("--seed", c->seed, "random seed (default 1)")->check(whole_in(0, kMaxSeed));
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--json", c->json, "print JSON");
    return {cmd, [c] {
                const Scene scene = load_scene(c->scene);
                const Vec3d p = parse_point(c->at, "--at"), n = parse_triple(c->normal, "--normal");
                if (!(length(n) > 0)) throw Error("--normal: expected a non-zero vector, got '" + c->normal + "'");
                const std::uint32_t b = c->bounces == ~0u ? scene.bake.bounces : c->bounces;
                ReferenceResult r;
                {
                    ProgressBar bar("reference", c->json);
                    r = reference_irradiance(scene, p, n, c->samples, b, c->seed, bar.callback());
                }
                if (c->json)
                    print_json({{"irradiance", rgb_json(r.E)}, {"std_error", rgb_json(r.std_error)}, {"samples", r.samples}});
                else
                    std::printf("irradiance %.6g %.6g %.6g\nstd_error  %.3g %.3g %.3g\nsamples    %llu\n", r.E.x, r.E.y, r.E.z,
                                r.std_error.x, r.std_error.y, r.std_error.z, (unsigned long long)r.samples);
                return 0;
            }};
}

} // namespace tprobe::cli
