// Light-group layers in the runtime's .nvdb (runtime.hpp's LayerTable): a lookup with
// SampleOptions::layer_weights blends each probe's layers before the decode, and so answers as the
// file exported from the volume relit with those weights (layers.hpp) does, for every decode.
#include "bake_helpers.hpp"
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/export.hpp>
#include <tprobe/image.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

const ProbeVolume& layered_volume() {
    return tprobe_test::grouped_layered_volume(); // sun, lamp, spot, environment
}

struct Loaded {
    rt::AlignedBytes bytes;
    rt::Volume vol;
    explicit Loaded(const std::string& b) : bytes(b.data(), b.size()) {
        const rt::Status s = vol.load(bytes.data(), bytes.size());
        INFO(rt::status_text(s));
        REQUIRE(s == rt::Status::ok);
    }
};

ExportOptions options(const char* basis, bool half) {
    ExportOptions eo;
    eo.half = half;
    eo.tl2 = eo.sh1 = eo.zonal = eo.sh2 = false;
    const std::string b = basis;
    eo.tl2 = b == "tl2" || b == "all";
    eo.sh2 = b == "sh2" || b == "all";
    eo.zonal = b == "tz" || b == "all";
    eo.sh1 = b == "sh1" || b == "all";
    return eo;
}

std::string nvdb(const ProbeVolume& v, const ExportOptions& eo, ExportStats* out = nullptr) {
    ExportStats es;
    std::string b = export_nanovdb_bytes(v, eo, es);
    if (out) *out = es;
    return b;
}

// Random lookups inside the valid probes' box.
struct Lookup {
    float p[3], n[3];
};
std::vector<Lookup> lookups(const ProbeVolume& v, int count, unsigned seed) {
    Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    for (const ProbeRecord& p : v.probes)
        if (p.valid) lo = min(lo, v.lookup_position(p)), hi = max(hi, v.lookup_position(p));
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> u(0, 1), un(-1, 1);
    std::vector<Lookup> out;
    for (int i = 0; i < count; ++i) {
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        out.push_back({{lo.x + (hi.x - lo.x) * u(g), lo.y + (hi.y - lo.y) * u(g), lo.z + (hi.z - lo.z) * u(g)}, {n.x, n.y, n.z}});
    }
    return out;
}

// The worst |a - b| over the lookups' channels, relative to the largest channel of b's over all of
// them (the scene's scale), and whether both answered at the same points.
struct Agreement {
    double worst = 0;
    int answered = 0, mismatched = 0;
};
template <typename SampleA, typename SampleB> Agreement agree(const std::vector<Lookup>& pts, SampleA&& a, SampleB&& b) {
    std::vector<float> ra(3 * pts.size()), rb(3 * pts.size());
    std::vector<bool> oka(pts.size()), okb(pts.size());
    double scale = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        oka[i] = a(pts[i], &ra[3 * i]);
        okb[i] = b(pts[i], &rb[3 * i]);
        for (int c = 0; c < 3; ++c)
            scale = std::max(scale, double(std::fabs(rb[3 * i + c])));
    }
    if (scale == 0) scale = 1; // both black: differences in absolute terms
    Agreement r;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        r.mismatched += oka[i] != okb[i];
        r.answered += oka[i] && okb[i];
        for (int c = 0; c < 3; ++c) {
            const double d = std::fabs(double(ra[3 * i + c]) - double(rb[3 * i + c])) / scale;
            r.worst = std::max(r.worst, std::isfinite(d) ? d : 1e30);
        }
    }
    return r;
}

} // namespace

TEST_CASE("layer files: weighted lookups answer as the export of the volume relit with those weights, for every decode",
          "[layers][runtime]") {
    const ProbeVolume& v = layered_volume();
    REQUIRE(v.layer_names == std::vector<std::string>{"sun", "lamp", "spot", "environment"});
    const std::vector<Lookup> pts = lookups(v, 1500, 3);
    const std::vector<std::vector<float>> weight_sets = {{1, 1, 1, 1}, {0.3f, 0, 1, 1.5f}, {0, 2, 0, 0}, {0, 0, 0, 0}};
    struct Case {
        const char* basis;
        const char* decode;
        bool half;
        double bound;
    };
    // The linear channels (T-vector, SH L1, sh2 scalars) blend exactly: float files agree to float
    // rounding; half files round each layer, and the relit file the blend, to a half ulp or two of
    // the largest layer. tl2's bytes are quantised against each layer's own luma, and tz's zonal
    // scalar is not linear in the light (each layer's is blended): those are measured below.
    for (const Case& c : {Case{"tvec", "", false, 2e-5}, Case{"sh2", "", false, 2e-5}, Case{"sh1", "", false, 2e-5},
                          Case{"sh2", "", true, 6e-3}, Case{"all", "geomerics", true, 6e-3}}) {
        ExportOptions eo = options(c.basis, c.half);
        eo.decode = c.decode;
        ExportStats es;
        const Loaded layered(nvdb(v, eo, &es));
        REQUIRE(layered.vol.layer_count() == 4);
        REQUIRE(layered.vol.layers_complete());
        CHECK(std::string(layered.vol.layer_name(1)) == "lamp");
        CHECK(std::string(layered.vol.layer_name(4)).empty());
        CHECK(es.layers == 4);
        // Bytes: the records' and the layers' (each layer the record's payload part, no flags or
        // visibility), nothing else.
        ExportOptions plain_eo = eo;
        plain_eo.store_layers = false;
        ExportStats ps;
        const Loaded plain(nvdb(v, plain_eo, &ps));
        CHECK(plain.vol.layer_count() == 0);
        const std::uint32_t scalar = c.half ? 2 : 4,
                            layer_stride = (layered.vol.payload()->visibility_offset - 4 + scalar - 1) / scalar * scalar;
        CHECK(es.layer_bytes == sizeof(rt::LayerTable) + es.probes * 4 * layer_stride);
        CHECK(es.payload_bytes == ps.payload_bytes + es.layer_bytes);
        for (const bool use_sh1 : {false, true}) {
            if (use_sh1 && !eo.sh1) continue;
            for (const std::vector<float>& w : weight_sets) {
                INFO(c.basis << (c.half ? " half" : " float") << " decode " << c.decode << " use_sh1 " << use_sh1 << " weights " << w[0]
                             << "," << w[1] << "," << w[2] << "," << w[3]);
                const Loaded relit(nvdb(relight_layers(v, std::vector<double>(w.begin(), w.end())), plain_eo));
                rt::SampleOptions o;
                o.use_sh1 = use_sh1;
                rt::SampleOptions ow = o;
                ow.layer_weights = w.data();
                ow.layer_weight_count = 4;
                const Agreement a = agree(
                    pts, [&](const Lookup& l, float* rgb) { return layered.vol.sample(l.p, l.n, rgb, ow); },
                    [&](const Lookup& l, float* rgb) { return relit.vol.sample(l.p, l.n, rgb, o); });
                CHECK(a.mismatched == 0);
                CHECK(a.answered > 500);
                const bool black = w == std::vector<float>{0, 0, 0, 0};
                // All weights zero: the layers alone, so black (the complete set holds all the light).
                CHECK(a.worst <= (black ? 0.0 : c.bound));
                if (w == std::vector<float>{1, 1, 1, 1}) { // and the unweighted lookup reads the records
                    const Agreement same = agree(
                        pts, [&](const Lookup& l, float* rgb) { return layered.vol.sample(l.p, l.n, rgb, o); },
                        [&](const Lookup& l, float* rgb) { return plain.vol.sample(l.p, l.n, rgb, o); });
                    CHECK(same.worst <= (c.half ? 1e-3 : 0.0)); // half: the exposure may differ by a power of two
                }
                if (eo.sh2) {
                    float sh_a[9][3], sh_b[9][3];
                    double worst = 0, top = 0;
                    for (const Lookup& l : pts) {
                        const bool x = layered.vol.sample_sh2_coefficients(l.p, l.n, sh_a, ow);
                        const bool y = relit.vol.sample_sh2_coefficients(l.p, l.n, sh_b, o);
                        REQUIRE(x == y);
                        for (int i = 0; i < 9; ++i)
                            for (int ch = 0; ch < 3; ++ch)
                                worst = std::max(worst, double(std::fabs(sh_a[i][ch] - sh_b[i][ch]))),
                                top = std::max(top, double(std::fabs(sh_b[i][ch])));
                    }
                    CHECK(worst <= (black ? 0.0 : c.bound * top));
                }
            }
        }
    }
}

TEST_CASE("layer files: tl2's quantised layers and tz's blended zonal scalars against the exact blend", "[layers][runtime]") {
    const ProbeVolume& v = layered_volume();
    const std::vector<Lookup> pts = lookups(v, 1500, 6);
    ExportOptions exact = options("sh2", false);
    exact.store_layers = false;
    for (const std::vector<float>& w :
         {std::vector<float>{1, 1, 1, 1}, std::vector<float>{0.3f, 0, 1, 1.5f}, std::vector<float>{0, 2, 0, 0}}) {
        const std::vector<double> wd(w.begin(), w.end());
        const ProbeVolume relit_volume = relight_layers(v, wd);
        const Loaded reference(nvdb(relit_volume, exact)); // SH L2 in float: the blend itself
        rt::SampleOptions ow, o;
        ow.layer_weights = w.data();
        ow.layer_weight_count = 4;
        // tl2: the layered file against the exact blend, beside the relit file's own tl2 error.
        ExportOptions tl2 = options("tl2", true), tl2_plain = tl2;
        tl2_plain.store_layers = false;
        const Loaded layered(nvdb(v, tl2)), relit(nvdb(relit_volume, tl2_plain));
        auto ref = [&](const Lookup& l, float* rgb) { return reference.vol.sample(l.p, l.n, rgb, o); };
        const Agreement layered_error = agree(
            pts, [&](const Lookup& l, float* rgb) { return layered.vol.sample(l.p, l.n, rgb, ow); }, ref);
        const Agreement relit_error = agree(
            pts, [&](const Lookup& l, float* rgb) { return relit.vol.sample(l.p, l.n, rgb, o); }, ref);
        // tz: each layer's zonal scalar blended, against the zonal scalar of the blend.
        ExportOptions tz = options("tz", false), tz_plain = tz;
        tz_plain.store_layers = false;
        const Loaded tz_layered(nvdb(v, tz)), tz_relit(nvdb(relit_volume, tz_plain));
        const Agreement tz_error = agree(
            pts, [&](const Lookup& l, float* rgb) { return tz_layered.vol.sample(l.p, l.n, rgb, ow); },
            [&](const Lookup& l, float* rgb) { return tz_relit.vol.sample(l.p, l.n, rgb, o); });
        std::printf("layer files, weights %g,%g,%g,%g: tl2 layered %.2e vs relit %.2e of the scene's scale against the exact blend; tz "
                    "blended zonal scalars %.2e from the blend's\n",
                    w[0], w[1], w[2], w[3], layered_error.worst, relit_error.worst, tz_error.worst);
        CHECK(layered_error.mismatched == 0);
        CHECK(tz_error.mismatched == 0);
        CHECK(layered_error.worst <= 2 * relit_error.worst + 1e-3);
        CHECK(tz_error.worst <= 0.2);
    }
}

TEST_CASE("layer files: a stored subset keeps the other groups' light in the rest, at weight 1", "[layers][runtime]") {
    const ProbeVolume& v = layered_volume();
    const std::vector<Lookup> pts = lookups(v, 1500, 4);
    ExportOptions eo = options("sh2", false);
    eo.layers = {"environment", "lamp"};
    ExportStats es;
    const Loaded sub(nvdb(v, eo, &es));
    REQUIRE(sub.vol.layer_count() == 2);
    CHECK_FALSE(sub.vol.layers_complete());
    CHECK(std::string(sub.vol.layer_name(0)) == "lamp"); // the volume's order
    CHECK(std::string(sub.vol.layer_name(1)) == "environment");
    const float w[2] = {0.0f, 2.5f};
    ExportOptions plain = eo;
    plain.store_layers = false;
    const Loaded relit(nvdb(relight_layers(v, {1.0, 0.0, 1.0, 2.5}), plain));
    rt::SampleOptions o, ow;
    ow.layer_weights = w;
    ow.layer_weight_count = 2;
    const Agreement a = agree(
        pts, [&](const Lookup& l, float* rgb) { return sub.vol.sample(l.p, l.n, rgb, ow); },
        [&](const Lookup& l, float* rgb) { return relit.vol.sample(l.p, l.n, rgb, o); });
    CHECK(a.mismatched == 0);
    CHECK(a.worst <= 2e-5);
    // A name the volume has not, and layers asked of a volume without them, are refused by name.
    eo.layers = {"moon"};
    CHECK_THROWS_WITH(nvdb(v, eo), Catch::Contains("'moon' is not one of the volume's layers (sun, lamp, spot, environment)"));
}

TEST_CASE("layer files: weights that do not fit the file answer false and black, never a guess", "[layers][runtime]") {
    const ProbeVolume& v = layered_volume();
    const Loaded f(nvdb(v, options("tl2", true)));
    const std::vector<Lookup> pts = lookups(v, 200, 5);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    const float three[3] = {1, 1, 1}, with_nan[4] = {1, nan, 1, 1}, with_inf[4] = {1, 1, inf, 1};
    int answered = 0;
    for (const Lookup& l : pts) {
        float rgb[3];
        answered += f.vol.sample(l.p, l.n, rgb);
        for (auto [w, count] : {std::pair{three, 3}, std::pair{with_nan, 4}, std::pair{with_inf, 4}, std::pair{(const float*)nullptr, 4}}) {
            rt::SampleOptions o;
            o.layer_weights = w;
            o.layer_weight_count = count;
            rgb[0] = rgb[1] = rgb[2] = 1;
            CHECK_FALSE(f.vol.sample(l.p, l.n, rgb, o));
            CHECK((rgb[0] == 0 && rgb[1] == 0 && rgb[2] == 0));
        }
    }
    CHECK(answered > 100);
    // A file without layers, and an atlas without them, refuse weights too.
    ExportOptions none = options("tl2", true);
    none.store_layers = false;
    const Loaded plain(nvdb(v, none));
    AtlasStats as;
    const std::string atlas_bytes = export_atlas_bytes(v, none, as);
    rt::AlignedBytes ab(atlas_bytes.data(), atlas_bytes.size());
    rt::Atlas atlas;
    REQUIRE(atlas.load(ab.data(), ab.size()) == rt::AtlasStatus::ok);
    const float one[1] = {1};
    rt::SampleOptions o;
    o.layer_weights = one;
    o.layer_weight_count = 1;
    std::vector<float> ps, ns, rgb(3 * pts.size(), 1.0f);
    for (const Lookup& l : pts) {
        float out[3];
        CHECK_FALSE(plain.vol.sample(l.p, l.n, out, o));
        CHECK_FALSE(atlas.sample(l.p, l.n, out, o));
        CHECK_FALSE(atlas.sample_filtered(l.p, l.n, out, o));
        ps.insert(ps.end(), l.p, l.p + 3), ns.insert(ns.end(), l.n, l.n + 3);
    }
    CHECK(atlas.sample_many(ps.data(), ns.data(), pts.size(), rgb.data(), o) == 0);
    CHECK(atlas.sample_many_filtered(ps.data(), ns.data(), pts.size(), rgb.data(), o) == 0);
    for (float x : rgb)
        CHECK(x == 0.0f);
}

TEST_CASE("layer files: a damaged layer table is refused at load", "[layers][runtime][hostile]") {
    const ProbeVolume& v = layered_volume();
    const std::string good = nvdb(v, options("tl2", true));
    {
        const Loaded ok(good);
        (void)ok;
    }
    // The table sits right after the records, inside level 0's grid; the checksum covers it, so
    // each mutation below also fixes the checksum, to reach the structural checks themselves.
    rt::AlignedBytes probe(good.data(), good.size());
    rt::Volume vol;
    REQUIRE(vol.load(probe.data(), probe.size()) == rt::Status::ok);
    const std::size_t table_at = std::size_t(reinterpret_cast<const unsigned char*>(vol.payload()) - probe.data()) +
                                 sizeof(rt::PayloadHeader) + std::size_t(vol.payload()->probe_count) * vol.payload()->record_stride;
    auto load_reforged = [](std::string b) { // the checksum made to match the altered bytes
        rt::FileHeader h;
        std::memcpy(&h, b.data(), sizeof h);
        h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + h.grid_offset, std::size_t(h.grid_size));
        std::memcpy(&b[0], &h, sizeof h);
        rt::AlignedBytes a(b.data(), b.size());
        rt::Volume w;
        return w.load(a.data(), a.size());
    };
    auto damaged = [&](std::size_t at, const void* bytes, std::size_t n) {
        std::string b = good;
        std::memcpy(&b[at], bytes, n);
        return load_reforged(b);
    };
    const std::uint32_t nine = 9, zero = 0, odd_stride = 6, flag2 = 2;
    CHECK(damaged(table_at, "TPLX", 4) == rt::Status::bad_payload);
    CHECK(damaged(table_at + 4, &nine, 4) == rt::Status::bad_payload);
    CHECK(damaged(table_at + 4, &zero, 4) == rt::Status::bad_payload);
    CHECK(damaged(table_at + 8, &odd_stride, 4) == rt::Status::bad_payload);
    CHECK(damaged(table_at + 12, &flag2, 4) == rt::Status::bad_payload);
    CHECK(damaged(table_at + 16 + 2, " ", 1) == rt::Status::bad_payload);       // a space in "sun"
    CHECK(damaged(table_at + 16 + 64 * 5, "x", 1) == rt::Status::bad_payload);  // a name past the count
    CHECK(damaged(table_at + 16 + 64 * 1, "\0", 1) == rt::Status::bad_payload); // an empty name within it
    // The layers channel on a version-8 payload, and a header promising layers without a table.
    const std::size_t ph_at = std::size_t(reinterpret_cast<const unsigned char*>(vol.payload()) - probe.data());
    const std::uint32_t v8 = 8;
    std::string old = good;
    std::memcpy(&old[8], &v8, 4);
    std::memcpy(&old[ph_at + 4], &v8, 4);
    CHECK(load_reforged(old) == rt::Status::bad_payload);
    const std::uint32_t channels = vol.payload()->channels & ~std::uint32_t(rt::kLayers);
    CHECK(damaged(ph_at + 16, &channels, 4) == rt::Status::bad_payload); // the element count no longer matches
}

TEST_CASE("layer files: export --layers, render --weights and query --sky through the CLI, and their bad input by name", "[layers][cli]") {
    const std::string dir = tprobe_test::temp_dir("layer-cli");
    // Two rooms of a few probes, a lamp in one and a panel light in the other, under a sky: three
    // groups, small enough for the sanitizers.
    const std::string scene = dir + "/rooms.json", court = scene;
    tprobe_test::write_text(scene, R"({
 "materials": {"wall": {"albedo": [0.7, 0.6, 0.5]}},
 "objects": [
  {"type": "box", "name": "floor", "min": [0, -0.1, 0], "max": [4, 0, 4], "material": "wall"},
  {"type": "box", "name": "wall", "min": [1.9, 0, 0], "max": [2.1, 2, 4], "material": "wall"}
 ],
 "lights": [
  {"type": "point", "position": [1, 1.5, 2], "intensity": [20, 18, 15], "group": "morning"},
  {"type": "point", "position": [3, 1.5, 2], "intensity": [10, 12, 20], "group": "evening"}
 ],
 "environment": {"type": "constant", "radiance": [0.5, 0.6, 0.8]},
 "cameras": {"south": {"from": [2, 2.5, 7], "at": [2, 0.5, 2], "fov_deg": 60}},
 "probes": {"spacing": 1.0, "band": 1.0, "refine": 0, "levels": 1},
 "bake": {"rays": 8, "bounces": 2, "seed": 1}
})");
    REQUIRE(tprobe_test::run_cli("bake " + scene + " --rays 8 --layers -o " + dir + "/day.vdb --quiet").status == 0);
    REQUIRE(tprobe_test::run_cli("bake " + scene + " --rays 8 -o " + dir + "/plain.vdb --quiet").status == 0);
    // All layers by default, a subset, none: the summary gives what was stored.
    auto r = tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/all.nvdb");
    REQUIRE(r.status == 0);
    CHECK_THAT(r.output, Catch::Contains("layers     3 stored"));
    r = tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/evening.nvdb --layers evening");
    REQUIRE(r.status == 0);
    CHECK_THAT(r.output, Catch::Contains("layers     1 stored"));
    r = tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/none.nvdb --layers none");
    REQUIRE(r.status == 0);
    CHECK_THAT(r.output, !Catch::Contains("stored"));
    // The runtime's blend matches the host's: render through the layers against the export relit
    // with the same weights (no layers), pixel for pixel within half precision.
    REQUIRE(tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/relit.nvdb --layers none --weights morning=0.2,evening=1.7")
                .status == 0);
    const std::string view = " --camera south --width 48 --height 32 --quiet";
    REQUIRE(tprobe_test::run_cli("render " + scene + " --volume " + dir + "/all.nvdb --weights morning=0.2,evening=1.7 -o " + dir +
                                 "/a.exr" + view)
                .status == 0);
    REQUIRE(tprobe_test::run_cli("render " + scene + " --volume " + dir + "/relit.nvdb -o " + dir + "/b.exr" + view).status == 0);
    const Image a = load_image(dir + "/a.exr"), b = load_image(dir + "/b.exr");
    REQUIRE(a.width == b.width);
    double worst = 0, top = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x)
            for (int c = 0; c < 3; ++c)
                worst = std::max(worst, double(std::fabs(a.at(x, y)[c] - b.at(x, y)[c]))), top = std::max(top, double(b.at(x, y)[c]));
    CHECK(top > 0);
    CHECK(worst <= 0.01 * top);
    // Bad input, by name.
    r = tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/x.nvdb --layers moon");
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("'moon' is not one of the volume's layers (morning, evening, environment)"));
    CHECK_FALSE(std::filesystem::exists(dir + "/x.nvdb"));
    r = tprobe_test::run_cli("export " + dir + "/plain.vdb -o " + dir + "/x.nvdb --layers evening");
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("has no light-group layers"));
    r = tprobe_test::run_cli("export " + dir + "/day.vdb -o " + dir + "/x.nvdb --layers evening,,morning");
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("without empty names"));
    REQUIRE(tprobe_test::run_cli("export " + dir + "/plain.vdb -o " + dir + "/plain.nvdb --quiet").status == 0);
    r = tprobe_test::run_cli("render " + scene + " --volume " + dir + "/plain.nvdb --weights evening=0 -o " + dir + "/c.exr" + view);
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("stores no light-group layers"));
    r = tprobe_test::run_cli("render " + scene + " --volume " + dir + "/all.nvdb --weights noon=1 -o " + dir + "/c.exr" + view);
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("noon=1"));
    CHECK_FALSE(std::filesystem::exists(dir + "/c.exr"));
    // --sky needs the sky visibility; with it, the query answers, and a missing map is named.
    r = tprobe_test::run_cli("query " + dir + "/day.vdb --at 0,1,0 --sky " + dir + "/none.hdr");
    CHECK(r.status != 0);
    REQUIRE(tprobe_test::run_cli("bake " + court + " --rays 8 --sky-visibility -o " + dir + "/sky.vdb --quiet").status == 0);
    r = tprobe_test::run_cli("info " + dir + "/sky.vdb");
    CHECK_THAT(r.output, Catch::Contains("sky visibility: the environment layer's sky, 512 cells"));
    r = tprobe_test::run_cli("query " + dir + "/sky.vdb --at 0,1,0 --sky " + dir + "/none.hdr");
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("none.hdr"));
    Image tiny;
    tiny.width = 8, tiny.height = 4;
    tiny.pixels.assign(32, Vec3f{1, 2, 3});
    save_image(tiny, dir + "/tiny.exr");
    r = tprobe_test::run_cli("query " + dir + "/day.vdb --at 0,1,0 --sky " + dir + "/tiny.exr");
    CHECK(r.status != 0);
    CHECK_THAT(r.output, Catch::Contains("no sky visibility"));
    r = tprobe_test::run_cli("query " + dir + "/sky.vdb --at 0,1,0 --sky " + dir + "/tiny.exr");
    CHECK(r.status == 0);
}
