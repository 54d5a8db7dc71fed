#include "bake_command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/core/guiding.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/error.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <unistd.h>

namespace tprobe::cli {
namespace {

std::atomic<bool> g_cancel{false}; // set from the signal handler (lock-free, so async-signal-safe)
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

ShardSpec parse_shard(const std::string& s) {
    ShardSpec sh;
    unsigned long i = 0, n = 0;
    char extra = 0;
    if (std::sscanf(s.c_str(), "%lu/%lu%c", &i, &n, &extra) != 2 || n == 0 || i >= n || n > 1000000)
        throw Error("--shard '" + s + "': expected I/N with 0 <= I < N (shard I of N)");
    sh.index = std::uint32_t(i), sh.count = std::uint32_t(n);
    return sh;
}

} // namespace

int run_bake(const BakeCommand& c, const Baker& baker) {
    const std::string& scene_path = c.scene_path;
    const std::string& out = c.out;
    const bool quiet = c.quiet;
    const DenoiseOptions* dn = c.denoise ? &c.dn : nullptr;
    BakeOptions opt = c.opt;
    if (opt.sky_visibility) opt.layers = true;
    Scene scene = load_scene(scene_path);
    if (c.levels == "auto")
        scene.probes.levels = 0;
    else if (!c.levels.empty())
        scene.probes.levels = std::stoi(c.levels); // checked by the option's validator
    if (c.level_ratio) scene.probes.level_ratio = c.level_ratio;
    opt = resolve_options(scene, opt);
    const bool sharded = !c.shard.empty();
    const ShardSpec shard = sharded ? parse_shard(c.shard) : ShardSpec{};
    if (sharded && dn) throw Error("--shard with --denoise: denoise when merging (tprobe merge --denoise), where every probe is there");
    // Everything that could refuse the result is checked before the tracing starts.
    if (dn) check_denoise_options(*dn);
    std::vector<NamedPath> outputs{{out, "--output"}};
    if (!opt.checkpoint_dir.empty()) {
        check_output_folder({opt.checkpoint_dir, "--checkpoint"});
        std::error_code ec;
        if (std::filesystem::is_directory(opt.checkpoint_dir, ec))
            outputs.push_back({checkpoint_path(opt.checkpoint_dir), "--checkpoint's file"});
    }
    check_output_paths(scene_inputs(scene_path, scene), outputs);
    const auto t0 = std::chrono::steady_clock::now();
    const bool tty = !quiet && isatty(STDERR_FILENO);
    if (tty)
        opt.progress = [t0](std::uint64_t d, std::uint64_t t, std::uint64_t r) {
            print_progress(d, t, r, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        };
    if (opt.resume && opt.checkpoint_dir.empty()) throw Error("--resume needs --checkpoint DIR (the folder the interrupted bake saved to)");
    // SIGINT/SIGTERM ask the bake to stop; it saves a checkpoint and throws Interrupted. A second
    // signal falls through to the default action (SA_RESETHAND), for a user who really means it.
    struct sigaction sa {};
    sa.sa_handler = [](int) { g_cancel.store(true); };
    sa.sa_flags = SA_RESETHAND;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    opt.cancel = &g_cancel;
    BakeStats st;
    if (sharded) {
        bake_shard(scene, opt, shard, out, st);
        if (tty) std::fprintf(stderr, "\n");
        remove_checkpoint(opt);
        if (!quiet) {
            for (const std::string& w : st.warnings)
                std::printf("warning    %s\n", w.c_str());
            if (st.resumed_probes)
                std::printf("resumed    %llu probes from %s\n", (unsigned long long)st.resumed_probes,
                            checkpoint_path(opt.checkpoint_dir).c_str());
            std::printf("shard      %u of %u: the tiles t with t mod %u = %u (tiles of %u probes; %llu probes placed)\n", shard.index,
                        shard.count, shard.count, shard.index, opt.tile_probes, (unsigned long long)st.placement.candidates);
            std::printf("time       placement %.2fs, tracing %.2fs: %.2f Mrays/s\n", st.seconds_placement, st.seconds_trace,
                        st.seconds_trace > 0 ? double(st.rays_traced) / st.seconds_trace * 1e-6 : 0.0);
            std::printf("memory     peak %.1f MiB\n", double(peak_rss_bytes()) / 1048576.0);
            std::printf("wrote      %s (a partial bake: tprobe merge makes the volume from every shard's)\n", out.c_str());
        }
        return 0;
    }
    ProbeVolume vol;
    if (!baker(scene, opt, vol, st)) return 0; // another process writes the volume
    if (tty) std::fprintf(stderr, "\n");
    DenoiseStats ds;
    if (dn) denoise_in_place(vol, *dn, ds);
    write_volume(vol, out);
    remove_checkpoint(opt);
    if (!quiet) print_bake_summary(scene_path, scene, opt, vol, st, dn ? &ds : nullptr, out);
    return 0;
}

void remove_checkpoint(const BakeOptions& opt) {
    if (opt.checkpoint_dir.empty()) return;
    std::error_code ec;
    std::filesystem::remove(checkpoint_path(opt.checkpoint_dir), ec); // the output is in place: the checkpoint is spent
}

void print_bake_summary(const std::string& scene_path, const Scene& scene, const BakeOptions& opt, const ProbeVolume& vol,
                        const BakeStats& st, const DenoiseStats* dn, const std::string& out) {
    {
        const auto& p = st.placement;
        if (st.resumed_probes)
            std::printf("resumed    %llu probes from %s\n", (unsigned long long)st.resumed_probes,
                        checkpoint_path(opt.checkpoint_dir).c_str());
        for (const std::string& w : st.warnings)
            std::printf("warning    %s\n", w.c_str());
        if (scene.degenerate_triangles)
            std::printf("warning    %zu zero-area (degenerate) triangles were dropped\n", scene.degenerate_triangles);
        std::printf("scene      %s (%zu triangles, hash %s)\n", scene_path.c_str(), scene.triangle_count(),
                    vol.meta.at("scene_hash").c_str());
        if (!vol.layer_names.empty()) std::printf("layers     %s\n", layer_summary(vol).c_str());
        std::printf("probes     spacing %g: %llu candidates, %llu valid, %llu invalid, %llu relocated\n", opt.spacing,
                    (unsigned long long)p.candidates, (unsigned long long)p.valid, (unsigned long long)p.invalid,
                    (unsigned long long)p.relocated);
        const std::uint64_t level0 = p.level_candidates.empty() ? p.candidates : p.level_candidates[0];
        std::printf("sparsity   %llu probes at spacing %g where a dense grid over the same region holds %.0f (%.1f%%)\n",
                    (unsigned long long)level0, opt.spacing, p.dense_voxels,
                    p.dense_voxels > 0 ? 100.0 * double(level0) / p.dense_voxels : 0.0);
        if (p.levels > 1) {
            std::printf("levels    ");
            for (int l = 0; l < p.levels; ++l)
                std::printf("%s %d: spacing %g, %llu probes (%llu valid)", l ? ";" : "", l, vol.spacing_at(l),
                            (unsigned long long)p.level_candidates[size_t(l)], (unsigned long long)p.level_valid[size_t(l)]);
            std::printf("\n");
        }
        if (p.refined)
            std::printf("refined    %llu probes added where coarse probes' light differs by more than %g (probes.refine), in open space\n",
                        (unsigned long long)p.refined, scene.probes.refine);
        if (p.two_sided_solid_parts + p.two_sided_sheet_parts)
            std::printf("two-sided  %llu parts bound solids (wound as authored); %llu parts are sheets: %llu triangles face the scene, "
                        "%llu are open on both sides, %llu kept as wound (nothing on either side)\n",
                        (unsigned long long)p.two_sided_solid_parts, (unsigned long long)p.two_sided_sheet_parts,
                        (unsigned long long)p.two_sided_sheet_triangles_facing, (unsigned long long)p.two_sided_sheet_triangles_open,
                        (unsigned long long)p.two_sided_sheet_triangles_as_wound);
        if (p.two_sided_lit_rooms)
            std::printf("two-sided  %llu closed parts read as rooms, not solids: an emitter lies inside each\n",
                        (unsigned long long)p.two_sided_lit_rooms);
        std::printf("rays       %u per probe, %u bounces, seed %llu: %llu rays traced, %llu samples rejected\n", opt.rays, opt.bounces,
                    (unsigned long long)opt.seed, (unsigned long long)st.rays_traced, (unsigned long long)st.rejected_samples);
        if (st.rejected_samples)
            std::printf("warning    %llu samples were NaN, infinite or negative and were left out: the probes they belong to read darker "
                        "than the scene is\n",
                        (unsigned long long)st.rejected_samples);
        if (opt.guiding > 0)
            std::printf("guiding    %g of each probe's rays after its first batch drawn towards the light its earlier samples measured\n",
                        opt.guiding);
        std::printf("error      relative standard error of Y per probe: median %.4f, 90%% %.4f, worst %.4f\n", st.rel_err_p50,
                    st.rel_err_p90, st.rel_err_max);
        if (opt.target_error > 0) {
            const double uniform = st.uniform_equivalent_rays * double(p.valid);
            std::printf("adaptive   target %.4g: %llu samples (%.1f per probe, cap %u); a uniform budget reaching the same worst error "
                        "needs about %.0f per probe (%.3g samples): %.1fx the rays, about %.2fs more tracing\n",
                        opt.target_error, (unsigned long long)st.probe_samples, p.valid ? double(st.probe_samples) / double(p.valid) : 0.0,
                        opt.rays, st.uniform_equivalent_rays, uniform, st.probe_samples ? uniform / double(st.probe_samples) : 0.0,
                        st.probe_samples ? st.seconds_trace * (uniform / double(st.probe_samples) - 1) : 0.0);
        }
        std::printf("time       placement %.2fs, tracing %.2fs: %.2f Mrays/s, %.0f probes/s\n", st.seconds_placement, st.seconds_trace,
                    st.seconds_trace > 0 ? double(st.rays_traced) / st.seconds_trace * 1e-6 : 0.0,
                    st.seconds_trace > 0 ? double(p.valid) / st.seconds_trace : 0.0);
        if (!vol.sky_group.empty())
            std::printf("sky        visibility of %d cells a probe: %.2fs of the tracing\n", kSkyCells, st.seconds_sky);
        const double per_probe =
            p.candidates ? double(st.rss_baked > st.rss_scene ? st.rss_baked - st.rss_scene : 0) / double(p.candidates) : 0;
        std::printf("memory     scene %.1f MiB, baking +%.0f bytes per probe, peak %.1f MiB\n", double(st.rss_scene) / 1048576.0, per_probe,
                    double(peak_rss_bytes()) / 1048576.0);
        if (dn) print_denoise(*dn);
        std::printf("wrote      %s\n", out.c_str());
    }
}

void add_bake_options(CLI::App* cmd, BakeCommand* c, Common& common) {
    cmd->add_option("scene", c->scene_path, "scene file (.json)")->required();
    cmd->add_option("-o,--output", c->out, "output volume (.vdb)")->required();
    cmd->add_option("--rays", c->opt.rays, "rays per probe (default: the scene's bake.rays)")->check(whole_in(1, 1u << 24));
    cmd->add_option("--bounces", c->opt.bounces, "diffuse bounces (default: the scene's bake.bounces)")->check(whole_in(0, 1000));
    cmd->add_option("--spacing", c->opt.spacing, "probe spacing in scene units (default: the scene's)")
        ->check(number_in(0, limits::kMaxCoordinate, true));
    cmd->add_option("--levels", c->levels,
                    "probe levels, fine near surfaces to coarse in open space: 1 to 8, or auto (default: the scene's probes.levels)")
        ->check(CLI::IsMember({"auto", "1", "2", "3", "4", "5", "6", "7", "8"}));
    cmd->add_option("--level-ratio", c->level_ratio, "spacing ratio between levels (default: the scene's probes.level_ratio)")
        ->check(whole_in(2, 4));
    cmd->add_option("--seed", c->opt.seed, "random seed (default: the scene's bake.seed)")->check(whole_in(0, kMaxSeed));
    cmd->add_option("--target-error", c->opt.target_error,
                    "variance-driven sampling: add rays to probes whose relative standard error of Y exceeds this, up to --rays")
        ->check(number_in(0, 1));
    cmd->add_option("--guiding", c->opt.guiding,
                    "share of each probe's rays after its first batch drawn towards the light its T-vector measured, 0 (uniform) to 0.9 "
                    "(default: the scene's bake.guiding)")
        ->check(number_in(0, kMaxGuiding));
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    cmd->add_option("--checkpoint", c->opt.checkpoint_dir,
                    "save progress in this folder (every --checkpoint-interval seconds and on Ctrl-C / SIGTERM)");
    cmd->add_flag("--resume", c->opt.resume, "continue from the checkpoint in --checkpoint (bit-identical to an uninterrupted bake)");
    cmd->add_option("--checkpoint-interval", c->opt.checkpoint_seconds, "seconds between checkpoints (default 30)")
        ->check(number_in(0.05, 86400));
    cmd->add_flag("--denoise", c->denoise,
                  "denoise the volume before writing it: far less noise at few rays, some bias where light changes faster than the noise "
                  "(docs/denoising.md)");
    add_denoise_options(cmd, c->dn);
    cmd->add_option("--tile-probes", c->opt.tile_probes,
                    "probes per tile, the unit --shard and tprobe-mpi hand out (default 4096; results do not depend on it)")
        ->check(whole_in(1, 1u << 30));
    cmd->add_flag("--layers", c->opt.layers,
                  "also record each light group's share of every probe, from the same paths (the scene's lights[].group, materials' "
                  "group, environment.group); query --weights and export --weights relight from them (README, Relighting)");
    cmd->add_flag("--sky-visibility", c->opt.sky_visibility,
                  "with --layers (implied) and an environment, also trace what each probe sees of the sky (512 rays a probe), so that "
                  "query --sky and export --sky can swap the environment for another map (docs/relighting.md)");
}

Command add_bake(CLI::App& app, Common& common) {
    auto c = std::make_shared<BakeCommand>();
    CLI::App* cmd = app.add_subcommand("bake", "bake a scene's probes into a .vdb volume");
    cmd->footer(R"(Places probes (fine near surfaces, coarser levels over the rest of the bounds), traces them and
writes one .vdb (grids and metadata: include/tprobe/volume_io.hpp; OpenVDB's vdb_print reads it).
A progress bar on a terminal; then a summary: probe counts, the dense grid they replace, rays,
the error per probe, time and memory.
  --denoise            filters the volume before writing it (see tprobe denoise --help)
  --target-error E     each probe starts with max(16, rays/16) samples and doubles them while its
                       relative standard error of Y exceeds E, up to --rays
  --guiding G          after a probe's first batch, the share G of its rays is drawn from a lobe
                       around the direction its light came from (unbiased; docs/tvector.md)
  --checkpoint DIR     saves finished probes to DIR/bake.ckpt every --checkpoint-interval seconds
                       and on Ctrl-C or SIGTERM (exit status 130); --resume continues from it and
                       gives the bytes an uninterrupted bake gives
  --shard I/N          bakes the tiles t with t mod N = I into a partial file; tprobe merge makes
                       the volume from all N (docs/cluster.md)
The output is checked before any tracing: it must not be the scene or a file the scene reads,
nor a device, FIFO or folder, and its folder must take a new file.)");

    add_bake_options(cmd, c.get(), common);
    cmd->add_option("--shard", c->shard,
                    "bake only shard I of N (I/N, from 0) into a partial bake file at --output; tprobe merge makes the volume from all N")
        ->type_name("I/N");
    return {cmd, [c] {
                return run_bake(*c, [](const Scene& scene, const BakeOptions& opt, ProbeVolume& vol, BakeStats& st) {
                    vol = bake(scene, opt, st);
                    return true;
                });
            }};
}

} // namespace tprobe::cli
