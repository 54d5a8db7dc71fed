#include "tprobe/eval/sweep.hpp"

#include "eval/chart.hpp"
#include "tprobe/bake.hpp"
#include "tprobe/error.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <system_error>

namespace tprobe {

std::vector<SweepRow> sweep(const Scene& scene, const SweepSettings& s, const std::function<void(const std::string&)>& log) {
    if (s.rays.empty() || s.denoise.empty() || s.target_errors.empty()) throw Error("sweep: every setting list needs at least one value");
    for (double e : s.target_errors)
        if (!(e >= 0) || !std::isfinite(e)) throw Error("sweep: --target-error values must be finite and >= 0");
    BakeOptions base;
    base.spacing = s.spacing;
    base = resolve_options(scene, base);
    EvalSettings es = s.eval;
    es.bounces = base.bounces;
    // One set of evaluation points for every setting: placement does not depend on the ray budget,
    // so a cheap first bake fixes them.
    std::vector<EvalPoint> pts;
    {
        BakeOptions o = base;
        o.rays = 16;
        BakeStats st;
        pts = make_eval_points(scene, bake(scene, o, st), es);
    }
    std::vector<SweepRow> rows;
    for (double target : s.target_errors)
        for (std::uint32_t rays : s.rays) {
            BakeOptions o = base;
            o.rays = rays;
            o.target_error = target;
            BakeStats st;
            const auto t0 = std::chrono::steady_clock::now();
            const ProbeVolume raw = bake(scene, o, st);
            const double bake_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            for (bool dn : s.denoise) {
                const auto t1 = std::chrono::steady_clock::now();
                ProbeVolume den;
                if (dn) {
                    DenoiseStats ds;
                    den = denoise(raw, s.denoise_options, ds);
                }
                const double seconds = bake_seconds + std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
                const ProbeVolume& v = dn ? den : raw;
                for (Basis b : all_bases()) {
                    SweepRow r;
                    r.rays = rays, r.denoised = dn, r.target_error = target, r.seconds = seconds, r.samples = st.probe_samples, r.basis = b;
                    r.error = measure_error(v, b, pts);
                    rows.push_back(r);
                }
                if (log) {
                    char line[200];
                    std::snprintf(line, sizeof line, "rays %u%s%s: %.2fs, %llu samples", rays, dn ? ", denoised" : "",
                                  target > 0 ? (", target " + std::to_string(target)).c_str() : "", seconds,
                                  (unsigned long long)st.probe_samples);
                    log(line);
                }
            }
        }
    return rows;
}

std::string sweep_csv(const std::vector<SweepRow>& rows) {
    std::string o = "rays,denoise,target_error,seconds,samples,representation,floats,rmse,rel_rmse,smape,max_err,bias,rel_rmse_centre,rel_"
                    "rmse_between,rgb_rel_rmse,colour_deg\n";
    char b[512];
    for (const SweepRow& r : rows) {
        std::snprintf(b, sizeof b, "%u,%s,%.6g,%.6g,%llu,%s,%d,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g\n", r.rays,
                      r.denoised ? "on" : "off", r.target_error, r.seconds, (unsigned long long)r.samples, basis_name(r.basis),
                      basis_floats(r.basis), r.error.rmse, r.error.rel_rmse, r.error.smape, r.error.max_err, r.error.bias,
                      r.error.rel_rmse_centre, r.error.rel_rmse_between, r.error.rgb_rel_rmse, r.error.colour_deg);
        o += b;
    }
    return o;
}

std::string sweep_chart_svg(const std::vector<SweepRow>& rows, const std::string& title, bool at_centres) {
    static const char* colours[] = {"#1f77b4", "#7f7f7f", "#bcbd22", "#2ca02c", "#9467bd", "#d62728",
                                    "#ff7f0e", "#aec7e8", "#8c564b", "#17becf", "#e377c2", "#000000"};
    static_assert(sizeof colours / sizeof colours[0] >= int(Basis::sh2) + 1, "one colour per basis");
    std::map<std::string, ChartSeries> by_key;
    std::vector<std::string> order;
    for (const SweepRow& r : rows) {
        if (r.basis == Basis::tvec_literal) continue; // 2-3x too bright everywhere: it would only flatten the chart
        std::string key = basis_name(r.basis);
        if (r.denoised) key += " denoised";
        if (r.target_error > 0) key += " target " + std::to_string(r.target_error).substr(0, 5);
        auto it = by_key.find(key);
        if (it == by_key.end()) {
            ChartSeries c;
            c.name = key;
            c.colour = colours[int(r.basis)];
            // Solid: uniform raw; dashed: denoised; dotted: variance-driven; dash-dot: both.
            c.dash = r.target_error > 0 ? (r.denoised ? "8,3,2,3" : "2,3") : (r.denoised ? "6,4" : "");
            it = by_key.emplace(key, c).first;
            order.push_back(key);
        }
        it->second.points.push_back({r.seconds, at_centres ? r.error.rel_rmse_centre : r.error.rel_rmse});
    }
    std::vector<ChartSeries> series;
    for (const auto& k : order)
        series.push_back(by_key[k]);
    ChartSpec spec;
    spec.title = title;
    spec.x_label = "bake seconds (placement + tracing + denoising)";
    spec.y_label = at_centres ? "relative RMSE at probe centres" : "relative RMSE vs reference";
    spec.y_marks = {{0.05, "5%"}, {0.02, "2%"}};
    return line_chart_svg(spec, series);
}

void write_sweep_files(const std::vector<SweepRow>& rows, const std::string& dir, const std::string& name) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw Error(dir + ": cannot create the output folder (" + ec.message() + ")");
    write_text_file(dir + "/sweep.csv", sweep_csv(rows));
    write_text_file(dir + "/sweep.svg", sweep_chart_svg(rows, name + ": error against bake time"));
    write_text_file(dir + "/sweep-centres.svg", sweep_chart_svg(rows, name + ": error at probe centres against bake time", true));
}

const SweepRow* cheapest_reaching(const std::vector<SweepRow>& rows, Basis basis, double limit, bool at_centres) {
    const SweepRow* best = nullptr;
    for (const SweepRow& r : rows) {
        const double e = at_centres ? r.error.rel_rmse_centre : r.error.rel_rmse;
        if (r.basis == basis && r.error.count > 0 && e <= limit && (!best || r.seconds < best->seconds)) best = &r;
    }
    return best;
}

} // namespace tprobe
