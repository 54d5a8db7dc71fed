// Light groups (scene.hpp): every emitter's group from the scene file, and each path's radiance
// split by the group of the emitter that gave it, in the one-path integrator and the wavefront
// alike, summing to the path's radiance.
#include "bake_helpers.hpp"
#include "trace/integrator.hpp"
#include "trace/wavefront.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

// A room lit by every kind of emitter, in four groups: a sun (its default group), a point light
// and an emissive quad sharing "lamp", a spot of its own, and an environment map (its default).
Scene grouped_scene() {
    Scene s = parse_scene(R"({"materials": {"wall": {"albedo": [0.7, 0.6, 0.5]}, "red": {"albedo": [0.8, 0.1, 0.1], "two_sided": true},
            "lamp": {"albedo": 0.2, "emission": [6, 5, 4], "group": "lamp"}},
        "objects": [{"type": "quad", "corner": [-2, 0, 2], "u": [4, 0, 0], "v": [0, 0, -4], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, -2], "u": [4, 0, 0], "v": [0, 3, 0], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, 2], "u": [0, 0, -4], "v": [0, 3, 0], "material": "red"},
                    {"type": "quad", "corner": [-0.5, 2.9, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"},
                    {"type": "box", "min": [0.2, 0, 0.2], "max": [0.9, 0.8, 0.9], "material": "wall"}],
        "lights": [{"type": "directional", "direction": [-0.4, -1, -0.3], "irradiance": [3, 3, 2.5], "angular_radius_deg": 0.27},
                   {"type": "point", "position": [-1, 1.5, 1], "intensity": [4, 4, 4], "group": "lamp"},
                   {"type": "spot", "position": [1, 2.5, -1], "direction": [0, -1, 0.2], "intensity": [9, 8, 7], "outer_angle_deg": 40,
                    "group": "spot"}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"spacing": 0.5}})",
                          "grouped.json", "./");
    s.env.kind = Environment::Kind::map; // a map with hot pixels: importance-sampled, escapes looked up late
    s.env.map = std::make_shared<Image>();
    s.env.map->width = 64;
    s.env.map->height = 32;
    Rng pix(11);
    for (int i = 0; i < 64 * 32; ++i) {
        const float bright = i % 97 == 0 ? 40.0f : 1.0f;
        s.env.map->pixels.push_back(Vec3f{bright * pix.next_float(), bright * pix.next_float(), bright * pix.next_float()});
    }
    return s;
}

bool same_bits(const Vec3f& a, const Vec3f& b) {
    return std::memcmp(&a, &b, sizeof(Vec3f)) == 0;
}

} // namespace

TEST_CASE("light groups: the scene names each emitter's group, defaults included, and refuses bad names by key", "[groups]") {
    const Scene s = grouped_scene();
    REQUIRE(s.light_groups == std::vector<std::string>{"sun", "lamp", "spot", "environment"});
    CHECK(int(s.lights[0].group_index) == 0);
    CHECK(int(s.lights[1].group_index) == 1);
    CHECK(int(s.lights[2].group_index) == 2);
    CHECK(int(s.env.group_index) == 3);
    for (const Material& m : s.materials)
        if (m.name == "lamp") CHECK(int(m.group_index) == 1);
    // The shipped two-rooms: a point light and a panel, both "default".
    const Scene two = load_scene(tprobe_test::source_path("scenes/two-rooms/two-rooms.json"));
    CHECK(two.light_groups == std::vector<std::string>{"default"});

    auto fails = [](const std::string& json, const std::string& expect) {
        INFO(json);
        CHECK_THROWS_WITH(parse_scene(json, "bad.json", "./"), Catch::Contains(expect));
    };
    const std::string room = R"("objects": [{"type": "quad", "corner": [0, 0, 0], "u": [1, 0, 0], "v": [0, 0, 1]}])";
    fails("{" + room + R"(, "lights": [{"type": "point", "position": [0, 1, 0], "intensity": 1, "group": "a b"}]})",
          "lights[0].group: expected a light group's name");
    fails("{" + room + R"(, "lights": [{"type": "point", "position": [0, 1, 0], "intensity": 1, "group": ""}]})", "lights[0].group");
    fails("{" + room + R"(, "lights": [{"type": "point", "position": [0, 1, 0], "intensity": 1, "group": 3}]})", "lights[0].group");
    fails("{" + room + R"(, "environment": {"type": "constant", "radiance": 1, "group": "sky/blue"}})", "environment.group");
    std::string many = "{" + room + R"(, "lights": [)";
    for (int g = 0; g <= kMaxLightGroups; ++g)
        many += std::string(g ? "," : "") + R"({"type": "point", "position": [0, 1, 0], "intensity": 1, "group": "g)" + std::to_string(g) +
                "\"}";
    fails(many + "]}", "more than 8 light groups");
}

TEST_CASE("light groups: a path's radiance splits by group, summing to it, with the same bits in both integrators", "[groups][wavefront]") {
    const Scene s = grouped_scene();
    const std::size_t K = s.light_groups.size();
    const Tracer tracer(s);
    const Integrator integ(s, tracer, 6);
    const EnvironmentLight& env = integ.environment();
    const Vec3f pos{-0.3f, 1.2f, 0.4f};
    const std::uint32_t n = 3000;
    ProbeWavefront wave(integ, true);
    REQUIRE(wave.group_count() == K);
    std::vector<Vec3f> scalar_L(n), scalar_groups(n * K), scalar_emitted(n);
    std::vector<std::uint8_t> scalar_emitted_group(n);
    std::vector<std::vector<LightSample>> scalar_lights(n);
    std::vector<std::vector<DirectLight>> scalar_direct(n);
    std::vector<double> share(K, 0.0);
    double worst = 0;
    for (std::uint32_t k = 0; k < n; ++k) {
        Rng rng(0x5eed, 2 + std::uint64_t(k));
        EnvironmentLight::Pick env_pick, vertex_pick;
        integ.pick_environment(rng, env_pick);
        integ.pick_environment_nee(rng, vertex_pick);
        Rng dir_rng(0xd1, k);
        const Vec3f d = uniform_sphere(dir_rng.next_float(), dir_rng.next_float());
        wave.add(pos, d, rng, env_pick, vertex_pick);
        // The scalar estimator's order: picks resolved, the path, the probe's light samples and
        // delta lights, then the late escape lookup.
        env.resolve(env_pick);
        env.resolve(vertex_pick);
        FirstHit first;
        EscapeLookup escape;
        Vec3f* gl = &scalar_groups[std::size_t(k) * K];
        Vec3f L = integ.radiance(pos, d, rng, 0.0f, &first, &vertex_pick, &escape, gl);
        std::vector<LightSample> lights;
        integ.light_samples(pos, env_pick, rng, lights);
        std::vector<DirectLight> direct;
        integ.direct_lights(pos, rng, direct);
        if (escape.pending) {
            const Vec3f e = integ.finish_escape(escape, &first);
            L = L + e;
            gl[integ.environment_group()] += e;
        }
        scalar_L[k] = L;
        scalar_emitted[k] = first.emitted;
        scalar_emitted_group[k] = first.group;
        Vec3d sum{};
        for (std::size_t g = 0; g < K; ++g) {
            CHECK(gl[g].x >= 0);
            CHECK(gl[g].y >= 0);
            sum += Vec3d(gl[g]);
            share[g] += double(gl[g].x + gl[g].y + gl[g].z);
        }
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::fabs(sum[c] - double(L[c])) / std::max(1e-6, double(L[c])));
        for (const LightSample& ls : lights) // the map's or the lamp quad's
            CHECK((int(ls.group) == 3 || int(ls.group) == 1));
        for (const DirectLight& dl : direct) // the sun's, the point light's or the spot's
            CHECK(int(dl.group) <= 2);
        scalar_lights[k] = lights, scalar_direct[k] = direct;
    }
    INFO("worst relative difference between a path's radiance and its groups' sum " << worst);
    CHECK(worst < 1e-5);
    // Every group lights some of the paths (the sun and spot through bounces off the walls).
    for (std::size_t g = 0; g < K; ++g) {
        INFO(s.light_groups[g]);
        CHECK(share[g] > 0);
    }
    wave.run();
    for (std::uint32_t k = 0; k < n; ++k) {
        INFO("path " << k);
        const ProbeWavefront::SampleResult& r = wave.result(k);
        REQUIRE(same_bits(r.L, scalar_L[k]));
        REQUIRE(same_bits(r.emitted, scalar_emitted[k]));
        if (r.emitted.x > 0) REQUIRE(r.emitted_group == scalar_emitted_group[k]);
        for (std::size_t g = 0; g < K; ++g)
            REQUIRE(same_bits(wave.group_radiance(k)[g], scalar_groups[std::size_t(k) * K + g]));
        REQUIRE(r.light_count == scalar_lights[k].size());
        for (std::uint32_t l = 0; l < r.light_count; ++l) {
            CHECK(same_bits(r.lights[l].Le, scalar_lights[k][l].Le));
            CHECK(r.lights[l].group == scalar_lights[k][l].group);
        }
        REQUIRE(r.direct_count == scalar_direct[k].size());
        for (std::uint32_t l = 0; l < r.direct_count; ++l) {
            CHECK(same_bits(wave.direct(k)[l].E, scalar_direct[k][l].E));
            CHECK(wave.direct(k)[l].group == scalar_direct[k][l].group);
        }
    }
}

namespace {

template <typename T> bool same_struct_bits(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

ProbeVolume bake_layers(const Scene& s, std::uint32_t rays, bool layers, BakeIntegrator integrator = BakeIntegrator::wavefront) {
    BakeOptions o;
    o.rays = rays;
    o.layers = layers;
    o.integrator = integrator;
    return tprobe_test::bake_resolved(s, o);
}

// The worst difference, over the valid probes, between a probe's payload and its layers' sum:
// the T-vector relative to Y, the SH relative to its c0, the exact parts relative to Y.
double worst_layer_sum_difference(const ProbeVolume& v) {
    double worst = 0;
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid) continue;
        const ProbeLayer* layers = v.layers_of(p);
        REQUIRE(layers != nullptr);
        TVectord t{}, delta{}, emitters{};
        SHL2RGB<double> sh{};
        for (std::size_t g = 0; g < v.layer_names.size(); ++g) {
            const ProbeLayer& l = layers[g];
            accumulate(t, l.t.cast<double>());
            accumulate(delta, l.delta.cast<double>());
            accumulate(emitters, l.delta_emitters.cast<double>());
            for (int c = 0; c < 9; ++c)
                sh.c[c] += Vec3d(l.sh.c[c]);
        }
        const double y = std::max(1e-12, double(std::fabs(p.t.Y)));
        auto tdiff = [&](const TVectord& a, const TVectorf& b) {
            return std::max({length(a.v - Vec3d(b.v)), std::fabs(a.Y - b.Y), std::fabs(a.Co - b.Co), std::fabs(a.Cg - b.Cg)}) / y;
        };
        worst = std::max({worst, tdiff(t, p.t), tdiff(delta, p.delta), tdiff(emitters, p.delta_emitters)});
        const double c0 = std::max(1e-12, length(Vec3d(p.sh.c[0])));
        for (int c = 0; c < 9; ++c)
            worst = std::max(worst, length(sh.c[c] - Vec3d(p.sh.c[c])) / c0);
    }
    return worst;
}

} // namespace

TEST_CASE("light groups: a bake's layers sum to its payload, leave it unchanged, and have the same bits in both integrators",
          "[groups][bake]") {
    struct Case {
        const char* name;
        Scene scene;
    };
    Scene two = load_scene(tprobe_test::source_path("scenes/two-rooms/two-rooms.json"));
    two.lights[0].group = "lamp"; // the point light apart from the panel
    assign_light_groups(two);
    REQUIRE(two.light_groups.size() == 2);
    std::vector<Case> cases;
    cases.push_back({"every light, four groups", grouped_scene()});
    cases.push_back({"two-rooms, lamp and panel", two});
    cases.push_back({"courtyard, sun and sky", load_scene(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"))});
    for (const Case& c : cases) {
        INFO(c.name);
        const ProbeVolume plain = bake_layers(c.scene, 16, false);
        const ProbeVolume layered = bake_layers(c.scene, 16, true);
        CHECK(plain.layer_names.empty());
        CHECK(layered.layer_names == c.scene.light_groups);
        REQUIRE(plain.probes.size() == layered.probes.size());
        std::size_t valid = 0;
        for (std::size_t n = 0; n < plain.probes.size(); ++n) { // recording layers changes no payload bit
            const ProbeRecord &a = plain.probes[n], &b = layered.probes[n];
            REQUIRE(plain.layers_of(a) == nullptr);
            REQUIRE(same_struct_bits(a.t, b.t));
            REQUIRE(same_struct_bits(a.sh, b.sh));
            REQUIRE(same_struct_bits(a.delta, b.delta));
            REQUIRE(same_struct_bits(a.var_luma, b.var_luma));
            valid += a.valid;
        }
        CHECK(valid > 20);
        const double worst = worst_layer_sum_difference(layered);
        std::printf("light groups, %s: %zu valid probes, worst |sum of layers - payload| %.2e of Y (or SH c0)\n", c.name, valid, worst);
        CHECK(worst < 1e-5);
        // Each group lights some probe.
        for (std::size_t g = 0; g < layered.layer_names.size(); ++g) {
            double y = 0;
            for (const ProbeRecord& p : layered.probes)
                if (p.valid) y += layered.layers_of(p)[g].t.Y;
            INFO(layered.layer_names[g]);
            CHECK(y > 0);
        }
        const ProbeVolume scalar = bake_layers(c.scene, 16, true, BakeIntegrator::scalar);
        for (std::size_t n = 0; n < scalar.probes.size(); ++n) {
            const ProbeRecord &a = scalar.probes[n], &b = layered.probes[n];
            if (!a.valid) continue;
            const ProbeLayer *la = scalar.layers_of(a), *lb = layered.layers_of(b);
            for (std::size_t g = 0; g < layered.layer_names.size(); ++g) {
                REQUIRE(same_struct_bits(la[g].t, lb[g].t));
                REQUIRE(same_struct_bits(la[g].sh, lb[g].sh));
                REQUIRE(same_struct_bits(la[g].delta, lb[g].delta));
            }
        }
    }
    // One group: its layer is the payload, bit for bit (the same terms in the same order).
    const Scene cornell = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    REQUIRE(cornell.light_groups.size() == 1);
    const ProbeVolume one = bake_layers(cornell, 16, true);
    for (const ProbeRecord& p : one.probes) {
        if (!p.valid) continue;
        const ProbeLayer* l = one.layers_of(p);
        REQUIRE(l != nullptr);
        REQUIRE(same_struct_bits(l->t, p.t));
        REQUIRE(same_struct_bits(l->sh, p.sh));
        REQUIRE(same_struct_bits(l->var_luma, p.var_luma));
    }
}
