// tprobe runtime for GLSL: the glossy lookup, rt::Volume::sample_specular (runtime.hpp) with the
// reconstructions of core/specular.hpp and the GGX lobe of core/ggx.hpp, function for function.
// A standalone include, after runtime.glsl (whose blend, tprobe_blend_layered, it shades):
//     #include "tprobe/runtime/runtime.glsl"
//     float tprobe_specular_table(uint i) { return lobe_table[i]; } // the host's upload, below
//     #include "tprobe/runtime/runtime_specular.glsl"
// The lobe's moments table: the shader defines, before this include, `float tprobe_specular_table(uint i)`
// returning float i of specular::specular_table() flattened by the host as 14 floats per entry,
// entry (n.wo node i, roughness node j) at entry j * 32 + i, its fields in TableEntry's order:
// a.m0, a.m1x, a.m1z, a.qxx, a.qyy, a.qxz, b.m0, b.m1x, b.m1z, b.qxx, b.qyy, b.qxz, diffuse_a,
// diffuse_b (32 x 32 x 14 floats, 56 KiB; tests/test_vulkan_specular.cpp uploads it so).
// The method numbers are specular::Method's (TPROBE_SPECULAR_*); tests/test_vulkan_specular.cpp
// checks this file against the C++ runtime on lavapipe.
#ifndef TPROBE_RUNTIME_SPECULAR_GLSL
#define TPROBE_RUNTIME_SPECULAR_GLSL

#define TPROBE_SPECULAR_TVECTOR 0 // specular::Method
#define TPROBE_SPECULAR_TVECTOR_LINEAR 1
#define TPROBE_SPECULAR_HALLUCINATED 2
#define TPROBE_SPECULAR_TZ 3
#define TPROBE_SPECULAR_TL2 4
#define TPROBE_SPECULAR_SH1_DOMINANT 5
#define TPROBE_SPECULAR_SH1_LINEAR 6
#define TPROBE_SPECULAR_SH2 7
#define TPROBE_SPECULAR_TZ_SPLIT 8
#define TPROBE_SPECULAR_METHOD_COUNT 9     // specular::kMethodCount
#define TPROBE_SPECULAR_TABLE_SIZE 32      // specular::kTableSize
#define TPROBE_SPECULAR_ENTRY_FLOATS 14    // floats per TableEntry
#define TPROBE_SPECULAR_TABLE_FLOATS 14336 // the table's: 32 x 32 entries of 14
#define TPROBE_SPECULAR_MIN_COS_VIEW 0.000244140625 // specular::kMinCosView, 1/4096
#define TPROBE_SPECULAR_PI 3.14159265358979323846
#define TPROBE_SPECULAR_INV_4PI 0.07957747154594766788 // float(0.25 / pi), as specular.hpp rounds it

// specular.hpp's Moments and TableEntry.
struct TprobeMoments {
    float m0, m1x, m1z, qxx, qyy, qxz;
};
struct TprobeSpecularEntry {
    TprobeMoments a, b;
    float diffuse_a, diffuse_b;
};

// specular.hpp's lookup: the table read bilinearly between node centres, clamped at the edges.
void tprobe_specular_axis(float x, out int i0, out float f) {
    float s = x * float(TPROBE_SPECULAR_TABLE_SIZE) - 0.5;
    s = s < 0.0 ? 0.0 : (s > float(TPROBE_SPECULAR_TABLE_SIZE - 1) ? float(TPROBE_SPECULAR_TABLE_SIZE - 1) : s);
    i0 = int(s);
    if (i0 > TPROBE_SPECULAR_TABLE_SIZE - 2) i0 = TPROBE_SPECULAR_TABLE_SIZE - 2;
    f = s - float(i0);
}
TprobeSpecularEntry tprobe_specular_lookup(float nv, float roughness) {
    int i, j;
    float fi, fj;
    tprobe_specular_axis(nv, i, fi);
    tprobe_specular_axis(isnan(roughness) ? 1.0 : roughness, j, fj); // NaN roughness reads as 1
    float w[4] = {(1.0 - fi) * (1.0 - fj), fi * (1.0 - fj), (1.0 - fi) * fj, fi * fj};
    int at[4] = {j * TPROBE_SPECULAR_TABLE_SIZE + i, j * TPROBE_SPECULAR_TABLE_SIZE + i + 1, (j + 1) * TPROBE_SPECULAR_TABLE_SIZE + i,
                 (j + 1) * TPROBE_SPECULAR_TABLE_SIZE + i + 1};
    float r[TPROBE_SPECULAR_ENTRY_FLOATS];
    for (int q = 0; q < TPROBE_SPECULAR_ENTRY_FLOATS; ++q) r[q] = 0.0;
    for (int k = 0; k < 4; ++k)
        for (int q = 0; q < TPROBE_SPECULAR_ENTRY_FLOATS; ++q)
            r[q] += w[k] * tprobe_specular_table(uint(at[k] * TPROBE_SPECULAR_ENTRY_FLOATS + q));
    TprobeSpecularEntry e;
    e.a.m0 = r[0], e.a.m1x = r[1], e.a.m1z = r[2], e.a.qxx = r[3], e.a.qyy = r[4], e.a.qxz = r[5];
    e.b.m0 = r[6], e.b.m1x = r[7], e.b.m1z = r[8], e.b.qxx = r[9], e.b.qyy = r[10], e.b.qxz = r[11];
    e.diffuse_a = r[12];
    e.diffuse_b = r[13];
    return e;
}

// vec3.hpp's normalize (zero stays zero).
vec3 tprobe_specular_normalize(vec3 a) {
    float l = length(a);
    return l > 0.0 ? a * (1.0 / l) : vec3(0.0);
}

// ggx.hpp: alpha_of, D, Lambda, the height-correlated G2, the half vector and the BRDF without
// Fresnel, in the shading frame (z the normal).
float tprobe_ggx_alpha(float roughness) {
    float a = roughness * roughness;
    return a < 1e-4 ? 1e-4 : a;
}
float tprobe_ggx_distribution(vec3 h, float alpha) {
    if (!(h.z > 0.0)) return 0.0;
    float a2 = alpha * alpha, c2 = h.z * h.z;
    float d = c2 * (a2 - 1.0) + 1.0;
    return a2 / (TPROBE_SPECULAR_PI * d * d);
}
float tprobe_ggx_lambda(vec3 w, float alpha) {
    float c2 = w.z * w.z;
    if (!(c2 > 0.0)) return 1e30;
    float t2 = (1.0 - c2) / c2;
    return (sqrt(1.0 + alpha * alpha * t2) - 1.0) / 2.0;
}
float tprobe_ggx_masking_shadowing(vec3 wo, vec3 wi, float alpha) {
    if (!(wo.z > 0.0) || !(wi.z > 0.0)) return 0.0;
    return 1.0 / (1.0 + tprobe_ggx_lambda(wo, alpha) + tprobe_ggx_lambda(wi, alpha));
}
vec3 tprobe_ggx_half_vector(vec3 wo, vec3 wi) {
    vec3 h = wo + wi;
    float l2 = dot(h, h);
    return l2 > 0.0 ? h / sqrt(l2) : vec3(0.0);
}
float tprobe_ggx_brdf(vec3 wo, vec3 wi, float alpha) {
    if (!(wo.z > 0.0) || !(wi.z > 0.0)) return 0.0;
    vec3 h = tprobe_ggx_half_vector(wo, wi);
    return tprobe_ggx_distribution(h, alpha) * tprobe_ggx_masking_shadowing(wo, wi, alpha) / (4.0 * wo.z * wi.z);
}

// specular.hpp's Frame and shading_frame: z = n, x towards wo's tangential part.
struct TprobeFrame {
    vec3 x, y, z;
    float nv; // n.wo, at least TPROBE_SPECULAR_MIN_COS_VIEW
};
TprobeFrame tprobe_shading_frame(vec3 n, vec3 wo) {
    TprobeFrame f;
    f.z = n;
    float c = dot(n, wo);
    f.nv = c > TPROBE_SPECULAR_MIN_COS_VIEW ? (c < 1.0 ? c : 1.0) : TPROBE_SPECULAR_MIN_COS_VIEW;
    vec3 t = wo - n * c;
    float l = sqrt(dot(t, t));
    if (l > 1e-6) {
        t = t / l;
    } else { // head-on: the lobe is symmetric about n, any tangent does
        vec3 a = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
        t = tprobe_specular_normalize(cross(a, n));
        t = cross(n, t);
    }
    f.x = t;
    f.y = cross(n, t);
    return f;
}

// specular.hpp's Polynomial l0 + a.w + w^T M w (M symmetric and traceless, world frame) and
// response: l0 m0 + a.m1 + tr(M q) against one half of the lobe.
struct TprobePolynomial {
    float l0;
    vec3 a;
    mat3 M;
};
float tprobe_specular_response(TprobePolynomial p, TprobeFrame f, TprobeMoments m) {
    vec3 Mx = p.M * f.x, My = p.M * f.y, Mz = p.M * f.z;
    float xx = dot(f.x, Mx), yy = dot(f.y, My), zz = dot(f.z, Mz), xz = dot(f.x, Mz);
    float qzz = -m.qxx - m.qyy;
    return p.l0 * m.m0 + dot(p.a, f.x) * m.m1x + dot(p.a, f.z) * m.m1z + xx * m.qxx + yy * m.qyy + zz * qzz + 2.0 * xz * m.qxz;
}
// specular.hpp's polynomial_of_sh: one channel's 9 SH L2 coefficients (sh.hpp's order).
TprobePolynomial tprobe_polynomial_of_sh(float c[9]) {
    float y0 = TPROBE_SH_Y0, y1 = TPROBE_SH_Y1;
    float ya = 1.09254843059207907054, yb = 0.31539156525252000603, yc = 0.54627421529603953527; // sh.hpp's kY2a, kY2b, kY2c
    TprobePolynomial p;
    p.l0 = y0 * c[0];
    p.a = vec3(c[3], c[1], c[2]) * y1;
    float xx = -yb * c[6] + yc * c[8], yy = -yb * c[6] - yc * c[8], zz = 2.0 * yb * c[6];
    float xy = 0.5 * ya * c[4], yz = 0.5 * ya * c[5], xz = 0.5 * ya * c[7];
    p.M = mat3(xx, xy, xz, xy, yy, yz, xz, yz, zz);
    return p;
}
// specular.hpp's polynomial_of_tvector: Y/4pi + (3/4pi) v.w, with the zonal scalar (has_zonal)
// the L2 band (5/4pi) Z P2(a.w) along a = v/|v|.
TprobePolynomial tprobe_polynomial_of_tvector(vec3 v, float Y, bool has_zonal, float zonal) {
    float inv4pi = TPROBE_SPECULAR_INV_4PI;
    TprobePolynomial p;
    p.l0 = Y * inv4pi;
    p.a = v * (3.0 * inv4pi);
    p.M = mat3(0.0);
    float l = length(v);
    if (has_zonal && l > 0.0) {
        vec3 a = v / l;
        float k = 5.0 * inv4pi * zonal * 1.5;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) p.M[c][r] = k * (a[r] * a[c] - (r == c ? 1.0 / 3.0 : 0.0));
    }
    return p;
}

// specular.hpp's lobe_pair: f(wo, wi) max(n.wi, 0) = F0 ta + tb for one light direction (world).
void tprobe_lobe_pair(TprobeFrame f, vec3 wo_world, vec3 wi_world, float alpha, out float ta, out float tb) {
    vec3 wo = vec3(dot(wo_world, f.x), dot(wo_world, f.y), f.nv);
    vec3 wi = vec3(dot(wi_world, f.x), dot(wi_world, f.y), dot(wi_world, f.z));
    ta = 0.0;
    tb = 0.0;
    if (!(wi.z > 0.0)) return;
    vec3 h = tprobe_ggx_half_vector(wo, wi);
    float c = max(0.0, 1.0 - dot(wo, h)), m = (c * c) * (c * c) * c;
    float t = tprobe_ggx_brdf(wo, wi, alpha) * wi.z;
    ta = (1.0 - m) * t;
    tb = m * t;
}

// specular.hpp's shade_linear: three RGB polynomials, clamped at zero.
vec3 tprobe_shade_linear(TprobePolynomial rgb[3], vec3 n, vec3 wo, float roughness, vec3 f0) {
    TprobeFrame f = tprobe_shading_frame(n, wo);
    TprobeSpecularEntry e = tprobe_specular_lookup(f.nv, roughness);
    vec3 o;
    for (int c = 0; c < 3; ++c) {
        float r = f0[c] * tprobe_specular_response(rgb[c], f, e.a) + tprobe_specular_response(rgb[c], f, e.b);
        o[c] = r > 0.0 ? r : 0.0;
    }
    return o;
}
// specular.hpp's shade_linear_ycocg: the polynomials in Y, Co, Cg; each half of the lobe to RGB
// before Fresnel weights the channels.
vec3 tprobe_shade_linear_ycocg(TprobePolynomial ycc[3], vec3 n, vec3 wo, float roughness, vec3 f0) {
    TprobeFrame f = tprobe_shading_frame(n, wo);
    TprobeSpecularEntry e = tprobe_specular_lookup(f.nv, roughness);
    vec3 ra = tprobe_ycocg_to_rgb(tprobe_specular_response(ycc[0], f, e.a), tprobe_specular_response(ycc[1], f, e.a),
                                  tprobe_specular_response(ycc[2], f, e.a));
    vec3 rb = tprobe_ycocg_to_rgb(tprobe_specular_response(ycc[0], f, e.b), tprobe_specular_response(ycc[1], f, e.b),
                                  tprobe_specular_response(ycc[2], f, e.b));
    vec3 r = f0 * ra + rb;
    return vec3(r.x > 0.0 ? r.x : 0.0, r.y > 0.0 ? r.y : 0.0, r.z > 0.0 ? r.z : 0.0);
}
// specular.hpp's shade_tvector_linear (has_zonal false) or with the zonal scalar: the luma
// polynomial, chroma as the ratio of the probe's total colour.
vec3 tprobe_shade_tvector_linear(vec3 v, float Y, float Co, float Cg, bool has_zonal, float zonal, vec3 n, vec3 wo, float roughness,
                                 vec3 f0) {
    if (!(Y > 0.0)) return vec3(0.0);
    TprobePolynomial ycc[3];
    ycc[0] = tprobe_polynomial_of_tvector(v, Y, has_zonal, zonal);
    for (int c = 1; c < 3; ++c) {
        float k = (c == 1 ? Co : Cg) / Y;
        ycc[c].l0 = ycc[0].l0 * k;
        ycc[c].a = ycc[0].a * k;
        ycc[c].M = ycc[0].M * k;
    }
    return tprobe_shade_linear_ycocg(ycc, n, wo, roughness, f0);
}
// specular.hpp's split_response: one channel's (v, Y) split along unit d into a light of
// irradiance max(v.d, 0) from d and the rest of Y ambient; its F0 and F0-free responses.
void tprobe_split_response(vec3 v, float Y, vec3 d, float ta, float tb, TprobeSpecularEntry e, out float ra, out float rb) {
    float light = dot(v, d) > 0.0 ? dot(v, d) : 0.0;
    float amb = (Y - light > 0.0 ? Y - light : 0.0) * TPROBE_SPECULAR_INV_4PI;
    ra = light * ta + amb * e.a.m0;
    rb = light * tb + amb * e.b.m0;
}
// specular.hpp's shade_tvector: the T-vector document's rule in luma, coloured by the total chroma.
vec3 tprobe_shade_tvector(vec3 v, float Y, float Co, float Cg, vec3 n, vec3 wo, float roughness, vec3 f0) {
    if (!(Y > 0.0)) return vec3(0.0);
    TprobeFrame f = tprobe_shading_frame(n, wo);
    TprobeSpecularEntry e = tprobe_specular_lookup(f.nv, roughness);
    float l = length(v);
    vec3 d = l > 0.0 ? v / l : n;
    float ta = 0.0, tb = 0.0;
    if (l > 0.0) tprobe_lobe_pair(f, wo, d, tprobe_ggx_alpha(clamp(roughness, 0.0, 1.0)), ta, tb);
    float ra, rb;
    tprobe_split_response(v, Y, d, ta, tb, e, ra, rb);
    vec3 ratio = tprobe_ycocg_to_rgb(Y, Co, Cg) / Y;
    vec3 r = ratio * (f0 * ra + vec3(rb));
    return vec3(r.x > 0.0 ? r.x : 0.0, r.y > 0.0 ? r.y : 0.0, r.z > 0.0 ? r.z : 0.0);
}
// specular.hpp's shade_sh1_dominant: SH L1 RGB (c0..c3, sh.hpp's order) split per channel along
// the luma of the channels' L1 vectors.
vec3 tprobe_shade_sh1_dominant(vec3 c0, vec3 c1, vec3 c2, vec3 c3, vec3 n, vec3 wo, float roughness, vec3 f0) {
    vec3 v[3];
    float Y[3];
    for (int c = 0; c < 3; ++c) { // sh.hpp's sh_l1_channel_to_yv
        Y[c] = c0[c] / TPROBE_SH_Y0;
        v[c] = vec3(c3[c], c1[c], c2[c]) / TPROBE_SH_Y1;
    }
    vec3 vl = v[0] * 0.25 + v[1] * 0.5 + v[2] * 0.25;
    float l = length(vl);
    vec3 d = l > 0.0 ? vl / l : n;
    TprobeFrame f = tprobe_shading_frame(n, wo);
    TprobeSpecularEntry e = tprobe_specular_lookup(f.nv, roughness);
    float ta = 0.0, tb = 0.0;
    if (l > 0.0) tprobe_lobe_pair(f, wo, d, tprobe_ggx_alpha(clamp(roughness, 0.0, 1.0)), ta, tb);
    vec3 o;
    for (int c = 0; c < 3; ++c) {
        float ra, rb;
        tprobe_split_response(v[c], Y[c], d, ta, tb, e, ra, rb);
        float r = f0[c] * ra + rb;
        o[c] = r > 0.0 ? r : 0.0;
    }
    return o;
}
// specular.hpp's shade_sh_linear<4>: SH L1 RGB convolved with the lobe.
vec3 tprobe_shade_sh1_linear(vec3 c0, vec3 c1, vec3 c2, vec3 c3, vec3 n, vec3 wo, float roughness, vec3 f0) {
    TprobePolynomial rgb[3];
    for (int ch = 0; ch < 3; ++ch) {
        float c[9] = {c0[ch], c1[ch], c2[ch], c3[ch], 0.0, 0.0, 0.0, 0.0, 0.0};
        rgb[ch] = tprobe_polynomial_of_sh(c);
    }
    return tprobe_shade_linear(rgb, n, wo, roughness, f0);
}
// specular.hpp's shade_ycc_linear: the 27 YCoCg SH L2 coefficients (channel-major, as
// tprobe_ycc_coefficients gives them) convolved with the lobe.
vec3 tprobe_shade_ycc_linear(float ycc[27], vec3 n, vec3 wo, float roughness, vec3 f0) {
    TprobePolynomial p[3];
    for (int ch = 0; ch < 3; ++ch) {
        float c[9];
        for (int i = 0; i < 9; ++i) c[i] = ycc[9 * ch + i];
        p[ch] = tprobe_polynomial_of_sh(c);
    }
    return tprobe_shade_linear_ycocg(p, n, wo, roughness, f0);
}

// specular.hpp's split_weight and shade_tz_split: the rule and tz blended by the zonal scalar.
float tprobe_split_weight(vec3 v, float Y, float zonal) {
    if (!(Y > 0.0)) return 0.0;
    float l = length(v), zh = Y * tprobe_hallucinated_zonal(l / Y);
    if (!(l - zh > 0.0)) return zonal >= l ? 1.0 : 0.0;
    float w = (zonal - zh) / (l - zh);
    return w > 0.0 ? (w < 1.0 ? w : 1.0) : 0.0;
}
vec3 tprobe_shade_tz_split(vec3 v, float Y, float Co, float Cg, float zonal, vec3 n, vec3 wo, float roughness, vec3 f0) {
    float w = tprobe_split_weight(v, Y, zonal);
    vec3 lin = w < 1.0 ? tprobe_shade_tvector_linear(v, Y, Co, Cg, true, zonal, n, wo, roughness, f0) : vec3(0.0);
    vec3 rule = w > 0.0 ? tprobe_shade_tvector(v, Y, Co, Cg, n, wo, roughness, f0) : vec3(0.0);
    return lin * (1.0 - w) + rule * w;
}

// runtime_common.hpp's specular_method: which reconstruction a lookup applies for `method`
// (SampleOptions::specular) on a file with `channels`.
int tprobe_specular_method(int method, bool use_sh1, uint channels) {
    bool has_sh1 = (channels & TPROBE_CHANNEL_SH1) != 0u, has_zonal = (channels & TPROBE_CHANNEL_ZONAL) != 0u;
    bool has_tl2 = (channels & TPROBE_CHANNEL_TL2) != 0u, has_sh2 = (channels & TPROBE_CHANNEL_SH2) != 0u;
    if (method < 0 || method >= TPROBE_SPECULAR_METHOD_COUNT) {
        if (use_sh1 && has_sh1) return TPROBE_SPECULAR_SH1_LINEAR;
        return has_sh2 ? TPROBE_SPECULAR_SH2 : has_tl2 ? TPROBE_SPECULAR_TL2 : has_zonal ? TPROBE_SPECULAR_TZ : TPROBE_SPECULAR_HALLUCINATED;
    }
    bool stored = (method == TPROBE_SPECULAR_TZ || method == TPROBE_SPECULAR_TZ_SPLIT) ? has_zonal
                  : method == TPROBE_SPECULAR_TL2 ? has_tl2
                  : method == TPROBE_SPECULAR_SH2 ? has_sh2
                  : (method == TPROBE_SPECULAR_SH1_DOMINANT || method == TPROBE_SPECULAR_SH1_LINEAR) ? has_sh1
                                                                                                     : true;
    return stored ? method : TPROBE_SPECULAR_HALLUCINATED;
}

bool tprobe_specular_finite(float x) { return !isnan(x) && !isinf(x); }

// The GGX lobe's outgoing radiance (W m^-2 sr^-1) at pos with normal n towards `view` (from the
// point to the eye; need not be unit), as rt::Volume::sample_specular: the probes blended as
// tprobe_sample_layered blends them (for the normalised n), then reconstructed by `method` (-1:
// the best the file stores, SH L2 from the sh2 scalars, else tl2, else the T-vector + zonal, else
// the T-vector with the hallucinated zonal term; SH L1 linear with use_sh1; a method whose data
// the file lacks reconstructs as TPROBE_SPECULAR_HALLUCINATED). roughness (perceptual, alpha =
// roughness^2) and F0 per channel are clamped to [0, 1]. Black where no probe answers, for a
// non-finite point, a zero or non-finite normal or view, a non-finite roughness or F0, and for
// layer weights the file refuses (as tprobe_sample_layered's).
vec3 tprobe_sample_specular_layered(pnanovdb_buf_t buf, vec3 pos, vec3 n_in, vec3 view, float roughness, vec3 f0_in, float normal_bias,
                                    bool backface_weight, float backface_floor, bool visibility, float visibility_start,
                                    float visibility_end, int method, bool use_sh1, float layer_weights[TPROBE_MAX_LAYERS],
                                    int layer_weight_count) {
    float nn = n_in.x * n_in.x + n_in.y * n_in.y + n_in.z * n_in.z, vv = view.x * view.x + view.y * view.y + view.z * view.z;
    if (!tprobe_specular_finite(pos.x) || !tprobe_specular_finite(pos.y) || !tprobe_specular_finite(pos.z) || !(nn > 0.0) || isinf(nn) ||
        !(vv > 0.0) || isinf(vv) || !tprobe_specular_finite(roughness) || !tprobe_specular_finite(f0_in.x) ||
        !tprobe_specular_finite(f0_in.y) || !tprobe_specular_finite(f0_in.z))
        return vec3(0.0);
    vec3 n = tprobe_specular_normalize(n_in), wo = tprobe_specular_normalize(view);
    float r = clamp(roughness, 0.0, 1.0);
    vec3 f0 = clamp(f0_in, vec3(0.0), vec3(1.0));
    int m = tprobe_specular_method(method, use_sh1, tprobe_payload_u32(buf, TPROBE_PL_CHANNELS));
    bool want_sh = m == TPROBE_SPECULAR_SH1_DOMINANT || m == TPROBE_SPECULAR_SH1_LINEAR;
    float T[TPROBE_SCALARS];
    if (!tprobe_blend_layered(buf, pos, n, normal_bias, backface_weight, backface_floor, visibility, visibility_start, visibility_end,
                              want_sh, m == TPROBE_SPECULAR_TZ || m == TPROBE_SPECULAR_TZ_SPLIT, m == TPROBE_SPECULAR_TL2, m == TPROBE_SPECULAR_SH2, layer_weights,
                              layer_weight_count, T))
        return vec3(0.0);
    if (m == TPROBE_SPECULAR_SH2 || m == TPROBE_SPECULAR_TL2) {
        float ycc[27];
        tprobe_ycc_coefficients(T, ycc);
        return tprobe_shade_ycc_linear(ycc, n, wo, r, f0);
    }
    vec3 v = vec3(T[0], T[1], T[2]);
    float Y = T[3], Co = T[4], Cg = T[5];
    if (m == TPROBE_SPECULAR_TVECTOR) return tprobe_shade_tvector(v, Y, Co, Cg, n, wo, r, f0);
    if (m == TPROBE_SPECULAR_TVECTOR_LINEAR) return tprobe_shade_tvector_linear(v, Y, Co, Cg, false, 0.0, n, wo, r, f0);
    vec3 c0 = vec3(T[7], T[8], T[9]), c1 = vec3(T[10], T[11], T[12]), c2 = vec3(T[13], T[14], T[15]), c3 = vec3(T[16], T[17], T[18]);
    if (m == TPROBE_SPECULAR_SH1_DOMINANT) return tprobe_shade_sh1_dominant(c0, c1, c2, c3, n, wo, r, f0);
    if (m == TPROBE_SPECULAR_SH1_LINEAR) return tprobe_shade_sh1_linear(c0, c1, c2, c3, n, wo, r, f0);
    if (m == TPROBE_SPECULAR_TZ_SPLIT) return tprobe_shade_tz_split(v, Y, Co, Cg, T[6], n, wo, r, f0);
    float z = m == TPROBE_SPECULAR_TZ ? T[6] : (Y > 0.0 ? Y * tprobe_hallucinated_zonal(length(v) / Y) : 0.0);
    return tprobe_shade_tvector_linear(v, Y, Co, Cg, true, z, n, wo, r, f0);
}
// tprobe_sample_specular_layered with the stored lighting.
vec3 tprobe_sample_specular(pnanovdb_buf_t buf, vec3 pos, vec3 n, vec3 view, float roughness, vec3 f0, float normal_bias,
                            bool backface_weight, float backface_floor, bool visibility, float visibility_start, float visibility_end,
                            int method, bool use_sh1) {
    float none[TPROBE_MAX_LAYERS];
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) none[g] = 0.0;
    return tprobe_sample_specular_layered(buf, pos, n, view, roughness, f0, normal_bias, backface_weight, backface_floor, visibility,
                                          visibility_start, visibility_end, method, use_sh1, none, 0);
}

#endif
