// Error of raw and denoised volumes against `tprobe reference`, for several ray budgets, and the
// equal-error ray ratio (how many rays the raw bake needs to match the denoised one).
//   bench_denoise SCENE.json [--rays 16,32,64,128,256,512,1024] [--points 48] [--ref 8192] [--basis ahd]
//     [--config NAME:key=value,... (repeatable; compares filter settings on the same bakes)] [--seeds K]
//     [--dump N (the worst lookups at the first budget)] [--probe x,y,z (the probes around a point)]
#include <tprobe/bake.hpp>
#include <tprobe/compare.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/scene.hpp>

#include <tprobe/core/color.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

// A filter setting from "name:key=value,key=value" (keys: it, sl, sv, var, pool, lin, ridge, sel).
struct Config {
    std::string name;
    DenoiseOptions o;
};
Config parse_config(const std::string& text, const DenoiseOptions& base) {
    Config c;
    c.o = base;
    const size_t colon = text.find(':');
    c.name = text.substr(0, colon);
    if (colon == std::string::npos) return c;
    std::stringstream ss(text.substr(colon + 1));
    std::string kv;
    while (std::getline(ss, kv, ',')) {
        const size_t eq = kv.find('=');
        const std::string k = kv.substr(0, eq), v = eq == std::string::npos ? "1" : kv.substr(eq + 1);
        if (k == "it") c.o.iterations = std::stoi(v);
        else if (k == "sl") c.o.sigma_l = std::stof(v);
        else if (k == "sv") c.o.sigma_v = std::stof(v);
        else if (k == "var") c.o.variance = parse_variance_source(v);
        else if (k == "pool") c.o.pooling = parse_variance_pooling(v);
        else if (k == "lin") c.o.linear_iterations = std::stoi(v);
        else if (k == "ridge") c.o.ridge = std::stof(v);
        else if (k == "sel") c.o.linear_select = std::stof(v);
        else throw std::runtime_error("bad config key " + k);
    }
    return c;
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_denoise SCENE.json [--rays list] [--points P] [--ref S] [--basis NAME] [--spacing H] [--config NAME:k=v,...] [--seeds K] [--dump N] [--probe x,y,z]\n");
        return 2;
    }
    std::vector<std::uint32_t> rays{16, 32, 64, 128, 256, 512, 1024};
    EvalSettings es;
    es.points = 48;
    es.ref_samples = 8192;
    Basis basis = kDefaultBasis;
    double spacing = 0;
    DenoiseOptions dm;
    std::vector<std::string> config_text;
    int dump = 0, seeds = 1;
    std::vector<double> probe_at; // --probe x,y,z: the probes around it, raw, converged and per config
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--rays")) {
            rays.clear();
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ',')) rays.push_back(std::uint32_t(std::stoul(t)));
        } else if (!std::strcmp(argv[i], "--points")) es.points = std::stoul(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--ref")) es.ref_samples = std::stoull(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--basis")) basis = parse_basis(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--spacing")) spacing = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--centres")) es.centres_only = std::stoi(argv[i + 1]) != 0;
        else if (!std::strcmp(argv[i], "--iterations")) dm.iterations = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-l")) dm.sigma_l = std::stof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-v")) dm.sigma_v = std::stof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--config")) config_text.push_back(argv[i + 1]); // repeatable: compare filter settings on the same bakes
        else if (!std::strcmp(argv[i], "--seeds")) seeds = std::stoi(argv[i + 1]); // bake seeds per budget (configs only): RMS over them
        else if (!std::strcmp(argv[i], "--probe")) {
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ',')) probe_at.push_back(std::stod(t));
        } else if (!std::strcmp(argv[i], "--dump")) dump = std::stoi(argv[i + 1]); // the worst lookups at the first budget
    }
    try {
        const Scene scene = load_scene(argv[1]);
        BakeOptions o;
        o.rays = rays.front();
        o.spacing = spacing;
        o = resolve_options(scene, o);
        es.bounces = o.bounces;
        BakeStats st0;
        const std::vector<EvalPoint> pts = make_eval_points(scene, bake(scene, o, st0), es);
        std::printf("scene %s, basis %s, %zu evaluation lookups, reference %llu samples each\n", argv[1], basis_name(basis), pts.size(),
                    (unsigned long long)es.ref_samples);
        // Noise-only error: the same lookups in a converged bake (16x the largest budget) of the
        // same representation, so representation and interpolation error cancel out.
        o.rays = 16 * rays.back();
        BakeStats stc;
        const ProbeVolume converged = bake(scene, o, stc);
        std::vector<EvalPoint> conv = pts;
        for (EvalPoint& e : conv) {
            try {
                e.ref = Vec3d(query_irradiance(converged, e.p, e.n, basis, in_air_lookup()));
            } catch (const std::exception&) {
            }
        }
        // Equal-error ratio: the raw ray count (log-log interpolated) whose error equals the
        // denoised error at n rays; ">" when raw never gets that low within the sweep.
        auto ratios = [&](const char* what, const std::vector<double>& r, const std::vector<double>& d) {
            std::printf("equal-error ray ratio on %s (raw rays needed / denoised rays):", what);
            for (size_t i = 0; i < rays.size(); ++i) {
                const double target = d[i];
                double need = -1;
                if (r.front() <= target) need = rays.front();
                for (size_t j = 0; need < 0 && j + 1 < rays.size(); ++j)
                    if (r[j] >= target && r[j + 1] <= target) {
                        const double t = (std::log(r[j]) - std::log(target)) / (std::log(r[j]) - std::log(r[j + 1]));
                        need = std::exp(std::log(double(rays[j])) + t * (std::log(double(rays[j + 1])) - std::log(double(rays[j]))));
                    }
                if (need > 0) std::printf("  %u: %.1fx", rays[i], need / rays[i]);
                else std::printf("  %u: >%.0fx", rays[i], double(rays.back()) / rays[i]);
            }
            std::printf("\n");
        };
        if (!config_text.empty()) {
            std::vector<Config> cfgs;
            for (const std::string& t : config_text) cfgs.push_back(parse_config(t, dm));
            std::vector<double> nraw, nraw_s;
            std::vector<std::vector<double>> nden(cfgs.size()), nden_s(cfgs.size());
            // Per lookup: luma of the volume's estimate, NaN where the lookup fails.
            auto lumas = [&](const ProbeVolume& v) {
                std::vector<double> out(conv.size(), std::nan(""));
                for (size_t k = 0; k < conv.size(); ++k) {
                    try {
                        out[k] = luma(Vec3d(query_irradiance(v, conv[k].p, conv[k].n, basis, in_air_lookup())));
                    } catch (const std::exception&) {
                    }
                }
                return out;
            };
            // Over seeds: relRMSE from the mean squared error, the share of it that is bias (the
            // per-lookup mean error, squared), mean sMAPE.
            struct Acc {
                std::vector<double> s1, s2;
                double smape = 0;
                void add(const std::vector<double>& est, const std::vector<double>& ref) {
                    if (s1.empty()) s1.assign(ref.size(), 0), s2.assign(ref.size(), 0);
                    double sm = 0;
                    size_t cnt = 0;
                    for (size_t k = 0; k < ref.size(); ++k) {
                        if (std::isnan(est[k]) || std::isnan(ref[k])) continue;
                        const double rf = ref[k], d = est[k] - rf;
                        s1[k] += d, s2[k] += d * d;
                        sm += (std::fabs(est[k]) + std::fabs(rf)) > 0 ? 2 * std::fabs(d) / (std::fabs(est[k]) + std::fabs(rf)) : 0.0;
                        ++cnt;
                    }
                    smape += cnt ? sm / double(cnt) : 0;
                }
                void report(const std::vector<EvalPoint>& ref, int seeds, double& rel, double& bias_share, double& sm) const {
                    double mse = 0, b2 = 0, sref = 0;
                    for (size_t k = 0; k < ref.size(); ++k) {
                        mse += s2[k] / seeds;
                        b2 += (s1[k] / seeds) * (s1[k] / seeds);
                        sref += luma(ref[k].ref);
                    }
                    const double nn = double(ref.size());
                    rel = std::sqrt(mse / nn) / (sref / nn);
                    bias_share = mse > 0 ? b2 / mse : 0;
                    sm = smape / seeds;
                }
            };
            const std::uint64_t seed0 = o.seed;
            // Seeds also move placement, so each seed has its own converged bake.
            std::vector<std::vector<double>> conv_l(static_cast<size_t>(seeds));
            for (int sd = 0; sd < seeds; ++sd) {
                if (sd == 0) {
                    conv_l[0].resize(conv.size());
                    for (size_t k = 0; k < conv.size(); ++k) conv_l[0][k] = luma(conv[k].ref);
                    continue;
                }
                BakeOptions oc = o;
                oc.rays = 16 * rays.back();
                oc.seed = seed0 + std::uint64_t(sd);
                BakeStats sc;
                conv_l[size_t(sd)] = lumas(bake(scene, oc, sc));
            }
            for (std::uint32_t n : rays) {
                o.rays = n;
                Acc araw;
                std::vector<Acc> aden(cfgs.size());
                for (int sd = 0; sd < seeds; ++sd) {
                    o.seed = seed0 + std::uint64_t(sd);
                    BakeStats st;
                    const ProbeVolume v = bake(scene, o, st);
                    const std::vector<double> lr = lumas(v);
                    araw.add(lr, conv_l[size_t(sd)]);
                    for (size_t c = 0; c < cfgs.size(); ++c) {
                        DenoiseStats ds;
                        const ProbeVolume d = denoise(v, cfgs[c].o, ds);
                        const std::vector<double> ld = lumas(d);
                        aden[c].add(ld, conv_l[size_t(sd)]);
                        if (probe_at.size() == 3 && n == rays.front() && sd == 0) {
                            const double h = v.spacing;
                            const int pi = int(std::lround(probe_at[0] / h)), pj = int(std::lround(probe_at[1] / h)), pk = int(std::lround(probe_at[2] / h));
                            std::printf("  [%s] level-0 probes around (%d %d %d): Y raw +- sd | conv | den +- sd ; v raw | conv | den\n", cfgs[c].name.c_str(), pi, pj, pk);
                            for (int dz = -1; dz <= 1; ++dz)
                                for (int dy = -1; dy <= 1; ++dy)
                                    for (int dx = -1; dx <= 1; ++dx) {
                                        const long a = v.find(0, pi + dx, pj + dy, pk + dz), cc = converged.find(0, pi + dx, pj + dy, pk + dz);
                                        if (a < 0 || !v.probes[size_t(a)].valid) continue;
                                        const ProbeRecord &r = v.probes[size_t(a)], &dd = d.probes[size_t(a)];
                                        const ProbeRecord* cv = cc >= 0 ? &converged.probes[size_t(cc)] : nullptr;
                                        std::printf("    %+d%+d%+d n%u  %8.3f +- %6.3f | %8.3f | %8.3f +- %6.3f ; (%6.2f %6.2f %6.2f) | (%6.2f %6.2f %6.2f) | (%6.2f %6.2f %6.2f)\n", dx, dy, dz, r.samples,
                                                    r.t.Y, std::sqrt(r.var_luma), cv ? cv->t.Y : -1.0f, dd.t.Y, std::sqrt(dd.var_luma), r.t.v.x, r.t.v.y, r.t.v.z, cv ? cv->t.v.x : 0.f,
                                                    cv ? cv->t.v.y : 0.f, cv ? cv->t.v.z : 0.f, dd.t.v.x, dd.t.v.y, dd.t.v.z);
                                    }
                        }
                        if (dump > 0 && n == rays.front() && sd == 0) {
                            // The lookups that carry the squared error, raw and denoised.
                            struct Row { double e; size_t k; };
                            std::vector<Row> rows;
                            double tot_r = 0, tot_d = 0;
                            for (size_t k = 0; k < conv.size(); ++k) {
                                if (std::isnan(lr[k]) || std::isnan(ld[k])) continue;
                                const double rf = luma(conv[k].ref);
                                tot_r += (lr[k] - rf) * (lr[k] - rf), tot_d += (ld[k] - rf) * (ld[k] - rf);
                                rows.push_back({std::max((lr[k] - rf) * (lr[k] - rf), (ld[k] - rf) * (ld[k] - rf)), k});
                            }
                            std::sort(rows.begin(), rows.end(), [](const Row& x, const Row& y) { return x.e > y.e; });
                            std::printf("  [%s] total sq err raw %.4g den %.4g\n", cfgs[c].name.c_str(), tot_r, tot_d);
                            for (int r = 0; r < dump && r < int(rows.size()); ++r) {
                                const size_t k = rows[size_t(r)].k;
                                const EvalPoint& e = conv[k];
                                const double rf = luma(e.ref);
                                std::printf("    p (%.3f %.3f %.3f) n (%.2f %.2f %.2f) %s ref %.4g raw %.4g (sq %.3g) den %.4g (sq %.3g)\n", e.p.x, e.p.y,
                                            e.p.z, e.n.x, e.n.y, e.n.z, e.at_probe ? "centre " : "between", rf, lr[k], (lr[k] - rf) * (lr[k] - rf), ld[k],
                                            (ld[k] - rf) * (ld[k] - rf));
                            }
                        }
                    }
                }
                double rel, bs, sm;
                araw.report(conv, seeds, rel, bs, sm);
                nraw.push_back(rel), nraw_s.push_back(sm);
                std::printf("%6u rays  raw %.4f/%.4f", n, rel, sm);
                for (size_t c = 0; c < cfgs.size(); ++c) {
                    aden[c].report(conv, seeds, rel, bs, sm);
                    nden[c].push_back(rel), nden_s[c].push_back(sm);
                    std::printf("  %s %.4f/%.4f b%.2f", cfgs[c].name.c_str(), rel, sm, bs);
                }
                std::printf("\n");
                std::fflush(stdout);
            }
            for (size_t c = 0; c < cfgs.size(); ++c) {
                std::printf("[%s] ", cfgs[c].name.c_str());
                ratios("noise-only relRMSE", nraw, nden[c]);
                std::printf("[%s] ", cfgs[c].name.c_str());
                ratios("noise-only sMAPE", nraw_s, nden_s[c]);
            }
            return 0;
        }
        std::printf("%8s | %10s %8s | %10s %8s | %10s %8s   (relRMSE, sMAPE)\n", "rays", "raw", "", "den.meas", "", "den.t-only", "");
        std::vector<double> raw, den_m, den_s, noise_raw, noise_den, noise_raw_s, noise_den_s;
        for (std::uint32_t n : rays) {
            o.rays = n;
            BakeStats st;
            const ProbeVolume v = bake(scene, o, st);
            DenoiseOptions dsd = dm;
            dsd.variance = VarianceSource::t_only;
            DenoiseStats s1, s2;
            const ErrorFigures fr = measure_error(v, basis, pts), fm = measure_error(denoise(v, dm, s1), basis, pts),
                               fs = measure_error(denoise(v, dsd, s2), basis, pts);
            // The equal-error ratio is taken on sMAPE: every lookup counts alike, so one bright
            // probe beside the light cannot decide it.
            raw.push_back(fr.smape);
            den_m.push_back(fm.smape);
            den_s.push_back(fs.smape);
            const ProbeVolume vm = denoise(v, dm, s1), vs = denoise(v, dsd, s2);
            const ErrorFigures cr = measure_error(v, basis, conv), cm = measure_error(vm, basis, conv), cs = measure_error(vs, basis, conv);
            std::printf("%8u | %10.4f %8.4f | %10.4f %8.4f | %10.4f %8.4f || noise-only relRMSE %.4f %.4f %.4f sMAPE %.4f %.4f %.4f\n", n,
                        fr.rel_rmse, fr.smape, fm.rel_rmse, fm.smape, fs.rel_rmse, fs.smape, cr.rel_rmse, cm.rel_rmse, cs.rel_rmse, cr.smape,
                        cm.smape, cs.smape);
            noise_raw.push_back(cr.rel_rmse);
            noise_den.push_back(cm.rel_rmse);
            noise_raw_s.push_back(cr.smape);
            noise_den_s.push_back(cm.smape);
            std::fflush(stdout);
        }
        ratios("sMAPE vs reference", raw, den_m);
        ratios("noise-only relRMSE", noise_raw, noise_den);
        ratios("noise-only sMAPE", noise_raw_s, noise_den_s);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_denoise: %s\n", e.what());
        return 1;
    }
}
