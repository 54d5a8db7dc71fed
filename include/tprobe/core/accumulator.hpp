// tprobe: everything a probe learns from its samples, accumulated in double from the same rays.
#pragma once

#include "sh.hpp"
#include "tvector.hpp"
#include "variance.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

// A probe's Monte Carlo state. Each sample is an estimate of radiance L (RGB, W m^-2 sr^-1) from
// unit direction d with inverse pdf 1/p (4pi for uniform sphere sampling). Sums are kept undivided
// so batches can be added later (adaptive sampling, resume); finish() divides by the count.
struct ProbeAccumulator {
    TVectord t{};
    SHL2RGB<double> sh{};
    Welford luma{}; // of the per-sample luma estimate Y_i = luma(L) / p
    // Of the per-sample estimate of v, X_i = sum over the sample's terms of luma(L) w d. The
    // samples' directions form one rotated spherical-Fibonacci set per batch, not independent
    // draws; treating them as independent makes this an over-estimate of the mean's variance
    // (never the under-estimate that would let the denoiser blend across real gradients). A delta
    // light's term is the same in every sample and adds nothing, unlike in the T-only bound (an
    // emitter's solid-angle terms vary with their direction even where the batch's control
    // variate makes v exact, so there this over-estimates v's variance).
    WelfordVec3 dir{};
    // The exact part of the estimate (also in t), which the denoiser leaves out of its filter: the
    // delta lights' terms, and the emitters' direct light where the probe estimator's control
    // variate makes it exact (add_batch_part).
    TVectord delta_t{};
    TVectord emitter_t{}; // the emitters' share of delta_t (the rest is the delta lights')
    std::uint64_t rejected = 0;
    // Some emitter light stayed in the sampled part (a batch saw the emitters in penumbra, or a
    // batch of one saw them): there, unlike at unshadowed or fully shadowed probes, the sampled
    // part holds direct light, which the denoiser must not compare with a neighbour's indirect.
    bool emitters_sampled = false;

    // One term of a sample: radiance L from unit direction d with weight w (1/pdf for a sampled
    // direction, 1 for the exact irradiance of a delta light).
    struct Term {
        Vec3d L, d;
        double w;
        Term(const Vec3d& L_, const Vec3d& d_, double w_) : L(L_), d(d_), w(w_) {}
        // From float radiance and direction, widened in place (no temporary to copy).
        Term(const Vec3f& L_, const Vec3f& d_, double w_) : L(L_), d(d_), w(w_) {}
    };
    static bool term_ok(const Term& e) { return isfinite(e.L) && std::isfinite(e.w) && e.L.x >= 0 && e.L.y >= 0 && e.L.z >= 0 && e.w >= 0; }
    // Adds one sample made of several terms (a path-traced ray, light samples, the delta lights
    // seen from the probe); terms [delta_from, n) go to the exact part (the delta lights, and the
    // visible solid-angle emitter samples, which the batch may move back: move_to_sampled), of
    // them [delta_from, emitters_to) are the emitters'. A sample with any non-finite or negative
    // term is rejected whole and counted.
    bool add_sample(const Term* terms, std::size_t n, std::size_t delta_from = ~std::size_t(0), std::size_t emitters_to = 0) {
        for (std::size_t i = 0; i < n; ++i)
            if (!term_ok(terms[i])) {
                ++rejected;
                return false;
            }
        double y = 0;
        Vec3d x{};
        for (std::size_t i = 0; i < n; ++i) {
            const TVectord e = encode_sample(terms[i].L, terms[i].d, terms[i].w);
            accumulate(t, e);
            sh_project_add(sh, terms[i].L, terms[i].d, terms[i].w);
            if (i >= delta_from) accumulate(delta_t, e);
            if (i >= delta_from && i < emitters_to) accumulate(emitter_t, e);
            y += tprobe::luma(terms[i].L) * terms[i].w;
            x += e.v;
        }
        luma.add(y);
        dir.add(x);
        return true;
    }
    // Adds a part known for the whole batch rather than per sample (the probe estimator's control
    // variate): `part` and `part_sh` are sums over the batch's samples, like the terms'. Its Y is
    // zero by construction, so the variances are unchanged. `exact`: it also joins the exact part.
    void add_batch_part(const TVectord& part, const SHL2RGB<double>& part_sh, bool exact) {
        accumulate(t, part);
        sh += part_sh;
        if (exact) accumulate(delta_t, part), accumulate(emitter_t, part);
    }
    // Moves terms that add_sample put in the exact part (`part`, their sum) back to the sampled
    // part, where the batch shows they are not exact (an emitter seen in penumbra).
    void move_to_sampled(const TVectord& part) {
        accumulate(delta_t, part, -1.0);
        accumulate(emitter_t, part, -1.0);
        emitters_sampled = true;
    }
    // Adds a sample; non-finite or negative radiance is rejected and counted, never stored.
    bool add(const Vec3d& L, const Vec3d& d, double inv_pdf) {
        const Term e{L, d, inv_pdf};
        return add_sample(&e, 1);
    }
    void merge(const ProbeAccumulator& o) {
        accumulate(t, o.t);
        sh += o.sh;
        luma.merge(o.luma);
        dir.merge(o.dir);
        accumulate(delta_t, o.delta_t);
        accumulate(emitter_t, o.emitter_t);
        rejected += o.rejected;
        emitters_sampled = emitters_sampled || o.emitters_sampled;
    }
    std::uint64_t count() const { return luma.n; }

    struct Result {
        TVectord t{};
        SHL2RGB<double> sh{};
        std::uint64_t samples = 0, rejected = 0;
        double luma_variance_of_mean = 0;   // measured, Welford
        double t_only_variance_of_mean = 0; // the T-only lower bound
        double v_variance_of_mean = 0;      // measured trace variance of the mean of v (Welford over X_i)
        TVectord delta_t{};                 // the exact part of t (delta lights; emitters seen unshadowed)
        TVectord emitter_t{};               // the emitters' share of delta_t
        bool emitters_sampled = false;      // emitter light in the sampled part (penumbra)
    };
    Result finish() const {
        Result r;
        r.samples = count();
        r.rejected = rejected;
        r.emitters_sampled = emitters_sampled;
        if (r.samples == 0) return r;
        const double inv_n = 1.0 / double(r.samples);
        r.t = scale(t, inv_n);
        r.sh = sh * inv_n;
        r.luma_variance_of_mean = luma.variance_of_mean();
        r.t_only_variance_of_mean = tprobe::t_only_variance_of_mean(r.t, r.samples);
        r.v_variance_of_mean = dir.variance_of_mean();
        r.delta_t = scale(delta_t, inv_n);
        r.emitter_t = scale(emitter_t, inv_n);
        return r;
    }
};

} // namespace tprobe
