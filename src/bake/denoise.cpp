#include "tprobe/denoise.hpp"

#include "tprobe/error.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <utility>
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
    float var_v = 0;    // trace variance of the mean of v (measured, or the T-only bound): direction weight
};

// The filter ping-pongs between the records and one Payload buffer, so it holds no second copy of
// the records. Both views give the kernel the same fields. The direction variance is the measured
// one (var_v) where the record has it and the source asks for it, else the T-only bound; each is
// written back where it was read from.
struct RecordPayloads {
    ProbeRecord* p;
    VarianceSource src;
    VarianceSource dir_src;
    bool measured_v(size_t i) const { return dir_src == VarianceSource::measured && p[i].var_v >= 0; }
    const TVectorf& t(size_t i) const { return p[i].t; }
    const SHL2RGB<float>& sh(size_t i) const { return p[i].sh; }
    const Vec3f& zh3(size_t i) const { return p[i].zh3_zonal; }
    float var(size_t i) const { return src == VarianceSource::measured ? p[i].var_luma : p[i].var_t_only; }
    float var_v(size_t i) const { return measured_v(i) ? p[i].var_v : p[i].var_t_only; }
    void set_var(size_t i, float v) const { (src == VarianceSource::measured ? p[i].var_luma : p[i].var_t_only) = v; }
    void set_var_v(size_t i, float v) const { (measured_v(i) ? p[i].var_v : p[i].var_t_only) = v; }
    void store(size_t i, const Payload& o) const {
        p[i].t = o.t;
        p[i].sh = o.sh;
        p[i].zh3_zonal = o.zh3;
        set_var(i, o.var);
        set_var_v(i, o.var_v);
    }
};

struct BufferPayloads {
    Payload* b;
    const TVectorf& t(size_t i) const { return b[i].t; }
    const SHL2RGB<float>& sh(size_t i) const { return b[i].sh; }
    const Vec3f& zh3(size_t i) const { return b[i].zh3; }
    float var(size_t i) const { return b[i].var; }
    float var_v(size_t i) const { return b[i].var_v; }
    void store(size_t i, const Payload& o) const { b[i] = o; }
};

template <typename Src> Payload payload_at(const Src& s, size_t i) { return {s.t(i), s.sh(i), s.zh3(i), s.var(i), s.var_v(i)}; }

int sgn(int x) { return (x > 0) - (x < 0); }

// Solves the symmetric 4x4 system M x = e0 by Gaussian elimination with partial pivoting; false
// when M is (nearly) singular.
bool solve4(double M[4][4], double x[4]) {
    double A[4][5];
    for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) A[r][c] = M[r][c];
        A[r][4] = r == 0 ? 1.0 : 0.0;
    }
    for (int c = 0; c < 4; ++c) {
        int piv = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::fabs(A[r][c]) > std::fabs(A[piv][c])) piv = r;
        if (!(std::fabs(A[piv][c]) > 1e-12 * std::fabs(M[0][0]))) return false;
        if (piv != c)
            for (int k = 0; k < 5; ++k) std::swap(A[c][k], A[piv][k]);
        for (int r = c + 1; r < 4; ++r) {
            const double f = A[r][c] / A[c][c];
            for (int k = c; k < 5; ++k) A[r][k] -= f * A[c][k];
        }
    }
    for (int r = 3; r >= 0; --r) {
        double s = A[r][4];
        for (int k = r + 1; k < 4; ++k) s -= A[r][k] * x[k];
        x[r] = s / A[r][r];
    }
    return true;
}

} // namespace

const char* variance_source_name(VarianceSource s) { return s == VarianceSource::measured ? "measured" : "t-only"; }

VarianceSource parse_variance_source(const std::string& s) {
    if (s == "measured") return VarianceSource::measured;
    if (s == "t-only") return VarianceSource::t_only;
    throw Error("--variance: expected 'measured' or 't-only', got '" + s + "'");
}

const char* variance_pooling_name(VariancePooling p) { return p == VariancePooling::none ? "none" : p == VariancePooling::pooled ? "pooled" : "max"; }

VariancePooling parse_variance_pooling(const std::string& s) {
    if (s == "none") return VariancePooling::none;
    if (s == "pooled") return VariancePooling::pooled;
    if (s == "max") return VariancePooling::max;
    throw Error("variance pooling: expected 'none', 'pooled' or 'max', got '" + s + "'");
}

void denoise_in_place(ProbeVolume& vol, const DenoiseOptions& opt, DenoiseStats& stats) {
    if (opt.iterations < 0 || opt.iterations > 8) throw Error("denoise: --iterations must be in [0, 8]");
    if (opt.linear_iterations < 0 || opt.linear_iterations > 8) throw Error("denoise: --linear-iterations must be in [0, 8]");
    if (!(opt.ridge >= 0)) throw Error("denoise: the ridge must be >= 0");
    if (!(opt.sigma_l > 0) || !(opt.sigma_v > 0)) throw Error("denoise: --sigma-l and --sigma-v must be positive");
    const ProbeVolume& in = vol; // the topology and flags the filter reads; only payloads change
    const size_t n = in.probes.size();
    static const NeighbourOffsets nb;
    // Unit-step neighbour table: index of the probe in each of the 26 directions, or -1.
    std::vector<std::int32_t> next(n * 26, -1);
    // A step is open when its segment was free at bake time (the visibility bits) and each probe
    // sees the other by the lookups' rule (visibility.hpp), so no light crosses where lookups stop it.
    std::vector<std::uint32_t> open_step(n, 0);
    auto position = [&](const ProbeRecord& p) { return in.lookup_position(p); };
    auto sees = [&](const ProbeRecord& from, const ProbeRecord& to) { return in.sees(from, to); };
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
    // Positions (final, in the probe's level spacing) for the first-order fit.
    std::vector<Vec3f> pos(opt.linear_iterations > 0 ? n : 0);
    std::vector<float> inv_h(opt.linear_iterations > 0 ? n : 0);
    for (size_t i = 0; i < pos.size(); ++i) {
        pos[i] = position(in.probes[i]);
        inv_h[i] = 1.0f / level_spacing(float(in.spacing), in.level_ratio, in.probes[i].level);
    }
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

    const RecordPayloads records{vol.probes.data(), opt.variance, opt.direction_variance};
    double rel_before = 0;
    std::uint64_t valid = 0;
    for (size_t i = 0; i < n; ++i)
        if (in.probes[i].valid && in.probes[i].t.Y > 0) {
            rel_before += std::sqrt(std::max(0.0f, records.var(i))) / in.probes[i].t.Y;
            ++valid;
        }
    if (opt.pooling != VariancePooling::none && opt.iterations > 0) {
        // Where few samples found the light, one probe's estimate is often zero or far off; the
        // per-sample variances n Var of p and its open unit steps (weights 1/4, 1/2, 1/4 per
        // axis), divided by p's own n, rarely all miss. Open steps only: nothing comes through walls.
        auto k3 = [&](int b) { return (nb.d[b][0] ? 0.25 : 0.5) * (nb.d[b][1] ? 0.25 : 0.5) * (nb.d[b][2] ? 0.25 : 0.5); };
        std::vector<float> pv(n, 0), pvv(n, 0);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const ProbeRecord& p = in.probes[i];
                if (!p.valid || p.samples == 0) continue;
                double s = 0.125 * double(records.var(i)) * p.samples, sv = 0.125 * double(records.var_v(i)) * p.samples, ws = 0.125;
                for (int b = 0; b < 26; ++b) {
                    const long qn = next[i * 26 + size_t(b)];
                    if (opt.respect_visibility ? !(open_step[i] & (1u << b)) : (qn < 0 || !in.probes[size_t(qn)].valid)) continue;
                    const size_t q = size_t(qn);
                    const double w = k3(b), nq = in.probes[q].samples;
                    s += w * double(records.var(q)) * nq, sv += w * double(records.var_v(q)) * nq, ws += w;
                }
                const double ps = s / ws / double(p.samples), psv = sv / ws / double(p.samples);
                const bool mx = opt.pooling == VariancePooling::max;
                pv[i] = float(mx ? std::max(ps, double(records.var(i))) : ps);
                pvv[i] = float(mx ? std::max(psv, double(records.var_v(i))) : psv);
            }
        });
        for (size_t i = 0; i < n; ++i) {
            const ProbeRecord& p = vol.probes[i];
            if (!p.valid || p.samples == 0) continue;
            records.set_var(i, pv[i]);
            records.set_var_v(i, pvv[i]);
        }
    }
    // One a-trous pass from `a` into `b` (b never aliases a).
    auto pass = [&](int it, const auto& a, const auto& b) {
        const int step = 1 << it;
        const bool linear = it < opt.linear_iterations;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const ProbeRecord& p = in.probes[i];
                const float cY = a.t(i).Y;
                if (!p.valid || !(cY > 0)) {
                    b.store(i, payload_at(a, i));
                    continue;
                }
                const float sd = std::sqrt(std::max(0.0f, a.var(i))), sdv = std::sqrt(std::max(0.0f, a.var_v(i)));
                const float eps = 1e-4f * cY; // scale-free floor: a converged probe still blends its equals
                const Vec3f cv = a.t(i).v;
                struct Tap {
                    size_t q;
                    float w;
                };
                Tap taps[125];
                int nt = 0;
                for (int z = -2; z <= 2; ++z)
                    for (int y = -2; y <= 2; ++y)
                        for (int x = -2; x <= 2; ++x) {
                            const float h = kB3[x + 2] * kB3[y + 2] * kB3[z + 2];
                            const long q = (x || y || z) ? reach(i, x * step, y * step, z * step) : long(i);
                            if (q < 0 || !in.probes[size_t(q)].valid) continue;
                            const size_t o = size_t(q);
                            const TVectorf& ot = a.t(o);
                            if (!(ot.Y > 0) && q != long(i)) continue;
                            float w = h;
                            if (q != long(i)) {
                                const float wl = std::exp(-std::fabs(cY - ot.Y) / (opt.sigma_l * sd + eps));
                                const float wv = std::exp(-length(cv - ot.v) / (opt.sigma_v * sdv + eps));
                                w *= wl * wv;
                            }
                            if (!(w > 0)) continue;
                            taps[nt++] = {o, w};
                        }
                float wsum = 0;
                for (int t = 0; t < nt; ++t) wsum += taps[t].w;
                // The log-luma fit's result is the mean's kernel scaled by `gain`, with the variance
                // its fit adds (extra_var); 1 and 0 otherwise.
                float gain = 1, extra_var = 0;
                if (linear && nt >= 5) {
                    // Weighted least squares of a + g.(x_q - x_p), read at p: the equivalent kernel
                    // l_q = w_q (c0 + c.d_q), c = M^-1 e0, keeps linear trends that the mean bends
                    // where the weights are one-sided (beside walls, across a light's falloff).
                    double M[4][4] = {};
                    const Vec3f pp = pos[i];
                    for (int t = 0; t < nt; ++t) {
                        const Vec3f d = (pos[taps[t].q] - pp) * inv_h[i];
                        const double e[4] = {1, d.x, d.y, d.z};
                        for (int r0 = 0; r0 < 4; ++r0)
                            for (int c0 = 0; c0 < 4; ++c0) M[r0][c0] += double(taps[t].w) * e[r0] * e[c0];
                    }
                    // Ridge on g (taps in a plane, or too few) leaves the mean's answer there.
                    for (int r0 = 1; r0 < 4; ++r0) M[r0][r0] += double(opt.ridge) * M[0][0] * double(step) * double(step);
                    double c[4];
                    if (opt.log_fit && solve4(M, c)) {
                        // The same fit on ln Y (a light's 1/r^2 falloff is closer to linear there),
                        // read at p and clamped to the taps' range; its payload is the mean's, scaled
                        // to that luma, taken in proportion alpha as below (delta-method variance).
                        double lnY = 0, vl = 0, vm = 0, Ym = 0, lo = 1e300, hi = 0;
                        for (int t = 0; t < nt; ++t) {
                            const Vec3f d = (pos[taps[t].q] - pp) * inv_h[i];
                            const double lq = double(taps[t].w) * (c[0] + c[1] * d.x + c[2] * d.y + c[3] * d.z);
                            const double m = double(taps[t].w) / double(wsum), vq = std::max(0.0, double(a.var(taps[t].q)));
                            const double Yq = double(a.t(taps[t].q).Y);
                            lnY += lq * std::log(Yq);
                            vl += lq * lq * vq / (Yq * Yq), vm += m * m * vq;
                            Ym += m * Yq, lo = std::min(lo, Yq), hi = std::max(hi, Yq);
                        }
                        const double Yl = std::min(hi, std::max(lo, std::exp(lnY)));
                        vl *= Yl * Yl;
                        const double dY = Yl - Ym;
                        const double extra = double(opt.linear_select) * std::max(0.0, vl - vm);
                        const double alpha = extra > 0 ? dY * dY / (dY * dY + extra) : 1.0;
                        if (Ym > 0) {
                            gain = float(1 + alpha * (Yl / Ym - 1));
                            extra_var = float(alpha * alpha * std::max(0.0, vl - vm));
                        }
                    } else if (!opt.log_fit && solve4(M, c)) {
                        // Equivalent kernels of the mean (m) and of the fit (l), the luma they give
                        // apart, and the variance the fit adds: the fit is taken in proportion
                        // alpha = D^2 / (D^2 + k (Var_l - Var_m)), so where no trend stands out of
                        // the noise the mean's lower variance wins.
                        double l[125], dY = 0, vl = 0, vm = 0;
                        for (int t = 0; t < nt; ++t) {
                            const Vec3f d = (pos[taps[t].q] - pp) * inv_h[i];
                            l[t] = double(taps[t].w) * (c[0] + c[1] * d.x + c[2] * d.y + c[3] * d.z);
                            const double m = double(taps[t].w) / double(wsum), vq = std::max(0.0, double(a.var(taps[t].q)));
                            dY += (l[t] - m) * double(a.t(taps[t].q).Y);
                            vl += l[t] * l[t] * vq, vm += m * m * vq;
                        }
                        const double extra = double(opt.linear_select) * std::max(0.0, vl - vm);
                        const double alpha = extra > 0 ? dY * dY / (dY * dY + extra) : 1.0;
                        const double inv_w = 1.0 / double(wsum);
                        wsum = 0;
                        for (int t = 0; t < nt; ++t) {
                            taps[t].w = alpha == 1.0 ? float(l[t]) : float(alpha * l[t] + (1 - alpha) * double(taps[t].w) * inv_w);
                            wsum += taps[t].w;
                        }
                    }
                }
                Payload acc;
                float w2var = 0, w2varv = 0;
                for (int t = 0; t < nt; ++t) {
                    const size_t o = taps[t].q;
                    const float w = taps[t].w;
                    accumulate(acc.t, a.t(o), w);
                    const SHL2RGB<float>& osh = a.sh(o);
                    for (int k = 0; k < 9; ++k) acc.sh.c[k] += osh.c[k] * w;
                    acc.zh3 += a.zh3(o) * w;
                    w2var += w * w * a.var(o);
                    w2varv += w * w * a.var_v(o);
                }
                const float inv = 1.0f / wsum; // sum l_q = 1 by construction; the mean's wsum >= h(0) > 0
                const float ginv = inv * gain;
                Payload out;
                out.t = scale(acc.t, ginv);
                out.sh = acc.sh * ginv;
                out.zh3 = acc.zh3 * ginv;
                out.var = w2var * ginv * ginv + extra_var;
                out.var_v = w2varv * ginv * ginv;
                b.store(i, out);
            }
        });
    };
    {
        std::vector<Payload> buf(opt.iterations > 0 ? n : 0);
        const BufferPayloads buffer{buf.data()};
        for (int it = 0; it < opt.iterations; ++it) {
            if (it % 2 == 0) pass(it, records, buffer);
            else pass(it, buffer, records);
        }
        if (opt.iterations % 2 == 1)
            for (size_t i = 0; i < n; ++i)
                if (in.probes[i].valid) records.store(i, buf[i]);
    }
    double rel_after = 0;
    for (size_t i = 0; i < n; ++i) {
        const ProbeRecord& p = vol.probes[i];
        if (!p.valid) continue;
        if (p.t.Y > 0) rel_after += std::sqrt(std::max(0.0f, records.var(i))) / p.t.Y;
        ++stats.filtered;
    }
    if (opt.fill_invalid) {
        // Dilation: invalid probes take the B3-weighted mean of valid unit-step neighbours.
        for (size_t i = 0; i < n; ++i) {
            ProbeRecord& p = vol.probes[i];
            if (p.valid) continue;
            Payload acc;
            float wsum = 0;
            for (int bdir = 0; bdir < 26; ++bdir) {
                const std::int32_t q = next[i * 26 + size_t(bdir)];
                if (q < 0 || !vol.probes[size_t(q)].valid) continue;
                const float w = kB3[nb.d[bdir][0] + 2] * kB3[nb.d[bdir][1] + 2] * kB3[nb.d[bdir][2] + 2];
                const ProbeRecord& o = vol.probes[size_t(q)];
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
    vol.meta["denoise"] = "a-trous B3, " + std::to_string(opt.iterations) + " iterations, sigma_l " + std::to_string(opt.sigma_l) +
                          ", sigma_v " + std::to_string(opt.sigma_v) + ", variance " + variance_source_name(opt.variance) +
                          ", direction variance " + variance_source_name(opt.direction_variance) +
                          ", linear iterations " + std::to_string(std::min(opt.linear_iterations, opt.iterations)) + (opt.log_fit ? " (fit on ln Y)" : "") +
                          (opt.pooling != VariancePooling::none ? std::string(", variance pooling ") + variance_pooling_name(opt.pooling) : std::string());
}

ProbeVolume denoise(const ProbeVolume& in, const DenoiseOptions& opt, DenoiseStats& stats) {
    ProbeVolume out = in;
    denoise_in_place(out, opt, stats);
    return out;
}

ProbeVolume denoise(ProbeVolume&& in, const DenoiseOptions& opt, DenoiseStats& stats) {
    denoise_in_place(in, opt, stats);
    return std::move(in);
}

} // namespace tprobe
