#include "bake_command.hpp"
#include "print.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_merge(CLI::App& app, Common& common) {
    struct Settings {
        std::vector<std::string> parts;
        std::string out, scene_path;
        bool quiet = false, denoise = false;
        DenoiseOptions dn;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("merge", "make the volume of a sharded bake from every shard's partial bake (bake --shard I/N)");
    cmd->footer(R"(The volume of a sharded bake from every shard's partial, in any order: byte-identical to the
single-process bake (with --denoise, to bake --denoise). Settings come from the partials, the
scene from the path they recorded unless --scene names it. Partials of another bake, a missing
or repeated shard, or a damaged file are refused by name.)");

    cmd->add_option("parts", c->parts, "partial bake files, one per shard, in any order")->required();
    cmd->add_option("-o,--output", c->out, "output volume (.vdb)")->required();
    cmd->add_option("--scene", c->scene_path, "the scene file (default: the path the shards were baked with)");
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    cmd->add_flag("--denoise", c->denoise,
                  "denoise the volume before writing it: far less noise at few rays, some bias where light changes faster than the noise "
                  "(docs/denoising.md)");
    add_denoise_options(cmd, c->dn);
    return {cmd, [c] {
                // Every setting comes from the partials, so the merge redoes exactly their bake.
                const PartialInfo info = read_partial_info(c->parts[0]);
                const std::string scene_path = c->scene_path.empty() ? info.scene_file : c->scene_path;
                Scene scene = load_scene(scene_path);
                const DenoiseOptions& dn = c->dn;
                if (c->denoise) check_denoise_options(dn);
                std::vector<NamedPath> inputs = scene_inputs(scene_path, scene);
                for (const std::string& part : c->parts)
                    inputs.push_back({part, "a partial bake"});
                check_output_paths(inputs, {{c->out, "--output"}});
                scene.probes.levels = info.levels;
                scene.probes.level_ratio = info.level_ratio;
                scene.path = info.scene_file; // as the shards recorded it (the volume's metadata names it)
                BakeOptions opt = info.options;
                BakeStats st;
                ProbeVolume vol = merge_partials(scene, opt, c->parts, st);
                DenoiseStats ds;
                if (c->denoise) denoise_in_place(vol, dn, ds);
                write_volume(vol, c->out);
                if (!c->quiet) {
                    std::printf("merged     %zu partial bakes (%u shards)\n", c->parts.size(), info.shard.count);
                    print_bake_summary(scene_path, scene, opt, vol, st, c->denoise ? &ds : nullptr, c->out);
                }
                return 0;
            }};
}

} // namespace tprobe::cli
