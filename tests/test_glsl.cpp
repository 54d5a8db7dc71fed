// The GLSL runtime: glslangValidator compiles it, and the same PNanoVDB address arithmetic it uses,
// compiled here as C (PNanoVDB's C mode), finds the same probes and payload as the C++ header.
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>

#define PNANOVDB_C
#define PNANOVDB_BUF_BOUNDS_CHECK
#include <nanovdb/PNanoVDB.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <random>
#include <string>

using namespace tprobe;

TEST_CASE("glsl: runtime.glsl compiles with glslangValidator", "[glsl]") {
    if (std::system("command -v glslangValidator >/dev/null 2>&1") != 0) {
        WARN("SKIPPED: glslangValidator not installed (Debian package glslang-tools)");
        SUCCEED();
        return;
    }
    const std::string out = tprobe_test::temp_dir("glsl") + "/sample.spv";
    const std::string cmd = "glslangValidator -V -I" + tprobe_test::source_path("include") + " -I/usr/include/nanovdb " +
                            tprobe_test::source_path("tests/glsl/sample_volume.comp") + " -o " + out + " >/dev/null 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    CHECK(tprobe_test::read_bytes(out).size() > 1000);
}

// runtime.glsl repeats a few of the C++ header's constants; they must agree.
TEST_CASE("glsl: runtime.glsl's constants are the C++ header's", "[glsl]") {
    const std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime.glsl"));
    auto defined = [&](const std::string& name) {
        const size_t at = glsl.find("#define " + name + " ");
        REQUIRE(at != std::string::npos);
        return std::stoul(glsl.substr(at + 9 + name.size()));
    };
    CHECK(defined("TPROBE_DECODE_COUNT") == std::size_t(kDecodeCount));
    CHECK(defined("TPROBE_PL_SIZE") == sizeof(rt::PayloadHeader));
    CHECK(defined("TPROBE_PL_ZONAL_OFFSET") == offsetof(rt::PayloadHeader, zonal_offset));
    CHECK(defined("TPROBE_PL_SH1_OFFSET") == offsetof(rt::PayloadHeader, sh1_offset));
    CHECK(defined("TPROBE_PL_DECODE") == offsetof(rt::PayloadHeader, decode));
    CHECK(defined("TPROBE_PL_CHANNELS") == offsetof(rt::PayloadHeader, channels));
    CHECK(defined("TPROBE_PL_LEVEL_ORIGIN") == offsetof(rt::PayloadHeader, level_origin));
    CHECK(defined("TPROBE_CHANNEL_ZONAL") == std::size_t(rt::kZonal));
    CHECK(defined("TPROBE_CHANNEL_SH1") == std::size_t(rt::kSH1));
    CHECK(defined("TPROBE_CHANNEL_TL2") == std::size_t(rt::kTl2));
    CHECK(defined("TPROBE_PL_TL2_OFFSET") == offsetof(rt::PayloadHeader, tl2_offset));
    CHECK(defined("TPROBE_CHANNEL_SH2") == std::size_t(rt::kSH2));
    CHECK(defined("TPROBE_PL_SH2_OFFSET") == offsetof(rt::PayloadHeader, sh2_offset));
    CHECK(defined("TPROBE_DECODE_TL2") == std::size_t(Decode::tl2));
    CHECK(defined("TPROBE_DECODE_SH2") == std::size_t(Decode::sh2));
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_TL2_LUMA_SCALE_BASE ") + 35)) == kTl2ScaleBase[0]);
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_TL2_CO_SCALE_BASE ") + 33)) == kTl2ScaleBase[1]);
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_TL2_CG_SCALE_BASE ") + 33)) == kTl2ScaleBase[2]);
    CHECK(kTl2ScaleStep[0] == 1);
    CHECK(kTl2ScaleStep[1] == 2);
    CHECK(kTl2ScaleStep[2] == 4);
    CHECK(kTl2ScaleShift[1] == 3);
    CHECK(kTl2ScaleShift[2] == 6);
}

TEST_CASE("glsl: runtime_atlas.glsl compiles with glslangValidator, in both layouts", "[glsl][atlas]") {
    if (std::system("command -v glslangValidator >/dev/null 2>&1") != 0) {
        WARN("SKIPPED: glslangValidator not installed (Debian package glslang-tools)");
        SUCCEED();
        return;
    }
    const std::string dir = tprobe_test::temp_dir("glsl-atlas");
    for (const char* defines : {"", " -DTPROBE_ATLAS_STACKED"}) {
        INFO("defines:" << defines);
        const std::string out = dir + "/atlas.spv";
        const std::string cmd = "glslangValidator -V" + std::string(defines) + " -I" + tprobe_test::source_path("include") + " " +
                                tprobe_test::source_path("tests/vulkan/atlas_parity.comp") + " -o " + out + " >/dev/null 2>&1";
        REQUIRE(std::system(cmd.c_str()) == 0);
        CHECK(tprobe_test::read_bytes(out).size() > 1000);
    }
}

// runtime_atlas.glsl reads the header by 32-bit word and repeats a few constants; they must agree.
TEST_CASE("glsl: runtime_atlas.glsl's header words and constants are runtime_atlas.hpp's", "[glsl][atlas]") {
    const std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_atlas.glsl"));
    auto defined = [&](const std::string& name) {
        const size_t at = glsl.find("#define " + name + " ");
        REQUIRE(at != std::string::npos);
        return std::stoul(glsl.substr(at + 9 + name.size()), nullptr, 0);
    };
    CHECK(defined("TPROBE_ATLAS_H_CHANNELS") * 4 == offsetof(rt::AtlasHeader, channels));
    CHECK(defined("TPROBE_ATLAS_H_DECODE") * 4 == offsetof(rt::AtlasHeader, decode));
    CHECK(defined("TPROBE_ATLAS_H_EXPOSURE") * 4 == offsetof(rt::AtlasHeader, exposure));
    CHECK(defined("TPROBE_ATLAS_H_SPACING") * 4 == offsetof(rt::AtlasHeader, spacing));
    CHECK(defined("TPROBE_ATLAS_H_LEVELS") * 4 == offsetof(rt::AtlasHeader, levels));
    CHECK(defined("TPROBE_ATLAS_H_LEVEL_RATIO") * 4 == offsetof(rt::AtlasHeader, level_ratio));
    CHECK(defined("TPROBE_ATLAS_H_BRICK_SIZE") * 4 == offsetof(rt::AtlasHeader, brick_size));
    CHECK(defined("TPROBE_ATLAS_H_ATLAS_BRICKS") * 4 == offsetof(rt::AtlasHeader, atlas_bricks));
    CHECK(defined("TPROBE_ATLAS_H_LEVEL") * 4 == offsetof(rt::AtlasHeader, level));
    CHECK(defined("TPROBE_ATLAS_H_LEVEL_WORDS") * 4 == sizeof(rt::AtlasLevel));
    CHECK(defined("TPROBE_ATLAS_H_LAYER_COUNT") * 4 == offsetof(rt::AtlasHeader, layer_count));
    CHECK(defined("TPROBE_ATLAS_H_LAYER_FLAGS") * 4 == offsetof(rt::AtlasHeader, layer_flags));
    CHECK(defined("TPROBE_ATLAS_MAX_LAYERS") == rt::kMaxLayers);
    CHECK(offsetof(rt::AtlasLevel, origin) == 0);
    CHECK(offsetof(rt::AtlasLevel, bricks) == 12);
    CHECK(offsetof(rt::AtlasLevel, indirection_first) == 24);
    CHECK(defined("TPROBE_ATLAS_MAX_LEVELS") == std::size_t(rt::kAtlasMaxLevels));
    CHECK(defined("TPROBE_ATLAS_VISIBILITY_WORDS") * 4 == rt::kAtlasVisibilityStride);
    CHECK(defined("TPROBE_ATLAS_PLACED") == rt::kAtlasPlaced);
    CHECK(defined("TPROBE_ATLAS_VALID") == rt::kAtlasValid);
    CHECK(defined("TPROBE_ATLAS_CHANNEL_SH1") == rt::kAtlasSH1);
    CHECK(defined("TPROBE_ATLAS_CHANNEL_ZONAL") == rt::kAtlasZonal);
    CHECK(defined("TPROBE_ATLAS_CHANNEL_TL2") == rt::kAtlasTl2);
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_ATLAS_TL2_LUMA_SCALE_BASE ") + 41)) == kTl2ScaleBase[0]);
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_ATLAS_TL2_CO_SCALE_BASE ") + 39)) == kTl2ScaleBase[1]);
    CHECK(std::stol(glsl.substr(glsl.find("#define TPROBE_ATLAS_TL2_CG_SCALE_BASE ") + 39)) == kTl2ScaleBase[2]);
    CHECK(kTl2ScaleStep[0] == 1);
    CHECK(kTl2ScaleStep[1] == 2);
    CHECK(kTl2ScaleStep[2] == 4);
    CHECK(kTl2ScaleShift[1] == 3);
    CHECK(kTl2ScaleShift[2] == 6);
    CHECK(defined("TPROBE_ATLAS_DECODE_COUNT") == std::size_t(kDecodeCount));
    CHECK(sizeof(rt::AtlasHeader) == 512); // the uniform block's 32 uvec4
}

TEST_CASE("glsl: PNanoVDB (as C) reads the same probes and payload as the C++ runtime", "[glsl]") {
    const ProbeVolume vol = tprobe_test::bake_shipped("scenes/two-rooms/two-rooms.json", 16);
    ExportOptions eo;
    eo.half = true;
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(vol, eo, es);
    // 32-byte aligned, as the runtime requires (a plain vector is only 16-byte aligned: the
    // runtime rejects that with bad_header, which this test once hit at random).
    rt::AlignedBytes file(bytes.data(), bytes.size());
    auto* words = reinterpret_cast<std::uint32_t*>(file.data());
    const size_t nwords = bytes.size() / 4;
    rt::Volume rv;
    REQUIRE(rv.load(file.data(), file.size()) == rt::Status::ok);
    // The GPU sees the grid bytes only (the file from offset 64).
    pnanovdb_buf_t buf = pnanovdb_make_buf(words + 16, nwords - 16);
    pnanovdb_grid_handle_t grid{pnanovdb_address_null()};
    // As tprobe_payload_address in runtime.glsl: blind data offset relative to its metadata.
    const pnanovdb_gridblindmetadata_handle_t meta = pnanovdb_grid_get_gridblindmetadata(buf, grid, 0u);
    const pnanovdb_address_t pl =
        pnanovdb_address_offset64(meta.address, pnanovdb_int64_as_uint64(pnanovdb_gridblindmetadata_get_byte_offset(buf, meta)));
    CHECK(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 8u)) == rv.probe_count());
    CHECK(pnanovdb_read_float(buf, pnanovdb_address_offset(pl, 28u)) == rv.spacing());
    pnanovdb_root_handle_t root = pnanovdb_tree_get_root(buf, pnanovdb_grid_get_tree(buf, grid));
    pnanovdb_readaccessor_t acc;
    pnanovdb_readaccessor_init(&acc, root);
    const auto* cgrid = reinterpret_cast<const rt::Volume::GridT*>(file.data() + 64);
    auto cacc = cgrid->getAccessor();
    // Level 0's grid (the multi-level walk is the next test's), its lattice shifted by the level's
    // origin (payload bytes 64-75).
    const std::int32_t origin[3] = {std::int32_t(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 64u))),
                                    std::int32_t(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 68u))),
                                    std::int32_t(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 72u)))};
    for (int k = 0; k < 3; ++k)
        CHECK(origin[k] == rv.payload()->level_origin[0][k]);
    int found = 0, level0_valid = 0;
    for (size_t n = vol.level_begin(0); n < vol.level_end(0); ++n) {
        const ProbeRecord& p = vol.probes[n];
        level0_valid += p.valid;
        pnanovdb_coord_t ijk{p.i - origin[0], p.j - origin[1], p.k - origin[2]};
        const pnanovdb_address_t va = pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_UINT32, buf, &acc, &ijk);
        const std::uint32_t idx = pnanovdb_read_uint32(buf, va);
        REQUIRE(idx == cacc.getValue(nanovdb::Coord(ijk.x, ijk.y, ijk.z)));
        REQUIRE(idx != 0u);
        if (!idx || idx == rt::kPlacedInvalid) continue; // no probe, or placed without a record
        ++found;
        // Y of the record, read as the shader does (half word select), against the stored value.
        const std::uint32_t stride = pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 32u));
        const pnanovdb_address_t rec = pnanovdb_address_offset_product(pnanovdb_address_offset(pl, 192u), stride, idx - 1u);
        const std::uint32_t byte = 4u + 2u * 3u;
        const std::uint32_t word = pnanovdb_read_uint32(buf, pnanovdb_address_offset(rec, byte & ~3u));
        const std::uint16_t hb = std::uint16_t((byte & 2u) ? (word >> 16) : (word & 0xffffu));
        const float Y = half_bits_to_float(hb) / rv.payload()->exposure;
        REQUIRE(Y == Approx(p.t.Y).epsilon(1e-3).margin(1e-6));
    }
    CHECK(found == level0_valid);
    CHECK(found > 0);
}

TEST_CASE("glsl: PNanoVDB (as C) walks a multi-level file's grids as runtime.glsl does", "[glsl][levels]") {
    Scene scene = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    scene.probes.levels = 0; // auto
    BakeOptions o;
    o.rays = 4;
    BakeStats st;
    const ProbeVolume vol = bake(scene, resolve_options(scene, o), st);
    REQUIRE(vol.levels >= 2);
    ExportOptions eo;
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(vol, eo, es);
    rt::AlignedBytes file(bytes.data(), bytes.size());
    rt::Volume rv;
    REQUIRE(rv.load(file.data(), file.size()) == rt::Status::ok);
    REQUIRE(rv.levels() == vol.levels);
    auto* words = reinterpret_cast<std::uint32_t*>(file.data());
    pnanovdb_buf_t buf = pnanovdb_make_buf(words + 16, bytes.size() / 4 - 16);
    pnanovdb_grid_handle_t grid{pnanovdb_address_null()};
    const pnanovdb_gridblindmetadata_handle_t meta = pnanovdb_grid_get_gridblindmetadata(buf, grid, 0u);
    const pnanovdb_address_t pl =
        pnanovdb_address_offset64(meta.address, pnanovdb_int64_as_uint64(pnanovdb_gridblindmetadata_get_byte_offset(buf, meta)));
    CHECK(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 44u)) == std::uint32_t(vol.levels));
    CHECK(pnanovdb_read_uint32(buf, pnanovdb_address_offset(pl, 48u)) == std::uint32_t(vol.level_ratio));
    float h = pnanovdb_read_float(buf, pnanovdb_address_offset(pl, 28u));
    for (int level = 0; level < vol.levels; ++level) {
        INFO("level " << level);
        // The shader's level grid address and spacing against the C++ runtime's.
        CHECK(grid.address.byte_offset == std::uint64_t(reinterpret_cast<const unsigned char*>(rv.level_grid(level)) - (file.data() + 64)));
        CHECK(h == Approx(rv.level_spacing(level)).epsilon(1e-6));
        pnanovdb_root_handle_t root = pnanovdb_tree_get_root(buf, pnanovdb_grid_get_tree(buf, grid));
        pnanovdb_readaccessor_t acc;
        pnanovdb_readaccessor_init(&acc, root);
        auto cacc = rv.level_grid(level)->getAccessor();
        // The level's origin as the shader reads it (payload bytes 64 + 16 level), the smallest
        // lattice coordinates of its probes: the courtyard's levels straddle the world origin, yet
        // each grid spans one upper node (264 KB), not four.
        const pnanovdb_address_t oa = pnanovdb_address_offset(pl, 64u + 16u * std::uint32_t(level));
        std::int32_t origin[3], least[3] = {INT32_MAX, INT32_MAX, INT32_MAX};
        for (int k = 0; k < 3; ++k)
            origin[k] = std::int32_t(pnanovdb_read_uint32(buf, pnanovdb_address_offset(oa, 4u * std::uint32_t(k))));
        for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
            const ProbeRecord& p = vol.probes[n];
            least[0] = std::min(least[0], p.i), least[1] = std::min(least[1], p.j), least[2] = std::min(least[2], p.k);
            pnanovdb_coord_t ijk{p.i - origin[0], p.j - origin[1], p.k - origin[2]};
            const std::uint32_t idx =
                pnanovdb_read_uint32(buf, pnanovdb_readaccessor_get_value_address(PNANOVDB_GRID_TYPE_UINT32, buf, &acc, &ijk));
            REQUIRE(idx == cacc.getValue(nanovdb::Coord(ijk.x, ijk.y, ijk.z)));
            REQUIRE(idx != 0u); // every placed probe is marked, with a record or as placed-invalid
        }
        for (int k = 0; k < 3; ++k)
            CHECK(origin[k] == least[k]);
        CHECK(least[0] < 0);
        CHECK(pnanovdb_root_get_tile_count(buf, root) == 1u);
        grid.address = pnanovdb_address_offset64(grid.address, pnanovdb_grid_get_grid_size(buf, grid));
        h *= float(vol.level_ratio);
    }
}
