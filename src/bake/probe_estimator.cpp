#include "bake/probe_estimator.hpp"

#include "tprobe/core/sampling.hpp"

#include <algorithm>
#include <cmath>

namespace tprobe {

std::uint32_t first_batch_size(const BakeOptions& opt) {
    if (opt.target_error > 0) return std::min(opt.rays, std::max(16u, opt.rays / 16));
    // Guided with a fixed budget: a uniform quarter, then the rest in one guided batch. Each batch
    // is stratified on its own, so every split costs stratification; one split is what guiding needs.
    if (opt.guiding > 0) return std::min(opt.rays, std::max(16u, opt.rays / 4));
    return opt.rays;
}

std::uint32_t next_batch_size(const BakeOptions& opt, const ProbeAccumulator& acc, std::uint32_t taken) {
    if (taken >= opt.rays) return 0;
    if (!(opt.target_error > 0)) return opt.rays - taken;
    const auto now = acc.finish();
    if (!(now.t.Y > 0) || std::sqrt(now.luma_variance_of_mean) <= opt.target_error * now.t.Y) return 0;
    return std::min(taken, opt.rays - taken);
}

void add_probe_sample(ProbeAccumulator& acc, GuidingFit* fit, const ProbeDirectionSampler& dirs, const ProbeSample& s,
                      std::vector<ProbeAccumulator::Term>& terms) {
    // The probe ray's own first-vertex emission and the light samples share the directions they
    // can both produce: power-heuristic MIS with the rays' density.
    terms.clear();
    terms.emplace_back(s.L + s.emitted * power_heuristic(s.pdf, s.light_pdf), s.d, s.w);
    for (std::size_t l = 0; l < s.light_count; ++l) {
        const LightSample& ls = s.lights[l];
        terms.emplace_back(ls.Le, ls.wi, double(power_heuristic(ls.pdf, dirs.pdf(ls.wi))) / double(ls.pdf));
    }
    const std::size_t sampled = terms.size();
    for (std::size_t l = 0; l < s.direct_count; ++l) terms.emplace_back(s.direct[l].E, s.direct[l].dir, 1.0);
    if (acc.add_sample(terms.data(), terms.size(), sampled) && fit) {
        double ys = 0; // this sample's luma estimate from its sampled terms
        for (std::size_t i = 0; i < sampled; ++i) {
            const double y = luma(terms[i].L) * terms[i].w;
            fit->v += terms[i].d * y;
            ys += y;
        }
        fit->Y += ys;
        fit->Y2 += ys * ys;
    }
}

ProbeDirectionSampler batch_directions(const BakeOptions& opt, std::uint64_t key, std::uint32_t batch, std::uint32_t count,
                                       const GuidingFit& fit) {
    Rng rot_rng(key, 1 + (std::uint64_t(batch) << 40));
    const Rotation R = random_rotation(rot_rng);
    if (!(opt.guiding > 0) || batch == 0) return ProbeDirectionSampler(R, count);
    const double s1 = rot_rng.next_double(), s2 = rot_rng.next_double(); // in this order
    return ProbeDirectionSampler(R, count, fit_guiding_lobe(fit.v, fit.Y, fit.Y2), opt.guiding, s1, s2);
}

// --- ProbeEstimator ------------------------------------------------------------------------------

ProbeAccumulator::Result ProbeEstimator::estimate(const Vec3f& pos, std::uint64_t key) {
    ProbeAccumulator acc;
    GuidingFit fit;
    std::uint32_t taken = first_batch_size(opt_);
    run_batch(pos, key, 0, taken, 0, acc, fit);
    for (std::uint32_t batch = 1;; ++batch) {
        const std::uint32_t more = next_batch_size(opt_, acc, taken);
        if (more == 0) break;
        run_batch(pos, key, taken, more, batch, acc, fit);
        taken += more;
    }
    return acc.finish();
}

void ProbeEstimator::run_batch(const Vec3f& pos, std::uint64_t key, std::uint32_t first_sample, std::uint32_t count, std::uint32_t batch,
                               ProbeAccumulator& acc, GuidingFit& fit) {
    const Integrator& integ = integ_;
    const ProbeDirectionSampler dirs = batch_directions(opt_, key, batch, count, fit);
    // Each sample's probe-level environment sample is drawn first from its stream, one sample
    // ahead, so the table lookups overlap the previous sample's path. Two slots used in turn (this
    // sample's and the next's): swapping an index instead of copying the structs, whose
    // field-by-field stores and whole-struct reloads stalled store-to-load forwarding.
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
        env.resolve(cur.env_pick);
        env.resolve(cur.vertex_pick);
        if (k + 1 < count) prepare(slots[(k + 1) & 1], s + 1);
        ProbeSample ps{};
        dirs.sample(k, ps.d, ps.pdf, ps.w);
        // A path escaping to a map leaves its lookup pending until after the light samples'
        // shadow rays, which hide the texel's cache miss.
        FirstHit first;
        EscapeLookup escape;
        Vec3f L = integ.radiance(pos, ps.d, rng, 0.0f, &first, &cur.vertex_pick, &escape);
        lights_.clear();
        integ.light_samples(pos, cur.env_pick, rng, lights_);
        direct_.clear();
        integ.direct_lights(pos, rng, direct_);
        if (escape.pending) L = L + integ.finish_escape(escape, &first);
        ps.L = L;
        ps.emitted = first.emitted;
        ps.light_pdf = first.light_pdf;
        ps.lights = lights_.data(), ps.light_count = lights_.size();
        ps.direct = direct_.data(), ps.direct_count = direct_.size();
        add_probe_sample(acc, opt_.guiding > 0 ? &fit : nullptr, dirs, ps, terms_);
    }
}

// --- GroupEstimator ------------------------------------------------------------------------------

void GroupEstimator::estimate(const Vec3f* pos, const std::uint64_t* keys, std::size_t n, ProbeAccumulator::Result* out) {
    probes_.assign(n, Probe{});
    for (Probe& p : probes_) p.next = first_batch_size(opt_);
    for (std::uint32_t batch = 0;; ++batch) {
        if (batch > 0) {
            bool any = false;
            for (Probe& p : probes_) any |= (p.next = next_batch_size(opt_, p.acc, p.taken)) > 0;
            if (!any) break;
        }
        trace_round(pos, keys, n, batch);
    }
    for (std::size_t p = 0; p < n; ++p) out[p] = probes_[p].acc.finish();
}

void GroupEstimator::trace_round(const Vec3f* pos, const std::uint64_t* keys, std::size_t n, std::uint32_t batch) {
    wave_.clear();
    batches_.resize(n);
    sample_.clear();
    for (std::size_t p = 0; p < n; ++p) {
        Batch& b = batches_[p];
        const Probe& pr = probes_[p];
        b.first_slot = wave_.size();
        if (pr.next == 0) continue;
        b.dirs = batch_directions(opt_, keys[p], batch, pr.next, pr.fit);
        for (std::uint32_t k = 0; k < pr.next; ++k) {
            Rng rng(keys[p], 2 + std::uint64_t(pr.taken + k));
            EnvironmentLight::Pick env_pick, vertex_pick;
            integ_.pick_environment(rng, env_pick);
            integ_.pick_environment_nee(rng, vertex_pick);
            SampleDir sd;
            b.dirs.sample(k, sd.d, sd.pdf, sd.w);
            sample_.push_back(sd);
            wave_.add(pos[p], sd.d, rng, env_pick, vertex_pick);
        }
    }
    wave_.run();
    for (std::size_t p = 0; p < n; ++p) {
        const Batch& b = batches_[p];
        Probe& pr = probes_[p];
        for (std::uint32_t slot = b.first_slot; slot < b.first_slot + pr.next; ++slot) {
            const ProbeWavefront::SampleResult& r = wave_.result(slot);
            const SampleDir& sd = sample_[slot];
            const ProbeSample ps{sd.d, sd.pdf, sd.w, r.L, r.emitted, r.light_pdf, r.lights, r.light_count, wave_.direct(slot), r.direct_count};
            add_probe_sample(pr.acc, opt_.guiding > 0 ? &pr.fit : nullptr, b.dirs, ps, terms_);
        }
        pr.taken += pr.next;
    }
}

} // namespace tprobe
