// The brick atlas as KTX2 textures and a JSON descriptor (docs/ktx2.md): every texel array of the
// atlas as one 3D texture in the atlas's own 3D layout (brick (bx, by, bz) at texels
// (B+1)(bx, by, bz) + [0, B]^3), each level's indirection as an R32UI 3D texture, the visibility
// entries and the atlas header as raw little-endian files, and volume.json naming them all.
#include "tprobe/export.hpp"

#include "io/ktx2.hpp"
#include "io/output_file.hpp"
#include "tprobe/core/half.hpp"
#include "tprobe/core/tvector.hpp"
#include "tprobe/error.hpp"
#include "tprobe/runtime/runtime_atlas.hpp"
#include "tprobe/version.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

namespace tprobe {

namespace {

namespace fs = std::filesystem;

// One texel array of the atlas (brick after brick, x fastest within a brick) in the atlas's 3D
// layout: (B+1) atlas_bricks texels per axis, x fastest over the whole atlas; texels of no brick 0.
std::vector<unsigned char> to_3d(const rt::AtlasHeader& h, const unsigned char* array, std::uint32_t texel_bytes) {
    const std::uint64_t e = h.brick_size + 1, w = e * h.atlas_bricks[0], hh = e * h.atlas_bricks[1], d = e * h.atlas_bricks[2];
    std::vector<unsigned char> out(std::size_t(w * hh * d * texel_bytes), 0);
    for (std::uint64_t s = 0; s < h.brick_count; ++s) {
        const std::uint64_t bx = s % h.atlas_bricks[0], by = (s / h.atlas_bricks[0]) % h.atlas_bricks[1],
                            bz = s / (std::uint64_t(h.atlas_bricks[0]) * h.atlas_bricks[1]);
        for (std::uint64_t z = 0; z < e; ++z)
            for (std::uint64_t y = 0; y < e; ++y) {
                const std::uint64_t from = s * e * e * e + (z * e + y) * e;
                const std::uint64_t to = ((bz * e + z) * hh + (by * e + y)) * w + bx * e;
                std::memcpy(&out[std::size_t(to * texel_bytes)], array + from * texel_bytes, std::size_t(e * texel_bytes));
            }
    }
    return out;
}

// RGBA16F texels (stored = value * exposure) as RGBA32F values: half to float is exact, and so is
// the division by the power-of-two exposure.
std::vector<unsigned char> half_to_float(const std::vector<unsigned char>& half, float exposure) {
    std::vector<unsigned char> out(half.size() * 2);
    for (std::size_t i = 0; i < half.size() / 2; ++i) {
        std::uint16_t hb;
        std::memcpy(&hb, &half[2 * i], 2);
        const float v = half_bits_to_float(hb) / exposure;
        std::memcpy(&out[4 * i], &v, 4);
    }
    return out;
}

struct Writer {
    std::string dir;
    std::vector<std::pair<std::string, std::string>> files; // name, bytes
    void add(const std::string& name, std::string bytes) { files.emplace_back(name, std::move(bytes)); }
};

std::string channel_names(std::uint32_t channels) {
    std::string s;
    const std::pair<std::uint32_t, const char*> names[] = {{rt::kAtlasTVector, "tvector"}, {rt::kAtlasVisibility, "visibility"},
                                                           {rt::kAtlasZonal, "zonal"},     {rt::kAtlasSH1, "sh1"},
                                                           {rt::kAtlasTl2, "tl2"},         {rt::kAtlasLayers, "layers"}};
    for (const auto& [bit, name] : names)
        if (channels & bit) s += (s.empty() ? "" : " ") + std::string(name);
    return s;
}

// A folder that may take the export: absent, or an empty folder (replaced by the new one).
void check_destination(const std::string& dir) {
    check_new_or_empty_folder(dir, "export --ktx2");
}

// Writes every file into a new folder beside `dir`, then renames it to `dir` (an empty folder
// there is replaced): a failed export leaves nothing at `dir`.
void commit_folder(const Writer& w) {
    write_folder_atomically(w.dir, "export --ktx2", [&](const std::string& staging) {
        for (const auto& [name, bytes] : w.files)
            write_file_atomically(staging + "/" + name, bytes);
    });
}

} // namespace

void export_ktx2(const ProbeVolume& vol, const std::string& dir, const ExportOptions& opt, bool float32, Ktx2Stats& stats, int zstd_level) {
    if (zstd_level != 0 && (zstd_level < kKtx2ZstdMinLevel || zstd_level > kKtx2ZstdMaxLevel))
        throw Error("export --ktx2 --zstd " + std::to_string(zstd_level) + ": expected a Zstandard level from 1 to 22 (0: none)");
    check_destination(dir);
    AtlasStats as;
    const std::string bytes = export_atlas_bytes(vol, opt, as);
    rt::Atlas atlas;
    if (const rt::AtlasStatus s = atlas.load(bytes.data(), bytes.size()); s != rt::AtlasStatus::ok)
        throw Error(std::string("export --ktx2: the atlas does not load: ") + rt::atlas_status_text(s));
    const rt::AtlasHeader& h = *atlas.header();
    const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
    const std::uint32_t e = h.brick_size + 1, W = e * h.atlas_bricks[0], H = e * h.atlas_bricks[1], D = e * h.atlas_bricks[2];
    // A texel array spans every brick slot of the atlas (runtime_atlas.hpp), used or not: the
    // stride from one array to the next.
    const std::uint64_t texels = std::uint64_t(W) * H * D;
    const std::string writer = std::string("tprobe ") + tool_version();

    Writer w{dir, {}};
    nlohmann::ordered_json files = nlohmann::ordered_json::array();
    auto add_texture = [&](const std::string& name, const std::string& role, Ktx2Format f, std::uint32_t x, std::uint32_t y,
                           std::uint32_t z, const std::vector<unsigned char>& data) {
        w.add(name, ktx2_file({f, x, y, z, data.data()}, writer, {{"KTXorientation", z ? "rdi" : "rd"}}, zstd_level));
        files.push_back({{"name", name},
                         {"role", role},
                         {"format", ktx2_format_name(f)},
                         {"vk_format", std::uint32_t(f)},
                         {"extent", z ? nlohmann::ordered_json{x, y, z} : nlohmann::ordered_json{x, y}}});
    };
    // The texel arrays: (v.xyz, Y) and (Co, Cg, Z, 0); SH L1 in three; the probe texels; tl2's two.
    const Ktx2Format light = float32 ? Ktx2Format::r32g32b32a32_sfloat : Ktx2Format::r16g16b16a16_sfloat;
    auto light_texture = [&](const std::string& name, const std::string& role, const unsigned char* array) {
        std::vector<unsigned char> t = to_3d(h, array, 8);
        if (float32) t = half_to_float(t, h.exposure);
        add_texture(name, role, light, W, H, D, t);
    };
    const unsigned char* irr = base + h.sections[rt::kIrradiance].offset;
    light_texture("irradiance_0.ktx2", "irradiance: v.x v.y v.z Y", irr);
    light_texture("irradiance_1.ktx2", "irradiance: Co Cg Z 0", irr + texels * 8);
    if (h.channels & rt::kAtlasSH1) {
        const unsigned char* sh = base + h.sections[rt::kSH1Textures].offset;
        light_texture("sh1_0.ktx2", "sh1: c0.r c0.g c0.b c1.r", sh);
        light_texture("sh1_1.ktx2", "sh1: c1.g c1.b c2.r c2.g", sh + texels * 8);
        light_texture("sh1_2.ktx2", "sh1: c2.b c3.r c3.g c3.b", sh + texels * 16);
    }
    add_texture("probes.ktx2", "probes: offset x | y << 16, offset z | flags << 16, visibility entry, 0", Ktx2Format::r32g32b32a32_uint, W,
                H, D, to_3d(h, base + h.sections[rt::kProbes].offset, 16));
    if (h.channels & rt::kAtlasTl2) {
        const unsigned char* t = base + h.tl2.offset;
        add_texture("tl2_0.ktx2", "tl2: bytes 0-15", Ktx2Format::r32g32b32a32_uint, W, H, D, to_3d(h, t, 16));
        add_texture("tl2_1.ktx2", "tl2: bytes 16-21, 0, 0", Ktx2Format::r32g32_uint, W, H, D, to_3d(h, t + texels * 16, 8));
    }
    // The light-group layers: each layer's arrays as the atlas's own (runtime_atlas.hpp's layer
    // section), named layer<g>_<array>.
    nlohmann::ordered_json layers = nlohmann::ordered_json::array();
    if (h.channels & rt::kAtlasLayers) {
        const rt::AtlasLayerArrays arrays = rt::atlas_layer_arrays(texels, h.channels);
        for (int g = 0; g < atlas.layer_count(); ++g) {
            const unsigned char* lb = base + h.layers.offset + rt::kAtlasLayerTableBytes + std::uint64_t(g) * arrays.stride;
            const std::string prefix = "layer" + std::to_string(g) + "_", role = std::string("layer ") + atlas.layer_name(g) + ": ";
            const std::size_t first = files.size();
            light_texture(prefix + "irradiance_0.ktx2", role + "irradiance: v.x v.y v.z Y", lb + arrays.irradiance);
            light_texture(prefix + "irradiance_1.ktx2", role + "irradiance: Co Cg Z 0", lb + arrays.irradiance + texels * 8);
            if (h.channels & rt::kAtlasSH1) {
                const unsigned char* sh = lb + arrays.sh1;
                light_texture(prefix + "sh1_0.ktx2", role + "sh1: c0.r c0.g c0.b c1.r", sh);
                light_texture(prefix + "sh1_1.ktx2", role + "sh1: c1.g c1.b c2.r c2.g", sh + texels * 8);
                light_texture(prefix + "sh1_2.ktx2", role + "sh1: c2.b c3.r c3.g c3.b", sh + texels * 16);
            }
            if (h.channels & rt::kAtlasTl2) {
                const unsigned char* t = lb + arrays.tl2;
                add_texture(prefix + "tl2_0.ktx2", role + "tl2: bytes 0-15", Ktx2Format::r32g32b32a32_uint, W, H, D, to_3d(h, t, 16));
                add_texture(prefix + "tl2_1.ktx2", role + "tl2: bytes 16-21, 0, 0", Ktx2Format::r32g32_uint, W, H, D,
                            to_3d(h, t + texels * 16, 8));
            }
            nlohmann::ordered_json names = nlohmann::ordered_json::array();
            for (std::size_t k = first; k < files.size(); ++k)
                names.push_back(files[k]["name"]);
            layers.push_back({{"name", atlas.layer_name(g)}, {"textures", names}});
        }
    }
    nlohmann::ordered_json levels = nlohmann::ordered_json::array();
    for (std::uint32_t l = 0; l < h.levels; ++l) {
        const rt::AtlasLevel& lv = h.level[l];
        const std::uint64_t n = std::uint64_t(lv.bricks[0]) * lv.bricks[1] * lv.bricks[2];
        const unsigned char* first = base + h.sections[rt::kIndirection].offset + 4 * std::uint64_t(lv.indirection_first);
        const std::string name = "indirection_" + std::to_string(l) + ".ktx2";
        add_texture(name, "indirection of level " + std::to_string(l), Ktx2Format::r32_uint, lv.bricks[0], lv.bricks[1], lv.bricks[2],
                    std::vector<unsigned char>(first, first + 4 * n));
        levels.push_back({{"spacing", atlas.level_spacing(int(l))},
                          {"origin", {lv.origin[0], lv.origin[1], lv.origin[2]}},
                          {"bricks", {lv.bricks[0], lv.bricks[1], lv.bricks[2]}},
                          {"indirection", name}});
    }
    const std::string vis(bytes.data() + h.sections[rt::kVisibilityTable].offset, std::size_t(h.sections[rt::kVisibilityTable].size));
    w.add("visibility.bin", vis);
    w.add("atlas_header.bin", std::string(bytes.data(), sizeof(rt::AtlasHeader)));

    nlohmann::ordered_json d;
    d["format"] = "tprobe-ktx2";
    d["version"] = kKtx2DescriptorVersion;
    d["writer"] = writer;
    d["atlas_version"] = h.version;
    d["units"] = "lengths: scene units; irradiance, T-vector (v, Y, Co, Cg): W m^-2";
    d["decode"] = decode_name(Decode(h.decode));
    d["decode_index"] = h.decode;
    d["channels"] = channel_names(h.channels);
    d["channel_bits"] = h.channels;
    d["precision"] = float32 ? "float" : "half";
    d["supercompression"] = zstd_level ? "zstd" : "none";
    if (zstd_level) d["zstd_level"] = zstd_level;
    d["exposure"] = float32 ? 1.0f : h.exposure;
    d["spacing"] = h.spacing;
    d["level_ratio"] = h.level_ratio;
    d["brick_size"] = h.brick_size;
    d["atlas_bricks"] = {h.atlas_bricks[0], h.atlas_bricks[1], h.atlas_bricks[2]};
    d["atlas_extent"] = {W, H, D};
    d["bricks_used"] = h.brick_count;
    d["probes"] = h.probe_count;
    d["levels"] = levels;
    d["textures"] = files;
    if (!layers.empty())
        d["layers"] = {{"complete", atlas.layers_complete()},
                       {"blend", atlas.layers_complete() ? "sum of w_g layer_g" : "texel + sum of (w_g - 1) layer_g"},
                       {"list", layers}};
    d["visibility"] = {{"name", "visibility.bin"}, {"entries", h.visibility_count}, {"stride", rt::kAtlasVisibilityStride}};
    d["header"] = {{"name", "atlas_header.bin"}, {"bytes", sizeof(rt::AtlasHeader)}};
    w.add("volume.json", d.dump(1) + "\n");

    commit_folder(w);
    stats = Ktx2Stats{};
    stats.atlas = as;
    for (const auto& [name, b] : w.files)
        stats.files.push_back(name), stats.bytes += b.size();
}

} // namespace tprobe
