// tprobe: guided sampling of probe rays (docs/tvector.md, "Guided sampling"). A von Mises-Fisher
// lobe around the direction a probe's light comes from, mixed with uniform sphere sampling
// (a defensive mixture), and the per-batch direction sampler the probe estimators share.
// Pure functions of their arguments; double inside.
#pragma once

#include "sampling.hpp"
#include "vec3.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

// The largest guided share of a batch's rays: the uniform part keeps at least this much (the
// defensive mixture's floor alpha >= 0.1, below).
constexpr double kMaxGuiding = 0.9;

// --- The von Mises-Fisher lobe on the sphere -----------------------------------------------------
// p(d) = C(k) exp(k (mu.d)), C(k) = k / (4 pi sinh k) (Fisher 1953; Mardia and Jupp, Directional
// Statistics, 2000, eq. 9.3.4 with p = 3). With t = mu.d and dOmega = dt dphi,
// integral = 2 pi C(k) (e^k - e^-k) / k = 1. Written as k / (2 pi (1 - e^-2k)) exp(k (t - 1)) so
// that nothing overflows for large k; -expm1(-2k) keeps 1 - e^-2k exact for small k.

// The density as a function of the cosine t = mu.d (k > 0).
inline double vmf_pdf_cos(double kappa, double t) {
    return kappa / (2 * kPi * -std::expm1(-2 * kappa)) * std::exp(kappa * (t - 1));
}
inline double vmf_pdf(const Vec3d& axis, double kappa, const Vec3d& d) {
    return vmf_pdf_cos(kappa, dot(axis, d));
}

// Inverse-CDF sampling of t (Jakob 2012, "Numerically stable sampling of the von Mises-Fisher
// distribution on S^2"): the marginal density of t is k e^{k(t-1)} / (1 - e^-2k) on [-1, 1], its CDF
// F(t) = (e^{k(t-1)} - e^-2k) / (1 - e^-2k); solving F(t) = 1 - u for u in [0, 1) gives
//     t = 1 + log(1 - u (1 - e^-2k)) / k,
// with log1p and expm1 so that u near 0 (t near 1, where the lobe's mass is) loses nothing.
// u = 0 gives t = 1 exactly; u -> 1 gives t -> -1.
inline double vmf_sample_cos(double kappa, double u) {
    const double t = 1 + std::log1p(u * std::expm1(-2 * kappa)) / kappa;
    return t < -1 ? -1.0 : (t > 1 ? 1.0 : t);
}
// A direction from (u1, u2) in [0, 1)^2: t from u1 as above, the azimuth 2 pi u2 about the axis
// (the density does not depend on it), in the orthonormal basis of sampling.hpp.
inline Vec3d vmf_sample(const Vec3d& axis, double kappa, double u1, double u2) {
    const double t = vmf_sample_cos(kappa, u1);
    const double r = std::sqrt(clamp_non_negative(1 - t * t));
    const double phi = 2 * kPi * u2;
    return to_world(Vec3d{r * std::cos(phi), r * std::sin(phi), t}, axis);
}

// The lobe's mean cosine E[mu.d] = coth k - 1/k (the mean resultant length of the vMF on S^2,
// Mardia and Jupp eq. 9.3.9: A_3(k) = coth k - 1/k, the Langevin function). For k < 1e-3 its series
// k/3 - k^3/45 (the closed form cancels catastrophically there); for large k, coth k written with
// e^-2k so it stays finite.
inline double vmf_mean_cosine(double kappa) {
    if (kappa < 1e-3) return kappa / 3 - kappa * kappa * kappa / 45;
    const double e = std::exp(-2 * kappa);
    return (1 + e) / (1 - e) - 1 / kappa;
}

// The k whose mean cosine is rbar (0 < rbar < 1): the inverse of the Langevin function. It is
// increasing, so 80 bisection steps on log k over [1e-4, 1e4] pin k to double precision in a fixed,
// data-independent number of steps (no iteration count that could differ between builds).
// Banerjee et al. (2005) approximate it by rbar (3 - rbar^2) / (1 - rbar^2); the exact inverse is
// used here so that the fitted lobe has exactly the measured mean cosine.
inline double vmf_kappa_from_mean_cosine(double rbar) {
    if (!(rbar > 0)) return 0;
    double lo = std::log(1e-4), hi = std::log(1e4);
    for (int i = 0; i < 80; ++i) {
        const double mid = 0.5 * (lo + hi);
        (vmf_mean_cosine(std::exp(mid)) < rbar ? lo : hi) = mid;
    }
    return std::exp(0.5 * (lo + hi));
}

// The defensive mixture (Hesterberg 1995): with probability alpha a uniform direction (1/4pi),
// otherwise the lobe, p_mix = alpha / 4pi + (1 - alpha) p_lobe. Because p_mix >= alpha / 4pi, the
// weight f / p_mix is at most 1/alpha times the uniform one: the variance stays within a factor
// 1/alpha of uniform sampling's (plus the squared mean) whatever the lobe.
inline double mixture_pdf(double alpha, double lobe_pdf) {
    return alpha * (1 / (4 * kPi)) + (1 - alpha) * lobe_pdf;
}

// --- Fitting the lobe to a probe's T-vector ------------------------------------------------------
// A lobe, or none (kappa == 0: sample uniformly).
struct GuidingLobe {
    Vec3d axis{0, 0, 1};
    double kappa = 0;
    bool valid() const { return kappa > 0; }
};

// From the T-vector (v, Y) of a set of samples, v = sum I_i d_i, Y = sum I_i: v/|v| is the mean
// direction of the light, R = |v|/Y its mean cosine about that direction. The vMF with the same
// mean direction and mean cosine (k = A_3^-1(rho), the maximum-likelihood fit of a vMF to
// directions weighted by I_i; Mardia and Jupp 10.3.1) is the lobe.
// R is biased upwards by the samples' own noise: n isotropic directions with weights I_i have
// E[R^2] = sum I_i^2 / (sum I_i)^2 = 1 / n_eff, and in general E[R^2] ~ rho^2 + (1 - rho^2) / n_eff
// (Mardia and Jupp 10.4.1 for equal weights), so rho^2 = (n_eff R^2 - 1) / (n_eff - 1) with
// n_eff = (sum I_i)^2 / sum I_i^2 (Kish's effective sample size; `y2` is sum I_i^2). Without it a
// batch whose light came through one sample would fit the narrowest lobe towards that sample.
// Nearly isotropic light (rho below min_mean_cosine) gets no lobe: the uniform part already
// samples it well. k is capped at max_kappa (about a 14 degree lobe at 50).
inline GuidingLobe fit_guiding_lobe(const Vec3d& v, double Y, double y2, double min_mean_cosine = 0.02, double max_kappa = 50) {
    GuidingLobe lobe;
    const double len = length(v);
    if (!(Y > 0) || !std::isfinite(Y) || !(len > 0) || !std::isfinite(len) || !(y2 > 0) || !std::isfinite(y2)) return lobe;
    const double n_eff = Y * Y / y2, R = std::fmin(1.0, len / Y);
    if (!(n_eff > 1.5)) return lobe;
    const double rho2 = (n_eff * R * R - 1) / (n_eff - 1);
    const double rbar = rho2 > 0 ? std::sqrt(rho2) : 0.0;
    if (!(rbar >= min_mean_cosine)) return lobe;
    lobe.axis = v / len;
    lobe.kappa = rbar >= 1 ? max_kappa : std::fmin(max_kappa, vmf_kappa_from_mean_cosine(rbar));
    return lobe;
}

// --- The direction sampler of one batch of probe rays --------------------------------------------
// A batch of `count` directions. Uniform (no lobe, or share 0): direction k is the spherical
// Fibonacci point k of count under the batch's random rotation R, density 1/4pi, exactly the
// unguided estimator's. Guided: deterministic counts instead of a random choice per sample, so
// each part stays stratified: the first n_u = count - n_l directions are Fibonacci points k of n_u
// under R (each uniform on the sphere, R being uniformly random), the last
// n_l = min(round(share count), floor(0.9 count))
// are lobe samples from a 2D Fibonacci lattice ((j + 1/2)/n_l, frac(j phi)) under a random
// Cranley-Patterson shift (s1, s2), so each is exactly lobe-distributed. A sum over the batch of
// f(d_k) / (count p_mix(d_k)) with alpha = n_u / count is the balance-heuristic multi-sample
// estimator (Veach 1997, 9.2.2) of the integral of f: unbiased, and every direction's density for
// MIS is p_mix.
class ProbeDirectionSampler {
  public:
    ProbeDirectionSampler(const Rotation& R, std::uint32_t count) : R_(R), count_(count), n_uniform_(count) {}
    ProbeDirectionSampler(const Rotation& R, std::uint32_t count, const GuidingLobe& lobe, double share, double s1, double s2)
        : R_(R), count_(count), n_uniform_(count), lobe_(lobe), s1_(s1), s2_(s2) {
        if (!lobe.valid() || !(share > 0) || count == 0) return;
        // At most kMaxGuiding of the batch, rounded down, so that alpha >= 1 - kMaxGuiding whatever
        // the share and the batch size (a batch of 1 stays uniform).
        const double most = std::floor(kMaxGuiding * double(count));
        const std::uint32_t n_lobe = std::uint32_t(std::fmin(most, std::floor(share * double(count) + 0.5)));
        if (n_lobe == 0) return;
        n_uniform_ = count - n_lobe;
        alpha_ = double(n_uniform_) / double(count);
    }
    bool guided() const { return n_uniform_ < count_; }
    std::uint32_t uniform_count() const { return n_uniform_; }
    double alpha() const { return alpha_; }
    const GuidingLobe& lobe() const { return lobe_; }

    // The batch's direction k (0 <= k < count), its density (float, for the MIS weights) and the
    // probe-ray weight 1/p (double; exactly 4pi when uniform).
    void sample(std::uint32_t k, Vec3f& d, float& pdf_out, double& weight) const { sample(k, nullptr, d, pdf_out, weight); }
    // The same with the batch's unrotated uniform points given (uniform[j] =
    // spherical_fibonacci<float>(j, uniform_count()), a table every probe with that count shares),
    // which spares each direction its trigonometry; nullptr computes them. Same bits either way.
    void sample(std::uint32_t k, const Vec3f* uniform, Vec3f& d, float& pdf_out, double& weight) const {
        if (k < n_uniform_) {
            d = R_.apply(uniform ? uniform[k] : spherical_fibonacci<float>(k, n_uniform_)); // a rotation keeps it unit
            if (!guided()) {
                pdf_out = float(1.0 / (4 * kPi));
                weight = 4 * kPi;
                return;
            }
        } else {
            const std::uint32_t j = k - n_uniform_, m = count_ - n_uniform_;
            const double golden = 0.61803398874989484820;
            double u1 = (double(j) + 0.5) / double(m) + s1_, u2 = double(j) * golden;
            u2 -= std::floor(u2);
            u2 += s2_;
            u1 -= std::floor(u1);
            u2 -= std::floor(u2);
            d = Vec3f(normalize(vmf_sample(lobe_.axis, lobe_.kappa, u1, u2)));
        }
        const double p = pdf_d(d);
        pdf_out = float(p);
        weight = 1 / p;
    }
    // The density of producing unit direction d (for weighting light samples against the rays).
    float pdf(const Vec3f& d) const { return guided() ? float(pdf_d(d)) : float(1.0 / (4 * kPi)); }
    double pdf_d(const Vec3f& d) const {
        if (!guided()) return 1.0 / (4 * kPi);
        return mixture_pdf(alpha_, vmf_pdf(lobe_.axis, lobe_.kappa, Vec3d(d)));
    }

  private:
    Rotation R_;
    std::uint32_t count_, n_uniform_;
    GuidingLobe lobe_{};
    double alpha_ = 1, s1_ = 0, s2_ = 0;
};

} // namespace tprobe
