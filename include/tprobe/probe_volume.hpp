// tprobe: a baked probe volume in memory: sparse probes on nested grids (levels). Level 0 has the
// scene's spacing h and sits near surfaces; level L has spacing h r^L (r = level_ratio) and covers
// the probe bounds where the finer levels cannot answer (probe_grid.hpp). Probe (L,i,j,k) sits
// nominally at world (i,j,k) h r^L; each carries its payload from the same rays.
#pragma once

#include "core/sampling.hpp"
#include "core/sh.hpp"
#include "core/tvector.hpp"
#include "core/vec3.hpp"
#include "core/visibility.hpp"
#include "error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace tprobe {

// The 26 neighbour offsets in a fixed order; bit b of ProbeRecord::visibility is set when the
// segment to neighbour b is free of geometry (recorded at bake time, used by the denoiser).
struct NeighbourOffsets {
    int d[26][3];
    NeighbourOffsets() {
        int n = 0;
        for (int z = -1; z <= 1; ++z)
            for (int y = -1; y <= 1; ++y)
                for (int x = -1; x <= 1; ++x)
                    if (x || y || z) d[n][0] = x, d[n][1] = y, d[n][2] = z, ++n;
    }
    static int index_of(int x, int y, int z) {
        const int lin = (z + 1) * 9 + (y + 1) * 3 + (x + 1);
        return lin < 13 ? lin : lin - 1; // the centre (13) is skipped
    }
};

constexpr int kMaxLevels = 8;

// At most this many light groups in a scene (Scene::light_groups), each a layer of a bake that
// records them. A group's name names its layer in files and on command lines (--weights NAME=W):
// 1 to 64 letters, digits, '_' and '-'.
constexpr int kMaxLightGroups = 8;
inline bool valid_light_group_name(const std::string& n) {
    if (n.empty() || n.size() > 64) return false;
    for (char c : n)
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-')) return false;
    return true;
}

// One light group's share of a probe (a layer, BakeOptions::layers): the linear parts of its
// payload, traced from the probe's own paths. A probe's layers sum to its t, sh and delta parts
// within float rounding; relit with weights w_g, sum w_g layer_g is the probe under those
// intensities. Its variance is the layer's own (the group's share of each sample).
struct ProbeLayer {
    TVectorf t{};
    SHL2RGB<float> sh{};
    float var_luma = 0;
    TVectorf delta{}, delta_emitters{};
};

// What a probe sees of the sky, for relighting its environment layer under another sky (layers.hpp's
// relight_sky): one bit per sky cell, set where a ray from the probe through the cell's centre
// escapes the scene. The cells split the sphere into kSkyBands bands of equal height in y (the
// up axis) times kSkySectors sectors of longitude atan2(z, x): equal solid angles, 4 pi /
// kSkyCells each; cell b * kSkySectors + s is band b (from y = 1 down) and sector s (from the +x
// axis, towards +z).
constexpr int kSkyBands = 16, kSkySectors = 32, kSkyCells = kSkyBands * kSkySectors;
struct SkyVisibility {
    std::uint32_t bits[kSkyCells / 32] = {};
    bool open(int cell) const { return (bits[cell >> 5] >> (cell & 31)) & 1u; }
};
// A sky's light cell by cell: each cell's radiance projected onto SH L2 (sh.hpp's basis, RGB),
// integrated over the cell; their sum is the sky's SH L2. kSkyCells entries.
using SkyCells = std::vector<SHL2RGB<float>>;

struct ProbeRecord {
    std::int32_t i = 0, j = 0, k = 0;
    std::uint8_t level = 0;
    Vec3f offset{}; // virtual offset from the nominal position (world units), a multiple of h/4096
    bool valid = false;
    bool relocated = false;
    bool filled = false;  // invalid, payload dilated from valid neighbours by the denoiser
    bool refined = false; // added by lighting-driven refinement (in open air, clear of surfaces)
    float backface = 0;   // fraction of placement rays that hit a back face
    std::uint32_t visibility = 0;
    // Lookups' visibility data (visibility.hpp): the planes of the first surfaces along the
    // neighbour directions from the final position; until the bake traces them, nothing is in the way.
    VisibilityData free = no_occluder();
    // The emitters' direct light, seen in penumbra, stayed in the sampled part of t (not in delta):
    // this probe's sampled part is indirect plus direct light, an unshadowed or fully shadowed
    // probe's indirect alone (the denoiser compares them accordingly). Bit 4 of probe_flags. Here,
    // in the padding after `free`.
    bool emitters_sampled = false;
    TVectorf t{};         // (v, Y, Co, Cg): irradiance-ready means, W m^-2
    SHL2RGB<float> sh{};  // SH L2 RGB radiance coefficients; L1 is its first 4
    Vec3f zh3_zonal{};    // ZH3 zonal coefficient per channel (axis from the luma L1)
    float var_luma = 0;   // measured variance of the mean of Y (Welford), (W m^-2)^2
    float var_t_only = 0; // the T-only estimate (lower bound), divided by n
    // Measured trace variance of the mean of v (Welford over the samples), (W m^-2)^2; negative when
    // not measured (a volume written before it was stored), where the denoiser uses var_t_only.
    float var_v = -1;
    std::uint32_t samples = 0, rejected = 0;
    // The exact part of t: the delta lights (point, spot and directional lights seen through their
    // shadow rays) and, in scenes with at most 64 emissive triangles, their direct light estimated
    // against the exact unoccluded light (exact where the probe sees them unshadowed, zero where it
    // sees none of them). It carries no noise where unshadowed, so the denoiser filters the rest
    // and adds it back (the SH and ZH3 parts rebuilt from it: delta_light_sh, core/sh.hpp). Zero
    // without such lights. Named "delta" in the files (delta_tvec_v, delta_tvec_ycocg).
    TVectorf delta{};
    // The emitters' share of delta (their direct light where the probe sees them unshadowed; the
    // rest of delta is the delta lights'). Named delta_emitters_tvec_v, _ycocg in the files.
    TVectorf delta_emitters{};
    // With layers (ProbeVolume::layer_names): where its layers are in ProbeVolume::layer_pool
    // (slot * layer_names.size()); kNoLayers without. A slot, not the layers themselves, so that
    // records stay trivially copyable (cluster bakes send them as raw bytes).
    std::uint32_t layer_slot = kNoLayers;
    static constexpr std::uint32_t kNoLayers = ~0u;
};

// The offset as stored for lookups: int16 multiples of spacing / 4096 (visibility.hpp). Placement
// rounds offsets to this grid, so the code is exact.
inline void offset_code(const Vec3f& offset, float h, std::int16_t out[3]) {
    const float u = h * kOffsetUnit;
    for (int c = 0; c < 3; ++c) {
        const float q = std::nearbyint(offset[c] / u);
        out[c] = std::int16_t(q > 32767.0f ? 32767.0f : q < -32767.0f ? -32767.0f : q);
    }
}
inline Vec3f snap_offset(const Vec3f& offset, float h) {
    std::int16_t c[3];
    offset_code(offset, h, c);
    const float u = h * kOffsetUnit;
    return {float(c[0]) * u, float(c[1]) * u, float(c[2]) * u};
}

// A probe's random-stream key: a hash of its level and grid coordinate (seeded further by the bake
// seed). Level 0 hashes the coordinate alone.
inline std::uint64_t probe_key(std::int32_t i, std::int32_t j, std::int32_t k, int level = 0) {
    const std::uint64_t key = hash_combine(hash_combine(mix64(std::uint64_t(std::uint32_t(i))), std::uint64_t(std::uint32_t(j))),
                                           std::uint64_t(std::uint32_t(k)));
    return level == 0 ? key : hash_combine(key, 0x6c6576656c000000ull + std::uint64_t(level));
}
inline std::uint64_t probe_key(const ProbeRecord& p) {
    return probe_key(p.i, p.j, p.k, p.level);
}

// Order of probes within a level: by 8^3 leaf block, then by coordinate, matching OpenVDB's leaf
// traversal. Levels follow each other, finest first.
inline bool probe_less(std::int32_t ai, std::int32_t aj, std::int32_t ak, std::int32_t bi, std::int32_t bj, std::int32_t bk) {
    const std::int32_t la[3] = {ai >> 3, aj >> 3, ak >> 3}, lb[3] = {bi >> 3, bj >> 3, bk >> 3};
    for (int c = 0; c < 3; ++c)
        if (la[c] != lb[c]) return la[c] < lb[c];
    if (ai != bi) return ai < bi;
    if (aj != bj) return aj < bj;
    return ak < bk;
}

struct ProbeVolume {
    double spacing = 1.0;                    // level 0's
    int level_ratio = 3;                     // spacing ratio between consecutive levels
    int levels = 1;                          // level count, 1..kMaxLevels
    std::vector<ProbeRecord> probes;         // by level, then probe_less
    std::map<std::string, std::string> meta; // settings, scene hash, counts (written as metadata)
    float exposure = 1.0f;
    // The light groups of the probes' layers, in order; empty without layers. A probe's layers are
    // layer_names.size() consecutive entries of layer_pool from ProbeRecord::layer_slot.
    std::vector<std::string> layer_names;
    std::vector<ProbeLayer> layer_pool;
    const ProbeLayer* layers_of(const ProbeRecord& p) const {
        return p.layer_slot == ProbeRecord::kNoLayers ? nullptr : &layer_pool[std::size_t(p.layer_slot) * layer_names.size()];
    }
    // With layers and an environment: the environment's group (a layer_names entry), the sky the
    // volume was baked under cell by cell, and each layer slot's sky visibility (sky_pool[slot]);
    // sky_group empty without.
    std::string sky_group;
    SkyCells sky_cells;
    std::vector<SkyVisibility> sky_pool;
    const SkyVisibility* sky_of(const ProbeRecord& p) const {
        return p.layer_slot == ProbeRecord::kNoLayers || p.layer_slot >= sky_pool.size() ? nullptr : &sky_pool[p.layer_slot];
    }
    // Gives records [first, first + count) slots of their own at the pool's end.
    void add_layer_slots(ProbeRecord* first, std::size_t count) {
        const std::size_t k = layer_names.size(), slot = k ? layer_pool.size() / k : 0;
        if (!k) return;
        if (slot + count >= ProbeRecord::kNoLayers) throw Error("probe volume: too many probes for their layers");
        layer_pool.resize(layer_pool.size() + count * k);
        for (std::size_t i = 0; i < count; ++i)
            first[i].layer_slot = std::uint32_t(slot + i);
    }

    double spacing_at(int level) const {
        double h = spacing;
        for (int l = 0; l < level; ++l)
            h *= level_ratio;
        return h;
    }
    double spacing_of(const ProbeRecord& p) const { return spacing_at(p.level); }
    Vec3d nominal_position(const ProbeRecord& p) const { return Vec3d{double(p.i), double(p.j), double(p.k)} * spacing_of(p); }
    Vec3d position(const ProbeRecord& p) const { return nominal_position(p) + Vec3d(p.offset); }
    // The final position as every lookup computes it: float, from the stored offset code.
    Vec3f lookup_position(const ProbeRecord& p) const {
        const float hs = level_spacing(float(spacing), level_ratio, p.level);
        std::int16_t off[3];
        offset_code(p.offset, hs, off);
        return probe_position(p.i, p.j, p.k, off, hs);
    }
    // Whether `from` sees `to` (a probe of its level) by the lookups' rule: visibility weight at
    // least 1/2 at to's position, with the default fade band (visibility.hpp).
    bool sees(const ProbeRecord& from, const ProbeRecord& to) const {
        const Vec3f d = (lookup_position(to) - lookup_position(from)) / level_spacing(float(spacing), level_ratio, from.level);
        const LookupOptions lo;
        return visibility_weight(from.free.data(), d.x, d.y, d.z, lo.visibility_start, lo.visibility_end) >= 0.5f;
    }
    // Index of the probe at (i,j,k) of `level`, or -1. Binary search: no per-probe index memory.
    long find(int level, std::int32_t i, std::int32_t j, std::int32_t k) const;
    // [begin, end) of a level's probes (valid after sort()).
    std::size_t level_begin(int level) const { return level_start_[std::size_t(std::min(level, levels))]; }
    std::size_t level_end(int level) const { return level_start_[std::size_t(std::min(level + 1, levels))]; }
    std::size_t level_size(int level) const { return level_end(level) - level_begin(level); }
    // Sorts the probes and indexes the levels; call after changing `probes` or `levels`.
    void sort();

  private:
    std::array<std::size_t, kMaxLevels + 1> level_start_{};
};

// Binary search within the level (probes sorted by level, then probe_less).
inline long ProbeVolume::find(int level, std::int32_t i, std::int32_t j, std::int32_t k) const {
    if (level < 0 || level >= levels) return -1;
    const auto first = probes.begin() + std::ptrdiff_t(level_begin(level)), last = probes.begin() + std::ptrdiff_t(level_end(level));
    auto it = std::lower_bound(first, last, 0, [&](const ProbeRecord& p, int) { return probe_less(p.i, p.j, p.k, i, j, k); });
    if (it == last || it->i != i || it->j != j || it->k != k) return -1;
    return long(it - probes.begin());
}

inline void ProbeVolume::sort() {
    if (levels < 1 || levels > kMaxLevels)
        throw Error("probe volume: " + std::to_string(levels) + " levels (expected 1 to " + std::to_string(kMaxLevels) + ")");
    std::sort(probes.begin(), probes.end(), [](const ProbeRecord& a, const ProbeRecord& b) {
        if (a.level != b.level) return a.level < b.level;
        return probe_less(a.i, a.j, a.k, b.i, b.j, b.k);
    });
    for (const ProbeRecord& p : probes)
        if (p.level >= levels)
            throw Error("probe volume: a probe of level " + std::to_string(p.level) + " in a volume of " + std::to_string(levels) +
                        " levels");
    std::size_t n = 0;
    for (int l = 0; l <= kMaxLevels; ++l) {
        while (n < probes.size() && probes[n].level < l)
            ++n;
        level_start_[std::size_t(l)] = l >= levels ? probes.size() : n;
    }
}

} // namespace tprobe
