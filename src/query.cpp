#include "tprobe/query.hpp"

#include "tprobe/error.hpp"

#include <cmath>

namespace tprobe {

const std::vector<Basis>& all_bases() {
    static const std::vector<Basis> b{Basis::tvec_ahd, Basis::tvec_seed, Basis::tvec_linear, Basis::tvec_geomerics, Basis::tvec_blend,
                                      Basis::sh1_linear, Basis::sh1_geomerics, Basis::zh3, Basis::sh2};
    return b;
}

const char* basis_name(Basis b) {
    switch (b) {
    case Basis::tvec_ahd: return "ahd";
    case Basis::tvec_seed: return "seed";
    case Basis::tvec_linear: return "linear";
    case Basis::tvec_geomerics: return "geomerics";
    case Basis::tvec_blend: return "blend";
    case Basis::sh1_linear: return "sh1";
    case Basis::sh1_geomerics: return "sh1-geomerics";
    case Basis::zh3: return "zh3";
    case Basis::sh2: return "sh2";
    }
    return "?";
}

int basis_floats(Basis b) {
    switch (b) {
    case Basis::sh1_linear:
    case Basis::sh1_geomerics: return 12;
    case Basis::zh3: return 15;
    case Basis::sh2: return 27;
    default: return 6;
    }
}

Basis parse_basis(const std::string& name) {
    std::string names;
    for (Basis b : all_bases()) {
        if (name == basis_name(b)) return b;
        names += std::string(names.empty() ? "" : ", ") + basis_name(b);
    }
    throw Error("--basis: unknown basis '" + name + "' (expected one of: " + names + ")");
}

Blend blend_at(const ProbeVolume& vol, const Vec3d& p) {
    if (!isfinite(p)) throw Error("query: the point is not finite");
    const Vec3d g = p / vol.spacing;
    const double fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    if (std::fabs(fx) > 2e9 || std::fabs(fy) > 2e9 || std::fabs(fz) > 2e9) throw Error("query: the point is outside the volume's index range");
    const auto i0 = std::int32_t(fx), j0 = std::int32_t(fy), k0 = std::int32_t(fz);
    const double tx = g.x - fx, ty = g.y - fy, tz = g.z - fz;
    Blend b;
    for (int c = 0; c < 8; ++c) {
        const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
        const double w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        if (!(w > 0)) continue;
        const long q = vol.find(i0 + dx, j0 + dy, k0 + dz);
        if (q < 0) continue;
        const ProbeRecord& r = vol.probes[size_t(q)];
        if (!r.valid || r.samples == 0) continue;
        const float wf = float(w);
        accumulate(b.t, r.t, wf);
        for (int i = 0; i < 9; ++i) b.sh.c[i] += r.sh.c[i] * wf;
        b.zh3_zonal += r.zh3_zonal * wf;
        b.weight += wf;
        ++b.probes;
    }
    if (!(b.weight > 0)) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "query: no valid probe around (%g, %g, %g); the point is outside the baked region or inside geometry",
                      p.x, p.y, p.z);
        throw Error(buf);
    }
    const float inv = 1.0f / b.weight;
    b.t = scale(b.t, inv);
    b.sh = b.sh * inv;
    b.zh3_zonal = b.zh3_zonal * inv;
    return b;
}

Vec3f evaluate(const Blend& b, Basis basis, const Vec3f& n) {
    switch (basis) {
    case Basis::tvec_ahd: return irradiance_rgb(Decode::ahd, b.t, n);
    case Basis::tvec_seed: return irradiance_rgb(Decode::seed, b.t, n);
    case Basis::tvec_linear: return irradiance_rgb(Decode::linear, b.t, n);
    case Basis::tvec_geomerics: return irradiance_rgb(Decode::geomerics, b.t, n);
    case Basis::tvec_blend: return irradiance_rgb(Decode::blend, b.t, n);
    case Basis::sh1_linear: return sh_irradiance_linear(truncate_l1(b.sh), n);
    case Basis::sh1_geomerics: return sh_l1_irradiance_geomerics(truncate_l1(b.sh), n);
    case Basis::zh3: return zh3_irradiance(ZH3RGB<float>{truncate_l1(b.sh), b.zh3_zonal}, n);
    case Basis::sh2: return sh_irradiance_linear(b.sh, n);
    }
    return {};
}

Vec3f query_irradiance(const ProbeVolume& vol, const Vec3d& p, const Vec3d& n, Basis basis) {
    if (!(length(n) > 0) || !isfinite(n)) throw Error("query: the normal must be a finite, non-zero vector");
    return evaluate(blend_at(vol, p), basis, Vec3f(normalize(n)));
}

} // namespace tprobe
