// Light leaking through a thin wall: a sealed box split by a wall `--thickness` thick into two rooms,
// one point light in room A only, probes every `--spacing` (10x the wall by default). Room B
// receives no light at all, so whatever a lookup returns there is leak. For points from 1% of a
// spacing to one spacing off the wall, on the floor, on the ceiling, in the air and on the wall's
// faces, it prints room B's irradiance as a share of room A's at the mirrored points, through
// `query` (the library) and through the runtime header, raw and denoised.
//   bench_leak [--thickness 0.025] [--spacing 0.25] [--rays 256] [--bounces 3] [--seed 1] [--detail 1]
// --detail 1 also lists every raw lookup in room B that returns more than 1% of its mirror.
#include <tprobe/bake.hpp>
#include <tprobe/core/color.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/error.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>

#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

Scene sealed_two_rooms(double t, double h, std::uint32_t rays, std::uint32_t bounces, std::uint64_t seed) {
    std::ostringstream j;
    j.precision(17);
    j << R"({"materials": {"white": {"albedo": 0.7}},
        "objects": [{"type": "box", "min": [0, 0, 0], "max": [2, 1, 1], "inside": true, "material": "white"},
                    {"type": "box", "min": [)"
      << 1 - t / 2 << R"(, 0, 0], "max": [)" << 1 + t / 2 << R"(, 1, 1], "material": "white"}],
        "lights": [{"type": "point", "position": [0.4, 0.6, 0.5], "intensity": 1.0}],
        "probes": {"spacing": )"
      << h << R"(, "band": 1.0},
        "bake": {"rays": )"
      << rays << R"(, "bounces": )" << bounces << R"(, "seed": )" << seed << "}}";
    return parse_scene(j.str(), "sealed-two-rooms.json", "./");
}

struct Lookup {
    Vec3d p, n; // in room B; room A's mirror is (2 - x, y, z) with n.x negated
};

// The lookups of one category at distance d off room B's face of the wall (x = 1 + t/2).
std::vector<Lookup> lookups(const std::string& what, double wall_face, double d) {
    std::vector<Lookup> out;
    const double zs[] = {0.2, 0.35, 0.5, 0.65, 0.8};
    const double x = wall_face + d;
    if (what == "floor")
        for (double z : zs)
            out.push_back({{x, 0, z}, {0, 1, 0}});
    else if (what == "ceiling")
        for (double z : zs)
            out.push_back({{x, 1, z}, {0, -1, 0}});
    else if (what == "air")
        for (double y : {0.3, 0.5, 0.7})
            for (double z : {0.3, 0.5, 0.7})
                for (const Vec3d n : {Vec3d{1, 0, 0}, Vec3d{-1, 0, 0}, Vec3d{0, 1, 0}, Vec3d{0, -1, 0}, Vec3d{0, 0, 1}, Vec3d{0, 0, -1}})
                    out.push_back({{x, y, z}, n});
    else // the wall's face itself, normal into room B
        for (double y : {0.2, 0.5, 0.8})
            for (double z : zs)
                out.push_back({{wall_face, y, z}, {1, 0, 0}});
    return out;
}

Lookup mirrored(const Lookup& l) {
    return {{2 - l.p.x, l.p.y, l.p.z}, {-l.n.x, l.n.y, l.n.z}};
}

double luma_query(const ProbeVolume& v, const Lookup& l) {
    try {
        return luma(query_irradiance(v, l.p, l.n, Basis::tvec_ahd, LookupOptions{}));
    } catch (const std::exception&) {
        return 0; // no valid probe around: no light, no leak
    }
}

double luma_runtime(const rt::Volume& v, const Lookup& l, bool visibility = true) {
    const float p[3] = {float(l.p.x), float(l.p.y), float(l.p.z)}, n[3] = {float(l.n.x), float(l.n.y), float(l.n.z)};
    float rgb[3] = {0, 0, 0};
    rt::SampleOptions o;
    o.visibility = visibility;
    if (!v.sample(p, n, rgb, o)) return 0;
    return luma(Vec3f{rgb[0], rgb[1], rgb[2]});
}

} // namespace

int main(int argc, char** argv) {
    double t = 0.025, h = 0.25;
    std::uint32_t rays = 256, bounces = 3;
    std::uint64_t seed = 1;
    bool detail = false;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--thickness"))
            t = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--spacing"))
            h = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--rays"))
            rays = std::uint32_t(std::stoul(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--bounces"))
            bounces = std::uint32_t(std::stoul(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--seed"))
            seed = std::stoull(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--detail"))
            detail = std::strcmp(argv[i + 1], "0") != 0;
        else {
            std::fprintf(stderr, "bench_leak: unknown option %s\n", argv[i]);
            return 2;
        }
    }
    try {
        const Scene scene = sealed_two_rooms(t, h, rays, bounces, seed);
        BakeStats st;
        const ProbeVolume raw = bake(scene, resolve_options(scene, BakeOptions{}), st);
        DenoiseStats ds;
        const ProbeVolume den = denoise(raw, DenoiseOptions{}, ds);
        struct Variant {
            const char* name;
            const ProbeVolume* vol;
            std::string bytes;
            rt::AlignedBytes data;
            rt::Volume runtime;
        } variants[2] = {{"raw", &raw, {}, {}, {}}, {"denoised", &den, {}, {}, {}}};
        for (Variant& v : variants) {
            ExportStats xs;
            v.bytes = export_nanovdb_bytes(*v.vol, ExportOptions{}, xs);
            v.data.assign(v.bytes.data(), v.bytes.size());
            if (v.runtime.load(v.data.data(), v.data.size()) != rt::Status::ok)
                throw Error("bench_leak: the exported volume does not load");
        }
        std::printf("sealed two rooms: wall %g thick at x = 1, spacing %g, %u rays, %u bounces; %llu valid probes of %llu\n", t, h, rays,
                    bounces, (unsigned long long)st.placement.valid, (unsigned long long)st.placement.candidates);
        std::printf("room B (dark) luma as a share of room A's at the mirrored points; `ahd` decode, default runtime options\n\n");
        std::printf("| where | off the wall (spacings) | query raw | runtime raw | query denoised | runtime denoised | runtime raw, "
                    "visibility off |\n");
        std::printf("| --- | --- | --- | --- | --- | --- | --- |\n");
        const double face = 1 + t / 2;
        for (const char* what : {"floor", "ceiling", "air", "wall face"}) {
            const bool on_face = !std::strcmp(what, "wall face");
            for (double f : on_face ? std::vector<double>{0} : std::vector<double>{0.01, 0.05, 0.1, 0.25, 0.5, 1.0}) {
                std::printf("| %s | %g |", what, f);
                const auto ls = lookups(what, face, f * h);
                for (const Variant& v : variants) {
                    double dq = 0, lq = 0, dr = 0, lr = 0;
                    for (const Lookup& l : ls) {
                        const double d1 = luma_query(*v.vol, l), l1 = luma_query(*v.vol, mirrored(l));
                        if (detail && v.vol == &raw && d1 > 0.01 * l1) {
                            const Blend b = blend_at(*v.vol, l.p, l.n, LookupOptions{});
                            std::printf("\n  leak at (%g, %g, %g) normal (%g, %g, %g): %.3g of %.3g, %d probes%s%s\n", l.p.x, l.p.y, l.p.z,
                                        l.n.x, l.n.y, l.n.z, d1, l1, b.probes, b.fallback ? ", fallback" : "", b.hidden ? ", hidden" : "");
                        }
                        dq += d1, lq += l1;
                        dr += luma_runtime(v.runtime, l), lr += luma_runtime(v.runtime, mirrored(l));
                    }
                    // No answer on the lit side (no valid probe around the point) is shown as such, not as 0.
                    auto share = [](double dark, double lit) {
                        char b[32];
                        if (lit > 0)
                            std::snprintf(b, sizeof b, "%.2f%%", 100 * dark / lit);
                        else
                            std::snprintf(b, sizeof b, "no answer");
                        return std::string(b);
                    };
                    std::printf(" %s | %s |", share(dq, lq).c_str(), share(dr, lr).c_str());
                }
                double doff = 0, loff = 0;
                for (const Lookup& l : ls)
                    doff += luma_runtime(variants[0].runtime, l, false), loff += luma_runtime(variants[0].runtime, mirrored(l), false);
                std::printf(" %.1f%% |", loff > 0 ? 100 * doff / loff : 0.0);
                std::printf("\n");
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_leak: %s\n", e.what());
        return 1;
    }
    return 0;
}
