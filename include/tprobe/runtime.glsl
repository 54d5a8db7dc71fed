// tprobe runtime for GLSL: sample a probe volume through NanoVDB's PNanoVDB.h, decoding exactly as
// include/tprobe/runtime.hpp does. Contract: the host has validated the file with
// tprobe::rt::Volume::load() and uploaded the grid bytes (the file from FileHeader::grid_offset on)
// as the buffer `pnanovdb_buf_data`. Include after:
//     #extension GL_GOOGLE_include_directive : require
//     #define PNANOVDB_GLSL
//     layout(std430, binding = 0) readonly buffer TprobeGrid { uint pnanovdb_buf_data[]; };
//     #include "PNanoVDB.h"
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
#define TPROBE_PL_SIZE 64u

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

// Scalar k of a record's T-vector (v.x, v.y, v.z, Y, Co, Cg), float32 or half.
float tprobe_record_scalar(pnanovdb_buf_t buf, pnanovdb_address_t rec, uint k, uint prec, float inv_exposure) {
    if (prec == 0u) return tprobe_read_f32(buf, pnanovdb_address_offset(rec, 4u + 4u * k));
    uint byte = 4u + 2u * k;
    uint word = pnanovdb_read_uint32(buf, pnanovdb_address_offset(rec, byte & ~3u));
    vec2 h = unpackHalf2x16(word);
    return ((byte & 2u) != 0u ? h.y : h.x) * inv_exposure;
}

vec3 tprobe_ycocg_to_rgb(float Y, float Co, float Cg) {
    float t = Y - Cg * 0.5;
    float G = Cg + t;
    float B = t - Co * 0.5;
    return vec3(B + Co, G, B);
}

// E(N)/Y from u = v/Y (tvector.hpp's decode_ratio): 0 ahd, 1 seed, 2 linear, 3 geomerics.
float tprobe_decode_ratio(uint decode, vec3 u, vec3 N) {
    float r = length(u);
    if (r > 1.0) { u /= r; r = 1.0; }
    float uN = dot(u, N);
    float amb = max(1.0 - r, 0.0);
    if (decode == 0u) return max(uN, 0.0) + 0.25 * amb;
    if (decode == 1u) return max(uN, 0.0) + amb;
    if (decode == 2u) return max(0.25 + 0.5 * uN, 0.0);
    float q = r > 0.0 ? 0.5 * (1.0 + uN / r) : 0.5;
    float p = 1.0 + 2.0 * r;
    float a = (1.0 - r) / (1.0 + r);
    return 0.25 * (a + (1.0 - a) * (p + 1.0) * pow(q, p));
}

// RGB irradiance (W m^-2) at world position pos for unit normal n; black where no valid probe.
// normal_bias in spacings (runtime.hpp default 0.25), backface_floor default 0.2.
vec3 tprobe_sample(pnanovdb_buf_t buf, vec3 pos, vec3 n, float normal_bias, bool backface_weight, float backface_floor) {
    pnanovdb_grid_handle_t grid;
    grid.address = pnanovdb_address_null();
    pnanovdb_address_t pl = tprobe_payload_address(buf, grid);
    uint count = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_PROBE_COUNT));
    uint prec = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_PRECISION));
    uint decode = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_DECODE));
    float inv_exposure = 1.0 / tprobe_read_f32(buf, pnanovdb_address_offset(pl, TPROBE_PL_EXPOSURE));
    float h = tprobe_read_f32(buf, pnanovdb_address_offset(pl, TPROBE_PL_SPACING));
    uint stride = tprobe_read_u32(buf, pnanovdb_address_offset(pl, TPROBE_PL_STRIDE));
    pnanovdb_address_t records = pnanovdb_address_offset(pl, TPROBE_PL_SIZE);

    pnanovdb_tree_handle_t tree = pnanovdb_grid_get_tree(buf, grid);
    pnanovdb_root_handle_t root = pnanovdb_tree_get_root(buf, tree);
    pnanovdb_readaccessor_t acc;
    pnanovdb_readaccessor_init(acc, root);

    vec3 p = pos + n * (normal_bias * h);
    vec3 g = p / h;
    vec3 f = floor(g);
    vec3 t = g - f;
    ivec3 base = ivec3(f);
    float T[6] = float[6](0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    float wsum = 0.0;
    for (int c = 0; c < 8; ++c) {
        ivec3 d = ivec3(c & 1, (c >> 1) & 1, (c >> 2) & 1);
        vec3 s = mix(vec3(1.0) - t, t, vec3(d));
        float w = s.x * s.y * s.z;
        if (!(w > 0.0)) continue;
        ivec3 ijk = base + d;
        pnanovdb_address_t va = pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_UINT32, buf, acc, ijk);
        uint idx = pnanovdb_read_uint32(buf, va);
        if (idx == 0u || idx > count) continue;
        pnanovdb_address_t rec = pnanovdb_address_offset_product(records, stride, idx - 1u);
        if ((tprobe_read_u32(buf, rec) & 1u) == 0u) continue;
        if (backface_weight) { // runtime.hpp: DDGI's cosine term, and a cut behind the tangent plane
            vec3 probe = vec3(ijk) * h;
            vec3 to = probe - p;
            float d2 = dot(to, to);
            float c01 = d2 > 0.0 ? (dot(to, n) * inversesqrt(d2) + 1.0) * 0.5 : 1.0;
            float cw = max(0.0001, c01);
            w *= cw * cw + backface_floor;
            if (dot(probe - pos, n) < 0.0) w *= 1e-6;
        }
        for (uint k = 0u; k < 6u; ++k) T[k] += w * tprobe_record_scalar(buf, rec, k, prec, inv_exposure);
        wsum += w;
    }
    if (!(wsum > 0.0)) return vec3(0.0);
    for (int k = 0; k < 6; ++k) T[k] /= wsum;
    float Y = T[3];
    if (!(Y > 0.0)) return vec3(0.0);
    float ratio = tprobe_decode_ratio(decode, vec3(T[0], T[1], T[2]) / Y, n);
    return max(tprobe_ycocg_to_rgb(Y, T[4], T[5]) * ratio, vec3(0.0));
}

#endif
