// tprobe runtime: sample a baked probe volume (.nvdb) in your renderer. One header; depends only on
// the C++17 standard library, NanoVDB.h (NanoVDB 32.x) and tprobe's header-only math core
// (tprobe/core/: tvector.hpp, sh.hpp, half.hpp, visibility.hpp and what they include: standard C++
// only).
//
//     #include <tprobe/runtime/runtime_file.hpp>            // runtime.hpp + read_file()
//     tprobe::rt::AlignedBytes bytes;                       // NanoVDB wants 32-byte alignment
//     if (!tprobe::rt::read_file(path, bytes)) fail("cannot read");
//     tprobe::rt::Volume vol;
//     if (tprobe::rt::Status s = vol.load(bytes.data(), bytes.size()); s != tprobe::rt::Status::ok)
//         fail(tprobe::rt::status_text(s));                  // never UB on bad bytes
//     float rgb[3];
//     vol.sample(pos, normal, rgb);                         // W m^-2, thread-safe
//     vol.sample_many(positions, normals, count, rgb_out);  // xyz triples in, rgb triples out
// The same volume as a brick atlas (3D-texture-ready, no NanoVDB): runtime_atlas.hpp.
//
// Contracts
// - load() validates everything before any NanoVDB access: the file header (magic, version, sizes,
//   alignment), an FNV-1a checksum of the grid buffer, the NanoVDB grid header (magic, major
//   version, type, size), every tree node offset, and the payload block. A truncated, corrupted or
//   newer file gives a Status, never undefined behaviour. The caller keeps the bytes alive.
// - sample() is const and allocation-free: any number of threads may sample one Volume.
// - Irradiance is trilinear over the 8 probes around the point, biased along the normal, weighted
//   against probes behind the surface (DDGI's backface weight) and by whether each probe can see
//   the point (visibility.hpp: light does not cross walls), renormalised over the valid ones; then
//   decoded with the volume's convention. With several levels (fine near surfaces, coarser in open
//   space) the finest level answers where its placed corners carry at least half the trilinear
//   weight and hands over to the next one across its edge cells without a seam (visibility.hpp,
//   level_share). `query`
//   applies the same rule (visibility.hpp).
//
// Binary layout, version 9 (little-endian):
//   FileHeader (64 B): "TPROBENV", format version, header size, grid offset (32-aligned), grid
//   size (all levels' grids), FNV-1a 64 of the grid bytes, NanoVDB version (the grid's own, as
//   NanoVDB packs it), the scene hash (FNV-1a 64 of the scene the volume was baked from, low word
//   first; 0 where unknown), three reserved zero words.
//   One NanoVDB UInt32 grid per level, back to back from grid_offset, level 0 first. Level L's
//   lattice point (i,j,k) sits at world (i,j,k) * spacing_L (spacing_L = level_spacing(spacing,
//   level_ratio, L)) and is stored at voxel (i,j,k) - level_origin[L] (the level's smallest
//   lattice coordinates: a NanoVDB upper node spans 4096^3 voxels and costs 264 KB, so a level
//   around the world origin would otherwise pay for up to 8 of them). A voxel holds record index
//   + 1, kPlacedInvalid for a probe that was placed but has no record (invalid: it still counts as
//   present for the level's presence), or 0 for no probe. Level 0's grid ("tprobe_probes") has
//   one blind-data block, the payload: PayloadHeader (192 B) then
//   probe_count records of record_stride bytes, all levels', level by level: uint32 flags (bit 0
//   valid; bits 8-15 the probe's clear_octants(), visibility.hpp), the T-vector
//   (v.x, v.y, v.z, Y, Co, Cg), if present the zonal scalar Z at zonal_offset (tvector.hpp) and
//   SH L1 RGB (c0..c3, 12 scalars) at sh1_offset and the 21 sh2 scalars at sh2_offset (the SH L2
//   coefficients the T-vector does not hold, in core/tl2.hpp's kTl2Slots order: chroma L1 of Co
//   and Cg, the L2 band of Y, Co and Cg; with the T-vector, SH L2 itself), as float32 or as
//   IEEE half (values multiplied by `exposure` before conversion; divide after); if present the 22
//   bytes of tl2 at tl2_offset (the T-vector's SH L2 colour, core/tl2.hpp); then, at
//   visibility_offset, the probe's visibility block (32 B): int16 offset[3] (final position minus
//   nominal, in units of its level's spacing / 4096) and the 26 bytes of visibility data
//   (visibility.hpp: a palette of up to 5 planes, a 3-bit palette index per neighbour direction).
//   With the layers channel (a volume baked with light-group layers), a LayerTable follows the
//   records, then probe_count x layer_count layer records of layer_stride bytes, probe by probe:
//   layer g of record r at (r x layer_count + g) x layer_stride. A layer record is bytes 4 to
//   visibility_offset of a record (no flags, no visibility: the probe's own), padded to its scalar
//   size, in the record's precision and exposure; its tl2 bytes are encoded against its own
//   T-vector.
//   With the sky channel (a layered volume baked with --sky-visibility, its environment's layer
//   stored), a SkyTable follows the layer records, then probe_count x 64 bytes: record r's open
//   sky cells (bit c of byte c / 8 at r x 64: the cell's direction escaped the scene from the
//   probe). runtime_sky.hpp relights the environment's layer under another sky from them.
//   Levels 1.. ("tprobe_probes_level<L>") carry no blind data.
//   Version 8 files (no layers) load as they are. Version 7 files without the tl2 channel, version 6 files (without it) and version 5 files
//   (without the zonal channel either) load as they are (none of them has the sh2 channel, and
//   their sh2_offset word is zero); version 7 files with tl2 (one scale for both chromas) and
//   versions 1 to 4 are refused with Status::older_version: export again.
#pragma once

#include "runtime_common.hpp" // SampleOptions and the parts of a lookup the brick atlas shares

#include <nanovdb/NanoVDB.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <utility>
#include <vector>

namespace tprobe {
namespace rt {

constexpr std::uint32_t kFormatVersion = 9;
constexpr std::uint32_t kPayloadVersion = 9;
// Version 5 is version 6 without the zonal channel (and its decodes): read as it is.
constexpr std::uint32_t kOldestReadableVersion = 5;
// Level origins are within this of 0, so that lookups can shift coordinates in int32.
constexpr std::int32_t kLevelOriginLimit = 1 << 29;
constexpr int kMaxLevels = 8;
constexpr std::uint32_t kPlacedInvalid = 0xFFFFFFFFu; // grid value of a placed probe without a record

enum class Status {
    ok,
    too_small,     // shorter than a header
    bad_magic,     // not a tprobe .nvdb file
    newer_version, // written by a newer tprobe
    bad_header,    // inconsistent sizes or offsets
    truncated,     // the header promises more bytes than there are
    checksum,      // the grid bytes were altered
    bad_grid,      // not the NanoVDB grid this format expects
    bad_tree,      // a node offset points outside the grid
    bad_payload,   // the probe payload block is missing or inconsistent
    older_version, // an older layout (other visibility data, no levels): export the .vdb again
};
constexpr int kStatusCount = 11;

inline const char* status_text(Status s) {
    switch (s) {
    case Status::ok:
        return "ok";
    case Status::too_small:
        return "file too small for a tprobe volume header";
    case Status::bad_magic:
        return "not a tprobe .nvdb volume (bad magic)";
    case Status::newer_version:
        return "volume written by a newer tprobe (unsupported format version)";
    case Status::bad_header:
        return "inconsistent file header";
    case Status::truncated:
        return "file is truncated";
    case Status::checksum:
        return "checksum mismatch: the file is corrupted";
    case Status::bad_grid:
        return "unexpected NanoVDB grid (magic, version, type or size)";
    case Status::bad_tree:
        return "corrupted NanoVDB tree (node offset out of range)";
    case Status::bad_payload:
        return "corrupted or missing probe payload";
    case Status::older_version:
        return "volume in an older layout this runtime cannot read: export it again from its .vdb";
    }
    return "unknown";
}

struct FileHeader {
    char magic[8];                 // "TPROBENV"
    std::uint32_t version;         // kFormatVersion
    std::uint32_t header_size;     // 64
    std::uint64_t grid_offset;     // from the start of the file, multiple of 32
    std::uint64_t grid_size;       // bytes
    std::uint64_t checksum;        // FNV-1a 64 of the grid bytes
    std::uint32_t nanovdb_version; // equals the grid's nanovdb::Version::id()
    std::uint32_t scene_hash[2];   // low word, high word; 0: unknown
    std::uint32_t reserved[3];     // zero
};
static_assert(sizeof(FileHeader) == 64, "FileHeader layout");

enum class Precision : std::uint32_t { f32 = 0, f16 = 1 };
constexpr int kPrecisionCount = 2;
enum PayloadChannels : std::uint32_t {
    kTVector = 1u,
    kSH1 = 2u,
    kVisibility = 4u,
    kZonal = 8u,
    kTl2 = 16u,
    kSH2 = 32u,
    kLayers = 64u,
    kSky = 128u
};
constexpr std::uint32_t kKnownChannels = kTVector | kSH1 | kVisibility | kZonal | kTl2 | kSH2 | kLayers | kSky;
constexpr std::uint32_t kSH2Scalars = std::uint32_t(kTl2Quantised);       // the sh2 channel's scalars
constexpr std::uint32_t kVisibilityBlockBytes = 6 + kVisibilityDataBytes; // int16 offset[3], visibility data

struct PayloadHeader {
    char magic[4];         // "TPPL"
    std::uint32_t version; // kPayloadVersion
    std::uint32_t probe_count;
    std::uint32_t precision;         // Precision
    std::uint32_t channels;          // PayloadChannels bits; kTVector always set
    std::uint32_t decode;            // tprobe::Decode of the volume
    float exposure;                  // stored = value * exposure
    float spacing;                   // world units between probes
    std::uint32_t record_stride;     // bytes per record
    std::uint32_t sh1_offset;        // byte offset of SH L1 within a record (0 if absent)
    std::uint32_t visibility_offset; // byte offset of the visibility block within a record (even)
    std::uint32_t levels;            // grids in the file, one per level, 1..kMaxLevels
    std::uint32_t level_ratio;       // spacing ratio between levels (2..4)
    std::uint32_t zonal_offset;      // byte offset of the zonal scalar within a record (0 if absent)
    std::uint32_t tl2_offset;        // byte offset of the 22 tl2 bytes within a record (0 if absent; version 7 on)
    std::uint32_t sh2_offset;        // byte offset of the 21 sh2 scalars within a record (0 if absent; version 8 on)
    // Per level: the lattice coordinates stored at voxel (0,0,0), and a zero word; zero beyond
    // `levels`. |coordinate| < kLevelOriginLimit.
    std::int32_t level_origin[kMaxLevels][4];
};
static_assert(sizeof(PayloadHeader) == 192, "PayloadHeader layout");

// After the records of a payload with the layers channel (version 9 on): a LayerTable
// (runtime_common.hpp), then each record's layers.

// The sky cells: 16 bands of equal height in y (band b: y from 1 - b/8 down to 1 - (b+1)/8) times
// 32 sectors of azimuth atan2(z, x) from 0 (sector s: 2 pi s/32 to 2 pi (s+1)/32), equal solid
// angles; cell = band x 32 + sector.
constexpr int kSkyBands = 16, kSkySectors = 32, kSkyCellCount = kSkyBands * kSkySectors;
constexpr std::uint32_t kSkyBitsBytes = kSkyCellCount / 8; // a record's open cells
// After the layer records of a payload with the sky channel; unaligned in the file (read by memcpy).
struct SkyTable {
    char magic[4];            // "TPSK"
    std::uint32_t layer;      // the environment's layer: an index into the LayerTable
    std::uint32_t cell_count; // kSkyCellCount
    std::uint32_t flags;      // 0
    // The sky the file is lit with, cell by cell: each cell's radiance projected onto SH L2
    // (core/sh.hpp's basis), RGB, integrated over the cell; their sum is the sky's SH L2.
    float cells[kSkyCellCount][9][3];
};
static_assert(sizeof(SkyTable) == 16 + kSkyCellCount * 27 * 4, "SkyTable layout");

// FNV-1a 64; `h` continues a running hash (the bytes hashed so far).
inline std::uint64_t fnv1a64(const unsigned char* p, std::size_t n, std::uint64_t h = 0xcbf29ce484222325ull) {
    for (std::size_t i = 0; i < n; ++i)
        h = (h ^ p[i]) * 0x100000001b3ull;
    return h;
}

// NanoVDB grids must sit on 32-byte boundaries; this copies file bytes into storage that does.
class AlignedBytes {
  public:
    AlignedBytes() = default;
    AlignedBytes(const void* bytes, std::size_t n) { assign(bytes, n); }
    // data() points into storage_, so a copy re-aligns its own storage and a move leaves the
    // source empty.
    AlignedBytes(const AlignedBytes& o) { assign(o.data_, o.size_); }
    AlignedBytes& operator=(const AlignedBytes& o) {
        if (this != &o) assign(o.data_, o.size_);
        return *this;
    }
    AlignedBytes(AlignedBytes&& o) noexcept { swap(o); }
    AlignedBytes& operator=(AlignedBytes&& o) noexcept {
        AlignedBytes moved(std::move(o));
        swap(moved);
        return *this;
    }
    // Copies n bytes (or zero-fills them when bytes is null).
    void assign(const void* bytes, std::size_t n) {
        if (n > (std::size_t(-1) >> 2)) n = 0; // no real file is that large; keeps n + alignment finite
        std::vector<unsigned char> storage(n + NANOVDB_DATA_ALIGNMENT, 0);
        const auto addr = reinterpret_cast<std::uintptr_t>(storage.data());
        unsigned char* data = storage.data() + (NANOVDB_DATA_ALIGNMENT - addr % NANOVDB_DATA_ALIGNMENT) % NANOVDB_DATA_ALIGNMENT;
        if (n && bytes) std::memcpy(data, bytes, n);
        storage_.swap(storage);
        data_ = data;
        size_ = n;
    }
    unsigned char* data() { return data_; }
    const unsigned char* data() const { return data_; }
    std::size_t size() const { return size_; }

  private:
    void swap(AlignedBytes& o) noexcept {
        storage_.swap(o.storage_);
        std::swap(data_, o.data_);
        std::swap(size_, o.size_);
    }
    std::vector<unsigned char> storage_;
    unsigned char* data_ = nullptr;
    std::size_t size_ = 0;
};

class Volume {
  public:
    using GridT = nanovdb::NanoGrid<std::uint32_t>;

    Status load(const void* data, std::size_t size);
    bool loaded() const { return grid_ != nullptr; }
    std::uint32_t probe_count() const { return payload_ ? payload_->probe_count : 0; }
    float spacing() const { return payload_ ? payload_->spacing : 0.0f; } // level 0's
    int levels() const { return levels_; }
    float level_spacing(int level) const { return level >= 0 && level < levels_ ? spacing_[level] : 0.0f; }
    bool has_sh1() const { return payload_ && (payload_->channels & kSH1); }
    bool has_zonal() const { return payload_ && (payload_->channels & kZonal); }
    bool has_tl2() const { return payload_ && (payload_->channels & kTl2); }
    bool has_sh2() const { return payload_ && (payload_->channels & kSH2); }
    // Light-group layers (SampleOptions::layer_weights): how many, and layer g's name (a
    // NUL-terminated copy, "" outside 0..layer_count()-1).
    int layer_count() const { return layers_ ? int(layers_->layer_count) : 0; }
    const char* layer_name(int g) const { return g >= 0 && g < layer_count() ? layer_names_[g] : ""; }
    bool layers_complete() const { return layers_ && (layers_->flags & kLayersComplete); }
    // The sky visibility (the sky channel): whether the file has it, the environment's layer
    // (-1 without), whether record `index` sees sky cell `cell` directly, and cell `cell` of the
    // sky the file is lit with (SkyTable::cells; zeros without).
    bool has_sky() const { return sky_ != nullptr; }
    int sky_layer() const { return sky_ ? int(sky_layer_) : -1; }
    bool sky_open(std::uint32_t index, int cell) const {
        return sky_ && index < payload_->probe_count && cell >= 0 && cell < kSkyCellCount &&
               ((sky_bits_[std::size_t(index) * kSkyBitsBytes + std::size_t(cell >> 3)] >> (cell & 7)) & 1u) != 0;
    }
    void sky_cell(int cell, float out[9][3]) const {
        if (sky_ && cell >= 0 && cell < kSkyCellCount)
            std::memcpy(out, sky_ + offsetof(SkyTable, cells) + std::size_t(cell) * 27 * sizeof(float), 27 * sizeof(float));
        else
            std::memset(out, 0, 27 * sizeof(float));
    }
    // The bytes of record `index` and, 4 bytes before the same offsets, of its layer g
    // (PayloadHeader's offsets apply to both), and of the sky table: for tools that rewrite a copy
    // of a payload (runtime_sky.hpp). Null out of range.
    const unsigned char* record_bytes(std::uint32_t index) const {
        return payload_ && index < payload_->probe_count ? records_ + std::size_t(index) * payload_->record_stride : nullptr;
    }
    const unsigned char* layer_record_bytes(std::uint32_t index, int g) const {
        return payload_ && index < payload_->probe_count && g >= 0 && g < layer_count() ? layer_record(index, g) : nullptr;
    }
    const unsigned char* sky_table_bytes() const { return sky_; }
    const PayloadHeader* payload() const { return payload_; }
    const GridT* grid() const { return grid_; } // level 0's
    const GridT* level_grid(int level) const { return level >= 0 && level < levels_ ? grids_[level] : nullptr; }
    // FNV-1a 64 of the scene the volume was baked from (tprobe::Scene::hash), 0 where unknown: a
    // tool pairing the volume with a scene checks it.
    std::uint64_t scene_hash() const { return scene_hash_; }

    // RGB irradiance (W m^-2) at world position p for unit normal n. Returns false (and black) where
    // no valid probe surrounds the point, and for a non-finite point or a zero or non-finite normal.
    bool sample(const float p[3], const float n[3], float rgb[3], const SampleOptions& o = SampleOptions{}) const;
    // sample() for `count` points (xyz triples in `positions` and `normals`, rgb triples out);
    // returns how many had an answer.
    std::size_t sample_many(const float* positions, const float* normals, std::size_t count, float* rgb,
                            const SampleOptions& o = SampleOptions{}) const;
    // The RGB SH L2 radiance coefficients (core/sh.hpp's basis and order) from which the sh2
    // decode reconstructs sample()'s irradiance at p for normal n: each probe's 27 coefficients
    // (its sh2 scalars, else its tl2 bytes decoded) blended with the lookup's weights, back to RGB.
    // For an engine's own SH L2 probes, or a dense grid of them. False (and zeros) where sample()
    // has no answer, for the same inputs, and on a file with neither sh2 scalars nor tl2 bytes.
    bool sample_sh2_coefficients(const float p[3], const float n[3], float sh[9][3], const SampleOptions& o = SampleOptions{}) const;
    // The GGX lobe's outgoing radiance (W m^-2 sr^-1) at p with normal n towards `view` (from the
    // point to the eye; need not be unit): the probes blended as sample() blends them, then
    // reconstructed by o.specular (core/specular.hpp, docs/specular.md). roughness is perceptual
    // (alpha = roughness^2) and F0 per channel, both clamped to [0, 1]; a glTF material's
    // specular term is this with F0 = mix(0.04, base colour, metallic). The first call builds the
    // lobe's table (specular::specular_table(), about 0.4 s once per process). False (and black)
    // where sample() has no answer and for a zero or non-finite view, roughness or F0.
    bool sample_specular(const float p[3], const float n[3], const float view[3], float roughness, const float f0[3], float rgb[3],
                         const SampleOptions& o = SampleOptions{}) const;

  private:
    float sample_level(int level, const Vec3f& surface, const Vec3f& n, const SampleOptions& o, LookupWeights& lw) const;
    bool read_record(std::uint32_t index, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const;
    bool read_tl2(std::uint32_t index, float ycc[3][9]) const; // the 27 coefficients (core/tl2.hpp)
    bool read_sh2(std::uint32_t index, float ycc[3][9]) const; // the 27 coefficients: T-vector and sh2 scalars
    // The same, from the bytes of a record or, 4 bytes before it, a layer record (flags unread).
    void read_scalars(const unsigned char* r, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const;
    void read_tl2_at(const unsigned char* r, float ycc[3][9]) const;
    void read_sh2_at(const unsigned char* r, float ycc[3][9]) const;
    // Record `index` (valid) and its layers blended with o's layer weights: the record's weight
    // and each layer's (LayerTable::flags), false where there are no weights.
    bool weighted(const SampleOptions& o, float& record_weight, float layer_weight[kMaxLayers]) const;
    const unsigned char* layer_record(std::uint32_t index, int g) const { // minus 4: offsets as a record's
        return layer_records_ + (std::size_t(index) * layers_->layer_count + std::size_t(g)) * layers_->layer_stride - 4;
    }
    bool valid_record(std::uint32_t index) const;
    // read_record and read_tl2/read_sh2 (sh2 set) blended with weighted()'s weights.
    bool read_weighted(std::uint32_t index, float record_weight, const float* layer_weight, TVectorf& t, SHL1RGB<float>* sh,
                       float* zonal) const;
    bool read_weighted_ycc(std::uint32_t index, float record_weight, const float* layer_weight, bool sh2, float ycc[3][9]) const;
    bool view(std::uint32_t grid_value, std::int32_t i, std::int32_t j, std::int32_t k, float h, ProbeView& v) const;
    const GridT* grids_[kMaxLevels] = {};
    float spacing_[kMaxLevels] = {};
    nanovdb::Coord origin_[kMaxLevels] = {}; // PayloadHeader::level_origin
    int levels_ = 0;
    const GridT* grid_ = nullptr;
    const PayloadHeader* payload_ = nullptr;
    const unsigned char* records_ = nullptr;
    const LayerTable* layers_ = nullptr;
    const unsigned char* layer_records_ = nullptr;
    const unsigned char* sky_ = nullptr; // the SkyTable's bytes, then the records' open cells
    const unsigned char* sky_bits_ = nullptr;
    std::uint32_t sky_layer_ = 0;
    char layer_names_[kMaxLayers][kLayerNameBytes + 1] = {};
    float inv_exposure_ = 1.0f; // 1 / payload exposure, once per load rather than per record
    std::uint64_t scene_hash_ = 0;
};

// ------------------------------------------------------------------------------------------------
// Implementation

namespace detail {

inline bool in_range(const unsigned char* base, std::size_t size, const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    return c >= base && n <= size && std::size_t(c - base) <= size - n;
}

// Offset `from + delta` inside [0, size - n], computed in integers: a forged delta must never form
// an out-of-bounds pointer (that alone is UB), and NanoVDB nodes must keep their 32-byte alignment.
inline bool offset_in(std::size_t from, std::int64_t delta, std::size_t n, std::size_t size, std::size_t& out, std::size_t align = 1) {
    if (delta < 0 ? std::uint64_t(-(delta + 1)) + 1 > from : std::uint64_t(delta) > size) return false;
    const std::size_t at = delta < 0 ? from - std::size_t(std::uint64_t(-(delta + 1)) + 1) : from + std::size_t(delta);
    if (n > size || at > size - n || at % align != 0) return false;
    out = at;
    return true;
}

// Checks that every child offset of every node lands on a node of the next level. All offsets are
// byte offsets from `base` (the grid), so nothing is dereferenced before it is known to be inside.
template <typename GridT> bool validate_tree(const unsigned char* base, std::size_t size) {
    using TreeT = typename GridT::TreeType;
    using RootT = typename TreeT::RootType;
    using UpperT = typename RootT::ChildNodeType;
    using LowerT = typename UpperT::ChildNodeType;
    using LeafT = typename LowerT::ChildNodeType;
    constexpr std::size_t A = NANOVDB_DATA_ALIGNMENT;
    const std::size_t tree = sizeof(nanovdb::GridData); // the tree header follows the grid header
    if (tree > size || sizeof(TreeT) > size - tree) return false;
    const auto* td = reinterpret_cast<const nanovdb::TreeData<3>*>(base + tree);
    std::size_t starts[3];
    const std::size_t sizes[3] = {sizeof(LeafT), sizeof(LowerT), sizeof(UpperT)};
    for (int l = 0; l < 3; ++l) {
        const std::uint64_t count = td->mNodeCount[l];
        if (count > size / sizes[l]) return false;
        if (td->mNodeOffset[l] > size ||
            !offset_in(tree, std::int64_t(td->mNodeOffset[l]), std::size_t(count) * sizes[l], size, starts[l], A))
            return false;
    }
    auto is_node = [&](int level, std::size_t from, std::int64_t delta) {
        std::size_t at;
        if (!offset_in(from, delta, sizes[level], size, at, A) || at < starts[level]) return false;
        const std::size_t off = at - starts[level];
        return off % sizes[level] == 0 && off / sizes[level] < td->mNodeCount[level];
    };
    std::size_t root;
    if (td->mNodeOffset[3] > size || !offset_in(tree, std::int64_t(td->mNodeOffset[3]), sizeof(RootT), size, root, A)) return false;
    const auto* rd = reinterpret_cast<const RootT*>(base + root)->data();
    const std::uint32_t tiles = rd->mTableSize;
    using Tile = typename RootT::DataType::Tile;
    if (tiles > size / sizeof(Tile) || sizeof(RootT) + std::size_t(tiles) * sizeof(Tile) > size - root) return false;
    for (std::uint32_t t = 0; t < tiles; ++t) {
        const auto* tile = rd->tile(t);
        if (tile->child != 0 && !is_node(2, root, tile->child)) return false;
    }
    for (std::uint32_t u = 0; u < td->mNodeCount[2]; ++u) {
        const std::size_t at = starts[2] + std::size_t(u) * sizeof(UpperT);
        const auto* node = reinterpret_cast<const UpperT*>(base + at)->data();
        for (std::uint32_t n = 0; n < UpperT::SIZE; ++n)
            if (node->mChildMask.isOn(n) && !is_node(1, at, node->mTable[n].child)) return false;
    }
    for (std::uint32_t l = 0; l < td->mNodeCount[1]; ++l) {
        const std::size_t at = starts[1] + std::size_t(l) * sizeof(LowerT);
        const auto* node = reinterpret_cast<const LowerT*>(base + at)->data();
        for (std::uint32_t n = 0; n < LowerT::SIZE; ++n)
            if (node->mChildMask.isOn(n) && !is_node(0, at, node->mTable[n].child)) return false;
    }
    return true;
}

} // namespace detail

inline Status Volume::load(const void* data, std::size_t size) {
    grid_ = nullptr;
    levels_ = 0;
    payload_ = nullptr;
    records_ = nullptr;
    layers_ = nullptr;
    layer_records_ = nullptr;
    sky_ = sky_bits_ = nullptr;
    const auto* bytes = static_cast<const unsigned char*>(data);
    if (!data || size < sizeof(FileHeader)) return Status::too_small;
    FileHeader h;
    std::memcpy(&h, bytes, sizeof h);
    if (std::memcmp(h.magic, "TPROBENV", 8) != 0) return Status::bad_magic;
    if (h.version > kFormatVersion) return Status::newer_version;
    if (h.version < kOldestReadableVersion && h.version >= 1) return Status::older_version;
    if (h.version < kOldestReadableVersion || h.header_size != sizeof(FileHeader) || h.grid_offset < sizeof(FileHeader) ||
        h.grid_offset % NANOVDB_DATA_ALIGNMENT != 0 || h.grid_size < sizeof(GridT) + sizeof(typename GridT::TreeType))
        return Status::bad_header;
    if (h.grid_offset > size || h.grid_size > size - h.grid_offset) return Status::truncated;
    const unsigned char* g = bytes + h.grid_offset;
    const std::size_t gsize = std::size_t(h.grid_size);
    if (reinterpret_cast<std::uintptr_t>(g) % NANOVDB_DATA_ALIGNMENT != 0) return Status::bad_header; // caller's buffer alignment
#ifndef TPROBE_RT_FUZZING // the fuzzer skips the checksum so its mutations reach the structural checks
    if (fnv1a64(g, gsize) != h.checksum) return Status::checksum;
#endif
    const auto* gd = reinterpret_cast<const nanovdb::GridData*>(g);
    if (gd->mMagic != NANOVDB_MAGIC_NUMBER || gd->mVersion.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER ||
        gd->mGridType != nanovdb::GridType::UInt32 || gd->mGridSize > h.grid_size || gd->mGridSize % NANOVDB_DATA_ALIGNMENT != 0 ||
        gd->mBlindMetadataCount != 1)
        return Status::bad_grid;
    // The header is outside the checksum: each of its words must agree with what it describes.
    if (h.nanovdb_version != gd->mVersion.id() || h.reserved[0] != 0 || h.reserved[1] != 0 || h.reserved[2] != 0) return Status::bad_header;
    const auto* grid = reinterpret_cast<const GridT*>(g);
    if (!detail::validate_tree<GridT>(g, std::size_t(gd->mGridSize))) return Status::bad_tree;
    // The payload: one blind-data block.
    std::size_t meta_at, pl_at;
    if (!detail::offset_in(0, gd->mBlindMetadataOffset, sizeof(nanovdb::GridBlindMetaData), gsize, meta_at, NANOVDB_DATA_ALIGNMENT))
        return Status::bad_payload;
    const auto* meta = reinterpret_cast<const nanovdb::GridBlindMetaData*>(g + meta_at);
    if (!detail::offset_in(meta_at, meta->mByteOffset, sizeof(PayloadHeader), gsize, pl_at, 4)) return Status::bad_payload;
    const unsigned char* pl = g + pl_at;
    const auto* ph = reinterpret_cast<const PayloadHeader*>(pl);
    // The payload's version is the file's; a version-5 payload has no zonal channel and no decode
    // that needs it. Version 7's tl2 bytes scale both chromas alike: another layout.
    if (std::memcmp(ph->magic, "TPPL", 4) == 0 && ph->version == 7 && h.version == 7 && (ph->channels & kTl2)) return Status::older_version;
    if (std::memcmp(ph->magic, "TPPL", 4) != 0 || ph->version != h.version || !(ph->channels & kTVector) || !(ph->channels & kVisibility) ||
        (ph->channels & ~kKnownChannels) ||
        (ph->version < 6 && ((ph->channels & kZonal) || ph->decode >= std::uint32_t(Decode::hallucinated))) ||
        (ph->decode == std::uint32_t(Decode::tz) && !(ph->channels & kZonal)) ||
        (ph->version < 7 && ((ph->channels & kTl2) || ph->tl2_offset != 0 || ph->decode >= std::uint32_t(Decode::tl2))) ||
        (ph->decode == std::uint32_t(Decode::tl2) && !(ph->channels & kTl2)) ||
        (ph->version < 8 && ((ph->channels & kSH2) || ph->decode >= std::uint32_t(Decode::sh2))) ||
        (!(ph->channels & kSH2) && ph->sh2_offset != 0) || (ph->decode == std::uint32_t(Decode::sh2) && !(ph->channels & kSH2)) ||
        (ph->version < 9 && (ph->channels & kLayers)) || ph->precision > 1 || (ph->precision == 0 && ph->exposure != 1.0f) ||
        ph->decode >= std::uint32_t(kDecodeCount) || !(ph->spacing > 0) || !std::isfinite(ph->spacing) || !(ph->exposure > 0) ||
        !std::isfinite(ph->exposure) || ph->levels < 1 || ph->levels > std::uint32_t(kMaxLevels) || ph->level_ratio < 2 ||
        ph->level_ratio > 4 || ph->probe_count >= kPlacedInvalid)
        return Status::bad_payload;
    for (std::uint32_t l = 0; l < ph->levels; ++l)
        for (int k = 0; k < 3; ++k)
            if (!(ph->level_origin[l][k] > -kLevelOriginLimit && ph->level_origin[l][k] < kLevelOriginLimit)) return Status::bad_payload;
    const std::uint32_t scalar = ph->precision == 0 ? 4 : 2;
    const std::uint32_t need = 4 + 6 * scalar + ((ph->channels & kSH1) ? 12 * scalar : 0) + ((ph->channels & kZonal) ? scalar : 0) +
                               ((ph->channels & kSH2) ? kSH2Scalars * scalar : 0);
    if (ph->record_stride < need || ph->record_stride % 4 != 0 ||
        ((ph->channels & kSH1) && (ph->sh1_offset < 4 + 6 * scalar || ph->sh1_offset + 12 * scalar > ph->record_stride)) ||
        ph->visibility_offset < 4 + 6 * scalar || ph->visibility_offset % 2 != 0 || ph->visibility_offset > ph->record_stride ||
        ph->record_stride - ph->visibility_offset < kVisibilityBlockBytes ||
        ((ph->channels & kSH1) && ph->visibility_offset < ph->sh1_offset + 12 * scalar &&
         ph->visibility_offset + kVisibilityBlockBytes > ph->sh1_offset))
        return Status::bad_payload;
    // The zonal scalar: inside the record, after the T-vector, overlapping neither SH L1 nor the
    // visibility block.
    const auto overlaps = [](std::uint32_t a, std::uint32_t an, std::uint32_t b, std::uint32_t bn) { return a < b + bn && b < a + an; };
    if ((ph->channels & kZonal) &&
        (ph->zonal_offset < 4 + 6 * scalar || ph->zonal_offset % scalar != 0 || ph->zonal_offset > ph->record_stride - scalar ||
         ((ph->channels & kSH1) && overlaps(ph->zonal_offset, scalar, ph->sh1_offset, 12 * scalar)) ||
         overlaps(ph->zonal_offset, scalar, ph->visibility_offset, kVisibilityBlockBytes)))
        return Status::bad_payload;
    // The tl2 bytes: inside the record, after the T-vector, overlapping no other block.
    if ((ph->channels & kTl2) && (ph->tl2_offset < 4 + 6 * scalar || ph->tl2_offset > ph->record_stride - std::uint32_t(kTl2Bytes) ||
                                  ((ph->channels & kSH1) && overlaps(ph->tl2_offset, kTl2Bytes, ph->sh1_offset, 12 * scalar)) ||
                                  ((ph->channels & kZonal) && overlaps(ph->tl2_offset, kTl2Bytes, ph->zonal_offset, scalar)) ||
                                  overlaps(ph->tl2_offset, kTl2Bytes, ph->visibility_offset, kVisibilityBlockBytes)))
        return Status::bad_payload;
    // The sh2 scalars: inside the record, after the T-vector, aligned to the scalar size,
    // overlapping no other block.
    const std::uint32_t sh2_bytes = kSH2Scalars * scalar;
    if ((ph->channels & kSH2) && (ph->sh2_offset < 4 + 6 * scalar || ph->sh2_offset % scalar != 0 || ph->record_stride < sh2_bytes ||
                                  ph->sh2_offset > ph->record_stride - sh2_bytes ||
                                  ((ph->channels & kSH1) && overlaps(ph->sh2_offset, sh2_bytes, ph->sh1_offset, 12 * scalar)) ||
                                  ((ph->channels & kZonal) && overlaps(ph->sh2_offset, sh2_bytes, ph->zonal_offset, scalar)) ||
                                  ((ph->channels & kTl2) && overlaps(ph->sh2_offset, sh2_bytes, ph->tl2_offset, kTl2Bytes)) ||
                                  overlaps(ph->sh2_offset, sh2_bytes, ph->visibility_offset, kVisibilityBlockBytes)))
        return Status::bad_payload;
    if (std::uint64_t(ph->probe_count) * ph->record_stride > gsize ||
        !detail::in_range(g, gsize, pl + sizeof(PayloadHeader), std::size_t(ph->probe_count) * ph->record_stride))
        return Status::bad_payload;
    // The layer table and the layer records after the records.
    const unsigned char* records_end = pl + sizeof(PayloadHeader) + std::size_t(ph->probe_count) * ph->record_stride;
    std::uint64_t layer_bytes = 0;
    const LayerTable* table = nullptr;
    if (ph->channels & kLayers) {
        if (!detail::in_range(g, gsize, records_end, sizeof(LayerTable))) return Status::bad_payload;
        table = reinterpret_cast<const LayerTable*>(records_end);
        const std::uint32_t lstride = (ph->visibility_offset - 4 + scalar - 1) / scalar * scalar;
        if (!detail::layer_table_ok(*table, lstride)) return Status::bad_payload;
        const std::uint64_t n = std::uint64_t(ph->probe_count) * table->layer_count;
        if (n > gsize / lstride) return Status::bad_payload;
        layer_bytes = sizeof(LayerTable) + n * lstride;
        if (!detail::in_range(g, gsize, records_end + sizeof(LayerTable), std::size_t(n * lstride))) return Status::bad_payload;
    }
    // The sky table and the records' open cells after the layers.
    const unsigned char* sky = nullptr;
    std::uint64_t sky_bytes = 0;
    std::uint32_t sky_head[4] = {}; // SkyTable's magic, layer, cell_count, flags
    if (ph->channels & kSky) {
        sky = records_end + layer_bytes;
        sky_bytes = sizeof(SkyTable) + std::uint64_t(ph->probe_count) * kSkyBitsBytes;
        if (!table || !detail::in_range(g, gsize, sky, std::size_t(sky_bytes))) return Status::bad_payload;
        std::memcpy(sky_head, sky, sizeof sky_head);
        if (std::memcmp(sky, "TPSK", 4) != 0 || sky_head[1] >= table->layer_count || sky_head[2] != std::uint32_t(kSkyCellCount) ||
            sky_head[3] != 0)
            return Status::bad_payload;
        for (std::size_t k = 0; k < std::size_t(kSkyCellCount) * 27; ++k) {
            float x;
            std::memcpy(&x, sky + offsetof(SkyTable, cells) + k * sizeof(float), sizeof x);
            if (!std::isfinite(x)) return Status::bad_payload;
        }
    }
    if (meta->mElementCount !=
        std::uint64_t(sizeof(PayloadHeader)) + std::uint64_t(ph->probe_count) * ph->record_stride + layer_bytes + sky_bytes)
        return Status::bad_payload;
    // Levels 1.. follow grid 0 back to back, each a UInt32 grid of its own without blind data; the
    // grids fill grid_size exactly.
    const GridT* grids[kMaxLevels] = {grid};
    std::size_t at = std::size_t(gd->mGridSize);
    for (std::uint32_t l = 1; l < ph->levels; ++l) {
        if (gsize - at < sizeof(GridT) + sizeof(typename GridT::TreeType)) return Status::bad_grid;
        const auto* ld = reinterpret_cast<const nanovdb::GridData*>(g + at);
        if (ld->mMagic != NANOVDB_MAGIC_NUMBER || ld->mVersion.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER ||
            ld->mGridType != nanovdb::GridType::UInt32 || ld->mGridSize > gsize - at || ld->mGridSize % NANOVDB_DATA_ALIGNMENT != 0 ||
            ld->mBlindMetadataCount != 0)
            return Status::bad_grid;
        if (!detail::validate_tree<GridT>(g + at, std::size_t(ld->mGridSize))) return Status::bad_tree;
        grids[l] = reinterpret_cast<const GridT*>(g + at);
        at += std::size_t(ld->mGridSize);
    }
    if (at != gsize) return Status::bad_grid;
    for (std::uint32_t l = 0; l < ph->levels; ++l) {
        grids_[l] = grids[l], spacing_[l] = tprobe::level_spacing(ph->spacing, int(ph->level_ratio), int(l));
        origin_[l] = nanovdb::Coord(ph->level_origin[l][0], ph->level_origin[l][1], ph->level_origin[l][2]);
    }
    levels_ = int(ph->levels);
    grid_ = grid;
    payload_ = ph;
    records_ = pl + sizeof(PayloadHeader);
    if (table) {
        layers_ = table;
        layer_records_ = records_end + sizeof(LayerTable);
        for (int l = 0; l < kMaxLayers; ++l) {
            std::memcpy(layer_names_[l], table->names[l], kLayerNameBytes);
            layer_names_[l][kLayerNameBytes] = 0;
        }
    }
    if (sky) sky_ = sky, sky_bits_ = sky + sizeof(SkyTable), sky_layer_ = sky_head[1];
    inv_exposure_ = 1.0f / ph->exposure;
    scene_hash_ = std::uint64_t(h.scene_hash[0]) | std::uint64_t(h.scene_hash[1]) << 32;
    return Status::ok;
}

inline bool Volume::valid_record(std::uint32_t index) const {
    if (index >= payload_->probe_count) return false; // a leaf value that points past the payload
    std::uint32_t flags;
    std::memcpy(&flags, records_ + std::size_t(index) * payload_->record_stride, 4);
    return (flags & 1u) != 0;
}

inline void Volume::read_scalars(const unsigned char* r, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const {
    float v[20];                    // 18 used; the SSE half decoder writes 4 at a time
    if (payload_->precision == 0) { // float32: exposure is 1
        std::memcpy(v, r + 4, 6 * sizeof(float));
        if (sh) std::memcpy(v + 6, r + payload_->sh1_offset, 12 * sizeof(float));
    } else {
        const float inv = inv_exposure_;
#if defined(__SSE2__)
        // Straight from the record (6 halves = 8 + 4 bytes, SH L1's 12 = 3 x 8, all inside it):
        // staging them in a local array first stalls store-to-load forwarding.
        std::uint32_t last2;
        std::memcpy(&last2, r + 12, 4);
        detail::half4_to_float_sse(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(r + 4)), inv, v);
        detail::half4_to_float_sse(_mm_cvtsi32_si128(int(last2)), inv, v + 4);
        if (sh)
            for (int k = 0; k < 3; ++k)
                detail::half4_to_float_sse(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(r + payload_->sh1_offset + 8 * k)), inv,
                                           v + 6 + 4 * k);
#else
        std::uint16_t hb[18];
        std::memcpy(hb, r + 4, 6 * sizeof(std::uint16_t));
        if (sh) std::memcpy(hb + 6, r + payload_->sh1_offset, 12 * sizeof(std::uint16_t));
        for (int k = 0, n = sh ? 18 : 6; k < n; ++k)
            v[k] = half_bits_to_float(hb[k]) * inv;
#endif
    }
    t = TVectorf{{v[0], v[1], v[2]}, v[3], v[4], v[5]};
    if (zonal) {
        if (payload_->precision == 0)
            std::memcpy(zonal, r + payload_->zonal_offset, sizeof(float));
        else {
            std::uint16_t hz;
            std::memcpy(&hz, r + payload_->zonal_offset, sizeof hz);
            *zonal = half_bits_to_float(hz) * inv_exposure_;
        }
    }
    if (sh)
        for (int c = 0; c < 4; ++c)
            sh->c[c] = Vec3f{v[6 + 3 * c], v[7 + 3 * c], v[8 + 3 * c]};
}

inline void Volume::read_tl2_at(const unsigned char* r, float ycc[3][9]) const {
    TVectorf t;
    read_scalars(r, t, nullptr, nullptr);
    decode_tl2(t, r + payload_->tl2_offset, ycc);
}

inline void Volume::read_sh2_at(const unsigned char* r, float ycc[3][9]) const {
    TVectorf t;
    read_scalars(r, t, nullptr, nullptr);
    float s[kSH2Scalars];
    if (payload_->precision == 0)
        std::memcpy(s, r + payload_->sh2_offset, sizeof s);
    else {
        std::uint16_t hb[kSH2Scalars];
        std::memcpy(hb, r + payload_->sh2_offset, sizeof hb);
        for (std::uint32_t k = 0; k < kSH2Scalars; ++k)
            s[k] = half_bits_to_float(hb[k]) * inv_exposure_;
    }
    sh2_coefficients(t, s, ycc);
}

inline bool Volume::weighted(const SampleOptions& o, float& record_weight, float layer_weight[kMaxLayers]) const {
    if (o.layer_weight_count == 0) return false;
    const detail::LayerBlend b = detail::layer_blend(o, layer_count(), layers_complete());
    record_weight = b.record;
    for (int g = 0; g < layer_count(); ++g)
        layer_weight[g] = b.layer[g];
    return true;
}

inline bool Volume::read_weighted(std::uint32_t index, float record_weight, const float* layer_weight, TVectorf& t, SHL1RGB<float>* sh,
                                  float* zonal) const {
    if (!valid_record(index)) return false;
    t = TVectorf{};
    if (sh) *sh = SHL1RGB<float>{};
    if (zonal) *zonal = 0;
    auto add = [&](const unsigned char* r, float w) {
        TVectorf pt;
        SHL1RGB<float> ps;
        float pz = 0;
        read_scalars(r, pt, sh ? &ps : nullptr, zonal ? &pz : nullptr);
        accumulate(t, pt, w);
        if (zonal) *zonal += pz * w;
        if (sh)
            for (int c = 0; c < 4; ++c)
                sh->c[c] += ps.c[c] * w;
    };
    if (record_weight != 0) add(records_ + std::size_t(index) * payload_->record_stride, record_weight);
    for (int g = 0; g < layer_count(); ++g)
        add(layer_record(index, g), layer_weight[g]);
    return true;
}

inline bool Volume::read_weighted_ycc(std::uint32_t index, float record_weight, const float* layer_weight, bool sh2,
                                      float ycc[3][9]) const {
    if (!valid_record(index)) return false;
    for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 9; ++i)
            ycc[c][i] = 0.0f;
    auto add = [&](const unsigned char* r, float w) {
        float p[3][9];
        if (sh2)
            read_sh2_at(r, p);
        else
            read_tl2_at(r, p);
        for (int c = 0; c < 3; ++c)
            for (int i = 0; i < 9; ++i)
                ycc[c][i] += p[c][i] * w;
    };
    if (record_weight != 0) add(records_ + std::size_t(index) * payload_->record_stride, record_weight);
    for (int g = 0; g < layer_count(); ++g)
        add(layer_record(index, g), layer_weight[g]);
    return true;
}

inline bool Volume::read_record(std::uint32_t index, TVectorf& t, SHL1RGB<float>* sh, float* zonal) const {
    if (!valid_record(index)) return false;
    read_scalars(records_ + std::size_t(index) * payload_->record_stride, t, sh, zonal);
    return true;
}

inline bool Volume::read_tl2(std::uint32_t index, float ycc[3][9]) const {
    if (!valid_record(index)) return false;
    read_tl2_at(records_ + std::size_t(index) * payload_->record_stride, ycc);
    return true;
}

inline bool Volume::read_sh2(std::uint32_t index, float ycc[3][9]) const {
    if (!valid_record(index)) return false;
    read_sh2_at(records_ + std::size_t(index) * payload_->record_stride, ycc);
    return true;
}

// The 8 grid values of the cell whose corner 0 is voxel `at` of `grid`. Two thirds of lookups
// have all 8 corners inside one 8^3 leaf: find that leaf once and read its values directly;
// otherwise ask the accessor per corner. False where the cell lies in one leaf's block and there
// is no leaf (no probe anywhere in the block): the lookup answers nothing there; the values are
// then the accessor's (the presence reads them so).
namespace detail {
template <typename GridT, typename Accessor> inline bool read_cell_values(Accessor& acc, const nanovdb::Coord& at, std::uint32_t index[8]) {
    using LeafT = typename GridT::TreeType::LeafNodeType;
    bool leaf_found = true;
    if ((at[0] & 7) != 7 && (at[1] & 7) != 7 && (at[2] & 7) != 7) {
        const LeafT* leaf = acc.probeLeaf(at);
        if (leaf) {
            const std::uint32_t first = LeafT::CoordToOffset(at);
            for (int c = 0; c < 8; ++c)
                index[c] = leaf->getValue(first + std::uint32_t(((c & 1) << 6) | (((c >> 1) & 1) << 3) | ((c >> 2) & 1)));
            return true;
        }
        leaf_found = false;
    }
    for (int c = 0; c < 8; ++c)
        index[c] = acc.getValue(at + nanovdb::Coord(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    return leaf_found;
}
} // namespace detail

// One level's part of a lookup (query.cpp's lookup_level, operation for operation): its presence
// at the point (level_presence) and its normalised weights; 0 when it has no placed corner there
// or no valid probe to blend. The surface presence reads the unbiased cell's corners; where the
// biased point lands in the same cell (the common case) the lookup takes its values and views
// from there, and the visibility test the planes the presence read for each corner (the same
// cone of the same probe: the lifted point is 0.02 spacings from the surface point).
inline float Volume::sample_level(int level, const Vec3f& surface, const Vec3f& n, const SampleOptions& o_in, LookupWeights& lw) const {
    const GridT* grid = grids_[level];
    const float h = spacing_[level];
    const nanovdb::Coord origin = origin_[level];
    auto acc = grid->getAccessor();
    // The surface tools in proportion to the presence of a surface under the point (visibility.hpp).
    float sigma = 1.0f;
    bool have_cell = false, leaf0 = false; // the unbiased cell's values and views below; its leaf found
    nanovdb::Coord base0;
    std::uint32_t index0[8];
    ProbeView views0[8];
    bool valid0[8];
    OcclusionCone cones[8];
    if (uses_surface_tools(o_in)) {
        const Vec3f g0 = surface / h;
        const float fx0 = std::floor(g0.x), fy0 = std::floor(g0.y), fz0 = std::floor(g0.z);
        if (std::fabs(fx0) < 0x1p29f && std::fabs(fy0) < 0x1p29f && std::fabs(fz0) < 0x1p29f) {
            base0 = nanovdb::Coord{int(fx0), int(fy0), int(fz0)};
            leaf0 = detail::read_cell_values<GridT>(acc, base0 - origin, index0);
            for (int c = 0; c < 8; ++c)
                valid0[c] = view(index0[c], base0[0] + (c & 1), base0[1] + ((c >> 1) & 1), base0[2] + ((c >> 2) & 1), h, views0[c]);
            sigma = surface_presence(surface, h, g0.x - fx0, g0.y - fy0, g0.z - fz0, views0, valid0, cones);
            have_cell = true;
        }
    }
    SampleOptions o = o_in;
    if (sigma < 1) o.normal_bias = o_in.normal_bias * sigma;
    const Vec3f p = surface + n * (o.normal_bias * h);
    const Vec3f g = p / h;
    const float fx = std::floor(g.x), fy = std::floor(g.y), fz = std::floor(g.z);
    // Lattice and origin both within 2^29 of 0: the stored coordinates fit in int32. Also NaN.
    if (!(std::fabs(fx) < 0x1p29f && std::fabs(fy) < 0x1p29f && std::fabs(fz) < 0x1p29f)) return 0;
    const nanovdb::Coord base{int(fx), int(fy), int(fz)};
    const nanovdb::Coord at = base - origin; // the voxel of corner 0
    const float tx = g.x - fx, ty = g.y - fy, tz = g.z - fz;
    const bool same = have_cell && base == base0;
    std::uint32_t index[8];
    if (same) {
        if (!leaf0) return 0; // no leaf: no probe anywhere in the block
        for (int c = 0; c < 8; ++c)
            index[c] = index0[c];
    } else if (!detail::read_cell_values<GridT>(acc, at, index)) {
        return 0;
    }
    unsigned placed = 0;
    for (int c = 0; c < 8; ++c)
        placed |= unsigned(index[c] != 0) << c;
    const float presence = level_presence(tx, ty, tz, placed);
    if (!(presence > 0)) return 0;
    const std::int32_t b3[3] = {base[0], base[1], base[2]};
    float wc[8];
    std::uint8_t cut;
    presence_corner_weights(
        sigma, o,
        [&](const SampleOptions& r, float w[8], std::uint8_t& k) {
            detail::lookup_corner_weights(b3, h, p, surface, n, tx, ty, tz, r, w, k);
        },
        wc, cut);
    ProbeView views[8];
    bool present[8];
    if (same)
        for (int c = 0; c < 8; ++c)
            present[c] = wc[c] > 0 && valid0[c], views[c] = views0[c];
    else
        for (int c = 0; c < 8; ++c)
            present[c] = wc[c] > 0 && view(index[c], base[0] + (c & 1), base[1] + ((c >> 1) & 1), base[2] + ((c >> 2) & 1), h, views[c]);
    auto find = [&](std::int32_t i, std::int32_t j, std::int32_t k, ProbeView& v) {
        return view(acc.getValue(nanovdb::Coord(i, j, k) - origin), i, j, k, h, v);
    };
    // The scalar test: decoding the planes from the record's bytes lane by lane costs the 4-lane
    // test (runtime_common.hpp) what it saves; the atlas decodes its table at load instead.
    const CachedVisibilityTest test{cones, have_cell ? 8 : 0};
    if (!resolve_weights(visibility_point(surface, n, h, o), h, wc, views, present, cut, o, find, test, lw)) return 0;
    return presence;
}

inline bool Volume::sample(const float p_in[3], const float n_in[3], float rgb[3], const SampleOptions& o) const {
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!grid_ || !detail::lookup_input_ok(p_in, n_in) || !detail::layer_weights_ok(o, layer_count())) return false;
    const Vec3f n{n_in[0], n_in[1], n_in[2]};
    const Vec3f surface{p_in[0], p_in[1], p_in[2]};
    float rw = 1, lw[kMaxLayers];
    const bool layered = weighted(o, rw, lw);
    const detail::DecodeMode mode =
        detail::decode_mode(o, (payload_->channels & kSH1) != 0, (payload_->channels & kZonal) != 0, payload_->decode,
                            (payload_->channels & kTl2) != 0, (payload_->channels & kSH2) != 0);
    auto level = [&](int l, LookupWeights& w) { return sample_level(l, surface, n, o, w); };
    if (mode.want_sh2 || mode.want_tl2) {
        const bool sh2 = mode.want_sh2;
        auto read = [&](int, std::uint32_t id, float ycc[3][9]) {
            if (layered) return read_weighted_ycc(id, rw, lw, sh2, ycc);
            return sh2 ? read_sh2(id, ycc) : read_tl2(id, ycc);
        };
        return sh2 ? detail::blend_levels_sh2(levels_, n, level, read, rgb) : detail::blend_levels_tl2(levels_, n, level, read, rgb);
    }
    return detail::blend_levels(
        levels_, n, mode.decode, mode.want_sh, mode.want_zonal, level,
        [&](int, std::uint32_t id, TVectorf& t, SHL1RGB<float>* sh, float* zonal) {
            return layered ? read_weighted(id, rw, lw, t, sh, zonal) : read_record(id, t, sh, zonal);
        },
        rgb);
}

inline bool Volume::sample_sh2_coefficients(const float p_in[3], const float n_in[3], float sh[9][3], const SampleOptions& o) const {
    for (int i = 0; i < 9; ++i)
        sh[i][0] = sh[i][1] = sh[i][2] = 0.0f;
    if (!grid_ || !detail::lookup_input_ok(p_in, n_in) || !(has_sh2() || has_tl2()) || !detail::layer_weights_ok(o, layer_count()))
        return false;
    const Vec3f n{n_in[0], n_in[1], n_in[2]};
    const Vec3f surface{p_in[0], p_in[1], p_in[2]};
    float rw = 1, lw[kMaxLayers];
    const bool layered = weighted(o, rw, lw);
    float ycc[3][9];
    const bool answered = detail::blend_coefficients_ycc(
        levels_, [&](int level, LookupWeights& w) { return sample_level(level, surface, n, o, w); },
        [&](int, std::uint32_t id, float c[3][9]) {
            if (layered) return read_weighted_ycc(id, rw, lw, has_sh2(), c);
            return has_sh2() ? read_sh2(id, c) : read_tl2(id, c);
        },
        ycc);
    if (!answered) return false;
    for (int i = 0; i < 9; ++i) {
        const Vec3f rgb = ycocg_to_rgb(BasicYCoCg<float>{ycc[0][i], ycc[1][i], ycc[2][i]});
        sh[i][0] = rgb.x, sh[i][1] = rgb.y, sh[i][2] = rgb.z;
    }
    return true;
}

inline bool Volume::sample_specular(const float p_in[3], const float n_in[3], const float view[3], float roughness, const float f0[3],
                                    float rgb[3], const SampleOptions& o) const {
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!grid_ || !detail::lookup_input_ok(p_in, n_in) || !detail::specular_input_ok(view, roughness, f0) ||
        !detail::layer_weights_ok(o, layer_count()))
        return false;
    const Vec3f n = normalize(Vec3f{n_in[0], n_in[1], n_in[2]}), wo = normalize(Vec3f{view[0], view[1], view[2]});
    const Vec3f surface{p_in[0], p_in[1], p_in[2]};
    float rw = 1, lw[kMaxLayers];
    const bool layered = weighted(o, rw, lw);
    const specular::Method m = detail::specular_method(o, has_sh1(), has_zonal(), has_tl2(), has_sh2());
    const bool sh2 = m == specular::Method::sh2;
    return detail::specular_lookup(
        levels_, m, n, wo, detail::specular_lobe(roughness, f0), [&](int l, LookupWeights& w) { return sample_level(l, surface, n, o, w); },
        [&](int, std::uint32_t id, float c[3][9]) {
            if (layered) return read_weighted_ycc(id, rw, lw, sh2, c);
            return sh2 ? read_sh2(id, c) : read_tl2(id, c);
        },
        [&](int, std::uint32_t id, TVectorf& pt, SHL1RGB<float>* ps, float* pz) {
            return layered ? read_weighted(id, rw, lw, pt, ps, pz) : read_record(id, pt, ps, pz);
        },
        rgb);
}

inline std::size_t Volume::sample_many(const float* positions, const float* normals, std::size_t count, float* rgb,
                                       const SampleOptions& o) const {
    std::size_t answered = 0;
    for (std::size_t i = 0; i < count; ++i)
        answered += sample(positions + 3 * i, normals + 3 * i, rgb + 3 * i, o);
    return answered;
}

inline bool Volume::view(std::uint32_t grid_value, std::int32_t i, std::int32_t j, std::int32_t k, float h, ProbeView& v) const {
    if (grid_value == 0 || grid_value - 1 >= payload_->probe_count) return false;
    const unsigned char* r = records_ + std::size_t(grid_value - 1) * payload_->record_stride;
    std::uint32_t flags;
    std::memcpy(&flags, r, 4);
    if (!(flags & 1u)) return false;
    std::int16_t off[3];
    std::memcpy(off, r + payload_->visibility_offset, sizeof off);
    v.id = grid_value - 1;
    v.position = probe_position(i, j, k, off, h);
    v.free = r + payload_->visibility_offset + sizeof off;
    v.clear = std::uint8_t(flags >> 8);
    return true;
}

} // namespace rt
} // namespace tprobe
