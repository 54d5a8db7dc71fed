// tprobe (private): the per-probe choice of widths by Stein's risk (denoise_risk.hpp): the
// composed a-trous filter with its weights held fixed, the divergences, the risks and the choice.
#include "denoise_risk.hpp"

#include "tprobe/core/stein_risk.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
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

namespace {

// Replaces each value by its mean over the probe and its open unit steps (weights 1/4, 1/2, 1/4 per
// axis), `rounds` times; NaN marks a value that is not known and takes no part.
void pool_over_open_steps(std::vector<float>& r, const std::vector<std::int32_t>& next, const std::vector<std::uint32_t>& open_step, int rounds) {
    const size_t n = open_step.size();
    auto k3 = [](int b) { return float(open_step_weight(b)); };
    std::vector<float> tmp(n);
    for (int round = 0; round < rounds; ++round) {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& range) {
            for (size_t i = range.begin(); i != range.end(); ++i) {
                float s = 0, ws = 0;
                if (!std::isnan(r[i])) s = 0.125f * r[i], ws = 0.125f;
                for (int b = 0; b < 26; ++b) {
                    if (!(open_step[i] & (1u << b))) continue;
                    const float w = k3(b), rq = r[size_t(next[i * 26 + size_t(b)])];
                    if (std::isnan(rq)) continue;
                    s += w * rq, ws += w;
                }
                tmp[i] = ws > 0 ? s / ws : std::numeric_limits<float>::quiet_NaN();
            }
        });
        r.swap(tmp);
    }
}

} // namespace

// The weight of unit step b in the 3x3x3 poolings: (1/4, 1/2, 1/4) per axis (the centre's is 1/8).
double open_step_weight(int b) {
    static const NeighbourOffsets nb;
    return (nb.d[b][0] ? 0.25 : 0.5) * (nb.d[b][1] ? 0.25 : 0.5) * (nb.d[b][2] ? 0.25 : 0.5);
}

// Pools every candidate's per-probe risk over the probe's open neighbourhood, `rounds` times, and
// returns per probe the candidate of least pooled risk (the first on ties).
std::vector<std::uint8_t> least_pooled_risk(std::vector<std::vector<float>> risk, const std::vector<std::int32_t>& next,
                                            const std::vector<std::uint32_t>& open_step, int rounds) {
    for (std::vector<float>& r : risk) pool_over_open_steps(r, next, open_step, rounds);
    std::vector<std::uint8_t> best(open_step.size(), 0);
    for (size_t i = 0; i < best.size(); ++i)
        for (size_t c = 1; c < risk.size(); ++c)
            if (risk[c][i] < risk[best[i]][i]) best[i] = std::uint8_t(c);
    return best;
}

// eps = 1e-2 of the probe's standard error (1e-4 of its luma where it has none): small against
// the noise, so the filter's response stays linear, and far above float rounding. The signs come
// from a hash of the lattice point and the channel.
std::vector<Perturbation> perturbations(const ProbeVolume& in, const std::vector<Payload>& src, const std::vector<float>& var) {
    std::vector<Perturbation> out(src.size());
    for (size_t i = 0; i < src.size(); ++i) {
        const ProbeRecord& p = in.probes[i];
        if (!p.valid || !(src[i].t.Y > 0)) continue;
        const float sd = std::sqrt(std::max(0.0f, var[i]));
        out[i].eps = sd > 0 ? 1e-2f * sd : 1e-4f * src[i].t.Y;
        std::uint64_t h = (std::uint64_t(std::uint32_t(p.i)) * 0x9E3779B97F4A7C15ull) ^ (std::uint64_t(std::uint32_t(p.j)) * 0xC2B2AE3D27D4EB4Full) ^
                          (std::uint64_t(std::uint32_t(p.k)) * 0x165667B19E3779F9ull) ^ (std::uint64_t(p.level) << 56);
        for (int c = 0; c < 4; ++c) {
            h ^= h >> 31, h *= 0xBF58476D1CE4E5B9ull, h ^= h >> 29; // splitmix64's finaliser
            out[i].sign[c] = (h >> 40 & 1) ? 1.0f : -1.0f;
        }
    }
    return out;
}

// The filter's divergence at every probe, for Y and v. The fixed-weight part is exact: the
// composed self-weight k_pp (detail::composed_self_weights). The edge-stopping weights also follow
// y_p (a probe's noise moves its own weights towards neighbours like it), which the fixed-weight
// part misses and which makes the narrow settings look better than they are. That part is
// estimated by Monte Carlo (Ramani, Blu and Unser, "Monte-Carlo SURE", IEEE TIP 2008) with the
// fixed-weight filter as control variate: with the input moved by eps b,
//   b_p (f_p(y + eps b) - f_p(y) - (K eps b)_p) / eps_p = (J - K)_pp + sum_(q != p) (J - K)_pq b_q eps_q b_p / eps_p,
// whose second term has mean 0; it is pooled over the open neighbourhood like the risk.
std::vector<Divergence> divergences(const ProbeVolume& in, const std::vector<float>& kernels, int iterations,
                                    const std::vector<Perturbation>& perturb, const std::vector<Payload>& src,
                                    const std::vector<Payload>& out, const std::vector<Payload>& moved,
                                    const std::vector<std::int32_t>& next, const std::vector<std::uint32_t>& open_step, int rounds) {
    const size_t n = src.size();
    const std::vector<float> self = detail::composed_self_weights(in, kernels, iterations);
    std::vector<std::array<float, 4>> field(n);
    for (size_t i = 0; i < n; ++i)
        for (int c = 0; c < 4; ++c) field[i][size_t(c)] = perturb[i].eps * perturb[i].sign[c];
    const std::vector<std::array<float, 4>> fixed = detail::apply_composed_kernels(in, kernels, iterations, field);
    std::vector<float> exY(n, std::numeric_limits<float>::quiet_NaN()), exV(n, std::numeric_limits<float>::quiet_NaN());
    for (size_t i = 0; i < n; ++i) {
        const Perturbation& e = perturb[i];
        if (!(e.eps > 0)) continue;
        const double dY = double(moved[i].t.Y) - double(out[i].t.Y) - double(fixed[i][0]);
        exY[i] = float(e.sign[0] * dY / e.eps);
        double sv = 0;
        for (int c = 0; c < 3; ++c) sv += e.sign[c + 1] * (double(moved[i].t.v[c]) - double(out[i].t.v[c]) - double(fixed[i][size_t(c + 1)]));
        exV[i] = float(sv / 3.0 / e.eps);
    }
    pool_over_open_steps(exY, next, open_step, rounds);
    pool_over_open_steps(exV, next, open_step, rounds);
    std::vector<Divergence> div(n);
    for (size_t i = 0; i < n; ++i) {
        const double k = self[i];
        div[i].Y = std::clamp(k + (std::isnan(exY[i]) ? 0.0 : double(exY[i])), 0.0, 1.0);
        div[i].v = std::clamp(k + (std::isnan(exV[i]) ? 0.0 : double(exV[i])), 0.0, 1.0);
    }
    return div;
}

// Each candidate's Stein risk (core/stein_risk.hpp) at every valid lit probe, relative to the first
// candidate's luma squared, so that bright probes do not outweigh their neighbours when pooled.
// - One variance serves both components: the probe's own luma variance `var` (before any pooling;
//   a pooled variance overstates it beside a light) stands in for v's too. The measured variance
//   of v assumes independent samples and overstates the error of the stratified directions most
//   where the lighting is smooth and bright (6x over two-rooms, against 1.8x for Y's), which made
//   the risk favour blurring v beside the point light.
// - The variance is capped by what the first candidate's residual shows: E (y - f0)^2 =
//   Var (1 - 2 k0) + MSE0 >= Var (1 - 2 k0), so Var <= pooled (y - f0)^2 / pooled (1 - 2 k0).
//   Under a smooth sky the stratified error is far below the independent-sample variance.
// Probes that are invalid or dark get 0 for every candidate (they keep the first).
std::vector<std::vector<float>> relative_risks(const ProbeVolume& in, const std::vector<Payload>& src,
                                               const std::vector<std::vector<Payload>>& result,
                                               const std::vector<std::vector<Divergence>>& div, const std::vector<float>& var,
                                               const std::vector<std::int32_t>& next, const std::vector<std::uint32_t>& open_step,
                                               int rounds) {
    const size_t n = src.size(), K = result.size();
    auto counted = [&](size_t i) { return in.probes[i].valid && src[i].t.Y > 0 && result[0][i].t.Y > 0; };
    auto change2 = [&](size_t c, size_t i) { // |f - y|^2 over (Y, v)
        const TVectorf& f = result[c][i].t;
        const double dY = double(f.Y) - double(src[i].t.Y);
        const Vec3f dv = f.v - src[i].t.v;
        return dY * dY + double(dot(dv, dv));
    };
    auto ref2 = [&](size_t i) { return double(result[0][i].t.Y) * double(result[0][i].t.Y); };
    std::vector<float> shown(n, 0), assumed(n, 0);
    for (size_t i = 0; i < n; ++i)
        if (counted(i)) {
            shown[i] = float(change2(0, i) / ref2(i));
            const double kY = div[0][i].Y, kv = div[0][i].v;
            assumed[i] = float(std::max(0.0f, var[i]) * (std::max(0.0, 1.0 - 2.0 * kY) + std::max(0.0, 1.0 - 2.0 * kv)) / ref2(i));
        }
    pool_over_open_steps(shown, next, open_step, rounds);
    pool_over_open_steps(assumed, next, open_step, rounds);
    std::vector<std::vector<float>> risk(K, std::vector<float>(n, 0.0f));
    for (size_t i = 0; i < n; ++i) {
        if (!counted(i)) continue;
        const double cap = assumed[i] > 0 ? std::min(1.0, double(shown[i]) / double(assumed[i])) : 1.0;
        const double v = std::max(0.0f, var[i]) * cap;
        for (size_t c = 0; c < K; ++c) {
            const TVectorf& f = result[c][i].t;
            risk[c][i] = float(stein_risk(double(f.Y) - double(src[i].t.Y), f.v - src[i].t.v, v, v, div[c][i].Y, div[c][i].v) / ref2(i));
        }
    }
    return risk;
}

} // namespace detail

} // namespace tprobe
