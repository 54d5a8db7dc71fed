// Light groups (scene.hpp): every emitter's group from the scene file, and each path's radiance
// split by the group of the emitter that gave it, in the one-path integrator and the wavefront
// alike, summing to the path's radiance.
#include "bake_helpers.hpp"
#include "cli_helpers.hpp"
#include "trace/integrator.hpp"
#include "trace/wavefront.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/scene.hpp>
#include <tprobe/volume_io.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

bool same_bits(const Vec3f& a, const Vec3f& b) {
    return std::memcmp(&a, &b, sizeof(Vec3f)) == 0;
}

} // namespace

TEST_CASE("light groups: the scene names each emitter's group, defaults included, and refuses bad names by key", "[groups]") {
    const Scene s = tprobe_test::grouped_light_scene();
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
    const Scene s = tprobe_test::grouped_light_scene();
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
    cases.push_back({"every light, four groups", tprobe_test::grouped_light_scene()});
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

namespace {
// The courtyard's scene text with its sun's irradiance and sky's scale set, refinement off (so
// that both bakes place the same probes: refinement follows the light), at 2 m spacing (an eighth
// of the probes: the test reads the file in 16 processes).
std::string courtyard_json(double sun, double sky) {
    std::string s = tprobe_test::read_bytes(tprobe_test::source_path("scenes/sky-courtyard/sky-courtyard.json"));
    auto replace = [&s](const std::string& from, const std::string& to) {
        const std::size_t at = s.find(from);
        REQUIRE(at != std::string::npos);
        s.replace(at, from.size(), to);
    };
    char buf[160];
    std::snprintf(buf, sizeof buf, "\"irradiance\": [%.17g, %.17g, %.17g]", 95 * sun, 90 * sun, 80 * sun);
    replace("\"irradiance\": [95, 90, 80]", buf);
    std::snprintf(buf, sizeof buf, "\"environment\": {\"scale\": %.17g, ", sky);
    replace("\"environment\": {", buf);
    replace("\"spacing\": 1.0, \"band\": 1.0}", "\"spacing\": 2.0, \"band\": 2.0, \"refine\": 0}");
    return s;
}
std::array<double, 3> query_rgb(const std::string& args) {
    const auto r = tprobe_test::run_cli("query " + args);
    INFO(args << "\n" << r.output);
    REQUIRE(r.status == 0);
    std::array<double, 3> e{};
    REQUIRE(std::sscanf(r.output.c_str(), "%*s %lf %lf %lf", &e[0], &e[1], &e[2]) == 3);
    return e;
}
} // namespace

TEST_CASE("light groups: bake --layers writes the layers to the .vdb, info lists them, and query --weights relights as a fresh bake",
          "[groups][cli]") {
    const std::string dir = tprobe_test::temp_dir("light_groups");
    tprobe_test::write_text(dir + "/court.json", courtyard_json(1, 1));
    tprobe_test::write_text(dir + "/court-relit.json", courtyard_json(0.3, 1.5));
    const auto baked = tprobe_test::run_cli("bake " + dir + "/court.json --rays 16 --layers -o " + dir + "/layers.vdb");
    INFO(baked.output);
    REQUIRE(baked.status == 0);
    CHECK(baked.output.find("layers     2: sun (") != std::string::npos);
    CHECK(baked.output.find(", environment (") != std::string::npos);
    REQUIRE(tprobe_test::run_cli("bake " + dir + "/court-relit.json --rays 16 -o " + dir + "/fresh.vdb --quiet").status == 0);

    // The file holds the bake's layers bit for bit.
    const ProbeVolume v = read_volume(dir + "/layers.vdb");
    REQUIRE(v.layer_names == std::vector<std::string>{"sun", "environment"});
    BakeOptions o;
    o.rays = 16;
    o.layers = true;
    const ProbeVolume mem = tprobe_test::bake_resolved(load_scene(dir + "/court.json"), o);
    REQUIRE(mem.probes.size() == v.probes.size());
    for (std::size_t n = 0; n < v.probes.size(); ++n) {
        if (!v.probes[n].valid) continue;
        const ProbeLayer *a = v.layers_of(v.probes[n]), *b = mem.layers_of(mem.probes[n]);
        REQUIRE(a != nullptr);
        for (std::size_t g = 0; g < 2; ++g) {
            REQUIRE(same_struct_bits(a[g].t, b[g].t));
            REQUIRE(same_struct_bits(a[g].sh, b[g].sh));
            REQUIRE(same_struct_bits(a[g].var_luma, b[g].var_luma));
            REQUIRE(same_struct_bits(a[g].delta, b[g].delta));
        }
    }
    ProbeVolume twice = v; // a file whose metadata names a layer the scene format could not is refused by name
    twice.layer_names = {"sun", "a b"};
    twice.sky_group.clear(); // the layers alone
    write_volume(twice, dir + "/twice.vdb");
    CHECK_THROWS_WITH(read_volume(dir + "/twice.vdb"), Catch::Contains("metadata light_layers 'sun,a b'"));
    const auto info = tprobe_test::run_cli("info " + dir + "/layers.vdb");
    CHECK(info.output.find("light-group layers 2: sun (") != std::string::npos);

    // Relit by weights against a bake under those intensities: the same paths, so the same light
    // but for float rounding, at points in the sun, in shadow and under a wall.
    double worst = 0;
    for (const char* at : {"0,0.5,4", "1.5,0.5,-3", "-7.5,1,0"}) {
        const std::string q = std::string(" --at ") + at + " --normal 0,1,0";
        const auto relit = query_rgb(dir + "/layers.vdb" + q + " --weights sun=0.3,environment=1.5");
        const auto fresh = query_rgb(dir + "/fresh.vdb" + q);
        const auto plain = query_rgb(dir + "/layers.vdb" + q);
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::fabs(relit[c] - fresh[c]) / std::max(1e-9, fresh[c]));
        CHECK(std::fabs(plain[0] - relit[0]) > 0.05 * plain[0]); // the weights change the answer
    }
    std::printf("light groups: query --weights sun=0.3,environment=1.5 against a fresh bake at those intensities: worst relative "
                "difference %.2e over 3 points\n",
                worst);
    CHECK(worst < 1e-3);
    // The weights' names and numbers are checked; a volume without layers is refused by name.
    const auto bad_name = tprobe_test::run_cli("query " + dir + "/layers.vdb --at 0,1,0 --weights moon=2");
    CHECK(bad_name.status != 0);
    CHECK(bad_name.output.find("moon=2") != std::string::npos);
    CHECK(bad_name.output.find("sun, environment") != std::string::npos);
    const auto bad_number = tprobe_test::run_cli("query " + dir + "/layers.vdb --at 0,1,0 --weights sun=x");
    CHECK(bad_number.status != 0);
    CHECK(bad_number.output.find("not a finite number") != std::string::npos);
    const auto none = tprobe_test::run_cli("query " + dir + "/fresh.vdb --at 0,1,0 --weights sun=2");
    CHECK(none.status != 0);
    CHECK(none.output.find("no light-group layers") != std::string::npos);
    // export --weights: the relit volume exported (its runtime answers the relit query's).
    const auto exported = tprobe_test::run_cli("export " + dir + "/layers.vdb --weights sun=0.3,environment=1.5 -o " + dir + "/relit.nvdb");
    INFO(exported.output);
    CHECK(exported.status == 0);
}

TEST_CASE("light groups: the denoiser filters each layer with the payload's own taps, so the layers still sum to it", "[groups][denoise]") {
    Scene two = load_scene(tprobe_test::source_path("scenes/two-rooms/two-rooms.json"));
    two.lights[0].group = "lamp";
    assign_light_groups(two);
    for (const Scene* s : {&two}) {
        const ProbeVolume plain = bake_layers(*s, 16, false), layered = bake_layers(*s, 16, true);
        DenoiseOptions dn;
        DenoiseStats st_plain, st_layered;
        const ProbeVolume a = denoise(plain, dn, st_plain), b = denoise(layered, dn, st_layered);
        CHECK(st_layered.filtered == st_plain.filtered);
        CHECK(st_layered.filled == st_plain.filled);
        std::size_t changed = 0;
        double sh_moved = 0;
        for (std::size_t n = 0; n < a.probes.size(); ++n) {
            // The layers change nothing the filter does to the T-vector. The SH of the exact part
            // the filter sets aside is each group's own model (exact for one delta light a group)
            // rather than one model of all of them: the SH moves by a little.
            REQUIRE(same_struct_bits(a.probes[n].t, b.probes[n].t));
            if (a.probes[n].valid)
                for (int c = 0; c < 9; ++c)
                    sh_moved = std::max(sh_moved, double(length(a.probes[n].sh.c[c] - b.probes[n].sh.c[c])) /
                                                      std::max(1e-9, double(length(a.probes[n].sh.c[0]))));
            if (b.probes[n].valid) changed += !same_struct_bits(b.layers_of(b.probes[n])[0].t, layered.layers_of(layered.probes[n])[0].t);
        }
        CHECK(changed > 100); // and the layers were filtered
        const double worst = worst_layer_sum_difference(b);
        std::printf("light groups, two-rooms denoised: worst |sum of layers - payload| %.2e of Y (or SH c0); the payload's SH moved by "
                    "at most %.2e of c0 against a bake without layers\n",
                    worst, sh_moved);
        CHECK(worst < 1e-5);
    }
}
