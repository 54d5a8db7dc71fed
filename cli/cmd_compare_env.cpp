#include "command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/core/sampling.hpp>
#include <tprobe/error.hpp>
#include <tprobe/eval/compare_env.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <cmath>
#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_compare_env(CLI::App& app, Common& common) {
    struct Settings {
        std::vector<std::string> maps;
        EnvCompareSettings ecs;
        float scale = 1.0f;
        double rotation_deg = 0.0;
        std::string format = "md";
        std::vector<float> specular;
        SpecularSettings spec;
        std::vector<float> f0;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd =
        app.add_subcommand("compare-env", "one probe lit by environment maps: every representation against the map's exact irradiance");
    cmd->footer(R"(One probe in empty space lit by each lat-long map (.exr, .hdr): every representation against the
map's exact irradiance, a pixel sum with exact solid angles. The probe is projected exactly from
the pixels, or with --rays N Monte Carlo sampled with the same N rays for every representation.
With --specular ROUGHNESS... the figure is the GGX lobe's outgoing radiance instead (F0 --f0), for
each normal and --views view directions uniform over its hemisphere, against the exact pixel sum
of the lobe times the map; every glossy reconstruction (docs/specular.md) is judged.)");

    cmd->add_option("maps", c->maps, "lat-long environment maps (.exr, .hdr)")->required();
    cmd->add_option("--normals", c->ecs.normals, "spherical Fibonacci normals (default 256)")->check(whole_in(1, 1 << 16));
    cmd->add_option("--rays", c->ecs.rays, "Monte Carlo rays for the probe (default 0: exact projection from the pixels)")
        ->check(whole_in(0, 1u << 24));
    cmd->add_option("--seed", c->ecs.seed, "random seed for --rays")->check(whole_in(0, kMaxSeed));
    cmd->add_option("--scale", c->scale, "radiance scale (default 1)")->check(number_in(0, limits::kMaxRadiance, true));
    cmd->add_option("--rotation", c->rotation_deg, "rotation about +y in degrees (default 0)")
        ->check(number_in(-limits::kMaxAngleDeg, limits::kMaxAngleDeg));
    cmd->add_option("--specular", c->specular,
                    "roughness values: judge the GGX lobe's outgoing radiance instead of irradiance, for each normal and --views view "
                    "directions")
        ->check(CLI::Range(0.0f, 1.0f))
        ->expected(1, 16);
    cmd->add_option("--views", c->spec.views, "view directions per normal for --specular (default 8)")->check(whole_in(1, 1024));
    cmd->add_option("--f0", c->f0, "the lobe's F0 for --specular: one value or R G B, each in [0, 1] (default 1: a white metal)")
        ->check(CLI::Range(0.0f, 1.0f))
        ->expected(1, 3);
    cmd->add_option("--format", c->format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    add_threads_option(cmd, common.threads);
    return {cmd, [c] {
                if (c->f0.size() == 2) throw Error("compare-env: --f0 takes one value or three (R G B), not two");
                if (!c->f0.empty())
                    c->spec.f0 = c->f0.size() == 1 ? Vec3f{c->f0[0], c->f0[0], c->f0[0]} : Vec3f{c->f0[0], c->f0[1], c->f0[2]};
                if (!c->specular.empty()) c->spec.roughness = c->specular;
                std::vector<TableRow> rows;
                std::vector<SpecularTableRow> spec_rows;
                for (const std::string& path : c->maps) {
                    Environment env;
                    env.kind = Environment::Kind::map;
                    env.map = std::make_shared<Image>(load_image(path));
                    env.scale = c->scale;
                    env.rotation = float(std::fmod(double(c->rotation_deg), 360.0) * kPi / 180.0);
                    const EnvProbe probe = make_env_probe(env, c->ecs);
                    const std::string name = path.substr(path.find_last_of('/') + 1);
                    if (c->format == "md")
                        std::printf("%s: %dx%d pixels, r = |v|/Y = %.4f, %s, %d normals%s\n", name.c_str(), env.map->width, env.map->height,
                                    probe.r, c->ecs.rays ? (std::to_string(c->ecs.rays) + " Monte Carlo rays").c_str() : "exact projection",
                                    c->ecs.normals, c->specular.empty() ? "" : (" x " + std::to_string(c->spec.views) + " views").c_str());
                    if (!c->specular.empty()) {
                        for (const SpecularRow& row : compare_env_specular(env, probe, c->spec))
                            spec_rows.push_back({name, row.roughness, row.method, specular_method_basis(row.method), row.figures});
                        continue;
                    }
                    for (const auto& row : compare_env(probe))
                        rows.push_back({name, row.first, row.second});
                }
                if (c->format == "md") std::printf("\n");
                if (!c->specular.empty())
                    print_specular_table(spec_rows, c->format, "map");
                else
                    print_table(rows, c->format, "map", false);
                return 0;
            }};
}

} // namespace tprobe::cli
