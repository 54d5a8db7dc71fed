#include "tprobe/bake.hpp"

#include "tprobe/accumulator.hpp"
#include "tprobe/error.hpp"
#include "tprobe/checkpoint.hpp"
#include "tprobe/integrator.hpp"
#include "tprobe/memory.hpp"
#include "tprobe/sampling.hpp"
#include "tprobe/tracer.hpp"
#include "tprobe/version.hpp"

#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace tprobe {

namespace {

constexpr float kUniformPdf = float(1.0 / (4 * kPi));

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void store(ProbeRecord& p, const ProbeAccumulator::Result& r) {
    p.t = r.t.cast<float>();
    p.sh = r.sh.cast<float>();
    p.zh3_zonal = Vec3f(zh3_from_l2(r.sh).zonal);
    p.var_luma = float(r.luma_variance_of_mean);
    p.var_t_only = float(r.t_only_variance_of_mean);
    p.samples = std::uint32_t(r.samples);
    p.rejected = std::uint32_t(r.rejected);
}

} // namespace

BakeOptions resolve_options(const Scene& scene, BakeOptions opt) {
    if (opt.rays == 0) opt.rays = scene.bake.rays;
    if (opt.bounces == ~0u) opt.bounces = scene.bake.bounces;
    if (opt.seed == ~0ull) opt.seed = scene.bake.seed;
    if (opt.spacing <= 0) opt.spacing = choose_spacing(scene);
    return opt;
}

ProbeVolume bake(const Scene& scene, const BakeOptions& requested, BakeStats& stats) {
    const BakeOptions opt = resolve_options(scene, requested); // idempotent: callers may resolve first
    if (opt.rays == 0) throw Error("bake: rays per probe must be at least 1");
    if (!(opt.spacing > 0)) throw Error("bake: probe spacing must be positive");
    const auto t0 = std::chrono::steady_clock::now();
    Tracer tracer(scene);
    Integrator integ(scene, tracer, opt.bounces);
    // OpenVDB's type registry (about 2 MB) is process state that placement would otherwise create
    // inside the measurement; OpenVDB's convention is one initialize() up front anyway.
    openvdb::initialize();
    stats.rss_scene = current_rss_bytes();
    ProbeVolume vol;
    vol.spacing = opt.spacing;
    vol.probes = place_probes(scene, tracer, opt.spacing, opt.seed, opt.max_probes, stats.placement);
    // Placement's temporary OpenVDB grids are freed; hand their pages back so RSS tracks probes.
    release_free_memory();
    compute_visibility(vol, tracer);
    stats.seconds_placement = seconds_since(t0);

    const auto t1 = std::chrono::steady_clock::now();
    std::atomic<std::uint64_t> done{0}, rejected{0}, rays{0};
    const std::uint64_t total = vol.probes.size();
    // Per-probe completion flags: what a checkpoint saves and a resume skips. A worker publishes a
    // probe's record with a release store, the checkpoint writer reads flags with acquire.
    std::vector<std::atomic<std::uint8_t>> finished_flag(vol.probes.size());
    for (auto& f : finished_flag) f.store(0, std::memory_order_relaxed);
    char keybuf[256];
    std::snprintf(keybuf, sizeof keybuf, "scene %016llx, rays %u, bounces %u, seed %llu, spacing %.17g, target %.17g, probes %zu",
                  (unsigned long long)scene.hash, opt.rays, opt.bounces, (unsigned long long)opt.seed, opt.spacing, opt.target_error,
                  vol.probes.size());
    const std::string ckpt_key = keybuf;
    if (opt.resume && !opt.checkpoint_dir.empty()) {
        std::vector<std::uint8_t> restored;
        stats.resumed_probes = read_checkpoint(opt.checkpoint_dir, ckpt_key, vol, restored);
        for (size_t i = 0; i < restored.size() && stats.resumed_probes; ++i)
            if (restored[i]) finished_flag[i].store(1, std::memory_order_relaxed), ++done;
    }
    std::mutex ckpt_mu; // one checkpoint writer at a time (periodic and final)
    auto save_checkpoint = [&] {
        if (opt.checkpoint_dir.empty()) return;
        std::lock_guard<std::mutex> lock(ckpt_mu);
        std::vector<std::uint8_t> flags(finished_flag.size());
        for (size_t i = 0; i < flags.size(); ++i) flags[i] = finished_flag[i].load(std::memory_order_acquire);
        write_checkpoint(opt.checkpoint_dir, ckpt_key, vol, flags);
    };
    // A failed periodic checkpoint stops the bake: the disk that refused it would refuse the
    // volume too, and the previous checkpoint on it is still whole, ready for --resume.
    std::atomic<bool> checkpoint_failed{false};
    auto cancelled = [&] {
        return checkpoint_failed.load(std::memory_order_relaxed) || (opt.cancel && opt.cancel->load(std::memory_order_relaxed));
    };
    // Progress reporting from a side thread, so workers never block on output.
    std::mutex mu;
    std::condition_variable cv;
    bool finished = false;
    std::thread reporter;
    std::string reporter_error; // a failed periodic checkpoint: the workers stop, then it is thrown
    if (opt.progress || !opt.checkpoint_dir.empty()) {
        // Wakes every 250 ms for progress, or at the checkpoint interval if that is shorter.
        const auto tick = std::chrono::milliseconds(
            std::max<long long>(1, std::min<long long>(250, opt.checkpoint_dir.empty() ? 250 : (long long)(opt.checkpoint_seconds * 1000))));
        reporter = std::thread([&, tick] {
            auto last = std::chrono::steady_clock::now();
            std::unique_lock<std::mutex> lock(mu);
            while (!cv.wait_for(lock, tick, [&] { return finished; })) {
                if (opt.progress) opt.progress(done.load(), total, rays.load());
                if (!opt.checkpoint_dir.empty() && seconds_since(last) >= opt.checkpoint_seconds && reporter_error.empty()) {
                    lock.unlock();
                    try {
                        save_checkpoint();
                    } catch (const std::exception& e) {
                        reporter_error = e.what();
                        checkpoint_failed.store(true);
                    }
                    last = std::chrono::steady_clock::now();
                    lock.lock();
                }
            }
        });
    }
    // Leaf-block ranges: probes are sorted by 8^3 block, so a grain of 64 keeps blocks together.
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vol.probes.size(), 16), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<DirectLight> direct;
        std::vector<LightSample> lights;
        std::vector<ProbeAccumulator::Term> terms;
        const std::uint64_t rays_before = Tracer::thread_ray_count();
        for (size_t n = r.begin(); n != r.end(); ++n) {
            ProbeRecord& p = vol.probes[n];
            if (finished_flag[n].load(std::memory_order_relaxed)) continue; // restored from a checkpoint
            if (cancelled()) break;
            if (!p.valid) {
                finished_flag[n].store(1, std::memory_order_release);
                ++done;
                continue;
            }
            const std::uint64_t key = hash_combine(opt.seed, probe_key(p.i, p.j, p.k));
            const Vec3f pos(vol.position(p));
            ProbeAccumulator acc;
            // One batch of `count` stratified directions (spherical Fibonacci under a random
            // rotation drawn for this batch); sample s's random stream is (key, 2 + s) whichever
            // batch it falls in, so results do not depend on threads.
            auto run_batch = [&](std::uint32_t first_sample, std::uint32_t count, std::uint32_t batch) {
                Rng rot_rng(key, 1 + (std::uint64_t(batch) << 40));
                const Rotation R = random_rotation(rot_rng);
                // Each sample's probe-level environment sample is drawn first from its stream, one
                // sample ahead, so the table lookups overlap the previous sample's path.
                // Two slots used in turn (this sample's and the next's): swapping an index instead
                // of copying the structs, whose field-by-field stores and whole-struct reloads
                // stalled store-to-load forwarding.
                const EnvironmentLight& env = integ.environment();
                struct Slot {
                    Rng rng{0};
                    EnvironmentLight::Pick env_pick, vertex_pick;
                } slots[2];
                auto prepare = [&](Slot& sl, std::uint32_t sample) {
                    sl.rng = Rng(key, 2 + std::uint64_t(sample));
                    integ.pick_environment(sl.rng, sl.env_pick);
                    integ.pick_environment_nee(sl.rng, sl.vertex_pick);
                };
                prepare(slots[0], first_sample);
                for (std::uint32_t k = 0; k < count; ++k) {
                    const std::uint32_t s = first_sample + k;
                    Slot& cur = slots[k & 1];
                    Rng& rng = cur.rng;
                    EnvironmentLight::Pick &env_pick = cur.env_pick, &vertex_pick = cur.vertex_pick;
                    env.resolve(env_pick);
                    env.resolve(vertex_pick);
                    if (k + 1 < count) prepare(slots[(k + 1) & 1], s + 1);
                    const Vec3f d = R.apply(spherical_fibonacci<float>(k, count)); // a rotation keeps it unit
                    // The probe ray's own first-vertex emission and the light samples share the
                    // directions they can both produce: power-heuristic MIS with the uniform density.
                    // A path escaping to a map leaves its lookup pending until after the light
                    // samples' shadow rays, which hide the texel's cache miss.
                    FirstHit first;
                    EscapeLookup escape;
                    Vec3f L = integ.radiance(pos, d, rng, 0.0f, &first, &vertex_pick, &escape);
                    lights.clear();
                    integ.light_samples(pos, env_pick, rng, lights);
                    direct.clear();
                    integ.direct_lights(pos, rng, direct);
                    if (escape.pending) L = L + integ.finish_escape(escape, &first);
                    terms.clear();
                    terms.emplace_back(L + first.emitted * power_heuristic(kUniformPdf, first.light_pdf), d, 4 * kPi);
                    for (const LightSample& ls : lights)
                        terms.emplace_back(ls.Le, ls.wi, double(power_heuristic(ls.pdf, kUniformPdf)) / double(ls.pdf));
                    for (const DirectLight& dl : direct) terms.emplace_back(dl.E, dl.dir, 1.0);
                    acc.add_sample(terms.data(), terms.size());
                }
            };
            if (!(opt.target_error > 0)) {
                run_batch(0, opt.rays, 0);
            } else {
                // Variance-driven: a first batch, then doubling batches while the probe's relative
                // standard error of Y is above the target and the cap allows.
                std::uint32_t taken = std::min(opt.rays, std::max(16u, opt.rays / 16));
                run_batch(0, taken, 0);
                for (std::uint32_t batch = 1; taken < opt.rays; ++batch) {
                    const auto now = acc.finish();
                    if (!(now.t.Y > 0) || std::sqrt(now.luma_variance_of_mean) <= opt.target_error * now.t.Y) break;
                    const std::uint32_t more = std::min(taken, opt.rays - taken);
                    run_batch(taken, more, batch);
                    taken += more;
                }
            }
            const auto res = acc.finish();
            store(p, res);
            finished_flag[n].store(1, std::memory_order_release);
            rejected += res.rejected;
            ++done;
        }
        rays += Tracer::thread_ray_count() - rays_before;
    });
    {
        std::lock_guard<std::mutex> lock(mu);
        finished = true;
    }
    cv.notify_all();
    if (reporter.joinable()) reporter.join();
    if (!reporter_error.empty() && done.load() < total)
        throw Error(reporter_error + "; the bake stopped after " + std::to_string(done.load()) + " of " + std::to_string(total) +
                    " probes; an earlier checkpoint in " + opt.checkpoint_dir +
                    ", if one was saved, is unchanged: remove the cause and run the same command with --resume");
    if (!reporter_error.empty()) // every probe finished anyway: the checkpoint is no longer needed
        stats.warnings.push_back("a checkpoint could not be saved (" + reporter_error + "), but every probe finished");
    if (done.load() < total) { // only a cancel leaves probes unfinished
        save_checkpoint();
        throw Interrupted(opt.checkpoint_dir.empty()
                              ? "bake interrupted after " + std::to_string(done.load()) + " of " + std::to_string(total) +
                                    " probes; nothing was saved (bake with --checkpoint DIR to be able to resume)"
                              : "bake interrupted: " + std::to_string(done.load()) + " of " + std::to_string(total) + " probes saved in " +
                                    checkpoint_path(opt.checkpoint_dir) + "; run the same command with --resume to continue");
    }
    stats.seconds_trace = seconds_since(t1);
    stats.rss_baked = current_rss_bytes();
    std::vector<double> rel;
    double worst_spread = 0;
    stats.probe_samples = 0;
    for (const ProbeRecord& p : vol.probes) {
        if (!p.valid) continue;
        stats.probe_samples += p.samples;
        if (!(p.t.Y > 0)) continue;
        const double r = std::sqrt(std::max(0.0f, p.var_luma)) / p.t.Y;
        rel.push_back(r);
        worst_spread = std::max(worst_spread, r * std::sqrt(double(p.samples)));
    }
    if (!rel.empty()) {
        std::sort(rel.begin(), rel.end());
        stats.rel_err_p50 = rel[rel.size() / 2];
        stats.rel_err_p90 = rel[std::min(rel.size() - 1, rel.size() * 9 / 10)];
        stats.rel_err_max = rel.back();
        if (stats.rel_err_max > 0) stats.uniform_equivalent_rays = std::pow(worst_spread / stats.rel_err_max, 2);
    }
    stats.rays_traced = rays.load();
    stats.rejected_samples = rejected.load();

    char buf[64];
    auto& m = vol.meta;
    m["tprobe_format_version"] = std::to_string(kVolumeFormatVersion);
    m["tprobe_version"] = tool_version();
    m["units"] = "lengths: scene units; radiance: W m^-2 sr^-1; irradiance, T-vector (v, Y, Co, Cg): W m^-2";
    m["decode"] = "ahd";
    m["color"] = "YCoCg-R lifting: Y = R/4 + G/2 + B/4, Co = R - B, Cg = G - (R + B)/2";
    m["sh_basis"] = "real SH, no Condon-Shortley phase, i = l*l + l + m; Y1 = c y, Y2 = c z, Y3 = c x (docs/tvector.md)";
    std::snprintf(buf, sizeof buf, "%016llx", (unsigned long long)scene.hash);
    m["scene_hash"] = buf;
    m["scene_file"] = scene.path;
    m["bake_rays"] = std::to_string(opt.rays);
    m["bake_bounces"] = std::to_string(opt.bounces);
    m["bake_seed"] = std::to_string(opt.seed);
    if (opt.target_error > 0) m["bake_target_error"] = std::to_string(opt.target_error);
    std::snprintf(buf, sizeof buf, "%.17g", opt.spacing);
    m["probe_spacing"] = buf;
    m["probes_candidate"] = std::to_string(stats.placement.candidates);
    m["probes_valid"] = std::to_string(stats.placement.valid);
    m["probes_invalid"] = std::to_string(stats.placement.invalid);
    m["probes_relocated"] = std::to_string(stats.placement.relocated);
    return vol;
}

} // namespace tprobe
