// The .vdb probe volume: write_volume builds and writes one grid at a time and read_volume reads
// one grid at a time; both must round-trip every field and keep the checks on damaged files.
#include "cli_helpers.hpp"

#include <tprobe/error.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <random>

using namespace tprobe;

namespace {

// Three levels of probes with every field random, so a field read into the wrong place shows.
ProbeVolume random_volume() {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-2.0f, 2.0f);
    ProbeVolume vol;
    vol.spacing = 0.5;
    vol.level_ratio = 3;
    vol.levels = 3;
    vol.meta["units"] = "m";
    const int extent[3] = {19, 9, 5};
    for (int level = 0; level < vol.levels; ++level)
        for (int i = -extent[level]; i < extent[level]; ++i)
            for (int j = -extent[level]; j < extent[level]; j += 2)
                for (int k = 0; k < extent[level]; ++k) {
                    if ((rng() & 3) == 0) continue; // sparse, as bakes are
                    ProbeRecord p;
                    p.i = i, p.j = j, p.k = k;
                    p.level = std::uint8_t(level);
                    p.valid = rng() & 1, p.relocated = rng() & 1, p.filled = rng() & 1, p.refined = rng() & 1,
                    p.emitters_sampled = rng() & 1;
                    p.offset = {u(rng), u(rng), u(rng)};
                    p.backface = u(rng);
                    p.visibility = std::uint32_t(rng()) & ((1u << 26) - 1);
                    for (auto& b : p.free)
                        b = std::uint8_t(rng());
                    p.t.v = {u(rng), u(rng), u(rng)};
                    p.t.Y = u(rng), p.t.Co = u(rng), p.t.Cg = u(rng);
                    for (auto& c : p.sh.c)
                        c = {u(rng), u(rng), u(rng)};
                    p.zh3_zonal = {u(rng), u(rng), u(rng)};
                    p.var_luma = u(rng), p.var_t_only = u(rng), p.var_v = u(rng);
                    p.samples = std::uint32_t(rng() % 1000);
                    if (rng() & 1) { // a delta-light part, each grid's value zero in some probes
                        if (rng() & 1) p.delta.v = {u(rng), 0.0f, u(rng)};
                        p.delta.Y = u(rng), p.delta.Co = u(rng), p.delta.Cg = u(rng);
                        if (rng() & 1) p.delta_emitters = TVectorf{{u(rng), u(rng), 0.0f}, u(rng), u(rng), u(rng)};
                    }
                    vol.probes.push_back(p);
                }
    vol.sort();
    return vol;
}

bool same(const ProbeRecord& a, const ProbeRecord& b) {
    return a.i == b.i && a.j == b.j && a.k == b.k && a.level == b.level && a.valid == b.valid && a.relocated == b.relocated &&
           a.filled == b.filled && a.refined == b.refined && a.emitters_sampled == b.emitters_sampled &&
           std::memcmp(&a.offset, &b.offset, sizeof a.offset) == 0 && a.backface == b.backface && a.visibility == b.visibility &&
           a.free == b.free && std::memcmp(&a.t, &b.t, sizeof a.t) == 0 && std::memcmp(&a.sh, &b.sh, sizeof a.sh) == 0 &&
           std::memcmp(&a.zh3_zonal, &b.zh3_zonal, sizeof a.zh3_zonal) == 0 && a.var_luma == b.var_luma && a.var_t_only == b.var_t_only &&
           a.var_v == b.var_v && a.samples == b.samples && std::memcmp(&a.delta, &b.delta, sizeof a.delta) == 0 &&
           std::memcmp(&a.delta_emitters, &b.delta_emitters, sizeof a.delta_emitters) == 0;
}

// Rewrites a written volume's grids through OpenVDB with `edit` applied, sealed with a valid
// checksum trailer so that read_volume's own checks are what rejects it.
void rewrite(const std::string& from, const std::string& to, const std::function<void(openvdb::GridPtrVec&)>& edit) {
    openvdb::io::File in(from);
    in.open(false);
    const auto meta = in.getMetadata();
    auto grids = in.getGrids();
    in.close();
    edit(*grids);
    openvdb::io::File(to).write(*grids, *meta);
    const std::string bytes = tprobe_test::read_bytes(to);
    std::ofstream(to, std::ios::binary | std::ios::app) << volume_checksum_trailer(bytes.data(), bytes.size());
}

openvdb::GridBase::Ptr& grid_named(openvdb::GridPtrVec& grids, const std::string& name) {
    for (auto& g : grids)
        if (g->getName() == name) return g;
    FAIL("no grid " << name);
    return grids.front();
}

std::string read_error(const std::string& path) {
    try {
        read_volume(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(read without error)";
}

} // namespace

TEST_CASE("volume io: every field of every level round-trips", "[volume_io]") {
    const std::string dir = tprobe_test::temp_dir("volume-io");
    const ProbeVolume vol = random_volume();
    REQUIRE(vol.level_size(2) > 0);
    write_volume(vol, dir + "/v.vdb");
    const ProbeVolume back = read_volume(dir + "/v.vdb");
    CHECK(back.levels == vol.levels);
    CHECK(back.level_ratio == vol.level_ratio);
    CHECK(back.spacing == vol.spacing);
    CHECK(back.meta.at("units") == "m");
    REQUIRE(back.probes.size() == vol.probes.size());
    size_t differ = 0;
    for (size_t n = 0; n < vol.probes.size(); ++n)
        differ += !same(vol.probes[n], back.probes[n]);
    CHECK(differ == 0);
    for (int level = 0; level < vol.levels; ++level)
        CHECK(back.level_size(level) == vol.level_size(level));
    // The same records give the same bytes.
    write_volume(back, dir + "/w.vdb");
    CHECK(tprobe_test::read_bytes(dir + "/v.vdb") == tprobe_test::read_bytes(dir + "/w.vdb"));
}

TEST_CASE("volume io: a volume without the variance_v grids loads with var_v unmeasured", "[volume_io]") {
    openvdb::initialize();
    const std::string dir = tprobe_test::temp_dir("volume-io-old");
    const ProbeVolume vol = random_volume();
    write_volume(vol, dir + "/v.vdb");
    // As written before the measured direction variance was stored: every other grid, unchanged.
    rewrite(dir + "/v.vdb", dir + "/old.vdb", [](openvdb::GridPtrVec& g) {
        const auto before = g.size();
        g.erase(
            std::remove_if(g.begin(), g.end(), [](const openvdb::GridBase::Ptr& x) { return x->getName().rfind("variance_v", 0) == 0; }),
            g.end());
        REQUIRE(before - g.size() == 3); // one per level
    });
    const ProbeVolume back = read_volume(dir + "/old.vdb");
    REQUIRE(back.probes.size() == vol.probes.size());
    size_t differ = 0, measured = 0;
    for (size_t n = 0; n < vol.probes.size(); ++n) {
        ProbeRecord expect = vol.probes[n];
        measured += back.probes[n].var_v >= 0;
        expect.var_v = back.probes[n].var_v;
        differ += !same(expect, back.probes[n]);
    }
    CHECK(differ == 0);
    CHECK(measured == 0);
}

TEST_CASE("volume io: a volume without the delta-light grids loads with no delta part, and without delta lights they hold no voxels",
          "[volume_io]") {
    openvdb::initialize();
    const std::string dir = tprobe_test::temp_dir("volume-io-delta");
    const ProbeVolume vol = random_volume();
    write_volume(vol, dir + "/v.vdb");
    rewrite(dir + "/v.vdb", dir + "/old.vdb", [](openvdb::GridPtrVec& g) {
        const auto before = g.size();
        g.erase(std::remove_if(g.begin(), g.end(), [](const openvdb::GridBase::Ptr& x) { return x->getName().rfind("delta_", 0) == 0; }),
                g.end());
        REQUIRE(before - g.size() == 3 * 4); // 4 per level: the exact part and its emitters' share
    });
    const ProbeVolume back = read_volume(dir + "/old.vdb");
    REQUIRE(back.probes.size() == vol.probes.size());
    size_t differ = 0, with_delta = 0;
    for (size_t n = 0; n < vol.probes.size(); ++n) {
        ProbeRecord expect = vol.probes[n];
        with_delta += expect.delta.Y != 0;
        expect.delta = expect.delta_emitters = TVectorf{};
        differ += !same(expect, back.probes[n]);
    }
    CHECK(with_delta > 100);
    CHECK(differ == 0);
    // Zero delta parts (a scene without delta lights) leave the grids without active voxels.
    ProbeVolume none = vol;
    for (ProbeRecord& p : none.probes)
        p.delta = p.delta_emitters = TVectorf{};
    write_volume(none, dir + "/none.vdb");
    openvdb::io::File f(dir + "/none.vdb");
    f.open(false);
    size_t delta_grids = 0;
    const openvdb::GridPtrVecPtr grids = f.getGrids();
    for (const auto& g : *grids)
        if (g->getName().rfind("delta_", 0) == 0) {
            ++delta_grids;
            CHECK(g->activeVoxelCount() == 0);
        }
    f.close();
    CHECK(delta_grids == 3 * 4);
}

TEST_CASE("volume io: damaged grids are named", "[volume_io]") {
    openvdb::initialize();
    const std::string dir = tprobe_test::temp_dir("volume-io-bad");
    write_volume(random_volume(), dir + "/v.vdb");
    const std::string bad = dir + "/bad.vdb";
    using Edit = std::function<void(openvdb::GridPtrVec&)>;
    const struct {
        const char* what;
        Edit edit;
        const char* expect;
    } cases[] = {
        {"a missing grid", [](openvdb::GridPtrVec& g) { g.erase(std::find(g.begin(), g.end(), grid_named(g, "sh_c4_level1"))); },
         "missing grid 'sh_c4_level1'"},
        {"a grid of the wrong type",
         [](openvdb::GridPtrVec& g) {
             auto f = openvdb::FloatGrid::create();
             f->setName("samples");
             grid_named(g, "samples") = f;
         },
         "grid 'samples' has type Tree_float_5_4_3, expected Tree_int32_5_4_3"},
        {"a NaN",
         [](openvdb::GridPtrVec& g) {
             auto vl = openvdb::gridPtrCast<openvdb::FloatGrid>(grid_named(g, "variance_luma_level2"));
             vl->tree().beginValueOn().setValue(std::numeric_limits<float>::quiet_NaN());
         },
         "holds a NaN or infinite value"},
        {"a level's voxel size",
         [](openvdb::GridPtrVec& g) {
             grid_named(g, "probe_flags_level1")->setTransform(openvdb::math::Transform::createLinearTransform(1.0));
         },
         "probe_flags_level1 has voxel size 1.000000, expected 1.500000"},
        {"a sheared transform",
         [](openvdb::GridPtrVec& g) {
             openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
             m(0, 1) = 0.5;
             grid_named(g, "probe_flags")->setTransform(openvdb::math::Transform::createLinearTransform(m));
         },
         "probe_flags has a non-uniform or non-linear transform"},
        {"nothing", [](openvdb::GridPtrVec&) {}, "(read without error)"},
    };
    for (const auto& c : cases) {
        INFO(c.what);
        rewrite(dir + "/v.vdb", bad, c.edit);
        const std::string e = read_error(bad);
        CHECK_THAT(e, Catch::Matchers::Contains(c.expect));
        if (std::string(c.expect) != "(read without error)") CHECK_THAT(e, Catch::Matchers::StartsWith(bad + ": "));
    }
}
