// tprobe runtime: sample a baked probe volume from its brick atlas (.tpatlas), the layout engines
// upload as 3D textures. One header; depends only on the C++17 standard library, tprobe's
// header-only math core and the compiler's x86 intrinsics headers (no NanoVDB).
// `tprobe export VOL.vdb -o VOL.nvdb --atlas VOL.tpatlas` writes it beside the .nvdb.
//
//     std::vector<unsigned char> bytes = ...;                // the whole file, any alignment
//     tprobe::rt::Atlas atlas;
//     if (tprobe::rt::AtlasStatus s = atlas.load(bytes.data(), bytes.size()); s != tprobe::rt::AtlasStatus::ok)
//         fail(tprobe::rt::atlas_status_text(s));            // never UB on bad bytes
//     float rgb[3];
//     atlas.sample(pos, normal, rgb);                        // W m^-2, thread-safe
//     tprobe::rt::AtlasSampler s(atlas);                     // one per thread: caches the last cells
//     for (pixel : image) s.sample(pixel.pos, pixel.normal, pixel.rgb);  // coherent lookups
//     atlas.sample_many(positions, normals, count, rgb_out); // batches (through a sampler)
//     atlas.sample_many_filtered(positions, normals, count, rgb_out); // leaky, engine-fast (below)
//
// Contracts
// - load() checks the header (magic, version, sizes, every section inside the file), an FNV-1a
//   checksum of the whole file, and every indirection entry and probe texel's
//   visibility index before any lookup reads them. A truncated, corrupted or newer file gives an
//   AtlasStatus, never undefined behaviour. The caller keeps the bytes alive (any alignment).
//   load() also decodes the shared visibility entries once (128 bytes each, owned by the Atlas):
//   lookups then test 4 probes at a time on ready floats (runtime_common.hpp, VisibilityTest).
// - sample() is const and allocation-free: any number of threads may sample one Atlas. An
//   AtlasSampler is one thread's: it keeps the last cell of each level, so lookups in order (a
//   camera's pixels) skip the indirection and the corner reads. It belongs to the atlas it was made
//   for; reset() it after that atlas loads again.
// - The answer is rt::Volume::sample's on the .nvdb exported with the same options in half
//   precision, bit for bit: the same rule (trilinear over the 8 probes, normal bias, backface
//   weight, the visibility rule and the levels of visibility.hpp, the decodes) through the same
//   functions (runtime_common.hpp, visibility.hpp) on the same half values (tests/test_atlas.cpp).
//   Most of a lookup's time is that rule, not the container's reads (docs/measurements.md, "the
//   brick atlas against the .nvdb", which also times a plain trilinear lookup of the same atlas).
//
// Binary layout, version 4 (little-endian). Sections start at multiples of 64 bytes. Version 3
// files (the same layout without layers), version 2 files without the tl2 channel and version 1
// files (the same layout without it) load as they are; version 2 files with tl2 (one scale for both
// chromas) are refused (older_version).
//   AtlasHeader (512 B): "TPROBEAT", version, header size, file size, FNV-1a 64 of the whole
//   file (this field read as zero), channels (runtime.hpp's PayloadChannels bits), decode, exposure
//   (stored half = value * exposure: divide after reading, as the .nvdb's half mode), level 0's
//   spacing, levels, level ratio, brick size B (probes per brick edge: 2, 4 or 8), valid probes,
//   the atlas extent in bricks, bricks used, visibility entries, the sections' offsets and sizes,
//   per level the lattice origin of its indirection and its extent in bricks, the tl2
//   section's offset and size, the layer section's, and its table's layer count and flags. The atlas has no sh2 channel (the .nvdb's SH L2
//   scalars), so its decode is never sh2; a lookup asking for sh2 decodes the T-vector as hallucinated. A brick holds (B+1)^3 texels: the
//   probes at lattice (origin + B b + t), t in [0, B]^3, so the 8 corners of every cell in it are inside it (the last layer repeats the
//   next brick's first, as trilinear filtering needs). Level L's lattice point (i,j,k) sits at world (i,j,k) spacing_L
//   (level_spacing(spacing, ratio, L), visibility.hpp); its origin is one less than its smallest
//   probe coordinates, so that the cells below the smallest probes have a brick too.
//   The atlas is a 3D texture of (B+1) atlas_bricks texels per axis; the brick at atlas brick
//   coordinates (bx,by,bz) fills its box (B+1)(bx,by,bz) + [0,B]^3. The texel arrays below hold
//   the atlas brick after brick: brick s = (bz ay + by) ax + bx (ax, ay: atlas_bricks) at texels
//   [s (B+1)^3, (s+1) (B+1)^3), x fastest within it. So a lookup's 8 corners lie within one brick's
//   few cache lines, and a GPU fills its 3D texture with one buffer-to-image copy per brick
//   (VkBufferImageCopy: bufferOffset s (B+1)^3 texel bytes, imageOffset (B+1)(bx,by,bz), extent
//   (B+1)^3), or uploads the arrays as they are as a (B+1) x (B+1) x (B+1) brick_count texture
//   where that fits the device's 3D texture limit (brick s then starts at z = (B+1) s).
//   Sections:
//   - indirection: per level (from its indirection_first entry, x fastest over its brick extent)
//     one uint32 per brick position: 0 for no brick (no probe placed in its texels), else
//     0x80000000 | bz << 20 | by << 10 | bx (an R32UI 3D texture per level).
//   - probes: one RGBA32UI texel per atlas texel (brick by brick, as above): x = offset x |
//     offset y << 16, y = offset z | flags << 16, z = visibility entry, w = 0. Offsets are int16
//     (final position minus nominal, in level spacing / 4096); flags bit 0: a probe was placed
//     here (it counts for the level's presence), bit 1: it is valid (has a payload), bits 8-15:
//     its clear_octants(). All zero where no probe was placed.
//   - irradiance: two RGBA16F texel arrays of the atlas, one after the other: (v.x, v.y, v.z, Y)
//     and (Co, Cg, Z, 0), Z the zonal scalar (0 without the zonal channel).
//   - sh1 (with kSH1, else empty): three RGBA16F texel arrays: (c0.rgb, c1.r), (c1.gb, c2.rg),
//     (c2.b, c3.rgb), SH L1 RGB.
//   - visibility: 28-byte entries, the 26 bytes of a probe's visibility data (visibility.hpp) and
//     two zero bytes; probes with equal data share an entry.
//   - tl2 (with kAtlasTl2; its offset and size in AtlasHeader::tl2, after the visibility section):
//     the probe's 22 tl2 bytes (core/tl2.hpp, taken against the T-vector as the irradiance arrays
//     give it back) as two texel arrays, one after the other: RGBA32UI (bytes 0-15) and RG32UI
//     (bytes 16-21 and two zero bytes). A lookup decodes each corner to its 27 coefficients
//     before blending them; integer texels do not filter.
//   - layers (with kAtlasLayers, version 4 on; its offset and size in AtlasHeader::layers, after
//     the tl2 section): the light-group layers (SampleOptions::layer_weights), as the .nvdb's.
//     A LayerTable (runtime_common.hpp; layer_stride: one layer's bytes) padded to 576 bytes, then
//     layer after layer its own texel arrays, each at a multiple of 64 bytes from the layer's start
//     (atlas_layer_arrays): the two irradiance arrays, with kAtlasSH1 the three SH L1 arrays, with
//     kAtlasTl2 the two tl2 arrays (taken against the layer's own T-vector), each as the atlas's
//     array of that name and zero where a texel holds no valid probe. The main arrays hold the sum
//     of the layers' light (and with a subset of the layers, the light of the others too).
#pragma once

#include "runtime_common.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

// sample_many_filtered's 8-lane path: AVX2, FMA and F16C, compiled for those functions alone and
// chosen at load where the CPU has them (GCC and Clang on x86-64; elsewhere, or with
// TPROBE_RT_NO_AVX2 defined, the portable path).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(TPROBE_RT_NO_AVX2)
#include <cpuid.h>
#include <immintrin.h>
#define TPROBE_RT_AVX2 1
#define TPROBE_RT_TARGET_AVX2 __attribute__((target("avx2,fma,f16c")))
// sample_many's 8 lanes of the exact rule: AVX2 and F16C without FMA, so that every product is
// rounded before its sum, as in the scalar rule (and the bits are the same).
#define TPROBE_RT_TARGET_EXACT8 __attribute__((target("avx2,f16c")))
#endif

namespace tprobe {
namespace rt {

constexpr std::uint32_t kAtlasVersion = 4;
// Version 3 is version 4 without layers, versions 1 and 2 without the tl2 channel version 3
// without it: read as they are.
constexpr int kAtlasMaxLevels = 8;
constexpr std::uint32_t kAtlasSectionAlignment = 64;
constexpr std::uint32_t kAtlasVisibilityStride = 28;
constexpr std::uint32_t kAtlasBrickCoordinateLimit = 1024; // 10 bits per atlas brick coordinate
constexpr std::uint64_t kAtlasTexelLimit = 1ull << 30;     // texel ids + 8 stay in uint32
constexpr std::int32_t kAtlasOriginLimit = 1 << 29;        // lattice shifts stay in int32
// Probe texel flags (bits of the probe texel's y word above the offset).
constexpr std::uint32_t kAtlasPlaced = 1u << 16, kAtlasValid = 1u << 17;
// Channel bits, as runtime.hpp's PayloadChannels.
constexpr std::uint32_t kAtlasTVector = 1u, kAtlasSH1 = 2u, kAtlasVisibility = 4u, kAtlasZonal = 8u, kAtlasTl2 = 16u, kAtlasLayers = 64u;
// A tl2 texel: the 22 bytes (core/tl2.hpp) in an RGBA32UI array (bytes 0-15) and an RG32UI one (16-21, 2 zero).
constexpr std::uint32_t kAtlasTl2TexelBytes = 24;
// The layer section's table, padded to the section alignment.
constexpr std::uint32_t kAtlasLayerTableBytes =
    (sizeof(LayerTable) + kAtlasSectionAlignment - 1) / kAtlasSectionAlignment * kAtlasSectionAlignment;

// Where a layer's texel arrays start within its bytes (kAtlasSectionAlignment apart), for an atlas
// of `texels` texels with `channels`: irradiance (16 bytes a texel), SH L1 (24, with kAtlasSH1;
// else at the end) and tl2 (24, with kAtlasTl2; else at the end); and the layer's bytes.
struct AtlasLayerArrays {
    std::uint64_t irradiance = 0, sh1 = 0, tl2 = 0, stride = 0;
};
inline AtlasLayerArrays atlas_layer_arrays(std::uint64_t texels, std::uint32_t channels) {
    auto align = [](std::uint64_t n) { return (n + kAtlasSectionAlignment - 1) / kAtlasSectionAlignment * kAtlasSectionAlignment; };
    AtlasLayerArrays a;
    a.sh1 = align(16 * texels);
    a.tl2 = align(a.sh1 + ((channels & kAtlasSH1) ? 24 * texels : 0));
    a.stride = align(a.tl2 + ((channels & kAtlasTl2) ? std::uint64_t(kAtlasTl2TexelBytes) * texels : 0));
    return a;
}

enum class AtlasStatus {
    ok,
    too_small,     // shorter than a header
    bad_magic,     // not a tprobe brick atlas
    newer_version, // written by a newer tprobe
    older_version, // an older layout this runtime cannot read: export it again
    bad_header,    // inconsistent sizes, counts or options
    truncated,     // the header promises more bytes than there are
    checksum,      // the bytes after the header were altered
    bad_section,   // a section outside the file or of the wrong size
    bad_content,   // an indirection entry or visibility index out of range
};
constexpr int kAtlasStatusCount = 10;

inline const char* atlas_status_text(AtlasStatus s) {
    switch (s) {
    case AtlasStatus::ok:
        return "ok";
    case AtlasStatus::too_small:
        return "file too small for a tprobe atlas header";
    case AtlasStatus::bad_magic:
        return "not a tprobe brick atlas (bad magic)";
    case AtlasStatus::newer_version:
        return "atlas written by a newer tprobe (unsupported format version)";
    case AtlasStatus::older_version:
        return "atlas in an older layout this runtime cannot read: export it again from its .vdb";
    case AtlasStatus::bad_header:
        return "inconsistent atlas header";
    case AtlasStatus::truncated:
        return "file is truncated";
    case AtlasStatus::checksum:
        return "checksum mismatch: the file is corrupted";
    case AtlasStatus::bad_section:
        return "atlas section outside the file or of the wrong size";
    case AtlasStatus::bad_content:
        return "corrupted atlas (indirection entry or visibility index out of range)";
    }
    return "unknown";
}

struct AtlasSection {
    std::uint64_t offset; // from the start of the file, a multiple of kAtlasSectionAlignment
    std::uint64_t size;   // bytes
};
enum AtlasSectionId { kIndirection, kProbes, kIrradiance, kSH1Textures, kVisibilityTable, kAtlasSectionCount };

struct AtlasLevel {
    std::int32_t origin[3];          // lattice coordinates of brick (0,0,0)'s texel (0,0,0)
    std::uint32_t bricks[3];         // the indirection's extent in bricks
    std::uint32_t indirection_first; // its first entry in the indirection section
    std::uint32_t reserved;
};
static_assert(sizeof(AtlasLevel) == 32, "AtlasLevel layout");

struct AtlasHeader {
    char magic[8];             // "TPROBEAT"
    std::uint32_t version;     // kAtlasVersion
    std::uint32_t header_size; // 512
    std::uint64_t file_size;
    std::uint64_t checksum;         // FNV-1a 64 of the file, this field read as zero
    std::uint32_t channels;         // kAtlasTVector | kAtlasVisibility, optionally kAtlasZonal, kAtlasSH1, kAtlasTl2
    std::uint32_t decode;           // tprobe::Decode of the volume
    float exposure;                 // stored = value * exposure
    float spacing;                  // level 0's
    std::uint32_t levels;           // 1..kAtlasMaxLevels
    std::uint32_t level_ratio;      // 2..4
    std::uint32_t brick_size;       // B: 2, 4 or 8
    std::uint32_t probe_count;      // valid probes, all levels
    std::uint32_t atlas_bricks[3];  // the atlas extent in bricks, each 1..kAtlasBrickCoordinateLimit
    std::uint32_t brick_count;      // bricks in use
    std::uint32_t visibility_count; // visibility entries
    std::uint32_t reserved0;
    AtlasSection sections[kAtlasSectionCount];
    AtlasLevel level[kAtlasMaxLevels]; // zero beyond `levels`
    AtlasSection tl2;                  // the tl2 texel arrays (kAtlasTl2; else zero; version 2 on)
    AtlasSection layers;               // the light-group layers (kAtlasLayers; else zero; version 4 on)
    std::uint32_t layer_count;         // the layer table's layer_count and flags, for shaders (else zero)
    std::uint32_t layer_flags;
    std::uint32_t reserved[12];
};
static_assert(sizeof(AtlasHeader) == 512, "AtlasHeader layout");

// Which code sample_many_filtered runs: the best the CPU has (8 lanes of AVX2 with F16C and FMA
// where there), or the portable loop over sample_filtered (the reference the fast path is tested on).
enum class AtlasPath { best, portable };
constexpr int kAtlasPathCount = 2;

class Atlas;
namespace detail {
struct FilteredBatch;
struct FilteredCursor;
} // namespace detail

// One level's cell of a lookup, as read from the atlas: the texels of its 8 corners, which of them
// hold placed and valid probes, and their views for the visibility rule.
struct AtlasCell {
    std::int32_t base[3] = {0, 0, 0};
    bool known = false;  // the fields below describe `base` (a sampler's cache)
    bool empty = true;   // no brick: the level has no placed corner here
    unsigned placed = 0; // bit c: corner c holds a placed probe
    unsigned valid = 0;  // bit c: corner c holds a valid one
    std::uint32_t texel[8] = {};
    ProbeView views[8];                               // id: the corner (0..7)
    const detail::DecodedVisibility* decoded[8] = {}; // views[c]'s visibility entry, decoded
    // sample_many's lanes: the corners' (v.xyz, Y, Co, Cg, Z, 0) as floats, converted once per
    // cell (payload_known) and blended from there.
    bool payload_known = false;
    alignas(32) float payload[8][8] = {};
};

class Atlas {
  public:
    AtlasStatus load(const void* data, std::size_t size);
    bool loaded() const { return loaded_; }
    const AtlasHeader* header() const { return loaded_ ? &h_ : nullptr; }
    int levels() const { return levels_; }
    float level_spacing(int level) const { return level >= 0 && level < levels_ ? spacing_[level] : 0.0f; }
    int brick_size() const { return loaded_ ? int(h_.brick_size) : 0; }
    std::uint32_t probe_count() const { return loaded_ ? h_.probe_count : 0; }
    bool has_sh1() const { return loaded_ && (h_.channels & kAtlasSH1); }
    bool has_zonal() const { return loaded_ && (h_.channels & kAtlasZonal); }
    bool has_tl2() const { return loaded_ && (h_.channels & kAtlasTl2); }
    // Light-group layers (SampleOptions::layer_weights), as rt::Volume's: how many (0 without
    // them), layer g's name ("" out of range), and whether they hold all of the stored light.
    // Every lookup takes the weights: sample() and sample_many() with sample()'s rule on the
    // layers blended before the decode, rt::Volume::sample's bits on the half .nvdb exported with
    // the same layers; the filtered lookups blend each corner's layers, then filter.
    int layer_count() const { return loaded_ ? int(layers_.layer_count) : 0; }
    const char* layer_name(int g) const { return g >= 0 && g < layer_count() ? layer_names_[g] : ""; }
    bool layers_complete() const { return layer_count() > 0 && (layers_.flags & kLayersComplete) != 0; }

    // RGB irradiance (W m^-2) at world position p for normal n, as rt::Volume::sample. Returns false
    // (and black) where no valid probe surrounds the point, and for a non-finite point or a zero or
    // non-finite normal.
    bool sample(const float p[3], const float n[3], float rgb[3], const SampleOptions& o = SampleOptions{}) const;
    // sample() for `count` points (xyz triples in, rgb triples out) through one AtlasSampler, so
    // points in order (a camera's pixels) share their cells; returns how many had an answer.
    // The points that level 0's cell answers alone go 8 at a time through AVX2 lanes (where the CPU
    // has AVX2 and F16C and SH L1 is not asked for) or else 4 at a time through SSE2 lanes (which
    // AtlasPath::portable forces), the others through the sampler; every path gives sample()'s bits.
    std::size_t sample_many(const float* positions, const float* normals, std::size_t count, float* rgb,
                            const SampleOptions& o = SampleOptions{}, AtlasPath path = AtlasPath::best) const;
    // rt::Volume::sample_specular on the atlas: the glossy lobe's outgoing radiance from the same
    // blend (the atlas stores no sh2 scalars: its best is tl2, then tz, then hallucinated).
    bool sample_specular(const float p[3], const float n[3], const float view[3], float roughness, const float f0[3], float rgb[3],
                         const SampleOptions& o = SampleOptions{}) const;

    // The hardware-filtered lookup of runtime_atlas.glsl (tprobe_atlas_sample_filtered) on the CPU:
    // in the finest level whose indirection has a brick at the point's biased cell, the trilinear
    // blend of that cell's 8 texels (missing or invalid probes are zero texels), decoded. No
    // backface weight, no visibility test, no level hand-over (o.normal_bias, o.decode and
    // o.use_sh1 apply; the rest of o is ignored): light leaks through walls thinner than a spacing
    // and seams show where levels meet. For fog, particles and other lookups where that is
    // acceptable and speed counts. It applies o.normal_bias in full (sample() in proportion to the
    // presence of a surface under the point, which it reads from the visibility data): with no
    // bias, it equals sample() with backface_weight and visibility off where that level holds all
    // 8 corners placed and valid, within float rounding (tests/test_atlas.cpp).
    // Returns false, and black, where no level has a brick at the point.
    bool sample_filtered(const float p[3], const float n[3], float rgb[3], const SampleOptions& o = SampleOptions{}) const;
    // sample_filtered for `count` points (xyz in, rgb out); returns how many had an answer. The
    // best path takes 8 points at a time in AVX2 lanes (half to float by F16C, the trilinear blend
    // as 7 fused lerps on all channels of a texel at once, the tz decode on 8 lanes; other decodes
    // one lane at a time, SH L1 through the portable loop) and keeps the last cell's texels, so
    // points in order (a camera's pixels) skip their reads. It finds the same cells as the portable
    // path and agrees with it within float rounding (the lerps round differently from the weights).
    std::size_t sample_many_filtered(const float* positions, const float* normals, std::size_t count, float* rgb,
                                     const SampleOptions& o = SampleOptions{}, AtlasPath path = AtlasPath::best) const;
    // Whether AtlasPath::best runs the AVX2 lanes on this CPU (sample_many_filtered's and sample_many's).
    bool simd_filtered() const { return loaded_ && simd_; }

  private:
    friend class AtlasSampler;
    bool filtered_cell(const float p[3], const float n[3], float normal_bias, std::uint32_t& t0, float t[3]) const;
#if defined(TPROBE_RT_AVX2)
    TPROBE_RT_TARGET_AVX2 std::size_t filtered_many_avx2(const float* positions, const float* normals, std::size_t count, float* rgb,
                                                         float normal_bias, Decode decode, bool want_zonal) const;
    void filtered_locate8(const float* positions, const float* normals, std::size_t first, int lanes, float normal_bias,
                          detail::FilteredBatch& batch, detail::FilteredCursor& cursor) const;
#endif
    bool sample_cells(const float p[3], const float n[3], float rgb[3], const SampleOptions& o, AtlasCell* cells, bool cached) const;
    float sample_level(int level, const Vec3f& surface, const Vec3f& n, const SampleOptions& o, AtlasCell& cell, bool cached,
                       LookupWeights& lw) const;
    float surface_presence_at(int level, const Vec3f& surface) const; // visibility.hpp's surface_presence
    float presence_of_cell(const AtlasCell& cell, float h, const Vec3f& surface, float tx, float ty, float tz) const;
    float presence_in_cells(const Vec3f& surface, const AtlasCell* cells, int count) const;
    void read_cell(int level, const std::int32_t base[3], AtlasCell& cell) const;
    bool texel_of(int level, std::int64_t i, std::int64_t j, std::int64_t k, std::uint32_t& texel) const;
    void view_of(std::uint32_t texel, std::int32_t i, std::int32_t j, std::int32_t k, float h, std::uint32_t id, ProbeView& v,
                 std::uint32_t& flags) const;
    void read_texel(std::uint32_t texel, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const;
    void read_tl2(std::uint32_t texel, float ycc[3][9]) const; // the texel's 27 coefficients (core/tl2.hpp)
    // read_texel and read_tl2 on the arrays at irr, sh1 and tl2 (the atlas's own or a layer's).
    void read_texel_from(const unsigned char* irr, const unsigned char* sh1, std::uint32_t texel, TVectorf& t, SHL1RGB<float>* sh,
                         float* zonal) const;
    void read_tl2_from(const unsigned char* irr, const unsigned char* tl2, std::uint32_t texel, float ycc[3][9]) const;
    // read_texel and read_tl2 blended by weights (none: the texel as stored): the texel's by
    // b->record, layer g's by b->layer[g], in rt::Volume::read_weighted's operations and order.
    void read_texel_blend(std::uint32_t texel, const detail::LayerBlend* b, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const;
    void read_tl2_blend(std::uint32_t texel, const detail::LayerBlend* b, float ycc[3][9]) const;
    const unsigned char* layer_bytes(int g) const {
        return layer_data_ + std::size_t(g) * layer_arrays_.stride;
    }
    // The weights of `o` as a blend, or null without weights (valid weights: layer_weights_ok).
    const detail::LayerBlend* blend_of(const SampleOptions& o, detail::LayerBlend& storage) const {
        if (o.layer_weight_count == 0) return nullptr;
        storage = detail::layer_blend(o, layer_count(), layers_complete());
        return &storage;
    }
    detail::DecodeMode mode_of(const SampleOptions& o) const {
        return detail::decode_mode(o, (h_.channels & kAtlasSH1) != 0, (h_.channels & kAtlasZonal) != 0, h_.decode,
                                   (h_.channels & kAtlasTl2) != 0);
    }
#if defined(__SSE2__)
    // Adds texel `texel`'s payload times w to a blend's registers: (v, Y), (Co, Cg, Z, 0) and, with
    // want_sh, the SH's three (blend_levels' multiply and add on each lane, so the bits are the same).
    void add_texel(std::uint32_t texel, float w, bool want_sh, __m128 acc[5]) const;
    // Up to 4 (8) lookups at once in SSE2 (AVX2) lanes, with sample()'s bits (runtime_atlas_lanes.hpp).
    unsigned sample_lanes4(const float* p, const float* n, int lanes, float* rgb, const SampleOptions& o, AtlasCell lane_cells[8]) const;
#endif
#if defined(TPROBE_RT_AVX2)
    TPROBE_RT_TARGET_EXACT8 unsigned sample_lanes8(const float* p, const float* n, int lanes, float* rgb, const SampleOptions& o,
                                                   AtlasCell lane_cells[8]) const;
#endif

    AtlasHeader h_{};
    bool loaded_ = false;
    const unsigned char* indirection_ = nullptr;
    const unsigned char* probes_ = nullptr;
    const unsigned char* irradiance_ = nullptr;
    const unsigned char* sh1_ = nullptr;
    const unsigned char* tl2_ = nullptr;
    const unsigned char* visibility_ = nullptr;
    LayerTable layers_{}; // a copy (the bytes may have any alignment); layer_count 0 without layers
    char layer_names_[kMaxLayers][kLayerNameBytes + 1] = {};
    const unsigned char* layer_data_ = nullptr; // layer 0's arrays
    AtlasLayerArrays layer_arrays_{};
    float spacing_[kAtlasMaxLevels] = {};
    int levels_ = 0;
    int brick_shift_ = 0;                // log2 brick_size
    std::uint32_t texel_stride_[4] = {}; // texel index steps along x, y, z within a brick, and per brick
    std::uint64_t texels_ = 0;
    float inv_exposure_ = 1.0f;
    bool simd_ = false;                              // the CPU runs filtered_many_avx2
    std::vector<detail::DecodedVisibility> decoded_; // the visibility table, decoded once at load
};

// A caller-held sampler for coherent lookups: one per thread, for one atlas.
class AtlasSampler {
  public:
    explicit AtlasSampler(const Atlas& atlas) : atlas_(&atlas) {}
    void reset() {
        for (AtlasCell& c : cells_)
            c.known = false;
        for (AtlasCell& c : lane_cells_)
            c.known = false;
    }
    bool sample(const float p[3], const float n[3], float rgb[3], const SampleOptions& o = SampleOptions{}) {
        return atlas_->sample_cells(p, n, rgb, o, cells_, true);
    }

  private:
    friend class Atlas;
    const Atlas* atlas_;
    AtlasCell cells_[kAtlasMaxLevels];
    AtlasCell lane_cells_[8]; // sample_many's level-0 cells, one per lane
};

// ------------------------------------------------------------------------------------------------
// Implementation

namespace detail {
inline std::uint32_t load_u32(const unsigned char* p) {
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
}
inline std::uint64_t atlas_fnv1a64(const unsigned char* p, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ull) {
    for (std::size_t i = 0; i < n; ++i)
        h = (h ^ p[i]) * 0x100000001b3ull;
    return h;
}
// The file's checksum: FNV-1a 64 of all its bytes, the checksum field read as zero. `size` is at
// least a header.
inline std::uint64_t atlas_checksum(const unsigned char* file, std::size_t size) {
    AtlasHeader h;
    std::memcpy(&h, file, sizeof h);
    h.checksum = 0;
    return atlas_fnv1a64(file + sizeof h, size - sizeof h, atlas_fnv1a64(reinterpret_cast<const unsigned char*>(&h), sizeof h));
}
// Four halves at p to floats times `scale` (the SSE2 decoder is bit-identical to the scalar one).
inline void atlas_half4(const unsigned char* p, float scale, float out[4]) {
#if defined(__SSE2__)
    half4_to_float_sse(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), scale, out);
#else
    std::uint16_t h[4];
    std::memcpy(h, p, 8);
    for (int k = 0; k < 4; ++k)
        out[k] = half_bits_to_float(h[k]) * scale;
#endif
}
} // namespace detail

#if defined(TPROBE_RT_AVX2)
namespace detail {
// AVX2 (with the OS saving its registers: __builtin_cpu_supports checks that), and FMA and F16C
// (CPUID leaf 1, ECX bits 12 and 29; Clang's builtin does not know "f16c").
inline bool cpu_runs_avx2_lanes() {
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (!__get_cpuid(1, &a, &b, &c, &d)) return false;
    return (c >> 12 & 1u) && (c >> 29 & 1u) && __builtin_cpu_supports("avx2");
}
} // namespace detail
#endif

inline AtlasStatus Atlas::load(const void* data, std::size_t size) {
    loaded_ = false;
    levels_ = 0;
    const auto* bytes = static_cast<const unsigned char*>(data);
    if (!data || size < sizeof(AtlasHeader)) return AtlasStatus::too_small;
    AtlasHeader h;
    std::memcpy(&h, bytes, sizeof h);
    if (std::memcmp(h.magic, "TPROBEAT", 8) != 0) return AtlasStatus::bad_magic;
    if (h.version > kAtlasVersion) return AtlasStatus::newer_version;
    if (h.version < 1 || h.header_size != sizeof(AtlasHeader) || h.file_size < sizeof(AtlasHeader)) return AtlasStatus::bad_header;
    if (h.file_size > size) return AtlasStatus::truncated;
    if (h.file_size != size) return AtlasStatus::bad_header;
#ifndef TPROBE_RT_FUZZING // the fuzzer skips the checksum so its mutations reach the structural checks
    if (detail::atlas_checksum(bytes, size) != h.checksum) return AtlasStatus::checksum;
#endif
    const std::uint32_t known = kAtlasTVector | kAtlasSH1 | kAtlasVisibility | kAtlasZonal | kAtlasTl2 | kAtlasLayers;
    const bool tl2 = (h.channels & kAtlasTl2) != 0;
    if (h.version == 2 && tl2) return AtlasStatus::older_version; // version 2's tl2 scales both chromas alike
    if (!(h.channels & kAtlasTVector) || !(h.channels & kAtlasVisibility) || (h.channels & ~known) ||
        h.decode >= std::uint32_t(kDecodeCount) || (h.decode == std::uint32_t(Decode::tz) && !(h.channels & kAtlasZonal)) ||
        (h.decode == std::uint32_t(Decode::tl2) && !tl2) || h.decode == std::uint32_t(Decode::sh2) || // the atlas has no sh2 channel
        (h.version < 2 && (tl2 || h.decode >= std::uint32_t(Decode::tl2))) || (h.version < 4 && (h.channels & kAtlasLayers)) ||
        !(h.exposure > 0) || !std::isfinite(h.exposure) || !(h.spacing > 0) || !std::isfinite(h.spacing) || h.levels < 1 ||
        h.levels > std::uint32_t(kAtlasMaxLevels) || h.level_ratio < 2 || h.level_ratio > 4 ||
        (h.brick_size != 2 && h.brick_size != 4 && h.brick_size != 8))
        return AtlasStatus::bad_header;
    const std::uint64_t edge = h.brick_size + 1;
    std::uint64_t slots = 1, texels = 1;
    for (int a = 0; a < 3; ++a) {
        if (h.atlas_bricks[a] < 1 || h.atlas_bricks[a] > kAtlasBrickCoordinateLimit) return AtlasStatus::bad_header;
        slots *= h.atlas_bricks[a];
        texels *= edge * h.atlas_bricks[a];
    }
    if (texels > kAtlasTexelLimit || h.brick_count < 1 || h.brick_count > slots) return AtlasStatus::bad_header;
    // Levels: origins near 0, extents whose indirection tables follow each other.
    std::uint64_t entries = 0;
    for (std::uint32_t l = 0; l < h.levels; ++l) {
        const AtlasLevel& lv = h.level[l];
        std::uint64_t n = 1;
        for (int a = 0; a < 3; ++a) {
            if (!(lv.origin[a] > -kAtlasOriginLimit && lv.origin[a] < kAtlasOriginLimit) || lv.bricks[a] < 1 ||
                lv.bricks[a] > (std::uint32_t(kAtlasOriginLimit) >> 1))
                return AtlasStatus::bad_header;
            n *= lv.bricks[a];
        }
        if (lv.indirection_first != entries || n > (std::uint64_t(1) << 31) - entries) return AtlasStatus::bad_header;
        entries += n;
    }
    // Sections: aligned, after the header, inside the file, of the sizes the counts give.
    const std::uint64_t want[kAtlasSectionCount] = {4 * entries, 16 * texels, 16 * texels, (h.channels & kAtlasSH1) ? 24 * texels : 0,
                                                    std::uint64_t(kAtlasVisibilityStride) * h.visibility_count};
    for (int s = 0; s < kAtlasSectionCount; ++s) {
        const AtlasSection& sec = h.sections[s];
        if (sec.size != want[s] || sec.offset % kAtlasSectionAlignment != 0 || sec.offset < sizeof(AtlasHeader) ||
            sec.offset > h.file_size || sec.size > h.file_size - sec.offset)
            return AtlasStatus::bad_section;
    }
    if (h.visibility_count < 1) return AtlasStatus::bad_section;
    if (tl2 ? (h.tl2.size != kAtlasTl2TexelBytes * texels || h.tl2.offset % kAtlasSectionAlignment != 0 ||
               h.tl2.offset < sizeof(AtlasHeader) || h.tl2.offset > h.file_size || h.tl2.size > h.file_size - h.tl2.offset)
            : (h.tl2.offset != 0 || h.tl2.size != 0))
        return AtlasStatus::bad_section;
    // Layers: a valid table, then layer_count layers of atlas_layer_arrays' stride.
    const bool layered = (h.channels & kAtlasLayers) != 0;
    LayerTable table{};
    const AtlasLayerArrays arrays = atlas_layer_arrays(texels, h.channels);
    if (layered) {
        const AtlasSection& sec = h.layers;
        if (sec.offset % kAtlasSectionAlignment != 0 || sec.offset < sizeof(AtlasHeader) || sec.offset > h.file_size ||
            sec.size > h.file_size - sec.offset || sec.size < kAtlasLayerTableBytes)
            return AtlasStatus::bad_section;
        std::memcpy(&table, bytes + sec.offset, sizeof table);
        if (arrays.stride >= (std::uint64_t(1) << 32) || !detail::layer_table_ok(table, std::uint32_t(arrays.stride)) ||
            sec.size != kAtlasLayerTableBytes + table.layer_count * arrays.stride || h.layer_count != table.layer_count ||
            h.layer_flags != table.flags)
            return AtlasStatus::bad_section;
    } else if (h.layers.offset != 0 || h.layers.size != 0 || h.layer_count != 0 || h.layer_flags != 0)
        return AtlasStatus::bad_section;
    // Content: every brick entry names a used brick, every probe texel's visibility entry exists.
    const unsigned char* ind = bytes + h.sections[kIndirection].offset;
    for (std::uint64_t e = 0; e < entries; ++e) {
        const std::uint32_t v = detail::load_u32(ind + 4 * e);
        if (v == 0) continue;
        const std::uint32_t bx = v & 1023u, by = (v >> 10) & 1023u, bz = (v >> 20) & 1023u;
        if (!(v & 0x80000000u) || (v & 0x40000000u) || bx >= h.atlas_bricks[0] || by >= h.atlas_bricks[1] || bz >= h.atlas_bricks[2] ||
            (std::uint64_t(bz) * h.atlas_bricks[1] + by) * h.atlas_bricks[0] + bx >= h.brick_count)
            return AtlasStatus::bad_content;
    }
    const unsigned char* pr = bytes + h.sections[kProbes].offset;
    for (std::uint64_t t = 0; t < texels; ++t)
        if (detail::load_u32(pr + 16 * t + 8) >= h.visibility_count) return AtlasStatus::bad_content;

    indirection_ = ind;
    probes_ = pr;
    irradiance_ = bytes + h.sections[kIrradiance].offset;
    sh1_ = (h.channels & kAtlasSH1) ? bytes + h.sections[kSH1Textures].offset : nullptr;
    tl2_ = tl2 ? bytes + h.tl2.offset : nullptr;
    visibility_ = bytes + h.sections[kVisibilityTable].offset;
    layers_ = table;
    for (int l = 0; l < kMaxLayers; ++l) {
        std::memcpy(layer_names_[l], table.names[l], kLayerNameBytes);
        layer_names_[l][kLayerNameBytes] = 0;
    }
    layer_data_ = layered ? bytes + h.layers.offset + kAtlasLayerTableBytes : nullptr;
    layer_arrays_ = arrays;
    h_ = h; // a copy: the bytes may have any alignment
    loaded_ = true;
    levels_ = int(h.levels);
    for (int l = 0; l < levels_; ++l)
        spacing_[l] = tprobe::level_spacing(h.spacing, int(h.level_ratio), l);
    brick_shift_ = h.brick_size == 2 ? 1 : h.brick_size == 4 ? 2 : 3;
    texel_stride_[0] = 1;
    texel_stride_[1] = std::uint32_t(edge);
    texel_stride_[2] = std::uint32_t(edge * edge);
    texel_stride_[3] = std::uint32_t(edge * edge * edge);
    texels_ = texels;
    inv_exposure_ = 1.0f / h.exposure;
#if defined(TPROBE_RT_AVX2)
    simd_ = detail::cpu_runs_avx2_lanes();
#endif
    decoded_.resize(h.visibility_count);
    for (std::uint32_t e = 0; e < h.visibility_count; ++e)
        decoded_[e] = detail::decode_visibility(visibility_ + std::size_t(e) * kAtlasVisibilityStride);
    return AtlasStatus::ok;
}

// The texel holding lattice point (i,j,k) of `level`, in the brick that starts at or below it.
inline bool Atlas::texel_of(int level, std::int64_t i, std::int64_t j, std::int64_t k, std::uint32_t& texel) const {
    const AtlasLevel& lv = h_.level[level];
    const std::int64_t r[3] = {i - lv.origin[0], j - lv.origin[1], k - lv.origin[2]};
    std::uint32_t b[3], t[3];
    for (int a = 0; a < 3; ++a) {
        if (r[a] < 0 || (r[a] >> brick_shift_) >= std::int64_t(lv.bricks[a])) return false;
        b[a] = std::uint32_t(r[a] >> brick_shift_), t[a] = std::uint32_t(r[a]) & (h_.brick_size - 1);
    }
    const std::uint32_t e = detail::load_u32(
        indirection_ + 4 * (std::uint64_t(lv.indirection_first) + (std::uint64_t(b[2]) * lv.bricks[1] + b[1]) * lv.bricks[0] + b[0]));
    if (!e) return false;
    const std::uint32_t slot = ((e >> 20 & 1023u) * h_.atlas_bricks[1] + (e >> 10 & 1023u)) * h_.atlas_bricks[0] + (e & 1023u);
    texel = slot * texel_stride_[3] + t[2] * texel_stride_[2] + t[1] * texel_stride_[1] + t[0];
    return true;
}

inline void Atlas::view_of(std::uint32_t texel, std::int32_t i, std::int32_t j, std::int32_t k, float h, std::uint32_t id, ProbeView& v,
                           std::uint32_t& flags) const {
    std::uint32_t w[3];
    std::memcpy(w, probes_ + 16 * std::size_t(texel), 12);
    flags = w[1];
    const std::int16_t off[3] = {std::int16_t(w[0] & 0xffffu), std::int16_t(w[0] >> 16), std::int16_t(w[1] & 0xffffu)};
    v.id = id;
    v.position = probe_position(i, j, k, off, h);
    v.free = visibility_ + std::size_t(w[2]) * kAtlasVisibilityStride;
    v.clear = std::uint8_t(w[1] >> 24);
}

inline void Atlas::read_cell(int level, const std::int32_t base[3], AtlasCell& cell) const {
    for (int a = 0; a < 3; ++a)
        cell.base[a] = base[a];
    cell.known = true;
    cell.payload_known = false;
    cell.empty = true;
    cell.placed = cell.valid = 0;
    std::uint32_t t0;
    if (!texel_of(level, base[0], base[1], base[2], t0)) return;
    cell.empty = false;
    const float h = spacing_[level];
    for (int c = 0; c < 8; ++c) {
        const std::uint32_t t = t0 + ((c & 1) ? texel_stride_[0] : 0) + ((c & 2) ? texel_stride_[1] : 0) + ((c & 4) ? texel_stride_[2] : 0);
        cell.texel[c] = t;
        std::uint32_t flags;
        view_of(t, base[0] + (c & 1), base[1] + ((c >> 1) & 1), base[2] + ((c >> 2) & 1), h, std::uint32_t(c), cell.views[c], flags);
        cell.decoded[c] = decoded_.data() + std::size_t(cell.views[c].free - visibility_) / kAtlasVisibilityStride;
        cell.placed |= unsigned((flags & kAtlasPlaced) != 0) << c;
        cell.valid |= unsigned((flags & kAtlasValid) != 0) << c;
    }
}

// The presence of a surface under the point from a cell's corners (read_cell's), their planes
// from the decoded table.
inline float Atlas::presence_of_cell(const AtlasCell& cell, float h, const Vec3f& surface, float tx, float ty, float tz) const {
    bool present[8];
    for (int c = 0; c < 8; ++c)
        present[c] = (cell.valid >> c & 1u) != 0;
#if defined(__SSE2__)
    const detail::PlanesFromTable planes{visibility_, kAtlasVisibilityStride, decoded_.data()};
    return detail::surface_presence_lanes(planes, surface, h, tx, ty, tz, cell.views, present);
#else
    return surface_presence(surface, h, tx, ty, tz, cell.views, present);
#endif
}

// The presence of a surface under the point, from the corners of its own (unbiased) cell.
inline float Atlas::surface_presence_at(int level, const Vec3f& surface) const {
    const float h = spacing_[level];
    const Vec3f g = surface / h;
    const float fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    if (!(std::fabs(fx) < 0x1p29f && std::fabs(fy) < 0x1p29f && std::fabs(fz) < 0x1p29f)) return 1.0f;
    const std::int32_t base[3] = {int(fx), int(fy), int(fz)};
    ProbeView views[8];
    bool present[8] = {};
    std::uint32_t t0;
    if (texel_of(level, base[0], base[1], base[2], t0))
        for (int c = 0; c < 8; ++c) {
            const std::uint32_t t =
                t0 + ((c & 1) ? texel_stride_[0] : 0) + ((c & 2) ? texel_stride_[1] : 0) + ((c & 4) ? texel_stride_[2] : 0);
            std::uint32_t flags;
            view_of(t, base[0] + (c & 1), base[1] + ((c >> 1) & 1), base[2] + ((c >> 2) & 1), h, std::uint32_t(c), views[c], flags);
            present[c] = (flags & kAtlasValid) != 0;
        }
#if defined(__SSE2__)
    const detail::PlanesFromTable planes{visibility_, kAtlasVisibilityStride, decoded_.data()};
    return detail::surface_presence_lanes(planes, surface, h, g.x - fx, g.y - fy, g.z - fz, views, present);
#else
    return surface_presence(surface, h, g.x - fx, g.y - fy, g.z - fz, views, present);
#endif
}

// surface_presence_at(0, surface), from one of `count` level-0 cells where one holds the point's
// unbiased cell (the lanes' cells: a surface point's biased cell is often its own).
inline float Atlas::presence_in_cells(const Vec3f& surface, const AtlasCell* cells, int count) const {
    const float h = spacing_[0];
    const Vec3f g = surface / h;
    const float fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    if (!(std::fabs(fx) < 0x1p29f && std::fabs(fy) < 0x1p29f && std::fabs(fz) < 0x1p29f)) return 1.0f;
    const std::int32_t base[3] = {int(fx), int(fy), int(fz)};
    for (int k = 0; k < count; ++k) {
        const AtlasCell& c = cells[k];
        if (c.known && c.base[0] == base[0] && c.base[1] == base[1] && c.base[2] == base[2])
            return presence_of_cell(c, h, surface, g.x - fx, g.y - fy, g.z - fz);
    }
    return surface_presence_at(0, surface);
}

// One level's part of a lookup: Volume::sample_level's operations on the atlas's texels. The
// surface presence reads the unbiased cell into `cell` (unless a sampler holds it there); where
// the biased point lands in the same cell (the common case) the lookup goes on with it.
inline float Atlas::sample_level(int level, const Vec3f& surface, const Vec3f& n, const SampleOptions& o_in, AtlasCell& cell, bool cached,
                                 LookupWeights& lw) const {
    const float h = spacing_[level];
    // The surface tools in proportion to the presence of a surface under the point (visibility.hpp).
    float sigma = 1.0f;
    bool fresh = cached; // `cell`, where known, holds this level's cell for `base` (a sampler's, or read here)
    if (uses_surface_tools(o_in)) {
        const Vec3f g0 = surface / h;
        const float fx0 = std::floor(g0.x), fy0 = std::floor(g0.y), fz0 = std::floor(g0.z);
        if (std::fabs(fx0) < 0x1p29f && std::fabs(fy0) < 0x1p29f && std::fabs(fz0) < 0x1p29f) {
            const std::int32_t base0[3] = {int(fx0), int(fy0), int(fz0)};
            if (!cached || !cell.known || cell.base[0] != base0[0] || cell.base[1] != base0[1] || cell.base[2] != base0[2])
                read_cell(level, base0, cell);
            fresh = true;
            sigma = presence_of_cell(cell, h, surface, g0.x - fx0, g0.y - fy0, g0.z - fz0);
        }
    }
    SampleOptions o = o_in;
    if (sigma < 1) o.normal_bias = o_in.normal_bias * sigma;
    const Vec3f p = surface + n * (o.normal_bias * h);
    const Vec3f g = p / h;
    const float fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    if (!(std::fabs(fx) < 0x1p29f && std::fabs(fy) < 0x1p29f && std::fabs(fz) < 0x1p29f)) return 0; // also NaN
    const std::int32_t base[3] = {int(fx), int(fy), int(fz)};
    if (!fresh || !cell.known || cell.base[0] != base[0] || cell.base[1] != base[1] || cell.base[2] != base[2])
        read_cell(level, base, cell);
    if (cell.empty) return 0;
    const float tx = g.x - fx, ty = g.y - fy, tz = g.z - fz;
    const float presence = level_presence(tx, ty, tz, cell.placed);
    if (!(presence > 0)) return 0;
    float wc[8];
    std::uint8_t cut;
    presence_corner_weights(
        sigma, o,
        [&](const SampleOptions& r, float w[8], std::uint8_t& k) {
            detail::lookup_corner_weights(base, h, p, surface, n, tx, ty, tz, r, w, k);
        },
        wc, cut);
    bool present[8];
    for (int c = 0; c < 8; ++c)
        present[c] = wc[c] > 0 && (cell.valid >> c & 1u);
    // The fallback's probes, anywhere in the 3^3 block around the point: id 8 + texel.
    auto find = [&](std::int32_t i, std::int32_t j, std::int32_t k, ProbeView& v) {
        std::uint32_t t, flags;
        if (!texel_of(level, i, j, k, t)) return false;
        view_of(t, i, j, k, h, 8 + t, v, flags);
        return (flags & kAtlasValid) != 0;
    };
#if defined(__SSE2__)
    const detail::VisibilityTest<detail::PlanesFromTable> test{{visibility_, kAtlasVisibilityStride, decoded_.data()}};
#else
    const ScalarVisibilityTest test;
#endif
    if (!resolve_weights(visibility_point(surface, n, h, o), h, wc, cell.views, present, cut, o, find, test, lw)) return 0;
    // Corner ids to texels now, while the cell is at hand (the blend reads them next).
    for (int k = 0; k < lw.count; ++k)
        if (lw.id[k] < 8) lw.id[k] = 8 + cell.texel[lw.id[k]];
    return presence;
}

inline void Atlas::read_texel_from(const unsigned char* irr, const unsigned char* sh1, std::uint32_t texel, TVectorf& t, SHL1RGB<float>* sh,
                                   float* zonal) const {
    const std::size_t at = 8 * std::size_t(texel), texture = 8 * std::size_t(texels_);
    float a[4], b[4];
    detail::atlas_half4(irr + at, inv_exposure_, a);
    detail::atlas_half4(irr + texture + at, inv_exposure_, b);
    t = TVectorf{{a[0], a[1], a[2]}, a[3], b[0], b[1]};
    if (zonal) *zonal = b[2];
    if (sh) {
        float v[12];
        for (int k = 0; k < 3; ++k)
            detail::atlas_half4(sh1 + k * texture + at, inv_exposure_, v + 4 * k);
        for (int c = 0; c < 4; ++c)
            sh->c[c] = Vec3f{v[3 * c], v[3 * c + 1], v[3 * c + 2]};
    }
}

inline void Atlas::read_texel(std::uint32_t texel, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const {
    read_texel_from(irradiance_, sh1_, texel, t, sh, zonal);
}

inline void Atlas::read_tl2_from(const unsigned char* irr, const unsigned char* tl2, std::uint32_t texel, float ycc[3][9]) const {
    TVectorf t;
    read_texel_from(irr, nullptr, texel, t, nullptr, nullptr);
    unsigned char q[kTl2Bytes];
    std::memcpy(q, tl2 + 16 * std::size_t(texel), 16);
    std::memcpy(q + 16, tl2 + 16 * std::size_t(texels_) + 8 * std::size_t(texel), kTl2Bytes - 16);
    decode_tl2(t, q, ycc);
}

inline void Atlas::read_tl2(std::uint32_t texel, float ycc[3][9]) const {
    read_tl2_from(irradiance_, tl2_, texel, ycc);
}

inline void Atlas::read_texel_blend(std::uint32_t texel, const detail::LayerBlend* b, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const {
    if (!b) return read_texel(texel, t, sh, zonal);
    t = TVectorf{};
    if (sh) *sh = SHL1RGB<float>{};
    if (zonal) *zonal = 0;
    auto add = [&](const unsigned char* irr, const unsigned char* sh1, float w) {
        TVectorf pt;
        SHL1RGB<float> ps;
        float pz = 0;
        read_texel_from(irr, sh1, texel, pt, sh ? &ps : nullptr, zonal ? &pz : nullptr);
        accumulate(t, pt, w);
        if (zonal) *zonal += pz * w;
        if (sh)
            for (int c = 0; c < 4; ++c)
                sh->c[c] += ps.c[c] * w;
    };
    if (b->record != 0) add(irradiance_, sh1_, b->record);
    for (int g = 0; g < layer_count(); ++g)
        add(layer_bytes(g) + layer_arrays_.irradiance, layer_bytes(g) + layer_arrays_.sh1, b->layer[g]);
}

inline void Atlas::read_tl2_blend(std::uint32_t texel, const detail::LayerBlend* b, float ycc[3][9]) const {
    if (!b) return read_tl2(texel, ycc);
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 9; ++i)
            ycc[c][i] = 0.0f;
    auto add = [&](const unsigned char* irr, const unsigned char* tl2, float w) {
        float p[3][9];
        read_tl2_from(irr, tl2, texel, p);
        for (int c = 0; c < 3; ++c)
            for (int i = 0; i < 9; ++i)
                ycc[c][i] += p[c][i] * w;
    };
    if (b->record != 0) add(irradiance_, tl2_, b->record);
    for (int g = 0; g < layer_count(); ++g)
        add(layer_bytes(g) + layer_arrays_.irradiance, layer_bytes(g) + layer_arrays_.tl2, b->layer[g]);
}

#if defined(__SSE2__)
inline void Atlas::add_texel(std::uint32_t texel, float w, bool want_sh, __m128 acc[5]) const {
    const std::size_t at = 8 * std::size_t(texel), texture = 8 * std::size_t(texels_);
    const __m128 vw = _mm_set1_ps(w);
    auto add = [&](__m128& sum, const unsigned char* q) {
        sum = _mm_add_ps(sum, _mm_mul_ps(detail::half4_to_m128(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(q)), inv_exposure_), vw));
    };
    add(acc[0], irradiance_ + at);
    add(acc[1], irradiance_ + texture + at);
    if (want_sh)
        for (int k = 0; k < 3; ++k)
            add(acc[2 + k], sh1_ + std::size_t(k) * texture + at);
}
#endif

inline bool Atlas::sample_cells(const float p_in[3], const float n_in[3], float rgb[3], const SampleOptions& o, AtlasCell* cells,
                                bool cached) const {
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!loaded_ || !detail::lookup_input_ok(p_in, n_in) || !detail::layer_weights_ok(o, layer_count())) return false;
    const Vec3f n{n_in[0], n_in[1], n_in[2]};
    const Vec3f surface{p_in[0], p_in[1], p_in[2]};
    detail::LayerBlend storage;
    const detail::LayerBlend* blend = blend_of(o, storage);
    const detail::DecodeMode mode = mode_of(o);
    const bool want_sh = mode.want_sh, want_zonal = mode.want_zonal;
    const Decode decode = mode.decode;
    auto level = [&](int l, LookupWeights& lw) { return sample_level(l, surface, n, o, cells[cached ? l : 0], cached, lw); };
    if (mode.want_tl2)
        return detail::blend_levels_tl2(
            levels_, n, level,
            [&](int, std::uint32_t id, float ycc[3][9]) {
                read_tl2_blend(id - 8, blend, ycc);
                return true;
            },
            rgb);
#if defined(__SSE2__)
    if (!blend) { // the blend in registers (add_texel), so the bits are blend_levels'
        __m128 acc[5] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
        float remaining;
        const float total = detail::blend_weights(
            levels_, level,
            [&](int, std::uint32_t id, float w) {
                add_texel(id - 8, w, want_sh, acc);
                return true;
            },
            remaining);
        if (!(total > 0)) return false;
        detail::finish_blend_sse(acc, total, remaining, n, decode, want_sh, want_zonal, rgb);
        return true;
    }
#endif
    return detail::blend_levels(
        levels_, n, decode, want_sh, want_zonal, level,
        [&](int, std::uint32_t id, TVectorf& t, SHL1RGB<float>* sh, float* zonal) {
            read_texel_blend(id - 8, blend, t, sh, zonal);
            return true;
        },
        rgb);
}

inline bool Atlas::sample(const float p[3], const float n[3], float rgb[3], const SampleOptions& o) const {
    AtlasCell cell;
    return sample_cells(p, n, rgb, o, &cell, false);
}

inline bool Atlas::sample_specular(const float p_in[3], const float n_in[3], const float view[3], float roughness, const float f0[3],
                                   float rgb[3], const SampleOptions& o) const {
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!loaded_ || !detail::lookup_input_ok(p_in, n_in) || !detail::specular_input_ok(view, roughness, f0) ||
        !detail::layer_weights_ok(o, layer_count()))
        return false;
    const Vec3f n = normalize(Vec3f{n_in[0], n_in[1], n_in[2]}), wo = normalize(Vec3f{view[0], view[1], view[2]});
    const Vec3f surface{p_in[0], p_in[1], p_in[2]};
    detail::LayerBlend storage;
    const detail::LayerBlend* blend = blend_of(o, storage);
    AtlasCell cell;
    return detail::specular_lookup(
        levels_, detail::specular_method(o, has_sh1(), has_zonal(), has_tl2(), false), n, wo, detail::specular_lobe(roughness, f0),
        [&](int l, LookupWeights& lw) { return sample_level(l, surface, n, o, cell, false, lw); },
        [&](int, std::uint32_t id, float c[3][9]) {
            read_tl2_blend(id - 8, blend, c);
            return true;
        },
        [&](int, std::uint32_t id, TVectorf& pt, SHL1RGB<float>* ps, float* pz) {
            read_texel_blend(id - 8, blend, pt, ps, pz);
            return true;
        },
        rgb);
}

inline std::size_t Atlas::sample_many(const float* positions, const float* normals, std::size_t count, float* rgb, const SampleOptions& o,
                                      AtlasPath path) const {
    AtlasSampler s(*this);
    std::size_t answered = 0;
#if defined(__SSE2__)
    // tl2 blends 27 coefficients, and weights blend the layers: through the sampler.
    if (loaded_ && !mode_of(o).want_tl2 && o.layer_weight_count == 0) {
        // 8 AVX2 lanes where the CPU has them and SH L1 is not asked for, else 4 SSE2 lanes.
        int width = 4;
#if defined(TPROBE_RT_AVX2)
        if (simd_ && path == AtlasPath::best && !mode_of(o).want_sh) width = 8;
#endif
        (void)path;
        // Lanes that fall back pay the lanes' work and the scalar path: after a batch where half
        // or more did, the next few batches go through the sampler alone (the bits are the same
        // either way, so the choice only changes the time).
        int scalar_batches = 0;
        for (std::size_t i = 0; i < count; i += std::size_t(width)) {
            const int lanes = count - i < std::size_t(width) ? int(count - i) : width;
            unsigned done = 0;
            if (scalar_batches > 0) --scalar_batches;
#if defined(TPROBE_RT_AVX2)
            else if (width == 8)
                done = sample_lanes8(positions + 3 * i, normals + 3 * i, lanes, rgb + 3 * i, o, s.lane_cells_);
#endif
            else
                done = sample_lanes4(positions + 3 * i, normals + 3 * i, lanes, rgb + 3 * i, o, s.lane_cells_);
            int fell_back = 0;
            for (int l = 0; l < lanes; ++l) {
                const std::size_t at = 3 * (i + std::size_t(l));
                if (!(done >> l & 1u))
                    answered += s.sample(positions + at, normals + at, rgb + at, o), ++fell_back;
                else if (detail::lookup_input_ok(positions + at, normals + at))
                    ++answered;
                else
                    rgb[at] = rgb[at + 1] = rgb[at + 2] = 0.0f; // as sample(): no answer for a zero or non-finite normal
            }
            if (done && 2 * fell_back >= lanes) scalar_batches = width == 8 ? 2 : 3;
        }
        return answered;
    }
#endif
    (void)path;
    for (std::size_t i = 0; i < count; ++i)
        answered += s.sample(positions + 3 * i, normals + 3 * i, rgb + 3 * i, o);
    return answered;
}

} // namespace rt
} // namespace tprobe

// sample_many's lanes of the exact rule (Atlas::sample_lanes4 and sample_lanes8).
#include "runtime_atlas_lanes.hpp"
// The filtered lookup (Atlas::sample_filtered, sample_many_filtered and their 8 AVX2 lanes).
#include "runtime_atlas_filtered.hpp"
