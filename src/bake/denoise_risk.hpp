// tprobe (private): the pieces of the denoiser's per-probe choice of widths that tests check alone.
#pragma once

#include "tprobe/probe_volume.hpp"

#include <array>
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

} // namespace tprobe::detail
