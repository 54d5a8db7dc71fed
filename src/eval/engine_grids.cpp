// Engines' own probe grids (engine_grids.hpp, docs/engines.md): one dense grid of SH L2 probes
// (the runtime's blend at each lattice point, invalid points dilated, optionally fitted to the
// runtime's lookup on the scene's surfaces), written in three.js's LightProbeGrid layout or in
// Unity APV's SH L1 texel encoding (export_apv_l1_grid's comment).
//
// three.js (examples/jsm/lighting/LightProbeGridWebGL.js and the shader chunk
// lightprobes_pars_fragment) keeps a grid of nx x ny x nz probes in one RGBA 3D texture of
// nx x ny x 7 (nz + 2) texels. A probe's RGB SH L2 radiance, 27 floats in the order
// c0.r c0.g c0.b c1.r ... c8.b (three's SphericalHarmonics3, the same real basis, order and
// normalisation as core/sh.hpp), is packed four floats to a texel: sub-volume t holds floats
// 4t..4t+3 (the seventh's w is unused). Sub-volume t occupies slices t (nz + 2) .. t (nz + 2) +
// nz + 1, its data in the middle nz and a copy of its first and last data slice at the ends, so
// that the hardware filter never blends two sub-volumes. The grid's box holds one cell per probe,
// the probes at the cells' centres; three reconstructs irradiance as A_l sum c_lm Y_lm(n), each
// channel clamped at 0, as sh_irradiance_linear does.
#include "tprobe/eval/engine_grids.hpp"

#include "tprobe/export.hpp"

#include "io/ktx2.hpp"
#include "io/output_file.hpp"
#include "tprobe/core/half.hpp"
#include "tprobe/error.hpp"
#include "tprobe/runtime/runtime.hpp"
#include "tprobe/scene.hpp"
#include "tprobe/version.hpp"

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_set>

namespace tprobe {

namespace {

constexpr int kSubVolumes = 7;
constexpr int kFloats = 27; // RGB SH L2
constexpr std::uint64_t kMaxProbes = std::uint64_t(1) << 22;

// The lattice points j * s (j in [lo, lo + n)) inside the region.
struct Lattice {
    std::int64_t lo[3] = {0, 0, 0}, n[3] = {0, 0, 0};
    std::uint64_t count() const { return std::uint64_t(n[0]) * std::uint64_t(n[1]) * std::uint64_t(n[2]); }
};

void region_of_probes(const ProbeVolume& vol, Vec3d& lo, Vec3d& hi) {
    const double inf = std::numeric_limits<double>::infinity();
    lo = Vec3d{inf, inf, inf}, hi = Vec3d{-inf, -inf, -inf};
    for (const ProbeRecord& p : vol.probes) {
        if (!p.valid) continue;
        const Vec3f q = vol.lookup_position(p);
        for (int c = 0; c < 3; ++c)
            lo[c] = std::min(lo[c], double(q[c])), hi[c] = std::max(hi[c], double(q[c]));
    }
    if (!(lo.x <= hi.x)) throw Error("export --three-grid: the volume has no valid probe");
}

Lattice lattice_in(const Vec3d& lo, const Vec3d& hi, double s) {
    Lattice l;
    for (int c = 0; c < 3; ++c) {
        // A point within a millionth of a spacing of the region's face is inside it.
        const double a = std::ceil(lo[c] / s - 1e-6), b = std::floor(hi[c] / s + 1e-6);
        if (!(std::fabs(a) < 1e9 && std::fabs(b) < 1e9))
            throw Error("export --three-grid: the region is too far from the origin for the spacing");
        l.lo[c] = std::int64_t(a);
        l.n[c] = std::max<std::int64_t>(0, std::int64_t(b) - std::int64_t(a) + 1);
    }
    return l;
}

// The level-0 lattice points whose probe the bake found inside geometry (invalid), packed keys.
std::uint64_t lattice_key(std::int64_t i, std::int64_t j, std::int64_t k) {
    return (std::uint64_t(i & 0x1fffff) << 42) | (std::uint64_t(j & 0x1fffff) << 21) | std::uint64_t(k & 0x1fffff);
}
std::unordered_set<std::uint64_t> invalid_level0(const ProbeVolume& vol) {
    std::unordered_set<std::uint64_t> out;
    for (const ProbeRecord& p : vol.probes)
        if (p.level == 0 && !p.valid) out.insert(lattice_key(p.i, p.j, p.k));
    return out;
}

// Each probe's 27 floats from the runtime's blend; answered[i] 0 where no probe answers, or where
// the point is a level-0 probe's the bake found inside geometry: three blends every probe of a
// cell, so such a point would carry light from the far side of the surface; it takes its
// neighbours' instead (fill_unanswered), as engines dilate invalid probes.
void sample_grid(const ProbeVolume& vol, const rt::Volume& rv, const Lattice& l, double s, std::vector<float>& sh,
                 std::vector<std::uint8_t>& answered) {
    const std::unordered_set<std::uint64_t> inside = invalid_level0(vol);
    const double h0 = vol.spacing;
    rt::SampleOptions o;
    o.normal_bias = 0.0f;      // the point itself: three offsets its lookups along the normal
    o.backface_weight = false; // a probe in open air has no surface to be behind
    o.visibility = false;      // three's grid blends its probes without one
    o.decode = int(Decode::sh2);
    const float up[3] = {0.0f, 0.0f, 1.0f}; // with the options above no weight depends on it
    const std::size_t plane = std::size_t(l.n[0] * l.n[1]);
    tbb::parallel_for(std::int64_t(0), l.n[2], [&](std::int64_t z) {
        for (std::int64_t y = 0; y < l.n[1]; ++y)
            for (std::int64_t x = 0; x < l.n[0]; ++x) {
                const std::size_t i = std::size_t(z) * plane + std::size_t(y * l.n[0] + x);
                const float p[3] = {float(double(l.lo[0] + x) * s), float(double(l.lo[1] + y) * s), float(double(l.lo[2] + z) * s)};
                float c[9][3];
                const std::int64_t li = std::llround(double(p[0]) / h0), lj = std::llround(double(p[1]) / h0),
                                   lk = std::llround(double(p[2]) / h0);
                answered[i] = !inside.count(lattice_key(li, lj, lk)) && rv.sample_sh2_coefficients(p, up, c, o) ? 1 : 0;
                if (!answered[i]) std::memset(c, 0, sizeof c);
                std::memcpy(&sh[i * kFloats], c, sizeof c);
            }
    });
}

// Probes no probe answers take the mean of their answered (or already filled) 26 neighbours,
// pass after pass, each pass reading only the previous one's values (the result does not depend
// on the order). A pass visits only its front: the unknown points next to a known one, found from
// the points the pass before made known. Returns how many were filled.
std::uint64_t fill_unanswered(const Lattice& l, std::vector<float>& sh, std::vector<std::uint8_t>& known) {
    const std::int64_t nx = l.n[0], ny = l.n[1], nz = l.n[2];
    auto neighbours = [&](std::size_t i, auto&& visit) {
        const std::int64_t x = std::int64_t(i) % nx, y = (std::int64_t(i) / nx) % ny, z = std::int64_t(i) / (nx * ny);
        for (std::int64_t dz = -1; dz <= 1; ++dz)
            for (std::int64_t dy = -1; dy <= 1; ++dy)
                for (std::int64_t dx = -1; dx <= 1; ++dx) {
                    const std::int64_t a = x + dx, b = y + dy, c = z + dz;
                    if ((dx | dy | dz) == 0 || a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz) continue;
                    visit(std::size_t((c * ny + b) * nx + a));
                }
    };
    std::vector<std::uint8_t> queued(known.size(), 0);
    std::vector<std::size_t> front;
    auto enqueue_around = [&](std::size_t i) {
        neighbours(i, [&](std::size_t j) {
            if (!known[j] && !queued[j]) queued[j] = 1, front.push_back(j);
        });
    };
    for (std::size_t i = 0; i < known.size(); ++i)
        if (known[i]) enqueue_around(i);
    std::uint64_t filled = 0;
    while (!front.empty()) {
        std::sort(front.begin(), front.end()); // the grid's order, as a full scan visits them
        std::vector<float> values(front.size() * kFloats);
        for (std::size_t k = 0; k < front.size(); ++k) {
            float sum[kFloats] = {};
            int count = 0;
            neighbours(front[k], [&](std::size_t j) {
                if (!known[j]) return;
                for (int f = 0; f < kFloats; ++f)
                    sum[f] += sh[j * kFloats + std::size_t(f)];
                ++count;
            });
            for (int f = 0; f < kFloats; ++f)
                values[k * kFloats + std::size_t(f)] = sum[f] / float(count);
        }
        for (std::size_t k = 0; k < front.size(); ++k) {
            std::memcpy(&sh[front[k] * kFloats], &values[k * kFloats], kFloats * sizeof(float));
            known[front[k]] = 1;
        }
        filled += front.size();
        std::vector<std::size_t> done;
        done.swap(front);
        for (std::size_t i : done)
            enqueue_around(i);
    }
    return filled;
}

// The texture's texels (RGBA, as float) in three's layout: x fastest, then y, then the slices.
std::vector<float> pack_texture(const Lattice& l, const std::vector<float>& sh) {
    const std::int64_t nx = l.n[0], ny = l.n[1], nz = l.n[2], slices = nz + 2;
    std::vector<float> t(std::size_t(nx * ny * slices * kSubVolumes * 4), 0.0f);
    for (int v = 0; v < kSubVolumes; ++v)
        for (std::int64_t slice = 0; slice < slices; ++slice) {
            const std::int64_t z = std::clamp<std::int64_t>(slice - 1, 0, nz - 1); // the ends repeat the edge slices
            for (std::int64_t y = 0; y < ny; ++y)
                for (std::int64_t x = 0; x < nx; ++x) {
                    const std::size_t from = std::size_t((z * ny + y) * nx + x) * kFloats;
                    const std::size_t to = std::size_t(((v * slices + slice) * ny + y) * nx + x) * 4;
                    for (int k = 0; k < 4; ++k) {
                        const int f = 4 * v + k;
                        t[to + std::size_t(k)] = f < kFloats ? sh[from + std::size_t(f)] : 0.0f;
                    }
                }
        }
    return t;
}

// --- The least-squares fit (export.hpp: fit_scene) ------------------------------------------

// One surface point of the fit: the 8 probes three's lookup blends there, their weights, and the
// runtime's SH L2 at the point (the target).
struct FitSample {
    std::uint32_t probe[8];
    float w[8];
    float target[kFloats];
};

// Surface points: on every triangle, points of the 2D R2 low-discrepancy sequence (Roberts 2018,
// alpha = 1/g, 1/g^2 with g the plastic number) folded into the triangle, about
// kSamplesPerCell per grid cell of area; two-sided surfaces from both sides. No randomness: the
// same scene gives the same points.
constexpr double kSamplesPerCell = 16;
constexpr std::uint64_t kMaxFitSamples = std::uint64_t(1) << 21; // 172 bytes each

// three's lookup at surface point x with normal n (lightprobes_pars_fragment): the point moved half
// a cell along the normal, in grid units clamped to the outermost probes, trilinear over the cell.
// False where three would not use the grid (the moved point outside the box by more than 1% of a
// cell).
bool three_weights(const Lattice& l, double s, const Vec3d& box_min, const Vec3d& x, const Vec3d& n, FitSample& f) {
    const Vec3d q = x + n * (0.5 * s);
    double g[3];
    for (int c = 0; c < 3; ++c) {
        const double u = (q[c] - box_min[c]) / s; // 0..n across the box
        if (u < -0.01 || u > double(l.n[c]) + 0.01) return false;
        g[c] = std::clamp(u - 0.5, 0.0, double(l.n[c] - 1));
    }
    std::int64_t i0[3];
    double t[3];
    for (int c = 0; c < 3; ++c) {
        i0[c] = std::min<std::int64_t>(std::int64_t(std::floor(g[c])), std::max<std::int64_t>(l.n[c] - 2, 0));
        t[c] = g[c] - double(i0[c]);
    }
    for (int k = 0; k < 8; ++k) {
        const std::int64_t a = std::min(i0[0] + (k & 1), l.n[0] - 1), b = std::min(i0[1] + ((k >> 1) & 1), l.n[1] - 1),
                           c = std::min(i0[2] + ((k >> 2) & 1), l.n[2] - 1);
        f.probe[k] = std::uint32_t((c * l.n[1] + b) * l.n[0] + a);
        f.w[k] = float(((k & 1) ? t[0] : 1 - t[0]) * ((k & 2) ? t[1] : 1 - t[1]) * ((k & 4) ? t[2] : 1 - t[2]));
    }
    return true;
}

std::vector<FitSample> fit_samples(const Scene& scene, const rt::Volume& rv, const Lattice& l, double s, const Vec3d& box_min,
                                   bool visibility) {
    const std::size_t tris = scene.indices.size() / 3;
    std::vector<double> area(tris);
    double total = 0;
    for (std::size_t t = 0; t < tris; ++t) {
        const Vec3d a(scene.positions[scene.indices[3 * t]]), b(scene.positions[scene.indices[3 * t + 1]]),
            c(scene.positions[scene.indices[3 * t + 2]]);
        area[t] = 0.5 * length(cross(b - a, c - a));
        total += area[t];
    }
    const double density = std::min(kSamplesPerCell / (s * s), double(kMaxFitSamples) / std::max(total, 1e-30));
    rt::SampleOptions o; // the runtime's lookup, as a surface reads the volume
    o.visibility = visibility;
    o.decode = int(Decode::sh2);
    const double a1 = 0.7548776662466927, a2 = 0.5698402909980532; // 1/g, 1/g^2, g = 1.32471795724474602596
    std::vector<FitSample> out;
    for (std::size_t t = 0; t < tris; ++t) {
        const Vec3d a(scene.positions[scene.indices[3 * t]]), b(scene.positions[scene.indices[3 * t + 1]]),
            c(scene.positions[scene.indices[3 * t + 2]]);
        const Vec3d cr = cross(b - a, c - a);
        const double len = length(cr);
        if (!(len > 0)) continue;
        const Vec3d front = cr / len;
        const bool two_sided = scene.materials[scene.tri_material[t]].two_sided;
        const auto count = std::uint64_t(std::ceil(area[t] * density));
        for (std::uint64_t k = 0; k < count; ++k) {
            double u = std::fmod(0.5 + a1 * double(k + 1), 1.0), v = std::fmod(0.5 + a2 * double(k + 1), 1.0);
            if (u + v > 1) u = 1 - u, v = 1 - v;
            const Vec3d x = a + (b - a) * u + (c - a) * v;
            for (int side = 0; side < (two_sided ? 2 : 1); ++side) {
                const Vec3d n = side ? front * -1.0 : front;
                FitSample f;
                if (!three_weights(l, s, box_min, x, n, f)) continue;
                const float p[3] = {float(x.x), float(x.y), float(x.z)}, nf[3] = {float(n.x), float(n.y), float(n.z)};
                float sh[9][3];
                if (!rv.sample_sh2_coefficients(p, nf, sh, o)) continue;
                std::memcpy(f.target, sh, sizeof sh);
                out.push_back(f);
            }
        }
    }
    return out;
}

// How well three's lookup of the grid `sh` meets the samples' targets: the RMS difference over
// all their floats relative to the RMS of the targets.
double fit_residual(const std::vector<FitSample>& samples, const std::vector<float>& sh) {
    double err = 0, ref = 0;
    for (const FitSample& f : samples)
        for (int c = 0; c < kFloats; ++c) {
            double v = 0;
            for (int k = 0; k < 8; ++k)
                v += double(f.w[k]) * double(sh[std::size_t(f.probe[k]) * kFloats + std::size_t(c)]);
            err += (v - f.target[c]) * (v - f.target[c]);
            ref += double(f.target[c]) * f.target[c];
        }
    return ref > 0 ? std::sqrt(err / ref) : 0.0;
}

// Minimises sum over samples |sum_k w_k x_k - target|^2 + lambda sum_p |x_p - x0_p|^2 for each
// of the 27 floats: the normal equations (A^T A + lambda I) x = A^T t + lambda x0 by conjugate
// gradients from x0, the 27 systems (one matrix) in lockstep. lambda is a small fraction of the
// mean weight a sampled probe gets, so the samples decide wherever they reach and x0 holds the
// rest. Sequential sums: the result is the same on every run.
void fit_grid(const std::vector<FitSample>& samples, std::vector<float>& sh, EngineGridStats& stats) {
    const std::size_t n = sh.size() / kFloats;
    std::vector<double> diag(n, 0.0);
    for (const FitSample& f : samples)
        for (int k = 0; k < 8; ++k)
            diag[f.probe[k]] += double(f.w[k]) * double(f.w[k]);
    double sum = 0;
    std::size_t weighted = 0;
    for (double d : diag)
        if (d > 0) sum += d, ++weighted;
    if (!weighted) return;
    const double lambda = 0.05 * sum / double(weighted);
    // Only the probes some sample blends are unknowns: the others' equations are lambda x =
    // lambda x0, so they keep x0, and the solver's vectors hold the blended ones alone.
    constexpr std::uint32_t kNone = ~std::uint32_t(0);
    std::vector<std::uint32_t> slot(n, kNone);
    std::vector<std::size_t> probe_of;
    for (const FitSample& f : samples)
        for (int k = 0; k < 8; ++k)
            if (slot[f.probe[k]] == kNone) slot[f.probe[k]] = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (slot[i] != kNone) slot[i] = std::uint32_t(probe_of.size()), probe_of.push_back(i);
    auto at = [&](const FitSample& f, int k, int c) { return std::size_t(slot[f.probe[k]]) * kFloats + std::size_t(c); };
    // y = (A^T A + lambda I) x
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        for (std::size_t i = 0; i < y.size(); ++i)
            y[i] = lambda * x[i];
        double r[kFloats];
        for (const FitSample& f : samples) {
            std::fill(r, r + kFloats, 0.0);
            for (int k = 0; k < 8; ++k)
                for (int c = 0; c < kFloats; ++c)
                    r[c] += double(f.w[k]) * x[at(f, k, c)];
            for (int k = 0; k < 8; ++k)
                for (int c = 0; c < kFloats; ++c)
                    y[at(f, k, c)] += double(f.w[k]) * r[c];
        }
    };
    const std::size_t unknowns = probe_of.size() * kFloats;
    std::vector<double> x(unknowns), b(unknowns), r(unknowns), p(unknowns), ap(unknowns);
    for (std::size_t j = 0; j < probe_of.size(); ++j)
        for (int c = 0; c < kFloats; ++c)
            x[j * kFloats + std::size_t(c)] = sh[probe_of[j] * kFloats + std::size_t(c)];
    for (std::size_t i = 0; i < x.size(); ++i)
        b[i] = lambda * x[i];
    for (const FitSample& f : samples)
        for (int k = 0; k < 8; ++k)
            for (int c = 0; c < kFloats; ++c)
                b[at(f, k, c)] += double(f.w[k]) * double(f.target[c]);
    apply(x, ap);
    for (std::size_t i = 0; i < x.size(); ++i)
        r[i] = b[i] - ap[i], p[i] = r[i];
    auto dots = [&](const std::vector<double>& u, const std::vector<double>& v, double out[kFloats]) {
        std::fill(out, out + kFloats, 0.0);
        for (std::size_t i = 0; i < u.size(); ++i)
            out[i % kFloats] += u[i] * v[i];
    };
    double rr[kFloats], bb[kFloats];
    dots(r, r, rr);
    dots(b, b, bb);
    constexpr int kMaxIterations = 200;
    int it = 0;
    for (; it < kMaxIterations; ++it) {
        bool done = true;
        for (int c = 0; c < kFloats; ++c)
            done = done && rr[c] <= 1e-12 * bb[c];
        if (done) break;
        apply(p, ap);
        double pap[kFloats], alpha[kFloats];
        dots(p, ap, pap);
        for (int c = 0; c < kFloats; ++c)
            alpha[c] = pap[c] > 0 ? rr[c] / pap[c] : 0.0;
        for (std::size_t i = 0; i < x.size(); ++i)
            x[i] += alpha[i % kFloats] * p[i], r[i] -= alpha[i % kFloats] * ap[i];
        double next[kFloats], beta[kFloats];
        dots(r, r, next);
        for (int c = 0; c < kFloats; ++c)
            beta[c] = rr[c] > 0 ? next[c] / rr[c] : 0.0, rr[c] = next[c];
        for (std::size_t i = 0; i < x.size(); ++i)
            p[i] = r[i] + beta[i % kFloats] * p[i];
    }
    stats.unfitted_residual = fit_residual(samples, sh);
    for (std::size_t j = 0; j < probe_of.size(); ++j)
        for (int c = 0; c < kFloats; ++c)
            sh[probe_of[j] * kFloats + std::size_t(c)] = float(x[j * kFloats + std::size_t(c)]);
    stats.fit_samples = samples.size();
    stats.fit_iterations = it;
    stats.fit_residual = fit_residual(samples, sh);
}

} // namespace

const char* engine_grid_fit_name(EngineGridFit f) {
    switch (f) {
    case EngineGridFit::points:
        return "points";
    case EngineGridFit::lookup:
        return "lookup";
    case EngineGridFit::lookup_no_visibility:
        return "lookup-no-visibility";
    }
    return "unknown";
}

EngineGridFit parse_engine_grid_fit(const std::string& name) {
    for (int f = 0; f < kEngineGridFitCount; ++f)
        if (name == engine_grid_fit_name(EngineGridFit(f))) return EngineGridFit(f);
    throw Error("--three-fit '" + name + "' is not one of points, lookup, lookup-no-visibility");
}

namespace {

// The grid every engine adapter starts from: the lattice, and each point's 27 floats (RGB SH L2
// radiance) blended, dilated and, where asked, fitted. `what` names the export in errors;
// `slices(nz)` is the texture depth the engine's layout needs for nz probes along z.
struct DenseGrid {
    Lattice l;
    double s = 0;
    std::vector<float> sh;
    float largest = 0.0f; // of |sh|
};
template <typename Slices>
DenseGrid dense_grid(const ProbeVolume& vol, const EngineGridOptions& opt, const std::string& what, Slices&& slices,
                     EngineGridStats& stats) {
    DenseGrid g;
    g.s = opt.spacing > 0 ? opt.spacing : vol.spacing;
    const double s = g.s;
    if (!(s > 0) || !std::isfinite(s)) throw Error(what + ": the spacing must be positive and finite");
    Vec3d lo = opt.region_min, hi = opt.region_max;
    if (!opt.has_region) region_of_probes(vol, lo, hi);
    for (int c = 0; c < 3; ++c)
        if (!(std::isfinite(lo[c]) && std::isfinite(hi[c]) && lo[c] <= hi[c]))
            throw Error(what + ": the region's minimum must not exceed its maximum on any axis, and both must be finite");
    g.l = lattice_in(lo, hi, s);
    const Lattice& l = g.l;
    if (!l.count()) throw Error(what + ": no lattice point of spacing " + std::to_string(s) + " lies in the region");
    const std::int64_t depth = slices(l.n[2]);
    if (l.n[0] > kEngineGridMaxExtent || l.n[1] > kEngineGridMaxExtent || depth > kEngineGridMaxExtent || l.count() > kMaxProbes)
        throw Error(what + ": a grid of " + std::to_string(l.n[0]) + " x " + std::to_string(l.n[1]) + " x " + std::to_string(l.n[2]) +
                    " probes needs a " + std::to_string(l.n[0]) + " x " + std::to_string(l.n[1]) + " x " + std::to_string(depth) +
                    " texture; at most " + std::to_string(kEngineGridMaxExtent) + " texels along each axis and " +
                    std::to_string(kMaxProbes) + " probes: choose a larger spacing or a smaller region");

    // The volume as the runtime reads it, in float, with SH L2 itself beside the T-vector.
    ExportOptions eo;
    eo.half = false, eo.tl2 = false, eo.sh2 = true, eo.decode = "sh2";
    ExportStats es;
    const std::string nvdb = export_nanovdb_bytes(vol, eo, es);
    const rt::AlignedBytes aligned(nvdb.data(), nvdb.size());
    rt::Volume rv;
    if (const rt::Status st = rv.load(aligned.data(), aligned.size()); st != rt::Status::ok)
        throw Error(what + ": the volume does not load in the runtime: " + rt::status_text(st));

    g.sh.assign(std::size_t(l.count()) * kFloats, 0.0f);
    std::vector<std::uint8_t> known(std::size_t(l.count()));
    sample_grid(vol, rv, l, s, g.sh, known);
    stats.answered = std::uint64_t(std::count(known.begin(), known.end(), std::uint8_t(1)));
    if (!stats.answered) throw Error(what + ": no probe of the volume answers at any point of the grid");
    stats.filled = fill_unanswered(l, g.sh, known);
    stats.probes = l.count();
    for (int c = 0; c < 3; ++c) {
        stats.resolution[c] = int(l.n[c]);
        stats.box_min[c] = (double(l.lo[c]) - 0.5) * s;
        stats.box_max[c] = (double(l.lo[c] + l.n[c]) - 0.5) * s;
    }
    stats.spacing = s;
    if (opt.fit != EngineGridFit::points) {
        if (!opt.fit_scene) throw Error(what + ": the fit '" + engine_grid_fit_name(opt.fit) + "' needs the scene");
        const std::vector<FitSample> samples = fit_samples(*opt.fit_scene, rv, l, s, stats.box_min, opt.fit == EngineGridFit::lookup);
        fit_grid(samples, g.sh, stats);
    }
    for (float v : g.sh)
        g.largest = std::max(g.largest, std::fabs(v));
    if (!std::isfinite(g.largest)) throw Error(what + ": the volume holds a non-finite SH L2 coefficient");
    return g;
}

nlohmann::ordered_json vec_json(const Vec3d& v) {
    return nlohmann::ordered_json{v.x, v.y, v.z};
}
nlohmann::ordered_json probes_json(const EngineGridStats& stats) {
    return {{"count", stats.probes}, {"answered", stats.answered}, {"filled", stats.filled}};
}
nlohmann::ordered_json fit_json(const EngineGridOptions& opt, const EngineGridStats& stats) {
    return {{"mode", engine_grid_fit_name(opt.fit)},
            {"samples", stats.fit_samples},
            {"iterations", stats.fit_iterations},
            {"relative_rms_residual", stats.fit_residual},
            {"unfitted_relative_rms_residual", stats.unfitted_residual}};
}
nlohmann::ordered_json texture_json(const std::string& name, Ktx2Format f, std::uint32_t x, std::uint32_t y, std::uint32_t z,
                                    int zstd_level) {
    return {{"name", name},
            {"format", ktx2_format_name(f)},
            {"vk_format", std::uint32_t(f)},
            {"extent", {x, y, z}},
            {"supercompression", zstd_level ? "zstd" : "none"}};
}

} // namespace

void export_three_grid(const ProbeVolume& vol, const std::string& dir, const EngineGridOptions& opt, EngineGridStats& stats) {
    check_new_or_empty_folder(dir, "export --three-grid");
    const DenseGrid g = dense_grid(
        vol, opt, "export --three-grid", [](std::int64_t nz) { return kSubVolumes * (nz + 2); }, stats);
    const Lattice& l = g.l;
    // Half holds 65504: above it every value is divided by a power of two, which three's grid
    // intensity multiplies back (exactly).
    stats.intensity = 1.0f;
    if (!opt.float32)
        while (g.largest / stats.intensity > 32768.0f)
            stats.intensity *= 2.0f;
    std::vector<float> texels = pack_texture(l, g.sh);
    for (float& v : texels)
        v /= stats.intensity;

    const std::uint32_t nx = std::uint32_t(l.n[0]), ny = std::uint32_t(l.n[1]), nd = std::uint32_t(kSubVolumes * (l.n[2] + 2));
    const Ktx2Format format = opt.float32 ? Ktx2Format::r32g32b32a32_sfloat : Ktx2Format::r16g16b16a16_sfloat;
    std::string texture;
    const std::string writer = std::string("tprobe ") + tool_version();
    if (opt.float32) {
        texture = ktx2_file({format, nx, ny, nd, texels.data()}, writer, {{"KTXorientation", "rdi"}}, opt.zstd_level);
    } else {
        std::vector<std::uint16_t> half(texels.size());
        for (std::size_t i = 0; i < texels.size(); ++i)
            half[i] = float_to_half_bits(texels[i]);
        texture = ktx2_file({format, nx, ny, nd, half.data()}, writer, {{"KTXorientation", "rdi"}}, opt.zstd_level);
    }

    const Vec3d centre = (stats.box_min + stats.box_max) * 0.5, size = stats.box_max - stats.box_min;
    nlohmann::ordered_json d;
    d["format"] = "tprobe-three-light-probe-grid";
    d["version"] = kThreeGridDescriptorVersion;
    d["generator"] = writer;
    d["texture"] = texture_json("light_probe_grid.ktx2", format, nx, ny, nd, opt.zstd_level);
    d["resolution"] = {l.n[0], l.n[1], l.n[2]};
    d["spacing"] = g.s;
    d["position"] = vec_json(centre); // three's grid is centred on its position
    d["size"] = vec_json(size);
    d["bounds"] = {{"min", vec_json(stats.box_min)}, {"max", vec_json(stats.box_max)}};
    d["intensity"] = stats.intensity;
    d["coefficients"] = "RGB SH L2 radiance, three.js SphericalHarmonics3 order and normalisation";
    d["probes"] = probes_json(stats);
    d["fit"] = fit_json(opt, stats);
    d["units"] = "W m^-2 sr^-1";
    const std::string json = d.dump(2) + "\n";
    stats.bytes = texture.size() + json.size();
    write_folder_atomically(dir, "export --three-grid", [&](const std::string& staging) {
        write_file_atomically(staging + "/light_probe_grid.ktx2", texture);
        write_file_atomically(staging + "/light_probe_grid.json", json);
    });
}

// Unity's adaptive probe volumes, SH L1 (engine_grids.hpp): from a probe's radiance coefficients
// c_i (core/sh.hpp), Unity's convention (IProbePostProcessor: the cosine lobe's A_l and the basis
// normalisation folded in, divided by pi, band 1 reordered to x y z) is
//     L0 = A_0 Y0 c_0 / pi = Y0 c_0,   L1 = A_1 Y1 (c_3, c_1, c_2) / pi = (2/3) Y1 (c_3, c_1, c_2),
// so that L0 + L1 . n = E(n) / pi, E the SH L1 irradiance. Stored (BakingCell.CompressSH, and
// DecodeSH.hlsl's decode with APV_L1_ENCODING_SCALE 2): each L1 component as
//     t = L1 / (4 L0) + 0.5, clamped to [0, 1]  (t = 0.5 where L0 = 0),
// R.x in the half texture beside L0, the rest as 8-bit UNORM, truncated as Unity's baker writes it.
void export_apv_l1_grid(const ProbeVolume& vol, const std::string& dir, const EngineGridOptions& opt, EngineGridStats& stats) {
    check_new_or_empty_folder(dir, "export --apv-grid");
    const DenseGrid g = dense_grid(
        vol, opt, "export --apv-grid", [](std::int64_t nz) { return nz; }, stats);
    const Lattice& l = g.l;
    const std::size_t n = std::size_t(l.count());
    std::vector<std::uint16_t> l0(4 * n);
    std::vector<std::uint8_t> green(4 * n), blue(4 * n);
    const float y0 = float(sh::kY0), y1 = float(2.0 / 3.0 * sh::kY1);
    stats.clamped = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const float* c = &g.sh[i * kFloats]; // c[3 k + channel]
        float enc[3][3];                     // channel, axis x y z
        float base[3];
        for (int ch = 0; ch < 3; ++ch) {
            base[ch] = std::min(y0 * c[ch], 65504.0f);
            const float axis[3] = {y1 * c[9 + ch], y1 * c[3 + ch], y1 * c[6 + ch]}; // (c_3, c_1, c_2): x, y, z
            for (int a = 0; a < 3; ++a) {
                float t = base[ch] > 0 ? axis[a] / (4.0f * base[ch]) + 0.5f : 0.5f;
                if (t < 0.0f || t > 1.0f) ++stats.clamped;
                enc[ch][a] = std::clamp(t, 0.0f, 1.0f);
            }
            if (!(base[ch] > 0)) base[ch] = 0.0f;
        }
        auto unorm8 = [](float t) { return std::uint8_t(t * 255.0f); }; // truncated, as Unity's baker
        for (int ch = 0; ch < 3; ++ch)
            l0[4 * i + std::size_t(ch)] = float_to_half_bits(base[ch]);
        l0[4 * i + 3] = float_to_half_bits(enc[0][0]);
        for (int a = 0; a < 3; ++a)
            green[4 * i + std::size_t(a)] = unorm8(enc[1][a]), blue[4 * i + std::size_t(a)] = unorm8(enc[2][a]);
        green[4 * i + 3] = unorm8(enc[0][1]);
        blue[4 * i + 3] = unorm8(enc[0][2]);
    }
    const std::uint32_t nx = std::uint32_t(l.n[0]), ny = std::uint32_t(l.n[1]), nz = std::uint32_t(l.n[2]);
    const std::string writer = std::string("tprobe ") + tool_version();
    const std::pair<std::string, std::string> orient{"KTXorientation", "rdi"};
    const std::string t0 = ktx2_file({Ktx2Format::r16g16b16a16_sfloat, nx, ny, nz, l0.data()}, writer, {orient}, opt.zstd_level);
    const std::string t1 = ktx2_file({Ktx2Format::r8g8b8a8_unorm, nx, ny, nz, green.data()}, writer, {orient}, opt.zstd_level);
    const std::string t2 = ktx2_file({Ktx2Format::r8g8b8a8_unorm, nx, ny, nz, blue.data()}, writer, {orient}, opt.zstd_level);

    nlohmann::ordered_json d;
    d["format"] = "tprobe-unity-apv-l1-grid";
    d["version"] = kApvGridDescriptorVersion;
    d["generator"] = writer;
    d["textures"] = {texture_json("L0_L1Rx.ktx2", Ktx2Format::r16g16b16a16_sfloat, nx, ny, nz, opt.zstd_level),
                     texture_json("L1G_L1Ry.ktx2", Ktx2Format::r8g8b8a8_unorm, nx, ny, nz, opt.zstd_level),
                     texture_json("L1B_L1Rz.ktx2", Ktx2Format::r8g8b8a8_unorm, nx, ny, nz, opt.zstd_level)};
    d["resolution"] = {l.n[0], l.n[1], l.n[2]};
    d["spacing"] = g.s;
    d["origin"] = vec_json(Vec3d{double(l.lo[0]), double(l.lo[1]), double(l.lo[2])} * g.s); // probe (0, 0, 0), texel centre
    d["decode"] = "L1 = (t - 0.5) * 4 * L0 per channel and axis (Unity DecodeSH, APV_L1_ENCODING_SCALE 2); "
                  "L0 + dot(L1, n) = irradiance / pi";
    d["probes"] = probes_json(stats);
    d["clamped_components"] = stats.clamped;
    d["fit"] = fit_json(opt, stats);
    d["units"] = "W m^-2 sr^-1 (irradiance / pi)";
    const std::string json = d.dump(2) + "\n";
    stats.bytes = t0.size() + t1.size() + t2.size() + json.size();
    write_folder_atomically(dir, "export --apv-grid", [&](const std::string& staging) {
        write_file_atomically(staging + "/L0_L1Rx.ktx2", t0);
        write_file_atomically(staging + "/L1G_L1Ry.ktx2", t1);
        write_file_atomically(staging + "/L1B_L1Rz.ktx2", t2);
        write_file_atomically(staging + "/apv_l1_grid.json", json);
    });
}
} // namespace tprobe
