// The brick atlas (runtime_atlas.hpp) against the .nvdb runtime: the same answers on the shipped
// scenes (bit for bit, against the half-precision .nvdb of the same export options), its layout
// byte for byte on a hand-made volume, and every truncated, corrupted or forged file rejected
// without a crash.
#include "atlas_helpers.hpp"
#include "bake_helpers.hpp"

#include "trace/tracer.hpp"

#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <thread>
#include <utility>
#include <vector>

using namespace tprobe;

namespace {

struct Baked {
    Scene scene;
    ProbeVolume vol;
};

Baked bake_scene(const std::string& rel, double spacing = 0, int levels = -1) {
    Baked b{load_scene(tprobe_test::source_path(rel)), {}};
    if (levels >= 0) b.scene.probes.levels = levels;
    BakeOptions o;
    o.rays = 8;
    o.spacing = spacing;
    b.vol = tprobe_test::bake_resolved(b.scene, o);
    return b;
}

// Both files of one volume and export options, loaded.
struct Pair {
    rt::AlignedBytes nvdb_bytes;
    std::string atlas_bytes;
    rt::Volume nvdb;
    rt::Atlas atlas;
    Pair(const ProbeVolume& v, ExportOptions eo) {
        eo.half = true;
        ExportStats es;
        AtlasStats as;
        const std::string n = export_nanovdb_bytes(v, eo, es);
        nvdb_bytes.assign(n.data(), n.size());
        atlas_bytes = export_atlas_bytes(v, eo, as);
        REQUIRE(nvdb.load(nvdb_bytes.data(), nvdb_bytes.size()) == rt::Status::ok);
        REQUIRE(atlas.load(atlas_bytes.data(), atlas_bytes.size()) == rt::AtlasStatus::ok);
        REQUIRE(as.exposure == es.exposure);
        REQUIRE(atlas.levels() == nvdb.levels());
    }
};

struct Lookups {
    std::vector<float> p, n;
    size_t size() const { return p.size() / 3; }
    void add(const Vec3f& at, const Vec3f& nn) { p.insert(p.end(), {at.x, at.y, at.z}), n.insert(n.end(), {nn.x, nn.y, nn.z}); }
};

// Points near probes of every level (random normals), points on surfaces and just in front of
// them (where walls and the visibility fallback matter), and the same surface points in a
// camera-like order (short runs along a line, as neighbouring pixels).
Lookups lookups_for(const Baked& b, int count, std::uint32_t seed) {
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> u(-1, 1), f(0, 1);
    std::vector<const ProbeRecord*> valid;
    for (const auto& p : b.vol.probes)
        if (p.valid) valid.push_back(&p);
    REQUIRE(!valid.empty());
    const Tracer tracer(b.scene);
    Lookups l;
    while (int(l.size()) < count) {
        const ProbeRecord& p = *valid[g() % valid.size()];
        const float h = float(b.vol.spacing_of(p));
        const Vec3f c(b.vol.nominal_position(p));
        l.add(c + Vec3f{u(g), u(g), u(g)} * h, normalize(Vec3f{u(g), u(g), u(g)}));
        const Vec3f o(b.vol.position(p)), d = normalize(Vec3f{u(g), u(g), u(g)});
        const Hit hit = tracer.intersect(o, d, 0.0f, 2 * h);
        if (!hit.hit || !hit.front) continue;
        const Vec3f at = tracer.hit_point(hit), ng = hit.ng;
        l.add(at, ng);
        l.add(at + ng * (f(g) * 0.3f * h), ng);
        // A run of "pixels" across the surface.
        const Vec3f t = normalize(cross(ng, std::fabs(ng.x) < 0.9f ? Vec3f{1, 0, 0} : Vec3f{0, 1, 0}));
        for (int k = 1; k <= 6; ++k)
            l.add(at + t * (0.05f * h * float(k)), ng);
    }
    return l;
}

// Every lookup agrees bit for bit between the .nvdb and the atlas (sample, a sampler in order,
// sample_many), for the given options. Returns how many had an answer.
int check_agreement(const Pair& pr, const Lookups& l, const rt::SampleOptions& o) {
    int answered = 0;
    rt::AtlasSampler sampler(pr.atlas);
    std::vector<float> many(l.p.size());
    const size_t got = pr.atlas.sample_many(l.p.data(), l.n.data(), l.size(), many.data(), o);
    // The 4 SSE2 lanes, where the best path takes 8 AVX2 lanes (the CPU permitting).
    std::vector<float> sse2(l.p.size());
    CHECK(pr.atlas.sample_many(l.p.data(), l.n.data(), l.size(), sse2.data(), o, rt::AtlasPath::portable) == got);
    std::vector<float> nv_many(l.p.size());
    CHECK(pr.nvdb.sample_many(l.p.data(), l.n.data(), l.size(), nv_many.data(), o) == got);
    for (size_t i = 0; i < l.size(); ++i) {
        float a[3], b[3], c[3];
        const bool ok_n = pr.nvdb.sample(&l.p[3 * i], &l.n[3 * i], a, o);
        const bool ok_a = pr.atlas.sample(&l.p[3 * i], &l.n[3 * i], b, o);
        const bool ok_s = sampler.sample(&l.p[3 * i], &l.n[3 * i], c, o);
        INFO("lookup " << i << " at " << l.p[3 * i] << " " << l.p[3 * i + 1] << " " << l.p[3 * i + 2]);
        REQUIRE(ok_n == ok_a);
        REQUIRE(ok_n == ok_s);
        for (int k = 0; k < 3; ++k) {
            REQUIRE(a[k] == b[k]);
            REQUIRE(a[k] == c[k]);
            REQUIRE(a[k] == many[3 * i + size_t(k)]);
            REQUIRE(a[k] == sse2[3 * i + size_t(k)]);
            REQUIRE(a[k] == nv_many[3 * i + size_t(k)]);
        }
        answered += ok_n;
    }
    CHECK(size_t(answered) == got);
    return answered;
}

ExportOptions basis_all(int brick = 4) {
    ExportOptions eo;
    eo.zonal = true;
    eo.sh1 = true;
    eo.tl2 = true;
    eo.brick = brick;
    return eo;
}

// The lookup paths the points took, by query (the same rule): the fallback, and levels past 0.
void count_paths(const ProbeVolume& v, const Lookups& l, int& fallback, int& coarse) {
    fallback = coarse = 0;
    for (size_t i = 0; i < l.size(); ++i) {
        try {
            const Blend bl = blend_at(v, Vec3d{l.p[3 * i], l.p[3 * i + 1], l.p[3 * i + 2]},
                                      Vec3d{l.n[3 * i], l.n[3 * i + 1], l.n[3 * i + 2]}, LookupOptions{});
            fallback += bl.fallback, coarse += (bl.levels & ~1u) != 0;
        } catch (const std::exception&) {
        }
    }
}

} // namespace

TEST_CASE("atlas: lookups agree bit for bit with the .nvdb on the shipped scenes, every option and level", "[atlas]") {
    struct Case {
        const char* scene;
        double spacing;
        int levels;
    };
    // The courtyard and sparse-world bake several levels (fine near surfaces, coarse in open space).
    const Case cases[] = {{"scenes/cornell-box/cornell-box.json", 0, -1},
                          {"scenes/two-rooms/two-rooms.json", 0, -1},
                          {"scenes/sky-courtyard/sky-courtyard.json", 0, 0},
                          {"scenes/sparse-world/sparse-world.json", 24, 0}};
    int multi_level = 0;
    for (const Case& c : cases) {
        INFO(c.scene);
        const Baked b = bake_scene(c.scene, c.spacing, c.levels);
        multi_level += b.vol.levels > 1;
        const Lookups l = lookups_for(b, 3000, 21);
        int fallback, coarse;
        count_paths(b.vol, l, fallback, coarse);
        CHECK(fallback > 0); // points near the walls take the visibility fallback too
        if (b.vol.levels > 1) CHECK(coarse > 0);
        for (int brick : {2, 4, 8}) {
            const Pair pr(b.vol, basis_all(brick));
            CHECK(pr.atlas.brick_size() == brick);
            rt::SampleOptions defaults, plain, no_visibility, sh;
            plain.normal_bias = 0;
            plain.backface_weight = false;
            no_visibility.visibility = false;
            sh.use_sh1 = true;
            const int answered = check_agreement(pr, l, defaults);
            CHECK(answered > int(l.size()) / 2);
            if (brick != 4) continue;
            check_agreement(pr, l, plain);
            check_agreement(pr, l, no_visibility);
            check_agreement(pr, l, sh);
            for (int d = 0; d < kDecodeCount; ++d) {
                rt::SampleOptions od;
                od.decode = d;
                check_agreement(pr, l, od);
            }
        }
        // The CLI's `all` with the sh2 scalars: the atlas holds the other channels, with the .nvdb's
        // exposure (Pair checks it), and answers as the .nvdb for every decode but sh2 (which the
        // .nvdb reads from its sh2 scalars and the atlas, without them, as hallucinated).
        {
            ExportOptions with_sh2 = basis_all();
            with_sh2.sh2 = true;
            const Pair ps(b.vol, with_sh2);
            CHECK(ps.nvdb.has_sh2());
            CHECK((ps.atlas.header()->channels & rt::kSH2) == 0u);
            check_agreement(ps, l, rt::SampleOptions{});
            rt::SampleOptions tz;
            tz.decode = int(Decode::tz);
            check_agreement(ps, l, tz);
        }
        // The 6-scalar T-vector without the zonal channel or SH L1 (its own exposure).
        ExportOptions tvec;
        tvec.zonal = false;
        const Pair pt(b.vol, tvec);
        CHECK_FALSE(pt.atlas.has_zonal());
        check_agreement(pt, l, rt::SampleOptions{});
    }
    CHECK(multi_level >= 2);
}

namespace {

// A hand-made volume: level 0 at spacing 2, probes at (i,j,k) in {0,1}^3 except (1,1,1), which is
// placed but invalid; each probe's values tell which it is.
ProbeVolume tiny_volume() {
    ProbeVolume v;
    v.spacing = 2.0;
    v.levels = 1;
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 2; ++i) {
                ProbeRecord p;
                p.i = i, p.j = j, p.k = k;
                p.valid = !(i && j && k);
                p.samples = p.valid ? 16 : 0;
                const float s = float(1 + i + 2 * j + 4 * k);
                p.t = TVectorf{{0.1f * s, 0.2f, -0.1f}, s, 0.01f * s, -0.02f * s};
                p.zh3_zonal = Vec3f{0.1f, 0.1f, 0.1f};
                p.offset = Vec3f{float(i) * 2.0f / 4096, 0, -float(k) * 2.0f / 4096};
                v.probes.push_back(p);
            }
    v.sort();
    return v;
}

std::string tiny_atlas(int brick = 4, bool sh1 = false, bool tl2 = false) {
    ExportOptions eo;
    eo.brick = brick;
    eo.sh1 = sh1;
    eo.zonal = true; // tz, the layout the checks below spell out
    eo.tl2 = tl2;
    AtlasStats as;
    return export_atlas_bytes(tiny_volume(), eo, as);
}

std::uint32_t word_at(const std::string& b, size_t at) {
    std::uint32_t v;
    std::memcpy(&v, b.data() + at, 4);
    return v;
}

template <typename Edit> std::string forge(const std::string& original, Edit&& edit) {
    return tprobe_test::forge_atlas(original, std::forward<Edit>(edit));
}

} // namespace

TEST_CASE("atlas: the layout of a hand-made volume, byte for byte", "[atlas]") {
    const std::string b = tiny_atlas();
    rt::AtlasHeader h;
    std::memcpy(&h, b.data(), sizeof h);
    CHECK(std::string(h.magic, 8) == "TPROBEAT");
    CHECK(h.version == rt::kAtlasVersion);
    CHECK(h.header_size == 512);
    CHECK(h.file_size == b.size());
    CHECK(h.channels == (rt::kAtlasTVector | rt::kAtlasVisibility | rt::kAtlasZonal));
    CHECK(h.decode == std::uint32_t(Decode::tz));
    CHECK(h.spacing == 2.0f);
    CHECK(h.levels == 1);
    CHECK(h.brick_size == 4);
    CHECK(h.probe_count == 7);
    // Origin one below the probes; lattice -1..1 fits one brick of 5^3 texels.
    CHECK(h.level[0].origin[0] == -1);
    CHECK(h.level[0].origin[2] == -1);
    CHECK(h.level[0].bricks[0] == 1);
    CHECK(h.level[0].bricks[1] == 1);
    CHECK(h.level[0].bricks[2] == 1);
    CHECK(h.atlas_bricks[0] == 1);
    CHECK(h.brick_count == 1);
    CHECK(h.visibility_count == 1); // no probe sees an occluder: one shared entry
    const std::uint64_t texels = 125;
    CHECK(h.sections[rt::kIndirection].offset == 512);
    CHECK(h.sections[rt::kIndirection].size == 4);
    CHECK(h.sections[rt::kProbes].offset == 576);
    CHECK(h.sections[rt::kProbes].size == 16 * texels);
    CHECK(h.sections[rt::kIrradiance].offset == 576 + 2048);
    CHECK(h.sections[rt::kIrradiance].size == 16 * texels);
    CHECK(h.sections[rt::kSH1Textures].size == 0);
    CHECK(h.sections[rt::kVisibilityTable].size == 28);
    CHECK(b.size() == h.sections[rt::kVisibilityTable].offset + 28);
    CHECK(word_at(b, 512) == 0x80000000u); // the brick at atlas brick (0,0,0)
    const float exposure = h.exposure;
    CHECK(exposure == choose_half_exposure(7.0f)); // the largest stored scalar is Y = 7 (probe (0,1,1))
    // Probe (i,j,k) is at texel (i+1, j+1, k+1) of the brick: index (k+1) 25 + (j+1) 5 + i + 1.
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 2; ++i) {
                const size_t texel = size_t((k + 1) * 25 + (j + 1) * 5 + i + 1);
                const size_t pt = 576 + 16 * texel;
                const bool valid = !(i && j && k);
                INFO(i << j << k);
                CHECK(word_at(b, pt + 4) >> 16 == (valid ? 0xFF03u : 0x0001u)); // placed, valid, all octants clear
                if (!valid) continue;
                // Offsets: i/4096 of the spacing along x, -k/4096 along z: codes i and -k.
                CHECK(word_at(b, pt) == std::uint32_t(i));
                CHECK((word_at(b, pt + 4) & 0xffffu) == std::uint32_t(std::uint16_t(-k)));
                CHECK(word_at(b, pt + 8) == 0);
                const float s = float(1 + i + 2 * j + 4 * k);
                std::uint16_t half[8];
                std::memcpy(half, b.data() + 576 + 2048 + 8 * texel, 8);
                std::memcpy(half + 4, b.data() + 576 + 2048 + 8 * (texels + texel), 8);
                CHECK(half[0] == float_to_half_saturate(0.1f * s * exposure));
                CHECK(half[3] == float_to_half_saturate(s * exposure));
                CHECK(half[4] == float_to_half_saturate(0.01f * s * exposure));
                CHECK(half[5] == float_to_half_saturate(-0.02f * s * exposure));
                CHECK(half[6] == float_to_half_saturate(tvector_zonal_from_zh3(Vec3f{0.1f, 0.1f, 0.1f}) * exposure));
                CHECK(half[7] == 0);
            }
    // Texels without a probe are zero; the visibility entry is no_occluder()'s.
    CHECK(word_at(b, 576 + 4) == 0);
    CHECK(std::memcmp(b.data() + h.sections[rt::kVisibilityTable].offset, no_occluder().data(), kVisibilityDataBytes) == 0);
    // Lookups inside and around the cell agree with the .nvdb.
    ExportOptions eo;
    const Pair pr(tiny_volume(), eo);
    Lookups l;
    std::mt19937 g(3);
    std::uniform_real_distribution<float> u(-1.5f, 3.5f), un(-1, 1);
    for (int i = 0; i < 2000; ++i)
        l.add(Vec3f{u(g), u(g), u(g)}, normalize(Vec3f{un(g), un(g), un(g)}));
    CHECK(check_agreement(pr, l, rt::SampleOptions{}) > 500);
    // SH L1: three more textures.
    const std::string with_sh = tiny_atlas(4, true);
    rt::AtlasHeader hs;
    std::memcpy(&hs, with_sh.data(), sizeof hs);
    CHECK(hs.sections[rt::kSH1Textures].size == 24 * texels);
}

TEST_CASE("atlas: every truncated prefix, flipped byte and forged field is rejected", "[atlas][robustness]") {
    const std::string bytes = tiny_atlas(2, true);
    rt::Atlas atlas;
    REQUIRE(atlas.load(bytes.data(), bytes.size()) == rt::AtlasStatus::ok);
    for (size_t len = 0; len < bytes.size(); ++len) {
        REQUIRE(atlas.load(bytes.data(), len) != rt::AtlasStatus::ok);
        REQUIRE_FALSE(atlas.loaded());
    }
    CHECK(atlas.load(nullptr, 1000) == rt::AtlasStatus::too_small);
    CHECK(atlas.load(bytes.data(), 100) == rt::AtlasStatus::too_small);
    {
        std::string longer = bytes + "x";
        CHECK(atlas.load(longer.data(), longer.size()) == rt::AtlasStatus::bad_header);
    }
    // Any flipped byte is caught (the checksum covers the header too).
    std::mt19937 g(6);
    std::uniform_int_distribution<size_t> pos(0, bytes.size() - 1);
    for (int i = 0; i < 2000; ++i) {
        std::string b = bytes;
        const size_t at = pos(g);
        b[at] = char(b[at] ^ (1 + int(g() % 255)));
        INFO("byte " << at);
        REQUIRE(atlas.load(b.data(), b.size()) != rt::AtlasStatus::ok);
    }
    // Each check, with the checksum fixed.
    using H = rt::AtlasHeader;
    auto status = [&](auto edit) {
        const std::string b = forge(bytes, edit);
        return atlas.load(b.data(), b.size());
    };
    CHECK(status([](H& h, std::string&) { h.version = rt::kAtlasVersion + 1; }) == rt::AtlasStatus::newer_version);
    CHECK(status([](H& h, std::string&) { h.version = 0; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { std::memcpy(h.magic, "TPROBENV", 8); }) == rt::AtlasStatus::bad_magic);
    CHECK(status([](H& h, std::string&) { h.brick_size = 3; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.brick_size = 16; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.levels = 0; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.levels = 9; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.channels &= ~rt::kAtlasZonal; }) == rt::AtlasStatus::bad_header); // decode tz without Z
    CHECK(status([](H& h, std::string&) { h.channels |= 32u; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.channels |= rt::kAtlasTl2; }) == rt::AtlasStatus::bad_section); // no tl2 section
    CHECK(status([](H& h, std::string&) { h.decode = std::uint32_t(Decode::tl2); }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.tl2 = {h.sections[rt::kVisibilityTable].offset, 64}; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.exposure = -1; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.spacing = INFINITY; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.atlas_bricks[1] = 0; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.atlas_bricks[0] = 2000; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.brick_count = 0; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.brick_count = h.atlas_bricks[0] * h.atlas_bricks[1] * h.atlas_bricks[2] + 1; }) ==
          rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.level[0].origin[1] = 1 << 29; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.level[0].bricks[2] = 0; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.level[0].bricks[2] += 1; }) == rt::AtlasStatus::bad_section); // indirection size
    CHECK(status([](H& h, std::string&) { h.level[0].indirection_first = 1; }) == rt::AtlasStatus::bad_header);
    CHECK(status([](H& h, std::string&) { h.sections[rt::kProbes].offset += 4; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.sections[rt::kIrradiance].size -= 8; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.sections[rt::kVisibilityTable].offset = h.file_size; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.sections[rt::kSH1Textures].offset = ~0ull - 63; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.visibility_count += 1; }) == rt::AtlasStatus::bad_section);
    CHECK(status([](H& h, std::string&) { h.visibility_count = 0, h.sections[rt::kVisibilityTable].size = 0; }) ==
          rt::AtlasStatus::bad_section);
    // Content: a brick entry outside the atlas or past the bricks in use, a visibility index past the table.
    auto set_word = [](size_t at, std::uint32_t v) { return [at, v](H&, std::string& b) { std::memcpy(&b[at], &v, 4); }; };
    rt::AtlasHeader h;
    std::memcpy(&h, bytes.data(), sizeof h);
    const size_t ind = size_t(h.sections[rt::kIndirection].offset), pr = size_t(h.sections[rt::kProbes].offset);
    CHECK(status(set_word(ind, 0x80000000u | 5u)) == rt::AtlasStatus::bad_content);
    CHECK(status(set_word(ind, 0x00000001u)) == rt::AtlasStatus::bad_content);
    CHECK(status(set_word(ind, 0xC0000000u)) == rt::AtlasStatus::bad_content);
    CHECK(status(set_word(pr + 16 * 7 + 8, 1)) == rt::AtlasStatus::bad_content);
    CHECK(status([](H&, std::string&) {}) == rt::AtlasStatus::ok);
    for (int s = 0; s < rt::kAtlasStatusCount; ++s)
        CHECK(std::string(rt::atlas_status_text(rt::AtlasStatus(s))) != "unknown");
    // The tl2 section: present with its channel alone, of its size, aligned, inside the file; a
    // version-1 header cannot hold it (nor the tl2 decode).
    const std::string with_tl2 = tiny_atlas(2, true, true);
    auto status_tl2 = [&](auto edit) {
        const std::string b = forge(with_tl2, edit);
        return atlas.load(b.data(), b.size());
    };
    REQUIRE(status_tl2([](H&, std::string&) {}) == rt::AtlasStatus::ok);
    CHECK(atlas.has_tl2());
    CHECK(atlas.header()->decode == std::uint32_t(Decode::tl2));
    CHECK(status_tl2([](H& hd, std::string&) { hd.version = 1; }) == rt::AtlasStatus::bad_header);
    // Version 2's tl2 bytes scale both chromas alike: refused by name; without tl2 it loads.
    CHECK(status_tl2([](H& hd, std::string&) { hd.version = 2; }) == rt::AtlasStatus::older_version);
    CHECK(status_tl2([](H& hd, std::string&) {
              hd.version = 2, hd.channels &= ~rt::kAtlasTl2, hd.tl2 = {0, 0}, hd.decode = 6;
          }) == rt::AtlasStatus::ok);
    CHECK(status_tl2([](H& hd, std::string&) {
              hd.version = 1, hd.channels &= ~rt::kAtlasTl2, hd.tl2 = {0, 0}, hd.decode = 6;
          }) == rt::AtlasStatus::ok);
    CHECK(status_tl2([](H& hd, std::string&) { hd.channels &= ~rt::kAtlasTl2; }) == rt::AtlasStatus::bad_header); // decode tl2
    CHECK(status_tl2([](H& hd, std::string&) { hd.channels &= ~rt::kAtlasTl2, hd.decode = 6; }) == rt::AtlasStatus::bad_section);
    CHECK(status_tl2([](H& hd, std::string&) { hd.tl2.size -= 8; }) == rt::AtlasStatus::bad_section);
    CHECK(status_tl2([](H& hd, std::string&) { hd.tl2.offset += 4; }) == rt::AtlasStatus::bad_section);
    CHECK(status_tl2([](H& hd, std::string&) { hd.tl2.offset = hd.file_size; }) == rt::AtlasStatus::bad_section);
    CHECK(status_tl2([](H& hd, std::string&) { hd.tl2.offset = ~0ull - 63; }) == rt::AtlasStatus::bad_section);
    CHECK(status_tl2([](H& hd, std::string&) { hd.tl2.offset = 0; }) == rt::AtlasStatus::bad_section);
    // No sh2 channel and no sh2 decode: the atlas does not carry SH L2's scalars.
    CHECK(status_tl2([](H& hd, std::string&) { hd.decode = std::uint32_t(Decode::sh2); }) == rt::AtlasStatus::bad_header);
    CHECK(status_tl2([](H& hd, std::string&) { hd.channels |= rt::kSH2; }) == rt::AtlasStatus::bad_header);
    // Export: options with sh2 write the atlas without it; a decode of sh2 is refused.
    ExportOptions sh2_only;
    sh2_only.tl2 = false, sh2_only.sh2 = true;
    AtlasStats as;
    CHECK_THROWS_WITH(export_atlas_bytes(tiny_volume(), sh2_only, as), Catch::Contains("does not carry the sh2 scalars"));
    sh2_only.decode = "hallucinated";
    const std::string dropped = export_atlas_bytes(tiny_volume(), sh2_only, as);
    REQUIRE(atlas.load(dropped.data(), dropped.size()) == rt::AtlasStatus::ok);
    CHECK((atlas.header()->channels & rt::kSH2) == 0u);
    CHECK(atlas.header()->decode == std::uint32_t(Decode::hallucinated));
}

TEST_CASE("atlas: forged files (checksum fixed) load or fail, and never read outside the buffer", "[atlas][robustness]") {
    const std::string bytes = tiny_atlas(2, true);
    std::mt19937 g(12);
    std::uniform_int_distribution<size_t> pos(0, bytes.size() - 1);
    std::uniform_real_distribution<float> u(-4, 6), un(-1, 1);
    int rejected = 0, loaded = 0;
    for (int i = 0; i < 3000; ++i) {
        const std::string b = forge(bytes, [&](rt::AtlasHeader& h, std::string& body) {
            for (int k = 0; k < 3; ++k) {
                const size_t at = pos(g);
                if (at < sizeof h)
                    reinterpret_cast<unsigned char*>(&h)[at] = static_cast<unsigned char>(g());
                else
                    body[at] = char(g());
            }
        });
        // A copy in exactly the bytes it has (ASan sees any read past them).
        const std::vector<unsigned char> exact(b.begin(), b.end());
        rt::Atlas atlas;
        if (atlas.load(exact.data(), exact.size()) != rt::AtlasStatus::ok) {
            ++rejected;
            continue;
        }
        ++loaded;
        rt::AtlasSampler s(atlas);
        float ps[20][3], ns[20][3];
        size_t filtered = 0;
        for (int k = 0; k < 20; ++k) {
            const float p[3] = {u(g), u(g), u(g)};
            const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
            const float nn[3] = {n.x, n.y, n.z};
            float rgb[3], rgb2[3], rgb3[3];
            const bool a = atlas.sample(p, nn, rgb), c = s.sample(p, nn, rgb2);
            REQUIRE(a == c);
            filtered += atlas.sample_filtered(p, nn, rgb3);
            std::memcpy(ps[k], p, sizeof p), std::memcpy(ns[k], nn, sizeof nn);
        }
        // The filtered batches (the AVX2 lanes where the CPU has them) read the same texels.
        float many[20][3];
        REQUIRE(atlas.sample_many_filtered(&ps[0][0], &ns[0][0], 20, &many[0][0]) == filtered);
    }
    CHECK(rejected > 0);
    CHECK(loaded > 0);
}

TEST_CASE("atlas: any alignment of the bytes, and concurrent sampling, give the same answers", "[atlas]") {
    const Baked b = bake_scene("scenes/cornell-box/cornell-box.json");
    ExportOptions eo;
    AtlasStats as;
    const std::string bytes = export_atlas_bytes(b.vol, eo, as);
    std::vector<unsigned char> shifted(bytes.size() + 3);
    std::memcpy(shifted.data() + 3, bytes.data(), bytes.size());
    rt::Atlas a, c;
    REQUIRE(a.load(bytes.data(), bytes.size()) == rt::AtlasStatus::ok);
    REQUIRE(c.load(shifted.data() + 3, bytes.size()) == rt::AtlasStatus::ok);
    const Lookups l = lookups_for(b, 2000, 5);
    std::vector<float> x(l.p.size()), y(l.p.size()), z(l.p.size());
    a.sample_many(l.p.data(), l.n.data(), l.size(), x.data());
    std::thread t1([&] {
        for (size_t i = 0; i < l.size(); ++i)
            c.sample(&l.p[3 * i], &l.n[3 * i], &y[3 * i]);
    });
    std::thread t2([&] { c.sample_many(l.p.data(), l.n.data(), l.size(), z.data()); });
    t1.join();
    t2.join();
    CHECK(x == y);
    CHECK(x == z);
    // A sampler reset after its atlas loads other bytes answers for the new ones.
    rt::AtlasSampler s(a);
    float r1[3], r2[3];
    s.sample(&l.p[0], &l.n[0], r1);
    const std::string tiny = tiny_atlas();
    REQUIRE(a.load(tiny.data(), tiny.size()) == rt::AtlasStatus::ok);
    s.reset();
    const float p[3] = {1, 1, 1}, n[3] = {0, 1, 0};
    REQUIRE(s.sample(p, n, r1));
    REQUIRE(a.sample(p, n, r2));
    for (int k = 0; k < 3; ++k)
        CHECK(r1[k] == r2[k]);
}

TEST_CASE("atlas: tprobe export --atlas writes a loadable atlas, and bad input fails cleanly", "[atlas][cli]") {
    using tprobe_test::run_cli;
    const std::string dir = tprobe_test::temp_dir("atlas_cli");
    const Baked b = bake_scene("scenes/cornell-box/cornell-box.json");
    write_volume(b.vol, dir + "/cb.vdb");
    auto r = run_cli("export " + dir + "/cb.vdb -o " + dir + "/cb.nvdb --atlas " + dir + "/cb.tpatlas --basis all");
    INFO(r.output);
    REQUIRE(r.status == 0);
    CHECK(r.output.find("bricks of 4^3") != std::string::npos);
    const std::string bytes = tprobe_test::read_bytes(dir + "/cb.tpatlas");
    rt::Atlas atlas;
    REQUIRE(atlas.load(bytes.data(), bytes.size()) == rt::AtlasStatus::ok);
    CHECK(atlas.has_sh1());
    CHECK(atlas.has_zonal());
    // The library's bytes are the file's.
    ExportOptions eo = basis_all();
    AtlasStats as;
    CHECK(export_atlas_bytes(b.vol, eo, as) == bytes);
    // Atlas only, brick 8.
    r = run_cli("export " + dir + "/cb.vdb --atlas " + dir + "/b8.tpatlas --brick 8 --quiet");
    REQUIRE(r.status == 0);
    CHECK(r.output.empty());
    const std::string b8 = tprobe_test::read_bytes(dir + "/b8.tpatlas");
    REQUIRE(atlas.load(b8.data(), b8.size()) == rt::AtlasStatus::ok);
    CHECK(atlas.brick_size() == 8);
    // Bad input: a brick size that is not 2, 4 or 8; nothing to write; a missing volume; an
    // output folder that does not exist. Non-zero exit, the file named, nothing left behind.
    r = run_cli("export " + dir + "/cb.vdb --atlas " + dir + "/x.tpatlas --brick 3");
    CHECK(r.status != 0);
    CHECK_FALSE(std::filesystem::exists(dir + "/x.tpatlas"));
    r = run_cli("export " + dir + "/cb.vdb");
    CHECK(r.status != 0);
    CHECK(r.output.find("nothing to write") != std::string::npos);
    r = run_cli("export " + dir + "/missing.vdb --atlas " + dir + "/x.tpatlas");
    CHECK(r.status != 0);
    CHECK(r.output.find("missing.vdb") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/x.tpatlas"));
    r = run_cli("export " + dir + "/cb.vdb --atlas " + dir + "/no/such/dir/x.tpatlas");
    CHECK(r.status != 0);
    CHECK(r.output.find("no/such/dir/x.tpatlas") != std::string::npos);
    // An existing atlas is left as it was when a new export fails (a truncated .vdb).
    const std::string vdb = tprobe_test::read_bytes(dir + "/cb.vdb");
    tprobe_test::write_text(dir + "/cut.vdb", vdb.substr(0, vdb.size() / 2));
    r = run_cli("export " + dir + "/cut.vdb --atlas " + dir + "/cb.tpatlas");
    CHECK(r.status != 0);
    CHECK(r.output.find("cut.vdb") != std::string::npos);
    CHECK(tprobe_test::read_bytes(dir + "/cb.tpatlas") == bytes);
    for (const auto& e : std::filesystem::directory_iterator(dir))
        CHECK(e.path().string().find(".tmp") == std::string::npos);
}

// The fuzzer's starting corpus (fuzz/corpus/atlas) is valid atlases of the current layout.
TEST_CASE("atlas: the fuzzer corpus loads", "[atlas][robustness]") {
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(tprobe_test::source_path("fuzz/corpus/atlas"))) {
        const std::string b = tprobe_test::read_bytes(e.path().string());
        rt::Atlas atlas;
        INFO(e.path());
        CHECK(atlas.load(b.data(), b.size()) == rt::AtlasStatus::ok);
        ++files;
    }
    CHECK(files >= 2);
}

#if defined(__SSE2__)
namespace {
// Lane l of a tz decode test's inputs (v.xyz, Y, Co, Cg, Z, n.xyz): random directions and zonal
// values over and beyond the clamp, Z = 0 (A = 0), v = 0, |v| > Y (left to the scalar decode),
// Y <= 0, Inf and NaN.
template <int Lanes> void tz_decode_lane(std::mt19937& g, float (&in)[10][Lanes], int l) {
    std::uniform_real_distribution<float> u(-1, 1);
    const Vec3f d = normalize(Vec3f{u(g), u(g), u(g)});
    const int kind = int(g() % 16);
    const float Y = kind == 0 ? 0.0f : kind == 1 ? -1.0f : kind == 2 ? INFINITY : kind == 3 ? NAN : std::exp2(u(g) * 20.0f);
    const float r = kind == 4 ? 0.0f : kind == 5 ? 1.0f + 0.5f * std::fabs(u(g)) : kind == 6 ? 1.0f : std::fabs(u(g));
    const float z = kind == 7 ? 0.0f : kind == 8 ? 0.5f * (3 * r * r - 1) : 1.5f * u(g);
    const Vec3f n = normalize(Vec3f{u(g), u(g), u(g)});
    const float vals[10] = {d.x * r * Y, d.y * r * Y, d.z * r * Y, Y, 0.3f * u(g) * Y, 0.3f * u(g) * Y, z * Y, n.x, n.y, n.z};
    for (int k = 0; k < 10; ++k)
        in[k][l] = vals[k];
}
} // namespace

TEST_CASE("atlas: the 4-lane floor and tz decode give the scalar bits", "[atlas][runtime]") {
    // floor4 against std::floor: fractions, integers, signed zeros, the 2^23 edge, Inf, NaN.
    std::mt19937 g(5);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<float> xs = {0.0f,
                             -0.0f,
                             0.5f,
                             -0.5f,
                             1.0f,
                             -1.0f,
                             1e-40f,
                             -1e-40f,
                             8388607.5f,
                             -8388607.5f,
                             8388608.0f,
                             -8388609.0f,
                             3e9f,
                             -3e9f,
                             1e30f,
                             -1e30f,
                             INFINITY,
                             -INFINITY,
                             NAN,
                             std::nextafter(1.0f, 0.0f),
                             -std::nextafter(1.0f, 0.0f)};
    for (int i = 0; i < 4000; ++i)
        xs.push_back(u(g) * std::exp2(float(int(g() % 60)) - 20.0f));
    while (xs.size() % 4)
        xs.push_back(0.25f);
    for (size_t i = 0; i < xs.size(); i += 4) {
        alignas(16) float out[4];
        _mm_store_ps(out, rt::detail::floor4(_mm_loadu_ps(&xs[i])));
        for (int l = 0; l < 4; ++l) {
            const float want = std::floor(xs[i + size_t(l)]);
            INFO("x = " << xs[i + size_t(l)]);
            REQUIRE(std::memcmp(&out[l], &want, 4) == 0);
        }
    }
    // irradiance_tz4 against irradiance_rgb(Decode::tz): random directions and zonal values over
    // and beyond the clamp, Z = 0 (A = 0), v = 0, |v| > Y (left to the scalar decode), Y <= 0,
    // Inf and NaN.
    int rare = 0, checked = 0;
    for (int i = 0; i < 40000; ++i) {
        alignas(16) float in[10][4];
        for (int l = 0; l < 4; ++l)
            tz_decode_lane(g, in, l);
        const __m128 v[3] = {_mm_load_ps(in[0]), _mm_load_ps(in[1]), _mm_load_ps(in[2])},
                     n[3] = {_mm_load_ps(in[7]), _mm_load_ps(in[8]), _mm_load_ps(in[9])};
        __m128 e[3];
        const int left =
            rt::detail::irradiance_tz4(v, _mm_load_ps(in[3]), _mm_load_ps(in[4]), _mm_load_ps(in[5]), _mm_load_ps(in[6]), n, e);
        alignas(16) float out[3][4];
        for (int k = 0; k < 3; ++k)
            _mm_store_ps(out[k], e[k]);
        for (int l = 0; l < 4; ++l) {
            const TVectorf t{{in[0][l], in[1][l], in[2][l]}, in[3][l], in[4][l], in[5][l]};
            const float r = std::sqrt(dot(t.v / t.Y, t.v / t.Y));
            const bool lit = t.Y > 0 && std::isfinite(t.Y);
            INFO("lane " << l << " Y " << t.Y << " r " << r << " z " << in[6][l] / t.Y);
            REQUIRE(((left >> l & 1) != 0) == (lit && !(r <= 1.0f)));
            if (left >> l & 1) {
                ++rare;
                continue;
            }
            const Vec3f want = irradiance_rgb(Decode::tz, t, in[6][l], Vec3f{in[7][l], in[8][l], in[9][l]});
            const float w[3] = {want.x, want.y, want.z};
            for (int k = 0; k < 3; ++k)
                REQUIRE(std::memcmp(&out[k][l], &w[k], 4) == 0);
            ++checked;
        }
    }
    CHECK(rare > 1000);
    CHECK(checked > 100000);
}
#endif

namespace {
// |a - b| against the lookup's scale: rounding in the blend and the decode is relative to the
// light around the point, not to one channel's (a decode near 0, where the lobe cancels the
// ambient term, or a channel clamped at 0 has no scale of its own): `floor` is a small share of
// the scene's typical answer or of the light around the point.
float rgb_deviation(const float a[3], const float b[3], float floor) {
    const float scale =
        std::max({std::fabs(a[0]), std::fabs(a[1]), std::fabs(a[2]), std::fabs(b[0]), std::fabs(b[1]), std::fabs(b[2]), floor, 1e-30f});
    float d = 0;
    for (int k = 0; k < 3; ++k)
        d = std::max(d, std::fabs(a[k] - b[k]) / scale);
    return d;
}
// A tenth of the mean irradiance the probes around each point give (the exact rule's blend without
// backface weight or visibility; 0 where none is around): a decode that cancels, such as a
// directional light seen from behind, rounds relative to that light, not to its own small answer.
std::vector<float> light_around(const ProbeVolume& v, const Lookups& l) {
    std::vector<float> around(l.size(), 0.0f);
    rt::SampleOptions plain;
    plain.backface_weight = false, plain.visibility = false;
    for (size_t i = 0; i < l.size(); ++i) {
        try {
            const Blend bl =
                blend_at(v, Vec3d{l.p[3 * i], l.p[3 * i + 1], l.p[3 * i + 2]}, Vec3d{l.n[3 * i], l.n[3 * i + 1], l.n[3 * i + 2]}, plain);
            around[i] = 0.1f * 0.25f * std::max(0.0f, bl.t.Y);
        } catch (const std::exception&) { // no valid probe around (or not a point)
        }
    }
    return around;
}

// Points whose position biased along their normal (SampleOptions' default) lies on a lattice point
// of a probe's level, so on the faces of 8 cells, each coordinate moved by up to 3 ulps either way.
Lookups face_points(const ProbeVolume& v, int count, std::uint32_t seed) {
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> un(-1, 1);
    Lookups l;
    while (int(l.size()) < count) {
        const ProbeRecord& pr = v.probes[g() % v.probes.size()];
        const float h = float(v.spacing_of(pr));
        const Vec3f at(v.nominal_position(pr)), n = normalize(Vec3f{un(g), un(g), un(g)});
        Vec3f p = at - n * (rt::SampleOptions{}.normal_bias * h);
        for (int a = 0; a < 3; ++a)
            for (int step = int(g() % 7) - 3; step != 0; step += step > 0 ? -1 : 1)
                p[a] = std::nextafter(p[a], step > 0 ? INFINITY : -INFINITY);
        l.add(p, n);
    }
    return l;
}

// The mean of the filtered answers' largest channel over the lookups that have one.
float typical_answer(const rt::Atlas& a, const Lookups& l, const rt::SampleOptions& o) {
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < l.size(); ++i) {
        float rgb[3];
        if (!a.sample_filtered(&l.p[3 * i], &l.n[3 * i], rgb, o)) continue;
        sum += std::max({rgb[0], rgb[1], rgb[2]}), ++n;
    }
    REQUIRE(n > 0);
    return float(sum / n);
}
} // namespace

TEST_CASE("atlas: the filtered lookup is the exact rule without backface weight and visibility where its cell is whole", "[atlas]") {
    // Within float rounding: the filtered blend weighs the texels by the products of the trilinear
    // weights (the exact path's own), the exact path then normalises by their sum (1 up to rounding).
    const char* scenes[] = {"scenes/cornell-box/cornell-box.json", "scenes/two-rooms/two-rooms.json",
                            "scenes/sky-courtyard/sky-courtyard.json"};
    float worst = 0;
    for (const char* s : scenes) {
        INFO(s);
        const Baked b = bake_scene(s, 0, 0);
        const Lookups l = lookups_for(b, 3000, 23);
        const Pair pr(b.vol, basis_all(4));
        rt::SampleOptions plain;
        plain.backface_weight = false;
        plain.visibility = false;
        plain.normal_bias = 0; // the exact rule scales the bias by the presence of a surface; this one does not
        for (int mode = 0; mode < kDecodeCount + 1; ++mode) {
            rt::SampleOptions o = plain;
            if (mode < kDecodeCount)
                o.decode = mode;
            else
                o.use_sh1 = true;
            int whole = 0, answered = 0;
            const float floor = 1e-3f * typical_answer(pr.atlas, l, o);
            for (size_t i = 0; i < l.size(); ++i) {
                float f[3], e[3];
                const bool ok_f = pr.atlas.sample_filtered(&l.p[3 * i], &l.n[3 * i], f, o);
                answered += ok_f;
                Blend bl;
                try {
                    bl = blend_at(b.vol, Vec3d{l.p[3 * i], l.p[3 * i + 1], l.p[3 * i + 2]},
                                  Vec3d{l.n[3 * i], l.n[3 * i + 1], l.n[3 * i + 2]}, o);
                } catch (const std::exception&) { // no valid probe around the point
                    continue;
                }
                if (!(bl.levels == 1u && bl.probes == 8)) continue;
                ++whole;
                REQUIRE(ok_f);
                REQUIRE(pr.nvdb.sample(&l.p[3 * i], &l.n[3 * i], e, o));
                INFO("lookup " << i << " decode " << mode);
                const float d = rgb_deviation(f, e, floor);
                worst = std::max(worst, d);
                INFO("deviation " << double(d) << " filtered " << f[0] << " " << f[1] << " " << f[2] << " exact " << e[0] << " " << e[1]
                                  << " " << e[2]);
                // tl2's nine SH L2 terms cancel where the answer is small against its coefficients
                // (a dark side), so the weights' rounding shows ten times more there.
                REQUIRE(d < (mode == int(Decode::tl2) ? 5e-4f : 5e-5f));
            }
            CHECK(whole > int(l.size()) / 8); // without the bias, points on surfaces often have corners behind them
            CHECK(answered > whole);
        }
    }
    WARN("largest deviation of the filtered lookup from the exact rule where its cell is whole: " << worst);
}

TEST_CASE("atlas: sample_many_filtered's 8 lanes find sample_filtered's cells and agree with it, in batches of any size, on every decode",
          "[atlas]") {
    struct Case {
        const char* scene;
        double spacing;
        int levels;
    };
    const Case cases[] = {{"scenes/cornell-box/cornell-box.json", 0, -1},
                          {"scenes/sky-courtyard/sky-courtyard.json", 0, 0},
                          {"scenes/sparse-world/sparse-world.json", 24, 0}};
    bool simd = false;
    float worst = 0;
    for (const Case& c : cases) {
        INFO(c.scene);
        const Baked b = bake_scene(c.scene, c.spacing, c.levels);
        Lookups l = lookups_for(b, 3000, 29);
        // Points no level has a brick at, and points that are not points.
        l.add(Vec3f{1e6f, 1e6f, 1e6f}, Vec3f{0, 1, 0});
        l.add(Vec3f{NAN, 0, 0}, Vec3f{0, 1, 0});
        l.add(Vec3f{0, INFINITY, 0}, Vec3f{0, 1, 0});
        l.add(Vec3f{l.p[0], l.p[1], l.p[2]}, Vec3f{NAN, 0, 0});
        l.add(Vec3f{3e38f, -3e38f, 0}, Vec3f{0, 0, 1});
        // Points whose biased position lies on a cell face of some level, give or take 3 ulps:
        // a path that rounded the bias differently (a fused multiply-add, say) would pick the
        // neighbouring cell, level or none for some of them, or another fraction of the cell.
        const Lookups faces = face_points(b.vol, 40000, 31);
        for (size_t i = 0; i < 600; ++i)
            l.add(Vec3f{faces.p[3 * i], faces.p[3 * i + 1], faces.p[3 * i + 2]},
                  Vec3f{faces.n[3 * i], faces.n[3 * i + 1], faces.n[3 * i + 2]});
        {
            const Pair pr(b.vol, basis_all(4));
            std::vector<float> best(faces.p.size()), portable(faces.p.size());
            pr.atlas.sample_many_filtered(faces.p.data(), faces.n.data(), faces.size(), best.data());
            pr.atlas.sample_many_filtered(faces.p.data(), faces.n.data(), faces.size(), portable.data(), rt::SampleOptions{},
                                          rt::AtlasPath::portable);
            const std::vector<float> face_light = light_around(b.vol, faces);
            int answered = 0;
            for (size_t i = 0; i < faces.size(); ++i) {
                INFO("face point " << i);
                const bool lit_best = best[3 * i] > 0 || best[3 * i + 1] > 0 || best[3 * i + 2] > 0;
                const bool lit_portable = portable[3 * i] > 0 || portable[3 * i + 1] > 0 || portable[3 * i + 2] > 0;
                REQUIRE(lit_best == lit_portable);
                answered += lit_portable;
                REQUIRE(rgb_deviation(&best[3 * i], &portable[3 * i], face_light[i]) < 1e-4f);
            }
            CHECK(answered > int(faces.size()) / 4);
        }
        const std::vector<float> around = light_around(b.vol, l);
        ExportOptions no_zonal;
        no_zonal.zonal = false;
        for (const ExportOptions& eo : {basis_all(4), basis_all(2), ExportOptions{}, no_zonal}) {
            const Pair pr(b.vol, eo);
            simd = simd || pr.atlas.simd_filtered();
            for (int mode = 0; mode < kDecodeCount + 1; ++mode) {
                rt::SampleOptions o;
                if (mode < kDecodeCount)
                    o.decode = mode;
                else
                    o.use_sh1 = true;
                const float floor = 1e-3f * typical_answer(pr.atlas, l, o);
                // Partial batches, then the whole set, in order and reversed (other cells follow
                // each other, so the kept cell and the prefetch see other sequences).
                Lookups reversed;
                for (size_t i = l.size(); i-- > 0;)
                    reversed.add(Vec3f{l.p[3 * i], l.p[3 * i + 1], l.p[3 * i + 2]}, Vec3f{l.n[3 * i], l.n[3 * i + 1], l.n[3 * i + 2]});
                for (size_t run = 0; run < 7; ++run) {
                    const Lookups& set = run == 6 ? reversed : l;
                    const size_t count = run == 0 ? 1 : run == 1 ? 3 : run == 2 ? 8 : run == 3 ? 9 : run == 4 ? 17 : set.size();
                    std::vector<float> best(3 * count, -1.0f), portable(3 * count, -1.0f);
                    const size_t got_best = pr.atlas.sample_many_filtered(set.p.data(), set.n.data(), count, best.data(), o);
                    const size_t got_portable =
                        pr.atlas.sample_many_filtered(set.p.data(), set.n.data(), count, portable.data(), o, rt::AtlasPath::portable);
                    REQUIRE(got_best == got_portable);
                    size_t answered = 0;
                    for (size_t i = 0; i < count; ++i) {
                        float want[3];
                        const bool ok = pr.atlas.sample_filtered(&set.p[3 * i], &set.n[3 * i], want, o);
                        answered += ok;
                        INFO("lookup " << i << " of " << count << " decode " << mode);
                        for (int k = 0; k < 3; ++k) {
                            REQUIRE(std::memcmp(&portable[3 * i + size_t(k)], &want[k], 4) == 0);
                            REQUIRE(std::isfinite(best[3 * i + size_t(k)]));
                            REQUIRE(best[3 * i + size_t(k)] >= 0.0f);
                            if (!ok) REQUIRE(best[3 * i + size_t(k)] == 0.0f);
                        }
                        const float d = rgb_deviation(&best[3 * i], want, std::max(floor, around[run == 6 ? l.size() - 1 - i : i]));
                        worst = std::max(worst, d);
                        REQUIRE(d < 1e-4f);
                    }
                    REQUIRE(answered == got_best);
                    if (count == set.size()) CHECK(answered > count / 2);
                }
            }
        }
    }
    if (!simd)
        WARN("this CPU has no AVX2, FMA and F16C: sample_many_filtered's lanes were not run, only its portable path");
    else
        WARN("largest deviation of the 8 lanes from sample_filtered: " << worst);
}

#if defined(TPROBE_RT_AVX2)
namespace {
// irradiance_tz8 on arrays (the caller needs no AVX2 target of its own).
TPROBE_RT_TARGET_AVX2 int tz8_on_arrays(const float in[10][8], float out[3][8]) {
    const __m256 v[3] = {_mm256_loadu_ps(in[0]), _mm256_loadu_ps(in[1]), _mm256_loadu_ps(in[2])};
    const __m256 n[3] = {_mm256_loadu_ps(in[7]), _mm256_loadu_ps(in[8]), _mm256_loadu_ps(in[9])};
    __m256 e[3];
    const int rare =
        rt::detail::irradiance_tz8(v, _mm256_loadu_ps(in[3]), _mm256_loadu_ps(in[4]), _mm256_loadu_ps(in[5]), _mm256_loadu_ps(in[6]), n, e);
    for (int k = 0; k < 3; ++k)
        _mm256_storeu_ps(out[k], e[k]);
    return rare;
}
} // namespace

TEST_CASE("atlas: the 8-lane tz decode is the scalar one within float rounding", "[atlas][runtime]") {
    if (!rt::detail::cpu_runs_avx2_lanes()) {
        WARN("SKIPPED: this CPU has no AVX2, FMA and F16C");
        return;
    }
    // The 4-lane test's inputs: directions and zonal values over and beyond the clamp, Z = 0
    // (A = 0), v = 0, |v| > Y (left to the scalar decode), Y <= 0, Inf and NaN.
    std::mt19937 g(6);
    std::uniform_real_distribution<float> u(-1, 1);
    int rare = 0, checked = 0;
    float worst = 0;
    for (int i = 0; i < 20000; ++i) {
        float in[10][8];
        for (int l = 0; l < 8; ++l)
            tz_decode_lane(g, in, l);
        float out[3][8];
        const int left = tz8_on_arrays(in, out);
        for (int l = 0; l < 8; ++l) {
            const TVectorf t{{in[0][l], in[1][l], in[2][l]}, in[3][l], in[4][l], in[5][l]};
            const float r = std::sqrt(dot(t.v / t.Y, t.v / t.Y));
            const bool lit = t.Y > 0 && std::isfinite(t.Y);
            INFO("lane " << l << " Y " << t.Y << " r " << r << " z " << in[6][l] / t.Y);
            // |v / Y| is computed with a reciprocal there: the lanes left to the scalar decode may
            // differ where r is within rounding of 1.
            if (((left >> l & 1) != 0) != (lit && !(r <= 1.0f))) REQUIRE(std::fabs(r - 1.0f) < 1e-6f);
            if (left >> l & 1) {
                ++rare;
                continue;
            }
            const Vec3f want = irradiance_rgb(Decode::tz, t, in[6][l], Vec3f{in[7][l], in[8][l], in[9][l]});
            const float w[3] = {want.x, want.y, want.z};
            for (int k = 0; k < 3; ++k) {
                if (!lit) {
                    REQUIRE(out[k][l] == 0.0f);
                    continue;
                }
                // Rounding relative to the light (Y, the decode's scale), not to one channel.
                const float d = std::fabs(out[k][l] - w[k]) / t.Y;
                worst = std::max(worst, d);
                REQUIRE(d < 2e-6f);
            }
            ++checked;
        }
    }
    CHECK(rare > 1000);
    CHECK(checked > 100000);
    WARN("largest deviation of the 8-lane tz decode, relative to Y: " << worst);
}
#endif
