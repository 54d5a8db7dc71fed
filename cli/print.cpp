#include "print.hpp"
#include "options.hpp"

#include <tprobe/error.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <unistd.h>

namespace tprobe::cli {

Scene load_volume_scene(const std::string& volume_path, const ProbeVolume& vol, const std::string& scene_path) {
    std::string path = scene_path;
    if (path.empty()) {
        const auto it = vol.meta.find("scene_file");
        if (it == vol.meta.end() || it->second.empty())
            throw Error(volume_path + ": the volume names no scene file; give --scene SCENE.json");
        path = it->second;
        std::error_code ec;
        if (!std::filesystem::exists(path, ec))
            throw Error(volume_path + ": its scene file " + path + " (as the bake named it) does not exist here; give --scene SCENE.json");
    }
    return load_scene(path);
}

Vec3d parse_triple(const std::string& s, const char* what) {
    Vec3d v;
    char extra = 0;
    if (std::sscanf(s.c_str(), "%lf,%lf,%lf%c", &v.x, &v.y, &v.z, &extra) != 3 || !isfinite(v))
        throw Error(std::string(what) + ": expected three finite numbers X,Y,Z, got '" + s + "'");
    return v;
}

Vec3d parse_point(const std::string& s, const char* what) {
    const Vec3d v = parse_triple(s, what);
    for (int i = 0; i < 3; ++i)
        if (std::fabs(v[i]) > limits::kMaxCoordinate)
            throw Error(std::string(what) + ": coordinate " + std::to_string(i + 1) + " of '" + s + "' is beyond +-1e12 scene units");
    return v;
}

std::vector<NamedPath> scene_inputs(const std::string& scene_path, const Scene& scene) {
    std::vector<NamedPath> in{{scene_path, "the scene"}};
    for (const std::string& f : scene.files)
        in.push_back({f, "a file the scene reads"});
    return in;
}

std::string human_seconds(double s) {
    char b[32];
    if (s < 60)
        std::snprintf(b, sizeof b, "%.1fs", s);
    else
        std::snprintf(b, sizeof b, "%dm%02ds", int(s) / 60, int(s) % 60);
    return b;
}

std::string strip_extension(const std::string& p) {
    const auto dot = p.find_last_of('.'), slash = p.find_last_of('/');
    return dot != std::string::npos && (slash == std::string::npos || dot > slash) ? p.substr(0, dot) : p;
}

void print_progress(std::uint64_t done, std::uint64_t total, std::uint64_t rays, double elapsed) {
    const double f = total ? double(done) / double(total) : 1.0;
    const int width = 30, fill = int(f * width);
    const double mrays = elapsed > 0 ? double(rays) / elapsed * 1e-6 : 0;
    const double eta = f > 0 ? elapsed * (1 - f) / f : 0;
    std::fprintf(stderr, "\r[%.*s%*s] %llu/%llu probes  %.2f Mrays/s  ETA %s   ", fill, "==============================", width - fill, "",
                 (unsigned long long)done, (unsigned long long)total, mrays, human_seconds(eta).c_str());
    std::fflush(stderr);
}

namespace {
double now_seconds() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
} // namespace

ProgressBar::ProgressBar(const char* what, bool quiet) : what_(what), shown_(!quiet && isatty(STDERR_FILENO)), start_(now_seconds()) {}

std::function<void(std::uint64_t, std::uint64_t)> ProgressBar::callback() {
    if (!shown_) return {};
    return [this](std::uint64_t done, std::uint64_t total) {
        const double t = now_seconds();
        if (done < total && t - last_ < 0.25) return;
        last_ = t;
        const double f = total ? double(done) / double(total) : 1.0, elapsed = t - start_;
        const int width = 30, fill = int(f * width);
        std::fprintf(stderr, "\r%-10s [%.*s%*s] %5.1f%%  ETA %s   ", what_.c_str(), fill, "==============================", width - fill,
                     "", 100.0 * f, human_seconds(f > 0 ? elapsed * (1 - f) / f : 0).c_str());
        std::fflush(stderr);
        drawn_ = true;
    };
}

void ProgressBar::finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
}

void print_json(const nlohmann::json& j) {
    std::printf("%s\n", j.dump().c_str());
}

nlohmann::json rgb_json(const Vec3d& v) {
    return nlohmann::json::array({v.x, v.y, v.z});
}

void add_threads_option(CLI::App* cmd, int& threads) {
    cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(whole_in(0, 4096));
}

void add_denoise_options(CLI::App* cmd, DenoiseOptions& d) {
    // The product's options only (include/tprobe/denoise.hpp); DenoiseOptions::Research is not exposed.
    cmd->add_option("--iterations", d.iterations,
                    "a-trous passes: more remove more noise and blur more of what edge-stopping misses (default 4; docs/denoising.md)")
        ->check(whole_in(0, 8));
    cmd->add_option("--sigma-l", d.sigma_l,
                    "luma edge-stopping width, in standard errors: wider removes more noise and blurs more shadow edges (default 1.7; "
                    "docs/denoising.md)")
        ->check(number_in(0, 1e6, true));
    cmd->add_option("--sigma-v", d.sigma_v,
                    "direction edge-stopping width, in standard errors of v: wider smooths direction more and blends probes lit from "
                    "different sides (default 0.85; docs/denoising.md)")
        ->check(number_in(0, 1e6, true));
    cmd->add_option("--sigma-g", d.sigma_g,
                    "geometry edge-stopping width: smaller keeps probes with different surroundings apart and leaves more noise on "
                    "surfaces (default 0.5; 0: off; docs/denoising.md)")
        ->check(number_in(0, 1e6));
    cmd->add_option("--linear-iterations", d.linear_iterations,
                    "first passes that fit a local trend instead of the mean: keeps a light's falloff and the light entering "
                    "through a door, adds a little noise under smooth light (default 2; 0: the mean; docs/denoising.md)")
        ->check(whole_in(0, 8));
}

void print_denoise(const DenoiseStats& d) {
    std::printf("denoise    %llu probes filtered, %llu invalid filled; mean relative standard error %.4f -> %.4f\n",
                (unsigned long long)d.filtered, (unsigned long long)d.filled, d.mean_rel_std_before, d.mean_rel_std_after);
}

void print_table(const std::vector<TableRow>& rows, const std::string& format, const char* label, bool spatial) {
    if (format == "json") {
        nlohmann::json out = nlohmann::json::array();
        for (const TableRow& r : rows) {
            const ErrorFigures& f = r.f;
            nlohmann::json o{{label, r.label},
                             {"representation", basis_name(r.basis)},
                             {"floats", basis_floats(r.basis)},
                             {"bytes_half", basis_bytes(r.basis, true)},
                             {"rmse", f.rmse},
                             {"rel_rmse", f.rel_rmse},
                             {"smape", f.smape},
                             {"max_err", f.max_err},
                             {"bias", f.bias},
                             {"rgb_rel_rmse", f.rgb_rel_rmse},
                             {"colour_deg", f.colour_deg}};
            if (spatial) {
                o["rel_rmse_centre"] = f.rel_rmse_centre, o["rel_rmse_between"] = f.rel_rmse_between;
                o["rel_rmse_95"] = nlohmann::json::array({f.rel_rmse_lo, f.rel_rmse_hi});
            }
            out.push_back(o);
        }
        print_json(out);
        return;
    }
    if (format == "md") {
        std::printf("| %s | representation | floats/probe | bytes/probe (float, half) | RMSE | rel. RMSE%s | sMAPE | max error | bias | "
                    "RGB rel. RMSE | colour error (deg) |%s\n",
                    label, spatial ? " [95% interval]" : "", spatial ? " rel. RMSE at centres | between |" : "");
        std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |%s\n", spatial ? " --- | --- |" : "");
    } else {
        std::printf("%s,representation,floats,bytes_float,bytes_half,rmse,rel_rmse,smape,max_err,bias,rgb_rel_rmse,colour_deg%s\n", label,
                    spatial ? ",rel_rmse_centre,rel_rmse_between,rel_rmse_lo,rel_rmse_hi" : "");
    }
    for (const TableRow& r : rows) {
        const ErrorFigures& f = r.f;
        const int fl = basis_floats(r.basis);
        if (format == "md") {
            char interval[48] = "";
            if (spatial) std::snprintf(interval, sizeof interval, " [%.3f, %.3f]", f.rel_rmse_lo, f.rel_rmse_hi);
            std::printf("| %s | %s | %d | %d, %d | %.4g | %.4f%s | %.4f | %.4g | %.4f | %.4f | %.2f |", r.label.c_str(),
                        basis_name(r.basis), fl, basis_bytes(r.basis, false), basis_bytes(r.basis, true), f.rmse, f.rel_rmse, interval,
                        f.smape, f.max_err, f.bias, f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(" %.4f | %.4f |", f.rel_rmse_centre, f.rel_rmse_between);
        } else {
            std::printf("%s,%s,%d,%d,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g", r.label.c_str(), basis_name(r.basis), fl,
                        basis_bytes(r.basis, false), basis_bytes(r.basis, true), f.rmse, f.rel_rmse, f.smape, f.max_err, f.bias,
                        f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(",%.6g,%.6g,%.6g,%.6g", f.rel_rmse_centre, f.rel_rmse_between, f.rel_rmse_lo, f.rel_rmse_hi);
        }
        std::printf("\n");
    }
}

void print_specular_table(const std::vector<SpecularTableRow>& rows, const std::string& format, const char* label) {
    if (format == "json") {
        nlohmann::json out = nlohmann::json::array();
        for (const SpecularTableRow& r : rows) {
            const ErrorFigures& f = r.f;
            out.push_back({{label, r.label},
                           {"roughness", r.roughness},
                           {"method", specular::kMethodNames[int(r.method)]},
                           {"floats", basis_floats(r.stored)},
                           {"rmse", f.rmse},
                           {"rel_rmse", f.rel_rmse},
                           {"rel_rmse_95", nlohmann::json::array({f.rel_rmse_lo, f.rel_rmse_hi})},
                           {"smape", f.smape},
                           {"max_err", f.max_err},
                           {"bias", f.bias},
                           {"rgb_rel_rmse", f.rgb_rel_rmse},
                           {"colour_deg", f.colour_deg}});
        }
        print_json(out);
        return;
    }
    if (format == "md") {
        std::printf(
            "| %s | roughness | method | floats/probe | rel. RMSE [95%% interval] | sMAPE | bias | RGB rel. RMSE | colour error (deg) |\n",
            label);
        std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    } else {
        std::printf("%s,roughness,method,floats,rmse,rel_rmse,rel_rmse_lo,rel_rmse_hi,smape,max_err,bias,rgb_rel_rmse,colour_deg\n", label);
    }
    for (const SpecularTableRow& r : rows) {
        const ErrorFigures& f = r.f;
        const char* name = specular::kMethodNames[int(r.method)];
        if (format == "md")
            std::printf("| %s | %.2f | %s | %d | %.4f [%.4f, %.4f] | %.4f | %.4f | %.4f | %.2f |\n", r.label.c_str(), double(r.roughness),
                        name, basis_floats(r.stored), f.rel_rmse, f.rel_rmse_lo, f.rel_rmse_hi, f.smape, f.bias, f.rgb_rel_rmse,
                        f.colour_deg);
        else
            std::printf("%s,%g,%s,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g\n", r.label.c_str(), double(r.roughness), name,
                        basis_floats(r.stored), f.rmse, f.rel_rmse, f.rel_rmse_lo, f.rel_rmse_hi, f.smape, f.max_err, f.bias,
                        f.rgb_rel_rmse, f.colour_deg);
    }
}

std::string layer_summary(const ProbeVolume& vol) {
    std::vector<double> y(vol.layer_names.size(), 0.0);
    double total = 0;
    for (const ProbeRecord& p : vol.probes) {
        const ProbeLayer* l = vol.layers_of(p);
        if (!p.valid || !l) continue;
        for (std::size_t g = 0; g < y.size(); ++g)
            y[g] += double(l[g].t.Y);
        total += double(p.t.Y);
    }
    std::string s = std::to_string(y.size()) + ":";
    for (std::size_t g = 0; g < y.size(); ++g) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "%s %s (%.1f%% of the luma)", g ? "," : "", vol.layer_names[g].c_str(),
                      total > 0 ? 100.0 * y[g] / total : 0.0);
        s += buf;
    }
    return s;
}

} // namespace tprobe::cli
