// The wavefront integrator (trace/wavefront.hpp) against the one-path-at-a-time estimator it
// replaces: the same bits for every probe, on every kind of light and environment, in the fixed and
// the adaptive modes, guided or not.
#include "bake_helpers.hpp"
#include <tprobe/bake.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cstring>
#include <memory>

using namespace tprobe;

namespace {

ProbeVolume bake_with(const Scene& s, BakeIntegrator integrator, std::uint32_t rays, std::uint32_t bounces, double target_error,
                      double guiding, std::uint64_t* rays_traced) {
    BakeOptions o;
    o.guiding = guiding;
    o.rays = rays;
    o.bounces = bounces;
    o.target_error = target_error;
    o.integrator = integrator;
    BakeStats st;
    ProbeVolume v = tprobe_test::bake_resolved(s, o, &st);
    *rays_traced = st.rays_traced;
    return v;
}

template <typename T> bool same_bits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

// Every estimated field of every probe, bit for bit; returns how many valid probes were compared.
std::size_t require_identical(const ProbeVolume& a, const ProbeVolume& b) {
    REQUIRE(a.probes.size() == b.probes.size());
    std::size_t valid = 0;
    for (std::size_t n = 0; n < a.probes.size(); ++n) {
        const ProbeRecord &p = a.probes[n], &q = b.probes[n];
        INFO("probe " << n << " at " << p.i << " " << p.j << " " << p.k << " level " << int(p.level));
        REQUIRE(p.valid == q.valid);
        REQUIRE(same_bits(p.t, q.t));
        REQUIRE(same_bits(p.sh, q.sh));
        REQUIRE(same_bits(p.zh3_zonal, q.zh3_zonal));
        REQUIRE(same_bits(p.delta, q.delta)); // the exact part, split off per batch
        REQUIRE(same_bits(p.delta_emitters, q.delta_emitters));
        REQUIRE(same_bits(p.var_luma, q.var_luma));
        REQUIRE(same_bits(p.var_t_only, q.var_t_only));
        REQUIRE(same_bits(p.var_v, q.var_v));
        REQUIRE(p.samples == q.samples);
        REQUIRE(p.rejected == q.rejected);
        REQUIRE(p.emitters_sampled == q.emitters_sampled);
        REQUIRE(p.visibility == q.visibility);
        valid += p.valid;
    }
    return valid;
}

void check_scene(const Scene& s, std::uint32_t rays, std::uint32_t bounces = ~0u, double target_error = 0, double guiding = 0) {
    std::uint64_t rays_a = 0, rays_b = 0;
    const ProbeVolume a = bake_with(s, BakeIntegrator::scalar, rays, bounces, target_error, guiding, &rays_a);
    const ProbeVolume b = bake_with(s, BakeIntegrator::wavefront, rays, bounces, target_error, guiding, &rays_b);
    CHECK(require_identical(a, b) > 20);
    CHECK(rays_a == rays_b); // the same queries, only batched
}

// A box room with every light type the integrator handles: an emissive quad (one-sided), a sun
// disc, a point light, a spot light with a soft edge, and an environment map through the open side.
Scene every_light_scene() {
    Scene s = parse_scene(R"({"materials": {"wall": {"albedo": [0.7, 0.6, 0.5]}, "red": {"albedo": [0.8, 0.1, 0.1], "two_sided": true},
            "lamp": {"albedo": 0.2, "emission": [6, 5, 4]}},
        "objects": [{"type": "quad", "corner": [-2, 0, 2], "u": [4, 0, 0], "v": [0, 0, -4], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, -2], "u": [4, 0, 0], "v": [0, 3, 0], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, 2], "u": [0, 0, -4], "v": [0, 3, 0], "material": "red"},
                    {"type": "quad", "corner": [-0.5, 2.9, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"},
                    {"type": "box", "min": [0.2, 0, 0.2], "max": [0.9, 0.8, 0.9], "material": "wall"}],
        "lights": [{"type": "directional", "direction": [-0.4, -1, -0.3], "irradiance": [3, 3, 2.5], "angular_radius_deg": 0.27},
                   {"type": "point", "position": [-1, 1.5, 1], "intensity": [4, 4, 4]},
                   {"type": "spot", "position": [1, 2.5, -1], "direction": [0, -1, 0.2], "intensity": [9, 8, 7], "outer_angle_deg": 40, "inner_angle_deg": 25}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"spacing": 0.5}})",
                          "every-light.json", "./");
    s.env.kind = Environment::Kind::map;
    s.env.map = std::make_shared<Image>();
    s.env.map->width = 64;
    s.env.map->height = 32;
    Rng pix(11);
    for (int i = 0; i < 64 * 32; ++i) {
        const float bright = i % 97 == 0 ? 40.0f : 1.0f; // a few hot pixels, so sampling matters
        s.env.map->pixels.push_back(Vec3f{bright * pix.next_float(), bright * pix.next_float(), bright * pix.next_float()});
    }
    return s;
}

} // namespace

TEST_CASE("wavefront and scalar integrators bake the same bits: every light type and a map", "[bake][wavefront]") {
    const Scene s = every_light_scene();
    SECTION("fixed budget, deep paths (Russian roulette)") {
        check_scene(s, 24, 8);
    }
    SECTION("one bounce") {
        check_scene(s, 16, 1);
    }
    SECTION("no bounce: direct light and the first vertex only") {
        check_scene(s, 16, 0);
    }
    SECTION("adaptive batches") {
        check_scene(s, 64, 3, 0.05);
    }
    SECTION("guided, fixed budget") {
        check_scene(s, 64, 3, 0, 0.5);
    }
    SECTION("guided, adaptive batches") {
        check_scene(s, 64, 3, 0.05, 0.5);
    }
}

TEST_CASE("wavefront and scalar integrators bake the same bits on the shipped scenes", "[bake][wavefront]") {
    for (const char* rel : {"scenes/cornell-box/cornell-box.json", "scenes/two-rooms/two-rooms.json",
                            "scenes/sky-courtyard/sky-courtyard.json", "scenes/sky-courtyard/courtyard-spheres.json"}) {
        INFO(rel);
        const Scene s = load_scene(tprobe_test::source_path(rel));
        check_scene(s, 8);
    }
}
