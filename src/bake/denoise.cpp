#include "tprobe/denoise.hpp"

#include "tprobe/error.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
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
    float var = 0;   // measured variance of the mean of Y: luma weight
    float var_v = 0; // trace variance of the mean of v (measured, or the T-only bound): direction weight
};

// A probe's light-group layer as the filter blends it (ProbeLayer's payload): the layers take
// the payload's taps and weights, so the denoised layers sum to the denoised payload.
struct LayerPayload {
    TVectorf t{};
    SHL2RGB<float> sh{};
    float var = 0;
};

// The layers of every probe (by probe index, then layer) in and out of the filter, with each
// probe's exact part (its layer's delta) out while it filters, as ExactParts does the payload's.
class LayerPayloads {
  public:
    explicit LayerPayloads(const ProbeVolume& vol) : K_(vol.layer_names.size()) {
        if (!K_) return;
        data_.resize(vol.probes.size() * K_);
        for (size_t i = 0; i < vol.probes.size(); ++i) {
            const ProbeLayer* l = vol.layers_of(vol.probes[i]);
            for (size_t g = 0; l && g < K_; ++g)
                data_[i * K_ + g] = {l[g].t, l[g].sh, l[g].var_luma};
        }
    }
    size_t layers() const { return K_; }
    LayerPayload* at(size_t i) { return data_.data() + i * K_; }
    const LayerPayload* at(size_t i) const { return data_.data() + i * K_; }
    // Adds sign times each valid probe's layers' exact parts (their SH rebuilt from the T-vector).
    void move_exact(const ProbeVolume& vol, float sign) {
        for (size_t i = 0; K_ && i < vol.probes.size(); ++i) {
            const ProbeLayer* l = vol.layers_of(vol.probes[i]);
            if (!vol.probes[i].valid || !l) continue;
            for (size_t g = 0; g < K_; ++g) {
                const TVectorf& d = l[g].delta;
                if (d.Y == 0 && d.Co == 0 && d.Cg == 0 && d.v == Vec3f{}) continue;
                const SHL2RGB<float> sh = delta_light_sh(d);
                LayerPayload& x = data_[i * K_ + g];
                accumulate(x.t, d, sign);
                for (int c = 0; c < 9; ++c)
                    x.sh.c[c] += sh.c[c] * sign;
            }
        }
    }
    // Writes the filtered layers back into the volume's pool.
    void store(ProbeVolume& vol) const {
        for (size_t i = 0; K_ && i < vol.probes.size(); ++i) {
            const ProbeRecord& p = vol.probes[i];
            if (p.layer_slot == ProbeRecord::kNoLayers) continue;
            ProbeLayer* l = &vol.layer_pool[size_t(p.layer_slot) * K_];
            for (size_t g = 0; g < K_; ++g)
                l[g].t = data_[i * K_ + g].t, l[g].sh = data_[i * K_ + g].sh, l[g].var_luma = data_[i * K_ + g].var;
        }
    }

  private:
    size_t K_;
    std::vector<LayerPayload> data_;
};

// The weight of unit step b in the 3x3x3 poolings: (1/4, 1/2, 1/4) per axis (the centre's is 1/8).
double open_step_weight(int b) {
    static const NeighbourOffsets nb;
    return (nb.d[b][0] ? 0.25 : 0.5) * (nb.d[b][1] ? 0.25 : 0.5) * (nb.d[b][2] ? 0.25 : 0.5);
}

// The filter ping-pongs between the records and one Payload buffer, so it holds no second copy of
// the records. Both views give the kernel the same fields. The luma variance is the measured one
// (var_luma). The direction variance is the measured one (var_v) where the record has it and the
// source asks for it (`larger`: the larger of it and the T-only bound), else the bound; each is
// written back where it was read from, and `larger` writes the filtered variance to both fields so
// that the next read returns it.
struct RecordPayloads {
    ProbeRecord* p;
    VarianceSource dir_src;
    bool measured_v(size_t i) const { return dir_src != VarianceSource::t_only && p[i].var_v >= 0; }
    const TVectorf& t(size_t i) const { return p[i].t; }
    const SHL2RGB<float>& sh(size_t i) const { return p[i].sh; }
    const Vec3f& zh3(size_t i) const { return p[i].zh3_zonal; }
    float var(size_t i) const { return p[i].var_luma; }
    float var_v(size_t i) const {
        if (!measured_v(i)) return p[i].var_t_only;
        return dir_src == VarianceSource::larger ? std::max(p[i].var_v, p[i].var_t_only) : p[i].var_v;
    }
    void set_var(size_t i, float v) const { p[i].var_luma = v; }
    void set_var_v(size_t i, float v) const {
        if (!measured_v(i))
            p[i].var_t_only = v;
        else {
            p[i].var_v = v;
            if (dir_src == VarianceSource::larger) p[i].var_t_only = v;
        }
    }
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

template <typename Src> Payload payload_at(const Src& s, size_t i) {
    return {s.t(i), s.sh(i), s.zh3(i), s.var(i), s.var_v(i)};
}

int sgn(int x) {
    return (x > 0) - (x < 0);
}

// Solves the n x n (n <= 10) system M x = e0 by Gaussian elimination with partial pivoting.
bool solve_e0(double M[10][10], double x[10], int n) {
    double A[10][11];
    for (int r = 0; r < n; ++r) {
        for (int c = 0; c < n; ++c)
            A[r][c] = M[r][c];
        A[r][n] = r == 0 ? 1.0 : 0.0;
    }
    for (int c = 0; c < n; ++c) {
        int piv = c;
        for (int r = c + 1; r < n; ++r)
            if (std::fabs(A[r][c]) > std::fabs(A[piv][c])) piv = r;
        if (!(std::fabs(A[piv][c]) > 1e-12 * std::fabs(M[0][0]))) return false;
        if (piv != c)
            for (int k = 0; k <= n; ++k)
                std::swap(A[c][k], A[piv][k]);
        for (int r = c + 1; r < n; ++r) {
            const double f = A[r][c] / A[c][c];
            for (int k = c; k <= n; ++k)
                A[r][k] -= f * A[c][k];
        }
    }
    for (int r = n - 1; r >= 0; --r) {
        double s = A[r][n];
        for (int k = r + 1; k < n; ++k)
            s -= A[r][k] * x[k];
        x[r] = s / A[r][r];
    }
    return true;
}

} // namespace

void check_denoise_options(const DenoiseOptions& opt) {
    const DenoiseOptions::Research& r = opt.research;
    if (opt.iterations < 0 || opt.iterations > 8) throw Error("denoise: --iterations must be in [0, 8]");
    if (opt.linear_iterations < 0 || opt.linear_iterations > 8) throw Error("denoise: --linear-iterations must be in [0, 8]");
    if (!(opt.sigma_l > 0) || !(opt.sigma_v > 0)) throw Error("denoise: --sigma-l and --sigma-v must be positive");
    if (!(opt.sigma_g >= 0)) throw Error("denoise: --sigma-g must be >= 0");
    if (!std::isfinite(opt.sigma_l) || !std::isfinite(opt.sigma_v) || !std::isfinite(opt.sigma_g))
        throw Error("denoise: --sigma-l, --sigma-v and --sigma-g must be finite");
    // The research switches (no CLI options: named as fields).
    if (r.quadratic_iterations < 0 || r.quadratic_iterations > 8) throw Error("denoise: research.quadratic_iterations must be in [0, 8]");
    if (r.guide_passes < 0 || r.guide_passes > 8) throw Error("denoise: research.guide_passes must be in [0, 8]");
    if (!(r.linear_select >= 0) || !std::isfinite(r.linear_select) || !(r.quadratic_select >= 0) || !std::isfinite(r.quadratic_select))
        throw Error("denoise: research.linear_select and research.quadratic_select must be finite and >= 0");
    if (!(r.ridge >= 0) || !std::isfinite(r.ridge)) throw Error("denoise: research.ridge must be finite and >= 0");
    if (!(r.guide_width > 0) || !std::isfinite(r.guide_width)) throw Error("denoise: research.guide_width must be finite and positive");
}

namespace {

// The settings, as the output's "denoise" metadata names them. The luma variance is the measured
// one and the range kernels Gaussian: the text still says so, as volumes written when those were
// options do.
std::string describe(const DenoiseOptions& opt) {
    const DenoiseOptions::Research& r = opt.research;
    return "a-trous B3, " + std::to_string(opt.iterations) + " iterations, sigma_l " + std::to_string(opt.sigma_l) + ", sigma_v " +
           std::to_string(opt.sigma_v) + " (gaussian range kernels), variance measured, direction variance " +
           variance_source_name(r.direction_variance) + ", linear iterations " +
           std::to_string(std::min(opt.linear_iterations, opt.iterations)) + ", of them second-order " +
           std::to_string(std::min({r.quadratic_iterations, opt.linear_iterations, opt.iterations})) + " (fit shares: linear " +
           (r.linear_select > 0 ? "selected, k " + std::to_string(r.linear_select) : std::string("whole")) + ", second-order selected, k " +
           std::to_string(r.quadratic_select) + ")" +
           (r.pooling != VariancePooling::none ? std::string(", variance pooling ") + variance_pooling_name(r.pooling) : std::string()) +
           (r.guide_passes > 0
                ? ", guides in the first " + std::to_string(std::min(r.guide_passes, opt.iterations)) + " passes" + " (against the " +
                      guide_noise_name(r.guide_noise) + "'s noise, widths x" + std::to_string(r.guide_width) + ")"
                : std::string()) +
           (opt.sigma_g > 0 ? ", geometry edge-stopping width " + std::to_string(opt.sigma_g) : std::string()) +
           (r.exact_delta_lights ? ", delta lights kept exact" : "") +
           (r.exact_delta_lights && r.penumbra_totals ? ", penumbra probes read their neighbours' emitter light" : "");
}

// The unit steps between probes: the index of the probe in each of the 26 directions (-1: none),
// and which steps are open: the segment was free at bake time (the visibility bits) and each
// probe sees the other by the lookups' rule (visibility.hpp), so no light crosses where lookups
// stop it.
struct UnitSteps {
    std::vector<std::int32_t> next;
    std::vector<std::uint32_t> open;
};
UnitSteps unit_steps(const ProbeVolume& in) {
    static const NeighbourOffsets nb;
    const size_t n = in.probes.size();
    UnitSteps s{std::vector<std::int32_t>(n * 26, -1), std::vector<std::uint32_t>(n, 0)};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const ProbeRecord& p = in.probes[i];
            for (int b = 0; b < 26; ++b) {
                const long q = in.find(p.level, p.i + nb.d[b][0], p.j + nb.d[b][1], p.k + nb.d[b][2]);
                s.next[i * 26 + size_t(b)] = std::int32_t(q);
                if (q >= 0 && (p.visibility >> b & 1u) && p.valid && in.probes[size_t(q)].valid && in.sees(p, in.probes[size_t(q)]) &&
                    in.sees(in.probes[size_t(q)], p))
                    s.open[i] |= 1u << b;
            }
        }
    });
    return s;
}

enum class TapKind { same, total, none };

// The records' exact part (delta lights; emitters seen unshadowed): the filter sees the rest, and
// the same part is added back after it. Its SH is rebuilt from its T-vector (delta_light_sh), its
// zonal coefficient taken around the probe's own axis before the filter.
//
// Taps across kinds (ProbeRecord::emitters_sampled). A probe that saw the emitters in penumbra
// keeps their direct light in its sampled part, an unshadowed one in its exact part and a fully
// shadowed one has none: the latter two's sampled parts are indirect light alone. So a penumbra
// probe p reads such a tap q as its sampled part plus the emitters' light, E_q - E_p (E the
// emitters' share of the exact part, ProbeRecord::delta_emitters: zero at p, at q unless it is
// shadowed), in p's own terms; the delta lights' exact part stays out, as at every tap. A probe
// that is not in penumbra takes no penumbra taps, whose direct light it could not tell from their
// indirect.
class ExactParts {
  public:
    ExactParts(const ProbeVolume& vol, const DenoiseOptions& opt) : in_(vol) {
        const size_t n = vol.probes.size();
        if (opt.research.exact_delta_lights && opt.iterations > 0)
            for (size_t i = 0; i < n; ++i) {
                const ProbeRecord& p = vol.probes[i];
                if (p.valid && (p.delta.Y != 0 || p.delta.Co != 0 || p.delta.Cg != 0 || p.delta.v != Vec3f{}))
                    parts_.push_back({i, zh3_axis(truncate_l1(p.sh))});
            }
        kinds_ = opt.research.penumbra_totals && !parts_.empty() &&
                 std::any_of(vol.probes.begin(), vol.probes.end(), [](const ProbeRecord& p) { return p.valid && p.emitters_sampled; });
        // The emitters' share of each part (ProbeRecord::delta_emitters), its SH and zonal
        // coefficient as move() takes them, for the taps across kinds (about 120 bytes per part).
        if (!kinds_) return;
        emitter_.resize(parts_.size());
        index_.assign(n, -1);
        for (size_t k = 0; k < parts_.size(); ++k) {
            emitter_[k].sh = exact_sh(vol, vol.probes[parts_[k].probe], true);
            emitter_[k].zonal = zh3_zonal_along(emitter_[k].sh, parts_[k].axis);
            index_[parts_[k].probe] = std::int32_t(k);
        }
    }
    // Adds sign times each probe's exact part to its payloads (-1 takes it out, +1 puts it back).
    void move(ProbeVolume& vol, float sign) const {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, parts_.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t k = r.begin(); k != r.end(); ++k) {
                ProbeRecord& p = vol.probes[parts_[k].probe];
                const SHL2RGB<float> sh = exact_sh(vol, p, false);
                const Vec3f zonal = zh3_zonal_along(sh, parts_[k].axis);
                accumulate(p.t, p.delta, sign);
                for (int c = 0; c < 9; ++c)
                    p.sh.c[c] += sh.c[c] * sign;
                p.zh3_zonal += zonal * sign;
            }
        });
    }
    TapKind kind(size_t p, size_t q) const {
        if (!kinds_ || p == q || in_.probes[p].emitters_sampled == in_.probes[q].emitters_sampled) return TapKind::same;
        return in_.probes[p].emitters_sampled ? TapKind::total : TapKind::none;
    }
    // E_q - E_p of a `total` tap, for each payload.
    TVectorf difference_t(size_t p, size_t q) const {
        TVectorf d = in_.probes[q].delta_emitters;
        accumulate(d, in_.probes[p].delta_emitters, -1.0f);
        return d;
    }
    void add_difference_sh(size_t p, size_t q, float w, SHL2RGB<float>& sh, Vec3f& zonal) const {
        const std::int32_t kq = index_[q], kp = index_[p];
        if (kq >= 0) {
            for (int c = 0; c < 9; ++c)
                sh.c[c] += emitter_[size_t(kq)].sh.c[c] * w;
            zonal += emitter_[size_t(kq)].zonal * w;
        }
        if (kp >= 0) {
            for (int c = 0; c < 9; ++c)
                sh.c[c] += emitter_[size_t(kp)].sh.c[c] * -w;
            zonal += emitter_[size_t(kp)].zonal * -w;
        }
    }

    // The SH the filter takes out with an exact part (or, `emitters`, with its emitters' share):
    // rebuilt from its T-vector (delta_light_sh), or with light-group layers the sum of each
    // layer's, which is exact for one delta light per group, and what the layers' filter takes
    // out of theirs (LayerPayloads::move_exact): the filter is linear, so the filtered layers
    // sum to the filtered payload.
    static SHL2RGB<float> exact_sh(const ProbeVolume& vol, const ProbeRecord& p, bool emitters) {
        const ProbeLayer* l = vol.layers_of(p);
        if (!l) return delta_light_sh(emitters ? p.delta_emitters : p.delta);
        SHL2RGB<float> s{};
        for (size_t g = 0; g < vol.layer_names.size(); ++g)
            s += delta_light_sh(emitters ? l[g].delta_emitters : l[g].delta);
        return s;
    }

  private:
    struct Part {
        size_t probe;
        Vec3f axis; // the probe's ZH3 axis before the filter
    };
    struct EmitterPart {
        SHL2RGB<float> sh;
        Vec3f zonal;
    };
    const ProbeVolume& in_;
    std::vector<Part> parts_;
    bool kinds_ = false;
    std::vector<EmitterPart> emitter_;
    std::vector<std::int32_t> index_; // each probe's part in emitter_, or -1
};

// Variance pooling (DenoiseOptions::Research::pooling). Where few samples found the light, one probe's
// estimate is often zero or far off; the per-sample variances n Var of p and its open unit steps
// (weights 1/4, 1/2, 1/4 per axis), divided by p's own n, rarely all miss. Open steps only:
// nothing comes through walls.
void pool_variances(const ProbeVolume& in, const RecordPayloads& records, const UnitSteps& steps, const DenoiseOptions& opt) {
    const size_t n = in.probes.size();
    std::vector<float> pv(n, 0), pvv(n, 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const ProbeRecord& p = in.probes[i];
            if (!p.valid || p.samples == 0) continue;
            double s = 0.125 * double(records.var(i)) * p.samples, sv = 0.125 * double(records.var_v(i)) * p.samples, ws = 0.125;
            for (int b = 0; b < 26; ++b) {
                const long qn = steps.next[i * 26 + size_t(b)];
                if (opt.research.respect_visibility ? !(steps.open[i] & (1u << b)) : (qn < 0 || !in.probes[size_t(qn)].valid)) continue;
                const size_t q = size_t(qn);
                const double w = open_step_weight(b), nq = in.probes[q].samples;
                s += w * double(records.var(q)) * nq, sv += w * double(records.var_v(q)) * nq, ws += w;
            }
            const double ps = s / ws / double(p.samples), psv = sv / ws / double(p.samples);
            const bool mx = opt.research.pooling == VariancePooling::max;
            pv[i] = float(mx ? std::max(ps, double(records.var(i))) : ps);
            pvv[i] = float(mx ? std::max(psv, double(records.var_v(i))) : psv);
        }
    });
    for (size_t i = 0; i < n; ++i) {
        const ProbeRecord& p = in.probes[i];
        if (!p.valid || p.samples == 0) continue;
        records.set_var(i, pv[i]);
        records.set_var_v(i, pvv[i]);
    }
}

// Dilation: invalid probes take the B3-weighted mean of valid unit-step neighbours.
void fill_invalid_probes(ProbeVolume& vol, const UnitSteps& steps, DenoiseStats& stats) {
    static const NeighbourOffsets nb;
    const size_t K = vol.layer_names.size();
    std::vector<LayerPayload> layer_acc(K);
    for (size_t i = 0; i < vol.probes.size(); ++i) {
        ProbeRecord& p = vol.probes[i];
        if (p.valid) continue;
        Payload acc;
        std::fill(layer_acc.begin(), layer_acc.end(), LayerPayload{});
        float wsum = 0;
        for (int bdir = 0; bdir < 26; ++bdir) {
            const std::int32_t q = steps.next[i * 26 + size_t(bdir)];
            if (q < 0 || !vol.probes[size_t(q)].valid) continue;
            const float w = kB3[nb.d[bdir][0] + 2] * kB3[nb.d[bdir][1] + 2] * kB3[nb.d[bdir][2] + 2];
            const ProbeRecord& o = vol.probes[size_t(q)];
            accumulate(acc.t, o.t, w);
            for (int k = 0; k < 9; ++k)
                acc.sh.c[k] += o.sh.c[k] * w;
            acc.zh3 += o.zh3_zonal * w;
            wsum += w;
            if (const ProbeLayer* ol = vol.layers_of(o))
                for (size_t g = 0; g < K; ++g) {
                    accumulate(layer_acc[g].t, ol[g].t, w);
                    for (int k = 0; k < 9; ++k)
                        layer_acc[g].sh.c[k] += ol[g].sh.c[k] * w;
                }
        }
        if (!(wsum > 0)) continue;
        p.t = scale(acc.t, 1.0f / wsum);
        p.sh = acc.sh * (1.0f / wsum);
        p.zh3_zonal = acc.zh3 * (1.0f / wsum);
        if (p.layer_slot != ProbeRecord::kNoLayers)
            for (size_t g = 0; g < K; ++g) {
                ProbeLayer& l = vol.layer_pool[size_t(p.layer_slot) * K + g];
                l.t = scale(layer_acc[g].t, 1.0f / wsum);
                l.sh = layer_acc[g].sh * (1.0f / wsum);
            }
        p.filled = true;
        ++stats.filled;
    }
}

// A tap of a probe's kernel in one pass: the probe it reads, its weight and whether it is read as
// its payload plus E_q - E_p (TapKind::total).
struct Tap {
    size_t q;
    float w;
    bool total;
};

// The edge-stopping guide of a pass's input (DenoiseOptions::Research::guide_passes): per probe the mean of
// Y and v over it and its open unit steps with positive Y, and that mean's variances.
struct Guide {
    float Y = 0, var = 0, var_v = 0;
    Vec3f v{};
};

// The a-trous passes over one volume's probes: the topology, the exact parts and the geometry
// features are set up once; each pass reads one payload source and writes another
// (RecordPayloads or BufferPayloads, never the same).
class AtrousFilter {
  public:
    AtrousFilter(const ProbeVolume& in, const DenoiseOptions& opt, const UnitSteps& steps, const ExactParts& exact)
        : in_(in), opt_(opt), steps_(steps), exact_(exact), n_(in.probes.size()) {
        // Positions (final, in the probe's level spacing) for the fits.
        if (opt.linear_iterations > 0) {
            pos_.resize(n_), inv_h_.resize(n_);
            for (size_t i = 0; i < n_; ++i) {
                pos_[i] = in.lookup_position(in.probes[i]);
                inv_h_[i] = 1.0f / level_spacing(float(in.spacing), in.level_ratio, in.probes[i].level);
            }
        }
        // The geometry term's features (DenoiseOptions::sigma_g), once per probe. Probes with no
        // plane (open space, most of a large volume) have all-zero features, and a pair of them
        // weighs 1 without the 26-term sum on the filter's per-tap path.
        if (opt.sigma_g > 0) {
            proximity_.resize(n_), open_space_.assign(n_, 0);
            for (size_t i = 0; i < n_; ++i) {
                proximity_[i] = surface_proximity(in.probes[i].free.data());
                open_space_[i] = std::all_of(proximity_[i].begin(), proximity_[i].end(), [](float r) { return r == 0.0f; });
            }
        }
    }
    // Pass `it` compares guides of `a` where it is one of the first guide_passes, else the probes.
    template <typename Src> void set_guide(int it, const Src& a) {
        guide_.clear();
        if (it < opt_.research.guide_passes) guide_ = make_guide(a);
    }
    void clear_guide() { guide_.clear(); }
    // The layers the next pass reads and writes (never the same), blended with the payload's taps.
    void set_layers(const LayerPayloads* from, LayerPayloads* to) { layers_from_ = from, layers_to_ = to; }
    // One a-trous pass from `a` into `b` (b never aliases a).
    template <typename Src, typename Dst> void pass(int it, const Src& a, const Dst& b) const {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n_, 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i)
                filter_probe(it, a, b, i);
        });
    }

  private:
    // q = p + (dx, dy, dz), reached by a 26-connected walk whose every step is visible; -1 if not.
    long reach(size_t p, int dx, int dy, int dz) const {
        long cur = long(p);
        while (dx || dy || dz) {
            const int sx = sgn(dx), sy = sgn(dy), sz = sgn(dz);
            const int b = NeighbourOffsets::index_of(sx, sy, sz);
            if (opt_.research.respect_visibility && !(steps_.open[size_t(cur)] & (1u << b))) return -1;
            cur = steps_.next[size_t(cur) * 26 + size_t(b)];
            if (cur < 0) return -1;
            dx -= sx, dy -= sy, dz -= sz;
        }
        return cur;
    }
    float geometry_weight(size_t p, size_t q) const {
        if (open_space_[p] && open_space_[q]) return 1.0f;
        float d2 = 0;
        for (int k = 0; k < kFreeDirections; ++k) {
            const float d = proximity_[p][size_t(k)] - proximity_[q][size_t(k)];
            d2 += d * d;
        }
        const float z2 = d2 / (float(kFreeDirections) * opt_.sigma_g * opt_.sigma_g);
        return std::exp(-0.5f * z2);
    }
    template <typename Src> std::vector<Guide> make_guide(const Src& a) const {
        std::vector<Guide> g(n_);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n_, 256), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                if (!in_.probes[i].valid || !(a.t(i).Y > 0)) continue;
                double s = 0.125, Y = 0.125 * a.t(i).Y, vv = 0.125 * 0.125 * a.var(i), vvv = 0.125 * 0.125 * a.var_v(i);
                Vec3d v = Vec3d(a.t(i).v) * 0.125;
                for (int b = 0; b < 26; ++b) {
                    if (!(steps_.open[i] & (1u << b))) continue;
                    const size_t q = size_t(steps_.next[i * 26 + size_t(b)]);
                    const TapKind kind = exact_.kind(i, q);
                    if (kind == TapKind::none) continue;
                    TVectorf tq = a.t(q);
                    if (kind == TapKind::total) accumulate(tq, exact_.difference_t(i, q));
                    if (!(tq.Y > 0)) continue;
                    const double w = open_step_weight(b);
                    s += w, Y += w * tq.Y, v += Vec3d(tq.v) * w, vv += w * w * a.var(q), vvv += w * w * a.var_v(q);
                }
                g[i] = {float(Y / s), float(vv / (s * s)), float(vvv / (s * s)), Vec3f(v / s)};
            }
        });
        return g;
    }
    // The equivalent kernel l_q = w_q (c . e(d_q)), c = Q^-1 e0, of a weighted least-squares fit
    // read at p: over the 4 terms a + g.d (the linear fit: it keeps the trends the mean bends where
    // the weights are one-sided, beside walls and across a light's falloff) or the 10 terms
    // a + g.d + d^T H d (it also keeps a light's peak, which the linear fit flattens). Ridge step^2
    // on g and step^4 on H (taps in a plane, or too few, leave the mean's answer there). False
    // when Q is singular.
    bool fit_kernel(const Tap* taps, int nt, size_t i, int step, int terms, double* l) const {
        const Vec3f pp = pos_[i];
        auto basis = [](const Vec3f& d, double e[10]) {
            e[0] = 1, e[1] = d.x, e[2] = d.y, e[3] = d.z, e[4] = d.x * d.x, e[5] = d.y * d.y, e[6] = d.z * d.z;
            e[7] = d.x * d.y, e[8] = d.x * d.z, e[9] = d.y * d.z;
        };
        double Q[10][10] = {}, cq[10], e[10];
        for (int t = 0; t < nt; ++t) {
            basis((pos_[taps[t].q] - pp) * inv_h_[i], e);
            for (int r0 = 0; r0 < terms; ++r0)
                for (int c0 = 0; c0 < terms; ++c0)
                    Q[r0][c0] += double(taps[t].w) * e[r0] * e[c0];
        }
        const double s2 = double(step) * double(step);
        for (int r0 = 1; r0 < terms; ++r0)
            Q[r0][r0] += double(opt_.research.ridge) * Q[0][0] * (r0 < 4 ? s2 : s2 * s2);
        if (!solve_e0(Q, cq, terms)) return false;
        for (int t = 0; t < nt; ++t) {
            basis((pos_[taps[t].q] - pp) * inv_h_[i], e);
            double lc = 0;
            for (int k = 0; k < terms; ++k)
                lc += cq[k] * e[k];
            l[t] = double(taps[t].w) * lc;
        }
        return true;
    }
    // Probe i's taps in pass `it` (step 2^it) with their edge-stopping weights; returns how many.
    template <typename Src> int gather_taps(int it, const Src& a, size_t i, Tap taps[125]) const {
        const int step = 1 << it;
        const float cY = a.t(i).Y;
        const bool guided = !guide_.empty();
        const float gY = guided ? guide_[i].Y : cY;
        // Guided passes: the guides' difference against p's own noise or the guide's
        // (DenoiseOptions::Research::guide_noise), widths scaled by guide_width.
        const bool own_noise = !guided || opt_.research.guide_noise == GuideNoise::probe;
        const float sd = std::sqrt(std::max(0.0f, own_noise ? a.var(i) : guide_[i].var)),
                    sdv = std::sqrt(std::max(0.0f, own_noise ? a.var_v(i) : guide_[i].var_v));
        const float width = guided ? opt_.research.guide_width : 1.0f;
        const float eps = 1e-4f * cY; // scale-free floor: a converged probe still blends its equals
        const Vec3f cv = guided ? guide_[i].v : a.t(i).v;
        int nt = 0;
        for (int z = -2; z <= 2; ++z)
            for (int y = -2; y <= 2; ++y)
                for (int x = -2; x <= 2; ++x) {
                    const float h = kB3[x + 2] * kB3[y + 2] * kB3[z + 2];
                    const long q = (x || y || z) ? reach(i, x * step, y * step, z * step) : long(i);
                    if (q < 0 || !in_.probes[size_t(q)].valid) continue;
                    const size_t o = size_t(q);
                    const TapKind kind = exact_.kind(i, o);
                    if (kind == TapKind::none) continue;
                    TVectorf ot = a.t(o);
                    if (kind == TapKind::total) accumulate(ot, exact_.difference_t(i, o));
                    if (!(ot.Y > 0) && q != long(i)) continue;
                    float w = h;
                    if (q != long(i)) {
                        float oY = ot.Y;
                        Vec3f ov = ot.v;
                        if (guided) { // q's guide, in p's terms for a `total` tap as q's payload
                            oY = guide_[o].Y + (ot.Y - a.t(o).Y);
                            ov = guide_[o].v + (ot.v - a.t(o).v);
                        }
                        // Gaussian range kernels: near 1 for differences the noise explains,
                        // vanishing beyond three widths, where a real edge is likely.
                        // The difference against the two probes' RMS standard error, so that q weighs p
                        // as p weighs q. Against p's own alone, a probe whose few samples missed the
                        // light (small Y, small variance) refused its lit neighbours while they took it
                        // in, and light was lost (room B of two-rooms, docs/measurements.md, Denoising).
                        const float var_o = own_noise ? a.var(o) : guide_[o].var, var_vo = own_noise ? a.var_v(o) : guide_[o].var_v;
                        const float sdp = std::sqrt(0.5f * (sd * sd + std::max(0.0f, var_o)));
                        const float sdvp = std::sqrt(0.5f * (sdv * sdv + std::max(0.0f, var_vo)));
                        const float zl = std::fabs(gY - oY) / (width * opt_.sigma_l * sdp + eps),
                                    zv = length(cv - ov) / (width * opt_.sigma_v * sdvp + eps);
                        const float wl = std::exp(-0.5f * zl * zl);
                        const float wv = std::exp(-0.5f * zv * zv);
                        w *= wl * wv;
                        if (opt_.sigma_g > 0) w *= geometry_weight(i, o);
                    }
                    if (!(w > 0)) continue;
                    taps[nt++] = {o, w, kind == TapKind::total};
                }
        return nt;
    }
    // The fits of the first linear_iterations passes (at least 5 taps). Each fit is weighed
    // against the next simpler kernel, b: the linear fit against the weighted mean, the
    // second-order fit (first quadratic_iterations passes) against what that gave. It is taken in
    // proportion alpha = D^2 / (D^2 + k max(0, Var_fit - Var_b)), D = sum (l_q - b_q) Y_q the luma
    // they give apart, so its extra variance is paid only where what it adds stands out of the
    // noise; k = Research::linear_select (0 by default: the linear fit whole, as the mean of a
    // light that changes across the kernel is lower where the light is high, at every such probe
    // alike) and Research::quadratic_select. The taps' weights become the final kernel, sum 1.
    template <typename Src> void fit_taps(int it, const Src& a, size_t i, Tap* taps, int nt, float& wsum) const {
        const int step = 1 << it;
        // A tap's luma as p reads it.
        auto tap_Y = [&](const Tap& tap) { return double(a.t(tap.q).Y) + (tap.total ? double(exact_.difference_t(i, tap.q).Y) : 0.0); };
        double base[125], fit[125];
        for (int t = 0; t < nt; ++t)
            base[t] = double(taps[t].w) / double(wsum);
        auto take = [&](double k) {
            double dY = 0, vf = 0, vb = 0;
            for (int t = 0; t < nt; ++t) {
                const double vq = std::max(0.0, double(a.var(taps[t].q)));
                dY += (fit[t] - base[t]) * tap_Y(taps[t]);
                vf += fit[t] * fit[t] * vq, vb += base[t] * base[t] * vq;
            }
            const double extra = k * std::max(0.0, vf - vb);
            const double alpha = extra > 0 ? dY * dY / (dY * dY + extra) : 1.0;
            for (int t = 0; t < nt; ++t)
                base[t] = alpha * fit[t] + (1 - alpha) * base[t];
        };
        if (fit_kernel(taps, nt, i, step, 4, fit)) take(double(opt_.research.linear_select));
        if (it < opt_.research.quadratic_iterations && nt >= 12 && fit_kernel(taps, nt, i, step, 10, fit))
            take(double(opt_.research.quadratic_select));
        wsum = 0;
        for (int t = 0; t < nt; ++t) {
            taps[t].w = float(base[t]);
            wsum += taps[t].w;
        }
    }
    // Probe i's output of pass `it`: its taps, the fits, the blend of every payload and the
    // variance carried through (Var' = sum f_q^2 Var_q for the final kernel f).
    // The layers of probe i from its final taps (wsum their weights' sum): each layer's tap as the
    // payload's, its `total` taps with the layer's own share of E_q - E_p.
    void filter_layers(size_t i, const Tap* taps, int nt, float wsum) const {
        const size_t K = layers_from_->layers();
        LayerPayload* out = layers_to_->at(i);
        const ProbeLayer* lp = in_.layers_of(in_.probes[i]);
        for (size_t g = 0; g < K; ++g) {
            LayerPayload acc;
            float w2var = 0;
            for (int t = 0; t < nt; ++t) {
                const size_t o = taps[t].q;
                const float w = taps[t].w;
                const LayerPayload& x = layers_from_->at(o)[g];
                accumulate(acc.t, x.t, w);
                for (int k = 0; k < 9; ++k)
                    acc.sh.c[k] += x.sh.c[k] * w;
                w2var += w * w * x.var;
                if (taps[t].total) { // E_q - E_p of this layer, its SH rebuilt as ExactParts does
                    const ProbeLayer* lq = in_.layers_of(in_.probes[o]);
                    TVectorf d = lq[g].delta_emitters;
                    accumulate(d, lp[g].delta_emitters, -1.0f);
                    accumulate(acc.t, d, w);
                    const SHL2RGB<float> sq = delta_light_sh(lq[g].delta_emitters), sp = delta_light_sh(lp[g].delta_emitters);
                    for (int k = 0; k < 9; ++k)
                        acc.sh.c[k] += (sq.c[k] - sp.c[k]) * w;
                }
            }
            const float inv = 1.0f / wsum;
            out[g] = {scale(acc.t, inv), acc.sh * inv, w2var * inv * inv};
        }
    }
    template <typename Src, typename Dst> void filter_probe(int it, const Src& a, const Dst& b, size_t i) const {
        const ProbeRecord& p = in_.probes[i];
        const bool layered = layers_from_ && layers_from_->layers() > 0;
        if (!p.valid || !(a.t(i).Y > 0)) {
            b.store(i, payload_at(a, i));
            if (layered)
                for (size_t g = 0; g < layers_from_->layers(); ++g)
                    layers_to_->at(i)[g] = layers_from_->at(i)[g];
            return;
        }
        Tap taps[125];
        const int nt = gather_taps(it, a, i, taps);
        float wsum = 0;
        for (int t = 0; t < nt; ++t)
            wsum += taps[t].w;
        if (it < opt_.linear_iterations && nt >= 5) fit_taps(it, a, i, taps, nt, wsum);
        Payload acc;
        float w2var = 0, w2varv = 0;
        for (int t = 0; t < nt; ++t) {
            const size_t o = taps[t].q;
            const float w = taps[t].w;
            accumulate(acc.t, a.t(o), w);
            const SHL2RGB<float>& osh = a.sh(o);
            for (int k = 0; k < 9; ++k)
                acc.sh.c[k] += osh.c[k] * w;
            acc.zh3 += a.zh3(o) * w;
            if (taps[t].total) {
                accumulate(acc.t, exact_.difference_t(i, o), w);
                exact_.add_difference_sh(i, o, w, acc.sh, acc.zh3);
            }
            w2var += w * w * a.var(o);
            w2varv += w * w * a.var_v(o);
        }
        const float inv = 1.0f / wsum; // sum l_q = 1 by construction; the mean's wsum >= h(0) > 0
        Payload out;
        out.t = scale(acc.t, inv);
        out.sh = acc.sh * inv;
        out.zh3 = acc.zh3 * inv;
        out.var = w2var * inv * inv;
        out.var_v = w2varv * inv * inv;
        b.store(i, out);
        if (layered) filter_layers(i, taps, nt, wsum);
    }

    const ProbeVolume& in_;
    const DenoiseOptions& opt_;
    const UnitSteps& steps_;
    const ExactParts& exact_;
    const size_t n_;
    std::vector<Vec3f> pos_;
    std::vector<float> inv_h_;
    std::vector<std::array<float, kFreeDirections>> proximity_;
    std::vector<std::uint8_t> open_space_;
    std::vector<Guide> guide_; // empty: the pass compares the probes themselves
    const LayerPayloads* layers_from_ = nullptr;
    LayerPayloads* layers_to_ = nullptr;
};

// The filter's iterations ping-ponging between the records and one buffer.
// The layers (`layers`, the volume's) ping-pong alike, with a buffer of their own.
void filter_records(AtrousFilter& filter, const RecordPayloads& records, LayerPayloads& layers, const DenoiseOptions& opt, size_t n) {
    std::vector<Payload> buf(opt.iterations > 0 ? n : 0);
    const BufferPayloads buffer{buf.data()};
    LayerPayloads layer_buf = layers; // its values are overwritten by the first pass
    for (int it = 0; it < opt.iterations; ++it) {
        if (it % 2 == 0)
            filter.set_guide(it, records), filter.set_layers(&layers, &layer_buf), filter.pass(it, records, buffer);
        else
            filter.set_guide(it, buffer), filter.set_layers(&layer_buf, &layers), filter.pass(it, buffer, records);
    }
    filter.clear_guide();
    filter.set_layers(nullptr, nullptr);
    if (opt.iterations % 2 == 1)
        for (size_t i = 0; i < n; ++i)
            if (records.p[i].valid) {
                records.store(i, buf[i]);
                for (size_t g = 0; g < layers.layers(); ++g)
                    layers.at(i)[g] = layer_buf.at(i)[g];
            }
}

} // namespace

const char* variance_source_name(VarianceSource s) {
    return s == VarianceSource::measured ? "measured" : s == VarianceSource::larger ? "larger" : "t-only";
}

VarianceSource parse_variance_source(const std::string& s) {
    if (s == "measured") return VarianceSource::measured;
    if (s == "t-only") return VarianceSource::t_only;
    if (s == "larger") return VarianceSource::larger;
    throw Error("variance source: expected 'measured', 't-only' or 'larger', got '" + s + "'");
}

const char* guide_noise_name(GuideNoise g) {
    return g == GuideNoise::probe ? "probe" : "guide";
}

GuideNoise parse_guide_noise(const std::string& s) {
    if (s == "probe") return GuideNoise::probe;
    if (s == "guide") return GuideNoise::guide;
    throw Error("guide noise: expected 'probe' or 'guide', got '" + s + "'");
}

const char* variance_pooling_name(VariancePooling p) {
    return p == VariancePooling::none ? "none" : p == VariancePooling::pooled ? "pooled" : "max";
}

VariancePooling parse_variance_pooling(const std::string& s) {
    if (s == "none") return VariancePooling::none;
    if (s == "pooled") return VariancePooling::pooled;
    if (s == "max") return VariancePooling::max;
    throw Error("variance pooling: expected 'none', 'pooled' or 'max', got '" + s + "'");
}

void denoise_in_place(ProbeVolume& vol, const DenoiseOptions& opt, DenoiseStats& stats) {
    check_denoise_options(opt);
    const ProbeVolume& in = vol; // the topology and flags the filter reads; only payloads change
    const size_t n = in.probes.size();
    const UnitSteps steps = unit_steps(in);
    const RecordPayloads records{vol.probes.data(), opt.research.direction_variance};
    double rel_before = 0;
    std::uint64_t valid = 0;
    for (size_t i = 0; i < n; ++i)
        if (in.probes[i].valid && in.probes[i].t.Y > 0) {
            rel_before += std::sqrt(std::max(0.0f, records.var(i))) / in.probes[i].t.Y;
            ++valid;
        }
    const ExactParts exact(vol, opt);
    exact.move(vol, -1.0f);
    LayerPayloads layers(vol);
    const bool exact_layers = opt.research.exact_delta_lights && opt.iterations > 0;
    if (exact_layers) layers.move_exact(vol, -1.0f);
    if (opt.research.pooling != VariancePooling::none && opt.iterations > 0) pool_variances(in, records, steps, opt);
    AtrousFilter filter(in, opt, steps, exact);
    filter_records(filter, records, layers, opt, n);
    exact.move(vol, 1.0f);
    if (exact_layers) layers.move_exact(vol, 1.0f);
    layers.store(vol);
    double rel_after = 0;
    for (size_t i = 0; i < n; ++i) {
        const ProbeRecord& p = vol.probes[i];
        if (!p.valid) continue;
        if (p.t.Y > 0) rel_after += std::sqrt(std::max(0.0f, records.var(i))) / p.t.Y;
        ++stats.filtered;
    }
    if (opt.fill_invalid) fill_invalid_probes(vol, steps, stats);
    stats.mean_rel_std_before = valid ? rel_before / double(valid) : 0;
    stats.mean_rel_std_after = valid ? rel_after / double(valid) : 0;
    vol.meta["denoise"] = describe(opt);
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
