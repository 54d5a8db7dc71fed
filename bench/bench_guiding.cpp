// Guided against uniform probe-ray sampling at equal rays (docs/tvector.md, "Guided sampling").
// Bakes the scene's probes (refinement off, so every bake has the same probes) once with many
// uniform rays as the reference (another seed), then uniformly at --rays, 2x and 4x (8x with
// --wide 1), and guided at --rays with each share of --guiding. Per bake it prints the RMS over the
// probes of the relative error of Y, (Y - Y_ref) / Y_ref, and of the T-vector,
// |(v, Y) - (v, Y)_ref| / Y_ref, with the reference's own variance subtracted; the variance ratio at
// equal rays (uniform MSE / guided MSE), and the equal-error ray ratio: the uniform budget that
// reaches the guided error (log-log interpolation of the uniform bakes' errors, extrapolated with
// the last slope beyond them) over the guided budget.
//   bench_guiding SCENE [--rays 64] [--ref 32] [--spacing S] [--guiding 0.25,0.5,0.75] [--bounces K]
//                       [--seed 1] [--seeds 4] [--target E] [--decompose K] [--wide 0] [--threads T]
// (--target E: every bake measured, uniform and guided, in the variance-driven mode; a tiny E runs
// its doubling batches to the cap, which compares guided and unguided batches at equal rays.
// --seeds: each error is the mean over that many bakes of consecutive seeds. --decompose K: first
// splits a uniform ray's variance into its direction's and its path's, K directions a probe.)
#include "trace/integrator.hpp"
#include <tprobe/bake.hpp>
#include <tprobe/core/color.hpp>
#include <tprobe/error.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/threads.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

struct Err {
    double y = 0, t = 0; // mean squared relative errors of Y and of (v, Y)
    double seconds = 0;
    std::uint32_t rays = 0;
    size_t probes = 0;
};

ProbeVolume run(const Scene& scene, BakeOptions o, double& seconds) {
    o = resolve_options(scene, o);
    BakeStats st;
    const auto t0 = std::chrono::steady_clock::now();
    ProbeVolume v = bake(scene, o, st);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return v;
}

// The probes both volumes hold valid with a reference Y above a thousandth of the median (darker
// ones have relative errors that say nothing about sampling).
std::vector<size_t> usable(const ProbeVolume& ref) {
    std::vector<float> ys;
    for (const ProbeRecord& p : ref.probes)
        if (p.valid && p.t.Y > 0) ys.push_back(p.t.Y);
    std::vector<size_t> out;
    if (ys.empty()) return out;
    std::nth_element(ys.begin(), ys.begin() + long(ys.size() / 2), ys.end());
    const float floor = 1e-3f * ys[ys.size() / 2];
    for (size_t n = 0; n < ref.probes.size(); ++n)
        if (ref.probes[n].valid && ref.probes[n].t.Y > floor) out.push_back(n);
    return out;
}

// Placement's validity tests draw from the seed, so a bake of another seed can differ in a few
// probes near surfaces: probes are matched by level and coordinate, and those valid in both count.
Err error_of(const ProbeVolume& v, const ProbeVolume& ref, const std::vector<size_t>& idx) {
    Err e;
    double ref_var = 0;
    size_t used = 0;
    for (size_t n : idx) {
        const ProbeRecord& r = ref.probes[n];
        const long q = v.find(r.level, r.i, r.j, r.k);
        if (q < 0 || !v.probes[size_t(q)].valid) continue;
        const ProbeRecord& p = v.probes[size_t(q)];
        if (length(Vec3d(v.position(p)) - Vec3d(ref.position(r))) > 1e-6 * v.spacing) continue; // relocated elsewhere
        ++used;
        const double Y = r.t.Y, dy = double(p.t.Y) - Y;
        const Vec3d dv = Vec3d(p.t.v) - Vec3d(r.t.v);
        e.y += dy * dy / (Y * Y);
        e.t += (dy * dy + dot(dv, dv)) / (Y * Y);
        ref_var += double(r.var_luma) / (Y * Y);
    }
    const double n = double(used);
    e.probes = used;
    e.y = std::max(0.0, e.y / n - ref_var / n);
    e.t = std::max(0.0, e.t / n - ref_var / n); // the v part of the reference's noise is left in
    return e;
}

// The uniform rays at which the uniform error equals `target`: log-log interpolation between the
// two bakes around it, or extrapolation with the end slope.
double equal_error_rays(const std::vector<Err>& uni, double target) {
    size_t a = 0;
    while (a + 2 < uni.size() && uni[a + 1].y > target)
        ++a;
    const double x0 = std::log(double(uni[a].rays)), x1 = std::log(double(uni[a + 1].rays));
    const double y0 = std::log(uni[a].y), y1 = std::log(uni[a + 1].y);
    const double slope = (y1 - y0) / (x1 - x0);
    if (!(slope < 0) || !(target > 0)) return double(uni[a].rays) * uni[a].y / target; // 1/N scaling
    return std::exp(x0 + (std::log(target) - y0) / slope);
}

// How much of a probe ray's variance guiding could remove at best. A sample's luma estimate X
// (the probe ray's path with its MIS-weighted first-vertex emission, plus the light samples) has
// Var X = Var_d E[X | d] + E_d Var(X | d): only the first part depends on where the ray goes. Two
// evaluations of the same uniform direction with independent paths give E (X1 - X2)^2 / 2 =
// E_d Var(X | d). Printed as the share of the variance that is the direction's, and the bound on
// the variance ratio a perfect guide (removing all of it) would reach, 1 / (1 - share); each per
// probe relative to Y_ref^2, summed over up to 300 probes.
void decompose(const Scene& scene, const ProbeVolume& ref, const std::vector<size_t>& idx, std::uint32_t bounces, std::uint32_t K) {
    const TraceContext ctx(scene, bounces);
    const Integrator& integ = ctx.integrator;
    const float u_pdf = float(1.0 / (4 * kPi));
    std::vector<LightSample> lights;
    auto X = [&](const Vec3f& pos, const Vec3f& d, Rng& rng) {
        FirstHit first;
        const Vec3f L = integ.radiance(pos, d, rng, 0.0f, &first);
        lights.clear();
        integ.light_samples(pos, rng, lights);
        double x = double(luma(L + first.emitted * power_heuristic(u_pdf, first.light_pdf))) * 4 * kPi;
        for (const LightSample& ls : lights)
            x += double(luma(ls.Le)) * double(power_heuristic(ls.pdf, u_pdf)) / double(ls.pdf);
        return x;
    };
    double total = 0, within = 0;
    const size_t step = std::max<size_t>(1, idx.size() / 300);
    for (size_t a = 0; a < idx.size(); a += step) {
        const ProbeRecord& p = ref.probes[idx[a]];
        const Vec3f pos(ref.position(p));
        double s1 = 0, s2 = 0, w = 0;
        for (std::uint32_t k = 0; k < K; ++k) {
            Rng dr(99, (std::uint64_t(a) << 32) + k);
            const float u1 = dr.next_float(), u2 = dr.next_float();
            const Vec3f d = uniform_sphere(u1, u2);
            Rng r1(7, (std::uint64_t(a) << 33) + 2 * k), r2(7, (std::uint64_t(a) << 33) + 2 * k + 1);
            const double x1 = X(pos, d, r1), x2 = X(pos, d, r2);
            s1 += x1, s2 += x1 * x1, w += (x1 - x2) * (x1 - x2) / 2;
        }
        const double Y2 = double(p.t.Y) * double(p.t.Y);
        total += (s2 / K - (s1 / K) * (s1 / K)) * K / (K - 1) / Y2;
        within += w / K / Y2;
    }
    const double share = total > 0 ? 1 - within / total : 0;
    std::printf("  variance of a uniform ray's Y estimate: %.0f%% from its direction, %.0f%% from its path and light samples: a perfect "
                "guide would reach a variance ratio of at most %.2f\n",
                100 * share, 100 * (1 - share), share < 1 ? 1 / (1 - share) : 0.0);
}

std::vector<double> list(const char* s) {
    std::vector<double> out;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ','))
        out.push_back(std::atof(item.c_str()));
    return out;
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_guiding SCENE [--rays 64] [--ref 32] [--spacing S] [--guiding 0.25,0.5,0.75] [--bounces K] "
                             "[--seed 1] [--seeds 4] [--target E] [--decompose K] [--wide 0] [--threads T]\n");
        return 2;
    }
    try {
        std::uint32_t rays = 64, ref_mult = 32, bounces = ~0u, wide = 0, seeds = 4, decomp = 0;
        std::uint64_t seed = 1;
        double spacing = 0, target = 0;
        int threads = 0;
        std::vector<double> shares{0.25, 0.5, 0.75};
        for (int a = 2; a + 1 < argc; a += 2) {
            const std::string k = argv[a];
            const char* v = argv[a + 1];
            if (k == "--rays")
                rays = std::uint32_t(std::atoi(v));
            else if (k == "--ref")
                ref_mult = std::uint32_t(std::atoi(v));
            else if (k == "--spacing")
                spacing = std::atof(v);
            else if (k == "--guiding")
                shares = list(v);
            else if (k == "--bounces")
                bounces = std::uint32_t(std::atoi(v));
            else if (k == "--seed")
                seed = std::uint64_t(std::atoll(v));
            else if (k == "--wide")
                wide = std::uint32_t(std::atoi(v));
            else if (k == "--seeds")
                seeds = std::uint32_t(std::max(1, std::atoi(v)));
            else if (k == "--decompose")
                decomp = std::uint32_t(std::atoi(v));
            else if (k == "--target")
                target = std::atof(v);
            else if (k == "--threads")
                threads = std::atoi(v);
            else
                throw Error("bench_guiding: unknown option " + k);
        }
        ThreadLimit limit(threads);
        Scene scene = load_scene(argv[1]);
        scene.probes.refine = 0; // the same probes in every bake
        BakeOptions base;
        base.bounces = bounces;
        base.spacing = spacing;
        base.guiding = 0;
        base.target_error = target; // tiny: the adaptive mode's doubling batches, always to the cap

        // The reference: the mean of two uniform bakes of other seeds. Their difference measures its
        // own error (the accumulator's variance assumes independent samples, which stratified ones
        // are not): per probe (A - B)^2 / 4 estimates the variance of (A + B) / 2.
        double sec = 0, sec2 = 0;
        BakeOptions ro = base;
        ro.rays = rays * ref_mult;
        ro.target_error = 0;
        ro.seed = seed + 1000003; // independent of every bake measured
        ProbeVolume ref = run(scene, ro, sec);
        ro.seed = seed + 2000003;
        const ProbeVolume ref2 = run(scene, ro, sec2);
        sec += sec2;
        for (ProbeRecord& r : ref.probes) {
            const long q = ref2.find(r.level, r.i, r.j, r.k);
            const ProbeRecord* b = q >= 0 ? &ref2.probes[size_t(q)] : nullptr;
            if (!b || !b->valid || length(Vec3d(ref.position(r)) - Vec3d(ref2.position(*b))) > 1e-6 * ref.spacing) {
                r.valid = false;
                continue;
            }
            const float d = r.t.Y - b->t.Y;
            r.var_luma = d * d / 4;
            r.t.Y = (r.t.Y + b->t.Y) / 2;
            r.t.v = (r.t.v + b->t.v) * 0.5f;
        }
        const std::vector<size_t> idx = usable(ref);
        std::printf("%s: %zu probes (%zu usable), reference 2 x %u uniform rays per probe (%.1fs)\n", argv[1], ref.probes.size(),
                    idx.size(), ro.rays, sec);

        // Every error is the mean over `seeds` bakes of different seeds (one bake's mean over a few
        // hundred probes still varies by several percent).
        auto bake_error = [&](BakeOptions o) {
            Err sum;
            for (std::uint32_t s = 0; s < seeds; ++s) {
                o.seed = seed + s;
                const ProbeVolume v = run(scene, o, sec);
                const Err e = error_of(v, ref, idx);
                sum.y += e.y / seeds, sum.t += e.t / seeds, sum.seconds += sec / seeds, sum.probes = e.probes;
            }
            sum.rays = o.rays;
            return sum;
        };
        if (decomp) decompose(scene, ref, idx, resolve_options(scene, base).bounces, decomp);
        std::vector<Err> uni;
        for (std::uint32_t m = 1; m <= (wide ? 8u : 4u); m *= 2) {
            BakeOptions o = base;
            o.rays = rays * m;
            const Err e = bake_error(o);
            uni.push_back(e);
            std::printf("  uniform %5u rays: rel. error of Y %.4f, of T %.4f (%zu probes, %.2fs a bake)\n", o.rays, std::sqrt(e.y),
                        std::sqrt(e.t), e.probes, e.seconds);
        }
        std::printf("| scene | rays | guiding | uniform rel. error | guided rel. error | variance ratio | equal-error ray ratio | T rel. "
                    "error uniform / guided |\n");
        std::printf("|---|---|---|---|---|---|---|---|\n");
        for (double g : shares) {
            BakeOptions o = base;
            o.rays = rays;
            o.guiding = g;
            const Err e = bake_error(o);
            const double eq = equal_error_rays(uni, e.y) / double(rays);
            const char* name = std::strrchr(argv[1], '/') ? std::strrchr(argv[1], '/') + 1 : argv[1];
            std::printf("| %s | %u | %g | %.4f | %.4f | %.2f | %.2f | %.4f / %.4f |\n", name, rays, g, std::sqrt(uni[0].y), std::sqrt(e.y),
                        uni[0].y / e.y, eq, std::sqrt(uni[0].t), std::sqrt(e.t));
            std::fflush(stdout);
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    return 0;
}
