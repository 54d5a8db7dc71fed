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
    std::uint64_t rejected = 0;

    // Adds a sample; non-finite or negative radiance is rejected and counted, never stored.
    bool add(const Vec3d& L, const Vec3d& d, double inv_pdf) {
        if (!isfinite(L) || !std::isfinite(inv_pdf) || L.x < 0 || L.y < 0 || L.z < 0 || inv_pdf < 0) {
            ++rejected;
            return false;
        }
        accumulate(t, encode_sample(L, d, inv_pdf));
        sh_project_add(sh, L, d, inv_pdf);
        luma.add(tprobe::luma(L) * inv_pdf);
        return true;
    }
    void merge(const ProbeAccumulator& o) {
        accumulate(t, o.t);
        sh += o.sh;
        luma.merge(o.luma);
        rejected += o.rejected;
    }
    std::uint64_t count() const { return luma.n; }

    struct Result {
        TVectord t{};
        SHL2RGB<double> sh{};
        std::uint64_t samples = 0, rejected = 0;
        double luma_variance_of_mean = 0; // measured, Welford
        double seed_variance_of_mean = 0; // the seed's T-only lower bound
    };
    Result finish() const {
        Result r;
        r.samples = count();
        r.rejected = rejected;
        if (r.samples == 0) return r;
        const double inv_n = 1.0 / double(r.samples);
        r.t = scale(t, inv_n);
        r.sh = sh * inv_n;
        r.luma_variance_of_mean = luma.variance_of_mean();
        r.seed_variance_of_mean = tprobe::seed_variance_of_mean(r.t, r.samples);
        return r;
    }
};

} // namespace tprobe
