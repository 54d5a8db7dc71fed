// Light-group layers in the brick atlas (runtime_atlas.hpp's layer section): a weighted lookup
// gives rt::Volume::sample's bits on the half .nvdb exported with the same layers on every exact
// path (sample, a sampler, sample_many's lanes and scalar path), the filtered lookups answer as the
// atlas of the volume relit with those weights, and a damaged layer section is refused at load.
#include "atlas_helpers.hpp"
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/export.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

using namespace tprobe;

namespace {

const ProbeVolume& layered_volume() {
    return tprobe_test::grouped_layered_volume();
}

ExportOptions options(const char* basis) {
    ExportOptions eo;
    eo.half = true;
    const std::string b = basis;
    eo.tl2 = b == "tl2" || b == "all";
    eo.zonal = b == "tz" || b == "all";
    eo.sh1 = b == "sh1" || b == "all";
    eo.sh2 = false;
    return eo;
}

struct Files {
    rt::AlignedBytes nvdb_bytes;
    std::string atlas_bytes;
    rt::Volume nvdb;
    rt::Atlas atlas;
    AtlasStats as;
    Files(const ProbeVolume& v, const ExportOptions& eo) {
        ExportStats es;
        const std::string n = export_nanovdb_bytes(v, eo, es);
        nvdb_bytes.assign(n.data(), n.size());
        atlas_bytes = export_atlas_bytes(v, eo, as);
        REQUIRE(nvdb.load(nvdb_bytes.data(), nvdb_bytes.size()) == rt::Status::ok);
        const rt::AtlasStatus s = atlas.load(atlas_bytes.data(), atlas_bytes.size());
        INFO(rt::atlas_status_text(s));
        REQUIRE(s == rt::AtlasStatus::ok);
        REQUIRE(as.exposure == es.exposure);
    }
};

// Points in the valid probes' box with random normals, and points along short runs (a camera's
// neighbouring pixels, which share cells in a sampler and in sample_many's lanes).
struct Points {
    std::vector<float> p, n;
    std::size_t size() const { return p.size() / 3; }
};
Points points(const ProbeVolume& v, int count, unsigned seed) {
    Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    for (const ProbeRecord& p : v.probes)
        if (p.valid) lo = min(lo, v.lookup_position(p)), hi = max(hi, v.lookup_position(p));
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> u(0, 1), un(-1, 1);
    Points out;
    while (int(out.size()) < count) {
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const Vec3f at{lo.x + (hi.x - lo.x) * u(g), lo.y + (hi.y - lo.y) * u(g), lo.z + (hi.z - lo.z) * u(g)};
        const Vec3f step = Vec3f{un(g), un(g), un(g)} * float(0.02 * v.spacing);
        for (int k = 0; k < 8; ++k) {
            const Vec3f q = at + step * float(k);
            out.p.insert(out.p.end(), {q.x, q.y, q.z}), out.n.insert(out.n.end(), {n.x, n.y, n.z});
        }
    }
    return out;
}

const std::vector<std::vector<float>>& weight_sets() {
    static const std::vector<std::vector<float>> w = {{1, 1, 1, 1}, {0.3f, 0, 1, 1.5f}, {0, 2, 0, 0}, {0, 0, 0, 0}};
    return w;
}

template <typename Edit> std::string forge(const std::string& original, Edit&& edit) {
    return tprobe_test::forge_atlas(original, std::forward<Edit>(edit));
}

rt::AtlasStatus load_status(const std::string& b) {
    rt::Atlas a;
    return a.load(b.data(), b.size());
}

} // namespace

TEST_CASE("atlas layers: weighted lookups give the layered .nvdb's bits on every exact path, for every decode", "[atlas][layers]") {
    const ProbeVolume& v = layered_volume();
    REQUIRE(v.layer_names.size() == 4);
    const Points pts = points(v, 1200, 11);
    for (const char* basis : {"tl2", "all", "tz", "tvec"}) {
        for (const bool subset : {false, true}) {
            ExportOptions eo = options(basis);
            if (subset) eo.layers = {"lamp", "environment"};
            const std::size_t k = subset ? 2 : 4;
            const Files f(v, eo);
            REQUIRE(f.atlas.layer_count() == int(k));
            REQUIRE(f.atlas.layers_complete() == !subset);
            CHECK(std::string(f.atlas.layer_name(0)) == (subset ? "lamp" : "sun"));
            CHECK(std::string(f.atlas.layer_name(int(k))).empty());
            CHECK(f.as.layers == k);
            // Bytes: the table, then per layer the atlas's payload arrays (irradiance, SH L1, tl2).
            const rt::AtlasLayerArrays arrays = rt::atlas_layer_arrays(f.as.texels, f.atlas.header()->channels);
            const std::uint64_t payload = 16 + (eo.sh1 ? 24 : 0) + (eo.tl2 ? rt::kAtlasTl2TexelBytes : 0);
            CHECK(arrays.stride >= payload * f.as.texels);
            CHECK(arrays.stride < payload * f.as.texels + 3 * rt::kAtlasSectionAlignment);
            CHECK(f.as.layer_bytes == rt::kAtlasLayerTableBytes + k * arrays.stride);
            for (const bool use_sh1 : {false, true}) {
                if (use_sh1 && !eo.sh1) continue;
                for (int decode : {-1, int(Decode::geomerics), int(Decode::tl2)}) {
                    for (std::vector<float> w : weight_sets()) {
                        if (subset) w = {w[1], w[3]};
                        INFO(basis << (subset ? " lamp,environment" : " all layers") << " use_sh1 " << use_sh1 << " decode " << decode
                                   << " weights " << w[0] << "," << w[1]);
                        rt::SampleOptions o;
                        o.use_sh1 = use_sh1;
                        o.decode = decode;
                        o.layer_weights = w.data();
                        o.layer_weight_count = int(k);
                        rt::AtlasSampler sampler(f.atlas);
                        std::vector<float> best(pts.p.size()), portable(pts.p.size());
                        const std::size_t got = f.atlas.sample_many(pts.p.data(), pts.n.data(), pts.size(), best.data(), o);
                        CHECK(f.atlas.sample_many(pts.p.data(), pts.n.data(), pts.size(), portable.data(), o, rt::AtlasPath::portable) ==
                              got);
                        std::size_t answered = 0, lit = 0;
                        for (std::size_t i = 0; i < pts.size(); ++i) {
                            float a[3], b[3], c[3];
                            const bool ok_n = f.nvdb.sample(&pts.p[3 * i], &pts.n[3 * i], a, o);
                            const bool ok_a = f.atlas.sample(&pts.p[3 * i], &pts.n[3 * i], b, o);
                            const bool ok_s = sampler.sample(&pts.p[3 * i], &pts.n[3 * i], c, o);
                            INFO("lookup " << i);
                            REQUIRE(ok_n == ok_a);
                            REQUIRE(ok_n == ok_s);
                            for (int ch = 0; ch < 3; ++ch) {
                                REQUIRE(a[ch] == b[ch]);
                                REQUIRE(a[ch] == c[ch]);
                                REQUIRE(a[ch] == best[3 * i + std::size_t(ch)]);
                                REQUIRE(a[ch] == portable[3 * i + std::size_t(ch)]);
                            }
                            answered += ok_n;
                            lit += a[0] + a[1] + a[2] > 0;
                        }
                        CHECK(answered == got);
                        CHECK(answered > pts.size() / 2);
                        const bool black = w == std::vector<float>(k, 0.0f) && !subset;
                        CHECK((black ? lit == 0 : lit > answered / 2));
                    }
                }
            }
        }
    }
}

TEST_CASE("atlas layers: the filtered lookups with weights answer as the atlas of the relit volume", "[atlas][layers]") {
    const ProbeVolume& v = layered_volume();
    const Points pts = points(v, 800, 12);
    for (const char* basis : {"tl2", "all"}) {
        const ExportOptions eo = options(basis);
        const Files f(v, eo);
        ExportOptions plain = eo;
        plain.store_layers = false;
        for (const std::vector<float>& w : weight_sets()) {
            INFO(basis << " weights " << w[0] << "," << w[1] << "," << w[2] << "," << w[3]);
            AtlasStats rs;
            const std::string relit_bytes = export_atlas_bytes(relight_layers(v, std::vector<double>(w.begin(), w.end())), plain, rs);
            rt::Atlas relit;
            REQUIRE(relit.load(relit_bytes.data(), relit_bytes.size()) == rt::AtlasStatus::ok);
            REQUIRE(relit.layer_count() == 0);
            // Not tz: its zonal scalar is not linear in the light (each layer's is blended; the
            // .nvdb's layer tests measure that).
            for (int decode : {-1, int(Decode::geomerics), int(Decode::hallucinated)}) {
                rt::SampleOptions o;
                o.decode = decode;
                rt::SampleOptions ow = o;
                ow.layer_weights = w.data();
                ow.layer_weight_count = 4;
                std::vector<float> many(pts.p.size()), relit_many(pts.p.size());
                const std::size_t got = f.atlas.sample_many_filtered(pts.p.data(), pts.n.data(), pts.size(), many.data(), ow);
                CHECK(relit.sample_many_filtered(pts.p.data(), pts.n.data(), pts.size(), relit_many.data(), o) == got);
                CHECK(got > pts.size() / 2);
                double scale = 0, worst = 0;
                for (float x : relit_many)
                    scale = std::max(scale, double(x));
                std::size_t answered = 0;
                for (std::size_t i = 0; i < pts.size(); ++i) {
                    float a[3];
                    answered += f.atlas.sample_filtered(&pts.p[3 * i], &pts.n[3 * i], a, ow);
                    for (int ch = 0; ch < 3; ++ch) {
                        REQUIRE(a[ch] == many[3 * i + std::size_t(ch)]); // with weights the batch is the portable loop
                        worst = std::max(worst, std::fabs(double(a[ch]) - double(relit_many[3 * i + std::size_t(ch)])));
                    }
                }
                CHECK(answered == got);
                // Each layer is rounded to half on its own, the relit atlas the blend: a few half
                // ulps of the largest layer (measured 2.8e-4); tl2 (decode -1) quantises each
                // layer against its own luma (3.2e-3).
                INFO("decode " << decode << ": worst " << worst << " of the scale " << scale);
                std::printf("atlas layers: %s, weights %g,%g,%g,%g, decode %d: filtered lookup against the relit atlas's, worst %.2e "
                            "of the scale\n",
                            basis, w[0], w[1], w[2], w[3], decode, worst / std::max(scale, 1e-30));
                if (w == std::vector<float>{0, 0, 0, 0})
                    CHECK(worst == 0.0);
                else
                    CHECK(worst <= (decode == -1 ? 1e-2 : 1e-3) * scale);
            }
        }
    }
}

TEST_CASE("atlas layers: wrong weights give no answer, and an atlas without layers takes none", "[atlas][layers][hostile]") {
    const ProbeVolume& v = layered_volume();
    const Points pts = points(v, 64, 13);
    const Files layered(v, options("tl2"));
    ExportOptions none = options("tl2");
    none.store_layers = false;
    const Files plain(v, none);
    CHECK(plain.atlas.layer_count() == 0);
    CHECK_FALSE(plain.atlas.layers_complete());
    CHECK(plain.as.layer_bytes == 0);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    const float three[3] = {1, 1, 1}, four[4] = {1, 1, 1, 1}, with_nan[4] = {1, nan, 1, 1}, with_inf[4] = {1, 1, inf, 1};
    struct Bad {
        const rt::Atlas* atlas;
        const float* w;
        int count;
    };
    for (const Bad& b : {Bad{&layered.atlas, three, 3}, Bad{&layered.atlas, with_nan, 4}, Bad{&layered.atlas, with_inf, 4},
                         Bad{&layered.atlas, nullptr, 4}, Bad{&plain.atlas, four, 4}}) {
        rt::SampleOptions o;
        o.layer_weights = b.w;
        o.layer_weight_count = b.count;
        std::vector<float> rgb(pts.p.size(), 1.0f), filtered(pts.p.size(), 1.0f);
        CHECK(b.atlas->sample_many(pts.p.data(), pts.n.data(), pts.size(), rgb.data(), o) == 0);
        CHECK(b.atlas->sample_many_filtered(pts.p.data(), pts.n.data(), pts.size(), filtered.data(), o) == 0);
        for (std::size_t i = 0; i < rgb.size(); ++i)
            REQUIRE((rgb[i] == 0.0f && filtered[i] == 0.0f));
        for (std::size_t i = 0; i < pts.size(); ++i) {
            float out[3] = {1, 1, 1};
            CHECK_FALSE(b.atlas->sample(&pts.p[3 * i], &pts.n[3 * i], out, o));
            CHECK((out[0] == 0 && out[1] == 0 && out[2] == 0));
            CHECK_FALSE(b.atlas->sample_filtered(&pts.p[3 * i], &pts.n[3 * i], out, o));
        }
    }
}

TEST_CASE("atlas layers: a damaged layer section is refused at load, and version 3 atlases still load", "[atlas][layers][hostile]") {
    const ProbeVolume& v = layered_volume();
    const Files f(v, options("all"));
    const std::string& good = f.atlas_bytes;
    REQUIRE(load_status(forge(good, [](rt::AtlasHeader&, std::string&) {})) == rt::AtlasStatus::ok);
    const std::uint64_t table = f.atlas.header()->layers.offset;
    auto table_edit = [&](std::size_t at, char c) {
        return forge(good, [&](rt::AtlasHeader&, std::string& b) { b[std::size_t(table) + at] = c; });
    };
    const std::size_t names = offsetof(rt::LayerTable, names);
    struct Case {
        const char* what;
        std::string bytes;
    };
    const Case cases[] = {
        {"magic", table_edit(0, 'X')},
        {"layer count 0", table_edit(4, 0)},
        {"layer count 9", table_edit(4, 9)},
        {"stride", table_edit(8, char(good[std::size_t(table) + 8] + 64))},
        {"unknown flag", table_edit(12, 3)},
        {"a name's character", table_edit(names + 1, ' ')},
        {"bytes after a name's NUL", table_edit(names + 63, 'x')},
        {"a name beyond the count", table_edit(names + 4 * rt::kLayerNameBytes, 'x')},
        {"an empty name within the count", table_edit(names + rt::kLayerNameBytes, 0)},
        {"section size", forge(good, [](rt::AtlasHeader& h, std::string&) { h.layers.size -= 64; })},
        {"section offset unaligned", forge(good, [](rt::AtlasHeader& h, std::string&) { h.layers.offset += 8; })},
        {"section past the end", forge(good, [](rt::AtlasHeader& h, std::string&) { h.layers.offset = h.file_size; })},
        {"no layers channel, a section", forge(good, [](rt::AtlasHeader& h, std::string&) { h.channels &= ~rt::kAtlasLayers; })},
        {"the header's layer count", forge(good, [](rt::AtlasHeader& h, std::string&) { h.layer_count = 3; })},
        {"the header's layer flags", forge(good, [](rt::AtlasHeader& h, std::string&) { h.layer_flags = 0; })},
        {"the layers channel in version 3", forge(good, [](rt::AtlasHeader& h, std::string&) { h.version = 3; })},
    };
    for (const Case& c : cases) {
        INFO(c.what);
        const rt::AtlasStatus s = load_status(c.bytes);
        CHECK(s != rt::AtlasStatus::ok);
        CHECK((s == rt::AtlasStatus::bad_section || s == rt::AtlasStatus::bad_header));
    }
    // Version 3 (no layer section): the same file without layers, its version set back, loads and
    // answers as the version 4 file.
    ExportOptions none = options("all");
    none.store_layers = false;
    const Files plain(v, none);
    REQUIRE(plain.atlas.header()->layers.size == 0);
    const std::string v3 = forge(plain.atlas_bytes, [](rt::AtlasHeader& h, std::string&) { h.version = 3; });
    rt::Atlas old;
    REQUIRE(old.load(v3.data(), v3.size()) == rt::AtlasStatus::ok);
    const Points pts = points(v, 200, 14);
    for (std::size_t i = 0; i < pts.size(); ++i) {
        float a[3], b[3];
        REQUIRE(old.sample(&pts.p[3 * i], &pts.n[3 * i], a) == plain.atlas.sample(&pts.p[3 * i], &pts.n[3 * i], b));
        for (int ch = 0; ch < 3; ++ch)
            REQUIRE(a[ch] == b[ch]);
    }
}
