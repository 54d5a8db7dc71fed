#include "command.hpp"
#include "options.hpp"
#include "print.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/render.hpp>
#include <tprobe/export.hpp>
#include <tprobe/image.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/runtime/runtime_file.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>
#include <vector>

namespace tprobe::cli {
namespace {

struct RenderCommand {
    std::string scene_path, nvdb, camera_name, look_from, look_at, out, decode, weights, specular;
    double fov = 45;
    RenderOptions ro;
    std::uint32_t bounces = ~0u; // the scene's, resolved once it is loaded
    bool reference = false, diff = false, quiet = false, no_visibility = false, no_backface = false, any_scene = false;
    int diff_block = kDefaultErrorBlock;
};

// The files a render writes: OUT.exr and OUT.png, and with the reference OUT-reference.* and
// OUT-diff.png.
std::vector<NamedPath> render_outputs(const RenderCommand& c, const std::string& base) {
    std::vector<NamedPath> out{{base + ".exr", "--output"}, {base + ".png", "--output's .png"}};
    if (!c.nvdb.empty() && (c.reference || c.diff))
        out.insert(out.end(), {{base + "-reference.exr", "--reference's image"}, {base + "-reference.png", "--reference's .png"}});
    if (!c.nvdb.empty() && c.diff) out.push_back({base + "-diff.png", "--diff's image"});
    return out;
}

int run_render(const RenderCommand& c) {
    const std::string &scene_path = c.scene_path, &nvdb = c.nvdb, &camera_name = c.camera_name, &from = c.look_from, &at = c.look_at,
                      &out = c.out;
    const bool reference = c.reference, diff = c.diff, quiet = c.quiet;
    const double fov = c.fov;
    const Scene scene = load_scene(scene_path);
    // The path-traced reference's scene: with --weights, each light group's power times its weight.
    Scene relit = scene;
    if (!c.weights.empty()) scale_light_groups(relit, parse_layer_weights(c.weights, scene.light_groups));
    RenderOptions ro = c.ro;
    ro.bounces = c.bounces == ~0u ? scene.bake.bounces : c.bounces;
    ro.lookup.visibility = !c.no_visibility;
    ro.lookup.backface_weight = !c.no_backface;
    if (!c.decode.empty()) {
        ro.lookup.decode = int(parse_decode(c.decode, "render: --decode"));
    }
    if (!c.specular.empty()) {
        int m = 0;
        while (m < specular::kMethodCount && c.specular != specular::kMethodNames[m])
            ++m;
        ro.lookup.specular = m; // CLI::IsMember checked the name
    }
    Camera cam;
    if (!camera_name.empty()) {
        bool found = false;
        std::string names;
        for (const auto& named : scene.cameras) {
            names += (names.empty() ? "" : ", ") + named.first;
            if (named.first == camera_name) cam = named.second, found = true;
        }
        if (!found)
            throw Error(scene_path + ": --camera: no camera named '" + camera_name +
                        "' (the scene has: " + (names.empty() ? "none" : names) + ")");
    } else {
        if (from.empty() || at.empty()) throw Error("render: give --camera NAME or both --look-from and --look-at");
        cam.from = parse_point(from, "--look-from");
        cam.at = parse_point(at, "--look-at");
        cam.fov_deg = fov;
        if (!(length(cam.at - cam.from) > 0)) throw Error("render: --look-from and --look-at must differ");
    }
    const bool traces_reference = nvdb.empty() || reference || diff;
    const double paths = double(ro.width) * double(ro.height) * double(ro.reference_spp);
    if (traces_reference && paths > double(limits::kMaxReferenceSamples))
        throw Error("render: --width x --height x --spp = " + std::to_string(std::uint64_t(paths)) + " reference paths, beyond the " +
                    std::to_string(limits::kMaxReferenceSamples) + " one run may trace; lower --spp or the size");
    const std::string base = strip_extension(out);
    std::vector<NamedPath> inputs = scene_inputs(scene_path, scene);
    if (!nvdb.empty()) inputs.push_back({nvdb, "--volume"});
    check_output_paths(inputs, render_outputs(c, base));
    ProgressBar bar("reference", quiet);
    ro.progress = bar.callback();
    if (nvdb.empty()) { // reference only
        if (diff) throw Error("render: --diff needs --volume (the probe-lit image to compare with the reference)");
        if (ro.draw_probes) throw Error("render: --probes needs --volume (the probes to draw)");
        if (reference) throw Error("render: without --volume the output is the reference already; drop --reference");
        const Image ref = render_reference(relit, cam, ro);
        bar.finish();
        save_image(ref, base + ".exr");
        save_image(exposed(ref, display_exposure(ref)), base + ".png");
        if (!quiet)
            std::printf("wrote      %s.exr and .png (path-traced reference: %d spp, %u bounces, seed %llu)\n", base.c_str(),
                        ro.reference_spp, ro.bounces, (unsigned long long)ro.seed);
        return 0;
    }
    rt::AlignedBytes data;
    if (!rt::read_file(nvdb, data)) throw Error(nvdb + ": the runtime volume (.nvdb) is not a regular file, or cannot be read");
    rt::Volume vol;
    const rt::Status st = vol.load(data.data(), data.size());
    if (st != rt::Status::ok) throw Error(nvdb + ": " + rt::status_text(st));
    const std::string other_scene = check_volume_scene(vol.scene_hash(), nvdb, scene, c.any_scene);
    if (!other_scene.empty()) std::fprintf(stderr, "warning: %s\n", other_scene.c_str());
    std::vector<float> layer_weights; // the volume's layers by name (SampleOptions::layer_weights)
    if (!c.weights.empty()) {
        if (vol.layer_count() == 0)
            throw Error("render --weights: " + nvdb + " stores no light-group layers (export a volume baked with --layers)");
        std::vector<std::string> names;
        for (int g = 0; g < vol.layer_count(); ++g)
            names.push_back(vol.layer_name(g));
        for (double w : parse_layer_weights(c.weights, names))
            layer_weights.push_back(float(w));
        ro.lookup.layer_weights = layer_weights.data();
        ro.lookup.layer_weight_count = int(layer_weights.size());
    }
    const Image lit = render_probe_lit(scene, vol, cam, ro);
    save_image(lit, base + ".exr");
    const float k = display_exposure(lit);
    save_image(exposed(lit, k), base + ".png");
    if (!quiet) std::printf("wrote      %s.exr and .png (probe-lit)\n", base.c_str());
    if (reference || diff) {
        Image ref_error;
        const Image ref = render_reference(relit, cam, ro, &ref_error);
        bar.finish();
        save_image(ref, base + "-reference.exr");
        save_image(exposed(ref, k), base + "-reference.png"); // the probe-lit image's exposure, to compare by eye
        if (!quiet)
            std::printf("wrote      %s-reference.exr and .png (path-traced reference: %d spp, %u bounces, seed %llu)\n", base.c_str(),
                        ro.reference_spp, ro.bounces, (unsigned long long)ro.seed);
        if (diff) {
            ErrorSummary es;
            save_image(error_heatmap(lit, ref, es, &ref_error, c.diff_block), base + "-diff.png");
            if (!quiet) {
                std::printf("wrote      %s-diff.png; mean relative error of luma %.4f; a perfect image would score about %.4f against this "
                            "reference's own noise\n",
                            base.c_str(), es.mean_rel_error, es.reference_noise);
                std::printf("blocks     %dx%d pixels: mean relative error of luma %.4f (the reference's noise: about %.4f)\n", es.block,
                            es.block, es.block_rel_error, es.block_reference_noise);
                if (es.reference_noise > 0.5 * es.mean_rel_error)
                    std::printf(
                        "warning    the reference's noise is most of that error: raise --spp (error ~ 1/sqrt(spp)) before trusting it\n");
            }
        }
    }
    return 0;
}

} // namespace

Command add_render(CLI::App& app, Common& common) {
    auto c = std::make_shared<RenderCommand>();
    CLI::App* cmd = app.add_subcommand(
        "render",
        "render a scene lit by a probe volume (.nvdb), optionally next to a path-traced reference; without --volume, the reference alone");
    cmd->footer(R"(Primary rays shade emission + albedo * E / pi with E from the volume through the runtime header;
a tone-mapped .png is written beside each .exr. --reference path-traces the same view
(OUT-reference.exr), --diff also writes a relative-error heat map (OUT-diff.png) and prints the
mean error beside the part the reference's own noise explains, per pixel and of the means of
--diff-block sized blocks (where pixel noise averages out). The camera is --camera NAME or
--look-from and --look-at (with --fov), not both. The .nvdb must come from this scene (its scene
hash), unless --any-scene.)");

    cmd->add_option("scene", c->scene_path, "scene file (.json)")->required();
    cmd->add_option("--volume", c->nvdb, "probe volume exported by tprobe export (.nvdb); without it OUT is the path-traced reference");
    CLI::Option* camera = cmd->add_option("--camera", c->camera_name, "a camera named in the scene's 'cameras'");
    CLI::Option* from = cmd->add_option("--look-from", c->look_from, "camera position X,Y,Z (with --look-at, instead of --camera)");
    CLI::Option* at = cmd->add_option("--look-at", c->look_at, "camera target X,Y,Z");
    CLI::Option* fov =
        cmd->add_option("--fov", c->fov, "vertical field of view in degrees, with --look-from (default 45)")->check(number_in(1, 170));
    camera->excludes(from)->excludes(at)->excludes(fov);
    cmd->add_option("-o,--output", c->out, "output image (.exr; a tone-mapped .png is written beside it)")->required();
    cmd->add_option("--width", c->ro.width, "pixels (default 320)")->check(whole_in(1, 8192));
    cmd->add_option("--height", c->ro.height, "pixels (default 320)")->check(whole_in(1, 8192));
    cmd->add_option("--spp", c->ro.reference_spp, "reference samples per pixel (default 64)")->check(whole_in(1, 1 << 20));
    cmd->add_option("--bounces", c->bounces,
                    "reference: diffuse bounces of the light reaching each visible surface, after the camera hit (default: the scene's "
                    "bake.bounces, the transport the probes were baked with)")
        ->check(whole_in(0, 1000));
    cmd->add_option("--seed", c->ro.seed, "reference: random seed (default 1)")->check(whole_in(0, kMaxSeed));
    cmd->add_flag("--reference", c->reference, "also path-trace the same view (OUT-reference.exr/.png; off by default)");
    cmd->add_flag("--diff", c->diff,
                  "also write a relative-error heat map against the reference (OUT-diff.png) and print the mean error with the part the "
                  "reference's own noise explains, "
                  "per pixel and of block means");
    cmd->add_option("--diff-block", c->diff_block, "--diff: the side of the blocks whose mean luma is compared, in pixels (default 16)")
        ->check(whole_in(1, 8192));
    cmd->add_option("--weights", c->weights,
                    "relight: NAME=W,... scales light group NAME by W (the others 1), through the .nvdb's light-group layers "
                    "(SampleOptions::layer_weights) and in the path-traced reference's scene");
    cmd->add_flag("--probes", c->ro.draw_probes, "draw the valid probes as small spheres shaded by their stored lighting");
    cmd->add_option("--decode", c->decode,
                    "decode the volume with this instead of its own: " + decode_names() +
                        " (tz without the zonal scalar, tl2 without the tl2 bytes and sh2 without the sh2 scalars decode as hallucinated)");
    cmd->add_option("--specular", c->specular,
                    "glossy materials: reconstruct the lobe's light with this method instead of the best the volume stores "
                    "(docs/specular.md)")
        ->check(CLI::IsMember(std::vector<std::string>(specular::kMethodNames, specular::kMethodNames + specular::kMethodCount)));
    cmd->add_flag("--no-visibility", c->no_visibility, "ignore which probes see a point (light leaks through walls; for comparison)");
    cmd->add_option("--normal-bias", c->ro.lookup.normal_bias,
                    "move each lookup this many spacings along the normal (default 0.25, as the runtime)")
        ->check(number_in(0, 4));
    cmd->add_flag("--no-backface", c->no_backface, "do not weight down probes behind the surface");
    cmd->add_flag("--any-scene", c->any_scene, "render a volume baked from another scene (or another version of it), with a warning");
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    return {cmd, [c] { return run_render(*c); }};
}

} // namespace tprobe::cli
