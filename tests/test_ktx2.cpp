// The KTX2 export (docs/ktx2.md): golden bytes of the writer, a reader written from the KTX 2.0
// and Khronos Data Format specifications that every exported file must pass, and a loader that
// finds each probe's light through volume.json and the textures alone.
#include "bake_helpers.hpp"
#include "io/ktx2.hpp"

#include <tprobe/core/half.hpp>
#include <tprobe/eval/engine_grids.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <zstd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

std::uint32_t u32(const std::string& f, std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, f.data() + at, 4);
    return v;
}
std::uint64_t u64(const std::string& f, std::size_t at) {
    std::uint64_t v;
    std::memcpy(&v, f.data() + at, 8);
    return v;
}

// A KTX2 file as the specification defines it; `problem` names the first rule it breaks.
struct Ktx2 {
    std::uint32_t vk_format = 0, type_size = 0, width = 0, height = 0, depth = 0;
    std::uint32_t bytes_per_texel = 0, channels = 0;
    std::map<std::string, std::string> kv;
    std::string texels, problem;
    bool zstd = false; // supercompression scheme 2: `texels` inflated
};

Ktx2 read_ktx2(const std::string& f) {
    Ktx2 k;
    auto fail = [&](const std::string& why) {
        if (k.problem.empty()) k.problem = why;
        return k;
    };
    static const unsigned char id[12] = {0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A};
    if (f.size() < 104 || std::memcmp(f.data(), id, 12) != 0) return fail("identifier");
    k.vk_format = u32(f, 12), k.type_size = u32(f, 16), k.width = u32(f, 20), k.height = u32(f, 24), k.depth = u32(f, 28);
    if (u32(f, 32) != 0 || u32(f, 36) != 1 || u32(f, 40) != 1 || (u32(f, 44) != 0 && u32(f, 44) != 2))
        return fail("layers, faces, levels, supercompression (none or Zstandard)");
    k.zstd = u32(f, 44) == 2;
    if (k.width == 0 || k.height == 0) return fail("extent");
    const std::uint32_t dfd_off = u32(f, 48), dfd_len = u32(f, 52), kvd_off = u32(f, 56), kvd_len = u32(f, 60);
    if (u64(f, 64) != 0 || u64(f, 72) != 0) return fail("supercompression global data");
    const std::uint64_t lvl_off = u64(f, 80), lvl_len = u64(f, 88), lvl_unc = u64(f, 96);
    if (dfd_off != 104 || dfd_off % 4 || std::uint64_t(dfd_off) + dfd_len > f.size()) return fail("dfd index");
    // Data format descriptor: dfdTotalSize, one basic block.
    if (u32(f, dfd_off) != dfd_len) return fail("dfdTotalSize");
    const std::size_t b = dfd_off + 4;
    if (u32(f, b) != 0) return fail("vendorId / descriptorType");
    const std::uint32_t version = u32(f, b + 4) & 0xffffu, block = u32(f, b + 4) >> 16;
    if (version != 2 || block < 24 || (block - 24) % 16 || 4 + block != dfd_len) return fail("versionNumber / descriptorBlockSize");
    const std::uint32_t model = f[b + 8] & 0xff, transfer = f[b + 10] & 0xff;
    if (model != 1 || transfer != 1) return fail("colour model RGBSDA, transfer linear");
    if (u32(f, b + 12) != 0) return fail("texel block 1x1x1");
    k.bytes_per_texel = std::uint8_t(f[b + 16]);
    k.channels = (block - 24) / 16;
    std::uint32_t bit = 0;
    for (std::uint32_t s = 0; s < k.channels; ++s) {
        const std::uint32_t w0 = u32(f, b + 24 + 16 * s);
        const std::uint32_t offset = w0 & 0xffffu, length = ((w0 >> 16) & 0xffu) + 1, type = w0 >> 24;
        if (offset != bit || length != 8 * k.type_size) return fail("sample bit layout");
        const bool flt = (type & 0x80u) != 0;
        const std::uint32_t lower = u32(f, b + 32 + 16 * s), upper = u32(f, b + 36 + 16 * s);
        // Unnormalised integers span 0..1, 8-bit normalised ones (VkFormat 37, R8G8B8A8_UNORM) 0..255.
        const std::uint32_t integer_upper = k.vk_format == 37 ? 255u : 1u;
        if (flt ? (lower != 0xBF800000u || upper != 0x3F800000u || (type & 0x40u) == 0) : (lower != 0 || upper != integer_upper))
            return fail("sample lower / upper");
        bit += length;
    }
    if (bit != 8 * k.bytes_per_texel) return fail("bytesPlane0");
    // Key/value data: sorted, each NUL-terminated, padded to 4 with zeros.
    if (kvd_len) {
        if (kvd_off % 4 || kvd_off != dfd_off + dfd_len || std::uint64_t(kvd_off) + kvd_len > f.size()) return fail("kvd index");
        std::size_t at = kvd_off;
        std::string last;
        while (at < kvd_off + kvd_len) {
            const std::uint32_t n = u32(f, at);
            const std::string e = f.substr(at + 4, n);
            const std::size_t nul = e.find('\0');
            if (nul == std::string::npos || e.back() != '\0') return fail("key/value NULs");
            const std::string key = e.substr(0, nul);
            if (!last.empty() && !(last < key)) return fail("keys sorted");
            k.kv[key] = e.substr(nul + 1, e.size() - nul - 2);
            last = key;
            at += 4 + n;
            for (; at % 4; ++at)
                if (f[at] != '\0') return fail("key/value padding");
        }
        if (at != kvd_off + kvd_len) return fail("kvdByteLength");
    }
    const std::uint64_t texels = std::uint64_t(k.width) * k.height * std::max(k.depth, 1u);
    // Section 3.9.7: a level aligned to lcm(texel bytes, 4), or to 1 when supercompressed; its
    // padding is the least that aligns it (the data follow the key/value data directly).
    const std::uint64_t align = k.zstd ? 1 : k.bytes_per_texel % 4 == 0 ? k.bytes_per_texel : 4 * k.bytes_per_texel;
    const std::uint64_t data_from = std::uint64_t(kvd_len ? kvd_off + kvd_len : dfd_off + dfd_len);
    if (lvl_off % align || lvl_off < data_from || lvl_off - data_from >= align || lvl_unc != texels * k.bytes_per_texel ||
        lvl_off + lvl_len != f.size())
        return fail("level index");
    if (!k.zstd) {
        if (lvl_len != lvl_unc) return fail("level byteLength");
        k.texels = f.substr(std::size_t(lvl_off), std::size_t(lvl_len));
        return k;
    }
    // Zstandard (section 3.12.3): one or more frames that inflate to uncompressedByteLength.
    k.texels.assign(std::size_t(lvl_unc), '\0');
    const std::size_t n = ZSTD_decompress(k.texels.data(), k.texels.size(), f.data() + lvl_off, std::size_t(lvl_len));
    if (ZSTD_isError(n) || n != lvl_unc) return fail("Zstandard level data");
    return k;
}

std::string unhex(const char* h) {
    std::string out;
    for (; h[0] && h[1]; h += 2)
        out.push_back(char(std::stoi(std::string(h, 2), nullptr, 16)));
    return out;
}

} // namespace

TEST_CASE("ktx2: the writer's bytes are the specification's, field by field", "[ktx2]") {
    // A 2x1 RGBA16F texture, composed by hand from the KTX 2.0 specification (header, index,
    // level index, the data format descriptor's basic block with 4 signed-float samples, sorted
    // key/value pairs, level data at a multiple of 8).
    const std::string golden = unhex("ab4b5458203230bb0d0a1a0a610000000200000002000000010000000000000000000000010000000100000000000000"
                                     "680000005c000000c40000003400000000000000000000000000000000000000f8000000000000001000000000000000"
                                     "10000000000000005c00000000000000020058000101010000000000080000000000000000000fc000000000000080bf"
                                     "0000803f10000fc100000000000080bf0000803f20000fc200000000000080bf0000803f30000fcf00000000000080bf"
                                     "0000803f120000004b54586f7269656e746174696f6e007264000000160000004b5458777269746572007470726f6265"
                                     "2d74657374000000003c00400042004400bc0000ff7b0100");
    const std::uint16_t texels[8] = {0x3c00, 0x4000, 0x4200, 0x4400, 0xbc00, 0x0000, 0x7bff, 0x0001};
    const std::string f = ktx2_file({Ktx2Format::r16g16b16a16_sfloat, 2, 1, 0, texels}, "tprobe-test", {{"KTXorientation", "rd"}});
    REQUIRE(golden.size() == 264u);
    CHECK(f == golden);
    const Ktx2 k = read_ktx2(f);
    CHECK(k.problem == "");
    CHECK(k.kv.at("KTXwriter") == "tprobe-test");
    // The reader refuses what the specification forbids.
    std::string bad = f;
    bad[0] = 0;
    CHECK(read_ktx2(bad).problem == "identifier");
    bad = f;
    bad[104] ^= 1; // dfdTotalSize
    CHECK(read_ktx2(bad).problem == "dfdTotalSize");
    CHECK(read_ktx2(f.substr(0, f.size() - 2)).problem == "level index");
    CHECK_THROWS(ktx2_file({Ktx2Format::r32_uint, 0, 1, 0, texels}, "w"));

    // Zstandard (scheme 2): the same header and descriptor, the level right after the key/value
    // data (alignment 1), its byteLength the frame's and its uncompressedByteLength the texels'.
    const std::string z = ktx2_file({Ktx2Format::r16g16b16a16_sfloat, 2, 1, 0, texels}, "tprobe-test", {{"KTXorientation", "rd"}}, 3);
    CHECK(u32(z, 44) == 2u);
    CHECK(z.substr(0, 44) == f.substr(0, 44));
    CHECK(z.substr(104, 0x5c + 0x34) == f.substr(104, 0x5c + 0x34)); // descriptor and key/value data
    CHECK(u64(z, 80) == 104u + 0x5c + 0x34);
    CHECK(u64(z, 88) == z.size() - u64(z, 80));
    CHECK(u64(z, 96) == 16u);
    const Ktx2 kz = read_ktx2(z);
    CHECK(kz.problem == "");
    CHECK(kz.zstd);
    CHECK(kz.texels == f.substr(f.size() - 16));
    CHECK(ktx2_file({Ktx2Format::r16g16b16a16_sfloat, 2, 1, 0, texels}, "tprobe-test", {{"KTXorientation", "rd"}}, 3) == z);
    // A damaged frame fails its checksum rather than giving other texels.
    std::string damaged = z;
    damaged[damaged.size() - 6] ^= 0x10;
    CHECK(read_ktx2(damaged).problem == "Zstandard level data");
    CHECK_THROWS_WITH(ktx2_file({Ktx2Format::r32_uint, 1, 1, 0, texels}, "w", {}, 23), Catch::Contains("expected 1 to 22"));
    CHECK_THROWS_WITH(ktx2_file({Ktx2Format::r32_uint, 1, 1, 0, texels}, "w", {}, -1), Catch::Contains("expected 1 to 22"));
}

TEST_CASE("ktx2: export --ktx2 textures pass the reader, and volume.json and the textures alone give every probe's light", "[ktx2]") {
    const Scene s = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    BakeOptions bo;
    bo.rays = 8;
    const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
    REQUIRE(v.levels > 1);
    for (const bool float32 : {false, true}) {
        INFO((float32 ? "RGBA32F" : "RGBA16F"));
        ExportOptions eo;
        eo.sh1 = eo.zonal = true;
        const std::string dir = tprobe_test::temp_dir("ktx2") + "/out";
        std::filesystem::remove_all(dir);
        Ktx2Stats ks;
        export_ktx2(v, dir, eo, float32, ks);
        const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(dir + "/volume.json"));
        CHECK(d.at("format") == "tprobe-ktx2");
        CHECK(d.at("version") == kKtx2DescriptorVersion);
        CHECK(d.at("decode") == "tl2");
        std::map<std::string, Ktx2> tex;
        for (const auto& t : d.at("textures")) {
            const std::string name = t.at("name");
            INFO(name);
            const Ktx2 k = read_ktx2(tprobe_test::read_bytes(dir + "/" + name));
            CHECK(k.problem == "");
            CHECK(k.vk_format == t.at("vk_format").get<std::uint32_t>());
            CHECK(k.width == t.at("extent")[0].get<std::uint32_t>());
            CHECK(k.depth == t.at("extent")[2].get<std::uint32_t>());
            tex[name] = k;
        }
        for (const char* name : {"irradiance_0.ktx2", "irradiance_1.ktx2", "sh1_0.ktx2", "probes.ktx2", "tl2_0.ktx2", "tl2_1.ktx2"})
            CHECK(tex.count(name) == 1);
        CHECK(tex.at("irradiance_0.ktx2").vk_format == (float32 ? 109u : 97u));

        // A loader: the probe's lattice point, its level's indirection, the brick's texel, its light.
        const int B = d.at("brick_size");
        const float exposure = d.at("exposure");
        const Ktx2& irr = tex.at("irradiance_0.ktx2");
        const Ktx2& probes = tex.at("probes.ktx2");
        std::size_t checked = 0, worst_index = 0;
        double worst = 0;
        for (std::size_t p = 0; p < v.probes.size(); ++p) {
            const ProbeRecord& r = v.probes[p];
            if (!r.valid) continue;
            const auto& lv = d.at("levels")[r.level];
            const Ktx2& ind = tex.at(lv.at("indirection").get<std::string>());
            const int rel[3] = {r.i - lv.at("origin")[0].get<int>(), r.j - lv.at("origin")[1].get<int>(),
                                r.k - lv.at("origin")[2].get<int>()};
            // A point on a brick's far face is also the next brick's first: take the brick that has it (either).
            int b[3], t[3];
            for (int a = 0; a < 3; ++a)
                b[a] = std::min(rel[a] / B, lv.at("bricks")[a].get<int>() - 1), t[a] = rel[a] - B * b[a];
            const std::uint32_t e = u32(ind.texels, 4 * std::size_t((b[2] * ind.height + b[1]) * ind.width + b[0]));
            REQUIRE((e & 0x80000000u) != 0u);
            const std::uint32_t ab[3] = {e & 1023u, (e >> 10) & 1023u, (e >> 20) & 1023u};
            const std::size_t texel =
                (std::size_t(ab[2] * (B + 1) + t[2]) * irr.height + (ab[1] * (B + 1) + t[1])) * irr.width + ab[0] * (B + 1) + t[0];
            CHECK((u32(probes.texels, 16 * texel + 4) & rt::kAtlasValid) != 0u);
            float y;
            if (float32) {
                std::memcpy(&y, irr.texels.data() + 16 * texel + 12, 4);
            } else {
                std::uint16_t h;
                std::memcpy(&h, irr.texels.data() + 8 * texel + 6, 2);
                y = half_bits_to_float(h) / exposure;
            }
            // Every array's texel: Y, the chroma of the second irradiance array and SH L1's last
            // coefficient in the third SH array (each array follows the one before it at the atlas's
            // full extent, used brick slots or not).
            auto light = [&](const char* name, int channel) {
                const Ktx2& k = tex.at(name);
                if (float32) {
                    float x;
                    std::memcpy(&x, k.texels.data() + 16 * texel + 4 * std::size_t(channel), 4);
                    return x;
                }
                std::uint16_t hb;
                std::memcpy(&hb, k.texels.data() + 8 * texel + 2 * std::size_t(channel), 2);
                return half_bits_to_float(hb) / exposure;
            };
            const double scale = std::max(1e-6, double(std::fabs(r.t.Y)));
            const double err =
                std::max({std::fabs(double(y) - double(r.t.Y)) / scale, std::fabs(light("irradiance_1.ktx2", 0) - r.t.Co) / scale,
                          std::fabs(light("irradiance_1.ktx2", 1) - r.t.Cg) / scale,
                          std::fabs(light("sh1_2.ktx2", 3) - r.sh.c[3].z) / std::max(1e-6, double(std::fabs(r.sh.c[0].z)))});
            if (err > worst) worst = err, worst_index = p;
            ++checked;
        }
        INFO("worst relative difference of Y, Co, Cg and SH L1 c3.b " << worst << " at probe " << worst_index);
        CHECK(checked > 100u);
        CHECK(worst < 1e-3); // half precision
        // An export into a folder that is not empty is refused, and the folder is left as it was.
        CHECK_THROWS_WITH(export_ktx2(v, dir, eo, float32, ks), Catch::Contains("not empty"));
        CHECK(std::filesystem::exists(dir + "/volume.json"));
    }
}

TEST_CASE("ktx2: a layered volume's layer textures hold each layer's light, and volume.json lists them", "[ktx2][layers]") {
    BakeOptions bo;
    bo.rays = 8;
    bo.layers = true;
    const ProbeVolume v = tprobe_test::bake_resolved(tprobe_test::grouped_light_scene(), bo); // sun, lamp, spot, environment
    for (const bool subset : {false, true}) {
        INFO((subset ? "layers lamp,environment" : "every layer"));
        ExportOptions eo;
        if (subset) eo.layers = {"lamp", "environment"};
        const std::string dir = tprobe_test::temp_dir("ktx2-layers") + "/out";
        std::filesystem::remove_all(dir);
        Ktx2Stats ks;
        export_ktx2(v, dir, eo, true, ks);
        CHECK(ks.atlas.layers == (subset ? 2u : 4u));
        const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(dir + "/volume.json"));
        CHECK((d.at("channel_bits").get<std::uint32_t>() & rt::kAtlasLayers) != 0u);
        CHECK(d.at("channels").get<std::string>().find("layers") != std::string::npos);
        const auto& layers = d.at("layers");
        CHECK(layers.at("complete") == !subset);
        CHECK(layers.at("blend") == (subset ? "texel + sum of (w_g - 1) layer_g" : "sum of w_g layer_g"));
        REQUIRE(layers.at("list").size() == (subset ? 2u : 4u));
        CHECK(layers.at("list")[0].at("name") == (subset ? "lamp" : "sun"));
        std::map<std::string, Ktx2> tex;
        for (const auto& t : d.at("textures")) {
            const std::string name = t.at("name");
            const Ktx2 k = read_ktx2(tprobe_test::read_bytes(dir + "/" + name));
            INFO(name);
            CHECK(k.problem == "");
            tex[name] = k;
        }
        // Per texel, the layers' light against the sum's (each rounded to half on its own): for
        // every layer the same files (tl2 by default), and with every layer stored their sum is the
        // light; with a subset it is the light of those groups alone, less than the sum's luma.
        for (const auto& l : layers.at("list")) {
            REQUIRE(l.at("textures").size() == 4u); // irradiance 0 and 1, tl2 0 and 1
            CHECK(l.at("textures")[3].get<std::string>().find("tl2_1") != std::string::npos);
        }
        const Ktx2& sum = tex.at("irradiance_0.ktx2");
        const std::size_t texels = sum.texels.size() / 16;
        double worst = 0, top = 0;
        std::size_t lit = 0;
        for (std::size_t t = 0; t < texels; ++t) {
            float whole[4], parts[4] = {0, 0, 0, 0};
            std::memcpy(whole, sum.texels.data() + 16 * t, 16);
            for (const auto& l : layers.at("list")) {
                float x[4];
                std::memcpy(x, tex.at(l.at("textures")[0].get<std::string>()).texels.data() + 16 * t, 16);
                for (int c = 0; c < 4; ++c)
                    parts[c] += x[c];
            }
            top = std::max(top, double(whole[3]));
            lit += whole[3] > 0;
            if (subset)
                worst = std::max(worst, double(parts[3] - whole[3]));
            else
                for (int c = 0; c < 4; ++c)
                    worst = std::max(worst, std::fabs(double(parts[c] - whole[c])));
        }
        INFO("worst " << worst << " of the largest luma " << top);
        CHECK(lit > 100u);
        CHECK(worst <= 4e-3 * top); // half rounding of four layers
    }
}

TEST_CASE("ktx2: export --ktx2 with Zstandard gives the same texels in smaller files, the same bytes every run", "[ktx2]") {
    const Scene s = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    BakeOptions bo;
    bo.rays = 8;
    const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
    ExportOptions eo;
    eo.sh1 = eo.zonal = true;
    const std::string root = tprobe_test::temp_dir("ktx2_zstd");
    Ktx2Stats plain, packed, again;
    export_ktx2(v, root + "/plain", eo, false, plain);
    export_ktx2(v, root + "/zstd", eo, false, packed, 3);
    export_ktx2(v, root + "/again", eo, false, again, 3);
    const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(root + "/zstd/volume.json"));
    CHECK(d.at("supercompression") == "zstd");
    CHECK(d.at("zstd_level") == 3);
    CHECK(nlohmann::json::parse(tprobe_test::read_bytes(root + "/plain/volume.json")).at("supercompression") == "none");
    std::uint64_t plain_bytes = 0, packed_bytes = 0;
    for (const auto& t : d.at("textures")) {
        const std::string name = t.at("name");
        INFO(name);
        const std::string a = tprobe_test::read_bytes(root + "/plain/" + name), b = tprobe_test::read_bytes(root + "/zstd/" + name);
        const Ktx2 ka = read_ktx2(a), kb = read_ktx2(b);
        CHECK(kb.problem == "");
        CHECK(kb.zstd);
        CHECK_FALSE(ka.zstd);
        CHECK(kb.texels == ka.texels);
        CHECK(kb.kv == ka.kv);
        CHECK(b == tprobe_test::read_bytes(root + "/again/" + name));
        plain_bytes += a.size(), packed_bytes += b.size();
    }
    std::printf("ktx2 --zstd 3, Cornell box at 8 rays: %llu bytes of textures, %llu uncompressed (%.1fx)\n",
                (unsigned long long)packed_bytes, (unsigned long long)plain_bytes, double(plain_bytes) / double(packed_bytes));
    CHECK(packed_bytes * 2 < plain_bytes);
    for (const char* f : {"visibility.bin", "atlas_header.bin"})
        CHECK(tprobe_test::read_bytes(root + "/zstd/" + f) == tprobe_test::read_bytes(root + "/plain/" + f));
    CHECK_THROWS_WITH(export_ktx2(v, root + "/bad", eo, false, packed, 23), Catch::Contains("--zstd 23"));
    CHECK_FALSE(std::filesystem::exists(root + "/bad"));
}

namespace {
// three.js's irradiance from a LightProbeGrid probe's 27 floats, as its shader chunk
// lightprobes_pars_fragment writes it (constants as printed there), each channel clamped at 0.
std::array<double, 3> three_irradiance(const float f[27], const float n[3]) {
    const double x = n[0], y = n[1], z = n[2];
    std::array<double, 3> e{};
    for (int ch = 0; ch < 3; ++ch) {
        auto c = [&](int i) { return double(f[3 * i + ch]); };
        const double r = c(0) * 0.886227 + c(1) * 2.0 * 0.511664 * y + c(2) * 2.0 * 0.511664 * z + c(3) * 2.0 * 0.511664 * x +
                         c(4) * 2.0 * 0.429043 * x * y + c(5) * 2.0 * 0.429043 * y * z + c(6) * (0.743125 * z * z - 0.247708) +
                         c(7) * 2.0 * 0.429043 * x * z + c(8) * 0.429043 * (x * x - y * y);
        e[std::size_t(ch)] = std::max(r, 0.0);
    }
    return e;
}
} // namespace

namespace {
// The courtyard (two levels) baked at 8 rays, and what the engine grids are made from: the float
// .nvdb with SH L2 in the runtime, sampled at points as the grids sample them (no normal bias, no
// back-face weight, no visibility test), and the level-0 lattice points the bake found inside
// geometry (which the grids fill from their neighbours).
struct GridFixture {
    Scene scene;
    ProbeVolume vol;
    rt::AlignedBytes nvdb;
    rt::Volume rv;
    rt::SampleOptions at_point;
    std::set<std::array<long, 3>> inside;
    GridFixture() {
        scene = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
        BakeOptions bo;
        bo.rays = 8;
        vol = tprobe_test::bake_resolved(scene, bo);
        ExportOptions eo;
        eo.half = false, eo.tl2 = false, eo.sh2 = true, eo.decode = "sh2";
        ExportStats es;
        const std::string bytes = export_nanovdb_bytes(vol, eo, es);
        nvdb.assign(bytes.data(), bytes.size());
        if (rv.load(nvdb.data(), nvdb.size()) != rt::Status::ok) throw std::runtime_error("the fixture's .nvdb does not load");
        at_point.normal_bias = 0, at_point.backface_weight = false, at_point.visibility = false, at_point.decode = int(Decode::sh2);
        for (const ProbeRecord& p : vol.probes)
            if (p.level == 0 && !p.valid) inside.insert({long(p.i), long(p.j), long(p.k)});
    }
    // The runtime's coefficients where the grid holds them (false: the grid filled the point).
    bool sampled_at(const float p[3], const float n[3], float sh[9][3]) const {
        const std::array<long, 3> lattice{std::lround(p[0] / vol.spacing), std::lround(p[1] / vol.spacing),
                                          std::lround(p[2] / vol.spacing)};
        return !inside.count(lattice) && rv.sample_sh2_coefficients(p, n, sh, at_point);
    }
};
const GridFixture& grid_fixture() {
    static const GridFixture f;
    return f;
}
} // namespace

TEST_CASE("three grid: export --three-grid is three.js's LightProbeGrid layout, lit as the runtime lights the same points", "[ktx2]") {
    const GridFixture& fx = grid_fixture();
    const Scene& s = fx.scene;
    const ProbeVolume& v = fx.vol;
    const rt::Volume& rv = fx.rv;
    const rt::SampleOptions& at_point = fx.at_point;
    REQUIRE(v.levels > 1);
    REQUIRE(!fx.inside.empty());
    for (const bool float32 : {false, true}) {
        INFO((float32 ? "RGBA32F" : "RGBA16F"));
        const std::string dir = tprobe_test::temp_dir("three-grid") + "/out";
        std::filesystem::remove_all(dir);
        EngineGridOptions to;
        to.float32 = float32;
        to.spacing = 2 * v.spacing; // a grid coarser than level 0, so that its points fall between probes and levels too
        EngineGridStats ts;
        export_three_grid(v, dir, to, ts);
        const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(dir + "/light_probe_grid.json"));
        CHECK(d.at("format") == "tprobe-three-light-probe-grid");
        CHECK(d.at("version") == kThreeGridDescriptorVersion);
        const int nx = d.at("resolution")[0], ny = d.at("resolution")[1], nz = d.at("resolution")[2];
        CHECK(nx == ts.resolution[0]);
        CHECK(nz == ts.resolution[2]);
        CHECK(ts.probes == std::uint64_t(nx) * ny * nz);
        CHECK(ts.answered + ts.filled == ts.probes);
        const Ktx2 k = read_ktx2(tprobe_test::read_bytes(dir + "/light_probe_grid.ktx2"));
        CHECK(k.problem == "");
        CHECK(k.vk_format == (float32 ? 109u : 97u));
        REQUIRE(k.width == std::uint32_t(nx));
        REQUIRE(k.height == std::uint32_t(ny));
        REQUIRE(k.depth == std::uint32_t(7 * (nz + 2)));
        const double h = d.at("spacing"), intensity = d.at("intensity");
        CHECK(h == Approx(to.spacing));
        // three's box: one cell per probe, centred on `position`, probe (0,0,0) half a cell in.
        for (int a = 0; a < 3; ++a) {
            CHECK(d.at("size")[a].get<double>() == Approx(h * d.at("resolution")[a].get<int>()));
            CHECK(d.at("bounds")["min"][a].get<double>() ==
                  Approx(d.at("position")[a].get<double>() - 0.5 * d.at("size")[a].get<double>()));
        }
        auto texel = [&](int t, int slice, int x, int y, int c) {
            const std::size_t i = (std::size_t(t * (nz + 2) + slice) * std::size_t(ny) + std::size_t(y)) * std::size_t(nx) + std::size_t(x);
            if (float32) {
                float f;
                std::memcpy(&f, k.texels.data() + 16 * i + 4 * std::size_t(c), 4);
                return f * float(intensity);
            }
            std::uint16_t hb;
            std::memcpy(&hb, k.texels.data() + 8 * i + 2 * std::size_t(c), 2);
            return half_bits_to_float(hb) * float(intensity);
        };
        const float normals[4][3] = {{0, 0, 1}, {0.6f, -0.8f, 0}, {-0.48f, 0.6f, 0.64f}, {0, -1, 0}};
        std::size_t compared = 0, same_bits_pad = 0, pads = 0;
        double worst_sh = 0, worst_e = 0;
        for (int z = 0; z < nz; ++z)
            for (int y = 0; y < ny; ++y)
                for (int x = 0; x < nx; ++x) {
                    float f[27];
                    for (int i = 0; i < 27; ++i)
                        f[i] = texel(i / 4, z + 1, x, y, i % 4);
                    for (int t = 0; t < 7 && (z == 0 || z == nz - 1); ++t)
                        for (int c = 0; c < 4; ++c) {
                            const int pad = z == 0 ? 0 : nz + 1;
                            ++pads;
                            same_bits_pad += texel(t, pad, x, y, c) == texel(t, z + 1, x, y, c);
                        }
                    const double px = d.at("bounds")["min"][0].get<double>() + (x + 0.5) * h,
                                 py = d.at("bounds")["min"][1].get<double>() + (y + 0.5) * h,
                                 pz = d.at("bounds")["min"][2].get<double>() + (z + 0.5) * h;
                    const float p[3] = {float(px), float(py), float(pz)};
                    float ref[9][3], other[9][3];
                    if (!fx.sampled_at(p, normals[0], ref)) continue; // filled from neighbours: no probe answers, or inside geometry
                    // Under these options no weight depends on the normal.
                    REQUIRE(rv.sample_sh2_coefficients(p, normals[2], other, at_point));
                    CHECK(std::memcmp(ref, other, sizeof ref) == 0);
                    const double scale = std::max(1e-6, double(std::fabs(ref[0][1])));
                    for (int i = 0; i < 27; ++i)
                        worst_sh = std::max(worst_sh, std::fabs(double(f[i]) - double(ref[i / 3][i % 3])) / scale);
                    // three's reconstruction of the stored floats is the runtime's sh2 decode at the point.
                    // Relative to the probe's mean irradiance (pi c0 Y0, the largest channel's).
                    const double mean = 0.886227 * std::max({double(ref[0][0]), double(ref[0][1]), double(ref[0][2]), 1e-6});
                    for (const auto& n : normals) {
                        float rgb[3];
                        REQUIRE(rv.sample(p, n, rgb, at_point));
                        const auto e = three_irradiance(f, n);
                        for (int c = 0; c < 3; ++c)
                            worst_e = std::max(worst_e, std::fabs(e[std::size_t(c)] - double(rgb[c])) / mean);
                    }
                    ++compared;
                }
        INFO("worst coefficient difference " << worst_sh << " (of c0.g), worst irradiance difference " << worst_e << " (of the mean)");
        CHECK(compared == ts.answered);
        CHECK(ts.filled > 0u);
        CHECK(compared > 200u);
        CHECK(same_bits_pad == pads);
        CHECK(worst_sh < (float32 ? 1e-6 : 2e-3));
        CHECK(worst_e < (float32 ? 2e-5 : 3e-3)); // half's rounding; three's constants have 6 digits
        CHECK_THROWS_WITH(export_three_grid(v, dir, to, ts), Catch::Contains("not empty"));
    }
    // The fit: three's lookup of the fitted grid meets the runtime's on the scene's surfaces better
    // than the grid of point blends, and the same inputs give the same bytes.
    std::string fitted[2];
    for (int run = 0; run < 2; ++run) {
        const std::string dir = tprobe_test::temp_dir("three-grid-fit") + "/out" + std::to_string(run);
        std::filesystem::remove_all(dir);
        EngineGridOptions fit;
        fit.fit = EngineGridFit::lookup;
        fit.fit_scene = &s;
        EngineGridStats fs;
        export_three_grid(v, dir, fit, fs);
        INFO("fit over " << fs.fit_samples << " points, " << fs.fit_iterations << " iterations: relative RMS residual " << fs.fit_residual
                         << ", unfitted " << fs.unfitted_residual);
        CHECK(fs.fit_samples > 1000u);
        CHECK(fs.fit_iterations > 0);
        CHECK(fs.fit_residual < 0.7 * fs.unfitted_residual);
        fitted[run] = tprobe_test::read_bytes(dir + "/light_probe_grid.ktx2");
    }
    CHECK(fitted[0] == fitted[1]);
    EngineGridOptions sceneless;
    sceneless.fit = EngineGridFit::lookup;
    EngineGridStats none;
    CHECK_THROWS_WITH(export_three_grid(v, tprobe_test::temp_dir("three-grid-nofit") + "/out", sceneless, none),
                      Catch::Contains("needs the scene"));

    // Bad shapes: named, nothing written.
    const std::string bad = tprobe_test::temp_dir("three-grid-bad") + "/out";
    std::filesystem::remove_all(bad);
    EngineGridOptions tiny;
    tiny.spacing = v.spacing / 64;
    EngineGridStats ts;
    CHECK_THROWS_WITH(export_three_grid(v, bad, tiny, ts), Catch::Contains("at most 2048 texels"));
    EngineGridOptions flipped;
    flipped.has_region = true, flipped.region_min = Vec3d{1, 1, 1}, flipped.region_max = Vec3d{0, 2, 2};
    CHECK_THROWS_WITH(export_three_grid(v, bad, flipped, ts), Catch::Contains("minimum must not exceed"));
    EngineGridOptions empty;
    empty.has_region = true, empty.region_min = Vec3d{0.1, 0.1, 0.1} * v.spacing, empty.region_max = Vec3d{0.2, 0.2, 0.2} * v.spacing;
    CHECK_THROWS_WITH(export_three_grid(v, bad, empty, ts), Catch::Contains("no lattice point"));
    EngineGridOptions far;
    far.has_region = true, far.region_min = Vec3d{1e6, 1e6, 1e6}, far.region_max = far.region_min + Vec3d{1, 1, 1} * v.spacing;
    CHECK_THROWS_WITH(export_three_grid(v, bad, far, ts), Catch::Contains("no probe of the volume answers"));
    CHECK_FALSE(std::filesystem::exists(bad));
}

TEST_CASE("apv grid: export --apv-grid is Unity APV's SH L1 encoding, decoded by Unity's formulas to the runtime's SH L1", "[ktx2]") {
    const GridFixture& fx = grid_fixture();
    const ProbeVolume& v = fx.vol;
    const std::string dir = tprobe_test::temp_dir("apv-grid") + "/out";
    std::filesystem::remove_all(dir);
    EngineGridOptions o;
    o.spacing = 2 * v.spacing;
    EngineGridStats st;
    export_apv_l1_grid(v, dir, o, st);
    const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(dir + "/apv_l1_grid.json"));
    CHECK(d.at("format") == "tprobe-unity-apv-l1-grid");
    CHECK(d.at("version") == kApvGridDescriptorVersion);
    const int nx = d.at("resolution")[0], ny = d.at("resolution")[1], nz = d.at("resolution")[2];
    const Ktx2 t0 = read_ktx2(tprobe_test::read_bytes(dir + "/L0_L1Rx.ktx2")),
               t1 = read_ktx2(tprobe_test::read_bytes(dir + "/L1G_L1Ry.ktx2")),
               t2 = read_ktx2(tprobe_test::read_bytes(dir + "/L1B_L1Rz.ktx2"));
    for (const Ktx2* t : {&t0, &t1, &t2}) {
        CHECK(t->problem == "");
        CHECK(t->width == std::uint32_t(nx));
        CHECK(t->height == std::uint32_t(ny));
        CHECK(t->depth == std::uint32_t(nz));
    }
    CHECK(t0.vk_format == 97u);
    CHECK(t1.vk_format == 37u); // R8G8B8A8_UNORM
    CHECK(t2.vk_format == 37u);
    // Unity's decode (DecodeSH.hlsl: (t - 0.5) * 2 * APV_L1_ENCODING_SCALE * l0, the scale 2) and
    // its shading (SHEvalLinearL1: L0 + dot(L1, N), irradiance / pi), written from Unity's source.
    const double h = d.at("spacing");
    const float normals[3][3] = {{0, 1, 0}, {0.6f, 0, -0.8f}, {-0.48f, -0.6f, 0.64f}};
    double worst = 0;
    std::size_t compared = 0, within_range = 0;
    for (int z = 0; z < nz; ++z)
        for (int y = 0; y < ny; ++y)
            for (int x = 0; x < nx; ++x) {
                const std::size_t i = (std::size_t(z) * std::size_t(ny) + std::size_t(y)) * std::size_t(nx) + std::size_t(x);
                auto half_at = [&](int c) {
                    std::uint16_t b;
                    std::memcpy(&b, t0.texels.data() + 8 * i + 2 * std::size_t(c), 2);
                    return double(half_bits_to_float(b));
                };
                auto unorm = [&](const Ktx2& t, int c) { return double(std::uint8_t(t.texels[4 * i + std::size_t(c)])) / 255.0; };
                const double l0[3] = {half_at(0), half_at(1), half_at(2)};
                const double enc[3][3] = {{half_at(3), unorm(t1, 3), unorm(t2, 3)},
                                          {unorm(t1, 0), unorm(t1, 1), unorm(t1, 2)},
                                          {unorm(t2, 0), unorm(t2, 1), unorm(t2, 2)}};
                const float p[3] = {float(d.at("origin")[0].get<double>() + x * h), float(d.at("origin")[1].get<double>() + y * h),
                                    float(d.at("origin")[2].get<double>() + z * h)};
                float sh[9][3];
                if (!fx.sampled_at(p, normals[0], sh)) continue; // filled from neighbours
                bool in_range = true;                            // |L1| <= 2 L0 on every axis: nothing clamped
                for (int ch = 0; ch < 3; ++ch)
                    for (int a = 0; a < 3; ++a)
                        in_range = in_range && std::fabs((2.0 / 3.0) * sh::kY1 * sh[a == 0 ? 3 : a][ch]) <= 2 * sh::kY0 * sh[0][ch];
                ++compared;
                if (!in_range) continue;
                ++within_range;
                for (const auto& n : normals) {
                    // The runtime's SH L1 irradiance from the same coefficients: E = pi Y0 c0 + (2 pi / 3) Y1 (c1 y + c2 z + c3 x).
                    for (int ch = 0; ch < 3; ++ch) {
                        const double e = sh::kPi * sh::kY0 * sh[0][ch] +
                                         2 * sh::kPi / 3 * sh::kY1 * (sh[1][ch] * n[1] + sh[2][ch] * n[2] + sh[3][ch] * n[0]);
                        double unity = l0[ch];
                        for (int a = 0; a < 3; ++a)
                            unity += (enc[ch][a] - 0.5) * 2.0 * 2.0 * l0[ch] * n[a];
                        worst = std::max(worst, std::fabs(sh::kPi * unity - e) / std::max(1e-6, sh::kPi * sh::kY0 * sh[0][ch]));
                    }
                }
            }
    INFO("worst difference " << worst << " of the mean irradiance; " << within_range << " of " << compared
                             << " probes within APV's L1 range");
    CHECK(compared > 200u);
    CHECK(within_range > compared / 2);
    // 8 bits over 4 L0 per component, truncated: at most 4/255 L0 each, times |n_x| + |n_y| + |n_z| <= sqrt(3).
    CHECK(worst < std::sqrt(3.0) * 4.0 / 255.0 + 2e-3);
    CHECK(worst > 0);
    // Non-negative radiance never leaves APV's range: |c_1m| / c_0 <= Y1 / Y0 (a single delta light
    // reaches it), so |L1| / L0 = (2/3) (Y1 / Y0) |c_1m| / c_0 <= (2/3) (Y1 / Y0)^2 = 2; blends and
    // the dilation's means keep it. Only ringing (a fit, negative lobes) is clamped.
    CHECK(st.clamped == 0u);
}

TEST_CASE("ktx2: tprobe export --ktx2 writes the folder, and refuses a used one or a shared path by name", "[ktx2][cli]") {
    const std::string dir = tprobe_test::temp_dir("ktx2_cli"), vdb = dir + "/cb.vdb";
    const auto baked =
        tprobe_test::run_cli("bake " + tprobe_test::source_path("scenes/cornell-box/cornell-box.json") + " --rays 4 --quiet -o " + vdb);
    REQUIRE(baked.status == 0);
    std::filesystem::remove_all(dir + "/k");
    const auto ok = tprobe_test::run_cli("export " + vdb + " --ktx2 " + dir + "/k");
    INFO(ok.output);
    CHECK(ok.status == 0);
    CHECK(ok.output.find("volume.json") != std::string::npos);
    for (const char* f : {"volume.json", "irradiance_0.ktx2", "irradiance_1.ktx2", "probes.ktx2", "tl2_0.ktx2", "tl2_1.ktx2",
                          "indirection_0.ktx2", "visibility.bin", "atlas_header.bin"})
        CHECK(std::filesystem::is_regular_file(dir + "/k/" + f));
    const auto again = tprobe_test::run_cli("export " + vdb + " --ktx2 " + dir + "/k");
    CHECK(again.status != 0);
    CHECK(again.output.find(dir + "/k: the folder is not empty") != std::string::npos);
    const auto shared = tprobe_test::run_cli("export " + vdb + " -o " + dir + "/x --ktx2 " + dir + "/x");
    CHECK(shared.status != 0);
    CHECK(shared.output.find("--ktx2") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/x"));
    // --three-grid: the folder, its box and lattice from the options; its options alone refused.
    std::filesystem::remove_all(dir + "/g");
    const auto grid =
        tprobe_test::run_cli("export " + vdb + " --three-grid " + dir + "/g --grid-spacing 100 --grid-min 0,0,0 --grid-max 555,555,555");
    INFO(grid.output);
    CHECK(grid.status == 0);
    CHECK(grid.output.find("three grid 6 x 6 x 6 probes every 100") != std::string::npos);
    CHECK(std::filesystem::is_regular_file(dir + "/g/light_probe_grid.ktx2"));
    const auto lone = tprobe_test::run_cli("export " + vdb + " -o " + dir + "/y.nvdb --grid-spacing 100");
    CHECK(lone.status != 0);
    CHECK(lone.output.find("neither of which is given") != std::string::npos);
    const auto half_box = tprobe_test::run_cli("export " + vdb + " --three-grid " + dir + "/h --grid-min 0,0,0");
    CHECK(half_box.status != 0);
    CHECK(half_box.output.find("--grid-max") != std::string::npos);
    const auto bad_point = tprobe_test::run_cli("export " + vdb + " --apv-grid " + dir + "/h --grid-min 0,0 --grid-max 1,1,1");
    CHECK(bad_point.status != 0);
    CHECK(bad_point.output.find("--grid-min") != std::string::npos);
    const auto same = tprobe_test::run_cli("export " + vdb + " --apv-grid " + dir + "/h --three-grid " + dir + "/h");
    CHECK(same.status != 0);
    CHECK(same.output.find("a folder of its own") != std::string::npos);
    std::filesystem::remove_all(dir + "/a");
    const auto apv = tprobe_test::run_cli("export " + vdb + " --apv-grid " + dir + "/a --grid-fit points");
    INFO(apv.output);
    CHECK(apv.status == 0);
    CHECK(apv.output.find("L1 components clamped") != std::string::npos);
    CHECK(std::filesystem::is_regular_file(dir + "/a/L1B_L1Rz.ktx2"));
    CHECK_FALSE(std::filesystem::exists(dir + "/h"));
    std::filesystem::remove_all(dir + "/z");
    const auto packed = tprobe_test::run_cli("export " + vdb + " --ktx2 " + dir + "/z --zstd 3");
    INFO(packed.output);
    CHECK(packed.status == 0);
    CHECK(packed.output.find("(Zstandard)") != std::string::npos);
    CHECK(u32(tprobe_test::read_bytes(dir + "/z/irradiance_0.ktx2"), 44) == 2u);
    const auto level = tprobe_test::run_cli("export " + vdb + " --ktx2 " + dir + "/w --zstd 23");
    CHECK(level.status != 0);
    CHECK(level.output.find("--zstd") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/w"));
    tprobe_test::write_text(dir + "/file", "x");
    const auto file = tprobe_test::run_cli("export " + vdb + " --ktx2 " + dir + "/file");
    CHECK(file.status != 0);
    CHECK(file.output.find("exists and is not a folder") != std::string::npos);
}

TEST_CASE("ktx2: three.js's KTX2Loader builds the light textures with the exported sizes, formats and texels", "[ktx2][node]") {
    const bool have = std::system("command -v node >/dev/null 2>&1") == 0 &&
                      std::filesystem::exists(tprobe_test::source_path("tests/node/node_modules/three/package.json"));
    if (!have) {
        if (std::getenv("TPROBE_REQUIRE_NODE"))
            FAIL("node and tests/node's packages are required here (TPROBE_REQUIRE_NODE=1): scripts/setup.sh installs them");
        WARN("SKIPPED: node or tests/node/node_modules missing (scripts/setup.sh installs them)");
        return;
    }
    const Scene s = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    BakeOptions bo;
    bo.rays = 8;
    const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
    for (const auto& [float32, zstd] : {std::pair<bool, int>{false, 0}, {true, 0}, {false, 3}}) {
        INFO((float32 ? "RGBA32F" : "RGBA16F") << ", Zstandard level " << zstd);
        const std::string dir = tprobe_test::temp_dir("ktx2_three") + "/out";
        std::filesystem::remove_all(dir);
        ExportOptions eo;
        eo.sh1 = true;
        Ktx2Stats ks;
        export_ktx2(v, dir, eo, float32, ks, zstd);
        const std::string cmd = "node " + tprobe_test::source_path("tests/node/ktx2_three.mjs") + " " + dir + " 997 2>&1";
        const tprobe_test::RunResult r = tprobe_test::run_command(cmd);
        REQUIRE(r.status == 0);
        const std::string& output = r.output;
        INFO(output.substr(0, 2000));
        const nlohmann::json rows = nlohmann::json::parse(output);
        const nlohmann::json d = nlohmann::json::parse(tprobe_test::read_bytes(dir + "/volume.json"));
        REQUIRE(rows.size() == d.at("textures").size());
        int built = 0, nonzero = 0;
        for (const auto& row : rows) {
            const std::string name = row.at("name");
            INFO(name);
            const Ktx2 k = read_ktx2(tprobe_test::read_bytes(dir + "/" + name));
            REQUIRE(k.problem == "");
            // three's container parser reads every file as the specification's reader does.
            CHECK(row.at("vkFormat") == k.vk_format);
            CHECK(row.at("width") == k.width);
            CHECK(row.at("height") == k.height);
            CHECK(row.at("depth") == k.depth);
            CHECK(row.at("levels") == 1);
            CHECK(row.at("colorModel") == 1);
            const auto& three = row.at("three");
            if (k.vk_format != 97 && k.vk_format != 109) {
                // KTX2Loader builds float and 8-bit textures only; the integer ones are for fetches (docs/ktx2.md).
                CHECK(three.at("error").get<std::string>().find("Unsupported vkFormat") != std::string::npos);
                continue;
            }
            ++built;
            CHECK(three.at("isData3DTexture") == true);
            CHECK(three.at("type") == (float32 ? 1015 : 1016)); // THREE.FloatType, THREE.HalfFloatType
            CHECK(three.at("format") == 1023);                  // THREE.RGBAFormat
            CHECK(three.at("colorSpace") == "srgb-linear");     // linear BT.709, as the descriptor says
            CHECK(three.at("width") == k.width);
            CHECK(three.at("depth") == k.depth);
            CHECK(three.at("length") == std::uint64_t(k.width) * k.height * k.depth * 4);
            for (const auto& t : three.at("texels")) {
                const std::size_t i = t.at(0);
                for (int c = 0; c < 4; ++c) {
                    if (float32) {
                        float expect;
                        std::memcpy(&expect, k.texels.data() + 16 * i + 4 * std::size_t(c), 4);
                        CHECK(t.at(1)[std::size_t(c)].get<double>() == double(expect));
                        nonzero += expect != 0.0f;
                    } else {
                        std::uint16_t expect;
                        std::memcpy(&expect, k.texels.data() + 8 * i + 2 * std::size_t(c), 2);
                        CHECK(t.at(1)[std::size_t(c)].get<std::uint32_t>() == expect);
                        nonzero += expect != 0;
                    }
                }
            }
        }
        CHECK(built == 5); // irradiance 0-1, sh1 0-2
        CHECK(nonzero > 100);
    }
}
