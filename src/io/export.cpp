#include "tprobe/export.hpp"

#include "tprobe/core/half.hpp"
#include "tprobe/error.hpp"
#include "tprobe/runtime/runtime.hpp"
#include "io/output_file.hpp"

#include <nanovdb/util/GridBuilder.h>
#include <nanovdb/util/GridChecksum.h>

#include <cmath>
#include <cstring>
#include <fstream>

namespace tprobe {

std::string export_nanovdb_bytes(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats) {
    std::vector<const ProbeRecord*> probes;
    for (const ProbeRecord& p : vol.probes)
        if (p.valid && p.samples > 0) probes.push_back(&p);
    if (probes.empty()) throw Error("export: the volume has no valid probes");
    const std::uint32_t scalar = opt.half ? 2 : 4;
    const std::uint32_t sh1_offset = opt.sh1 ? 4 + 6 * scalar : 0;
    const std::uint32_t visibility_offset = 4 + 6 * scalar + (opt.sh1 ? 12 * scalar : 0); // even
    std::uint32_t stride = visibility_offset + rt::kVisibilityBlockBytes;
    stride = (stride + 3u) & ~3u;
    const std::uint64_t payload_size = sizeof(rt::PayloadHeader) + std::uint64_t(probes.size()) * stride;

    // The scalars of one record, in layout order.
    auto scalars = [&](const ProbeRecord& p, float out[18]) {
        const float t[6] = {p.t.v.x, p.t.v.y, p.t.v.z, p.t.Y, p.t.Co, p.t.Cg};
        for (int k = 0; k < 6; ++k) out[k] = t[k];
        for (int c = 0; c < 4; ++c)
            for (int ch = 0; ch < 3; ++ch) out[6 + 3 * c + ch] = p.sh.c[c][ch];
    };
    const int count = opt.sh1 ? 18 : 6;
    float exposure = 1.0f;
    if (opt.half) {
        float top = 0;
        for (const ProbeRecord* p : probes) {
            float v[18];
            scalars(*p, v);
            for (int k = 0; k < count; ++k) top = std::fmax(top, std::fabs(v[k]));
        }
        exposure = choose_half_exposure(top);
    }

    nanovdb::GridBuilder<std::uint32_t> builder(0u, nanovdb::GridClass::Unknown, payload_size);
    auto acc = builder.getAccessor();
    for (size_t i = 0; i < probes.size(); ++i) acc.setValue(nanovdb::Coord(probes[i]->i, probes[i]->j, probes[i]->k), std::uint32_t(i + 1));
    auto handle = builder.getHandle(vol.spacing, nanovdb::Vec3d(0), "tprobe_probes");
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
    std::memset(pl, 0, payload_size);
    rt::PayloadHeader ph{};
    std::memcpy(ph.magic, "TPPL", 4);
    ph.version = rt::kPayloadVersion;
    ph.probe_count = std::uint32_t(probes.size());
    ph.precision = opt.half ? 1u : 0u;
    ph.channels = rt::kTVector | rt::kVisibility | (opt.sh1 ? rt::kSH1 : 0u);
    const std::string dec = vol.meta.count("decode") ? vol.meta.at("decode") : "ahd";
    Decode decode;
    if (!decode_from_name(dec.c_str(), decode)) throw Error("export: the volume's metadata 'decode' is '" + dec + "', not a decode this version knows");
    ph.decode = std::uint32_t(decode);
    ph.exposure = exposure;
    ph.spacing = float(vol.spacing);
    ph.record_stride = stride;
    ph.sh1_offset = sh1_offset;
    ph.visibility_offset = visibility_offset;
    std::memcpy(pl, &ph, sizeof ph);
    unsigned char* rec = pl + sizeof ph;
    for (const ProbeRecord* p : probes) {
        const std::uint32_t flags = 1u | std::uint32_t(clear_octants(p->free.data())) << 8;
        std::memcpy(rec, &flags, 4);
        float v[18];
        scalars(*p, v);
        for (int k = 0; k < count; ++k) {
            const std::size_t off = k < 6 ? 4 + std::size_t(k) * scalar : sh1_offset + std::size_t(k - 6) * scalar;
            if (opt.half) {
                const std::uint16_t hb = float_to_half_saturate(v[k] * exposure);
                std::memcpy(rec + off, &hb, 2);
            } else {
                std::memcpy(rec + off, &v[k], 4);
            }
        }
        std::int16_t off[3];
        offset_code(p->offset, ph.spacing, off);
        std::memcpy(rec + visibility_offset, off, sizeof off);
        std::memcpy(rec + visibility_offset + sizeof off, p->free.data(), kVisibilityDataBytes);
        rec += stride;
    }
    nanovdb::updateChecksum(*grid, nanovdb::ChecksumMode::Full);

    rt::FileHeader fh{};
    std::memcpy(fh.magic, "TPROBENV", 8);
    fh.version = rt::kFormatVersion;
    fh.header_size = sizeof fh;
    fh.grid_offset = sizeof fh; // 64: a multiple of NanoVDB's 32-byte alignment
    fh.grid_size = handle.size();
    fh.checksum = rt::fnv1a64(handle.data(), handle.size());
    fh.nanovdb_version = (NANOVDB_MAJOR_VERSION_NUMBER << 21) | (NANOVDB_MINOR_VERSION_NUMBER << 10) | NANOVDB_PATCH_VERSION_NUMBER;
    std::string out(sizeof fh + handle.size(), '\0');
    std::memcpy(&out[0], &fh, sizeof fh);
    std::memcpy(&out[sizeof fh], handle.data(), handle.size());
    stats.probes = probes.size();
    stats.bytes = out.size();
    stats.payload_bytes = payload_size;
    stats.exposure = exposure;
    return out;
}

void export_nanovdb(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, ExportStats& stats) {
    const std::string bytes = export_nanovdb_bytes(vol, opt, stats);
    write_file_atomically(path, bytes);
}

} // namespace tprobe
