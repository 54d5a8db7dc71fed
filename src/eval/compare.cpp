#include "tprobe/eval/compare.hpp"

#include "tprobe/core/color.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/error.hpp"
#include "tprobe/limits.hpp"
#include "trace/integrator.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <numeric>
#include <tuple>

namespace tprobe {

void check_eval_settings(const EvalSettings& s) {
    if (s.points == 0) throw Error("compare: --points must be at least 1");
    if (s.normals < 1) throw Error("compare: --normals must be at least 1");
    if (s.ref_samples == 0) throw Error("compare: --ref-samples must be at least 1");
    const std::uint64_t lookups = std::uint64_t(s.points) * std::uint64_t(s.normals);
    if (lookups > limits::kMaxLookups)
        throw Error("compare: --points x --normals = " + std::to_string(lookups) + " lookups, beyond the " +
                    std::to_string(limits::kMaxLookups) + " one run holds; use fewer points or normals");
    if (double(lookups) * double(s.ref_samples) > double(limits::kMaxReferenceSamples))
        throw Error("compare: --points x --normals x --ref-samples = " + std::to_string(lookups) + " x " + std::to_string(s.ref_samples) +
                    " reference paths, beyond the " + std::to_string(limits::kMaxReferenceSamples) +
                    " one run may trace (days of work); lower --ref-samples or --points");
}

namespace {

// One position of the population (compare.hpp) and how bright its probes are.
struct Unit {
    Vec3d p;
    double brightness; // the probe's Y, or the larger of the two probes' for a midpoint
};

struct Chosen {
    Vec3d p;
    double weight;
    std::uint8_t stratum; // 0 taken whole, else drawn
};

// Stratified choice of `n` of `units`: the n/4 brightest all taken (weight 1); the others, in order
// of brightness, cut into kDrawnStrata strata of equal size, each drawn without replacement in
// proportion to its size (weight size/drawn). Strata by brightness catch most of the squared error
// that the take-all stratum leaves, since error grows with the light (proportional allocation,
// Cochran 1977, 5.5). All of the units where n covers them. Stratum ids: 0 for whole, then
// first_stratum, first_stratum + 1, ...
constexpr int kDrawnStrata = 8;
void choose(std::vector<Unit>& units, std::size_t n, std::uint8_t first_stratum, Rng& rng, std::vector<Chosen>& out) {
    if (n >= units.size()) {
        for (const Unit& u : units)
            out.push_back({u.p, 1.0, 0});
        return;
    }
    // Brightest first; ties by position so the order does not depend on the sort's internals.
    std::sort(units.begin(), units.end(), [](const Unit& a, const Unit& b) {
        if (a.brightness != b.brightness) return a.brightness > b.brightness;
        return std::make_tuple(a.p.x, a.p.y, a.p.z) < std::make_tuple(b.p.x, b.p.y, b.p.z);
    });
    const std::size_t whole = n / 4, drawn = n - whole, others = units.size() - whole;
    for (std::size_t k = 0; k < whole; ++k)
        out.push_back({units[k].p, 1.0, 0});
    const std::size_t strata = std::min<std::size_t>(kDrawnStrata, drawn); // each stratum draws at least one
    for (std::size_t h = 0; h < strata; ++h) {
        const std::size_t begin = whole + others * h / strata, end = whole + others * (h + 1) / strata;
        const std::size_t size = end - begin;
        const std::size_t take = std::min(size, drawn * (h + 1) / strata - drawn * h / strata);
        // A partial Fisher-Yates shuffle of the stratum: its first `take` are a simple random sample.
        for (std::size_t k = 0; k < take; ++k)
            std::swap(units[begin + k], units[begin + k + std::size_t(rng.next_u32()) % (size - k)]);
        for (std::size_t k = 0; k < take; ++k)
            out.push_back({units[begin + k].p, double(size) / double(take), std::uint8_t(first_stratum + h)});
    }
}

} // namespace

std::vector<EvalPoint> make_eval_points(const Scene& scene, const ProbeVolume& vol, const EvalSettings& s) {
    check_eval_settings(s);
    static const NeighbourOffsets nb;
    std::vector<Unit> centres, midpoints;
    auto in_band = [&](const ProbeRecord& p) { return p.level == 0 && !p.refined && p.valid && p.samples > 0; };
    for (const ProbeRecord& p : vol.probes) {
        if (!in_band(p)) continue; // near surfaces: the surface band (refined probes sit in open air by construction)
        centres.push_back({vol.position(p), double(p.t.Y)});
        // Each pair once, from its lower end; the segment between two probes that see each other
        // is free of geometry by construction.
        for (int b : {NeighbourOffsets::index_of(1, 0, 0), NeighbourOffsets::index_of(0, 1, 0), NeighbourOffsets::index_of(0, 0, 1)}) {
            if (!(p.visibility & (1u << b))) continue;
            const long q = vol.find(p.level, p.i + nb.d[b][0], p.j + nb.d[b][1], p.k + nb.d[b][2]);
            if (q < 0 || !in_band(vol.probes[size_t(q)])) continue;
            const ProbeRecord& o = vol.probes[size_t(q)];
            midpoints.push_back({(vol.position(p) + vol.position(o)) * 0.5, std::max(double(p.t.Y), double(o.t.Y))});
        }
    }
    if (centres.empty()) throw Error("compare: the volume has no valid probes");
    Rng rng(s.seed, 0x706f696e7473ull);
    const std::size_t want_centres = s.centres_only ? s.points : std::max<std::size_t>(1, s.points / 2);
    const std::size_t want_between = s.centres_only ? 0 : s.points - std::min(s.points, want_centres);
    std::vector<Chosen> chosen_centres, chosen_between;
    choose(centres, want_centres, 1, rng, chosen_centres);
    if (want_between > 0) choose(midpoints, want_between, 1 + kDrawnStrata, rng, chosen_between);
    std::vector<EvalPoint> pts;
    std::uint32_t position = 0;
    for (const auto* list : {&chosen_centres, &chosen_between})
        for (const Chosen& c : *list) {
            for (int k = 0; k < s.normals; ++k) {
                EvalPoint e;
                e.p = c.p;
                e.n = spherical_fibonacci<double>(std::uint32_t(k), std::uint32_t(s.normals));
                e.at_probe = list == &chosen_centres;
                e.position = position;
                e.weight = c.weight;
                e.stratum = c.stratum;
                pts.push_back(e);
            }
            ++position;
        }
    if (!s.irradiance_reference) return pts;
    const TraceContext ctx(scene, s.bounces); // one BVH and one set of light tables for every point
    for (size_t i = 0; i < pts.size(); ++i) {
        const ReferenceResult r = reference_irradiance(ctx, pts[i].p, pts[i].n, s.ref_samples, hash_combine(s.seed, i));
        pts[i].ref = r.E;
        pts[i].ref_se = r.std_error;
        if (s.progress) s.progress(i + 1, pts.size());
    }
    return pts;
}

std::vector<SpecularEvalPoint> make_specular_points(const Scene& scene, const std::vector<EvalPoint>& pts, const SpecularEvalSettings& s,
                                                    std::uint32_t bounces, std::uint64_t seed,
                                                    const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
    if (s.roughness.empty()) throw Error("compare: --specular needs at least one roughness");
    for (float r : s.roughness)
        if (!(r >= 0 && r <= 1)) throw Error("compare: --specular roughness " + std::to_string(r) + " is not in [0, 1]");
    for (int c = 0; c < 3; ++c)
        if (!(s.f0[c] >= 0 && s.f0[c] <= 1)) throw Error("compare: --f0 must be three numbers in [0, 1]");
    if (s.ref_samples == 0) throw Error("compare: --ref-samples must be at least 1");
    std::vector<SpecularEvalPoint> out(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
        // A view uniform over the normal's hemisphere.
        Rng rng(hash_combine(seed, 0x76696577ull), i);
        Vec3d w = uniform_sphere<double>(rng.next_double(), rng.next_double());
        if (dot(w, pts[i].n) < 0) w = -w;
        out[i].at = pts[i];
        out[i].wo = w;
        out[i].ref.resize(s.roughness.size());
        out[i].ref_se.resize(s.roughness.size());
    }
    const TraceContext ctx(scene, bounces);
    std::atomic<std::uint64_t> done{0};
    std::mutex report;
    tbb::parallel_for(std::size_t(0), out.size(), [&](std::size_t i) {
        for (std::size_t r = 0; r < s.roughness.size(); ++r) {
            const ReferenceResult ref = reference_specular(ctx, out[i].at.p, out[i].at.n, out[i].wo, s.roughness[r], Vec3d(s.f0),
                                                           s.ref_samples, hash_combine(seed, i * 64 + r));
            out[i].ref[r] = ref.E;
            out[i].ref_se[r] = ref.std_error;
        }
        const std::uint64_t d = ++done;
        if (progress && report.try_lock()) {
            progress(d, out.size());
            report.unlock();
        }
    });
    return out;
}

std::vector<SpecularRow> measure_specular(const ProbeVolume& vol, const std::vector<SpecularEvalPoint>& pts,
                                          const SpecularEvalSettings& s) {
    std::vector<SpecularRow> rows;
    for (std::size_t r = 0; r < s.roughness.size(); ++r) {
        const specular::Lobe lobe{s.roughness[r], s.f0};
        for (int m = 0; m < specular::kMethodCount; ++m) {
            std::vector<ErrorSample> e;
            for (const SpecularEvalPoint& q : pts) {
                try {
                    const Blend b = blend_at(vol, q.at.p, q.at.n, in_air_lookup());
                    const Vec3f est = evaluate_specular(b, specular::Method(m), Vec3f(normalize(q.at.n)), Vec3f(q.wo), lobe);
                    e.push_back(error_sample(Vec3d(est), q.ref[r], q.at.at_probe, q.at.position, q.at.weight, q.at.stratum));
                } catch (const Error&) {
                    // no valid probe around: not a lookup a renderer would make
                }
            }
            rows.push_back({s.roughness[r], specular::Method(m), error_figures(e)});
        }
    }
    return rows;
}

ErrorFigures measure_error(const ProbeVolume& vol, Basis basis, const std::vector<EvalPoint>& pts) {
    std::vector<ErrorSample> s;
    s.reserve(pts.size());
    for (const EvalPoint& e : pts) {
        try {
            s.push_back(error_sample(Vec3d(query_irradiance(vol, e.p, e.n, basis, in_air_lookup())), e.ref, e.at_probe, e.position,
                                     e.weight, e.stratum));
        } catch (const Error&) {
            // a point with no valid probe around is not a lookup a renderer would make
        }
    }
    return error_figures(s);
}

ErrorSample error_sample(const Vec3d& est_rgb, const Vec3d& ref_rgb, bool at_probe, std::uint32_t position, double weight,
                         std::uint8_t stratum) {
    return {luma(est_rgb), luma(ref_rgb), at_probe, est_rgb, ref_rgb, position, weight, stratum};
}

namespace {

// Weighted sums of one position's samples: what rel_rmse is a ratio of.
struct PositionSums {
    double se = 0, ref = 0, n = 0;
    std::uint8_t stratum = 0;
};

double rel_rmse_of(double se, double ref, double n) {
    return ref > 0 ? std::sqrt(se / n) / (ref / n) : 0.0;
}

// The 95% percentile-bootstrap interval of rel_rmse = sqrt(sum w d^2 / sum w) / (sum w ref / sum w)
// (Efron and Tibshirani 1993, ch. 13): each drawn stratum's positions resampled with replacement,
// whole (their normals together), the positions taken whole kept as they are. 2000 resamples from
// a fixed seed, so the same samples always give the same interval.
void bootstrap_rel_rmse(const std::vector<ErrorSample>& samples, ErrorFigures& f) {
    f.rel_rmse_lo = f.rel_rmse_hi = f.rel_rmse;
    std::map<std::uint32_t, PositionSums> by_position;
    for (const ErrorSample& e : samples) {
        PositionSums& g = by_position[e.position];
        const double d = e.est - e.ref;
        g.se += e.weight * d * d, g.ref += e.weight * e.ref, g.n += e.weight, g.stratum = e.stratum;
    }
    f.positions = by_position.size();
    PositionSums fixed;
    std::map<std::uint8_t, std::vector<PositionSums>> drawn;
    for (const auto& kv : by_position) {
        const PositionSums& g = kv.second;
        if (g.stratum == 0)
            fixed.se += g.se, fixed.ref += g.ref, fixed.n += g.n;
        else
            drawn[g.stratum].push_back(g);
    }
    bool any = false;
    for (const auto& kv : drawn)
        any = any || kv.second.size() > 1;
    if (!any) return;
    constexpr int kResamples = 2000;
    std::vector<double> stats;
    stats.reserve(kResamples);
    Rng rng(0x626f6f74ull, by_position.size());
    for (int r = 0; r < kResamples; ++r) {
        double se = fixed.se, ref = fixed.ref, n = fixed.n;
        for (const auto& kv : drawn) {
            const std::vector<PositionSums>& g = kv.second;
            for (std::size_t k = 0; k < g.size(); ++k) {
                const PositionSums& x = g[std::size_t(rng.next_double() * double(g.size())) % g.size()];
                se += x.se, ref += x.ref, n += x.n;
            }
        }
        stats.push_back(rel_rmse_of(se, ref, n));
    }
    std::sort(stats.begin(), stats.end());
    f.rel_rmse_lo = stats[std::size_t(0.025 * (kResamples - 1))];
    f.rel_rmse_hi = stats[std::size_t(0.975 * (kResamples - 1) + 0.5)];
}

} // namespace

ErrorFigures error_figures(const std::vector<ErrorSample>& samples) {
    ErrorFigures f;
    // Weighted sums (weights: the positions each sample stands for); max |d| over the samples.
    double w = 0, se = 0, sref = 0, ssm = 0, sest = 0;
    double wc = 0, se_c = 0, sref_c = 0, wb = 0, se_b = 0, sref_b = 0;
    double se_rgb = 0, sref_rgb = 0, sdeg = 0, wdeg = 0;
    for (const ErrorSample& e : samples) {
        const double d = e.est - e.ref, k = e.weight;
        w += k;
        se += k * d * d;
        sref += k * e.ref;
        ssm += (std::fabs(e.est) + std::fabs(e.ref)) > 0 ? k * 2 * std::fabs(d) / (std::fabs(e.est) + std::fabs(e.ref)) : 0.0;
        sest += k * e.est;
        f.max_err = std::max(f.max_err, std::fabs(d));
        for (int c = 0; c < 3; ++c) {
            const double dc = e.est_rgb[c] - e.ref_rgb[c];
            se_rgb += k * dc * dc;
            sref_rgb += k * e.ref_rgb[c];
        }
        const double le = length(e.est_rgb), lr = length(e.ref_rgb);
        if (le > 0 && lr > 0) { // the angle is undefined for black; such lookups do not count
            const double c = std::clamp(dot(e.est_rgb, e.ref_rgb) / (le * lr), -1.0, 1.0);
            sdeg += k * std::acos(c) * (180.0 / kPi);
            wdeg += k;
        }
        if (e.at_probe)
            se_c += k * d * d, sref_c += k * e.ref, wc += k;
        else
            se_b += k * d * d, sref_b += k * e.ref, wb += k;
        ++f.count;
    }
    if (f.count == 0 || !(w > 0)) return f;
    f.rmse = std::sqrt(se / w);
    f.rel_rmse = rel_rmse_of(se, sref, w);
    f.smape = ssm / w;
    f.bias = sref > 0 ? sest / sref : 1; // ratio of means: robust to lookups near zero
    f.rel_rmse_centre = wc > 0 ? rel_rmse_of(se_c, sref_c, wc) : 0;
    f.rel_rmse_between = wb > 0 ? rel_rmse_of(se_b, sref_b, wb) : 0;
    f.rgb_rel_rmse = rel_rmse_of(se_rgb, sref_rgb, 3 * w);
    f.colour_deg = wdeg > 0 ? sdeg / wdeg : 0;
    bootstrap_rel_rmse(samples, f);
    return f;
}

} // namespace tprobe
