// tprobe command line: parses options into settings, calls the library, prints. Every library
// error arrives here as a tprobe::Error and leaves as one line on stderr and exit status 1.
#include <tprobe/bake.hpp>
#include <tprobe/checkpoint.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/color.hpp>
#include <tprobe/compare.hpp>
#include <tprobe/compare_env.hpp>
#include <tprobe/error.hpp>
#include <tprobe/image.hpp>
#include <tprobe/input_file.hpp>
#include <tprobe/export.hpp>
#include <tprobe/memory.hpp>
#include <tprobe/query.hpp>
#include <tprobe/render.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/sweep.hpp>
#include <tprobe/chart.hpp>
#include <tprobe/version.hpp>
#include <tprobe/volume_io.hpp>

#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <unistd.h>

using namespace tprobe;

namespace {

std::atomic<bool> g_cancel{false}; // set from the signal handler (lock-free, so async-signal-safe)
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

Vec3d parse_triple(const std::string& s, const char* what) {
    Vec3d v;
    char extra = 0;
    if (std::sscanf(s.c_str(), "%lf,%lf,%lf%c", &v.x, &v.y, &v.z, &extra) != 3 || !isfinite(v))
        throw Error(std::string(what) + ": expected three finite numbers X,Y,Z, got '" + s + "'");
    return v;
}

std::string human_seconds(double s) {
    char b[32];
    if (s < 60) std::snprintf(b, sizeof b, "%.1fs", s);
    else std::snprintf(b, sizeof b, "%dm%02ds", int(s) / 60, int(s) % 60);
    return b;
}

void print_progress(std::uint64_t done, std::uint64_t total, std::uint64_t rays, double elapsed) {
    const double f = total ? double(done) / double(total) : 1.0;
    const int width = 30, fill = int(f * width);
    const double mrays = elapsed > 0 ? double(rays) / elapsed * 1e-6 : 0;
    const double eta = f > 0 ? elapsed * (1 - f) / f : 0;
    std::fprintf(stderr, "\r[%.*s%*s] %llu/%llu probes  %.2f Mrays/s  ETA %s   ", fill,
                 "==============================", width - fill, "", (unsigned long long)done, (unsigned long long)total,
                 mrays, human_seconds(eta).c_str());
    std::fflush(stderr);
}

void print_denoise(const DenoiseStats& d) {
    std::printf("denoise    %llu probes filtered, %llu invalid filled; mean relative standard error %.4f -> %.4f\n",
                (unsigned long long)d.filtered, (unsigned long long)d.filled, d.mean_rel_std_before, d.mean_rel_std_after);
}

void add_denoise_options(CLI::App* cmd, DenoiseOptions& d, std::string& variance) {
    cmd->add_option("--iterations", d.iterations, "a-trous iterations (default 3)")->check(CLI::Range(0, 8));
    cmd->add_option("--sigma-l", d.sigma_l, "luma edge-stopping, in standard errors (default 2)")->check(CLI::PositiveNumber);
    cmd->add_option("--sigma-v", d.sigma_v, "direction edge-stopping, in standard errors of v (default 1)")->check(CLI::PositiveNumber);
    cmd->add_option("--variance", variance, "variance source: measured (default, Welford over the samples) or t-only (a lower bound from the T-vector alone)");
}

struct TableRow {
    std::string label; // volume (raw/denoised) or environment map
    Basis basis;
    ErrorFigures f;
};

// One table for compare and compare-env; `spatial` adds the centre/between split.
void print_table(const std::vector<TableRow>& rows, const std::string& format, const char* label, bool spatial) {
    if (format == "md") {
        std::printf("| %s | representation | floats/probe | bytes/probe (float, half) | RMSE | rel. RMSE | sMAPE | max error | bias | RGB rel. RMSE | colour error (deg) |%s\n", label,
                    spatial ? " rel. RMSE at centres | between |" : "");
        std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |%s\n", spatial ? " --- | --- |" : "");
    } else if (format == "csv") {
        std::printf("%s,representation,floats,bytes_float,bytes_half,rmse,rel_rmse,smape,max_err,bias,rgb_rel_rmse,colour_deg%s\n", label,
                    spatial ? ",rel_rmse_centre,rel_rmse_between" : "");
    } else {
        std::printf("[");
    }
    for (size_t i = 0; i < rows.size(); ++i) {
        const TableRow& r = rows[i];
        const ErrorFigures& f = r.f;
        const int fl = basis_floats(r.basis);
        if (format == "md") {
            std::printf("| %s | %s | %d | %d, %d | %.4g | %.4f | %.4f | %.4g | %.4f | %.4f | %.2f |", r.label.c_str(), basis_name(r.basis), fl, 4 * fl,
                        2 * fl, f.rmse, f.rel_rmse, f.smape, f.max_err, f.bias, f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(" %.4f | %.4f |", f.rel_rmse_centre, f.rel_rmse_between);
            std::printf("\n");
        } else if (format == "csv") {
            std::printf("%s,%s,%d,%d,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g", r.label.c_str(), basis_name(r.basis), fl, 4 * fl, 2 * fl, f.rmse,
                        f.rel_rmse, f.smape, f.max_err, f.bias, f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(",%.6g,%.6g", f.rel_rmse_centre, f.rel_rmse_between);
            std::printf("\n");
        } else {
            std::printf("%s{\"%s\": \"%s\", \"representation\": \"%s\", \"floats\": %d, \"rmse\": %.6g, \"rel_rmse\": %.6g, \"smape\": %.6g, \"max_err\": %.6g, \"bias\": %.6g, \"rgb_rel_rmse\": %.6g, \"colour_deg\": %.6g",
                        i ? ", " : "", label, r.label.c_str(), basis_name(r.basis), fl, f.rmse, f.rel_rmse, f.smape, f.max_err, f.bias, f.rgb_rel_rmse,
                        f.colour_deg);
            if (spatial) std::printf(", \"rel_rmse_centre\": %.6g, \"rel_rmse_between\": %.6g", f.rel_rmse_centre, f.rel_rmse_between);
            std::printf("}");
        }
    }
    if (format == "json") std::printf("]\n");
}

int run_bake(const std::string& scene_path, const std::string& out, BakeOptions opt, bool quiet, const DenoiseOptions* dn) {
    const Scene scene = load_scene(scene_path);
    opt = resolve_options(scene, opt);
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
    ProbeVolume vol = bake(scene, opt, st);
    if (tty) std::fprintf(stderr, "\n");
    DenoiseStats ds;
    if (dn) vol = denoise(vol, *dn, ds);
    write_volume(vol, out);
    if (!opt.checkpoint_dir.empty()) {
        std::error_code ec;
        std::filesystem::remove(checkpoint_path(opt.checkpoint_dir), ec); // the volume is in place: the checkpoint is spent
    }
    if (!quiet) {
        const auto& p = st.placement;
        if (st.resumed_probes)
            std::printf("resumed    %llu probes from %s\n", (unsigned long long)st.resumed_probes, checkpoint_path(opt.checkpoint_dir).c_str());
        for (const std::string& w : st.warnings) std::printf("warning    %s\n", w.c_str());
        if (scene.degenerate_triangles)
            std::printf("warning    %zu zero-area (degenerate) triangles were dropped\n", scene.degenerate_triangles);
        std::printf("scene      %s (%zu triangles, hash %s)\n", scene_path.c_str(), scene.triangle_count(),
                    vol.meta.at("scene_hash").c_str());
        std::printf("probes     spacing %g: %llu candidate, %llu valid, %llu invalid, %llu relocated (dense grid over the bounds: %.0f)\n",
                    opt.spacing, (unsigned long long)p.candidates, (unsigned long long)p.valid,
                    (unsigned long long)p.invalid, (unsigned long long)p.relocated, p.dense_voxels);
        if (p.two_sided_solid_parts + p.two_sided_sheet_parts)
            std::printf("two-sided  %llu parts bound solids (wound as authored); %llu parts are sheets: %llu triangles face the scene, %llu are open on both sides, %llu kept as wound (nothing on either side)\n",
                        (unsigned long long)p.two_sided_solid_parts, (unsigned long long)p.two_sided_sheet_parts,
                        (unsigned long long)p.two_sided_sheet_triangles_facing, (unsigned long long)p.two_sided_sheet_triangles_open,
                        (unsigned long long)p.two_sided_sheet_triangles_as_wound);
        std::printf("rays       %u per probe, %u bounces, seed %llu: %llu rays traced, %llu samples rejected\n", opt.rays,
                    opt.bounces, (unsigned long long)opt.seed, (unsigned long long)st.rays_traced,
                    (unsigned long long)st.rejected_samples);
        std::printf("error      relative standard error of Y per probe: median %.4f, 90%% %.4f, worst %.4f\n", st.rel_err_p50,
                    st.rel_err_p90, st.rel_err_max);
        if (opt.target_error > 0) {
            const double uniform = st.uniform_equivalent_rays * double(p.valid);
            std::printf("adaptive   target %.4g: %llu samples (%.1f per probe, cap %u); a uniform budget reaching the same worst error needs about %.0f per probe (%.3g samples): %.1fx the rays, about %.2fs more tracing\n",
                        opt.target_error, (unsigned long long)st.probe_samples, p.valid ? double(st.probe_samples) / double(p.valid) : 0.0,
                        opt.rays, st.uniform_equivalent_rays, uniform, st.probe_samples ? uniform / double(st.probe_samples) : 0.0,
                        st.probe_samples ? st.seconds_trace * (uniform / double(st.probe_samples) - 1) : 0.0);
        }
        std::printf("time       placement %.2fs, tracing %.2fs: %.2f Mrays/s, %.0f probes/s\n", st.seconds_placement,
                    st.seconds_trace, st.seconds_trace > 0 ? double(st.rays_traced) / st.seconds_trace * 1e-6 : 0.0,
                    st.seconds_trace > 0 ? double(p.valid) / st.seconds_trace : 0.0);
        const double per_probe = p.candidates ? double(st.rss_baked > st.rss_scene ? st.rss_baked - st.rss_scene : 0) / double(p.candidates) : 0;
        std::printf("memory     scene %.1f MiB, baking +%.0f bytes per probe, peak %.1f MiB\n", double(st.rss_scene) / 1048576.0,
                    per_probe, double(peak_rss_bytes()) / 1048576.0);
        if (dn) print_denoise(ds);
        std::printf("wrote      %s\n", out.c_str());
    }
    return 0;
}

int run_sweep(const std::string& scene_path, SweepSettings s, const std::vector<std::string>& denoise, const std::string& out, bool quiet) {
    s.denoise.clear();
    for (const std::string& d : denoise) s.denoise.push_back(d == "on");
    const Scene scene = load_scene(scene_path);
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (ec) throw Error(out + ": cannot create the output folder (" + ec.message() + ")");
    const std::vector<SweepRow> rows = sweep(scene, s, [&](const std::string& line) {
        if (!quiet) std::fprintf(stderr, "sweep      %s\n", line.c_str());
    });
    const std::string name = scene_path.substr(scene_path.find_last_of('/') + 1);
    write_text_file(out + "/sweep.csv", sweep_csv(rows));
    write_text_file(out + "/sweep.svg", sweep_chart_svg(rows, name + ": error against bake time"));
    write_text_file(out + "/sweep-centres.svg", sweep_chart_svg(rows, name + ": error at probe centres against bake time", true));
    if (quiet) return 0;
    std::printf("| rays | denoise | target | seconds |");
    const std::vector<Basis> shown{Basis::tvec_ahd, Basis::tvec_geomerics, Basis::tvec_blend, Basis::sh1_linear, Basis::sh1_geomerics, Basis::zh3, Basis::sh2};
    for (Basis b : shown) std::printf(" %s |", basis_name(b));
    std::printf("\n| --- | --- | --- | --- |");
    for (size_t i = 0; i < shown.size(); ++i) std::printf(" --- |");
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

int run_info(const std::string& path) {
    const ProbeVolume vol = read_volume(path);
    std::size_t valid = 0, relocated = 0;
    double ymax = 0;
    std::uint64_t samples = 0;
    for (const auto& p : vol.probes) {
        valid += p.valid;
        relocated += p.relocated;
        samples += p.samples;
        ymax = std::max(ymax, double(p.t.Y));
    }
    std::printf("%s\n", path.c_str());
    std::printf("  probes: %zu (%zu valid, %zu invalid, %zu relocated), spacing %g\n", vol.probes.size(), valid,
                vol.probes.size() - valid, relocated, vol.spacing);
    std::printf("  samples: %llu in all; largest Y %g W m^-2\n", (unsigned long long)samples, ymax);
    std::printf("  payload per probe: T-vector 6 floats, SH L1 12, ZH3 15, SH L2 27, variances 2\n");
    for (const auto& kv : vol.meta) std::printf("  %s: %s\n", kv.first.c_str(), kv.second.c_str());
    return 0;
}

std::string strip_extension(const std::string& p) {
    const auto dot = p.find_last_of('.'), slash = p.find_last_of('/');
    return dot != std::string::npos && (slash == std::string::npos || dot > slash) ? p.substr(0, dot) : p;
}

int run_render(const std::string& scene_path, const std::string& nvdb, const std::string& camera_name, const std::string& from,
               const std::string& at, double fov, const std::string& out, RenderOptions ro, bool reference, bool diff, bool quiet) {
    const Scene scene = load_scene(scene_path);
    if (ro.bounces == ~0u) ro.bounces = scene.bake.bounces;
    Camera cam;
    if (!camera_name.empty()) {
        bool found = false;
        std::string names;
        for (const auto& c : scene.cameras) {
            names += (names.empty() ? "" : ", ") + c.first;
            if (c.first == camera_name) cam = c.second, found = true;
        }
        if (!found) throw Error(scene_path + ": --camera: no camera named '" + camera_name + "' (the scene has: " + (names.empty() ? "none" : names) + ")");
    } else {
        if (from.empty() || at.empty()) throw Error("render: give --camera NAME or both --look-from and --look-at");
        cam.from = parse_triple(from, "--look-from");
        cam.at = parse_triple(at, "--look-at");
        cam.fov_deg = fov;
        if (!(length(cam.at - cam.from) > 0)) throw Error("render: --look-from and --look-at must differ");
    }
    const std::string base = strip_extension(out);
    if (nvdb.empty()) { // reference only
        if (diff) throw Error("render: --diff needs --volume (the probe-lit image to compare with the reference)");
        if (ro.draw_probes) throw Error("render: --probes needs --volume (the probes to draw)");
        if (reference) throw Error("render: without --volume the output is the reference already; drop --reference");
        const Image ref = render_reference(scene, cam, ro);
        save_image(ref, base + ".exr");
        save_image(exposed(ref, display_exposure(ref)), base + ".png");
        if (!quiet)
            std::printf("wrote      %s.exr and .png (path-traced reference: %d spp, %u bounces, seed %llu)\n", base.c_str(), ro.reference_spp,
                        ro.bounces, (unsigned long long)ro.seed);
        return 0;
    }
    require_regular_file(nvdb, "runtime volume (.nvdb)");
    std::ifstream f(nvdb, std::ios::binary);
    if (!f) throw Error(nvdb + ": cannot open volume");
    const std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const rt::AlignedBytes data(bytes.data(), bytes.size());
    rt::Volume vol;
    const rt::Status st = vol.load(data.data(), data.size());
    if (st != rt::Status::ok) throw Error(nvdb + ": " + rt::status_text(st));
    const Image lit = render_probe_lit(scene, vol, cam, ro);
    save_image(lit, base + ".exr");
    const float k = display_exposure(lit);
    save_image(exposed(lit, k), base + ".png");
    if (!quiet) std::printf("wrote      %s.exr and .png (probe-lit)\n", base.c_str());
    if (reference || diff) {
        Image ref_error;
        const Image ref = render_reference(scene, cam, ro, &ref_error);
        save_image(ref, base + "-reference.exr");
        save_image(exposed(ref, k), base + "-reference.png"); // the probe-lit image's exposure, to compare by eye
        if (!quiet)
            std::printf("wrote      %s-reference.exr and .png (path-traced reference: %d spp, %u bounces, seed %llu)\n", base.c_str(),
                        ro.reference_spp, ro.bounces, (unsigned long long)ro.seed);
        if (diff) {
            ErrorSummary es;
            save_image(error_heatmap(lit, ref, es, &ref_error), base + "-diff.png");
            if (!quiet) {
                std::printf("wrote      %s-diff.png; mean relative error of luma %.4f; a perfect image would score about %.4f against this reference's own noise\n",
                            base.c_str(), es.mean_rel_error, es.reference_noise);
                if (es.reference_noise > 0.5 * es.mean_rel_error)
                    std::printf("warning    the reference's noise is most of that error: raise --spp (error ~ 1/sqrt(spp)) before trusting it\n");
            }
        }
    }
    return 0;
}

void print_rgb_json(const char* key, const Vec3d& v, bool last = false) {
    std::printf("\"%s\": [%.9g, %.9g, %.9g]%s", key, v.x, v.y, v.z, last ? "" : ", ");
}

} // namespace

int main(int argc, char** argv) {
    CLI::App app{"tprobe: a light-probe irradiance baker storing T-vectors (see README.md)"};
    app.require_subcommand(1);
    app.set_version_flag("--version", std::string("tprobe ") + tool_version() + " (volume format " +
                                          std::to_string(kVolumeFormatVersion) + ")");
    int threads = 0;
    app.add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);

    auto* bake_cmd = app.add_subcommand("bake", "bake a scene's probes into a .vdb volume");
    std::string scene_path, out, in_path;
    BakeOptions opt;
    opt.bounces = ~0u;
    opt.seed = ~0ull;
    bool quiet = false;
    bake_cmd->add_option("scene", scene_path, "scene file (.json)")->required();
    bake_cmd->add_option("-o,--output", out, "output volume (.vdb)")->required();
    bake_cmd->add_option("--rays", opt.rays, "rays per probe (default: the scene's bake.rays)")->check(CLI::Range(1u, 1u << 24));
    bake_cmd->add_option("--bounces", opt.bounces, "diffuse bounces (default: the scene's bake.bounces)")->check(CLI::Range(0u, 1000u));
    bake_cmd->add_option("--spacing", opt.spacing, "probe spacing in scene units (default: the scene's)")->check(CLI::PositiveNumber);
    bake_cmd->add_option("--seed", opt.seed, "random seed (default: the scene's bake.seed)");
    bake_cmd->add_option("--target-error", opt.target_error,
                         "variance-driven sampling: add rays to probes whose relative standard error of Y exceeds this, up to --rays")
        ->check(CLI::Range(0.0, 1.0));
    bake_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
    bake_cmd->add_flag("--quiet", quiet, "print nothing but errors");
    bake_cmd->add_option("--checkpoint", opt.checkpoint_dir, "save progress in this folder (every --checkpoint-interval seconds and on Ctrl-C / SIGTERM)");
    bake_cmd->add_flag("--resume", opt.resume, "continue from the checkpoint in --checkpoint (bit-identical to an uninterrupted bake)");
    bake_cmd->add_option("--checkpoint-interval", opt.checkpoint_seconds, "seconds between checkpoints (default 30)")->check(CLI::Range(0.05, 86400.0));
    bool do_denoise = false;
    DenoiseOptions dn;
    std::string variance = "measured";
    bake_cmd->add_flag("--denoise", do_denoise, "denoise the volume before writing it (see tprobe denoise)");
    add_denoise_options(bake_cmd, dn, variance);

    auto* denoise_cmd = app.add_subcommand("denoise", "spatially denoise a volume (SVGF-style a-trous across probes)");
    denoise_cmd->add_option("volume", in_path, "input volume (.vdb)")->required();
    denoise_cmd->add_option("-o,--output", out, "output volume (.vdb)")->required();
    denoise_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
    denoise_cmd->add_flag("--quiet", quiet, "print nothing but errors");
    add_denoise_options(denoise_cmd, dn, variance);

    auto* export_cmd = app.add_subcommand("export", "export a volume to the runtime's NanoVDB format (.nvdb)");
    std::string precision = "float", export_basis = "tvec";
    export_cmd->add_option("volume", in_path, "input volume (.vdb)")->required();
    export_cmd->add_option("-o,--output", out, "output (.nvdb)")->required();
    export_cmd->add_option("--precision", precision, "float (default) or half")->check(CLI::IsMember({"float", "half"}));
    export_cmd->add_option("--basis", export_basis, "tvec (default: the 6 T-vector scalars), sh1 or all (T-vector plus SH L1)")
        ->check(CLI::IsMember({"tvec", "sh1", "all"}));
    export_cmd->add_flag("--quiet", quiet, "print nothing but errors");

    auto* render_cmd = app.add_subcommand("render", "render a scene lit by a probe volume (.nvdb), optionally next to a path-traced reference; without --volume, the reference alone");
    std::string nvdb, camera_name, look_from, look_at;
    double fov = 45;
    RenderOptions ro;
    bool ref_img = false, diff_img = false;
    render_cmd->add_option("scene", scene_path, "scene file (.json)")->required();
    render_cmd->add_option("--volume", nvdb, "probe volume exported by tprobe export (.nvdb); without it OUT is the path-traced reference");
    render_cmd->add_option("--camera", camera_name, "a camera named in the scene's 'cameras'");
    render_cmd->add_option("--look-from", look_from, "camera position X,Y,Z");
    render_cmd->add_option("--look-at", look_at, "camera target X,Y,Z");
    render_cmd->add_option("--fov", fov, "vertical field of view in degrees (default 45)")->check(CLI::Range(1.0, 170.0));
    render_cmd->add_option("-o,--output", out, "output image (.exr; a tone-mapped .png is written beside it)")->required();
    render_cmd->add_option("--width", ro.width, "pixels (default 320)")->check(CLI::Range(1, 8192));
    render_cmd->add_option("--height", ro.height, "pixels (default 320)")->check(CLI::Range(1, 8192));
    render_cmd->add_option("--spp", ro.reference_spp, "reference samples per pixel (default 64)")->check(CLI::Range(1, 1 << 20));
    std::uint32_t render_bounces = ~0u;
    render_cmd->add_option("--bounces", render_bounces,
                           "reference: diffuse bounces of the light reaching each visible surface, after the camera hit (default: the scene's "
                           "bake.bounces, the transport the probes were baked with)")
        ->check(CLI::Range(0u, 1000u));
    render_cmd->add_option("--seed", ro.seed, "reference: random seed (default 1)");
    render_cmd->add_flag("--reference", ref_img, "also path-trace the same view (OUT-reference.exr/.png; off by default)");
    render_cmd->add_flag("--diff", diff_img, "also write a relative-error heat map against the reference (OUT-diff.png)");
    render_cmd->add_flag("--probes", ro.draw_probes, "draw the valid probes as small spheres shaded by their stored lighting");
    bool render_no_visibility = false;
    render_cmd->add_flag("--no-visibility", render_no_visibility, "ignore which probes see a point (light leaks through walls; for comparison)");
    render_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
    render_cmd->add_flag("--quiet", quiet, "print nothing but errors");

    auto* compare_cmd = app.add_subcommand("compare", "accuracy of every representation and decode against tprobe reference");
    std::string volume_in, denoised_in, format = "md";
    EvalSettings es;
    std::uint32_t compare_rays = 0;
    compare_cmd->add_option("scene", scene_path, "scene file (.json)")->required();
    compare_cmd->add_option("--volume", volume_in, "a baked volume (.vdb) of this scene; default: bake one");
    compare_cmd->add_option("--denoised", denoised_in, "also measure this denoised volume (.vdb)");
    compare_cmd->add_option("--rays", compare_rays, "rays per probe when baking (default: the scene's)")->check(CLI::Range(1u, 1u << 24));
    compare_cmd->add_option("--points", es.points, "evaluation points, half at probe centres (default 64)")->check(CLI::Range(std::size_t(1), std::size_t(100000)));
    compare_cmd->add_option("--normals", es.normals, "spherical Fibonacci normals per point (default 6)")->check(CLI::Range(1, 1024));
    compare_cmd->add_option("--ref-samples", es.ref_samples, "reference samples per lookup (default 4096)");
    compare_cmd->add_option("--format", format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    compare_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);

    auto* cenv_cmd = app.add_subcommand("compare-env", "one probe lit by environment maps: every representation against the map's exact irradiance");
    std::vector<std::string> env_maps;
    EnvCompareSettings ecs;
    float env_scale = 1.0f, env_rotation_deg = 0.0f;
    cenv_cmd->add_option("maps", env_maps, "lat-long environment maps (.exr, .hdr)")->required();
    cenv_cmd->add_option("--normals", ecs.normals, "spherical Fibonacci normals (default 256)")->check(CLI::Range(1, 1 << 16));
    cenv_cmd->add_option("--rays", ecs.rays, "Monte Carlo rays for the probe (default 0: exact projection from the pixels)")->check(CLI::Range(0u, 1u << 24));
    cenv_cmd->add_option("--seed", ecs.seed, "random seed for --rays");
    cenv_cmd->add_option("--scale", env_scale, "radiance scale (default 1)")->check(CLI::PositiveNumber);
    cenv_cmd->add_option("--rotation", env_rotation_deg, "rotation about +y in degrees (default 0)")->check(CLI::Range(-360.0f, 360.0f));
    cenv_cmd->add_option("--format", format, "md (default), csv or json")->check(CLI::IsMember({"md", "csv", "json"}));
    cenv_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);

    auto* sweep_cmd = app.add_subcommand("sweep", "bake at several settings, time each and measure every representation's error: the speed/accuracy trade");
    SweepSettings sws;
    std::vector<std::string> sweep_denoise{"off", "on"};
    std::string sweep_out = "sweep";
    sweep_cmd->add_option("scene", scene_path, "scene file (.json)")->required();
    sweep_cmd->add_option("--rays", sws.rays, "rays per probe, comma-separated (default 16,32,...,1024)")->delimiter(',')->check(CLI::Range(1u, 1u << 24));
    sweep_cmd->add_option("--denoise", sweep_denoise, "off, on or off,on (default)")->delimiter(',')->check(CLI::IsMember({"off", "on"}));
    sweep_cmd->add_option("--target-error", sws.target_errors, "0 (uniform, default) and/or variance-driven targets, comma-separated")->delimiter(',')->check(CLI::Range(0.0, 1.0));
    sweep_cmd->add_option("--spacing", sws.spacing, "probe spacing (default: the scene's)")->check(CLI::NonNegativeNumber);
    sweep_cmd->add_option("--points", sws.eval.points, "evaluation points (default 64)")->check(CLI::Range(std::size_t(1), std::size_t(100000)));
    sweep_cmd->add_option("--normals", sws.eval.normals, "normals per point (default 6)")->check(CLI::Range(1, 1024));
    sweep_cmd->add_option("--ref-samples", sws.eval.ref_samples, "reference samples per lookup (default 4096)")->check(CLI::Range(std::uint64_t(1), std::uint64_t(1) << 30));
    sweep_cmd->add_option("-o,--out", sweep_out, "output folder for sweep.csv, sweep.svg, sweep-centres.svg (default ./sweep)");
    sweep_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
    sweep_cmd->add_flag("--quiet", quiet, "print nothing but errors");

    auto* info_cmd = app.add_subcommand("info", "print what a volume holds");
    std::string vol_path;
    info_cmd->add_option("volume", vol_path, "volume (.vdb)")->required();

    auto* query_cmd = app.add_subcommand("query", "irradiance at a point from a baked volume");
    std::string at, normal = "0,1,0", basis = "ahd";
    bool json = false;
    query_cmd->add_option("volume", vol_path, "volume (.vdb)")->required();
    query_cmd->add_option("--at", at, "point X,Y,Z")->required();
    query_cmd->add_option("--normal", normal, "surface normal X,Y,Z (default 0,1,0)");
    query_cmd->add_option("--basis", basis, "ahd (default), seed, linear, geomerics, sh1, sh1-geomerics, zh3, sh2, or all");
    query_cmd->add_flag("--json", json, "print JSON");
    LookupOptions query_lookup; // the runtime header's defaults, so both give the same answer
    bool query_no_visibility = false, query_no_backface = false;
    query_cmd->add_option("--normal-bias", query_lookup.normal_bias, "move the point this many spacings along the normal (default 0.25, as the runtime)")
        ->check(CLI::Range(0.0, 4.0));
    query_cmd->add_flag("--no-backface", query_no_backface, "do not weight down probes behind the surface");
    query_cmd->add_flag("--no-visibility", query_no_visibility, "ignore which probes see the point (light leaks through walls; for comparison)");

    auto* ref_cmd = app.add_subcommand("reference", "brute-force irradiance at a point (the ground truth)");
    std::uint64_t samples = 65536;
    std::uint32_t ref_bounces = ~0u;
    std::uint64_t ref_seed = 1;
    ref_cmd->add_option("scene", scene_path, "scene file (.json)")->required();
    ref_cmd->add_option("--at", at, "point X,Y,Z")->required();
    ref_cmd->add_option("--normal", normal, "surface normal X,Y,Z (default 0,1,0)");
    ref_cmd->add_option("--samples", samples, "cosine-weighted samples (default 65536)")->check(CLI::Range(std::uint64_t(1), std::uint64_t(1) << 40));
    ref_cmd->add_option("--bounces", ref_bounces, "diffuse bounces (default: the scene's bake.bounces)")->check(CLI::Range(0u, 1000u));
    ref_cmd->add_option("--seed", ref_seed, "random seed");
    ref_cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
    ref_cmd->add_flag("--json", json, "print JSON");

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
        dn.variance = parse_variance_source(variance);
        if (*bake_cmd) return run_bake(scene_path, out, opt, quiet, do_denoise ? &dn : nullptr);
        if (*denoise_cmd) {
            DenoiseStats ds;
            const ProbeVolume vol = denoise(read_volume(in_path), dn, ds);
            write_volume(vol, out);
            if (!quiet) {
                print_denoise(ds);
                std::printf("wrote      %s\n", out.c_str());
            }
            return 0;
        }
        if (*info_cmd) return run_info(vol_path);
        if (*compare_cmd) {
            const Scene sc = load_scene(scene_path);
            ProbeVolume vol;
            if (!volume_in.empty()) vol = read_volume(volume_in);
            else {
                BakeOptions bo;
                bo.rays = compare_rays;
                bo = resolve_options(sc, bo);
                BakeStats bs;
                vol = bake(sc, bo, bs);
            }
            es.bounces = sc.bake.bounces;
            const std::vector<EvalPoint> pts = make_eval_points(sc, vol, es);
            std::vector<std::pair<std::string, const ProbeVolume*>> vols{{"raw", &vol}};
            ProbeVolume den;
            if (!denoised_in.empty()) {
                den = read_volume(denoised_in);
                vols.push_back({"denoised", &den});
            }
            if (format == "md")
                std::printf("%zu lookups, reference %llu samples each (luma of RGB irradiance)\n\n", pts.size(), (unsigned long long)es.ref_samples);
            std::vector<TableRow> rows;
            for (const auto& v : vols)
                for (Basis b : all_bases()) rows.push_back({v.first, b, measure_error(*v.second, b, pts)});
            print_table(rows, format, "volume", true);
            return 0;
        }
        if (*sweep_cmd) return run_sweep(scene_path, sws, sweep_denoise, sweep_out, quiet);
        if (*cenv_cmd) {
            std::vector<TableRow> rows;
            for (const std::string& path : env_maps) {
                Environment env;
                env.kind = Environment::Kind::map;
                env.map = std::make_shared<Image>(load_image(path));
                env.scale = env_scale;
                env.rotation = float(env_rotation_deg * kPi / 180.0);
                const EnvProbe probe = make_env_probe(env, ecs);
                const std::string name = path.substr(path.find_last_of('/') + 1);
                if (format == "md")
                    std::printf("%s: %dx%d pixels, r = |v|/Y = %.4f, %s, %d normals\n", name.c_str(), env.map->width, env.map->height, probe.r,
                                ecs.rays ? (std::to_string(ecs.rays) + " Monte Carlo rays").c_str() : "exact projection", ecs.normals);
                for (const auto& row : compare_env(probe)) rows.push_back({name, row.first, row.second});
            }
            if (format == "md") std::printf("\n");
            print_table(rows, format, "map", false);
            return 0;
        }
        if (*render_cmd) {
            ro.bounces = render_bounces; // ~0u: the scene's, resolved once it is loaded
            ro.lookup.visibility = !render_no_visibility;
            return run_render(scene_path, nvdb, camera_name, look_from, look_at, fov, out, ro, ref_img, diff_img, quiet);
        }
        if (*export_cmd) {
            ExportOptions eo;
            eo.half = precision == "half";
            eo.sh1 = export_basis != "tvec";
            ExportStats xs;
            export_nanovdb(read_volume(in_path), out, eo, xs);
            if (!quiet)
                std::printf("exported   %llu probes, %llu bytes (%.1f bytes per probe; payload %.1f), %s, exposure %g\nwrote      %s\n",
                            (unsigned long long)xs.probes, (unsigned long long)xs.bytes, double(xs.bytes) / double(xs.probes),
                            double(xs.payload_bytes) / double(xs.probes), eo.half ? "half" : "float", xs.exposure, out.c_str());
            return 0;
        }
        if (*query_cmd) {
            const ProbeVolume vol = read_volume(vol_path);
            const Vec3d p = parse_triple(at, "--at"), n = parse_triple(normal, "--normal");
            query_lookup.visibility = !query_no_visibility;
            query_lookup.backface_weight = !query_no_backface;
            std::vector<Basis> bases;
            if (basis == "all") bases = all_bases();
            else bases.push_back(parse_basis(basis));
            if (json) std::printf("{\"at\": [%.9g, %.9g, %.9g], \"normal\": [%.9g, %.9g, %.9g], \"irradiance\": {", p.x, p.y, p.z, n.x, n.y, n.z);
            for (size_t i = 0; i < bases.size(); ++i) {
                const Vec3d e(query_irradiance(vol, p, n, bases[i], query_lookup));
                if (json) print_rgb_json(basis_name(bases[i]), e, i + 1 == bases.size());
                else std::printf("%-14s %.6g %.6g %.6g\n", basis_name(bases[i]), e.x, e.y, e.z);
            }
            const Blend blend = blend_at(vol, p, n, query_lookup);
            const char* how = blend.hidden ? "hidden" : blend.fallback ? "fallback" : "cell";
            if (json) std::printf("}, \"probes\": %d, \"lookup\": \"%s\"}\n", blend.probes, how);
            else
                std::printf("lookup         %d probes (%s)\n", blend.probes,
                            blend.hidden    ? "hidden: no probe nearby sees the point, visibility ignored"
                            : blend.fallback ? "fallback: the visible probes within 1.5 spacings blended in"
                                             : "the cell's visible probes");
            return 0;
        }
        if (*ref_cmd) {
            const Scene scene = load_scene(scene_path);
            const Vec3d p = parse_triple(at, "--at"), n = parse_triple(normal, "--normal");
            const std::uint32_t b = ref_bounces == ~0u ? scene.bake.bounces : ref_bounces;
            const ReferenceResult r = reference_irradiance(scene, p, n, samples, b, ref_seed);
            if (json) {
                std::printf("{");
                print_rgb_json("irradiance", r.E);
                print_rgb_json("std_error", r.std_error);
                std::printf("\"samples\": %llu}\n", (unsigned long long)r.samples);
            } else {
                std::printf("irradiance %.6g %.6g %.6g\nstd_error  %.3g %.3g %.3g\nsamples    %llu\n", r.E.x, r.E.y, r.E.z,
                            r.std_error.x, r.std_error.y, r.std_error.z, (unsigned long long)r.samples);
            }
            return 0;
        }
    } catch (const Interrupted& e) {
        std::fprintf(stderr, "\ntprobe: %s\n", e.what());
        return 130;
    } catch (const Error& e) {
        std::fprintf(stderr, "tprobe: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tprobe: unexpected error: %s\n", e.what());
        return 2;
    }
    return 0;
}
