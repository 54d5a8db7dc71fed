// tprobe: environment radiance and its importance sampling.
// Lat-long convention (y up): u = 0.5 + (atan2(x, -z) - rotation)/2pi, v = acos(y)/pi, v = 0 at the
// zenith. Maps are piecewise constant per pixel (so a map's exact integral is a pixel sum).
#pragma once

#include "tprobe/core/vec3.hpp"
#include "tprobe/scene.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace tprobe {

class EnvironmentLight {
  public:
    explicit EnvironmentLight(const Environment& env);

    Vec3f eval(const Vec3f& dir) const; // radiance arriving from direction dir
    // eval() and pdf() at once (one lookup): what a path that escapes needs for MIS.
    Vec3f eval(const Vec3f& dir, float& pdf) const;
    bool black() const { return kind_ == Environment::Kind::none; }
    // Maps and the sky have a table to sample from; a constant environment is sampled uniformly.
    bool importance_sampled() const { return kind_ == Environment::Kind::map || kind_ == Environment::Kind::sky; }
    // Samples a direction with probability density pdf (solid angle) and returns the radiance Le
    // arriving from it (= eval(direction)); pdf = 0 means no sample. Maps and the tabulated sky
    // pick a pixel from alias tables (Walker 1977, Vose 1991) in proportion to max channel x
    // solid angle, then a point uniform in solid angle inside it (uniform in cos theta and phi), so
    // the density is constant per pixel: pdf = max channel / sum(max channel x solid angle). A
    // sample touches two alias entries and one texel (radiance and density together) and needs no
    // trigonometry beyond a square root: these lookups are the baker's hottest loads. u1 picks the
    // tile, u4 the pixel in it, u2 and u3 the point in the pixel.
    Vec3f sample(float u1, float u2, float u3, float u4, float& pdf, Vec3f& Le) const;

    // eval(d, pdf) in two steps for a map, so the texel's cache miss overlaps other work:
    // locate() finds d's pixel and prefetches its texel, texel() reads it.
    bool is_map() const { return kind_ == Environment::Kind::map; }
    std::uint32_t locate(const Vec3f& d) const;
    Vec3f texel(std::uint32_t pixel, float& pdf) const {
        const Vec3f& L = texel_[pixel];
        pdf = density(L);
        return L;
    }

    // The same sample in three steps, so its two dependent cache misses (the pixel's alias entry,
    // then its texel: in a 1k map they are most of a sample's cost) overlap with other work such
    // as a ray query: pick() chooses the tile (that table is small and stays in cache) and
    // prefetches the pixel's alias entry, resolve() reads it and prefetches the texel, sample()
    // finishes. pick -> resolve -> sample gives bit-identical results to sample(u1, u2, u3, u4, ...).
    struct Pick {
        float u1 = 0, u2 = 0, u3 = 0, u4 = 0;
        std::uint32_t slot = 0;                        // entry of pixel_alias_
        std::uint32_t entry = 0;                       // the same, counted within its tile
        float frac = 0;                                // its keep-or-alias variate
        std::uint32_t tile_origin = 0, tile_width = 1; // the tile's first pixel and its width
        std::uint32_t pixel = 0;                       // set by resolve()
    };
    // Fills p in place: a Pick returned by value was built in a temporary and copied, and the
    // copy's wide loads of narrow stores stalled store-to-load forwarding in the hot loop.
    void pick(float u1, float u2, float u3, float u4, Pick& p) const;
    // The table lookups of a pick whose random numbers p.u1..u4 were drawn earlier.
    void pick(Pick& p) const { pick(p.u1, p.u2, p.u3, p.u4, p); }
    void resolve(Pick& p) const;
    Vec3f sample(const Pick& p, float& pdf, Vec3f& Le) const;
    // sample() for many resolved picks at once: a map's table reads one at a time, the direction's
    // arithmetic in SIMD lanes (each sample with sample()'s bits); other kinds one by one. Fill
    // `picks`, then call sample_many.
    struct SampleBatch {
        std::vector<const Pick*> picks;                 // in
        std::vector<float> wx, wy, wz, pdf, Lx, Ly, Lz; // out
        std::vector<float> z0, z1, u2, u3, c0, s0;      // a map's rows and columns, gathered
        void resize(std::size_t n);
    };
    void sample_many(SampleBatch& b) const;
    float pdf(const Vec3f& dir) const;

    // Direction <-> lat-long coordinates, shared with compare-env's pixel integration.
    static void dir_to_uv(const Vec3f& d, float rotation, float& u, float& v);
    static Vec3f uv_to_dir(float u, float v, float rotation);

  private:
    Vec3f sky(const Vec3f& d) const;
    Environment::Kind kind_;
    Environment env_;
    size_t pixel_of(const Vec3f& d) const;
    struct AliasEntry;
    static void build_alias(std::vector<double>& w, AliasEntry* out);
    int w_ = 0, h_ = 0; // sampling table size (the map's, or a tabulated sky's)
    struct AliasEntry {
        float prob; // probability of keeping this entry's own item (else take `alias`)
        std::uint32_t alias;
    };
    // The solid-angle density of sample() in a pixel of table radiance L: max channel / total.
    float density(const Vec3f& L) const {
        const float m = std::max(L.x, std::max(L.y, L.z));
        return m > 0 ? float(double(m) * inv_total_) : 0.0f;
    }
    double inv_total_ = 0;
    // Two-level alias table: a tile of kTile x kTile pixels by tile_alias_, then a pixel of that
    // tile by its own table in pixel_alias_ (entries tile_first_[t] .. tile_first_[t+1]). A sample's
    // probability is the same as one table over all pixels, but the lookups concentrate in the
    // bright tiles, whose tables stay in cache; one table of 8+ MiB touched uniformly at random
    // would miss on nearly every sample.
    static constexpr int kTile = 16;
    int tiles_x_ = 0;
    std::vector<AliasEntry> tile_alias_;
    std::vector<std::uint32_t> tile_first_;
    // What pick() needs of a tile in one load: its first entry and entry count in pixel_alias_, its
    // first pixel and its width (edge tiles are narrower). Saves pick() an integer division.
    struct TileInfo {
        std::uint32_t first, count, origin, width;
    };
    std::vector<TileInfo> tile_info_;
    std::vector<AliasEntry> pixel_alias_;
    // Table radiance per pixel (scale applied), w*h row-major from the zenith: the map's pixels, or
    // the sky at pixel centres (its weights only: eval() of the sky is analytic). 12 bytes a pixel,
    // the density is derived from it, so the tables of a 1k map stay near the cache's size.
    std::vector<Vec3f> texel_;
    std::vector<float> row_cos_;           // h+1: cos(theta) at the row edges
    std::vector<float> col_cos_, col_sin_; // w: cos, sin of phi at each column's start edge
    float dphi_ = 0;                       // 2 pi / w
};

namespace detail {
inline void prefetch(const void* p) {
#if defined(__GNUC__) || defined(__clang__)
    __builtin_prefetch(p);
#else
    (void)p;
#endif
}
} // namespace detail

// a if take else b, by a mask rather than a branch: an alias table's keep-or-alias test is a coin
// flip per sample, which a branch mispredicts about half the time.
inline std::uint32_t select_index(bool take, std::uint32_t a, std::uint32_t b) {
    const std::uint32_t mask = 0u - std::uint32_t(take);
    return (a & mask) | (b & ~mask);
}

// pick() and resolve() are inline: a Pick returned through memory from an out-of-line call is
// written field by field and read back whole, which stalls store-to-load forwarding.
inline void EnvironmentLight::pick(float u1, float u2, float u3, float u4, Pick& p) const {
    p.u1 = u1, p.u2 = u2, p.u3 = u3, p.u4 = u4;
    if (!importance_sampled()) return;
    // The tile table is small and stays in cache: choose the tile now, prefetch the pixel entry.
    const size_t nt = tile_alias_.size();
    const float scaled = u1 * float(nt);
    const size_t s = std::min(size_t(scaled), nt - 1);
    const AliasEntry& te = tile_alias_[s];
    const std::uint32_t tile = select_index(scaled - float(s) >= te.prob, te.alias, std::uint32_t(s));
    const TileInfo& ti = tile_info_[tile];
    const float local = u4 * float(ti.count);
    p.entry = std::min(std::uint32_t(local), ti.count - 1);
    p.slot = ti.first + p.entry;
    p.frac = local - float(p.entry);
    detail::prefetch(&pixel_alias_[p.slot]);
    p.tile_width = ti.width;
    p.tile_origin = ti.origin;
}

inline void EnvironmentLight::resolve(Pick& p) const {
    if (!importance_sampled()) return;
    const AliasEntry& e = pixel_alias_[p.slot];
    // Entry j of a tile's table stands for the tile's pixel j in row-major order.
    const std::uint32_t j = select_index(p.frac >= e.prob, e.alias, p.entry);
    p.pixel = p.tile_origin + j / p.tile_width * std::uint32_t(w_) + j % p.tile_width;
    detail::prefetch(&texel_[p.pixel]);
}

} // namespace tprobe
