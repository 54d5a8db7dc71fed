// tprobe (private): the composed a-trous filter with its weights held fixed (denoise_risk.hpp), for
// the divergence of the per-probe choice of widths.
#include "denoise_risk.hpp"

#include <tbb/parallel_for.h>

#include <array>
#include <cstdlib>
#include <vector>

namespace tprobe {

namespace detail {

// Walks the chains from the last pass down, keeping only taps whose offset the remaining passes
// can still undo (|o| <= 2 (2^it - 1) per axis); the first pass's tap must land on the probe.
std::vector<float> composed_self_weights(const ProbeVolume& vol, const std::vector<float>& kernels, int iterations) {
    const size_t n = vol.probes.size();
    std::vector<float> self(n, 0.0f);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t i = range.begin(); i != range.end(); ++i) {
            const ProbeRecord& p = vol.probes[i];
            // From pass `it` down to 0, at probe `q` (offset `o` from p), carrying weight `w`.
            double sum = 0;
            auto walk = [&](auto&& self_fn, int it, size_t q, int ox, int oy, int oz, double w) -> void {
                const int step = 1 << it, reach_left = 2 * (step - 1); // what passes it-1..0 can still undo
                const float* k = kernels.data() + (size_t(it) * n + q) * 125;
                if (it == 0) { // the first pass's tap must land on p itself
                    if (std::abs(ox) <= 2 && std::abs(oy) <= 2 && std::abs(oz) <= 2) sum += w * double(k[kernel_slot(-ox, -oy, -oz)]);
                    return;
                }
                for (int slot = 0; slot < 125; ++slot) {
                    if (k[slot] == 0.0f) continue;
                    const int x = slot % 5 - 2, y = slot / 5 % 5 - 2, z = slot / 25 - 2;
                    const int nx = ox + x * step, ny = oy + y * step, nz = oz + z * step;
                    if (std::abs(nx) > reach_left || std::abs(ny) > reach_left || std::abs(nz) > reach_left) continue;
                    const double wn = w * double(k[slot]);
                    const long r = (nx || ny || nz) ? vol.find(p.level, p.i + nx, p.j + ny, p.k + nz) : long(i);
                    if (r >= 0) self_fn(self_fn, it - 1, size_t(r), nx, ny, nz, wn);
                }
            };
            walk(walk, iterations - 1, i, 0, 0, 0, 1.0);
            self[i] = float(sum);
        }
    });
    return self;
}

// Pass by pass, first to last, each probe's kernel over its taps.
std::vector<std::array<float, 4>> apply_composed_kernels(const ProbeVolume& vol, const std::vector<float>& kernels, int iterations,
                                                         std::vector<std::array<float, 4>> field) {
    const size_t n = vol.probes.size();
    std::vector<std::array<float, 4>> out(n);
    for (int it = 0; it < iterations; ++it) {
        const int step = 1 << it;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& range) {
            for (size_t i = range.begin(); i != range.end(); ++i) {
                const ProbeRecord& p = vol.probes[i];
                const float* k = kernels.data() + (size_t(it) * n + i) * 125;
                std::array<float, 4> acc{};
                for (int slot = 0; slot < 125; ++slot) {
                    if (k[slot] == 0.0f) continue;
                    const int x = slot % 5 - 2, y = slot / 5 % 5 - 2, z = slot / 25 - 2;
                    const long q = (x || y || z) ? vol.find(p.level, p.i + x * step, p.j + y * step, p.k + z * step) : long(i);
                    if (q < 0) continue;
                    for (size_t c = 0; c < 4; ++c) acc[c] += k[slot] * field[size_t(q)][c];
                }
                out[i] = acc;
            }
        });
        field.swap(out);
    }
    return field;
}

} // namespace detail

} // namespace tprobe
