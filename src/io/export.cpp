#include "tprobe/export.hpp"

#include "tprobe/core/half.hpp"
#include "tprobe/error.hpp"
#include "tprobe/runtime/runtime.hpp"
#include "io/output_file.hpp"

#include <nanovdb/util/GridBuilder.h>
#include <nanovdb/util/GridChecksum.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

namespace tprobe {

Decode export_decode(const ProbeVolume& vol, const ExportOptions& opt) {
    Decode decode = opt.zonal ? Decode::tz : kDefaultDecode;
    if (!opt.decode.empty()) {
        if (!decode_from_name(opt.decode.c_str(), decode)) {
            std::string names;
            for (int k = 0; k < kDecodeCount; ++k) names += std::string(k ? ", " : "") + kDecodeNames[k];
            throw Error("export: decode '" + opt.decode + "' is not one of " + names);
        }
    } else if (!opt.zonal && vol.meta.count("decode")) {
        const std::string& dec = vol.meta.at("decode");
        if (!decode_from_name(dec.c_str(), decode)) throw Error("export: the volume's metadata 'decode' is '" + dec + "', not a decode this version knows");
    }
    if (decode == Decode::tz && !opt.zonal) throw Error("export: the decode 'tz' needs the zonal scalar (--basis tz or all)");
    return decode;
}

namespace {

// The file's grids (level 0's carrying the payload) and its header, built but not yet laid out, so
// that a file can be written grid by grid without a second copy of it in memory.
struct ExportedGrids {
    rt::FileHeader header{};
    std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
};

ExportedGrids build_export(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats) {
    ExportedGrids result;
    std::vector<const ProbeRecord*> probes; // level by level, as vol.probes
    for (const ProbeRecord& p : vol.probes)
        if (p.valid && p.samples > 0) probes.push_back(&p);
    const float h0 = float(vol.spacing);
    if (probes.empty()) throw Error("export: the volume has no valid probes");
    const std::uint32_t scalar = opt.half ? 2 : 4;
    // Record layout (runtime.hpp): flags, T-vector, zonal scalar, SH L1, visibility block.
    const std::uint32_t zonal_offset = opt.zonal ? 4 + 6 * scalar : 0;
    const std::uint32_t sh1_offset = opt.sh1 ? 4 + (6 + (opt.zonal ? 1 : 0)) * scalar : 0;
    const std::uint32_t visibility_offset = 4 + (6 + (opt.zonal ? 1 : 0) + (opt.sh1 ? 12 : 0)) * scalar; // even
    std::uint32_t stride = visibility_offset + rt::kVisibilityBlockBytes;
    stride = (stride + 3u) & ~3u;
    const std::uint64_t payload_size = sizeof(rt::PayloadHeader) + std::uint64_t(probes.size()) * stride;

    // The scalars of one record and their byte offsets, in layout order.
    std::uint32_t offsets[19];
    int count = 0;
    for (int k = 0; k < 6; ++k) offsets[count++] = 4 + std::uint32_t(k) * scalar;
    if (opt.zonal) offsets[count++] = zonal_offset;
    if (opt.sh1)
        for (int k = 0; k < 12; ++k) offsets[count++] = sh1_offset + std::uint32_t(k) * scalar;
    auto scalars = [&](const ProbeRecord& p, float out[19]) {
        const float t[6] = {p.t.v.x, p.t.v.y, p.t.v.z, p.t.Y, p.t.Co, p.t.Cg};
        int n = 0;
        for (int k = 0; k < 6; ++k) out[n++] = t[k];
        if (opt.zonal) out[n++] = tvector_zonal_from_zh3(p.zh3_zonal);
        if (opt.sh1)
            for (int c = 0; c < 4; ++c)
                for (int ch = 0; ch < 3; ++ch) out[n++] = p.sh.c[c][ch];
    };
    float exposure = 1.0f;
    if (opt.half) {
        float top = 0;
        for (const ProbeRecord* p : probes) {
            float v[19];
            scalars(*p, v);
            for (int k = 0; k < count; ++k) top = std::fmax(top, std::fabs(v[k]));
        }
        exposure = choose_half_exposure(top);
    }

    // One index grid per level: record index + 1, or kPlacedInvalid where a probe was placed but
    // has no record (it still counts for the level's presence).
    std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>>& handles = result.handles;
    // Each level's smallest lattice coordinates, stored at voxel (0,0,0) (runtime.hpp: a grid
    // around the world origin would span up to 8 upper nodes).
    std::int32_t origin[kMaxLevels][3] = {};
    for (int level = 0; level < vol.levels; ++level) {
        if (vol.level_size(level) == 0) continue;
        const ProbeRecord& first = vol.probes[vol.level_begin(level)];
        std::int32_t* o = origin[level];
        o[0] = first.i, o[1] = first.j, o[2] = first.k;
        for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
            const ProbeRecord& p = vol.probes[n];
            o[0] = std::min(o[0], p.i), o[1] = std::min(o[1], p.j), o[2] = std::min(o[2], p.k);
        }
        for (int k = 0; k < 3; ++k)
            if (!(o[k] > -rt::kLevelOriginLimit && o[k] < rt::kLevelOriginLimit))
                throw Error("export: level " + std::to_string(level) + "'s probes lie more than 2^29 spacings from the origin");
    }
    {
        size_t next = 0;
        for (int level = 0; level < vol.levels; ++level) {
            // Level 0 carries the payload, padded so that the next level's grid starts 32-byte aligned.
            nanovdb::GridBuilder<std::uint32_t> builder(0u, nanovdb::GridClass::Unknown, level == 0 ? (payload_size + 31) / 32 * 32 : 0);
            auto acc = builder.getAccessor();
            for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
                const ProbeRecord& p = vol.probes[n];
                std::uint32_t value = rt::kPlacedInvalid;
                if (next < probes.size() && probes[next] == &p) value = std::uint32_t(++next);
                acc.setValue(nanovdb::Coord(p.i - origin[level][0], p.j - origin[level][1], p.k - origin[level][2]), value);
            }
            const std::string name = level == 0 ? "tprobe_probes" : "tprobe_probes_level" + std::to_string(level);
            // The grid's own transform puts voxels where they are in the world, for NanoVDB's tools.
            const double hl = double(level_spacing(h0, vol.level_ratio, level));
            const nanovdb::Vec3d at(origin[level][0] * hl, origin[level][1] * hl, origin[level][2] * hl);
            handles.push_back(builder.getHandle(hl, at, name));
        }
    }
    auto& handle = handles[0];
    auto* grid = handle.grid<std::uint32_t>();
    if (!grid || grid->blindDataCount() != 1) throw Error("export: NanoVDB did not build the probe grid");
    auto* gd = reinterpret_cast<nanovdb::GridData*>(grid);
    auto* meta = reinterpret_cast<nanovdb::GridBlindMetaData*>(reinterpret_cast<unsigned char*>(gd) + gd->mBlindMetadataOffset);
    meta->mElementCount = payload_size;
    meta->mFlags = 0;
    meta->mSemantic = nanovdb::GridBlindDataSemantic::Unknown;
    meta->mDataClass = nanovdb::GridBlindDataClass::Unknown;
    meta->mDataType = nanovdb::GridType::Unknown;
    std::memset(meta->mName, 0, sizeof meta->mName);
    std::strncpy(meta->mName, "tprobe_payload", sizeof meta->mName - 1);
    auto* pl = reinterpret_cast<unsigned char*>(meta) + meta->mByteOffset;
    std::memset(pl, 0, (payload_size + 31) / 32 * 32);
    rt::PayloadHeader ph{};
    std::memcpy(ph.magic, "TPPL", 4);
    ph.version = rt::kPayloadVersion;
    ph.probe_count = std::uint32_t(probes.size());
    ph.precision = opt.half ? 1u : 0u;
    ph.channels = rt::kTVector | rt::kVisibility | (opt.sh1 ? rt::kSH1 : 0u) | (opt.zonal ? rt::kZonal : 0u);
    stats.decode = export_decode(vol, opt);
    ph.decode = std::uint32_t(stats.decode);
    ph.exposure = exposure;
    ph.spacing = float(vol.spacing);
    ph.record_stride = stride;
    ph.sh1_offset = sh1_offset;
    ph.zonal_offset = zonal_offset;
    ph.visibility_offset = visibility_offset;
    ph.levels = std::uint32_t(vol.levels);
    ph.level_ratio = std::uint32_t(vol.level_ratio);
    for (int level = 0; level < vol.levels; ++level)
        for (int k = 0; k < 3; ++k) ph.level_origin[level][k] = origin[level][k];
    std::memcpy(pl, &ph, sizeof ph);
    unsigned char* rec = pl + sizeof ph;
    for (const ProbeRecord* p : probes) {
        const std::uint32_t flags = 1u | std::uint32_t(clear_octants(p->free.data())) << 8;
        std::memcpy(rec, &flags, 4);
        float v[19];
        scalars(*p, v);
        for (int k = 0; k < count; ++k) {
            const std::size_t off = offsets[k];
            if (opt.half) {
                const std::uint16_t hb = float_to_half_saturate(v[k] * exposure);
                std::memcpy(rec + off, &hb, 2);
            } else {
                std::memcpy(rec + off, &v[k], 4);
            }
        }
        std::int16_t off[3];
        offset_code(p->offset, level_spacing(h0, vol.level_ratio, p->level), off);
        std::memcpy(rec + visibility_offset, off, sizeof off);
        std::memcpy(rec + visibility_offset + sizeof off, p->free.data(), kVisibilityDataBytes);
        rec += stride;
    }
    std::uint64_t grids_size = 0;
    for (size_t l = 0; l < handles.size(); ++l) {
        nanovdb::updateChecksum(*handles[l].grid<std::uint32_t>(), nanovdb::ChecksumMode::Full);
        grids_size += handles[l].size();
    }

    rt::FileHeader& fh = result.header;
    std::memcpy(fh.magic, "TPROBENV", 8);
    fh.version = rt::kFormatVersion;
    fh.header_size = sizeof fh;
    fh.grid_offset = sizeof fh; // 64: a multiple of NanoVDB's 32-byte alignment
    fh.grid_size = grids_size;
    fh.nanovdb_version = (NANOVDB_MAJOR_VERSION_NUMBER << 21) | (NANOVDB_MINOR_VERSION_NUMBER << 10) | NANOVDB_PATCH_VERSION_NUMBER;
    // FNV-1a runs byte by byte, so the checksum of the grids laid end to end is one pass over each.
    std::uint64_t sum = rt::fnv1a64(nullptr, 0);
    for (auto& hd : handles) sum = rt::fnv1a64(hd.data(), hd.size(), sum);
    fh.checksum = sum;
    stats.probes = probes.size();
    stats.bytes = sizeof fh + grids_size;
    stats.payload_bytes = payload_size;
    stats.exposure = exposure;
    stats.level_probes.assign(size_t(vol.levels), 0);
    stats.level_bytes.assign(size_t(vol.levels), 0);
    for (const ProbeRecord* p : probes) ++stats.level_probes[p->level];
    for (size_t l = 0; l < handles.size(); ++l)
        stats.level_bytes[l] = handles[l].size() - (l == 0 ? payload_size : 0) + stats.level_probes[l] * stride;
    return result;
}

} // namespace

std::string export_nanovdb_bytes(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats) {
    const ExportedGrids g = build_export(vol, opt, stats);
    std::string out(reinterpret_cast<const char*>(&g.header), sizeof g.header);
    for (const auto& hd : g.handles) out.append(reinterpret_cast<const char*>(hd.data()), hd.size());
    return out;
}

void export_nanovdb(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, ExportStats& stats) {
    const ExportedGrids g = build_export(vol, opt, stats);
    OutputFile out(path);
    out.write(&g.header, sizeof g.header);
    for (const auto& hd : g.handles) out.write(hd.data(), hd.size());
    out.commit();
}

} // namespace tprobe
