// tprobe runtime: relight a .nvdb's environment layer under another sky, with no bake and no
// tprobe library: the file's sky visibility (runtime.hpp's SkyTable: a layered bake with
// --sky-visibility, exported with its environment's layer) holds what it takes. Header-only, on
// runtime.hpp (NanoVDB.h and the standard library).
//
//     std::vector<float> rgb = ...;                       // an equirectangular map, rows from +y down
//     auto sky = std::make_unique<tprobe::rt::SkyProjection>();   // 55 KB: not on a small stack
//     tprobe::rt::sky_projection_from_equirect(rgb.data(), width, height, 1.0f, 0.0f, *sky);
//     std::vector<unsigned char> relit;
//     tprobe::rt::SkyRelightStats stats;
//     if (tprobe::rt::relight_sky(file_bytes, file_size, *sky, relit, stats) == tprobe::rt::SkyRelight::ok)
//         volume.load(...relit, copied to 32-byte aligned storage...);
//
// Contracts
// - sky_projection_from_equirect is tprobe's own sky_cells (layers.hpp) of an equirectangular
//   map: per pixel its radiance times its exact solid angle, projected onto SH L2 at its centre's
//   direction (u = 0.5 looks along -z, v = 0 up +y; `rotation` in radians about +y, as a scene's
//   environment.rotation) and added to the cell that direction is in.
// - relight_sky(file, size, sky, out, stats) is tprobe's relight_sky (layers.hpp, docs/relighting.md) on the file's stored
//   values: the sky a probe sees directly swaps cell by cell; the rest of the environment's layer,
//   light that bounced before it reached the probe, scales per channel by how much the sky seen
//   directly by the probes within two spacings on its level changes. The records (the sum of the
//   layers) change by the layer's change. Every channel the file stores is rewritten: the
//   T-vector, SH L1, the sh2 scalars, the tl2 bytes (from the layer's SH L2: its sh2 scalars, else
//   its tl2 bytes, else SH L1's bands 0 and 1) and the zonal scalar (from that SH L2; from SH L1
//   or the T-vector alone it scales with the luma). The output is the input with those values,
//   the new sky in its SkyTable (so it relights again from there) and its checksum; NanoVDB's own
//   checksum of grid 0 is set to "none" (~0). The exposure stays: a scalar beyond half's range
//   saturates (SkyRelightStats::saturated counts them).
// - It allocates (a copy of the file, per-probe sums) and is not for every frame: relight when
//   the sky changes, load the result, upload it.
#pragma once

#include "runtime.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace tprobe {
namespace rt {

// A sky's light cell by cell (SkyTable::cells' layout): cell, SH L2 coefficient, RGB.
struct SkyProjection {
    float cells[kSkyCellCount][9][3];
};

enum class SkyRelight {
    ok,
    bad_file, // the file does not load (rt::Volume::load's status says why)
    no_sky,   // the file has no sky visibility (bake --sky-visibility, export with its environment's layer)
    bad_sky,  // the projection holds a value that is not finite
};
constexpr int kSkyRelightCount = 4;
inline const char* sky_relight_text(SkyRelight s) {
    switch (s) {
    case SkyRelight::ok:
        return "ok";
    case SkyRelight::bad_file:
        return "the file does not load as a tprobe .nvdb";
    case SkyRelight::no_sky:
        return "the file has no sky visibility (bake with --sky-visibility and export the environment's layer)";
    case SkyRelight::bad_sky:
        return "the sky projection holds a value that is not finite";
    }
    return "unknown";
}

struct SkyRelightStats {
    std::uint32_t probes = 0;    // records relit
    std::uint64_t saturated = 0; // half scalars beyond the exposure's range, written as the largest half
};

// The cell of a unit direction (runtime.hpp's kSkyBands x kSkySectors).
inline int sky_cell_of(double x, double y, double z) {
    int band = int((1.0 - y) * (kSkyBands / 2.0));
    band = band < 0 ? 0 : band > kSkyBands - 1 ? kSkyBands - 1 : band;
    constexpr double kTwoPi = 6.28318530717958647692;
    double phi = std::atan2(z, x);
    if (phi < 0) phi += kTwoPi;
    int sector = int(phi * (kSkySectors / kTwoPi));
    sector = sector < 0 ? 0 : sector > kSkySectors - 1 ? kSkySectors - 1 : sector;
    return band * kSkySectors + sector;
}

// `rgb`: width x height RGB triples, row 0 at the top (+y). False (and `out` zero) for an empty map
// or a pixel, scale or rotation that is not finite.
inline bool sky_projection_from_equirect(const float* rgb, int width, int height, float scale, float rotation, SkyProjection& out) {
    std::memset(&out, 0, sizeof out);
    if (!rgb || width < 1 || height < 1 || !std::isfinite(scale) || !std::isfinite(rotation)) return false;
    constexpr double kPi = 3.14159265358979323846;
    std::vector<double> acc(std::size_t(kSkyCellCount) * 27, 0.0);
    for (int y = 0; y < height; ++y) {
        const double dO = 2 * kPi / width * (std::cos(kPi * y / height) - std::cos(kPi * (y + 1) / height));
        for (int x = 0; x < width; ++x) {
            // The scene's environment direction (trace/environment.cpp's uv_to_dir), in float.
            const float u = (float(x) + 0.5f) / float(width), v = (float(y) + 0.5f) / float(height);
            const float phi = (u - 0.5f) * float(2 * kPi) + rotation, theta = v * float(kPi);
            const float st = std::sin(theta);
            const Vec3d d = normalize(Vec3d{double(st * std::sin(phi)), double(std::cos(theta)), double(-st * std::cos(phi))});
            const float* px = rgb + 3 * (std::size_t(y) * std::size_t(width) + std::size_t(x));
            const Vec3d L = Vec3d{double(px[0]), double(px[1]), double(px[2])} * double(scale);
            if (!(std::isfinite(L.x) && std::isfinite(L.y) && std::isfinite(L.z))) {
                std::memset(&out, 0, sizeof out);
                return false;
            }
            double basis[9];
            sh::eval_basis9(d, basis);
            double* cell = acc.data() + std::size_t(sky_cell_of(d.x, d.y, d.z)) * 27;
            for (int k = 0; k < 9; ++k) {
                const Vec3d term = L * (dO * basis[k]);
                cell[3 * k] += term.x, cell[3 * k + 1] += term.y, cell[3 * k + 2] += term.z;
            }
        }
    }
    for (int c = 0; c < kSkyCellCount; ++c)
        for (int k = 0; k < 9; ++k)
            for (int ch = 0; ch < 3; ++ch)
                out.cells[c][k][ch] = float(acc[std::size_t(c) * 27 + std::size_t(k) * 3 + std::size_t(ch)]);
    return true;
}

namespace detail {

// One record's (or layer record's) stored values, read and written through PayloadHeader's
// offsets in the file's precision and exposure.
struct RecordCodec {
    const PayloadHeader& ph;
    float inv_exposure;
    std::uint64_t* saturated;
    std::uint32_t size() const { return ph.precision == 0 ? 4u : 2u; }
    float get(const unsigned char* r, std::uint32_t at) const {
        if (ph.precision == 0) {
            float x;
            std::memcpy(&x, r + at, 4);
            return x;
        }
        std::uint16_t h;
        std::memcpy(&h, r + at, 2);
        return half_bits_to_float(h) * inv_exposure;
    }
    // Writes x; returns the value a reader gets back.
    float put(unsigned char* r, std::uint32_t at, float x) const {
        if (ph.precision == 0) {
            std::memcpy(r + at, &x, 4);
            return x;
        }
        const float scaled = x * ph.exposure;
        if (std::fabs(scaled) > 65504.0f) ++*saturated;
        const std::uint16_t h = float_to_half_saturate(scaled);
        std::memcpy(r + at, &h, 2);
        return half_bits_to_float(h) * inv_exposure;
    }
};

// A record's light as relighting sees it: the T-vector, the zonal scalar, and the SH L2 RGB its
// channels give (`sh_bands`: 3 from the sh2 scalars or the tl2 bytes, 2 from SH L1, 0 from the
// T-vector alone).
struct RecordLight {
    TVectord t;
    double zonal = 0;
    SHL2RGB<double> sh{};
    int sh_bands = 0;
};

inline RecordLight read_light(const RecordCodec& io, const unsigned char* r) {
    const PayloadHeader& ph = io.ph;
    RecordLight l;
    const std::uint32_t s = io.size();
    float t6[6];
    for (int k = 0; k < 6; ++k)
        t6[k] = io.get(r, 4 + std::uint32_t(k) * s);
    const TVectorf tf{{t6[0], t6[1], t6[2]}, t6[3], t6[4], t6[5]};
    l.t = tf.cast<double>();
    if (ph.channels & kZonal) l.zonal = double(io.get(r, ph.zonal_offset));
    float ycc[3][9];
    if (ph.channels & (kSH2 | kTl2)) {
        if (ph.channels & kSH2) {
            float q[kSH2Scalars];
            for (std::uint32_t k = 0; k < kSH2Scalars; ++k)
                q[k] = io.get(r, ph.sh2_offset + k * s);
            sh2_coefficients(tf, q, ycc);
        } else {
            unsigned char q[kTl2Bytes];
            std::memcpy(q, r + ph.tl2_offset, kTl2Bytes);
            decode_tl2(tf, q, ycc);
        }
        for (int k = 0; k < 9; ++k)
            l.sh.c[k] = Vec3d(ycocg_to_rgb(BasicYCoCg<float>{ycc[0][k], ycc[1][k], ycc[2][k]}));
        l.sh_bands = 3;
    }
    if (ph.channels & kSH1) { // bands 0 and 1 exactly, where SH L1 is stored
        for (int c = 0; c < 4; ++c)
            for (int ch = 0; ch < 3; ++ch)
                l.sh.c[c][ch] = double(io.get(r, ph.sh1_offset + std::uint32_t(3 * c + ch) * s));
        if (l.sh_bands == 0) l.sh_bands = 2;
    }
    return l;
}

// Writes every stored channel of `l` into r.
inline void write_light(const RecordCodec& io, unsigned char* r, const RecordLight& l) {
    const PayloadHeader& ph = io.ph;
    const std::uint32_t s = io.size();
    const double t6[6] = {l.t.v.x, l.t.v.y, l.t.v.z, l.t.Y, l.t.Co, l.t.Cg};
    float stored[6];
    for (int k = 0; k < 6; ++k)
        stored[k] = io.put(r, 4 + std::uint32_t(k) * s, float(t6[k]));
    if (ph.channels & kZonal) io.put(r, ph.zonal_offset, float(l.zonal));
    if (ph.channels & kSH1)
        for (int c = 0; c < 4; ++c)
            for (int ch = 0; ch < 3; ++ch)
                io.put(r, ph.sh1_offset + std::uint32_t(3 * c + ch) * s, float(l.sh.c[c][ch]));
    const SHL2RGB<float> shf = l.sh.cast<float>();
    if (ph.channels & kSH2) {
        float ycc[3][9], q[kSH2Scalars];
        sh2_to_ycocg(shf, ycc);
        sh2_scalars(ycc, q);
        for (std::uint32_t k = 0; k < kSH2Scalars; ++k)
            io.put(r, ph.sh2_offset + k * s, q[k]);
    }
    if (ph.channels & kTl2) // against the T-vector as a reader gets it back, as the export encodes
        encode_tl2(TVectorf{{stored[0], stored[1], stored[2]}, stored[3], stored[4], stored[5]}, shf, r + ph.tl2_offset);
}

// A record's scalars (T-vector, zonal, SH L1, sh2) from `from`'s exposure to `to`'s; the tl2 bytes
// are ratios and stay.
inline void rescale_scalars(const RecordCodec& from, const RecordCodec& to, const unsigned char* r, unsigned char* out) {
    const PayloadHeader& ph = from.ph;
    const std::uint32_t s = from.size();
    auto each = [&](std::uint32_t at) { to.put(out, at, from.get(r, at)); };
    for (std::uint32_t k = 0; k < 6; ++k)
        each(4 + k * s);
    if (ph.channels & kZonal) each(ph.zonal_offset);
    if (ph.channels & kSH1)
        for (std::uint32_t k = 0; k < 12; ++k)
            each(ph.sh1_offset + k * s);
    if (ph.channels & kSH2)
        for (std::uint32_t k = 0; k < kSH2Scalars; ++k)
            each(ph.sh2_offset + k * s);
}

// The sky the record sees directly: the sum of its open cells' (cells: kSkyCellCount x 27).
inline SHL2RGB<double> seen_sky(const Volume& v, std::uint32_t index, const float* cells) {
    SHL2RGB<double> out{};
    for (int c = 0; c < kSkyCellCount; ++c)
        if (v.sky_open(index, c))
            for (int k = 0; k < 9; ++k)
                for (int ch = 0; ch < 3; ++ch)
                    out.c[k][ch] += double(cells[std::size_t(c) * 27 + std::size_t(k) * 3 + std::size_t(ch)]);
    return out;
}

// The zonal scalar of an SH L2 radiance (core/sh.hpp's ZH3 fit, as the bake computes a probe's).
inline double zonal_of_sh(const SHL2RGB<double>& s) {
    return double(tvector_zonal_from_zh3(zh3_from_l2(s).zonal));
}

// `l` with its sky part swapped and its bounced part scaled by r (relight_sky's rule).
inline RecordLight relit(const RecordLight& l, const SHL2RGB<double>& seen_old, const SHL2RGB<double>& seen_new, const Vec3d& r) {
    const double luma_r = 0.25 * r.x + 0.5 * r.y + 0.25 * r.z;
    auto scale_t = [&r, luma_r](const TVectord& t) { // Y, Co, Cg per channel; v by the luma's ratio (layers.cpp's)
        const Vec3d rgb = ycocg_to_rgb(BasicYCoCg<double>{t.Y, t.Co, t.Cg});
        const BasicYCoCg<double> ycc = rgb_to_ycocg(Vec3d{rgb.x * r.x, rgb.y * r.y, rgb.z * r.z});
        return TVectord{t.v * luma_r, ycc.Y, ycc.Co, ycc.Cg};
    };
    RecordLight out = l;
    TVectord rest = l.t;
    accumulate(rest, tvector_of_sh(seen_old), -1.0);
    out.t = scale_t(rest);
    accumulate(out.t, tvector_of_sh(seen_new), 1.0);
    for (int c = 0; c < 9; ++c) {
        const Vec3d rest_c = l.sh.c[c] - seen_old.c[c];
        out.sh.c[c] = seen_new.c[c] + Vec3d{rest_c.x * r.x, rest_c.y * r.y, rest_c.z * r.z};
    }
    // The zonal scalar is not linear in the light: it moves by its SH L2's change (the stored value
    // kept where nothing changes), or without SH L2 with the luma.
    if (l.sh_bands == 3)
        out.zonal = l.zonal + zonal_of_sh(out.sh) - zonal_of_sh(l.sh);
    else
        out.zonal = l.t.Y != 0 ? l.zonal * (out.t.Y / l.t.Y) : l.zonal * luma_r;
    return out;
}

} // namespace detail

inline SkyRelight relight_sky(const void* file, std::size_t size, const SkyProjection& sky, std::vector<unsigned char>& out,
                              SkyRelightStats& stats) {
    out.clear();
    stats = SkyRelightStats{};
    for (int c = 0; c < kSkyCellCount; ++c)
        for (int k = 0; k < 9; ++k)
            for (int ch = 0; ch < 3; ++ch)
                if (!std::isfinite(sky.cells[c][k][ch])) return SkyRelight::bad_sky;
    AlignedBytes copy(file, size);
    Volume v;
    if (!file || v.load(copy.data(), copy.size()) != Status::ok) return SkyRelight::bad_file;
    if (!v.has_sky()) return SkyRelight::no_sky;
    const PayloadHeader& ph = *v.payload();
    const std::uint32_t n = ph.probe_count;
    const int g = v.sky_layer();
    std::vector<float> old_cells(std::size_t(kSkyCellCount) * 27);
    for (int c = 0; c < kSkyCellCount; ++c)
        v.sky_cell(c, reinterpret_cast<float(*)[3]>(old_cells.data() + std::size_t(c) * 27));
    const float* new_cells = &sky.cells[0][0][0];

    // Each record's level and grid coordinates, from the level grids' leaves.
    struct Where {
        std::int32_t level = -1;
        nanovdb::Coord ijk;
    };
    std::vector<Where> where(n);
    for (int l = 0; l < v.levels(); ++l) {
        const auto& tree = v.level_grid(l)->tree();
        const auto* leaf = tree.getFirstLeaf();
        for (std::uint32_t f = 0; f < tree.nodeCount(0); ++f)
            for (std::uint32_t o = 0; o < 512; ++o) {
                const std::uint32_t value = leaf[f].getValue(o);
                if (value == 0 || value == kPlacedInvalid || value - 1 >= n) continue;
                where[value - 1] = Where{l, leaf[f].offsetToGlobalCoord(o)};
            }
    }
    auto valid = [&](std::uint32_t i) {
        std::uint32_t flags;
        std::memcpy(&flags, v.record_bytes(i), 4);
        return (flags & 1u) != 0 && where[i].level >= 0;
    };
    // The skies each record sees directly: band 0 (for the neighbourhood sums), old and new.
    std::vector<Vec3d> seen0_old(n), seen0_new(n);
    for (std::uint32_t i = 0; i < n; ++i)
        if (valid(i))
            for (int c = 0; c < kSkyCellCount; ++c)
                if (v.sky_open(i, c))
                    for (int ch = 0; ch < 3; ++ch)
                        seen0_old[i][ch] += double(old_cells[std::size_t(c) * 27 + std::size_t(ch)]),
                            seen0_new[i][ch] += double(sky.cells[c][0][ch]);
    Vec3d old_whole{}, new_whole{};
    for (int c = 0; c < kSkyCellCount; ++c)
        for (int ch = 0; ch < 3; ++ch)
            old_whole[ch] += double(old_cells[std::size_t(c) * 27 + std::size_t(ch)]), new_whole[ch] += double(sky.cells[c][0][ch]);
    Vec3d whole;
    for (int ch = 0; ch < 3; ++ch)
        whole[ch] = old_whole[ch] > 0 ? new_whole[ch] / old_whole[ch] : 1.0;

    constexpr int kNear = 2;             // layers.cpp's relight_sky: the probes within two spacings
    constexpr double kWholeShare = 0.01; // and a hundredth of the whole sky
    std::vector<unsigned char> bytes(static_cast<const unsigned char*>(file), static_cast<const unsigned char*>(file) + size);
    const unsigned char* loaded = static_cast<const unsigned char*>(copy.data());
    auto writable = [&](const unsigned char* p) { return bytes.data() + (p - loaded); }; // the same byte in `bytes`
    const float old_exposure = ph.exposure;
    const detail::RecordCodec in{ph, 1.0f / old_exposure, &stats.saturated};
    // Record i relit: its environment layer before and after, and the record after.
    auto relight_record = [&](std::uint32_t i, detail::RecordLight& before, detail::RecordLight& after, detail::RecordLight& total) {
        const Where& w = where[i];
        auto acc = v.level_grid(w.level)->getAccessor();
        Vec3d near_old{}, near_new{};
        for (int dz = -kNear; dz <= kNear; ++dz)
            for (int dy = -kNear; dy <= kNear; ++dy)
                for (int dx = -kNear; dx <= kNear; ++dx) {
                    const std::uint32_t value = acc.getValue(w.ijk + nanovdb::Coord(dx, dy, dz));
                    if (value == 0 || value == kPlacedInvalid || value - 1 >= n || !valid(value - 1)) continue;
                    near_old += seen0_old[value - 1], near_new += seen0_new[value - 1];
                }
        Vec3d r;
        for (int ch = 0; ch < 3; ++ch) {
            const double o = near_old[ch] + kWholeShare * old_whole[ch], m = near_new[ch] + kWholeShare * new_whole[ch];
            r[ch] = o > 0 ? m / o : whole[ch];
        }
        const SHL2RGB<double> seen_old = detail::seen_sky(v, i, old_cells.data()), seen_new = detail::seen_sky(v, i, new_cells);
        before = detail::read_light(in, v.layer_record_bytes(i, g));
        after = detail::relit(before, seen_old, seen_new, r);
        // The record changes by the layer's change.
        const detail::RecordLight stored = detail::read_light(in, v.record_bytes(i));
        total = stored;
        accumulate(total.t, before.t, -1.0);
        accumulate(total.t, after.t, 1.0);
        for (int c = 0; c < 9; ++c)
            total.sh.c[c] = total.sh.c[c] - before.sh.c[c] + after.sh.c[c];
        if (total.sh_bands == 3)
            total.zonal += detail::zonal_of_sh(total.sh) - detail::zonal_of_sh(stored.sh);
        else if (stored.t.Y != 0)
            total.zonal *= total.t.Y / stored.t.Y;
    };
    // Half files: the exposure the export would choose for the relit values (from the largest
    // scalar of every record and layer), so that a brighter sky does not saturate. This pass
    // relights every record once to find it and the writing pass relights it again: keeping the
    // results between the passes would cost about 600 bytes a probe, more than the file itself.
    float exposure = old_exposure;
    if (ph.precision != 0) {
        float top = 0;
        auto consider = [&](const detail::RecordLight& l) { // the scalars write_light stores
            const double t6[6] = {l.t.v.x, l.t.v.y, l.t.v.z, l.t.Y, l.t.Co, l.t.Cg};
            for (double x : t6)
                top = std::fmax(top, float(std::fabs(x)));
            if (ph.channels & kZonal) top = std::fmax(top, float(std::fabs(l.zonal)));
            if (ph.channels & kSH1)
                for (int c = 0; c < 4; ++c)
                    for (int ch = 0; ch < 3; ++ch)
                        top = std::fmax(top, float(std::fabs(l.sh.c[c][ch])));
            if (ph.channels & kSH2) {
                float ycc[3][9], q[kSH2Scalars];
                sh2_to_ycocg(l.sh.cast<float>(), ycc);
                sh2_scalars(ycc, q);
                for (float x : q)
                    top = std::fmax(top, std::fabs(x));
            }
        };
        for (std::uint32_t i = 0; i < n; ++i) {
            if (valid(i)) {
                detail::RecordLight before, after, total;
                relight_record(i, before, after, total);
                consider(after), consider(total);
            } else {
                consider(detail::read_light(in, v.record_bytes(i)));
            }
            for (int other = 0; other < v.layer_count(); ++other)
                if (other != g || !valid(i)) consider(detail::read_light(in, v.layer_record_bytes(i, other)));
        }
        exposure = choose_half_exposure(top);
    }
    PayloadHeader out_ph = ph;
    out_ph.exposure = exposure;
    const detail::RecordCodec io{out_ph, 1.0f / exposure, &stats.saturated};
    if (exposure != old_exposure) { // every stored scalar at the new exposure (a power of two: exact but below half's normals)
        std::memcpy(writable(reinterpret_cast<const unsigned char*>(&ph)), &out_ph, sizeof out_ph);
        for (std::uint32_t i = 0; i < n; ++i) {
            detail::rescale_scalars(in, io, v.record_bytes(i), writable(v.record_bytes(i)));
            for (int other = 0; other < v.layer_count(); ++other)
                detail::rescale_scalars(in, io, v.layer_record_bytes(i, other), writable(v.layer_record_bytes(i, other)));
        }
    }
    for (std::uint32_t i = 0; i < n; ++i) {
        if (!valid(i)) continue;
        detail::RecordLight before, after, total;
        relight_record(i, before, after, total);
        detail::write_light(io, writable(v.layer_record_bytes(i, g)), after);
        detail::write_light(io, writable(v.record_bytes(i)), total);
        ++stats.probes;
    }
    // The new sky in the table; grid 0 without NanoVDB's checksum; the file's checksum.
    unsigned char* table = writable(v.sky_table_bytes());
    std::memcpy(table + offsetof(SkyTable, cells), &sky.cells[0][0][0], sizeof sky.cells);
    FileHeader fh;
    std::memcpy(&fh, bytes.data(), sizeof fh);
    const std::uint64_t none = ~std::uint64_t(0);
    std::memcpy(bytes.data() + fh.grid_offset + offsetof(nanovdb::GridData, mChecksum), &none, sizeof none);
    fh.checksum = fnv1a64(bytes.data() + fh.grid_offset, std::size_t(fh.grid_size));
    std::memcpy(bytes.data(), &fh, sizeof fh);
    out.swap(bytes);
    return SkyRelight::ok;
}

} // namespace rt
} // namespace tprobe
