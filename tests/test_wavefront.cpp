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

} // namespace

TEST_CASE("wavefront and scalar integrators bake the same bits: every light type and a map", "[bake][wavefront]") {
    const Scene s = tprobe_test::every_light_scene();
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

TEST_CASE("wavefront and scalar integrators bake the same bits with glossy materials", "[bake][wavefront][specular]") {
    Scene s = tprobe_test::every_light_scene();
    // Every material glossy: metals and dielectrics, rough and nearly mirror-like.
    for (std::size_t k = 0; k < s.materials.size(); ++k) {
        Material& m = s.materials[k];
        m.specular = true;
        m.roughness = k % 3 == 0 ? 0.08f : k % 3 == 1 ? 0.4f : 0.9f;
        m.metallic = k % 2 == 0 ? 1.0f : 0.0f;
    }
    check_scene(s, 24, 8);
    check_scene(s, 64, 3, 0.05, 0.5);
}
