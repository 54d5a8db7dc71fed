// tprobe runtime for GLSL: sample a probe volume through NanoVDB's PNanoVDB.h, decoding exactly as
// include/tprobe/runtime/runtime.hpp does. Contract: the host has validated the file with
// tprobe::rt::Volume::load() and uploaded the grid bytes (the file from FileHeader::grid_offset on)
// as the buffer `pnanovdb_buf_data`. Include after:
//     #extension GL_GOOGLE_include_directive : require
//     #define PNANOVDB_GLSL
//     layout(std430, binding = 0) readonly buffer TprobeGrid { uint pnanovdb_buf_data[]; };
//     #include "PNanoVDB.h"
// The glossy lookup (rt::Volume::sample_specular) is runtime_specular.glsl, included after this file.
#ifndef TPROBE_RUNTIME_GLSL
#define TPROBE_RUNTIME_GLSL

// Payload header fields (byte offsets, runtime.hpp's PayloadHeader).
#define TPROBE_PL_PROBE_COUNT 8u
#define TPROBE_PL_PRECISION 12u
#define TPROBE_PL_CHANNELS 16u
#define TPROBE_PL_DECODE 20u
#define TPROBE_PL_EXPOSURE 24u
#define TPROBE_PL_SPACING 28u
#define TPROBE_PL_STRIDE 32u
#define TPROBE_PL_SH1_OFFSET 36u
#define TPROBE_PL_VISIBILITY 40u
#define TPROBE_PL_LEVELS 44u
#define TPROBE_PL_LEVEL_RATIO 48u
#define TPROBE_PL_ZONAL_OFFSET 52u
#define TPROBE_PL_TL2_OFFSET 56u
#define TPROBE_PL_SH2_OFFSET 60u
#define TPROBE_PL_LEVEL_ORIGIN 64u // ivec4 per level: lattice coordinates stored at voxel (0,0,0)
#define TPROBE_PL_SIZE 192u
#define TPROBE_VISIBLE_SHARE_FALLBACK 0.05
#define TPROBE_CHANNEL_SH1 2u   // runtime.hpp's PayloadChannels
#define TPROBE_CHANNEL_ZONAL 8u
#define TPROBE_CHANNEL_TL2 16u
#define TPROBE_CHANNEL_SH2 32u
#define TPROBE_CHANNEL_LAYERS 64u
// runtime.hpp's LayerTable, after the records: magic, layer_count, layer_stride, flags, names.
#define TPROBE_LT_COUNT 4u
#define TPROBE_LT_STRIDE 8u
#define TPROBE_LT_FLAGS 12u
#define TPROBE_LT_SIZE 528u
#define TPROBE_MAX_LAYERS 8
// A lookup blends up to 40 scalars per record: the T-vector (v.x, v.y, v.z, Y, Co, Cg), the zonal
// scalar Z, SH L1 RGB (c0..c3) and 21 SH L2 coefficients (tl2.hpp's kTl2Slots order): tl2's
// decoded from its bytes for the tl2 decode, the sh2 scalars as stored for the sh2 decode; only
// those the decode needs are read.
#define TPROBE_SCALARS 40
#define TPROBE_TL2_FIRST 19
#define TPROBE_TL2_LUMA_SCALE_BASE -5 // tl2.hpp's kTl2ScaleBase: luma L2, Co, Cg
#define TPROBE_TL2_CO_SCALE_BASE -10
#define TPROBE_TL2_CG_SCALE_BASE -9
#define TPROBE_DECODE_COUNT 9 // tvector.hpp's kDecodeCount (tests/test_glsl.cpp checks they agree)
#define TPROBE_SH_Y0 0.28209479177387814347 // sh.hpp's kY0 and kY1
#define TPROBE_SH_Y1 0.48860251190291992159
#define TPROBE_DECODE_TZ 6u
#define TPROBE_DECODE_TL2 7u
#define TPROBE_DECODE_SH2 8u

uint tprobe_read_u32(pnanovdb_buf_t buf, pnanovdb_address_t a) { return pnanovdb_read_uint32(buf, a); }

// The payload (blind data 0). NanoVDB stores the blind data's byte offset relative to its
// GridBlindMetaData; PNanoVDB 32.4's pnanodvb_grid_get_gridblindmetadata_value_address adds it to
// the grid instead, so we resolve it ourselves.
pnanovdb_address_t tprobe_payload_address(pnanovdb_buf_t buf, pnanovdb_grid_handle_t grid) {
    pnanovdb_gridblindmetadata_handle_t meta = pnanovdb_grid_get_gridblindmetadata(buf, grid, 0u);
    pnanovdb_int64_t off = pnanovdb_gridblindmetadata_get_byte_offset(buf, meta);
    return pnanovdb_address_offset64(meta.address, pnanovdb_int64_as_uint64(off));
}
float tprobe_read_f32(pnanovdb_buf_t buf, pnanovdb_address_t a) { return uintBitsToFloat(pnanovdb_read_uint32(buf, a)); }

// The float32 or half scalar at byte `byte` of a record (a record is 4-byte aligned, a layer record
// aligned to its scalars).
float tprobe_record_scalar_at(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint byte, uint prec, float inv_exposure) {
    pnanovdb_address_t a = pnanovdb_address_offset(rec, byte);
    if (prec == 0u) return tprobe_read_f32(buf, a);
    uint word = pnanovdb_read_uint32(buf, pnanovdb_address_mask_inv(a, 3u));
    vec2 h = unpackHalf2x16(word);
    return ((a.byte_offset & 2u) != 0u ? h.y : h.x) * inv_exposure;
}
// Byte offset of lookup scalar k < TPROBE_TL2_FIRST for scalar size `size`; 0 when the lookup does
// not read it (zonal_offset or sh1_offset 0).
uint tprobe_scalar_byte(uint k, uint size, uint zonal_offset, uint sh1_offset) {
    if (k < 6u) return 4u + size * k;
    if (k == 6u) return zonal_offset;
    return sh1_offset == 0u ? 0u : sh1_offset + size * (k - 7u);
}
// Byte `byte` of a record.
uint tprobe_record_byte(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint byte) {
    pnanovdb_address_t a = pnanovdb_address_offset(rec, byte);
    uint word = pnanovdb_read_uint32(buf, pnanovdb_address_mask_inv(a, 3u));
    return (word >> (8u * (a.byte_offset & 3u))) & 255u;
}
// The lookup scalars of one record (0 where the lookup does not read them). The sh2 scalars
// (sh2_offset non-zero) fill slots 19-39 as stored; tl2's (tl2_offset non-zero; a lookup reads one
// of the two) are tl2.hpp's decode_tl2: q 2^e c_Y0 / 127 with c_Y0 = Y0 Y of this record's
// T-vector and e its channel's (byte 21: luma L2 in bits 0-2, Co in 3-5, Cg in 6-7).
void tprobe_record_values(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint prec, float inv_exposure, uint zonal_offset, uint sh1_offset,
                          uint tl2_offset, uint sh2_offset, out float x[TPROBE_SCALARS]) {
    uint size = prec == 0u ? 4u : 2u;
    for (uint k = 0u; k < uint(TPROBE_SCALARS); ++k) {
        uint byte = k < uint(TPROBE_TL2_FIRST) ? tprobe_scalar_byte(k, size, zonal_offset, sh1_offset)
                                               : (sh2_offset == 0u ? 0u : sh2_offset + size * (k - uint(TPROBE_TL2_FIRST)));
        x[k] = byte == 0u ? 0.0 : tprobe_record_scalar_at(buf, rec, byte, prec, inv_exposure);
    }
    if (tl2_offset == 0u) return;
    float c_y0 = TPROBE_SH_Y0 * x[3];
    uint scales = tprobe_record_byte(buf, rec, tl2_offset + 21u);
    float luma_step = ldexp(c_y0, TPROBE_TL2_LUMA_SCALE_BASE + int(scales & 7u)) * (1.0 / 127.0);
    float co_step = ldexp(c_y0, TPROBE_TL2_CO_SCALE_BASE + 2 * int((scales >> 3u) & 7u)) * (1.0 / 127.0);
    float cg_step = ldexp(c_y0, TPROBE_TL2_CG_SCALE_BASE + 4 * int(scales >> 6u)) * (1.0 / 127.0);
    for (uint k = 0u; k < 21u; ++k) {
        uint b = tprobe_record_byte(buf, rec, tl2_offset + k);
        float q = float(int(b) - (b >= 128u ? 256 : 0));
        // kTl2Slots: Co1-3, Cg1-3, Y4-8, Co4-8, Cg4-8.
        float step = k >= 6u && k <= 10u ? luma_step : (k < 3u || (k >= 11u && k <= 15u) ? co_step : cg_step);
        x[uint(TPROBE_TL2_FIRST) + k] = q * step;
    }
}

// A lookup's light-group layers (runtime.hpp's LayerTable and SampleOptions::layer_weights): count 0
// reads the records alone; else each probe's values are record_weight times its record's plus
// w[g] times its layer g's, as runtime.hpp's Volume::read_weighted sums them.
struct TprobeLayers {
    pnanovdb_address_t first; // layer record 0 of record 0, minus 4 bytes: a layer's offsets are its record's
    uint count;
    uint stride;
    float record_weight;
    float w[TPROBE_MAX_LAYERS];
};
// tprobe_record_values of the record at `rec` (records: the first record; stride: a record's bytes),
// blended with its layers.
void tprobe_lookup_values(pnanovdb_buf_t buf, pnanovdb_address_t rec, pnanovdb_address_t records, uint stride, TprobeLayers layers,
                          uint prec, float inv_exposure, uint zonal_offset, uint sh1_offset, uint tl2_offset, uint sh2_offset,
                          out float x[TPROBE_SCALARS]) {
    if (layers.count == 0u) {
        tprobe_record_values(buf, rec, prec, inv_exposure, zonal_offset, sh1_offset, tl2_offset, sh2_offset, x);
        return;
    }
    for (int k = 0; k < TPROBE_SCALARS; ++k) x[k] = 0.0;
    float y[TPROBE_SCALARS];
    if (layers.record_weight != 0.0) {
        tprobe_record_values(buf, rec, prec, inv_exposure, zonal_offset, sh1_offset, tl2_offset, sh2_offset, y);
        for (int k = 0; k < TPROBE_SCALARS; ++k) x[k] += y[k] * layers.record_weight;
    }
    uint id = (rec.byte_offset - records.byte_offset) / stride;
    for (uint g = 0u; g < layers.count; ++g) {
        pnanovdb_address_t lr = pnanovdb_address_offset_product(layers.first, layers.stride, id * layers.count + g);
        tprobe_record_values(buf, lr, prec, inv_exposure, zonal_offset, sh1_offset, tl2_offset, sh2_offset, y);
        for (int k = 0; k < TPROBE_SCALARS; ++k) x[k] += y[k] * layers.w[g];
    }
}

vec3 tprobe_ycocg_to_rgb(float Y, float Co, float Cg) {
    float t = Y - Cg * 0.5;
    float G = Cg + t;
    float B = t - Co * 0.5;
    return vec3(B + Co, G, B);
}

// E(N)/Y from u = v/Y and z = Z/Y (tvector.hpp's decode_ratio and its Decode values): 0 ahd,
// 1 literal, 2 linear, 3 geomerics, 4 blend (kBlendKnots), 5 hallucinated, 6 tz.
float tprobe_decode_geomerics(float r, float uN) {
    float q = r > 0.0 ? 0.5 * (1.0 + uN / r) : 0.5;
    float p = 1.0 + 2.0 * r;
    float a = (1.0 - r) / (1.0 + r);
    return 0.25 * (a + (1.0 - a) * (p + 1.0) * pow(q, p));
}
// tvector.hpp's zonal_ratio: g(t) = 1/4 + (r/2) t + (5/16) z P2(t), z clamped to what a
// non-negative radiance allows, then max(g, 0) rescaled to keep the mean 1/4.
float tprobe_zonal_ratio(float r, float t, float z) {
    z = clamp(z, 0.5 * (3.0 * r * r - 1.0), 1.0);
    float A = (15.0 / 32.0) * z, B = 0.5 * r, C = 0.25 - (5.0 / 32.0) * z;
    float cut[4] = {-1.0, 1.0, 1.0, 1.0}; // initializer lists: GLSL 4.20 and HLSL alike (runtime.hlsl)
    int n = 1;
    float disc = B * B - 4.0 * A * C;
    if (disc > 0.0) {
        float q = -0.5 * (B + sqrt(disc));
        if (A != 0.0) {
            float x = q / A;
            if (x > -1.0 && x < 1.0) cut[n++] = x;
        }
        if (q != 0.0) {
            float x = C / q;
            if (x > -1.0 && x < 1.0) cut[n++] = x;
        }
    }
    cut[n++] = 1.0;
    if (n == 4 && cut[1] > cut[2]) {
        float s = cut[1];
        cut[1] = cut[2];
        cut[2] = s;
    }
    float negative = 0.0;
    for (int i = 0; i + 1 < n; ++i) {
        float m = 0.5 * (cut[i] + cut[i + 1]);
        if ((A * m + B) * m + C < 0.0) {
            float x1 = cut[i + 1], x0 = cut[i];
            negative += ((A * (1.0 / 3.0) * x1 + B * 0.5) * x1 + C) * x1 - ((A * (1.0 / 3.0) * x0 + B * 0.5) * x0 + C) * x0;
        }
    }
    float e = (A * t + B) * t + C;
    if (!(e > 0.0)) return 0.0;
    return negative < 0.0 ? e * (0.5 / (0.5 - negative)) : e;
}
float tprobe_hallucinated_zonal(float r) { // ZH3's curve in T-vector units (tvector.hpp)
    float k = 1.7320508075688772 * r;
    return k * (0.08 + 0.6 * k) * 0.44721359549995794;
}
float tprobe_decode_ratio(uint decode, vec3 u, vec3 N, float z) {
    float r = length(u);
    if (!(r <= 1.0)) { // as decode_ratio: |u| > 1, infinite or NaN is taken as fully directional along u
        u = r > 0.0 && !isinf(r) ? u / r : vec3(0.0);
        r = length(u);
    }
    float uN = dot(u, N);
    float amb = max(1.0 - r, 0.0);
    float ahd = max(uN, 0.0) + 0.25 * amb;
    if (decode == 0u) return ahd;
    if (decode == 1u) return max(uN, 0.0) + amb;
    if (decode == 2u) return max(0.25 + 0.5 * uN, 0.0);
    if (decode == 3u) return tprobe_decode_geomerics(r, uN);
    if (decode == 5u || decode == 6u) {
        if (!(r > 0.0)) return 0.25; // no direction: uniform light
        return tprobe_zonal_ratio(r, uN / r, decode == 5u ? tprobe_hallucinated_zonal(r) : z);
    }
    if (decode != 4u) return 0.0; // not a decode (decode_ratio's fall-through)
    float b = r < 0.5 ? 0.55 + (0.30 - 0.55) * (r * 2.0) : 0.30 + (1.00 - 0.30) * ((r - 0.5) * 2.0); // blend_weight
    b = clamp(b, 0.0, 1.0);
    return (1.0 - b) * ahd + b * tprobe_decode_geomerics(r, uN);
}

int tprobe_record_i16(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint byte) {
    uint word = pnanovdb_read_uint32(buf, pnanovdb_address_offset(rec, byte & ~3u));
    uint v = (byte & 2u) != 0u ? (word >> 16u) : (word & 65535u);
    return int(v) - ((v & 32768u) != 0u ? 65536 : 0);
}

// visibility.hpp: 1 / plane offset for a code (0: no hit).
float tprobe_plane_inverse(uint code) {
    if (code == 255u) return 0.0;
    float c = code == 0u ? 0.5 : float(code);
    return 16129.0 / (c * c);
}
// Direction b's palette index (7: no hit) in the visibility data at byte `data` of the record.
uint tprobe_plane_index(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint data, uint b) {
    uint bit = 3u * b, at = data + 15u + (bit >> 3u); // kPlaneIndices
    uint two = tprobe_record_byte(buf, rec, at) | (tprobe_record_byte(buf, rec, at + 1u) << 8u);
    return (two >> (bit & 7u)) & 7u;
}
int tprobe_free_direction(ivec3 o) {
    int lin = (o.z + 1) * 9 + (o.y + 1) * 3 + (o.x + 1);
    return lin < 13 ? lin : lin - 1;
}
vec3 tprobe_decode_octahedral(uint lo, uint hi) { // visibility.hpp: not normalised
    float u = float(lo) * (2.0 / 255.0) - 1.0, v = float(hi) * (2.0 / 255.0) - 1.0;
    float z = 1.0 - abs(u) - abs(v);
    if (z < 0.0) {
        float fu = (1.0 - abs(v)) * (u >= 0.0 ? 1.0 : -1.0), fv = (1.0 - abs(u)) * (v >= 0.0 ? 1.0 : -1.0);
        u = fu;
        v = fv;
    }
    return vec3(u, v, z);
}
// visibility.hpp's occlusion_ratio and visibility_weight; `vis` is the record's visibility block
// (int16 offset[3], then the visibility data: 5 palette plane-offset codes, 5 normals, 26 3-bit
// palette indices).
// visibility.hpp's occlusion_ratio: rho(d) of the record's planes (0 where clear_octants() says
// nothing is there).
float tprobe_occlusion_ratio(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint vis, vec3 d) {
    uint octant = (d.x < 0.0 ? 1u : 0u) | (d.y < 0.0 ? 2u : 0u) | (d.z < 0.0 ? 4u : 0u);
    if (((tprobe_read_u32(buf, rec) >> (8u + octant)) & 1u) != 0u) return 0.0; // clear_octants(): nothing there
    vec3 a = abs(d);
    ivec3 s = ivec3(d.x < 0.0 ? -1 : 1, d.y < 0.0 ? -1 : 1, d.z < 0.0 ? -1 : 1);
    int o0 = 0, o1 = 1, o2 = 2, t;
    if (a[o0] < a[o1]) { t = o0; o0 = o1; o1 = t; }
    if (a[o1] < a[o2]) { t = o1; o1 = o2; o2 = t; }
    if (a[o0] < a[o1]) { t = o0; o0 = o1; o1 = t; }
    ivec3 dirs[3];
    dirs[0] = ivec3(0);
    dirs[0][o0] = s[o0];
    dirs[1] = dirs[0];
    dirs[1][o1] = s[o1];
    dirs[2] = s;
    float b[3] = {a[o0] - a[o1], a[o1] - a[o2], a[o2]};
    float band = 0.05 * a[o0]; // kPlaneFade
    float rho = 0.0;
    for (int k = 0; k < 3; ++k) {
        uint q = tprobe_plane_index(buf, rec, vis + 6u, uint(tprobe_free_direction(dirs[k])));
        if (q >= 5u || !(b[k] > 0.0)) continue; // kPalettePlanes: no hit
        uint code = tprobe_record_byte(buf, rec, vis + 6u + q);
        vec3 m = tprobe_decode_octahedral(tprobe_record_byte(buf, rec, vis + 11u + 2u * q), tprobe_record_byte(buf, rec, vis + 12u + 2u * q));
        float fade = min(b[k] / band, 1.0);
        rho = max(rho, tprobe_plane_inverse(code) * fade * dot(d, m));
    }
    return rho;
}
float tprobe_visibility_weight(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint vis, vec3 d, float start, float end) {
    float rho = tprobe_occlusion_ratio(buf, rec, vis, d);
    if (!(rho > 1.0)) return 1.0;
    float len = length(d);
    float gap = len - len / rho;
    if (gap <= start) return 1.0;
    if (gap >= end) return 0.0;
    float x = (gap - start) / (end - start);
    return 1.0 - x * x * (3.0 - 2.0 * x);
}
// The record of the valid probe at lattice point ijk (stored at voxel ijk - origin) and its final
// position; false if none.
bool tprobe_probe(pnanovdb_buf_t buf, pnanovdb_readaccessor_t acc, pnanovdb_address_t records, uint count, uint stride, uint vis,
                  float h, ivec3 origin, ivec3 ijk, out pnanovdb_address_t rec, out vec3 position) {
    pnanovdb_address_t va = pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_UINT32, buf, acc, ijk - origin);
    uint idx = pnanovdb_read_uint32(buf, va);
    rec = records;
    position = vec3(0.0);
    if (idx == 0u || idx > count) return false;
    rec = pnanovdb_address_offset_product(records, stride, idx - 1u);
    if ((tprobe_read_u32(buf, rec) & 1u) == 0u) return false;
    vec3 off = vec3(tprobe_record_i16(buf, rec, vis), tprobe_record_i16(buf, rec, vis + 2u), tprobe_record_i16(buf, rec, vis + 4u));
    position = vec3(ijk) * h + off * (h * (1.0 / 4096.0));
    return true;
}

// visibility.hpp's surface_presence: the evidence of a surface under the point from its own
// (unbiased) cell, each valid corner's (1 within TPROBE_SURFACE_NEAR spacings of the plane it sees
// in the point's direction, 0 beyond TPROBE_SURFACE_FAR) averaged by the trilinear weights; 1
// where no corner is valid.
#define TPROBE_SURFACE_NEAR 0.1
#define TPROBE_SURFACE_FAR 0.3
float tprobe_surface_presence(pnanovdb_buf_t buf, pnanovdb_readaccessor_t acc, pnanovdb_address_t records, uint count, uint stride,
                              uint vis, float h, ivec3 origin, vec3 pos) {
    vec3 g = pos / h;
    vec3 f = floor(g);
    if (!all(lessThan(abs(f), vec3(536870912.0)))) return 1.0;
    vec3 t = g - f;
    ivec3 base = ivec3(f);
    float inv_h = 1.0 / h;
    float sw = 0.0, se = 0.0;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        pnanovdb_address_t rec;
        vec3 position;
        if (!tprobe_probe(buf, acc, records, count, stride, vis, h, origin, base + d, rec, position)) continue;
        vec3 s = mix(vec3(1.0) - t, t, vec3(d));
        float w = s.x * s.y * s.z;
        vec3 q = (pos - position) * inv_h;
        float rho = tprobe_occlusion_ratio(buf, rec, vis, q);
        float e = 0.0;
        if (rho > 0.0) {
            float len = length(q);
            float gap = abs(len - len / rho);
            e = gap <= TPROBE_SURFACE_NEAR ? 1.0 : gap >= TPROBE_SURFACE_FAR ? 0.0 : (TPROBE_SURFACE_FAR - gap) * (1.0 / (TPROBE_SURFACE_FAR - TPROBE_SURFACE_NEAR));
        }
        sw += w;
        se += w * e;
    }
    return sw > 0.0 ? se / sw : 1.0;
}

// The share of what finer levels left that a level takes at its presence (visibility.hpp's
// level_share): linear from 0 to full at presence 3/4.
float tprobe_level_share(float presence) { return presence >= 0.75 ? 1.0 : presence * (1.0 / 0.75); }

// One level's part of a lookup (runtime.hpp's Volume::sample_level): the blended (v, Y, Co, Cg)
// in T and the level's presence at the point (visibility.hpp's level_presence); 0 when it has no
// placed corner there or no valid probe to blend.
float tprobe_sample_level(pnanovdb_buf_t buf, pnanovdb_grid_handle_t grid, pnanovdb_address_t records, uint count, uint stride, uint vis,
                          uint prec, float inv_exposure, float h, ivec3 origin, vec3 pos, vec3 n, float normal_bias, bool backface_weight,
                          float backface_floor, bool visibility, float visibility_start, float visibility_end, uint zonal_offset,
                          uint sh1_offset, uint tl2_offset, uint sh2_offset, TprobeLayers layers, out float T[TPROBE_SCALARS]) {
    for (int k = 0; k < TPROBE_SCALARS; ++k) T[k] = 0.0;
    pnanovdb_tree_handle_t tree = pnanovdb_grid_get_tree(buf, grid);
    pnanovdb_root_handle_t root = pnanovdb_tree_get_root(buf, tree);
    pnanovdb_readaccessor_t acc;
    pnanovdb_readaccessor_init(acc, root);

    // The surface tools (normal bias, backface weight and cut) in proportion to the presence of a
    // surface under the point (visibility.hpp).
    float sigma = backface_weight || normal_bias != 0.0 ? tprobe_surface_presence(buf, acc, records, count, stride, vis, h, origin, pos) : 1.0;
    vec3 p = pos + n * ((sigma < 1.0 ? normal_bias * sigma : normal_bias) * h);
    vec3 g = p / h;
    vec3 f = floor(g);
    // As runtime.hpp: lattice coordinates beyond 2^29 (or NaN) are outside every volume, and the
    // conversion to int below would be undefined.
    if (!all(lessThan(abs(f), vec3(536870912.0)))) return 0.0;
    vec3 t = g - f;
    ivec3 base = ivec3(f);
    vec3 seen = pos + n * (visibility_start * h); // visibility.hpp's visibility_point
    // Presence: the trilinear weight of the corners the level placed (any non-zero grid value).
    float presence = 0.0;
    uint placed = 0u;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        ivec3 ijk = base + d - origin;
        pnanovdb_address_t va = pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_UINT32, buf, acc, ijk);
        if (pnanovdb_read_uint32(buf, va) == 0u) continue;
        vec3 s = mix(vec3(1.0) - t, t, vec3(d));
        presence += s.x * s.y * s.z;
        placed |= 1u << uint(c);
    }
    if (placed == 255u) presence = 1.0;
    if (!(presence > 0.0)) return 0.0;
    // Sums of weight x T over the corners: plain (w0), visible (w1); then the fallback's.
    float T0[TPROBE_SCALARS], T1[TPROBE_SCALARS], TF[TPROBE_SCALARS];
    for (int k = 0; k < TPROBE_SCALARS; ++k) {
        T0[k] = 0.0;
        T1[k] = 0.0;
        TF[k] = 0.0;
    }
    float w0 = 0.0, w1 = 0.0, wf = 0.0;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        vec3 s = mix(vec3(1.0) - t, t, vec3(d));
        float w = s.x * s.y * s.z;
        if (!(w > 0.0)) continue;
        ivec3 ijk = base + d;
        bool cut = false; // behind the tangent plane: hidden without a test (visibility.hpp's resolve_weights)
        if (backface_weight) { // runtime.hpp: DDGI's cosine term, and a cut behind the tangent plane
            vec3 probe = vec3(ijk) * h;
            vec3 to = probe - p;
            float d2 = dot(to, to);
            float c01 = d2 > 0.0 ? (dot(to, n) * inversesqrt(d2) + 1.0) * 0.5 : 1.0;
            float cw = max(0.0001, c01);
            float wb = w * (cw * cw + backface_floor);
            if (dot(probe - pos, n) < 0.0) {
                wb *= 1e-6;
                cut = sigma >= 1.0;
            }
            w = sigma < 1.0 ? (1.0 - sigma) * w + sigma * wb : wb;
        }
        pnanovdb_address_t rec;
        vec3 position;
        if (!tprobe_probe(buf, acc, records, count, stride, vis, h, origin, ijk, rec, position)) continue;
        float wv = !visibility ? w : cut ? 0.0 : w * tprobe_visibility_weight(buf, rec, vis, (seen - position) / h, visibility_start, visibility_end);
        float values[TPROBE_SCALARS];
        tprobe_lookup_values(buf, rec, records, stride, layers, prec, inv_exposure, zonal_offset, sh1_offset, tl2_offset, sh2_offset, values);
        for (int k = 0; k < TPROBE_SCALARS; ++k) {
            T0[k] += w * values[k];
            T1[k] += wv * values[k];
        }
        w0 += w;
        w1 += wv;
    }
    if (!(w0 > 0.0)) return 0.0;
    float share = w1 / w0;
    if (!visibility || share >= TPROBE_VISIBLE_SHARE_FALLBACK) {
        for (int k = 0; k < TPROBE_SCALARS; ++k) T[k] = T1[k] / w1;
    } else {
        // visibility.hpp: the visible probes within 1.5 spacings of the point, by (1 - r^2/1.5^2)^2.
        ivec3 sb = ivec3(floor(seen / h + 0.5));
        for (int z = -1; z <= 1; ++z)
            for (int y = -1; y <= 1; ++y)
                for (int x = -1; x <= 1; ++x) {
                    pnanovdb_address_t rec;
                    vec3 position;
                    if (!tprobe_probe(buf, acc, records, count, stride, vis, h, origin, sb + ivec3(x, y, z), rec, position)) continue;
                    vec3 d = (seen - position) / h;
                    float r2 = dot(d, d);
                    if (!(r2 < 2.25)) continue;
                    float fall = (1.0 - r2 / 2.25) * (1.0 - r2 / 2.25);
                    float fw = fall * tprobe_visibility_weight(buf, rec, vis, d, visibility_start, visibility_end);
                    if (!(fw > 0.0)) continue;
                    float values[TPROBE_SCALARS];
                    tprobe_lookup_values(buf, rec, records, stride, layers, prec, inv_exposure, zonal_offset, sh1_offset, tl2_offset,
                                         sh2_offset, values);
                    for (int k = 0; k < TPROBE_SCALARS; ++k) TF[k] += fw * values[k];
                    wf += fw;
                }
        float alpha = share / TPROBE_VISIBLE_SHARE_FALLBACK;
        for (int k = 0; k < TPROBE_SCALARS; ++k) {
            if (wf > 0.0) T[k] = (w1 > 0.0 ? alpha * T1[k] / w1 : 0.0) + (1.0 - alpha) * TF[k] / wf;
            else if (w1 > 0.0) T[k] = T1[k] / w1;
            else T[k] = T0[k] / w0; // nothing nearby sees the point: ignore visibility
        }
    }
    return presence;
}

// tl2.hpp's tl2_channel_irradiance: one RGB channel's SH L2 reconstruction (c: its 9 coefficients,
// a: the band factors times the basis at n) plus its dominant light's missing bands.
float tprobe_tl2_channel(float c[9], float a[9], vec3 n) {
    float e = 0.0;
    for (int i = 0; i < 9; ++i) e += c[i] * a[i];
    float inv_y1 = 1.0 / TPROBE_SH_Y1;
    vec3 l1 = vec3(c[3], c[1], c[2]) * inv_y1;
    float len = sqrt(dot(l1, l1));
    if (!(len > 0.0)) return e;
    vec3 d = l1 / len;
    float y2a = 1.09254849, y2b = 0.31539157, y2c = 0.546274245; // sh.hpp's, as floats
    float zonal = (c[4] * (y2a * d.x * d.y) + c[5] * (y2a * d.y * d.z) + c[6] * (y2b * (3.0 * d.z * d.z - 1.0)) + c[7] * (y2a * d.x * d.z) +
                   c[8] * (y2c * (d.x * d.x - d.y * d.y))) * (4.0 * 3.14159265358979323846 / 5.0);
    float single = len * 0.98; // tl2.hpp's kTl2SingleLight
    float ratio = zonal < single ? zonal / single : 1.0;
    if (!(ratio > 0.0)) return e;
    float l0 = c[0] * (1.0 / TPROBE_SH_Y0);
    float power = min(len / sqrt(ratio), l0);
    float r2 = ratio * ratio;
    float missing = power * (r2 * r2 * ratio);
    float mu = dot(n, d);
    float truncated = 0.25 + 0.5 * mu + 0.15625 * (3.0 * mu * mu - 1.0);
    return e + missing * (max(mu, 0.0) - truncated);
}

// The 27 YCoCg SH L2 coefficients of blended lookup scalars (channel-major: Y, Co, Cg; SH index):
// the T-vector's six times the basis constants (tl2.hpp's tl2_tvector_coefficients), then the 21
// in slots 19-39.
void tprobe_ycc_coefficients(float T[TPROBE_SCALARS], out float ycc[27]) {
    float y0 = TPROBE_SH_Y0, y1 = TPROBE_SH_Y1;
    ycc[0] = y0 * T[3];
    ycc[1] = y1 * T[1];
    ycc[2] = y1 * T[2];
    ycc[3] = y1 * T[0];
    ycc[9] = y0 * T[4];
    ycc[18] = y0 * T[5];
    // kTl2Slots: Co1-3, Cg1-3, Y4-8, Co4-8, Cg4-8.
    for (int i = 0; i < 3; ++i) {
        ycc[10 + i] = T[TPROBE_TL2_FIRST + i];
        ycc[19 + i] = T[TPROBE_TL2_FIRST + 3 + i];
    }
    for (int i = 0; i < 5; ++i) {
        ycc[4 + i] = T[TPROBE_TL2_FIRST + 6 + i];
        ycc[13 + i] = T[TPROBE_TL2_FIRST + 11 + i];
        ycc[22 + i] = T[TPROBE_TL2_FIRST + 16 + i];
    }
}
// sh.hpp's SH L2 basis at n times its band factors A_l (pi, 2 pi / 3, pi / 4).
void tprobe_sh2_band_basis(vec3 n, out float a[9]) {
    float y0 = TPROBE_SH_Y0, y1 = TPROBE_SH_Y1;
    float y2a = 1.09254843059207907054, y2b = 0.31539156525252000603, y2c = 0.54627421529603953527;
    float pi = 3.14159265358979323846;
    float basis[9] = {y0, y1 * n.y, y1 * n.z, y1 * n.x, y2a * n.x * n.y, y2a * n.y * n.z, y2b * (3.0 * n.z * n.z - 1.0),
                      y2a * n.x * n.z, y2c * (n.x * n.x - n.y * n.y)};
    for (int i = 0; i < 9; ++i) a[i] = (i < 1 ? pi : (i < 4 ? 2.0 * pi / 3.0 : pi / 4.0)) * basis[i];
}

// tl2.hpp's tl2_irradiance on blended lookup scalars: the 27 YCoCg SH L2 coefficients, back to RGB
// coefficients, each channel decoded alone (tprobe_tl2_channel), clamped at 0.
vec3 tprobe_tl2_irradiance(float T[TPROBE_SCALARS], vec3 n) {
    float ycc[27];
    tprobe_ycc_coefficients(T, ycc);
    // Back to RGB coefficients (linear), then each channel alone.
    float a[9], r[9], g[9], bl[9];
    tprobe_sh2_band_basis(n, a);
    for (int i = 0; i < 9; ++i) {
        vec3 rgb = tprobe_ycocg_to_rgb(ycc[i], ycc[9 + i], ycc[18 + i]);
        r[i] = rgb.x, g[i] = rgb.y, bl[i] = rgb.z;
    }
    vec3 e = vec3(tprobe_tl2_channel(r, a, n), tprobe_tl2_channel(g, a, n), tprobe_tl2_channel(bl, a, n));
    return vec3(e.x > 0.0 ? e.x : 0.0, e.y > 0.0 ? e.y : 0.0, e.z > 0.0 ? e.z : 0.0);
}

// tl2.hpp's sh2_irradiance_ycocg on blended lookup scalars: SH L2's linear reconstruction
// (Ramamoorthi and Hanrahan 2001) of the 27 YCoCg coefficients back in RGB, clamped at 0.
vec3 tprobe_sh2_irradiance(float T[TPROBE_SCALARS], vec3 n) {
    float ycc[27];
    tprobe_ycc_coefficients(T, ycc);
    float a[9];
    tprobe_sh2_band_basis(n, a);
    vec3 e = vec3(0.0);
    for (int i = 0; i < 9; ++i) e += tprobe_ycocg_to_rgb(ycc[i], ycc[9 + i], ycc[18 + i]) * a[i];
    return vec3(e.x > 0.0 ? e.x : 0.0, e.y > 0.0 ? e.y : 0.0, e.z > 0.0 ? e.z : 0.0);
}

// The blend of a lookup (runtime.hpp's blend_records and blend_coefficients_ycc): the probes
// around pos, levels blended as runtime.hpp's Volume::sample does (finest first, each by its share,
// tprobe_level_share, of what the finer ones left, the coarsest taking the rest), into the lookup
// scalars T (slots as TPROBE_SCALARS says), divided by the total weight. The T-vector is always
// read; want_sh (SH L1, slots 7-18), want_zonal (slot 6), want_tl2 or want_sh2 (slots 19-39, at
// most one of the two) read the rest, and must only be set where the file's channels hold them.
// Layer weights as tprobe_sample_layered's. False (and T zero) where no probe was blended or the
// layer weights are refused.
bool tprobe_blend_layered(pnanovdb_buf_t buf, vec3 pos, vec3 n, float normal_bias, bool backface_weight, float backface_floor,
                          bool visibility, float visibility_start, float visibility_end, bool want_sh, bool want_zonal, bool want_tl2,
                          bool want_sh2, float layer_weights[TPROBE_MAX_LAYERS], int layer_weight_count, out float T[TPROBE_SCALARS]) {
    for (int k = 0; k < TPROBE_SCALARS; ++k) T[k] = 0.0;
    pnanovdb_grid_handle_t grid;
    grid.address = pnanovdb_address_null();
    pnanovdb_address_t pl = tprobe_payload_address(buf, grid);
    uint count = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_PROBE_COUNT));
    uint prec = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_PRECISION));
    uint channels = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_CHANNELS));
    float inv_exposure = 1.0 / tprobe_read_f32(buf, pnanovdb_address_offset(pl, TPROBE_PL_EXPOSURE));
    float h = tprobe_read_f32(buf, pnanovdb_address_offset(pl, TPROBE_PL_SPACING));
    uint stride = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_STRIDE));
    uint vis = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_VISIBILITY));
    uint levels = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_LEVELS));
    float ratio = float(tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_LEVEL_RATIO)));
    pnanovdb_address_t records = pnanovdb_address_offset(pl, TPROBE_PL_SIZE);
    TprobeLayers layers;
    layers.first = records;
    layers.count = 0u;
    layers.stride = 0u;
    layers.record_weight = 1.0;
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) layers.w[g] = 0.0;
    if (layer_weight_count != 0) {
        pnanovdb_address_t table = pnanovdb_address_offset_product(records, stride, count);
        uint stored = (channels & TPROBE_CHANNEL_LAYERS) != 0u ? tprobe_read_u32(buf, pnanovdb_address_offset(table, TPROBE_LT_COUNT)) : 0u;
        if (layer_weight_count < 0 || uint(layer_weight_count) != stored || stored > uint(TPROBE_MAX_LAYERS)) return false;
        layers.count = stored;
        layers.stride = tprobe_read_u32(buf, pnanovdb_address_offset(table, TPROBE_LT_STRIDE));
        layers.first = pnanovdb_address_offset(table, TPROBE_LT_SIZE - 4u);
        // A complete set holds all of the records' light; a subset leaves the rest at weight 1.
        layers.record_weight = (tprobe_read_u32(buf, pnanovdb_address_offset(table, TPROBE_LT_FLAGS)) & 1u) != 0u ? 0.0 : 1.0;
        for (uint g = 0u; g < stored; ++g) {
            if (isnan(layer_weights[g]) || isinf(layer_weights[g])) return false;
            layers.w[g] = layer_weights[g] - layers.record_weight;
        }
    }
    uint zonal_offset = want_zonal ? tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_ZONAL_OFFSET)) : 0u;
    uint tl2_offset = want_tl2 ? tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_TL2_OFFSET)) : 0u;
    uint sh2_offset = want_sh2 ? tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_SH2_OFFSET)) : 0u;
    uint sh1_offset = want_sh ? tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_SH1_OFFSET)) : 0u;

    float remaining = 1.0, total = 0.0;
    for (uint level = 0u; level < levels && remaining > 0.0; ++level) {
        float TL[TPROBE_SCALARS];
        pnanovdb_address_t oa = pnanovdb_address_offset(pl, TPROBE_PL_LEVEL_ORIGIN + 16u * level);
        ivec3 origin = ivec3(int(tprobe_read_u32(buf, oa)), int(tprobe_read_u32(buf, pnanovdb_address_offset(oa, 4u))),
                             int(tprobe_read_u32(buf, pnanovdb_address_offset(oa, 8u))));
        float presence = tprobe_sample_level(buf, grid, records, count, stride, vis, prec, inv_exposure, h, origin, pos, n, normal_bias,
                                             backface_weight, backface_floor, visibility, visibility_start, visibility_end, zonal_offset,
                                             sh1_offset, tl2_offset, sh2_offset, layers, TL);
        if (presence > 0.0) {
            float share = level + 1u == levels ? remaining : remaining * tprobe_level_share(presence);
            remaining -= share;
            for (int k = 0; k < TPROBE_SCALARS; ++k) T[k] += share * TL[k];
            total += share;
        }
        // The next level's grid follows this one in the buffer; its spacing is ratio times this one.
        grid.address = pnanovdb_address_offset64(grid.address, pnanovdb_grid_get_grid_size(buf, grid));
        h *= ratio;
    }
    if (!(total > 0.0)) return false;
    for (int k = 0; k < TPROBE_SCALARS; ++k) T[k] /= total;
    return true;
}
// The payload header's word at byte `field` (TPROBE_PL_*): e.g. the channels a caller of
// tprobe_blend_layered checks its want_* flags against.
uint tprobe_payload_u32(pnanovdb_buf_t buf, uint field) {
    pnanovdb_grid_handle_t grid;
    grid.address = pnanovdb_address_null();
    return tprobe_read_u32(buf, pnanovdb_address_offset(tprobe_payload_address(buf, grid), field));
}

// RGB irradiance (W m^-2) at world position pos for unit normal n; black where no valid probe.
// normal_bias in spacings (runtime.hpp default 0.25), backface_floor default 0.2; visibility (default
// true) with visibility_start 0.02 and visibility_end 0.06 spacings (visibility.hpp). Levels are
// blended as tprobe_blend_layered says. As rt::SampleOptions: decode -1 for the
// volume's own, else a tprobe::Decode value (`tz` on a volume without the zonal scalar decodes as
// `hallucinated`, and so do `tl2` on a volume without the tl2 bytes and `sh2` on a volume without
// the sh2 scalars); use_sh1 evaluates SH L1
// (linear) where the volume stores it. layer_weight_count 0 reads the stored lighting; else, as
// SampleOptions::layer_weights, layer g's light counts layer_weights[g] times (blended before the
// decode), and a count other than the file's layers or a weight not finite answers black.
vec3 tprobe_sample_layered(pnanovdb_buf_t buf, vec3 pos, vec3 n, float normal_bias, bool backface_weight, float backface_floor,
                           bool visibility, float visibility_start, float visibility_end, int decode, bool use_sh1,
                           float layer_weights[TPROBE_MAX_LAYERS], int layer_weight_count) {
    uint channels = tprobe_payload_u32(buf, TPROBE_PL_CHANNELS);
    uint dec = decode >= 0 && decode < TPROBE_DECODE_COUNT ? uint(decode) : tprobe_payload_u32(buf, TPROBE_PL_DECODE);
    bool want_sh = use_sh1 && (channels & TPROBE_CHANNEL_SH1) != 0u;
    bool want_zonal = !want_sh && dec == TPROBE_DECODE_TZ && (channels & TPROBE_CHANNEL_ZONAL) != 0u;
    bool want_tl2 = !want_sh && dec == TPROBE_DECODE_TL2 && (channels & TPROBE_CHANNEL_TL2) != 0u;
    bool want_sh2 = !want_sh && dec == TPROBE_DECODE_SH2 && (channels & TPROBE_CHANNEL_SH2) != 0u;
    if ((dec == TPROBE_DECODE_TZ && !want_zonal) || (dec == TPROBE_DECODE_TL2 && !want_tl2) || (dec == TPROBE_DECODE_SH2 && !want_sh2))
        dec = 5u; // from the T-vector alone

    float T[TPROBE_SCALARS];
    if (!tprobe_blend_layered(buf, pos, n, normal_bias, backface_weight, backface_floor, visibility, visibility_start, visibility_end,
                              want_sh, want_zonal, want_tl2, want_sh2, layer_weights, layer_weight_count, T))
        return vec3(0.0);
    if (want_sh) { // sh.hpp's sh_irradiance_linear on L1: A0 Y0 c0 + A1 Y1 (c1 y + c2 z + c3 x)
        vec3 c0 = vec3(T[7], T[8], T[9]), c1 = vec3(T[10], T[11], T[12]), c2 = vec3(T[13], T[14], T[15]), c3 = vec3(T[16], T[17], T[18]);
        float k0 = 3.14159265358979323846 * TPROBE_SH_Y0, k1 = (2.0 * 3.14159265358979323846 / 3.0) * TPROBE_SH_Y1;
        vec3 e = c0 * k0;
        e += c1 * (k1 * n.y);
        e += c2 * (k1 * n.z);
        e += c3 * (k1 * n.x);
        return max(e, vec3(0.0));
    }
    if (want_tl2) return tprobe_tl2_irradiance(T, n);
    if (want_sh2) return tprobe_sh2_irradiance(T, n);
    float Y = T[3];
    if (!(Y > 0.0) || isinf(Y)) return vec3(0.0);
    float dr = tprobe_decode_ratio(dec, vec3(T[0], T[1], T[2]) / Y, n, T[6] / Y);
    return max(tprobe_ycocg_to_rgb(Y, T[4], T[5]) * dr, vec3(0.0));
}
// tprobe_sample_layered with the stored lighting.
vec3 tprobe_sample_with(pnanovdb_buf_t buf, vec3 pos, vec3 n, float normal_bias, bool backface_weight, float backface_floor,
                        bool visibility, float visibility_start, float visibility_end, int decode, bool use_sh1) {
    float none[TPROBE_MAX_LAYERS];
    for (int g = 0; g < TPROBE_MAX_LAYERS; ++g) none[g] = 0.0;
    return tprobe_sample_layered(buf, pos, n, normal_bias, backface_weight, backface_floor, visibility, visibility_start, visibility_end,
                                 decode, use_sh1, none, 0);
}
// The volume's own decode, T-vector (and zonal scalar) only.
vec3 tprobe_sample(pnanovdb_buf_t buf, vec3 pos, vec3 n, float normal_bias, bool backface_weight, float backface_floor, bool visibility,
                   float visibility_start, float visibility_end) {
    return tprobe_sample_with(buf, pos, n, normal_bias, backface_weight, backface_floor, visibility, visibility_start, visibility_end, -1,
                              false);
}

#endif
