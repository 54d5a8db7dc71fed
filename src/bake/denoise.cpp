#include "tprobe/denoise.hpp"

#include "tprobe/error.hpp"

#include <tbb/parallel_for.h>

#include <cmath>
#include <vector>

namespace tprobe {

namespace {

constexpr float kB3[5] = {1.0f / 16, 1.0f / 4, 3.0f / 8, 1.0f / 4, 1.0f / 16};

// The payload the filter blends, plus the variance it carries.
struct Payload {
    TVectorf t{};
    SHL2RGB<float> sh{};
    Vec3f zh3{};
    float var = 0;      // the selected variance source: luma weight
    float var_v = 0;    // the T-only trace-variance bound of v: direction weight
};

Payload payload_of(const ProbeRecord& p, VarianceSource src) {
    return {p.t, p.sh, p.zh3_zonal, src == VarianceSource::measured ? p.var_luma : p.var_t_only, p.var_t_only};
}

int sgn(int x) { return (x > 0) - (x < 0); }

} // namespace

const char* variance_source_name(VarianceSource s) { return s == VarianceSource::measured ? "measured" : "t-only"; }

VarianceSource parse_variance_source(const std::string& s) {
    if (s == "measured") return VarianceSource::measured;
    if (s == "t-only") return VarianceSource::t_only;
    throw Error("--variance: expected 'measured' or 't-only', got '" + s + "'");
}

ProbeVolume denoise(const ProbeVolume& in, const DenoiseOptions& opt, DenoiseStats& stats) {
    if (opt.iterations < 0 || opt.iterations > 8) throw Error("denoise: --iterations must be in [0, 8]");
    if (!(opt.sigma_l > 0) || !(opt.sigma_v > 0)) throw Error("denoise: --sigma-l and --sigma-v must be positive");
    const size_t n = in.probes.size();
    static const NeighbourOffsets nb;
    // Unit-step neighbour table: index of the probe in each of the 26 directions, or -1.
    std::vector<std::int32_t> next(n * 26, -1);
    // A step is open when its segment was free at bake time (the visibility bits) and each probe
    // sees the other by the lookups' rule (visibility.hpp), so no light crosses where lookups stop it.
    std::vector<std::uint32_t> open_step(n, 0);
    auto position = [&](const ProbeRecord& p) {
        const float hs = level_spacing(float(in.spacing), in.level_ratio, p.level); // neighbours share a level
        std::int16_t off[3];
        offset_code(p.offset, hs, off);
        return probe_position(p.i, p.j, p.k, off, hs);
    };
    auto sees = [&](const ProbeRecord& from, const ProbeRecord& to) {
        const Vec3f d = (position(to) - position(from)) / level_spacing(float(in.spacing), in.level_ratio, from.level);
        const LookupOptions lo;
        return visibility_weight(from.free.data(), d.x, d.y, d.z, lo.visibility_start, lo.visibility_end) >= 0.5f;
    };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const ProbeRecord& p = in.probes[i];
            for (int b = 0; b < 26; ++b) {
                const long q = in.find(p.level, p.i + nb.d[b][0], p.j + nb.d[b][1], p.k + nb.d[b][2]);
                next[i * 26 + size_t(b)] = std::int32_t(q);
                if (q >= 0 && (p.visibility >> b & 1u) && p.valid && in.probes[size_t(q)].valid && sees(p, in.probes[size_t(q)]) &&
                    sees(in.probes[size_t(q)], p))
                    open_step[i] |= 1u << b;
            }
        }
    });
    // q = p + (dx, dy, dz), reached by a 26-connected walk whose every step is visible; -1 if not.
    auto reach = [&](size_t p, int dx, int dy, int dz) -> long {
        long cur = long(p);
        while (dx || dy || dz) {
            const int sx = sgn(dx), sy = sgn(dy), sz = sgn(dz);
            const int b = NeighbourOffsets::index_of(sx, sy, sz);
            if (opt.respect_visibility && !(open_step[size_t(cur)] & (1u << b))) return -1;
            cur = next[size_t(cur) * 26 + size_t(b)];
            if (cur < 0) return -1;
            dx -= sx, dy -= sy, dz -= sz;
        }
        return cur;
    };

    std::vector<Payload> a(n), b(n);
    double rel_before = 0;
    std::uint64_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
        a[i] = payload_of(in.probes[i], opt.variance);
        if (in.probes[i].valid && in.probes[i].t.Y > 0) {
            rel_before += std::sqrt(std::max(0.0f, a[i].var)) / in.probes[i].t.Y;
            ++valid;
        }
    }
    for (int it = 0; it < opt.iterations; ++it) {
        const int step = 1 << it;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const ProbeRecord& p = in.probes[i];
                const Payload& c = a[i];
                if (!p.valid || !(c.t.Y > 0)) {
                    b[i] = c;
                    continue;
                }
                const float sd = std::sqrt(std::max(0.0f, c.var)), sdv = std::sqrt(std::max(0.0f, c.var_v));
                const float eps = 1e-4f * c.t.Y; // scale-free floor: a converged probe still blends its equals
                Payload acc;
                float wsum = 0, w2var = 0, w2varv = 0;
                for (int z = -2; z <= 2; ++z)
                    for (int y = -2; y <= 2; ++y)
                        for (int x = -2; x <= 2; ++x) {
                            const float h = kB3[x + 2] * kB3[y + 2] * kB3[z + 2];
                            const long q = (x || y || z) ? reach(i, x * step, y * step, z * step) : long(i);
                            if (q < 0 || !in.probes[size_t(q)].valid) continue;
                            const Payload& o = a[size_t(q)];
                            if (!(o.t.Y > 0) && q != long(i)) continue;
                            float w = h;
                            if (q != long(i)) {
                                const float wl = std::exp(-std::fabs(c.t.Y - o.t.Y) / (opt.sigma_l * sd + eps));
                                const float wv = std::exp(-length(c.t.v - o.t.v) / (opt.sigma_v * sdv + eps));
                                w *= wl * wv;
                            }
                            if (!(w > 0)) continue;
                            accumulate(acc.t, o.t, w);
                            for (int k = 0; k < 9; ++k) acc.sh.c[k] += o.sh.c[k] * w;
                            acc.zh3 += o.zh3 * w;
                            wsum += w;
                            w2var += w * w * o.var;
                            w2varv += w * w * o.var_v;
                        }
                const float inv = 1.0f / wsum; // wsum >= h(0) > 0: the centre always contributes
                Payload out;
                out.t = scale(acc.t, inv);
                out.sh = acc.sh * inv;
                out.zh3 = acc.zh3 * inv;
                out.var = w2var * inv * inv;
                out.var_v = w2varv * inv * inv;
                b[i] = out;
            }
        });
        std::swap(a, b);
    }
    ProbeVolume out = in;
    double rel_after = 0;
    for (size_t i = 0; i < n; ++i) {
        ProbeRecord& p = out.probes[i];
        if (!p.valid) continue;
        p.t = a[i].t;
        p.sh = a[i].sh;
        p.zh3_zonal = a[i].zh3;
        if (opt.variance == VarianceSource::measured) p.var_luma = a[i].var;
        p.var_t_only = a[i].var_v;
        if (p.t.Y > 0) rel_after += std::sqrt(std::max(0.0f, a[i].var)) / p.t.Y;
        ++stats.filtered;
    }
    if (opt.fill_invalid) {
        // Dilation: invalid probes take the B3-weighted mean of valid unit-step neighbours.
        for (size_t i = 0; i < n; ++i) {
            ProbeRecord& p = out.probes[i];
            if (p.valid) continue;
            Payload acc;
            float wsum = 0;
            for (int bdir = 0; bdir < 26; ++bdir) {
                const std::int32_t q = next[i * 26 + size_t(bdir)];
                if (q < 0 || !out.probes[size_t(q)].valid) continue;
                const float w = kB3[nb.d[bdir][0] + 2] * kB3[nb.d[bdir][1] + 2] * kB3[nb.d[bdir][2] + 2];
                const ProbeRecord& o = out.probes[size_t(q)];
                accumulate(acc.t, o.t, w);
                for (int k = 0; k < 9; ++k) acc.sh.c[k] += o.sh.c[k] * w;
                acc.zh3 += o.zh3_zonal * w;
                wsum += w;
            }
            if (!(wsum > 0)) continue;
            p.t = scale(acc.t, 1.0f / wsum);
            p.sh = acc.sh * (1.0f / wsum);
            p.zh3_zonal = acc.zh3 * (1.0f / wsum);
            p.filled = true;
            ++stats.filled;
        }
    }
    stats.mean_rel_std_before = valid ? rel_before / double(valid) : 0;
    stats.mean_rel_std_after = valid ? rel_after / double(valid) : 0;
    out.meta["denoise"] = "a-trous B3, " + std::to_string(opt.iterations) + " iterations, sigma_l " + std::to_string(opt.sigma_l) +
                          ", sigma_v " + std::to_string(opt.sigma_v) + ", variance " + variance_source_name(opt.variance);
    return out;
}

} // namespace tprobe
