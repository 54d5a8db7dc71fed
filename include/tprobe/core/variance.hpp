// tprobe: per-probe variance estimates.
#pragma once

#include "tvector.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

// Welford's running mean and variance (numerically stable one-pass; Welford 1962, Knuth TAOCP 2).
struct Welford {
    std::uint64_t n = 0;
    double mean = 0, m2 = 0;

    void add(double x) {
        ++n;
        const double d = x - mean;
        mean += d / double(n);
        m2 += d * (x - mean);
    }
    // Chan et al.'s pairwise combination, so batches can be merged exactly once per probe.
    void merge(const Welford& o) {
        if (o.n == 0) return;
        if (n == 0) {
            *this = o;
            return;
        }
        const double nt = double(n + o.n);
        const double d = o.mean - mean;
        mean += d * double(o.n) / nt;
        m2 += o.m2 + d * d * double(n) * double(o.n) / nt;
        n += o.n;
    }
    // Unbiased sample variance of one sample; clamped at 0 against rounding.
    double sample_variance() const { return n > 1 && m2 > 0 ? m2 / double(n - 1) : 0.0; }
    // Variance of the mean of the n samples (what a probe's stored value carries).
    double variance_of_mean() const { return n > 0 ? sample_variance() / double(n) : 0.0; }
};

// Welford over vectors, keeping the trace of the covariance: sum |x_i - mean|^2 in m2. Merges
// exactly like the scalar one, so the estimate does not depend on how batches are split.
struct WelfordVec3 {
    std::uint64_t n = 0;
    Vec3d mean{};
    double m2 = 0;

    void add(const Vec3d& x) {
        ++n;
        const Vec3d d = x - mean;
        mean += d / double(n);
        m2 += dot(d, x - mean);
    }
    void merge(const WelfordVec3& o) {
        if (o.n == 0) return;
        if (n == 0) {
            *this = o;
            return;
        }
        const double nt = double(n + o.n);
        const Vec3d d = o.mean - mean;
        mean += d * (double(o.n) / nt);
        m2 += o.m2 + dot(d, d) * double(n) * double(o.n) / nt;
        n += o.n;
    }
    // Unbiased trace of one sample's covariance, and of the mean's; clamped at 0 against rounding.
    double sample_variance() const { return n > 1 && m2 > 0 ? m2 / double(n - 1) : 0.0; }
    double variance_of_mean() const { return n > 0 ? sample_variance() / double(n) : 0.0; }
};

// The T-only variance estimate (the T-vector proposal's "Variance Estimation", docs/tvector.md).
// Let X_i = (L_i / pdf_i) d_i be the per-sample estimator of v, with |X_i| = Y-estimate Y_i, and let
// Y and v be the stored means. Then the total (trace) variance of X is
//     E|X|^2 - |E X|^2 = E[Y_i^2] - |v|^2 >= (E Y_i)^2 - |v|^2 = Y^2 - |v|^2     (Jensen),
// with equality when every sample carries the same luma. So the proposal's (Y/n)^2 - |v/n|^2 (on sums)
// is a LOWER BOUND on the per-sample trace variance of the direction-weighted estimator; dividing by
// n bounds the variance of the probe's mean v. It measures directional spread, not luma noise: a
// uniform sky has zero luma variance yet the largest bound (Y^2). Computed in double (Y^2 of a 1e30
// sun does not fit a float). Clamped at 0.
inline double t_only_variance_per_sample(const TVectord& t) {
    const double r = length(t.v);
    const double d = (t.Y - r) * (t.Y + r);
    return d > 0 ? d : 0.0;
}
inline double t_only_variance_of_mean(const TVectord& t, std::uint64_t n) {
    return n > 0 ? t_only_variance_per_sample(t) / double(n) : 0.0;
}

} // namespace tprobe
