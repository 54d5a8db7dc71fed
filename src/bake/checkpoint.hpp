// tprobe: bake checkpoints. A probe's result depends only on the scene, the settings and its own
// coordinate (counter-based random streams), so a checkpoint is simply which probes are finished
// and their results; a resumed bake traces the rest and is bit-identical to an uninterrupted one.
//
// File DIR/bake.ckpt (written atomically: temporary + rename, so a kill mid-write keeps the
// previous checkpoint): "TPCKPT\0\0", u32 version, u32 record size, u64 probe count, u64 key
// length, key bytes (the settings that must match: scene hash, rays, bounces, seed, spacing,
// target error, probe count), u64 done count, probe-count bytes of done flags, then one record
// per done probe in probe order, and a trailing FNV-1a 64 of everything before it.
#pragma once

#include "tprobe/bake.hpp" // checkpoint_path
#include "tprobe/probe_volume.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace tprobe {

// Writes the done probes of `vol` (done[i] != 0). Throws tprobe::Error naming the file.
void write_checkpoint(const std::string& dir, const std::string& key, const ProbeVolume& vol, const std::vector<std::uint8_t>& done);

// Restores the done probes into `vol` and their flags into `done`; returns how many. Returns 0
// when there is no checkpoint; throws naming the file when it is corrupt, truncated or for other
// settings (key mismatch).
std::uint64_t read_checkpoint(const std::string& dir, const std::string& key, ProbeVolume& vol, std::vector<std::uint8_t>& done);

} // namespace tprobe
