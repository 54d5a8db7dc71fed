// tprobe: baking a scene into a probe volume.
#pragma once

#include "probe_volume.hpp"
#include "scene.hpp"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace tprobe {

// How probe paths are traced. Both give bit-identical volumes; scalar (one path at a time,
// Integrator::radiance) is kept as the reference the wavefront is compared with.
enum class BakeIntegrator : std::uint8_t { wavefront, scalar, count };

struct BakeOptions {
    std::uint32_t rays = 0;      // per probe (0: the scene's bake.rays)
    std::uint32_t bounces = ~0u; // diffuse reflections before a path ends (~0: the scene's)
    std::uint64_t seed = ~0ull;  // (~0: the scene's)
    double spacing = 0;          // 0: the scene's (or automatic)
    std::uint64_t max_probes = 50'000'000;
    // > 0: variance-driven sampling. Each probe starts with max(16, rays/16) samples and doubles
    // while sqrt(Var(Y))/Y > target_error, up to `rays`.
    double target_error = 0;
    // Guided sampling (docs/tvector.md, "Guided sampling"): the share of each probe's rays after
    // its first batch drawn from a lobe around the light direction its earlier samples measured,
    // in [0, 0.9]; 0 is uniform sampling only. (< 0: the scene's bake.guiding.)
    double guiding = -1;
    // Checkpointing: with a folder, finished probes are saved every `checkpoint_seconds` and when
    // `cancel` turns true (then bake() throws tprobe::Interrupted after saving). With `resume`, a
    // checkpoint of the same scene and settings in that folder is restored first; the result is
    // bit-identical to an uninterrupted bake. The checkpoint is removed when the bake completes.
    std::string checkpoint_dir;
    bool resume = false;
    double checkpoint_seconds = 30;
    const std::atomic<bool>* cancel = nullptr; // polled per group of probes (at most 512 paths): a bake stops within a few probes' work
    // Called from one thread about every 0.25 s with (probes done, probes total, rays traced).
    std::function<void(std::uint64_t, std::uint64_t, std::uint64_t)> progress;
    // Probes per tile: the unit of work shards and cluster ranks are given (runs of consecutive
    // probes in volume order). Results never depend on it.
    std::uint32_t tile_probes = 4096;
    BakeIntegrator integrator = BakeIntegrator::wavefront;
    // Also record each light group's share of every probe (ProbeRecord::layers, one per
    // Scene::light_groups entry), from the same paths: the layers sum to the probe's payload.
    bool layers = false;
    // With layers and an environment, also trace each probe's sky visibility after the bake
    // (ProbeVolume::sky_pool: kSkyCells rays a probe), for relight_sky (layers.hpp).
    bool sky_visibility = false;
};

// How placement went (src/bake/probe_grid.cpp).
struct PlacementStats {
    std::uint64_t candidates = 0, valid = 0, invalid = 0, relocated = 0; // over all levels
    int levels = 1;
    std::vector<std::uint64_t> level_candidates, level_valid; // per level, finest first
    std::uint64_t refined = 0;                                // probes added by lighting-driven refinement (included above)
    double dense_voxels = 0;                                  // what a dense grid over the same bounds would hold
    double estimated_candidates = 0;
    // How placement read two-sided surfaces (probe_grid.cpp, orient_two_sided): parts that bound
    // solids; sheet parts; their triangles facing the scene's side, open on both sides, and kept
    // as wound (no geometry on either side); closed parts read as rooms (sheets) for the emitter
    // inside them.
    std::uint64_t two_sided_solid_parts = 0, two_sided_sheet_parts = 0, two_sided_lit_rooms = 0;
    std::uint64_t two_sided_sheet_triangles_facing = 0, two_sided_sheet_triangles_open = 0, two_sided_sheet_triangles_as_wound = 0;
};

struct BakeStats {
    PlacementStats placement;
    std::uint64_t rays_traced = 0;   // probe rays plus every path segment and shadow ray
    std::uint64_t probe_samples = 0; // n per valid probe
    std::uint64_t rejected_samples = 0;
    double seconds_placement = 0, seconds_trace = 0;
    double seconds_sky = 0; // with layers and an environment: tracing each probe's sky visibility (in seconds_trace)
    // Relative standard error of each valid probe's Y, sqrt(Var)/Y: median, 90th percentile, max.
    double rel_err_p50 = 0, rel_err_p90 = 0, rel_err_max = 0;
    // Rays per probe a uniform budget would need for the same worst-probe error: the worst
    // per-sample spread over the achieved worst error, (max_p sqrt(n_p Var_p)/Y_p / rel_err_max)^2.
    double uniform_equivalent_rays = 0;
    std::uint64_t rss_scene = 0;       // resident bytes once the scene and its BVH are built
    std::uint64_t rss_baked = 0;       // resident bytes with every probe baked (before writing)
    std::uint64_t resumed_probes = 0;  // restored from a checkpoint instead of traced
    std::vector<std::string> warnings; // things the user should know that did not stop the bake
};

// Applies the scene's bake/probe settings, then the non-zero fields of `opt` on top. bake() applies
// it itself; it is exposed to show what a bake will use.
BakeOptions resolve_options(const Scene& scene, BakeOptions opt);

ProbeVolume bake(const Scene& scene, const BakeOptions& opt, BakeStats& stats);

// --- Split bakes (docs/cluster.md) ---------------------------------------------------------------
// Placement is deterministic, and each probe's result depends only on the scene, the settings and
// its coordinate (counter-based random streams), so any split of the probes traced anywhere and
// put back together gives the single-process volume, byte for byte.

// One of `count` shares of a bake: the tiles t with t % count == index.
struct ShardSpec {
    std::uint32_t index = 0, count = 1;
};

// A bake driven tile by tile, for drivers that hand tiles out (bake(), bake_shard(), tprobe-mpi).
// Construction loads nothing but places the probes (the same on every process). Tiles are traced
// here (trace_tile, trace_shard) or elsewhere (store_tile with the other process's results);
// finish() then adds the lighting-driven refinement, updates the visibility it changes and writes
// the metadata. trace_tile and store_tile of different tiles may run concurrently, and
// save_checkpoint concurrently with both.
class TiledBake {
  public:
    TiledBake(const Scene& scene, const BakeOptions& opt, BakeStats& stats); // opt: resolve_options'
    ~TiledBake();
    TiledBake(const TiledBake&) = delete;
    TiledBake& operator=(const TiledBake&) = delete;

    const BakeOptions& options() const;
    std::uint64_t probe_count() const;
    std::uint64_t tile_count() const;
    // What a checkpoint or partial must match: the scene and every setting that changes a result.
    const std::string& key() const;
    bool tile_done(std::uint64_t tile) const; // every probe of the tile finished
    std::uint64_t rays_traced() const;        // by this process so far

    // Traces the unfinished probes of one tile on this process (all threads); returns its results
    // serialised for store_tile. Throws tprobe::Interrupted when opt.cancel turns true.
    std::string trace_tile(std::uint64_t tile);
    void store_tile(std::uint64_t tile, const std::string& results);
    // Traces the unfinished probes of a shard's tiles, with progress, periodic checkpoints and
    // cancellation as bake() has them.
    void trace_shard(ShardSpec shard, BakeStats& stats);

    // Restores opt.checkpoint_dir's checkpoint (returns the probes restored), or saves one.
    std::uint64_t resume();
    void save_checkpoint();
    // Writes the finished probes of `shard` as a partial bake file (merge_partials reads it).
    void write_partial(ShardSpec shard, const std::string& path) const;
    // Restores a partial bake file of this bake; returns the shard it holds. Throws naming the
    // file when it is of another bake or holds probes already restored (a duplicate shard).
    ShardSpec read_partial(const std::string& path);

    // Lighting-driven refinement traced anywhere (tprobe-mpi): for each level from refinement_top()
    // down to 1, refinement_candidates(level) gives the probes refinement adds (placed and
    // validated, payload empty), estimate() traces any share of them on any process, and
    // add_refined() puts them in; then finish(stats, false). Every tile must be done first.
    int refinement_top() const; // 0: the bake does not refine
    std::vector<ProbeRecord> refinement_candidates(int level);
    void estimate(ProbeRecord* probes, std::size_t count); // traces the valid ones, all threads
    // With layers, estimate() puts the probes' layers in this process's volume: refinement_layers
    // serialises those of probes it traced, and store_refinement_layers gives probes traced by
    // another process slots here and their layers from its bytes (call it while nothing traces).
    // Without layers the bytes are empty.
    std::string refinement_layers(const ProbeRecord* probes, std::size_t count) const;
    void store_refinement_layers(ProbeRecord* probes, std::size_t count, const std::string& layers);
    void add_refined(int level, std::vector<ProbeRecord>& probes, BakeStats& stats);

    // Every tile must be done. With `refine`, refinement happens here (its new probes traced here).
    // Then the visibility refinement changed and the metadata.
    ProbeVolume finish(BakeStats& stats, bool refine = true);

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Bakes one shard and writes its partial bake file.
void bake_shard(const Scene& scene, const BakeOptions& opt, ShardSpec shard, const std::string& partial_path, BakeStats& stats);

// What a partial bake file says about the bake it belongs to.
struct PartialInfo {
    std::string key, scene_file;
    ShardSpec shard;
    BakeOptions options;             // rays, bounces, seed, spacing, target_error, guiding, max_probes, tile_probes, layers
    int levels = 0, level_ratio = 0; // the scene's probes.levels and probes.level_ratio as baked
    std::uint64_t probes = 0;
};
PartialInfo read_partial_info(const std::string& path); // throws naming the file

// The volume the single-process bake gives, from the partials of every shard (each exactly once,
// all of the same bake: refused by name otherwise).
ProbeVolume merge_partials(const Scene& scene, const BakeOptions& opt, const std::vector<std::string>& parts, BakeStats& stats);

// The file a bake with `checkpoint_dir` saves its progress to.
std::string checkpoint_path(const std::string& dir);

// The process's peak resident memory in bytes (VmHWM), as the bake summary reports it.
std::uint64_t peak_rss_bytes();

} // namespace tprobe
