#include "tprobe/reference.hpp"
#include "tprobe/core/ggx.hpp"
#include "tprobe/error.hpp"
#include "tprobe/limits.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <tbb/parallel_for.h>

#include <cmath>

namespace tprobe {

ReferenceResult reference_irradiance(const Scene& scene, const Vec3d& p, const Vec3d& n, std::uint64_t samples, std::uint32_t bounces,
                                     std::uint64_t seed, const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
    const TraceContext ctx(scene, bounces);
    return reference_irradiance(ctx, p, n, samples, seed, progress);
}

ReferenceResult reference_irradiance(const TraceContext& ctx, const Vec3d& p, const Vec3d& n_in, std::uint64_t samples, std::uint64_t seed,
                                     const std::function<void(std::uint64_t, std::uint64_t)>& progress) {
    if (samples == 0) throw Error("reference: --samples must be at least 1");
    if (!isfinite(p)) throw Error("reference: the point is not finite");
    for (int i = 0; i < 3; ++i)
        if (std::fabs(p[i]) > limits::kMaxCoordinate) throw Error("reference: the point lies beyond +-1e12 scene units");
    if (!(length(n_in) > 0) || !isfinite(n_in)) throw Error("reference: the normal must be a finite, non-zero vector");
    const Vec3f n(normalize(n_in));
    const Vec3f pf = ctx.tracer.surface_origin(Vec3f(p), n);
    const Integrator& integ = ctx.integrator;
    const std::uint64_t key = hash_combine(seed, 0x7265666572656e63ull);
    // One estimate of E: pi * E_cos[L] for the sampled part, with the first vertex's emission
    // weighted against one light sample by MIS, plus the analytic lights exactly.
    auto estimate = [&](std::uint64_t i, std::vector<LightSample>& lights, std::vector<DirectLight>& direct) {
        Rng rng(key, i);
        const float u1 = rng.next_float(), u2 = rng.next_float();
        const Vec3f d = normalize(to_world(cosine_hemisphere(u1, u2), n));
        FirstHit hit;
        const float pdf_cos = std::max(0.0f, dot(n, d)) * float(1.0 / kPi);
        const Vec3f L = integ.radiance(pf, d, rng, 0.0f, &hit);
        Vec3d e = Vec3d(L + hit.emitted * power_heuristic(pdf_cos, hit.light_pdf)) * kPi;
        lights.clear();
        integ.light_samples(pf, rng, lights);
        for (const LightSample& ls : lights) {
            const float c = dot(n, ls.wi);
            if (c > 0) e += Vec3d(ls.Le) * double(c * power_heuristic(ls.pdf, c * float(1.0 / kPi)) / ls.pdf);
        }
        direct.clear();
        integ.direct_lights(pf, rng, direct);
        for (const DirectLight& dl : direct)
            e += Vec3d(dl.E) * double(std::max(0.0f, dot(n, dl.dir)));
        return e;
    };
    // Fixed blocks summed in order: the result does not depend on the thread count. The blocks run
    // a chunk at a time, so memory is the same for any sample count.
    const std::uint64_t block = 1024, nblocks = (samples + block - 1) / block, chunk = 4096;
    std::vector<Vec3d> sum(std::min(nblocks, chunk)), sum2(sum.size());
    Vec3d total{}, total2{};
    for (std::uint64_t begin = 0; begin < nblocks; begin += chunk) {
        const std::uint64_t end = std::min(nblocks, begin + chunk);
        tbb::parallel_for(tbb::blocked_range<std::uint64_t>(begin, end, 1), [&](const tbb::blocked_range<std::uint64_t>& r) {
            std::vector<DirectLight> direct;
            std::vector<LightSample> lights;
            for (std::uint64_t b = r.begin(); b != r.end(); ++b) {
                Vec3d s{}, s2{};
                for (std::uint64_t i = b * block; i < std::min(samples, (b + 1) * block); ++i) {
                    const Vec3d e = estimate(i, lights, direct);
                    if (!isfinite(e)) continue;
                    s += e;
                    s2 += e * e;
                }
                sum[b - begin] = s;
                sum2[b - begin] = s2;
            }
        });
        for (std::uint64_t b = begin; b < end; ++b)
            total += sum[b - begin], total2 += sum2[b - begin];
        if (progress) progress(std::min(samples, end * block), samples);
    }
    ReferenceResult res;
    res.samples = samples;
    const double inv = 1.0 / double(samples);
    res.E = total * inv;
    for (int c = 0; c < 3; ++c) {
        const double var =
            std::max(0.0, total2[c] * inv - res.E[c] * res.E[c]) * double(samples) / std::max<double>(1, double(samples - 1));
        res.std_error[c] = std::sqrt(var * inv);
    }
    return res;
}

ReferenceResult reference_specular(const TraceContext& ctx, const Vec3d& p, const Vec3d& n_in, const Vec3d& wo_in, double roughness,
                                   const Vec3d& f0, std::uint64_t samples, std::uint64_t seed) {
    if (samples == 0) throw Error("reference: --samples must be at least 1");
    if (!isfinite(p) || !isfinite(n_in) || !isfinite(wo_in) || !(length(n_in) > 0) || !(length(wo_in) > 0))
        throw Error("reference: the point, normal and view must be finite, and the normal and view non-zero");
    const Vec3d n = normalize(n_in), wo_w = normalize(wo_in);
    Vec3d t, b;
    orthonormal_basis(n, t, b);
    const Vec3d wo{dot(wo_w, t), dot(wo_w, b), std::max(1e-6, dot(wo_w, n))};
    const double alpha = ggx::alpha_of(std::min(1.0, std::max(0.0, roughness)));
    const Vec3f pf = ctx.tracer.surface_origin(Vec3f(p), Vec3f(n));
    const Integrator& integ = ctx.integrator;
    const std::uint64_t key = hash_combine(seed, 0x7370656375ull);
    std::vector<DirectLight> direct;
    std::vector<LightSample> lights;
    Vec3d sum{}, sum2{};
    // One estimate: the lobe's sample with the first vertex's emission weighted against one light
    // sample by MIS (the power heuristic on the lobe's density and the lights'), as
    // reference_irradiance does with the cosine, plus the analytic lights exactly.
    for (std::uint64_t i = 0; i < samples; ++i) {
        Rng rng(key, i);
        const double u1 = rng.next_float(), u2 = rng.next_float();
        const Vec3d h = ggx::sample_visible_normal(wo, alpha, u1, u2);
        const Vec3d wi = ggx::reflect(wo, h);
        Vec3d e{};
        const double w = ggx::albedo_weight(wo, wi, alpha);
        if (w > 0) {
            const Vec3f d = Vec3f(normalize(t * wi.x + b * wi.y + n * wi.z));
            FirstHit hit;
            const Vec3d L(integ.radiance(pf, d, rng, 0.0f, &hit));
            const float pdf = float(ggx::reflected_pdf(wo, wi, alpha));
            e = ggx::fresnel_schlick(f0, dot(wo, h)) * (L + Vec3d(hit.emitted) * double(power_heuristic(pdf, hit.light_pdf))) * w;
        }
        lights.clear();
        integ.light_samples(pf, rng, lights);
        for (const LightSample& ls : lights) {
            const Vec3d l{dot(Vec3d(ls.wi), t), dot(Vec3d(ls.wi), b), dot(Vec3d(ls.wi), n)};
            if (!(l.z > 0) || !ls.visible) continue;
            const Vec3d F = ggx::fresnel_schlick(f0, dot(wo, ggx::half_vector(wo, l)));
            const float pdf_lobe = float(ggx::reflected_pdf(wo, l, alpha));
            e += F * Vec3d(ls.Le) * (ggx::brdf(wo, l, alpha) * l.z * double(power_heuristic(ls.pdf, pdf_lobe)) / double(ls.pdf));
        }
        direct.clear();
        integ.direct_lights(pf, rng, direct);
        for (const DirectLight& dl : direct) {
            const Vec3d l{dot(Vec3d(dl.dir), t), dot(Vec3d(dl.dir), b), dot(Vec3d(dl.dir), n)};
            if (!(l.z > 0)) continue;
            const Vec3d F = ggx::fresnel_schlick(f0, dot(wo, ggx::half_vector(wo, l)));
            e += F * Vec3d(dl.E) * (ggx::brdf(wo, l, alpha) * l.z);
        }
        if (!isfinite(e)) continue;
        sum += e;
        sum2 += e * e;
    }
    ReferenceResult res;
    res.samples = samples;
    const double inv = 1.0 / double(samples);
    res.E = sum * inv;
    for (int c = 0; c < 3; ++c) {
        const double var = std::max(0.0, sum2[c] * inv - res.E[c] * res.E[c]) * double(samples) / std::max<double>(1, double(samples - 1));
        res.std_error[c] = std::sqrt(var * inv);
    }
    return res;
}

} // namespace tprobe
