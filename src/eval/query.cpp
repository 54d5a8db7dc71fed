#include "tprobe/eval/query.hpp"

#include "tprobe/core/tl2.hpp"
#include "tprobe/error.hpp"

#include <cmath>
#include <cstdio>

namespace tprobe {

const std::vector<Basis>& all_bases() {
    static const std::vector<Basis> b{Basis::tvec_ahd,   Basis::tvec_literal,      Basis::tvec_linear, Basis::tvec_geomerics,
                                      Basis::tvec_blend, Basis::tvec_hallucinated, Basis::tz,          Basis::tl2,
                                      Basis::sh1_linear, Basis::sh1_geomerics,     Basis::zh3,         Basis::sh2};
    return b;
}

const char* basis_name(Basis b) {
    switch (b) {
    case Basis::tvec_ahd:
        return decode_name(Decode::ahd);
    case Basis::tvec_literal:
        return decode_name(Decode::literal);
    case Basis::tvec_linear:
        return decode_name(Decode::linear);
    case Basis::tvec_geomerics:
        return decode_name(Decode::geomerics);
    case Basis::tvec_blend:
        return decode_name(Decode::blend);
    case Basis::tvec_hallucinated:
        return decode_name(Decode::hallucinated);
    case Basis::tz:
        return decode_name(Decode::tz);
    case Basis::tl2:
        return decode_name(Decode::tl2);
    case Basis::sh1_linear:
        return "sh1";
    case Basis::sh1_geomerics:
        return "sh1-geomerics";
    case Basis::zh3:
        return "zh3";
    case Basis::sh2:
        return "sh2";
    }
    return "?";
}

int basis_floats(Basis b) {
    switch (b) {
    case Basis::sh1_linear:
    case Basis::sh1_geomerics:
        return 12;
    case Basis::tz:
        return 7;
    case Basis::zh3:
        return 15;
    case Basis::sh2:
        return 27;
    case Basis::tl2:
        return 27;
    default:
        return 6;
    }
}

int basis_bytes(Basis b, bool half) {
    const int scalar = half ? 2 : 4;
    switch (b) {
    case Basis::tl2:
        return 6 * scalar + kTl2Bytes;
    default:
        return basis_floats(b) * scalar;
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

LookupOptions in_air_lookup() {
    LookupOptions o;
    o.normal_bias = 0;
    o.backface_weight = false;
    return o;
}

namespace {

// One level's part of a lookup (runtime.hpp's Volume::sample_level, operation for operation): its
// presence at the point (level_presence) and its normalised weights; presence 0 when it has no
// placed corner there or no valid probe to blend.
float lookup_level(const ProbeVolume& vol, int level, const Vec3f& surface, const Vec3f& n, const LookupOptions& o_in, LookupWeights& lw) {
    const float h = level_spacing(float(vol.spacing), vol.level_ratio, level);
    auto view_of = [&](long q, std::int32_t i, std::int32_t j, std::int32_t k, ProbeView& v) {
        if (q < 0) return false;
        const ProbeRecord& r = vol.probes[size_t(q)];
        if (!r.valid || r.samples == 0) return false; // what export leaves out
        std::int16_t off[3];
        offset_code(r.offset, h, off);
        v.id = std::uint32_t(q);
        v.position = probe_position(i, j, k, off, h);
        v.free = r.free.data();
        v.clear = 0; // the shortcut only skips work: the weight is the same without it
        return true;
    };
    // The surface tools in proportion to the evidence of a surface under the point (visibility.hpp).
    // Where the biased point lands in the unbiased cell, its records and views are reused, and the
    // visibility test takes the cone planes the presence read (the same bits either way).
    float sigma = 1.0f;
    bool have_cell = false;
    std::int32_t base0[3] = {0, 0, 0};
    long record0[8];
    ProbeView views0[8];
    bool valid0[8];
    OcclusionCone cones[8];
    if (uses_surface_tools(o_in)) {
        const Vec3f g0 = surface / h;
        const float fx = std::floor(g0.x), fy = std::floor(g0.y), fz = std::floor(g0.z);
        if (std::fabs(fx) < 2e9f && std::fabs(fy) < 2e9f && std::fabs(fz) < 2e9f) {
            base0[0] = std::int32_t(fx), base0[1] = std::int32_t(fy), base0[2] = std::int32_t(fz);
            for (int c = 0; c < 8; ++c) {
                const std::int32_t i = base0[0] + (c & 1), j = base0[1] + ((c >> 1) & 1), k = base0[2] + ((c >> 2) & 1);
                record0[c] = vol.find(level, i, j, k);
                valid0[c] = view_of(record0[c], i, j, k, views0[c]);
            }
            sigma = surface_presence(surface, h, g0.x - fx, g0.y - fy, g0.z - fz, views0, valid0, cones);
            have_cell = true;
        }
    }
    LookupOptions o = o_in;
    if (sigma < 1) o.normal_bias = o_in.normal_bias * sigma;
    const Vec3f p = surface + n * (o.normal_bias * h);
    const Vec3f g = p / h;
    const float fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    if (!(std::fabs(fx) < 2e9f && std::fabs(fy) < 2e9f && std::fabs(fz) < 2e9f))
        throw Error("query: the point is outside the volume's index range");
    const std::int32_t base[3] = {std::int32_t(fx), std::int32_t(fy), std::int32_t(fz)};
    const bool same = have_cell && base[0] == base0[0] && base[1] == base0[1] && base[2] == base0[2];
    const float tx = g.x - fx, ty = g.y - fy, tz = g.z - fz;
    long record[8];
    unsigned placed = 0;
    for (int c = 0; c < 8; ++c) {
        record[c] = same ? record0[c] : vol.find(level, base[0] + (c & 1), base[1] + ((c >> 1) & 1), base[2] + ((c >> 2) & 1));
        if (record[c] >= 0) placed |= 1u << c;
    }
    const float presence = level_presence(tx, ty, tz, placed);
    if (!(presence > 0)) return 0;
    float wc[8];
    std::uint8_t cut;
    presence_corner_weights(
        sigma, o, [&](const LookupOptions& r, float w[8], std::uint8_t& k) { corner_weights(base, h, p, surface, n, tx, ty, tz, r, w, k); },
        wc, cut);
    auto find = [&](std::int32_t i, std::int32_t j, std::int32_t k, ProbeView& v) { return view_of(vol.find(level, i, j, k), i, j, k, v); };
    ProbeView views[8];
    bool present[8];
    for (int c = 0; c < 8; ++c) {
        if (same)
            present[c] = wc[c] > 0 && valid0[c], views[c] = views0[c];
        else
            present[c] = wc[c] > 0 && view_of(record[c], base[0] + (c & 1), base[1] + ((c >> 1) & 1), base[2] + ((c >> 2) & 1), views[c]);
    }
    const CachedVisibilityTest test{cones, have_cell ? 8 : 0};
    if (!resolve_weights(visibility_point(surface, n, h, o), h, wc, views, present, cut, o, find, test, lw)) return 0;
    return presence;
}

} // namespace

Blend blend_at(const ProbeVolume& vol, const Vec3d& p_in, const Vec3d& n_in, const LookupOptions& o) {
    if (!isfinite(p_in)) throw Error("query: the point is not finite");
    if (!(length(n_in) > 0) || !isfinite(n_in)) throw Error("query: the normal must be a finite, non-zero vector");
    // In float, operation for operation as runtime.hpp's Volume::sample: the same point, normal and
    // options give the same weights (tested).
    const Vec3f n(normalize(n_in));
    const Vec3f surface(p_in);
    Blend b;
    float remaining = 1.0f;
    for (int level = 0; level < vol.levels && remaining > 0; ++level) {
        LookupWeights lw;
        const float presence = lookup_level(vol, level, surface, n, o, lw);
        if (!(presence > 0)) continue;
        // The coarsest level takes all that is left (with one level: everything, as a plain lookup).
        const float share = level == vol.levels - 1 ? remaining : remaining * level_share(presence);
        remaining -= share;
        for (int k = 0; k < lw.count; ++k) {
            const ProbeRecord& r = vol.probes[lw.id[k]];
            const float w = lw.w[k] * share;
            accumulate(b.t, r.t, w);
            for (int i = 0; i < 9; ++i)
                b.sh.c[i] += r.sh.c[i] * w;
            // tl2 as stored: the probe's 8-bit ratios against its own T-vector, decoded, then blended.
            unsigned char bytes[kTl2Bytes];
            encode_tl2(r.t, r.sh, bytes);
            float ycc[3][9];
            decode_tl2(r.t, bytes, ycc);
            for (int c = 0; c < 3; ++c)
                for (int i = 0; i < 9; ++i)
                    b.tl2[c][i] += ycc[c][i] * w;
            b.zh3_zonal += r.zh3_zonal * w;
            b.weight += w;
        }
        b.probes += lw.count;
        b.hidden = b.hidden || lw.hidden;
        b.fallback = b.fallback || lw.fallback;
        b.levels |= 1u << level;
    }
    if (!(b.weight > 0)) {
        char buf[160];
        std::snprintf(buf, sizeof buf,
                      "query: no valid probe around (%g, %g, %g); the point is outside the baked region or inside geometry", p_in.x, p_in.y,
                      p_in.z);
        throw Error(buf);
    }
    b.coverage = 1.0f - remaining;
    if (remaining > 0) { // the coarsest level had nothing here (outside the probe bounds): renormalise
        const float inv = 1.0f / b.weight;
        TVectorf t{};
        accumulate(t, b.t, inv);
        b.t = t;
        for (int i = 0; i < 9; ++i)
            b.sh.c[i] = b.sh.c[i] * inv;
        for (auto& channel : b.tl2)
            for (float& c : channel)
                c *= inv;
        b.zh3_zonal = b.zh3_zonal * inv;
        b.weight = 1.0f;
    }
    return b;
}

Vec3f evaluate(const Blend& b, Basis basis, const Vec3f& n) {
    switch (basis) {
    case Basis::tvec_ahd:
        return irradiance_rgb(Decode::ahd, b.t, n);
    case Basis::tvec_literal:
        return irradiance_rgb(Decode::literal, b.t, n);
    case Basis::tvec_linear:
        return irradiance_rgb(Decode::linear, b.t, n);
    case Basis::tvec_geomerics:
        return irradiance_rgb(Decode::geomerics, b.t, n);
    case Basis::tvec_blend:
        return irradiance_rgb(Decode::blend, b.t, n);
    case Basis::tvec_hallucinated:
        return irradiance_rgb(Decode::hallucinated, b.t, n);
    case Basis::tz:
        return irradiance_rgb(Decode::tz, b.t, tvector_zonal_from_zh3(b.zh3_zonal), n);
    case Basis::tl2:
        return tl2_irradiance(b.tl2, n);
    case Basis::sh1_linear:
        return sh_irradiance_linear(truncate_l1(b.sh), n);
    case Basis::sh1_geomerics:
        return sh_l1_irradiance_geomerics(truncate_l1(b.sh), n);
    case Basis::zh3:
        return zh3_irradiance(ZH3RGB<float>{truncate_l1(b.sh), b.zh3_zonal}, n);
    case Basis::sh2:
        return sh_irradiance_linear(b.sh, n);
    }
    return {};
}

Vec3f evaluate_specular(const Blend& b, specular::Method method, const Vec3f& n, const Vec3f& wo, const specular::Lobe& lobe) {
    using specular::Method;
    switch (method) {
    case Method::tvector:
        return specular::shade_tvector(b.t, n, wo, lobe);
    case Method::tvector_linear:
        return specular::shade_tvector_linear(b.t, nullptr, n, wo, lobe);
    case Method::hallucinated: {
        const float z = b.t.Y > 0 ? b.t.Y * hallucinated_zonal(length(b.t.v) / b.t.Y) : 0.0f;
        return specular::shade_tvector_linear(b.t, &z, n, wo, lobe);
    }
    case Method::tz: {
        const float z = tvector_zonal_from_zh3(b.zh3_zonal);
        return specular::shade_tvector_linear(b.t, &z, n, wo, lobe);
    }
    case Method::tl2:
        return specular::shade_ycc_linear(b.tl2, n, wo, lobe);
    case Method::sh1_dominant:
        return specular::shade_sh1_dominant(truncate_l1(b.sh), n, wo, lobe);
    case Method::sh1_linear:
        return specular::shade_sh_linear(truncate_l1(b.sh), n, wo, lobe);
    case Method::sh2:
        return specular::shade_sh_linear(b.sh, n, wo, lobe);
    case Method::tz_split:
        return specular::shade_tz_split(b.t, tvector_zonal_from_zh3(b.zh3_zonal), n, wo, lobe);
    }
    return {};
}

Vec3f query_irradiance(const ProbeVolume& vol, const Vec3d& p, const Vec3d& n, Basis basis, const LookupOptions& o) {
    const Blend b = blend_at(vol, p, n, o); // checks n
    return evaluate(b, basis, Vec3f(normalize(n)));
}

} // namespace tprobe
