// Bake throughput against a raw Embree loop on the same scene, in the same run.
//   bench_bake SCENE.json [--rays N] [--spacing S] [--runs K] [--bounces B] [--integrator wavefront|scalar]
// Prints the median over K runs of: baker Mrays/s (every intersect and occluded query the bake
// issues), probes/s, and a raw loop of rtcIntersect1 on incoherent rays (probe positions, uniform
// random directions) with the same thread count, and the ratio of the two; then Embree alone on
// a recorded sample of the baker's own rays, which says how much of the bake is ray queries.
// The headline is the replay ratio: the baker's rate over Embree's alone on those rays (the rate
// the bake would reach if tprobe's own work cost nothing), with a sampling profile of where a
// bake's tracing spends its time.
#include "bake/memory.hpp"
#include "profile_split.hpp"
#include "trace/tracer.hpp"
#include <tprobe/bake.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/scene.hpp>

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace tprobe;

namespace {
double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Incoherent closest-hit rays from the probe positions in uniformly random directions, generated
// before the clock starts so that the timed loop is Embree alone.
std::vector<Tracer::RayRecord> incoherent_rays(const std::vector<Vec3f>& origins, std::uint64_t nrays) {
    std::vector<Tracer::RayRecord> rays(nrays);
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, nrays, 4096), [&](const tbb::blocked_range<std::uint64_t>& r) {
        Rng rng(r.begin(), 99);
        for (std::uint64_t i = r.begin(); i != r.end(); ++i) {
            const float u1 = rng.next_float(), u2 = rng.next_float();
            rays[i] = {origins[i % origins.size()], uniform_sphere(u1, u2), 0.0f, INFINITY, false};
        }
    });
    return rays;
}

// Embree alone on the baker's own queries (recorded by a one-thread bake, in bursts so that
// consecutive rays keep their locality), replayed with the baker's thread count.
double replay_mrays(const Tracer& tracer, const std::vector<Tracer::RayRecord>& rays, std::uint64_t burst) {
    auto* scene = static_cast<RTCScene>(tracer.embree_scene());
    std::atomic<std::uint64_t> hits{0};
    const std::uint64_t bursts = (rays.size() + burst - 1) / burst;
    const auto t0 = std::chrono::steady_clock::now();
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, bursts, 1), [&](const tbb::blocked_range<std::uint64_t>& r) {
        std::uint64_t h = 0;
        for (std::uint64_t i = r.begin() * burst; i < std::min<std::uint64_t>(r.end() * burst, rays.size()); ++i) {
            const Tracer::RayRecord& q = rays[i];
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            RTCRayHit rh;
            rh.ray.org_x = q.o.x, rh.ray.org_y = q.o.y, rh.ray.org_z = q.o.z;
            rh.ray.dir_x = q.d.x, rh.ray.dir_y = q.d.y, rh.ray.dir_z = q.d.z;
            rh.ray.tnear = q.tnear, rh.ray.tfar = q.tfar, rh.ray.mask = ~0u, rh.ray.flags = 0, rh.ray.time = 0;
            if (q.occlusion) {
                rtcOccluded1(scene, &ctx, &rh.ray);
                h += rh.ray.tfar < 0;
            } else {
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(scene, &ctx, &rh);
                h += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
            }
        }
        hits += h;
    });
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return double(rays.size()) / s * 1e-6;
}
} // namespace

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr,
                     "usage: bench_bake SCENE.json [--rays N] [--spacing S] [--runs K] [--bounces B] [--integrator wavefront|scalar]\n");
        return 2;
    }
    BakeOptions opt;
    int runs = 3;
    bool both = false; // also the scalar estimator, alternating with the wavefront in each run
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--rays"))
            opt.rays = std::uint32_t(std::stoul(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--spacing"))
            opt.spacing = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--runs"))
            runs = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--bounces"))
            opt.bounces = std::uint32_t(std::stoul(argv[i + 1]));
        else if (!std::strcmp(argv[i], "--integrator")) {
            both = !std::strcmp(argv[i + 1], "both");
            opt.integrator = !std::strcmp(argv[i + 1], "scalar") ? BakeIntegrator::scalar : BakeIntegrator::wavefront;
        }
    }
    try {
        const Scene scene = load_scene(argv[1]);
        opt = resolve_options(scene, opt);
        // The baker's own rays: about 4M of them recorded from a one-thread bake (after the first
        // timed bake, which gives their count and the memory figure), replayed alone in each run.
        const std::uint64_t burst = 4096;
        std::vector<Tracer::RayRecord> log;
        std::uint64_t occl = 0;
        auto record_rays = [&](std::uint64_t rays_per_bake) {
            const std::uint64_t stride = std::max<std::uint64_t>(1, rays_per_bake / (burst * 1000));
            tbb::task_arena one(1);
            one.execute([&] {
                const std::uint64_t before = Tracer::thread_ray_count();
                Tracer::set_thread_ray_log(&log, burst, stride);
                BakeStats st;
                (void)bake(scene, opt, st);
                Tracer::set_thread_ray_log(nullptr);
                // On one thread placement's and visibility's queries come first: drop their records.
                const std::uint64_t prefix = Tracer::thread_ray_count() - before - st.rays_traced;
                const std::uint64_t cycle = burst * stride;
                const std::uint64_t kept = prefix / cycle * burst + std::min(prefix % cycle, burst);
                log.erase(log.begin(), log.begin() + std::ptrdiff_t(std::min<std::uint64_t>(kept, log.size())));
            });
            for (const auto& q : log)
                occl += q.occlusion;
        };
        const Tracer replay_tracer(scene);

        // Each run: one bake, the raw loop, and the replay of the baker's rays, back to back.
        std::vector<double> mrays, probes_s, raw, ratio, replay, replay_ratio, scalar_mrays, scalar_ratio, speedup;
        std::uint64_t nprobes = 0, nrays = 0, rss_per_probe = 0;
        for (int r = 0; r < runs; ++r) {
            BakeStats st;
            const ProbeVolume vol = bake(scene, opt, st);
            nprobes = st.placement.valid;
            nrays = st.rays_traced;
            if (r == 0) {
                rss_per_probe =
                    st.placement.candidates ? (st.rss_baked - std::min(st.rss_baked, st.rss_scene)) / st.placement.candidates : 0;
                record_rays(st.rays_traced);
            }
            const double ours = double(st.rays_traced) / st.seconds_trace * 1e-6;
            std::vector<Vec3f> origins;
            for (const auto& p : vol.probes)
                if (p.valid) origins.push_back(Vec3f(vol.position(p)));
            const Tracer tracer(scene);
            const double base = replay_mrays(tracer, incoherent_rays(origins, std::max<std::uint64_t>(st.rays_traced, 1000000)), 4096);
            const double limit = replay_mrays(replay_tracer, log, burst);
            mrays.push_back(ours);
            probes_s.push_back(double(st.placement.valid) / st.seconds_trace);
            raw.push_back(base);
            ratio.push_back(ours / base);
            replay.push_back(limit);
            replay_ratio.push_back(ours / limit);
            if (both) {
                BakeOptions so = opt;
                so.integrator = BakeIntegrator::scalar;
                BakeStats ss;
                (void)bake(scene, so, ss);
                const double theirs = double(ss.rays_traced) / ss.seconds_trace * 1e-6;
                scalar_mrays.push_back(theirs);
                scalar_ratio.push_back(theirs / base);
                speedup.push_back(ours / theirs);
            }
        }

        // Where the tracing's time goes: more bakes' tracing (each placed first, unprofiled) under
        // the sampling profiler, until it holds enough samples for whole percents.
        bench::ProfileSplit split;
        {
            bench::SamplingProfiler profiler;
            for (int k = 0; k < 20 && split.samples < 2000; ++k) {
                BakeStats st;
                TiledBake tiled(scene, opt, st);
                if (!profiler.resume()) break;
                tiled.trace_shard(ShardSpec{}, st);
                profiler.stop();
                split = profiler.split();
            }
        }

        std::printf("replay ratio %.2f (%.2f-%.2f): the baker %.2f Mrays/s against Embree alone on the baker's own rays %.2f Mrays/s "
                    "(medians of %d runs, %s)\n",
                    median(replay_ratio), *std::min_element(replay_ratio.begin(), replay_ratio.end()),
                    *std::max_element(replay_ratio.begin(), replay_ratio.end()), median(mrays), median(replay), runs,
                    opt.integrator == BakeIntegrator::scalar ? "scalar estimator" : "wavefront");
        if (split.samples)
            std::printf("profile of the tracing (%llu samples): Embree %.0f%%, tprobe %.0f%%, C and maths libraries %.0f%%, other %.0f%%\n",
                        (unsigned long long)split.samples, 100 * split.embree, 100 * split.tprobe, 100 * split.libc, 100 * split.other);
        else
            std::printf("profile of the tracing: no sampling profiler on this platform\n");
        std::printf("scene %s: %llu valid probes, %u rays/probe, %u bounces, %llu rays per bake\n", argv[1], (unsigned long long)nprobes,
                    opt.rays, opt.bounces, (unsigned long long)nrays);
        std::printf("median of %d runs: baker %.2f Mrays/s, %.0f probes/s, %.3f M paths/s; raw Embree loop %.2f Mrays/s; ratio %.2f (%s)\n",
                    runs, median(mrays), median(probes_s), median(probes_s) * opt.rays * 1e-6, median(raw), median(ratio),
                    opt.integrator == BakeIntegrator::scalar ? "scalar estimator" : "wavefront");
        if (both)
            std::printf("scalar estimator in the same runs: %.2f Mrays/s; ratio %.2f; wavefront / scalar %.2f (range %.2f-%.2f)\n",
                        median(scalar_mrays), median(scalar_ratio), median(speedup), *std::min_element(speedup.begin(), speedup.end()),
                        *std::max_element(speedup.begin(), speedup.end()));
        std::printf("Embree alone on %zu of the baker's own rays (%.0f%% shadow rays): %.2f Mrays/s; the baker reaches %.2f of it\n",
                    log.size(), 100.0 * double(occl) / double(std::max<size_t>(1, log.size())), median(replay), median(replay_ratio));
        std::printf("baking memory: %llu bytes per candidate probe beyond the scene\n", (unsigned long long)rss_per_probe);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_bake: %s\n", e.what());
        return 1;
    }
}
