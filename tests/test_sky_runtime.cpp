// The sky visibility in the .nvdb (runtime.hpp's SkyTable) and runtime_sky.hpp's relighting under
// another sky: its projection of a map is tprobe's sky_cells, its relit file answers as the export
// of tprobe's own relight_sky, the sky it was lit with gives the file back, and bad input is
// refused by name.
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/export.hpp>
#include <tprobe/image.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_sky.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

// The courtyard (sun and procedural sky as two groups) at 2 m, with its sky visibility.
const ProbeVolume& sky_volume() {
    static const ProbeVolume v = [] {
        Scene s = load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
        s.probes.refine = 0;
        BakeOptions o;
        o.rays = 32;
        o.spacing = 2.0;
        o.layers = true;
        o.sky_visibility = true;
        return tprobe_test::bake_resolved(s, o);
    }();
    return v;
}

// Another sky: a warm horizon, a cool zenith and a bright patch low in the west, as a 96 x 48 map.
std::shared_ptr<Image> other_sky() {
    auto img = std::make_shared<Image>();
    img->width = 96, img->height = 48;
    img->pixels.resize(std::size_t(img->width) * std::size_t(img->height));
    for (int y = 0; y < img->height; ++y)
        for (int x = 0; x < img->width; ++x) {
            const float v = (float(y) + 0.5f) / float(img->height), u = (float(x) + 0.5f) / float(img->width);
            Vec3f L = v < 0.5f ? Vec3f{2.0f + 10.0f * v, 3.0f + 6.0f * v, 9.0f - 8.0f * v} : Vec3f{1.2f, 1.0f, 0.8f};
            if (std::fabs(u - 0.2f) < 0.04f && v > 0.38f && v < 0.46f) L = L + Vec3f{400.0f, 260.0f, 120.0f};
            img->at(x, y) = L;
        }
    return img;
}

struct Loaded {
    rt::AlignedBytes bytes;
    rt::Volume vol;
    explicit Loaded(const void* b, std::size_t n) : bytes(b, n) {
        const rt::Status s = vol.load(bytes.data(), bytes.size());
        INFO(rt::status_text(s));
        REQUIRE(s == rt::Status::ok);
    }
};

// The worst |a - b| over random lookups in the probes' box, relative to b's largest channel.
double worst_difference(const rt::Volume& a, const rt::Volume& b, const rt::SampleOptions& o, int count, unsigned seed,
                        double* scale_out = nullptr) {
    const ProbeVolume& v = sky_volume();
    Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
    for (const ProbeRecord& p : v.probes)
        if (p.valid) lo = min(lo, v.lookup_position(p)), hi = max(hi, v.lookup_position(p));
    std::mt19937 g(seed);
    std::uniform_real_distribution<float> u(0, 1), un(-1, 1);
    std::vector<float> ra, rb;
    int answered = 0;
    for (int i = 0; i < count; ++i) {
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float p[3] = {lo.x + (hi.x - lo.x) * u(g), lo.y + (hi.y - lo.y) * u(g), lo.z + (hi.z - lo.z) * u(g)}, nn[3] = {n.x, n.y, n.z};
        float x[3], y[3];
        const bool ok_a = a.sample(p, nn, x, o), ok_b = b.sample(p, nn, y, o);
        REQUIRE(ok_a == ok_b);
        answered += ok_a;
        ra.insert(ra.end(), x, x + 3), rb.insert(rb.end(), y, y + 3);
    }
    CHECK(answered > count / 2);
    double scale = 0, worst = 0;
    for (float y : rb)
        scale = std::max(scale, double(y));
    for (std::size_t k = 0; k < ra.size(); ++k)
        worst = std::max(worst, std::fabs(double(ra[k]) - double(rb[k])) / scale);
    if (scale_out) *scale_out = scale;
    return worst;
}

std::string export_bytes(const ProbeVolume& v, const ExportOptions& eo, ExportStats* stats = nullptr) {
    ExportStats es;
    std::string b = export_nanovdb_bytes(v, eo, es);
    if (stats) *stats = es;
    return b;
}

} // namespace

TEST_CASE("sky runtime: the .nvdb keeps the sky visibility and the baked sky, and a map's projection is tprobe's sky_cells",
          "[sky][runtime]") {
    const ProbeVolume& v = sky_volume();
    REQUIRE(!v.sky_group.empty());
    ExportStats es;
    const std::string b = export_bytes(v, ExportOptions{}, &es);
    const Loaded f(b.data(), b.size());
    REQUIRE(f.vol.has_sky());
    CHECK(std::string(f.vol.layer_name(f.vol.sky_layer())) == v.sky_group);
    CHECK(es.sky_bytes == sizeof(rt::SkyTable) + es.probes * rt::kSkyBitsBytes);
    // The cells and each record's open cells, as the volume holds them.
    for (int c = 0; c < rt::kSkyCellCount; c += 7) {
        float cell[9][3];
        f.vol.sky_cell(c, cell);
        for (int k = 0; k < 9; ++k)
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(cell[k][ch] == v.sky_cells[std::size_t(c)].c[k][ch]);
    }
    std::uint32_t index = 0;
    std::size_t open = 0;
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid || p.samples == 0) continue;
        const SkyVisibility* s = v.sky_of(p);
        REQUIRE(s != nullptr);
        for (int c = 0; c < rt::kSkyCellCount; ++c) {
            REQUIRE(f.vol.sky_open(index, c) == s->open(c));
            open += s->open(c);
        }
        ++index;
    }
    CHECK(index == f.vol.probe_count());
    CHECK(open > index * 50); // an open courtyard
    // Without the environment's layer, or asked not to, the file holds no sky.
    ExportOptions no_sky;
    no_sky.store_sky = false;
    ExportOptions sun_only;
    sun_only.layers = {v.layer_names[0] == v.sky_group ? v.layer_names[1] : v.layer_names[0]};
    for (const ExportOptions& eo : {no_sky, sun_only}) {
        ExportStats ns;
        const std::string nb = export_bytes(v, eo, &ns);
        const Loaded plain(nb.data(), nb.size());
        CHECK_FALSE(plain.vol.has_sky());
        CHECK(plain.vol.sky_layer() == -1);
        CHECK(ns.sky_bytes == 0);
    }
    // The runtime's projection of a map and tprobe's sky_cells of the same environment.
    Environment env;
    env.kind = Environment::Kind::map;
    env.map = other_sky();
    env.scale = 1.5f;
    env.rotation = 0.7f;
    const SkyCells host = sky_cells(env);
    auto rt_sky = std::make_unique<rt::SkyProjection>();
    static_assert(sizeof(Vec3f) == 3 * sizeof(float), "Image pixels as RGB triples");
    REQUIRE(rt::sky_projection_from_equirect(&env.map->pixels[0].x, env.map->width, env.map->height, env.scale, env.rotation, *rt_sky));
    double worst = 0, top = 0;
    for (int c = 0; c < rt::kSkyCellCount; ++c)
        for (int k = 0; k < 9; ++k)
            for (int ch = 0; ch < 3; ++ch) {
                worst = std::max(worst, std::fabs(double(rt_sky->cells[c][k][ch]) - double(host[std::size_t(c)].c[k][ch])));
                top = std::max(top, std::fabs(double(host[std::size_t(c)].c[k][ch])));
            }
    INFO("worst " << worst << " of " << top);
    CHECK(worst <= 1e-6 * top);
    // Bad maps give no projection.
    const float nan_pixel[3] = {1, std::numeric_limits<float>::quiet_NaN(), 1};
    CHECK_FALSE(rt::sky_projection_from_equirect(nan_pixel, 1, 1, 1.0f, 0.0f, *rt_sky));
    CHECK(rt_sky->cells[0][0][0] == 0.0f);
    CHECK_FALSE(rt::sky_projection_from_equirect(nullptr, 4, 2, 1.0f, 0.0f, *rt_sky));
    CHECK_FALSE(rt::sky_projection_from_equirect(nan_pixel, 0, 1, 1.0f, 0.0f, *rt_sky));
}

TEST_CASE("sky runtime: relight_sky on the file answers as the export of tprobe's relight_sky, and the baked sky gives the file back",
          "[sky][runtime]") {
    const ProbeVolume& v = sky_volume();
    Environment env;
    env.kind = Environment::Kind::map;
    env.map = other_sky();
    env.rotation = 0.7f;
    const SkyCells host_cells = sky_cells(env);
    auto sky = std::make_unique<rt::SkyProjection>(), baked = std::make_unique<rt::SkyProjection>();
    for (int c = 0; c < rt::kSkyCellCount; ++c)
        for (int k = 0; k < 9; ++k)
            for (int ch = 0; ch < 3; ++ch)
                sky->cells[c][k][ch] = host_cells[std::size_t(c)].c[k][ch], baked->cells[c][k][ch] = v.sky_cells[std::size_t(c)].c[k][ch];
    const ProbeVolume host_relit = relight_sky(v, host_cells);
    struct Case {
        const char* what;
        ExportOptions eo;
        double bound; // against the host's relit export, of the scene's scale (the file's own decode)
    };
    ExportOptions tl2_half, all_float, tz_half;
    all_float.half = false, all_float.sh1 = all_float.zonal = all_float.sh2 = true;
    tz_half.tl2 = false, tz_half.zonal = true;
    // Measured: tl2 half 2.7e-3 (its bytes hold the layer's SH L2 quantised, and relighting starts
    // from them), float with every channel 2.7e-7, tz 6.9e-2: without SH L2 the zonal scalar scales
    // with the luma, where tprobe recomputes it from the relit SH L2. The T-vector's decodes: 5.5e-4
    // in half.
    for (const Case& c : {Case{"tl2 half", tl2_half, 1e-2}, Case{"all float", all_float, 1e-5}, Case{"tz half", tz_half, 0.1}}) {
        INFO(c.what);
        const std::string file = export_bytes(v, c.eo), expected = export_bytes(host_relit, c.eo);
        std::vector<unsigned char> relit;
        rt::SkyRelightStats st;
        REQUIRE(rt::relight_sky(file.data(), file.size(), *sky, relit, st) == rt::SkyRelight::ok);
        const Loaded original(file.data(), file.size()), runtime(relit.data(), relit.size()), host(expected.data(), expected.size());
        CHECK(st.probes == original.vol.probe_count());
        CHECK(st.saturated == 0);
        REQUIRE(runtime.vol.has_sky());
        float cell[9][3];
        runtime.vol.sky_cell(100, cell); // the new sky, for relighting again
        CHECK(cell[0][1] == sky->cells[100][0][1]);
        for (int decode : {-1, int(Decode::geomerics), int(Decode::hallucinated)}) {
            rt::SampleOptions o;
            o.decode = decode;
            double scale = 0;
            const double against_host = worst_difference(runtime.vol, host.vol, o, 1500, 7, &scale);
            const double moved = worst_difference(original.vol, host.vol, o, 1500, 7);
            std::printf("sky runtime: %s, decode %d: relight_sky on the file against tprobe's relit export %.2e of the scale (the "
                        "sky's change: %.2e)\n",
                        c.what, decode, against_host, moved);
            const bool own = decode == -1; // the file's decode: tz's zonal scalar, else the T-vector's decodes
            CHECK(against_host <= (own ? c.bound : c.eo.half ? 2e-3 : 1e-5));
            CHECK(moved > (own && c.bound > 0.05 ? 4 : 10) * against_host); // the sky's change is far larger
        }
        // The baked sky relights the file to itself, but for requantisation.
        std::vector<unsigned char> same;
        REQUIRE(rt::relight_sky(file.data(), file.size(), *baked, same, st) == rt::SkyRelight::ok);
        const Loaded back(same.data(), same.size());
        CHECK(worst_difference(back.vol, original.vol, rt::SampleOptions{}, 800, 9) <= (c.eo.half ? 3e-3 : 1e-5));
        // And relighting the relit file back to the baked sky nearly undoes it (the SH exactly; the
        // T-vector's direction scales by the luma's ratio, which for a change of colour the way
        // back does not invert: 9.4e-3 in float).
        std::vector<unsigned char> undone;
        REQUIRE(rt::relight_sky(relit.data(), relit.size(), *baked, undone, st) == rt::SkyRelight::ok);
        const Loaded round(undone.data(), undone.size());
        CHECK(worst_difference(round.vol, original.vol, rt::SampleOptions{}, 800, 9) <= 2e-2);
    }
}

TEST_CASE("sky runtime: a file without sky, a sky that is not finite, bytes that do not load and damaged sky tables are refused",
          "[sky][runtime][hostile]") {
    const ProbeVolume& v = sky_volume();
    auto sky = std::make_unique<rt::SkyProjection>();
    std::memset(sky.get(), 0, sizeof *sky);
    std::vector<unsigned char> out(3, 1);
    rt::SkyRelightStats st;
    ExportOptions no_sky;
    no_sky.store_sky = false;
    const std::string plain = export_bytes(v, no_sky), good = export_bytes(v, ExportOptions{});
    CHECK(rt::relight_sky(plain.data(), plain.size(), *sky, out, st) == rt::SkyRelight::no_sky);
    CHECK(out.empty());
    CHECK(rt::relight_sky(good.data(), good.size() - 1, *sky, out, st) == rt::SkyRelight::bad_file);
    CHECK(rt::relight_sky(nullptr, 0, *sky, out, st) == rt::SkyRelight::bad_file);
    sky->cells[3][4][1] = std::numeric_limits<float>::infinity();
    CHECK(rt::relight_sky(good.data(), good.size(), *sky, out, st) == rt::SkyRelight::bad_sky);
    for (int s = 0; s < rt::kSkyRelightCount; ++s)
        CHECK(std::string(rt::sky_relight_text(rt::SkyRelight(s))) != "unknown");
    // The table's fields, forged with the checksum fixed: the load refuses each.
    const Loaded f(good.data(), good.size());
    const std::size_t table = std::size_t(f.vol.sky_table_bytes() - static_cast<const unsigned char*>(f.bytes.data()));
    auto forge = [&](std::size_t at, const void* value, std::size_t n) {
        std::string b = good;
        std::memcpy(&b[table + at], value, n);
        rt::FileHeader h;
        std::memcpy(&h, b.data(), sizeof h);
        h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + h.grid_offset, std::size_t(h.grid_size));
        std::memcpy(&b[0], &h, sizeof h);
        rt::AlignedBytes a(b.data(), b.size());
        rt::Volume vol;
        return vol.load(a.data(), a.size());
    };
    const std::uint32_t nine = 9, big = 513, one = 1;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    CHECK(forge(0, "TPSX", 4) == rt::Status::bad_payload);
    CHECK(forge(4, &nine, 4) == rt::Status::bad_payload); // a layer the file does not have
    CHECK(forge(8, &big, 4) == rt::Status::bad_payload);
    CHECK(forge(12, &one, 4) == rt::Status::bad_payload);
    CHECK(forge(offsetof(rt::SkyTable, cells) + 4 * 1000, &nan, 4) == rt::Status::bad_payload);
    const std::uint32_t zero = 0;
    CHECK(forge(4, &zero, 4) == rt::Status::ok); // another layer index that exists: still a valid file
}
