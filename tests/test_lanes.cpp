// The integrators' structure-of-arrays kernels (Integrator::sample_emitters and
// sample_probe_emitters, EnvironmentLight::sample_many, run in SIMD lanes) against the one-sample functions they batch: the same
// bits for every point and draw, the failing cases (a point on an emitter's plane or at its vertex,
// an emitter facing away) included.
#include "trace/environment.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"
#include <tprobe/core/sampling.hpp>
#include <tprobe/image.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cstring>
#include <string>

using namespace tprobe;

namespace {

template <typename T> bool same_bits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

// A floor and `split` x `split` quads of lamp at height 2.5 (two triangles each), one-sided, plus a
// two-sided lamp standing upright; `split` 5 gives 52 emissive triangles (the tables' searched
// case beyond 32 entries), 1 gives 4.
Scene lamp_scene(int split) {
    std::string lamp;
    for (int i = 0; i < split; ++i)
        for (int j = 0; j < split; ++j) {
            const double w = 1.0 / split;
            lamp += R"({"type": "quad", "corner": [)" + std::to_string(-0.5 + i * w) + ", 2.5, " + std::to_string(-0.5 + j * w) +
                    R"(], "u": [)" + std::to_string(w) + R"(, 0, 0], "v": [0, 0, )" + std::to_string(w) + R"(], "material": "lamp"},)";
        }
    const std::string json = std::string(R"({"materials": {"m": {"albedo": 0.5}, "lamp": {"albedo": 0, "emission": [4, 3, 2]},
            "panel": {"albedo": 0, "emission": [1, 2, 3], "two_sided": true, "group": "panel"}},
            "objects": [{"type": "quad", "corner": [-3, 0, 3], "u": [6, 0, 0], "v": [0, 0, -6], "material": "m"},)") +
                             lamp + R"({"type": "quad", "corner": [1.5, 0.5, -0.5], "u": [0, 0, 1], "v": [0, 1, 0], "material": "panel"}],
            "probes": {"bounds": {"min": [-2, 0.25, -2], "max": [2, 1.25, 2]}, "spacing": 0.5, "levels": 1}})";
    return parse_scene(json, "lanes.json", "./");
}

// Points about the lamps, some on the emitters' planes (y = 2.5, x = 1.5) and at a lamp corner,
// where sample_emitter fails.
std::vector<Vec3f> test_points(std::size_t n) {
    std::vector<Vec3f> p;
    Rng rng(11, 3);
    for (std::size_t k = 0; k < n; ++k) {
        Vec3f q{4 * rng.next_float() - 2, 3 * rng.next_float(), 4 * rng.next_float() - 2};
        if (k % 7 == 3) q.y = 2.5f;
        if (k % 11 == 5) q.x = 1.5f;
        p.push_back(q);
    }
    p.push_back({-0.5f, 2.5f, -0.5f});
    return p;
}

} // namespace

TEST_CASE("lanes: emitter samples taken together have sample_emitter's bits", "[lanes][emitters]") {
    for (const int split : {1, 5}) {
        const Scene s = lamp_scene(split);
        const Tracer tracer(s);
        const Integrator integ(s, tracer, 1);
        REQUIRE(integ.has_emitters());
        const std::vector<Vec3f> points = test_points(4001);
        EmitterSampleBatch b;
        b.resize(points.size());
        Rng draws(5, 9);
        std::vector<Rng> streams;
        for (std::size_t k = 0; k < points.size(); ++k) {
            streams.push_back(draws);
            b.px[k] = points[k].x, b.py[k] = points[k].y, b.pz[k] = points[k].z;
            b.u[k] = draws.next_float(), b.u1[k] = draws.next_float(), b.u2[k] = draws.next_float();
        }
        integ.sample_emitters(b);
        std::size_t ok = 0, failed = 0;
        for (std::size_t k = 0; k < points.size(); ++k) {
            INFO("split " << split << ", point " << k);
            Vec3f wi, Le;
            float dist = 0, pdf = 0;
            std::uint8_t group = 0;
            const bool one = integ.sample_emitter(points[k], streams[k], wi, dist, Le, pdf, &group);
            REQUIRE(one == (b.ok[k] != 0));
            if (!one) {
                ++failed;
                continue;
            }
            ++ok;
            REQUIRE(same_bits(wi, Vec3f{b.wx[k], b.wy[k], b.wz[k]}));
            REQUIRE(same_bits(dist, b.dist[k]));
            REQUIRE(same_bits(pdf, b.pdf[k]));
            REQUIRE(same_bits(Le, Vec3f{b.Lx[k], b.Ly[k], b.Lz[k]}));
            REQUIRE(group == b.group[k]);
        }
        CHECK(ok > 1000);
        CHECK(failed > 100); // the points on the lamps' planes, behind the one-sided lamps
    }
}

TEST_CASE("lanes: probe-level emitter samples taken together have sample_probe_emitter's bits", "[lanes][emitters]") {
    const Scene s = lamp_scene(1);
    const Tracer tracer(s);
    const Integrator integ(s, tracer, 1);
    // Tables from probes about the room; draws from a random lattice, with the unit square's edges
    // (u1 and u2 at 0 and 1: Arvo's map at its vertices and arcs).
    std::vector<ProbeEmitters> tables(6);
    const Vec3f probes[6] = {{0, 1, 0}, {1.4f, 0.6f, 0}, {-1.5f, 2.4f, 1.5f}, {0.2f, 2.49f, 0.1f}, {1.6f, 1, 0}, {0, 0.01f, 0}};
    for (int t = 0; t < 6; ++t) {
        integ.probe_emitters(probes[t], tables[t]);
        REQUIRE(tables[t].active);
    }
    ProbeEmitterBatch b;
    Rng rng(3, 1);
    for (std::size_t k = 0; k < 6000; ++k) {
        EmitterDraw d{&tables[k % 6], rng.next_double(), rng.next_double()};
        if (k % 13 == 0) d.u = 0;
        if (k % 17 == 0) d.v = 0;
        if (k % 19 == 0) d.v = 1;
        if (k % 23 == 0) d.u = 1;
        b.draws.push_back(d);
    }
    integ.sample_probe_emitters(b);
    std::size_t ok = 0, fast = 0;
    for (std::size_t k = 0; k < b.draws.size(); ++k) {
        INFO("draw " << k << " (" << b.draws[k].u << ", " << b.draws[k].v << ")");
        // The lanes' direction, before its rounding to float, is Arvo's map's to the bit.
        REQUIRE(b.entries[k] != nullptr);
        if (b.fast[k] != 0) {
            ++fast;
            REQUIRE(same_bits(b.entries[k]->arvo(b.u1[k], b.u2[k]), Vec3d{b.dx[k], b.dy[k], b.dz[k]}));
        }
        Vec3f wi, Le;
        float dist = 0, pdf = 0;
        std::uint8_t group = 0;
        const bool one = integ.sample_probe_emitter(b.draws[k], wi, dist, Le, pdf, &group);
        REQUIRE(one == (b.ok[k] != 0));
        if (!one) continue;
        ++ok;
        REQUIRE(same_bits(wi, b.wi[k]));
        REQUIRE(same_bits(dist, b.dist[k]));
        REQUIRE(same_bits(pdf, b.pdf[k]));
        REQUIRE(same_bits(Le, b.Le[k]));
        REQUIRE(group == b.group[k]);
    }
    CHECK(ok > 5000);
    CHECK(fast == b.draws.size()); // no draw here leaves the fast path
}

TEST_CASE("lanes: environment samples taken together have sample()'s bits", "[lanes][environment]") {
    // A map with a bright spot, black texels (density 0) and a rotation; then the kinds sampled one
    // by one (a narrow map, whose pixels are wider than the quarter range, and a sky).
    auto map_env = [](int w, int h) {
        Environment env;
        env.kind = Environment::Kind::map;
        auto img = std::make_shared<Image>();
        img->width = w, img->height = h;
        Rng rng(2, 2);
        for (int k = 0; k < w * h; ++k)
            img->pixels.push_back(k % 9 == 0 ? Vec3f{} : Vec3f{rng.next_float(), rng.next_float(), 4 * rng.next_float()});
        img->pixels[std::size_t(w * h / 3)] = {500, 400, 300};
        env.map = img;
        env.scale = 1.5f;
        env.rotation = 0.7f;
        return env;
    };
    Environment sky;
    sky.kind = Environment::Kind::sky;
    for (const Environment& e : {map_env(64, 32), map_env(6, 3), sky}) {
        const EnvironmentLight light(e);
        std::vector<EnvironmentLight::Pick> picks(3000);
        Rng rng(4, 8);
        for (EnvironmentLight::Pick& p : picks) {
            light.pick(rng.next_float(), rng.next_float(), rng.next_float(), rng.next_float(), p);
            light.resolve(p);
        }
        EnvironmentLight::SampleBatch b;
        for (const EnvironmentLight::Pick& p : picks)
            b.picks.push_back(&p);
        light.sample_many(b);
        for (std::size_t k = 0; k < picks.size(); ++k) {
            INFO("pick " << k);
            float pdf = 0;
            Vec3f Le;
            const Vec3f d = light.sample(picks[k], pdf, Le);
            REQUIRE(same_bits(d, Vec3f{b.wx[k], b.wy[k], b.wz[k]}));
            REQUIRE(same_bits(pdf, b.pdf[k]));
            REQUIRE(same_bits(Le, Vec3f{b.Lx[k], b.Ly[k], b.Lz[k]}));
        }
    }
}
