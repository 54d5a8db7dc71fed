#include "tprobe/bake.hpp"

#include "bake/checkpoint.hpp"
#include "bake/memory.hpp"
#include "bake/probe_estimator.hpp"
#include "bake/probe_grid.hpp"
#include "bake/sky.hpp"
#include "tprobe/core/accumulator.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/error.hpp"
#include "tprobe/version.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>

namespace tprobe {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A probe's layers into its slot of the pool (sized before tracing: no reallocation meanwhile).
void store_layers(ProbeLayer* pool, const ProbeRecord& p, const ProbeAccumulator::Result* layers, std::size_t count) {
    for (std::size_t g = 0; g < count; ++g) {
        const ProbeAccumulator::Result& r = layers[g];
        ProbeLayer& l = pool[std::size_t(p.layer_slot) * count + g];
        l.t = r.t.cast<float>();
        l.sh = r.sh.cast<float>();
        l.var_luma = float(r.luma_variance_of_mean);
        l.delta = r.delta_t.cast<float>();
        l.delta_emitters = r.emitter_t.cast<float>();
    }
}

void store(ProbeRecord& p, const ProbeAccumulator::Result& r) {
    p.t = r.t.cast<float>();
    p.sh = r.sh.cast<float>();
    p.zh3_zonal = Vec3f(zh3_from_l2(r.sh).zonal);
    p.delta = r.delta_t.cast<float>();
    p.var_luma = float(r.luma_variance_of_mean);
    p.var_t_only = float(r.t_only_variance_of_mean);
    p.var_v = float(r.v_variance_of_mean);
    p.samples = std::uint32_t(r.samples);
    p.rejected = std::uint32_t(r.rejected);
    p.emitters_sampled = r.emitters_sampled;
    p.delta_emitters = r.emitter_t.cast<float>();
}

// Traces probes index_of(0 .. count-1) of vol for which skip(n) is false, on all threads, with
// the estimator opt.integrator names; done(n) is called once each (from the worker that traced
// it) after its result is stored. False when cancelled() stopped it first (checked before each
// group of probes is traced).
template <typename IndexOf, typename Skip, typename Done, typename Cancelled>
bool trace_probes(const Integrator& integ, const BakeOptions& opt, const ProbeVolume& vol, ProbeRecord* records, ProbeLayer* layer_pool,
                  std::uint64_t count, IndexOf index_of, Skip skip, Done done, Cancelled cancelled, std::atomic<std::uint64_t>& rays,
                  std::atomic<std::uint64_t>& rejected) {
    std::atomic<bool> stopped{false};
    const std::size_t group = opt.integrator == BakeIntegrator::scalar ? 1 : GroupEstimator::group_size(opt);
    tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, count, 16), [&](const tbb::blocked_range<std::uint64_t>& r) {
        ProbeEstimator scalar(integ, opt);
        GroupEstimator wave(integ, opt);
        std::vector<std::size_t> members;
        std::vector<Vec3f> pos;
        std::vector<std::uint64_t> keys;
        std::vector<ProbeAccumulator::Result> res, layer_res;
        const std::size_t layer_count = layer_groups(integ, opt);
        const std::uint64_t rays_before = Tracer::thread_ray_count();
        std::uint64_t k = r.begin();
        while (k != r.end()) {
            // A group: the next `group` probes to trace; skipped and invalid ones are passed by.
            members.clear(), pos.clear(), keys.clear();
            for (; k != r.end() && members.size() < group; ++k) {
                const std::size_t n = index_of(k);
                if (skip(n)) continue;
                const ProbeRecord& p = records[n];
                if (!p.valid) {
                    done(n);
                    continue;
                }
                members.push_back(n);
                pos.push_back(Vec3f(vol.position(p)));
                keys.push_back(hash_combine(opt.seed, probe_key(p)));
            }
            if (!members.empty() && cancelled()) {
                stopped.store(true);
                break;
            }
            res.resize(members.size());
            const ProbeAccumulator::Result* layers = nullptr; // members x layer_count, with layers
            if (opt.integrator == BakeIntegrator::scalar) {
                layer_res.clear();
                for (std::size_t m = 0; m < members.size(); ++m) {
                    res[m] = scalar.estimate(pos[m], keys[m]);
                    layer_res.insert(layer_res.end(), scalar.layers().begin(), scalar.layers().end());
                }
                layers = layer_res.data();
            } else if (!members.empty()) {
                wave.estimate(pos.data(), keys.data(), members.size(), res.data());
                layers = wave.layers();
            }
            for (std::size_t m = 0; m < members.size(); ++m) {
                store(records[members[m]], res[m]);
                if (layer_count) store_layers(layer_pool, records[members[m]], layers + m * layer_count, layer_count);
                rejected += res[m].rejected;
                done(members[m]);
            }
        }
        rays += Tracer::thread_ray_count() - rays_before;
    });
    return !stopped.load();
}

// What a checkpoint is valid for: the scene and every setting that changes a probe's result.
std::string checkpoint_key(const Scene& scene, const BakeOptions& opt, size_t probes, const std::vector<std::string>& layers) {
    char keybuf[320];
    std::snprintf(keybuf, sizeof keybuf,
                  "scene %016llx, rays %u, bounces %u, seed %llu, spacing %.17g, levels %d, ratio %d, target %.17g, probes %zu",
                  (unsigned long long)scene.hash, opt.rays, opt.bounces, (unsigned long long)opt.seed, opt.spacing, scene.probes.levels,
                  scene.probes.level_ratio, opt.target_error, probes);
    std::string key = keybuf;
    if (opt.guiding > 0) { // absent when off, so unguided checkpoints keep their key
        std::snprintf(keybuf, sizeof keybuf, ", guiding %.17g", opt.guiding);
        key += keybuf;
    }
    if (!layers.empty()) { // likewise absent without layers; with them, their groups in order
        key += ", layers ";
        for (std::size_t g = 0; g < layers.size(); ++g)
            key += (g ? "," : "") + layers[g];
    }
    return key;
}

// Progress and periodic checkpoints from a side thread, so workers never block on output: wakes
// every 250 ms (or at the checkpoint interval if shorter), calls opt.progress and saves a
// checkpoint every opt.checkpoint_seconds. A checkpoint that cannot be written sets failed():
// the workers stop, and the bake reports error() once they have.
class BakeReporter {
  public:
    BakeReporter(const BakeOptions& opt, const std::atomic<std::uint64_t>& done, std::uint64_t total,
                 const std::atomic<std::uint64_t>& rays, std::function<void()> save_checkpoint)
        : opt_(opt), done_(done), total_(total), rays_(rays), save_(std::move(save_checkpoint)) {
        if (!opt.progress && opt.checkpoint_dir.empty()) return;
        const auto tick = std::chrono::milliseconds(std::max<long long>(
            1, std::min<long long>(250, opt.checkpoint_dir.empty() ? 250 : (long long)(opt.checkpoint_seconds * 1000))));
        thread_ = std::thread([this, tick] { run(tick); });
    }
    BakeReporter(const BakeReporter&) = delete;
    BakeReporter& operator=(const BakeReporter&) = delete;
    ~BakeReporter() { stop(); }
    void stop() {
        {
            std::lock_guard<std::mutex> lock(mu_);
            finished_ = true;
        }
        cv_.notify_all();
        if (thread_.joinable()) thread_.join();
    }
    bool failed() const { return failed_.load(std::memory_order_relaxed); }
    const std::string& error() const { return error_; } // read after stop()

  private:
    void run(std::chrono::milliseconds tick) {
        auto last = std::chrono::steady_clock::now();
        std::unique_lock<std::mutex> lock(mu_);
        while (!cv_.wait_for(lock, tick, [&] { return finished_; })) {
            if (opt_.progress) opt_.progress(done_.load(), total_, rays_.load());
            if (!opt_.checkpoint_dir.empty() && seconds_since(last) >= opt_.checkpoint_seconds && error_.empty()) {
                lock.unlock();
                try {
                    save_();
                } catch (const std::exception& e) {
                    error_ = e.what();
                    failed_.store(true);
                }
                last = std::chrono::steady_clock::now();
                lock.lock();
            }
        }
    }
    const BakeOptions& opt_;
    const std::atomic<std::uint64_t>& done_;
    const std::uint64_t total_;
    const std::atomic<std::uint64_t>& rays_;
    std::function<void()> save_;
    std::mutex mu_;
    std::condition_variable cv_;
    bool finished_ = false;
    std::atomic<bool> failed_{false};
    std::string error_;
    std::thread thread_;
};

// The error distribution of the valid probes and the uniform budget that would match its worst.
void summarise_errors(const ProbeVolume& vol, BakeStats& stats) {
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
}

// The volume's metadata: versions, units, conventions, scene and bake settings.
void write_metadata(ProbeVolume& vol, const Scene& scene, const BakeOptions& opt, const BakeStats& stats) {
    char buf[64];
    auto& m = vol.meta;
    m["tprobe_format_version"] = std::to_string(kVolumeFormatVersion);
    m["tprobe_version"] = tool_version();
    m["units"] = "lengths: scene units; radiance: W m^-2 sr^-1; irradiance, T-vector (v, Y, Co, Cg): W m^-2";
    m["decode"] = decode_name(kDefaultDecode);
    m["color"] = "YCoCg-R lifting: Y = R/4 + G/2 + B/4, Co = R - B, Cg = G - (R + B)/2";
    m["sh_basis"] = "real SH, no Condon-Shortley phase, i = l*l + l + m; Y1 = c y, Y2 = c z, Y3 = c x (docs/tvector.md)";
    std::snprintf(buf, sizeof buf, "%016llx", (unsigned long long)scene.hash);
    m["scene_hash"] = buf;
    m["scene_file"] = scene.path;
    m["bake_rays"] = std::to_string(opt.rays);
    m["bake_bounces"] = std::to_string(opt.bounces);
    m["bake_seed"] = std::to_string(opt.seed);
    if (opt.target_error > 0) m["bake_target_error"] = std::to_string(opt.target_error);
    if (opt.guiding > 0) {
        std::snprintf(buf, sizeof buf, "%g", opt.guiding);
        m["bake_guiding"] = buf;
    }
    std::snprintf(buf, sizeof buf, "%.17g", opt.spacing);
    m["probe_spacing"] = buf;
    m["probes_candidate"] = std::to_string(stats.placement.candidates);
    m["probes_valid"] = std::to_string(stats.placement.valid);
    m["probes_invalid"] = std::to_string(stats.placement.invalid);
    m["probes_relocated"] = std::to_string(stats.placement.relocated);
    std::string per_level;
    for (size_t l = 0; l < stats.placement.level_candidates.size(); ++l)
        per_level += (l ? " " : "") + std::to_string(stats.placement.level_candidates[l]);
    m["probes_per_level"] = per_level;
    std::snprintf(buf, sizeof buf, "%g", scene.probes.refine);
    m["probe_refine"] = buf;
    m["probes_refined"] = std::to_string(stats.placement.refined);
}
// Lighting-driven refinement (probe_grid.hpp, refinement_probes), coarsest level first, so that a
// refined cell's new probes can be refined again. The first pass's probes are all traced and saved
// as a checkpoint beforehand: a bake cancelled here resumes from that and refines again, with the
// same result (refinement depends only on traced probes).
// Lighting-driven refinement (probe_grid.hpp, refinement_probes), one level at a time, coarsest
// first, so that a refined cell's new probes can be refined again. The steps are apart so that a
// driver can trace the new probes elsewhere (tprobe-mpi); refinement depends only on traced probes,
// so the result is the same wherever they are traced.
std::vector<ProbeRecord> refinement_candidates(const Scene& scene, const Tracer& tracer, const BakeOptions& opt, const ProbeVolume& vol,
                                               int level) {
    if (!(scene.probes.refine > 0) || vol.levels < 2 || level < 1 || level >= vol.levels) return {};
    std::vector<ProbeRecord> add = refinement_probes(scene, tracer, vol, level, scene.probes.refine, opt.seed);
    if (vol.probes.size() + add.size() > opt.max_probes)
        throw Error(scene.path + ": probes.refine: refining level " + std::to_string(level) + " would bring the volume to " +
                    std::to_string(vol.probes.size() + add.size()) + " probes, over the limit of " + std::to_string(opt.max_probes) +
                    "; raise probes.refine or the spacing");
    return add;
}

// Traces the valid probes of [probes, probes + count) (positions from placement); false when
// opt.cancel stopped it first.
bool estimate_probes(const Integrator& integ, const BakeOptions& opt, ProbeVolume& vol, ProbeRecord* probes, std::size_t count,
                     std::atomic<std::uint64_t>& rays, std::atomic<std::uint64_t>& rejected) {
    vol.add_layer_slots(probes, count); // the new probes' layers, in the volume they join
    return trace_probes(
        integ, opt, vol, probes, vol.layer_pool.data(), count, [](std::uint64_t k) { return std::size_t(k); },
        [](std::size_t) { return false; }, [](std::size_t) {}, [&] { return opt.cancel && opt.cancel->load(std::memory_order_relaxed); },
        rays, rejected);
}

void add_refined(int level, std::vector<ProbeRecord>& add, ProbeVolume& vol, BakeStats& stats) {
    PlacementStats& ps = stats.placement;
    const size_t finer = size_t(level - 1);
    ps.refined += add.size();
    ps.level_candidates[finer] += add.size();
    for (const ProbeRecord& p : add) {
        ps.candidates += 1, ps.valid += p.valid, ps.invalid += !p.valid, ps.relocated += p.relocated;
        ps.level_valid[finer] += p.valid;
    }
    vol.probes.insert(vol.probes.end(), add.begin(), add.end());
    vol.sort();
}

// Every level here. The first pass's probes are all traced and saved as a checkpoint beforehand: a
// bake cancelled here resumes from that and refines again, with the same result.
void refine_by_lighting(const Scene& scene, const Tracer& tracer, const Integrator& integ, const BakeOptions& opt, ProbeVolume& vol,
                        BakeStats& stats, const std::function<void()>& save_checkpoint, std::atomic<std::uint64_t>& rays,
                        std::atomic<std::uint64_t>& rejected) {
    bool saved = false;
    for (int level = vol.levels - 1; level >= 1; --level) {
        std::vector<ProbeRecord> add = refinement_candidates(scene, tracer, opt, vol, level);
        if (add.empty()) continue;
        if (!saved && !opt.checkpoint_dir.empty()) save_checkpoint(), saved = true;
        if (!estimate_probes(integ, opt, vol, add.data(), add.size(), rays, rejected))
            throw Interrupted(opt.checkpoint_dir.empty()
                                  ? "bake interrupted while refining; nothing was saved (bake with --checkpoint DIR to be able to resume)"
                                  : "bake interrupted while refining: every probe before refinement is saved in " +
                                        checkpoint_path(opt.checkpoint_dir) + "; run the same command with --resume to continue");
        add_refined(level, add, vol, stats);
    }
}

} // namespace

BakeOptions resolve_options(const Scene& scene, BakeOptions opt) {
    if (opt.rays == 0) opt.rays = scene.bake.rays;
    if (opt.bounces == ~0u) opt.bounces = scene.bake.bounces;
    if (opt.seed == ~0ull) opt.seed = scene.bake.seed;
    if (opt.spacing <= 0) opt.spacing = choose_spacing(scene);
    if (opt.guiding < 0) opt.guiding = scene.bake.guiding;
    if (!(opt.guiding >= 0 && opt.guiding <= kMaxGuiding))
        throw Error("bake guiding: " + std::to_string(opt.guiding) + " is not a share of rays: expected a number from 0 (off) to 0.9");
    return opt;
}

// --- TiledBake -----------------------------------------------------------------------------------
// Pass 1 traces every placed probe: its estimate and its visibility against the placed neighbours
// (compute_visibility for one probe). finish() refines, which adds probes, and recomputes the
// visibility of the new probes and of their neighbours only: every other probe's neighbourhood is
// unchanged, so its visibility is what a bake computing everything after refinement would get.

struct TiledBake::Impl {
    const Scene& scene;
    BakeOptions opt;
    Tracer tracer;
    Integrator integ;
    ProbeVolume vol;
    std::string key;
    // Per-probe completion flags: what checkpoints and partials save and a resume skips. A worker
    // publishes a probe's record with a release store, writers of files read them with acquire.
    std::vector<std::atomic<std::uint8_t>> finished;
    std::atomic<std::uint64_t> done{0}, rays{0}, rejected{0};
    std::mutex ckpt_mu;       // one checkpoint writer at a time (periodic and final)
    std::size_t pass_one = 0; // probes placed before refinement

    Impl(const Scene& s, const BakeOptions& o) : scene(s), opt(o), tracer(s), integ(s, tracer, o.bounces) {}

    std::uint64_t tile_count() const { return (vol.probes.size() + opt.tile_probes - 1) / opt.tile_probes; }
    std::size_t tile_begin(std::uint64_t t) const { return std::size_t(std::min<std::uint64_t>(t * opt.tile_probes, vol.probes.size())); }
    std::size_t tile_end(std::uint64_t t) const { return tile_begin(t + 1); }
    bool in_shard(std::size_t n, ShardSpec s) const { return (n / opt.tile_probes) % s.count == s.index; }
    // The k-th probe of a shard (its tiles one after another).
    std::size_t shard_probe(std::uint64_t k, ShardSpec s) const {
        const std::uint64_t tile = s.index + std::uint64_t(s.count) * (k / opt.tile_probes);
        return std::size_t(tile * opt.tile_probes + k % opt.tile_probes);
    }
    std::uint64_t shard_size(ShardSpec s) const {
        const std::uint64_t tiles = tile_count(), full = tiles / s.count + (s.index < tiles % s.count ? 1 : 0);
        if (full == 0) return 0;
        // Every tile of the shard is whole except possibly the volume's last.
        const std::uint64_t last = s.index + std::uint64_t(s.count) * (full - 1);
        return (full - 1) * opt.tile_probes + (tile_end(last) - tile_begin(last));
    }

    // Traces probes index_of(0 .. count-1) that are not finished, on all threads; false when
    // cancelled() stopped it first.
    template <typename IndexOf, typename Cancelled> bool trace(std::uint64_t count, IndexOf index_of, Cancelled cancelled) {
        return trace_probes(
            integ, opt, vol, vol.probes.data(), vol.layer_pool.data(), count, index_of,
            [&](std::size_t n) { return finished[n].load(std::memory_order_relaxed) != 0; }, // restored
            [&](std::size_t n) {
                if (vol.probes[n].valid) compute_visibility(vol, tracer, n);
                finished[n].store(1, std::memory_order_release);
                ++done;
            },
            cancelled, rays, rejected);
    }

    void save_checkpoint() {
        if (opt.checkpoint_dir.empty()) return;
        std::lock_guard<std::mutex> lock(ckpt_mu);
        write_checkpoint(opt.checkpoint_dir, key, vol, [&](std::size_t i) { return finished[i].load(std::memory_order_acquire) != 0; });
    }
};

TiledBake::TiledBake(const Scene& scene, const BakeOptions& opt, BakeStats& stats) : impl_(std::make_unique<Impl>(scene, opt)) {
    if (opt.rays == 0) throw Error("bake: rays per probe must be at least 1");
    if (!(opt.spacing > 0)) throw Error("bake: probe spacing must be positive");
    if (opt.tile_probes == 0) throw Error("bake: probes per tile must be at least 1");
    const auto t0 = std::chrono::steady_clock::now();
    Impl& b = *impl_;
    // OpenVDB's type registry (about 2 MB) is process state that placement would otherwise create
    // inside the measurement; OpenVDB's convention is one initialize() up front anyway.
    openvdb::initialize();
    stats.rss_scene = current_rss_bytes();
    b.vol.spacing = opt.spacing;
    b.vol.level_ratio = scene.probes.level_ratio;
    b.vol.probes = place_probes(scene, b.tracer, opt.spacing, opt.seed, opt.max_probes, stats.placement);
    b.vol.levels = stats.placement.levels;
    b.vol.sort();
    if (opt.layers) {
        b.vol.layer_names = scene.light_groups.empty() ? std::vector<std::string>{"default"} : scene.light_groups;
        b.vol.add_layer_slots(b.vol.probes.data(), b.vol.probes.size());
    }
    // Placement's temporary OpenVDB grids are freed; hand their pages back so RSS tracks probes.
    release_free_memory();
    stats.seconds_placement = seconds_since(t0);
    b.finished = std::vector<std::atomic<std::uint8_t>>(b.vol.probes.size());
    for (auto& f : b.finished)
        f.store(0, std::memory_order_relaxed);
    b.key = checkpoint_key(scene, opt, b.vol.probes.size(), b.vol.layer_names);
    b.pass_one = b.vol.probes.size();
}

TiledBake::~TiledBake() = default;

const BakeOptions& TiledBake::options() const {
    return impl_->opt;
}
std::uint64_t TiledBake::probe_count() const {
    return impl_->vol.probes.size();
}
std::uint64_t TiledBake::tile_count() const {
    return impl_->tile_count();
}
const std::string& TiledBake::key() const {
    return impl_->key;
}

bool TiledBake::tile_done(std::uint64_t tile) const {
    for (std::size_t n = impl_->tile_begin(tile); n < impl_->tile_end(tile); ++n)
        if (!impl_->finished[n].load(std::memory_order_acquire)) return false;
    return true;
}

std::uint64_t TiledBake::rays_traced() const {
    return impl_->rays.load();
}

std::string TiledBake::trace_tile(std::uint64_t tile) {
    Impl& b = *impl_;
    if (tile >= b.tile_count())
        throw Error("bake: tile " + std::to_string(tile) + " of " + std::to_string(b.tile_count()) + " does not exist");
    const std::size_t first = b.tile_begin(tile), end = b.tile_end(tile);
    const BakeOptions& opt = b.opt;
    if (!b.trace(
            end - first, [&](std::uint64_t k) { return first + std::size_t(k); },
            [&] { return opt.cancel && opt.cancel->load(std::memory_order_relaxed); }))
        throw Interrupted("bake interrupted");
    std::string out;
    out.reserve((end - first) * probe_result_bytes(b.vol));
    for (std::size_t n = first; n < end; ++n)
        append_probe_result(out, b.vol, b.vol.probes[n]);
    return out;
}

void TiledBake::store_tile(std::uint64_t tile, const std::string& results) {
    Impl& b = *impl_;
    if (tile >= b.tile_count())
        throw Error("bake: tile " + std::to_string(tile) + " of " + std::to_string(b.tile_count()) + " does not exist");
    const std::size_t first = b.tile_begin(tile), end = b.tile_end(tile), rec = probe_result_bytes(b.vol);
    if (results.size() != (end - first) * rec)
        throw Error("bake: results of tile " + std::to_string(tile) + " have " + std::to_string(results.size()) + " bytes, expected " +
                    std::to_string((end - first) * rec) + " (" + std::to_string(end - first) + " probes, " +
                    std::to_string(b.vol.layer_names.size()) + " light-group layers each)");
    for (std::size_t n = first; n < end; ++n) {
        if (b.finished[n].load(std::memory_order_relaxed)) continue;
        if (!read_probe_result(results.data() + (n - first) * rec, b.vol, b.vol.probes[n]))
            throw Error("bake: results of tile " + std::to_string(tile) + ": probe " + std::to_string(n) +
                        "'s light-group layers hold a NaN or infinite value");
        b.finished[n].store(1, std::memory_order_release);
        ++b.done;
    }
}

void TiledBake::trace_shard(ShardSpec shard, BakeStats& stats) {
    Impl& b = *impl_;
    const BakeOptions& opt = b.opt;
    if (shard.count == 0 || shard.index >= shard.count)
        throw Error("bake: shard " + std::to_string(shard.index) + "/" + std::to_string(shard.count) +
                    " does not exist (expected I/N with 0 <= I < N)");
    const auto t1 = std::chrono::steady_clock::now();
    const std::uint64_t total = b.shard_size(shard);
    if (total == 0 && shard.count > 1)
        stats.warnings.push_back("shard " + std::to_string(shard.index) + " of " + std::to_string(shard.count) +
                                 " holds no tiles: the volume's " + std::to_string(b.vol.probes.size()) + " probes make " +
                                 std::to_string(b.tile_count()) + " tile(s) of " + std::to_string(opt.tile_probes) +
                                 " probes; its partial traces nothing (merge still needs it). Use at most " +
                                 std::to_string(b.tile_count()) + " shards, or a smaller --tile-probes");
    std::atomic<std::uint64_t> shard_done{0};
    for (std::uint64_t k = 0; k < total; ++k)
        shard_done += b.finished[b.shard_probe(k, shard)].load(std::memory_order_relaxed);
    // A failed periodic checkpoint stops the bake: the disk that refused it would refuse the
    // volume too, and the previous checkpoint on it is still whole, ready for --resume.
    const std::uint64_t done_before = b.done.load();
    BakeReporter reporter(opt, b.done, done_before - shard_done.load() + total, b.rays, [&] { b.save_checkpoint(); });
    auto cancelled = [&] { return reporter.failed() || (opt.cancel && opt.cancel->load(std::memory_order_relaxed)); };
    b.trace(
        total, [&](std::uint64_t k) { return b.shard_probe(k, shard); }, cancelled);
    reporter.stop();
    const std::uint64_t finished = shard_done.load() + (b.done.load() - done_before);
    const std::string& reporter_error = reporter.error();
    if (!reporter_error.empty() && finished < total)
        throw Error(reporter_error + "; the bake stopped after " + std::to_string(finished) + " of " + std::to_string(total) +
                    " probes; an earlier checkpoint in " + opt.checkpoint_dir +
                    ", if one was saved, is unchanged: remove the cause and run the same command with --resume");
    if (!reporter_error.empty()) // every probe finished anyway: the checkpoint is no longer needed
        stats.warnings.push_back("a checkpoint could not be saved (" + reporter_error + "), but every probe finished");
    if (finished < total) { // only a cancel leaves probes unfinished
        b.save_checkpoint();
        throw Interrupted(opt.checkpoint_dir.empty()
                              ? "bake interrupted after " + std::to_string(finished) + " of " + std::to_string(total) +
                                    " probes; nothing was saved (bake with --checkpoint DIR to be able to resume)"
                              : "bake interrupted: " + std::to_string(finished) + " of " + std::to_string(total) + " probes saved in " +
                                    checkpoint_path(opt.checkpoint_dir) + "; run the same command with --resume to continue");
    }
    stats.seconds_trace += seconds_since(t1);
    stats.rays_traced = b.rays.load();
}

std::uint64_t TiledBake::resume() {
    Impl& b = *impl_;
    if (b.opt.checkpoint_dir.empty()) return 0;
    const std::string path = checkpoint_path(b.opt.checkpoint_dir);
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw Error("--resume: " + path +
                    ": no checkpoint to resume from (none was saved there, or the bake that saved it finished and "
                    "removed it); run without --resume to start the bake over");
    std::uint64_t restored = 0;
    read_checkpoint(b.opt.checkpoint_dir, b.key, b.vol, [&](std::size_t i) {
        if (!b.finished[i].exchange(1)) ++b.done, ++restored;
    });
    return restored;
}

void TiledBake::save_checkpoint() {
    impl_->save_checkpoint();
}

namespace {
std::string partial_label(const Scene& scene, const BakeOptions& opt, ShardSpec shard) {
    char buf[64];
    std::string l;
    auto line = [&](const char* name, const std::string& value) { l += std::string(name) + " " + value + "\n"; };
    line("shard", std::to_string(shard.index));
    line("shards", std::to_string(shard.count));
    line("tile_probes", std::to_string(opt.tile_probes));
    line("rays", std::to_string(opt.rays));
    line("bounces", std::to_string(opt.bounces));
    line("seed", std::to_string(opt.seed));
    std::snprintf(buf, sizeof buf, "%.17g", opt.spacing);
    line("spacing", buf);
    std::snprintf(buf, sizeof buf, "%.17g", opt.target_error);
    line("target_error", buf);
    if (opt.guiding > 0) { // absent when off (an unguided partial is as it always was)
        std::snprintf(buf, sizeof buf, "%.17g", opt.guiding);
        line("guiding", buf);
    }
    if (opt.layers) line("layers", "1");                 // absent without layers, likewise
    if (opt.sky_visibility) line("sky_visibility", "1"); // and without the sky visibility
    line("max_probes", std::to_string(opt.max_probes));
    line("levels", std::to_string(scene.probes.levels));
    line("level_ratio", std::to_string(scene.probes.level_ratio));
    line("scene_file", scene.path); // last: the rest of the line, spaces and all
    return l;
}

PartialInfo parse_partial_label(const std::string& path, const ResultsHeader& h) {
    PartialInfo info;
    info.key = h.key;
    info.probes = h.probes;
    std::map<std::string, std::string> f;
    for (std::size_t at = 0; at < h.label.size();) {
        const std::size_t nl = h.label.find('\n', at), sp = h.label.find(' ', at);
        if (nl == std::string::npos || sp == std::string::npos || sp > nl)
            throw Error(path + ": partial bake has a malformed label; bake this shard again");
        f[h.label.substr(at, sp - at)] = h.label.substr(sp + 1, nl - sp - 1);
        at = nl + 1;
    }
    auto num = [&](const char* name) -> double {
        const auto it = f.find(name);
        if (it == f.end()) throw Error(path + ": partial bake lacks '" + name + "'; bake this shard again");
        try {
            return std::stod(it->second);
        } catch (...) {
            throw Error(path + ": partial bake's '" + name + "' is '" + it->second + "', not a number");
        }
    };
    info.shard.index = std::uint32_t(num("shard"));
    info.shard.count = std::uint32_t(num("shards"));
    info.options.tile_probes = std::uint32_t(num("tile_probes"));
    info.options.rays = std::uint32_t(num("rays"));
    info.options.bounces = std::uint32_t(num("bounces"));
    info.options.seed = std::stoull(f["seed"]);
    info.options.spacing = num("spacing");
    info.options.target_error = num("target_error");
    info.options.guiding = f.count("guiding") ? num("guiding") : 0.0;
    info.options.layers = f.count("layers") && num("layers") != 0;
    info.options.sky_visibility = f.count("sky_visibility") && num("sky_visibility") != 0;
    info.options.max_probes = std::uint64_t(num("max_probes"));
    info.levels = int(num("levels"));
    info.level_ratio = int(num("level_ratio"));
    info.scene_file = f["scene_file"];
    if (info.shard.count == 0 || info.shard.index >= info.shard.count || info.options.tile_probes == 0)
        throw Error(path + ": partial bake names shard " + std::to_string(info.shard.index) + " of " + std::to_string(info.shard.count) +
                    "; bake this shard again");
    return info;
}
} // namespace

void TiledBake::write_partial(ShardSpec shard, const std::string& path) const {
    const Impl& b = *impl_;
    for (std::uint64_t k = 0, n = b.shard_size(shard); k < n; ++k)
        if (!b.finished[b.shard_probe(k, shard)].load(std::memory_order_acquire))
            throw Error(path + ": shard " + std::to_string(shard.index) + "/" + std::to_string(shard.count) + " is not finished");
    write_results_file(path, ResultsKind::partial, b.key, partial_label(b.scene, b.opt, shard), b.vol,
                       [&](std::size_t i) { return b.in_shard(i, shard); });
}

ShardSpec TiledBake::read_partial(const std::string& path) {
    Impl& b = *impl_;
    const PartialInfo info = parse_partial_label(path, read_results_header(path, ResultsKind::partial));
    if (info.options.tile_probes != b.opt.tile_probes)
        throw Error(path + ": partial bake has tiles of " + std::to_string(info.options.tile_probes) + " probes, this merge " +
                    std::to_string(b.opt.tile_probes));
    read_results_file(path, ResultsKind::partial, b.key, b.vol, [&](std::size_t i) {
        if (!b.in_shard(i, info.shard))
            throw Error(path + ": partial bake holds probe " + std::to_string(i) + ", which is not in its shard " +
                        std::to_string(info.shard.index) + "/" + std::to_string(info.shard.count));
        if (b.finished[i].exchange(1))
            throw Error(path + ": partial bake holds probe " + std::to_string(i) +
                        ", already restored from another partial (the same shard given twice?)");
        ++b.done;
    });
    return info.shard;
}

int TiledBake::refinement_top() const {
    return impl_->scene.probes.refine > 0 ? impl_->vol.levels - 1 : 0;
}

std::vector<ProbeRecord> TiledBake::refinement_candidates(int level) {
    Impl& b = *impl_;
    if (b.done.load() != b.pass_one)
        throw Error("bake: refinement needs every probe traced first (" + std::to_string(b.pass_one - b.done.load()) + " are not)");
    return tprobe::refinement_candidates(b.scene, b.tracer, b.opt, b.vol, level);
}

void TiledBake::estimate(ProbeRecord* probes, std::size_t count) {
    Impl& b = *impl_;
    if (!estimate_probes(b.integ, b.opt, b.vol, probes, count, b.rays, b.rejected)) throw Interrupted("bake interrupted while refining");
}

std::string TiledBake::refinement_layers(const ProbeRecord* probes, std::size_t count) const {
    std::string out;
    for (std::size_t n = 0; n < count; ++n)
        append_probe_layers(out, impl_->vol, probes[n]);
    return out;
}

void TiledBake::store_refinement_layers(ProbeRecord* probes, std::size_t count, const std::string& layers) {
    ProbeVolume& vol = impl_->vol;
    const std::size_t each = vol.layer_names.size() * kProbeLayerBytes;
    if (layers.size() != count * each)
        throw Error("bake: the layers of " + std::to_string(count) + " refined probes have " + std::to_string(layers.size()) +
                    " bytes, expected " + std::to_string(count * each) + " (" + std::to_string(vol.layer_names.size()) +
                    " light-group layers each)");
    vol.add_layer_slots(probes, count);
    for (std::size_t n = 0; n < count; ++n)
        if (!read_probe_layers(layers.data() + n * each, vol, probes[n]))
            throw Error("bake: refined probe " + std::to_string(n) + " of a batch: its light-group layers hold a NaN or infinite value");
}

void TiledBake::add_refined(int level, std::vector<ProbeRecord>& probes, BakeStats& stats) {
    if (probes.empty()) return;
    tprobe::add_refined(level, probes, impl_->vol, stats);
}

ProbeVolume TiledBake::finish(BakeStats& stats, bool refine) {
    Impl& b = *impl_;
    if (b.done.load() != b.pass_one) throw Error("bake: " + std::to_string(b.pass_one - b.done.load()) + " probes are not traced yet");
    const auto t1 = std::chrono::steady_clock::now();
    if (refine)
        refine_by_lighting(
            b.scene, b.tracer, b.integ, b.opt, b.vol, stats, [&] { b.save_checkpoint(); }, b.rays, b.rejected);
    if (b.vol.probes.size() != b.pass_one) {
        // The new probes and their neighbours: the only neighbourhoods refinement changed.
        static const NeighbourOffsets nb;
        std::vector<std::uint8_t> redo(b.vol.probes.size(), 0);
        for (std::size_t n = 0; n < b.vol.probes.size(); ++n) {
            const ProbeRecord& p = b.vol.probes[n];
            if (!p.refined) continue;
            redo[n] = 1;
            for (int d = 0; d < 26; ++d) {
                const long q = b.vol.find(p.level, p.i + nb.d[d][0], p.j + nb.d[d][1], p.k + nb.d[d][2]);
                if (q >= 0) redo[std::size_t(q)] = 1;
            }
        }
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, redo.size(), 64), [&](const tbb::blocked_range<std::size_t>& r) {
            for (std::size_t n = r.begin(); n != r.end(); ++n)
                if (redo[n]) compute_visibility(b.vol, b.tracer, n);
        });
    }
    // What each probe sees of the sky, from its final position, for relighting under another.
    const auto t_sky = std::chrono::steady_clock::now();
    if (b.opt.sky_visibility) compute_sky_visibility(b.vol, b.scene, b.tracer);
    stats.seconds_sky = seconds_since(t_sky);
    stats.seconds_trace += seconds_since(t1);
    stats.rss_baked = current_rss_bytes();
    summarise_errors(b.vol, stats);
    stats.rays_traced = b.rays.load();
    stats.rejected_samples = 0;
    for (const ProbeRecord& p : b.vol.probes)
        stats.rejected_samples += p.rejected;
    write_metadata(b.vol, b.scene, b.opt, stats);
    b.finished.clear();
    return std::move(b.vol);
}

ProbeVolume bake(const Scene& scene, const BakeOptions& requested, BakeStats& stats) {
    const BakeOptions opt = resolve_options(scene, requested); // idempotent: callers may resolve first
    TiledBake tiled(scene, opt, stats);
    if (opt.resume) stats.resumed_probes = tiled.resume();
    tiled.trace_shard(ShardSpec{}, stats);
    return tiled.finish(stats);
}

void bake_shard(const Scene& scene, const BakeOptions& requested, ShardSpec shard, const std::string& partial_path, BakeStats& stats) {
    const BakeOptions opt = resolve_options(scene, requested);
    TiledBake tiled(scene, opt, stats);
    if (opt.resume) stats.resumed_probes = tiled.resume();
    tiled.trace_shard(shard, stats);
    tiled.write_partial(shard, partial_path);
}

PartialInfo read_partial_info(const std::string& path) {
    return parse_partial_label(path, read_results_header(path, ResultsKind::partial));
}

ProbeVolume merge_partials(const Scene& scene, const BakeOptions& requested, const std::vector<std::string>& parts, BakeStats& stats) {
    if (parts.empty()) throw Error("merge: no partial bakes given");
    // The partials among themselves first (headers only): one bake, every shard exactly once.
    std::vector<PartialInfo> infos;
    for (const std::string& path : parts)
        infos.push_back(read_partial_info(path));
    const PartialInfo& first = infos[0];
    std::vector<std::string> holder(first.shard.count);
    for (std::size_t i = 0; i < infos.size(); ++i) {
        const PartialInfo& in = infos[i];
        if (in.key != first.key || in.options.tile_probes != first.options.tile_probes) {
            const std::string diff = key_difference(in.key, first.key, "in " + parts[i], "in " + parts[0]);
            throw Error(parts[i] + ": partial of a different bake than " + parts[0] + " (" + (diff.empty() ? "" : diff + "; ") + in.key +
                        ", tiles of " + std::to_string(in.options.tile_probes) + "; " + parts[0] + ": " + first.key + ", tiles of " +
                        std::to_string(first.options.tile_probes) + ")");
        }
        if (in.shard.count != first.shard.count)
            throw Error(parts[i] + ": shard " + std::to_string(in.shard.index) + " of " + std::to_string(in.shard.count) + ", but " +
                        parts[0] + " is a shard of " + std::to_string(first.shard.count));
        if (!holder[in.shard.index].empty())
            throw Error(parts[i] + ": shard " + std::to_string(in.shard.index) + " of " + std::to_string(in.shard.count) +
                        " is given twice (also " + holder[in.shard.index] + ")");
        holder[in.shard.index] = parts[i];
    }
    for (std::uint32_t s = 0; s < first.shard.count; ++s)
        if (holder[s].empty())
            throw Error("merge: shard " + std::to_string(s) + " of " + std::to_string(first.shard.count) +
                        " is missing (bake it with --shard " + std::to_string(s) + "/" + std::to_string(first.shard.count) + ")");
    BakeOptions opt = resolve_options(scene, requested);
    opt.tile_probes = first.options.tile_probes;
    TiledBake tiled(scene, opt, stats);
    if (tiled.key() != first.key) {
        const std::string diff = key_difference(first.key, tiled.key(), "in the partials", "here");
        throw Error(parts[0] + ": the partials are of another bake than this scene and these settings give (" +
                    (diff.empty() ? "" : diff + "; ") + "partials: " + first.key + "; now: " + tiled.key() +
                    "): merge with the scene file and tprobe version the shards were baked with");
    }
    for (const std::string& path : parts)
        tiled.read_partial(path);
    return tiled.finish(stats);
}

} // namespace tprobe
