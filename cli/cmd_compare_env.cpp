#include "command.hpp"
#include "print.hpp"

#include <tprobe/compare_env.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_compare_env(CLI::App& app, Common& common) {
    struct Settings {
        std::vector<std::string> maps;
        EnvCompareSettings ecs;
        float scale = 1.0f, rotation_deg = 0.0f;
        std::string format = "md";
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("compare-env", "one probe lit by environment maps: every representation against the map's exact irradiance");
    cmd->add_option("maps", c->maps, "lat-long environment maps (.exr, .hdr)")->required();
    cmd->add_option("--normals", c->ecs.normals, "spherical Fibonacci normals (default 256)")->check(CLI::Range(1, 1 << 16));
    cmd->add_option("--rays", c->ecs.rays, "Monte Carlo rays for the probe (default 0: exact projection from the pixels)")->check(CLI::Range(0u, 1u << 24));
    cmd->add_option("--seed", c->ecs.seed, "random seed for --rays");
    cmd->add_option("--scale", c->scale, "radiance scale (default 1)")->check(CLI::PositiveNumber);
    cmd->add_option("--rotation", c->rotation_deg, "rotation about +y in degrees (default 0)")->check(CLI::Range(-360.0f, 360.0f));
    cmd->add_option("--format", c->format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    add_threads_option(cmd, common.threads);
    return {cmd, [c] {
                std::vector<TableRow> rows;
                for (const std::string& path : c->maps) {
                    Environment env;
                    env.kind = Environment::Kind::map;
                    env.map = std::make_shared<Image>(load_image(path));
                    env.scale = c->scale;
                    env.rotation = float(c->rotation_deg * kPi / 180.0);
                    const EnvProbe probe = make_env_probe(env, c->ecs);
                    const std::string name = path.substr(path.find_last_of('/') + 1);
                    if (c->format == "md")
                        std::printf("%s: %dx%d pixels, r = |v|/Y = %.4f, %s, %d normals\n", name.c_str(), env.map->width, env.map->height, probe.r,
                                    c->ecs.rays ? (std::to_string(c->ecs.rays) + " Monte Carlo rays").c_str() : "exact projection", c->ecs.normals);
                    for (const auto& row : compare_env(probe)) rows.push_back({name, row.first, row.second});
                }
                if (c->format == "md") std::printf("\n");
                print_table(rows, c->format, "map", false);
                return 0;
            }};
}

} // namespace tprobe::cli
