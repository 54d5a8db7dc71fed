// tprobe: spatial denoising across probes, an SVGF-style edge-avoiding a-trous filter
// (Schied et al., "Spatiotemporal Variance-Guided Filtering", HPG 2017) moved from pixels to the
// sparse probe grid. What each option trades, and the measurements behind the defaults:
// docs/denoising.md.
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
//                                                              Research::direction_variance), either one alone
//   w_g = exp(-g^2 / (2 sigma_g^2)), g the RMS difference of p's and q's surface_proximity
//                                                              (visibility.hpp): geometry, SVGF's depth
//                                                              term (1 with sigma_g 0)
// (eps = 1e-4 Y_p keeps the weights scale-free; k(z) = exp(-z^2 / 2)). Var_p is the measured
// variance of the mean of Y (ProbeRecord::var_luma).
// and q contributes only if it is valid and reachable from p through a chain of unit steps whose
// segments were free of geometry at bake time (the visibility bits) and whose probes see each other
// by the lookups' visibility rule (visibility.hpp), so light does not cross walls.
// The weighted mean uses m_q = w_q / sum w. In the first `linear_iterations` iterations the filter
// also fits a + g.d_q by weighted least squares (d_q = (x_q - x_p) / spacing, final positions; ridge
// lambda sum(w) 4^i added to g's diagonal) and reads it at p, the equivalent kernel
// l_q = w_q (c_0 + c.d_q) with c = M^-1 e_0 (sum l_q = 1, sum l_q d_q = 0): a linear trend survives
// where the mean would bend it (one-sided taps beside walls, a light's falloff); it is taken whole.
// In the first Research::quadratic_iterations of them (one by default) the second-order fit
// a + g.d + d^T H d (12 taps at least, the same equivalent kernel l) is then taken in proportion
// alpha = D^2 / (D^2 + k max(0, V_2 - V_1)) against the linear fit's kernel, D = sum (l2_q - l1_q) Y_q,
// V = sum l_q^2 Var_q, k = Research::quadratic_select: its larger variance is paid only where a
// curvature (a light's peak) stands out of the noise. Research::linear_select k > 0 weighs the
// linear fit against the mean alike; it is 0 because the mean is chosen wherever a probe's own
// trend is lost in its noise, and the mean of light that changes across the kernel is lower where
// the light is high at every such probe alike: a room lit through a door loses 1.5-2.5% of its
// light with k = 0.25 (docs/measurements.md). Fewer than 5 taps, or a singular fit, keep the mean.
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

namespace tprobe {

// Research only (DenoiseOptions::Research::direction_variance): where the direction term's
// variance comes from: measured at bake time (Welford over the samples), the T-only bound of v's
// (core/variance.hpp), or the larger of the two.
enum class VarianceSource { measured, t_only, larger };
const char* variance_source_name(VarianceSource s);
VarianceSource parse_variance_source(const std::string& s);

// Research only (DenoiseOptions::Research::pooling): how the variance the filter starts from is
// formed: the probe's own, the per-sample variance pooled over its visible 3x3x3 neighbourhood,
// or the larger of the two.
enum class VariancePooling { none, pooled, max };
const char* variance_pooling_name(VariancePooling p);
VariancePooling parse_variance_pooling(const std::string& s);

// Research only (DenoiseOptions::Research::guide_noise): what the guided passes divide the
// guides' difference by: the probe's own standard error, or the guide's.
enum class GuideNoise { probe, guide };
const char* guide_noise_name(GuideNoise g);
GuideNoise parse_guide_noise(const std::string& s);

// The settings a user tunes. Each trades noise removed against detail kept; docs/denoising.md
// says what each does and where the defaults were measured.
struct DenoiseOptions {
    // A-trous passes at steps 1, 2, 4, ...: more passes blend farther and remove more noise, and
    // blur more of what the edge-stopping terms cannot tell from noise.
    int iterations = 4;
    // Luma edge-stopping width, in standard errors: wider removes more noise and blends more
    // across real changes of light (shadow edges, a light's falloff).
    float sigma_l = 1.7f;
    // Direction edge-stopping width, in standard errors of v: wider smooths the light's direction
    // more and blends more across probes lit from different sides.
    float sigma_v = 0.85f;
    // Geometry edge-stopping width on the probes' surface proximity (visibility.hpp): smaller keeps
    // probes with different surroundings (above a block's top, beside it) apart, at some noise
    // left on surfaces; 0 turns the term off. Probes in open space are unaffected.
    float sigma_g = 0.5f;
    // Passes, from the first, that fit a local trend instead of taking the weighted mean: a light's
    // falloff and peak, and the light where it comes into a room, keep their level instead of
    // being averaged down, at a little more noise under smooth light; 0 takes the mean throughout.
    int linear_iterations = 2;
    // Invalid probes (inside geometry) take their valid neighbours' mean so that samplers that
    // ignore validity read something sensible; they stay marked invalid.
    bool fill_invalid = true;

    // UNSTABLE: research and ablation switches, kept so that bench/bench_denoise.cpp (its --config
    // keys) and the tests can reproduce measured variants. Not exposed by the CLI; names, defaults
    // and meaning may change or go without notice. The defaults are the product's filter.
    struct Research {
        int quadratic_iterations = 1;   // of the linear_iterations, the first ones also fit a second-order trend
        float ridge = 0.1f;             // the fits' gradient damping, relative to the weight sum (per step^2)
        float linear_select = 0;        // the linear fit's share against the mean, D^2 / (D^2 + k dVar) (0: whole)
        float quadratic_select = 0.25f; // the second-order fit's share against the linear fit's kernel, alike
        VarianceSource direction_variance = VarianceSource::larger; // the direction term's Var_v
        VariancePooling pooling = VariancePooling::max;             // the variance the filter starts from
        bool exact_delta_lights = true;                             // false: the records' exact part (ProbeRecord::delta) is filtered too
        bool penumbra_totals = true;                                // false: probes in penumbra compare their neighbours' sampled parts
        int guide_passes = 1;                                       // first passes that compare prefiltered guides (0: the probes)
        GuideNoise guide_noise = GuideNoise::probe;                 // what the guided passes measure against
        float guide_width = 0.7f;                                   // the guided passes' widths are sigma_l, sigma_v times this
        bool respect_visibility = true;                             // false only to measure what the visibility test prevents
    };
    Research research;
};

struct DenoiseStats {
    std::uint64_t filtered = 0, filled = 0;
    double mean_rel_std_before = 0, mean_rel_std_after = 0; // mean sqrt(Var)/Y over valid probes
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
