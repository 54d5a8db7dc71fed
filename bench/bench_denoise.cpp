// Error of raw and denoised volumes against `tprobe reference`, for several ray budgets, the
// equal-error ray ratio (how many rays the raw bake needs to match the denoised one), and the mean
// luma of raw and denoised lookups against the converged bake's.
//   bench_denoise SCENE.json [--rays 16,32,64,128,256,512,1024] [--points 48] [--ref 8192] [--basis ahd]
//     [--config NAME:key=value,... (repeatable; compares filter settings on the same bakes)] [--seeds K]
//     [--dump N (the worst lookups at the first budget)] [--probe x,y,z (the probes around a point)]
// A config with oracle=R replaces the filter by the oracle bound (oracle_filter below), which
// knows the converged bake; truevar=K gives the filter each probe's true variance, from K more
// bakes (calibrate_variances), and penoracle=1 the converged light of the probes in penumbra
// (penumbra_oracle): bounds on what better variances or a better penumbra estimate could give.
#include <tprobe/bake.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/eval/compare.hpp>
#include <tprobe/eval/render.hpp>
#include <tprobe/export.hpp>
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

// A filter setting from "name:key=value,key=value". The product's options (DenoiseOptions): it,
// sl, sv, geo (the geometry term's width, 0: off), lin. The research switches
// (DenoiseOptions::Research): dv, pool, ridge, sel (the linear fit's share), qsel (the second-order fit's), quad, exact (0: filter the
// delta lights' part too), pen (0: penumbra probes compare their neighbours' sampled parts), guide (passes with the prefiltered guide),
// gnoise (probe or guide: what the guided passes measure against), gw (the guided passes' width factor). The bench's own: oracle, truevar
// (tvs: its scale), penoracle. var, log, kernel, risk and riskpool named variants since removed (kRemovedKeys).
struct Config {
    std::string name;
    DenoiseOptions o;
    int truevar = 0;   // > 0: the probes' variances from the spread over this many more bakes (calibrate_variances)
    float tvscale = 1; // times this
    int penoracle = 0; // 1: probes in penumbra take the converged bake's payload (penumbra_oracle); 2: keeping their variances
    int oracle = 0;    // > 0: the oracle bound over a (2 oracle + 1)^3 window instead of the filter
};
// Keys of variants that measured worse and were removed from the filter; the commit before their
// removal still has them.
const char* const kRemovedKeys[] = {"var", "log", "kernel", "risk", "riskpool"};
constexpr const char* kRemovedAfter = "bb00d6b";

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
        DenoiseOptions::Research& r = c.o.research;
        if (k == "it")
            c.o.iterations = std::stoi(v);
        else if (k == "sl")
            c.o.sigma_l = std::stof(v);
        else if (k == "sv")
            c.o.sigma_v = std::stof(v);
        else if (k == "geo")
            c.o.sigma_g = std::stof(v);
        else if (k == "lin")
            c.o.linear_iterations = std::stoi(v);
        else if (k == "dv")
            r.direction_variance = parse_variance_source(v);
        else if (k == "pool")
            r.pooling = parse_variance_pooling(v);
        else if (k == "ridge")
            r.ridge = std::stof(v);
        else if (k == "qsel")
            r.quadratic_select = std::stof(v);
        else if (k == "sel")
            r.linear_select = std::stof(v);
        else if (k == "quad")
            r.quadratic_iterations = std::stoi(v);
        else if (k == "exact")
            r.exact_delta_lights = std::stoi(v) != 0;
        else if (k == "pen")
            r.penumbra_totals = std::stoi(v) != 0;
        else if (k == "guide")
            r.guide_passes = std::stoi(v);
        else if (k == "gnoise")
            r.guide_noise = parse_guide_noise(v);
        else if (k == "gw")
            r.guide_width = std::stof(v);
        else if (k == "oracle")
            c.oracle = std::stoi(v);
        else if (k == "truevar")
            c.truevar = std::stoi(v);
        else if (k == "penoracle")
            c.penoracle = std::stoi(v);
        else if (k == "tvs")
            c.tvscale = std::stof(v);
        else if (std::find(std::begin(kRemovedKeys), std::end(kRemovedKeys), k) != std::end(kRemovedKeys))
            throw std::runtime_error("config key " + k + ": that variant was removed from the filter (it is in commit " + kRemovedAfter +
                                     ")");
        else
            throw std::runtime_error("bad config key " + k);
    }
    return c;
}

// Solves the dense system A x = b (n x n, row-major, overwritten) by Gaussian elimination with
// partial pivoting; false when singular.
bool solve_dense(std::vector<double>& A, std::vector<double>& b, size_t n) {
    for (size_t c = 0; c < n; ++c) {
        size_t piv = c;
        for (size_t r = c + 1; r < n; ++r)
            if (std::fabs(A[r * n + c]) > std::fabs(A[piv * n + c])) piv = r;
        if (!(std::fabs(A[piv * n + c]) > 0)) return false;
        if (piv != c) {
            for (size_t k = 0; k < n; ++k)
                std::swap(A[c * n + k], A[piv * n + k]);
            std::swap(b[c], b[piv]);
        }
        for (size_t r = c + 1; r < n; ++r) {
            const double f = A[r * n + c] / A[c * n + c];
            if (f == 0) continue;
            for (size_t k = c; k < n; ++k)
                A[r * n + k] -= f * A[c * n + k];
            b[r] -= f * b[c];
        }
    }
    for (size_t r = n; r-- > 0;) {
        double s = b[r];
        for (size_t k = r + 1; k < n; ++k)
            s -= A[r * n + k] * b[k];
        b[r] = s / A[r * n + r];
    }
    return true;
}

// The oracle bound: what a spatial filter could reach over these probes if it knew the answer.
// Per valid probe p, the affine weights w (sum w = 1) over p and the probes q reachable from p
// inside a (2R+1)^3 window through open unit steps (the visibility bits and the lookups'
// visibility rule, as the denoiser walks) that minimise the expected squared error of (Y, v):
//   sum_c (sum_q w_q mu_c,q - mu_c,p)^2 + sum_q w_q^2 (s2_Y,q + s2_v,q),
// mu the converged bake's values (the noise-only error's reference), s2 the raw bake's variances
// of the mean, taken from the converged bake's measured ones scaled by its sample count (accurate;
// the raw bake's own are noisy). Every payload is blended with those weights. This is the best
// linear filter whose weights do not depend on the noise, per probe and with the truth known: a
// bound for the filter family (which also chooses weights from noisy data), not a filter.
ProbeVolume oracle_filter(const ProbeVolume& raw, const ProbeVolume& conv, int R) {
    ProbeVolume out = raw;
    const size_t n = raw.probes.size();
    static const NeighbourOffsets nb;
    auto sees = [&](const ProbeRecord& from, const ProbeRecord& to) { return raw.sees(from, to); };
    auto step = [&](long cur, int sx, int sy, int sz) -> long {
        const ProbeRecord& p = raw.probes[size_t(cur)];
        const int b = NeighbourOffsets::index_of(sx, sy, sz);
        if (!(p.visibility >> b & 1u)) return -1;
        const long q = raw.find(p.level, p.i + sx, p.j + sy, p.k + sz);
        if (q < 0 || !raw.probes[size_t(q)].valid || !sees(p, raw.probes[size_t(q)]) || !sees(raw.probes[size_t(q)], p)) return -1;
        return q;
    };
    auto sgn = [](int x) { return (x > 0) - (x < 0); };
    auto reach = [&](size_t p, int dx, int dy, int dz) -> long {
        long cur = long(p);
        while (cur >= 0 && (dx || dy || dz)) {
            const int sx = sgn(dx), sy = sgn(dy), sz = sgn(dz);
            cur = step(cur, sx, sy, sz);
            dx -= sx, dy -= sy, dz -= sz;
        }
        return cur;
    };
    auto conv_of = [&](size_t i) -> const ProbeRecord* {
        const ProbeRecord& p = raw.probes[i];
        const long c = conv.find(p.level, p.i, p.j, p.k);
        return c >= 0 && conv.probes[size_t(c)].valid ? &conv.probes[size_t(c)] : nullptr;
    };
    std::vector<size_t> taps;
    std::vector<double> A, b;
    for (size_t i = 0; i < n; ++i) {
        const ProbeRecord& p = raw.probes[i];
        const ProbeRecord* cp = conv_of(i);
        if (!p.valid || !cp || p.samples == 0) continue;
        taps.clear();
        for (int z = -R; z <= R; ++z)
            for (int y = -R; y <= R; ++y)
                for (int x = -R; x <= R; ++x) {
                    const long q = (x || y || z) ? reach(i, x, y, z) : long(i);
                    if (q >= 0 && raw.probes[size_t(q)].samples > 0 && conv_of(size_t(q))) taps.push_back(size_t(q));
                }
        const size_t m = taps.size(), k = m + 1;
        A.assign(k * k, 0), b.assign(k, 0);
        double tr = 0;
        auto mu = [&](const ProbeRecord& c, int comp) { return comp == 0 ? double(c.t.Y) : double(c.t.v[comp - 1]); };
        for (size_t r = 0; r < m; ++r) {
            const ProbeRecord& cr = *conv_of(taps[r]);
            for (size_t c = 0; c < m; ++c) {
                const ProbeRecord& cc = *conv_of(taps[c]);
                double s = 0;
                for (int comp = 0; comp < 4; ++comp)
                    s += mu(cr, comp) * mu(cc, comp);
                A[r * k + c] = 2 * s;
            }
            const double scale = double(cr.samples) / double(raw.probes[taps[r]].samples);
            const double vv = cr.var_v >= 0 ? cr.var_v : cr.var_t_only;
            const double s2 = (std::max(0.0f, cr.var_luma) + std::max(0.0, vv)) * scale;
            A[r * k + r] += 2 * s2;
            tr += A[r * k + r];
            double rhs = 0;
            for (int comp = 0; comp < 4; ++comp)
                rhs += mu(cr, comp) * mu(*cp, comp);
            b[r] = 2 * rhs;
            A[r * k + m] = A[m * k + r] = 1;
        }
        for (size_t r = 0; r < m; ++r)
            A[r * k + r] += 1e-12 * tr / double(m); // a floor against exact ties
        b[m] = 1;
        if (!solve_dense(A, b, k)) continue;
        ProbeRecord& o = out.probes[i];
        o.t = TVectorf{};
        o.sh = SHL2RGB<float>{};
        o.zh3_zonal = Vec3f{};
        for (size_t r = 0; r < m; ++r) {
            const float w = float(b[r]);
            const ProbeRecord& q = raw.probes[taps[r]];
            accumulate(o.t, q.t, w);
            for (int c = 0; c < 9; ++c)
                o.sh.c[c] += q.sh.c[c] * w;
            o.zh3_zonal += q.zh3_zonal * w;
        }
    }
    return out;
}

// An oracle calibration of the variances the filter reads: per valid probe of v, the sample
// variance of the sampled part's Y and v (the trace) over the bakes `calib` (other seeds, the same
// budget) where the probe sits at the same position (seeds also move placement), times `scale`, in
// place of var_luma, var_v and the T-only bound. Probes found in fewer than 4 of them keep their
// own, times the median ratio of the calibrated ones. What the filter reaches with the true noise
// of each probe instead of its estimate.
void calibrate_variances(ProbeVolume& v, const std::vector<ProbeVolume>& calib, float scale) {
    std::vector<double> ratio_l, ratio_v;
    std::vector<char> done(v.probes.size(), 0);
    for (size_t i = 0; i < v.probes.size(); ++i) {
        ProbeRecord& p = v.probes[i];
        if (!p.valid) continue;
        double sy = 0, syy = 0, svv = 0;
        Vec3d sv{};
        int m = 0;
        for (const ProbeVolume& c : calib) {
            const long q = c.find(p.level, p.i, p.j, p.k);
            if (q < 0) continue;
            const ProbeRecord& r = c.probes[size_t(q)];
            if (!r.valid || !(r.offset.x == p.offset.x && r.offset.y == p.offset.y && r.offset.z == p.offset.z)) continue;
            const double Y = double(r.t.Y) - double(r.delta.Y); // the exact part has no noise
            const Vec3d vv = Vec3d(r.t.v) - Vec3d(r.delta.v);
            sy += Y, syy += Y * Y, sv += vv, svv += dot(vv, vv), ++m;
        }
        if (m < 4) continue;
        const double vl = (syy - sy * sy / m) / (m - 1), vv = (svv - dot(sv, sv) / m) / (m - 1);
        if (p.var_luma > 0) ratio_l.push_back(vl / double(p.var_luma));
        if (p.var_v > 0) ratio_v.push_back(vv / double(p.var_v));
        p.var_luma = float(vl * scale), p.var_v = p.var_t_only = float(vv * scale);
        done[i] = 1;
    }
    auto median = [](std::vector<double> x) {
        if (x.empty()) return 1.0;
        std::nth_element(x.begin(), x.begin() + long(x.size() / 2), x.end());
        return x[x.size() / 2];
    };
    const double ml = median(ratio_l), mv = median(ratio_v);
    for (size_t i = 0; i < v.probes.size(); ++i) {
        ProbeRecord& p = v.probes[i];
        if (p.valid && !done[i]) p.var_luma *= float(ml * scale), p.var_v *= float(mv * scale), p.var_t_only = p.var_v;
    }
    std::fprintf(stderr, "  calibrated variances: %zu probes; median calibrated / measured: luma %.3f, v %.3f\n", ratio_l.size(), ml, mv);
}

// A perfect estimator of the light of probes in penumbra (ProbeRecord::emitters_sampled: the
// bound on what a better one, a ratio estimator say, could give): each takes the converged bake's
// record where that has the probe at the same position, with its own sample count and its
// variances times 1e-4 (or kept, keep_variance).
void penumbra_oracle(ProbeVolume& v, const ProbeVolume& conv, bool keep_variance) {
    size_t replaced = 0, penumbra = 0;
    for (ProbeRecord& p : v.probes) {
        if (!p.valid || !p.emitters_sampled) continue;
        ++penumbra;
        const long q = conv.find(p.level, p.i, p.j, p.k);
        if (q < 0) continue;
        const ProbeRecord& r = conv.probes[size_t(q)];
        if (!r.valid || !(r.offset.x == p.offset.x && r.offset.y == p.offset.y && r.offset.z == p.offset.z)) continue;
        const float f = keep_variance ? 1.0f : 1e-4f;
        const float vl = p.var_luma * f, vv = p.var_v * f, vt = p.var_t_only * f;
        const std::uint32_t samples = p.samples;
        p = r;
        p.samples = samples, p.var_luma = vl, p.var_v = vv, p.var_t_only = vt;
        ++replaced;
    }
    std::fprintf(stderr, "  penumbra oracle: %zu of %zu probes in penumbra replaced\n", replaced, penumbra);
}

// A volume rendered probe-lit from one camera, through the .nvdb export's default decode and the
// runtime header, as `tprobe render --volume` draws it.
Image render_lit(const Scene& scene, const ProbeVolume& vol, const Camera& cam, int pixels) {
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(vol, ExportOptions{}, es);
    const rt::AlignedBytes aligned(bytes.data(), bytes.size());
    rt::Volume rv;
    if (rv.load(aligned.data(), aligned.size()) != rt::Status::ok) throw std::runtime_error("bench_denoise: the export did not load");
    RenderOptions ro;
    ro.width = ro.height = pixels;
    return render_probe_lit(scene, rv, cam, ro);
}

// The mean of per-seed ratios and their min..max.
void ratio_summary(const std::vector<double>& r, double& mean, double& lo, double& hi) {
    mean = lo = hi = 0;
    if (r.empty()) return;
    for (double x : r)
        mean += x;
    mean /= double(r.size());
    lo = *std::min_element(r.begin(), r.end()), hi = *std::max_element(r.begin(), r.end());
}

// The mean over seeds of a config's ratio over the raw bake's of the same seed (paired: the
// seeds' own noise cancels, what is left is what the filter adds or removes).
double paired_ratio(const std::vector<double>& den, const std::vector<double>& raw) {
    double s = 0;
    for (size_t k = 0; k < raw.size(); ++k)
        s += raw[k] > 0 ? den[k] / raw[k] : 0;
    return s / double(std::max<size_t>(1, raw.size()));
}

// Image-space figures over the seeds (--camera): the mean block error against the converged bake's
// render and the mean luma ratios, as bench_image_error measures them.
struct ImageAcc {
    double block = 0, worst_block = 0;
    std::vector<double> ratios; // per seed, against the converged render
    int n = 0;
    void add(const Image& a, const Image& ref, int block_px) {
        ErrorSummary es;
        block_error(a, ref, block_px, es);
        double la = 0, lr = 0;
        for (size_t i = 0; i < a.pixels.size(); ++i)
            la += luma(a.pixels[i]), lr += luma(ref.pixels[i]);
        block += es.block_rel_error, worst_block = std::max(worst_block, es.block_rel_error);
        ratios.push_back(lr > 0 ? la / lr : 0);
        ++n;
    }
};

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_denoise SCENE.json [--rays list] [--points P] [--ref S] [--basis NAME] [--spacing H] [--config "
                             "NAME:k=v,...] [--seeds K] [--dump N] [--probe x,y,z] [--camera NAME [--image PX] [--block PX]]\n");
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
    std::string camera_name;      // --camera NAME: also render every bake probe-lit from the scene's camera
    int image_px = 192, block_px = 32;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--rays")) {
            rays.clear();
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ','))
                rays.push_back(std::uint32_t(std::stoul(t)));
        } else if (!std::strcmp(argv[i], "--points"))
            es.points = std::stoul(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--ref"))
            es.ref_samples = std::stoull(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--basis"))
            basis = parse_basis(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--spacing"))
            spacing = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--centres"))
            es.centres_only = std::stoi(argv[i + 1]) != 0;
        else if (!std::strcmp(argv[i], "--iterations"))
            dm.iterations = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-l"))
            dm.sigma_l = std::stof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-v"))
            dm.sigma_v = std::stof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--config"))
            config_text.push_back(argv[i + 1]); // repeatable: compare filter settings on the same bakes
        else if (!std::strcmp(argv[i], "--seeds"))
            seeds = std::stoi(argv[i + 1]); // bake seeds per budget (configs only): RMS over them
        else if (!std::strcmp(argv[i], "--probe")) {
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ','))
                probe_at.push_back(std::stod(t));
        } else if (!std::strcmp(argv[i], "--camera"))
            camera_name = argv[i + 1];
        else if (!std::strcmp(argv[i], "--image"))
            image_px = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--block"))
            block_px = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--dump"))
            dump = std::stoi(argv[i + 1]); // the worst lookups at the first budget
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
                if (need > 0)
                    std::printf("  %u: %.1fx", rays[i], need / rays[i]);
                else
                    std::printf("  %u: >%.0fx", rays[i], double(rays.back()) / rays[i]);
            }
            std::printf("\n");
        };
        const Camera* cam = nullptr;
        if (!camera_name.empty()) {
            if (config_text.empty()) throw std::runtime_error("--camera compares configs: give at least one --config");
            for (const auto& named : scene.cameras)
                if (named.first == camera_name) cam = &named.second;
            if (!cam) throw std::runtime_error(std::string(argv[1]) + " has no camera named '" + camera_name + "'");
            if (image_px < 1 || block_px < 1) throw std::runtime_error("--image and --block take a positive number of pixels");
        }
        if (!config_text.empty()) {
            std::vector<Config> cfgs;
            for (const std::string& t : config_text)
                cfgs.push_back(parse_config(t, dm));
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
                double smape = 0, sum_est = 0, sum_ref = 0; // the mean luma ratio: light added or removed
                std::vector<double> ratios;                 // per seed
                void add(const std::vector<double>& est, const std::vector<double>& ref) {
                    if (s1.empty()) s1.assign(ref.size(), 0), s2.assign(ref.size(), 0);
                    double sm = 0, se = 0, sr = 0;
                    size_t cnt = 0;
                    for (size_t k = 0; k < ref.size(); ++k) {
                        if (std::isnan(est[k]) || std::isnan(ref[k])) continue;
                        const double rf = ref[k], d = est[k] - rf;
                        se += est[k], sr += rf;
                        s1[k] += d, s2[k] += d * d;
                        sm += (std::fabs(est[k]) + std::fabs(rf)) > 0 ? 2 * std::fabs(d) / (std::fabs(est[k]) + std::fabs(rf)) : 0.0;
                        ++cnt;
                    }
                    smape += cnt ? sm / double(cnt) : 0;
                    sum_est += se, sum_ref += sr;
                    ratios.push_back(sr > 0 ? se / sr : 0);
                }
                // The mean luma ratio over the seeds and its spread (min..max of the seeds' own).
                void luma_ratio(double& mean, double& lo, double& hi) const {
                    ratio_summary(ratios, mean, lo, hi);
                    mean = sum_ref > 0 ? sum_est / sum_ref : 0; // pooled over the seeds' lookups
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
            bool any_oracle = false;
            for (const Config& c : cfgs)
                any_oracle = any_oracle || c.oracle > 0 || c.penoracle > 0;
            std::vector<ProbeVolume> conv_v(any_oracle ? size_t(seeds) : 0); // seed 0's is `converged`
            std::vector<Image> conv_img(cam ? size_t(seeds) : 0);            // each seed's converged bake rendered
            for (int sd = 0; sd < seeds; ++sd) {
                if (sd == 0) {
                    conv_l[0].resize(conv.size());
                    for (size_t k = 0; k < conv.size(); ++k)
                        conv_l[0][k] = luma(conv[k].ref);
                    if (cam) conv_img[0] = render_lit(scene, converged, *cam, image_px);
                    continue;
                }
                BakeOptions oc = o;
                oc.rays = 16 * rays.back();
                oc.seed = seed0 + std::uint64_t(sd);
                BakeStats sc;
                ProbeVolume cv = bake(scene, oc, sc);
                conv_l[size_t(sd)] = lumas(cv);
                if (cam) conv_img[size_t(sd)] = render_lit(scene, cv, *cam, image_px);
                if (any_oracle) conv_v[size_t(sd)] = std::move(cv);
            }
            int truevar = 0;
            for (const Config& c : cfgs)
                truevar = std::max(truevar, c.truevar);
            for (std::uint32_t n : rays) {
                o.rays = n;
                std::vector<ProbeVolume> calib;
                for (int k = 0; k < truevar; ++k) {
                    BakeOptions oc = o;
                    oc.seed = seed0 + 1000 + std::uint64_t(k);
                    BakeStats sc;
                    calib.push_back(bake(scene, oc, sc));
                }
                Acc araw;
                std::vector<Acc> aden(cfgs.size());
                ImageAcc iraw;
                std::vector<ImageAcc> iden(cfgs.size());
                for (int sd = 0; sd < seeds; ++sd) {
                    o.seed = seed0 + std::uint64_t(sd);
                    BakeStats st;
                    const ProbeVolume v = bake(scene, o, st);
                    const std::vector<double> lr = lumas(v);
                    araw.add(lr, conv_l[size_t(sd)]);
                    if (cam) iraw.add(render_lit(scene, v, *cam, image_px), conv_img[size_t(sd)], block_px);
                    for (size_t c = 0; c < cfgs.size(); ++c) {
                        DenoiseStats ds;
                        ProbeVolume vc;
                        if (cfgs[c].truevar > 0) vc = v, calibrate_variances(vc, calib, cfgs[c].tvscale);
                        if (cfgs[c].penoracle > 0)
                            vc = v, penumbra_oracle(vc, sd == 0 ? converged : conv_v[size_t(sd)], cfgs[c].penoracle == 2);
                        const ProbeVolume d = cfgs[c].oracle > 0
                                                  ? oracle_filter(v, sd == 0 ? converged : conv_v[size_t(sd)], cfgs[c].oracle)
                                                  : denoise(cfgs[c].truevar > 0 || cfgs[c].penoracle > 0 ? vc : v, cfgs[c].o, ds);
                        const std::vector<double> ld = lumas(d);
                        aden[c].add(ld, conv_l[size_t(sd)]);
                        if (cam) iden[c].add(render_lit(scene, d, *cam, image_px), conv_img[size_t(sd)], block_px);
                        if (probe_at.size() == 3 && n == rays.front() && sd == 0) {
                            const double h = v.spacing;
                            const int pi = int(std::lround(probe_at[0] / h)), pj = int(std::lround(probe_at[1] / h)),
                                      pk = int(std::lround(probe_at[2] / h));
                            std::printf("  [%s] level-0 probes around (%d %d %d): Y raw +- sd | conv | den +- sd ; v raw | conv | den\n",
                                        cfgs[c].name.c_str(), pi, pj, pk);
                            for (int dz = -1; dz <= 1; ++dz)
                                for (int dy = -1; dy <= 1; ++dy)
                                    for (int dx = -1; dx <= 1; ++dx) {
                                        const long a = v.find(0, pi + dx, pj + dy, pk + dz),
                                                   cc = converged.find(0, pi + dx, pj + dy, pk + dz);
                                        if (a < 0 || !v.probes[size_t(a)].valid) continue;
                                        const ProbeRecord &r = v.probes[size_t(a)], &dd = d.probes[size_t(a)];
                                        const ProbeRecord* cv = cc >= 0 ? &converged.probes[size_t(cc)] : nullptr;
                                        std::printf("    %+d%+d%+d n%u  %8.3f +- %6.3f | %8.3f | %8.3f +- %6.3f ; (%6.2f %6.2f %6.2f) | "
                                                    "(%6.2f %6.2f %6.2f) | (%6.2f %6.2f %6.2f)\n",
                                                    dx, dy, dz, r.samples, r.t.Y, std::sqrt(r.var_luma), cv ? cv->t.Y : -1.0f, dd.t.Y,
                                                    std::sqrt(dd.var_luma), r.t.v.x, r.t.v.y, r.t.v.z, cv ? cv->t.v.x : 0.f,
                                                    cv ? cv->t.v.y : 0.f, cv ? cv->t.v.z : 0.f, dd.t.v.x, dd.t.v.y, dd.t.v.z);
                                    }
                        }
                        if (dump > 0 && n == rays.front() && sd == 0) {
                            // The lookups that carry the squared error, raw and denoised.
                            struct Row {
                                double e;
                                size_t k;
                            };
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
                                std::printf("    p (%.3f %.3f %.3f) n (%.2f %.2f %.2f) %s ref %.4g raw %.4g (sq %.3g) den %.4g (sq %.3g)\n",
                                            e.p.x, e.p.y, e.p.z, e.n.x, e.n.y, e.n.z, e.at_probe ? "centre " : "between", rf, lr[k],
                                            (lr[k] - rf) * (lr[k] - rf), ld[k], (ld[k] - rf) * (ld[k] - rf));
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
                // Light kept: the lookups' mean luma over the seeds against the converged bakes'
                // (min..max of the seeds), and each config's against the raw bake of the same seed
                // (paired: the seeds' own noise cancels, what is left is what the filter adds or removes).
                double lm, llo, lhi;
                araw.luma_ratio(lm, llo, lhi);
                std::printf("\n%6s mean luma / converged: raw %.4f [%.3f..%.3f]", "", lm, llo, lhi);
                for (size_t c = 0; c < cfgs.size(); ++c) {
                    aden[c].luma_ratio(lm, llo, lhi);
                    std::printf("  %s %.4f [%.3f..%.3f] (/raw %.4f)", cfgs[c].name.c_str(), lm, llo, lhi,
                                paired_ratio(aden[c].ratios, araw.ratios));
                }
                std::printf("\n");
                if (cam) {
                    // The renders: mean (worst) block error over the seeds, mean luma against the
                    // converged render [min..max of the seeds], and against the raw render (paired).
                    double mean, lo, hi;
                    ratio_summary(iraw.ratios, mean, lo, hi);
                    std::printf("%6s render '%s' %dx%d, %dx%d blocks: raw %.4f (worst %.4f) luma %.4f [%.3f..%.3f]", "",
                                camera_name.c_str(), image_px, image_px, block_px, block_px, iraw.block / iraw.n, iraw.worst_block, mean,
                                lo, hi);
                    for (size_t c = 0; c < cfgs.size(); ++c) {
                        ratio_summary(iden[c].ratios, mean, lo, hi);
                        std::printf("  %s %.4f (worst %.4f) luma %.4f [%.3f..%.3f] (/raw %.4f)", cfgs[c].name.c_str(),
                                    iden[c].block / iden[c].n, iden[c].worst_block, mean, lo, hi,
                                    paired_ratio(iden[c].ratios, iraw.ratios));
                    }
                    std::printf("\n");
                }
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
        // (The luma term's T-only variance, which this table once compared in a third column, was removed.)
        std::printf("%8s | %10s %8s | %10s %8s   (relRMSE, sMAPE)\n", "rays", "raw", "", "denoised", "");
        std::vector<double> raw, den_m, noise_raw, noise_den, noise_raw_s, noise_den_s;
        for (std::uint32_t n : rays) {
            o.rays = n;
            BakeStats st;
            const ProbeVolume v = bake(scene, o, st);
            DenoiseStats s1;
            const ProbeVolume vm = denoise(v, dm, s1);
            const ErrorFigures fr = measure_error(v, basis, pts), fm = measure_error(vm, basis, pts);
            // The equal-error ratio is taken on sMAPE: every lookup counts alike, so one bright
            // probe beside the light cannot decide it.
            raw.push_back(fr.smape);
            den_m.push_back(fm.smape);
            const ErrorFigures cr = measure_error(v, basis, conv), cm = measure_error(vm, basis, conv);
            // The mean luma ratio against the converged bake (measure_error's bias): light the
            // filter adds or removes shows here, apart from its noise.
            std::printf(
                "%8u | %10.4f %8.4f | %10.4f %8.4f || noise-only relRMSE %.4f %.4f sMAPE %.4f %.4f || mean luma / converged %.4f %.4f\n", n,
                fr.rel_rmse, fr.smape, fm.rel_rmse, fm.smape, cr.rel_rmse, cm.rel_rmse, cr.smape, cm.smape, cr.bias, cm.bias);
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
