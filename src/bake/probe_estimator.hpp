// tprobe: the per-probe estimator. A probe's samples (one batch, or variance-driven doubling
// batches, guided or not) accumulated into its T-vector, SH and variances. Sample s's random
// stream is (key, 2 + s) and each batch's rotation is drawn from (key, 1 + batch << 40), so a
// probe's result depends only on the scene, the settings and its coordinate.
//
// Two drivers run the same estimator and give the same bits: ProbeEstimator traces one probe's
// samples one path at a time (Integrator::radiance), GroupEstimator traces a group of probes'
// samples in lockstep (ProbeWavefront), which is how bakes run.
#pragma once

#include "tprobe/bake.hpp"
#include "tprobe/core/accumulator.hpp"
#include "tprobe/core/guiding.hpp"
#include "trace/integrator.hpp"
#include "trace/wavefront.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tprobe {

// How a probe's samples split into batches. The first batch: all rays, or (variance-driven) a
// sixteenth of them, or (guided with a fixed budget) a quarter, at least 16. The next batch after
// `taken` samples: 0 when done; the rest of the budget in one guided batch; or (variance-driven)
// as many again while the relative standard error of Y is above the target.
std::uint32_t first_batch_size(const BakeOptions& opt);
std::uint32_t next_batch_size(const BakeOptions& opt, const ProbeAccumulator& acc, std::uint32_t taken);

// The guiding fit (docs/tvector.md §9): (v, Y) of the sampled terms so far (probe rays and light
// samples; not the delta lights, which are exact and carry no variance) and the sum of the squares
// of the samples' luma estimates (for the fit's effective sample size).
struct GuidingFit {
    Vec3d v{};
    double Y = 0, Y2 = 0;
};

// What one probe sample found, as either driver reports it: the probe ray's direction, density
// and weight 1/p, the path's radiance with its first vertex's emission apart (and that emission's
// light-sampling density), and the probe-level light samples and delta lights that passed their
// shadow rays.
struct ProbeSample {
    Vec3f d;
    float pdf;
    double w;
    Vec3f L, emitted;
    float light_pdf;
    const LightSample* lights;
    std::size_t light_count;
    const DirectLight* direct;
    std::size_t direct_count;
    const Vec3f* group_L = nullptr; // with layers: L per light group
    std::uint8_t emitted_group = 0; // the light group of `emitted`
};

// A batch's solid-angle emitter samples (ProbeEmitters), for the control variate that makes an
// unshadowed probe's direct light exact. Each of the batch's n samples draws w_j uniform in the
// emitters' solid angles; its unoccluded term T_j = (Le_j / pdf_j, w_j) (luma S, the table's total)
// is added when visible (V_j = 1). C_j = U - T_j, U the exact unoccluded light
// (ProbeEmitters::unoccluded_t), has zero mean and zero luma; the batch adds
// sum_j f_-j C_j with f_-j = (visible - V_j) / (n - 1), the fraction visible among the batch's other
// samples, which does not depend on sample j's own draw (for independent draws the sum is unbiased;
// the lattice's draws are stratified, not independent, so it is consistent, O(1/n)).
// An unshadowed probe (all visible) gets U exactly, and that is the exact part the denoiser keeps
// out of its filter; a fully shadowed one gets exactly nothing; in penumbra, and for a batch of one,
// the emitter's light is an estimate and stays in the sampled part.
struct EmitterBatch {
    TVectord drawn_t{}, visible_t{};          // sums of T_j over drawn and over visible samples
    SHL2RGB<double> drawn_sh{}, visible_sh{}; // and of their SH
    std::uint32_t drawn = 0, visible = 0;
    void add(const LightSample& ls);
    // A sample of another light group, for a layer's batch: counted, its term not summed (the
    // layer's term is zero), so that the fractions visible are the batch's.
    void count(const LightSample& ls) { ++drawn, visible += ls.visible; }
    // Adds the control variate to acc, and moves the visible terms out of its exact part unless
    // the batch saw the emitters unshadowed.
    void finish(const ProbeEmitters& table, ProbeAccumulator& acc) const { finish(table.unoccluded_t, table.unoccluded_sh, acc, true); }
    // The same with the unoccluded light of one light group (a layer: its Y is that group's share,
    // not zero; the layers' control variates sum to the probe's).
    void finish(const TVectord& unoccluded_t, const SHL2RGB<double>& unoccluded_sh, ProbeAccumulator& acc, bool zero_luma) const;
};

// A probe's light-group layers while it is traced: one accumulator and emitter batch per group.
struct LayerState {
    std::vector<ProbeAccumulator> acc;
    std::vector<EmitterBatch> emitters;
    // Scratch: each of a sample's terms' light group (add_probe_sample's order), and one layer's terms.
    std::vector<std::uint8_t> term_group;
    std::vector<ProbeAccumulator::Term> terms;
    void reset(std::size_t groups) { acc.assign(groups, ProbeAccumulator{}), emitters.assign(groups, EmitterBatch{}); }
    void finish_batch(const ProbeEmitters& table) {
        for (std::size_t g = 0; g < acc.size(); ++g) {
            // A group holding every emitter the table holds has the probe's own (zero-luma) variate.
            const bool all = table.group_unoccluded_t[g].Y == table.unoccluded_t.Y;
            emitters[g].finish(table.group_unoccluded_t[g], table.group_unoccluded_sh[g], acc[g], all);
            emitters[g] = EmitterBatch{};
        }
    }
};

// Adds a sample's terms to acc, MIS-weighted against the batch's ray density (dirs), and with
// guiding to fit; its solid-angle emitter samples also to emitters. terms is scratch.
// layers: when given, each light group's share of the sample to its layer.
void add_probe_sample(ProbeAccumulator& acc, GuidingFit* fit, EmitterBatch& emitters, const ProbeDirectionSampler& dirs,
                      const ProbeSample& s, std::vector<ProbeAccumulator::Term>& terms, LayerState* layers = nullptr);

// The shift of batch `batch`'s emitter lattice (EmitterDraw): two uniform numbers from the probe's
// stream (key, (1 + batch << 40) | 1 << 39), apart from its samples' and rotations' streams.
struct EmitterShift {
    double u = 0, v = 0;
};
EmitterShift batch_emitter_shift(std::uint64_t key, std::uint32_t batch);
// Sample k of a batch of `count`: its point of the shifted lattice.
EmitterDraw emitter_draw(const ProbeEmitters& table, const EmitterShift& shift, std::uint32_t k, std::uint32_t count);

// The direction sampler of batch `batch` of the probe with key `key`: stratified uniform, or
// after the first batch with guiding the mixture around the lobe fitted so far.
ProbeDirectionSampler batch_directions(const BakeOptions& opt, std::uint64_t key, std::uint32_t batch, std::uint32_t count,
                                       const GuidingFit& fit);

// One probe at a time, one path at a time. Holds the per-thread scratch vectors; one per worker.
class ProbeEstimator {
  public:
    ProbeEstimator(const Integrator& integ, const BakeOptions& opt);
    ProbeAccumulator::Result estimate(const Vec3f& pos, std::uint64_t key);
    // With BakeOptions::layers: the last estimate's layers, one per light group.
    const std::vector<ProbeAccumulator::Result>& layers() const { return layer_results_; }

  private:
    void run_batch(const Vec3f& pos, std::uint64_t key, std::uint32_t first_sample, std::uint32_t count, std::uint32_t batch,
                   ProbeAccumulator& acc, GuidingFit& fit);
    const Integrator& integ_;
    const BakeOptions& opt_;
    std::size_t groups_; // light groups with layers, else 0
    ProbeEmitters emitters_;
    std::vector<DirectLight> direct_;
    std::vector<LightSample> lights_;
    std::vector<ProbeAccumulator::Term> terms_;
    LayerState layers_;
    std::vector<Vec3f> group_L_;
    std::vector<ProbeAccumulator::Result> layer_results_;
};

// A group of probes with all their samples' paths traced in lockstep: the same bytes as
// ProbeEstimator for every probe, whichever probes share a group. Each round traces the next
// batch of every probe of the group that still needs one.
class GroupEstimator {
  public:
    GroupEstimator(const Integrator& integ, const BakeOptions& opt);
    // Probes per group: enough paths in flight to hide the misses, few enough to stay in cache.
    static std::size_t group_size(const BakeOptions& opt) { return std::max<std::size_t>(1, kPathsInFlight / std::max(1u, opt.rays)); }
    void estimate(const Vec3f* pos, const std::uint64_t* keys, std::size_t n, ProbeAccumulator::Result* out);
    // With BakeOptions::layers: probe p's layers of the last estimate, layer_count() of them from
    // layers() + p * layer_count().
    const ProbeAccumulator::Result* layers() const { return layer_results_.data(); }
    std::size_t layer_count() const { return groups_; }

  private:
    // Measured on the classroom interior (64 rays a probe): 64 paths (one probe) gain nothing over
    // the scalar estimator, 256 to 1024 gain the most, 4096 (about 1.6 MB of path state) lose.
    static constexpr std::uint32_t kPathsInFlight = 512;

    struct Probe {
        ProbeAccumulator acc;
        std::uint32_t taken = 0, next = 0; // samples so far; this round's batch
        GuidingFit fit;
        LayerState layers;
    };
    struct Batch {
        std::uint32_t first_slot = 0;
        ProbeDirectionSampler dirs{Rotation{}, 0};
    };
    struct SampleDir {
        Vec3f d;
        float pdf = 0;
        double w = 0;
    };
    // Traces every probe's `next` samples together, then accumulates them probe by probe in
    // sample order.
    void trace_round(const Vec3f* pos, const std::uint64_t* keys, std::size_t n, std::uint32_t batch);
    // The n unrotated spherical Fibonacci points every uniform batch of n rotates, built once.
    const Vec3f* fibonacci_points(std::uint32_t n);

    const Integrator& integ_;
    const BakeOptions& opt_;
    ProbeWavefront wave_;
    std::vector<Probe> probes_;
    std::vector<ProbeEmitters> emitters_; // per probe of the group
    std::vector<Batch> batches_;
    std::vector<SampleDir> sample_;
    std::vector<std::pair<std::uint32_t, std::vector<Vec3f>>> fibonacci_; // (count, points), few counts per bake
    std::vector<ProbeAccumulator::Term> terms_;
    std::size_t groups_; // light groups with layers, else 0
    std::vector<ProbeAccumulator::Result> layer_results_;
};

// The light groups a bake with these options records layers for: the scene's (at least one), or
// none without BakeOptions::layers.
inline std::size_t layer_groups(const Integrator& integ, const BakeOptions& opt) {
    return opt.layers ? std::max<std::size_t>(1, integ.scene().light_groups.size()) : 0;
}

} // namespace tprobe
