// tprobe: glossy shading from stored probe lighting. The GGX lobe (ggx.hpp) integrated against
// the radiance a probe representation describes, as pure functions.
//
// The lobe's transfer for view wo is T(w) = f(wo, w) max(n.w, 0), so that the outgoing radiance
// is L_o = integral of L(w) T(w) dw. Schlick's Fresnel is linear in F0,
//     F = F0 (1 - m) + m,   m = (1 - wo.h)^5,
// so T = F0 T_a + T_b and every integral below is kept as its (a, b) pair (Karis 2013's split of
// the pre-integrated BRDF, "Real Shading in Unreal Engine 4").
//
// Two kinds of reconstruction:
// - Linear: a representation that describes radiance as a polynomial of degree <= 2 on the sphere,
//     L(w) = l0 + a.w + w^T M w   (M symmetric and traceless: SH L0, L1, L2 in polynomial form),
//   has L_o = l0 m0 + a.m1 + tr(M m2) exactly, with the lobe's moments m0 = int T, m1 = int T w,
//   m2 = int T w w^T. In the shading frame (z = n, wo in the x-z half-plane, x >= 0) the lobe is
//   symmetric in y, so m1 has x and z parts and m2 xx, yy, zz and xz; tr(M m2) needs only m2's
//   traceless part q. SH L2 convolved with the lobe (the fair SH baseline) is this with L2's
//   coefficients, the T-vector (luma SH L1) with L = Y/4pi + (3/4pi) v.w, and the T-vector with
//   its zonal scalar with (5/4pi) Z P2(a.w) added (tvector.hpp's Z).
// - The T-vector document's rule: its (v, Y) split into a directional part, a light of irradiance
//   |v| from v/|v| shaded with the BRDF, and an ambient part, the rest Y - |v| spread uniformly
//   (radiance (Y - |v|)/4pi, shaded by m0). SH L1 by its dominant direction (the luma of its L1
//   band, as Call of Duty's precomputed lighting uses it) takes the same split per colour channel.
//
// The moments depend on n.wo and the roughness alone: specular_table() tabulates them once (nv x
// roughness, 32 x 32, by stratified sampling of the visible normals) and the evaluations read it
// bilinearly. The same table gives the diffuse lobe's Fresnel weight (1/pi) int (1 - F(wo.h)) n.w
// dw = 1 - (F0 d_a + d_b), the part of a glTF material's Lambertian term its coat leaves.
#pragma once

#include "color.hpp"
#include "ggx.hpp"
#include "sh.hpp"
#include "tvector.hpp"
#include "vec3.hpp"

#include <cmath>
#include <vector>

namespace tprobe {
namespace specular {

// The glossy representations compare-env and the runtime evaluate; names in kMethodNames.
enum class Method : int {
    tvector,        // the T-vector document's rule: |v| as a light from v/|v|, the rest ambient
    tvector_linear, // the T-vector as luma SH L1, convolved with the lobe
    hallucinated,   // tvector_linear with the zonal L2 term along v that ZH3's curve predicts from |v|/Y
    tz,             // the T-vector + its zonal scalar, convolved (needs the 7th scalar)
    tl2,            // the tl2 coefficients (SH L2 in Y, Co, Cg), convolved
    sh1_dominant,   // SH L1 by its dominant direction, the document's split per channel
    sh1_linear,     // SH L1 convolved with the lobe
    sh2,            // SH L2 convolved with the lobe
    tz_split,       // tz and the document's rule blended by how concentrated the zonal scalar says the light is
};
constexpr int kMethodCount = 9;
inline constexpr const char* kMethodNames[kMethodCount] = {"tvector",      "tvector-linear", "hallucinated", "tz",      "tl2",
                                                           "sh1-dominant", "sh1-linear",     "sh2",          "tz-split"};

// One half of the lobe's moments (T_a or T_b) in the shading frame; q is m2's traceless part
// (q_zz = -q_xx - q_yy).
struct Moments {
    float m0 = 0, m1x = 0, m1z = 0, qxx = 0, qyy = 0, qxz = 0;
};
struct TableEntry {
    Moments a, b;
    float diffuse_a = 0, diffuse_b = 0; // (1/pi) int (1 - m) n.w dw and (1/pi) int m n.w dw
};
constexpr int kTableSize = 32;             // nodes in n.wo and in roughness, at cell centres (i + 1/2)/32
constexpr int kTableSamples = 64;          // per axis: 64 x 64 stratified visible normals per node
constexpr float kMinCosView = 1.0f / 4096; // n.wo below this (a view at or past the horizon) is taken as this

// The lobe's moments at one (n.wo, roughness) by stratified sampling of the visible normals
// (Heitz 2018): each sample's weight is ggx::albedo_weight, so the estimate of int T g is the
// mean of G2/G1 g(wi); the diffuse Fresnel by cosine-weighted stratified samples. `samples` per axis.
inline TableEntry table_entry(double nv, double roughness, int samples = kTableSamples) {
    const double alpha = ggx::alpha_of(roughness);
    const Vec3d wo{std::sqrt(std::fmax(0.0, 1 - nv * nv)), 0, nv};
    double a[7] = {}, b[7] = {}, da = 0, db = 0;
    for (int i = 0; i < samples; ++i)
        for (int j = 0; j < samples; ++j) {
            const double u1 = (i + 0.5) / samples, u2 = (j + 0.5) / samples;
            const Vec3d h = ggx::sample_visible_normal(wo, alpha, u1, u2);
            const Vec3d wi = ggx::reflect(wo, h);
            const double w = ggx::albedo_weight(wo, wi, alpha);
            if (w > 0) {
                const double c = std::fmax(0.0, 1 - dot(wo, h)), m = (c * c) * (c * c) * c;
                const double g[7] = {1, wi.x, wi.z, wi.x * wi.x, wi.y * wi.y, wi.z * wi.z, wi.x * wi.z};
                for (int k = 0; k < 7; ++k)
                    a[k] += (1 - m) * w * g[k], b[k] += m * w * g[k];
            }
            // The diffuse part: wi cosine-distributed, h its half vector with wo.
            const double r = std::sqrt(u1), phi = 2 * ggx::kPi<double> * u2;
            const Vec3d wd{r * std::cos(phi), r * std::sin(phi), std::sqrt(std::fmax(0.0, 1 - u1))};
            const Vec3d hd = ggx::half_vector(wo, wd);
            const double c = std::fmax(0.0, 1 - dot(wo, hd)), m = (c * c) * (c * c) * c;
            da += 1 - m, db += m;
        }
    const double inv = 1.0 / (double(samples) * samples);
    auto moments = [&](const double s[7]) {
        const double tr = (s[3] + s[4] + s[5]) / 3;
        return Moments{float(s[0] * inv),        float(s[1] * inv),        float(s[2] * inv),
                       float((s[3] - tr) * inv), float((s[4] - tr) * inv), float(s[6] * inv)};
    };
    return {moments(a), moments(b), float(da * inv), float(db * inv)};
}

// The table, nv-major within roughness: entry (nv node i, roughness node j) at [j * kTableSize + i].
// Built on the first call (4 M lobe samples, about 0.4 s; thread-safe), then
// shared. A renderer calls it at load to take that cost early, and uploads it for the shaders.
inline const std::vector<TableEntry>& specular_table() {
    static const std::vector<TableEntry> table = [] {
        std::vector<TableEntry> t(std::size_t(kTableSize) * kTableSize);
        for (int j = 0; j < kTableSize; ++j)
            for (int i = 0; i < kTableSize; ++i)
                t[std::size_t(j) * kTableSize + std::size_t(i)] = table_entry((i + 0.5) / kTableSize, (j + 0.5) / kTableSize);
        return t;
    }();
    return table;
}

// The table read bilinearly between node centres, clamped at the edges.
inline TableEntry lookup(float nv, float roughness) {
    const std::vector<TableEntry>& t = specular_table();
    auto axis = [](float x, int& i0, float& f) {
        float s = x * kTableSize - 0.5f;
        s = s < 0 ? 0 : (s > kTableSize - 1 ? float(kTableSize - 1) : s);
        i0 = int(s);
        if (i0 > kTableSize - 2) i0 = kTableSize - 2;
        f = s - float(i0);
    };
    int i, j;
    float fi, fj;
    axis(nv, i, fi);
    axis(roughness != roughness ? 1.0f : roughness, j, fj); // NaN roughness reads as 1
    const float w[4] = {(1 - fi) * (1 - fj), fi * (1 - fj), (1 - fi) * fj, fi * fj};
    const TableEntry* e[4] = {&t[std::size_t(j) * kTableSize + std::size_t(i)], &t[std::size_t(j) * kTableSize + std::size_t(i + 1)],
                              &t[std::size_t(j + 1) * kTableSize + std::size_t(i)],
                              &t[std::size_t(j + 1) * kTableSize + std::size_t(i + 1)]};
    TableEntry r;
    auto mix = [&](Moments TableEntry::*part, Moments& out) {
        for (int k = 0; k < 4; ++k) {
            const Moments& m = e[k]->*part;
            out.m0 += w[k] * m.m0, out.m1x += w[k] * m.m1x, out.m1z += w[k] * m.m1z;
            out.qxx += w[k] * m.qxx, out.qyy += w[k] * m.qyy, out.qxz += w[k] * m.qxz;
        }
    };
    mix(&TableEntry::a, r.a);
    mix(&TableEntry::b, r.b);
    for (int k = 0; k < 4; ++k)
        r.diffuse_a += w[k] * e[k]->diffuse_a, r.diffuse_b += w[k] * e[k]->diffuse_b;
    return r;
}

// A surface point's shading frame for view wo: z = n, x towards wo's tangential part.
struct Frame {
    Vec3f x, y, z;
    float nv; // n.wo, at least kMinCosView
};
inline Frame shading_frame(const Vec3f& n, const Vec3f& wo) {
    Frame f;
    f.z = n;
    const float c = dot(n, wo);
    f.nv = c > kMinCosView ? (c < 1 ? c : 1.0f) : kMinCosView;
    Vec3f t = wo - n * c;
    const float l = std::sqrt(dot(t, t));
    if (l > 1e-6f)
        t = t / l;
    else { // head-on: the lobe is symmetric about n, any tangent does
        const Vec3f a = std::fabs(n.x) < 0.9f ? Vec3f{1, 0, 0} : Vec3f{0, 1, 0};
        t = normalize(cross(a, n));
        t = cross(n, t);
    }
    f.x = t;
    f.y = cross(n, t);
    return f;
}

// A radiance polynomial l0 + a.w + w^T M w (M symmetric, traceless; world frame) against one half
// of the lobe: l0 m0 + a.m1 + tr(M q), with m1 and q rotated from the shading frame.
struct Polynomial {
    float l0 = 0;
    Vec3f a{};
    float M[3][3] = {};
};
inline float response(const Polynomial& p, const Frame& f, const Moments& m) {
    const Vec3f Mx{p.M[0][0] * f.x.x + p.M[0][1] * f.x.y + p.M[0][2] * f.x.z, p.M[1][0] * f.x.x + p.M[1][1] * f.x.y + p.M[1][2] * f.x.z,
                   p.M[2][0] * f.x.x + p.M[2][1] * f.x.y + p.M[2][2] * f.x.z};
    const Vec3f My{p.M[0][0] * f.y.x + p.M[0][1] * f.y.y + p.M[0][2] * f.y.z, p.M[1][0] * f.y.x + p.M[1][1] * f.y.y + p.M[1][2] * f.y.z,
                   p.M[2][0] * f.y.x + p.M[2][1] * f.y.y + p.M[2][2] * f.y.z};
    const Vec3f Mz{p.M[0][0] * f.z.x + p.M[0][1] * f.z.y + p.M[0][2] * f.z.z, p.M[1][0] * f.z.x + p.M[1][1] * f.z.y + p.M[1][2] * f.z.z,
                   p.M[2][0] * f.z.x + p.M[2][1] * f.z.y + p.M[2][2] * f.z.z};
    const float xx = dot(f.x, Mx), yy = dot(f.y, My), zz = dot(f.z, Mz), xz = dot(f.x, Mz);
    const float qzz = -m.qxx - m.qyy;
    return p.l0 * m.m0 + dot(p.a, f.x) * m.m1x + dot(p.a, f.z) * m.m1z + xx * m.qxx + yy * m.qyy + zz * qzz + 2 * xz * m.qxz;
}

// SH L2 coefficients of one channel (sh.hpp's order) as the polynomial: l0 = Y0 c0,
// a = Y1 (c3, c1, c2), and on the unit sphere 3z^2 - 1 = 2z^2 - x^2 - y^2, so the L2 band is the
// traceless form below.
inline Polynomial polynomial_of_sh(const float c[9]) {
    Polynomial p;
    const float y0 = float(sh::kY0), y1 = float(sh::kY1), ya = float(sh::kY2a), yb = float(sh::kY2b), yc = float(sh::kY2c);
    p.l0 = y0 * c[0];
    p.a = Vec3f{c[3], c[1], c[2]} * y1;
    p.M[0][0] = -yb * c[6] + yc * c[8];
    p.M[1][1] = -yb * c[6] - yc * c[8];
    p.M[2][2] = 2 * yb * c[6];
    p.M[0][1] = p.M[1][0] = 0.5f * ya * c[4];
    p.M[1][2] = p.M[2][1] = 0.5f * ya * c[5];
    p.M[0][2] = p.M[2][0] = 0.5f * ya * c[7];
    return p;
}
// Luma SH L1 from the T-vector: L = Y/4pi + (3/4pi) v.w has integral Y and first moment v. With the
// zonal scalar Z (tvector.hpp) the L2 band along a = v/|v| adds (5/4pi) Z P2(a.w), with
// P2(a.w) = w^T (3/2)(a a^T - I/3) w on the unit sphere.
inline Polynomial polynomial_of_tvector(const TVectorf& t, const float* zonal = nullptr) {
    const float inv4pi = float(0.25 / ggx::kPi<double>);
    Polynomial p;
    p.l0 = t.Y * inv4pi;
    p.a = t.v * (3 * inv4pi);
    const float l = length(t.v);
    if (zonal && l > 0) {
        const Vec3f a = t.v / l;
        const float k = 5 * inv4pi * *zonal * 1.5f;
        const float ax[3] = {a.x, a.y, a.z};
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c)
                p.M[r][c] = k * (ax[r] * ax[c] - (r == c ? 1.0f / 3 : 0.0f));
    }
    return p;
}

// The lobe itself for one light direction wi: f(wo, wi) max(n.wi, 0) = F0 T_a + T_b (world frame).
inline void lobe_pair(const Frame& f, const Vec3f& wo_world, const Vec3f& wi_world, float alpha, float& ta, float& tb) {
    const Vec3f wo{dot(wo_world, f.x), dot(wo_world, f.y), f.nv};
    const Vec3f wi{dot(wi_world, f.x), dot(wi_world, f.y), dot(wi_world, f.z)};
    ta = tb = 0;
    if (!(wi.z > 0)) return;
    const Vec3f h = ggx::half_vector(wo, wi);
    const float c = std::fmax(0.0f, 1 - dot(wo, h)), m = (c * c) * (c * c) * c;
    const float t = ggx::brdf(wo, wi, alpha) * wi.z;
    ta = (1 - m) * t, tb = m * t;
}

// The surface's glossy parameters: perceptual roughness (clamped to [0, 1]) and F0 per channel.
struct Lobe {
    float roughness = 0.5f;
    Vec3f f0{1, 1, 1};
};

// Linear reconstruction from three polynomial channels (R, G, B), clamped at zero.
inline Vec3f shade_linear(const Polynomial rgb[3], const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    const Frame f = shading_frame(n, wo);
    const TableEntry e = lookup(f.nv, lobe.roughness);
    float out[3];
    const float f0[3] = {lobe.f0.x, lobe.f0.y, lobe.f0.z};
    for (int c = 0; c < 3; ++c) {
        const float r = f0[c] * response(rgb[c], f, e.a) + response(rgb[c], f, e.b);
        out[c] = r > 0 ? r : 0.0f;
    }
    return {out[0], out[1], out[2]};
}
// The same with the polynomials in Y, Co and Cg (the T-vector's colour, tl2): each half of the lobe
// is converted to RGB before Fresnel weights the channels.
inline Vec3f shade_linear_ycocg(const Polynomial ycc[3], const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    const Frame f = shading_frame(n, wo);
    const TableEntry e = lookup(f.nv, lobe.roughness);
    const Vec3f ra = ycocg_to_rgb(BasicYCoCg<float>{response(ycc[0], f, e.a), response(ycc[1], f, e.a), response(ycc[2], f, e.a)});
    const Vec3f rb = ycocg_to_rgb(BasicYCoCg<float>{response(ycc[0], f, e.b), response(ycc[1], f, e.b), response(ycc[2], f, e.b)});
    const Vec3f r = lobe.f0 * ra + rb;
    return {r.x > 0 ? r.x : 0.0f, r.y > 0 ? r.y : 0.0f, r.z > 0 ? r.z : 0.0f};
}

// The T-vector linear (zonal null) or with its zonal scalar: luma polynomial, chroma as the ratio
// of the probe's total colour (the T-vector stores no chroma direction).
inline Vec3f shade_tvector_linear(const TVectorf& t, const float* zonal, const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    if (!(t.Y > 0)) return {};
    Polynomial ycc[3];
    ycc[0] = polynomial_of_tvector(t, zonal);
    for (int c = 1; c < 3; ++c) {
        const float k = (c == 1 ? t.Co : t.Cg) / t.Y;
        ycc[c].l0 = ycc[0].l0 * k;
        ycc[c].a = ycc[0].a * k;
        for (int r = 0; r < 3; ++r)
            for (int s = 0; s < 3; ++s)
                ycc[c].M[r][s] = ycc[0].M[r][s] * k;
    }
    return shade_linear_ycocg(ycc, n, wo, lobe);
}

// The document's split of one channel's (v, Y) along unit direction d: a light of irradiance
// max(v.d, 0) from d, the rest of Y ambient. Returns that channel's F0 and F0-free responses.
inline void split_response(const Vec3f& v, float Y, const Vec3f& d, float ta, float tb, const TableEntry& e, float& ra, float& rb) {
    const float light = dot(v, d) > 0 ? dot(v, d) : 0.0f;
    const float amb = (Y - light > 0 ? Y - light : 0.0f) * float(0.25 / ggx::kPi<double>);
    ra = light * ta + amb * e.a.m0;
    rb = light * tb + amb * e.b.m0;
}

// The T-vector document's rule in luma, coloured by the probe's total chroma.
inline Vec3f shade_tvector(const TVectorf& t, const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    if (!(t.Y > 0)) return {};
    const Frame f = shading_frame(n, wo);
    const TableEntry e = lookup(f.nv, lobe.roughness);
    const float l = length(t.v);
    const Vec3f d = l > 0 ? t.v / l : n;
    float ta = 0, tb = 0;
    if (l > 0) lobe_pair(f, wo, d, ggx::alpha_of(lobe.roughness < 0 ? 0.0f : lobe.roughness > 1 ? 1.0f : lobe.roughness), ta, tb);
    float ra, rb;
    split_response(t.v, t.Y, d, ta, tb, e, ra, rb);
    const Vec3f ratio = ycocg_to_rgb(BasicYCoCg<float>{t.Y, t.Co, t.Cg}) / t.Y;
    const Vec3f r = ratio * (lobe.f0 * ra + Vec3f{rb, rb, rb});
    return {r.x > 0 ? r.x : 0.0f, r.y > 0 ? r.y : 0.0f, r.z > 0 ? r.z : 0.0f};
}

// The document's rule and tz blended by what the zonal scalar Z says of the light. The rule's own
// model, one direction's light plus a uniform rest, has Z = |v| (P2(1) = 1 along v, 0 for the
// rest); light spread as ZH3's fits of real lighting has Z = Y hallucinated_zonal(|v|/Y) = Z_h.
// The weight of the rule is where Z lies between them, w = clamp((Z - Z_h) / (|v| - Z_h), 0, 1):
// compact sources (a studio's softboxes: Z near |v|) shade as the rule, a sky as tz.
inline float split_weight(const TVectorf& t, float zonal) {
    if (!(t.Y > 0)) return 0;
    const float l = length(t.v), zh = t.Y * hallucinated_zonal(l / t.Y);
    if (!(l - zh > 0)) return zonal >= l ? 1.0f : 0.0f;
    const float w = (zonal - zh) / (l - zh);
    return w > 0 ? (w < 1 ? w : 1.0f) : 0.0f;
}
inline Vec3f shade_tz_split(const TVectorf& t, float zonal, const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    const float w = split_weight(t, zonal);
    const Vec3f linear = w < 1 ? shade_tvector_linear(t, &zonal, n, wo, lobe) : Vec3f{};
    const Vec3f rule = w > 0 ? shade_tvector(t, n, wo, lobe) : Vec3f{};
    return linear * (1 - w) + rule * w;
}

// SH L1 by its dominant direction: d along the luma of the channels' L1 vectors, each channel split
// along d as the document splits the T-vector.
inline Vec3f shade_sh1_dominant(const SHL1RGB<float>& s, const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    Vec3f v[3];
    float Y[3];
    for (int c = 0; c < 3; ++c)
        sh_l1_channel_to_yv(s, c, Y[c], v[c]);
    const Vec3f vl = v[0] * 0.25f + v[1] * 0.5f + v[2] * 0.25f; // luma(), per component
    const float l = length(vl);
    const Vec3f d = l > 0 ? vl / l : n;
    const Frame f = shading_frame(n, wo);
    const TableEntry e = lookup(f.nv, lobe.roughness);
    float ta = 0, tb = 0;
    if (l > 0) lobe_pair(f, wo, d, ggx::alpha_of(lobe.roughness < 0 ? 0.0f : lobe.roughness > 1 ? 1.0f : lobe.roughness), ta, tb);
    const float f0[3] = {lobe.f0.x, lobe.f0.y, lobe.f0.z};
    float out[3];
    for (int c = 0; c < 3; ++c) {
        float ra, rb;
        split_response(v[c], Y[c], d, ta, tb, e, ra, rb);
        const float r = f0[c] * ra + rb;
        out[c] = r > 0 ? r : 0.0f;
    }
    return {out[0], out[1], out[2]};
}

// SH L1 or L2 (RGB, N = 4 or 9 coefficients) convolved with the lobe.
template <int N> inline Vec3f shade_sh_linear(const SHRGB<float, N>& s, const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    Polynomial rgb[3];
    for (int ch = 0; ch < 3; ++ch) {
        float c[9] = {};
        for (int i = 0; i < N && i < 9; ++i)
            c[i] = s.c[i][ch];
        rgb[ch] = polynomial_of_sh(c);
    }
    return shade_linear(rgb, n, wo, lobe);
}
// 27 YCoCg SH L2 coefficients (tl2.hpp's decoded tl2, or the T-vector with its sh2 scalars).
inline Vec3f shade_ycc_linear(const float ycc[3][9], const Vec3f& n, const Vec3f& wo, const Lobe& lobe) {
    Polynomial p[3];
    for (int c = 0; c < 3; ++c)
        p[c] = polynomial_of_sh(ycc[c]);
    return shade_linear_ycocg(p, n, wo, lobe);
}

// The weight glTF's Lambertian term keeps under the coat for view wo: (1/pi) int (1 - F_d(wo.h))
// n.wi dwi for the dielectric's F0 (f0), from the table.
inline Vec3f diffuse_fresnel_weight(const Vec3f& n, const Vec3f& wo, const Vec3f& f0) {
    const float c = dot(n, wo);
    const TableEntry e = lookup(c > kMinCosView ? (c < 1 ? c : 1.0f) : kMinCosView, 1.0f);
    return Vec3f{1, 1, 1} - f0 * e.diffuse_a - Vec3f{e.diffuse_b, e.diffuse_b, e.diffuse_b};
}

} // namespace specular
} // namespace tprobe
