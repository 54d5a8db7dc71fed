// tprobe (private): the denoiser's payload and the pieces of its per-probe choice of widths by
// Stein's risk (denoise.cpp runs them; tests check some alone).
#pragma once

#include "tprobe/probe_volume.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace tprobe::detail {

// Slot of the tap at lattice offset (x, y, z) * step in a pass's 5x5x5 kernel.
constexpr int kernel_slot(int x, int y, int z) { return (z + 2) * 25 + (y + 2) * 5 + (x + 2); }

// The self-weight of the composition of `iterations` a-trous passes at every probe: the weight of
// a probe's own input in its final output, sum over the chains of taps that leave the probe in
// the last pass and come back to it in the first of the product of their weights. `kernels` holds
// pass it's kernel of probe i at [(it * n + i) * 125 + kernel_slot(...)], the tap of pass it at
// offset * 2^it; taps off the lattice's probes must carry 0. This is d f_p / d y_p of the filter
// with its weights held fixed, the divergence Stein's risk needs (core/stein_risk.hpp).
std::vector<float> composed_self_weights(const ProbeVolume& vol, const std::vector<float>& kernels, int iterations);

// The same composed filter with its weights fixed applied to a 4-channel field over the probes:
// K_last ... K_first field.
std::vector<std::array<float, 4>> apply_composed_kernels(const ProbeVolume& vol, const std::vector<float>& kernels, int iterations,
                                                         std::vector<std::array<float, 4>> field);

// The payload the filter blends, plus the variance it carries.
struct Payload {
    TVectorf t{};
    SHL2RGB<float> sh{};
    Vec3f zh3{};
    float var = 0;      // the selected variance source: luma weight
    float var_v = 0;    // trace variance of the mean of v (measured, or the T-only bound): direction weight
};

// The weight of unit step b in the 3x3x3 poolings: (1/4, 1/2, 1/4) per axis (the centre's is 1/8).
double open_step_weight(int b);

// d f_p / d y_p of the filter for Y and for v (the mean over its components).
struct Divergence {
    double Y = 0, v = 0;
};

// A probe's perturbation for the Monte-Carlo divergence: eps times +-1 per channel (Y, v.x, v.y, v.z).
struct Perturbation {
    float eps = 0;
    float sign[4] = {};
};

// Each probe's perturbation: eps = 1e-2 of its standard error, signs from its lattice point.
std::vector<Perturbation> perturbations(const ProbeVolume& in, const std::vector<Payload>& src, const std::vector<float>& var);

// The filter's divergence at every probe, for Y and v: the composed self-weight plus a
// Monte-Carlo estimate of what the edge-stopping weights add (denoise_risk.cpp).
std::vector<Divergence> divergences(const ProbeVolume& in, const std::vector<float>& kernels, int iterations,
                                    const std::vector<Perturbation>& perturb, const std::vector<Payload>& src,
                                    const std::vector<Payload>& out, const std::vector<Payload>& moved,
                                    const std::vector<std::int32_t>& next, const std::vector<std::uint32_t>& open_step, int rounds);

// Each candidate's Stein risk at every valid lit probe, relative to the first candidate's luma squared.
std::vector<std::vector<float>> relative_risks(const ProbeVolume& in, const std::vector<Payload>& src,
                                               const std::vector<std::vector<Payload>>& result,
                                               const std::vector<std::vector<Divergence>>& div, const std::vector<float>& var,
                                               const std::vector<std::int32_t>& next, const std::vector<std::uint32_t>& open_step,
                                               int rounds);

// Per probe, the candidate of least risk pooled `rounds` times over its open neighbourhood.
std::vector<std::uint8_t> least_pooled_risk(std::vector<std::vector<float>> risk, const std::vector<std::int32_t>& next,
                                            const std::vector<std::uint32_t>& open_step, int rounds);

} // namespace tprobe::detail
