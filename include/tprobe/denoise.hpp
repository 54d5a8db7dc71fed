// tprobe: spatial denoising across probes, an SVGF-style edge-avoiding a-trous filter
// (Schied et al., "Spatiotemporal Variance-Guided Filtering", HPG 2017) moved from pixels to the
// sparse probe grid.
//
// Iteration i uses the separable B3-spline kernel h = (1/16, 1/4, 3/8, 1/4, 1/16) per axis at
// step 2^i (125 taps). Tap q's weight for probe p is w_q = h(q) * w_l * w_v * w_g:
//   w_l = k(z_l), z_l = |Y_p - Y_q| / (sigma_l sqrt((Var_p + Var_q) / 2) + eps)   luma, normalised by the two
//                                                              probes' RMS standard error (symmetric: q weighs
//                                                              p as p weighs q, so a probe that saw little
//                                                              light cannot refuse lit neighbours that take it in)
//   w_v = k(z_v), z_v = |v_p - v_q| / (sigma_v sqrt((Var_v,p + Var_v,q) / 2) + eps) direction, SVGF's normal term,
//                                                              normalised by v's RMS standard error: the larger of the
//                                                              measured trace variance of the mean of v
//                                                              (var_v) and the T-only bound (default;
//                                                              direction_variance), either one alone
//   w_g = exp(-g^2 / (2 sigma_g^2)), g the RMS difference of p's and q's surface_proximity
//                                                              (visibility.hpp): geometry, SVGF's depth
//                                                              term (1 with sigma_g 0)
// (eps = 1e-4 Y_p keeps the weights scale-free; k(z) = exp(-z^2 / 2), or SVGF's exp(-z) with
// range_kernel laplacian). Var_p is the selected variance source.
// and q contributes only if it is valid and reachable from p through a chain of unit steps whose
// segments were free of geometry at bake time (the visibility bits) and whose probes see each other
// by the lookups' visibility rule (visibility.hpp), so light does not cross walls.
// The weighted mean uses m_q = w_q / sum w. In the first `linear_iterations` iterations the filter
// also fits a + g.d_q by weighted least squares (d_q = (x_q - x_p) / spacing, final positions; ridge
// lambda sum(w) 4^i added to g's diagonal) and reads it at p, the equivalent kernel
// l_q = w_q (c_0 + c.d_q) with c = M^-1 e_0 (sum l_q = 1, sum l_q d_q = 0): a linear trend survives
// where the mean would bend it (one-sided taps beside walls, a light's falloff). It takes the fit in
// proportion alpha = D^2 / (D^2 + k max(0, V_l - V_m)), with D = sum (l_q - m_q) Y_q,
// V_l = sum l_q^2 Var_q, V_m = sum m_q^2 Var_q and k = linear_select (k = 0: alpha = 1): the final
// kernel is alpha l + (1 - alpha) m, so the fit's larger variance is paid only where a trend stands
// out of the noise. Fewer than 5 taps, or a singular fit, keep the mean. In the first
// `quadratic_iterations` of them the fit is second-order, a + g.d + d^T H d (12 taps at least),
// with the same equivalent kernel and share alpha, so a light's peak is not flattened. With log_fit the fit is
// taken on ln Y instead and its result is the mean's payload scaled to exp(fit) (see the option).
// In the first guide_passes iterations the edge-stopping terms compare guides instead of the
// probes' own values: G_p, the mean of (Y, v) over p and its open unit steps (weights 1/4, 1/2, 1/4
// per axis), in place of Y_p, v_p (and the same for q). The difference is divided by p's own
// standard errors (guide_noise probe, the default) or by the guides', Var_G the guide's variance
// (guide_noise guide), and these passes' widths are sigma_l, sigma_v times guide_width.
// Variance is carried through: Var'_p = sum f_q^2 Var_q / (sum f_q)^2 for the final kernel f.
// Every representation (T-vector, SH L2 and with it SH L1, ZH3) is blended with the same weights.
// Variance pooling (`max` by default) replaces Var_p (and Var_v,p alike), before the first
// iteration, by the larger of Var_p and (sum_q k_q n_q Var_q / sum_q k_q) / n_p over p and its
// open unit steps (the reachability above), k = (1/4, 1/2, 1/4) per axis, n the sample counts;
// `pooled` takes the pooled value alone, `none` keeps Var_p.
// With risk_candidates K > 1 the filter runs with K widths (candidate c: sigma_l 2^c, sigma_v 4^c)
// and each probe keeps the candidate of least Stein risk (core/stein_risk.hpp), pooled over its open
// neighbourhood; the divergence is the composed fixed-weight self-weight plus a Monte-Carlo estimate
// of what the edge-stopping weights add (denoise_risk.cpp, divergences).
// With exact_delta_lights (the default) every step above runs on the payloads minus the records'
// exact part (ProbeRecord::delta), which is added back after the filter: only the sampled part has noise.
// With penumbra_totals (the default) a probe that saw the emitters in penumbra
// (ProbeRecord::emitters_sampled: their direct light is in its sampled part) reads each tap q that
// did not as q's payload plus E_q - E_p (E the exact part: q's total light in p's terms), and a
// probe that is not in penumbra takes no penumbra taps.
// Invalid probes take the kernel-weighted mean of their valid neighbours (dilation, so runtime
// samplers that ignore validity read something sensible) but stay invalid.
#pragma once

#include "probe_volume.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace tprobe {

// Where a variance comes from: measured at bake time (Welford over the samples), the T-only bound
// of v's (core/variance.hpp), or the larger of the two (the direction term's only).
enum class VarianceSource { measured, t_only, larger };
const char* variance_source_name(VarianceSource s);
VarianceSource parse_variance_source(const std::string& s);

// How the variance the filter starts from is formed: the probe's own, the per-sample variance
// pooled over its visible 3x3x3 neighbourhood, or the larger of the two.
enum class VariancePooling { none, pooled, max };
const char* variance_pooling_name(VariancePooling p);
VariancePooling parse_variance_pooling(const std::string& s);

// The edge-stopping terms' shape in z (the difference over its width): Gaussian exp(-z^2 / 2), or
// SVGF's Laplacian exp(-z).
enum class RangeKernel { gaussian, laplacian };
constexpr int kRangeKernelCount = 2;
const char* range_kernel_name(RangeKernel k);
RangeKernel parse_range_kernel(const std::string& s);

// What the guided passes divide the guides' difference by: the probe's own standard error, or the
// guide's (DenoiseOptions::guide_noise).
enum class GuideNoise { probe, guide };
const char* guide_noise_name(GuideNoise g);
GuideNoise parse_guide_noise(const std::string& s);

struct DenoiseOptions {
    // a-trous levels, steps 1, 2, 4, ...; with the guides judged against the probe's noise the
    // fourth (step 8) lowers the classroom's noise-only relative RMSE at every budget (8 rays: 0.043
    // with 3, 0.037 with 4, without the geometry term; bench_denoise) and leaves the other scenes
    // within 0.2x.
    int iterations = 4;
    // Gaussian range kernels (SVGF's are Laplacian, exp(-z)): they keep the differences noise
    // explains (w_l 0.84 at one standard error) and drop the ones it does not (0.21 at three, 0.06
    // at four, against the Laplacian's 0.22 and 0.14 at sigma 2), which at 16-32 rays were the
    // filter's bias beside lit surfaces (docs/measurements.md, "Gaussian edge-stopping").
    float sigma_l = 1.7f;      // luma edge-stopping, in standard errors
    float sigma_v = 0.85f;     // direction edge-stopping, in standard errors of v
    RangeKernel range_kernel = RangeKernel::gaussian;
    VarianceSource variance = VarianceSource::measured;
    // Var_v of the direction term: the larger of the measured var_v and the T-only bound (`larger`,
    // the default), the bound alone, or the measured one alone (`measured`); records without var_v
    // take the bound. The bound is a lower bound (core/variance.hpp) that collapses where one bright
    // sample dominates a probe (|v| = Y gives 0: room B of two-rooms, lit through its door, where
    // it stopped v from blending); the measured variance sees that sample's spread. Under sky light
    // the bound is the larger one and blends v further, which the courtyard and the classroom gain
    // from (docs/measurements.md, "The direction term's variance and pooled variances").
    VarianceSource direction_variance = VarianceSource::larger;
    // Iterations (the first ones, fine steps) that fit a linear trend instead of the weighted mean.
    int linear_iterations = 2;
    // Of those, the first ones fit a second-order trend (10 terms) instead: a light's peak, which
    // the linear fit and the mean flatten, survives (two-rooms: docs/measurements.md, Denoising).
    // Needs 12 taps; fewer keep the linear fit.
    int quadratic_iterations = 1;
    float ridge = 1e-3f;       // gradient damping of that fit, relative to the weight sum (per step^2)
    float linear_select = 0.25f; // k: the fit's share alpha = D^2 / (D^2 + k dVar) (0: the fit alone)
    // Fit ln Y instead (a light's falloff is closer to linear there): the result is the mean's
    // payload scaled to the fitted luma (clamped to the taps' range), taken in the same proportion.
    bool log_fit = false;
    // Where few samples found the light, a probe's own variance is often far too small (every
    // sample missed the door: room B of two-rooms) and its edge-stopping refuses neighbours that
    // did see it; its neighbourhood's per-sample variance rarely misses too. `max` keeps the larger
    // of the two, so no probe's noise is judged smaller than its own estimate (room B's probes at
    // 32 rays, penumbra_totals off: relative error 0.254 without it, 0.187 with it; the equal-error ratios rise or hold
    // on all four scenes: docs/measurements.md, "The direction term's variance and pooled variances").
    VariancePooling pooling = VariancePooling::max;
    // Per-probe choice of the edge-stopping widths: the filter runs with candidates c = 0 ..
    // risk_candidates - 1 (sigma_l 2^c, sigma_v 4^c times the above) and each probe keeps the one
    // of least Stein risk (core/stein_risk.hpp), pooled `risk_pool_rounds` times over its open
    // 3x3x3 neighbourhood. 1: the single setting above.
    int risk_candidates = 1;
    int risk_pool_rounds = 2;
    // The records' exact part (ProbeRecord::delta: the delta lights seen through their shadow rays,
    // and the emitters' direct light where the bake computes it against the exact unoccluded
    // light) is left out, so the filter runs on the rest and adds it back: a point light's falloff,
    // an area light's and hard shadows are not blurred (docs/measurements.md, Denoising).
    // false: the whole payload is filtered.
    bool exact_delta_lights = true;
    // The emitters' direct light is exact (in delta) where a probe sees them unshadowed, absent
    // where it sees none of them and sampled where it sees them in penumbra, so a penumbra probe's
    // sampled part is direct plus indirect light where its neighbours' is indirect alone. With this
    // on it compares and blends its unshadowed and shadowed neighbours as their total light minus
    // its own exact part, and they take nothing from it (the Cornell box's equal-error ratio 4.0 /
    // 3.2 / 2.4 without, 4.4 / 3.5 / 2.5 with; room B of two-rooms, where room A's lamp is seen in
    // penumbra through the door, 0.187 without, 0.205 with: docs/measurements.md, "Probes in penumbra").
    bool penumbra_totals = true;
    // The first guide_passes passes compare, in their edge-stopping terms, each probe's guide (the
    // mean of Y and v over it and its open unit steps, weights 1/4, 1/2, 1/4 per axis, with that
    // mean's variance) instead of the probe itself: at few rays a single probe's luma is as noisy
    // as the differences the terms must tell apart, the guide's standard error is about 1/4 of it.
    // Later passes read the previous pass's output, already smooth (docs/measurements.md, Denoising).
    int guide_passes = 1;
    // What those passes divide the guides' difference by. The guides' difference estimates how far
    // the light really differs, with a quarter of a probe's noise; `probe` (the default) measures it
    // against the probe's own standard error, the noise a tap averages away, so a tap is kept while
    // its light differs by less than the noise it removes. `guide` measures it against the guide's
    // standard error, which refuses differences the probe's noise would have hidden anyway
    // (two-rooms' equal-error ray ratio 4.0 / 3.7 / 3.0x at 8 / 16 / 32 rays with `guide` and width
    // 1, 4.6 / 4.1 / >4x with `probe` and 0.7, both without the geometry term; bench_denoise, four
    // bake seeds).
    GuideNoise guide_noise = GuideNoise::probe;
    float guide_width = 0.7f;  // the guided passes' widths are sigma_l, sigma_v times this
    // Geometry edge-stopping, as SVGF's normal and depth terms: every tap is also weighted by
    // exp(-g^2 / (2 sigma_g^2)), g the RMS difference of the two probes' surface_proximity
    // (visibility.hpp) over the 26 steps. Probes with different surroundings (above a block's top
    // and beside it) then blend little even where their noisy light cannot yet tell them apart;
    // probes in open space (no planes) are unaffected. 0: off.
    float sigma_g = 0.5f;
    bool fill_invalid = true;
    bool respect_visibility = true; // false only to measure what the visibility test prevents
};

struct DenoiseStats {
    std::uint64_t filtered = 0, filled = 0;
    double mean_rel_std_before = 0, mean_rel_std_after = 0; // mean sqrt(Var)/Y over valid probes
    std::vector<std::uint64_t> chosen; // valid probes per risk candidate (empty without the choice)
};

// Throws tprobe::Error naming the option unless every field is in its range: what the filters
// check first, exposed so that a bake can refuse bad options before it traces.
void check_denoise_options(const DenoiseOptions& opt);
ProbeVolume denoise(const ProbeVolume& in, const DenoiseOptions& opt, DenoiseStats& stats);
// The same result without a second copy of the records: a temporary volume is filtered in place.
ProbeVolume denoise(ProbeVolume&& in, const DenoiseOptions& opt, DenoiseStats& stats);
// Filters `vol` itself; the working set beyond the records is about 300 bytes per probe, and up to
// 124 more where probes saw emitters in penumbra (the emitters' exact parts' SH, for their taps).
void denoise_in_place(ProbeVolume& vol, const DenoiseOptions& opt, DenoiseStats& stats);

} // namespace tprobe
