// What probe levels cost and what they answer.
//   bench_levels sparsity SCENE [--spacing S]
//     probes per level and placement seconds with level 0 alone and with "auto" levels at
//     ratios 2, 3 and 4 (placement only: candidates, validity, relocation).
//   bench_levels open-air SCENE [--rays N] [--ref-samples S] [--points P] [--from Y] [--basis B] [--refine T] [--ratio R]
//     relative error of luma (the volume's default decode) against `tprobe reference` at P random
//     points in the air of the probe bounds, from height Y (default 2) to the top, outside geometry,
//     for three normals each (up, down, a random horizontal one), as in-air lookups (no normal
//     bias, no backface weight): with auto levels at ratios 3 and 2, and with level 0 alone over a
//     band that reaches the top of the bounds (a dense grid in the air, the comparison). --basis
//     reads the volumes with another representation or decode (query's names); the first volume is
//     refined by lighting at the scene's probes.refine, or --refine T, at the scene's level ratio or --ratio R.
#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/scene.hpp>

#include "bake/probe_grid.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

double luma(const Vec3d& c) {
    return 0.25 * c.x + 0.5 * c.y + 0.25 * c.z;
}

int sparsity(Scene scene, double spacing) {
    if (spacing > 0) scene.probes.spacing = spacing;
    const double h = choose_spacing(scene);
    const Tracer tracer(scene);
    std::printf("%s at spacing %g\n\n| levels | ratio | probes per level (finest first) | total | over level 0 alone | placement s |\n| "
                "--- | --- | --- | --- | --- | --- |\n",
                scene.path.c_str(), h);
    double level0 = 0;
    for (int ratio : {0, 2, 3, 4}) {
        scene.probes.levels = ratio == 0 ? 1 : 0;
        scene.probes.level_ratio = ratio == 0 ? 3 : ratio;
        PlacementStats st;
        const auto t0 = std::chrono::steady_clock::now();
        const std::vector<ProbeRecord> probes = place_probes(scene, tracer, h, scene.bake.seed, 50'000'000, st);
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (ratio == 0) level0 = double(probes.size());
        std::string per;
        for (size_t l = 0; l < st.level_candidates.size(); ++l)
            per += (l ? ", " : "") + std::to_string(st.level_candidates[l]);
        std::printf("| %s | %s | %s | %zu | %+.1f%% | %.2f |\n", ratio == 0 ? "1" : ("auto: " + std::to_string(st.levels)).c_str(),
                    ratio == 0 ? "-" : std::to_string(ratio).c_str(), per.c_str(), probes.size(),
                    100.0 * (double(probes.size()) / level0 - 1), sec);
    }
    return 0;
}

struct Point {
    Vec3d p, n;
    int normal = 0; // 0 up, 1 down, 2 horizontal
    double ref = 0; // luma of the reference
};

// Three normals at each point, with the reference's luma.
void add_point(const TraceContext& ctx, const Vec3d& p, double azimuth, std::uint64_t ref_samples, std::vector<Point>& pts) {
    const Vec3d normals[3] = {{0, 1, 0}, {0, -1, 0}, {std::cos(azimuth), 0, std::sin(azimuth)}};
    for (int k = 0; k < 3; ++k) {
        Point q{p, normals[k], k, 0};
        q.ref = luma(reference_irradiance(ctx, p, q.n, ref_samples, 1000 + pts.size()).E);
        pts.push_back(q);
    }
}

std::string g_basis;  // --basis: a representation other than the volume's default decode
double g_refine = -1; // --refine: probes.refine of the first volume (-1: the scene's)
int g_ratio = 0;      // --ratio: probes.level_ratio of the first volume (0: the scene's)

void print_rows(const char* name, size_t probes, const ProbeVolume& vol, const std::vector<Point>& pts, const double edges[4]) {
    const Basis basis = parse_basis(g_basis.empty() ? vol.meta.at("decode") : g_basis);
    // Per lookup: (relative error, squared error, squared reference).
    struct Err {
        double rel, se, r2;
    };
    std::vector<Err> by_height[3], by_normal[3], all;
    for (const Point& q : pts) {
        const double est = luma(Vec3d(query_irradiance(vol, q.p, q.n, basis, in_air_lookup())));
        const Err e{std::fabs(est - q.ref) / q.ref, (est - q.ref) * (est - q.ref), q.ref * q.ref};
        by_height[q.p.y < edges[1] ? 0 : q.p.y < edges[2] ? 1 : 2].push_back(e);
        by_normal[q.normal].push_back(e);
        all.push_back(e);
    }
    auto row = [&](const std::string& which, const std::vector<Err>& v) {
        if (v.empty()) return;
        std::vector<double> rel;
        double mean = 0, se = 0, r2 = 0;
        for (const Err& e : v)
            rel.push_back(e.rel), mean += e.rel, se += e.se, r2 += e.r2;
        std::sort(rel.begin(), rel.end());
        mean /= double(v.size());
        std::printf("| %s | %zu | %s | %zu | %.1f%% | %.1f%% | %.1f%% | %.1f%% |\n", name, probes, which.c_str(), v.size(),
                    100 * std::sqrt(se / r2), 100 * mean, 100 * rel[size_t(0.9 * double(rel.size() - 1))], 100 * rel.back());
    };
    char buf[64];
    for (int b = 0; b < 3; ++b) {
        std::snprintf(buf, sizeof buf, "%.1f-%.1f m", edges[b], edges[b + 1]);
        row(buf, by_height[b]);
    }
    const char* normal_names[3] = {"normal up", "normal down", "normal horizontal"};
    for (int k = 0; k < 3; ++k)
        row(normal_names[k], by_normal[k]);
    row("all", all);
}

int open_air(const Scene& scene, std::uint32_t rays, std::uint64_t ref_samples, int points, double from) {
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    const double h = choose_spacing(scene), top = hi.y - 0.02 * (hi.y - lo.y);
    if (!(from < top)) throw std::runtime_error("bench_levels: --from is above the probe bounds");
    const Tracer tracer(scene);
    const TraceContext ctx(scene, scene.bake.bounces);
    std::mt19937 g(5);
    std::uniform_real_distribution<double> ux(lo.x, hi.x), uy(from, top), uz(lo.z, hi.z), ua(0, 2 * 3.14159265358979);
    std::vector<Point> pts;
    while (int(pts.size()) < 3 * points) {
        const Vec3d p{ux(g), uy(g), uz(g)};
        if (!inside_geometry(tracer, Vec3f(p))) add_point(ctx, p, ua(g), ref_samples, pts);
    }
    const double edges[4] = {from, from + (top - from) / 3, from + 2 * (top - from) / 3, top};
    struct Config {
        std::string name;
        int levels, ratio;
        double band, refine;
    };
    const double refine = g_refine >= 0 ? g_refine : scene.probes.refine;
    const int ratio = g_ratio ? g_ratio : scene.probes.level_ratio;
    char refined[96];
    std::snprintf(refined, sizeof refined, "auto levels, ratio %d, refined at %g", ratio, refine);
    const Config configs[] = {{refined, 0, ratio, scene.probes.band, refine},
                              {"auto levels, ratio 3, not refined", 0, 3, scene.probes.band, 0},
                              {"auto levels, ratio 2, not refined", 0, 2, scene.probes.band, 0},
                              {"level 0 alone, band to the top (dense in the air)", 1, 3, std::ceil((hi.y - lo.y) / h) + 1, 0}};
    std::printf("%s: %d random points x 3 normals in the air, heights %.2f-%.2f, %u rays per probe, reference %llu samples; luma: "
                "relative RMSE (sqrt(sum (E - R)^2 / sum R^2)) and the relative error's mean, 90th percentile and max\n\n",
                scene.path.c_str(), points, from, top, rays, (unsigned long long)ref_samples);
    std::printf(
        "| volume | probes | points | lookups | rel. RMSE | mean | p90 | max |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (const Config& c : configs) {
        Scene s = scene;
        s.probes.levels = c.levels, s.probes.level_ratio = c.ratio, s.probes.band = c.band, s.probes.refine = c.refine;
        BakeOptions o;
        o.rays = rays;
        BakeStats st;
        const ProbeVolume vol = bake(s, resolve_options(s, o), st);
        print_rows(c.name.c_str(), vol.probes.size(), vol, pts, edges);
        if (&c != &configs[0]) continue;
        // The representation's own error: lookups exactly at the default volume's valid coarse
        // probes in the air, which answer alone there (no interpolation).
        std::vector<Point> at_probes;
        std::vector<size_t> coarse;
        for (size_t k = 0; k < vol.probes.size(); ++k) {
            const ProbeRecord& p = vol.probes[k];
            const Vec3d x = vol.position(p);
            if (p.valid && p.level > 0 && x.y >= from && x.y <= top) coarse.push_back(k);
        }
        std::shuffle(coarse.begin(), coarse.end(), g);
        for (size_t k = 0; k < coarse.size() && int(at_probes.size()) < 3 * points; ++k)
            add_point(ctx, vol.position(vol.probes[coarse[k]]), ua(g), ref_samples, at_probes);
        print_rows("the same volume at its coarse probes (no interpolation)", vol.probes.size(), vol, at_probes, edges);
    }
    return 0;
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 3 || (std::strcmp(argv[1], "sparsity") && std::strcmp(argv[1], "open-air"))) {
        std::fprintf(stderr, "usage: bench_levels sparsity SCENE [--spacing S]\n"
                             "       bench_levels open-air SCENE [--rays N] [--ref-samples S] [--points P] [--from Y] [--basis B] "
                             "[--refine T] [--ratio R]\n");
        return 2;
    }
    double spacing = 0, from = 2;
    std::uint32_t rays = 1024;
    std::uint64_t ref_samples = 16384;
    int points = 100;
    try {
        for (int i = 3; i + 1 < argc; i += 2) {
            const std::string a = argv[i], v = argv[i + 1];
            if (a == "--spacing")
                spacing = std::stod(v);
            else if (a == "--rays")
                rays = std::uint32_t(std::stoul(v));
            else if (a == "--ref-samples")
                ref_samples = std::stoull(v);
            else if (a == "--points")
                points = std::stoi(v);
            else if (a == "--from")
                from = std::stod(v);
            else if (a == "--basis")
                g_basis = v;
            else if (a == "--refine")
                g_refine = std::stod(v);
            else if (a == "--ratio")
                g_ratio = std::stoi(v);
            else
                throw std::runtime_error("unknown option " + a);
        }
        const Scene scene = load_scene(argv[2]);
        return std::strcmp(argv[1], "sparsity") == 0 ? sparsity(scene, spacing) : open_air(scene, rays, ref_samples, points, from);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_levels: %s\n", e.what());
        return 1;
    }
}
