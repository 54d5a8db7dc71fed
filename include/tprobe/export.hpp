// tprobe: export a baked volume to the runtime's .nvdb format (layout in runtime.hpp) and to its
// brick atlas (layout in runtime_atlas.hpp).
// Why an index grid with a payload block rather than value grids: one NanoVDB UInt32 grid gives
// the topology once (8^3 leaves of 4-byte indices), and the payload is stored only for valid
// probes, densely, in one blind-data block; value grids would repeat the sparse topology per channel
// and pay every leaf's 512 slots for each of the 6 to 18 channels.
#pragma once

#include "probe_volume.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace tprobe {

struct ExportOptions {
    bool half = true;   // IEEE half with a power-of-two exposure scale (half.hpp), else float32
    bool zonal = false; // the T-vector's zonal scalar (7 scalars: `tz`)
    bool sh1 = false;   // also store SH L1 RGB (12 scalars) for runtime comparisons
    bool tl2 = true;    // the T-vector's SH L2 colour in 22 quantised bytes (core/tl2.hpp; decode tl2): the default
    bool sh2 = false;   // SH L2 itself: the 21 coefficients beside the T-vector's as scalars (decode sh2; .nvdb only)
    std::string decode; // the file's decode; empty: `tl2` with the tl2 bytes, else `sh2` with the sh2 scalars, else `tz`
                        // with the zonal scalar, else the volume's
    int brick = 4;      // the brick atlas only: probes per brick edge (2, 4 or 8)
    // The light-group layers the .nvdb, the brick atlas and KTX2 store (a volume baked with
    // layers; runtime_common.hpp's LayerTable): with store_layers, those named in `layers` (empty:
    // all of them), else none. The records hold the sum of every layer either way; the engine
    // grids hold that sum alone.
    bool store_layers = true;
    std::vector<std::string> layers;
    // The .nvdb's sky visibility (a volume baked with --sky-visibility whose environment's layer
    // is stored; runtime.hpp's SkyTable): 55 KB a file and 64 bytes a probe, for
    // runtime_sky.hpp's relighting under another sky.
    bool store_sky = true;
};
// The decode written for these options (throws on an unknown name, or a decode without its part:
// `tz` without the zonal scalar, `tl2` without the tl2 bytes, `sh2` without the sh2 scalars).
Decode export_decode(const ProbeVolume& vol, const ExportOptions& opt);
// The decode called `name`; throws tprobe::Error "<what> '<name>' is not one of <the names>".
Decode parse_decode(const std::string& name, const std::string& what);

struct ExportStats {
    std::uint64_t probes = 0, bytes = 0, payload_bytes = 0;
    float exposure = 1.0f;
    Decode decode = kDefaultDecode; // written to the file
    // Per level, finest first: records, and bytes (its index grid plus its records).
    std::vector<std::uint64_t> level_probes, level_bytes;
    std::uint64_t layers = 0, layer_bytes = 0; // light-group layers stored, and their bytes (in payload_bytes)
    std::uint64_t sky_bytes = 0;               // the sky visibility's (in payload_bytes)
};

// Builds the file in memory (exposed for tests and the fuzzer's starting corpus).
std::string export_nanovdb_bytes(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats);
void export_nanovdb(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, ExportStats& stats); // atomic

// The brick atlas (runtime_atlas.hpp): the same probes, channels, decode and exposure as the .nvdb
// exported in half precision with these options (the atlas is always half; `half` is ignored),
// except the sh2 scalars, which the atlas does not carry: with `sh2` set it holds the other
// channels, and a decode of sh2 (e.g. `sh2` alone) is refused with an Error.
struct AtlasStats {
    std::uint64_t probes = 0, bytes = 0, bricks = 0, texels = 0, visibility_entries = 0;
    std::uint64_t layers = 0, layer_bytes = 0; // the light-group layers kept (ExportOptions::layers) and their section's bytes
    float exposure = 1.0f;
    Decode decode = kDefaultDecode;
};
std::string export_atlas_bytes(const ProbeVolume& vol, const ExportOptions& opt, AtlasStats& stats);
void export_atlas(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, AtlasStats& stats); // atomic

// The brick atlas as KTX 2.0 textures in a new folder `dir` (docs/ktx2.md): each texel array as a
// 3D texture in the atlas's 3D layout (RGBA16F as stored, or with `float32` RGBA32F values with
// the exposure divided out), each level's indirection as an R32UI 3D texture, the visibility
// entries and the atlas header as raw files, and volume.json describing them all (version
// kKtx2DescriptorVersion). `dir` must be absent or an empty folder; the files are written beside
// it and moved into place together, so a failed export leaves nothing there.
constexpr int kKtx2DescriptorVersion = 1;
struct Ktx2Stats {
    AtlasStats atlas;
    std::vector<std::string> files; // volume.json last
    std::uint64_t bytes = 0;
};
// zstd_level 1-22: every texture's level Zstandard-supercompressed (KTX2 scheme 2), the same bytes
// for the same volume and level; 0: uncompressed.
void export_ktx2(const ProbeVolume& vol, const std::string& dir, const ExportOptions& opt, bool float32, Ktx2Stats& stats,
                 int zstd_level = 0);

} // namespace tprobe
