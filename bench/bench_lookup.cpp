// The lookup rule in open air and on surfaces, against `tprobe reference`.
//   bench_lookup SCENE [--rays N] [--points P] [--ref-samples S] [--basis B]
//     bakes SCENE (N rays, default 256), then looks up P random points in the air of the probe
//     bounds (outside geometry, a random normal each) and P points on surfaces the probes see
//     (their front-facing geometric normals), reading the volume with representation B (default
//     tl2), under two rules: the default (the surface tools, normal bias, backface weight and
//     cut, in proportion to the presence of a surface under the point; the visibility test) and
//     plain trilinear with the visibility test (no bias, no backface weight). Luma relative RMSE
//     sqrt(sum (E - R)^2 / sum R^2) and mean relative error.
#include <tprobe/bake.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/scene.hpp>

#include "bake/probe_grid.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

double luma(const Vec3d& c) {
    return 0.25 * c.x + 0.5 * c.y + 0.25 * c.z;
}

struct Point {
    Vec3d p, n;
    double ref = 0;
};

struct Rule {
    const char* name;
    LookupOptions o;
};

void report(const char* where, const ProbeVolume& vol, const std::vector<Point>& pts, Basis basis, const std::vector<Rule>& rules) {
    for (const Rule& r : rules) {
        double se = 0, r2 = 0, rel = 0;
        int n = 0, missing = 0;
        for (const Point& q : pts) {
            double est;
            try {
                est = luma(Vec3d(query_irradiance(vol, q.p, q.n, basis, r.o)));
            } catch (const std::exception&) {
                ++missing;
                continue;
            }
            se += (est - q.ref) * (est - q.ref), r2 += q.ref * q.ref;
            rel += std::fabs(est - q.ref) / std::max(q.ref, 1e-9);
            ++n;
        }
        std::printf("| %s | %s | %d | %d | %.4f | %.4f |\n", where, r.name, n, missing, std::sqrt(se / r2), rel / std::max(n, 1));
    }
}

} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_lookup SCENE [--rays N] [--points P] [--ref-samples S] [--basis B]\n");
        return 2;
    }
    try {
        std::uint32_t rays = 256;
        int points = 300;
        std::uint64_t ref_samples = 8192;
        std::string basis_name = "tl2";
        for (int i = 2; i + 1 < argc; i += 2) {
            const std::string a = argv[i], v = argv[i + 1];
            if (a == "--rays")
                rays = std::uint32_t(std::stoul(v));
            else if (a == "--points")
                points = std::stoi(v);
            else if (a == "--ref-samples")
                ref_samples = std::stoull(v);
            else if (a == "--basis")
                basis_name = v;
            else
                throw std::runtime_error("unknown option " + a);
        }
        const Basis basis = parse_basis(basis_name);
        const Scene scene = load_scene(argv[1]);
        BakeOptions bo;
        bo.rays = rays;
        BakeStats st;
        const ProbeVolume vol = bake(scene, resolve_options(scene, bo), st);
        const Tracer tracer(scene);
        const TraceContext ctx(scene, scene.bake.bounces);
        Vec3d lo, hi;
        scene.probe_bounds(lo, hi);
        std::mt19937 g(7);
        std::uniform_real_distribution<double> u(0, 1);
        auto random_dir = [&] {
            const double a = u(g), b = u(g);
            return uniform_sphere(a, b);
        };
        std::vector<Point> air, surf;
        while (int(air.size()) < points) {
            const Vec3d p{lo.x + (hi.x - lo.x) * u(g), lo.y + (hi.y - lo.y) * u(g), lo.z + (hi.z - lo.z) * u(g)};
            if (inside_geometry(tracer, Vec3f(p))) continue;
            Point q{p, random_dir(), 0};
            q.ref = luma(reference_irradiance(ctx, q.p, q.n, ref_samples, 100 + air.size()).E);
            air.push_back(q);
        }
        std::vector<const ProbeRecord*> valid;
        for (const ProbeRecord& p : vol.probes)
            if (p.valid && p.level == 0) valid.push_back(&p);
        while (int(surf.size()) < points && !valid.empty()) {
            const ProbeRecord& p = *valid[std::size_t(u(g) * double(valid.size())) % valid.size()];
            const double h = vol.spacing_of(p);
            const Vec3f o(vol.position(p)), d(random_dir());
            const Hit hit = tracer.intersect(o, d, 0.0f, float(2 * h));
            if (!hit.hit || !hit.front) continue;
            Point q{Vec3d(tracer.hit_point(hit)), Vec3d(hit.ng), 0};
            q.ref = luma(reference_irradiance(ctx, q.p, q.n, ref_samples, 50000 + surf.size()).E);
            if (q.ref > 0) surf.push_back(q);
        }
        const std::vector<Rule> rules{{"default (surface tools by the surface's presence)", LookupOptions{}},
                                      {"plain trilinear + visibility", in_air_lookup()}};
        std::printf("%s: %u rays, basis %s, %d points each, reference %llu samples\n\n| points | rule | lookups | no answer | rel. RMSE | "
                    "mean rel. error |\n| --- | --- | --- | --- | --- | --- |\n",
                    argv[1], rays, basis_name.c_str(), points, (unsigned long long)ref_samples);
        report("air", vol, air, basis, rules);
        report("surfaces", vol, surf, basis, rules);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_lookup: %s\n", e.what());
        return 1;
    }
    return 0;
}
