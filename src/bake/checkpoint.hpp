// tprobe: files of finished probe results: bake checkpoints and partial bakes (shards). A probe's
// result depends only on the scene, the settings and its own coordinate (counter-based random
// streams), so such a file is simply which probes are finished and their results; placement is
// re-run when it is read (it is deterministic), and a resumed or merged bake is bit-identical to an
// uninterrupted single-process one.
//
// Layout (little-endian, as written by this build): 8-byte magic ("TPCKPT\0\0" for checkpoints,
// "TPPART\0\0" for partial bakes), u32 version, u32 record size, u64 probe count, u64 key length,
// key bytes (the settings that must match: scene hash, rays, bounces, seed, spacing, levels, level
// ratio, target error, probe count, and with layers their groups' names), u64 label length, label
// bytes ("name value" lines: the shard and what a merge needs to redo the bake), u64 done count,
// probe-count bytes of done flags, then one record per done probe in probe order (kProbeResultBytes:
// T-vector, SH L2, ZH3 zonal, the exact part of the T-vector and its emitters' share, variances,
// sample counts, a u32 of result flags (bit 0: ProbeRecord::emitters_sampled), visibility bits and
// data; then, in a bake with layers, kProbeLayerBytes per light group in layer_names order), and a
// trailing FNV-1a 64 of everything before it. The record size names the layers: kProbeResultBytes
// without them, so a bake without layers writes the bytes it always has, and a reader that knows
// no layers refuses a layered file as another version. Written atomically (temporary + rename): a
// kill mid-write keeps the previous file.
#pragma once

#include "tprobe/bake.hpp" // checkpoint_path
#include "tprobe/probe_volume.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tprobe {

// A probe's traced results, serialised: what bake() computes per probe after placement.
constexpr std::size_t kProbeResultBytes = 3 * sizeof(TVectorf) + sizeof(SHL2RGB<float>) + sizeof(Vec3f) + 3 * sizeof(float) +
                                          2 * sizeof(std::uint32_t) + sizeof(std::uint32_t) + sizeof(std::uint32_t) + kVisibilityDataBytes;
// One light-group layer of a probe (ProbeLayer), serialised.
constexpr std::size_t kProbeLayerBytes = 3 * sizeof(TVectorf) + sizeof(SHL2RGB<float>) + sizeof(float);
// A probe's record in files and messages: its results, then its layers when `vol` has them.
inline std::size_t probe_result_bytes(const ProbeVolume& vol) {
    return kProbeResultBytes + vol.layer_names.size() * kProbeLayerBytes;
}
void append_probe_result(std::string& out, const ProbeVolume& vol, const ProbeRecord& p);
// Restores p (a probe of vol, its layers into its slot) from probe_result_bytes(vol) bytes; false
// when a layer value is NaN or infinite (p's layers are then zero).
bool read_probe_result(const char* in, ProbeVolume& vol, ProbeRecord& p);
// A probe's layers alone (vol.layer_names.size() * kProbeLayerBytes bytes; none without layers).
void append_probe_layers(std::string& out, const ProbeVolume& vol, const ProbeRecord& p);
bool read_probe_layers(const char* in, ProbeVolume& vol, const ProbeRecord& p); // false as read_probe_result

// What differs between two keys (their "name value" fields, ", " apart), for messages: e.g.
// "no layers <a_where>, layers sun,environment <b_where>" ("in the file", "here").
std::string key_difference(const std::string& a, const std::string& b, const std::string& a_where, const std::string& b_where);

enum class ResultsKind { checkpoint, partial };

struct ResultsHeader {
    std::string key, label;
    std::uint64_t probes = 0, done = 0;
    std::uint32_t record_bytes = 0; // probe_result_bytes of the bake that wrote it
};

// Writes the probes of `vol` for which done(i) holds. Throws tprobe::Error naming the file.
void write_results_file(const std::string& path, ResultsKind kind, const std::string& key, const std::string& label, const ProbeVolume& vol,
                        const std::function<bool(std::size_t)>& done);

// Reads a file's header (checksum checked first); throws naming the file when it is not of `kind`,
// corrupt or truncated.
ResultsHeader read_results_header(const std::string& path, ResultsKind kind);

// Restores the file's probes into `vol` (which must have the key's probe count); restore(i) is
// called before probe i is overwritten and returns false to refuse it (the caller throws).
// Returns the header.
ResultsHeader read_results_file(const std::string& path, ResultsKind kind, const std::string& key, ProbeVolume& vol,
                                const std::function<void(std::size_t)>& restored);

// The checkpoint of a bake with checkpoint_dir `dir` (checkpoint_path(dir)).
void write_checkpoint(const std::string& dir, const std::string& key, const ProbeVolume& vol, const std::function<bool(std::size_t)>& done);
// Restores it; returns how many probes (0 when there is none). Throws naming the file when it is
// corrupt, truncated or for other settings.
std::uint64_t read_checkpoint(const std::string& dir, const std::string& key, ProbeVolume& vol,
                              const std::function<void(std::size_t)>& restored);

} // namespace tprobe
