#include "options.hpp"
#include "print.hpp"

#include <tprobe/error.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <unistd.h>

namespace tprobe::cli {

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
    for (const std::string& f : scene.files) in.push_back({f, "a file the scene reads"});
    return in;
}

std::string human_seconds(double s) {
    char b[32];
    if (s < 60) std::snprintf(b, sizeof b, "%.1fs", s);
    else std::snprintf(b, sizeof b, "%dm%02ds", int(s) / 60, int(s) % 60);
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
    std::fprintf(stderr, "\r[%.*s%*s] %llu/%llu probes  %.2f Mrays/s  ETA %s   ", fill,
                 "==============================", width - fill, "", (unsigned long long)done, (unsigned long long)total,
                 mrays, human_seconds(eta).c_str());
    std::fflush(stderr);
}

namespace {
double now_seconds() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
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
        std::fprintf(stderr, "\r%-10s [%.*s%*s] %5.1f%%  ETA %s   ", what_.c_str(), fill, "==============================", width - fill, "",
                     100.0 * f, human_seconds(f > 0 ? elapsed * (1 - f) / f : 0).c_str());
        std::fflush(stderr);
        drawn_ = true;
    };
}

void ProgressBar::finish() {
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
}

void print_json(const nlohmann::json& j) { std::printf("%s\n", j.dump().c_str()); }

nlohmann::json rgb_json(const Vec3d& v) { return nlohmann::json::array({v.x, v.y, v.z}); }

void add_threads_option(CLI::App* cmd, int& threads) {
    cmd->add_option("--threads", threads, "worker threads (default: all cores)")->check(whole_in(0, 4096));
}

void add_denoise_options(CLI::App* cmd, DenoiseOptions& d, std::string& variance) {
    cmd->add_option("--iterations", d.iterations, "a-trous iterations (default 4)")->check(whole_in(0, 8));
    cmd->add_option("--sigma-l", d.sigma_l, "luma edge-stopping (Gaussian width), in standard errors (default 1.7)")->check(number_in(0, 1e6, true));
    cmd->add_option("--sigma-v", d.sigma_v, "direction edge-stopping (Gaussian width), in standard errors of v (default 0.85)")->check(number_in(0, 1e6, true));
    cmd->add_option_function<std::string>(
           "--range-kernel", [&d](const std::string& s) { d.range_kernel = parse_range_kernel(s); },
           "edge-stopping shape in the difference z over its width: gaussian (default, exp(-z^2/2)) or laplacian (SVGF's exp(-z))")
        ->check(CLI::IsMember({"gaussian", "laplacian"}));
    cmd->add_option("--linear-iterations", d.linear_iterations,
                    "a-trous iterations, from the first, that fit a linear trend instead of the weighted mean (default 2)")
        ->check(whole_in(0, 8));
    cmd->add_option("--quadratic-iterations", d.quadratic_iterations,
                    "of those, iterations from the first that fit a second-order trend, which keeps a light's peak (default 1)")
        ->check(whole_in(0, 8));
    cmd->add_option("--variance", variance,
                    "variance source: measured (default, Welford over the samples) or t-only (a lower bound from the T-vector alone)");
    cmd->add_option_function<std::string>(
           "--direction-variance", [&d](const std::string& s) { d.direction_variance = parse_variance_source(s); },
           "direction term's variance of v: larger (default, the larger of the measured one and the T-vector's bound), t-only "
           "(the bound alone) or measured (measured at bake time alone); the bound where a volume lacks the measurement")
        ->check(CLI::IsMember({"measured", "t-only", "larger"}));
    cmd->add_option_function<std::string>(
           "--variance-pooling", [&d](const std::string& s) { d.pooling = parse_variance_pooling(s); },
           "variance the filter starts from: max (default, the larger of each probe's own and the per-sample variance over its "
           "visible 3x3x3 neighbourhood), pooled (the pooled one alone) or none (each probe's own)")
        ->check(CLI::IsMember({"none", "pooled", "max"}));
    cmd->add_option("--risk-candidates", d.risk_candidates,
                    "edge-stopping widths chosen per probe by estimated risk among this many (candidate c: sigma-l 2^c, sigma-v 4^c "
                    "times the above; default 1, the single setting)")
        ->check(whole_in(1, 6));
    cmd->add_option("--risk-pool-rounds", d.risk_pool_rounds, "3x3x3 poolings of the per-probe risk before the choice (default 2)")
        ->check(whole_in(0, 8));
    cmd->add_option("--guide-passes", d.guide_passes,
                    "first passes whose edge-stopping compares each probe's 3x3x3 open-neighbourhood mean (default 1; 0: the probes themselves)")
        ->check(whole_in(0, 8));
    cmd->add_option_function<std::string>(
           "--guide-noise", [&d](const std::string& s) { d.guide_noise = parse_guide_noise(s); },
           "what those passes measure the guides' difference against: probe (default, the probe's own standard error) or guide "
           "(the guide's)")
        ->check(CLI::IsMember({"probe", "guide"}));
    cmd->add_option("--guide-width", d.guide_width, "those passes' edge-stopping widths: --sigma-l and --sigma-v times this (default 0.7)")
        ->check(number_in(0, 1e6, true));
    cmd->add_option("--sigma-g", d.sigma_g,
                    "geometry edge-stopping (Gaussian width) on the RMS difference of two probes' surface proximity (default 0.5; 0: off)")
        ->check(number_in(0, 1e6));
    cmd->add_flag("!--filter-delta-lights", d.exact_delta_lights,
                  "filter the delta lights' exact part too (by default it is left out of the filter and added back)");
    cmd->add_flag("!--no-penumbra-totals", d.penumbra_totals,
                  "compare a probe that saw the emitters in penumbra with its neighbours' sampled parts, as other probes (by default "
                  "it reads their total light minus its own exact part, and they take nothing from it)");
}

void print_denoise(const DenoiseStats& d) {
    std::printf("denoise    %llu probes filtered, %llu invalid filled; mean relative standard error %.4f -> %.4f\n",
                (unsigned long long)d.filtered, (unsigned long long)d.filled, d.mean_rel_std_before, d.mean_rel_std_after);
    if (!d.chosen.empty()) {
        std::printf("denoise    probes per width candidate:");
        for (std::uint64_t c : d.chosen) std::printf(" %llu", (unsigned long long)c);
        std::printf("\n");
    }
}

void print_table(const std::vector<TableRow>& rows, const std::string& format, const char* label, bool spatial) {
    if (format == "json") {
        nlohmann::json out = nlohmann::json::array();
        for (const TableRow& r : rows) {
            const ErrorFigures& f = r.f;
            nlohmann::json o{{label, r.label},          {"representation", basis_name(r.basis)}, {"floats", basis_floats(r.basis)}, {"bytes_half", basis_bytes(r.basis, true)},
                             {"rmse", f.rmse},           {"rel_rmse", f.rel_rmse},                {"smape", f.smape},
                             {"max_err", f.max_err},     {"bias", f.bias},                        {"rgb_rel_rmse", f.rgb_rel_rmse},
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
        std::printf("| %s | representation | floats/probe | bytes/probe (float, half) | RMSE | rel. RMSE%s | sMAPE | max error | bias | RGB rel. RMSE | colour error (deg) |%s\n",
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
            std::printf("| %s | %s | %d | %d, %d | %.4g | %.4f%s | %.4f | %.4g | %.4f | %.4f | %.2f |", r.label.c_str(), basis_name(r.basis), fl,
                        basis_bytes(r.basis, false), basis_bytes(r.basis, true), f.rmse, f.rel_rmse, interval, f.smape, f.max_err, f.bias,
                        f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(" %.4f | %.4f |", f.rel_rmse_centre, f.rel_rmse_between);
        } else {
            std::printf("%s,%s,%d,%d,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g", r.label.c_str(), basis_name(r.basis), fl, basis_bytes(r.basis, false),
                        basis_bytes(r.basis, true), f.rmse,
                        f.rel_rmse, f.smape, f.max_err, f.bias, f.rgb_rel_rmse, f.colour_deg);
            if (spatial) std::printf(",%.6g,%.6g,%.6g,%.6g", f.rel_rmse_centre, f.rel_rmse_between, f.rel_rmse_lo, f.rel_rmse_hi);
        }
        std::printf("\n");
    }
}

} // namespace tprobe::cli
