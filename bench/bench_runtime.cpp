// Nanoseconds per runtime sample() for the default export (tl2, half), tz, the T-vector and SH L1 in the same run (one thread,
// random points inside the volume's probes and random normals), and bytes per probe of each export.
//   bench_runtime VOLUME.vdb [--samples N] [--scene SCENE.json] [--versus OTHER.vdb] [--atlas-only 1]
// With --scene, a second set of lookups is timed as a renderer makes them: points on surfaces
// (where random rays from valid probes first hit a front face, with that face's normal) and
// points in the air (a random fraction of the way along those rays, random normals). Points are
// drawn around level 0's valid probes. With --versus, the same points are also timed on OTHER (the
// same scene baked with other levels, say: level 0 is placed the same way whatever the levels),
// in the same run.
// The brick atlas (runtime_atlas.hpp) against the .nvdb of the same contents (tz, half) in the same
// run: random points, and with --scene a camera's pixels in order (the scene's first camera, or
// one looking down at the probes): Atlas::sample, an AtlasSampler, sample_many (8 AVX2 lanes and 4 SSE2
// lanes; the points its lanes leave, through the sampler); bytes per probe for
// bricks of 2, 4 and 8; and the default export (tl2, half) as an atlas and a .nvdb, sample and
// sample_many. --atlas-only 1 skips the other measurements.
#include "trace/tracer.hpp"
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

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
struct Loaded {
    rt::AlignedBytes bytes;
    rt::Volume vol;
};
void load(Loaded& l, const std::string& bytes) {
    l.bytes.assign(bytes.data(), bytes.size());
    if (l.vol.load(l.bytes.data(), l.bytes.size()) != rt::Status::ok) throw std::runtime_error("bench_runtime: export did not load");
}
double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Median over 5 runs of ns per lookup; run(count) makes `count` lookups and returns a checksum.
template <typename Run> double ns_per_lookup(size_t count, Run&& run) {
    std::vector<double> runs;
    float sink = 0;
    for (int r = 0; r < 5; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        sink += run(count);
        runs.push_back(std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / double(count));
    }
    if (sink == 12345.678f) std::printf(" ");
    return median(runs);
}

// A camera's hit points in pixel order (320 x 240, the first camera of the scene, or one above a
// valid probe looking down at it), normals facing the camera.
void camera_points(const Scene& scene, const ProbeVolume& vol, std::vector<float>& pts, std::vector<float>& nrm) {
    Camera cam;
    if (!scene.cameras.empty())
        cam = scene.cameras.front().second;
    else {
        const ProbeRecord* p = nullptr;
        for (const auto& q : vol.probes)
            if (q.valid && q.level == 0) {
                p = &q;
                break;
            }
        const Vec3d at = vol.nominal_position(*p);
        cam.at = at;
        cam.from = at + Vec3d{0, 20 * vol.spacing, 40 * vol.spacing};
        cam.fov_deg = 60;
    }
    const Tracer tracer(scene);
    const int w = 320, h = 240;
    const Vec3f from(cam.from), fwd = normalize(Vec3f(cam.at - cam.from)), right = normalize(cross(fwd, Vec3f(cam.up))),
                                up = cross(right, fwd);
    const float th = float(std::tan(cam.fov_deg * 3.14159265358979 / 360.0)), aspect = float(w) / float(h);
    pts.clear(), nrm.clear();
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float sx = (2 * (float(x) + 0.5f) / float(w) - 1) * th * aspect, sy = (1 - 2 * (float(y) + 0.5f) / float(h)) * th;
            const Vec3f d = normalize(fwd + right * sx + up * sy);
            const Hit hit = tracer.intersect(from, d);
            if (!hit.hit) continue;
            const Vec3f at = tracer.hit_point(hit);
            const Vec3f ng = dot(hit.ng, d) > 0 ? hit.ng * -1.0f : hit.ng;
            pts.insert(pts.end(), {at.x, at.y, at.z});
            nrm.insert(nrm.end(), {ng.x, ng.y, ng.z});
        }
}

// The floor of a lookup in the atlas: level 0's indirection entry, its 8 texels, their trilinear
// weights and the tz decode, without the normal bias, backface weight, visibility rule or level
// blend: what an engine's plain trilinear lookup does. The rule's cost is the rest.
struct AtlasFloor {
    const rt::AtlasHeader* h;
    const unsigned char *indirection, *irradiance;
    std::size_t texels;
    AtlasFloor(const rt::Atlas& a, const std::string& bytes) : h(a.header()) {
        const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
        indirection = base + h->sections[rt::kIndirection].offset;
        irradiance = base + h->sections[rt::kIrradiance].offset;
        texels = std::size_t(h->sections[rt::kIrradiance].size / 16);
    }
    void sample(const float p[3], const float n[3], float rgb[3]) const {
        rgb[0] = rgb[1] = rgb[2] = 0;
        const rt::AtlasLevel& lv = h->level[0];
        const std::uint32_t brick = h->brick_size, edge = brick + 1;
        const float g[3] = {p[0] / h->spacing, p[1] / h->spacing, p[2] / h->spacing};
        float t[3];
        std::uint32_t b[3], in[3];
        for (int a = 0; a < 3; ++a) {
            const float f = std::floor(g[a]);
            const long r = long(f) - lv.origin[a];
            if (r < 0 || std::uint32_t(r) / brick >= lv.bricks[a]) return;
            b[a] = std::uint32_t(r) / brick, in[a] = std::uint32_t(r) % brick, t[a] = g[a] - f;
        }
        std::uint32_t e;
        std::memcpy(&e, indirection + 4 * (lv.indirection_first + (std::size_t(b[2]) * lv.bricks[1] + b[1]) * lv.bricks[0] + b[0]), 4);
        if (!e) return;
        const std::uint32_t slot = ((e >> 20 & 1023u) * h->atlas_bricks[1] + (e >> 10 & 1023u)) * h->atlas_bricks[0] + (e & 1023u);
        const std::uint32_t first = slot * edge * edge * edge + (in[2] * edge + in[1]) * edge + in[0];
        float acc[8] = {};
        for (int c = 0; c < 8; ++c) {
            const std::uint32_t texel = first + (c & 1) + (c >> 1 & 1) * edge + (c >> 2 & 1) * edge * edge;
            const float w = ((c & 1) ? t[0] : 1 - t[0]) * ((c & 2) ? t[1] : 1 - t[1]) * ((c & 4) ? t[2] : 1 - t[2]);
            float v[8]; // the runtime's half decoder (SSE2 where there), scaled by 1/exposure
            rt::detail::atlas_half4(irradiance + 8 * std::size_t(texel), 1.0f / h->exposure, v);
            rt::detail::atlas_half4(irradiance + 8 * (texels + texel), 1.0f / h->exposure, v + 4);
            for (int k = 0; k < 8; ++k)
                acc[k] += v[k] * w;
        }
        const Vec3f out =
            irradiance_rgb(Decode::tz, TVectorf{{acc[0], acc[1], acc[2]}, acc[3], acc[4], acc[5]}, acc[6], Vec3f{n[0], n[1], n[2]});
        rgb[0] = out.x, rgb[1] = out.y, rgb[2] = out.z;
    }
};

void atlas_section(const ProbeVolume& vol, const rt::Volume& nvdb, const ExportStats& nvdb_stats, const std::vector<float>& rand_p,
                   const std::vector<float>& rand_n, size_t n, const std::string& scene_path) {
    ExportOptions tz_half; // tz: the zonal scalar, no tl2 bytes (the defaults are tl2's)
    tz_half.half = true;
    tz_half.zonal = true;
    tz_half.tl2 = false;
    std::string bytes[3];
    rt::Atlas atlas[3];
    AtlasStats st[3];
    const int bricks[3] = {2, 4, 8};
    for (int b = 0; b < 3; ++b) {
        tz_half.brick = bricks[b];
        bytes[b] = export_atlas_bytes(vol, tz_half, st[b]);
        if (atlas[b].load(bytes[b].data(), bytes[b].size()) != rt::AtlasStatus::ok)
            throw std::runtime_error("bench_runtime: atlas did not load");
    }
    const rt::Atlas& a4 = atlas[1];
    // The answers agree (tests/test_atlas.cpp asserts it; a bench that disagreed would time another rule).
    size_t disagree = 0;
    for (size_t i = 0; i < rand_p.size() / 3; ++i) {
        float x[3], y[3];
        const bool ox = nvdb.sample(&rand_p[3 * i], &rand_n[3 * i], x), oy = a4.sample(&rand_p[3 * i], &rand_n[3 * i], y);
        disagree += ox != oy || std::memcmp(x, y, sizeof x) != 0;
    }
    std::printf("atlas: %llu probes; .nvdb tz half %.1f bytes/probe; atlas (tz, half) %.1f bytes/probe in bricks of 2^3, %.1f of 4^3, %.1f "
                "of 8^3 (%llu / %llu / %llu bricks, %llu visibility entries); %zu of %zu random lookups differ from the .nvdb\n",
                (unsigned long long)st[1].probes, double(nvdb_stats.bytes) / double(nvdb_stats.probes),
                double(st[0].bytes) / double(st[0].probes), double(st[1].bytes) / double(st[1].probes),
                double(st[2].bytes) / double(st[2].probes), (unsigned long long)st[0].bricks, (unsigned long long)st[1].bricks,
                (unsigned long long)st[2].bricks, (unsigned long long)st[1].visibility_entries, disagree, rand_p.size() / 3);
    // Times the paths over points p, n (cycled) with options o; prints one line.
    auto time_set = [&](const char* what, const std::vector<float>& p, const std::vector<float>& nn, const rt::SampleOptions& o) {
        const size_t m = p.size() / 3;
        auto each = [&](auto&& one) {
            return [&, one](size_t count) {
                float sink = 0, rgb[3];
                for (size_t i = 0; i < count; ++i) {
                    const size_t k = (i % m) * 3;
                    one(&p[k], &nn[k], rgb);
                    sink += rgb[1];
                }
                return sink;
            };
        };
        const double t_nvdb = ns_per_lookup(n, each([&](const float* pp, const float* np, float* rgb) { nvdb.sample(pp, np, rgb, o); }));
        double t_atlas[3];
        for (int b = 0; b < 3; ++b)
            t_atlas[b] = ns_per_lookup(n, each([&, b](const float* pp, const float* np, float* rgb) { atlas[b].sample(pp, np, rgb, o); }));
        rt::AtlasSampler sampler(a4);
        const double t_sampler =
            ns_per_lookup(n, each([&](const float* pp, const float* np, float* rgb) { sampler.sample(pp, np, rgb, o); }));
        std::vector<float> out(p.size());
        // sample_many over batches of m lookups, through the same points.
        auto batches = [&](const auto& volume) {
            return [&](size_t count) {
                float sink = 0;
                for (size_t done = 0; done < count; done += m) {
                    const size_t k = std::min(m, count - done);
                    volume.sample_many(p.data(), nn.data(), k, out.data(), o);
                    sink += out[1];
                }
                return sink;
            };
        };
        const double t_many = ns_per_lookup(n, batches(a4));
        const double t_nvdb_many = ns_per_lookup(n, batches(nvdb));
        // The atlas's 4 SSE2 lanes (AtlasPath::portable), where `best` takes 8 AVX2 lanes.
        const double t_many_sse2 = ns_per_lookup(n, [&](size_t count) {
            float sink = 0;
            for (size_t done = 0; done < count; done += m) {
                a4.sample_many(p.data(), nn.data(), std::min(m, count - done), out.data(), o, rt::AtlasPath::portable);
                sink += out[1];
            }
            return sink;
        });
        // The share of the points sample_many takes in its lanes: level 0 alone, without the
        // fallback block (what query's blend_at reports for the same rule). The others, which
        // take the sampler's scalar rule, are timed apart.
        size_t lane_points = 0;
        std::vector<float> rest_p, rest_n;
        for (size_t i = 0; i < m; ++i) {
            bool lane = false;
            try {
                const Blend bl =
                    blend_at(vol, Vec3d{p[3 * i], p[3 * i + 1], p[3 * i + 2]}, Vec3d{nn[3 * i], nn[3 * i + 1], nn[3 * i + 2]}, o);
                lane = bl.levels == 1u && !bl.fallback;
            } catch (const std::exception&) { // no probe around the point: the sampler's
            }
            lane_points += lane;
            if (!lane) rest_p.insert(rest_p.end(), &p[3 * i], &p[3 * i] + 3), rest_n.insert(rest_n.end(), &nn[3 * i], &nn[3 * i] + 3);
        }
        double t_rest = 0;
        if (!rest_p.empty()) {
            rt::AtlasSampler rest_sampler(a4);
            const size_t mr = rest_p.size() / 3;
            t_rest = ns_per_lookup(n, [&](size_t count) {
                float sink = 0, rgb[3];
                for (size_t i = 0; i < count; ++i) {
                    const size_t k = (i % mr) * 3;
                    rest_sampler.sample(&rest_p[k], &rest_n[k], rgb, o);
                    sink += rgb[1];
                }
                return sink;
            });
        }
        const AtlasFloor floor(a4, bytes[1]);
        const double t_floor = ns_per_lookup(n, each([&](const float* pp, const float* np, float* rgb) { floor.sample(pp, np, rgb); }));
        // The filtered lookup (runtime_atlas.glsl's hardware-filtered variant on the CPU): one at a
        // time, and in batches by both paths; the .nvdb with the rule it equals where its cell is
        // whole (no backface weight, no visibility test).
        rt::SampleOptions leaky = o;
        leaky.backface_weight = false;
        leaky.visibility = false;
        const double t_nvdb_leaky =
            ns_per_lookup(n, each([&](const float* pp, const float* np, float* rgb) { nvdb.sample(pp, np, rgb, leaky); }));
        const double t_filtered =
            ns_per_lookup(n, each([&](const float* pp, const float* np, float* rgb) { a4.sample_filtered(pp, np, rgb, o); }));
        auto filtered_batches = [&](rt::AtlasPath path) {
            return [&, path](size_t count) {
                float sink = 0;
                for (size_t done = 0; done < count; done += m) {
                    const size_t k = std::min(m, count - done);
                    a4.sample_many_filtered(p.data(), nn.data(), k, out.data(), o, path);
                    sink += out[1];
                }
                return sink;
            };
        };
        const double t_filtered_best = ns_per_lookup(n, filtered_batches(rt::AtlasPath::best));
        const double t_filtered_portable = ns_per_lookup(n, filtered_batches(rt::AtlasPath::portable));
        std::printf(
            "%s (%zu points): .nvdb %.1f ns/lookup (sample_many %.1f); atlas sample %.1f (bricks 2^3 %.1f, 8^3 %.1f), "
            "AtlasSampler %.1f, sample_many %.1f (%s; 4 SSE2 lanes %.1f; %.1f%% of the points in its lanes, the others %.1f through the "
            "sampler); atlas/.nvdb %.2f, "
            "sampler/.nvdb %.2f, sample_many/sampler %.2f, sample_many best/SSE2 %.2f; plain trilinear floor %.1f (sampler/floor %.2f)\n",
            what, m, t_nvdb, t_nvdb_many, t_atlas[1], t_atlas[0], t_atlas[2], t_sampler, t_many,
            a4.simd_filtered() ? "8 AVX2 lanes" : "4 SSE2 lanes: no AVX2", t_many_sse2, 100.0 * double(lane_points) / double(m), t_rest,
            t_atlas[1] / t_nvdb, t_sampler / t_nvdb, t_many / t_sampler, t_many / t_many_sse2, t_floor, t_sampler / t_floor);
        std::printf("  filtered (no backface weight, no visibility test): .nvdb sample %.1f ns/lookup; atlas sample_filtered %.1f, "
                    "sample_many_filtered %.1f (%s; portable %.1f); sample_many_filtered/.nvdb %.2f\n",
                    t_nvdb_leaky, t_filtered, t_filtered_best, a4.simd_filtered() ? "AVX2 lanes" : "portable: no AVX2", t_filtered_portable,
                    t_filtered_best / t_nvdb_leaky);
    };
    // The lookup fully (the visibility test on), and without the visibility test: the part of the
    // lookup the layout changes (tree descent and record reads against indirection and texels).
    rt::SampleOptions full, novis;
    novis.visibility = false;
    // The default export (tl2, half) as an atlas of bricks of 4 and as a .nvdb: sample and
    // sample_many on both, the visibility test on; prints one line.
    const ExportOptions tl2_half;
    ExportStats tl2_nvdb_stats;
    AtlasStats tl2_atlas_stats;
    Loaded tl2_nvdb;
    load(tl2_nvdb, export_nanovdb_bytes(vol, tl2_half, tl2_nvdb_stats));
    const std::string tl2_bytes = export_atlas_bytes(vol, tl2_half, tl2_atlas_stats);
    rt::Atlas tl2_atlas;
    if (tl2_atlas.load(tl2_bytes.data(), tl2_bytes.size()) != rt::AtlasStatus::ok)
        throw std::runtime_error("bench_runtime: tl2 atlas did not load");
    auto time_tl2 = [&](const char* what, const std::vector<float>& p, const std::vector<float>& nn) {
        const size_t m = p.size() / 3;
        std::vector<float> out(p.size());
        auto one = [&](const auto& volume) {
            return [&](size_t count) {
                float sink = 0, rgb[3];
                for (size_t i = 0; i < count; ++i) {
                    const size_t k = (i % m) * 3;
                    volume.sample(&p[k], &nn[k], rgb, full);
                    sink += rgb[1];
                }
                return sink;
            };
        };
        auto batches = [&](const auto& volume) {
            return [&](size_t count) {
                float sink = 0;
                for (size_t done = 0; done < count; done += m) {
                    volume.sample_many(p.data(), nn.data(), std::min(m, count - done), out.data(), full);
                    sink += out[1];
                }
                return sink;
            };
        };
        const double t_nvdb = ns_per_lookup(n, one(tl2_nvdb.vol)), t_atlas = ns_per_lookup(n, one(tl2_atlas));
        const double t_nvdb_many = ns_per_lookup(n, batches(tl2_nvdb.vol)), t_many = ns_per_lookup(n, batches(tl2_atlas));
        std::printf("atlas, tl2 half (the default export), %s (%zu points): .nvdb %.1f ns/lookup (sample_many %.1f); atlas sample %.1f, "
                    "sample_many %.1f; sample_many/.nvdb %.2f; %.1f bytes/probe (.nvdb %.1f)\n",
                    what, m, t_nvdb, t_nvdb_many, t_atlas, t_many, t_many / t_nvdb,
                    double(tl2_atlas_stats.bytes) / double(tl2_atlas_stats.probes),
                    double(tl2_nvdb_stats.bytes) / double(tl2_nvdb_stats.probes));
    };
    time_set("atlas, random points near probes", rand_p, rand_n, full);
    time_set("atlas, random points near probes, visibility test off", rand_p, rand_n, novis);
    time_tl2("random points near probes", rand_p, rand_n);
    if (!scene_path.empty()) {
        const Scene scene = load_scene(scene_path);
        std::vector<float> cp, cn;
        camera_points(scene, vol, cp, cn);
        if (!cp.empty()) {
            time_tl2("a camera's pixels in order", cp, cn);
            time_set("atlas, a camera's pixels in order", cp, cn, full);
            time_set("atlas, a camera's pixels in order, visibility test off", cp, cn, novis);
            // The lanes' own floor: cells, presence and validity, trilinear weights, blend, decode.
            rt::SampleOptions plain = novis;
            plain.backface_weight = false;
            time_set("atlas, a camera's pixels in order, backface weight and visibility test off", cp, cn, plain);
        }
    }
}
} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_runtime VOLUME.vdb [--samples N] [--scene SCENE.json] [--versus OTHER.vdb] [--atlas-only 1]\n");
        return 2;
    }
    size_t n = 2000000;
    std::string scene_path, versus_path;
    bool atlas_only = false;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--samples"))
            n = std::stoul(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--atlas-only"))
            atlas_only = std::strcmp(argv[i + 1], "0") != 0;
        else if (!std::strcmp(argv[i], "--scene"))
            scene_path = argv[i + 1];
        else if (!std::strcmp(argv[i], "--versus"))
            versus_path = argv[i + 1];
    }
    try {
        const ProbeVolume vol = read_volume(argv[1]);
        // The 6 T-vector scalars (their default decode), tz (7 scalars), the T-vector with SH L1,
        // and tl2 in half precision (the default export: ExportOptions' defaults). The others set
        // tl2, zonal and half themselves, so each measures what its label says.
        ExportOptions t_only, with_sh, tz, tl2_half;
        t_only.zonal = false, t_only.tl2 = false, t_only.half = false;
        with_sh.zonal = false, with_sh.tl2 = false, with_sh.half = false;
        with_sh.sh1 = true;
        tz.zonal = true, tz.tl2 = false, tz.half = false;
        ExportStats s1, s2, s3, s4, s5, s6, s_other;
        Loaded a, b, c, z, zh, dflt;
        load(a, export_nanovdb_bytes(vol, t_only, s1));
        load(b, export_nanovdb_bytes(vol, with_sh, s2));
        ExportOptions half = t_only;
        half.half = true;
        load(c, export_nanovdb_bytes(vol, half, s3));
        load(z, export_nanovdb_bytes(vol, tz, s4));
        ExportOptions tz_half = tz;
        tz_half.half = true;
        load(zh, export_nanovdb_bytes(vol, tz_half, s5));
        load(dflt, export_nanovdb_bytes(vol, tl2_half, s6));
        // Points near valid probes (where a renderer would look), random normals.
        std::vector<float> pts, nrm;
        std::mt19937 g(1);
        std::uniform_real_distribution<float> u(-1, 1);
        std::vector<const ProbeRecord*> valid;
        for (const auto& p : vol.probes)
            if (p.valid && p.level == 0) valid.push_back(&p);
        Loaded other;
        if (!versus_path.empty()) load(other, export_nanovdb_bytes(read_volume(versus_path), t_only, s_other));
        for (size_t i = 0; i < 4096; ++i) {
            const ProbeRecord& p = *valid[g() % valid.size()];
            const Vec3d c0 = vol.nominal_position(p);
            for (int k = 0; k < 3; ++k)
                pts.push_back(float(c0[k] + u(g) * vol.spacing));
            const Vec3f d = normalize(Vec3f{u(g), u(g), u(g)});
            nrm.insert(nrm.end(), {d.x, d.y, d.z});
        }
        auto time_ns = [&](const rt::Volume& v, const rt::SampleOptions& o) {
            std::vector<double> runs;
            float sink = 0;
            for (int r = 0; r < 5; ++r) {
                const auto t0 = std::chrono::steady_clock::now();
                for (size_t i = 0; i < n; ++i) {
                    const size_t k = (i % 4096) * 3;
                    float rgb[3];
                    v.sample(&pts[k], &nrm[k], rgb, o);
                    sink += rgb[1];
                }
                runs.push_back(std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / double(n));
            }
            if (sink == 12345.678f) std::printf(" ");
            return median(runs);
        };
        // The brick atlas against the .nvdb of the same contents (tz, half: the atlas's channels and
        // exposure), same points, same run.
        atlas_section(vol, zh.vol, s5, pts, nrm, n, scene_path);
        if (atlas_only) return 0;
        rt::SampleOptions tv, sh, plain, novis;
        sh.use_sh1 = true;
        plain.backface_weight = false; // the cost breakdown: trilinear blend and decode only
        novis.visibility = false;
        rt::SampleOptions as_ahd;
        as_ahd.decode = int(Decode::ahd);
        const double ns_t = time_ns(a.vol, tv), ns_s = time_ns(b.vol, sh), ns_h = time_ns(c.vol, tv), ns_p = time_ns(a.vol, plain),
                     ns_n = time_ns(a.vol, novis), ns_z = time_ns(z.vol, tv), ns_zh = time_ns(zh.vol, tv), ns_a = time_ns(a.vol, as_ahd),
                     ns_d = time_ns(dflt.vol, tv), ns_dn = time_ns(dflt.vol, novis);
        // How many of the lookups needed the visibility fallback, or found no probe that sees the
        // point (random points inside walls and blocks).
        auto count_paths = [&](int& fallback, int& hidden) {
            fallback = hidden = 0;
            for (size_t i = 0; i < 4096; ++i) {
                try {
                    const Blend bl = blend_at(vol, Vec3d{pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]},
                                              Vec3d{nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]}, LookupOptions{});
                    fallback += bl.fallback, hidden += bl.hidden;
                } catch (const std::exception&) { // no valid probe around: not a lookup that counts
                }
            }
        };
        int fallback, hidden;
        count_paths(fallback, hidden);
        std::printf("volume %s: %llu probes\n", argv[1], (unsigned long long)s1.probes);
        std::printf(
            "tl2 half (the default export): %.1f ns/sample, without the visibility test %.1f ns/sample, %.1f bytes/probe (payload %.1f)\n",
            ns_d, ns_dn, double(s6.bytes) / s6.probes, double(s6.payload_bytes) / s6.probes);
        std::printf("tz float:       %.1f ns/sample, %.1f bytes/probe (payload %.1f)\n", ns_z, double(s4.bytes) / s4.probes,
                    double(s4.payload_bytes) / s4.probes);
        std::printf("tz half:        %.1f ns/sample, %.1f bytes/probe (payload %.1f)\n", ns_zh, double(s5.bytes) / s5.probes,
                    double(s5.payload_bytes) / s5.probes);
        std::printf("T-vector float (%s): %.1f ns/sample, %.1f bytes/probe (payload %.1f); decoded as ahd %.1f ns/sample\n",
                    decode_name(s1.decode), ns_t, double(s1.bytes) / s1.probes, double(s1.payload_bytes) / s1.probes, ns_a);
        std::printf("T-vector half:  %.1f ns/sample, %.1f bytes/probe (payload %.1f)\n", ns_h, double(s3.bytes) / s3.probes,
                    double(s3.payload_bytes) / s3.probes);
        std::printf("T-vector float without backface weights (breakdown only): %.1f ns/sample\n", ns_p);
        std::printf("T-vector float without the visibility test (breakdown only): %.1f ns/sample\n", ns_n);
        std::printf("lookups through the visibility fallback: %.1f%%; seen by no probe nearby (inside geometry): %.1f%%\n",
                    100.0 * fallback / 4096, 100.0 * hidden / 4096);
        std::printf("SH L1 float:    %.1f ns/sample, %.1f bytes/probe (payload %.1f, T-vector included)\n", ns_s,
                    double(s2.bytes) / s2.probes, double(s2.payload_bytes) / s2.probes);
        if (!versus_path.empty())
            std::printf("versus %s (%llu probes, %d levels): T-vector float %.1f ns/sample at the same points\n", versus_path.c_str(),
                        (unsigned long long)s_other.probes, other.vol.levels(), time_ns(other.vol, tv));
        if (!scene_path.empty()) {
            const Scene scene = load_scene(scene_path);
            const Tracer tracer(scene);
            pts.clear(), nrm.clear();
            while (pts.size() < 3 * 4096) {
                const ProbeRecord& p = *valid[g() % valid.size()];
                const Vec3f o(vol.position(p)), d = normalize(Vec3f{u(g), u(g), u(g)});
                const Hit hit = tracer.intersect(o, d, 0.0f, float(2 * vol.spacing));
                if (!hit.hit || !hit.front) continue;
                const Vec3f at = tracer.hit_point(hit);
                pts.insert(pts.end(), {at.x, at.y, at.z});
                nrm.insert(nrm.end(), {hit.ng.x, hit.ng.y, hit.ng.z});
                const Vec3f air = o + d * (hit.t * 0.5f * (u(g) + 1) * 0.95f), an = normalize(Vec3f{u(g), u(g), u(g)});
                pts.insert(pts.end(), {air.x, air.y, air.z});
                nrm.insert(nrm.end(), {an.x, an.y, an.z});
            }
            pts.resize(3 * 4096), nrm.resize(3 * 4096);
            int fb, hid;
            count_paths(fb, hid);
            const double r_t = time_ns(a.vol, tv), r_tn = time_ns(a.vol, novis), r_d = time_ns(dflt.vol, tv),
                         r_dn = time_ns(dflt.vol, novis);
            std::printf("renderer-like lookups (half on surfaces, half in the air): T-vector float %.1f ns/sample, without the visibility "
                        "test %.1f ns/sample; tl2 half (the default export) %.1f, without the test %.1f; fallback %.1f%%, seen by no probe "
                        "%.1f%%\n",
                        r_t, r_tn, r_d, r_dn, 100.0 * fb / 4096, 100.0 * hid / 4096);
            if (!versus_path.empty()) {
                // Surface and air points apart: a volume without coarse levels answers few air points.
                std::vector<float> all_p = pts, all_n = nrm;
                double ns[2][2];
                for (int half_set = 0; half_set < 2; ++half_set) {
                    for (size_t i = 0; i < 4096; ++i)
                        for (int k = 0; k < 3; ++k) {
                            const size_t from = 3 * ((2 * i + size_t(half_set)) % 4096) + size_t(k);
                            pts[3 * i + size_t(k)] = all_p[from], nrm[3 * i + size_t(k)] = all_n[from];
                        }
                    ns[half_set][0] = time_ns(a.vol, tv), ns[half_set][1] = time_ns(other.vol, tv);
                }
                std::printf(
                    "renderer-like, surface points: %.1f ns/sample here (%d levels), %.1f versus (%d levels); air points: %.1f, %.1f\n",
                    ns[0][0], a.vol.levels(), ns[0][1], other.vol.levels(), ns[1][0], ns[1][1]);
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_runtime: %s\n", e.what());
        return 1;
    }
}
