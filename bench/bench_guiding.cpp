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
//                       [--seed 1] [--wide 0] [--threads T]
#include <tprobe/bake.hpp>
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

Err error_of(const ProbeVolume& v, const ProbeVolume& ref, const std::vector<size_t>& idx) {
    if (v.probes.size() != ref.probes.size()) throw Error("bench_guiding: the bakes placed different probes");
    Err e;
    double ref_var = 0;
    for (size_t n : idx) {
        const ProbeRecord &p = v.probes[n], &r = ref.probes[n];
        if (p.i != r.i || p.j != r.j || p.k != r.k || p.level != r.level || !p.valid)
            throw Error("bench_guiding: the bakes placed different probes");
        const double Y = r.t.Y, dy = double(p.t.Y) - Y;
        const Vec3d dv = Vec3d(p.t.v) - Vec3d(r.t.v);
        e.y += dy * dy / (Y * Y);
        e.t += (dy * dy + dot(dv, dv)) / (Y * Y);
        ref_var += double(r.var_luma) / (Y * Y);
    }
    const double n = double(idx.size());
    e.y = std::max(0.0, e.y / n - ref_var / n);
    e.t = std::max(0.0, e.t / n - ref_var / n); // the v part of the reference's noise is left in (small)
    return e;
}

// The uniform rays at which the uniform error equals `target`: log-log interpolation between the
// two bakes around it, or extrapolation with the end slope.
double equal_error_rays(const std::vector<Err>& uni, double target) {
    size_t a = 0;
    while (a + 2 < uni.size() && uni[a + 1].y > target) ++a;
    const double x0 = std::log(double(uni[a].rays)), x1 = std::log(double(uni[a + 1].rays));
    const double y0 = std::log(uni[a].y), y1 = std::log(uni[a + 1].y);
    const double slope = (y1 - y0) / (x1 - x0);
    if (!(slope < 0) || !(target > 0)) return double(uni[a].rays) * uni[a].y / target; // 1/N scaling
    return std::exp(x0 + (std::log(target) - y0) / slope);
}

std::vector<double> list(const char* s) {
    std::vector<double> out;
    std::stringstream in(s);
    std::string item;
    while (std::getline(in, item, ',')) out.push_back(std::atof(item.c_str()));
    return out;
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_guiding SCENE [--rays 64] [--ref 32] [--spacing S] [--guiding 0.25,0.5,0.75] [--bounces K] [--seed 1] [--wide 0] [--threads T]\n");
        return 2;
    }
    try {
        std::uint32_t rays = 64, ref_mult = 32, bounces = ~0u, wide = 0;
        std::uint64_t seed = 1;
        double spacing = 0;
        int threads = 0;
        std::vector<double> shares{0.25, 0.5, 0.75};
        for (int a = 2; a + 1 < argc; a += 2) {
            const std::string k = argv[a];
            const char* v = argv[a + 1];
            if (k == "--rays") rays = std::uint32_t(std::atoi(v));
            else if (k == "--ref") ref_mult = std::uint32_t(std::atoi(v));
            else if (k == "--spacing") spacing = std::atof(v);
            else if (k == "--guiding") shares = list(v);
            else if (k == "--bounces") bounces = std::uint32_t(std::atoi(v));
            else if (k == "--seed") seed = std::uint64_t(std::atoll(v));
            else if (k == "--wide") wide = std::uint32_t(std::atoi(v));
            else if (k == "--threads") threads = std::atoi(v);
            else throw Error("bench_guiding: unknown option " + k);
        }
        ThreadLimit limit(threads);
        Scene scene = load_scene(argv[1]);
        scene.probes.refine = 0; // the same probes in every bake
        BakeOptions base;
        base.bounces = bounces;
        base.spacing = spacing;
        base.guiding = 0;

        double sec = 0;
        BakeOptions ro = base;
        ro.rays = rays * ref_mult;
        ro.seed = seed + 1000003;
        const ProbeVolume ref = run(scene, ro, sec);
        const std::vector<size_t> idx = usable(ref);
        std::printf("%s: %zu probes (%zu usable), reference %u uniform rays per probe (%.1fs)\n", argv[1], ref.probes.size(), idx.size(),
                    ro.rays, sec);

        std::vector<Err> uni;
        for (std::uint32_t m = 1; m <= (wide ? 8u : 4u); m *= 2) {
            BakeOptions o = base;
            o.rays = rays * m;
            o.seed = seed;
            const ProbeVolume v = run(scene, o, sec);
            Err e = error_of(v, ref, idx);
            e.rays = o.rays, e.seconds = sec;
            uni.push_back(e);
            std::printf("  uniform %5u rays: rel. error of Y %.4f, of T %.4f (%.2fs)\n", o.rays, std::sqrt(e.y), std::sqrt(e.t), sec);
        }
        std::printf("| scene | rays | guiding | uniform rel. error | guided rel. error | variance ratio | equal-error ray ratio | T rel. error uniform / guided |\n");
        std::printf("|---|---|---|---|---|---|---|---|\n");
        for (double g : shares) {
            BakeOptions o = base;
            o.rays = rays;
            o.seed = seed;
            o.guiding = g;
            const ProbeVolume v = run(scene, o, sec);
            const Err e = error_of(v, ref, idx);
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
