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

void EmitterBatch::add(const LightSample& ls) {
    const double w = 1.0 / double(ls.pdf);
    const Vec3d Le(ls.Le), wi(ls.wi);
    const TVectord t = encode_sample(Le, wi, w);
    double y[9]; // the direction's basis, once for both sums
    sh::eval_basis9(wi, y);
    accumulate(drawn_t, t);
    sh_add_basis(drawn_sh, Le, y, w);
    ++drawn;
    if (!ls.visible) return;
    accumulate(visible_t, t);
    sh_add_basis(visible_sh, Le, y, w);
    ++visible;
}

void EmitterBatch::finish(const TVectord& unoccluded_t, const SHL2RGB<double>& unoccluded_sh, ProbeAccumulator& acc, bool zero_luma) const {
    if (visible == 0) return;
    const bool unshadowed = drawn >= 2 && visible == drawn;
    if (!unshadowed) acc.move_to_sampled(visible_t);
    if (drawn < 2) return;
    // sum_j f_-j C_j = visible U - (visible sum_all T_j - sum_visible T_j) / (n - 1).
    const double k = double(visible), inv = 1.0 / double(drawn - 1);
    TVectord c = scale(unoccluded_t, k);
    accumulate(c, drawn_t, -k * inv);
    accumulate(c, visible_t, inv);
    if (zero_luma) c.Y = 0; // zero up to rounding: every drawn term's luma is the table's total
    SHL2RGB<double> c_sh{};
    for (int i = 0; i < 9; ++i)
        c_sh.c[i] = unoccluded_sh.c[i] * k - drawn_sh.c[i] * (k * inv) + visible_sh.c[i] * inv;
    acc.add_batch_part(c, c_sh, unshadowed);
}

namespace {
// Each light group's share of an accepted sample, to its layer: the sample's terms (`terms`, with
// their groups in layers.term_group; the first is the path's) split by group, the path's radiance
// by its group_L, every other term whole to its group, in the same order and parts (sampled before
// `sampled`, emitters' exact before `emitters_to`, then the delta lights).
void add_layer_samples(LayerState& layers, const ProbeSample& s, float path_mis, const std::vector<ProbeAccumulator::Term>& terms,
                       std::size_t sampled, std::size_t emitters_to) {
    std::vector<ProbeAccumulator::Term>& own = layers.terms;
    for (std::size_t g = 0; g < layers.acc.size(); ++g) {
        own.clear();
        Vec3f path = s.group_L[g];
        if (s.emitted_group == g) path += s.emitted * path_mis;
        if (path.x > 0 || path.y > 0 || path.z > 0) own.emplace_back(path, s.d, s.w);
        std::size_t own_sampled = own.size(), own_emitters_to = own.size();
        for (std::size_t i = 1; i < terms.size(); ++i) {
            if (layers.term_group[i] != g) continue;
            own.push_back(terms[i]);
            own_sampled += i < sampled, own_emitters_to += i < emitters_to;
        }
        layers.acc[g].add_sample(own.data(), own.size(), own_sampled, own_emitters_to);
        for (std::size_t l = 0; l < s.light_count; ++l)
            if (!s.lights[l].mis) {
                if (s.lights[l].group == g)
                    layers.emitters[g].add(s.lights[l]);
                else
                    layers.emitters[g].count(s.lights[l]);
            }
    }
}
} // namespace

void add_probe_sample(ProbeAccumulator& acc, GuidingFit* fit, EmitterBatch& emitters, const ProbeDirectionSampler& dirs,
                      const ProbeSample& s, std::vector<ProbeAccumulator::Term>& terms, LayerState* layers) {
    // The probe ray's own first-vertex emission and the light samples share the directions they
    // can both produce: power-heuristic MIS with the rays' density. Solid-angle emitter samples
    // are their directions' only technique and, with the delta lights, the exact part.
    terms.clear();
    const float path_mis = power_heuristic(s.pdf, s.light_pdf);
    terms.emplace_back(s.L + s.emitted * path_mis, s.d, s.w);
    for (std::size_t l = 0; l < s.light_count; ++l) {
        const LightSample& ls = s.lights[l];
        if (ls.mis) terms.emplace_back(ls.Le, ls.wi, double(power_heuristic(ls.pdf, dirs.pdf(ls.wi))) / double(ls.pdf));
    }
    const std::size_t sampled = terms.size();
    for (std::size_t l = 0; l < s.light_count; ++l) {
        const LightSample& ls = s.lights[l];
        if (!ls.mis && ls.visible) terms.emplace_back(ls.Le, ls.wi, 1.0 / double(ls.pdf));
    }
    const std::size_t emitters_to = terms.size();
    for (std::size_t l = 0; l < s.direct_count; ++l)
        terms.emplace_back(s.direct[l].E, s.direct[l].dir, 1.0);
    if (layers) { // the terms' groups, in the order above (the path's, first, is split by group_L)
        std::vector<std::uint8_t>& g = layers->term_group;
        g.assign(1, 0);
        for (std::size_t l = 0; l < s.light_count; ++l)
            if (s.lights[l].mis) g.push_back(s.lights[l].group);
        for (std::size_t l = 0; l < s.light_count; ++l)
            if (!s.lights[l].mis && s.lights[l].visible) g.push_back(s.lights[l].group);
        for (std::size_t l = 0; l < s.direct_count; ++l)
            g.push_back(s.direct[l].group);
    }
    if (!acc.add_sample(terms.data(), terms.size(), sampled, emitters_to)) return;
    for (std::size_t l = 0; l < s.light_count; ++l)
        if (!s.lights[l].mis) emitters.add(s.lights[l]);

    if (fit) {
        double ys = 0; // this sample's luma estimate from its sampled terms
        for (std::size_t i = 0; i < sampled; ++i) {
            const double y = luma(terms[i].L) * terms[i].w;
            fit->v += terms[i].d * y;
            ys += y;
        }
        fit->Y += ys;
        fit->Y2 += ys * ys;
    }
    if (layers) add_layer_samples(*layers, s, path_mis, terms, sampled, emitters_to);
}

EmitterShift batch_emitter_shift(std::uint64_t key, std::uint32_t batch) {
    Rng rng(key, (1 + (std::uint64_t(batch) << 40)) | (1ull << 39));
    EmitterShift s;
    s.u = rng.next_double();
    s.v = rng.next_double();
    return s;
}

EmitterDraw emitter_draw(const ProbeEmitters& table, const EmitterShift& shift, std::uint32_t k, std::uint32_t count) {
    EmitterDraw d;
    d.table = &table;
    shifted_fibonacci_lattice(k, count, shift.u, shift.v, d.u, d.v);
    return d;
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

ProbeEstimator::ProbeEstimator(const Integrator& integ, const BakeOptions& opt)
    : integ_(integ), opt_(opt), groups_(layer_groups(integ, opt)) {
    emitters_.group_unoccluded_t.resize(groups_);
    emitters_.group_unoccluded_sh.resize(groups_);
    group_L_.resize(groups_);
}

ProbeAccumulator::Result ProbeEstimator::estimate(const Vec3f& pos, std::uint64_t key) {
    ProbeAccumulator acc;
    GuidingFit fit;
    layers_.reset(groups_);
    integ_.probe_emitters(pos, emitters_);
    std::uint32_t taken = first_batch_size(opt_);
    run_batch(pos, key, 0, taken, 0, acc, fit);
    for (std::uint32_t batch = 1;; ++batch) {
        const std::uint32_t more = next_batch_size(opt_, acc, taken);
        if (more == 0) break;
        run_batch(pos, key, taken, more, batch, acc, fit);
        taken += more;
    }
    layer_results_.resize(groups_);
    for (std::size_t g = 0; g < groups_; ++g)
        layer_results_[g] = layers_.acc[g].finish();
    return acc.finish();
}

void ProbeEstimator::run_batch(const Vec3f& pos, std::uint64_t key, std::uint32_t first_sample, std::uint32_t count, std::uint32_t batch,
                               ProbeAccumulator& acc, GuidingFit& fit) {
    const Integrator& integ = integ_;
    const ProbeDirectionSampler dirs = batch_directions(opt_, key, batch, count, fit);
    const EmitterShift shift = batch_emitter_shift(key, batch);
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
    EmitterBatch emitter_batch;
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
        std::fill(group_L_.begin(), group_L_.end(), Vec3f{});
        Vec3f* group_L = groups_ ? group_L_.data() : nullptr;
        Vec3f L = integ.radiance(pos, ps.d, rng, 0.0f, &first, &cur.vertex_pick, &escape, group_L);
        lights_.clear();
        const EmitterDraw draw = emitter_draw(emitters_, shift, k, count);
        integ.light_samples(pos, cur.env_pick, rng, lights_, &draw);
        direct_.clear();
        integ.direct_lights(pos, rng, direct_);
        if (escape.pending) {
            const Vec3f e = integ.finish_escape(escape, &first);
            L = L + e;
            if (group_L) group_L[integ.environment_group()] += e;
        }
        ps.L = L;
        ps.group_L = group_L;
        ps.emitted_group = first.group;
        // Emitters sampled in their solid angle are that sample's alone: the ray's hit adds nothing.
        ps.emitted = first.emitter && emitters_.active ? Vec3f{} : first.emitted;
        ps.light_pdf = first.light_pdf;
        ps.lights = lights_.data(), ps.light_count = lights_.size();
        ps.direct = direct_.data(), ps.direct_count = direct_.size();
        add_probe_sample(acc, opt_.guiding > 0 ? &fit : nullptr, emitter_batch, dirs, ps, terms_, groups_ ? &layers_ : nullptr);
    }
    emitter_batch.finish(emitters_, acc);
    if (groups_) layers_.finish_batch(emitters_);
}

// --- GroupEstimator ------------------------------------------------------------------------------

GroupEstimator::GroupEstimator(const Integrator& integ, const BakeOptions& opt)
    : integ_(integ), opt_(opt), wave_(integ, opt.layers), groups_(layer_groups(integ, opt)) {}

void GroupEstimator::estimate(const Vec3f* pos, const std::uint64_t* keys, std::size_t n, ProbeAccumulator::Result* out) {
    probes_.assign(n, Probe{});
    for (Probe& p : probes_) {
        p.next = first_batch_size(opt_);
        p.layers.reset(groups_);
    }
    if (emitters_.size() < n) emitters_.resize(n);
    for (std::size_t p = 0; p < n; ++p) {
        emitters_[p].group_unoccluded_t.resize(groups_);
        emitters_[p].group_unoccluded_sh.resize(groups_);
        integ_.probe_emitters(pos[p], emitters_[p]);
    }
    for (std::uint32_t batch = 0;; ++batch) {
        if (batch > 0) {
            bool any = false;
            for (Probe& p : probes_)
                any |= (p.next = next_batch_size(opt_, p.acc, p.taken)) > 0;
            if (!any) break;
        }
        trace_round(pos, keys, n, batch);
    }
    layer_results_.resize(n * groups_);
    for (std::size_t p = 0; p < n; ++p) {
        out[p] = probes_[p].acc.finish();
        for (std::size_t g = 0; g < groups_; ++g)
            layer_results_[p * groups_ + g] = probes_[p].layers.acc[g].finish();
    }
}

const Vec3f* GroupEstimator::fibonacci_points(std::uint32_t n) {
    for (const auto& [count, points] : fibonacci_)
        if (count == n) return points.data();
    if (fibonacci_.size() >= 16) fibonacci_.clear(); // variance-driven batches use a few sizes; never grow unbounded
    std::vector<Vec3f> points(n);
    for (std::uint32_t j = 0; j < n; ++j)
        points[j] = spherical_fibonacci<float>(j, n);
    fibonacci_.emplace_back(n, std::move(points));
    return fibonacci_.back().second.data();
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
        const Vec3f* uniform = fibonacci_points(b.dirs.uniform_count());
        const EmitterShift shift = batch_emitter_shift(keys[p], batch);
        for (std::uint32_t k = 0; k < pr.next; ++k) {
            Rng rng(keys[p], 2 + std::uint64_t(pr.taken + k));
            EnvironmentLight::Pick env_pick, vertex_pick;
            integ_.pick_environment(rng, env_pick);
            integ_.draw_environment_nee(rng, vertex_pick); // its tables read by the wavefront, where it is used
            SampleDir sd;
            b.dirs.sample(k, uniform, sd.d, sd.pdf, sd.w);
            sample_.push_back(sd);
            // Without an active table the draw is never read (the path samples emitters by area).
            const EmitterDraw draw = emitters_[p].active ? emitter_draw(emitters_[p], shift, k, pr.next) : EmitterDraw{};
            wave_.add(pos[p], sd.d, rng, env_pick, vertex_pick, draw);
        }
    }
    wave_.run();
    for (std::size_t p = 0; p < n; ++p) {
        const Batch& b = batches_[p];
        Probe& pr = probes_[p];
        EmitterBatch emitter_batch;
        for (std::uint32_t slot = b.first_slot; slot < b.first_slot + pr.next; ++slot) {
            const ProbeWavefront::SampleResult& r = wave_.result(slot);
            const SampleDir& sd = sample_[slot];
            const Vec3f emitted = r.emitter && emitters_[p].active ? Vec3f{} : r.emitted; // as ProbeEstimator
            const ProbeSample ps{sd.d,
                                 sd.pdf,
                                 sd.w,
                                 r.L,
                                 emitted,
                                 r.light_pdf,
                                 r.lights,
                                 r.light_count,
                                 wave_.direct(slot),
                                 r.direct_count,
                                 groups_ ? wave_.group_radiance(slot) : nullptr,
                                 r.emitted_group};
            add_probe_sample(pr.acc, opt_.guiding > 0 ? &pr.fit : nullptr, emitter_batch, b.dirs, ps, terms_,
                             groups_ ? &pr.layers : nullptr);
        }
        if (pr.next > 0) {
            emitter_batch.finish(emitters_[p], pr.acc);
            if (groups_) pr.layers.finish_batch(emitters_[p]);
        }
        pr.taken += pr.next;
    }
}

} // namespace tprobe
