// tprobe: the .vdb probe volume file (format version kVolumeFormatVersion).
// One OpenVDB file with one set of grids per probe level. Level 0's grids have the names below,
// level L's the same names with "_level<L>" appended (probe_flags_level1, ...). The grids of a
// level share one linear transform (voxel size = that level's spacing, level 0's times
// probe_level_ratio^L; probe (i,j,k) nominally at world (i,j,k) * spacing); active voxels =
// placed probes:
//   probe_flags      Int32   bit 0 valid, bit 1 relocated (virtual offset applied), bit 2 filled
//                            (invalid; payload dilated from valid neighbours by the denoiser), bit 3
//                            added by lighting-driven refinement (open air), bit 4 the emitters'
//                            direct light seen in penumbra is in the sampled part (ProbeRecord::
//                            emitters_sampled; files without the bit read as false)
//   probe_offset     Vec3s   virtual offset, world units
//   backface_fraction Float  fraction of placement rays that hit back faces
//   visibility       Int32   bit b: segment to neighbour b (NeighbourOffsets order) is free
//   visibility_planes_0 .. visibility_planes_6  Int32  the 26 bytes of lookups' visibility data
//                            (visibility.hpp: a palette of up to 5 planes, a 3-bit palette index
//                            per neighbour direction), byte 4g + b in bits 8b of grid g
//   tvec_v           Vec3s   T-vector v (W m^-2)
//   tvec_ycocg       Vec3s   T-vector (Y, Co, Cg) (W m^-2)
//   sh_c0 .. sh_c8   Vec3s   SH L2 RGB radiance coefficients (L1 = c0..c3)
//   zh3_zonal        Vec3s   ZH3 zonal coefficient per channel
//   variance_luma    Float   measured variance of the mean of Y
//   variance_t_only    Float   the T-only variance estimate of the mean
//   samples          Int32   samples that went into the probe
//   variance_v       Float   measured trace variance of the mean of v (negative: not measured);
//                            optional, a file without it reads with every var_v negative
//   delta_tvec_v     Vec3s   the delta lights' exact part of tvec_v and tvec_ycocg (ProbeRecord::delta),
//   delta_tvec_ycocg Vec3s   active only where non-zero; optional, absent reads as zero
//   delta_emitters_tvec_v, delta_emitters_tvec_ycocg  Vec3s  its emitters' share
//                            (ProbeRecord::delta_emitters), the same way
//   layer_<G>_tvec_v, _tvec_ycocg, _sh_c0 .. _sh_c8, _variance_luma, _delta_tvec_v, _delta_tvec_ycocg,
//   _delta_emitters_tvec_v, _delta_emitters_tvec_ycocg: light group G's layer (ProbeLayer), for
//                            each G of the light_layers metadata; its exact parts as the payload's
// File metadata: tprobe_format_version, tprobe_version, units, decode, bake settings, scene hash,
// probe_levels and probe_level_ratio (absent: one level), light_layers (the layers' groups, comma-
// separated, in order; absent: no layers). Format 4 files (one level) are read too.
#pragma once

#include "probe_volume.hpp"
#include "scene.hpp"

#include <cstdint>
#include <string>

namespace tprobe {

void write_volume(const ProbeVolume& vol, const std::string& path); // atomic
ProbeVolume read_volume(const std::string& path);                   // throws tprobe::Error naming the file
// The 24 bytes tprobe appends to a .vdb after OpenVDB's own: "TPVDBSUM", u64 length of what
// precedes, u64 FNV-1a of it. OpenVDB readers ignore them; read_volume checks them first.
std::string volume_checksum_trailer(const char* bytes, std::size_t n);

// The hash of the scene a volume was baked from (its "scene_hash" metadata, Scene::hash); 0 when
// it records none.
std::uint64_t volume_scene_hash(const ProbeVolume& vol);
// Throws tprobe::Error unless `volume_hash` (0: unknown, accepted) is `scene`'s hash, naming both
// files and the override: a volume measured or rendered against another scene gives numbers that
// mean nothing. With `allow_other`, returns a warning line to print instead ("" when they match).
std::string check_volume_scene(std::uint64_t volume_hash, const std::string& volume_path, const Scene& scene, bool allow_other);

} // namespace tprobe
