#include "tprobe/volume_io.hpp"

#include "io/input_file.hpp"
#include "io/output_file.hpp"
#include "tprobe/error.hpp"
#include "tprobe/version.hpp"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <vector>

namespace tprobe {

namespace {

// Every stored number of a record is finite: what read_volume requires of a file, and so what
// write_volume requires before it writes one.
bool record_finite(const ProbeRecord& p) {
    bool finite = isfinite(p.offset) && isfinite(p.t.v) && std::isfinite(p.t.Y) && std::isfinite(p.t.Co) && std::isfinite(p.t.Cg) &&
                  isfinite(p.zh3_zonal) && std::isfinite(p.var_luma) && std::isfinite(p.var_t_only) && std::isfinite(p.var_v) &&
                  isfinite(p.delta.v) && std::isfinite(p.delta.Y) && std::isfinite(p.delta.Co) && std::isfinite(p.delta.Cg) &&
                  isfinite(p.delta_emitters.v) && std::isfinite(p.delta_emitters.Y) && std::isfinite(p.delta_emitters.Co) &&
                  std::isfinite(p.delta_emitters.Cg);
    for (int i = 0; i < 9; ++i)
        finite = finite && isfinite(p.sh.c[i]);
    return finite;
}

using openvdb::Coord;

template <typename GridT>
typename GridT::Ptr make_grid(const std::string& name, const openvdb::math::Transform::Ptr& xf, const std::string& units) {
    auto g = GridT::create();
    g->setName(name);
    g->setTransform(xf);
    g->insertMeta("units", openvdb::StringMetadata(units));
    return g;
}

openvdb::Vec3s to_vdb(const Vec3f& v) {
    return {v.x, v.y, v.z};
}
Vec3f from_vdb(const openvdb::Vec3s& v) {
    return {v.x(), v.y(), v.z()};
}

template <typename GridT>
typename GridT::Ptr get_grid(const openvdb::GridPtrVecPtr& grids, const std::string& name, const std::string& path) {
    for (const auto& g : *grids)
        if (g->getName() == name) {
            auto typed = openvdb::gridPtrCast<GridT>(g);
            if (!typed) throw Error(path + ": grid '" + name + "' has type " + g->type() + ", expected " + GridT::gridType());
            return typed;
        }
    throw Error(path + ": missing grid '" + name + "' (not a tprobe volume, or a damaged one)");
}

constexpr char kTrailerMagic[8] = {'T', 'P', 'V', 'D', 'B', 'S', 'U', 'M'};

constexpr std::uint64_t kFnvOffset = 0xcbf29ce484222325ull;

std::uint64_t fnv1a(const char* p, std::size_t n, std::uint64_t h = kFnvOffset) {
    for (std::size_t i = 0; i < n; ++i)
        h = (h ^ static_cast<unsigned char>(p[i])) * 0x100000001b3ull;
    return h;
}

std::string checksum_trailer(std::uint64_t size, std::uint64_t sum) {
    std::string t(kTrailerMagic, 8);
    t.append(reinterpret_cast<const char*>(&size), 8);
    t.append(reinterpret_cast<const char*>(&sum), 8);
    return t;
}

// Calls step(bytes, n) over bytes [from, to) of what `out` holds, read back from the file.
template <typename Step> void for_each_chunk(OutputFile& out, std::uint64_t from, std::uint64_t to, Step step) {
    std::vector<char> chunk(1 << 20);
    for (std::uint64_t at = from; at < to;) {
        const std::size_t n = std::size_t(std::min<std::uint64_t>(to - at, chunk.size()));
        out.read_at(at, chunk.data(), n);
        step(chunk.data(), n);
        at += n;
    }
}

// OpenVDB's archive writer to any seekable stream (File::write insists on its own std::ofstream,
// whose failed writes it never checks). Seekable, as File writes it: grid offsets are stored.
// It writes the bytes Archive::write(os, grids, true, meta) writes for `count` uniquely named grids,
// but takes them one at a time from make(n), so only one grid is in memory at once.
struct ArchiveWriter : openvdb::io::Archive {
    template <typename Make> void write_to(std::ostream& os, std::int32_t count, const openvdb::MetaMap& meta, Make make) const {
        namespace io = openvdb::io;
        // The stream metadata must outlive the writes: the stream holds it by a plain pointer.
        io::StreamMetadata::Ptr stream_meta = io::getStreamMetadataPtr(os);
        if (!stream_meta) {
            stream_meta.reset(new io::StreamMetadata);
            io::setStreamMetadataPtr(os, stream_meta, /*transfer=*/false);
        }
        io::setDataCompression(os, compression());
        io::setWriteGridStatsMetadata(os, isGridStatsMetadataEnabled());
        writeHeader(os, /*seekable=*/true);
        meta.writeMeta(os);
        os.write(reinterpret_cast<const char*>(&count), sizeof count);
        std::set<std::string> names;
        for (std::int32_t n = 0; n < count; ++n) {
            openvdb::GridBase::ConstPtr grid = make(n);
            // Archive::write would rename a repeated or empty name ("name[0]"); readers look grids up by name.
            if (!grid || grid->getName().empty() || !names.insert(grid->getName()).second)
                throw Error("write_volume: grid " + std::to_string(n) +
                            (grid ? " '" + grid->getName() + "' is unnamed or repeated" : " is missing"));
            io::GridDescriptor gd(grid->getName(), grid->type(), grid->saveFloatAsHalf());
            writeGrid(gd, grid, os, /*seekable=*/true);
            io::setDataCompression(os, compression()); // writeGrid sets per-grid options
        }
    }
};

// OpenVDB stamps each file with a random UUID (36 ASCII characters after the 21-byte header:
// magic, file version, library version, grid-offsets flag). Replace it with one derived from the
// rest of the file, so the same bake gives a bit-identical file on every run and thread count;
// then append the checksum trailer. Both are computed from the bytes read back from the file.
void seal_volume(OutputFile& out) {
    constexpr std::uint64_t kAt = 21, kLen = 36;
    char head[kAt + kLen];
    if (out.size() < kAt + kLen) throw Error(out.path() + ": OpenVDB wrote only " + std::to_string(out.size()) + " bytes");
    out.read_at(0, head, sizeof head);
    if (head[kAt + 8] != '-' || head[kAt + 13] != '-') throw Error(out.path() + ": unexpected OpenVDB header layout");
    std::uint64_t h1 = 0xcbf29ce484222325ull, h2 = 0x84222325cbf29ce4ull;
    auto mix = [&](const char* p, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i) {
            const auto c = static_cast<unsigned char>(p[i]);
            h1 = (h1 ^ c) * 0x100000001b3ull;
            h2 = (h2 ^ c) * 0x100000001b3ull + 0x9e3779b97f4a7c15ull;
        }
    };
    mix(head, kAt);
    for_each_chunk(out, kAt + kLen, out.size(), mix);
    char uuid[40];
    std::snprintf(uuid, sizeof uuid, "%08x-%04x-%04x-%04x-%012llx", unsigned(h1 >> 32), unsigned((h1 >> 16) & 0xffff),
                  unsigned(h1 & 0xffff), unsigned(h2 >> 48), (unsigned long long)(h2 & 0xffffffffffffull));
    out.write_at(kAt, uuid, kLen);
    // The checksum trailer: OpenVDB has no checksum of its own and reads corrupted voxel data
    // silently; readers of the file ignore bytes after the last grid, so vdb_print still works.
    const std::uint64_t size = out.size();
    std::uint64_t sum = kFnvOffset;
    for_each_chunk(out, 0, size, [&](const char* p, std::size_t n) { sum = fnv1a(p, n, sum); });
    out.write(checksum_trailer(size, sum));
}

// Checks the trailer before OpenVDB parses anything: truncation and corruption are caught here.
// `file` is read, `path` named in messages (they differ while a written volume is verified).
void verify_checksum(const std::string& file, const std::string& path) {
    require_regular_file(file, "volume file");
    std::ifstream f(file, std::ios::binary | std::ios::ate);
    if (!f) throw Error(path + ": cannot open volume file");
    const std::uint64_t total = std::uint64_t(f.tellg());
    char trailer[24];
    if (total < 24 || !f.seekg(std::streamoff(total - 24)) || !f.read(trailer, 24) || std::memcmp(trailer, kTrailerMagic, 8) != 0)
        throw Error(path + ": no tprobe checksum at the end: the file is truncated, or was written before volume format 2 "
                           "(re-bake it), or not by tprobe");
    std::uint64_t size, sum;
    std::memcpy(&size, trailer + 8, 8);
    std::memcpy(&sum, trailer + 16, 8);
    if (size != total - 24) throw Error(path + ": the checksum trailer does not match the file's length (truncated or spliced)");
    // Hashed in chunks: OpenVDB reads the file again next, so do not hold a copy of it.
    f.seekg(0);
    std::vector<char> chunk(1 << 20);
    std::uint64_t h = kFnvOffset;
    for (std::uint64_t left = size; left > 0;) {
        const std::size_t n = std::size_t(std::min<std::uint64_t>(left, chunk.size()));
        if (!f.read(chunk.data(), std::streamsize(n))) throw Error(path + ": read error while checking the checksum");
        h = fnv1a(chunk.data(), n, h);
        left -= n;
    }
    if (h != sum) throw Error(path + ": the file is corrupted (checksum mismatch)");
}

} // namespace

namespace {
constexpr int kFreeDistanceGrids = (kVisibilityDataBytes + 3) / 4; // 7
std::int32_t pack_free(const ProbeRecord& p, int g) {
    std::uint32_t v = 0;
    for (int b = 0; b < 4 && 4 * g + b < kVisibilityDataBytes; ++b)
        v |= std::uint32_t(p.free[size_t(4 * g + b)]) << (8 * b);
    return std::int32_t(v);
}
void unpack_free(std::int32_t packed, int g, ProbeRecord& p) {
    for (int b = 0; b < 4 && 4 * g + b < kVisibilityDataBytes; ++b)
        p.free[size_t(4 * g + b)] = std::uint8_t(std::uint32_t(packed) >> (8 * b));
}
} // namespace

std::string volume_checksum_trailer(const char* bytes, std::size_t n) {
    return checksum_trailer(n, fnv1a(bytes, n));
}

namespace {
// Level 0's grids carry the plain names; level L's add "_level<L>" and a transform of its spacing.
std::string level_name(const std::string& name, int level) {
    return level == 0 ? name : name + "_level" + std::to_string(level);
}

// The grids of one level, in file order.
constexpr int kDeltaGrids = 4;
constexpr int kGridsPerLevel = 4 + kFreeDistanceGrids + 2 + 9 + 5 + kDeltaGrids;

// With only_nonzero, probes whose value is zero stay inactive (the background, zero, reads back):
// the delta lights' grids cost nothing in scenes without delta lights.
template <typename GridT, typename Value>
openvdb::GridBase::Ptr level_grid(const ProbeVolume& vol, int level, const std::string& name, const std::string& units, Value value,
                                  bool only_nonzero = false) {
    auto g = make_grid<GridT>(level_name(name, level), openvdb::math::Transform::createLinearTransform(vol.spacing_at(level)), units);
    auto acc = g->getAccessor();
    for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
        const ProbeRecord& p = vol.probes[n];
        const auto x = value(p);
        if (only_nonzero && x == decltype(x)(0)) continue;
        acc.setValue(Coord(p.i, p.j, p.k), x);
    }
    return g;
}

// The exact part's grids, and its emitters' share (optional on read: a volume without them has
// no exact part, or none of it the emitters').
const char* const kDeltaGridNames[kDeltaGrids] = {"delta_tvec_v", "delta_tvec_ycocg", "delta_emitters_tvec_v", "delta_emitters_tvec_ycocg"};
openvdb::Vec3s delta_value(const ProbeRecord& p, int g) {
    const TVectorf& d = g < 2 ? p.delta : p.delta_emitters;
    return g % 2 == 0 ? to_vdb(d.v) : openvdb::Vec3s(d.Y, d.Co, d.Cg);
}
void set_delta_value(ProbeRecord& p, int g, const openvdb::Vec3s& v) {
    TVectorf& d = g < 2 ? p.delta : p.delta_emitters;
    if (g % 2 == 0)
        d.v = from_vdb(v);
    else
        d.Y = v.x(), d.Co = v.y(), d.Cg = v.z();
}

// A light-group layer's grids (ProbeVolume::layer_names): "layer_<group>_" and one of these, per
// level; the exact parts only where non-zero, as the payload's.
constexpr int kLayerGrids = 16;
const char* const kLayerGridFields[kLayerGrids] = {"tvec_v",
                                                   "tvec_ycocg",
                                                   "sh_c0",
                                                   "sh_c1",
                                                   "sh_c2",
                                                   "sh_c3",
                                                   "sh_c4",
                                                   "sh_c5",
                                                   "sh_c6",
                                                   "sh_c7",
                                                   "sh_c8",
                                                   "variance_luma",
                                                   "delta_tvec_v",
                                                   "delta_tvec_ycocg",
                                                   "delta_emitters_tvec_v",
                                                   "delta_emitters_tvec_ycocg"};
std::string layer_grid_name(const std::string& group, int field) {
    return "layer_" + group + "_" + kLayerGridFields[field];
}
openvdb::Vec3s layer_vec3(const ProbeLayer& l, int field) {
    if (field == 0) return to_vdb(l.t.v);
    if (field == 1) return openvdb::Vec3s(l.t.Y, l.t.Co, l.t.Cg);
    if (field < 11) return to_vdb(l.sh.c[field - 2]);
    const TVectorf& d = field < 14 ? l.delta : l.delta_emitters;
    return field % 2 == 0 ? to_vdb(d.v) : openvdb::Vec3s(d.Y, d.Co, d.Cg);
}
void set_layer_vec3(ProbeLayer& l, int field, const openvdb::Vec3s& v) {
    if (field == 0)
        l.t.v = from_vdb(v);
    else if (field == 1)
        l.t.Y = v.x(), l.t.Co = v.y(), l.t.Cg = v.z();
    else if (field < 11)
        l.sh.c[field - 2] = from_vdb(v);
    else {
        TVectorf& d = field < 14 ? l.delta : l.delta_emitters;
        if (field % 2 == 0)
            d.v = from_vdb(v);
        else
            d.Y = v.x(), d.Co = v.y(), d.Cg = v.z();
    }
}
bool layer_finite(const ProbeLayer& l) {
    bool finite = std::isfinite(l.var_luma);
    for (int f = 0; f < kLayerGrids && finite; ++f) {
        if (f == 11) continue; // the variance, above
        const openvdb::Vec3s v = layer_vec3(l, f);
        finite = std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
    }
    return finite;
}
// Sky visibility (probe_volume.hpp's SkyVisibility), with layers and an environment: word w of
// each probe's open cells in grid "sky_visibility_<w>", per level.
constexpr int kSkyGrids = kSkyCells / 32;
std::string sky_grid_name(int w) {
    return "sky_visibility_" + std::to_string(w);
}
int grids_per_level(const ProbeVolume& v) {
    return kGridsPerLevel + kLayerGrids * int(v.layer_names.size()) + (v.sky_group.empty() ? 0 : kSkyGrids);
}

// The sky a volume was baked under (ProbeVolume::sky_cells) as metadata: its kSkyCells x 27
// floats, cell by cell, coefficient by coefficient, RGB, as C hexadecimal floats (exact).
std::string sky_cells_text(const SkyCells& cells) {
    std::string out;
    char buf[32];
    for (const SHL2RGB<float>& cell : cells)
        for (int c = 0; c < 9; ++c)
            for (int ch = 0; ch < 3; ++ch) {
                std::snprintf(buf, sizeof buf, "%a", double(cell.c[c][ch]));
                out += (out.empty() ? "" : " ") + std::string(buf);
            }
    return out;
}
SkyCells parse_sky_cells(const std::string& text, const std::string& path) {
    SkyCells cells(kSkyCells);
    const char* at = text.c_str();
    for (int n = 0; n < kSkyCells * 27; ++n) {
        char* end = nullptr;
        const double x = std::strtod(at, &end);
        if (end == at || !std::isfinite(x) || std::fabs(x) > double(std::numeric_limits<float>::max()))
            throw Error(path + ": metadata sky_cells: value " + std::to_string(n) + " is missing or not a finite float (expected " +
                        std::to_string(kSkyCells * 27) + ")");
        cells[std::size_t(n / 27)].c[(n % 27) / 3][n % 3] = float(x);
        at = end;
    }
    while (*at == ' ')
        ++at;
    if (*at) throw Error(path + ": metadata sky_cells: more than " + std::to_string(kSkyCells * 27) + " values");
    return cells;
}

// Layer grid g (0 .. kLayerGrids * layers - 1) of a level.
openvdb::GridBase::Ptr make_layer_grid(const ProbeVolume& v, int l, int g) {
    const int layer = g / kLayerGrids, field = g % kLayerGrids;
    const std::string name = layer_grid_name(v.layer_names[std::size_t(layer)], field);
    const ProbeLayer none{};
    auto of = [&v, layer, &none](const ProbeRecord& p) -> const ProbeLayer& {
        const ProbeLayer* ls = v.layers_of(p);
        return ls ? ls[layer] : none;
    };
    if (field == 11) return level_grid<openvdb::FloatGrid>(v, l, name, "(W m^-2)^2", [&](const ProbeRecord& p) { return of(p).var_luma; });
    const char* units = field < 2 ? "W m^-2" : field < 11 ? "W m^-2 sr^-1 (SH coefficient)" : "W m^-2 (the exact part)";
    return level_grid<openvdb::Vec3SGrid>(
        v, l, name, units, [&](const ProbeRecord& p) { return layer_vec3(of(p), field); }, field >= 12);
}

// Grid g (0 .. grids_per_level - 1) of a level, built from the records.
openvdb::GridBase::Ptr make_level_grid(const ProbeVolume& v, int l, int g) {
    const int layer_grids = kLayerGrids * int(v.layer_names.size());
    if (g >= kGridsPerLevel + layer_grids) {
        const int w = g - kGridsPerLevel - layer_grids;
        return level_grid<openvdb::Int32Grid>(
            v, l, sky_grid_name(w), "sky cells 32w to 32w + 31 open, bit b for cell 32w + b (probe_volume.hpp's SkyVisibility)",
            [&v, w](const ProbeRecord& p) {
                const SkyVisibility* s = v.sky_of(p);
                return s ? std::int32_t(s->bits[w]) : 0;
            },
            true);
    }
    if (g >= kGridsPerLevel) return make_layer_grid(v, l, g - kGridsPerLevel);
    using openvdb::FloatGrid;
    using openvdb::Int32Grid;
    using openvdb::Vec3SGrid;
    const std::string sh_units = "W m^-2 sr^-1 (SH coefficient)";
    if (g == 0)
        return level_grid<Int32Grid>(v, l, "probe_flags",
                                     "bit 0 valid, bit 1 relocated, bit 2 filled by dilation, bit 3 added by lighting-driven refinement, "
                                     "bit 4 emitters' direct light in the sampled part (penumbra)",
                                     [](const ProbeRecord& p) {
                                         return (p.valid ? 1 : 0) | (p.relocated ? 2 : 0) | (p.filled ? 4 : 0) | (p.refined ? 8 : 0) |
                                                (p.emitters_sampled ? 16 : 0);
                                     });
    if (g == 1) return level_grid<Vec3SGrid>(v, l, "probe_offset", "scene units", [](const ProbeRecord& p) { return to_vdb(p.offset); });
    if (g == 2) return level_grid<FloatGrid>(v, l, "backface_fraction", "fraction", [](const ProbeRecord& p) { return p.backface; });
    if (g == 3)
        return level_grid<Int32Grid>(v, l, "visibility", "bit per neighbour",
                                     [](const ProbeRecord& p) { return std::int32_t(p.visibility); });
    g -= 4;
    if (g < kFreeDistanceGrids)
        return level_grid<Int32Grid>(v, l, "visibility_planes_" + std::to_string(g),
                                     "bytes 4g .. 4g + 3 of the probe's visibility data (visibility.hpp), byte 4g + b in bits 8b",
                                     [g](const ProbeRecord& p) { return pack_free(p, g); });
    g -= kFreeDistanceGrids;
    if (g == 0) return level_grid<Vec3SGrid>(v, l, "tvec_v", "W m^-2", [](const ProbeRecord& p) { return to_vdb(p.t.v); });
    if (g == 1)
        return level_grid<Vec3SGrid>(v, l, "tvec_ycocg", "W m^-2",
                                     [](const ProbeRecord& p) { return openvdb::Vec3s(p.t.Y, p.t.Co, p.t.Cg); });
    g -= 2;
    if (g < 9)
        return level_grid<Vec3SGrid>(v, l, "sh_c" + std::to_string(g), sh_units, [g](const ProbeRecord& p) { return to_vdb(p.sh.c[g]); });
    g -= 9;
    if (g == 0) return level_grid<Vec3SGrid>(v, l, "zh3_zonal", sh_units, [](const ProbeRecord& p) { return to_vdb(p.zh3_zonal); });
    if (g == 1) return level_grid<FloatGrid>(v, l, "variance_luma", "(W m^-2)^2", [](const ProbeRecord& p) { return p.var_luma; });
    if (g == 2) return level_grid<FloatGrid>(v, l, "variance_t_only", "(W m^-2)^2", [](const ProbeRecord& p) { return p.var_t_only; });
    if (g == 3) return level_grid<Int32Grid>(v, l, "samples", "count", [](const ProbeRecord& p) { return std::int32_t(p.samples); });
    if (g == 4)
        return level_grid<FloatGrid>(v, l, "variance_v", "(W m^-2)^2, trace; negative: not measured",
                                     [](const ProbeRecord& p) { return p.var_v; });
    g -= 5;
    if (g < kDeltaGrids)
        return level_grid<Vec3SGrid>(
            v, l, kDeltaGridNames[g], g < 2 ? "W m^-2 (the exact part)" : "W m^-2 (the exact part's emitter light)",
            [g](const ProbeRecord& p) { return delta_value(p, g); }, true);
    throw Error("write_volume: no grid " + std::to_string(g));
}
} // namespace

void write_volume(const ProbeVolume& vol, const std::string& path) {
    // A file no reader would accept is not written: a non-finite number means light beyond what
    // float storage holds (limits::kMaxRadiance keeps inputs inside it).
    for (const ProbeRecord& p : vol.probes)
        if (!record_finite(p)) {
            char buf[200];
            std::snprintf(buf, sizeof buf, "probe (%d, %d, %d) of level %d: its light overflows single precision (Y %g, variance %g)",
                          int(p.i), int(p.j), int(p.k), int(p.level), double(p.t.Y), double(p.var_luma));
            throw Error(path + ": " + buf +
                        ": a light, emitter or environment is too bright for the volume's float storage "
                        "(or too close to a probe); scale the scene's radiance down. Nothing was written");
        }
    for (const ProbeLayer& l : vol.layer_pool)
        if (!layer_finite(l)) throw Error(path + ": a light-group layer holds a NaN or infinite value; nothing was written");
    openvdb::initialize();
    openvdb::MetaMap meta;
    for (const auto& kv : vol.meta)
        meta.insertMeta(kv.first, openvdb::StringMetadata(kv.second));
    meta.insertMeta("tprobe_format_version", openvdb::StringMetadata(std::to_string(kVolumeFormatVersion)));
    meta.insertMeta("probe_levels", openvdb::StringMetadata(std::to_string(vol.levels)));
    meta.insertMeta("probe_level_ratio", openvdb::StringMetadata(std::to_string(vol.level_ratio)));
    if (!vol.layer_names.empty()) {
        std::string names;
        for (const std::string& n : vol.layer_names)
            names += (names.empty() ? "" : ",") + n;
        meta.insertMeta("light_layers", openvdb::StringMetadata(names));
    }
    if (!vol.sky_group.empty()) {
        if (std::find(vol.layer_names.begin(), vol.layer_names.end(), vol.sky_group) == vol.layer_names.end() ||
            vol.sky_cells.size() != std::size_t(kSkyCells))
            throw Error(path + ": the sky visibility's group '" + vol.sky_group + "' is not a layer, or its sky is not " +
                        std::to_string(kSkyCells) + " cells; nothing was written");
        meta.insertMeta("sky_group", openvdb::StringMetadata(vol.sky_group));
        meta.insertMeta("sky_cells", openvdb::StringMetadata(sky_cells_text(vol.sky_cells)));
    }
    OutputFile out(path);
    {
        std::ostream os(&out.stream_buffer());
        try {
            const int per_level = grids_per_level(vol);
            ArchiveWriter().write_to(os, std::int32_t(vol.levels * per_level), meta,
                                     [&](std::int32_t n) { return make_level_grid(vol, int(n / per_level), int(n % per_level)); });
        } catch (const std::exception& e) {
            out.check_stream(); // a failed write is the cause the user needs to see
            throw Error(path + ": cannot write volume: " + e.what());
        }
        os.flush();
        out.check_stream();
        if (!os) throw Error(path + ": cannot write volume: the stream failed without an operating-system error");
    }
    seal_volume(out);
    // What is renamed into place must pass the checks read_volume makes.
    out.commit([&](const std::string& temp) {
        try {
            verify_checksum(temp, path);
        } catch (const Error& e) {
            throw Error(path + ": the written volume failed its read-back check (" + e.what() + "); " + path + " was not replaced");
        }
    });
}

namespace {
// Runs an OpenVDB call, reporting its failures as an unreadable file (our own errors pass as they are).
template <typename F> auto vdb_call(const std::string& path, F f) -> decltype(f()) {
    try {
        return f();
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw Error(path + ": not a readable OpenVDB file: " + e.what());
    }
}

// Reads one grid of the level and passes each record of [first, last) the grid's value at its
// coordinate; the grid is freed on return.
template <typename GridT, typename Set>
void read_field(openvdb::io::File& file, const std::string& name, const std::string& path, ProbeRecord* first, ProbeRecord* last, Set set) {
    const auto grid = openvdb::gridPtrCast<GridT>(vdb_call(path, [&] { return file.readGrid(name); }));
    if (!grid) throw Error(path + ": grid '" + name + "' changed type while it was read");
    auto acc = grid->getConstAccessor();
    for (ProbeRecord* p = first; p != last; ++p)
        set(*p, acc.getValue(Coord(p->i, p->j, p->k)));
}

// `heads` holds every grid's metadata and transform (no voxels): the checks of names, types and
// voxel sizes run on them before any voxel is read. Then each grid is read and freed in turn.
void read_level(openvdb::io::File& file, const openvdb::GridPtrVecPtr& heads, int level, const std::string& path, ProbeVolume& vol) {
    using openvdb::FloatGrid;
    using openvdb::Int32Grid;
    using openvdb::Vec3SGrid;
    const auto name = [&](const std::string& n) { return level_name(n, level); };
    auto flags = get_grid<Int32Grid>(heads, name("probe_flags"), path);
    get_grid<Vec3SGrid>(heads, name("probe_offset"), path);
    get_grid<FloatGrid>(heads, name("backface_fraction"), path);
    get_grid<Int32Grid>(heads, name("visibility"), path);
    for (int g = 0; g < kFreeDistanceGrids; ++g)
        get_grid<Int32Grid>(heads, name("visibility_planes_" + std::to_string(g)), path);
    get_grid<Vec3SGrid>(heads, name("tvec_v"), path);
    get_grid<Vec3SGrid>(heads, name("tvec_ycocg"), path);
    for (int i = 0; i < 9; ++i)
        get_grid<Vec3SGrid>(heads, name("sh_c" + std::to_string(i)), path);
    get_grid<Vec3SGrid>(heads, name("zh3_zonal"), path);
    get_grid<FloatGrid>(heads, name("variance_luma"), path);
    get_grid<FloatGrid>(heads, name("variance_t_only"), path);
    get_grid<Int32Grid>(heads, name("samples"), path);
    const auto vox = flags->transform().voxelSize();
    if (!flags->transform().isLinear() || !(vox.x() > 0) || vox.x() != vox.y() || vox.x() != vox.z() || !std::isfinite(vox.x()))
        throw Error(path + ": " + name("probe_flags") + " has a non-uniform or non-linear transform");
    if (level == 0)
        vol.spacing = vox.x();
    else if (!(std::fabs(vox.x() - vol.spacing_at(level)) <= 1e-9 * vol.spacing_at(level)))
        throw Error(path + ": " + name("probe_flags") + " has voxel size " + std::to_string(vox.x()) + ", expected " +
                    std::to_string(vol.spacing_at(level)) + " (level 0's spacing times probe_level_ratio^" + std::to_string(level) + ")");

    // The records, in the flags grid's voxel order (sorted with the other levels afterwards).
    const size_t begin = vol.probes.size();
    {
        const auto grid = openvdb::gridPtrCast<Int32Grid>(vdb_call(path, [&] { return file.readGrid(name("probe_flags")); }));
        if (!grid) throw Error(path + ": grid '" + name("probe_flags") + "' changed type while it was read");
        vol.probes.reserve(begin + size_t(grid->activeVoxelCount()));
        for (auto it = grid->cbeginValueOn(); it; ++it) {
            const Coord c = it.getCoord();
            ProbeRecord p;
            p.i = c.x(), p.j = c.y(), p.k = c.z();
            p.level = std::uint8_t(level);
            p.valid = (*it & 1) != 0;
            p.relocated = (*it & 2) != 0;
            p.refined = (*it & 8) != 0;
            p.emitters_sampled = (*it & 16) != 0;
            p.filled = (*it & 4) != 0;
            vol.probes.push_back(p);
        }
    }
    ProbeRecord* const first = vol.probes.data() + begin;
    ProbeRecord* const last = vol.probes.data() + vol.probes.size();
    read_field<Vec3SGrid>(file, name("probe_offset"), path, first, last,
                          [](ProbeRecord& p, const openvdb::Vec3s& v) { p.offset = from_vdb(v); });
    read_field<FloatGrid>(file, name("backface_fraction"), path, first, last, [](ProbeRecord& p, float v) { p.backface = v; });
    read_field<Int32Grid>(file, name("visibility"), path, first, last,
                          [](ProbeRecord& p, std::int32_t v) { p.visibility = std::uint32_t(v); });
    for (int g = 0; g < kFreeDistanceGrids; ++g)
        read_field<Int32Grid>(file, name("visibility_planes_" + std::to_string(g)), path, first, last,
                              [g](ProbeRecord& p, std::int32_t v) { unpack_free(v, g, p); });
    read_field<Vec3SGrid>(file, name("tvec_v"), path, first, last, [](ProbeRecord& p, const openvdb::Vec3s& v) { p.t.v = from_vdb(v); });
    read_field<Vec3SGrid>(file, name("tvec_ycocg"), path, first, last,
                          [](ProbeRecord& p, const openvdb::Vec3s& v) { p.t.Y = v.x(), p.t.Co = v.y(), p.t.Cg = v.z(); });
    for (int i = 0; i < 9; ++i)
        read_field<Vec3SGrid>(file, name("sh_c" + std::to_string(i)), path, first, last,
                              [i](ProbeRecord& p, const openvdb::Vec3s& v) { p.sh.c[i] = from_vdb(v); });
    read_field<Vec3SGrid>(file, name("zh3_zonal"), path, first, last,
                          [](ProbeRecord& p, const openvdb::Vec3s& v) { p.zh3_zonal = from_vdb(v); });
    read_field<FloatGrid>(file, name("variance_luma"), path, first, last, [](ProbeRecord& p, float v) { p.var_luma = v; });
    read_field<FloatGrid>(file, name("variance_t_only"), path, first, last, [](ProbeRecord& p, float v) { p.var_t_only = v; });
    read_field<Int32Grid>(file, name("samples"), path, first, last,
                          [](ProbeRecord& p, std::int32_t v) { p.samples = std::uint32_t(std::max(0, v)); });
    // Optional: volumes written before it was stored lack it, and their records keep var_v < 0.
    auto present = [&](const std::string& grid) {
        for (const auto& head : *heads)
            if (head->getName() == grid) return true;
        return false;
    };
    if (present(name("variance_v"))) {
        get_grid<FloatGrid>(heads, name("variance_v"), path); // its type
        read_field<FloatGrid>(file, name("variance_v"), path, first, last, [](ProbeRecord& p, float v) { p.var_v = v; });
    }
    for (int g = 0; g < kDeltaGrids; ++g) {
        if (!present(name(kDeltaGridNames[g]))) continue;
        get_grid<Vec3SGrid>(heads, name(kDeltaGridNames[g]), path); // its type
        read_field<Vec3SGrid>(file, name(kDeltaGridNames[g]), path, first, last,
                              [g](ProbeRecord& p, const openvdb::Vec3s& v) { set_delta_value(p, g, v); });
    }
    // The layers: every grid of every layer the metadata names (their exact parts may be absent:
    // all zero).
    const std::size_t K = vol.layer_names.size();
    vol.add_layer_slots(first, std::size_t(last - first));
    for (std::size_t layer = 0; layer < K; ++layer)
        for (int f = 0; f < kLayerGrids; ++f) {
            const std::string grid = name(layer_grid_name(vol.layer_names[layer], f));
            auto at = [&vol, K, layer](ProbeRecord& p) -> ProbeLayer& { return vol.layer_pool[std::size_t(p.layer_slot) * K + layer]; };
            if (f >= 12 && !present(grid)) continue;
            if (f == 11) {
                get_grid<FloatGrid>(heads, grid, path);
                read_field<FloatGrid>(file, grid, path, first, last, [&](ProbeRecord& p, float v) { at(p).var_luma = v; });
            } else {
                get_grid<Vec3SGrid>(heads, grid, path);
                read_field<Vec3SGrid>(file, grid, path, first, last,
                                      [&](ProbeRecord& p, const openvdb::Vec3s& v) { set_layer_vec3(at(p), f, v); });
            }
        }
    for (std::size_t s = vol.layer_pool.size() - std::size_t(last - first) * K; s < vol.layer_pool.size(); ++s)
        if (!layer_finite(vol.layer_pool[s])) throw Error(path + ": a light-group layer holds a NaN or infinite value");
    if (!vol.sky_group.empty()) {
        vol.sky_pool.resize(vol.layer_pool.size() / K);
        for (int w = 0; w < kSkyGrids; ++w) {
            get_grid<Int32Grid>(heads, name(sky_grid_name(w)), path);
            read_field<Int32Grid>(file, name(sky_grid_name(w)), path, first, last,
                                  [&](ProbeRecord& p, std::int32_t v) { vol.sky_pool[p.layer_slot].bits[w] = std::uint32_t(v); });
        }
    }
    for (const ProbeRecord* q = first; q != last; ++q) {
        const ProbeRecord& p = *q;
        if (!record_finite(p))
            throw Error(path + ": probe (" + std::to_string(p.i) + ", " + std::to_string(p.j) + ", " + std::to_string(p.k) +
                        ") holds a NaN or infinite value");
    }
}

// The light_layers metadata: comma-separated group names (scene.hpp's rule), each once, at most
// kMaxLightGroups.
std::vector<std::string> parse_layer_names(const std::string& text, const std::string& path) {
    std::vector<std::string> names;
    std::size_t at = 0;
    while (at <= text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        const std::string n = text.substr(at, comma - at);
        if (!valid_light_group_name(n) || std::find(names.begin(), names.end(), n) != names.end() || int(names.size()) == kMaxLightGroups)
            throw Error(path + ": metadata light_layers '" + text + "': expected 1 to " + std::to_string(kMaxLightGroups) +
                        " distinct light-group names (letters, digits, '_', '-') separated by commas");
        names.push_back(n);
        at = comma + 1;
    }
    return names;
}

int level_setting(const ProbeVolume& vol, const std::string& key, int fallback, int lo, int hi, const std::string& path) {
    const auto it = vol.meta.find(key);
    if (it == vol.meta.end()) return fallback;
    int v = 0;
    try {
        size_t used = 0;
        v = std::stoi(it->second, &used);
        if (used != it->second.size()) throw std::invalid_argument("trailing characters");
    } catch (...) {
        throw Error(path + ": metadata " + key + " '" + it->second + "' is not a whole number");
    }
    if (v < lo || v > hi)
        throw Error(path + ": metadata " + key + " is " + std::to_string(v) + ", expected " + std::to_string(lo) + " to " +
                    std::to_string(hi));
    return v;
}
} // namespace

ProbeVolume read_volume(const std::string& path) {
    openvdb::initialize();
    verify_checksum(path, path);
    openvdb::io::File file(path);
    openvdb::GridPtrVecPtr heads;
    openvdb::MetaMap::Ptr meta;
    vdb_call(path, [&] {
        file.open(false);
        meta = file.getMetadata();
        heads = file.readAllGridMetadata();
    });
    ProbeVolume vol;
    for (auto it = meta->beginMeta(); it != meta->endMeta(); ++it)
        vol.meta[it->first] = it->second->str();
    const auto fv = vol.meta.find("tprobe_format_version");
    if (fv == vol.meta.end()) throw Error(path + ": no tprobe_format_version metadata: not a tprobe volume");
    int version = 0;
    try {
        version = std::stoi(fv->second);
    } catch (...) {
        throw Error(path + ": tprobe_format_version '" + fv->second + "' is not a number");
    }
    if (version != kVolumeFormatVersion && version != 4) // 4: the same grids, one level
        throw Error(path + ": volume format version " + std::to_string(version) + " is not the supported version " +
                    std::to_string(kVolumeFormatVersion) +
                    (version > kVolumeFormatVersion
                         ? " (written by a newer tprobe)"
                         : " (written by an older tprobe, whose visibility data lookups cannot read: bake it again)"));
    vol.levels = level_setting(vol, "probe_levels", 1, 1, kMaxLevels, path);
    vol.level_ratio = level_setting(vol, "probe_level_ratio", 3, 2, 4, path);
    vol.meta.erase("probe_levels");
    vol.meta.erase("probe_level_ratio");
    if (const auto it = vol.meta.find("light_layers"); it != vol.meta.end()) {
        vol.layer_names = parse_layer_names(it->second, path);
        vol.meta.erase(it);
    }
    if (const auto it = vol.meta.find("sky_group"); it != vol.meta.end()) {
        vol.sky_group = it->second;
        vol.meta.erase(it);
        if (std::find(vol.layer_names.begin(), vol.layer_names.end(), vol.sky_group) == vol.layer_names.end())
            throw Error(path + ": metadata sky_group '" + vol.sky_group + "' is not one of the light_layers");
        const auto cells = vol.meta.find("sky_cells");
        if (cells == vol.meta.end()) throw Error(path + ": metadata sky_group without sky_cells");
        vol.sky_cells = parse_sky_cells(cells->second, path);
        vol.meta.erase(cells);
    }
    // Room for every level's records at once: growing the vector level by level would copy it, two
    // copies for a moment. The counts come from the grids' statistics metadata, so they are only a
    // hint (read_level reserves what it finds), bounded by what a file of this size can hold.
    std::uint64_t hint = 0;
    for (const auto& g : *heads)
        for (int level = 0; level < vol.levels; ++level)
            if (g->getName() == level_name("probe_flags", level))
                if (const auto count = g->getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_VOXEL_COUNT))
                    hint += std::uint64_t(std::max<std::int64_t>(0, count->value()));
    vol.probes.reserve(size_t(std::min<std::uint64_t>(hint, std::filesystem::file_size(path) / 64)));
    for (int level = 0; level < vol.levels; ++level)
        read_level(file, heads, level, path, vol);
    vdb_call(path, [&] { file.close(); });
    vol.sort();
    return vol;
}

std::uint64_t volume_scene_hash(const ProbeVolume& vol) {
    const auto it = vol.meta.find("scene_hash");
    if (it == vol.meta.end() || it->second.empty() || it->second.size() > 16) return 0;
    char* end = nullptr;
    const unsigned long long h = std::strtoull(it->second.c_str(), &end, 16);
    return end == it->second.c_str() + it->second.size() ? std::uint64_t(h) : 0;
}

std::string check_volume_scene(std::uint64_t volume_hash, const std::string& volume_path, const Scene& scene, bool allow_other) {
    if (volume_hash == 0 || volume_hash == scene.hash) return {};
    char buf[160];
    std::snprintf(buf, sizeof buf, "was baked from another scene (scene hash %016llx) than %s (%016llx)", (unsigned long long)volume_hash,
                  scene.path.c_str(), (unsigned long long)scene.hash);
    if (!allow_other)
        throw Error(volume_path + ": " + buf + ", or from an earlier version of it: bake it again, or pass --any-scene to use it anyway");
    return volume_path + " " + buf + "; used as asked (--any-scene)";
}

} // namespace tprobe
