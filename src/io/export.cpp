#include "tprobe/export.hpp"
#include "tprobe/volume_io.hpp"

#include "io/output_file.hpp"
#include "tprobe/core/half.hpp"
#include "tprobe/core/tl2.hpp"
#include "tprobe/error.hpp"
#include "tprobe/runtime/runtime.hpp"
#include "tprobe/runtime/runtime_atlas.hpp"

#include <nanovdb/util/GridBuilder.h>
#include <nanovdb/util/GridChecksum.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

namespace tprobe {

Decode parse_decode(const std::string& name, const std::string& what) {
    Decode d;
    if (!decode_from_name(name.c_str(), d)) throw Error(what + " '" + name + "' is not one of " + decode_names());
    return d;
}

Decode export_decode(const ProbeVolume& vol, const ExportOptions& opt) {
    Decode decode = opt.tl2 ? Decode::tl2 : opt.sh2 ? Decode::sh2 : opt.zonal ? Decode::tz : kDefaultDecode;
    if (!opt.decode.empty()) {
        decode = parse_decode(opt.decode, "export: decode");
    } else if (!opt.zonal && !opt.tl2 && !opt.sh2 && vol.meta.count("decode")) {
        const std::string& dec = vol.meta.at("decode");
        if (!decode_from_name(dec.c_str(), decode))
            throw Error("export: the volume's metadata 'decode' is '" + dec + "', not a decode this version knows");
    }
    if (decode == Decode::tz && !opt.zonal) throw Error("export: the decode 'tz' needs the zonal scalar (--basis tz or all)");
    if (decode == Decode::tl2 && !opt.tl2) throw Error("export: the decode 'tl2' needs the tl2 bytes (--basis tl2 or all)");
    if (decode == Decode::sh2 && !opt.sh2) throw Error("export: the decode 'sh2' needs the sh2 scalars (--basis sh2 or all)");
    return decode;
}

namespace {

// The file's grids (level 0's carrying the payload) and its header, built but not yet laid out, so
// that a file can be written grid by grid without a second copy of it in memory.
struct ExportedGrids {
    rt::FileHeader header{};
    std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
};

// The probes a file stores (valid, with samples), level by level as vol.probes.
std::vector<const ProbeRecord*> stored_probes(const ProbeVolume& vol) {
    std::vector<const ProbeRecord*> probes;
    for (const ProbeRecord& p : vol.probes)
        if (p.valid && p.samples > 0) probes.push_back(&p);
    if (probes.empty()) throw Error("export: the volume has no valid probes");
    return probes;
}

// The most scalars a record stores: T-vector 6, zonal 1, SH L1 12, sh2 21.
constexpr int kMaxScalars = 6 + 1 + 12 + int(rt::kSH2Scalars);

// A payload's stored scalars in record order: T-vector (v, Y, Co, Cg), zonal, SH L1 RGB (c0..c3),
// sh2 (the 21 SH L2 coefficients in YCoCg beside the T-vector's, tl2.hpp's kTl2Slots order).
int payload_scalars(const TVectorf& pt, const SHL2RGB<float>& sh, const Vec3f& zh3_zonal, const ExportOptions& opt,
                    float out[kMaxScalars]) {
    const float t[6] = {pt.v.x, pt.v.y, pt.v.z, pt.Y, pt.Co, pt.Cg};
    int n = 0;
    for (int k = 0; k < 6; ++k)
        out[n++] = t[k];
    if (opt.zonal) out[n++] = tvector_zonal_from_zh3(zh3_zonal);
    if (opt.sh1)
        for (int c = 0; c < 4; ++c)
            for (int ch = 0; ch < 3; ++ch)
                out[n++] = sh.c[c][ch];
    if (opt.sh2) {
        float ycc[3][9];
        sh2_to_ycocg(sh, ycc);
        sh2_scalars(ycc, out + n);
        n += int(rt::kSH2Scalars);
    }
    return n;
}
int probe_scalars(const ProbeRecord& p, const ExportOptions& opt, float out[kMaxScalars]) {
    return payload_scalars(p.t, p.sh, p.zh3_zonal, opt, out);
}
// A layer's ZH3 zonal term, from its own SH as the bake builds a probe's: the zonal scalar is not
// linear in the light, so blended layers' zonal scalars approximate the blend's.
Vec3f layer_zh3_zonal(const ProbeLayer& l) {
    return Vec3f(zh3_from_l2(l.sh.cast<double>()).zonal);
}
int layer_scalars(const ProbeLayer& l, const ExportOptions& opt, float out[kMaxScalars]) {
    return payload_scalars(l.t, l.sh, layer_zh3_zonal(l), opt, out);
}

// The layers a file stores (indices into vol.layer_names, in the volume's order), from
// ExportOptions::layers; throws on a name that is not a layer of the volume.
std::vector<std::size_t> stored_layers(const ProbeVolume& vol, const ExportOptions& opt) {
    std::vector<std::size_t> kept;
    if (!opt.store_layers || vol.layer_names.empty()) {
        if (opt.store_layers && !opt.layers.empty())
            throw Error("export --layers: the volume has no light-group layers (bake it with --layers)");
        return kept;
    }
    std::string all;
    for (const std::string& n : vol.layer_names)
        all += (all.empty() ? "" : ", ") + n;
    for (const std::string& name : opt.layers)
        if (std::find(vol.layer_names.begin(), vol.layer_names.end(), name) == vol.layer_names.end())
            throw Error("export --layers: '" + name + "' is not one of the volume's layers (" + all + ")");
    for (std::size_t g = 0; g < vol.layer_names.size(); ++g)
        if (opt.layers.empty() || std::find(opt.layers.begin(), opt.layers.end(), vol.layer_names[g]) != opt.layers.end())
            kept.push_back(g);
    return kept;
}

// The power-of-two scale of half storage: from the largest stored scalar (half.hpp), the layers'
// included.
float half_exposure(const ProbeVolume& vol, const std::vector<const ProbeRecord*>& probes, const std::vector<std::size_t>& layers,
                    const ExportOptions& opt) {
    float top = 0;
    for (const ProbeRecord* p : probes) {
        float v[kMaxScalars];
        int n = probe_scalars(*p, opt, v);
        for (int k = 0; k < n; ++k)
            top = std::fmax(top, std::fabs(v[k]));
        const ProbeLayer* pl = vol.layers_of(*p);
        for (std::size_t g : layers) {
            n = layer_scalars(pl[g], opt, v);
            for (int k = 0; k < n; ++k)
                top = std::fmax(top, std::fabs(v[k]));
        }
    }
    return choose_half_exposure(top);
}

ExportedGrids build_export(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats) {
    ExportedGrids result;
    const std::vector<const ProbeRecord*> probes = stored_probes(vol);
    const float h0 = float(vol.spacing);
    const std::uint32_t scalar = opt.half ? 2 : 4;
    // Record layout (runtime.hpp): flags, T-vector, zonal scalar, SH L1, sh2 scalars, tl2 bytes,
    // visibility block.
    const std::uint32_t zonal_offset = opt.zonal ? 4 + 6 * scalar : 0;
    const std::uint32_t sh1_offset = opt.sh1 ? 4 + (6 + (opt.zonal ? 1 : 0)) * scalar : 0;
    const std::uint32_t sh2_offset = opt.sh2 ? 4 + (6 + (opt.zonal ? 1 : 0) + (opt.sh1 ? 12 : 0)) * scalar : 0;
    const std::uint32_t scalars_end = 4 + (6 + (opt.zonal ? 1 : 0) + (opt.sh1 ? 12 : 0) + (opt.sh2 ? rt::kSH2Scalars : 0)) * scalar;
    const std::uint32_t tl2_offset = opt.tl2 ? scalars_end : 0;
    const std::uint32_t visibility_offset = scalars_end + (opt.tl2 ? std::uint32_t(kTl2Bytes) : 0); // even
    std::uint32_t stride = visibility_offset + rt::kVisibilityBlockBytes;
    stride = (stride + 3u) & ~3u;
    // The layers: a table after the records, then each record's layers (runtime.hpp).
    static_assert(kMaxLightGroups == rt::kMaxLayers, "a file holds every light group's layer");
    const std::vector<std::size_t> layers = stored_layers(vol, opt);
    for (const ProbeRecord* p : probes)
        if (!layers.empty() && !vol.layers_of(*p)) throw Error("export: a valid probe has no layers");
    const std::uint32_t layer_stride = (visibility_offset - 4 + scalar - 1) / scalar * scalar;
    const std::uint64_t layer_bytes =
        layers.empty() ? 0 : sizeof(rt::LayerTable) + std::uint64_t(probes.size()) * layers.size() * layer_stride;
    const std::uint64_t records_size = sizeof(rt::PayloadHeader) + std::uint64_t(probes.size()) * stride;
    // The sky visibility: where the environment's layer is stored.
    const auto sky_at = std::find_if(layers.begin(), layers.end(), [&](std::size_t g) { return vol.layer_names[g] == vol.sky_group; });
    const bool sky = opt.store_sky && !vol.sky_group.empty() && !vol.sky_pool.empty() &&
                     vol.sky_cells.size() == std::size_t(rt::kSkyCellCount) && sky_at != layers.end();
    if (sky)
        for (const ProbeRecord* p : probes)
            if (!vol.sky_of(*p)) throw Error("export: a valid probe has no sky visibility");
    const std::uint64_t sky_bytes = sky ? sizeof(rt::SkyTable) + std::uint64_t(probes.size()) * rt::kSkyBitsBytes : 0;
    const std::uint64_t payload_size = records_size + layer_bytes + sky_bytes;

    // The scalars of one record and their byte offsets, in layout order.
    std::uint32_t offsets[kMaxScalars];
    int count = 0;
    for (int k = 0; k < 6; ++k)
        offsets[count++] = 4 + std::uint32_t(k) * scalar;
    if (opt.zonal) offsets[count++] = zonal_offset;
    if (opt.sh1)
        for (int k = 0; k < 12; ++k)
            offsets[count++] = sh1_offset + std::uint32_t(k) * scalar;
    if (opt.sh2)
        for (std::uint32_t k = 0; k < rt::kSH2Scalars; ++k)
            offsets[count++] = sh2_offset + k * scalar;
    const float exposure = opt.half ? half_exposure(vol, probes, layers, opt) : 1.0f;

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
    ph.channels = rt::kTVector | rt::kVisibility | (opt.sh1 ? rt::kSH1 : 0u) | (opt.zonal ? rt::kZonal : 0u) | (opt.tl2 ? rt::kTl2 : 0u) |
                  (opt.sh2 ? rt::kSH2 : 0u) | (layers.empty() ? 0u : rt::kLayers) | (sky ? rt::kSky : 0u);
    stats.decode = export_decode(vol, opt);
    ph.decode = std::uint32_t(stats.decode);
    ph.exposure = exposure;
    ph.spacing = float(vol.spacing);
    ph.record_stride = stride;
    ph.sh1_offset = sh1_offset;
    ph.zonal_offset = zonal_offset;
    ph.tl2_offset = tl2_offset;
    ph.sh2_offset = sh2_offset;
    ph.visibility_offset = visibility_offset;
    ph.levels = std::uint32_t(vol.levels);
    ph.level_ratio = std::uint32_t(vol.level_ratio);
    for (int level = 0; level < vol.levels; ++level)
        for (int k = 0; k < 3; ++k)
            ph.level_origin[level][k] = origin[level][k];
    std::memcpy(pl, &ph, sizeof ph);
    // One record's (or, 4 bytes before it, one layer record's) scalars and tl2 bytes.
    auto write_scalars = [&](unsigned char* r, const float v[kMaxScalars], const SHL2RGB<float>& sh) {
        float stored[kMaxScalars]; // each scalar as the runtime reads it back
        const float inv_exposure = 1.0f / exposure;
        for (int k = 0; k < count; ++k) {
            const std::size_t off = offsets[k];
            if (opt.half) {
                const std::uint16_t hb = float_to_half_saturate(v[k] * exposure);
                std::memcpy(r + off, &hb, 2);
                stored[k] = half_bits_to_float(hb) * inv_exposure;
            } else {
                std::memcpy(r + off, &v[k], 4);
                stored[k] = v[k];
            }
        }
        if (opt.tl2) {
            const TVectorf t{{stored[0], stored[1], stored[2]}, stored[3], stored[4], stored[5]};
            encode_tl2(t, sh, r + tl2_offset);
        }
    };
    unsigned char* rec = pl + sizeof ph;
    unsigned char* layer_rec = pl + records_size + (layers.empty() ? 0 : sizeof(rt::LayerTable));
    if (!layers.empty()) {
        rt::LayerTable table{};
        std::memcpy(table.magic, "TPLY", 4);
        table.layer_count = std::uint32_t(layers.size());
        table.layer_stride = layer_stride;
        table.flags = layers.size() == vol.layer_names.size() ? rt::kLayersComplete : 0u;
        for (std::size_t g = 0; g < layers.size(); ++g) {
            const std::string& name = vol.layer_names[layers[g]];
            std::memcpy(table.names[g], name.data(), std::min(name.size(), std::size_t(rt::kLayerNameBytes)));
        }
        std::memcpy(pl + records_size, &table, sizeof table);
    }
    for (const ProbeRecord* p : probes) {
        const std::uint32_t flags = 1u | std::uint32_t(clear_octants(p->free.data())) << 8;
        std::memcpy(rec, &flags, 4);
        float v[kMaxScalars];
        probe_scalars(*p, opt, v);
        write_scalars(rec, v, p->sh);
        const ProbeLayer* pls = vol.layers_of(*p);
        for (std::size_t g : layers) {
            layer_scalars(pls[g], opt, v);
            write_scalars(layer_rec - 4, v, pls[g].sh);
            layer_rec += layer_stride;
        }
        std::int16_t off[3];
        offset_code(p->offset, level_spacing(h0, vol.level_ratio, p->level), off);
        std::memcpy(rec + visibility_offset, off, sizeof off);
        std::memcpy(rec + visibility_offset + sizeof off, p->free.data(), kVisibilityDataBytes);
        rec += stride;
    }
    if (sky) {
        unsigned char* at = pl + records_size + layer_bytes;
        std::memcpy(at, "TPSK", 4);
        const std::uint32_t head[3] = {std::uint32_t(sky_at - layers.begin()), std::uint32_t(rt::kSkyCellCount), 0u};
        std::memcpy(at + 4, head, sizeof head);
        for (int c = 0; c < rt::kSkyCellCount; ++c)
            for (int k = 0; k < 9; ++k)
                for (int ch = 0; ch < 3; ++ch) {
                    const float x = vol.sky_cells[std::size_t(c)].c[k][ch];
                    std::memcpy(at + offsetof(rt::SkyTable, cells) + (std::size_t(c) * 27 + std::size_t(k) * 3 + std::size_t(ch)) * 4, &x,
                                4);
                }
        at += sizeof(rt::SkyTable);
        static_assert(sizeof(SkyVisibility::bits) == rt::kSkyBitsBytes, "a probe's open cells, as the runtime reads them");
        for (const ProbeRecord* p : probes) // little-endian words: bit c of byte c / 8
            std::memcpy(at, vol.sky_of(*p)->bits, rt::kSkyBitsBytes), at += rt::kSkyBitsBytes;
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
    fh.nanovdb_version = handles[0].grid<std::uint32_t>()->version().id();
    const std::uint64_t scene_hash = volume_scene_hash(vol);
    fh.scene_hash[0] = std::uint32_t(scene_hash), fh.scene_hash[1] = std::uint32_t(scene_hash >> 32);
    // FNV-1a runs byte by byte, so the checksum of the grids laid end to end is one pass over each.
    std::uint64_t sum = rt::fnv1a64(nullptr, 0);
    for (auto& hd : handles)
        sum = rt::fnv1a64(hd.data(), hd.size(), sum);
    fh.checksum = sum;
    stats.probes = probes.size();
    stats.bytes = sizeof fh + grids_size;
    stats.payload_bytes = payload_size;
    stats.exposure = exposure;
    stats.level_probes.assign(size_t(vol.levels), 0);
    stats.level_bytes.assign(size_t(vol.levels), 0);
    for (const ProbeRecord* p : probes)
        ++stats.level_probes[p->level];
    for (size_t l = 0; l < handles.size(); ++l)
        stats.level_bytes[l] =
            handles[l].size() - (l == 0 ? payload_size : 0) + stats.level_probes[l] * (stride + layers.size() * layer_stride);
    stats.layers = layers.size();
    stats.layer_bytes = layer_bytes;
    stats.sky_bytes = sky_bytes;
    return result;
}

} // namespace

std::string export_nanovdb_bytes(const ProbeVolume& vol, const ExportOptions& opt, ExportStats& stats) {
    const ExportedGrids g = build_export(vol, opt, stats);
    std::string out(reinterpret_cast<const char*>(&g.header), sizeof g.header);
    for (const auto& hd : g.handles)
        out.append(reinterpret_cast<const char*>(hd.data()), hd.size());
    return out;
}

void export_nanovdb(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, ExportStats& stats) {
    const ExportedGrids g = build_export(vol, opt, stats);
    OutputFile out(path);
    out.write(&g.header, sizeof g.header);
    for (const auto& hd : g.handles)
        out.write(hd.data(), hd.size());
    out.commit();
}

namespace {

// The brick atlas (layout in runtime_atlas.hpp), built in memory.
std::string build_atlas(const ProbeVolume& vol, const ExportOptions& opt, AtlasStats& stats) {
    if (opt.brick != 2 && opt.brick != 4 && opt.brick != 8)
        throw Error("export: the atlas brick size must be 2, 4 or 8, not " + std::to_string(opt.brick));
    const std::vector<const ProbeRecord*> probes = stored_probes(vol);
    const Decode decode = export_decode(vol, opt);
    // The atlas carries no sh2 channel: with opt.sh2 it holds the other channels (and the exposure
    // of the .nvdb with the same options); a decode of sh2 it cannot hold.
    if (decode == Decode::sh2)
        throw Error(
            "export: the brick atlas does not carry the sh2 scalars, so its decode cannot be 'sh2' (write the .nvdb alone, or choose "
            "another --basis or --decode for the atlas)");
    const std::vector<std::size_t> layers = stored_layers(vol, opt);
    for (const ProbeRecord* p : probes)
        if (!layers.empty() && !vol.layers_of(*p)) throw Error("export: a valid probe has no layers");
    const float exposure = half_exposure(vol, probes, layers, opt);
    const int B = opt.brick, shift = B == 2 ? 1 : B == 4 ? 2 : 3;
    const std::uint32_t edge = std::uint32_t(B) + 1;
    const float h0 = float(vol.spacing);
    rt::AtlasHeader h{};
    std::memcpy(h.magic, "TPROBEAT", 8);
    h.version = rt::kAtlasVersion;
    h.header_size = sizeof h;
    h.channels = rt::kAtlasTVector | rt::kAtlasVisibility | (opt.zonal ? rt::kAtlasZonal : 0u) | (opt.sh1 ? rt::kAtlasSH1 : 0u) |
                 (opt.tl2 ? rt::kAtlasTl2 : 0u) | (layers.empty() ? 0u : rt::kAtlasLayers);
    h.decode = std::uint32_t(decode);
    h.exposure = exposure;
    h.spacing = h0;
    h.levels = std::uint32_t(vol.levels);
    h.level_ratio = std::uint32_t(vol.level_ratio);
    h.brick_size = std::uint32_t(B);
    h.probe_count = std::uint32_t(probes.size());

    // Per level: the origin (one below the smallest probe coordinates), the extent in bricks, and
    // the bricks whose (B+1)^3 texels hold a placed probe.
    std::vector<std::uint32_t> indirection;
    for (int level = 0; level < vol.levels; ++level) {
        rt::AtlasLevel& lv = h.level[level];
        lv.indirection_first = std::uint32_t(indirection.size());
        if (vol.level_size(level) == 0) {
            lv.bricks[0] = lv.bricks[1] = lv.bricks[2] = 1;
            indirection.push_back(0);
            continue;
        }
        std::int64_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a)
            lo[a] = INT64_MAX, hi[a] = INT64_MIN;
        for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
            const ProbeRecord& p = vol.probes[n];
            const std::int64_t c[3] = {p.i, p.j, p.k};
            for (int a = 0; a < 3; ++a)
                lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a]);
        }
        std::uint64_t entries = 1;
        for (int a = 0; a < 3; ++a) {
            if (!(lo[a] - 1 > -rt::kAtlasOriginLimit && hi[a] < rt::kAtlasOriginLimit))
                throw Error("export: level " + std::to_string(level) + "'s probes lie more than 2^29 spacings from the origin");
            lv.origin[a] = std::int32_t(lo[a] - 1);
            lv.bricks[a] = std::uint32_t(((hi[a] - lv.origin[a]) >> shift) + 1);
            entries *= lv.bricks[a];
        }
        if (entries + indirection.size() > (std::uint64_t(1) << 28))
            throw Error("export: the atlas indirection of level " + std::to_string(level) +
                        " would exceed 2^28 bricks (choose a larger brick)");
        const size_t first = indirection.size();
        indirection.resize(first + size_t(entries), 0);
        for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
            const ProbeRecord& p = vol.probes[n];
            const std::int64_t r[3] = {p.i - lv.origin[0], p.j - lv.origin[1], p.k - lv.origin[2]};
            // The brick that owns the probe, and along each axis where it is a brick's first layer,
            // the brick below, whose last layer repeats it.
            for (int c = 0; c < 8; ++c) {
                std::int64_t b[3];
                bool ok = true;
                for (int a = 0; a < 3; ++a) {
                    b[a] = (r[a] >> shift) - ((c >> a) & 1);
                    if ((c >> a & 1) && (r[a] % B != 0 || b[a] < 0)) ok = false;
                }
                if (ok) indirection[first + size_t((b[2] * lv.bricks[1] + b[1]) * lv.bricks[0] + b[0])] = 1;
            }
        }
    }
    std::uint64_t bricks = 0;
    for (std::uint32_t e : indirection)
        bricks += e;
    // The atlas extent: about a cube of bricks.
    std::uint32_t ax = 1;
    while (std::uint64_t(ax) * ax * ax < bricks)
        ++ax;
    ax = std::min(ax, rt::kAtlasBrickCoordinateLimit);
    std::uint32_t ay = 1;
    while (std::uint64_t(ax) * ay * ay < bricks && ay < ax)
        ++ay;
    const std::uint64_t az = (bricks + std::uint64_t(ax) * ay - 1) / (std::uint64_t(ax) * ay);
    const std::uint64_t texels = std::uint64_t(ax) * ay * az * edge * edge * edge;
    if (az > rt::kAtlasBrickCoordinateLimit || texels > rt::kAtlasTexelLimit)
        throw Error("export: the atlas would need " + std::to_string(texels) + " texels, more than 2^30");
    h.atlas_bricks[0] = ax, h.atlas_bricks[1] = ay, h.atlas_bricks[2] = std::uint32_t(az);
    h.brick_count = std::uint32_t(bricks);

    // Sections after the header, each 64-byte aligned.
    std::uint64_t at = sizeof h;
    const std::uint64_t sizes[rt::kAtlasSectionCount] = {4 * indirection.size(), 16 * texels, 16 * texels, opt.sh1 ? 24 * texels : 0, 0};
    for (int sct = 0; sct < rt::kAtlasSectionCount - 1; ++sct) {
        h.sections[sct] = {at, sizes[sct]};
        at = (at + sizes[sct] + rt::kAtlasSectionAlignment - 1) / rt::kAtlasSectionAlignment * rt::kAtlasSectionAlignment;
    }
    if (opt.tl2) {
        h.tl2 = {at, rt::kAtlasTl2TexelBytes * texels};
        at = (at + h.tl2.size + rt::kAtlasSectionAlignment - 1) / rt::kAtlasSectionAlignment * rt::kAtlasSectionAlignment;
    }
    const rt::AtlasLayerArrays layer_arrays = rt::atlas_layer_arrays(texels, h.channels);
    if (!layers.empty()) {
        if (layer_arrays.stride >= (std::uint64_t(1) << 32))
            throw Error("export: an atlas layer would need " + std::to_string(layer_arrays.stride) + " bytes, more than 2^32");
        h.layers = {at, rt::kAtlasLayerTableBytes + layers.size() * layer_arrays.stride}; // both multiples of the alignment
        h.layer_count = std::uint32_t(layers.size());
        h.layer_flags = layers.size() == vol.layer_names.size() ? rt::kLayersComplete : 0u;
        at += h.layers.size;
    }
    std::string out(size_t(at), '\0');
    unsigned char* base = reinterpret_cast<unsigned char*>(&out[0]);
    unsigned char* probe_tex = base + h.sections[rt::kProbes].offset;
    unsigned char* irr = base + h.sections[rt::kIrradiance].offset;
    unsigned char* sh1 = base + h.sections[rt::kSH1Textures].offset;
    unsigned char* tl2 = base + h.tl2.offset;
    unsigned char* layer_base = base + h.layers.offset + rt::kAtlasLayerTableBytes;
    if (!layers.empty()) {
        rt::LayerTable table{};
        std::memcpy(table.magic, "TPLY", 4);
        table.layer_count = std::uint32_t(layers.size());
        table.layer_stride = std::uint32_t(layer_arrays.stride);
        table.flags = layers.size() == vol.layer_names.size() ? rt::kLayersComplete : 0u;
        for (std::size_t g = 0; g < layers.size(); ++g) {
            const std::string& name = vol.layer_names[layers[g]];
            std::memcpy(table.names[g], name.data(), std::min(name.size(), std::size_t(rt::kLayerNameBytes)));
        }
        std::memcpy(base + h.layers.offset, &table, sizeof table);
    }
    std::map<VisibilityData, std::uint32_t> visibility;
    std::vector<const VisibilityData*> visibility_order;
    const float inv_exposure = 1.0f / exposure;
    auto half = [&](unsigned char* dst, float v) { // returns the value a reader gets back
        const std::uint16_t hb = float_to_half_saturate(v * exposure);
        std::memcpy(dst, &hb, 2);
        return half_bits_to_float(hb) * inv_exposure;
    };
    // One texel's payload scalars v (probe_scalars' order) into the irradiance, SH L1 and tl2
    // arrays at irr_at, sh1_at and tl2_at; tl2 taken against the T-vector as read back, as the half
    // .nvdb's.
    auto write_payload = [&](unsigned char* irr_at, unsigned char* sh1_at, unsigned char* tl2_at, std::size_t texel, const float* v,
                             const SHL2RGB<float>& sh) {
        unsigned char* a = irr_at + 8 * texel;
        unsigned char* b = irr_at + 8 * (texels + texel);
        float stored[6];
        for (int k = 0; k < 4; ++k)
            stored[k] = half(a + 2 * k, v[k]);
        stored[4] = half(b, v[4]), stored[5] = half(b + 2, v[5]);
        if (opt.tl2) {
            unsigned char q[kTl2Bytes];
            encode_tl2(TVectorf{{stored[0], stored[1], stored[2]}, stored[3], stored[4], stored[5]}, sh, q);
            std::memcpy(tl2_at + 16 * texel, q, 16);
            std::memcpy(tl2_at + 16 * texels + 8 * texel, q + 16, kTl2Bytes - 16);
        }
        if (opt.zonal) half(b + 4, v[6]);
        if (opt.sh1)
            for (int k = 0; k < 12; ++k)
                half(sh1_at + 8 * (size_t(k / 4) * texels + texel) + 2 * (k % 4), v[(opt.zonal ? 7 : 6) + k]);
    };
    std::uint64_t slot = 0;
    for (int level = 0; level < vol.levels; ++level) {
        rt::AtlasLevel& lv = h.level[level];
        const float hl = level_spacing(h0, vol.level_ratio, level);
        for (std::uint32_t bz = 0; bz < lv.bricks[2]; ++bz)
            for (std::uint32_t by = 0; by < lv.bricks[1]; ++by)
                for (std::uint32_t bx = 0; bx < lv.bricks[0]; ++bx) {
                    std::uint32_t& e = indirection[lv.indirection_first + (size_t(bz) * lv.bricks[1] + by) * lv.bricks[0] + bx];
                    if (!e) continue;
                    const std::uint32_t sx = std::uint32_t(slot % ax), sy = std::uint32_t(slot / ax % ay),
                                        sz = std::uint32_t(slot / (std::uint64_t(ax) * ay));
                    ++slot;
                    e = 0x80000000u | sz << 20 | sy << 10 | sx;
                    for (std::uint32_t tz = 0; tz < edge; ++tz)
                        for (std::uint32_t ty = 0; ty < edge; ++ty)
                            for (std::uint32_t tx = 0; tx < edge; ++tx) {
                                const long n = vol.find(level, lv.origin[0] + std::int32_t(bx * std::uint32_t(B) + tx),
                                                        lv.origin[1] + std::int32_t(by * std::uint32_t(B) + ty),
                                                        lv.origin[2] + std::int32_t(bz * std::uint32_t(B) + tz));
                                if (n < 0) continue;
                                const ProbeRecord& p = vol.probes[size_t(n)];
                                // Brick after brick (the slot's texels together), x fastest within it.
                                const size_t texel = size_t(slot - 1) * edge * edge * edge + (size_t(tz) * edge + ty) * edge + tx;
                                std::uint32_t w[4] = {0, rt::kAtlasPlaced, 0, 0};
                                if (p.valid && p.samples > 0) {
                                    std::int16_t off[3];
                                    offset_code(p.offset, hl, off);
                                    w[0] = std::uint32_t(std::uint16_t(off[0])) | std::uint32_t(std::uint16_t(off[1])) << 16;
                                    w[1] = std::uint32_t(std::uint16_t(off[2])) | rt::kAtlasPlaced | rt::kAtlasValid |
                                           std::uint32_t(clear_octants(p.free.data())) << 24;
                                    const auto found = visibility.emplace(p.free, std::uint32_t(visibility.size()));
                                    if (found.second) visibility_order.push_back(&found.first->first);
                                    w[2] = found.first->second;
                                    float v[kMaxScalars];
                                    probe_scalars(p, opt, v);
                                    write_payload(irr, sh1, tl2, texel, v, p.sh);
                                    const ProbeLayer* pls = vol.layers_of(p);
                                    for (std::size_t g = 0; g < layers.size(); ++g) {
                                        unsigned char* lb = layer_base + g * layer_arrays.stride;
                                        layer_scalars(pls[layers[g]], opt, v);
                                        write_payload(lb + layer_arrays.irradiance, lb + layer_arrays.sh1, lb + layer_arrays.tl2, texel, v,
                                                      pls[layers[g]].sh);
                                    }
                                }
                                std::memcpy(probe_tex + 16 * texel, w, sizeof w);
                            }
                }
    }
    std::memcpy(base + h.sections[rt::kIndirection].offset, indirection.data(), 4 * indirection.size());
    h.visibility_count = std::uint32_t(visibility_order.size());
    h.sections[rt::kVisibilityTable] = {at, std::uint64_t(rt::kAtlasVisibilityStride) * visibility_order.size()};
    out.resize(size_t(at + h.sections[rt::kVisibilityTable].size), '\0');
    for (size_t k = 0; k < visibility_order.size(); ++k)
        std::memcpy(&out[size_t(at) + rt::kAtlasVisibilityStride * k], visibility_order[k]->data(), kVisibilityDataBytes);
    h.file_size = out.size();
    std::memcpy(&out[0], &h, sizeof h);
    h.checksum = rt::detail::atlas_checksum(reinterpret_cast<const unsigned char*>(out.data()), out.size());
    std::memcpy(&out[0], &h, sizeof h);
    stats.probes = probes.size();
    stats.bytes = out.size();
    stats.bricks = bricks;
    stats.texels = texels;
    stats.visibility_entries = visibility_order.size();
    stats.layers = layers.size();
    stats.layer_bytes = h.layers.size;
    stats.exposure = exposure;
    stats.decode = decode;
    return out;
}

} // namespace

std::string export_atlas_bytes(const ProbeVolume& vol, const ExportOptions& opt, AtlasStats& stats) {
    return build_atlas(vol, opt, stats);
}

void export_atlas(const ProbeVolume& vol, const std::string& path, const ExportOptions& opt, AtlasStats& stats) {
    const std::string bytes = build_atlas(vol, opt, stats);
    OutputFile out(path);
    out.write(bytes);
    out.commit();
}

} // namespace tprobe
