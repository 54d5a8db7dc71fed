#include "tprobe/eval/compare_env.hpp"

#include "tprobe/core/accumulator.hpp"
#include "tprobe/core/ggx.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/core/tl2.hpp"
#include "tprobe/error.hpp"
#include "tprobe/image.hpp"
#include "tprobe/limits.hpp"
#include "trace/environment.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace tprobe {

namespace {

struct Pixel {
    Vec3d L, d;
    double solid_angle;
};

// The map's pixels as (radiance, centre direction, exact solid angle). A constant or procedural
// environment is tabulated at 512x256 first (exact for a constant).
std::vector<Pixel> pixels_of(const Environment& env) {
    if (env.kind == Environment::Kind::none) throw Error("compare-env: the environment is black; nothing to compare");
    const EnvironmentLight light(env);
    const bool map = env.kind == Environment::Kind::map && env.map;
    const int w = map ? env.map->width : 512, h = map ? env.map->height : 256;
    if (w < 1 || h < 1) throw Error("compare-env: the environment map is empty");
    std::vector<Pixel> px(size_t(w) * size_t(h));
    for (int y = 0; y < h; ++y) {
        const double dO = 2 * kPi / w * (std::cos(kPi * y / h) - std::cos(kPi * (y + 1) / h));
        for (int x = 0; x < w; ++x) {
            const Vec3f d = EnvironmentLight::uv_to_dir((float(x) + 0.5f) / float(w), (float(y) + 0.5f) / float(h), env.rotation);
            Pixel& p = px[size_t(y) * size_t(w) + size_t(x)];
            p.d = normalize(Vec3d(d));
            p.L = map ? Vec3d(env.map->at(x, y)) * double(env.scale) : Vec3d(light.eval(d));
            p.solid_angle = dO;
            if (!isfinite(p.L) || p.L.x < 0 || p.L.y < 0 || p.L.z < 0)
                throw Error("compare-env: pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                            ") is not a finite, non-negative radiance");
        }
    }
    return px;
}

} // namespace

EnvProbe make_env_probe(const Environment& env, const EnvCompareSettings& s) {
    if (s.normals < 1) throw Error("compare-env: --normals must be at least 1");
    if (!(env.scale > 0) || !std::isfinite(env.scale)) throw Error("compare-env: --scale must be a finite number > 0");
    const std::vector<Pixel> px = pixels_of(env);
    for (const Pixel& p : px)
        if (!(std::max(p.L.x, std::max(p.L.y, p.L.z)) <= limits::kMaxRadiance))
            throw Error("compare-env: the map's brightest radiance times --scale exceeds 1e12 W m^-2 sr^-1, the largest a probe stores; "
                        "lower --scale");
    EnvProbe out;
    ProbeAccumulator acc;
    if (s.rays == 0) {
        for (const Pixel& p : px)
            acc.add(p.L, p.d, p.solid_angle); // sums stay undivided: the integrals
        out.probe.t = acc.t.cast<float>();
        out.probe.sh = acc.sh.cast<float>();
        out.probe.zh3_zonal = Vec3f(zh3_from_l2(acc.sh).zonal);
    } else {
        const EnvironmentLight light(env);
        Rng rng(s.seed, 0x656e76);
        const Rotation rot = random_rotation(rng);
        for (std::uint32_t i = 0; i < s.rays; ++i) {
            const Vec3d d = rot.apply(spherical_fibonacci<double>(i, s.rays));
            acc.add(Vec3d(light.eval(Vec3f(d))), d, 4 * kPi);
        }
        const ProbeAccumulator::Result r = acc.finish();
        out.probe.t = r.t.cast<float>();
        out.probe.sh = r.sh.cast<float>();
        out.probe.zh3_zonal = Vec3f(zh3_from_l2(r.sh).zonal);
    }
    // tl2 as stored: the probe's 8-bit ratios against its T-vector, decoded.
    unsigned char bytes[kTl2Bytes];
    encode_tl2(out.probe.t, out.probe.sh, bytes);
    decode_tl2(out.probe.t, bytes, out.probe.tl2);
    out.probe.weight = 1;
    out.probe.probes = 1;
    out.r = out.probe.t.Y > 0 ? double(length(out.probe.t.v) / out.probe.t.Y) : 0.0;
    out.normals.resize(size_t(s.normals));
    out.reference.resize(size_t(s.normals));
    tbb::parallel_for(0, s.normals, [&](int k) {
        const Vec3d n = spherical_fibonacci<double>(std::uint32_t(k), std::uint32_t(s.normals));
        Vec3d e{};
        for (const Pixel& p : px) {
            const double c = dot(n, p.d);
            if (c > 0) e += p.L * (c * p.solid_angle);
        }
        out.normals[size_t(k)] = n;
        out.reference[size_t(k)] = e;
    });
    return out;
}

std::vector<std::pair<Basis, ErrorFigures>> compare_env(const EnvProbe& probe) {
    std::vector<std::pair<Basis, ErrorFigures>> rows;
    for (Basis b : all_bases()) {
        std::vector<ErrorSample> s(probe.normals.size());
        for (size_t k = 0; k < s.size(); ++k)
            s[k] = error_sample(Vec3d(evaluate(probe.probe, b, Vec3f(probe.normals[k]))), probe.reference[k], true);
        rows.emplace_back(b, error_figures(s));
    }
    return rows;
}

Basis specular_method_basis(specular::Method m) {
    switch (m) {
    case specular::Method::tvector:
        return Basis::tvec_ahd;
    case specular::Method::tvector_linear:
        return Basis::tvec_linear;
    case specular::Method::hallucinated:
        return Basis::tvec_hallucinated;
    case specular::Method::tz:
    case specular::Method::tz_split:
        return Basis::tz;
    case specular::Method::tl2:
        return Basis::tl2;
    case specular::Method::sh1_dominant:
    case specular::Method::sh1_linear:
        return Basis::sh1_linear;
    case specular::Method::sh2:
        return Basis::sh2;
    }
    return Basis::sh2;
}

std::vector<SpecularRow> compare_env_specular(const Environment& env, const EnvProbe& probe, const SpecularSettings& s) {
    if (s.views < 1) throw Error("compare-env: --views must be at least 1");
    if (s.roughness.empty()) throw Error("compare-env: --specular needs at least one roughness");
    for (float r : s.roughness)
        if (!(r >= 0 && r <= 1)) throw Error("compare-env: --specular roughness " + std::to_string(r) + " is not in [0, 1]");
    for (int c = 0; c < 3; ++c)
        if (!(s.f0[c] >= 0 && s.f0[c] <= 1)) throw Error("compare-env: --f0 must be three numbers in [0, 1]");
    const std::vector<Pixel> px = pixels_of(env);
    const std::size_t normals = probe.normals.size(), views = std::size_t(s.views), nr = s.roughness.size();
    std::vector<Vec3d> wo(normals * views), ref(normals * views * nr);
    const Vec3d f0(s.f0);
    tbb::parallel_for(std::size_t(0), normals, [&](std::size_t k) {
        const Vec3d n = probe.normals[k];
        Vec3d t, b;
        orthonormal_basis(n, t, b);
        // The pixels above the surface in its frame, and each one's Smith Lambda per roughness.
        struct Above {
            Vec3d w, L;
            double dO;
        };
        std::vector<Above> above;
        for (const Pixel& p : px) {
            const double c = dot(n, p.d);
            if (c > 0 && std::max(p.L.x, std::max(p.L.y, p.L.z)) > 0) above.push_back({{dot(p.d, t), dot(p.d, b), c}, p.L, p.solid_angle});
        }
        std::vector<std::vector<double>> lambda_i(nr, std::vector<double>(above.size()));
        for (std::size_t r = 0; r < nr; ++r)
            for (std::size_t i = 0; i < above.size(); ++i)
                lambda_i[r][i] = ggx::lambda(above[i].w, ggx::alpha_of(double(s.roughness[r])));
        for (std::size_t v = 0; v < views; ++v) {
            // Uniform in solid angle: cos theta uniform in (0, 1], the azimuth on a golden-angle
            // spiral turned by the normal's index so that the normals do not share one pattern.
            const double ct = 1 - (double(v) + 0.5) / double(views), st = std::sqrt(1 - ct * ct);
            const double phi = 2.399963229728653 * double(v) + 0.6180339887498949 * 2 * kPi * double(k);
            const Vec3d o{st * std::cos(phi), st * std::sin(phi), ct};
            wo[k * views + v] = t * o.x + b * o.y + n * o.z;
            for (std::size_t r = 0; r < nr; ++r) {
                const double alpha = ggx::alpha_of(double(s.roughness[r]));
                const double lo = ggx::lambda(o, alpha);
                Vec3d sum{};
                for (std::size_t i = 0; i < above.size(); ++i) {
                    const Above& a = above[i];
                    const Vec3d h = ggx::half_vector(o, a.w);
                    const double f = ggx::distribution(h, alpha) / ((1 + lo + lambda_i[r][i]) * 4 * o.z);
                    sum += ggx::fresnel_schlick(f0, dot(o, h)) * a.L * (f * a.dO); // f cos = D G2 / (4 cos_o)
                }
                ref[(k * views + v) * nr + r] = sum;
            }
        }
    });
    std::vector<SpecularRow> rows;
    for (std::size_t r = 0; r < nr; ++r) {
        const specular::Lobe lobe{s.roughness[r], s.f0};
        for (int m = 0; m < specular::kMethodCount; ++m) {
            std::vector<ErrorSample> e(normals * views);
            for (std::size_t k = 0; k < normals; ++k)
                for (std::size_t v = 0; v < views; ++v) {
                    const Vec3f est =
                        evaluate_specular(probe.probe, specular::Method(m), Vec3f(probe.normals[k]), Vec3f(wo[k * views + v]), lobe);
                    e[k * views + v] = error_sample(Vec3d(est), ref[(k * views + v) * nr + r], true, std::uint32_t(k), 1.0, 1);
                }
            rows.push_back({s.roughness[r], specular::Method(m), error_figures(e)});
        }
    }
    return rows;
}

} // namespace tprobe
