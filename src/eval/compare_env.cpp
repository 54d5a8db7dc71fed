#include "tprobe/eval/compare_env.hpp"

#include "tprobe/core/accumulator.hpp"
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

} // namespace tprobe
