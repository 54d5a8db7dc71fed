// tprobe: the probe paths of many samples traced in lockstep (a wavefront integrator; Laine,
// Karras and Aila, "Megakernels Considered Harmful", HPG 2013).
//
// Integrator::radiance() follows one path at a time: each ray query waits for the previous
// vertex's shading, and each shading step waits on its own cache misses (the hit triangle's
// material, vertices and texture, the environment's tables). Here every path of a batch is one
// slot in structure-of-arrays state, and a bounce is a sequence of sweeps over all live paths:
//
//   1. the next vertex's environment sample drawn, then one batched closest-hit query for every
//      live path (Tracer::intersect_many, Embree's ray streams); the environment tables are read
//      only for the paths that hit a surface to shade, all picks before any is resolved;
//   2. shading: emission, the next-event samples (their shadow rays queued, their contributions
//      computed), the cosine bounce and Russian roulette; a path that ends also draws its
//      probe-level light samples here, queued with the same shadow-ray batch. The diffuse
//      vertices' light samples, weights and bounces, and the probe-level emitter samples, run
//      together in structure-of-arrays loops the compiler vectorizes (SIMD lanes: the same IEEE
//      operations, hence the same bits);
//   3. one batched shadow query for the whole queue (Tracer::occluded_many), then the unoccluded
//      contributions added to their paths in queue order.
//
// The arithmetic is radiance()'s, operation for operation, and each path draws its random numbers
// from its own stream in radiance()'s order (none of them depends on a shadow ray's answer), so a
// path's result is bit-identical to Integrator::radiance() plus the probe-level light samples of
// the scalar estimator: only the order in which paths' queries reach Embree changes, and Embree's
// stream answers equal its one-ray answers. The result therefore depends only on each path's
// stream, never on which paths share a batch, the batch size or the thread count.
#pragma once

#include "trace/integrator.hpp"

#include <cstdint>
#include <vector>

namespace tprobe {

class ProbeWavefront {
  public:
    // groups: also keep each path's radiance per light group (group_radiance).
    explicit ProbeWavefront(const Integrator& integ, bool groups = false);

    // Everything one probe sample found: the path's radiance (its first vertex's own emission
    // left out, reported as `emitted` with the light-sampling density of its direction), and the
    // probe-level samples that passed their shadow rays: at most two light samples (environment,
    // then emitter) and the delta lights in scene order.
    struct SampleResult {
        Vec3f L{};
        Vec3f emitted{};
        float light_pdf = 0;
        bool emitter = false;           // `emitted` is an emissive triangle's
        std::uint8_t emitted_group = 0; // the light group of `emitted`
        std::uint32_t light_count = 0, direct_count = 0;
        LightSample lights[2];
    };

    // Starts a batch of paths.
    void clear();
    // Adds a path from probe position pos in unit direction d, with its stream already past the
    // probe's two environment picks (env_pick: the probe-level light sample, picked; vertex_pick:
    // the first vertex's, drawn by Integrator::draw_environment_nee or picked, its tables read here
    // where it is used), as the scalar estimator prepares them, and its emitter draw as
    // Integrator::light_samples takes it (its table kept alive until run() returns). Returns the
    // path's slot.
    std::uint32_t add(const Vec3f& pos, const Vec3f& d, const Rng& rng, const EnvironmentLight::Pick& env_pick,
                      const EnvironmentLight::Pick& vertex_pick, const EmitterDraw& emitter = EmitterDraw{});
    // Traces every added path to its end.
    void run();
    const SampleResult& result(std::uint32_t slot) const { return results_[slot]; }
    const DirectLight* direct(std::uint32_t slot) const { return direct_.data() + std::size_t(slot) * lights_per_path_; }
    // With groups: the path's radiance L split by light group (group_count() entries, summing to
    // L within float rounding), as Integrator::radiance's group_L.
    const Vec3f* group_radiance(std::uint32_t slot) const { return group_L_.data() + std::size_t(slot) * groups_; }
    std::uint32_t group_count() const { return groups_; }
    std::uint32_t size() const { return std::uint32_t(pos_.size()); }

  private:
    // A queued shadow ray's purpose: a contribution to path `path`'s radiance, or a probe-level
    // sample for its result.
    enum class ShadowKind : std::uint8_t { vertex, vertex_unused, probe_light, probe_direct };
    struct Shadow {
        std::uint32_t path;
        ShadowKind kind;
        Vec3f value;        // vertex: the contribution; probe_light: Le; probe_direct: E
        Vec3f dir;          // probe samples: their direction
        float pdf;          // probe_light: its density
        bool mis;           // probe_light: LightSample::mis
        std::uint8_t group; // the light group of the contribution or sample
    };
    void start_paths();
    void shade(std::uint32_t depth);
    void shade_diffuse(std::uint32_t depth);
    void queue_probe_emitter_samples();
    void continue_path(std::uint32_t i, std::uint32_t depth, const Vec3f& nd, const Vec3f& sp);
    void end_path(std::uint32_t i);
    void queue_probe_samples(std::uint32_t i);
    void resolve_shadows();
    void finish_paths();
    // Shadow rays go to one queue per kind (each delta light, the emitter sample, the environment
    // sample, then the probe-level samples), so that each stream Embree sees is coherent (a sun's
    // rays are parallel, emitter rays converge); a path has at most one ray per vertex queue, and
    // queues are answered in this order, so its radiance sums in radiance()'s order.
    void queue_shadow(std::uint32_t queue, const Vec3f& o, const Vec3f& d, float tfar, const Shadow& s);
    std::uint32_t emitter_queue() const { return lights_per_path_; }
    std::uint32_t environment_queue() const { return lights_per_path_ + 1; }
    std::uint32_t probe_queue() const { return lights_per_path_ + 2; }

    const Integrator& integ_;
    const Scene& scene_;
    const Tracer& tracer_;
    const EnvironmentLight& env_;
    std::uint32_t lights_per_path_;
    std::uint32_t groups_; // group_L_'s entries per path: the scene's light groups, or 0 without groups

    // Path state, one entry per slot.
    std::vector<Vec3f> pos_, o_, d_, beta_, L_, prev_p_;
    std::vector<float> prev_pdf_;
    std::vector<std::uint8_t> after_diffuse_, pick_sel_;
    std::vector<Rng> rng_;
    std::vector<EmitterDraw> emitter_draw_;
    std::vector<EnvironmentLight::Pick> probe_pick_, vertex_pick_[2]; // vertex picks used in turn (pick_sel_)
    std::vector<EscapeLookup> escape_;
    std::vector<FirstHit> first_;
    std::vector<SampleResult> results_;
    std::vector<DirectLight> direct_; // lights_per_path_ per slot
    std::vector<Vec3f> group_L_;      // groups_ per slot

    // Sweep scratch.
    std::vector<std::uint32_t> live_, next_live_, ending_;
    std::vector<Tracer::Query> queries_;
    std::vector<Hit> hits_;
    struct ShadowQueue {
        std::vector<Tracer::Query> queries;
        std::vector<Shadow> shadows;
    };
    std::vector<ShadowQueue> queues_;
    std::vector<std::uint8_t> occluded_;
    // This depth's diffuse vertices, for shade_diffuse: the path, its spawn point, normal,
    // throughput, BRDF (albedo / pi) and albedo (the first `count` entries), then the lanes'
    // variates and results.
    struct DiffuseVertices {
        std::size_t count = 0;
        std::vector<std::uint32_t> path;
        std::vector<Vec3f> sp;
        std::vector<float> nx, ny, nz, bx, by, bz, fx, fy, fz, ax, ay, az;
        std::vector<float> b1, b2, vx, vy, vz, dx, dy, dz, pdf;
        std::vector<float> ex, ey, ez; // the environment sample's contribution
        std::vector<std::int32_t> lit, env_ok, env_lit;
        void start(std::size_t capacity); // empty, with room for `capacity` vertices
        void add(std::uint32_t i, const Vec3f& sp, const Vec3f& n, const Vec3f& beta, const Vec3f& f, const Vec3f& albedo);
    };
    DiffuseVertices diffuse_;
    EmitterSampleBatch emitter_batch_;
    EnvironmentLight::SampleBatch env_samples_;
    ProbeEmitterBatch probe_emitters_;               // the ending paths' probe-level emitter draws
    std::vector<std::uint32_t> probe_emitter_paths_; // and their paths
};

} // namespace tprobe
